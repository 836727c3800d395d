//! `agvtool replay`: run a log frame by frame through the guidance core,
//! check it against the on-board state it recorded, and report.

use std::path::PathBuf;

use agv_log::LogReader;
use agv_replay::table::TableSink;
use agv_replay::{Determinism, Overrides, Sink, Summary, Window, replay_stream};
use agv_validate::{Variant, variant};
use anyhow::{Context, Result};
use clap::Args;

use crate::exit::{ArgError, Outcome};
use crate::io::write_json;
use crate::{load, progress};

#[derive(Debug, Args)]
#[command(after_help = EXAMPLES)]
pub struct ReplayArgs {
    /// The log (MCAP) to replay; several (files, directories of *.mcap or
    /// glob patterns) replay on all cores into one dataset (--out DIR/).
    #[arg(required = true, value_name = "LOGS")]
    pub logs: Vec<PathBuf>,
    /// Replace the log's vehicle configuration (TOML).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Apply a vehicle-configuration patch (TOML with some keys, e.g. the
    /// output of `agvtool tune`) to the log's configuration (after
    /// --config, before --set; the keys go through the --set path).
    #[arg(long, value_name = "FILE.toml")]
    pub patch: Option<PathBuf>,
    /// Replace the log's calibration tables with a directory's.
    #[arg(long)]
    pub calibration: Option<PathBuf>,
    /// Override one parameter, as a dotted key of the vehicle TOML
    /// (e.g. --set sonar.filter_alpha=0.25 --set bands.rule=sound).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Write the summary as JSON to FILE (`-` for stdout).
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
    /// Report only frames from this time on (seconds from the start).
    #[arg(long, value_name = "SECONDS")]
    pub from: Option<f64>,
    /// Report only frames up to this time (seconds from the start).
    #[arg(long, value_name = "SECONDS")]
    pub to: Option<f64>,
    /// Write one row per frame (estimate and bands, local pose, speeds,
    /// curvatures, fitted end points, notch state, corrections, truth) to
    /// FILE: `.parquet` or `.csv`, written a row group at a time as frames
    /// arrive. A directory (a path ending in `/`, an existing directory,
    /// or any path with several logs) gets a Parquet dataset partitioned
    /// by log, hive layout: DIR/log=NAME/frames.parquet, one table to
    /// polars, DuckDB or Spark.
    #[arg(long, value_name = "FILE|DIR/")]
    pub out: Option<PathBuf>,
    /// Start a Rerun viewer (`rerun` on PATH) and stream the replay to it.
    #[arg(long, conflicts_with_all = ["connect", "save"])]
    pub spawn: bool,
    /// Stream to a running Rerun viewer [default: rerun+http://127.0.0.1:9876/proxy].
    #[arg(long, value_name = "URL", num_args = 0..=1, default_missing_value = "", conflicts_with = "save")]
    pub connect: Option<String>,
    /// Save the Rerun recording to FILE.rrd (open it with `rerun FILE.rrd`).
    #[arg(long, value_name = "FILE.rrd")]
    pub save: Option<PathBuf>,
    /// Pace the Rerun stream at FACTOR × real time [default factor: 1];
    /// without it, as fast as possible.
    #[arg(long, value_name = "FACTOR", num_args = 0..=1, default_missing_value = "1")]
    pub realtime: Option<f64>,
    /// A/B: also replay with this variant, NAME:KEY=VALUE[,KEY=VALUE...]
    /// (the syntax of `validate --variant`; the keys are --set keys, on top
    /// of the other overrides). Repeatable. The runs share one recording
    /// (each variant under its own entity paths, one track and colour per
    /// variant, frames whose events differ marked), the summary compares
    /// them side by side, and --out gets a `variant` column.
    #[arg(long = "variant", value_name = "NAME:KEY=VALUE,...")]
    pub variants: Vec<String>,
}

