//! Throughput of the Rerun sink writing an `.rrd` (frames/s).
//!
//! A real closed-loop five-metre run (agv_sim) is repeated end to end
//! (stamps shifted) into a long replay, then streamed through
//! `RerunSink::save` to a temporary file. Run with
//!
//! ```text
//! # --workspace: the features of the test build, so nothing is rebuilt
//! cargo bench --workspace --bench throughput --profile dev      # no release build
//! AGV_VIZ_BENCH_REPEAT=200 cargo bench --workspace --bench throughput --profile dev
//! ```

#[path = "../tests/common/mod.rs"]
mod common;

use std::time::Instant;

use agv_viz::{RerunOptions, RerunSink};

fn main() {
    let repeat: usize =
        std::env::var("AGV_VIZ_BENCH_REPEAT").ok().and_then(|v| v.parse().ok()).unwrap_or(100);
    let base = common::five_metre_run();
    let run = base.repeated(repeat);
    let frames = run.frames();
    let path = std::env::temp_dir().join(format!("agv_viz_bench_{}.rrd", std::process::id()));
    for block_frames in [RerunOptions::default().block_frames, 100] {
        let options = RerunOptions { block_frames, ..RerunOptions::default() };
        let start = Instant::now();
        let mut sink = RerunSink::save(&path, options).unwrap();
        run.replay_into(&mut sink).unwrap();
        drop(sink);
        let secs = start.elapsed().as_secs_f64();
        let bytes = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
        println!(
            "save, block_frames {block_frames:>5}: {frames} frames ({:.0} s of log) in {secs:.3} s = {:.0} frames/s, {:.1} MB",
            run.input.frames.last().map_or(0.0, |f| f.stamp_ns as f64 * 1e-9),
            frames as f64 / secs,
            bytes as f64 / 1e6
        );
    }
    std::fs::remove_file(&path).ok();
}
