//! `agvtool replay LOGS... --out DIR/`: many logs on all cores, into one
//! Parquet dataset partitioned by log (hive layout,
//! `DIR/log=NAME/frames.parquet`), which polars, DuckDB and Spark read as
//! one table with a `log` column.
//!
//! Invariants: each log is streamed (memory per worker: the reader's
//! window and one row group); the dataset appears atomically, and only if
//! every log replayed (a failing log is named, the others still run, and
//! nothing is written); summaries print in the order the logs were given,
//! whatever order the workers finish in.

use std::path::{Path, PathBuf};

use agv_log::LogReader;
use agv_replay::table::{ROWS_PER_GROUP, TableSink};
use agv_replay::{Determinism, Sink, Summary, replay_stream};
use anyhow::{Context, Result, bail};
use rayon::prelude::*;

use crate::cmd::replay::{ReplayArgs, is_dataset, overrides_of, print_summary, window_of};
use crate::exit::Outcome;
use crate::io::write_json;
use crate::progress;

/// Why a multi-log replay cannot start.
#[derive(Debug, thiserror::Error)]
pub enum ManyError {
    #[error("{flag} takes one log; {logs} given (replay them one at a time)")]
    SingleLogOnly { flag: &'static str, logs: usize },
    #[error(
        "--out {path}: with several logs, --out names a directory (a dataset, log=NAME partitions)"
    )]
    NotADirectory { path: PathBuf },
    #[error("{a} and {b} would both be the partition log={name}: rename one")]
    SameName { a: PathBuf, b: PathBuf, name: String },
    #[error("{path}: the file name cannot be a partition value (it contains `=` or `/`)")]
    BadName { path: PathBuf },
    #[error(
        "{path}: exists and holds {entry}, which is not part of a dataset this command writes; choose an empty or new directory (it is replaced as a whole)"
    )]
    NotADataset { path: PathBuf, entry: String },
}

/// The partition values of `logs` (their file stems), checked unique.
pub(crate) fn partitions(logs: &[PathBuf]) -> Result<Vec<String>, ManyError> {
    let mut names: Vec<String> = Vec::new();
    for log in logs {
        let name = partition_name(log)?;
        if let Some(j) = names.iter().position(|n| *n == name) {
            return Err(ManyError::SameName { a: logs[j].clone(), b: log.clone(), name });
        }
        names.push(name);
    }
    Ok(names)
}

/// A dataset directory is replaced as a whole; refuse to replace one that
/// holds anything but entries `allowed` accepts (a previous dataset).
pub(crate) fn check_replaceable(
    dir: &Path,
    allowed: impl Fn(&str) -> bool,
) -> Result<(), ManyError> {
    let Ok(entries) = std::fs::read_dir(dir) else { return Ok(()) };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if !allowed(&name) {
            return Err(ManyError::NotADataset { path: dir.to_path_buf(), entry: name });
        }
    }
    Ok(())
}

/// The partition value of a log: its file stem.
fn partition_name(log: &Path) -> Result<String, ManyError> {
    let name = log.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    if name.is_empty() || name.contains(['=', '/']) {
        return Err(ManyError::BadName { path: log.to_path_buf() });
    }
    Ok(name)
}

pub fn run(args: &ReplayArgs, logs: &[PathBuf]) -> Result<Outcome> {
    for (flag, given) in [
        ("--variant", !args.variants.is_empty()),
        ("--save", args.save.is_some()),
        ("--connect", args.connect.is_some()),
        ("--spawn", args.spawn),
        ("--realtime", args.realtime.is_some()),
    ] {
        if given && logs.len() > 1 {
            bail!(ManyError::SingleLogOnly { flag, logs: logs.len() });
        }
    }
    if let Some(out) = &args.out
        && !is_dataset(out, 1)
        && out.extension().is_some()
    {
        bail!(ManyError::NotADirectory { path: out.clone() });
    }
    let names: Vec<(String, &PathBuf)> = partitions(logs)?.into_iter().zip(logs).collect();
    let overrides = overrides_of(args)?;
    let window = window_of(args)?;
    let dataset = match &args.out {
        Some(dir) => {
            check_replaceable(dir, |e| e.starts_with("log="))?;
            if let Some(parent) = dir.parent().filter(|p| !p.as_os_str().is_empty()) {
                std::fs::create_dir_all(parent)
                    .with_context(|| format!("cannot create {}", parent.display()))?;
            }
            Some(agv_fs::AtomicDir::create(dir.as_path())?)
        }
        None => None,
    };
    let bar = progress::bar(logs.len() as u64, "replaying");
    let results: Vec<Result<(Summary, usize)>> = names
        .par_iter()
        .map(|(name, log)| {
            let result = (|| -> Result<(Summary, usize)> {
                let mut table = match &dataset {
                    Some(d) => {
                        let part = d.path().join(format!("log={name}"));
                        std::fs::create_dir_all(&part)
                            .with_context(|| format!("cannot create {}", part.display()))?;
                        let writer =
                            agv_table::FrameTableWriter::create(&part.join("frames.parquet"))?;
                        Some(TableSink::streaming(Box::new(writer), ROWS_PER_GROUP))
                    }
                    None => None,
                };
                let mut sinks: Vec<&mut dyn Sink> = Vec::new();
                if let Some(t) = table.as_mut() {
                    sinks.push(t);
                }
                let stream = LogReader::default().open_path(log)?;
                let summary =
                    replay_stream(stream, &overrides, window, &mut sinks, &mut |_, _| {})?;
                let rows = match table {
                    Some(t) => t.finish()?,
                    None => 0,
                };
                Ok((summary, rows))
            })();
            bar.inc(1);
            result.with_context(|| log.display().to_string())
        })
        .collect();
    bar.finish_and_clear();
    let mut failed = Vec::new();
    let mut summaries = Vec::new();
    let mut rows = 0usize;
    for ((name, log), result) in names.iter().zip(results) {
        match result {
            Ok((summary, n)) => {
                rows += n;
                summaries.push((name.clone(), (*log).clone(), summary));
            }
            Err(e) => {
                eprintln!("error: {e:#}");
                failed.push((*log).clone());
            }
        }
    }
    if !failed.is_empty() {
        bail!(
            "{} of {} logs did not replay ({}); nothing written",
            failed.len(),
            logs.len(),
            failed.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", ")
        );
    }
    for (_, _, summary) in &summaries {
        let no_state =
            overrides.is_empty() && matches!(summary.determinism, Determinism::NotChecked);
        print_summary(summary, None, no_state);
    }
    if let (Some(d), Some(dir)) = (dataset, &args.out) {
        d.commit()?;
        eprintln!(
            "wrote {rows} rows in {} partitions to {} (hive layout: log=NAME/frames.parquet)",
            summaries.len(),
            dir.display()
        );
    }
    if let Some(path) = &args.json {
        let logs: Vec<serde_json::Value> = summaries
            .iter()
            .map(|(name, log, s)| {
                serde_json::json!({ "log": log.display().to_string(), "partition": name, "summary": s })
            })
            .collect();
        write_json(path, &serde_json::json!({ "logs": logs }))?;
    }
    let differs =
        summaries.iter().any(|(_, _, s)| matches!(s.determinism, Determinism::Differs { .. }));
    Ok(if differs { Outcome::Differs } else { Outcome::Ok })
}
