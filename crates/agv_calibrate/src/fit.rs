//! Per-cell fits of the characterisation (thesis §4.6.3–§4.6.5, §8.2).
//!
//! For each (distance, angle) cell, from the readings of its segments
//! ([`crate::frame`]):
//!
//! * **Spikes** — readings more than 5 robust σ from the cell's median
//!   offset (the singular spurious readings of §8.3) are counted and left
//!   out of every statistic below.
//! * **Raw** mean and σ of `offset = measured − true` (the raw readings
//!   γ_i). For a static test the true distance is the set-point, so this
//!   is the spread of the raw range.
//! * **Filtered** — each segment is passed through eq. 4.5
//!   (`y_i = (1 − α) y_{i−1} + α γ_i`, α = 0.2) started at `y_0 = γ_0`;
//!   the first `burn_in` outputs (default 25 = 5/α, where the start value
//!   still weighs (1 − α)²⁵ = 0.4 %) are dropped. The tables 4.1 / 4.2 are
//!   of filtered ranges (§4.6.3), so the cell's **mean range** is the true
//!   distance of the node + the mean filtered offset and its **σ** is the
//!   filtered σ. The filtered/raw σ ratio is reported beside both
//!   predictions: `√(α/(2 − α)) = 0.333` for white noise and the thesis'
//!   `α/(1 − α) = 0.25` (eq. 8.2, "a factor of four", §4.6.3).
//! * **Confidence interval** on the mean (offset): filtered readings are
//!   strongly autocorrelated (τ = (2 − α)/α = 9 for white input), so the
//!   interval is computed from the raw readings with the effective sample
//!   size `n / τ`, τ the integrated autocorrelation time of each segment
//!   (Geyer's initial positive sequence), floored at 1 (never claim more
//!   than independent readings): `mean ± t(n_eff − 1) s_raw / √n_eff`.
//! * **Visibility** — accepted echoes / transmits. A cell with fewer than
//!   `min_readings` usable readings is *missing* (the thesis' `-`): its
//!   counts are reported, its values are not guessed.
//! * **Normality** (§4.6.5, figure 4.8) — per static segment, a chi-square
//!   test against a normal time of flight counted by the 0.8 MHz timer
//!   ([`crate::stats::quantised_normal_chi_square`]); per cell and pooled,
//!   the tests add. Skewness and excess kurtosis of the raw residuals,
//!   per cell and pooled over the standardised residuals.
//!
//! Invariant: a present cell has finite mean, σ and interval.

use statrs::distribution::{ContinuousCDF, StudentsT};

use crate::frame::{self, SampleTable, columns as c};
use crate::grid::Grid;
use crate::input::SampleSource;
use crate::stats::{self, ChiSquare};

/// Settings of the fit.
#[derive(Debug, Clone, PartialEq)]
pub struct FitOptions {
    /// Filter constant α of eq. 4.5 (0.2).
    pub alpha: f64,
    /// Filtered outputs dropped at the start of each segment.
    pub burn_in: usize,
    /// Usable readings a cell needs to be present.
    pub min_readings: usize,
    /// Spike threshold in robust standard deviations.
    pub spike_sigmas: f64,
    /// Two-sided confidence of the interval on the mean.
    pub confidence: f64,
    /// Readings a static segment needs for its normality test.
    pub normality_min_readings: usize,
    /// Pass samples nearer a notch edge or board end are not used (m).
    pub min_clearance_m: f64,
}

impl Default for FitOptions {
    fn default() -> Self {
        Self {
            alpha: 0.2,
            burn_in: 25,
            min_readings: 100,
            spike_sigmas: 5.0,
            confidence: 0.95,
            normality_min_readings: 200,
            min_clearance_m: 0.15,
        }
    }
}

/// Normality of a set of readings.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Normality {
    pub chi_square: Option<ChiSquare>,
    pub p_value: Option<f64>,
    pub skewness: Option<f64>,
    pub excess_kurtosis: Option<f64>,
    /// Readings the moments are computed over.
    pub readings: usize,
}

