//! The steering controller against chapter 7 with an ideal kinematic
//! vehicle: every 100 ms the controller reads the exact pose in the
//! segment's local frame, and the vehicle then follows the applied
//! curvature exactly, at constant speed, for one interval (a zero-order
//! hold, as in §7.7.2). No encoder quantisation unless a test says so.
//!
//! Each test prints its measured numbers next to the thesis' (run with
//! `--nocapture` to see them).

use agv_guidance::control::{ControlInput, ControlOutput, Controller, SteeringScale};
use agv_guidance::local_frame::{CurvePath, LinePath, PathSegment};
use agv_guidance::wheels::{steps_per_metre, wheel_outputs};
use agv_types::config::{ControlConfig, CurvatureLimiter, DriveConfig, GainSchedule, Geometry};
use agv_types::{Direction, LocalPose, Pose};

const TS: f64 = 0.1;

/// Exact motion on a circular arc (or line) for `dt` at signed speed `v`.
fn advance(p: Pose, v: f64, kappa: f64, dt: f64) -> Pose {
    let s = v * dt;
    let dth = kappa * s;
    let (x, y) = if dth.abs() < 1e-12 {
        (p.x_m + s * p.heading_rad.cos(), p.y_m + s * p.heading_rad.sin())
    } else {
        let r = 1.0 / kappa;
        let t1 = p.heading_rad + dth;
        (p.x_m + r * (t1.sin() - p.heading_rad.sin()), p.y_m + r * (p.heading_rad.cos() - t1.cos()))
    };
    Pose::new(x, y, p.heading_rad + dth)
}

struct Run {
    /// Local pose at t = i·T_s, i = 0..
    local: Vec<LocalPose>,
    out: Vec<ControlOutput>,
}

struct Sim {
    segment: PathSegment,
    start: LocalPose,
    speed_m_s: f64,
    direction: Direction,
    y_offset_m: f64,
    config: ControlConfig,
    /// Pass the applied curvature through the stepper quantisation.
    quantise_wheels: bool,
}

impl Sim {
    fn run(&self, duration_s: f64) -> Run {
        let geometry = Geometry::default();
        let drive = DriveConfig::default();
        let scale = SteeringScale {
            wheelbase_m: geometry.wheelbase_m,
            steps_per_metre: steps_per_metre(&geometry, &drive),
        };
        let mut ctl = Controller::new(self.config.clone(), scale);
        let mut pose = self.segment.to_global(self.start);
        let mut hint = 0.0;
        let v = self.direction.sign() * self.speed_m_s;
        let mut run = Run { local: vec![], out: vec![] };
        for _ in 0..(duration_s / TS).round() as usize {
            let seg = self.segment.to_local(pose, hint).unwrap();
            hint = seg.swept_rad;
            let out = ctl
                .step(&ControlInput {
                    y_m: seg.local.y_m,
                    heading_rad: seg.local.heading_rad,
                    y_offset_m: self.y_offset_m,
                    segment_curvature_per_m: self.segment.curvature_per_m(),
                    speed_m_s: self.speed_m_s,
                    direction: self.direction,
                })
                .unwrap();
            let (v_real, k_real) = if self.quantise_wheels {
                let w = wheel_outputs(v, out.curvature.applied_per_m, &geometry, &drive).unwrap();
                (w.realised_speed_m_s(), w.realised_curvature_per_m(geometry.wheelbase_m).unwrap())
            } else {
                (v, out.curvature.applied_per_m)
            };
            run.local.push(seg.local);
            run.out.push(out);
            pose = advance(pose, v_real, k_real, TS);
        }
        run
    }
}

fn fixed(k_p: f64, k_pd: f64, limiter: CurvatureLimiter, use_seg: bool) -> ControlConfig {
    ControlConfig {
        gains: GainSchedule::Fixed { k_p, k_pd },
        limiter,
        use_segment_curvature: use_seg,
        ..ControlConfig::default()
    }
}

/// The §7.3.1 step: LF on heading 0 with y_lw = 20 cm, vehicle on the
/// x axis at full speed.
fn step_sim(speed: f64, config: ControlConfig, direction: Direction) -> Sim {
    Sim {
        segment: PathSegment::Line(LinePath {
            start_x_m: 0.0,
            start_y_m: 0.0,
            heading_rad: 0.0,
            length_m: 100.0,
            direction,
        }),
        start: LocalPose::default(),
        speed_m_s: speed,
        direction,
        y_offset_m: 0.2,
        config,
        quantise_wheels: false,
    }
}

