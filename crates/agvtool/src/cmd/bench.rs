//! `agvtool bench`: throughput figures, measured on this machine (speed
//! targets live here, never in timed tests; quote release builds).
//!
//! `bench replay` simulates long closed-loop runs (a rectangular circuit
//! with correction boards on its long sides, repeated for each requested
//! length) straight into log files, then measures on each log, every stage
//! in a process of its own so that its peak resident memory is its own:
//! (a) `plain`, the floor: the `mcap` crate's message stream and
//! `serde_json` over every message; (b) `read`, agvtool's streaming reader
//! (checks, typed records, time order); (c) `replay` without a sink;
//! (d) `save`, replay into a Rerun recording; (e) `out`, replay into a
//! Parquet frame table. See ARCHITECTURE.md "Benchmarks" for the figures
//! and the Python reference (`scripts/bench-python-mcap.py`).

use std::path::{Path, PathBuf};
use std::time::Instant;

use agv_log::{LogReader, LogWriter};
use agv_replay::{Overrides, Sink, Window, replay_stream};
use agv_sim::Scenario;
use agv_sim::closed_loop::{ClosedLoop, Tables, prepare};
use agv_sim::record::{frame_records, header_records};
use agv_types::{Board, BoardMap, VehicleConfig};
use anyhow::{Context, Result, anyhow, bail};
use clap::{Args, Subcommand, ValueEnum};
use serde::{Deserialize, Serialize};

use crate::exit::Outcome;

#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// Simulate logs of the given lengths, then measure decoding, reading,
    /// replay, --save and --out on each (time and peak memory).
    Replay(ReplayBench),
    /// One stage on one log, in this process (what `bench replay` runs in
    /// a child); prints a JSON line.
    #[command(hide = true)]
    Stage(StageArgs),
    /// Mutation harness of the log reader: seeded damage (truncation, bit
    /// flips, inserted and deleted spans, forged lengths) to a good log,
    /// each case read by both paths (or, with --raw, to a raw-import
    /// directory, imported strict and lenient); fails (exit 1) on any
    /// panic.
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
    /// Damage this raw-import directory instead (one file per case,
    /// imported strict and --lenient).
    #[arg(long, value_name = "DIR", conflicts_with = "log")]
    pub raw: Option<std::path::PathBuf>,
}

/// `bench mutate --raw`: the raw-import harness on all cores.
fn mutate_raw(args: &MutateBench, sample: &Path) -> Result<Outcome> {
    use rayon::prelude::*;
    let work = tempfile_dir()?;
    let start = Instant::now();
    let block = 100u64;
    let blocks: Vec<u64> = (0..args.cases.div_ceil(block)).collect();
    let tallies: Vec<agv_import::mutation::RawTally> = blocks
        .par_iter()
        .map(|b| {
            let lo = b * block;
            let dir = work.join(format!("block{b}"));
            agv_import::mutation::run(sample, &dir, lo..(lo + block).min(args.cases))
        })
        .collect::<Result<_, _>>()?;
    let _ = std::fs::remove_dir_all(&work);
    let mut t = agv_import::mutation::RawTally::default();
    for x in tallies {
        t.cases += x.cases;
        t.imported += x.imported;
        t.refused += x.refused;
        t.failures.extend(x.failures);
    }
    println!(
        "{}: {} mutated imports ({} cases × strict, --lenient) in {:.1} s: {} imported, {} refused, {} broke the invariant",
        sample.display(),
        t.cases,
        args.cases,
        start.elapsed().as_secs_f64(),
        t.imported,
        t.refused,
        t.failures.len()
    );
    if !t.failures.is_empty() {
        bail!("{}", t.failures.join("; "));
    }
    Ok(Outcome::Ok)
}

