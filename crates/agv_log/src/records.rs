//! The typed records of a log, their channels and their JSON encoding.
//!
//! Invariant: a record's JSON is exactly `serde_json` of its payload type,
//! so a record written and read back compares equal (floats are written
//! with shortest round-trip formatting).

pub use agv_types::calibration::CalibrationRecord;
use agv_types::state::{PoseBands, StepState};
use agv_types::{BoardMap, Command, EncoderSample, Pose, SonarEcho, VehicleConfig, WheelOutput};
pub use agv_types::{EchoTruth, NotchPassage, RigRecord, TruthSample};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// The channels of a log, in their canonical order. The order breaks ties
/// between records of equal log time: static descriptions first, then the
/// encoder tick before the echoes transmitted at the same instant (those
/// belong to the next frame, see [`crate::assemble_frames`]), then outputs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Topic {
    Vehicle,
    Commands,
    Boards,
    Run,
    Encoders,
    Sonar,
    Wheels,
    State,
    Truth,
    Echoes,
    Passages,
    /// The physical rig (`/sim/rig`), logged once at time 0 with the
    /// other simulator truth: last, so adding it moved no channel.
    Rig,
}

impl Topic {
    pub const ALL: [Topic; 12] = [
        Topic::Vehicle,
        Topic::Commands,
        Topic::Boards,
        Topic::Run,
        Topic::Encoders,
        Topic::Sonar,
        Topic::Wheels,
        Topic::State,
        Topic::Truth,
        Topic::Echoes,
        Topic::Passages,
        Topic::Rig,
    ];

    /// Channels a complete agvtool log must contain.
    pub const REQUIRED: [Topic; 5] =
        [Topic::Vehicle, Topic::Commands, Topic::Boards, Topic::Run, Topic::Encoders];

    /// The MCAP topic name.
    pub fn name(self) -> &'static str {
        match self {
            Topic::Vehicle => "/agv/vehicle",
            Topic::Commands => "/agv/commands",
            Topic::Boards => "/agv/boards",
            Topic::Run => "/agv/run",
            Topic::Encoders => "/agv/encoders",
            Topic::Sonar => "/agv/sonar",
            Topic::Wheels => "/agv/wheels",
            Topic::State => "/agv/state",
            Topic::Truth => "/sim/truth",
            Topic::Echoes => "/sim/echoes",
            Topic::Passages => "/sim/notch_passages",
            Topic::Rig => "/sim/rig",
        }
    }

    /// The schema name (a `jsonschema` schema per channel).
    pub fn schema_name(self) -> &'static str {
        match self {
            Topic::Vehicle => "agvtool.VehicleRecord",
            Topic::Commands => "agvtool.CommandQueue",
            Topic::Boards => "agvtool.BoardMap",
            Topic::Run => "agvtool.RunRecord",
            Topic::Encoders => "agvtool.EncoderSample",
            Topic::Sonar => "agvtool.SonarEcho",
            Topic::Wheels => "agvtool.StampedWheels",
            Topic::State => "agvtool.StepState",
            Topic::Truth => "agvtool.TruthSample",
            Topic::Echoes => "agvtool.EchoTruth",
            Topic::Passages => "agvtool.NotchPassage",
            Topic::Rig => "agvtool.RigRecord",
        }
    }

    pub fn from_name(name: &str) -> Option<Topic> {
        Topic::ALL.into_iter().find(|t| t.name() == name)
    }

    /// Position in [`Topic::ALL`].
    pub fn index(self) -> usize {
        self as usize
    }
}

/// `/agv/vehicle`: the configuration the run used, with the format version.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct VehicleRecord {
    pub format_version: u32,
    pub config: VehicleConfig,
}

impl VehicleRecord {
    /// The configuration as the current core reads it, for a record of an
    /// older format version (the policy of docs/log-format.md: conversions
    /// live here, never in callers). `format_version` keeps the file's.
    ///
    /// * Version 1 had no `bands.count_quantisation` (its cores left the
    ///   encoders' quantisation out of the bands): it gets `false`.
    /// * Version 1 had no `correction.interval_sigma`; its cores used the
    ///   residual σ (eq. 8.22 as printed), so a version-1 record gets
    ///   `residual`, not the newer default, and replays as it ran.
    /// * Nor `correction.compensate_filter_lag`; its cores used the fitted
    ///   end points as they were, so a version-1 record gets `false`.
    /// * Versions 1 and 2 had no `geometry.diameter_ratio` or
    ///   `geometry.wheelbase_scale`; their cores used equal wheels and the
    ///   nominal wheelbase, which are the defaults (1), so nothing changes.
    /// * Versions 1–3 had no `correction.use_every` and no `adaptation`;
    ///   their cores corrected with every valid measurement and kept the
    ///   configured odometric factors, the defaults (1, off).
    pub fn upgraded(mut self) -> Self {
        if self.format_version < 2 {
            self.config.bands.count_quantisation = false;
            self.config.correction.interval_sigma = agv_types::config::IntervalSigma::Residual;
            self.config.correction.compensate_filter_lag = false;
        }
        self
    }
}