/// First time (linearly interpolated between samples) at which y reaches
/// `level`.
fn first_crossing(run: &Run, level: f64) -> f64 {
    let ys: Vec<f64> = run.local.iter().map(|l| l.y_m).collect();
    for i in 1..ys.len() {
        if ys[i] >= level {
            let f = (level - ys[i - 1]) / (ys[i] - ys[i - 1]);
            return (i as f64 - 1.0 + f) * TS;
        }
    }
    f64::INFINITY
}

/// Peak of y (parabolic interpolation around the largest sample).
fn peak(run: &Run) -> (f64, f64) {
    let ys: Vec<f64> = run.local.iter().map(|l| l.y_m).collect();
    let (i, _) =
        ys.iter().enumerate().fold((0, f64::MIN), |a, (i, &y)| if y > a.1 { (i, y) } else { a });
    if i == 0 || i + 1 == ys.len() {
        return (i as f64 * TS, ys[i]);
    }
    let (a, b, c) = (ys[i - 1], ys[i], ys[i + 1]);
    let d = 0.5 * (a - c) / (a - 2.0 * b + c);
    ((i as f64 + d) * TS, b - 0.25 * (a - c) * d)
}

fn within(measured: f64, thesis: f64, rel: f64) -> bool {
    ((measured - thesis) / thesis).abs() <= rel
}

#[test]
fn critically_damped_step_7_3_1() {
    let run =
        step_sim(0.2, fixed(4.0, 1.0, CurvatureLimiter::None, true), Direction::Forward).run(30.0);
    let t_r = first_crossing(&run, 0.95 * 0.2);
    let peak_heading_deg =
        run.local.iter().map(|l| l.heading_rad).fold(f64::MIN, f64::max).to_degrees();
    let k0 = run.out[0].curvature.applied_per_m;
    let (_, y_max) = peak(&run);
    // The analytic double pole (eq. 7.14) and t_r of eq. 7.19.
    let pole = -4.0 * 0.2 / 2.0;
    let t_r_analytic = {
        let f = |t: f64| (1.0 - pole * t) * (pole * t).exp() - 0.05;
        let (mut lo, mut hi) = (1.0, 30.0);
        for _ in 0..100 {
            let mid = 0.5 * (lo + hi);
            if f(mid) > 0.0 { lo = mid } else { hi = mid }
        }
        lo
    };
    println!(
        "7.3.1 k_p=4 k_pd=1 V=0.2: t_r = {t_r:.2} s (thesis 11.9; 7.19 solved: {t_r_analytic:.2}), \
         peak θ' = {peak_heading_deg:.2}° (thesis 8.5), κ₀ = {k0:.3} (thesis 0.8), \
         overshoot {:.4}",
        y_max / 0.2 - 1.0
    );
    assert!((pole + 0.4f64).abs() < 1e-12);
    assert!((t_r_analytic - 11.9).abs() < 0.05);
    assert!(within(t_r, 11.9, 0.05), "{t_r}");
    assert!(within(peak_heading_deg, 8.5, 0.05), "{peak_heading_deg}");
    assert!(within(k0, 0.8, 0.05), "{k0}");
    // Right turn first (positive κ), then left (§7.3.1, figure 7.3d).
    assert!(k0 > 0.0 && run.out.iter().any(|o| o.curvature.applied_per_m < -0.01));
    // Critically damped: no more than a trace of overshoot.
    assert!(y_max < 0.2 * 1.01, "{y_max}");
}

