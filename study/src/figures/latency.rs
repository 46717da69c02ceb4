//! A latency histogram in the style of OSADL's latency plots: latency on a linear axis in
//! microseconds, sample counts on a logarithmic one (so that the rare long wake-ups, the ones that
//! matter to a 1 kHz loop, show beside the millions of short ones), one step line per series.

use super::svg::{Anchor, CENTRE_BASELINE, FRAME, GRID, MUTED, Num, SvgWriter, TextStyle};
use super::ticks::Axis;

/// One series: its label in the key and its counts per latency bin.
#[derive(Debug, Clone, Default)]
pub struct LatencySeries {
    /// Shown in the key, with its percentiles.
    pub label: String,
    /// `(bin lower edge, upper edge in us, samples)`, ascending; empty bins may be left out
    /// (the line drops to the baseline between bins that do not touch).
    pub bins: Vec<(f64, f64, u64)>,
    /// Line colour (CSS).
    pub colour: &'static str,
}

/// The whole figure.
#[derive(Debug, Clone, Default)]
pub struct LatencyHistogram {
    pub title: String,
    /// A line under the title: the machine, the core, the load.
    pub subtitle: String,
    pub series: Vec<LatencySeries>,
}

const WIDTH: f64 = 760.0;
const HEIGHT: f64 = 460.0;
const LEFT: f64 = 78.0;
const RIGHT: f64 = 24.0;
const TOP: f64 = 64.0;
const BOTTOM: f64 = 58.0;
const TITLE: TextStyle = TextStyle::new(16.0).bold().anchor(Anchor::Middle);
const SUBTITLE: TextStyle = TextStyle::new(11.0).anchor(Anchor::Middle).fill(MUTED);
const AXIS_LABEL: TextStyle = TextStyle::new(13.0).anchor(Anchor::Middle);
const TICK_Y: TextStyle = TextStyle::new(11.0).anchor(Anchor::End);
const TICK_X: TextStyle = TextStyle::new(11.0).anchor(Anchor::Middle);
const KEY: TextStyle = TextStyle::new(11.0);

