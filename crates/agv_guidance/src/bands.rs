//! Odometric error bands (thesis §4.4.2, §4.4.3, §6.11, figure 4.2).
//!
//! The true wheel travel over an interval is assumed to lie in
//! `[β, α] × measured` for each wheel (§4.4.2). Each global coordinate
//! keeps a lower and an upper bound ([`PoseBands`]), expanded every
//! interval and reset to the estimated error of a position correction.
//!
//! Two expansion rules ([`BandRule`]):
//!
//! * [`BandRule::Thesis`] (default, for faithful replay): the heuristic of
//!   §4.4.2, see [`expand_thesis`]. It does **not** always keep the truth
//!   inside the bands: see `tests/bands_validity.rs` for the minimal
//!   counterexamples and the report in [`expand_thesis`].
//! * [`BandRule::Sound`]: an interval-arithmetic enclosure of every pose
//!   reachable with wheel distances in the boxes and a start pose in the
//!   bands, see [`expand_sound`]. For it the claim of §4.4.3 holds.
//!
//! # Invariants
//!
//! * Bounds are ordered (`lo ≤ hi`) for every coordinate.
//! * Heading bounds are unwrapped around the estimate: the estimate's
//!   heading (in `[0, 2π)`) lies in `[heading_lo, heading_hi]`; they are
//!   shifted by 2π together with the estimate when it wraps.
//! * Pure and total: non-finite input yields a [`BandError`] and leaves the
//!   state unchanged.

use std::f64::consts::{FRAC_PI_2, PI, TAU};

use agv_types::Pose;
use agv_types::config::{BandConfig, BandRule, Geometry};
use agv_types::state::PoseBands;

use crate::odometry::{self, OdometryError, arc_increment_m, heading_change_rad, sinc};

/// Why a band operation was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BandError {
    #[error(transparent)]
    Odometry(#[from] OdometryError),
    /// α, β are not finite with `0 ≤ β ≤ 1 ≤ α`.
    #[error("band constants need 0 <= beta <= 1 <= alpha, got alpha = {alpha}, beta = {beta}")]
    BadFactors { alpha: f64, beta: f64 },
    /// Bands handed to a reset are non-finite, unordered, or do not contain
    /// the pose.
    #[error("reset bands are non-finite, unordered, or do not contain the pose")]
    BadBands,
}

/// A closed interval `[lo, hi]` with the few operations the bands need.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Interval {
    lo: f64,
    hi: f64,
}

impl Interval {
    fn hull(a: f64, b: f64) -> Self {
        Self { lo: a.min(b), hi: a.max(b) }
    }
    fn add(self, o: Self) -> Self {
        Self { lo: self.lo + o.lo, hi: self.hi + o.hi }
    }
    fn scale(self, k: f64) -> Self {
        Self::hull(self.lo * k, self.hi * k)
    }
    fn mul(self, o: Self) -> Self {
        let p = [self.lo * o.lo, self.lo * o.hi, self.hi * o.lo, self.hi * o.hi];
        Self {
            lo: p.iter().copied().fold(f64::INFINITY, f64::min),
            hi: p.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        }
    }
    /// Widen outward by a relative margin, so that float rounding in this
    /// computation and in a truth integration cannot break an enclosure.
    fn padded(self) -> Self {
        const REL: f64 = 1e-12;
        let m = REL * (self.lo.abs().max(self.hi.abs()));
        Self { lo: (self.lo - m).next_down(), hi: (self.hi + m).next_up() }
    }
    /// Whether some `v + 2πk` lies in the interval.
    fn contains_angle(self, v: f64) -> bool {
        let k = ((self.lo - v) / TAU).ceil();
        v + k * TAU <= self.hi
    }
}

/// Range of `cos` over an interval (exact: endpoints and the interior
/// extrema at multiples of π).
fn cos_range(x: Interval) -> Interval {
    let (a, b) = (x.lo.cos(), x.hi.cos());
    let mut r = Interval::hull(a, b);
    if x.contains_angle(0.0) {
        r.hi = 1.0;
    }
    if x.contains_angle(PI) {
        r.lo = -1.0;
    }
    r
}

