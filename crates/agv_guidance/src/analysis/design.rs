//! The chapter-7 design figures of one set of control constants, in one
//! place (`agvtool analyze`): the continuous basic loop (§7.2–§7.5), the
//! loop with the linear curvature-rate limiter (§7.6, eqs. 7.39–7.43), the
//! sampled loop (eqs. 7.44–7.54) and the curve-following offset
//! (eqs. 7.26–7.34); and Tables 7.1 and 7.2 computed beside the values
//! the thesis prints.
//!
//! Invariants: pure functions of their inputs; every figure that cannot
//! be computed for the given constants is `None` with the reason kept
//! (`Figure::Unavailable`), never a NaN; the printed table values are the
//! thesis' as transcribed in `tests/analysis_tables.rs`, which checks our
//! computation against each of them.

use serde::Serialize;

use super::{AnalysisError, BasicLoop, Damping, DiscreteLoop, LimitedLoop};
use super::{stall_step_m, steady_curve_offset_m};

/// A figure, or why it is not available for these constants.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum Figure<T> {
    Value(T),
    Unavailable { unavailable: String },
}

impl<T> From<Result<T, AnalysisError>> for Figure<T> {
    fn from(r: Result<T, AnalysisError>) -> Self {
        match r {
            Ok(v) => Figure::Value(v),
            Err(e) => Figure::Unavailable { unavailable: e.to_string() },
        }
    }
}

impl<T: Copy> Figure<T> {
    pub fn value(&self) -> Option<T> {
        match self {
            Figure::Value(v) => Some(*v),
            Figure::Unavailable { .. } => None,
        }
    }
}

/// The constants analysed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DesignInput {
    pub k_p: f64,
    pub k_pd: f64,
    /// `k_l` of eq. 7.39, or `None` for no limiter.
    pub k_l: Option<f64>,
    pub speed_m_s: f64,
    /// Control interval `T_s`.
    pub sample_time_s: f64,
    /// Curve radius for the steady-state offset (positive = right turn).
    pub curve_radius_m: f64,
    /// Curvature change per interval at which a stepper stalls (§7.6,
    /// Table 7.1: 0.8 m⁻¹), for the largest step of distance error.
    pub stall_curvature_change_per_m: f64,
}

/// A pole of the loop, `re + j·im` (1/s in the s-plane, unitless in z).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Pole {
    pub re: f64,
    pub im: f64,
}

/// A step response's figures.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Response {
    /// Time to 95 % of the step (eq. 7.19's definition).
    pub rise_time_95_s: f64,
    /// `M_p` as a fraction of the step, and when (0 when it never crosses).
    pub overshoot_fraction: f64,
    pub overshoot_time_s: f64,
}

/// Every design figure of the constants.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DesignFigures {
    pub input: DesignInput,
    /// Continuous basic loop (eqs. 7.8–7.21).
    pub continuous_poles: Figure<[Pole; 2]>,
    /// "under", "critical" or "over" (eq. 7.15).
    pub damping: Figure<&'static str>,
    pub natural_frequency_rad_s: Figure<f64>,
    pub damping_factor: Figure<f64>,
    pub continuous_response: Figure<Response>,
    /// `k_pd = k_p/4` (eq. 7.15): critical damping of the basic loop.
    pub critical_k_pd_continuous: f64,
    /// With the limiter (§7.6): the s-plane breakaway gain (eq. 7.43) and
    /// the response with the given `k_pd`. `None` without a limiter.
    pub critical_k_pd_limited: Option<Figure<f64>>,
    pub limited_response: Option<Figure<Response>>,
    /// The sampled loop (eqs. 7.44–7.54): poles in z with the given
    /// `k_pd`, and the w-plane critical gain (Table 7.2).
    pub discrete_poles: Figure<Vec<Pole>>,
    pub critical_k_pd_w_plane: Figure<f64>,
    /// Steady offset on the curve without and with the segment curvature
    /// fed forward (eqs. 7.31, 7.34).
    pub curve_offset_without_feedforward_m: Figure<f64>,
    pub curve_offset_with_feedforward_m: Figure<f64>,
    /// Largest distance-error step without a stall (Table 7.1, last column).
    pub stall_free_step_m: Figure<f64>,
}

fn pole(c: super::Complex) -> Pole {
    Pole { re: c.re, im: c.im }
}

fn response(s: super::StepSummary) -> Response {
    Response {
        rise_time_95_s: s.rise_time_95_s,
        overshoot_fraction: s.overshoot.fraction,
        overshoot_time_s: s.overshoot.time_s,
    }
}