/// `/agv/commands`: the command queue, as thesis text lines (§6.2, e.g.
/// `LF,F,0.2,0.0,5.0,0.0`) and in structured form. The two lists describe
/// the same queue; `lines` may be empty when the queue was built in code.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize, JsonSchema)]
pub struct CommandQueue {
    pub lines: Vec<String>,
    pub commands: Vec<Command>,
}

/// `/agv/run`: what else a replay needs to reproduce the run: where the
/// queue's path starts, the estimate and error bands the core started
/// from, whether board search ran (§6.9: without it no corrections are
/// made), and the calibration tables the core used (so that a log replays
/// on its own, with no files beside it).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct RunRecord {
    /// Start of the queue's first segment (its validation start, §6.7).
    pub path_start: Pose,
    /// The core's initial estimate and its error bands (§4.4.2).
    pub initial_estimate: Pose,
    pub initial_bands: PoseBands,
    /// Board search was run before execution (§6.9).
    pub board_search: bool,
    pub calibration: CalibrationRecord,
}

/// `/agv/wheels`: wheel speed outputs as commanded, with their time.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, JsonSchema)]
pub struct StampedWheels {
    pub stamp_ns: u64,
    pub wheels: WheelOutput,
}

#[cfg(test)]
mod upgrade_tests {
    use super::*;
    use agv_types::config::IntervalSigma;

    #[test]
    fn a_version_1_vehicle_record_keeps_the_residual_interval_sigma() {
        let mut v1 = serde_json::to_value(VehicleRecord {
            format_version: 1,
            config: VehicleConfig::default(),
        })
        .unwrap();
        // Version 1 had no such key.
        v1["config"]["correction"].as_object_mut().unwrap().remove("interval_sigma");
        let v1: VehicleRecord = serde_json::from_value(v1).unwrap();
        assert_eq!(v1.config.correction.interval_sigma, IntervalSigma::Characterisation);
        assert_eq!(v1.clone().upgraded().config.correction.interval_sigma, IntervalSigma::Residual);
        assert!(!v1.clone().upgraded().config.correction.compensate_filter_lag);
        assert!(!v1.upgraded().config.bands.count_quantisation);
        let v2 = VehicleRecord { format_version: 2, config: VehicleConfig::default() };
        assert_eq!(
            v2.clone().upgraded().config.correction.interval_sigma,
            IntervalSigma::Characterisation
        );
        assert!(v2.upgraded().config.correction.compensate_filter_lag);
    }

    #[test]
    fn a_version_2_vehicle_record_has_equal_wheels_and_the_nominal_wheelbase() {
        let mut v2 = serde_json::to_value(VehicleRecord {
            format_version: 2,
            config: VehicleConfig::default(),
        })
        .unwrap();
        let geometry = v2["config"]["geometry"].as_object_mut().unwrap();
        geometry.remove("diameter_ratio");
        geometry.remove("wheelbase_scale");
        let v2: VehicleRecord = serde_json::from_value(v2).unwrap();
        assert_eq!(v2.upgraded().config, VehicleConfig::default());
    }

    #[test]
    fn a_version_3_vehicle_record_corrects_with_every_valid_measurement() {
        let mut v3 = serde_json::to_value(VehicleRecord {
            format_version: 3,
            config: VehicleConfig::default(),
        })
        .unwrap();
        v3["config"]["correction"].as_object_mut().unwrap().remove("use_every").unwrap();
        v3["config"].as_object_mut().unwrap().remove("adaptation").unwrap();
        let v3: VehicleRecord = serde_json::from_value(v3).unwrap();
        let config = v3.upgraded().config;
        assert_eq!(config.correction.use_every, 1);
        assert!(!config.adaptation.enabled);
    }
}

/// One message of a log, typed by its channel.
#[derive(Debug, Clone, PartialEq)]
pub enum LogRecord {
    /// Boxed: the configuration is by far the largest record, and a log
    /// holds one among millions of small ones.
    Vehicle(Box<VehicleRecord>),
    Commands(CommandQueue),
    Boards(BoardMap),
    Run(RunRecord),
    Encoders(EncoderSample),
    Sonar(SonarEcho),
    Wheels(StampedWheels),
    State(StepState),
    Truth(TruthSample),
    /// Simulator ground truth of one transmit.
    Echo(EchoTruth),
    /// Simulator ground truth of a notch passage.
    Passage(NotchPassage),
    /// The simulated rig as it physically is (boxed: large and once per log).
    Rig(Box<RigRecord>),
}

