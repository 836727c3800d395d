//! The rig: true vehicle state plus the sensor models, advanced one
//! control interval at a time (thesis §3.4.1, §6.2, §6.17).
//!
//! Time: frame `k` is stamped `k · T_s` (`Timing::control_interval_s`);
//! frame 0 ([`Rig::initial_frame`]) is the encoder latch at power-up.
//! Sonar transmits lie on the global grid `m · T_tx`
//! (`Timing::sonar_interval_s`); frame `k` carries every transmit in
//! `[(k−1)·T_s, k·T_s)` — ten per enabled sensor on the rig — in time
//! order, the sensors of one (common-start) transmit in `SensorId::ALL`
//! order. (A transmit at the tick itself cannot have echoed by then; it
//! belongs to the next frame, as `agv_log::assemble_frames` groups them.)
//! Encoders are latched at the frame's stamp.
//!
//! Invariants: a run is a pure function of ([`RigSetup`], the wheel
//! commands, the characterisation); nothing here reads a clock or does I/O.

use std::collections::BTreeMap;

use agv_types::config::{ConfigError, Issues, Validate};
use agv_types::{
    BoardMap, ControlFrame, EchoTruth, EncoderSample, NotchPassage, Pose, SensorId, SonarEcho,
    VehicleConfig, WheelOutput,
};

use crate::encoders::{Encoder, Wheel};
use crate::faults::Faults;
use crate::rig::MountOffset;
use crate::rng::{SimRng, stream};
use crate::scenario::validate_board;
use crate::sonar::{Characterisation, Face, Foot, Reflector, SonarArray, SonarNoise};
use crate::vehicle::{Drive, OdometryErrors};

/// Everything a rig is built from (the scenario, resolved).
#[derive(Debug, Clone, PartialEq)]
pub struct RigSetup {
    /// The vehicle as built: its geometry places the sensors (with
    /// `mount_offsets`), its timing and sonar settings drive the rig.
    pub vehicle: VehicleConfig,
    /// The boards as they physically stand (`crate::rig`).
    pub boards: BoardMap,
    /// Each sensor's true mount less the one `vehicle` places
    /// ([`RigSetup::mounts`]).
    pub mount_offsets: BTreeMap<SensorId, MountOffset>,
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
            mount_offsets: BTreeMap::new(),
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
        for (k, b) in self.boards.boards.iter().enumerate() {
            i.section(&format!("boards[{k}]"), |i| validate_board(b, i));
        }
        for (sensor, offset) in &self.mount_offsets {
            i.section(&format!("rig.mounts.{}", sensor.name()), |i| offset.validate(i));
        }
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
    /// A motor stalled in the interval ending here (§7.6).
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
    /// Each wheel's rotation at power-up past a count edge (revolutions).
    encoder_phase_rev: [f64; 2],
    sonar: SonarArray,
    boards: Vec<Reflector>,
    faults: Faults,
    characterisation: Box<dyn Characterisation>,
    interval_ns: u64,
    transmit_ns: u64,
    stamp_ns: u64,
    last: Truth,
    transmits: Vec<(u64, Pose)>,
    /// Notch centres of each board (in board-map order).
    board_notches_m: Vec<Vec<f64>>,
    /// Ground truth of the latest interval's sonar.
    sonar_truth: SonarTruth,
    /// The last beam foot of each (corner sensor, board), for passages.
    last_feet: Vec<Option<(u64, Foot)>>,
}