/// Range of `sin` over an interval: `sin x = cos(x − π/2)`.
fn sin_range(x: Interval) -> Interval {
    cos_range(Interval { lo: x.lo - FRAC_PI_2, hi: x.hi - FRAC_PI_2 })
}

/// Global minimum of `sinc` (at x ≈ ±4.4934), rounded down.
const SINC_MIN: f64 = -0.2173;

/// Range of `sinc` over an interval: `sinc` is even, decreasing in `|x|`
/// on `[0, π]`; beyond π we fall back to its global range.
fn sinc_range(x: Interval) -> Interval {
    let near = if x.lo <= 0.0 && x.hi >= 0.0 { 0.0 } else { x.lo.abs().min(x.hi.abs()) };
    let far = x.lo.abs().max(x.hi.abs());
    let hi = sinc(near);
    let lo = if far <= PI { sinc(far) } else { SINC_MIN };
    Interval { lo, hi }
}

/// The point of `[lo, hi]` (unwrapped headings) with the smallest angular
/// distance to `target` (§4.4.2: "closest to π / 0 / 3π/2 / π/2").
pub fn heading_closest_to(lo_rad: f64, hi_rad: f64, target_rad: f64) -> f64 {
    let band = Interval { lo: lo_rad, hi: hi_rad };
    if band.contains_angle(target_rad) {
        let k = ((lo_rad - target_rad) / TAU).ceil();
        return target_rad + k * TAU;
    }
    let dist = |a: f64| agv_types::angle::angle_diff(a, target_rad).abs();
    if dist(lo_rad) <= dist(hi_rad) { lo_rad } else { hi_rad }
}

fn check_factors(config: &BandConfig) -> Result<(f64, f64), BandError> {
    let (alpha, beta) = (config.alpha, config.beta);
    if alpha.is_finite() && beta.is_finite() && (0.0..=1.0).contains(&beta) && alpha >= 1.0 {
        Ok((alpha, beta))
    } else {
        Err(BandError::BadFactors { alpha, beta })
    }
}

/// Validate the inputs of one expansion step.
fn check_step(
    bands: &PoseBands,
    d1_m: f64,
    d2_m: f64,
    wheelbase_m: f64,
    config: &BandConfig,
) -> Result<(f64, f64), BandError> {
    check_bands(bands)?;
    for (what, value) in [("d1_m", d1_m), ("d2_m", d2_m)] {
        if !value.is_finite() {
            return Err(OdometryError::NonFinite { what, value }.into());
        }
    }
    if !(wheelbase_m.is_finite() && wheelbase_m > 0.0) {
        return Err(OdometryError::BadConstant { what: "wheelbase_m", value: wheelbase_m }.into());
    }
    check_factors(config)
}

fn check_bands(b: &PoseBands) -> Result<(), BandError> {
    let pairs = [(b.x_lo_m, b.x_hi_m), (b.y_lo_m, b.y_hi_m), (b.heading_lo_rad, b.heading_hi_rad)];
    if pairs.iter().all(|&(lo, hi)| lo.is_finite() && hi.is_finite() && lo <= hi) {
        Ok(())
    } else {
        Err(BandError::BadBands)
    }
}

