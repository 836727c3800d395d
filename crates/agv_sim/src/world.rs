//! The rig: true vehicle state plus the sensor models, advanced one
//! control interval at a time (thesis 3.4.1, 6.2, 6.17).
//!
//! Time: frame `k` is stamped `k · T_s` (`Timing::control_interval_s`);
//! frame 0 ([`Rig::initial_frame`]) is the encoder latch at power-up.
//! Sonar transmits lie on the global grid `m · T_tx`
//! (`Timing::sonar_interval_s`); frame `k` carries every transmit in
//! `((k−1)·T_s, k·T_s]` — ten per enabled sensor on the rig — in time
//! order, the sensors of one (common-start) transmit in `SensorId::ALL`
//! order. Encoders are latched at the frame's stamp.
//!
//! Invariants: a run is a pure function of ([`RigSetup`], the wheel
//! commands, the characterisation); nothing here reads a clock or does I/O.

use agv_types::config::{ConfigError, Issues, Validate};
use agv_types::{
    BoardMap, ControlFrame, EncoderSample, Pose, SensorId, SonarEcho, VehicleConfig, WheelOutput,
};

use crate::encoders::{Encoder, Wheel};
use crate::faults::Faults;
use crate::sonar::{Characterisation, Face, Reflector, SonarArray, SonarNoise};
use crate::vehicle::{Drive, OdometryErrors};

/// Everything a rig is built from (the scenario, resolved).
#[derive(Debug, Clone, PartialEq)]
pub struct RigSetup {
    pub vehicle: VehicleConfig,
    pub boards: BoardMap,
    /// True initial pose.
    pub initial_pose: Pose,
    pub odometry: OdometryErrors,
    pub sonar: SonarNoise,
    pub faults: Faults,
    pub seed: u64,
    /// Encoder counter values at power-up (left, right).
    pub initial_counters: (u32, u32),
}

impl RigSetup {
    /// A setup with the given vehicle and boards, no errors or faults.
    pub fn ideal(vehicle: VehicleConfig, boards: BoardMap, initial_pose: Pose, seed: u64) -> Self {
        Self {
            vehicle,
            boards,
            initial_pose,
            odometry: OdometryErrors::default(),
            sonar: SonarNoise::default(),
            faults: Faults::default(),
            seed,
            initial_counters: (0, 0),
        }
    }

    /// Validate every part; `source` names the setup in the error.
    pub fn check(&self, source: &str) -> Result<(), ConfigError> {
        let mut i = Issues::default();
        i.section("vehicle", |i| self.vehicle.validate(i));
        i.section("initial_pose", |i| {
            i.finite("x_m", self.initial_pose.x_m);
            i.finite("y_m", self.initial_pose.y_m);
            i.finite("heading_rad", self.initial_pose.heading_rad);
        });
        i.section("odometry", |i| self.odometry.validate(i));
        i.section("sonar", |i| self.sonar.validate(i));
        i.section("faults", |i| self.faults.validate(i));
        i.into_result(source)
    }
}

/// Ground truth at a control tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Truth {
    pub stamp_ns: u64,
    pub pose: Pose,
    /// Cumulative signed wheel revolutions × true circumference.
    pub left_rolled_m: f64,
    pub right_rolled_m: f64,
    /// Cumulative signed floor-plane travel of each wheel.
    pub left_ground_m: f64,
    pub right_ground_m: f64,
    /// A motor stalled in the interval ending here (7.6).
    pub left_stalled: bool,
    pub right_stalled: bool,
    /// The wheel command was not finite; the wheel got no steps.
    pub command_rejected: bool,
}

/// The simulated rig.
#[derive(Debug)]
pub struct Rig {
    drive: Drive,
    left_encoder: Encoder,
    right_encoder: Encoder,
    sonar: SonarArray,
    boards: Vec<Reflector>,
    faults: Faults,
    characterisation: Box<dyn Characterisation>,
    interval_ns: u64,
    transmit_ns: u64,
    stamp_ns: u64,
    last: Truth,
}

fn ns_to_s(ns: u64) -> f64 {
    ns as f64 * 1e-9
}

