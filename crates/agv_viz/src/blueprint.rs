//! The viewer layout (Rerun blueprint API of the 0.36 Rust SDK): the map
//! large on the left, the control time series stacked beside it, and the
//! sonar panels and the event log along the bottom.
//!
//! ```text
//! ┌──────────────────────────┬──────────────┐
//! │                          │ lateral y    │
//! │      map (top-down)      │ heading θ'   │
//! │                          │ curvature κ  │
//! │                          │ speed V      │
//! │                          │ est. − truth │
//! ├────────────┬─────────────┼──────────────┤
//! │ ranges     │ gradient b1 │ events       │
//! │            │ + in_notch  │ (text log)   │
//! └────────────┴─────────────┴──────────────┘
//! ```

use rerun::blueprint::{
    Blueprint, Horizontal, Spatial2DView, TextLogView, TimeSeriesView, Vertical,
};

use crate::paths;

/// The layout every recording of this crate is sent with.
pub fn layout() -> Blueprint {
    let map = Spatial2DView::new("Map").with_origin(paths::MAP);
    let series = |name: &str, origin: &str| TimeSeriesView::new(name).with_origin(origin);
    let control = Vertical::new([
        series("Lateral position y [m]", paths::LATERAL).into(),
        series("Relative heading θ' [deg]", paths::HEADING).into(),
        series("Curvature κ [1/m]", paths::CURVATURE).into(),
        series("Speed V [m/s]", paths::SPEED).into(),
        series("Estimate − truth", paths::ERROR).into(),
    ]);
    let top = Horizontal::new([map.into(), control.into()]).with_column_shares([3.0, 2.0]);
    let sonar_notch = TimeSeriesView::new("Gradient b1 and in_notch")
        .with_origin(paths::SERIES)
        .with_contents([format!("+ /{}/**", paths::GRADIENT), format!("+ /{}/**", paths::NOTCH)]);
    let bottom = Horizontal::new([
        series("Ranges [m]: raw, fitted line ends", paths::RANGE).into(),
        sonar_notch.into(),
        TextLogView::new("Events").with_origin(paths::EVENTS).into(),
    ])
    .with_column_shares([2.0, 2.0, 1.0]);
    Blueprint::new(Vertical::new([top.into(), bottom.into()]).with_row_shares([3.0, 1.5]))
        .with_auto_views(false)
}
