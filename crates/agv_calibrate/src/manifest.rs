//! The run manifest of rig characterisation logs: which log was taken at
//! which true distance and incidence angle (thesis §4.6.2, §4.6.3: "a
//! transducer set placed at specific and carefully measured ranges and
//! orientations relative to a correction board"). Rig logs carry no
//! truth, so the set-point has to come from here.
//!
//! ```toml
//! # optional: the date of the tests, used in the provenance
//! date = "1989-03-01"
//!
//! [[run]]
//! log = "static/d60_a20.mcap"   # relative to this manifest's directory
//! distance_cm = 60.0            # true perpendicular distance to the board
//! angle_deg = 20.0              # incidence angle (sensor axis vs board normal)
//! # optional: the sensors at this set-point (default: every corner
//! # sensor that returned echoes)
//! sensors = ["front_right"]
//! ```
//!
//! Invariants of a loaded manifest: every log path is non-empty,
//! distances lie in (0, 500] cm, angles in [0, 90) degrees, no (log,
//! sensor) pair is listed twice, the date is `YYYY-MM-DD`. Every problem
//! is reported with the file and line.

use std::collections::BTreeSet;
use std::fmt;
use std::path::{Path, PathBuf};

use agv_types::SensorId;
use serde::Deserialize;
use toml::Spanned;

/// One set-point: a log, the true distance and angle, and its sensors.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSpec {
    /// The log, resolved against the manifest's directory.
    pub log: PathBuf,
    pub distance_m: f64,
    pub incidence_rad: f64,
    /// Empty: every corner sensor with echoes.
    pub sensors: Vec<SensorId>,
    /// 1-based line of the `[[run]]` entry's `log` key.
    pub line: usize,
}

/// A loaded manifest.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RunManifest {
    pub date: Option<String>,
    pub runs: Vec<RunSpec>,
}

/// One problem in a manifest.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ManifestIssue {
    pub line: Option<usize>,
    pub key: String,
    pub problem: String,
}

impl fmt::Display for ManifestIssue {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.line {
            Some(l) => write!(f, "line {l}: {}: {}", self.key, self.problem),
            None => write!(f, "{}: {}", self.key, self.problem),
        }
    }
}

