//! `agvtool simulate`: run a scenario in closed loop on the simulated rig
//! and write the log the rig would record, plus ground truth.
//!
//! With `--raw DIR` it (also) writes the raw run directory a rig would
//! dump (docs/raw-format.md, with truth.csv), through the same
//! `agv_import::RawWriter` format `agvtool import` reads.
//!
//! With `--seeds A..B` (or a list `1,5,9`) the scenario runs once per seed,
//! in parallel on all cores (rayon), one log per seed in the output
//! directory, `<scenario>-seed<N>.mcap`; each log is written atomically,
//! so an interrupted batch leaves only whole logs. A run is a pure function
//! of (scenario, seed): the batch's logs are those of the single runs.

use std::path::{Path, PathBuf};

use agv_import::RawWriter;
use agv_log::{LogWriter, TimedRecord};
use agv_sim::Scenario;
use agv_sim::Truth;
use agv_sim::closed_loop::{ClosedLoop, Prepared, Tables, prepare};
use agv_sim::record::{frame_records, header_records};
use agv_sim::scenario::{BoardsSource, VehicleSource};
use agv_types::state::StepState;
use agv_types::{BoardMap, Pose, VehicleConfig};
use anyhow::{Context, Result};
use clap::Args;
use rayon::prelude::*;

use crate::exit::Outcome;
use crate::io::read_text;
use crate::{load, progress};

#[derive(Debug, Args)]
pub struct SimulateArgs {
    /// Scenario file (TOML): vehicle, boards, queue, initial pose and
    /// errors, odometry and sonar noise, faults, duration, seed.
    pub scenario: PathBuf,
    /// Output log (MCAP), written atomically; with --seeds, the directory
    /// the logs go to (created if missing).
    #[arg(short, long, required_unless_present = "raw")]
    pub output: Option<PathBuf>,
    /// Also (or only) write the run as a raw run directory (encoders.csv,
    /// sonar.csv, wheels.csv, truth.csv, queue.txt, vehicle/boards/run
    /// TOML; docs/raw-format.md), atomically.
    #[arg(long, value_name = "DIR", conflicts_with = "seeds")]
    pub raw: Option<PathBuf>,
    /// Override the scenario's seed.
    #[arg(long, conflicts_with = "seeds")]
    pub seed: Option<u64>,
    /// Run once per seed: an inclusive range `A..B` (`1..100` is 100 runs)
    /// or a comma-separated list; one log per seed in the --output
    /// directory, in parallel.
    #[arg(long, value_name = "A..B|LIST", value_parser = parse_seeds)]
    pub seeds: Option<Seeds>,
    /// Calibration the guidance core compensates with (a directory with
    /// mean_range_cm.csv, std_range_cm.csv[, gradient_threshold.csv]);
    /// default: the shipped calibration/pears1989.
    #[arg(long)]
    pub calibration: Option<PathBuf>,
    /// Characterisation the simulated sonar physically follows (same
    /// format); default: the scenario's `[rig] characterisation`, else the
    /// thesis' Tables 4.1/4.2.
    #[arg(long)]
    pub truth: Option<PathBuf>,
    /// A vehicle-configuration patch (TOML with some keys, e.g. the output
    /// of `agvtool tune`) for the guidance core's configuration only: the
    /// simulated vehicle (the truth) stays the scenario's, so a calibration
    /// can be tried on the same rig.
    #[arg(long, value_name = "FILE.toml")]
    pub patch: Option<PathBuf>,
}

/// The seeds of a batch, in the order given.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Seeds(pub Vec<u64>);

/// Most runs one batch may ask for.
const MAX_SEEDS: u64 = 100_000;

fn parse_seeds(text: &str) -> std::result::Result<Seeds, String> {
    let number = |s: &str| {
        s.trim().parse::<u64>().map_err(|_| format!("`{s}` is not a seed (a whole number ≥ 0)"))
    };
    let seeds: Vec<u64> = if let Some((a, b)) = text.split_once("..") {
        let (a, b) = (number(a)?, number(b.trim_start_matches('='))?);
        if b < a {
            return Err(format!("empty range {text}: the end is below the start"));
        }
        if b - a >= MAX_SEEDS {
            return Err(format!("{text} is {} runs; at most {MAX_SEEDS} per batch", b - a + 1));
        }
        (a..=b).collect()
    } else {
        text.split(',').map(number).collect::<std::result::Result<_, _>>()?
    };
    let mut sorted = seeds.clone();
    sorted.sort_unstable();
    if sorted.windows(2).any(|w| w[0] == w[1]) {
        return Err(format!("{text}: a seed is listed twice"));
    }
    Ok(Seeds(seeds))
}