/// The thesis' band expansion for one interval (§4.4.2, §6.11), from the
/// bands at the start of the interval and the measured signed wheel
/// distances `d1_m` (left), `d2_m` (right):
///
/// * heading: `θ_hi += Δθ(αΔd₁, βΔd₂)`, `θ_lo += Δθ(βΔd₁, αΔd₂)` (eq. 5.4).
///   *Sign care (our choice):* "αΔd" is read as the upper end of the
///   wheel's distance interval, i.e. `max(αΔd, βΔd)`; printed literally,
///   in reverse (`Δd < 0`, so `αΔd < βΔd`) the rule would *shrink* the
///   heading band by `(α−β)|d̄|/W_b·2` per interval and invert it.
/// * X, Y: the heading within the start-of-interval heading band closest
///   to π (X low), 0 (X high), 3π/2 (Y low), π/2 (Y high) is fed with
///   `(αΔd₁, αΔd₂)` and with `(βΔd₁, βΔd₂)` through the odometric equations
///   (5.4, 5.6, 5.19 = [`arc_increment_m`]); of the two, the one that moves
///   the bound furthest outward is used ("the combination that will expand
///   the error bands by the greatest degree"). *Sign care (our choice):*
///   the targets name the direction of *motion*; when the measured mean
///   distance is negative (reverse) the reference point moves along
///   `θ + π`, so the heading closest to `target + π` is used. Printed
///   literally, in reverse the X and Y bands would shrink and invert (the
///   upper X bound would take the heading that moves X least backwards).
///   Each bound is propagated
///   from its own previous value. Curvature error is ignored for X, Y, as
///   the thesis says. The heading is the *start-of-interval* band because
///   eq. 5.19 takes `θᵢ₋₁`.
///
/// # Where the §4.4.3 claim fails for this rule (tests `bands_validity.rs`)
///
/// The heading band is exact (Δθ is linear in the wheel distances, so the
/// corners give its extremes). X and Y are not:
///
/// 1. *Rotation within the interval.* The bound is fed the
///    start-of-interval heading; a truth with `(αΔd₁, βΔd₂)` turns during
///    the interval, its chord lies half a turn further out. From zero-width
///    bands one straight 8-count interval lets the truth out of Y by
///    3.5·10⁻⁵ m (the Y band has not grown at all); along a 5 m straight
///    the escape peaks at ≈ 0.9 mm after 50 intervals; a truth on the
///    corner of a correction's band leaves at once.
/// 2. *Curvature error ignored for X, Y.* A measured turn with true
///    `(αΔd₁, βΔd₂)` turns tighter than the `(α, α)`, `(β, β)` paths.
/// 3. *α, β on both wheels together.* Turning on the spot the measured mean
///    distance is 0, so X and Y bands do not grow, yet `(α, β)` moves the
///    vehicle by `(α−β)|Δd|/2`.
/// 4. *Start heading ≠ chord heading.* When the heading band contains the
///    target (e.g. 0 for X high) the truth may start at `−Δθ/2` and travel
///    its chord exactly along the target, gaining more than the bound.
///
/// The escapes are small next to the band widths (the straight run's Y
/// band is ±0.35 m after 5 m) but they are real.
pub fn expand_thesis(
    bands: &PoseBands,
    d1_m: f64,
    d2_m: f64,
    wheelbase_m: f64,
    config: &BandConfig,
) -> Result<PoseBands, BandError> {
    let (alpha, beta) = check_step(bands, d1_m, d2_m, wheelbase_m, config)?;
    let (w1, w2) =
        (Interval::hull(alpha * d1_m, beta * d1_m), Interval::hull(alpha * d2_m, beta * d2_m));
    let (lo, hi) = (bands.heading_lo_rad, bands.heading_hi_rad);
    let combos = [(alpha * d1_m, alpha * d2_m), (beta * d1_m, beta * d2_m)];
    // Extreme increment of one coordinate (0 = X, 1 = Y) at the chosen heading.
    // In reverse the reference point moves along θ + π (sign care, below).
    let travel_offset = if d1_m + d2_m < 0.0 { PI } else { 0.0 };
    let extreme = |target: f64, y: bool, upper: bool| {
        let theta = heading_closest_to(lo, hi, target + travel_offset);
        let incs = combos.map(|(a, b)| {
            let (dx, dy) = arc_increment_m(theta, a, b, wheelbase_m);
            if y { dy } else { dx }
        });
        if upper { incs[0].max(incs[1]) } else { incs[0].min(incs[1]) }
    };
    // Guard (ours): for turns of more than ~0.4 rad in one interval the
    // two bounds, fed different headings, can cross; keep their hull.
    let x = Interval::hull(
        bands.x_lo_m + extreme(PI, false, false),
        bands.x_hi_m + extreme(0.0, false, true),
    );
    let y = Interval::hull(
        bands.y_lo_m + extreme(3.0 * FRAC_PI_2, true, false),
        bands.y_hi_m + extreme(FRAC_PI_2, true, true),
    );
    Ok(PoseBands {
        x_lo_m: x.lo,
        x_hi_m: x.hi,
        y_lo_m: y.lo,
        y_hi_m: y.hi,
        heading_lo_rad: lo + heading_change_rad(w1.lo, w2.hi, wheelbase_m),
        heading_hi_rad: hi + heading_change_rad(w1.hi, w2.lo, wheelbase_m),
    })
}