impl LogRecord {
    /// A vehicle record of the current format version.
    pub fn vehicle(config: VehicleConfig) -> Self {
        LogRecord::Vehicle(Box::new(VehicleRecord {
            format_version: crate::FORMAT_VERSION,
            config,
        }))
    }

    pub fn topic(&self) -> Topic {
        match self {
            LogRecord::Vehicle(_) => Topic::Vehicle,
            LogRecord::Commands(_) => Topic::Commands,
            LogRecord::Boards(_) => Topic::Boards,
            LogRecord::Run(_) => Topic::Run,
            LogRecord::Encoders(_) => Topic::Encoders,
            LogRecord::Sonar(_) => Topic::Sonar,
            LogRecord::Wheels(_) => Topic::Wheels,
            LogRecord::State(_) => Topic::State,
            LogRecord::Truth(_) => Topic::Truth,
            LogRecord::Echo(_) => Topic::Echoes,
            LogRecord::Passage(_) => Topic::Passages,
            LogRecord::Rig(_) => Topic::Rig,
        }
    }

    /// The record's own time stamp; `None` for the static descriptions
    /// (vehicle, commands, boards), which are logged at an explicit time.
    pub fn stamp_ns(&self) -> Option<u64> {
        match self {
            LogRecord::Vehicle(_)
            | LogRecord::Commands(_)
            | LogRecord::Boards(_)
            | LogRecord::Run(_)
            | LogRecord::Rig(_) => None,
            LogRecord::Encoders(r) => Some(r.stamp_ns),
            LogRecord::Sonar(r) => Some(r.stamp_ns),
            LogRecord::Wheels(r) => Some(r.stamp_ns),
            LogRecord::State(r) => Some(r.stamp_ns),
            LogRecord::Truth(r) => Some(r.stamp_ns),
            LogRecord::Echo(r) => Some(r.stamp_ns),
            LogRecord::Passage(r) => Some(r.stamp_ns),
        }
    }

    /// The JSON message body.
    pub(crate) fn to_json(&self) -> serde_json::Result<Vec<u8>> {
        match self {
            LogRecord::Vehicle(r) => serde_json::to_vec(r),
            LogRecord::Commands(r) => serde_json::to_vec(r),
            LogRecord::Boards(r) => serde_json::to_vec(r),
            LogRecord::Run(r) => serde_json::to_vec(r),
            LogRecord::Encoders(r) => serde_json::to_vec(r),
            LogRecord::Sonar(r) => serde_json::to_vec(r),
            LogRecord::Wheels(r) => serde_json::to_vec(r),
            LogRecord::State(r) => serde_json::to_vec(r),
            LogRecord::Truth(r) => serde_json::to_vec(r),
            LogRecord::Echo(r) => serde_json::to_vec(r),
            LogRecord::Passage(r) => serde_json::to_vec(r),
            LogRecord::Rig(r) => serde_json::to_vec(r),
        }
    }

    /// Decode a JSON message body of channel `topic`.
    pub(crate) fn from_json(topic: Topic, data: &[u8]) -> serde_json::Result<Self> {
        Ok(match topic {
            Topic::Vehicle => LogRecord::Vehicle(Box::new(serde_json::from_slice(data)?)),
            Topic::Commands => LogRecord::Commands(serde_json::from_slice(data)?),
            Topic::Boards => LogRecord::Boards(serde_json::from_slice(data)?),
            Topic::Run => LogRecord::Run(serde_json::from_slice(data)?),
            Topic::Encoders => LogRecord::Encoders(serde_json::from_slice(data)?),
            Topic::Sonar => LogRecord::Sonar(serde_json::from_slice(data)?),
            Topic::Wheels => LogRecord::Wheels(serde_json::from_slice(data)?),
            Topic::State => LogRecord::State(serde_json::from_slice(data)?),
            Topic::Truth => LogRecord::Truth(serde_json::from_slice(data)?),
            Topic::Echoes => LogRecord::Echo(serde_json::from_slice(data)?),
            Topic::Passages => LogRecord::Passage(serde_json::from_slice(data)?),
            Topic::Rig => LogRecord::Rig(Box::new(serde_json::from_slice(data)?)),
        })
    }
}

/// A record with the MCAP log time it was written at.
#[derive(Debug, Clone, PartialEq)]
pub struct TimedRecord {
    pub log_time_ns: u64,
    pub record: LogRecord,
}
