//! Tables 4.1 and 4.2 as shipped, and the interpolation on them.

use agv_types::calibration::{
    CharacterisationManifest, MEAN_FILE, STD_FILE, SonarCharacterisation, pears1989,
};

const CM: f64 = 0.01;

fn table() -> SonarCharacterisation {
    SonarCharacterisation::pears1989().unwrap()
}

fn deg(d: f64) -> f64 {
    d.to_radians()
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

#[test]
fn axes_are_the_printed_ones() {
    let t = table();
    let d: Vec<f64> = t.distances_m().iter().map(|d| (d / CM * 1e9).round() / 1e9).collect();
    assert_eq!(d, [20.0, 30.0, 40.0, 50.0, 60.0, 70.0, 80.0, 90.0, 100.0]);
    let a: Vec<f64> = t.angles_rad().iter().map(|a| (a.to_degrees() * 1e9).round() / 1e9).collect();
    assert_eq!(a, [0.0, 10.0, 15.0, 20.0, 22.5, 25.0, 27.5, 30.0, 32.5, 35.0, 37.5, 40.0]);
}

#[test]
fn thesis_example_60cm_20deg() {
    // §4.6.3: "at 60cm and 20 degrees, the measured range has an offset of
    // 7.5cm and a standard deviation of 0.1cm".
    let t = table();
    assert!(close(t.offset_m(0.60, deg(20.0)).unwrap(), 0.075, 1e-12));
    assert!(close(t.std_range_m(0.60, deg(20.0)).unwrap(), 0.001, 1e-12));
    assert!(close(t.mean_cell_m(4, 3).unwrap(), 0.675, 1e-12));
}

#[test]
fn printed_cells_and_gaps() {
    let t = table();
    // Corners and edges of table 4.1 / 4.2 as printed.
    assert!(close(t.mean_cell_m(0, 0).unwrap(), 0.240, 1e-12));
    assert!(close(t.mean_cell_m(0, 11).unwrap(), 0.358, 1e-12));
    assert!(close(t.mean_cell_m(7, 4).unwrap(), 1.134, 1e-12));
    assert!(close(t.mean_cell_m(8, 2).unwrap(), 1.130, 1e-12));
    assert!(close(t.std_cell_m(0, 0).unwrap(), 0.00023, 1e-12));
    assert!(close(t.std_cell_m(8, 2).unwrap(), 0.0032, 1e-12));
    assert_eq!(t.mean_cell_m(0, 2), None); // 20 cm, 15°: not measured
    assert_eq!(t.mean_cell_m(8, 3), None); // 100 cm, 20°: no echo
    let present = (0..9).flat_map(|r| (0..12).map(move |c| (r, c)));
    let count = present.filter(|&(r, c)| t.mean_cell_m(r, c).is_some()).count();
    assert_eq!(count, 45);
    // σ ≤ 0.2 cm up to 1 m and 20° (§4.6.5), except the 100 cm row.
    for r in 0..8 {
        for c in 0..4 {
            if let Some(s) = t.std_cell_m(r, c) {
                assert!(s <= 0.002 + 1e-12, "row {r} col {c}: {s}");
            }
        }
    }
}

#[test]
fn offsets_at_nodes_are_printed_minus_true() {
    let t = table();
    for (r, &d) in t.distances_m().iter().enumerate() {
        for (c, &a) in t.angles_rad().iter().enumerate() {
            let expect = t.mean_cell_m(r, c).map(|m| m - d);
            let got = t.offset_m(d, a);
            match (expect, got) {
                (None, None) => {}
                (Some(e), Some(g)) => assert!(close(e, g, 1e-12), "{r},{c}"),
                // A bridged interior gap has an interpolated value.
                (None, Some(_)) => {
                    let left = (0..c).any(|k| t.mean_cell_m(r, k).is_some());
                    let right = (c + 1..12).any(|k| t.mean_cell_m(r, k).is_some());
                    assert!(left && right, "only interior gaps are bridged: {r},{c}");
                }
                (Some(_), None) => panic!("printed cell {r},{c} not returned"),
            }
        }
    }
}

#[test]
fn bilinear_inside_a_full_cell() {
    // 25 cm, 5°: corners 24.0, 24.2 (20 cm) and 34.6, 34.7 (30 cm).
    let t = table();
    let want = 0.5 * (0.5 * (24.0 + 24.2) + 0.5 * (34.6 + 34.7)) * CM;
    assert!(close(t.mean_range_m(0.25, deg(5.0)).unwrap(), want, 1e-12));
    assert!(close(t.offset_m(0.25, deg(5.0)).unwrap(), want - 0.25, 1e-12));
    // 33 cm, 12°: weights 0.3/0.7 in distance, 0.2 towards 20° in angle.
    let r30 = 34.7 + 0.2 * (35.8 - 34.7);
    let r40 = 45.1 + 0.2 * (46.2 - 45.1);
    let want = (r30 + 0.3 * (r40 - r30)) * CM;
    assert!(close(t.mean_range_m(0.33, deg(12.0)).unwrap(), want, 1e-12));
}

#[test]
fn interior_gap_is_bridged_edge_is_not() {
    let t = table();
    // 50 cm, 15° is '-' between 10° (55.1) and 20° (57.0).
    assert!(close(t.mean_range_m(0.50, deg(15.0)).unwrap(), 0.5605, 1e-12));
    // 85 cm, 22.5°: 80 cm row bridged 20°–25°, 90 cm row printed 113.4.
    let want = 0.5 * (0.5 * (89.9 + 94.3) + 113.4) * CM;
    assert!(close(t.mean_range_m(0.85, deg(22.5)).unwrap(), want, 1e-12));
    // Beyond the last measured angle of a needed row: refused.
    assert_eq!(t.offset_m(0.20, deg(40.1)), None);
    assert_eq!(t.offset_m(0.95, deg(16.0)), None); // 100 cm row ends at 15°
    assert_eq!(t.offset_m(0.90, deg(23.0)), None);
    assert!(t.offset_m(0.95, deg(15.0)).is_some());
    // Outside the distance axis, NaN.
    assert_eq!(t.offset_m(0.199, 0.0), None);
    assert_eq!(t.offset_m(1.001, 0.0), None);
    assert!(t.offset_m(1.0, 0.0).is_some());
    assert_eq!(t.offset_m(f64::NAN, 0.0), None);
    assert_eq!(t.offset_m(0.5, f64::NAN), None);
    assert_eq!(t.offset_m(0.5, f64::INFINITY), None);
}

#[test]
fn incidence_sign_is_ignored() {
    let t = table();
    for a in [3.0, 10.0, 17.0, 24.0] {
        assert_eq!(t.offset_m(0.47, deg(a)), t.offset_m(0.47, deg(-a)));
    }
}

#[test]
fn mean_increases_with_distance_everywhere() {
    let t = table();
    for ai in 0..=400 {
        let a = deg(ai as f64 * 0.1);
        let mut prev: Option<f64> = None;
        for di in 0..=800 {
            let d = 0.20 + di as f64 * 0.001;
            let Some(m) = t.mean_range_m(d, a) else { continue };
            if let Some(p) = prev {
                assert!(m > p, "{d} m, {} deg", ai as f64 * 0.1);
            }
            prev = Some(m);
        }
    }
}

#[test]
fn inverse_recovers_true_distance() {
    let t = table();
    // At printed nodes: 67.5 cm measured at 20° came from 60 cm.
    assert!(close(t.true_distance_m(0.675, deg(20.0)).unwrap(), 0.60, 1e-12));
    assert!(close(t.true_distance_m(1.134, deg(22.5)).unwrap(), 0.90, 1e-12));
    assert!(close(t.true_distance_m(1.085, 0.0).unwrap(), 1.00, 1e-12));
    let mut checked = 0;
    for ai in 0..=80 {
        let a = deg(ai as f64 * 0.5);
        for di in 0..=160 {
            let d = 0.20 + di as f64 * 0.005;
            let Some(m) = t.mean_range_m(d, a) else { continue };
            let back = t.true_distance_m(m, a).unwrap();
            assert!(close(back, d, 1e-9), "{d} {ai}: {back}");
            checked += 1;
        }
    }
    assert!(checked > 3000, "{checked}");
}

#[test]
fn inverse_refuses_outside() {
    let t = table();
    assert_eq!(t.true_distance_m(0.2399, 0.0), None); // below 24.0 cm
    assert_eq!(t.true_distance_m(1.0851, 0.0), None); // above 108.5 cm
    assert_eq!(t.true_distance_m(0.50, deg(41.0)), None);
    assert_eq!(t.true_distance_m(f64::NAN, 0.0), None);
    // At 30°, the table reaches 50 cm (63.8 cm measured).
    assert!(t.true_distance_m(0.638, deg(30.0)).is_some());
    assert_eq!(t.true_distance_m(0.64, deg(30.0)), None);
}

#[test]
fn csv_round_trip() {
    let t = table();
    let (mean, std) = t.to_csv_strings();
    let back = SonarCharacterisation::from_csv_str(&mean, &std, "calibration/pears1989").unwrap();
    assert_eq!(back, t);
    assert_eq!(back.to_csv_strings(), (mean.clone(), std.clone()));
    // The written text has the shipped cells, '-' included.
    let shipped: Vec<Vec<String>> = pears1989::MEAN_CSV
        .lines()
        .skip(1)
        .map(|l| {
            l.split(',')
                .map(|c| c.parse::<f64>().map_or(c.to_string(), |v| v.to_string()))
                .collect()
        })
        .collect();
    let written: Vec<Vec<String>> =
        mean.lines().skip(1).map(|l| l.split(',').map(str::to_string).collect()).collect();
    assert_eq!(written, shipped);
    assert_eq!(mean.lines().next(), pears1989::MEAN_CSV.lines().next());
}

#[test]
fn manifest_describes_the_files() {
    let m =
        CharacterisationManifest::from_toml_str(pears1989::MANIFEST_TOML, "manifest.toml").unwrap();
    assert_eq!(m.name, "pears1989");
    assert_eq!(m.mean_file, MEAN_FILE);
    assert_eq!(m.std_file, STD_FILE);
    assert_eq!(m.filter_alpha, 0.2);
    assert_eq!(m.readings_per_cell, 6000);
    let bad = pears1989::MANIFEST_TOML.replace("value_unit = \"cm\"", "value_unit = \"m\"");
    let err = CharacterisationManifest::from_toml_str(&bad, "manifest.toml").unwrap_err();
    assert!(err.to_string().contains("value_unit"), "{err}");
}
