//! Loading the project's files for the CLI: each error names the file.
//! Parsing and validation live in the libraries; this adds the file I/O.

use std::path::{Path, PathBuf};

use agv_types::calibration::{
    Calibration, MEAN_FILE, SHIPPED_THRESHOLD_CSV, STD_FILE, THRESHOLD_FILE,
};
use agv_types::{BoardMap, VehicleConfig};
use anyhow::{Context, Result};

use crate::io::read_text;

/// A vehicle configuration file, validated.
pub fn vehicle(path: &Path) -> Result<VehicleConfig> {
    let text = read_text(path)?;
    Ok(VehicleConfig::from_toml_str(&text, &path.display().to_string())?)
}

/// A vehicle-configuration *patch* (e.g. `agvtool tune -o tuned.toml`):
/// a TOML document with some keys of the vehicle configuration, as the
/// dotted `KEY=VALUE` assignments of `replay --set` (its leaves, in
/// order). They are checked against the default configuration here, so a
/// bad key fails naming the file; applied, they go through the same
/// `--set` path (`agv_replay::overrides::apply_set`).
pub fn patch(path: &Path) -> Result<Vec<String>> {
    let name = path.display().to_string();
    let text = read_text(path)?;
    let table: toml::Table = agv_types::config::parse_toml(&text, &name)?;
    fn leaves(prefix: &str, table: &toml::Table, out: &mut Vec<String>) {
        for (key, value) in table {
            let key = if prefix.is_empty() { key.clone() } else { format!("{prefix}.{key}") };
            match value {
                toml::Value::Table(t) => leaves(&key, t, out),
                v => out.push(format!("{key}={v}")),
            }
        }
    }
    let mut sets = Vec::new();
    leaves("", &table, &mut sets);
    agv_replay::overrides::apply_set(&VehicleConfig::default(), &sets)
        .with_context(|| format!("{name}: not a vehicle-configuration patch"))?;
    Ok(sets)
}

/// A board map file, validated.
pub fn boards(path: &Path) -> Result<BoardMap> {
    let text = read_text(path)?;
    Ok(BoardMap::from_toml_str(&text, &path.display().to_string())?)
}

/// A calibration directory: `mean_range_cm.csv`, `std_range_cm.csv` and
/// `gradient_threshold.csv` (the shipped threshold table when absent).
pub fn calibration(dir: &Path) -> Result<Calibration> {
    let file = |name: &str| -> PathBuf { dir.join(name) };
    let mean = read_text(&file(MEAN_FILE))?;
    let std = read_text(&file(STD_FILE))?;
    let thresholds_path = file(THRESHOLD_FILE);
    let thresholds = if thresholds_path.exists() {
        read_text(&thresholds_path)?
    } else {
        SHIPPED_THRESHOLD_CSV.to_string()
    };
    let name = dir.display().to_string();
    Calibration::from_texts(&name, &mean, &std, &thresholds)
        .with_context(|| format!("calibration directory {}", dir.display()))
}

/// The calibration to use: a directory, or the shipped default.
pub fn calibration_or_shipped(dir: Option<&Path>) -> Result<Calibration> {
    match dir {
        Some(d) => calibration(d),
        None => Calibration::shipped().context("shipped calibration"),
    }
}

/// Resolve a path named inside a file relative to that file's directory.
pub fn relative_to(file: &Path, named: &str) -> PathBuf {
    let named = Path::new(named);
    if named.is_absolute() {
        return named.to_path_buf();
    }
    file.parent().map_or_else(|| named.to_path_buf(), |d| d.join(named))
}
