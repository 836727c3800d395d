//! The notch gradient-change threshold table (thesis §8.6: "a threshold
//! value is set for changes in gradient between consecutive line
//! segments ... by using the measured perpendicular distance from a
//! correction board in an empirically defined table"; its "tolerances ...
//! were obtained by examining collected results after the vehicle had
//! moved at a variety of distances relative to a correction board").
//!
//! From board passes with truth, each corner sensor's readings are
//! processed as the core does — the spike filter of §8.2/§8.3
//! (`SpikeFilter`), one least-squares line per control interval with the
//! refit at the data maximum (§8.5, §8.6, `fit_interval`) — against the
//! true travel along the board. Each junction of two consecutive lines
//! gives a gradient change `|Δb| = |b1_{i−1} − b1_i|`, located at the last
//! reading of line i−1. By the truth, a junction is
//!
//! * an **edge** junction when within `edge_window_m` of a notch edge (per
//!   edge, the largest |Δb| there is what the detector must see), or
//! * **quiet** when at least `quiet_clearance_m` from every notch edge and
//!   board end (everything the detector must not fire on).
//!
//! Passes are grouped by their median true distance (to 1 cm). Per group
//! the threshold is the geometric mean of the largest quiet change and
//! the smallest per-edge change, which makes the two margins equal as
//! ratios; a group where they overlap is reported as not separable and
//! left out of the table.
//!
//! *Choice*: the table is indexed by the true perpendicular distance of
//! the pass; the core looks it up by the measured one, which differs by
//! the offset of table 4.1 (4–9 cm at 0°) — the threshold varies slowly
//! enough with distance for this to be immaterial.

use std::collections::BTreeMap;

use agv_guidance::sonar::filter::SpikeFilter;
use agv_guidance::sonar::regression::{FitLimits, fit_interval};
use agv_types::SensorId;

use crate::geometry;
use crate::input::{LogInput, SampleSource};
use crate::stats;

/// Settings of the threshold fit.
#[derive(Debug, Clone, PartialEq)]
pub struct NotchOptions {
    pub edge_window_m: f64,
    pub quiet_clearance_m: f64,
}

impl Default for NotchOptions {
    fn default() -> Self {
        Self { edge_window_m: 0.08, quiet_clearance_m: 0.20 }
    }
}

/// The gradient changes seen at one distance.
#[derive(Debug, Clone, PartialEq)]
pub struct ThresholdRow {
    /// Mean of the passes' median true distances (m).
    pub distance_m: f64,
    pub passes: usize,
    pub quiet_junctions: usize,
    pub quiet_max: f64,
    /// Edges seen, and the smallest of their largest changes.
    pub edges: usize,
    pub edge_min: f64,
    /// `√(quiet_max · edge_min)`; `None` when not separable.
    pub threshold: Option<f64>,
}

impl ThresholdRow {
    /// `threshold / quiet_max` and `edge_min / threshold` (equal by
    /// construction) and the absolute gaps below and above.
    pub fn margins(&self) -> Option<(f64, f64)> {
        let t = self.threshold?;
        Some((t - self.quiet_max, self.edge_min - t))
    }

    pub fn margin_ratio(&self) -> Option<f64> {
        Some(self.threshold? / self.quiet_max)
    }
}

#[derive(Default)]
struct Group {
    distances: Vec<f64>,
    quiet: Vec<f64>,
    edges: Vec<f64>,
}