/// The histogram as an SVG document.
pub fn latency_histogram_svg(spec: &LatencyHistogram) -> String {
    let max_us = spec.series.iter().flat_map(|s| s.bins.iter().filter(|b| b.2 > 0).map(|b| b.1)).fold(0.0, f64::max);
    let max_count = spec.series.iter().flat_map(|s| s.bins.iter().map(|b| b.2)).max().unwrap_or(1).max(1);
    let x_axis = Axis::auto(0.0, max_us.max(1.0));
    let decades = (max_count as f64).log10().ceil().max(1.0) as i32;
    let (plot_w, plot_h) = (WIDTH - LEFT - RIGHT, HEIGHT - TOP - BOTTOM);
    let x = |us: f64| LEFT + (us - x_axis.lo) / (x_axis.hi - x_axis.lo) * plot_w;
    // Counts on log10 from 10^-0.3 (the baseline, so that a bin with one sample still shows as a
    // step) to 10^decades.
    const FLOOR: f64 = 0.3;
    let y = |count: f64| {
        let l = if count >= 1.0 { count.log10() + FLOOR } else { 0.0 };
        TOP + plot_h - l / (decades as f64 + FLOOR) * plot_h
    };

    let mut w = SvgWriter::new(WIDTH, HEIGHT);
    w.text(WIDTH / 2.0, 24.0, &spec.title, &TITLE);
    w.text(WIDTH / 2.0, 42.0, &spec.subtitle, &SUBTITLE);
    for d in 0..=decades {
        let yy = y(10f64.powi(d));
        w.line((LEFT, yy), (LEFT + plot_w, yy), GRID, 1.0);
        w.line((LEFT - 5.0, yy), (LEFT, yy), FRAME, 1.0);
        w.text(LEFT - 8.0, yy + CENTRE_BASELINE * TICK_Y.size, &power_of_ten(d), &TICK_Y);
    }
    for &t in &x_axis.ticks {
        let xx = x(t);
        w.line((xx, TOP), (xx, TOP + plot_h), GRID, 1.0);
        w.line((xx, TOP + plot_h), (xx, TOP + plot_h + 5.0), FRAME, 1.0);
        w.text(xx, TOP + plot_h + 18.0, &x_axis.label(t), &TICK_X);
    }
    w.rect(LEFT, TOP, plot_w, plot_h, &format!("fill=\"none\" stroke=\"{FRAME}\" stroke-width=\"1\""));
    w.text(LEFT + plot_w / 2.0, HEIGHT - 16.0, "latency (\u{b5}s)", &AXIS_LABEL);
    w.text_upwards(20.0, TOP + plot_h / 2.0, "samples per bin (log scale)", &AXIS_LABEL);

    let key_width = spec.series.iter().map(|s| KEY.width(&s.label)).fold(0.0, f64::max);
    for (i, s) in spec.series.iter().enumerate() {
        // A step line: each bin a flat segment over its width, down to the baseline between
        // bins that do not touch.
        let mut d = String::new();
        let mut prev_upper = f64::NEG_INFINITY;
        let mut first = true;
        for &(lower, upper, count) in &s.bins {
            if upper > x_axis.hi || count == 0 {
                continue;
            }
            let (x0, x1, yy) = (x(lower), x(upper), y(count as f64));
            if first {
                d.push_str(&format!("M{} {} ", Num(x0), Num(y(0.0))));
                first = false;
            } else if lower > prev_upper + 1e-9 {
                d.push_str(&format!("L{} {} L{} {} ", Num(x(prev_upper)), Num(y(0.0)), Num(x0), Num(y(0.0))));
            }
            d.push_str(&format!("L{} {} L{} {} ", Num(x0), Num(yy), Num(x1), Num(yy)));
            prev_upper = upper;
        }
        let prev_edge = prev_upper;
        if !first {
            d.push_str(&format!("L{} {}", Num(x(prev_edge)), Num(y(0.0))));
            w.raw(format_args!(
                "<path d=\"{d}\" fill=\"none\" stroke=\"{}\" stroke-width=\"1.4\" stroke-linejoin=\"miter\"/>\n",
                s.colour
            ));
        }
        let ky = TOP + 16.0 + i as f64 * 17.0;
        let kx = LEFT + plot_w - 12.0 - key_width - 28.0;
        w.line((kx, ky - 4.0), (kx + 22.0, ky - 4.0), s.colour, 2.5);
        w.text(kx + 28.0, ky, &s.label, &KEY);
    }
    w.finish()
}

/// "10" with the exponent as superscript digits.
fn power_of_ten(d: i32) -> String {
    const SUP: [char; 10] = [
        '\u{2070}', '\u{b9}', '\u{b2}', '\u{b3}', '\u{2074}', '\u{2075}', '\u{2076}', '\u{2077}', '\u{2078}',
        '\u{2079}',
    ];
    let digits: String = d.to_string().chars().map(|c| c.to_digit(10).map_or(c, |v| SUP[v as usize])).collect();
    format!("10{digits}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_histogram_draws_each_series_on_log_counts() {
        let spec = LatencyHistogram {
            title: "Wake-up latency".into(),
            subtitle: "core 1".into(),
            series: vec![
                LatencySeries {
                    label: "cyclictest".into(),
                    bins: vec![(0.0, 1.0, 10), (1.0, 2.0, 1000), (39.0, 40.0, 1)],
                    colour: "#0072b2",
                },
                LatencySeries { label: "loop".into(), bins: vec![], colour: "#d55e00" },
            ],
        };
        let svg = latency_histogram_svg(&spec);
        assert_eq!(svg.matches("<path").count(), 1, "an empty series draws no line");
        assert!(svg.contains("10\u{b3}") && svg.contains("latency (\u{b5}s)"), "log decades and the unit");
        assert!(super::super::svg_to_png(&svg, 1.0).is_ok_and(|p| p.starts_with(b"\x89PNG")));
    }
}
