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
/// Estimate minus truth (simulator logs): x and y, and heading.
pub const ERROR: &str = "series/error";
pub const ERROR_XY: &str = "series/error/xy";
pub const ERROR_DX: &str = "series/error/xy/dx";
pub const ERROR_DY: &str = "series/error/xy/dy";
pub const ERROR_HEADING: &str = "series/error/heading";
pub const ERROR_DHEADING: &str = "series/error/heading/dheading_deg";

/// The odometric factors estimated on line (`adaptation.enabled`).
pub const ADAPTATION: &str = "series/adaptation";
pub const ADAPTED_DIAMETER_RATIO: &str = "series/adaptation/diameter_ratio";
pub const ADAPTED_WHEELBASE_SCALE: &str = "series/adaptation/wheelbase_scale";

pub const EVENTS: &str = "events";
pub const SUMMARY: &str = "summary";

/// The entity paths of one run of a recording: the constants above for
/// the baseline, and for a variant of an A/B replay (`replay --variant`)
/// the same paths with the variant's name inserted before their last
/// component (`series/lateral/estimate` → `series/lateral/a2/estimate`,
/// `map/estimate/track` → `map/estimate/a2/track`, `events` →
/// `events/a2`), so that every view, whose origin is a parent, shows the
/// baseline and the variants together on the same timelines.
///
/// Invariant (tested): the baseline's paths are the constants; a variant's
/// paths are distinct from the baseline's and from every other variant's.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EntityPaths {
    /// The variant's name, `None` for the baseline.
    pub variant: Option<String>,
    pub map: String,
    pub boards: String,
    pub notches: String,
    pub demand_path: String,
    pub estimate_outline: String,
    pub estimate_heading: String,
    pub estimate_heading_band: String,
    pub estimate_band: String,
    pub estimate_track: String,
    pub truth_outline: String,
    pub truth_heading: String,
    pub truth_track: String,
    pub sensor_rays: String,
    pub line_ends: String,
    pub correction: String,
    pub corrections: String,
    pub series: String,
    pub lateral: String,
    pub lateral_y: String,
    pub lateral_measured: String,
    pub lateral_band: String,
    pub heading: String,
    pub heading_rel: String,
    pub heading_measured: String,
    pub curvature: String,
    pub kappa_segment: String,
    pub kappa_local: String,
    pub kappa_demand: String,
    pub kappa_applied: String,
    pub speed: String,
    pub speed_demand: String,
    pub speed_base: String,
    pub range: String,
    pub gradient: String,
    pub notch: String,
    pub error: String,
    pub error_xy: String,
    pub error_dx: String,
    pub error_dy: String,
    pub error_heading: String,
    pub error_dheading: String,
    pub adaptation: String,
    pub adapted_diameter_ratio: String,
    pub adapted_wheelbase_scale: String,
    pub events: String,
    pub summary: String,
}

impl EntityPaths {
    pub fn baseline() -> Self {
        Self::new(None)
    }

    pub fn new(variant: Option<&str>) -> Self {
        let at = |path: &str| variant_path(path, variant);
        Self {
            variant: variant.map(str::to_string),
            map: at(MAP),
            boards: at(BOARDS),
            notches: at(NOTCHES),
            demand_path: at(DEMAND_PATH),
            estimate_outline: at(ESTIMATE_OUTLINE),
            estimate_heading: at(ESTIMATE_HEADING),
            estimate_heading_band: at(ESTIMATE_HEADING_BAND),
            estimate_band: at(ESTIMATE_BAND),
            estimate_track: at(ESTIMATE_TRACK),
            truth_outline: at(TRUTH_OUTLINE),
            truth_heading: at(TRUTH_HEADING),
            truth_track: at(TRUTH_TRACK),
            sensor_rays: at(SENSOR_RAYS),
            line_ends: at(LINE_ENDS),
            correction: at(CORRECTION),
            corrections: at(CORRECTIONS),
            series: at(SERIES),
            lateral: at(LATERAL),
            lateral_y: at(LATERAL_Y),
            lateral_measured: at(LATERAL_MEASURED),
            lateral_band: at(LATERAL_BAND),
            heading: at(HEADING),
            heading_rel: at(HEADING_REL),
            heading_measured: at(HEADING_MEASURED),
            curvature: at(CURVATURE),
            kappa_segment: at(KAPPA_SEGMENT),
            kappa_local: at(KAPPA_LOCAL),
            kappa_demand: at(KAPPA_DEMAND),
            kappa_applied: at(KAPPA_APPLIED),
            speed: at(SPEED),
            speed_demand: at(SPEED_DEMAND),
            speed_base: at(SPEED_BASE),
            range: at(RANGE),
            gradient: at(GRADIENT),
            notch: at(NOTCH),
            error: at(ERROR),
            error_xy: at(ERROR_XY),
            error_dx: at(ERROR_DX),
            error_dy: at(ERROR_DY),
            error_heading: at(ERROR_HEADING),
            error_dheading: at(ERROR_DHEADING),
            adaptation: at(ADAPTATION),
            adapted_diameter_ratio: at(ADAPTED_DIAMETER_RATIO),
            adapted_wheelbase_scale: at(ADAPTED_WHEELBASE_SCALE),
            events: at(EVENTS),
            summary: at(SUMMARY),
        }
    }

    /// [`SensorPaths`] of this run.
    pub fn sensor(&self, sensor: SensorId) -> SensorPaths {
        let base = SensorPaths::new(sensor);
        let at = |path: &str| variant_path(path, self.variant.as_deref());
        SensorPaths {
            raw: at(&base.raw),
            fit: at(&base.fit),
            compensated: at(&base.compensated),
            gradient: at(&base.gradient),
            in_notch: at(&base.in_notch),
        }
    }
}

/// `path` with `variant` inserted before its last component (the path
/// itself when there is no variant or a single component: `events` →
/// `events/<variant>`).
pub fn variant_path(path: &str, variant: Option<&str>) -> String {
    match (variant, path.rsplit_once('/')) {
        (None, _) => path.to_string(),
        (Some(v), Some((parent, leaf))) => format!("{parent}/{v}/{leaf}"),
        (Some(v), None) => format!("{path}/{v}"),
    }
}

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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn variant_paths_are_distinct_and_the_baseline_is_the_constants() {
        let b = EntityPaths::baseline();
        assert_eq!(b.lateral_y, LATERAL_Y);
        assert_eq!(b.events, EVENTS);
        let a = EntityPaths::new(Some("a2"));
        assert_eq!(a.lateral_y, "series/lateral/a2/estimate");
        assert_eq!(a.estimate_track, "map/estimate/a2/track");
        assert_eq!(a.events, "events/a2");
        assert_eq!(a.sensor(SensorId::RearLeft).raw, "series/range/rear_left/a2/raw");
        let c = EntityPaths::new(Some("c"));
        for (x, y, z) in
            [(&b.lateral_y, &a.lateral_y, &c.lateral_y), (&b.error_dx, &a.error_dx, &c.error_dx)]
        {
            assert!(x != y && y != z && x != z);
        }
        // Under the same parent, so the baseline's views show the variant.
        assert!(a.error_dx.starts_with(ERROR_XY) && a.kappa_applied.starts_with(CURVATURE));
    }
}
