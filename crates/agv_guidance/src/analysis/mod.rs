//! Analysis of the steering control (thesis chapter 7, appendix 4): pure
//! functions from control constants to poles, gains and response figures.
//!
//! * [`continuous`] — the linearised basic loop of §7.2–§7.5 (eqs. 7.1–7.38):
//!   poles, damping, closed-form step response, `t_r`, `M_p`, `t_p`, and
//!   the curve-following offset eqs. 7.26–7.31.
//! * [`limited`] — the loop with the linear curvature rate limit block of
//!   §7.6 (eqs. 7.39–7.43, table 7.1).
//! * [`discrete`] — the zero-order-hold z-plane models of eq. 7.7
//!   (eqs. 7.44–7.54) and their w-plane critical gains (table 7.2).
//! * [`design`] — every figure of one set of constants, and Tables 7.1
//!   and 7.2 beside the printed values (`agvtool analyze`).
//! * [`locus`], [`response`], [`poly`] — the small algebra underneath.
//!
//! Invariants: nothing here reads a clock or does I/O; every function
//! checks its inputs and returns [`AnalysisError`] instead of a NaN or a
//! panic. Units: speed in m/s, curvature in 1/m, `k_p` in m⁻¹ of
//! curvature per radian of heading error, `k_pd` in radians of demand
//! heading per metre of distance error, time in seconds.

pub mod continuous;
pub mod design;
pub mod discrete;
pub mod limited;
pub mod locus;
pub mod poly;
pub mod response;

pub use continuous::{BasicLoop, Damping, steady_curve_offset_m};
pub use discrete::DiscreteLoop;
pub use limited::{LimitedLoop, stall_step_m};
pub use locus::CriticalPoint;
pub use poly::{Complex, Poly, Rational};
pub use response::{Overshoot, StepSummary};

/// Why an analysis could not produce a number.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AnalysisError {
    #[error("{0} is not a finite number")]
    NonFinite(&'static str),
    #[error("{name} = {value} is out of range: {why}")]
    OutOfRange { name: &'static str, value: f64, why: &'static str },
    #[error("the closed loop is not stable for these constants")]
    Unstable,
    #[error("the response is not underdamped, so it has no overshoot")]
    NoOvershoot,
    #[error("the root locus has no breakaway point between its dominant real poles")]
    NoBreakaway,
    #[error("the open loop is not proper or has no dynamics")]
    ImproperLoop,
    #[error("{0} did not converge")]
    NoConvergence(&'static str),
}

/// `Ok(value)` when finite, else [`AnalysisError::NonFinite`].
fn finite(name: &'static str, value: f64) -> Result<f64, AnalysisError> {
    if value.is_finite() { Ok(value) } else { Err(AnalysisError::NonFinite(name)) }
}

/// `Ok(value)` when finite and non-zero.
fn nonzero(name: &'static str, value: f64) -> Result<f64, AnalysisError> {
    if finite(name, value)? == 0.0 {
        Err(AnalysisError::OutOfRange { name, value, why: "must not be zero" })
    } else {
        Ok(value)
    }
}

/// `Ok(value)` when finite and strictly positive.
fn positive(name: &'static str, value: f64) -> Result<f64, AnalysisError> {
    if finite(name, value)? > 0.0 {
        Ok(value)
    } else {
        Err(AnalysisError::OutOfRange { name, value, why: "must be positive" })
    }
}