pub fn run(args: SimulateArgs) -> Result<Outcome> {
    let name = args.scenario.display().to_string();
    let text = read_text(&args.scenario)?;
    let mut scenario = Scenario::from_toml_str(&text, &name)?;
    if let Some(seed) = args.seed {
        scenario.seed = seed;
    }
    let vehicle = match scenario.vehicle_source() {
        VehicleSource::Inline(v) => v.clone(),
        VehicleSource::File(f) => load::vehicle(&load::relative_to(&args.scenario, f))?,
        VehicleSource::Default => agv_types::VehicleConfig::default(),
    };
    let boards = match scenario.boards_source() {
        BoardsSource::Inline(b) => BoardMap { boards: b.to_vec() },
        BoardsSource::File(f) => load::boards(&load::relative_to(&args.scenario, f))?,
        BoardsSource::None => BoardMap::default(),
    };
    let calibration = load::calibration_or_shipped(args.calibration.as_deref())?;
    // The rig's sonar: --truth, else the scenario's [rig] characterisation,
    // else the shipped tables.
    let rig_table = match (&args.truth, &scenario.rig.characterisation) {
        (Some(path), _) => Some(path.clone()),
        (None, Some(dir)) => Some(load::relative_to(&args.scenario, dir)),
        (None, None) => None,
    };
    let truth = load::calibration_or_shipped(rig_table.as_deref())?;
    let tables = Tables { truth: truth.characterisation, calibration };
    let core_vehicle = match &args.patch {
        Some(p) => agv_replay::apply_set(&vehicle, &load::patch(p)?)
            .with_context(|| format!("{name} with {}", p.display()))?,
        None => vehicle.clone(),
    };
    let prepare = |s: &Scenario| -> Result<Prepared> {
        let mut prepared = prepare(s, &name, core_vehicle.clone(), boards.clone(), &tables)?;
        // The patch is the core's belief; the rig is the scenario's vehicle.
        prepared.rig.vehicle = VehicleConfig {
            correction: prepared.rig.vehicle.correction.clone(),
            ..vehicle.clone()
        };
        Ok(prepared)
    };
    let Some(Seeds(seeds)) = &args.seeds else {
        let prepared = prepare(&scenario)?;
        if prepared.appended_stop {
            eprintln!(
                "note: {name}: the queue did not end with a stop; appended ST,0 (stpchk, §6.10)"
            );
        }
        let bar = progress::bar(prepared.max_frames as u64, "simulating");
        let run =
            simulate_to(&prepared, &tables, args.output.as_deref(), args.raw.as_deref(), &|| {
                bar.inc(1)
            })?;
        bar.finish_and_clear();
        run.print();
        return Ok(Outcome::Ok);
    };
    let output = args.output.as_ref().context("--seeds needs --output DIR")?;
    std::fs::create_dir_all(output)
        .with_context(|| format!("cannot create the directory {}", output.display()))?;
    let stem = args.scenario.file_stem().map_or("run".into(), |s| s.to_string_lossy());
    let mut jobs = Vec::with_capacity(seeds.len());
    for &seed in seeds {
        let mut s = scenario.clone();
        s.seed = seed;
        let prepared = prepare(&s)?;
        jobs.push((prepared, output.join(format!("{stem}-seed{seed}.mcap"))));
    }
    if jobs.first().is_some_and(|(p, _)| p.appended_stop) {
        eprintln!("note: {name}: the queue did not end with a stop; appended ST,0 (stpchk, §6.10)");
    }
    let bar = progress::bar(jobs.len() as u64, "simulating");
    let runs: Vec<Result<Simulated>> = jobs
        .par_iter()
        .map(|(prepared, path)| {
            let run = simulate_to(prepared, &tables, Some(path), None, &|| {});
            bar.inc(1);
            run
        })
        .collect();
    bar.finish_and_clear();
    let mut failed = 0usize;
    for run in &runs {
        match run {
            Ok(r) => r.print(),
            Err(e) => {
                failed += 1;
                eprintln!("error: {e:#}");
            }
        }
    }
    if let Some(Err(first)) = runs.into_iter().find(Result::is_err) {
        return Err(first.context(format!("{failed} of {} runs failed", seeds.len())));
    }
    println!("{} logs in {}", seeds.len(), output.display());
    Ok(Outcome::Ok)
}

