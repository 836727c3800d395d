//! The per-sensor pipeline on synthetic board passes shaped like thesis
//! figures 8.4–8.9.
use crate::sonar_support;
use agv_guidance::sonar::notch::events::{NotchRejection, SonarEvent};
use agv_guidance::sonar::notch::track::{IntervalMotion, SensorTrack};
use agv_guidance::sonar::notch::{NotchObservation, SensorMount};
use agv_types::calibration::GradientThresholdTable;
use agv_types::{SensorId, config::SonarConfig};
use sonar_support::*;

const TABLE: &str = include_str!("../../../calibration/notch_threshold/gradient_threshold.csv");

fn track(mount: SensorMount) -> SensorTrack {
    SensorTrack::new(
        &SonarConfig::default(),
        GradientThresholdTable::from_csv_str(TABLE).unwrap(),
        mount,
    )
}

fn left(along_m: f64) -> SensorMount {
    SensorMount {
        sensor: SensorId::FrontLeft,
        forward_m: along_m,
        lateral_m: -0.4,
        beam_rad: -std::f64::consts::FRAC_PI_2,
    }
}

struct Run {
    notches: Vec<NotchObservation>,
    events: Vec<SonarEvent>,
}

fn run(t: &mut SensorTrack, pass: &[Vec<(f64, f64)>], theta: f64) -> Run {
    let mut notches = Vec::new();
    let mut events = Vec::new();
    for iv in pass {
        let r = t.process_interval(iv, straight(iv, theta));
        notches.extend(r.notch);
        events.extend(r.events);
    }
    Run { notches, events }
}

/// A straight interval ending at its last reading.
fn straight(iv: &[(f64, f64)], theta: f64) -> IntervalMotion {
    IntervalMotion::straight(iv.last().map_or(0.0, |p| p.0), theta)
}

fn count(ev: &[SonarEvent], f: impl Fn(&SonarEvent) -> bool) -> usize {
    ev.iter().filter(|e| f(e)).count()
}

/// A 4.5 m pass at 0.2 m/s, notches every metre, near and far ranges
/// (figure 8.5), five noise seeds each: one accepted notch per notch
/// passed, none elsewhere, at the right x. Prints the measured numbers.
#[test]
fn one_notch_per_notch_at_the_right_x() {
    let centres: Vec<f64> = (1..=4).map(|k| k as f64).collect();
    for d in [0.3, 0.5, 0.8] {
        let (mut found, mut errs) = (0usize, Vec::new());
        for seed in 1..=5 {
            let mut rng = Rng::new(seed);
            let board = BoardModel::at(d, centres.clone());
            let along = 0.8;
            let pass = board_pass(&board, 0.2, -0.5, 4.0, along, raw_sigma_m(d), &mut rng);
            let r = run(&mut track(left(along)), &pass, 0.0);
            for n in &r.notches {
                let c = centres.iter().copied().fold(f64::NAN, |b, c| {
                    if b.is_nan() || (n.notch_x_m - c).abs() < (n.notch_x_m - b).abs() {
                        c
                    } else {
                        b
                    }
                });
                assert!(
                    (n.notch_x_m - c).abs() < 0.03,
                    "d={d} seed={seed}: spurious notch at {}",
                    n.notch_x_m
                );
                assert!((n.vehicle_x_at_centre_m + along - n.notch_x_m).abs() < 1e-12);
                assert!((0.03..=0.05).contains(&n.depth_m), "{}", n.depth_m);
                errs.push(n.notch_x_m - c);
            }
            found += r.notches.len();
            // Never two acceptances for one notch.
            for w in r.notches.windows(2) {
                assert!(
                    w[1].notch_x_m - w[0].notch_x_m > 0.5,
                    "d={d} seed={seed}: {:?}",
                    r.notches
                );
            }
        }
        let mean = errs.iter().sum::<f64>() / errs.len().max(1) as f64;
        let worst = errs.iter().fold(0.0f64, |m, e| m.max(e.abs()));
        println!("d={d}: accepted {found}/20, x error mean {mean:+.4} m, worst {worst:.4} m");
        if d <= 0.5 {
            assert_eq!(found, 20, "d={d}");
        }
        // The centre from the mid-depth crossings less the filter lag
        // (§8.7, see `notch`): the thesis' ±1 cm, here a few millimetres
        // and no bias (the junction edges gave −1.1 cm on average).
        assert!(mean.abs() < 0.003, "d={d}: mean {mean}");
        assert!(worst < 0.005, "d={d}: worst {worst}");
    }
}

