//! Least-squares lines per sensor per control interval (thesis §6.12, §8.5,
//! §8.6, figures 6.7, 6.8, 8.7, 8.8).
//!
//! [`fit_line`] fits `ŷ = b0 + b1 x` (eqs. 8.13–8.15) and returns the sums
//! the confidence intervals of §8.9 need (n, Σx, Σx², x̄, S_xx, residual sum
//! of squares, end point ŷ_kn). The thesis subtracts the data minima before
//! summing to protect its integer arithmetic (§6.12); in f64 we centre on
//! the means instead, which is the same algebra and better conditioned.
//!
//! [`fit_interval`] is the per-interval procedure of *datproc*:
//! 1. the guard `2 < n < 20` (§6.12: overflow / divide by zero);
//! 2. a fit; if `max |residual| > 1 cm` the line is a *bad fit* (§8.6);
//! 3. a bad fit is refitted **once** (§6.12: one level of recursion), split
//!    at the data maximum `y_k,max` (§8.6: notch edges are local maxima):
//!    the line is refitted to the readings up to and including the
//!    maximum, and the readings after it are *carried* into the next
//!    interval's set (§8.6: "values beyond this point … are included in the
//!    line fitting procedure at the following control interrupt");
//! 4. no refit when the maximum is at either end of the data (§6.12's
//!    second precaution: a large residual with the maximum at the end of
//!    the line is a steep but good fit), or when the head would hold too
//!    few readings for the guard.
//!
//! *Choice*: §8.6 says the refit uses "the ten values previous [to the]
//! point at which the data is split"; ten is the per-interval count at
//! 100 Hz / 100 ms, and we fit all readings before the split (at most 19)
//! rather than drop any.

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// A fitted line and the statistics of its data.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LineFit {
    /// Number of readings n.
    pub n: usize,
    /// Constant b0 (eq. 8.15), metres.
    pub b0_m: f64,
    /// Gradient b1 = dy/dx (eq. 8.14), dimensionless.
    pub b1: f64,
    /// Σx_i, Σx_i² (m, m²).
    pub sum_x_m: f64,
    pub sum_x2_m2: f64,
    /// x̄, ȳ.
    pub mean_x_m: f64,
    pub mean_y_m: f64,
    /// S_xx = Σ(x_i − x̄)² = Σx² − n x̄².
    pub sxx_m2: f64,
    /// Residual sum of squares Σ(y_i − ŷ_i)².
    pub rss_m2: f64,
    /// Largest |y_i − ŷ_i| and the x where it occurs.
    pub max_abs_residual_m: f64,
    pub max_residual_x_m: f64,
    /// First and last x of the data (time order).
    pub x_first_m: f64,
    pub x_last_m: f64,
}

impl LineFit {
    /// ŷ at `x_m`.
    pub fn predict_m(&self, x_m: f64) -> f64 {
        self.b0_m + self.b1 * x_m
    }

    /// The end point ŷ_kn at the last reading (§8.5: the best estimate of
    /// the sensor's position at the end of the interval).
    pub fn end_y_m(&self) -> f64 {
        self.predict_m(self.x_last_m)
    }

    /// Residual variance s² = RSS / (n − 2); `None` for n ≤ 2.
    pub fn residual_variance_m2(&self) -> Option<f64> {
        (self.n > 2).then(|| self.rss_m2 / (self.n - 2) as f64)
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Error, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "reason")]
pub enum FitError {
    #[error("{n} readings: a line needs more than {min_exclusive} (6.12)")]
    TooFew { n: usize, min_exclusive: usize },
    #[error("{n} readings: a line takes fewer than {max_exclusive} (6.12)")]
    TooMany { n: usize, max_exclusive: usize },
    #[error("a reading is not a finite number")]
    NonFinite,
    #[error("all readings share one x: the gradient is undefined")]
    DegenerateX,
}

