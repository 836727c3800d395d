//! Why a run stopped early: the typed reasons inside
//! [`Status::Aborted`](super::Status) and [`Status::Lost`](super::Status).
//!
//! Invariants (enforced by the tests below):
//! * on the wire a reason is one text, written by `Display` and read back
//!   by `FromStr`; the texts are fixed here, not derived from variant
//!   names, so renaming a variant cannot change a log;
//! * every reason round-trips through its text exactly (numbers are
//!   written in Rust's shortest round-trip form, except the correction
//!   size, which has always been written to the millimetre);
//! * the texts earlier builds wrote (the abort rule as
//!   `DistanceError { error_m: … }`, the faults and lost reasons as
//!   sentences) still read as the same reason, so old logs replay and
//!   compare; a text no build wrote reads as `Unrecognised`, never an
//!   error.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// The abort rule of §6.14: the distance error or the local heading grew
/// beyond its limit (`control.abort_y_m`, `control.abort_heading_rad`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AbortRule {
    /// `|y − y_lw| > abort_y_m`.
    DistanceError { error_m: f64 },
    /// `|θ'| > abort_heading_rad`.
    HeadingError { heading_rad: f64 },
}

/// The stage of the step (§6.2 *cisr*) whose computation failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FaultStage {
    /// *ramp* (§6.13).
    SpeedControl,
    /// *controller* (§6.14).
    Controller,
    /// *wspout* (§5.8, §6.16).
    WheelSpeeds,
}

impl FaultStage {
    /// The text prefix of a fault of this stage.
    fn prefix(self) -> &'static str {
        match self {
            FaultStage::SpeedControl => "speed control: ",
            FaultStage::Controller => "controller: ",
            FaultStage::WheelSpeeds => "wheel speeds: ",
        }
    }

    const ALL: [FaultStage; 3] =
        [FaultStage::SpeedControl, FaultStage::Controller, FaultStage::WheelSpeeds];
}

/// Why guidance aborted the run.
#[derive(Debug, Clone, PartialEq)]
pub enum AbortReason {
    /// The abort rule fired (§6.14).
    Rule(AbortRule),
    /// A stage of the step could not compute its output.
    Fault { stage: FaultStage, detail: String },
    /// A text this build does not know (a log from another build).
    Unrecognised { text: String },
}

/// Why guidance declared the vehicle lost (§4.4.2, §6.12).
#[derive(Debug, Clone, PartialEq)]
pub enum LostReason {
    /// §4.4.2 (2): the error band along the board spans two notches.
    BandAlongBoard,
    /// §6.12: a correction would move the estimate further than
    /// `correction.max_correction_m`.
    CorrectionTooLarge { moved_m: f64 },
    /// §6.12: more than one board notch lies inside the x error band.
    AmbiguousNotch,
    /// A text this build does not know (a log from another build).
    Unrecognised { text: String },
}

const DISTANCE_RULE: (&str, &str) = ("abort rule (§6.14): distance error ", " m");
const HEADING_RULE: (&str, &str) = ("abort rule (§6.14): heading error ", " rad");
/// The texts of earlier builds (the `Debug` form of the rule).
const LEGACY_DISTANCE_RULE: (&str, &str) = ("DistanceError { error_m: ", " }");
const LEGACY_HEADING_RULE: (&str, &str) = ("HeadingError { heading_rad: ", " }");
const BAND_ALONG_BOARD: &str = "odometric error band along the board reached ±0.5 m";
const CORRECTION_TOO_LARGE: (&str, &str) = ("correction of ", " m exceeds the limit");
const AMBIGUOUS_NOTCH: &str = "notch ambiguous within the x error band";

/// The number between `prefix` and `suffix` in `text`, if it has that form.
fn number_between(text: &str, (prefix, suffix): (&str, &str)) -> Option<f64> {
    text.strip_prefix(prefix)?.strip_suffix(suffix)?.parse().ok()
}

impl fmt::Display for AbortRule {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let ((prefix, suffix), value) = match *self {
            AbortRule::DistanceError { error_m } => (DISTANCE_RULE, error_m),
            AbortRule::HeadingError { heading_rad } => (HEADING_RULE, heading_rad),
        };
        write!(f, "{prefix}{value}{suffix}")
    }
}

impl AbortRule {
    fn parse(text: &str) -> Option<Self> {
        let distance = number_between(text, DISTANCE_RULE)
            .or_else(|| number_between(text, LEGACY_DISTANCE_RULE));
        let heading = number_between(text, HEADING_RULE)
            .or_else(|| number_between(text, LEGACY_HEADING_RULE));
        distance
            .map(|error_m| AbortRule::DistanceError { error_m })
            .or_else(|| heading.map(|heading_rad| AbortRule::HeadingError { heading_rad }))
    }
}

impl fmt::Display for AbortReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            AbortReason::Rule(rule) => rule.fmt(f),
            AbortReason::Fault { stage, detail } => write!(f, "{}{detail}", stage.prefix()),
            AbortReason::Unrecognised { text } => f.write_str(text),
        }
    }
}