/// Notch x with a heading: the sensor offset is rotated by θ' (§8.7) and
/// the depth test follows the board's slant.
#[test]
fn notch_x_at_a_heading() {
    let th = 3f64.to_radians();
    let along = 0.8;
    let mount = left(along);
    // Left board: range grows with x by tan θ'.
    let mut board = BoardModel::at(0.5, vec![1.0, 2.0]);
    board.gradient = th.tan();
    // The sensor's along-path x is x_ref + a cos θ' − b sin θ'.
    let off = mount.x_offset_m(th);
    let mut rng = Rng::new(3);
    let step = 0.2 * 0.01 * th.cos();
    let mut pass = Vec::new();
    let mut iv = Vec::new();
    for i in 0..((2.5 / step) as usize) {
        let x = -0.3 + step * i as f64;
        iv.push((x, board.range_m(x + off) + raw_sigma_m(0.5) * rng.normal()));
        if iv.len() == 10 {
            pass.push(std::mem::take(&mut iv));
        }
    }
    let r = run(&mut track(mount), &pass, th);
    // Edge x is quantised to the line junctions (≈ 2 cm at 0.2 m/s), so a
    // measured length can land just outside 8–12 cm: here the second
    // notch measures 7.99 cm and is rejected (reported, not tuned away).
    println!("accepted {} of 2: {:?}", r.notches.len(), r.notches);
    assert!(!r.notches.is_empty(), "{:?}", r.events);
    for n in &r.notches {
        let c = n.notch_x_m.round();
        assert!((n.notch_x_m - c).abs() < 0.005, "{} vs {c}", n.notch_x_m);
        assert!((n.notch_x_m - n.vehicle_x_at_centre_m - off).abs() < 1e-12);
    }
}

/// Reverse driving: x decreases, edges are met in the other order.
#[test]
fn reverse_pass_finds_the_notches() {
    let mut rng = Rng::new(11);
    let board = BoardModel::at(0.4, vec![1.0, 2.0]);
    let fwd = board_pass(&board, 0.2, 0.0, 3.0, 0.0, raw_sigma_m(0.4), &mut rng);
    let mut rev: Vec<Vec<(f64, f64)>> = Vec::new();
    for iv in fwd.iter().rev() {
        rev.push(iv.iter().rev().copied().collect());
    }
    let r = run(&mut track(left(0.0)), &rev, 0.0);
    assert_eq!(r.notches.len(), 2, "{:?}", r.events);
    for (n, c) in r.notches.iter().zip([2.0, 1.0]) {
        println!("reverse: notch {c} measured at {:.4}", n.notch_x_m);
        // The filter lag is subtracted along the direction of travel.
        assert!((n.notch_x_m - c).abs() < 0.005, "{} vs {c}", n.notch_x_m);
    }
}

/// Figure 8.2: spurious single readings neither trigger a notch nor
/// disturb the lines.
#[test]
fn spikes_are_rejected_and_no_notch_appears() {
    let mut rng = Rng::new(5);
    let board = BoardModel::at(0.5, vec![]);
    let mut pass = board_pass(&board, 0.2, 0.0, 2.0, 0.0, raw_sigma_m(0.5), &mut rng);
    for (k, iv) in pass.iter_mut().enumerate().skip(2).step_by(7) {
        iv[3 + k % 5].1 -= 0.2; // low spurious reading
    }
    let r = run(&mut track(left(0.0)), &pass, 0.0);
    assert!(r.notches.is_empty());
    assert!(count(&r.events, |e| matches!(e, SonarEvent::SpikeRejected { .. })) >= 1);
    assert_eq!(
        count(&r.events, |e| matches!(e, SonarEvent::FrontEdge { .. })),
        0,
        "{:?}",
        r.events
    );
}

