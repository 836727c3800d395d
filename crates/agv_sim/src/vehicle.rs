//! True kinematics of the differential drive (thesis §3.2, §4.4.1, §5.6, §5.8,
//! §6.16, §7.6).
//!
//! The rig's two rear wheels are driven by 200-step stepper motors geared
//! 7:36 (§3.2); the commanded step rates (`WheelOutput`, signed steps/s) are
//! constant over a control interval. This module turns them into the true
//! motion of the reference point (midway between the drive wheels, §5.8),
//! with the odometric error sources of §4.4.1:
//!
//! 1. floor unevenness — a seeded, smooth, *repeatable* field over (X, Y)
//!    that shortens the ground travel of each wheel relative to its
//!    rotation ("an apparently random but monotonic increase in the
//!    travelling distance compared with that over a flat surface", §4.4.1);
//!    the same route gives the same error, as tables 8.1/8.2 show;
//! 2. wheel slip on tight curvatures — a fraction of the wheel-speed
//!    difference is lost, growing with |κ|;
//! 3. true wheel diameters and wheelbase differing from the nominal ones
//!    (optionally one wheel's diameter changing at a given time, a load or
//!    tyre change: [`DiameterStep`]);
//! 4. quantisation is the encoders' business (`encoders.rs`);
//!
//! plus an optional per-interval random travel error and stepper stall
//! (§7.6): a wheel whose step rate changes by more than a limit in one
//! interval loses its steps for that interval.
//!
//! Invariants: the wheel *rotation* (what the encoders see) is the
//! commanded steps actually delivered; the *ground* travel of each wheel is
//! rotation × true circumference × slip × unevenness; the pose is advanced
//! by exact constant-curvature arcs over sub-steps of at most 1 ms, so with
//! a flat floor and no slip the pose equals the analytic arc exactly (up to
//! rounding). Heading is kept in `[0, 2π)`.
//!
//! The *nominal* vehicle is `Geometry::metres_per_count` (the wheel
//! diameter, §5.3) and `Geometry::wheelbase_m`. The configuration's
//! odometric calibration factors (`diameter_ratio`, `wheelbase_scale`) are
//! the guidance core's belief about the vehicle and do not change the
//! simulated truth, so a calibrated configuration is judged against the
//! same true vehicle as the uncalibrated one.

use agv_types::Pose;
use agv_types::WheelOutput;
use agv_types::angle::wrap_two_pi;
use agv_types::config::{DriveConfig, Geometry, Issues, Validate};
use serde::{Deserialize, Serialize};

use crate::rng::{SimRng, splitmix64, stream};

/// Longest integration sub-step.
const MAX_SUBSTEP_S: f64 = 1e-3;

/// Seeded smooth floor-unevenness field (§4.4.1 item 1, §8.10.1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Unevenness {
    /// Largest fractional loss of ground travel (0.01 = a wheel covers up
    /// to 1 % less floor than its rotation suggests).
    pub amplitude: f64,
    /// Correlation length of the field (lattice spacing of the value
    /// noise). 0.5 m matches the laboratory's carpet tiles (§8.10.1).
    pub cell_m: f64,
    /// Seed of the floor itself, independent of the run seed: the floor
    /// is a property of the laboratory, so re-runs with other run seeds
    /// meet the same bumps (tables 8.1/8.2).
    pub floor_seed: u64,
}

impl Default for Unevenness {
    fn default() -> Self {
        Self { amplitude: 0.0, cell_m: 0.5, floor_seed: 0 }
    }
}

impl Validate for Unevenness {
    fn validate(&self, i: &mut Issues) {
        i.in_range("amplitude", self.amplitude, 0.0, 0.2);
        i.in_range("cell_m", self.cell_m, 0.01, 100.0);
    }
}

/// Stepper stall (§7.6): a wheel whose commanded step rate changes by more
/// than `max_step_rate_change_steps_per_s` from one interval to the next
/// delivers only `delivered_fraction` of its steps in that interval.
///
/// The thesis states the limit as a curvature change per interval (about
/// 0.8 m⁻¹ at 0.2 m/s); at constant base speed V the wheel step-rate
/// change is V·W_b·Δκ/2 × steps per metre, which also covers stalls from
/// abrupt speed changes. [`StallConfig::from_curvature_limit`] converts.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StallConfig {
    pub max_step_rate_change_steps_per_s: f64,
    #[serde(default)]
    pub delivered_fraction: f64,
}

impl StallConfig {
    /// The step-rate limit equivalent to a curvature change of
    /// `delta_curvature_per_m` per interval at base speed `speed_m_s`.
    pub fn from_curvature_limit(
        delta_curvature_per_m: f64,
        speed_m_s: f64,
        geometry: &Geometry,
        drive: &DriveConfig,
    ) -> Self {
        let wheel_delta_m_s = speed_m_s * geometry.wheelbase_m * delta_curvature_per_m / 2.0;
        let steps_per_m =
            steps_per_wheel_rev(drive) / (std::f64::consts::PI * geometry.wheel_diameter_m());
        Self {
            max_step_rate_change_steps_per_s: wheel_delta_m_s * steps_per_m,
            delivered_fraction: 0.0,
        }
    }
}

