//! One colour per study condition, the same in every figure, from the Okabe–Ito palette (Okabe & Ito, "Color
//! Universal Design", 2008), which stays distinguishable under the common colour-vision deficiencies.

use std::fmt;

/// An opaque sRGB colour.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Rgb {
    /// Red, 0–255.
    pub r: u8,
    /// Green, 0–255.
    pub g: u8,
    /// Blue, 0–255.
    pub b: u8,
}

impl Rgb {
    const fn new(r: u8, g: u8, b: u8) -> Self {
        Self { r, g, b }
    }
}

/// Formats as a CSS hex colour, `#0072b2`.
impl fmt::Display for Rgb {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "#{:02x}{:02x}{:02x}", self.r, self.g, self.b)
    }
}

const BLUE: Rgb = Rgb::new(0x00, 0x72, 0xb2);
const SKY_BLUE: Rgb = Rgb::new(0x56, 0xb4, 0xe9);
const ORANGE: Rgb = Rgb::new(0xe6, 0x9f, 0x00);
const BLUISH_GREEN: Rgb = Rgb::new(0x00, 0x9e, 0x73);
const REDDISH_PURPLE: Rgb = Rgb::new(0xcc, 0x79, 0xa7);
const VERMILLION: Rgb = Rgb::new(0xd5, 0x5e, 0x00);
const BLACK: Rgb = Rgb::new(0x00, 0x00, 0x00);
const YELLOW: Rgb = Rgb::new(0xf0, 0xe4, 0x42);

/// The conditions of the study, by normalised label (see [`normalise`]). The two stationary conditions share a
/// hue, light for the hindsight-best pose; the ablation of the autonomous camera gets its own colour.
const KNOWN: [(&str, Rgb); 5] =
    [("st", BLUE), ("stbest", SKY_BLUE), ("te", ORANGE), ("au", BLUISH_GREEN), ("aucm=0", REDDISH_PURPLE)];

/// Colours left for conditions not in [`KNOWN`]; yellow last, as it is faint on white.
const OTHERS: [Rgb; 3] = [VERMILLION, BLACK, YELLOW];

/// The colour of the condition labelled `label` in every figure.
///
/// The known conditions are matched ignoring case, spaces and punctuation (`"ST-best"`, `"st best"`;
/// `"AU (c_m = 0)"`, `"AU (c_m=0)"`):
///
/// | condition | colour |
/// | --- | --- |
/// | ST | blue `#0072b2` |
/// | ST-best | sky blue `#56b4e9` |
/// | TE | orange `#e69f00` |
/// | AU | bluish green `#009e73` |
/// | `AU (c_m = 0)` | reddish purple `#cc79a7` |
///
/// Any other label gets vermillion, black or yellow, chosen by a hash of the label so that it is the same in every
/// figure (two unknown labels may share one).
#[must_use]
pub fn condition_colour(label: &str) -> Rgb {
    let key = normalise(label);
    if let Some(&(_, colour)) = KNOWN.iter().find(|(known, _)| *known == key) {
        return colour;
    }
    OTHERS[(fnv1a(key.as_bytes()) % OTHERS.len() as u64) as usize]
}

/// Lower-case letters and digits of `label`, plus `=`: the parts that tell conditions apart.
fn normalise(label: &str) -> String {
    label.chars().filter(|c| c.is_alphanumeric() || *c == '=').flat_map(char::to_lowercase).collect()
}

/// 64-bit FNV-1a: a stable hash, unlike `std`'s, which may change between releases.
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |hash, &b| (hash ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_conditions_match_loosely() {
        assert_eq!(condition_colour("ST"), BLUE);
        assert_eq!(condition_colour("st best"), SKY_BLUE);
        assert_eq!(condition_colour("ST-best"), SKY_BLUE);
        assert_eq!(condition_colour(" TE "), ORANGE);
        assert_eq!(condition_colour("AU"), BLUISH_GREEN);
        assert_eq!(condition_colour("AU (c_m = 0)"), REDDISH_PURPLE);
        assert_eq!(condition_colour("AU (c_m=0)"), REDDISH_PURPLE);
    }

    #[test]
    fn unknown_conditions_are_stable() {
        let colour = condition_colour("human");
        assert!(OTHERS.contains(&colour));
        assert_eq!(condition_colour("Human"), colour);
    }

    #[test]
    fn displays_as_css_hex() {
        assert_eq!(BLUE.to_string(), "#0072b2");
    }
}