/// `bench mutate`: all cores, seeds split into contiguous blocks.
fn mutate(args: &MutateBench) -> Result<Outcome> {
    use rayon::prelude::*;
    if let Some(raw) = &args.raw {
        return mutate_raw(args, raw);
    }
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

#[derive(Debug, Args)]
pub struct ReplayBench {
    /// Log lengths in hours, comma-separated (each simulated once).
    #[arg(long, value_delimiter = ',', default_value = "1")]
    pub hours: Vec<f64>,
    /// Measure this log instead of simulating (repeatable).
    #[arg(long, value_name = "LOG")]
    pub log: Vec<PathBuf>,
    /// Stages to measure, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "plain,read,replay,save,out")]
    pub stages: Vec<Stage>,
    /// Runs of each stage; the fastest is reported.
    #[arg(long, default_value_t = 1)]
    pub repeat: usize,
    /// Keep the simulated logs in DIR (and reuse them when present).
    #[arg(long, value_name = "DIR")]
    pub keep: Option<PathBuf>,
    /// Print the figures as JSON.
    #[arg(long)]
    pub json: bool,
}

/// The stages of `bench replay`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Stage {
    /// (a) mcap crate + serde_json over every message: the floor.
    Plain,
    /// (b) agvtool's streaming reader: every record typed, in order.
    Read,
    /// (c) replay without a sink.
    Replay,
    /// (d) replay saving a Rerun recording.
    Save,
    /// (e) replay writing the Parquet frame table.
    Out,
}

impl Stage {
    fn letter(self) -> &'static str {
        match self {
            Stage::Plain => "(a) plain mcap + serde_json",
            Stage::Read => "(b) agvtool reader",
            Stage::Replay => "(c) replay, no sink",
            Stage::Save => "(d) replay --save",
            Stage::Out => "(e) replay --out .parquet",
        }
    }
}

#[derive(Debug, Args)]
pub struct StageArgs {
    #[arg(value_enum)]
    pub stage: Stage,
    pub log: PathBuf,
    /// Where (d) and (e) write their output.
    #[arg(long)]
    pub scratch: PathBuf,
}

/// What one stage measured (in its own process).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct StageFigures {
    pub stage: Stage,
    pub seconds: f64,
    /// Messages (a, b) or frames (c, d, e) handled.
    pub items: u64,
    pub peak_rss_mib: Option<f64>,
    /// Bytes of the output (d, e).
    pub output_bytes: Option<u64>,
}

/// One log and its stages.
#[derive(Debug, Clone, Serialize)]
struct LogFigures {
    log: String,
    hours: f64,
    log_mib: f64,
    messages: u64,
    frames: u64,
    /// Simulating and writing the log (None for a given log).
    generate_s: Option<f64>,
    stages: Vec<StageFigures>,
}

fn peak_rss_mib() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib / 1024.0)
}

pub fn run(cmd: BenchCommand) -> Result<Outcome> {
    match cmd {
        BenchCommand::Replay(args) => replay_bench(&args),
        BenchCommand::Stage(args) => {
            let f = stage(&args)?;
            println!("{}", serde_json::to_string(&f)?);
            Ok(Outcome::Ok)
        }
        BenchCommand::Mutate(args) => mutate(&args),
    }
}

