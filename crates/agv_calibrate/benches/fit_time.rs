//! Fit time vs number of samples (10⁵ … 10⁷): the polars sample table,
//! the per-cell fits and the tables, on synthetic static tests spread over
//! the 47 measured cells of table 4.1 (Gaussian raw noise of 3 × table
//! 4.2, quantised to 0.8 MHz ticks).
//!
//! `cargo bench -p agv_calibrate --bench fit_time [-- SIZES...]`
//! (`--profile dev` to avoid an optimised build of polars).

use std::time::Instant;

use agv_calibrate::{CalibrateOptions, EchoSample, SampleSource, fit, frame};
use agv_sim::rng::SimRng;
use agv_types::SensorId;
use agv_types::calibration::SonarCharacterisation;

fn samples(n: usize) -> Vec<EchoSample> {
    let t = SonarCharacterisation::pears1989().expect("thesis tables");
    let mut cells = Vec::new();
    for r in 0..t.distances_m().len() {
        for k in 0..t.angles_rad().len() {
            if let (Some(m), Some(s)) = (t.mean_cell_m(r, k), t.std_cell_m(r, k)) {
                cells.push((t.distances_m()[r], t.angles_rad()[k], m, 3.0 * s));
            }
        }
    }
    let tick_m = 336.99 / 1.6e6;
    let mut g = SimRng::stream(42, 0);
    let per = n / cells.len() + 1;
    let mut out = Vec::with_capacity(n);
    for (i, (d, a, mean, sigma)) in cells.iter().enumerate() {
        for j in 0..per.min(n - out.len()) {
            let ticks = ((mean + sigma * g.gaussian()) / tick_m + g.uniform()).floor();
            out.push(EchoSample {
                log: i as u32,
                sensor: SensorId::FrontRight,
                stamp_ns: j as u64 * 10_000_000,
                tof_ticks: Some(ticks as u32),
                range_m: Some(ticks * tick_m),
                true_distance_m: *d,
                incidence_rad: *a,
                along_m: 1.0,
                clearance_m: 1.0,
                board: 0,
                source: SampleSource::Static,
            });
        }
    }
    out
}

fn main() {
    let sizes: Vec<usize> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse::<f64>().ok())
        .map(|v| v as usize)
        .collect();
    let sizes = if sizes.is_empty() { vec![100_000, 1_000_000, 10_000_000] } else { sizes };
    let options = CalibrateOptions::default();
    println!(
        "{:>10} {:>10} {:>10} {:>10} {:>12}",
        "samples", "table s", "fit s", "total s", "µs/sample"
    );
    for n in sizes {
        let s = samples(n);
        let t0 = Instant::now();
        let table = frame::build(&s, &options.grid, options.fit.min_clearance_m).expect("table");
        let t1 = Instant::now();
        let fits = fit::fit_cells(&table, &options.grid, &options.fit).expect("fit");
        let t2 = Instant::now();
        let present = fits.cells.iter().filter(|c| c.present).count();
        let total = (t2 - t0).as_secs_f64();
        println!(
            "{:>10} {:>10.3} {:>10.3} {:>10.3} {:>12.3}   ({present} cells)",
            s.len(),
            (t1 - t0).as_secs_f64(),
            (t2 - t1).as_secs_f64(),
            total,
            total * 1e6 / s.len() as f64
        );
    }
}