/// All figures for `input`.
pub fn figures(input: &DesignInput) -> DesignFigures {
    let DesignInput { k_p, k_pd, k_l, speed_m_s, sample_time_s, curve_radius_m, .. } = *input;
    let basic = BasicLoop::new(k_p, k_pd, speed_m_s);
    let basic_ref = basic.as_ref().map_err(Clone::clone);
    // A critically or overdamped loop does not overshoot (eq. 7.20 is for
    // the underdamped case only).
    let continuous_response = basic_ref.clone().and_then(|b| {
        let overshoot = b.peak_overshoot().ok();
        Ok(Response {
            rise_time_95_s: b.rise_time_95_s()?,
            overshoot_fraction: overshoot.map_or(0.0, |o| o.fraction),
            overshoot_time_s: overshoot.map_or(0.0, |o| o.time_s),
        })
    });
    let limited = k_l.map(|k_l| LimitedLoop::new(k_p, k_pd, speed_m_s, k_l, sample_time_s));
    let discrete = DiscreteLoop::new(k_p, speed_m_s, k_l, sample_time_s);
    DesignFigures {
        input: *input,
        continuous_poles: basic_ref.clone().map(|b| b.poles().map(pole)).into(),
        damping: basic_ref
            .clone()
            .map(|b| match b.damping() {
                Damping::Under => "under",
                Damping::Critical => "critical",
                Damping::Over => "over",
            })
            .into(),
        natural_frequency_rad_s: basic_ref.clone().map(|b| b.natural_frequency_rad_s()).into(),
        damping_factor: basic_ref.map(|b| b.damping_factor()).into(),
        continuous_response: continuous_response.into(),
        critical_k_pd_continuous: k_p / 4.0,
        critical_k_pd_limited: limited
            .clone()
            .map(|l| l.and_then(|l| l.critical()).map(|c| c.gain).into()),
        limited_response: limited.map(|l| l.and_then(|l| l.step()).map(response).into()),
        discrete_poles: discrete
            .clone()
            .and_then(|d| d.poles_z(k_pd))
            .map(|p| p.into_iter().map(pole).collect())
            .into(),
        critical_k_pd_w_plane: discrete.and_then(|d| d.critical_w()).map(|c| c.gain).into(),
        curve_offset_without_feedforward_m: steady_curve_offset_m(curve_radius_m, k_p, k_pd, 0.0)
            .into(),
        curve_offset_with_feedforward_m: steady_curve_offset_m(
            curve_radius_m,
            k_p,
            k_pd,
            1.0 / curve_radius_m,
        )
        .into(),
        stall_free_step_m: stall_step_m(
            input.stall_curvature_change_per_m,
            k_p,
            k_pd,
            k_l.unwrap_or(1.0),
        )
        .into(),
    }
}

/// One sample of a step-disturbance response: the fraction of a position
/// correction still to be taken out (§7.1; 1 at the step, 0 on the path).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ResponseSample {
    pub t_s: f64,
    pub remaining: f64,
}

/// The step-disturbance responses over `duration_s`: the continuous basic
/// loop (closed form, eqs. 7.16–7.21) and the sampled loop as the rig runs
/// it (zero-order hold, eqs. 7.44–7.54, with the limiter when `k_l` is
/// set), one sample per control interval.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Responses {
    pub continuous: Vec<ResponseSample>,
    pub sampled: Vec<ResponseSample>,
}

pub fn responses(input: &DesignInput, duration_s: f64) -> Result<Responses, AnalysisError> {
    let t_s = input.sample_time_s;
    let samples = (duration_s / t_s).ceil().max(1.0) as usize;
    let basic = BasicLoop::new(input.k_p, input.k_pd, input.speed_m_s)?;
    let continuous = (0..samples)
        .map(|k| {
            let t = k as f64 * t_s;
            Ok(ResponseSample { t_s: t, remaining: basic.remaining_fraction(t)? })
        })
        .collect::<Result<_, AnalysisError>>()?;
    let discrete = DiscreteLoop::new(input.k_p, input.speed_m_s, input.k_l, t_s)?;
    let sampled = super::response::discrete_response(&discrete.open_loop_z(), input.k_pd, samples)?
        .into_iter()
        .enumerate()
        .map(|(k, remaining)| ResponseSample { t_s: k as f64 * t_s, remaining })
        .collect();
    Ok(Responses { continuous, sampled })
}

/// The sampled loop's closed-loop z-plane poles for each gain: the root
/// locus over `k_pd` (the thesis draws it in the w-plane, figure 7.12;
/// the z-plane poles are the same points mapped by eq. 7.47's bilinear
/// transform).
pub fn root_locus_z(
    input: &DesignInput,
    k_pd_values: &[f64],
) -> Result<Vec<(f64, Vec<Pole>)>, AnalysisError> {
    let discrete = DiscreteLoop::new(input.k_p, input.speed_m_s, input.k_l, input.sample_time_s)?;
    k_pd_values
        .iter()
        .map(|&k| Ok((k, discrete.poles_z(k)?.into_iter().map(pole).collect())))
        .collect()
}