impl Validate for StallConfig {
    fn validate(&self, i: &mut Issues) {
        i.positive("max_step_rate_change_steps_per_s", self.max_step_rate_change_steps_per_s);
        i.in_range("delivered_fraction", self.delivered_fraction, 0.0, 1.0);
    }
}

/// Which drive wheel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Wheel {
    Left,
    Right,
}

/// A step change of one wheel's true diameter at a given time (a load or
/// tyre change; issue 11's tracking test): from `at_s` on, that wheel's
/// true diameter is multiplied by `scale` (on top of its
/// `*_diameter_scale`). The change takes effect at the first control
/// interval that starts at or after `at_s` (to 1 µs), so its time
/// resolution is the control interval. Deterministic: no randomness.
///
/// ```toml
/// [odometry.diameter_step]
/// at_s = 30.0
/// wheel = "left"
/// scale = 1.005
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DiameterStep {
    /// Seconds from the start of the run.
    pub at_s: f64,
    pub wheel: Wheel,
    /// New true diameter / the one before the step.
    pub scale: f64,
}

impl Validate for DiameterStep {
    fn validate(&self, i: &mut Issues) {
        i.non_negative("at_s", self.at_s);
        i.in_range("scale", self.scale, 0.9, 1.1);
    }
}

/// The true drive's departures from the nominal vehicle configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OdometryErrors {
    /// True left wheel diameter / nominal (`Geometry::wheel_diameter_m`).
    pub left_diameter_scale: f64,
    /// True right wheel diameter / nominal.
    pub right_diameter_scale: f64,
    /// True wheelbase − nominal `W_b`.
    pub wheelbase_error_m: f64,
    /// Fraction of the wheel-speed difference lost per unit |κ| (m): the
    /// lost fraction is `min(slip_max_fraction, slip_per_curvature_m·|κ|)`.
    pub slip_per_curvature_m: f64,
    pub slip_max_fraction: f64,
    pub unevenness: Unevenness,
    /// σ of an independent per-interval fractional error of each wheel's
    /// ground travel (not repeatable between runs with different seeds).
    pub random_travel_sigma: f64,
    /// Start each wheel at a seeded random fraction of a count (its
    /// angular position at power-up), not at a count's edge: without it,
    /// runs of one route with different seeds share the encoders'
    /// quantisation, and seeds are not independent trials of anything
    /// the quantisation limits (a calibration's interval coverage).
    pub random_encoder_phase: bool,
    pub stall: Option<StallConfig>,
    /// One wheel's diameter changes at a given time.
    pub diameter_step: Option<DiameterStep>,
}

impl Default for OdometryErrors {
    fn default() -> Self {
        Self {
            left_diameter_scale: 1.0,
            right_diameter_scale: 1.0,
            wheelbase_error_m: 0.0,
            slip_per_curvature_m: 0.0,
            slip_max_fraction: 0.5,
            unevenness: Unevenness::default(),
            random_travel_sigma: 0.0,
            random_encoder_phase: false,
            stall: None,
            diameter_step: None,
        }
    }
}

impl Validate for OdometryErrors {
    fn validate(&self, i: &mut Issues) {
        i.in_range("left_diameter_scale", self.left_diameter_scale, 0.5, 1.5);
        i.in_range("right_diameter_scale", self.right_diameter_scale, 0.5, 1.5);
        i.in_range("wheelbase_error_m", self.wheelbase_error_m, -0.2, 0.2);
        i.non_negative("slip_per_curvature_m", self.slip_per_curvature_m);
        i.in_range("slip_max_fraction", self.slip_max_fraction, 0.0, 1.0);
        i.section("unevenness", |i| self.unevenness.validate(i));
        i.in_range("random_travel_sigma", self.random_travel_sigma, 0.0, 0.1);
        if let Some(stall) = &self.stall {
            i.section("stall", |i| stall.validate(i));
        }
        if let Some(step) = &self.diameter_step {
            i.section("diameter_step", |i| step.validate(i));
        }
    }
}

/// Motor steps per wheel revolution: 200 × 36 / 7 on the rig (§3.2).
pub fn steps_per_wheel_rev(drive: &DriveConfig) -> f64 {
    f64::from(drive.steps_per_rev) * f64::from(drive.gear_wheel_teeth)
        / f64::from(drive.gear_motor_teeth)
}

/// The smooth field `u(X, Y) ∈ [0, 1]`: value noise on a square lattice
/// of spacing `cell_m` with smoothstep interpolation; lattice values are a
/// hash of (seed, i, j), so the field needs no storage and is the same
/// wherever and whenever it is evaluated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UnevennessField {
    key: u64,
    cell_m: f64,
}

