//! Write simulated characterisation logs into a directory, for trying
//! `agvtool calibrate` by hand:
//!
//! ```text
//! cargo run -p agv_calibrate --example demo_logs -- /tmp/demo
//! ```
//!
//! One static log per cell of table 4.1 (the cells with an echo and those
//! beyond the last angle of their row), named
//! `static_<distance cm>cm_<angle deg>deg.mcap`, and three board passes at
//! 0.3, 0.5 and 0.8 m, `pass_<distance cm>cm.mcap`: the simulated rig with
//! tables 4.1/4.2 as its truth, the fixtures of `tests/support` (§4.6.3).
//! Seeds are fixed, so the files are the same on every run.

#[path = "../tests/support/mod.rs"]
mod support;

use std::path::PathBuf;

use agv_types::calibration::SonarCharacterisation;

/// 200 frames × 10 transmits = 2000 readings per cell, as in
/// `tests/roundtrip.rs` (the thesis took 6000).
const FRAMES: usize = 200;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = PathBuf::from(
        std::env::args().nth(1).ok_or("usage: demo_logs DIR (the directory to write into)")?,
    );
    std::fs::create_dir_all(&dir)?;
    let t = SonarCharacterisation::pears1989()?;
    let (present, beyond) = support::cells();
    for (i, &(r, k)) in present.iter().chain(&beyond).enumerate() {
        let p = dir.join(format!(
            "static_{:03.0}cm_{:04.1}deg.mcap",
            t.distances_m()[r] * 100.0,
            t.angles_rad()[k].to_degrees()
        ));
        support::static_log(
            &p,
            t.distances_m()[r],
            t.angles_rad()[k],
            FRAMES,
            1000 + i as u64,
            3.0,
            true,
        );
    }
    for (i, d) in [0.3, 0.5, 0.8].into_iter().enumerate() {
        support::pass_log(
            &dir.join(format!("pass_{:03.0}cm.mcap", d * 100.0)),
            d,
            150,
            50 + i as u64,
            3.0,
        );
    }
    println!(
        "wrote {} static logs and 3 passes to {}",
        present.len() + beyond.len(),
        dir.display()
    );
    Ok(())
}