/// Speed, interval and stall curvature of Tables 7.1 and 7.2 (§7.6).
pub const TABLE_SPEED_M_S: f64 = 0.2;
pub const TABLE_SAMPLE_TIME_S: f64 = 0.1;
pub const TABLE_STALL_CURVATURE_PER_M: f64 = 0.8;

/// Table 7.1 as printed: k_l (None = no limiter), k_pd, t_r (s),
/// 0.8/(k_p k_pd k_l) (m), all at k_p V = 0.8 (k_p = 4).
pub const TABLE_7_1: [(Option<f64>, f64, f64, f64); 6] = [
    (Some(0.1), 0.656, 17.05, 3.047),
    (Some(0.2), 0.812, 13.99, 1.231),
    (Some(0.5), 0.922, 12.60, 0.434),
    (Some(0.8), 0.951, 12.30, 0.263),
    (Some(1.0), 0.960, 12.22, 0.208),
    (None, 1.000, 11.90, 0.200),
];

/// Table 7.2 as printed (V = 0.2 m/s): k_l, k_p, k_pd s-plane, k_pd
/// w-plane.
pub const TABLE_7_2: [(Option<f64>, f64, f64, f64); 4] = [
    (None, 4.0, 1.000, 0.980),
    (Some(0.1), 4.0, 0.656, 0.670),
    (Some(0.2), 4.0, 0.812, 0.823),
    (Some(0.1), 10.0, 0.962, 0.999),
];

/// Critical `k_pd` in the s-plane: eq. 7.15 without a limiter, the
/// breakaway of eq. 7.43 with one.
pub fn s_plane_critical_k_pd(k_p: f64, k_l: Option<f64>) -> Result<f64, AnalysisError> {
    match k_l {
        None => Ok(k_p / 4.0),
        Some(k_l) => Ok(LimitedLoop::new(k_p, 1.0, TABLE_SPEED_M_S, k_l, TABLE_SAMPLE_TIME_S)?
            .critical()?
            .gain),
    }
}

/// Rise time of the table's loop with gain `k_pd` (the basic loop without
/// a limiter).
pub fn table_rise_time_s(k_p: f64, k_pd: f64, k_l: Option<f64>) -> Result<f64, AnalysisError> {
    match k_l {
        None => BasicLoop::new(k_p, k_pd, TABLE_SPEED_M_S)?.rise_time_95_s(),
        Some(k_l) => Ok(LimitedLoop::new(k_p, k_pd, TABLE_SPEED_M_S, k_l, TABLE_SAMPLE_TIME_S)?
            .step()?
            .rise_time_95_s),
    }
}

/// A printed value and ours.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Compared {
    pub printed: f64,
    pub ours: Figure<f64>,
}

impl Compared {
    fn new(printed: f64, ours: Result<f64, AnalysisError>) -> Self {
        Self { printed, ours: ours.into() }
    }

    /// Ours − printed.
    pub fn difference(&self) -> Option<f64> {
        self.ours.value().map(|o| o - self.printed)
    }
}

/// One row of Table 7.1 (rise time with the printed gain, as the thesis
/// computed it).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Table71Row {
    pub k_l: Option<f64>,
    pub k_pd: Compared,
    pub rise_time_s: Compared,
    pub stall_free_step_m: Compared,
}

/// One row of Table 7.2.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Table72Row {
    pub k_l: Option<f64>,
    pub k_p: f64,
    pub k_pd_s_plane: Compared,
    pub k_pd_w_plane: Compared,
}

/// Table 7.1 with our values beside the printed ones.
pub fn table_7_1() -> Vec<Table71Row> {
    let k_p = 0.8 / TABLE_SPEED_M_S;
    TABLE_7_1
        .iter()
        .map(|&(k_l, k_pd, t_r, step)| Table71Row {
            k_l,
            k_pd: Compared::new(k_pd, s_plane_critical_k_pd(k_p, k_l)),
            rise_time_s: Compared::new(t_r, table_rise_time_s(k_p, k_pd, k_l)),
            stall_free_step_m: Compared::new(
                step,
                s_plane_critical_k_pd(k_p, k_l).and_then(|g| {
                    stall_step_m(TABLE_STALL_CURVATURE_PER_M, k_p, g, k_l.unwrap_or(1.0))
                }),
            ),
        })
        .collect()
}

