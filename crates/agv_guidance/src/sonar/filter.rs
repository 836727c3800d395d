//! Recursive range filter with spike rejection (thesis §8.2, §8.3, figure 8.3).
//!
//! Each sensor's readings pass through the first-order filter
//! `y_i = (1 − α) y_{i−1} + α γ_i` (eq. 8.1, α = 0.2). A reading is
//! *suspect* when `|γ_i − y_{i−1}| > 3 cm` (§8.3). The next reading
//! `γ_{i+1}` decides, with `d = γ_i − y_{i−1}` and the fraction
//! `p = (γ_{i+1} − y_{i−1}) / d` of the way from `y_{i−1}` to `γ_i`:
//!
//! * `p ≥ 2/3` — `γ_{i+1}` is near `γ_i`: a genuine level change (e.g. the
//!   first reading off a notch face), the normal α is used;
//! * `p ≤ 1/3` — `γ_{i+1}` is near `y_{i−1}`: a singular spike, α = 0 and
//!   the reading is filtered out;
//! * `1/3 < p < 2/3` — "caution is adopted by setting the filter constant
//!   between 0.0 and the value chosen for normal filtering". The thesis
//!   gives no formula; *choice*: α' = α (3p − 1), linear across the middle
//!   third, so α' is continuous in `p` and equals α/2 in the middle.
//!
//! **Delay.** The decision needs `γ_{i+1}`. The thesis looks inside the
//! batch of the last control interval; a suspect *last* reading of a batch
//! has no successor there. *Choice*: such a reading is held back and
//! decided when the next batch arrives, so it reaches the regression one
//! control interval late (a one-sample delay of 10 ms in data time). All
//! other readings are filtered immediately.
//!
//! The first reading after construction or [`SpikeFilter::reset`]
//! initialises the filter (`y_0 = γ_0`). Non-finite readings are skipped
//! (the caller reports them). Invariant: the state is always finite.
//!
//! **Variants** (`sonar.filter`, for `agvtool validate`): [`RangeFilter`]
//! runs the thesis' filter above (default), a causal running median of
//! the last w readings (Tukey's running median, the core of the Hampel
//! filter: a reading more than `spike_threshold_m` from the median of its
//! window is reported as a spike; the output is the median), or nothing.

use agv_types::config::{RangeFilterKind, SonarConfig};
use serde::{Deserialize, Serialize};

/// How the filter treated one reading.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FilterVerdict {
    /// First reading: the filter was initialised with it.
    Initial,
    /// Not suspect: normal α.
    Normal,
    /// Suspect, confirmed by the next reading: normal α (new level).
    LevelChange,
    /// Suspect, next reading in the middle third: reduced α.
    Cautious,
    /// Suspect, next reading back near the filtered value: α = 0.
    Spike,
}

/// One filtered reading.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FilteredReading {
    /// Local x of the reading (input, passed through).
    pub x_m: f64,
    /// Unfiltered range γ_i.
    pub raw_m: f64,
    /// Filtered range y_i.
    pub filtered_m: f64,
    /// The filter constant used for this reading.
    pub alpha: f64,
    pub verdict: FilterVerdict,
}

/// The adjusted filter constant and verdict for a suspect reading
/// (figure 8.3): `prev_filtered_m` = y_{i−1}, `suspect_m` = γ_i,
/// `next_m` = γ_{i+1}.
pub fn suspect_alpha(
    alpha: f64,
    prev_filtered_m: f64,
    suspect_m: f64,
    next_m: f64,
) -> (f64, FilterVerdict) {
    let d = suspect_m - prev_filtered_m;
    if d == 0.0 {
        return (alpha, FilterVerdict::Normal);
    }
    let p = (next_m - prev_filtered_m) / d;
    if p >= 2.0 / 3.0 {
        (alpha, FilterVerdict::LevelChange)
    } else if p <= 1.0 / 3.0 {
        (0.0, FilterVerdict::Spike)
    } else {
        (alpha * (3.0 * p - 1.0), FilterVerdict::Cautious)
    }
}

/// The per-sensor filter state.
#[derive(Debug, Clone, PartialEq)]
pub struct SpikeFilter {
    alpha: f64,
    spike_threshold_m: f64,
    filtered_m: Option<f64>,
    /// A suspect last reading `(x, γ)` waiting for its successor.
    held: Option<(f64, f64)>,
}

impl SpikeFilter {
    /// `alpha` in (0, 1], `spike_threshold_m` > 0 (validated by
    /// [`SonarConfig`]; out-of-range values are clamped to stay finite).
    pub fn new(alpha: f64, spike_threshold_m: f64) -> Self {
        let alpha = if alpha.is_finite() { alpha.clamp(0.0, 1.0) } else { 0.2 };
        let spike_threshold_m = if spike_threshold_m.is_finite() && spike_threshold_m > 0.0 {
            spike_threshold_m
        } else {
            0.03
        };
        Self { alpha, spike_threshold_m, filtered_m: None, held: None }
    }