/// What one simulated run wrote.
#[derive(Debug)]
struct Simulated {
    path: Option<PathBuf>,
    raw: Option<agv_import::RawWriteSummary>,
    frames: usize,
    messages: u64,
    /// The last on-board state and the truth at it.
    last: Option<(StepState, Truth)>,
    goal: Pose,
}

/// Run a prepared scenario and write its log to `path` and/or its raw
/// directory to `raw` (each atomically); `tick` after every frame.
fn simulate_to(
    prepared: &Prepared,
    tables: &Tables,
    path: Option<&Path>,
    raw: Option<&Path>,
    tick: &(dyn Fn() + Sync),
) -> Result<Simulated> {
    let name = &prepared.guidance.queue.source_name;
    let mut loop_ = ClosedLoop::new(prepared, tables.truth.clone()).context(name.clone())?;
    let mut writer = path
        .map(|p| LogWriter::create(p).with_context(|| format!("cannot create {}", p.display())))
        .transpose()?;
    let mut raw_writer = raw
        .map(|d| RawWriter::create(d).with_context(|| format!("cannot create {}", d.display())))
        .transpose()?;
    let mut write = |r: &TimedRecord| -> Result<()> {
        if let (Some(w), Some(p)) = (writer.as_mut(), path) {
            w.write_at(r.log_time_ns, &r.record)
                .with_context(|| format!("writing {}", p.display()))?;
        }
        if let (Some(w), Some(d)) = (raw_writer.as_mut(), raw) {
            w.write(&r.record).with_context(|| format!("writing {}", d.display()))?;
        }
        Ok(())
    };
    for r in header_records(prepared) {
        write(&r)?;
    }
    let mut write_error = None;
    let mut last = None;
    let summary = loop_.run(prepared.max_frames, |step| {
        tick();
        if write_error.is_some() {
            return;
        }
        for r in frame_records(step.frame, step.output, step.truth, step.sonar_truth) {
            if let Err(e) = write(&r) {
                write_error = Some(e);
                return;
            }
        }
        last = Some((step.output.state.clone(), *step.truth));
    });
    if let Some(e) = write_error {
        return Err(e);
    }
    let messages = match (writer, path) {
        (Some(w), Some(p)) => {
            w.finish().with_context(|| format!("writing {}", p.display()))?.message_count
        }
        _ => 0,
    };
    let raw = match (raw_writer, raw) {
        (Some(w), Some(d)) => Some(w.finish().with_context(|| format!("writing {}", d.display()))?),
        _ => None,
    };
    Ok(Simulated {
        path: path.map(Path::to_path_buf),
        raw,
        frames: summary.frames,
        messages,
        last,
        goal: prepared.guidance.queue.goal(),
    })
}

impl Simulated {
    fn print(&self) {
        if let Some(path) = &self.path {
            println!("{}: {} frames, {} messages", path.display(), self.frames, self.messages);
        }
        if let Some(r) = &self.raw {
            println!(
                "{}: {} frames; raw rows: {} encoder, {} sonar, {} wheel, {} truth",
                r.dir.display(),
                self.frames,
                r.encoder_rows,
                r.sonar_rows,
                r.wheel_rows,
                r.truth_rows
            );
        }
        if let Some((state, truth)) = &self.last {
            let e = agv_replay::PoseError::between(truth.pose, self.goal);
            println!(
                "  status {:?}; true final pose minus goal: dx {:+.4} m, dy {:+.4} m, dθ {:+.3}°",
                state.status,
                e.dx_m,
                e.dy_m,
                e.dheading_rad.to_degrees()
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seeds_parse_as_inclusive_ranges_or_lists() {
        assert_eq!(parse_seeds("1..100").unwrap().0.len(), 100);
        assert_eq!(parse_seeds("3..=5").unwrap(), Seeds(vec![3, 4, 5]));
        assert_eq!(parse_seeds("7").unwrap(), Seeds(vec![7]));
        assert_eq!(parse_seeds("9,2,5").unwrap(), Seeds(vec![9, 2, 5]));
        for bad in ["5..1", "a..3", "1,,2", "1,1", "-1", "0..100000"] {
            assert!(parse_seeds(bad).is_err(), "{bad}");
        }
    }
}