/// Least-squares line through `points = [(x_m, y_m)]` (eqs. 8.14, 8.15).
/// Needs two points with distinct x.
pub fn fit_line(points: &[(f64, f64)]) -> Result<LineFit, FitError> {
    let n = points.len();
    if n < 2 {
        return Err(FitError::TooFew { n, min_exclusive: 1 });
    }
    if points.iter().any(|(x, y)| !(x.is_finite() && y.is_finite())) {
        return Err(FitError::NonFinite);
    }
    let nf = n as f64;
    let sum_x_m: f64 = points.iter().map(|p| p.0).sum();
    let sum_x2_m2: f64 = points.iter().map(|p| p.0 * p.0).sum();
    let mean_x_m = sum_x_m / nf;
    let mean_y_m = points.iter().map(|p| p.1).sum::<f64>() / nf;
    let sxx_m2: f64 = points.iter().map(|p| (p.0 - mean_x_m).powi(2)).sum();
    let sxy: f64 = points.iter().map(|p| (p.0 - mean_x_m) * (p.1 - mean_y_m)).sum();
    let span = points.iter().map(|p| (p.0 - mean_x_m).abs()).fold(0.0, f64::max);
    if sxx_m2.is_nan() || sxx_m2 <= 0.0 || span <= 1e-12 * (1.0 + mean_x_m.abs()) {
        return Err(FitError::DegenerateX);
    }
    let b1 = sxy / sxx_m2; // eq. 8.14, centred form
    let b0_m = mean_y_m - b1 * mean_x_m; // eq. 8.15
    let mut rss_m2 = 0.0;
    let (mut max_abs_residual_m, mut max_residual_x_m) = (0.0, points[0].0);
    for &(x, y) in points {
        let r = y - (b0_m + b1 * x);
        rss_m2 += r * r;
        if r.abs() > max_abs_residual_m {
            max_abs_residual_m = r.abs();
            max_residual_x_m = x;
        }
    }
    Ok(LineFit {
        n,
        b0_m,
        b1,
        sum_x_m,
        sum_x2_m2,
        mean_x_m,
        mean_y_m,
        sxx_m2,
        rss_m2,
        max_abs_residual_m,
        max_residual_x_m,
        x_first_m: points[0].0,
        x_last_m: points[n - 1].0,
    })
}

/// Limits of the per-interval procedure (SonarConfig: 2 < n < 20, 1 cm).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FitLimits {
    pub min_points_exclusive: usize,
    pub max_points_exclusive: usize,
    pub max_residual_m: f64,
}

impl FitLimits {
    pub fn from_config(cfg: &agv_types::config::SonarConfig) -> Self {
        Self {
            min_points_exclusive: cfg.min_line_points_exclusive,
            max_points_exclusive: cfg.max_line_points_exclusive,
            max_residual_m: cfg.max_residual_m,
        }
    }

    fn admits(&self, n: usize) -> Result<(), FitError> {
        if n <= self.min_points_exclusive {
            Err(FitError::TooFew { n, min_exclusive: self.min_points_exclusive })
        } else if n >= self.max_points_exclusive {
            Err(FitError::TooMany { n, max_exclusive: self.max_points_exclusive })
        } else {
            Ok(())
        }
    }
}

/// Why a bad fit was not refitted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RefitSkip {
    /// The data maximum is the first or last reading (§6.12).
    MaxAtEnd,
    /// Splitting would leave the head too few readings for the guard.
    HeadTooShort,
}

/// What the refit did.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum RefitOutcome {
    /// The first fit was good: no refit.
    NotNeeded,
    /// Split after the maximum at `split_x_m`; `carried` readings wait for
    /// the next interval. `first_fit` is the rejected bad line.
    Split { split_x_m: f64, head_n: usize, carried: usize, first_fit: LineFit },
    /// A bad fit that could not be refitted.
    Skipped(RefitSkip),
}

/// The line of one sensor for one control interval.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IntervalFit {
    pub line: LineFit,
    /// The returned line still has `max |residual| > 1 cm`.
    pub bad_fit: bool,
    pub refit: RefitOutcome,
    /// Readings after the split, to be prepended to the next interval.
    pub carried: Vec<(f64, f64)>,
}

