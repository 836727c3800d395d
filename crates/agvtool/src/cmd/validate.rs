//! `agvtool validate`: replay logs that carry ground truth through the
//! core with their own configuration and with variants, and score what
//! the core claimed — notch detections, position fixes, confidence
//! intervals, error bands — against the truth (`agv_validate`).

use std::path::{Path, PathBuf};

use agv_log::LogReader;
use agv_replay::LogInput;
use agv_validate::metrics::Scoring;
use agv_validate::tables::{EventTable, band_table, fix_table, passage_table};
use agv_validate::{Observations, Report, Variant, gate, observe, variant};
use anyhow::{Context, Result, bail};
use clap::Args;
use rayon::prelude::*;

use crate::exit::{ArgError, Outcome};
use crate::io::{read_text, write_json};
use crate::progress;

const EXAMPLES: &str = "\
Examples:
  agvtool simulate data/scenarios/section-8.10.3-complex.toml --seeds 1..20 -o runs/
  agvtool validate runs/
  agvtool validate runs/ --variant printed:correction.interval_sigma=residual --json report.json
  agvtool validate 'runs/*.mcap' --gate data/validation/gate.toml
  agvtool validate runs/ --json now.json --baseline last-week.json
  agvtool validate runs/ --events events/   (passages/, fixes/, bands/: log=NAME partitions)
  agvtool validate runs/ --report report/   (report.md with PNG plots)
  agvtool validate runs/ --sweep sonar.notch_threshold_scale=0.5,0.75,1,1.5,2 --report pr/
  agvtool validate runs/ --without-truth --gate data/validation/gate.toml   (as a rig's logs)

Exit codes: 0 all gates pass, 1 unreadable input, 2 usage, 3 invalid input
(a variant key that does not exist, a bad gate or baseline file), 5 a gate
failed or a metric regressed against --baseline.";

#[derive(Debug, Args)]
#[command(after_help = EXAMPLES)]
pub struct ValidateArgs {
    /// Logs: MCAP files, directories (every *.mcap inside, sorted) or
    /// glob patterns.
    #[arg(required = true, value_name = "LOGS")]
    pub logs: Vec<String>,
    /// Also replay every log with this variant: NAME:KEY=VALUE[,KEY=VALUE...]
    /// (the keys of `replay --set`), or NAME:@FILE.toml for a
    /// vehicle-configuration patch (e.g. from `agvtool tune`). The logs'
    /// own configuration is the variant `baseline`.
    #[arg(long = "variant", value_name = "NAME:KEY=VALUE,...")]
    pub variants: Vec<String>,
    /// Sweep one key over values, one variant per value (named KEY=VALUE),
    /// e.g. `sonar.notch_threshold_scale=0.5,0.75,1,1.5,2` for a
    /// precision–recall curve of the notch detector (in --report).
    #[arg(long, value_name = "KEY=V1,V2,...")]
    pub sweep: Vec<String>,
    /// A detection within this many metres of a true notch centre matches it.
    #[arg(long, value_name = "METRES", default_value_t = 0.02)]
    pub tolerance: f64,
    /// Write the full report (aggregates, per-log metrics, comparisons,
    /// gates) as JSON to FILE (`-` for stdout).
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
    /// Gates on aggregate metrics (TOML, e.g. `[baseline]
    /// "notch.recall.rate" = ">= 0.95"`), judged on each scenario's logs
    /// alone (the scenario a log records in `/sim/rig`); exit 5 when one
    /// fails, naming the gate and the scenario.
    #[arg(long, value_name = "FILE.toml")]
    pub gate: Option<PathBuf>,
    /// A previous `--json` report: exit 5 when a headline metric of a
    /// variant in both got worse (rates by more than 0.01, errors by more
    /// than 10 %), naming it.
    #[arg(long, value_name = "PREVIOUS.json")]
    pub baseline: Option<PathBuf>,
    /// Write per-event tables to DIR: passages (one row per true notch
    /// passage and its match), fixes (one per correction) and bands (one
    /// per frame), as Parquet (or CSV with --csv), each a dataset
    /// partitioned by log (hive layout: DIR/passages/log=NAME/passages.parquet,
    /// one table to polars, DuckDB or Spark). DIR is replaced as a whole.
    #[arg(long, value_name = "DIR")]
    pub events: Option<PathBuf>,
    /// Judge the logs as a rig's own logs: ignore their ground truth
    /// (`/sim/truth`, `/sim/echoes`, `/sim/notch_passages`, `/sim/rig`),
    /// so that only the truth-free checks score (what the gate can say of a
    /// rig that records none).
    #[arg(long)]
    pub without_truth: bool,
    /// Write the event tables as CSV instead of Parquet.
    #[arg(long, requires = "events")]
    pub csv: bool,
    /// Write a Markdown report with PNG plots (coverage against nominal,
    /// notch error histograms, bands and truth against time) to DIR.
    #[arg(long, value_name = "DIR")]
    pub report: Option<PathBuf>,
}

/// The log files named by the arguments, in order, without repeats.
pub(crate) fn expand(patterns: &[String]) -> Result<Vec<PathBuf>> {
    let mut out: Vec<PathBuf> = Vec::new();
    for p in patterns {
        let path = Path::new(p);
        let found: Vec<PathBuf> = if path.is_dir() {
            let mut v: Vec<PathBuf> = std::fs::read_dir(path)
                .with_context(|| format!("{p}: cannot list the directory"))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|f| f.extension().is_some_and(|x| x.eq_ignore_ascii_case("mcap")))
                .collect();
            v.sort();
            if v.is_empty() {
                bail!(ArgError::NoLogs { pattern: p.clone() });
            }
            v
        } else if p.contains(['*', '?', '[']) {
            let mut v: Vec<PathBuf> = glob::glob(p)
                .map_err(|e| ArgError::BadPattern { pattern: p.clone(), detail: e.to_string() })?
                .filter_map(|r| r.ok())
                .collect();
            v.sort();
            if v.is_empty() {
                bail!(ArgError::NoLogs { pattern: p.clone() });
            }
            v
        } else {
            if !path.exists() {
                bail!(ArgError::NoLogs { pattern: p.clone() });
            }
            vec![path.to_path_buf()]
        };
        for f in found {
            if !out.contains(&f) {
                out.push(f);
            }
        }
    }
    Ok(out)
}