/// Gradient changes of one sensor's pass: quiet changes and per-edge maxima.
fn pass_changes(
    input: &LogInput,
    sensor: SensorId,
    options: &NotchOptions,
) -> Option<(f64, Vec<f64>, Vec<f64>)> {
    let samples: Vec<_> = input.samples.iter().filter(|s| s.sensor == sensor).collect();
    let first = samples.first()?;
    let last = samples.last()?;
    let board = input.boards.boards.get(usize::try_from(first.board).ok()?)?;
    if samples.iter().any(|s| s.board != first.board) {
        return None;
    }
    let sign = if last.along_m >= first.along_m { 1.0 } else { -1.0 };
    let interval_ns = input.config.timing.control_interval_ns().max(1);
    let limits = FitLimits::from_config(&input.config.sonar);
    let mut filter = SpikeFilter::from_config(&input.config.sonar);
    let mut carried: Vec<(f64, f64)> = Vec::new();
    let mut lines = Vec::new();
    let mut k = 0;
    while k < samples.len() {
        let tick = samples[k].stamp_ns.div_ceil(interval_ns);
        let mut batch = Vec::new();
        while k < samples.len() && samples[k].stamp_ns.div_ceil(interval_ns) == tick {
            if let Some(r) = samples[k].range_m {
                batch.push((sign * samples[k].along_m, r));
            }
            k += 1;
        }
        let mut points = std::mem::take(&mut carried);
        points.extend(filter.filter_batch(&batch).into_iter().map(|f| (f.x_m, f.filtered_m)));
        match fit_interval(&points, &limits) {
            Ok(fit) => {
                carried = fit.carried.clone();
                lines.push((tick, fit.line));
            }
            Err(_) => carried.clear(),
        }
    }
    let edges = geometry::notch_edges_m(board);
    let mut quiet = Vec::new();
    let mut edge_max = vec![f64::NAN; edges.len()];
    for w in lines.windows(2) {
        let ((t0, a), (t1, b)) = (w[0], w[1]);
        if t1 != t0 + 1 {
            continue;
        }
        let change = (a.b1 - b.b1).abs();
        let along = sign * a.x_last_m;
        if geometry::clearance_m(board, along) >= options.quiet_clearance_m {
            quiet.push(change);
        }
        for (e, m) in edges.iter().zip(edge_max.iter_mut()) {
            if (along - e).abs() <= options.edge_window_m && (m.is_nan() || change > *m) {
                *m = change;
            }
        }
    }
    let distances: Vec<f64> = samples.iter().map(|s| s.true_distance_m).collect();
    Some((
        stats::median(&distances)?,
        quiet,
        edge_max.into_iter().filter(|m| m.is_finite()).collect(),
    ))
}

/// Fit the threshold table from the board passes among `inputs`.
pub fn fit_thresholds(inputs: &[LogInput], options: &NotchOptions) -> Vec<ThresholdRow> {
    let mut groups: BTreeMap<i64, Group> = BTreeMap::new();
    for input in inputs.iter().filter(|i| i.source == SampleSource::Pass) {
        for sensor in SensorId::ALL {
            let Some((d, quiet, edges)) = pass_changes(input, sensor, options) else { continue };
            let g = groups.entry((d * 100.0).round() as i64).or_default();
            g.distances.push(d);
            g.quiet.extend(quiet);
            g.edges.extend(edges);
        }
    }
    groups
        .into_values()
        .filter(|g| !g.quiet.is_empty() && !g.edges.is_empty())
        .map(|g| {
            let quiet_max = g.quiet.iter().copied().fold(0.0, f64::max);
            let edge_min = g.edges.iter().copied().fold(f64::INFINITY, f64::min);
            ThresholdRow {
                distance_m: g.distances.iter().sum::<f64>() / g.distances.len() as f64,
                passes: g.distances.len(),
                quiet_junctions: g.quiet.len(),
                quiet_max,
                edges: g.edges.len(),
                edge_min,
                threshold: (quiet_max < edge_min && quiet_max > 0.0)
                    .then(|| (quiet_max * edge_min).sqrt()),
            }
        })
        .collect()
}

/// The table as `gradient_threshold.csv` (the format
/// `GradientThresholdTable::from_csv_str` loads), separable rows only.
pub fn thresholds_csv(rows: &[ThresholdRow]) -> String {
    let mut out = String::from(
        "# Gradient-change threshold |b1(i-1) - b1(i)| (dimensionless, m/m) for notch\n# edges vs perpendicular distance (thesis 8.6), fitted by agvtool calibrate.\ndistance_m,threshold\n",
    );
    for r in rows {
        if let Some(t) = r.threshold {
            out.push_str(&format!("{:.3},{:.4}\n", r.distance_m, t));
        }
    }
    out
}