/// A sound band expansion: the bands after the interval enclose every pose
/// reachable from a start pose inside `bands` with true wheel distances
/// `t₁ ∈ hull(βΔd₁, αΔd₁)`, `t₂ ∈ hull(βΔd₂, αΔd₂)` and the exact wheelbase,
/// under the same arc model.
///
/// # Argument
///
/// For a start heading θ and distances `t₁, t₂` the arc model gives exactly
/// `Δθ = (t₁ − t₂)/W_b` and `Δ(X, Y) = L (cos m, sin m)` with chord length
/// `L = s̄ sinc(Δθ/2)`, `s̄ = (t₁ + t₂)/2`, and chord heading `m = θ + Δθ/2`.
/// With `t₁ ∈ T₁`, `t₂ ∈ T₂`, `θ ∈ Θ` (boxes), each quantity lies in the
/// interval-arithmetic image of the boxes: `Δθ ∈ (T₁ − T₂)/W_b`,
/// `s̄ ∈ (T₁ + T₂)/2`, `sinc(Δθ/2) ∈ sinc(Δθ/2 range)` (exact range: sinc
/// is even and decreasing on `[0, π]`), `L ∈ s̄ · sinc`, `m ∈ Θ + Δθ/2`,
/// `cos m ∈ cos(range)` (exact range), so `ΔX ∈ L · cos(M)`,
/// `ΔY ∈ L · sin(M)`; interval arithmetic encloses every value its
/// operands can take, correlated or not. The increment does not depend on
/// the start position, so `X' ∈ X + ΔX` (Minkowski sum of intervals), the
/// same for Y and θ. Induction over intervals gives §4.4.3's claim. Bounds
/// are widened by a relative 1e-12 and one ulp so that float rounding
/// cannot break the enclosure.
pub fn expand_sound(
    bands: &PoseBands,
    d1_m: f64,
    d2_m: f64,
    wheelbase_m: f64,
    config: &BandConfig,
) -> Result<PoseBands, BandError> {
    let (alpha, beta) = check_step(bands, d1_m, d2_m, wheelbase_m, config)?;
    let t1 = Interval::hull(alpha * d1_m, beta * d1_m);
    let t2 = Interval::hull(alpha * d2_m, beta * d2_m);
    let turn = Interval { lo: t1.lo - t2.hi, hi: t1.hi - t2.lo }.scale(1.0 / wheelbase_m);
    let half_turn = turn.scale(0.5);
    let mean = t1.add(t2).scale(0.5);
    let chord = mean.mul(sinc_range(half_turn));
    let theta = Interval { lo: bands.heading_lo_rad, hi: bands.heading_hi_rad };
    let chord_heading = theta.add(half_turn);
    let dx = chord.mul(cos_range(chord_heading)).padded();
    let dy = chord.mul(sin_range(chord_heading)).padded();
    let turn = turn.padded();
    let x = Interval { lo: bands.x_lo_m, hi: bands.x_hi_m }.add(dx).padded();
    let y = Interval { lo: bands.y_lo_m, hi: bands.y_hi_m }.add(dy).padded();
    let h = theta.add(turn).padded();
    Ok(PoseBands {
        x_lo_m: x.lo,
        x_hi_m: x.hi,
        y_lo_m: y.lo,
        y_hi_m: y.hi,
        heading_lo_rad: h.lo,
        heading_hi_rad: h.hi,
    })
}