/// A log decoded whole, streamed from the file (its records are never all
/// held).
pub(crate) fn load(path: &Path) -> Result<LogInput> {
    let stream = LogReader::default().open_path(path)?;
    Ok(LogInput::from_stream(&path.display().to_string(), stream)?)
}

/// Every log of `files`, read in parallel with a progress bar; the first
/// that cannot be read stops the run, named.
pub(crate) fn load_all(files: &[PathBuf]) -> Result<Vec<LogInput>> {
    let bar = progress::bar(files.len() as u64, "reading");
    let inputs = files
        .par_iter()
        .map(|f| {
            let r = load(f).with_context(|| format!("reading {}", f.display()));
            bar.inc(1);
            r
        })
        .collect::<Result<_>>()?;
    bar.finish_and_clear();
    Ok(inputs)
}

/// The event tables as datasets partitioned by log (hive layout):
/// `DIR/{passages,fixes,bands}/log=NAME/KIND.parquet`, each a table of
/// every variant (column `variant`) over that log; the partition supplies
/// the `log` column. The directory is replaced as a whole, atomically.
fn write_events(
    dir: &Path,
    files: &[PathBuf],
    variants: &[Variant],
    by_variant: &[Vec<Observations>],
    scoring: &Scoring,
    csv: bool,
) -> Result<()> {
    const KINDS: [&str; 3] = ["passages", "fixes", "bands"];
    crate::cmd::replay_many::check_replaceable(dir, |e| KINDS.contains(&e))?;
    if let Some(parent) = dir.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent)
            .with_context(|| format!("creating {}", parent.display()))?;
    }
    let names = crate::cmd::replay_many::partitions(files)?;
    let dataset = agv_fs::AtomicDir::create(dir)?;
    let ext = if csv { "csv" } else { "parquet" };
    for (l, name) in names.iter().enumerate() {
        let runs: Vec<(&str, &Observations)> = variants
            .iter()
            .zip(by_variant)
            .filter_map(|(v, logs)| logs.get(l).map(|o| (v.name.as_str(), o)))
            .collect();
        let tables = [passage_table(&runs, scoring), fix_table(&runs), band_table(&runs)];
        for (kind, mut table) in KINDS.iter().zip(tables) {
            table.columns.retain(|c| c.name != "log");
            let part = dataset.path().join(kind).join(format!("log={name}"));
            std::fs::create_dir_all(&part)
                .with_context(|| format!("creating {}", part.display()))?;
            write_table(&table, &part.join(format!("{kind}.{ext}")))?;
        }
    }
    dataset.commit()?;
    Ok(())
}

