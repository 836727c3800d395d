//! Errors of loading a sonar characterisation: each names the set, the
//! file, the line and column (1-based) and the problem.

/// The two files of a characterisation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TableFile {
    /// Table 4.1: mean filtered range.
    Mean,
    /// Table 4.2: standard deviation of the filtered range.
    Std,
}

impl TableFile {
    /// The conventional file name (see `calibration/pears1989/README.md`).
    pub fn file_name(self) -> &'static str {
        match self {
            TableFile::Mean => super::MEAN_FILE,
            TableFile::Std => super::STD_FILE,
        }
    }
}

/// What is wrong with a table.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CalibrationProblem {
    #[error("the table has no header or no data rows")]
    Empty,
    #[error("header cell must be `{expected}`, found `{found}`")]
    BadHeader { expected: &'static str, found: String },
    #[error("`{text}` is not a number (use `-` for a missing cell)")]
    NotANumber { text: String },
    #[error("`{text}` is not finite")]
    NotFinite { text: String },
    #[error("value {value} must not be negative")]
    Negative { value: f64 },
    #[error("row has {found} cells, the header has {expected}")]
    RaggedRow { expected: usize, found: usize },
    #[error("{axis} axis must increase strictly: {value} follows {previous}")]
    AxisNotIncreasing { axis: &'static str, previous: f64, value: f64 },
    #[error("incidence angle {value_deg}° must lie in [0, 90]°")]
    AngleOutOfRange { value_deg: f64 },
    #[error(
        "largest incidence angle is {max_deg}°: are the angles in radians? (the header is in degrees)"
    )]
    AnglesLookLikeRadians { max_deg: f64 },
    #[error(
        "true distance {value_cm} cm lies outside [5, 500] cm: is the unit m or mm? (rows are in cm)"
    )]
    DistanceUnit { value_cm: f64 },
    #[error(
        "mean range {mean_cm} cm is far from the true distance {true_cm} cm (ratio outside [0.5, 2]): is the unit m or mm?"
    )]
    MeanFarFromTrue { mean_cm: f64, true_cm: f64 },
    #[error(
        "standard deviation {std_cm} cm is implausibly large at {true_cm} cm (over a quarter of the distance): is the unit mm?"
    )]
    StdImplausible { std_cm: f64, true_cm: f64 },
    #[error("axes differ from those of the mean table")]
    AxisMismatch,
    #[error("the mean table has {} here but the standard deviation table has {}", presence(*.mean_present), presence(*.std_present))]
    MissingMismatch { mean_present: bool, std_present: bool },
    #[error(
        "mean range at {angle_deg}° is not increasing with distance between {lower_cm} cm and {upper_cm} cm, so measured range cannot be inverted"
    )]
    NotMonotoneInDistance { angle_deg: f64, lower_cm: f64, upper_cm: f64 },
}

fn presence(present: bool) -> &'static str {
    if present { "a value" } else { "`-`" }
}

/// A characterisation that could not be loaded.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{set}: {}{}: {problem}", .file.file_name(), place(*.line, *.column))]
pub struct CalibrationError {
    /// The characterisation set (the `source_name` given to the loader).
    pub set: String,
    pub file: TableFile,
    /// 1-based line in the file, when the problem has one.
    pub line: Option<usize>,
    /// 1-based CSV column, when the problem has one.
    pub column: Option<usize>,
    pub problem: CalibrationProblem,
}

fn place(line: Option<usize>, column: Option<usize>) -> String {
    match (line, column) {
        (Some(l), Some(c)) => format!(", line {l}, column {c}"),
        (Some(l), None) => format!(", line {l}"),
        (None, Some(c)) => format!(", column {c}"),
        (None, None) => String::new(),
    }
}