/// The encoders' quantisation, which the bands of a correction must
/// carry (`bands.count_quantisation`): after a correction each wheel's
/// true rotation differs from its counted one by less than one count
/// (the fractional count at the correction and now), whatever the
/// distance, so the counted heading change differs from the true one by
/// less than `2 k_dr / W_b` (eq. 5.4 with ±1 count on each wheel) and the
/// reference point's travel by less than `k_dr` (the mean of the two
/// wheels' ±1 count, eq. 5.3, in either direction). §4.4.2's α/β factors
/// scale the *counted* travel and cannot cover this: right after a
/// correction has narrowed the bands to the measurement's interval, a
/// single count (0.5° of heading, §7.3.2) takes the estimate out of them.
/// The margin does not grow; the expansion then carries it like any other
/// width. With calibrated wheels the count is each wheel's own (`k₁ + k₂`
/// over the effective wheelbase for the heading, `(k₁ + k₂)/2` for the
/// position; `2k_dr/W_b` and `k_dr` exactly at the defaults).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QuantisationMargin {
    pub heading_rad: f64,
    pub position_m: f64,
}

pub fn quantisation_margin(geometry: &Geometry) -> QuantisationMargin {
    let both = geometry.left_metres_per_count() + geometry.right_metres_per_count();
    let w = geometry.effective_wheelbase_m();
    if both.is_finite() && both > 0.0 && w.is_finite() && w > 0.0 {
        QuantisationMargin { heading_rad: both / w, position_m: 0.5 * both }
    } else {
        QuantisationMargin { heading_rad: 0.0, position_m: 0.0 }
    }
}

/// Every coordinate widened by the margin (the initial bands: the counts
/// from the start carry the same quantisation).
pub fn widened_by(b: &PoseBands, m: QuantisationMargin) -> PoseBands {
    PoseBands {
        x_lo_m: b.x_lo_m - m.position_m,
        x_hi_m: b.x_hi_m + m.position_m,
        y_lo_m: b.y_lo_m - m.position_m,
        y_hi_m: b.y_hi_m + m.position_m,
        heading_lo_rad: b.heading_lo_rad - m.heading_rad,
        heading_hi_rad: b.heading_hi_rad + m.heading_rad,
    }
}

/// Widen the coordinates of `new` that differ from `old` (the ones a
/// correction set) by the quantisation margin; the others are kept, so
/// that repeated corrections do not pile margins up.
pub fn with_quantisation(old: &PoseBands, new: &PoseBands, m: QuantisationMargin) -> PoseBands {
    let mut b = *new;
    if (new.x_lo_m, new.x_hi_m) != (old.x_lo_m, old.x_hi_m) {
        b.x_lo_m -= m.position_m;
        b.x_hi_m += m.position_m;
    }
    if (new.y_lo_m, new.y_hi_m) != (old.y_lo_m, old.y_hi_m) {
        b.y_lo_m -= m.position_m;
        b.y_hi_m += m.position_m;
    }
    if (new.heading_lo_rad, new.heading_hi_rad) != (old.heading_lo_rad, old.heading_hi_rad) {
        b.heading_lo_rad -= m.heading_rad;
        b.heading_hi_rad += m.heading_rad;
    }
    b
}

/// One interval of band expansion by the configured rule.
pub fn expand_bands(
    bands: &PoseBands,
    d1_m: f64,
    d2_m: f64,
    wheelbase_m: f64,
    config: &BandConfig,
) -> Result<PoseBands, BandError> {
    match config.rule {
        BandRule::Thesis => expand_thesis(bands, d1_m, d2_m, wheelbase_m, config),
        BandRule::Sound => expand_sound(bands, d1_m, d2_m, wheelbase_m, config),
    }
}