/// Run one stage here.
fn stage(args: &StageArgs) -> Result<StageFigures> {
    let t = Instant::now();
    let mut output = None;
    let open = || LogReader::default().open_path(&args.log);
    let replay_into = |sinks: &mut [&mut dyn Sink]| -> Result<u64> {
        let s = replay_stream(
            open()?,
            &Overrides::default(),
            Window::default(),
            sinks,
            &mut |_, _| {},
        )?;
        Ok(s.frames as u64)
    };
    let items = match args.stage {
        Stage::Plain => {
            let bytes = std::fs::read(&args.log)
                .with_context(|| format!("reading {}", args.log.display()))?;
            agv_log::baseline::plain_pass(&bytes)
                .with_context(|| args.log.display().to_string())?
                .messages
        }
        Stage::Read => {
            let mut stream = open()?;
            let mut n = 0u64;
            for r in stream.by_ref() {
                std::hint::black_box(r?);
                n += 1;
            }
            stream.finish()?;
            n
        }
        Stage::Replay => replay_into(&mut [])?,
        Stage::Save => {
            let path = args.scratch.join("bench.rrd");
            let mut sink = agv_viz::RerunSink::save(&path, agv_viz::RerunOptions::default())?;
            let n = replay_into(&mut [&mut sink])?;
            drop(sink);
            output = std::fs::metadata(&path).ok().map(|m| m.len());
            n
        }
        Stage::Out => {
            let path = args.scratch.join("bench.parquet");
            let mut sink = agv_replay::table::TableSink::streaming(
                Box::new(agv_table::FrameTableWriter::create(&path)?),
                agv_replay::table::ROWS_PER_GROUP,
            );
            let n = replay_into(&mut [&mut sink])?;
            sink.finish()?;
            output = std::fs::metadata(&path).ok().map(|m| m.len());
            n
        }
    };
    Ok(StageFigures {
        stage: args.stage,
        seconds: t.elapsed().as_secs_f64(),
        items,
        peak_rss_mib: peak_rss_mib(),
        output_bytes: output,
    })
}

/// Run one stage in a child process of this binary.
fn stage_in_child(stage: Stage, log: &Path, scratch: &Path) -> Result<StageFigures> {
    let exe = std::env::current_exe().context("locating the agvtool binary")?;
    let name = stage.to_possible_value().map(|v| v.get_name().to_string()).unwrap_or_default();
    let out = std::process::Command::new(exe)
        .args(["bench", "stage", &name])
        .arg(log)
        .arg("--scratch")
        .arg(scratch)
        .env("AGVTOOL_NO_PROGRESS", "1")
        .output()
        .context("running a bench stage")?;
    if !out.status.success() {
        bail!("stage {name} on {}: {}", log.display(), String::from_utf8_lossy(&out.stderr));
    }
    let text = String::from_utf8_lossy(&out.stdout);
    let line = text.lines().last().unwrap_or_default();
    serde_json::from_str(line).with_context(|| format!("stage {name} printed {line:?}"))
}

/// Simulate `hours` of the circuit straight into a log at `path`.
fn generate(hours: f64, path: &Path) -> Result<(u64, u64)> {
    let lap_s = 100.0;
    let seconds = hours * 3600.0;
    let laps = (seconds / lap_s).ceil().max(1.0) as usize;
    let (queue, boards) = circuit(laps);
    let text = format!(
        "seed = 1\nduration_s = {seconds}\ncorrections = true\nqueue = {queue:?}\n\
         [initial_pose]\nx_m = 0.0\ny_m = 0.0\nheading_rad = 0.0\n"
    );
    let scenario = Scenario::from_toml_str(&text, "bench").map_err(|e| anyhow!("{e}"))?;
    let tables = Tables::shipped().context("shipped calibration")?;
    // The thesis' defaults, lost threshold included: corrected on every
    // lap, the vehicle drives on without getting lost.
    let prepared = prepare(&scenario, "bench", VehicleConfig::default(), boards, &tables)
        .map_err(|e| anyhow!("{e}"))?;
    let mut closed_loop =
        ClosedLoop::new(&prepared, tables.truth.clone()).map_err(|e| anyhow!("{e}"))?;
    let mut w = LogWriter::create(path)?;
    for r in header_records(&prepared) {
        w.write_at(r.log_time_ns, &r.record)?;
    }
    let mut error = None;
    let summary = closed_loop.run(prepared.max_frames, |step| {
        if error.is_some() {
            return;
        }
        for r in frame_records(step.frame, step.output, step.truth, step.sonar_truth) {
            if let Err(e) = w.write_at(r.log_time_ns, &r.record) {
                error = Some(e);
                return;
            }
        }
    });
    if let Some(e) = error {
        return Err(e.into());
    }
    let written = w.finish()?;
    Ok((written.message_count, summary.frames as u64))
}