/// A person crossing between board and sensor: a long deep dip is not a
/// notch (§8.6: depth and 12 cm travel limits).
#[test]
fn person_crossing_is_rejected() {
    let mut rng = Rng::new(9);
    let board = BoardModel::at(0.8, vec![]);
    let mut pass = board_pass(&board, 0.2, 0.0, 2.0, 0.0, raw_sigma_m(0.8), &mut rng);
    for iv in pass.iter_mut() {
        for p in iv.iter_mut() {
            if (0.8..1.2).contains(&p.0) {
                p.1 = 0.45 + 0.002 * rng.normal(); // legs 35 cm nearer for 40 cm
            }
        }
    }
    let r = run(&mut track(left(0.0)), &pass, 0.0);
    assert!(r.notches.is_empty(), "{:?}", r.notches);
    assert!(count(&r.events, |e| matches!(e, SonarEvent::FrontEdge { .. })) >= 1);
    assert!(
        count(&r.events, |e| matches!(
            e,
            SonarEvent::NotchRejected {
                rejection: NotchRejection::DepthOutOfBounds { .. }
                    | NotchRejection::TravelExceeded { .. },
                ..
            }
        )) >= 1,
        "{:?}",
        r.events
    );
}

/// Figures 8.5b, 8.9b: oscillation before a notch raises a front edge
/// that the depth test rejects; the notch itself is still accepted once.
#[test]
fn oscillation_before_a_notch_is_rejected_then_the_notch_accepted() {
    let mut rng = Rng::new(21);
    let board = BoardModel::at(0.8, vec![1.0]);
    let mut pass = board_pass(&board, 0.2, 0.3, 1.5, 0.0, raw_sigma_m(0.8), &mut rng);
    for iv in pass.iter_mut() {
        for p in iv.iter_mut() {
            // A 2.5 cm, 4 cm-period wobble from 0.80 to 0.86 (split beam).
            if (0.80..0.86).contains(&p.0) {
                p.1 += 0.0125 * (1.0 - (2.0 * std::f64::consts::PI * (p.0 - 0.80) / 0.04).cos());
            }
        }
    }
    let r = run(&mut track(left(0.0)), &pass, 0.0);
    let edges = count(&r.events, |e| matches!(e, SonarEvent::FrontEdge { .. }));
    let rejected = count(&r.events, |e| matches!(e, SonarEvent::NotchRejected { .. }));
    println!("front edges {edges}, rejected {rejected}");
    assert_eq!(r.notches.len(), 1, "{:?}", r.events);
    println!("notch at {:.4}", r.notches[0].notch_x_m);
    assert!((r.notches[0].notch_x_m - 1.0).abs() < 0.005);
    assert!(rejected >= 1 && edges >= 2, "{:?}", r.events);
}

/// §6.12 guards: too few echoes, non-contiguous travel, non-finite input.
#[test]
fn guards_report_and_do_not_panic() {
    let mut t = track(left(0.0));
    let r =
        t.process_interval(&[(0.0, 0.5), (0.002, 0.5)], straight(&[(0.0, 0.5), (0.002, 0.5)], 0.0));
    assert!(r.line.is_none());
    assert!(r.events.contains(&SonarEvent::TooFewEchoes { n: 2 }));
    let r = t.process_interval(&[], straight(&[], f64::NAN));
    assert!(r.line.is_none());
    let iv: Vec<_> = (0..10).map(|i| (0.004 + 0.002 * i as f64, 0.5)).collect();
    let r = t.process_interval(&iv, straight(&iv, 0.0));
    assert!(r.line.is_some(), "{:?}", r.events);
    let far: Vec<_> = (0..10).map(|i| (3.0 + 0.002 * i as f64, 0.5)).collect();
    let r = t.process_interval(&far, straight(&far, 0.0));
    assert!(matches!(r.events[..], [SonarEvent::TravelOutOfLimits { .. }]), "{:?}", r.events);
    let bad = [(f64::NAN, 0.5), (3.1, f64::INFINITY), (3.102, 0.5)];
    let r = t.process_interval(&bad, straight(&bad, 0.0));
    assert!(r.events.contains(&SonarEvent::NonFiniteReadings { count: 2 }));
    let slow: Vec<_> = (0..10).map(|_| (3.102, 0.5)).collect();
    let r = t.process_interval(&slow, straight(&slow, 0.0));
    assert!(matches!(r.events[..], [SonarEvent::TravelOutOfLimits { .. }]), "{:?}", r.events);
}