    pub fn from_config(cfg: &SonarConfig) -> Self {
        Self::new(cfg.filter_alpha, cfg.spike_threshold_m)
    }

    /// Forget the state (e.g. a new board, a gap in the data).
    pub fn reset(&mut self) {
        self.filtered_m = None;
        self.held = None;
    }

    /// The current filtered value y_{i}, if initialised.
    pub fn filtered_m(&self) -> Option<f64> {
        self.filtered_m
    }

    /// True when a suspect reading is held for the next batch.
    pub fn has_held_reading(&self) -> bool {
        self.held.is_some()
    }

    /// Filter one control interval's readings `(x_m, range_m)` in time
    /// order. Returns one [`FilteredReading`] per decided reading: the
    /// reading held from the previous batch first, then this batch's,
    /// except a suspect last reading, which is held.
    pub fn filter_batch(&mut self, batch: &[(f64, f64)]) -> Vec<FilteredReading> {
        let mut queue: Vec<(f64, f64)> = Vec::with_capacity(batch.len() + 1);
        queue.extend(self.held.take());
        queue.extend(batch.iter().copied().filter(|(x, r)| x.is_finite() && r.is_finite()));
        let mut out = Vec::with_capacity(queue.len());
        for (i, &(x_m, raw_m)) in queue.iter().enumerate() {
            let Some(prev) = self.filtered_m else {
                self.filtered_m = Some(raw_m);
                out.push(FilteredReading {
                    x_m,
                    raw_m,
                    filtered_m: raw_m,
                    alpha: 1.0,
                    verdict: FilterVerdict::Initial,
                });
                continue;
            };
            let (alpha, verdict) = if (raw_m - prev).abs() <= self.spike_threshold_m {
                (self.alpha, FilterVerdict::Normal)
            } else {
                match queue.get(i + 1) {
                    Some(&(_, next_m)) => suspect_alpha(self.alpha, prev, raw_m, next_m),
                    None => {
                        self.held = Some((x_m, raw_m));
                        break;
                    }
                }
            };
            let y = (1.0 - alpha) * prev + alpha * raw_m; // eq. 8.1
            self.filtered_m = Some(y);
            out.push(FilteredReading { x_m, raw_m, filtered_m: y, alpha, verdict });
        }
        out
    }
}

/// A causal running median of the last `window` readings.
#[derive(Debug, Clone, PartialEq)]
pub struct MedianFilter {
    window: usize,
    spike_threshold_m: f64,
    recent_m: Vec<f64>,
}

impl MedianFilter {
    pub fn new(window: usize, spike_threshold_m: f64) -> Self {
        Self { window: window.max(1), spike_threshold_m, recent_m: Vec::new() }
    }

    fn push(&mut self, x_m: f64, raw_m: f64) -> FilteredReading {
        self.recent_m.push(raw_m);
        if self.recent_m.len() > self.window {
            self.recent_m.remove(0);
        }
        let mut sorted = self.recent_m.clone();
        sorted.sort_by(f64::total_cmp);
        let m = sorted.len() / 2;
        let median =
            if sorted.len() % 2 == 1 { sorted[m] } else { 0.5 * (sorted[m - 1] + sorted[m]) };
        let verdict = if self.recent_m.len() == 1 {
            FilterVerdict::Initial
        } else if (raw_m - median).abs() > self.spike_threshold_m {
            FilterVerdict::Spike
        } else {
            FilterVerdict::Normal
        };
        FilteredReading { x_m, raw_m, filtered_m: median, alpha: f64::NAN, verdict }
    }
}

/// The range filter a sensor track runs (`sonar.filter`).
#[derive(Debug, Clone, PartialEq)]
pub enum RangeFilter {
    /// The thesis' recursive filter with the spike rule (§8.2, §8.3).
    Recursive(SpikeFilter),
    /// A causal running median.
    Median(MedianFilter),
    /// No filtering.
    None,
}

impl RangeFilter {
    pub fn from_config(cfg: &SonarConfig) -> Self {
        match cfg.filter {
            RangeFilterKind::Recursive => RangeFilter::Recursive(SpikeFilter::from_config(cfg)),
            RangeFilterKind::Median => {
                RangeFilter::Median(MedianFilter::new(cfg.median_window, cfg.spike_threshold_m))
            }
            RangeFilterKind::None => RangeFilter::None,
        }
    }

    /// Forget the state.
    pub fn reset(&mut self) {
        match self {
            RangeFilter::Recursive(f) => f.reset(),
            RangeFilter::Median(m) => m.recent_m.clear(),
            RangeFilter::None => {}
        }
    }

    /// True when a suspect reading is held for the next batch (the
    /// recursive filter only).
    pub fn has_held_reading(&self) -> bool {
        matches!(self, RangeFilter::Recursive(f) if f.has_held_reading())
    }

