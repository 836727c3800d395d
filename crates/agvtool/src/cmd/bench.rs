//! `agvtool bench`: throughput figures, measured on this machine (speed
//! targets live here, never in timed tests).
//!
//! `bench replay` simulates a long closed-loop run (a rectangular circuit
//! with correction boards on its long sides, repeated for the requested
//! duration), then times the simulator, the log writer and reader, and
//! replay without any sink (and, with `--save`, with the Rerun sink).

use std::time::Instant;

use agv_log::{LogReader, LogRecord, LogWriter};
use agv_replay::{LogInput, Overrides, Window, replay};
use agv_sim::Scenario;
use agv_sim::closed_loop::{Tables, prepare};
use agv_sim::record::record_run;
use agv_types::{Board, BoardMap, VehicleConfig};
use anyhow::{Context, Result, anyhow};
use clap::{Args, Subcommand};
use serde::Serialize;

use crate::exit::Outcome;

#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// Simulate a long run, then time writing, reading and replaying its log.
    Replay(ReplayBench),
    /// Mutation harness of the log reader: seeded damage (truncation, bit
    /// flips, inserted and deleted spans, forged lengths) to a good log,
    /// each case read by both paths; fails (exit 1) on any panic.
    Mutate(MutateBench),
}

#[derive(Debug, Args)]
pub struct MutateBench {
    /// The good log to damage.
    #[arg(long, default_value = "data/sample-8.10.3.mcap")]
    pub log: std::path::PathBuf,
    /// Cases (seeds 0..N), each read twice (indexed with fallback, linear).
    #[arg(long, default_value_t = 10_000)]
    pub cases: u64,
}

/// `bench mutate`: all cores, seeds split into contiguous blocks.
fn mutate(args: &MutateBench) -> Result<Outcome> {
    use rayon::prelude::*;
    let good =
        std::fs::read(&args.log).with_context(|| format!("reading {}", args.log.display()))?;
    let name = args.log.display().to_string();
    let start = std::time::Instant::now();
    let block = 1_000u64;
    let blocks: Vec<u64> = (0..args.cases.div_ceil(block)).collect();
    let tallies: Vec<agv_log::mutation::Tally> = blocks
        .par_iter()
        .map(|b| {
            let lo = b * block;
            agv_log::mutation::run(&name, &good, lo..(lo + block).min(args.cases))
        })
        .collect();
    let mut t = agv_log::mutation::Tally::default();
    for x in tallies {
        t.cases += x.cases;
        t.clean += x.clean;
        t.recovered += x.recovered;
        t.refused += x.refused;
        t.panicked += x.panicked;
        t.panicking_seeds.extend(x.panicking_seeds);
    }
    let secs = start.elapsed().as_secs_f64();
    println!(
        "{name}: {} mutated reads ({} cases × 2 paths) in {secs:.1} s: {} clean, {} recovered with issues, {} refused, {} panicked",
        t.cases, args.cases, t.clean, t.recovered, t.refused, t.panicked
    );
    if t.panicked > 0 {
        anyhow::bail!("the reader panicked on seeds {:?}", t.panicking_seeds);
    }
    Ok(Outcome::Ok)
}

#[derive(Debug, Args)]
pub struct ReplayBench {
    /// Simulated duration in minutes.
    #[arg(long, default_value_t = 60.0)]
    pub minutes: f64,
    /// Replays to time (the best is reported).
    #[arg(long, default_value_t = 3)]
    pub repeat: usize,
    /// Also time a replay that saves a Rerun recording to this file.
    #[arg(long, value_name = "FILE.rrd")]
    pub save: Option<std::path::PathBuf>,
    /// Print the figures as JSON.
    #[arg(long)]
    pub json: bool,
}

/// One lap: 4 m along a board, a right-hand quarter circle, 2 m, a
/// quarter circle, 4 m back along the second board, and so on.
fn circuit(laps: usize) -> (Vec<String>, BoardMap) {
    let mut q = Vec::new();
    for _ in 0..laps {
        q.extend(
            [
                "LF,F,0.2,0.0,4.0,0.0",
                "CF,F,0.1,0.9,90.0,4.9,0.9",
                "LF,F,0.2,90.0,4.9,2.9",
                "CF,F,0.1,0.9,90.0,4.0,3.8",
                "LF,F,0.2,180.0,0.0,3.8",
                "CF,F,0.1,0.9,90.0,-0.9,2.9",
                "LF,F,0.2,270.0,-0.9,0.9",
                "CF,F,0.1,0.9,90.0,0.0,0.0",
            ]
            .map(String::from),
        );
    }
    q.push("ST,0".into());
    let board = |name: &str, x: f64, y: f64, heading_deg: f64| Board {
        name: name.into(),
        start_x_m: x,
        start_y_m: y,
        heading_rad: heading_deg.to_radians(),
        length_m: 5.0,
        notch_centres_m: (0..5).map(|k| 0.5 + k as f64).collect(),
        notch_length_m: 0.10,
        notch_depth_m: 0.04,
    };
    let boards = BoardMap {
        boards: vec![board("south", -0.5, -0.85, 0.0), board("north", 4.5, 4.65, 180.0)],
    };
    (q, boards)
}

