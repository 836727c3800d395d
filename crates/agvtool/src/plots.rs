//! What every PNG report of the CLI shares (`validate --report`,
//! `analyze --plot`): one legend style and one way to name a failed plot.

use agv_plot::PlotError;

/// The legend every chart of the report draws (one style).
macro_rules! legend {
    ($chart:expr, $position:expr, $err:expr) => {
        $chart
            .configure_series_labels()
            .position($position)
            .label_font((SANS, 13))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(&$err)?
    };
}

pub(crate) use legend;

/// The error of a failed chart, naming its file.
pub(crate) fn plot(file: &str) -> impl Fn(PlotError) -> anyhow::Error + '_ {
    move |e| anyhow::anyhow!("{file}: plotting failed: {e}")
}