/// Half-width of an axis-aligned band box along the direction `φ`
/// (`(cos φ, sin φ)`): half the extent of its projection.
pub fn half_width_along_m(bands: &PoseBands, direction_rad: f64) -> f64 {
    0.5 * (bands.width_x_m() * direction_rad.cos().abs()
        + bands.width_y_m() * direction_rad.sin().abs())
}

/// Check reset bands (finite, ordered, containing the pose with its
/// heading modulo 2π) and unwrap the heading band around the pose's heading
/// wrapped into `[0, 2π)`.
fn normalised(pose: Pose, bands: PoseBands) -> Result<(Pose, PoseBands), BandError> {
    if !pose.is_finite() {
        return Err(BandError::BadBands);
    }
    check_bands(&bands)?;
    let heading_rad = agv_types::angle::wrap_two_pi(pose.heading_rad);
    let h = Interval { lo: bands.heading_lo_rad, hi: bands.heading_hi_rad };
    let inside = (bands.x_lo_m..=bands.x_hi_m).contains(&pose.x_m)
        && (bands.y_lo_m..=bands.y_hi_m).contains(&pose.y_m)
        && h.contains_angle(heading_rad);
    if !inside {
        return Err(BandError::BadBands);
    }
    // Shift the heading band by 2πk so that it contains heading_rad.
    let shift = TAU * ((h.lo - heading_rad) / TAU).ceil();
    let bands = PoseBands {
        heading_lo_rad: bands.heading_lo_rad - shift,
        heading_hi_rad: bands.heading_hi_rad - shift,
        ..bands
    };
    Ok((Pose { heading_rad, ..pose }, bands))
}

/// `half ≥ limit`, with NaN on either side counting as reached (lost).
fn reaches(half_m: f64, limit_m: f64) -> bool {
    !matches!(half_m.partial_cmp(&limit_m), Some(std::cmp::Ordering::Less))
}

/// The odometric estimate together with its error bands.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ErrorBands {
    pose: Pose,
    bands: PoseBands,
}

impl ErrorBands {
    /// Zero-width bands at a known pose (start of a run).
    pub fn new(pose: Pose) -> Result<Self, BandError> {
        Self::with_bands(pose, PoseBands::at(pose))
    }

    /// An estimate with initial bands (checked as by [`ErrorBands::reset`]).
    pub fn with_bands(pose: Pose, bands: PoseBands) -> Result<Self, BandError> {
        let (pose, bands) = normalised(pose, bands)?;
        Ok(Self { pose, bands })
    }

    /// The odometric estimate.
    pub fn pose(&self) -> Pose {
        self.pose
    }

    /// The current bands.
    pub fn bands(&self) -> PoseBands {
        self.bands
    }

    /// Advance estimate and bands by one interval of signed counts
    /// `n1` (left), `n2` (right) (6.11 *odom*), with each wheel's
    /// calibrated distance per count and the effective wheelbase
    /// (`odometry::wheel_travel`, eq. 5.2). On error nothing changes.
    pub fn expand(
        &mut self,
        n1: i32,
        n2: i32,
        geometry: &Geometry,
        config: &BandConfig,
    ) -> Result<(), BandError> {
        let travel = odometry::wheel_travel(n1, n2, geometry)?;
        let wheelbase_m = odometry::effective_wheelbase_m(geometry)?;
        self.expand_by_distances(travel.left_m, travel.right_m, wheelbase_m, config)
    }

    /// Advance estimate and bands by signed wheel distances in metres.
    /// On error nothing changes.
    pub fn expand_by_distances(
        &mut self,
        d1_m: f64,
        d2_m: f64,
        wheelbase_m: f64,
        config: &BandConfig,
    ) -> Result<(), BandError> {
        let pose = odometry::advance_by_distances(self.pose, d1_m, d2_m, wheelbase_m)?;
        let mut bands = expand_bands(&self.bands, d1_m, d2_m, wheelbase_m, config)?;
        // Keep the heading bands unwrapped around the wrapped estimate.
        let unwrapped = self.pose.heading_rad + heading_change_rad(d1_m, d2_m, wheelbase_m);
        let shift = pose.heading_rad - unwrapped;
        if shift != 0.0 {
            bands.heading_lo_rad += shift;
            bands.heading_hi_rad += shift;
        }
        self.pose = pose;
        self.bands = bands;
        Ok(())
    }