/// The per-interval fit of *datproc* (see the module doc).
pub fn fit_interval(points: &[(f64, f64)], limits: &FitLimits) -> Result<IntervalFit, FitError> {
    limits.admits(points.len())?;
    let first = fit_line(points)?;
    if first.max_abs_residual_m <= limits.max_residual_m {
        return Ok(IntervalFit {
            line: first,
            bad_fit: false,
            refit: RefitOutcome::NotNeeded,
            carried: Vec::new(),
        });
    }
    let skipped = |why| IntervalFit {
        line: first,
        bad_fit: true,
        refit: RefitOutcome::Skipped(why),
        carried: Vec::new(),
    };
    // Split at the data maximum y_k,max (§8.6); the first maximum on ties.
    let mut i_max = 0;
    for (i, p) in points.iter().enumerate() {
        if p.1 > points[i_max].1 {
            i_max = i;
        }
    }
    if i_max == 0 || i_max + 1 == points.len() {
        return Ok(skipped(RefitSkip::MaxAtEnd));
    }
    let (head, tail) = points.split_at(i_max + 1);
    if limits.admits(head.len()).is_err() {
        return Ok(skipped(RefitSkip::HeadTooShort));
    }
    let line = fit_line(head)?;
    Ok(IntervalFit {
        line,
        bad_fit: line.max_abs_residual_m > limits.max_residual_m,
        refit: RefitOutcome::Split {
            split_x_m: head[i_max].0,
            head_n: head.len(),
            carried: tail.len(),
            first_fit: first,
        },
        carried: tail.to_vec(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const LIM: FitLimits =
        FitLimits { min_points_exclusive: 2, max_points_exclusive: 20, max_residual_m: 0.01 };

    #[test]
    fn exact_line_is_recovered_with_its_sums() {
        let pts: Vec<_> = (0..10)
            .map(|i| (1.0 + 0.002 * i as f64, 0.5 - 0.1 * (1.0 + 0.002 * i as f64)))
            .collect();
        let f = fit_line(&pts).unwrap();
        assert!((f.b1 + 0.1).abs() < 1e-9 && (f.b0_m - 0.5).abs() < 1e-9);
        assert!(f.rss_m2 < 1e-20 && f.max_abs_residual_m < 1e-12);
        let sx: f64 = pts.iter().map(|p| p.0).sum();
        let sx2: f64 = pts.iter().map(|p| p.0 * p.0).sum();
        assert!((f.sum_x_m - sx).abs() < 1e-12 && (f.sum_x2_m2 - sx2).abs() < 1e-12);
        assert!((f.sxx_m2 - (sx2 - 10.0 * f.mean_x_m.powi(2))).abs() < 1e-12);
        assert!((f.end_y_m() - (0.5 - 0.1 * 1.018)).abs() < 1e-12);
        assert_eq!(f.residual_variance_m2(), Some(f.rss_m2 / 8.0));
    }

    #[test]
    fn textbook_formula_8_14_agrees() {
        let pts = [(0.0, 1.0), (1.0, 3.0), (2.0, 2.0), (3.0, 5.0)];
        let n = 4.0;
        let (xb, yb) = (1.5, 2.75);
        let sxy: f64 = pts.iter().map(|p| p.0 * p.1).sum();
        let sxx: f64 = pts.iter().map(|p| p.0 * p.0).sum();
        let b1 = (sxy - n * xb * yb) / (sxx - n * xb * xb);
        let f = fit_line(&pts).unwrap();
        assert!((f.b1 - b1).abs() < 1e-12 && (f.b0_m - (yb - b1 * xb)).abs() < 1e-12);
    }

    #[test]
    fn guard_and_degenerate_input() {
        let two = [(0.0, 0.5), (0.01, 0.5)];
        assert!(matches!(fit_interval(&two, &LIM), Err(FitError::TooFew { n: 2, .. })));
        let many: Vec<_> = (0..20).map(|i| (i as f64 * 0.002, 0.5)).collect();
        assert!(matches!(fit_interval(&many, &LIM), Err(FitError::TooMany { n: 20, .. })));
        assert!(fit_interval(&many[..19], &LIM).is_ok());
        assert_eq!(fit_line(&[(1.0, 0.5), (1.0, 0.6), (1.0, 0.7)]), Err(FitError::DegenerateX));
        assert_eq!(fit_line(&[(0.0, f64::NAN), (1.0, 0.6)]), Err(FitError::NonFinite));
        assert!(fit_line(&[]).is_err());
    }

    #[test]
    fn spike_in_the_middle_splits_at_the_maximum_and_carries_the_tail() {
        // Flat 0.50 with an edge spike to 0.53 at index 5, then down to 0.46.
        let ys = [0.50, 0.50, 0.505, 0.515, 0.525, 0.53, 0.50, 0.47, 0.46, 0.46];
        let pts: Vec<_> = ys.iter().enumerate().map(|(i, &y)| (0.002 * i as f64, y)).collect();
        let f = fit_interval(&pts, &LIM).unwrap();
        match f.refit {
            RefitOutcome::Split { split_x_m, head_n, carried, first_fit } => {
                assert!((split_x_m - 0.010).abs() < 1e-12);
                assert_eq!((head_n, carried), (6, 4));
                assert!(first_fit.max_abs_residual_m > 0.01);
            }
            other => panic!("{other:?}"),
        }
        assert_eq!(f.line.n, 6);
        assert!(f.line.b1 > 0.0);
        assert_eq!(f.carried, pts[6..].to_vec());
    }

    #[test]
    fn maximum_at_the_end_is_not_refitted() {
        let ys = [0.50, 0.50, 0.50, 0.50, 0.50, 0.50, 0.50, 0.50, 0.50, 0.56];
        let pts: Vec<_> = ys.iter().enumerate().map(|(i, &y)| (0.002 * i as f64, y)).collect();
        let f = fit_interval(&pts, &LIM).unwrap();
        assert_eq!(f.refit, RefitOutcome::Skipped(RefitSkip::MaxAtEnd));
        assert!(f.bad_fit && f.carried.is_empty());
    }
}