#[test]
fn underdamped_step_7_3_1() {
    let run =
        step_sim(0.2, fixed(1.0, 3.0, CurvatureLimiter::None, true), Direction::Forward).run(40.0);
    let (t_p, y_max) = peak(&run);
    let m_p = y_max / 0.2 - 1.0;
    // Analytic eqs. 7.18, 7.20, 7.21.
    let xi = (1.0f64 * 3.0).sqrt() / (2.0 * 3.0);
    let w = (1.0f64 * 3.0).sqrt() * 0.2;
    let m_p_analytic = (-std::f64::consts::PI * xi / (1.0 - xi * xi).sqrt()).exp();
    let t_p_analytic = std::f64::consts::PI / (w * (1.0 - xi * xi).sqrt());
    println!(
        "7.3.1 k_p=1 k_pd=3: M_p = {m_p:.3} at t_p = {t_p:.2} s (thesis 0.39 at 9.47 s; \
         analytic ξ = {xi:.3}, M_p = {m_p_analytic:.3}, t_p = {t_p_analytic:.2})"
    );
    assert!((xi - 0.289).abs() < 0.001);
    assert!(within(m_p_analytic, 0.39, 0.01) && within(t_p_analytic, 9.47, 0.005));
    assert!(within(m_p, 0.39, 0.05), "{m_p}");
    assert!(within(t_p, 9.47, 0.05), "{t_p}");
}

fn curve_sim(k_p: f64, k_pd: f64, use_seg: bool, start_y: f64) -> Sim {
    curve_sim_dir(k_p, k_pd, use_seg, start_y, Direction::Forward)
}

fn curve_sim_dir(k_p: f64, k_pd: f64, use_seg: bool, start_y: f64, direction: Direction) -> Sim {
    // §7.4: CF,F,0.08,0.9,360.0 entered from a line on heading 0.
    Sim {
        segment: PathSegment::Curve(CurvePath {
            start_x_m: 1.0,
            start_y_m: 0.0,
            start_heading_rad: 0.0,
            radius_m: 0.9,
            angle_rad: std::f64::consts::TAU,
            direction,
        }),
        start: LocalPose { x_m: 0.0, y_m: start_y, heading_rad: 0.0 },
        speed_m_s: 0.08,
        direction,
        y_offset_m: 0.0,
        config: fixed(k_p, k_pd, CurvatureLimiter::None, use_seg),
        quantise_wheels: false,
    }
}

fn y_ss_7_31(r: f64, k_p: f64, k_pd: f64) -> f64 {
    (r - (r * r + 4.0 / (k_p * k_pd)).sqrt()) / 2.0
}

#[test]
fn curve_without_segment_curvature_7_4() {
    for (k_p, k_pd, thesis_cm) in [(4.0, 1.0, -22.27), (8.0, 2.0, -6.48)] {
        let run = curve_sim(k_p, k_pd, false, 0.0).run(60.0);
        let last = run.local.last().unwrap();
        let y_cm = last.y_m * 100.0;
        let formula_cm = y_ss_7_31(0.9, k_p, k_pd) * 100.0;
        let k_ss = run.out.last().unwrap().curvature.applied_per_m;
        println!(
            "7.4 r=0.9 k_p={k_p} k_pd={k_pd} no κ_seg: y_ss = {y_cm:.2} cm (thesis {thesis_cm}; \
             7.31 {formula_cm:.2}), θ'_ss = {:.4}°, κ_ss = {k_ss:.3} m⁻¹",
            last.heading_rad.to_degrees()
        );
        assert!((formula_cm - thesis_cm).abs() < 0.01);
        assert!(within(y_cm, thesis_cm, 0.05), "{y_cm}");
        assert!(last.heading_rad.abs() < 1e-3);
        if k_p == 4.0 {
            // eq. 7.28: κ_ss = 1/(r − y_ss) = 0.89 m⁻¹.
            assert!(within(k_ss, 0.89, 0.05), "{k_ss}");
        }
    }
}

#[test]
fn curve_with_segment_curvature_7_4() {
    let run = curve_sim(4.0, 1.0, true, 0.0).run(60.0);
    let worst = run.local.iter().map(|l| l.y_m.abs()).fold(0.0, f64::max);
    println!("7.4 with κ_seg: max |y| = {:.3} mm (thesis ≈ 0)", worst * 1e3);
    assert!(worst < 1e-9);
    // eq. 7.9: a 50 cm error entering the curve decays without overshoot.
    let run = curve_sim(4.0, 1.0, true, -0.5).run(60.0);
    let last = run.local.last().unwrap().y_m;
    let overshoot = run.local.iter().map(|l| l.y_m).fold(f64::MIN, f64::max);
    println!(
        "7.9 50 cm entry error: y(60 s) = {:.2} mm, max y = {:.2} mm",
        last * 1e3,
        overshoot * 1e3
    );
    assert!(last.abs() < 0.005);
    assert!(overshoot < 0.01);
}