impl FromStr for AbortReason {
    type Err = std::convert::Infallible;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        if let Some(rule) = AbortRule::parse(text) {
            return Ok(AbortReason::Rule(rule));
        }
        let fault = FaultStage::ALL.into_iter().find_map(|stage| {
            text.strip_prefix(stage.prefix())
                .map(|detail| AbortReason::Fault { stage, detail: detail.to_string() })
        });
        Ok(fault.unwrap_or_else(|| AbortReason::Unrecognised { text: text.to_string() }))
    }
}

impl fmt::Display for LostReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            LostReason::BandAlongBoard => f.write_str(BAND_ALONG_BOARD),
            LostReason::CorrectionTooLarge { moved_m } => {
                let (prefix, suffix) = CORRECTION_TOO_LARGE;
                write!(f, "{prefix}{moved_m:.3}{suffix}")
            }
            LostReason::AmbiguousNotch => f.write_str(AMBIGUOUS_NOTCH),
            LostReason::Unrecognised { text } => f.write_str(text),
        }
    }
}

impl FromStr for LostReason {
    type Err = std::convert::Infallible;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        Ok(match text {
            BAND_ALONG_BOARD => LostReason::BandAlongBoard,
            AMBIGUOUS_NOTCH => LostReason::AmbiguousNotch,
            _ => match number_between(text, CORRECTION_TOO_LARGE) {
                Some(moved_m) => LostReason::CorrectionTooLarge { moved_m },
                None => LostReason::Unrecognised { text: text.to_string() },
            },
        })
    }
}

/// Serde as the reason's text (see the module invariants).
macro_rules! serde_as_text {
    ($t:ty) => {
        impl Serialize for $t {
            fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
                s.collect_str(self)
            }
        }

        impl<'de> Deserialize<'de> for $t {
            fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
                let text = String::deserialize(d)?;
                text.parse().map_err(|e: std::convert::Infallible| match e {})
            }
        }
    };
}

serde_as_text!(AbortReason);
serde_as_text!(LostReason);

#[cfg(test)]
mod tests {
    use super::*;

    fn every_abort() -> Vec<AbortReason> {
        let mut all = vec![
            AbortReason::Rule(AbortRule::DistanceError { error_m: 1.0000000000000002 }),
            AbortReason::Rule(AbortRule::HeadingError { heading_rad: -0.8000000000000002 }),
            AbortReason::Unrecognised { text: "a future reason".into() },
        ];
        all.extend(FaultStage::ALL.map(|stage| AbortReason::Fault { stage, detail: "x".into() }));
        all
    }

    #[test]
    fn every_reason_round_trips_through_its_text() {
        for r in every_abort() {
            assert_eq!(r.to_string().parse::<AbortReason>().unwrap(), r, "{r}");
        }
        for r in [
            LostReason::BandAlongBoard,
            LostReason::CorrectionTooLarge { moved_m: 0.412 },
            LostReason::AmbiguousNotch,
            LostReason::Unrecognised { text: "?".into() },
        ] {
            assert_eq!(r.to_string().parse::<LostReason>().unwrap(), r, "{r}");
        }
    }

    #[test]
    fn the_texts_are_fixed() {
        // The wire form: changing one of these breaks the logs that hold it.
        let texts: Vec<String> = every_abort().iter().map(ToString::to_string).collect();
        assert_eq!(
            texts,
            [
                "abort rule (§6.14): distance error 1.0000000000000002 m",
                "abort rule (§6.14): heading error -0.8000000000000002 rad",
                "a future reason",
                "speed control: x",
                "controller: x",
                "wheel speeds: x",
            ]
        );
        assert_eq!(
            LostReason::CorrectionTooLarge { moved_m: 0.41234 }.to_string(),
            "correction of 0.412 m exceeds the limit"
        );
        let json = serde_json::to_string(&LostReason::AmbiguousNotch).unwrap();
        assert_eq!(json, "\"notch ambiguous within the x error band\"");
    }

    #[test]
    fn texts_of_earlier_builds_read_as_the_same_reason() {
        let old: AbortReason = "DistanceError { error_m: 1.25 }".parse().unwrap();
        assert_eq!(old, AbortReason::Rule(AbortRule::DistanceError { error_m: 1.25 }));
        let old: AbortReason = "HeadingError { heading_rad: 0.8 }".parse().unwrap();
        assert_eq!(old, AbortReason::Rule(AbortRule::HeadingError { heading_rad: 0.8 }));
        let old: AbortReason = "controller: controller input is not finite".parse().unwrap();
        assert!(matches!(old, AbortReason::Fault { stage: FaultStage::Controller, .. }));
        let json = "\"correction of 0.300 m exceeds the limit\"";
        let lost: LostReason = serde_json::from_str(json).unwrap();
        assert_eq!(lost, LostReason::CorrectionTooLarge { moved_m: 0.3 });
    }
}
