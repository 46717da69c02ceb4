//! Rasterising figures to PNG with resvg, using the system's fonts.

use std::fmt;
use std::sync::OnceLock;

use resvg::tiny_skia::{Color, Pixmap, Transform};
use resvg::usvg::{self, FontdbResolver, fontdb};

/// The Debian package that provides the figures' first font, DejaVu Sans.
pub const FONT_PACKAGE: &str = "fonts-dejavu-core";

/// Families tried, in order, for `sans-serif` text: those of [`FONT_FAMILY`](super::FONT_FAMILY).
const PREFERRED_FAMILIES: [&str; 3] = ["DejaVu Sans", "Liberation Sans", "Arial"];

/// Longest side, in pixels, of a raster [`svg_to_png`] makes: 16384 px is larger than any figure needs at print
/// resolution, and keeps a mistaken scale from allocating gigabytes.
const MAX_SIDE: f32 = 16384.0;

/// Why a figure could not be rasterised.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum FigureError {
    /// The system has no fonts that could render the figure's text; installing `package` (with apt) fixes it.
    NoFonts {
        /// The Debian package to install, [`FONT_PACKAGE`].
        package: &'static str,
    },
    /// The scale factor is not a positive, finite number.
    InvalidScale(f32),
    /// The SVG could not be parsed; the message says where and why.
    InvalidSvg(String),
    /// The scaled raster would be empty or larger than 16384 px on a side.
    BadRasterSize {
        /// The width the raster would have, in pixels.
        width: f32,
        /// The height the raster would have, in pixels.
        height: f32,
    },
    /// Encoding the raster as PNG failed.
    PngEncoding(String),
}

impl fmt::Display for FigureError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NoFonts { package } => write!(
                f,
                "no fonts found to render the figure's text (looked for DejaVu Sans, Liberation Sans, Arial and \
                 any other system font); install the Debian package {package} (apt-get install {package})"
            ),
            Self::InvalidScale(scale) => write!(f, "scale factor {scale} is not a positive finite number"),
            Self::InvalidSvg(message) => write!(f, "the figure is not valid SVG: {message}"),
            Self::BadRasterSize { width, height } => write!(
                f,
                "a {width} x {height} px raster is not possible: each side must be between 1 and {MAX_SIDE} px"
            ),
            Self::PngEncoding(message) => write!(f, "encoding the figure as PNG failed: {message}"),
        }
    }
}

impl std::error::Error for FigureError {}

/// Rasterises `svg` at `scale` pixels per user unit (2.0 gives a 1600 px wide PNG from an 800-unit figure) onto
/// a white background and encodes it as an 8-bit RGBA PNG.
///
/// Text is rendered with the system's fonts, loaded once per process: DejaVu Sans (Debian's
/// [`FONT_PACKAGE`]) first, then Liberation Sans or Arial, else any installed font. With no font at all this
/// returns [`FigureError::NoFonts`] rather than a figure without text. Embedded PNG images (`data:` URIs) are
/// drawn; images referring to files are left out, so rendering never reads a file named by the document.
///
/// # Errors
///
/// [`FigureError::InvalidScale`] for a scale that is not positive and finite, [`FigureError::NoFonts`] when the
/// system has no fonts, [`FigureError::InvalidSvg`] when `svg` does not parse, [`FigureError::BadRasterSize`] when
/// the raster would exceed 16384 px on a side, and [`FigureError::PngEncoding`] if encoding fails.
pub fn svg_to_png(svg: &str, scale: f32) -> Result<Vec<u8>, FigureError> {
    if !(scale.is_finite() && scale > 0.0) {
        return Err(FigureError::InvalidScale(scale));
    }
    let fonts = system_fonts()?;
    let options = usvg::Options { font_family: PREFERRED_FAMILIES[0].to_owned(), ..usvg::Options::default() };
    let resolvers = usvg::Resolvers {
        // Figures are self-contained: `data:` images only, never a file named by the document.
        image_href: usvg::ImageHrefResolver {
            resolve_data: usvg::ImageHrefResolver::default_data_resolver(),
            resolve_string: Box::new(|_, _, _| None),
        },
        font: fonts,
    };
    let tree = usvg::Tree::from_str(svg, &options, &resolvers).map_err(|e| FigureError::InvalidSvg(e.to_string()))?;

    let mut pixmap = blank_raster(tree.size(), scale)?;
    pixmap.fill(Color::WHITE);
    resvg::render(&tree, Transform::from_scale(scale, scale), &mut pixmap.as_mut());
    pixmap.encode_png().map_err(|e| FigureError::PngEncoding(e.to_string()))
}

/// A transparent raster for a figure of `size` user units at `scale`, rounded up to whole pixels.
fn blank_raster(size: usvg::Size, scale: f32) -> Result<Pixmap, FigureError> {
    let (width, height) = ((size.width() * scale).ceil(), (size.height() * scale).ceil());
    let bad_size = FigureError::BadRasterSize { width, height };
    if !((1.0..=MAX_SIDE).contains(&width) && (1.0..=MAX_SIDE).contains(&height)) {
        return Err(bad_size);
    }
    // Both sides are whole numbers in 1..=16384 here, so the conversions are exact.
    Pixmap::new(width as u32, height as u32).ok_or(bad_size)
}

/// The process-wide font resolver over the system's fonts, loaded on first use.
fn system_fonts() -> Result<&'static FontdbResolver, FigureError> {
    static FONTS: OnceLock<FontdbResolver> = OnceLock::new();
    if let Some(fonts) = FONTS.get() {
        return Ok(fonts);
    }
    let mut database = fontdb::Database::new();
    database.load_system_fonts();
    let database = with_sans_serif(database)?;
    // Two threads may both load the fonts the first time; one result is kept, and either is correct.
    Ok(FONTS.get_or_init(move || FontdbResolver::new(move || database)))
}

/// Makes the first of [`PREFERRED_FAMILIES`] found (else any installed family) the `sans-serif` family of
/// `database`, so that the figures' text always finds a face; fails when the database has no fonts.
fn with_sans_serif(mut database: fontdb::Database) -> Result<fontdb::Database, FigureError> {
    let installed = |name: &str| database.faces().any(|face| face.families.iter().any(|(family, _)| family == name));
    let family = PREFERRED_FAMILIES
        .iter()
        .find(|name| installed(name))
        .map(|name| (*name).to_owned())
        .or_else(|| database.faces().filter_map(|face| face.families.first()).map(|(name, _)| name.clone()).next())
        .ok_or(FigureError::NoFonts { package: FONT_PACKAGE })?;
    database.set_sans_serif_family(family);
    Ok(database)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn no_fonts_is_an_error_naming_the_package() {
        let error = with_sans_serif(fontdb::Database::new()).expect_err("an empty database has no fonts");
        assert_eq!(error, FigureError::NoFonts { package: FONT_PACKAGE });
        assert!(error.to_string().contains("apt-get install fonts-dejavu-core"), "{error}");
    }

    #[test]
    fn raster_size_is_bounded() {
        let size = usvg::Size::from_wh(100.0, 50.0).expect("valid size");
        assert!(blank_raster(size, 2.0).is_ok_and(|p| (p.width(), p.height()) == (200, 100)));
        assert!(matches!(blank_raster(size, 1000.0), Err(FigureError::BadRasterSize { .. })));
        // Rounding up keeps a tiny figure at one pixel rather than none.
        assert!(blank_raster(size, 0.001).is_ok_and(|p| (p.width(), p.height()) == (1, 1)));
    }
}