fn write_table(table: &EventTable, path: &Path) -> Result<()> {
    agv_table::write_columns(&table.columns, table.rows, path)
        .with_context(|| format!("writing {}", path.display()))
}

pub fn run(args: ValidateArgs) -> Result<Outcome> {
    if !(args.tolerance.is_finite() && args.tolerance > 0.0) {
        bail!(ArgError::Tolerance(args.tolerance));
    }
    let scoring = Scoring { tolerance_m: args.tolerance };
    let mut given: Vec<Variant> = Vec::new();
    for v in &args.variants {
        // NAME:@FILE: the patch's keys, as the assignments of a variant.
        let text = match v.split_once(":@") {
            Some((name, file)) => {
                format!("{name}:{}", crate::load::patch(Path::new(file))?.join(","))
            }
            None => v.clone(),
        };
        given.push(Variant::parse(&text)?);
    }
    let mut sweeps = Vec::new();
    for s in &args.sweep {
        let sweep = variant::Sweep::parse(s)?;
        given.extend(sweep.variants());
        sweeps.push(sweep);
    }
    let variants = variant::with_baseline(given)?;
    let files = expand(&args.logs)?;
    // Load every log first: a bad one stops the run before any scoring.
    let mut inputs = load_all(&files)?;
    if args.without_truth {
        for input in &mut inputs {
            input.truth.clear();
            input.echo_truth.clear();
            input.passages.clear();
            input.rig = None;
        }
    }
    for input in &inputs {
        for v in &variants {
            v.check(&input.config).with_context(|| input.source.clone())?;
        }
    }
    let names: Vec<String> = variants.iter().map(|v| v.name.clone()).collect();
    let gates = match &args.gate {
        Some(path) => {
            let text = read_text(path)?;
            gate::parse(&path.display().to_string(), &text, &names)?
        }
        None => Vec::new(),
    };

    let previous: Option<Report> =
        match &args.baseline {
            Some(path) => {
                let text = read_text(path)?;
                Some(serde_json::from_str(&text).map_err(|e| ArgError::BadBaseline {
                    path: path.clone(),
                    detail: e.to_string(),
                })?)
            }
            None => None,
        };
    let jobs: Vec<(usize, usize)> =
        (0..variants.len()).flat_map(|v| (0..inputs.len()).map(move |l| (v, l))).collect();
    let bar = progress::bar(jobs.len() as u64, "validating");
    let observed: Vec<Observations> = jobs
        .par_iter()
        .map(|&(v, l)| {
            let r = observe(&inputs[l], &variants[v])
                .with_context(|| format!("{} with variant {}", inputs[l].source, variants[v].name));
            bar.inc(1);
            r
        })
        .collect::<Result<_>>()?;
    bar.finish_and_clear();
    let mut by_variant: Vec<Vec<Observations>> =
        observed.chunks(inputs.len().max(1)).map(|c| c.to_vec()).collect();
    agv_validate::collect::share_eligibility(&mut by_variant);

    let mut report = Report::build(scoring, &variants, &by_variant);
    report.sweeps = sweeps;
    report.gates = gate::evaluate(&gates, &report.scenarios(), |v, s| report.scenario_json(v, s));
    if let Some(path) = &previous {
        report.regressions = agv_validate::compare::regressions(
            &path.headlines(),
            &report.headlines(),
            agv_validate::compare::RegressionTolerance::default(),
        );
    }
    print!("{}", report.summary_text());

    if let Some(path) = &args.json {
        write_json(path, &report)?;
    }
    if let Some(dir) = &args.events {
        write_events(dir, &files, &variants, &by_variant, &scoring, args.csv)?;
    }
    if let Some(dir) = &args.report {
        crate::cmd::validate_report::write(dir, &report, &by_variant)
            .with_context(|| format!("writing the report to {}", dir.display()))?;
    }
    let failed: Vec<String> = report
        .gates
        .iter()
        .filter(|g| !g.passed)
        .map(|g| {
            format!(
                "[{}] {}: {} {} (is {})",
                g.gate.variant, g.scenario, g.gate.metric, g.gate.condition, g.value
            )
        })
        .chain(report.regressions.iter().map(|r| r.to_string()))
        .collect();
    if failed.is_empty() {
        Ok(Outcome::Ok)
    } else {
        eprintln!(
            "error: {} gate(s) failed or metric(s) regressed: {}",
            failed.len(),
            failed.join("; ")
        );
        Ok(Outcome::GateFailed)
    }
}
