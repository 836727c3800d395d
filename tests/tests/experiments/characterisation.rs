//! §4.6.3: the static characterisation grid. The vehicle stands still
//! beside a board at each of Table 4.1's distances and angles; the
//! front-left sensor's raw ranges must average Table 4.1's mean. The
//! shipped cells (`data/scenarios/characterisation/`) run as they are;
//! the rest of the grid is generated from one of them by moving only the
//! board, and run for a shorter time.

use agv_guidance::sonar::ranging::Ranger;
use agv_guidance::sound::speed_of_sound_m_s;
use agv_types::{SensorId, VehicleConfig};

use crate::support::{Run, prepare_text, run_file, run_prepared, scenario_path, tables};

const TEMPLATE: &str = "characterisation/cell-020cm-00deg.toml";

/// Front-left sensor position (default geometry: s_f = 0.8 m ahead, half
/// width 0.4 m to the left) with the vehicle at the origin, heading 0.
const SENSOR: (f64, f64) = (0.8, -0.4);

/// The board start and heading that put the sensor at `distance_m` from
/// the face at incidence `angle_rad`, centred on the sensor's foot point
/// (the board on the left, running ahead; right normal (−sin h, cos h)).
fn board_for(distance_m: f64, angle_rad: f64) -> (f64, f64, f64) {
    let (s, c) = angle_rad.sin_cos();
    let foot = (SENSOR.0 + distance_m * s, SENSOR.1 - distance_m * c);
    (foot.0 - 0.5 * c, foot.1 - 0.5 * s, angle_rad)
}

/// Mean and standard deviation of the front-left ranges over a run.
fn front_left_ranges(run: &Run) -> (f64, f64, usize) {
    let cfg = VehicleConfig::default();
    let ranger = Ranger::from_config(&cfg.sonar);
    let c = speed_of_sound_m_s(cfg.sonar.temperature_c).unwrap();
    let r: Vec<f64> = run
        .frames
        .iter()
        .skip(1)
        .flat_map(|f| &f.echoes)
        .filter(|e| e.sensor == SensorId::FrontLeft)
        .filter_map(|e| ranger.range_m(e, c).ok())
        .collect();
    let n = r.len() as f64;
    let mean = r.iter().sum::<f64>() / n;
    let var = r.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, var.sqrt(), r.len())
}

/// A cell's mean within 3 mm of Table 4.1 (the raw σ is at most ~1.3 cm,
/// over hundreds of readings the mean's error is well under 1 mm; the
/// timer tick is 0.2 mm).
fn check_cell(label: &str, run: &Run, want: f64, sigma_f: f64) -> Option<f64> {
    let (mean, sigma, n) = front_left_ranges(run);
    if n == 0 {
        return None;
    }
    assert!(n > 100, "{label}: only {n} readings");
    assert!((mean - want).abs() < 0.003, "{label}: mean {mean:.4} m, Table 4.1 {want:.4} m");
    assert_eq!(run.last().output.state.status, agv_types::state::Status::Finished, "{label}");
    Some(sigma / sigma_f)
}

#[test]
fn shipped_cells_reproduce_table_4_1() {
    for (name, d, a) in [
        ("characterisation/cell-020cm-00deg.toml", 0.2001, 0.0),
        ("characterisation/cell-060cm-20deg.toml", 0.6, 20.0),
        ("characterisation/cell-100cm-10deg.toml", 0.9999, 10.0),
    ] {
        let t = tables().truth;
        let a = f64::to_radians(a);
        let (want, sigma_f) = (t.mean_range_m(d, a).unwrap(), t.std_range_m(d, a).unwrap());
        let ratio = check_cell(name, &run_file(name), want, sigma_f).expect("no echo");
        eprintln!("{name}: raw σ / Table 4.2 σ = {ratio:.2}");
    }
}

/// Every cell of Table 4.1 with an echo, 5 s each, generated from the
/// template by moving the board.
#[test]
fn generated_grid_reproduces_table_4_1() {
    let path = scenario_path(TEMPLATE);
    let template = std::fs::read_to_string(&path).unwrap();
    let t = tables().truth;
    let (mut cells, mut ratios, mut silent) = (0, Vec::new(), Vec::new());
    for (i, &d) in t.distances_m().iter().enumerate() {
        for (j, &a) in t.angles_rad().iter().enumerate() {
            if t.mean_cell_m(i, j).is_none() {
                continue;
            }
            let (sx, sy, h) = board_for(d, a);
            let mut text = String::new();
            for line in template.lines() {
                let line = match line.split(" = ").next() {
                    Some("start_x_m") => format!("start_x_m = {sx}"),
                    Some("start_y_m") => format!("start_y_m = {sy}"),
                    Some("heading_deg") if text.contains("[[boards]]") => {
                        format!("heading_deg = {}", h.to_degrees())
                    }
                    Some("duration_s") => "duration_s = 6.0".to_string(),
                    Some("queue") => "queue = [\"ST,5\"]".to_string(),
                    _ => line.to_string(),
                };
                text.push_str(&line);
                text.push('\n');
            }
            let label = format!("{TEMPLATE} at {:.0} cm, {:.1}°", d * 100.0, a.to_degrees());
            let prepared = prepare_text(&text, &label, path.parent().unwrap()).unwrap();
            let (want, sigma_f) = (t.mean_cell_m(i, j).unwrap(), t.std_cell_m(i, j).unwrap());
            // The simulator takes a query on a grid line on it (the
            // Characterisation impl of agv_sim's closed loop): every
            // measured cell, edges included, must echo.
            match check_cell(&label, &run_prepared(&prepared), want, sigma_f) {
                Some(r) => ratios.push(r),
                None => silent.push(label),
            }
            cells += 1;
        }
    }
    let mean_ratio = ratios.iter().sum::<f64>() / ratios.len() as f64;
    eprintln!("{cells} cells; mean raw σ / Table 4.2 σ = {mean_ratio:.2}; silent: {silent:?}");
    assert!(cells >= 40, "only {cells} cells");
    assert!(silent.is_empty(), "measured cells without an echo: {silent:?}");
    // Raw σ = √((2 − α)/α) = 3 × Table 4.2's filtered σ, so that eq. 4.5
    // leaves the table's σ (agv_sim::sonar::white_noise_raw_to_filtered;
    // §4.6.3's "factor of four" would make the filtered σ 4/3 of the table).
    assert!((2.7..3.3).contains(&mean_ratio), "raw/filtered σ ratio {mean_ratio:.2}");
}
