//! The mutation harness over a raw-import sample (issue 13): seeded damage
//! ([`agv_log::mutation::mutate`]: truncation, bit flips, inserted and
//! deleted spans, forged lengths) to one file of a raw directory at a
//! time, imported strict and `--lenient`. Every case must end in a log
//! written or a typed refusal that leaves no output — never a panic. Run
//! at about 10² cases by the crate's tests and at scale by `agvtool bench
//! mutate --raw DIR`.
//!
//! Invariant (tested): a case is a pure function of the sample and its
//! seed.

use std::path::{Path, PathBuf};

use crate::reader::{ImportOptions, import};

/// The files of a raw directory that the harness damages, in turn.
pub const VICTIMS: [&str; 6] =
    ["encoders.csv", "sonar.csv", "queue.txt", "vehicle.toml", "boards.toml", "run.toml"];

/// Counts of a harness run.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RawTally {
    pub cases: u64,
    /// Imports that wrote a log.
    pub imported: u64,
    /// Imports refused with a typed error and no output.
    pub refused: u64,
    /// Cases that broke the invariant (a panic, a refusal that wrote, or
    /// a success that did not): seed, mode and what happened.
    pub failures: Vec<String>,
}

/// Why the harness itself could not run (the sample or the work area).
#[derive(Debug, thiserror::Error)]
#[error("{path}: {source}")]
pub struct HarnessError {
    pub path: PathBuf,
    #[source]
    pub source: std::io::Error,
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> HarnessError + '_ {
    move |source| HarnessError { path: path.to_path_buf(), source }
}

/// Run cases `seeds` over the raw directory `sample`, in `work` (a
/// scratch directory; each case's copy is removed after it).
pub fn run(
    sample: &Path,
    work: &Path,
    seeds: std::ops::Range<u64>,
) -> Result<RawTally, HarnessError> {
    let mut tally = RawTally::default();
    let mut files: Vec<(std::ffi::OsString, Vec<u8>)> = Vec::new();
    for entry in std::fs::read_dir(sample).map_err(io(sample))? {
        let entry = entry.map_err(io(sample))?;
        if entry.file_type().map_err(io(sample))?.is_file() {
            files.push((entry.file_name(), std::fs::read(entry.path()).map_err(io(sample))?));
        }
    }
    files.sort();
    for seed in seeds {
        let dir = work.join(format!("case{seed}"));
        std::fs::create_dir_all(&dir).map_err(io(&dir))?;
        let victim = VICTIMS[(seed % VICTIMS.len() as u64) as usize];
        for (name, bytes) in &files {
            let bytes = if name == victim {
                agv_log::mutation::mutate(bytes, seed).1
            } else {
                bytes.clone()
            };
            std::fs::write(dir.join(name), bytes).map_err(io(&dir))?;
        }
        for lenient in [false, true] {
            let out = dir.join(format!("run-{lenient}.mcap"));
            let options = ImportOptions { lenient, ..ImportOptions::default() };
            let result = std::panic::catch_unwind(|| import(&dir, &out, &options));
            tally.cases += 1;
            let failure = match result {
                Ok(Ok(_)) if out.exists() => {
                    tally.imported += 1;
                    None
                }
                Ok(Ok(_)) => Some("imported but wrote no log".to_string()),
                Ok(Err(e)) if !out.exists() && !e.to_string().is_empty() => {
                    tally.refused += 1;
                    None
                }
                Ok(Err(e)) => Some(format!("refused ({e}) but left output")),
                Err(_) => Some("panicked".to_string()),
            };
            if let Some(what) = failure
                && tally.failures.len() < 10
            {
                tally.failures.push(format!("seed {seed} ({victim}, lenient {lenient}): {what}"));
            }
        }
        std::fs::remove_dir_all(&dir).map_err(io(&dir))?;
    }
    Ok(tally)
}