/// Table 7.2 with our values beside the printed ones.
pub fn table_7_2() -> Vec<Table72Row> {
    TABLE_7_2
        .iter()
        .map(|&(k_l, k_p, s_gain, w_gain)| Table72Row {
            k_l,
            k_p,
            k_pd_s_plane: Compared::new(s_gain, s_plane_critical_k_pd(k_p, k_l)),
            k_pd_w_plane: Compared::new(
                w_gain,
                DiscreteLoop::new(k_p, TABLE_SPEED_M_S, k_l, TABLE_SAMPLE_TIME_S)
                    .and_then(|d| d.critical_w())
                    .map(|c| c.gain),
            ),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn thesis_final_design() -> DesignInput {
        // §7.6: the rig's final design, k_p = 4, k_pd = 0.823, k_l = 0.2.
        DesignInput {
            k_p: 4.0,
            k_pd: 0.823,
            k_l: Some(0.2),
            speed_m_s: 0.2,
            sample_time_s: 0.1,
            curve_radius_m: 1.0,
            stall_curvature_change_per_m: 0.8,
        }
    }

    #[test]
    fn the_final_design_sits_at_the_limited_loops_critical_gain() {
        let f = figures(&thesis_final_design());
        // k_pd below k_p/4 = 1: the basic loop alone would be overdamped.
        assert_eq!(f.damping.value(), Some("over"));
        let limited = f.critical_k_pd_limited.and_then(|g| g.value()).unwrap();
        assert!((limited - 0.812).abs() < 0.0005, "{limited}");
        let w = f.critical_k_pd_w_plane.value().unwrap();
        assert!((w - 0.8298).abs() < 0.0005, "{w}");
        // Feeding κ_seg forward removes the curve offset (eq. 7.34).
        assert_eq!(f.curve_offset_with_feedforward_m.value(), Some(0.0));
        let without = f.curve_offset_without_feedforward_m.value().unwrap();
        assert!(without.abs() > 0.1, "{without}");
        let step = f.stall_free_step_m.value().unwrap();
        assert!((step - 0.8 / (4.0 * 0.823 * 0.2)).abs() < 1e-12);
    }

    #[test]
    fn the_sampled_response_follows_the_continuous_one_and_settles() {
        let input = DesignInput { k_pd: 1.0, k_l: None, ..thesis_final_design() };
        let r = responses(&input, 40.0).unwrap();
        assert_eq!(r.continuous.len(), r.sampled.len());
        assert_eq!(r.continuous[0].remaining, 1.0);
        // Critically damped: the rise time of eq. 7.19 (11.86 s) in both.
        let at = |v: &[ResponseSample], t: f64| v[(t / 0.1).round() as usize].remaining;
        assert!((at(&r.continuous, 11.86) - 0.05).abs() < 0.002);
        assert!((at(&r.sampled, 11.86) - 0.05).abs() < 0.01, "{}", at(&r.sampled, 11.86));
        assert!(r.sampled.last().unwrap().remaining.abs() < 1e-3);
        let locus = root_locus_z(&input, &[0.5, 1.0]).unwrap();
        assert_eq!(locus.len(), 2);
        assert!(locus.iter().all(|(_, p)| p.iter().all(|p| p.re.hypot(p.im) < 1.0)));
    }

    #[test]
    fn impossible_constants_are_unavailable_not_nan() {
        let f = figures(&DesignInput { k_pd: 0.0, ..thesis_final_design() });
        assert!(f.continuous_poles.value().is_none());
        // An overdamped loop has a rise time and no overshoot.
        let over = figures(&DesignInput { k_pd: 0.5, k_l: None, ..thesis_final_design() });
        let r = over.continuous_response.value().unwrap();
        assert!(r.rise_time_95_s > 0.0 && r.overshoot_fraction == 0.0, "{r:?}");
        assert!(matches!(f.continuous_response, Figure::Unavailable { .. }));
        for figure in [&f.natural_frequency_rad_s, &f.damping_factor] {
            assert!(figure.value().is_none_or(f64::is_finite), "{figure:?}");
        }
    }

    #[test]
    fn the_tables_put_ours_beside_the_printed_values() {
        let t1 = table_7_1();
        assert_eq!(t1.len(), 6);
        // Row k_l = 0.2 reproduces to the printed precision.
        let row = &t1[1];
        assert!(row.k_pd.difference().unwrap().abs() <= 0.0005);
        assert!(row.rise_time_s.difference().unwrap().abs() <= 0.005);
        // The unlimited row: the thesis rounds eq. 7.19's root 11.860 s up.
        assert!((t1[5].rise_time_s.difference().unwrap() + 0.040).abs() < 0.001);
        let t2 = table_7_2();
        assert!((t2[2].k_pd_w_plane.difference().unwrap() - 0.0068).abs() < 0.0005);
    }
}