#[test]
fn reverse_curve_follows_with_segment_curvature() {
    // Backing round the circle: κ_seg = 1/r still cancels the segment's
    // yaw rate (θ decreases), and offsets decay as forwards.
    let run = curve_sim_dir(4.0, 1.0, true, 0.0, Direction::Reverse).run(60.0);
    assert!(run.local.iter().all(|l| l.y_m.abs() < 1e-9));
    assert!(run.local.last().unwrap().x_m < -4.0);
    let fwd = curve_sim_dir(4.0, 1.0, true, 0.2, Direction::Forward).run(60.0);
    let rev = curve_sim_dir(4.0, 1.0, true, 0.2, Direction::Reverse).run(60.0);
    let (yf, yr) = (fwd.local.last().unwrap().y_m, rev.local.last().unwrap().y_m);
    println!("reverse curve: y(60 s) from 20 cm = {:.3} mm (forward {:.3} mm)", yr * 1e3, yf * 1e3);
    assert!(yr.abs() < 0.002 && yf.abs() < 0.002);
    // Without κ_seg the reverse offset is the mirror of eq. 7.31's: the
    // vehicle still sits outside the curve.
    let run = curve_sim_dir(4.0, 1.0, false, 0.0, Direction::Reverse).run(60.0);
    let y = run.local.last().unwrap().y_m;
    assert!(within(y, y_ss_7_31(0.9, 4.0, 1.0), 0.05), "{y}");
}

#[test]
fn velocity_dependent_gains_keep_rise_time_7_5() {
    // §7.5's unlimited loop: k_pd = k_p/4 (eq. 7.38), no limiter.
    let cfg = ControlConfig {
        gains: GainSchedule::VelocityDependent {
            k_p_times_speed: 0.8,
            k_pd_ratio: 0.25,
            min_speed_m_s: 0.1,
        },
        limiter: CurvatureLimiter::None,
        ..ControlConfig::default()
    };
    let mut times = vec![];
    for v in [0.2, 0.1, 0.3] {
        let run = step_sim(v, cfg.clone(), Direction::Forward).run(40.0);
        let t_r = first_crossing(&run, 0.19);
        times.push(t_r);
        let o = run.out[0];
        println!(
            "7.5 V={v}: k_p={:.2} k_pd={:.2} t_r={t_r:.2} s (thesis ≈ 11.9 at any V)",
            o.k_p, o.k_pd
        );
        assert!((o.k_p - 0.8 / v).abs() < 1e-9 && (o.k_pd - 0.2 / v).abs() < 1e-9);
        assert!(within(t_r, 11.9, 0.05), "{v}: {t_r}");
    }
    // Below 0.1 m/s the gains are held at 8 and 2, so t_r scales with 1/V.
    let run = step_sim(0.05, cfg, Direction::Forward).run(60.0);
    let o = run.out[0];
    assert!((o.k_p - 8.0).abs() < 1e-9 && (o.k_pd - 2.0).abs() < 1e-9);
    let t_r = first_crossing(&run, 0.19);
    println!("7.5 V=0.05 (held 8/2): t_r = {t_r:.2} s (2 × 11.9 = 23.8 expected)");
    assert!(within(t_r, 23.8, 0.05), "{t_r}");
}

#[test]
fn reverse_step_has_the_same_response() {
    let fwd =
        step_sim(0.2, fixed(4.0, 1.0, CurvatureLimiter::None, true), Direction::Forward).run(30.0);
    let rev =
        step_sim(0.2, fixed(4.0, 1.0, CurvatureLimiter::None, true), Direction::Reverse).run(30.0);
    let (tf, tr) = (first_crossing(&fwd, 0.19), first_crossing(&rev, 0.19));
    println!(
        "reverse: t_r = {tr:.2} s (forward {tf:.2} s), gains {} {}",
        rev.out[0].k_p, rev.out[0].k_pd
    );
    assert!((tf - tr).abs() < 1e-6);
    assert!(rev.out[0].k_p < 0.0 && rev.out[0].k_pd < 0.0);
    // The vehicle really went backwards.
    assert!(rev.local.last().unwrap().x_m < -5.0);
}

