//! Entity paths of a recording. Map entities live under [`MAP`] (global
//! frame, metres), time series under [`SERIES`], events under [`EVENTS`].

use agv_types::SensorId;

pub const MAP: &str = "map";
pub const BOARDS: &str = "map/boards";
pub const NOTCHES: &str = "map/boards/notch_centres";
pub const DEMAND_PATH: &str = "map/demand_path";
pub const ESTIMATE_OUTLINE: &str = "map/estimate/outline";
pub const ESTIMATE_HEADING: &str = "map/estimate/heading";
/// Heading error band: two arrows at θ_lo and θ_hi.
pub const ESTIMATE_HEADING_BAND: &str = "map/estimate/heading_band";
/// X/Y error-band rectangle (§4.4.2).
pub const ESTIMATE_BAND: &str = "map/estimate/band";
pub const ESTIMATE_TRACK: &str = "map/estimate/track";
pub const TRUTH_OUTLINE: &str = "map/truth/outline";
pub const TRUTH_HEADING: &str = "map/truth/heading";
pub const TRUTH_TRACK: &str = "map/truth/track";
/// Rays from the corner sensors to the last raw range of the interval.
pub const SENSOR_RAYS: &str = "map/sensors/rays";
/// Fitted line end points ŷ(x_last) (§8.5) out along the sensor rays.
pub const LINE_ENDS: &str = "map/sensors/line_ends";
/// The latest correction (temporal) and all of them (static, at `end`).
pub const CORRECTION: &str = "map/corrections/latest";
pub const CORRECTIONS: &str = "map/corrections/all";

pub const SERIES: &str = "series";
pub const LATERAL: &str = "series/lateral";
pub const LATERAL_Y: &str = "series/lateral/estimate";
pub const LATERAL_MEASURED: &str = "series/lateral/measured";
pub const LATERAL_BAND: &str = "series/lateral/band_half_width";
pub const HEADING: &str = "series/heading";
pub const HEADING_REL: &str = "series/heading/estimate";
pub const HEADING_MEASURED: &str = "series/heading/measured";
pub const CURVATURE: &str = "series/curvature";
pub const KAPPA_SEGMENT: &str = "series/curvature/segment";
pub const KAPPA_LOCAL: &str = "series/curvature/local_position";
pub const KAPPA_DEMAND: &str = "series/curvature/demand";
pub const KAPPA_APPLIED: &str = "series/curvature/applied";
pub const SPEED: &str = "series/speed";
pub const SPEED_DEMAND: &str = "series/speed/demand";
pub const SPEED_BASE: &str = "series/speed/base";
pub const RANGE: &str = "series/range";
pub const GRADIENT: &str = "series/gradient";
pub const NOTCH: &str = "series/in_notch";
/// Estimate minus truth (simulator logs).
pub const ERROR: &str = "series/error";
pub const ERROR_DX: &str = "series/error/dx";
pub const ERROR_DY: &str = "series/error/dy";
pub const ERROR_DHEADING: &str = "series/error/dheading_deg";

pub const EVENTS: &str = "events";
pub const SUMMARY: &str = "summary";

/// The four corner sensors, in a fixed order.
pub const CORNERS: [SensorId; 4] =
    [SensorId::RearLeft, SensorId::FrontLeft, SensorId::RearRight, SensorId::FrontRight];

/// Per-sensor series paths, built once.
#[derive(Debug, Clone)]
pub struct SensorPaths {
    /// Raw ranges γ_i at their echo stamps.
    pub raw: String,
    /// Fitted line ŷ at the interval's first and last reading.
    pub fit: String,
    /// Perpendicular distance after offset compensation (§8.8).
    pub compensated: String,
    pub gradient: String,
    pub in_notch: String,
}

impl SensorPaths {
    pub fn new(sensor: SensorId) -> Self {
        let n = sensor.name();
        Self {
            raw: format!("{RANGE}/{n}/raw"),
            fit: format!("{RANGE}/{n}/fit"),
            compensated: format!("{RANGE}/{n}/compensated"),
            gradient: format!("{GRADIENT}/{n}"),
            in_notch: format!("{NOTCH}/{n}"),
        }
    }
}
