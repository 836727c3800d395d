//! `agvtool simulate`: run a scenario in closed loop on the simulated rig
//! and write the log the rig would record, plus ground truth.

use std::path::{Path, PathBuf};

use agv_log::LogWriter;
use agv_sim::Scenario;
use agv_sim::closed_loop::{ClosedLoop, Tables, prepare};
use agv_sim::record::{frame_records, header_records};
use agv_sim::scenario::{BoardsSource, VehicleSource};
use agv_types::BoardMap;
use anyhow::{Context, Result};
use clap::Args;

use crate::exit::Outcome;
use crate::io::read_text;
use crate::{load, progress};

#[derive(Debug, Args)]
pub struct SimulateArgs {
    /// Scenario file (TOML): vehicle, boards, queue, initial pose and
    /// errors, odometry and sonar noise, faults, duration, seed.
    pub scenario: PathBuf,
    /// Output log (MCAP). Written atomically.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Override the scenario's seed.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Calibration the guidance core compensates with (a directory with
    /// mean_range_cm.csv, std_range_cm.csv[, gradient_threshold.csv]);
    /// default: the shipped calibration/pears1989.
    #[arg(long)]
    pub calibration: Option<PathBuf>,
    /// Characterisation the simulated sonar physically follows (same
    /// format); default: the thesis' Tables 4.1/4.2.
    #[arg(long)]
    pub truth: Option<PathBuf>,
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
    let truth = load::calibration_or_shipped(args.truth.as_deref())?;
    let tables = Tables { truth: truth.characterisation, calibration };
    let prepared = prepare(&scenario, &name, vehicle, boards, &tables)?;
    if prepared.appended_stop {
        eprintln!("note: {name}: the queue did not end with a stop; appended ST,0 (stpchk, 6.10)");
    }
    let mut loop_ = ClosedLoop::new(&prepared, tables.truth.clone()).context(name.clone())?;
    let mut writer = LogWriter::create(&args.output)
        .with_context(|| format!("cannot create {}", args.output.display()))?;
    for r in header_records(&prepared) {
        writer.write_at(r.log_time_ns, &r.record)?;
    }
    let bar = progress::bar(prepared.max_frames as u64, "simulating");
    let mut write_error = None;
    let mut last = None;
    let summary = loop_.run(prepared.max_frames, |step| {
        bar.inc(1);
        if write_error.is_some() {
            return;
        }
        for r in frame_records(step.frame, step.output, step.truth) {
            if let Err(e) = writer.write_at(r.log_time_ns, &r.record) {
                write_error = Some(e);
                return;
            }
        }
        last = Some((step.output.state.clone(), *step.truth));
    });
    bar.finish_and_clear();
    if let Some(e) = write_error {
        return Err(anyhow::Error::new(e).context(format!("writing {}", args.output.display())));
    }
    let written = writer.finish().with_context(|| format!("writing {}", args.output.display()))?;
    report(&args.output, &prepared, summary.frames, written.message_count, last.as_ref());
    Ok(Outcome::Ok)
}

fn report(
    path: &Path,
    prepared: &agv_sim::closed_loop::Prepared,
    frames: usize,
    messages: u64,
    last: Option<&(agv_types::state::StepState, agv_sim::Truth)>,
) {
    println!("{}: {frames} frames, {messages} messages", path.display());
    if let Some((state, truth)) = last {
        let g = prepared.guidance.queue.goal();
        let e = agv_replay::PoseError::between(truth.pose, g);
        println!(
            "  status {:?}; true final pose minus goal: dx {:+.4} m, dy {:+.4} m, dθ {:+.3}°",
            state.status,
            e.dx_m,
            e.dy_m,
            e.dheading_rad.to_degrees()
        );
    }
}
