//! Why a calibration was refused. Every variant says what the data lacks
//! and, where it can, what would settle it (a manoeuvre, more travel,
//! more windows).

/// A calibration that cannot be made from the data given.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TuneError {
    /// Nothing to estimate from.
    #[error("no logs to tune from")]
    NoRuns,
    /// A run has no (or too little) ground truth.
    #[error(
        "{source_name}: no ground truth (simulator /sim/truth) at the encoder samples: {detail}"
    )]
    NoTruth { source_name: String, detail: String },
    /// Runs recorded with different vehicle configurations.
    #[error(
        "{first} and {second} were recorded with different vehicles (geometry.{key}: {first_value} vs {second_value}); tune one vehicle at a time"
    )]
    MixedVehicles {
        first: String,
        second: String,
        key: &'static str,
        first_value: f64,
        second_value: f64,
    },
    /// The position fixes do not determine the diameter ratio.
    #[error("the position fixes determine nothing ({updates} estimator update(s)): {detail}")]
    TooFewFixes { updates: u64, detail: String },
    /// Too few estimation windows.
    #[error(
        "too little motion: {windows} window(s) of {window_travel_m} m travel, at least {needed} are needed; drive about {more_m:.1} m more"
    )]
    TooFewWindows { windows: usize, needed: usize, window_travel_m: f64, more_m: f64 },
    /// The wheelbase is not determined: the logs hardly turn.
    #[error(
        "the wheelbase is not identifiable: the logs turn by {turned_deg:.1}° in total (relative σ of E_b {relative_sd:.2e}); drive a curve or turn of at least {needed_deg:.0}°, or hold E_b at the logs' value and estimate k and E_d alone (`tune --hold-wheelbase`)"
    )]
    NoTurn { turned_deg: f64, relative_sd: f64, needed_deg: f64 },
    /// The wheel travel does not determine a parameter well enough.
    #[error(
        "{parameter} is not identifiable from these logs (relative σ {relative_sd:.2e}, at most {limit:.1e} accepted); drive about {more_m:.0} m more"
    )]
    TooUncertain { parameter: &'static str, relative_sd: f64, limit: f64, more_m: f64 },
    /// The least-squares problem is singular or ill-conditioned.
    #[error("{what}: the information matrix is singular or ill-conditioned ({detail})")]
    IllConditioned { what: &'static str, detail: String },
    /// UMBmark needs both directions.
    #[error("UMBmark needs clockwise and anticlockwise squares: {detail}")]
    UmbmarkRuns { detail: String },
    /// A UMBmark run is not a square driven once round.
    #[error("{source_name}: not a UMBmark square: {detail}")]
    NotASquare { source_name: String, detail: String },
}