#[derive(Debug, Serialize)]
struct Figures {
    simulated_s: f64,
    final_status: String,
    frames: usize,
    messages: usize,
    log_bytes: u64,
    simulate_s: f64,
    write_s: f64,
    read_s: f64,
    replay_s: f64,
    replay_frames_per_s: f64,
    replay_realtime_factor: f64,
    save_s: Option<f64>,
    save_frames_per_s: Option<f64>,
    rrd_bytes: Option<u64>,
    peak_rss_mib: Option<f64>,
}

fn peak_rss_mib() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib / 1024.0)
}

pub fn run(cmd: BenchCommand) -> Result<Outcome> {
    let args = match cmd {
        BenchCommand::Replay(args) => args,
        BenchCommand::Mutate(args) => return mutate(&args),
    };
    let lap_s = 100.0;
    let laps = ((args.minutes * 60.0) / lap_s).ceil().max(1.0) as usize;
    let (queue, boards) = circuit(laps);
    let text = format!(
        "seed = 1\nduration_s = {}\ncorrections = true\nqueue = {:?}\n\
         [initial_pose]\nx_m = 0.0\ny_m = 0.0\nheading_rad = 0.0\n",
        args.minutes * 60.0,
        queue
    );
    let scenario = Scenario::from_toml_str(&text, "bench").map_err(|e| anyhow!("{e}"))?;
    let tables = Tables::shipped().context("shipped calibration")?;
    // The thesis' defaults, lost threshold included: corrected on every
    // lap, the vehicle drives the hour without getting lost (the final
    // status is in the figures; an earlier core lost its way after about
    // 17 minutes, issue 14).
    let vehicle = VehicleConfig::default();
    let prepared =
        prepare(&scenario, "bench", vehicle, boards, &tables).map_err(|e| anyhow!("{e}"))?;

    let t = Instant::now();
    let run = record_run(&prepared, &tables, prepared.max_frames).map_err(|e| anyhow!("{e}"))?;
    let simulate_s = t.elapsed().as_secs_f64();
    let (records, summary) = (run.records, run.summary);
    let final_status = records
        .iter()
        .rev()
        .find_map(|r| match &r.record {
            LogRecord::State(s) => Some(format!("{:?}", s.status)),
            _ => None,
        })
        .unwrap_or_default();

    let dir = tempfile_dir()?;
    let path = dir.join("bench.mcap");
    let t = Instant::now();
    let mut w = LogWriter::create(&path)?;
    for r in &records {
        w.write_at(r.log_time_ns, &r.record)?;
    }
    w.finish()?;
    let write_s = t.elapsed().as_secs_f64();
    let log_bytes = std::fs::metadata(&path)?.len();

    let t = Instant::now();
    let contents = LogReader::default().read_path(&path)?;
    let read_s = t.elapsed().as_secs_f64();
    let input = LogInput::from_records("bench.mcap", &contents.records, Some(&contents.report))?;
    drop(records);

    let mut best = f64::INFINITY;
    for _ in 0..args.repeat.max(1) {
        let t = Instant::now();
        replay(&input, &Overrides::default(), Window::default(), &mut [], &mut |_, _| {})?;
        best = best.min(t.elapsed().as_secs_f64());
    }
    let (mut save_s, mut rrd_bytes) = (None, None);
    if let Some(rrd) = &args.save {
        let t = Instant::now();
        let mut sink = agv_viz::RerunSink::save(rrd, agv_viz::RerunOptions::default())?;
        replay(&input, &Overrides::default(), Window::default(), &mut [&mut sink], &mut |_, _| {})?;
        drop(sink);
        save_s = Some(t.elapsed().as_secs_f64());
        rrd_bytes = std::fs::metadata(rrd).ok().map(|m| m.len());
    }
    let _ = std::fs::remove_dir_all(&dir);
    let simulated_s = summary.frames as f64 * prepared.guidance.config.timing.control_interval_s;
    let f = Figures {
        simulated_s,
        final_status,
        frames: summary.frames,
        messages: contents.records.len(),
        log_bytes,
        simulate_s,
        write_s,
        read_s,
        replay_s: best,
        replay_frames_per_s: summary.frames as f64 / best,
        replay_realtime_factor: simulated_s / best,
        save_s,
        save_frames_per_s: save_s.map(|t| summary.frames as f64 / t),
        rrd_bytes,
        peak_rss_mib: peak_rss_mib(),
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&f)?);
    } else {
        println!(
            "simulated {:.0} s ({} frames, {} messages, log {:.1} MiB), ending {}",
            f.simulated_s,
            f.frames,
            f.messages,
            f.log_bytes as f64 / 1048576.0,
            f.final_status
        );
        println!("  simulate (closed loop): {:.2} s", f.simulate_s);
        println!("  write log: {:.2} s, read log: {:.2} s", f.write_s, f.read_s);
        println!(
            "  replay, no sink: {:.3} s = {:.0} frames/s ({:.0}x real time)",
            f.replay_s, f.replay_frames_per_s, f.replay_realtime_factor
        );
        if let (Some(t), Some(fps)) = (f.save_s, f.save_frames_per_s) {
            println!(
                "  replay with --save: {t:.2} s = {fps:.0} frames/s (recording {:.1} MiB)",
                f.rrd_bytes.unwrap_or(0) as f64 / 1048576.0
            );
        }
        if let Some(m) = f.peak_rss_mib {
            println!("  peak resident memory: {m:.0} MiB");
        }
    }
    Ok(Outcome::Ok)
}

fn tempfile_dir() -> Result<std::path::PathBuf> {
    let dir = std::env::temp_dir().join(format!("agvtool-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
    Ok(dir)
}