/// The fit of one cell.
#[derive(Debug, Clone, PartialEq)]
pub struct CellFit {
    pub source: SampleSource,
    pub row: usize,
    pub column: usize,
    /// The node (m, rad).
    pub distance_m: f64,
    pub angle_rad: f64,
    pub segments: usize,
    pub transmits: usize,
    pub echoes: usize,
    /// echoes / transmits.
    pub visibility: f64,
    /// Echoes flagged as spikes and left out.
    pub spikes: usize,
    /// Echoes used.
    pub readings: usize,
    /// Enough readings: the cell is in the tables.
    pub present: bool,
    /// Mean true distance of the readings (m), within the snap tolerance
    /// of the node.
    pub mean_true_distance_m: f64,
    /// Mean offsets, measured − true (m).
    pub offset_raw_m: Option<f64>,
    pub offset_filtered_m: Option<f64>,
    pub std_raw_m: Option<f64>,
    pub std_filtered_m: Option<f64>,
    /// Integrated autocorrelation time of the raw readings (mean over
    /// segments, weighted by length).
    pub autocorrelation_time: Option<f64>,
    pub effective_readings: Option<f64>,
    /// Half-width of the confidence interval on the mean offset (m).
    pub ci_half_width_m: Option<f64>,
    pub normality: Normality,
}

impl CellFit {
    /// Mean filtered range at the node (the table 4.1 value, m).
    pub fn mean_range_m(&self) -> Option<f64> {
        Some(self.distance_m + self.offset_filtered_m?).filter(|_| self.present)
    }

    /// σ of the filtered range (the table 4.2 value, m).
    pub fn table_std_m(&self) -> Option<f64> {
        self.std_filtered_m.filter(|_| self.present)
    }

    /// σ_filtered / σ_raw.
    pub fn filter_ratio(&self) -> Option<f64> {
        Some(self.std_filtered_m? / self.std_raw_m?).filter(|r| r.is_finite())
    }
}

/// All cell fits and the pooled normality.
#[derive(Debug, Clone, PartialEq)]
pub struct CellFits {
    /// Sorted by (source, row, column).
    pub cells: Vec<CellFit>,
    /// Pooled over every static segment tested.
    pub pooled: Normality,
    /// Standardised raw residuals of those segments (for figure 4.8).
    pub pooled_z: Vec<f64>,
    /// Transmits that snapped to no node (or were too near a feature).
    pub off_grid_transmits: usize,
}