/// A manifest that could not be loaded; lists every problem.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{file}: invalid run manifest:{}", .issues.iter().map(|i| format!("\n  {i}")).collect::<String>())]
pub struct ManifestError {
    pub file: String,
    pub issues: Vec<ManifestIssue>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Raw {
    date: Option<Spanned<String>>,
    #[serde(default)]
    run: Vec<RawRun>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRun {
    log: Spanned<String>,
    distance_cm: Spanned<f64>,
    angle_deg: Spanned<f64>,
    #[serde(default)]
    sensors: Option<Spanned<Vec<String>>>,
}

fn line_of(text: &str, offset: usize) -> usize {
    text.get(..offset).map_or(1, |t| t.matches('\n').count() + 1)
}

fn valid_date(s: &str) -> bool {
    let b = s.as_bytes();
    b.len() == 10
        && b.iter()
            .enumerate()
            .all(|(i, c)| if i == 4 || i == 7 { *c == b'-' } else { c.is_ascii_digit() })
        && s.get(5..7).and_then(|m| m.parse::<u32>().ok()).is_some_and(|m| (1..=12).contains(&m))
        && s.get(8..10).and_then(|d| d.parse::<u32>().ok()).is_some_and(|d| (1..=31).contains(&d))
}

/// A date that is not `YYYY-MM-DD`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("`{text}` is not a date YYYY-MM-DD")]
pub struct DateError {
    pub text: String,
}

/// Check a `YYYY-MM-DD` date (used for `--date` too).
pub fn check_date(s: &str) -> Result<(), DateError> {
    if valid_date(s) { Ok(()) } else { Err(DateError { text: s.to_string() }) }
}

/// Why a manifest file could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    #[error("{path}: cannot read the run manifest: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error(transparent)]
    Invalid(#[from] ManifestError),
}

impl RunManifest {
    /// Parse `text`, the manifest at `path` (log paths resolve against
    /// its directory).
    pub fn from_toml_str(text: &str, path: &Path) -> Result<Self, ManifestError> {
        let file = path.display().to_string();
        let err = |issues| ManifestError { file: file.clone(), issues };
        let raw: Raw = toml::from_str(text).map_err(|e| {
            err(vec![ManifestIssue {
                line: e.span().map(|s| line_of(text, s.start)),
                key: "document".into(),
                problem: e.message().trim().to_string(),
            }])
        })?;
        let base = path.parent().unwrap_or(Path::new(""));
        let mut issues = Vec::new();
        let mut push = |span: std::ops::Range<usize>, key: String, problem: String| {
            issues.push(ManifestIssue { line: Some(line_of(text, span.start)), key, problem })
        };
        let date = raw.date.map(|d| {
            if !valid_date(d.get_ref()) {
                push(d.span(), "date".into(), DateError { text: d.get_ref().clone() }.to_string());
            }
            d.into_inner()
        });
        let mut seen: BTreeSet<(PathBuf, Option<SensorId>)> = BTreeSet::new();
        let mut runs = Vec::with_capacity(raw.run.len());
        for (k, r) in raw.run.into_iter().enumerate() {
            let key = |name: &str| format!("run[{}].{name}", k + 1);
            if r.log.get_ref().trim().is_empty() {
                push(r.log.span(), key("log"), "must not be empty".into());
            }
            let d = *r.distance_cm.get_ref();
            if !(d.is_finite() && d > 0.0 && d <= 500.0) {
                push(
                    r.distance_cm.span(),
                    key("distance_cm"),
                    format!("must lie in (0, 500] cm, got {d}"),
                );
            }
            let a = *r.angle_deg.get_ref();
            if !(a.is_finite() && (0.0..90.0).contains(&a)) {
                push(
                    r.angle_deg.span(),
                    key("angle_deg"),
                    format!("must lie in [0, 90) degrees, got {a}"),
                );
            }
            let mut sensors = Vec::new();
            if let Some(list) = &r.sensors {
                for name in list.get_ref() {
                    match SensorId::ALL.into_iter().find(|s| s.name() == name) {
                        Some(SensorId::Obstacle) => push(
                            list.span(),
                            key("sensors"),
                            "the obstacle sensor is not characterised (it looks forward)".into(),
                        ),
                        Some(s) if !sensors.contains(&s) => sensors.push(s),
                        Some(s) => {
                            push(list.span(), key("sensors"), format!("{} listed twice", s.name()))
                        }
                        None => push(
                            list.span(),
                            key("sensors"),
                            format!(
                                "unknown sensor `{name}` (rear_left, front_left, rear_right, front_right)"
                            ),
                        ),
                    }
                }
            }
            let log = base.join(r.log.get_ref());
            let ids: Vec<Option<SensorId>> = if sensors.is_empty() {
                vec![None]
            } else {
                sensors.iter().copied().map(Some).collect()
            };
            for id in ids {
                let clash = seen
                    .iter()
                    .any(|(p, s)| p == &log && (s.is_none() || id.is_none() || *s == id));
                if clash {
                    push(
                        r.log.span(),
                        key("log"),
                        format!("{} is listed twice for the same sensor", log.display()),
                    );
                    break;
                }
                seen.insert((log.clone(), id));
            }
            runs.push(RunSpec {
                log,
                distance_m: d * 0.01,
                incidence_rad: a.to_radians(),
                sensors,
                line: line_of(text, r.log.span().start),
            });
        }
        if issues.is_empty() { Ok(Self { date, runs }) } else { Err(err(issues)) }
    }

    /// Read and parse the manifest at `path`.
    pub fn load(path: &Path) -> Result<Self, LoadError> {
        let text = std::fs::read_to_string(path)
            .map_err(|source| LoadError::Io { path: path.to_path_buf(), source })?;
        Ok(Self::from_toml_str(&text, path)?)
    }

    /// The entries for `log` (compared as given and canonicalised).
    pub fn runs_for(&self, log: &Path) -> Vec<&RunSpec> {
        let canon = |p: &Path| std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf());
        let want = canon(log);
        self.runs.iter().filter(|r| r.log == log || canon(&r.log) == want).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_and_resolves_against_the_manifest_directory() {
        let text = "date = \"1989-03-01\"\n[[run]]\nlog = \"a.mcap\"\ndistance_cm = 60\nangle_deg = 20\nsensors = [\"front_right\"]\n";
        let m = RunManifest::from_toml_str(text, Path::new("rig/runs.toml")).unwrap();
        assert_eq!(m.date.as_deref(), Some("1989-03-01"));
        assert_eq!(m.runs[0].log, Path::new("rig/a.mcap"));
        assert!((m.runs[0].distance_m - 0.6).abs() < 1e-12);
        assert_eq!(m.runs[0].sensors, vec![SensorId::FrontRight]);
        assert_eq!(m.runs[0].line, 3);
    }

    #[test]
    fn every_problem_is_reported_with_its_line() {
        let text = "date = \"89-3-1\"\n[[run]]\nlog = \"a.mcap\"\ndistance_cm = -5\nangle_deg = 95\nsensors = [\"obstacle\", \"nose\"]\n[[run]]\nlog = \"a.mcap\"\ndistance_cm = 50\nangle_deg = 0\n";
        let e = RunManifest::from_toml_str(text, Path::new("m.toml")).unwrap_err();
        let lines: Vec<_> = e.issues.iter().map(|i| (i.line, i.key.as_str())).collect();
        assert!(lines.contains(&(Some(1), "date")));
        assert!(lines.contains(&(Some(4), "run[1].distance_cm")));
        assert!(lines.contains(&(Some(5), "run[1].angle_deg")));
        assert_eq!(lines.iter().filter(|l| l.1 == "run[1].sensors").count(), 2);
        assert!(lines.contains(&(Some(8), "run[2].log")));
        let shown = e.to_string();
        assert!(shown.starts_with("m.toml: invalid run manifest"), "{shown}");
        let e =
            RunManifest::from_toml_str("[[run]]\nlog = \"a\"\ndistance = 3\n", Path::new("m.toml"))
                .unwrap_err();
        assert!(e.issues[0].line.is_some(), "{e}");
    }
}
