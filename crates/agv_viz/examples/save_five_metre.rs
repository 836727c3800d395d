//! Save the closed-loop five-metre run (§8.10.1) as an `.rrd`, to look at it:
//!
//! ```text
//! cargo run -p agv_viz --example save_five_metre -- /tmp/five_metre.rrd
//! rerun /tmp/five_metre.rrd
//! ```

#[path = "../tests/common/mod.rs"]
mod common;

fn main() {
    let path = std::env::args().nth(1).unwrap_or_else(|| "five_metre.rrd".to_string());
    let run = common::five_metre_run();
    let mut sink = agv_viz::RerunSink::save(&path, agv_viz::RerunOptions::default()).unwrap();
    run.replay_into(&mut sink).unwrap();
    println!("{} frames -> {path}", run.frames());
}
