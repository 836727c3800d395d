//! Chapter 7: the steering controller on uncorrected odometry (§7.3.1,
//! §7.4, §7.5, §7.6). Each figure is measured on the true pose from the
//! simulator and on the core's estimate; the check is on the true pose,
//! within 10 % of the thesis' value.

use agv_types::Pose;

use crate::support::{Run, run_file};

/// The 20 cm LF offset of the §7.3.1 queue.
const STEP_M: f64 = 0.20;

/// Distance error to the offset line of the step queues (second command:
/// the X axis shifted 20 cm to the right, +Y), per frame from `t0`.
fn step_errors(run: &Run, pose: impl Fn(&crate::support::Frame) -> Pose) -> (f64, Vec<(f64, f64)>) {
    let t0 = run.command_start_s(1);
    let e = run
        .frames
        .iter()
        .filter(|f| f.t_s >= t0)
        .map(|f| (f.t_s - t0, pose(f).y_m - STEP_M))
        .collect();
    (t0, e)
}

/// First time after the step at which |error| ≤ 5 % of the step (eq. 7.19).
fn rise_time_s(errors: &[(f64, f64)]) -> Option<f64> {
    errors.iter().find(|(_, e)| e.abs() <= 0.05 * STEP_M).map(|(t, _)| *t)
}

/// Peak overshoot past the demand line, as a fraction of the step, and
/// its time after the step (eqs. 7.20, 7.21).
fn overshoot(errors: &[(f64, f64)]) -> (f64, f64) {
    errors
        .iter()
        .map(|&(t, e)| (e / STEP_M, t))
        .fold((f64::NEG_INFINITY, 0.0), |best, x| if x.0 > best.0 { x } else { best })
}

fn truth(f: &crate::support::Frame) -> Pose {
    f.truth
}

fn estimate(f: &crate::support::Frame) -> Pose {
    f.output.state.pose
}

fn within(measured: f64, thesis: f64, fraction: f64) -> bool {
    (measured - thesis).abs() <= fraction * thesis.abs()
}

fn finished(run: &Run) {
    assert_eq!(
        run.last().output.state.status,
        agv_types::state::Status::Finished,
        "run did not finish"
    );
}

fn rise_times(name: &str) -> (f64, f64) {
    let run = run_file(name);
    finished(&run);
    let (_, true_e) = step_errors(&run, truth);
    let (_, est_e) = step_errors(&run, estimate);
    let t_true = rise_time_s(&true_e).expect("true error never within 5 %");
    let t_est = rise_time_s(&est_e).expect("estimated error never within 5 %");
    eprintln!("{name}: t_r true {t_true:.2} s, estimated {t_est:.2} s");
    (t_true, t_est)
}

#[test]
fn step_response_critically_damped_rise_time_7_19() {
    let (t_true, _) = rise_times("section-7.3.1-step-kp4-kpd1.toml");
    assert!(within(t_true, 11.9, 0.10), "t_r = {t_true:.2} s, thesis 11.9 s");
}

#[test]
fn step_response_underdamped_overshoot_7_20_7_21() {
    let name = "section-7.3.1-step-kp1-kpd3.toml";
    let run = run_file(name);
    finished(&run);
    let (m_true, t_true) = overshoot(&step_errors(&run, truth).1);
    let (m_est, t_est) = overshoot(&step_errors(&run, estimate).1);
    eprintln!(
        "{name}: overshoot true {m_true:.3} at {t_true:.2} s, estimated {m_est:.3} at {t_est:.2} s"
    );
    assert!(within(m_true, 0.39, 0.10), "M_p = {m_true:.3}, thesis 0.39");
    assert!(within(t_true, 9.47, 0.10), "t_p = {t_true:.2} s, thesis 9.47 s");
}

#[test]
fn reduced_speed_with_velocity_dependent_gains_keeps_the_rise_time_7_5() {
    let name = "section-7.5-step-slow-velocity-gains.toml";
    let (t_true, _) = rise_times(name);
    let run = run_file(name);
    let gains = run
        .frames
        .iter()
        .find(|f| f.output.state.command_index == 1 && f.output.state.k_p > 0.0)
        .map(|f| (f.output.state.k_p, f.output.state.k_pd))
        .unwrap();
    assert!((gains.0 - 8.0).abs() < 1e-9 && (gains.1 - 2.0).abs() < 1e-9, "{gains:?}");
    assert!(within(t_true, 11.9, 0.10), "t_r = {t_true:.2} s, thesis ≈ 11.9 s");
}

#[test]
fn linear_limiter_rise_time_about_14_s_7_6() {
    let (t_true, _) = rise_times("section-7.6-step-linear-limiter.toml");
    assert!(within(t_true, 14.0, 0.10), "t_r = {t_true:.2} s, thesis ≈ 14 s");
}

/// Mean perpendicular offset y = r − |p − c| (positive to the right of the
/// path, i.e. towards the centre of a right turn) over the second half of
/// the circle command, and the mean applied curvature there.
fn curve_offset(run: &Run, pose: impl Fn(&crate::support::Frame) -> Pose) -> f64 {
    let (cx, cy, r) = (1.0, 0.9, 0.9);
    let t0 = run.command_start_s(1);
    let t1 = run.command_start_s(2);
    let half = t0 + 0.5 * (t1 - t0);
    let ys: Vec<f64> = run
        .frames
        .iter()
        .filter(|f| f.t_s >= half && f.t_s < t1)
        .map(|f| {
            let p = pose(f);
            r - (p.x_m - cx).hypot(p.y_m - cy)
        })
        .collect();
    ys.iter().sum::<f64>() / ys.len() as f64
}

fn curve(name: &str) -> (f64, f64) {
    let run = run_file(name);
    finished(&run);
    let y_true = curve_offset(&run, truth);
    let y_est = curve_offset(&run, estimate);
    eprintln!("{name}: y_ss true {:.2} cm, estimated {:.2} cm", y_true * 100.0, y_est * 100.0);
    (y_true, y_est)
}

/// eq. 7.31, the negative root.
fn y_ss_7_31(r: f64, k_p: f64, k_pd: f64) -> f64 {
    (r - (r * r + 4.0 / (k_p * k_pd)).sqrt()) / 2.0
}

#[test]
fn curve_without_segment_curvature_offset_7_31() {
    assert!((y_ss_7_31(0.9, 4.0, 1.0) + 0.2227).abs() < 5e-5);
    assert!((y_ss_7_31(0.9, 8.0, 2.0) + 0.0648).abs() < 5e-5);
    let (y41, _) = curve("section-7.4-curve-kp4-kpd1-no-kseg.toml");
    let (y82, _) = curve("section-7.4-curve-kp8-kpd2-no-kseg.toml");
    assert!(within(y41, -0.2227, 0.10), "y_ss = {:.2} cm, thesis -22.27 cm", y41 * 100.0);
    assert!(within(y82, -0.0648, 0.10), "y_ss = {:.2} cm, thesis -6.48 cm", y82 * 100.0);
}

#[test]
fn curve_with_segment_curvature_tracks_with_almost_zero_error_7_4() {
    let (y, _) = curve("section-7.4-curve-kp4-kpd1-kseg.toml");
    // "almost zero": under the encoder quantisation band of §7.3.2 (8.7 mm
    // at k_pd = 1) and an order below the 22 cm without κ_seg.
    assert!(y.abs() < 0.0087, "y_ss = {:.2} cm with κ_seg", y * 100.0);
}
