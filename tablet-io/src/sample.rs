//! The bits of [`TabletSample::buttons`] and the check every sample passes before it is used.

use core::f64::consts::{FRAC_PI_2, TAU};

use shm_types::TabletSample;

/// Every bit that has a meaning.
pub use shm_types::buttons::KNOWN as KNOWN_BUTTONS;
pub use shm_types::buttons::{ERASER, IN_RANGE, STYLUS, STYLUS2, TOUCH};

/// How far `x`, `y` and `pressure` may lie outside `[0, 1]` (and the altitude outside
/// `[0, pi/2]`, in rad) and still be accepted; such values are clamped. A tablet reports a few
/// units beyond its nominal range at the edges; anything further is corruption.
pub const RANGE_TOLERANCE: f64 = 0.01;

/// Why a sample was rejected. No heap data: produced on the periodic path.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SampleError {
    /// A field is NaN or infinite.
    NonFinite {
        /// The field's name (`"x"`, `"pressure"`, ...).
        field: &'static str,
    },
    /// A field is finite but outside its range by more than [`RANGE_TOLERANCE`].
    OutOfRange {
        /// The field's name.
        field: &'static str,
        /// The value.
        value: f64,
        /// Smallest accepted value.
        min: f64,
        /// Largest accepted value.
        max: f64,
    },
    /// `buttons` has bits outside [`KNOWN_BUTTONS`].
    UnknownButtons {
        /// The whole bitfield.
        buttons: u32,
    },
}

impl core::fmt::Display for SampleError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            Self::NonFinite { field } => write!(f, "{field} is not finite"),
            Self::OutOfRange { field, value, min, max } => write!(f, "{field} = {value} is outside [{min}, {max}]"),
            Self::UnknownButtons { buttons } => {
                write!(f, "buttons = {buttons:#x} has bits outside {KNOWN_BUTTONS:#x}")
            }
        }
    }
}

impl std::error::Error for SampleError {}

fn ranged(field: &'static str, v: f64, min: f64, max: f64) -> Result<f64, SampleError> {
    if !v.is_finite() {
        return Err(SampleError::NonFinite { field });
    }
    if v < min - RANGE_TOLERANCE || v > max + RANGE_TOLERANCE {
        return Err(SampleError::OutOfRange { field, value: v, min, max });
    }
    Ok(v.clamp(min, max))
}

/// Checks a sample and returns it normalised: `x`, `y`, `pressure` clamped into `[0, 1]`,
/// `altitude_rad` into `[0, pi/2]`, `azimuth_rad` (any finite value within one turn either side,
/// `[-2 pi, 4 pi]`) wrapped into `[0, 2 pi)`. `time_ns` and `_pad` are passed through.
pub fn validate(s: &TabletSample) -> Result<TabletSample, SampleError> {
    let x = ranged("x", s.x, 0.0, 1.0)?;
    let y = ranged("y", s.y, 0.0, 1.0)?;
    let pressure = ranged("pressure", s.pressure, 0.0, 1.0)?;
    let altitude_rad = ranged("altitude_rad", s.altitude_rad, 0.0, FRAC_PI_2)?;
    if !s.azimuth_rad.is_finite() {
        return Err(SampleError::NonFinite { field: "azimuth_rad" });
    }
    if !(-TAU..=2.0 * TAU).contains(&s.azimuth_rad) {
        return Err(SampleError::OutOfRange { field: "azimuth_rad", value: s.azimuth_rad, min: 0.0, max: TAU });
    }
    let mut azimuth_rad = s.azimuth_rad.rem_euclid(TAU);
    if azimuth_rad >= TAU {
        // rem_euclid of a tiny negative value rounds to TAU itself.
        azimuth_rad = 0.0;
    }
    if s.buttons & !KNOWN_BUTTONS != 0 {
        return Err(SampleError::UnknownButtons { buttons: s.buttons });
    }
    Ok(TabletSample { x, y, pressure, altitude_rad, azimuth_rad, buttons: s.buttons, time_ns: s.time_ns, _pad: 0 })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn good() -> TabletSample {
        TabletSample {
            x: 0.3,
            y: 0.7,
            pressure: 0.5,
            altitude_rad: 1.2,
            azimuth_rad: 0.4,
            buttons: TOUCH | IN_RANGE,
            ..Default::default()
        }
    }

    #[test]
    fn a_good_sample_passes_unchanged() {
        assert_eq!(validate(&good()).unwrap(), good());
    }

    #[test]
    fn slightly_out_of_range_is_clamped_far_out_is_rejected() {
        let s = validate(&TabletSample { x: 1.005, pressure: -0.004, ..good() }).unwrap();
        assert_eq!((s.x, s.pressure), (1.0, 0.0));
        let e = validate(&TabletSample { y: 1.2, ..good() }).unwrap_err();
        assert_eq!(e, SampleError::OutOfRange { field: "y", value: 1.2, min: 0.0, max: 1.0 });
        assert!(e.to_string().contains("y = 1.2"), "{e}");
    }

    #[test]
    fn non_finite_fields_and_unknown_buttons_are_named() {
        for (s, field) in [
            (TabletSample { x: f64::NAN, ..good() }, "x"),
            (TabletSample { pressure: f64::INFINITY, ..good() }, "pressure"),
            (TabletSample { altitude_rad: f64::NAN, ..good() }, "altitude_rad"),
            (TabletSample { azimuth_rad: f64::NEG_INFINITY, ..good() }, "azimuth_rad"),
        ] {
            assert_eq!(validate(&s).unwrap_err(), SampleError::NonFinite { field });
        }
        assert_eq!(
            validate(&TabletSample { buttons: 0x20 | TOUCH, ..good() }).unwrap_err(),
            SampleError::UnknownButtons { buttons: 0x21 }
        );
    }

    #[test]
    fn azimuth_is_wrapped_into_one_turn() {
        let s = validate(&TabletSample { azimuth_rad: -0.5, ..good() }).unwrap();
        assert!((s.azimuth_rad - (TAU - 0.5)).abs() < 1e-15);
        let s = validate(&TabletSample { azimuth_rad: TAU + 0.25, ..good() }).unwrap();
        assert!((s.azimuth_rad - 0.25).abs() < 1e-15);
        let s = validate(&TabletSample { azimuth_rad: -1e-300, ..good() }).unwrap();
        assert!((0.0..TAU).contains(&s.azimuth_rad));
    }
}