fn limited_step(k_pd: f64, limiter: CurvatureLimiter) -> (Run, f64, f64) {
    let run = step_sim(0.2, fixed(4.0, k_pd, limiter, true), Direction::Forward).run(60.0);
    let t_r = first_crossing(&run, 0.19);
    let (_, y_max) = peak(&run);
    (run, t_r, (y_max / 0.2 - 1.0).max(0.0))
}

#[test]
fn linear_limiter_7_6() {
    // Figure 7.15: k_l = 0.2, k_pd = 0.823 reaches 95 % in about 14 s.
    let (run, t_series, over) =
        limited_step(0.823, CurvatureLimiter::LinearDemandHeading { k_l: 0.2 });
    let (lit, t_literal, over_literal) = limited_step(0.823, CurvatureLimiter::Linear { k_l: 0.2 });
    println!(
        "7.6 k_l=0.2 k_pd=0.823: t_r = {t_series:.2} s with the analysed (series) block, \
         {t_literal:.2} s with 7.39 on κ (thesis ≈ 14; table 7.1 13.99); overshoot {over:.4} / \
         {over_literal:.4}; κ₀ = {:.3} / {:.3}",
        run.out[0].curvature.applied_per_m, lit.out[0].curvature.applied_per_m
    );
    assert!(within(t_series, 14.0, 0.05), "{t_series}");
    // eq. 7.39 as printed is markedly slower: the thesis' analysis does not
    // describe it (its block sits outside the θ' loop). This is the default
    // controller (the rig's software, `ControlConfig::default`): ≈ 15.2 s.
    assert!(t_literal > 14.0 * 1.05, "{t_literal}");
    assert!(within(t_literal, 15.2, 0.02), "{t_literal}");
    let default = ControlConfig::default();
    assert_eq!(default.limiter, CurvatureLimiter::Linear { k_l: 0.2 });
    match default.gains {
        GainSchedule::VelocityDependent { k_p_times_speed, k_pd_ratio, .. } => {
            // k_p = 4 and k_pd = 0.823 at 0.2 m/s (§7.6).
            assert!((k_p_times_speed / 0.2 - 4.0).abs() < 1e-12);
            assert!((k_pd_ratio * k_p_times_speed / 0.2 - 0.823).abs() < 1e-12);
        }
        other => panic!("default gains {other:?}"),
    }
    // eq. 7.39: the first interval takes k_l of the demand.
    assert!((lit.out[0].curvature.applied_per_m - 0.2 * 4.0 * 0.823 * 0.2).abs() < 1e-12);
    assert!((run.out[0].demand_heading_rad - 0.2 * 0.823 * 0.2).abs() < 1e-12);
    // Table 7.1 (CC, continuous domain, k_p·V = 0.8): k_l, k_pd, t_r.
    for (k_l, k_pd, t_thesis) in [
        (0.1, 0.656, 17.05),
        (0.2, 0.812, 13.99),
        (0.5, 0.922, 12.60),
        (0.8, 0.951, 12.30),
        (1.0, 0.960, 12.22),
    ] {
        let (_, t_r, over) = limited_step(k_pd, CurvatureLimiter::LinearDemandHeading { k_l });
        let (_, t_lit, over_lit) = limited_step(k_pd, CurvatureLimiter::Linear { k_l });
        println!(
            "table 7.1 k_l={k_l} k_pd={k_pd}: t_r = {t_r:.2} s series / {t_lit:.2} s 7.39 \
             (thesis {t_thesis}); overshoot {over:.4} / {over_lit:.4}"
        );
        assert!(within(t_r, t_thesis, 0.05), "{k_l}: {t_r}");
        // Critically damped by the table's gain: at most a trace of overshoot.
        assert!(over < 0.01, "{k_l}: {over}");
    }
}