fn replay_bench(args: &ReplayBench) -> Result<Outcome> {
    let scratch = tempfile_dir()?;
    let log_dir = args.keep.clone().unwrap_or_else(|| scratch.clone());
    std::fs::create_dir_all(&log_dir)
        .with_context(|| format!("cannot create {}", log_dir.display()))?;
    let mut logs: Vec<(PathBuf, f64, Option<f64>, u64, u64)> = Vec::new();
    for &hours in if args.log.is_empty() { &args.hours[..] } else { &[] } {
        if !(hours.is_finite() && hours > 0.0) {
            bail!("--hours {hours}: must be a positive number of hours");
        }
        let path = log_dir.join(format!("bench-{hours}h.mcap"));
        let (generate_s, messages, frames) = if path.exists() && args.keep.is_some() {
            eprintln!("reusing {}", path.display());
            (None, 0, 0)
        } else {
            eprintln!("simulating {hours} h into {} ...", path.display());
            let t = Instant::now();
            let (m, f) = generate(hours, &path)?;
            (Some(t.elapsed().as_secs_f64()), m, f)
        };
        logs.push((path, hours, generate_s, messages, frames));
    }
    for log in &args.log {
        logs.push((log.clone(), f64::NAN, None, 0, 0));
    }
    let mut all = Vec::new();
    for (path, hours, generate_s, mut messages, mut frames) in logs {
        let mut stages = Vec::new();
        for &s in &args.stages {
            let mut best: Option<StageFigures> = None;
            for _ in 0..args.repeat.max(1) {
                let f = stage_in_child(s, &path, &scratch)?;
                if best.as_ref().is_none_or(|b| f.seconds < b.seconds) {
                    best = Some(f);
                }
            }
            if let Some(b) = best {
                match s {
                    Stage::Plain | Stage::Read => messages = messages.max(b.items),
                    _ => frames = frames.max(b.items),
                }
                eprintln!("  {}: {} {:.2} s", path.display(), s.letter(), b.seconds);
                stages.push(b);
            }
        }
        let log_mib = std::fs::metadata(&path).map(|m| m.len() as f64 / 1048576.0).unwrap_or(0.0);
        all.push(LogFigures {
            log: path.display().to_string(),
            hours,
            log_mib,
            messages,
            frames,
            generate_s,
            stages,
        });
    }
    let _ = std::fs::remove_dir_all(&scratch);
    if args.json {
        println!("{}", serde_json::to_string_pretty(&all)?);
        return Ok(Outcome::Ok);
    }
    println!(
        "{} build; {} cores",
        if cfg!(debug_assertions) { "DEBUG" } else { "release" },
        std::thread::available_parallelism().map_or(0, |n| n.get())
    );
    for l in &all {
        println!(
            "{} ({:.1} MiB, {} messages, {} frames{}):",
            l.log,
            l.log_mib,
            l.messages,
            l.frames,
            l.generate_s.map_or(String::new(), |s| format!("; simulated and written in {s:.1} s"))
        );
        let plain = l.stages.iter().find(|s| s.stage == Stage::Plain).map(|s| s.seconds);
        println!(
            "  {:<30} {:>9} {:>12} {:>9} {:>10}",
            "stage", "seconds", "items/s", "× (a)", "peak MiB"
        );
        for s in &l.stages {
            println!(
                "  {:<30} {:>9.3} {:>12.0} {:>9} {:>10}",
                s.stage.letter(),
                s.seconds,
                s.items as f64 / s.seconds,
                plain.map_or("-".into(), |p| format!("{:.2}", s.seconds / p)),
                s.peak_rss_mib.map_or("-".into(), |m| format!("{m:.0}"))
            );
        }
    }
    Ok(Outcome::Ok)
}

fn tempfile_dir() -> Result<PathBuf> {
    let dir = std::env::temp_dir().join(format!("agvtool-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
    Ok(dir)
}