    /// Filter one interval's readings `(x_m, range_m)` in time order (see
    /// [`SpikeFilter::filter_batch`]); non-finite readings are skipped.
    pub fn filter_batch(&mut self, batch: &[(f64, f64)]) -> Vec<FilteredReading> {
        let finite = batch.iter().copied().filter(|(x, r)| x.is_finite() && r.is_finite());
        match self {
            RangeFilter::Recursive(f) => f.filter_batch(batch),
            RangeFilter::Median(m) => finite.map(|(x, r)| m.push(x, r)).collect(),
            RangeFilter::None => finite
                .map(|(x_m, raw_m)| FilteredReading {
                    x_m,
                    raw_m,
                    filtered_m: raw_m,
                    alpha: 1.0,
                    verdict: FilterVerdict::Normal,
                })
                .collect(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thirds_of_figure_8_3() {
        // y_{i-1} = 0.50, suspect γ_i = 0.56 (d = 6 cm).
        assert_eq!(suspect_alpha(0.2, 0.5, 0.56, 0.559), (0.2, FilterVerdict::LevelChange));
        assert_eq!(suspect_alpha(0.2, 0.5, 0.56, 0.501), (0.0, FilterVerdict::Spike));
        let (a, v) = suspect_alpha(0.2, 0.5, 0.56, 0.53);
        assert_eq!(v, FilterVerdict::Cautious);
        assert!((a - 0.1).abs() < 1e-12);
        // Low suspect reading (figure 8.3b) is the mirror image.
        assert_eq!(suspect_alpha(0.2, 0.5, 0.44, 0.499).1, FilterVerdict::Spike);
        assert_eq!(suspect_alpha(0.2, 0.5, 0.44, 0.44).1, FilterVerdict::LevelChange);
        // Beyond γ_i, or on the far side of y_{i-1}.
        assert_eq!(suspect_alpha(0.2, 0.5, 0.44, 0.40).1, FilterVerdict::LevelChange);
        assert_eq!(suspect_alpha(0.2, 0.5, 0.44, 0.55).1, FilterVerdict::Spike);
    }

    #[test]
    fn the_running_median_removes_short_spike_runs_and_delays_steps() {
        let cfg = SonarConfig {
            filter: RangeFilterKind::Median,
            median_window: 5,
            ..SonarConfig::default()
        };
        let mut f = RangeFilter::from_config(&cfg);
        let xs = |ys: &[f64]| {
            ys.iter().enumerate().map(|(i, &y)| (i as f64 * 0.002, y)).collect::<Vec<_>>()
        };
        // Two consecutive spikes of +8 cm vanish.
        let out = f.filter_batch(&xs(&[0.5, 0.5, 0.5, 0.58, 0.58, 0.5, 0.5]));
        assert!(out.iter().all(|r| (r.filtered_m - 0.5).abs() < 1e-12), "{out:?}");
        assert_eq!(out[3].verdict, FilterVerdict::Spike);
        // A step of 4 cm shows after (w − 1)/2 = 2 readings.
        f.reset();
        let out = f.filter_batch(&xs(&[0.5, 0.5, 0.5, 0.5, 0.5, 0.46, 0.46, 0.46, 0.46]));
        let first_low = out.iter().position(|r| r.filtered_m < 0.48).unwrap();
        assert_eq!(first_low, 5 + 2);
        assert_eq!(RangeFilterKind::Median.delay_readings(0.2, 5), 2.0);
        assert_eq!(RangeFilterKind::Recursive.delay_readings(0.2, 5), 4.0);
        // No filter passes the readings through.
        let mut none =
            RangeFilter::from_config(&SonarConfig { filter: RangeFilterKind::None, ..cfg });
        let out = none.filter_batch(&xs(&[0.5, 0.7, f64::NAN, 0.5]));
        assert_eq!(out.iter().map(|r| r.filtered_m).collect::<Vec<_>>(), vec![0.5, 0.7, 0.5]);
    }

    #[test]
    fn suspect_last_reading_is_held_one_batch() {
        let mut f = SpikeFilter::new(0.2, 0.03);
        let out = f.filter_batch(&[(0.0, 0.5), (0.002, 0.5), (0.004, 0.6)]);
        assert_eq!(out.len(), 2);
        assert!(f.has_held_reading());
        let out = f.filter_batch(&[(0.006, 0.5)]);
        assert_eq!(out.len(), 2);
        assert_eq!(out[0].verdict, FilterVerdict::Spike);
        assert_eq!(out[0].x_m, 0.004);
        assert_eq!(out[0].filtered_m, 0.5);
    }

    #[test]
    fn non_finite_readings_are_skipped() {
        let mut f = SpikeFilter::new(0.2, 0.03);
        let out = f.filter_batch(&[(0.0, f64::NAN), (0.002, 0.5), (f64::INFINITY, 0.5)]);
        assert_eq!(out.len(), 1);
        assert_eq!(f.filtered_m(), Some(0.5));
    }
}