#[test]
fn nonlinear_limiters_7_6() {
    // Figure 7.12: Δκ ≤ 0.009 m⁻¹ per interval: under-damped response.
    let run = step_sim(
        0.2,
        fixed(4.0, 1.0, CurvatureLimiter::MaxDeltaCurvature { max_delta_per_m: 0.009 }, true),
        Direction::Forward,
    )
    .run(60.0);
    let (t_p, y_max) = peak(&run);
    let max_step = run
        .out
        .windows(2)
        .map(|w| (w[1].curvature.applied_per_m - w[0].curvature.applied_per_m).abs())
        .fold(run.out[0].curvature.applied_per_m.abs(), f64::max);
    println!(
        "7.6 Δκ ≤ 0.009: overshoot {:.3} at {t_p:.1} s (thesis: under-damped), max Δκ {max_step:.4}",
        y_max / 0.2 - 1.0
    );
    assert!(max_step <= 0.009 + 1e-12);
    assert!(y_max / 0.2 - 1.0 > 0.1);
    // With Δκ ≤ 0.8 a 20 cm step is not limited: identical to no limiter.
    let a = step_sim(
        0.2,
        fixed(4.0, 1.0, CurvatureLimiter::MaxDeltaCurvature { max_delta_per_m: 0.8 }, true),
        Direction::Forward,
    )
    .run(30.0);
    let b =
        step_sim(0.2, fixed(4.0, 1.0, CurvatureLimiter::None, true), Direction::Forward).run(30.0);
    assert_eq!(a.local, b.local);
    // ΔV_rel ≤ 10 steps/s (§6.15): Δκ ≤ 2·10/(V·W_b·steps/m) per interval.
    let run = step_sim(
        0.2,
        fixed(4.0, 1.0, CurvatureLimiter::MaxDeltaWheelSpeed { max_delta_steps_per_s: 10.0 }, true),
        Direction::Forward,
    )
    .run(40.0);
    let geometry = Geometry::default();
    let spm = steps_per_metre(&geometry, &DriveConfig::default());
    let bound = 20.0 / (0.2 * geometry.wheelbase_m * spm);
    let first = run.out[0].curvature.applied_per_m;
    let t_r = first_crossing(&run, 0.19);
    let (_, y_max) = peak(&run);
    println!(
        "6.15 ΔV_rel ≤ 10 sps: Δκ bound {bound:.4} m⁻¹, t_r {t_r:.2} s, overshoot {:.3}",
        y_max / 0.2 - 1.0
    );
    assert!((first - bound).abs() < 1e-12);
}

#[test]
fn quantised_wheels_barely_change_the_step() {
    let mut sim = step_sim(0.2, fixed(4.0, 1.0, CurvatureLimiter::None, true), Direction::Forward);
    sim.quantise_wheels = true;
    let run = sim.run(30.0);
    let t_r = first_crossing(&run, 0.19);
    println!("7.3.1 with stepper quantisation: t_r = {t_r:.2} s (thesis 11.9)");
    assert!(within(t_r, 11.9, 0.05), "{t_r}");
}

#[test]
fn abort_rule_6_14() {
    let geometry = Geometry::default();
    let scale = SteeringScale { wheelbase_m: geometry.wheelbase_m, steps_per_metre: 1630.0 };
    let mut ctl = Controller::new(ControlConfig::default(), scale);
    let base = ControlInput {
        y_m: 0.0,
        heading_rad: 0.0,
        y_offset_m: 0.0,
        segment_curvature_per_m: 0.0,
        speed_m_s: 0.2,
        direction: Direction::Forward,
    };
    assert!(ctl.step(&base).unwrap().abort.is_none());
    assert!(ctl.step(&ControlInput { y_m: 1.01, ..base }).unwrap().abort.is_some());
    assert!(ctl.step(&ControlInput { y_m: 0.99, ..base }).unwrap().abort.is_none());
    // The distance *error* counts: 1.2 m from a board followed at 1 m is fine.
    assert!(ctl.step(&ControlInput { y_m: 1.2, y_offset_m: 1.0, ..base }).unwrap().abort.is_none());
    let h = 46f64.to_radians();
    assert!(ctl.step(&ControlInput { heading_rad: -h, ..base }).unwrap().abort.is_some());
    assert!(
        ctl.step(&ControlInput { heading_rad: 44f64.to_radians(), ..base })
            .unwrap()
            .abort
            .is_none()
    );
    let before = ctl.previous_applied_per_m();
    assert!(ctl.step(&ControlInput { y_m: f64::NAN, ..base }).is_err());
    assert!(ctl.step(&ControlInput { speed_m_s: -0.1, ..base }).is_err());
    assert_eq!(ctl.previous_applied_per_m(), before);
}