impl UnevennessField {
    pub fn new(floor_seed: u64, cell_m: f64) -> Self {
        Self { key: splitmix64(floor_seed ^ splitmix64(stream::UNEVENNESS)), cell_m }
    }

    fn lattice(&self, i: i64, j: i64) -> f64 {
        let h = splitmix64(self.key ^ splitmix64(i as u64 ^ splitmix64(j as u64)));
        (h >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Field value at a floor point.
    pub fn value(&self, x_m: f64, y_m: f64) -> f64 {
        let gx = x_m / self.cell_m;
        let gy = y_m / self.cell_m;
        if !gx.is_finite() || !gy.is_finite() {
            return 0.0;
        }
        let (fx, fy) = (gx.floor(), gy.floor());
        let (i, j) = (fx as i64, fy as i64);
        let smooth = |t: f64| t * t * (3.0 - 2.0 * t);
        let (tx, ty) = (smooth(gx - fx), smooth(gy - fy));
        let (i1, j1) = (i.wrapping_add(1), j.wrapping_add(1));
        let a = self.lattice(i, j) * (1.0 - tx) + self.lattice(i1, j) * tx;
        let b = self.lattice(i, j1) * (1.0 - tx) + self.lattice(i1, j1) * tx;
        a * (1.0 - ty) + b * ty
    }
}

/// Advance `pose` along the exact constant-curvature arc on which the left
/// and right wheels cover `left_m` and `right_m` of floor (eqs. 5.4–5.16 in
/// closed form): Δθ = (d_l − d_r)/W_b (left wheel outside on a right turn,
/// θ clockwise), chord length d̄·sinc(Δθ/2) along θ + Δθ/2.
pub fn arc_step(pose: Pose, left_m: f64, right_m: f64, wheelbase_m: f64) -> Pose {
    let mean_m = 0.5 * (left_m + right_m);
    let dtheta = (left_m - right_m) / wheelbase_m;
    let half = 0.5 * dtheta;
    let sinc = if half.abs() < 1e-4 { 1.0 - half * half / 6.0 } else { libm::sin(half) / half };
    let chord_m = mean_m * sinc;
    let mid = pose.heading_rad + half;
    Pose {
        x_m: pose.x_m + chord_m * libm::cos(mid),
        y_m: pose.y_m + chord_m * libm::sin(mid),
        heading_rad: wrap_two_pi(pose.heading_rad + dtheta),
    }
}

/// What happened to the drive in one control interval.
#[derive(Debug, Clone, PartialEq)]
pub struct IntervalMotion {
    /// True pose at each requested sample offset, in order.
    pub sampled_poses: Vec<Pose>,
    pub left_stalled: bool,
    pub right_stalled: bool,
    /// The command had a non-finite step rate; that wheel got no steps.
    pub command_rejected: bool,
}

/// The true drive: pose and cumulative wheel rotation.
#[derive(Debug, Clone)]
pub struct Drive {
    errors: OdometryErrors,
    steps_per_rev: f64,
    left_circumference_m: f64,
    right_circumference_m: f64,
    wheelbase_m: f64,
    field: UnevennessField,
    left_rng: SimRng,
    right_rng: SimRng,
    pose: Pose,
    previous: WheelOutput,
    left_rev: f64,
    right_rev: f64,
    left_ground_m: f64,
    right_ground_m: f64,
    /// Time driven so far (sum of the intervals).
    elapsed_s: f64,
    /// The diameter step is still to come.
    step_pending: bool,
    /// Rolled distance before the diameter step and the revolutions at
    /// it (both 0 without a step, so `rolled_m` is `rev × circumference`
    /// bit for bit).
    left_rolled_before_m: f64,
    right_rolled_before_m: f64,
    left_rev_at_step: f64,
    right_rev_at_step: f64,
}

impl Drive {
    pub fn new(
        geometry: &Geometry,
        drive: &DriveConfig,
        errors: &OdometryErrors,
        initial: Pose,
        seed: u64,
    ) -> Self {
        let circumference_m = std::f64::consts::PI * geometry.wheel_diameter_m();
        Self {
            errors: errors.clone(),
            steps_per_rev: steps_per_wheel_rev(drive),
            left_circumference_m: circumference_m * errors.left_diameter_scale,
            right_circumference_m: circumference_m * errors.right_diameter_scale,
            wheelbase_m: geometry.wheelbase_m + errors.wheelbase_error_m,
            field: UnevennessField::new(errors.unevenness.floor_seed, errors.unevenness.cell_m),
            left_rng: SimRng::stream(seed, stream::ODOMETRY_LEFT),
            right_rng: SimRng::stream(seed, stream::ODOMETRY_RIGHT),
            pose: Pose { heading_rad: wrap_two_pi(initial.heading_rad), ..initial },
            previous: WheelOutput::default(),
            left_rev: 0.0,
            right_rev: 0.0,
            left_ground_m: 0.0,
            right_ground_m: 0.0,
            elapsed_s: 0.0,
            step_pending: errors.diameter_step.is_some(),
            left_rolled_before_m: 0.0,
            right_rolled_before_m: 0.0,
            left_rev_at_step: 0.0,
            right_rev_at_step: 0.0,
        }
    }

    /// Apply the diameter step if its time has come (see [`DiameterStep`]).
    fn apply_diameter_step(&mut self) {
        let Some(step) = self.errors.diameter_step.as_ref().filter(|_| self.step_pending) else {
            return;
        };
        if self.elapsed_s + 1e-6 < step.at_s {
            return;
        }
        self.step_pending = false;
        self.left_rolled_before_m +=
            (self.left_rev - self.left_rev_at_step) * self.left_circumference_m;
        self.right_rolled_before_m +=
            (self.right_rev - self.right_rev_at_step) * self.right_circumference_m;
        self.left_rev_at_step = self.left_rev;
        self.right_rev_at_step = self.right_rev;
        match step.wheel {
            Wheel::Left => self.left_circumference_m *= step.scale,
            Wheel::Right => self.right_circumference_m *= step.scale,
        }
    }

    /// The true circumferences now (left, right), after any diameter step.
    pub fn circumferences_m(&self) -> (f64, f64) {
        (self.left_circumference_m, self.right_circumference_m)
    }

    pub fn pose(&self) -> Pose {
        self.pose
    }

    /// The true (effective) wheelbase.
    pub fn wheelbase_m(&self) -> f64 {
        self.wheelbase_m
    }

    /// Cumulative signed wheel revolutions (what the encoders count).
    pub fn wheel_revolutions(&self) -> (f64, f64) {
        (self.left_rev, self.right_rev)
    }

    /// Cumulative signed rolled distance: revolutions × true circumference
    /// (each revolution with the circumference it had).
    pub fn rolled_m(&self) -> (f64, f64) {
        (
            self.left_rolled_before_m
                + (self.left_rev - self.left_rev_at_step) * self.left_circumference_m,
            self.right_rolled_before_m
                + (self.right_rev - self.right_rev_at_step) * self.right_circumference_m,
        )
    }

    /// Cumulative signed ground (floor-plane) travel of each wheel.
    pub fn ground_m(&self) -> (f64, f64) {
        (self.left_ground_m, self.right_ground_m)
    }

    /// Fraction of the wheel-speed difference kept after slip.
    fn slip_keep(&self, left_m_s: f64, right_m_s: f64) -> f64 {
        let diff = (left_m_s - right_m_s).abs();
        if diff == 0.0 || self.errors.slip_per_curvature_m == 0.0 {
            return 1.0;
        }
        let mean = 0.5 * (left_m_s + right_m_s).abs();
        let lost = if mean > 0.0 {
            self.errors.slip_per_curvature_m * diff / (self.wheelbase_m * mean)
        } else {
            f64::INFINITY
        };
        1.0 - lost.min(self.errors.slip_max_fraction)
    }

    fn is_stalled(&self, now: f64, before: f64) -> bool {
        self.errors
            .stall
            .as_ref()
            .is_some_and(|s| (now - before).abs() > s.max_step_rate_change_steps_per_s)
    }

    /// Advance one control interval of `interval_s` with constant step
    /// rates, returning the true pose at each of `sample_offsets_s`
    /// (seconds from the start of the interval, ascending, within
    /// `(0, interval_s]`; others are clamped into it).
    pub fn advance(
        &mut self,
        wheels: WheelOutput,
        interval_s: f64,
        sample_offsets_s: &[f64],
    ) -> IntervalMotion {
        self.apply_diameter_step();
        let finite = |v: f64| if v.is_finite() { v } else { 0.0 };
        let command_rejected =
            !wheels.left_steps_per_s.is_finite() || !wheels.right_steps_per_s.is_finite();
        let cmd = WheelOutput {
            left_steps_per_s: finite(wheels.left_steps_per_s),
            right_steps_per_s: finite(wheels.right_steps_per_s),
        };
        // §7.6: a stalled motor loses (1 − delivered_fraction) of its steps.
        let left_stalled = self.is_stalled(cmd.left_steps_per_s, self.previous.left_steps_per_s);
        let right_stalled = self.is_stalled(cmd.right_steps_per_s, self.previous.right_steps_per_s);
        self.previous = cmd;
        let delivered = self.errors.stall.as_ref().map_or(1.0, |s| s.delivered_fraction);
        let left_steps_per_s = cmd.left_steps_per_s * if left_stalled { delivered } else { 1.0 };
        let right_steps_per_s = cmd.right_steps_per_s * if right_stalled { delivered } else { 1.0 };
        let left_rev_per_s = left_steps_per_s / self.steps_per_rev;
        let right_rev_per_s = right_steps_per_s / self.steps_per_rev;
        let left_roll_m_s = left_rev_per_s * self.left_circumference_m;
        let right_roll_m_s = right_rev_per_s * self.right_circumference_m;

        // Slip (§4.4.1 item 2): part of the speed difference is lost.
        let keep = self.slip_keep(left_roll_m_s, right_roll_m_s);
        let mean = 0.5 * (left_roll_m_s + right_roll_m_s);
        let half_diff = 0.5 * (left_roll_m_s - right_roll_m_s) * keep;
        // Per-interval random travel error (independent per wheel).
        let sigma = self.errors.random_travel_sigma;
        let (left_noise, right_noise) = if sigma > 0.0 {
            (1.0 + sigma * self.left_rng.gaussian(), 1.0 + sigma * self.right_rng.gaussian())
        } else {
            (1.0, 1.0)
        };
        let left_ground_m_s = (mean + half_diff) * left_noise;
        let right_ground_m_s = (mean - half_diff) * right_noise;

        let interval_s = if interval_s.is_finite() && interval_s > 0.0 { interval_s } else { 0.0 };
        let substeps = (interval_s / MAX_SUBSTEP_S).ceil().max(1.0);
        let dt_nominal = interval_s / substeps;
        let mut sampled_poses = Vec::with_capacity(sample_offsets_s.len());
        let mut samples = sample_offsets_s.iter().map(|t| t.clamp(0.0, interval_s)).peekable();
        let mut t = 0.0;
        let mut k = 0.0;
        while k < substeps {
            k += 1.0;
            let t_end = if k >= substeps { interval_s } else { k * dt_nominal };
            // Split the sub-step at sample instants so that poses are exact.
            while t < t_end {
                let t_next = match samples.peek() {
                    Some(&ts) if ts <= t_end => ts,
                    _ => t_end,
                };
                self.integrate(t_next - t, left_ground_m_s, right_ground_m_s);
                self.left_rev += left_rev_per_s * (t_next - t);
                self.right_rev += right_rev_per_s * (t_next - t);
                t = t_next;
                while samples.peek().is_some_and(|&ts| ts <= t) {
                    samples.next();
                    sampled_poses.push(self.pose);
                }
            }
        }
        for _ in samples {
            sampled_poses.push(self.pose);
        }
        self.elapsed_s += interval_s;
        IntervalMotion { sampled_poses, left_stalled, right_stalled, command_rejected }
    }

    /// One exact arc over `dt_s`, ground speeds reduced by the unevenness
    /// under each wheel's contact point at the start of the piece.
    fn integrate(&mut self, dt_s: f64, left_m_s: f64, right_m_s: f64) {
        if dt_s <= 0.0 {
            return;
        }
        let amplitude = self.errors.unevenness.amplitude;
        let (left_factor, right_factor) = if amplitude > 0.0 {
            let (s, c) = (libm::sin(self.pose.heading_rad), libm::cos(self.pose.heading_rad));
            let half_wb = 0.5 * self.wheelbase_m;
            // Left wheel at local y = −W_b/2, right at +W_b/2 (y right).
            let left = self.field.value(self.pose.x_m + s * half_wb, self.pose.y_m - c * half_wb);
            let right = self.field.value(self.pose.x_m - s * half_wb, self.pose.y_m + c * half_wb);
            (1.0 - amplitude * left, 1.0 - amplitude * right)
        } else {
            (1.0, 1.0)
        };
        let left_m = left_m_s * dt_s * left_factor;
        let right_m = right_m_s * dt_s * right_factor;
        self.pose = arc_step(self.pose, left_m, right_m, self.wheelbase_m);
        self.left_ground_m += left_m;
        self.right_ground_m += right_m;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{FRAC_PI_2, PI, TAU};

    fn geometry() -> Geometry {
        Geometry::default()
    }

    fn drive_with(errors: &OdometryErrors, pose: Pose) -> Drive {
        Drive::new(&geometry(), &DriveConfig::default(), errors, pose, 1)
    }

    /// Metres of floor per motor step for the nominal wheel.
    fn m_per_step() -> f64 {
        PI * geometry().wheel_diameter_m() / steps_per_wheel_rev(&DriveConfig::default())
    }

    fn wheels(l: f64, r: f64) -> WheelOutput {
        WheelOutput { left_steps_per_s: l, right_steps_per_s: r }
    }

    /// Analytic pose after an arc of signed length `s` and curvature `k`.
    fn analytic(p: Pose, s: f64, k: f64) -> Pose {
        if k == 0.0 {
            return Pose::new(
                p.x_m + s * p.heading_rad.cos(),
                p.y_m + s * p.heading_rad.sin(),
                p.heading_rad,
            );
        }
        let th = p.heading_rad + k * s;
        Pose::new(
            p.x_m + (th.sin() - p.heading_rad.sin()) / k,
            p.y_m - (th.cos() - p.heading_rad.cos()) / k,
            wrap_two_pi(th),
        )
    }

    fn assert_pose(a: Pose, b: Pose, tol: f64) {
        assert!((a.x_m - b.x_m).abs() < tol, "x {} vs {}", a.x_m, b.x_m);
        assert!((a.y_m - b.y_m).abs() < tol, "y {} vs {}", a.y_m, b.y_m);
        let dh = agv_types::angle::angle_diff(a.heading_rad, b.heading_rad);
        assert!(dh.abs() < tol, "heading {} vs {}", a.heading_rad, b.heading_rad);
    }

    #[test]
    fn steps_per_wheel_revolution_is_200_times_36_over_7() {
        assert!((steps_per_wheel_rev(&DriveConfig::default()) - 1_028.571_428_571).abs() < 1e-6);
    }

    #[test]
    fn straight_runs_match_analytic_in_every_direction() {
        for heading in [0.0, FRAC_PI_2, PI, 3.0 * FRAC_PI_2, 200f64.to_radians()] {
            for rate in [1000.0, -650.0] {
                let start = Pose::new(1.0, -2.0, heading);
                let mut d = drive_with(&OdometryErrors::default(), start);
                for _ in 0..20 {
                    d.advance(wheels(rate, rate), 0.1, &[]);
                }
                let s = rate * 2.0 * m_per_step();
                assert_pose(d.pose(), analytic(start, s, 0.0), 1e-9);
                let (l, r) = d.ground_m();
                assert!((l - s).abs() < 1e-9 && (r - s).abs() < 1e-9);
            }
        }
    }

    #[test]
    fn arcs_match_analytic_for_right_left_and_reverse_turns() {
        let wb = geometry().wheelbase_m;
        for (l, r) in [(1200.0, 800.0), (700.0, 1300.0), (-900.0, -500.0), (400.0, -100.0)] {
            let start = Pose::new(2.0, 0.0, 0.3);
            let mut d = drive_with(&OdometryErrors::default(), start);
            let offsets: Vec<f64> = (1..=10).map(|j| j as f64 * 0.01).collect();
            let mut sampled = Vec::new();
            for _ in 0..30 {
                sampled.extend(d.advance(wheels(l, r), 0.1, &offsets).sampled_poses);
            }
            let (dl, dr) = (l * m_per_step(), r * m_per_step()); // per second
            let s_rate = 0.5 * (dl + dr);
            let k = (dl - dr) / (wb * s_rate);
            assert_pose(d.pose(), analytic(start, s_rate * 3.0, k), 1e-9);
            // Every transmit-time sample is on the same arc.
            for (j, p) in sampled.iter().enumerate() {
                let t = (j + 1) as f64 * 0.01;
                assert_pose(*p, analytic(start, s_rate * t, k), 1e-9);
            }
        }
    }

    #[test]
    fn the_thesis_example_curve_ends_at_2_9_0_9() {
        // CF,F,0.1,0.9,90.0,2.9,0.9 from (2, 0): a right turn of radius
        // 0.9 m through 90° (DESIGN.md conventions).
        let wb = geometry().wheelbase_m;
        let r = 0.9;
        let v_steps = 0.1 / m_per_step();
        let (l, rr) = (v_steps * (1.0 + wb / (2.0 * r)), v_steps * (1.0 - wb / (2.0 * r)));
        let t = r * FRAC_PI_2 / 0.1; // seconds for a quarter circle
        let mut d = drive_with(&OdometryErrors::default(), Pose::new(2.0, 0.0, 0.0));
        let n = (t / 0.1).floor() as usize;
        for _ in 0..n {
            d.advance(wheels(l, rr), 0.1, &[]);
        }
        d.advance(wheels(l, rr), t - n as f64 * 0.1, &[]);
        assert_pose(d.pose(), Pose::new(2.9, 0.9, FRAC_PI_2), 1e-9);
    }

    #[test]
    fn spin_in_place_turns_without_moving() {
        let mut d = drive_with(&OdometryErrors::default(), Pose::new(0.0, 0.0, 0.0));
        d.advance(wheels(500.0, -500.0), 0.1, &[]);
        let p = d.pose();
        assert!(p.x_m.abs() < 1e-12 && p.y_m.abs() < 1e-12);
        let expect = 2.0 * 50.0 * m_per_step() / geometry().wheelbase_m;
        assert!((p.heading_rad - expect).abs() < 1e-12);
        d.advance(wheels(-500.0, 500.0), 0.2, &[]);
        assert!((d.pose().heading_rad - (TAU - expect)).abs() < 1e-9);
    }

    #[test]
    fn diameter_and_wheelbase_errors_act_as_documented() {
        let errors = OdometryErrors {
            left_diameter_scale: 1.01,
            right_diameter_scale: 0.99,
            wheelbase_error_m: 0.02,
            ..OdometryErrors::default()
        };
        let mut d = drive_with(&errors, Pose::default());
        d.advance(wheels(1000.0, 1000.0), 1.0, &[]);
        let (l, r) = d.ground_m();
        let nominal = 1000.0 * m_per_step();
        assert!((l - 1.01 * nominal).abs() < 1e-12 && (r - 0.99 * nominal).abs() < 1e-12);
        let wb = geometry().wheelbase_m + 0.02;
        assert!((d.pose().heading_rad - (l - r) / wb).abs() < 1e-12);
        // Rotation (what the encoders see) is unaffected.
        let (rl, rr) = d.wheel_revolutions();
        assert!((rl - rr).abs() < 1e-12);
    }

    #[test]
    fn slip_loses_part_of_the_speed_difference_only() {
        let errors = OdometryErrors { slip_per_curvature_m: 0.05, ..OdometryErrors::default() };
        let mut clean = drive_with(&OdometryErrors::default(), Pose::default());
        let mut slipping = drive_with(&errors, Pose::default());
        clean.advance(wheels(1300.0, 700.0), 1.0, &[]);
        slipping.advance(wheels(1300.0, 700.0), 1.0, &[]);
        let k = 2.0 * 600.0 / (geometry().wheelbase_m * 2000.0);
        let keep = 1.0 - 0.05 * k;
        assert!((slipping.pose().heading_rad - keep * clean.pose().heading_rad).abs() < 1e-12);
        let mean = |d: &Drive| 0.5 * (d.ground_m().0 + d.ground_m().1);
        assert!((mean(&slipping) - mean(&clean)).abs() < 1e-12);
        // A tighter turn slips more: capped at slip_max_fraction on a spin.
        let mut spin = drive_with(&errors, Pose::default());
        spin.advance(wheels(500.0, -500.0), 0.1, &[]);
        let clean_spin = 2.0 * 50.0 * m_per_step() / geometry().wheelbase_m;
        assert!((spin.pose().heading_rad - 0.5 * clean_spin).abs() < 1e-12);
    }

    fn uneven(floor_seed: u64, sigma: f64) -> OdometryErrors {
        OdometryErrors {
            unevenness: Unevenness { amplitude: 0.02, cell_m: 0.5, floor_seed },
            random_travel_sigma: sigma,
            ..OdometryErrors::default()
        }
    }

    fn five_metres(errors: &OdometryErrors, run_seed: u64) -> Pose {
        let mut d =
            Drive::new(&geometry(), &DriveConfig::default(), errors, Pose::default(), run_seed);
        let rate = 0.2 / m_per_step();
        for _ in 0..250 {
            d.advance(wheels(rate, rate), 0.1, &[]);
        }
        d.pose()
    }

    #[test]
    fn unevenness_is_repeatable_along_the_same_route() {
        // Same floor, different run seeds, no random part: identical.
        let a = five_metres(&uneven(7, 0.0), 1);
        let b = five_metres(&uneven(7, 0.0), 2);
        assert_eq!(a, b);
        // The floor shortens travel and bends the path.
        assert!(a.x_m < 5.0 - 1e-3, "x {}", a.x_m);
        assert!(a.y_m.abs() > 1e-4 && a.heading_rad != 0.0);
        // Another floor gives another error.
        let c = five_metres(&uneven(8, 0.0), 1);
        assert!((c.y_m - a.y_m).abs() > 1e-4);
        // With a small random part, re-runs scatter around the floor's
        // error and keep its sign (tables 8.1/8.2).
        let y_floor = a.y_m;
        for seed in 10..14 {
            let p = five_metres(&uneven(7, 0.001), seed);
            assert!(
                p.y_m.signum() == y_floor.signum() && (p.y_m - y_floor).abs() < 0.5 * y_floor.abs(),
                "{} vs {}",
                p.y_m,
                y_floor
            );
        }
    }

    #[test]
    fn unevenness_field_is_smooth_and_bounded() {
        let f = UnevennessField::new(3, 0.5);
        for k in 0..2000 {
            let x = -3.0 + 0.003 * k as f64;
            let y = 1.7 - 0.002 * k as f64;
            let v = f.value(x, y);
            assert!((0.0..=1.0).contains(&v));
            // Lipschitz: the smoothstep slope is at most 1.5 per cell.
            let dv = (f.value(x + 1e-4, y) - v).abs();
            assert!(dv < 1.5 * 1e-4 / 0.5 * 2.0 + 1e-12);
        }
        assert_eq!(f.value(f64::NAN, 0.0), 0.0);
    }

    #[test]
    fn stall_limit_from_the_thesis_curvature_limit() {
        let g = geometry();
        let dc = DriveConfig::default();
        let s = StallConfig::from_curvature_limit(0.8, 0.2, &g, &dc);
        // 0.2 · 0.7236 · 0.8 / 2 m/s per interval at 1/m_per_step steps/m.
        let expect = 0.2 * g.wheelbase_m * 0.8 / 2.0 / m_per_step();
        assert!((s.max_step_rate_change_steps_per_s - expect).abs() < 1e-9);
        assert!(
            (s.max_step_rate_change_steps_per_s - 94.4).abs() < 0.2,
            "{}",
            s.max_step_rate_change_steps_per_s
        );
    }

    #[test]
    fn a_stalled_motor_loses_its_steps_for_that_interval() {
        let errors = OdometryErrors {
            stall: Some(StallConfig {
                max_step_rate_change_steps_per_s: 100.0,
                delivered_fraction: 0.0,
            }),
            ..OdometryErrors::default()
        };
        let mut d = drive_with(&errors, Pose::default());
        let m = d.advance(wheels(90.0, 90.0), 0.1, &[]);
        assert!(!m.left_stalled && !m.right_stalled);
        let before = d.wheel_revolutions();
        let m = d.advance(wheels(300.0, 150.0), 0.1, &[]);
        assert!(m.left_stalled && !m.right_stalled);
        let after = d.wheel_revolutions();
        assert_eq!(after.0, before.0);
        assert!(
            (after.1 - before.1 - 15.0 / steps_per_wheel_rev(&DriveConfig::default())).abs()
                < 1e-12
        );
        // Next interval at the same rate: no change, no stall.
        let m = d.advance(wheels(300.0, 150.0), 0.1, &[]);
        assert!(!m.left_stalled);
    }

    #[test]
    fn non_finite_commands_move_nothing() {
        let mut d = drive_with(&OdometryErrors::default(), Pose::new(1.0, 1.0, 1.0));
        let m = d.advance(wheels(f64::NAN, f64::INFINITY), 0.1, &[0.05]);
        assert!(m.command_rejected);
        assert_eq!(d.pose(), Pose::new(1.0, 1.0, 1.0));
        assert_eq!(m.sampled_poses.len(), 1);
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(256))]

        /// Splitting an arc in two gives the same pose (exact arcs), and
        /// driving it back returns to the start (reverse driving).
        #[test]
        fn arcs_compose_and_reverse(x in -10.0..10.0f64, y in -10.0..10.0f64, th in 0.0..TAU,
                                    l in -0.2..0.2f64, r in -0.2..0.2f64, f in 0.0..1.0f64) {
            let wb = geometry().wheelbase_m;
            let p = Pose::new(x, y, th);
            let whole = arc_step(p, l, r, wb);
            let split = arc_step(arc_step(p, f * l, f * r, wb), (1.0 - f) * l, (1.0 - f) * r, wb);
            assert_pose(whole, split, 1e-12);
            assert_pose(arc_step(whole, -l, -r, wb), p, 1e-12);
            let k = if (l - r).abs() < 1e-15 { 0.0 } else { (l - r) / (wb * 0.5 * (l + r)) };
            if (l + r).abs() > 1e-3 {
                assert_pose(whole, analytic(p, 0.5 * (l + r), k), 1e-9);
            }
        }
    }

    #[test]
    fn a_diameter_step_turns_a_straight_run_from_its_time_on() {
        let step = DiameterStep { at_s: 1.0, wheel: Wheel::Left, scale: 1.005 };
        let errors = OdometryErrors { diameter_step: Some(step), ..OdometryErrors::default() };
        let start = Pose::new(0.0, 0.0, 0.0);
        let mut d = drive_with(&errors, start);
        let rate = 1000.0;
        // Ten intervals of 0.1 s: the step is due at the eleventh.
        for _ in 0..10 {
            d.advance(wheels(rate, rate), 0.1, &[]);
        }
        let s = rate * 1.0 * m_per_step();
        assert_pose(d.pose(), analytic(start, s, 0.0), 1e-9);
        let before = d.pose();
        for _ in 0..10 {
            d.advance(wheels(rate, rate), 0.1, &[]);
        }
        // Left wheel 0.5 % larger: it travels further, a right turn
        // (θ grows) of curvature (v_l − v_r) / (W_b v̄).
        let (v_l, v_r) = (1.005 * rate * m_per_step(), rate * m_per_step());
        let mean = 0.5 * (v_l + v_r);
        let k = (v_l - v_r) / (geometry().wheelbase_m * mean);
        assert_pose(d.pose(), analytic(before, mean * 1.0, k), 1e-9);
        let (l, r) = d.rolled_m();
        assert!((l - (s + v_l)).abs() < 1e-12 && (r - 2.0 * s).abs() < 1e-12, "{l} {r}");
        assert!((d.circumferences_m().0 / d.circumferences_m().1 - 1.005).abs() < 1e-12);
    }

    #[test]
    fn a_diameter_step_is_validated() {
        let mut issues = Issues::default();
        let bad = DiameterStep { at_s: -1.0, wheel: Wheel::Right, scale: f64::NAN };
        let errors = OdometryErrors { diameter_step: Some(bad), ..OdometryErrors::default() };
        issues.section("odometry", |i| errors.validate(i));
        let keys: Vec<&str> = issues.issues().iter().map(|i| i.key.as_str()).collect();
        assert_eq!(keys, ["odometry.diameter_step.at_s", "odometry.diameter_step.scale"]);
    }
}