/// Ground truth of one interval's sonar (`/sim/echoes`,
/// `/sim/notch_passages`), in time order.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SonarTruth {
    /// One per echo of the frame, in the frame's order.
    pub echoes: Vec<EchoTruth>,
    /// The notch passages of the interval.
    pub passages: Vec<NotchPassage>,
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
        // The wheels' rotation at power-up, in revolutions past a count
        // edge (`OdometryErrors::random_encoder_phase`).
        let encoder_phase_rev = if setup.odometry.random_encoder_phase {
            let mut rng = SimRng::stream(setup.seed, stream::ENCODER_PHASE);
            let per_count = 1.0 / f64::from(v.geometry.counts_per_rev.max(1));
            [rng.uniform() * per_count, rng.uniform() * per_count]
        } else {
            [0.0; 2]
        };
        left_encoder.latch(encoder_phase_rev[0], false);
        right_encoder.latch(encoder_phase_rev[1], false);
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
            encoder_phase_rev,
            sonar: SonarArray::new(setup.mounts(), &v.timing, &v.sonar, &setup.sonar, setup.seed),
            boards: setup
                .boards
                .boards
                .iter()
                .enumerate()
                .map(|(k, b)| Reflector::Face(Face::from_board(k, b)))
                .collect(),
            faults: setup.faults.clone(),
            characterisation,
            interval_ns: v.timing.control_interval_ns().max(1),
            transmit_ns: ((v.timing.sonar_interval_s * 1e9).round() as u64).max(1),
            stamp_ns: 0,
            last,
            transmits: Vec::new(),
            board_notches_m: setup
                .boards
                .boards
                .iter()
                .map(|b| b.notch_centres_m.clone())
                .collect(),
            sonar_truth: SonarTruth::default(),
            last_feet: vec![None; SensorId::ALL.len() * setup.boards.boards.len()],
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

    /// Stamp and true vehicle pose of every transmit of the latest
    /// interval (for ground truth of sonar processing, e.g. with
    /// [`Rig::expected_echo`]).
    pub fn transmit_poses(&self) -> &[(u64, Pose)] {
        &self.transmits
    }

    /// Ground truth of the latest interval's sonar readings and notch
    /// passages.
    pub fn sonar_truth(&self) -> &SonarTruth {
        &self.sonar_truth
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

    /// Record the notch centres the beam foot of `sensor` crossed since
    /// its previous transmit (`/sim/notch_passages`): the foot moves
    /// between transmits by ≤ 5 mm at 0.5 m/s, so the crossing instant is
    /// interpolated linearly.
    fn track_passages(
        &mut self,
        t_ns: u64,
        sensor: SensorId,
        pose: Pose,
        out: &mut Vec<NotchPassage>,
    ) {
        let at = self.sonar.mount(sensor).placed(pose);
        let (position, axis) = ((at.x_m, at.y_m), (at.beam_unit_x, at.beam_unit_y));
        let n_boards = self.board_notches_m.len();
        for (b, reflector) in self.boards.iter().enumerate() {
            let Reflector::Face(face) = reflector else { continue };
            let slot = crate::sonar::sensor_index(sensor) * n_boards + b;
            let foot = face.foot(position, axis);
            let previous = self.last_feet.get(slot).copied().flatten();
            if let Some(entry) = self.last_feet.get_mut(slot) {
                *entry = foot.map(|f| (t_ns, f));
            }
            let (Some((t0_ns, f0)), Some(f1)) = (previous, foot) else { continue };
            let Some(centres) = self.board_notches_m.get(b) else { continue };
            for (notch, &c) in centres.iter().enumerate() {
                let crossed =
                    (f0.along_m < c && f1.along_m >= c) || (f0.along_m > c && f1.along_m <= c);
                if !crossed {
                    continue;
                }
                let w = (c - f0.along_m) / (f1.along_m - f0.along_m);
                let stamp_ns = t0_ns + ((t_ns - t0_ns) as f64 * w).round() as u64;
                let true_range_m = f0.range_m + w * (f1.range_m - f0.range_m);
                let incidence_rad = f0.incidence_rad + w * (f1.incidence_rad - f0.incidence_rad);
                let visible = self.characterisation.offset_m(true_range_m, incidence_rad).is_some();
                out.push(NotchPassage {
                    stamp_ns,
                    sensor,
                    board: b,
                    notch,
                    along_m: c,
                    true_range_m,
                    incidence_rad,
                    visible,
                });
            }
        }
        out.sort_by_key(|p| p.stamp_ns);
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
        // Transmits at m·T_tx with start ≤ m·T_tx < end.
        let first = start_ns.div_ceil(self.transmit_ns);
        let last = end_ns.saturating_sub(1) / self.transmit_ns;
        let transmit_times_ns: Vec<u64> = (first..=last).map(|m| m * self.transmit_ns).collect();
        let offsets_s: Vec<f64> =
            transmit_times_ns.iter().map(|&t| ns_to_s(t - start_ns)).collect();
        let motion = self.drive.advance(wheels, ns_to_s(end_ns - start_ns), &offsets_s);

        let enabled: Vec<SensorId> =
            SensorId::ALL.into_iter().filter(|&s| self.sonar.is_enabled(s)).collect();
        let mut echoes = Vec::with_capacity(transmit_times_ns.len() * enabled.len());
        let mut truth =
            SonarTruth { echoes: Vec::with_capacity(echoes.capacity()), passages: Vec::new() };
        for (&t_ns, &pose) in transmit_times_ns.iter().zip(&motion.sampled_poses) {
            let t_s = ns_to_s(t_ns);
            let reflectors = self.reflectors_at(t_s);
            for &sensor in &enabled {
                let silent = self.faults.sonar_silent(sensor, t_s);
                let t = self.sonar.transmit_with_truth(
                    t_ns,
                    sensor,
                    pose,
                    &reflectors,
                    self.characterisation.as_ref(),
                    silent,
                );
                echoes.push(SonarEcho { stamp_ns: t_ns, sensor, tof_ticks: t.tof_ticks });
                truth.echoes.push(t.truth);
                if sensor != SensorId::Obstacle {
                    self.track_passages(t_ns, sensor, pose, &mut truth.passages);
                }
            }
        }
        self.sonar_truth = truth;

        let (from_s, to_s) = (ns_to_s(start_ns), ns_to_s(end_ns));
        let (left_rev, right_rev) = self.drive.wheel_revolutions();
        let [left_phase, right_phase] = self.encoder_phase_rev;
        self.left_encoder
            .latch(left_rev + left_phase, self.faults.encoder_frozen(Wheel::Left, from_s, to_s));
        self.right_encoder
            .latch(right_rev + right_phase, self.faults.encoder_frozen(Wheel::Right, from_s, to_s));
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
        self.transmits = transmit_times_ns.into_iter().zip(motion.sampled_poses).collect();
        let frame = ControlFrame { stamp_ns: end_ns, encoders: self.encoder_sample(), echoes };
        (frame, self.last)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::faults::{Crossing, EncoderDropout, SonarDropout};
    use crate::run::{Driver, run};
    use crate::test_support::Analytic;
    use agv_types::Board;

    fn boards() -> BoardMap {
        // A board 0.5 m to the right of a path along +X, from x = −0.5 (the
        // rear sensors sit s_r behind the reference point at x = 0).
        BoardMap {
            boards: vec![Board {
                name: "b".into(),
                start_x_m: -0.5,
                start_y_m: 0.9,
                heading_rad: 0.0,
                length_m: 5.0,
                notch_centres_m: vec![1.5, 2.5, 3.5, 4.5],
                notch_length_m: 0.10,
                notch_depth_m: 0.04,
            }],
        }
    }

    fn noisy_setup(seed: u64) -> RigSetup {
        let mut s = RigSetup::ideal(VehicleConfig::default(), boards(), Pose::default(), seed);
        s.odometry.random_travel_sigma = 0.002;
        s.odometry.unevenness.amplitude = 0.01;
        s.sonar.spurious_low_rate = 0.01;
        s
    }

    fn rig(setup: &RigSetup) -> Rig {
        Rig::new(setup, Box::new(Analytic)).unwrap()
    }

    fn straight(steps_per_s: f64) -> WheelOutput {
        WheelOutput { left_steps_per_s: steps_per_s, right_steps_per_s: steps_per_s }
    }

    /// 0.2 m/s in steps/s for the default vehicle.
    fn v02() -> f64 {
        let g = agv_types::config::Geometry::default();
        0.2 / (std::f64::consts::PI * g.wheel_diameter_m() / (200.0 * 36.0 / 7.0))
    }

    #[test]
    fn frames_carry_ten_transmits_per_enabled_sensor_in_time_order() {
        let mut setup = noisy_setup(1);
        setup.sonar.enabled = vec![SensorId::RearRight, SensorId::FrontRight];
        let mut r = rig(&setup);
        assert_eq!(r.initial_frame().stamp_ns, 0);
        for k in 1..=3u64 {
            let (frame, truth) = r.step(straight(v02()));
            assert_eq!(frame.stamp_ns, k * 100_000_000);
            assert_eq!(frame.encoders.stamp_ns, frame.stamp_ns);
            assert_eq!(truth.stamp_ns, frame.stamp_ns);
            assert_eq!(frame.echoes.len(), 20);
            for (j, pair) in frame.echoes.chunks(2).enumerate() {
                let t = (k - 1) * 100_000_000 + j as u64 * 10_000_000;
                assert_eq!(pair[0].stamp_ns, t);
                assert_eq!(pair[1].stamp_ns, t);
                assert_eq!(
                    (pair[0].sensor, pair[1].sensor),
                    (SensorId::RearRight, SensorId::FrontRight)
                );
            }
            let poses = r.transmit_poses();
            assert_eq!(poses.len(), 10);
            assert_eq!(poses[0].0, frame.stamp_ns - 100_000_000);
            assert_eq!(poses[9].0, frame.stamp_ns - 10_000_000);
            // The board is 0.5 m from the right sensors: echoes come back.
            assert!(frame.echoes.iter().filter(|e| e.tof_ticks.is_some()).count() >= 18);
        }
    }

    fn frames(seed: u64, n: usize) -> Vec<(ControlFrame, Truth)> {
        let mut r = rig(&noisy_setup(seed));
        (0..n)
            .map(|k| {
                r.step(WheelOutput {
                    left_steps_per_s: v02() + (k % 7) as f64,
                    right_steps_per_s: v02(),
                })
            })
            .collect()
    }

    #[test]
    fn same_seed_same_run_different_seed_different_run() {
        let a = frames(11, 60);
        let b = frames(11, 60);
        let c = frames(12, 60);
        assert_eq!(a, b);
        assert_ne!(
            a.iter().map(|f| &f.0).collect::<Vec<_>>(),
            c.iter().map(|f| &f.0).collect::<Vec<_>>()
        );
        assert_ne!(a.last().unwrap().1.pose, c.last().unwrap().1.pose);
    }

    /// `random_encoder_phase`: the counts are the floor of the rotation
    /// plus a seeded phase under one count, so a seed moves each count's
    /// edges; off, they are the floor of the rotation (the default).
    #[test]
    fn a_random_encoder_phase_moves_the_count_edges_by_seed() {
        let counts = |seed: u64, phase: bool| -> Vec<(u32, f64)> {
            let mut setup = noisy_setup(seed);
            setup.odometry.random_travel_sigma = 0.0;
            setup.odometry.random_encoder_phase = phase;
            let k_dr = setup.vehicle.geometry.metres_per_count;
            let mut r = rig(&setup);
            assert_eq!(r.initial_frame().encoders.left_counter, 0, "a phase under one count");
            (0..40)
                .map(|_| {
                    let (frame, truth) = r.step(straight(0.37 * v02()));
                    (frame.encoders.left_counter, truth.left_rolled_m / k_dr)
                })
                .collect()
        };
        let (off, a, b) = (counts(1, false), counts(1, true), counts(2, true));
        for (c, rolled) in &off {
            assert_eq!(f64::from(*c), rolled.floor(), "off: the floor of the rotation");
        }
        for run in [&a, &b] {
            for (c, rolled) in run.iter() {
                let c = f64::from(*c);
                assert!(c >= rolled.floor() && c <= rolled.floor() + 1.0, "{c} vs {rolled}");
            }
        }
        assert_ne!(a, b, "two seeds, two phases");
        assert_ne!(a, off);
    }

    #[test]
    fn encoder_counts_match_true_rotation_within_one_count() {
        let mut setup = noisy_setup(3);
        setup.initial_counters = (65_000, 100);
        let k_dr = setup.vehicle.geometry.metres_per_count;
        let mut r = rig(&setup);
        let start = r.initial_frame().encoders;
        let (mut left_total, mut right_total) = (0i64, 0i64);
        let mut prev = start;
        for k in 0..120 {
            // Forwards, a right turn, then backwards through the start.
            let w = match k {
                0..=39 => straight(v02()),
                40..=59 => {
                    WheelOutput { left_steps_per_s: 1.3 * v02(), right_steps_per_s: 0.7 * v02() }
                }
                _ => straight(-1.5 * v02()),
            };
            let (frame, truth) = r.step(w);
            let wrap = |now: u32, before: u32| i64::from(now.wrapping_sub(before) as u16 as i16);
            left_total += wrap(frame.encoders.left_counter, prev.left_counter);
            right_total += wrap(frame.encoders.right_counter, prev.right_counter);
            prev = frame.encoders;
            // Nominal diameters: rolled distance / k_dr = true counts.
            assert!((left_total as f64 - truth.left_rolled_m / k_dr).abs() < 1.0 + 1e-9, "{k}");
            assert!((right_total as f64 - truth.right_rolled_m / k_dr).abs() < 1.0 + 1e-9, "{k}");
            assert!(frame.encoders.left_counter < 65_536);
        }
        assert!(left_total < 0, "ended behind the start");
    }

    #[test]
    fn encoder_and_sonar_dropouts_follow_their_windows() {
        let mut setup = noisy_setup(4);
        setup.faults.encoder_dropouts.push(EncoderDropout {
            wheel: Wheel::Left,
            start_s: 0.25,
            end_s: 0.45,
        });
        setup.faults.sonar_dropouts.push(SonarDropout {
            sensor: SensorId::FrontRight,
            start_s: 0.2,
            end_s: 0.3,
        });
        let mut r = rig(&setup);
        let mut counters = vec![r.initial_frame().encoders];
        let mut silent = Vec::new();
        for _ in 0..6 {
            let (f, _) = r.step(straight(v02()));
            counters.push(f.encoders);
            silent.extend(
                f.echoes
                    .iter()
                    .filter(|e| e.sensor == SensorId::FrontRight)
                    .map(|e| (e.stamp_ns, e.tof_ticks.is_none())),
            );
        }
        // Intervals (0.2, 0.3], (0.3, 0.4], (0.4, 0.5] overlap the window.
        assert_ne!(counters[2].left_counter, counters[1].left_counter);
        assert_eq!(counters[3].left_counter, counters[2].left_counter);
        assert_eq!(counters[5].left_counter, counters[2].left_counter);
        assert_ne!(counters[6].left_counter, counters[5].left_counter);
        assert_ne!(counters[5].right_counter, counters[2].right_counter);
        for (t_ns, none) in silent {
            let t = t_ns as f64 * 1e-9;
            if (0.2..0.3).contains(&(t + 1e-12)) && t < 0.3 - 1e-12 {
                assert!(none, "{t}");
            }
        }
    }

    #[test]
    fn a_person_crossing_shortens_the_readings_for_a_while() {
        let mut setup = RigSetup::ideal(VehicleConfig::default(), boards(), Pose::default(), 2);
        setup.sonar.enabled = vec![SensorId::FrontRight];
        // Stands still between the front-right sensor (0.8, 0.4) and the
        // board (y = 0.9) from 0.3 s to 0.6 s.
        setup.faults.crossings.push(Crossing {
            from_x_m: 0.8,
            from_y_m: 0.72,
            to_x_m: 0.8,
            to_y_m: 0.72,
            radius_m: 0.1,
            start_s: 0.3,
            end_s: 0.6,
        });
        let mut r = rig(&setup);
        let mut seen = Vec::new();
        for _ in 0..8 {
            let (f, _) = r.step(straight(0.0));
            seen.extend(f.echoes.iter().map(|e| (e.stamp_ns as f64 * 1e-9, e.tof_ticks.unwrap())));
        }
        let v = agv_guidance::sound::speed_of_sound_m_s(16.0).unwrap();
        for (t, ticks) in seen {
            let range = agv_guidance::sound::tof_ticks_to_range_m(ticks, 0.8e6, v).unwrap();
            if (0.3..0.6 - 1e-9).contains(&t) {
                assert!(range < 0.3, "{t}: {range}");
            } else {
                assert!(range > 0.5, "{t}: {range}");
            }
        }
    }

    #[test]
    fn obstacle_sensor_ranges_an_obstacle_ahead() {
        let mut setup =
            RigSetup::ideal(VehicleConfig::default(), BoardMap::default(), Pose::default(), 2);
        setup.sonar.enabled = vec![SensorId::Obstacle];
        setup.faults.obstacles.push(crate::faults::Obstacle {
            x0_m: 1.4,
            y0_m: -0.3,
            x1_m: 1.4,
            y1_m: 0.3,
            radius_m: 0.0,
        });
        let mut r = rig(&setup);
        let (f, _) = r.step(straight(0.0));
        let e = r.expected_echo(SensorId::Obstacle, Pose::default(), 0.05).unwrap();
        assert!((e.true_range_m - 0.6).abs() < 1e-12);
        assert!(f.echoes.iter().all(|e| e.tof_ticks.is_some()));
    }

    struct Counted(usize);
    impl Driver for Counted {
        fn step(&mut self, _: &ControlFrame) -> Option<WheelOutput> {
            self.0 = self.0.checked_sub(1)?;
            Some(straight(500.0))
        }
    }

    #[test]
    fn run_stops_when_the_driver_is_done_or_at_max_frames() {
        let mut r = rig(&noisy_setup(5));
        let mut seen = 0;
        let s = run(&mut r, &mut Counted(7), 100, |_, f, t| {
            seen += 1;
            assert_eq!(f.stamp_ns, t.stamp_ns);
        });
        assert_eq!((s.frames, s.finished, seen), (7, true, 7));
        let mut r = rig(&noisy_setup(5));
        let s = run(&mut r, &mut Counted(70), 10, |_, _, _| {});
        assert_eq!((s.frames, s.finished), (10, false));
        assert_eq!(r.stamp_ns(), 1_000_000_000);
    }

    #[test]
    fn invalid_setups_are_refused() {
        let mut setup = noisy_setup(1);
        setup.odometry.left_diameter_scale = f64::NAN;
        setup.initial_pose.x_m = f64::INFINITY;
        setup.boards.boards[0].notch_depth_m = -0.04;
        let err = Rig::new(&setup, Box::new(Analytic)).unwrap_err().to_string();
        assert!(
            err.contains("odometry.left_diameter_scale") && err.contains("initial_pose.x_m"),
            "{err}"
        );
    }

    #[test]
    fn absurd_commands_do_not_panic() {
        let mut r = rig(&noisy_setup(6));
        for w in [1e300, -1e300, f64::NAN, f64::INFINITY, 0.0, 1e12] {
            let (f, t) = r.step(WheelOutput { left_steps_per_s: w, right_steps_per_s: -w });
            assert_eq!(f.echoes.len(), 50);
            assert_eq!(t.command_rejected, !w.is_finite());
        }
    }
}