const EXAMPLES: &str = "\
Examples:
  agvtool replay data/sample-8.10.3.mcap
  agvtool replay run.mcap --set sonar.filter_alpha=0.3 --out frames.parquet
  agvtool replay run.mcap --variant a3:sonar.filter_alpha=0.3 --variant sound:bands.rule=sound --save ab.rrd
  agvtool replay run.mcap --spawn --realtime 2
  agvtool replay logs/*.mcap --out frames/     # one dataset, log=NAME partitions

Exit codes: 0 success, 1 error (unreadable log, I/O), 2 usage, 3 invalid
configuration, key or variant, 4 the replay (without overrides) differs
from the log's on-board state.";

/// The Rerun sink the flags ask for, if any.
fn rerun_sink(args: &ReplayArgs) -> Result<Option<agv_viz::RerunSink>> {
    let opts = agv_viz::RerunOptions { realtime: args.realtime, ..Default::default() };
    let output = if args.spawn {
        agv_viz::Output::Spawn
    } else if let Some(url) = &args.connect {
        agv_viz::Output::Connect((!url.is_empty()).then(|| url.clone()))
    } else if let Some(path) = &args.save {
        agv_viz::Output::Save(path.clone())
    } else {
        if args.realtime.is_some() {
            return Err(ArgError::RealtimeWithoutViewer.into());
        }
        return Ok(None);
    };
    Ok(Some(agv_viz::RerunSink::open(output, opts).context("Rerun viewer")?))
}

/// The overrides the flags ask for (--config, --patch, --set,
/// --calibration).
pub(crate) fn overrides_of(args: &ReplayArgs) -> Result<Overrides> {
    Ok(Overrides {
        config: args.config.as_deref().map(load::vehicle).transpose()?,
        set: match &args.patch {
            Some(p) => load::patch(p)?.into_iter().chain(args.set.iter().cloned()).collect(),
            None => args.set.clone(),
        },
        calibration: args.calibration.as_deref().map(load::calibration).transpose()?,
    })
}

/// The reporting window the flags ask for (--from, --to).
pub(crate) fn window_of(args: &ReplayArgs) -> Result<Window> {
    Ok(Window {
        from_ns: seconds_to_ns(args.from, "--from")?,
        to_ns: seconds_to_ns(args.to, "--to")?,
    })
}

fn seconds_to_ns(s: Option<f64>, flag: &'static str) -> Result<Option<u64>> {
    match s {
        None => Ok(None),
        Some(v) if v.is_finite() && v >= 0.0 => Ok(Some((v * 1e9).round() as u64)),
        Some(value) => Err(ArgError::NotSeconds { flag, value }.into()),
    }
}

/// Whether `--out` names a dataset directory rather than one table file.
pub(crate) fn is_dataset(out: &std::path::Path, logs: usize) -> bool {
    logs > 1 || out.as_os_str().to_string_lossy().ends_with('/') || out.is_dir()
}

pub fn run(args: ReplayArgs) -> Result<Outcome> {
    // One plain file path: read as given (a missing file is the reader's
    // I/O error, exit 1); directories, patterns and several paths expand.
    let logs = match args.logs.as_slice() {
        [one] if !one.is_dir() && !one.to_string_lossy().contains(['*', '?', '[']) => {
            vec![one.clone()]
        }
        many => {
            let patterns: Vec<String> = many.iter().map(|p| p.display().to_string()).collect();
            crate::cmd::validate::expand(&patterns)?
        }
    };
    let dataset = args.out.as_deref().is_some_and(|o| is_dataset(o, logs.len()));
    if logs.len() > 1 || dataset {
        return crate::cmd::replay_many::run(&args, &logs);
    }
    let log = &logs[0];
    let name = log.display().to_string();
    // Streamed: each run (baseline, variants) reads the log again, a
    // chunk at a time, so memory does not grow with the log.
    let open = || LogReader::default().open_path(log);
    let metadata = open()?.metadata().clone();
    let overrides = overrides_of(&args)?;
    let window = window_of(&args)?;
    let variants: Vec<Variant> =
        args.variants.iter().map(|t| Variant::parse(t)).collect::<Result<_, _>>()?;
    // Names checked against each other and the reserved `baseline`.
    let variants: Vec<Variant> = variant::with_baseline(variants)?.into_iter().skip(1).collect();
    let mut viewer = rerun_sink(&args)?;
    let mut table = match &args.out {
        Some(path) => Some(TableSink::streaming(
            Box::new(agv_table::FrameTableWriter::create(path)?),
            agv_replay::table::ROWS_PER_GROUP,
        )),
        None => None,
    };
    let ab = !variants.is_empty();
    if ab {
        if let Some(v) = viewer.as_mut() {
            v.hold_open(true);
        }
        if let Some(t) = table.as_mut() {
            t.variant = Some(variant::BASELINE.to_string());
        }
    }
    let gap_ends = import_gap_ends(&metadata);
    let mut gap_frames = GapFrames { ends_ns: gap_ends, frames: Default::default() };
    let runs = 1 + variants.len();
    let run_one = |overrides: &Overrides,
                   viewer: Option<&mut agv_viz::RerunSink>,
                   table: Option<&mut TableSink>,
                   gaps: Option<&mut GapFrames>,
                   label: String|
     -> Result<Summary> {
        let mut sinks: Vec<&mut dyn Sink> = Vec::new();
        if let Some(v) = viewer {
            sinks.push(v);
        }
        if let Some(t) = table {
            sinks.push(t);
        }
        if let Some(g) = gaps {
            sinks.push(g);
        }
        let stream = open()?;
        let expected = stream.expected_messages(agv_log::Topic::Encoders).unwrap_or(0);
        let bar = progress::bar(expected, &label);
        let summary = replay_stream(stream, overrides, window, &mut sinks, &mut |done, total| {
            bar.set_length(total as u64);
            bar.set_position(done as u64)
        });
        bar.finish_and_clear();
        Ok(summary?)
    };
    let label = |name: &str| if ab { format!("replaying {name}") } else { "replaying".into() };
    let summary = run_one(
        &overrides,
        viewer.as_mut(),
        table.as_mut(),
        Some(&mut gap_frames),
        label(variant::BASELINE),
    )?;
    for issue in &summary.read_issues {
        eprintln!("warning: {name}: {issue}");
    }
    let mut variant_summaries = Vec::new();
    for (i, v) in variants.iter().enumerate() {
        let with_variant = Overrides {
            set: overrides.set.iter().chain(&v.set).cloned().collect(),
            ..overrides.clone()
        };
        if let Some(sink) = viewer.as_mut() {
            sink.begin_variant(&v.name, i);
            sink.hold_open(i + 2 < runs);
        }
        if let Some(t) = table.as_mut() {
            t.variant = Some(v.name.clone());
        }
        let s = run_one(&with_variant, viewer.as_mut(), table.as_mut(), None, label(&v.name))
            .with_context(|| format!("variant {}", v.name))?;
        variant_summaries.push((v.name.clone(), s));
    }
    drop(viewer);
    if let (Some(path), Some(t)) = (&args.out, table) {
        let rows = t.finish()?;
        eprintln!("wrote {rows} rows to {}", path.display());
    }
    if let Some(path) = &args.save {
        eprintln!(
            "saved the Rerun recording to {} (view it: rerun {})",
            path.display(),
            path.display()
        );
    }

    // With overrides, also say how the outputs changed against the log's
    // own configuration.
    let baseline = if overrides.is_empty() {
        None
    } else {
        Some(replay_stream(open()?, &Overrides::default(), window, &mut [], &mut |_, _| {})?)
    };
    let no_state = overrides.is_empty() && matches!(summary.determinism, Determinism::NotChecked);
    print_summary(&summary, baseline.as_ref(), no_state);
    print_import_gaps(&metadata, &gap_frames);
    if ab {
        print_side_by_side(&summary, &variant_summaries);
    }
    if let Some(path) = &args.json {
        let variants: Vec<serde_json::Value> = variant_summaries
            .iter()
            .map(|(name, s)| serde_json::json!({ "name": name, "summary": s }))
            .collect();
        write_json(
            path,
            &serde_json::json!({ "summary": summary, "baseline": baseline, "variants": variants }),
        )?;
    }
    Ok(match summary.determinism {
        Determinism::Differs { .. } => Outcome::Differs,
        _ => Outcome::Ok,
    })
}

/// The import report of a log imported by `agvtool import` (its
/// `agvtool.import` metadata), if any.
fn import_report(
    metadata: &std::collections::BTreeMap<String, std::collections::BTreeMap<String, String>>,
) -> Option<agv_import::ImportReport> {
    metadata.get(agv_import::METADATA_IMPORT).and_then(agv_import::report_from_metadata)
}

/// Tick times that end the encoder gaps the import listed.
fn import_gap_ends(
    metadata: &std::collections::BTreeMap<String, std::collections::BTreeMap<String, String>>,
) -> std::collections::BTreeSet<u64> {
    import_report(metadata)
        .map(|r| r.encoders.gaps.first.iter().map(|g| g.after_ns + g.length_ns).collect())
        .unwrap_or_default()
}

/// A sink noting the index of the frames whose ticks end import gaps.
struct GapFrames {
    ends_ns: std::collections::BTreeSet<u64>,
    frames: std::collections::BTreeMap<u64, usize>,
}

impl Sink for GapFrames {
    fn begin(&mut self, _: &agv_replay::Scene<'_>) -> Result<(), agv_replay::SinkError> {
        Ok(())
    }

    fn end(&mut self, _: &Summary) -> Result<(), agv_replay::SinkError> {
        Ok(())
    }

    fn frame(&mut self, f: &agv_replay::FrameRecord<'_>) -> Result<(), agv_replay::SinkError> {
        if self.ends_ns.contains(&f.frame.stamp_ns) {
            self.frames.insert(f.frame.stamp_ns, f.index);
        }
        Ok(())
    }
}

/// The encoder gaps `agvtool import` found, each with the frame that
/// spans it: that frame's odometry covers the lost ticks in one step.
fn print_import_gaps(
    metadata: &std::collections::BTreeMap<String, std::collections::BTreeMap<String, String>>,
    found: &GapFrames,
) {
    let Some(report) = import_report(metadata) else {
        return;
    };
    let gaps = &report.encoders.gaps;
    if gaps.count == 0 {
        return;
    }
    println!(
        "  import: {} encoder gap(s), {} ticks lost (frames spanning them below)",
        gaps.count, gaps.ticks_lost
    );
    for g in &gaps.first {
        let end_ns = g.after_ns + g.length_ns;
        let frame = found.frames.get(&end_ns);
        println!(
            "    frame {} at {:.3} s spans {:.3} s ({} ticks lost)",
            frame.map_or("?".to_string(), |i| i.to_string()),
            end_ns as f64 * 1e-9,
            g.length_ns as f64 * 1e-9,
            g.ticks_lost
        );
    }
    if gaps.count > gaps.first.len() as u64 {
        println!("    … and {} more", gaps.count - gaps.first.len() as u64);
    }
}

/// The baseline and each variant of an A/B replay, one column each.
fn print_side_by_side(baseline: &Summary, variants: &[(String, Summary)]) {
    let runs: Vec<(&str, &Summary)> = std::iter::once((variant::BASELINE, baseline))
        .chain(variants.iter().map(|(n, s)| (n.as_str(), s)))
        .collect();
    let width = runs.iter().map(|(n, _)| n.len()).max().unwrap_or(0).max(12);
    let row = |label: &str, cell: &dyn Fn(&Summary) -> String| {
        let cells: Vec<String> = runs.iter().map(|(_, s)| format!("{:>width$}", cell(s))).collect();
        println!("  {label:<28}{}", cells.join("  "));
    };
    println!("A/B ({} runs on the log's frames):", runs.len());
    let names: Vec<String> = runs.iter().map(|(n, _)| format!("{n:>width$}")).collect();
    println!("  {:<28}{}", "", names.join("  "));
    row("final status", &|s| format!("{:?}", s.final_status));
    row("corrections h / h+l / full", &|s| {
        let c = &s.corrections;
        format!("{} / {} / {}", c.heading, c.heading_and_lateral, c.full)
    });
    row("refused", &|s| s.corrections.refused.to_string());
    row("notches accepted / identified", &|s| {
        format!("{} / {}", s.notches.accepted, s.notches.identified)
    });
    row("lost events / aborts", &|s| format!("{} / {}", s.lost_events, s.aborts));
    row("final estimate − goal [mm]", &|s| {
        format!("{:.1}", 1e3 * s.estimate_minus_goal.distance_m())
    });
    row("final estimate − truth [mm]", &|s| {
        s.estimate_minus_truth.map_or("-".into(), |e| format!("{:.1}", 1e3 * e.distance_m()))
    });
}

/// `no_state`: the log holds no on-board state (an imported rig log).
pub(crate) fn print_summary(s: &Summary, baseline: Option<&Summary>, no_state: bool) {
    println!(
        "{}: {} frames, {:.1} s, final status {:?}",
        s.source, s.frames, s.duration_s, s.final_status
    );
    let c = &s.corrections;
    let reasons: Vec<String> =
        c.refused_by.nonzero().iter().map(|(name, n)| format!("{n} {name}")).collect();
    let reasons =
        if reasons.is_empty() { String::new() } else { format!(" ({})", reasons.join(", ")) };
    println!(
        "  corrections: {} heading, {} heading+lateral, {} full (notch); {} refused{reasons}",
        c.heading, c.heading_and_lateral, c.full, c.refused
    );
    let n = &s.notches;
    println!(
        "  notches: {} accepted, {} rejected by the detector; {} identified, {} spurious, {} ambiguous",
        n.accepted, n.rejected, n.identified, n.spurious, n.ambiguous
    );
    println!("  lost events: {}, aborts: {}", s.lost_events, s.aborts);
    let e = &s.estimate_minus_goal;
    println!(
        "  final estimate ({:.4}, {:.4}, {:.2}°) minus goal: dx {:+.4} m, dy {:+.4} m, dθ {:+.3}°",
        s.final_estimate.x_m,
        s.final_estimate.y_m,
        s.final_estimate.heading_rad.to_degrees(),
        e.dx_m,
        e.dy_m,
        e.dheading_rad.to_degrees()
    );
    if let (Some(t), Some(et)) = (s.final_truth, s.estimate_minus_truth) {
        println!(
            "  truth ({:.4}, {:.4}, {:.2}°); estimate minus truth: dx {:+.4} m, dy {:+.4} m, dθ {:+.3}°",
            t.x_m,
            t.y_m,
            t.heading_rad.to_degrees(),
            et.dx_m,
            et.dy_m,
            et.dheading_rad.to_degrees()
        );
    }
    match &s.determinism {
        Determinism::NotChecked if no_state => println!(
            "  determinism: not checked: no on-board state in the log (/agv/state; e.g. a log imported from a rig)"
        ),
        Determinism::NotChecked => println!("  determinism: not checked (overrides given)"),
        Determinism::Identical { frames_compared } => {
            println!(
                "  determinism: identical to the log's on-board state ({frames_compared} frames)"
            )
        }
        Determinism::Differs { frames_compared, first } => println!(
            "  determinism: DIFFERS from the log (first of {frames_compared} compared frames): frame {} at {:.3} s, field `{}`: logged {} replayed {}",
            first.frame,
            first.stamp_ns as f64 * 1e-9,
            first.field,
            first.logged,
            first.replayed
        ),
    }
    if let Some(b) = baseline {
        let d = |a: usize, b: usize| a as i64 - b as i64;
        let cs = &s.corrections;
        let cb = &b.corrections;
        println!(
            "  against the log's configuration: corrections {:+} heading, {:+} heading+lateral, {:+} full; notches {:+} accepted, {:+} identified; final estimate moved by {:.4} m",
            d(cs.heading, cb.heading),
            d(cs.heading_and_lateral, cb.heading_and_lateral),
            d(cs.full, cb.full),
            d(s.notches.accepted, b.notches.accepted),
            d(s.notches.identified, b.notches.identified),
            agv_replay::PoseError::between(s.final_estimate, b.final_estimate).distance_m()
        );
    }
    if let Some(a) = s.final_adaptation {
        println!(
            "  odometric calibration on line: E_d {:.5} ± {:.5}, E_b {:.5} ± {:.5} after {} updates",
            a.diameter_ratio,
            a.diameter_ratio_sigma,
            a.wheelbase_scale,
            a.wheelbase_scale_sigma,
            a.fixes
        );
    }
    for w in &s.read_issues {
        println!("  log issue: {w}");
    }
}
