//! Why a plot was not drawn: no font ([`FontError`]), or plotters failed
//! ([`PlotError::Draw`]). The plots are a by-product: their callers print
//! the error and go on.

use plotters::drawing::DrawingAreaErrorKind;

/// No TrueType font for the plots' text.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum FontError {
    /// The first font file found is not a font plotters reads (it gives no
    /// reason).
    #[error("{path} is not a usable TrueType font")]
    Unusable { path: &'static str },
    /// None of the files looked for is there.
    #[error("no TrueType font found for the plots (looked for {}); install fonts-dejavu-core", .looked.join(", "))]
    NotFound { looked: &'static [&'static str] },
}

/// Why a plot was not drawn.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    #[error(transparent)]
    Font(#[from] FontError),
    /// plotters' error (the drawing area's or its backend's: the PNG not
    /// written), as it is: any backend's, so that [`super::draw_legend`]
    /// takes every chart.
    #[error(transparent)]
    Draw(Box<dyn std::error::Error + Send + Sync>),
}

impl<E: std::error::Error + Send + Sync + 'static> From<DrawingAreaErrorKind<E>> for PlotError {
    fn from(e: DrawingAreaErrorKind<E>) -> Self {
        PlotError::Draw(Box::new(e))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The words of the Strings these replaced.
    #[test]
    fn the_messages_are_the_strings_they_replaced() {
        let f = FontError::Unusable { path: "/usr/share/fonts/TTF/DejaVuSans.ttf" };
        assert_eq!(f.to_string(), "/usr/share/fonts/TTF/DejaVuSans.ttf is not a usable TrueType font");
        let f = FontError::NotFound { looked: super::super::FONTS };
        assert_eq!(
            PlotError::from(f).to_string(),
            "no TrueType font found for the plots (looked for /usr/share/fonts/truetype/dejavu/DejaVuSans.ttf, \
             /usr/share/fonts/TTF/DejaVuSans.ttf, /usr/share/fonts/dejavu/DejaVuSans.ttf); install fonts-dejavu-core"
        );
        let e = PlotError::from(DrawingAreaErrorKind::<std::io::Error>::LayoutError);
        assert_eq!(e.to_string(), "Bad layout");
    }
}