    /// Contract the bands after a position correction (§4.4.2, figure 4.2):
    /// the estimate becomes `pose` and the bands `bands`, the estimated
    /// error of the correction. The bands must be finite, ordered and
    /// contain the pose (heading modulo 2π; it is re-unwrapped around the
    /// pose). On error nothing changes.
    pub fn reset(&mut self, pose: Pose, bands: PoseBands) -> Result<(), BandError> {
        (self.pose, self.bands) = normalised(pose, bands)?;
        Ok(())
    }

    /// [`ErrorBands::reset`] with bands of the given half-widths around the
    /// pose.
    pub fn reset_around(
        &mut self,
        pose: Pose,
        half_x_m: f64,
        half_y_m: f64,
        half_heading_rad: f64,
    ) -> Result<(), BandError> {
        self.reset(pose, PoseBands::around(pose, half_x_m, half_y_m, half_heading_rad))
    }

    /// Whether a pose lies in the bands (heading modulo 2π).
    pub fn contains(&self, pose: Pose) -> bool {
        let b = &self.bands;
        (b.x_lo_m..=b.x_hi_m).contains(&pose.x_m)
            && (b.y_lo_m..=b.y_hi_m).contains(&pose.y_m)
            && Interval { lo: b.heading_lo_rad, hi: b.heading_hi_rad }
                .contains_angle(pose.heading_rad)
    }

    /// Lost along a board (§4.4.2 (2)): the band half-width along the
    /// board direction `direction_rad` is at least `lost_half_width_m`
    /// (±0.5 m: a notch seen could be either of two, 1 m apart).
    pub fn is_lost_along(&self, direction_rad: f64, config: &BandConfig) -> bool {
        reaches(half_width_along_m(&self.bands, direction_rad), config.lost_half_width_m)
    }

    /// Lost in general: the X or the Y band half-width is at least
    /// `lost_half_width_m` (NaN counts as lost).
    pub fn is_lost(&self, config: &BandConfig) -> bool {
        let half = 0.5 * self.bands.width_x_m().max(self.bands.width_y_m());
        reaches(half, config.lost_half_width_m)
    }
}

#[cfg(test)]
mod quantisation_tests {
    use super::*;

    #[test]
    fn the_margin_is_one_count_per_wheel_and_does_not_pile_up() {
        let g = Geometry::default();
        let m = quantisation_margin(&g);
        assert!((m.heading_rad - 2.0 * g.metres_per_count / g.wheelbase_m).abs() < 1e-15);
        // One count of difference is about half a degree (§7.3.2).
        assert!(
            (0.5 * m.heading_rad).to_degrees() > 0.45 && (0.5 * m.heading_rad).to_degrees() < 0.55
        );
        let old = PoseBands::around(Pose::new(1.0, 0.0, 0.0), 0.05, 0.05, 0.02);
        // A lateral correction sets y and θ only.
        let new = PoseBands {
            y_lo_m: -0.001,
            y_hi_m: 0.001,
            heading_lo_rad: -0.001,
            heading_hi_rad: 0.001,
            ..old
        };
        let b = with_quantisation(&old, &new, m);
        assert_eq!((b.x_lo_m, b.x_hi_m), (old.x_lo_m, old.x_hi_m));
        assert!((b.width_y_m() - (0.002 + 2.0 * m.position_m)).abs() < 1e-15);
        assert!((b.width_heading_rad() - (0.002 + 2.0 * m.heading_rad)).abs() < 1e-15);
        // Applied again with the same bands nothing changes.
        assert_eq!(with_quantisation(&b, &b, m), b);
    }
}