/// Why fitting failed (only the data-frame machinery can fail).
#[derive(Debug, thiserror::Error)]
pub enum FitError {
    #[error("sample table: {0}")]
    Frame(#[from] polars::prelude::PolarsError),
}

fn idx(v: i64) -> usize {
    usize::try_from(v).unwrap_or(0)
}

/// Fit every cell of `table`.
pub fn fit_cells(
    table: &SampleTable,
    grid: &Grid,
    options: &FitOptions,
) -> Result<CellFits, FitError> {
    let sorted = &table.sorted;
    let source = frame::ints(sorted, c::SOURCE)?;
    let row = frame::ints(sorted, c::ROW)?;
    let col = frame::ints(sorted, c::COL)?;
    let segment = frame::ints(sorted, c::SEGMENT)?;
    let offset = frame::f64s(sorted, c::OFFSET)?;
    let ticks = frame::f64s(sorted, c::TICKS)?;
    let truth = frame::f64s(sorted, c::TRUE_DISTANCE)?;

    let counts = &table.counts;
    let (c_source, c_row, c_col) = (
        frame::ints(counts, c::SOURCE)?,
        frame::ints(counts, c::ROW)?,
        frame::ints(counts, c::COL)?,
    );
    let (c_tx, c_echo, c_seg) = (
        frame::ints(counts, "transmits")?,
        frame::ints(counts, "echoes")?,
        frame::ints(counts, "segments")?,
    );

    let mut cells = Vec::with_capacity(c_source.len());
    let mut pooled_tests = Vec::new();
    let mut pooled_z = Vec::new();
    let mut start = 0;
    for k in 0..c_source.len() {
        let key = (c_source[k], c_row[k], c_col[k]);
        let mut end = start;
        while end < source.len() && (source[end], row[end], col[end]) == key {
            end += 1;
        }
        let (r, q) = (idx(key.1), idx(key.2));
        let mut cell = CellFit {
            source: frame::source_of(u8::try_from(key.0).unwrap_or(1)),
            row: r,
            column: q,
            distance_m: grid.distances_m.get(r).copied().unwrap_or(f64::NAN),
            angle_rad: grid.angles_rad.get(q).copied().unwrap_or(f64::NAN),
            segments: idx(c_seg[k]),
            transmits: idx(c_tx[k]),
            echoes: idx(c_echo[k]),
            visibility: if c_tx[k] > 0 { c_echo[k] as f64 / c_tx[k] as f64 } else { 0.0 },
            spikes: 0,
            readings: 0,
            present: false,
            mean_true_distance_m: f64::NAN,
            offset_raw_m: None,
            offset_filtered_m: None,
            std_raw_m: None,
            std_filtered_m: None,
            autocorrelation_time: None,
            effective_readings: None,
            ci_half_width_m: None,
            normality: Normality::default(),
        };
        let range = start..end;
        start = end;
        let (Some(offsets), Some(seg_ids), Some(cell_ticks), Some(cell_truth)) = (
            offset.get(range.clone()),
            segment.get(range.clone()),
            ticks.get(range.clone()),
            truth.get(range),
        ) else {
            cells.push(cell);
            continue;
        };
        let spikes = stats::spike_mask(offsets, options.spike_sigmas);
        cell.spikes = spikes.iter().filter(|s| **s).count();
        let keep = |i: usize| !spikes.get(i).copied().unwrap_or(true);
        let clean: Vec<f64> = (0..offsets.len()).filter(|&i| keep(i)).map(|i| offsets[i]).collect();
        cell.readings = clean.len();
        let clean_truth: Vec<f64> =
            (0..offsets.len()).filter(|&i| keep(i)).map(|i| cell_truth[i]).collect();
        cell.mean_true_distance_m =
            clean_truth.iter().sum::<f64>() / clean_truth.len().max(1) as f64;
        if clean.len() < options.min_readings.max(2) {
            cells.push(cell);
            continue;
        }
        let (raw_mean, raw_std) = stats::mean_std(&clean).unwrap_or((f64::NAN, f64::NAN));
        cell.offset_raw_m = Some(raw_mean);
        cell.std_raw_m = Some(raw_std);
        // Per segment: filter, autocorrelation, normality.
        let mut filtered = Vec::with_capacity(clean.len());
        let mut n_eff = 0.0;
        let mut tau_weighted = 0.0;
        let mut tests = Vec::new();
        let mut residuals = Vec::new();
        let mut s0 = 0;
        while s0 < offsets.len() {
            let mut s1 = s0;
            while s1 < offsets.len() && seg_ids[s1] == seg_ids[s0] {
                s1 += 1;
            }
            let seg: Vec<f64> = (s0..s1).filter(|&i| keep(i)).map(|i| offsets[i]).collect();
            let seg_ticks: Vec<f64> =
                (s0..s1).filter(|&i| keep(i)).map(|i| cell_ticks[i]).collect();
            s0 = s1;
            let y = stats::ewma(&seg, options.alpha);
            filtered.extend(y.iter().skip(options.burn_in));
            let n = seg.len() as f64;
            let tau = stats::autocorrelation_time(&seg, 1000).unwrap_or(1.0).max(1.0);
            n_eff += n / tau;
            tau_weighted += n * tau;
            if let Some((m, s)) = stats::mean_std(&seg)
                && s > 0.0
            {
                residuals.extend(seg.iter().map(|v| v - m));
                if cell.source == SampleSource::Static
                    && seg.len() >= options.normality_min_readings
                {
                    if let Some(t) = stats::quantised_normal_chi_square(&seg_ticks) {
                        tests.push(t);
                        pooled_tests.push(t);
                    }
                    pooled_z.extend(seg.iter().map(|v| (v - m) / s));
                }
            }
        }
        if let Some((fm, fs)) = stats::mean_std(&filtered) {
            cell.offset_filtered_m = Some(fm);
            cell.std_filtered_m = Some(fs);
        }
        cell.autocorrelation_time = Some(tau_weighted / clean.len() as f64);
        cell.effective_readings = Some(n_eff);
        if n_eff > 2.0
            && let Ok(t) = StudentsT::new(0.0, 1.0, n_eff - 1.0)
        {
            let q = t.inverse_cdf(0.5 + options.confidence / 2.0);
            cell.ci_half_width_m = Some(q * raw_std / n_eff.sqrt());
        }
        let chi = ChiSquare::combine(tests);
        let (skewness, excess_kurtosis) = stats::skew_kurtosis(&residuals).unzip();
        cell.normality = Normality {
            p_value: chi.and_then(|c| c.p_value()),
            chi_square: chi,
            skewness,
            excess_kurtosis,
            readings: residuals.len(),
        };
        cell.present = cell.offset_filtered_m.is_some()
            && cell.std_filtered_m.is_some()
            && cell.ci_half_width_m.is_some();
        cells.push(cell);
    }
    let chi = ChiSquare::combine(pooled_tests);
    let (skewness, excess_kurtosis) = stats::skew_kurtosis(&pooled_z).unzip();
    let pooled = Normality {
        p_value: chi.and_then(|c| c.p_value()),
        chi_square: chi,
        skewness,
        excess_kurtosis,
        readings: pooled_z.len(),
    };
    let off_grid_transmits = table.all.height().saturating_sub(c_tx.iter().map(|v| idx(*v)).sum());
    Ok(CellFits { cells, pooled, pooled_z, off_grid_transmits })
}