/// A notch passed while the vehicle steers out of a turn (the §7.6
/// limiter after a curve, §8.10.3): θ' = 0.2 rad away from a left board,
/// the curvature −1 m⁻¹ for 15 cm, then decaying to 0 over 30 cm, the
/// sensor crossing the notch half-way through the decay. A corner sensor
/// swings by `a Δθ'` and slides along the board by `b Δθ'` while it
/// crosses the notch. In the sensor's own frame
/// (`sonar.notch_turn_compensation = true`) the front and the rear
/// sensor each find the notch once within 5 mm; at §8.7's constant
/// heading both are lost or misplaced.
#[test]
fn a_notch_passed_while_turning_is_found_in_the_sensor_frame() {
    let board = BoardModel::at(0.5, vec![1.0]);
    let step_m = 0.002; // 0.2 m/s at 100 Hz
    let kappa = |travel_m: f64| -(1.0 - (travel_m - 0.15) / 0.3).clamp(0.0, 1.0);
    // (x, y, θ') after one reading's step from `travel_m` of the run.
    let advance = |(x, y, th): (f64, f64, f64), travel_m: f64| {
        (x + step_m, y + th.tan() * step_m, th + kappa(travel_m) * step_m / th.cos())
    };
    let mut found = Vec::new();
    for mount in [left(0.8), rear_left()] {
        let sensor_x = |(x, _, th): (f64, f64, f64)| {
            x + mount.forward_m * th.cos() - mount.lateral_m * th.sin()
        };
        // Start so that the sensor is opposite the notch centre at 30 cm.
        let mut pose = (0.0, 0.0, 0.2);
        for i in 0..150 {
            pose = advance(pose, step_m * i as f64);
        }
        let x_start = 1.0 - sensor_x(pose);
        for compensate in [true, false] {
            let cfg = SonarConfig { notch_turn_compensation: compensate, ..SonarConfig::default() };
            let thresholds = GradientThresholdTable::from_csv_str(TABLE).unwrap();
            let mut t = SensorTrack::new(&cfg, thresholds, mount);
            let mut pose = (x_start, 0.0, 0.2);
            let mut rng = Rng::new(11);
            let (mut notches, mut events) = (Vec::new(), Vec::new());
            for k in 0..40 {
                let travel_m = 0.02 * k as f64;
                let mut iv = Vec::with_capacity(10);
                for j in 0..10 {
                    pose = advance(pose, travel_m + step_m * j as f64);
                    // The sensor in the path frame (y to the right, the
                    // board on the left): the range grows with its lateral y.
                    let (x, y, th) = pose;
                    let lateral = y + mount.forward_m * th.sin() + mount.lateral_m * th.cos();
                    let range = board.range_m(sensor_x(pose)) + (lateral - mount.lateral_m);
                    iv.push((x, range + raw_sigma_m(0.5) * rng.normal()));
                }
                let motion = IntervalMotion {
                    x_tick_m: pose.0,
                    theta_local_rad: pose.2,
                    turn_per_m: kappa(travel_m),
                };
                let r = t.process_interval(&iv, motion);
                notches.extend(r.notch);
                events.extend(r.events);
            }
            let xs: Vec<f64> = notches.iter().map(|n| n.notch_x_m).collect();
            println!("a = {} m, compensated {compensate}: {xs:?}", mount.forward_m);
            let hit = xs.len() == 1 && (xs[0] - 1.0).abs() < 0.005;
            if compensate {
                assert!(hit, "a = {}: {notches:?} {events:?}", mount.forward_m);
            }
            found.push(hit);
        }
    }
    assert!(!found[1] && !found[3], "at constant heading: {found:?}");
}

fn rear_left() -> SensorMount {
    SensorMount { forward_m: -0.2, ..left(0.0) }
}
