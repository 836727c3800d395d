//! The calibration a run uses: the sonar characterisation (Tables 4.1 and
//! 4.2, §4.6.3) and the notch gradient-threshold table (§8.6), together
//! with their texts, so that a log carries the tables its core ran with
//! and replays on its own (`/agv/run`, `docs/log-format.md`).
//!
//! There is one loader, [`Calibration::from_texts`]: a directory loaded by
//! the CLI, the shipped default and a log's run record all go through it,
//! so the same text always gives the same tables.
//!
//! Invariant: `characterisation` and `thresholds` are exactly what
//! `record`'s texts parse to (a [`Calibration`] is only built by parsing).

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::thresholds::{GradientThresholdTable, SHIPPED_THRESHOLD_CSV, ThresholdTableError};
use super::{CalibrationError, SonarCharacterisation, pears1989};

/// Conventional file name of the notch threshold table (§8.6).
pub const THRESHOLD_FILE: &str = "gradient_threshold.csv";

// The doc comments below are part of the log's JSON schema (`/agv/run`):
// changing them changes every log written.
/// The calibration tables of a run, in their file formats.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct CalibrationRecord {
    /// Name of the set, e.g. `pears1989`.
    pub name: String,
    /// `mean_range_cm.csv` and `std_range_cm.csv` (Tables 4.1, 4.2 format).
    pub mean_range_cm_csv: String,
    pub std_range_cm_csv: String,
    /// The notch gradient-threshold table (§8.6), CSV.
    pub notch_threshold_csv: String,
}

/// Why a calibration set cannot be loaded.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CalibrationSetError {
    /// Table 4.1 or 4.2 is malformed (the error names set, file and line).
    #[error(transparent)]
    Characterisation(#[from] CalibrationError),
    /// The notch threshold table is malformed.
    #[error("{set}: {}: {source}", THRESHOLD_FILE)]
    Thresholds {
        set: String,
        #[source]
        source: ThresholdTableError,
    },
}

/// The tables a run uses, parsed, with the texts they came from.
#[derive(Debug, Clone, PartialEq)]
pub struct Calibration {
    pub name: String,
    pub characterisation: SonarCharacterisation,
    pub thresholds: GradientThresholdTable,
    /// The tables as text, for the log's run record.
    pub record: CalibrationRecord,
}

impl Calibration {
    /// The one loader: parse the texts of the three tables.
    pub fn from_texts(
        name: &str,
        mean_csv: &str,
        std_csv: &str,
        threshold_csv: &str,
    ) -> Result<Self, CalibrationSetError> {
        let characterisation = SonarCharacterisation::from_csv_str(mean_csv, std_csv, name)?;
        let thresholds = GradientThresholdTable::from_csv_str(threshold_csv)
            .map_err(|source| CalibrationSetError::Thresholds { set: name.to_string(), source })?;
        Ok(Self {
            name: name.to_string(),
            characterisation,
            thresholds,
            record: CalibrationRecord {
                name: name.to_string(),
                mean_range_cm_csv: mean_csv.to_string(),
                std_range_cm_csv: std_csv.to_string(),
                notch_threshold_csv: threshold_csv.to_string(),
            },
        })
    }

    /// The shipped default: Tables 4.1/4.2 (`calibration/pears1989`) and
    /// the notch threshold table (`calibration/notch_threshold`).
    pub fn shipped() -> Result<Self, CalibrationSetError> {
        Self::from_texts(
            "pears1989",
            pears1989::MEAN_CSV,
            pears1989::STD_CSV,
            SHIPPED_THRESHOLD_CSV,
        )
    }

    /// The tables a log's run record carries.
    pub fn from_record(r: &CalibrationRecord) -> Result<Self, CalibrationSetError> {
        Self::from_texts(&r.name, &r.mean_range_cm_csv, &r.std_range_cm_csv, &r.notch_threshold_csv)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shipped_tables_round_trip_through_their_record() {
        let shipped = Calibration::shipped().unwrap();
        assert_eq!(Calibration::from_record(&shipped.record).unwrap(), shipped);
        // The same tables as `SonarCharacterisation::pears1989` (which names its
        // set by its directory).
        let direct = SonarCharacterisation::pears1989().unwrap();
        assert_eq!(shipped.characterisation.to_csv_strings(), direct.to_csv_strings());
    }

    #[test]
    fn a_bad_threshold_table_names_the_set_and_file() {
        let e = Calibration::from_texts("rig-7", pears1989::MEAN_CSV, pears1989::STD_CSV, "x,y\n")
            .unwrap_err();
        let text = e.to_string();
        assert!(text.contains("rig-7") && text.contains(THRESHOLD_FILE), "{text}");
        assert!(std::error::Error::source(&e).is_some(), "the parse error is chained");
    }
}
