//! `/sim/rig`: the rig as it physically is, recorded apart from the
//! configuration the core believes (issue 24).
//!
//! A simulated log holds two descriptions of one vehicle. `/agv/vehicle`,
//! `/agv/boards` and the run record's calibration are the *belief*: what
//! the core was configured with and compensates by. [`RigRecord`] is the
//! *rig*: where each sensor truly sits and looks, where each board truly
//! stands, the true air temperature, wheel diameters and wheelbase, and the
//! sonar characterisation and noise law the simulated transducers follow.
//! The default rig equals the belief; a scenario's `[rig]` table and its
//! `[sonar]`/`[odometry]` sections make it differ.
//!
//! Invariant: validation (`agv_validate::collect`) takes every true
//! position it scores against — sensor poses, board lines, notch centres —
//! from this record and the truth channels, never from the belief, so that
//! a core that mis-believes its rig can fail its checks.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::board::BoardMap;
use crate::geometry::SensorMount;
use crate::sensor::SensorId;

/// The sonar's noise law on the rig (see `agv_sim::sonar`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct RigNoise {
    /// σ of a raw reading over the characterisation's filtered σ
    /// (Table 4.2): 3 makes the filtered σ the table's (eq. 4.5).
    pub raw_to_filtered_sigma: f64,
    /// Degrees of freedom of Student-t raw noise scaled to the same σ
    /// (heavy tails); absent: Gaussian.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub student_t_nu: Option<u32>,
    /// Lag-one autocorrelation of the raw noise, per transmit (AR(1)); 0:
    /// white.
    pub raw_ar_coefficient: f64,
    /// Probability per transmit of a spurious low reading, front sensors
    /// (§8.3).
    pub spurious_low_rate: f64,
}

/// `/sim/rig`: the physical rig of a simulated run (module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct RigRecord {
    /// The scenario the run came from (its file stem): validation gives
    /// each scenario its own gate verdict.
    pub scenario: String,
    /// Each sensor's true mount, in the order of [`SensorId::ALL`].
    pub mounts: Vec<SensorMount>,
    /// The boards as they physically stand; board `k` here is board `k`
    /// of the belief's `/agv/boards`, as surveyed.
    pub boards: BoardMap,
    /// The sonar characterisation the transducers follow (the set's name)
    /// and the noise law on top of it.
    pub characterisation: String,
    pub noise: RigNoise,
    /// True air temperature (eq. 4.4).
    pub air_temperature_c: f64,
    /// True wheel diameters and wheelbase at the start of the run.
    pub left_wheel_diameter_m: f64,
    pub right_wheel_diameter_m: f64,
    pub wheelbase_m: f64,
}

impl RigRecord {
    /// The true mount of `sensor`, if recorded.
    pub fn mount(&self, sensor: SensorId) -> Option<SensorMount> {
        self.mounts.iter().copied().find(|m| m.sensor == sensor)
    }
}