impl Rig {
    /// Build a rig; the setup is validated first.
    pub fn new(
        setup: &RigSetup,
        characterisation: Box<dyn Characterisation>,
    ) -> Result<Self, ConfigError> {
        setup.check("rig setup")?;
        let v = &setup.vehicle;
        let drive =
            Drive::new(&v.geometry, &v.drive, &setup.odometry, setup.initial_pose, setup.seed);
        let mut left_encoder = Encoder::new(
            v.geometry.counts_per_rev,
            v.geometry.counter_bits,
            setup.initial_counters.0,
        );
        let mut right_encoder = Encoder::new(
            v.geometry.counts_per_rev,
            v.geometry.counter_bits,
            setup.initial_counters.1,
        );
        left_encoder.latch(0.0, false);
        right_encoder.latch(0.0, false);
        let last = Truth {
            stamp_ns: 0,
            pose: drive.pose(),
            left_rolled_m: 0.0,
            right_rolled_m: 0.0,
            left_ground_m: 0.0,
            right_ground_m: 0.0,
            left_stalled: false,
            right_stalled: false,
            command_rejected: false,
        };
        Ok(Self {
            drive,
            left_encoder,
            right_encoder,
            sonar: SonarArray::new(&v.geometry, &v.timing, &v.sonar, &setup.sonar, setup.seed),
            boards: setup
                .boards
                .boards
                .iter()
                .map(|b| Reflector::Face(Face::from_board(b)))
                .collect(),
            faults: setup.faults.clone(),
            characterisation,
            interval_ns: v.timing.control_interval_ns().max(1),
            transmit_ns: ((v.timing.sonar_interval_s * 1e9).round() as u64).max(1),
            stamp_ns: 0,
            last,
        })
    }

    /// Frame 0: the encoder counters at power-up, no echoes.
    pub fn initial_frame(&self) -> ControlFrame {
        ControlFrame { stamp_ns: 0, encoders: self.encoder_sample(), echoes: Vec::new() }
    }

    /// Ground truth at the latest tick.
    pub fn truth(&self) -> Truth {
        self.last
    }

    pub fn stamp_ns(&self) -> u64 {
        self.stamp_ns
    }

    pub fn sonar(&self) -> &SonarArray {
        &self.sonar
    }

    /// Every reflector present at `t_s`: boards, obstacles, people.
    pub fn reflectors_at(&self, t_s: f64) -> Vec<Reflector> {
        self.boards.iter().cloned().chain(self.faults.reflectors_at(t_s)).collect()
    }

    /// The noise-free echo `sensor` would see at `pose` and time `t_s`.
    pub fn expected_echo(
        &self,
        sensor: SensorId,
        pose: Pose,
        t_s: f64,
    ) -> Option<crate::sonar::EchoSource> {
        self.sonar.expected(sensor, pose, &self.reflectors_at(t_s), self.characterisation.as_ref())
    }

    fn encoder_sample(&self) -> EncoderSample {
        EncoderSample {
            stamp_ns: self.stamp_ns,
            left_counter: self.left_encoder.value(),
            right_counter: self.right_encoder.value(),
        }
    }

    /// Advance one control interval with `wheels` applied throughout;
    /// returns the frame the core consumes at the new tick and the truth.
    pub fn step(&mut self, wheels: WheelOutput) -> (ControlFrame, Truth) {
        let start_ns = self.stamp_ns;
        let end_ns = start_ns.saturating_add(self.interval_ns);
        let first = start_ns / self.transmit_ns + 1;
        let last = end_ns / self.transmit_ns;
        let transmit_times_ns: Vec<u64> = (first..=last).map(|m| m * self.transmit_ns).collect();
        let offsets_s: Vec<f64> =
            transmit_times_ns.iter().map(|&t| ns_to_s(t - start_ns)).collect();
        let motion = self.drive.advance(wheels, ns_to_s(end_ns - start_ns), &offsets_s);

        let enabled: Vec<SensorId> =
            SensorId::ALL.into_iter().filter(|&s| self.sonar.is_enabled(s)).collect();
        let mut echoes = Vec::with_capacity(transmit_times_ns.len() * enabled.len());
        for (&t_ns, &pose) in transmit_times_ns.iter().zip(&motion.sampled_poses) {
            let t_s = ns_to_s(t_ns);
            let reflectors = self.reflectors_at(t_s);
            for &sensor in &enabled {
                let silent = self.faults.sonar_silent(sensor, t_s);
                let tof_ticks = self.sonar.transmit(
                    sensor,
                    pose,
                    &reflectors,
                    self.characterisation.as_ref(),
                    silent,
                );
                echoes.push(SonarEcho { stamp_ns: t_ns, sensor, tof_ticks });
            }
        }

        let (from_s, to_s) = (ns_to_s(start_ns), ns_to_s(end_ns));
        let (left_rev, right_rev) = self.drive.wheel_revolutions();
        self.left_encoder.latch(left_rev, self.faults.encoder_frozen(Wheel::Left, from_s, to_s));
        self.right_encoder.latch(right_rev, self.faults.encoder_frozen(Wheel::Right, from_s, to_s));
        self.stamp_ns = end_ns;

        let (left_rolled_m, right_rolled_m) = self.drive.rolled_m();
        let (left_ground_m, right_ground_m) = self.drive.ground_m();
        self.last = Truth {
            stamp_ns: end_ns,
            pose: self.drive.pose(),
            left_rolled_m,
            right_rolled_m,
            left_ground_m,
            right_ground_m,
            left_stalled: motion.left_stalled,
            right_stalled: motion.right_stalled,
            command_rejected: motion.command_rejected,
        };
        let frame = ControlFrame { stamp_ns: end_ns, encoders: self.encoder_sample(), echoes };
        (frame, self.last)
    }
}
