//! `run.toml`: the run record's keys (`agv_log::RunRecord`: path start,
//! initial estimate and bands, board search), the time base, the
//! calibration, column and sensor renames and the checks' limits (format in
//! docs/raw-format.md).
//!
//! Invariants: unknown keys are errors naming the file and line; a parsed
//! [`RunToml`] has a valid time base (a tick rate exactly when the unit is
//! `ticks`), canonical names only in `[columns]`, positive finite limits;
//! [`Clock::stamp_ns`] is exact integer arithmetic (no float on a time).

use std::collections::BTreeMap;
use std::path::Path;

use agv_types::state::PoseBands;
use agv_types::{Pose, SensorId};
use serde::{Deserialize, Serialize};

use crate::error::{ImportError, IssueKind};

/// The unit of the times in the CSV files.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TimeUnit {
    #[default]
    Ns,
    Us,
    Ms,
    /// Timer ticks at `[time] tick_hz`.
    Ticks,
}

impl TimeUnit {
    pub fn name(self) -> &'static str {
        match self {
            TimeUnit::Ns => "ns",
            TimeUnit::Us => "us",
            TimeUnit::Ms => "ms",
            TimeUnit::Ticks => "ticks",
        }
    }
}

/// `[time]`.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimeSpec {
    #[serde(default)]
    pub unit: TimeUnit,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tick_hz: Option<u64>,
    /// The raw time that is log time 0, in `unit`.
    #[serde(default)]
    pub origin: u64,
    /// Added to truth.csv's times after conversion.
    #[serde(default)]
    pub truth_offset_ns: i64,
}

/// `[calibration]`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CalibrationSpec {
    /// Directory relative to the run directory.
    pub dir: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
}

/// `[columns.<file>]`: canonical name = name in the file.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Columns {
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub encoders: BTreeMap<String, String>,
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub sonar: BTreeMap<String, String>,
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub wheels: BTreeMap<String, String>,
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub truth: BTreeMap<String, String>,
}

/// `[checks]`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Checks {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_wheel_speed_m_s: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gap_factor: Option<f64>,
}

/// The whole of `run.toml`; every key optional.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunToml {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub path_start: Option<Pose>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub initial_estimate: Option<Pose>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub board_search: Option<bool>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub initial_bands: Option<PoseBands>,
    #[serde(default)]
    pub time: TimeSpec,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub calibration: Option<CalibrationSpec>,
    #[serde(default, skip_serializing_if = "columns_empty")]
    pub columns: Columns,
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub sensors: BTreeMap<String, SensorId>,
    #[serde(default, skip_serializing_if = "checks_empty")]
    pub checks: Checks,
}

fn columns_empty(c: &Columns) -> bool {
    c == &Columns::default()
}

fn checks_empty(c: &Checks) -> bool {
    c == &Checks::default()
}

/// Canonical column names of each CSV file, and whether each is required.
pub(crate) const ENCODER_COLUMNS: &[(&str, bool)] =
    &[("time", true), ("left_counter", true), ("right_counter", true)];
pub(crate) const SONAR_COLUMNS: &[(&str, bool)] =
    &[("time", true), ("sensor", true), ("tof_ticks", true)];
pub(crate) const WHEEL_COLUMNS: &[(&str, bool)] =
    &[("time", true), ("left_steps_per_s", true), ("right_steps_per_s", true)];
pub(crate) const TRUTH_COLUMNS: &[(&str, bool)] = &[
    ("time", true),
    ("x_m", true),
    ("y_m", true),
    ("heading_rad", true),
    ("left_wheel_distance_m", false),
    ("right_wheel_distance_m", false),
];

impl RunToml {
    /// Parse and check `text`, the content of `path`.
    pub fn from_toml_str(text: &str, path: &Path) -> Result<Self, ImportError> {
        let err = |line, key: &str, problem: String| ImportError::RunToml {
            path: path.to_path_buf(),
            line,
            key: key.to_string(),
            problem,
        };
        let run: RunToml = toml::from_str(text).map_err(|e| {
            let line = e.span().map_or(0, |s| agv_types::config::line_of(text, s.start));
            err(line, "document", e.message().trim().to_string())
        })?;
        let line = |key: &str| {
            text.lines().position(|l| l.trim_start().starts_with(key)).map_or(0, |i| i + 1)
        };
        match (run.time.unit, run.time.tick_hz) {
            (TimeUnit::Ticks, None) => {
                return Err(err(
                    line("unit"),
                    "time.tick_hz",
                    "unit = \"ticks\" needs tick_hz".into(),
                ));
            }
            (TimeUnit::Ticks, Some(0)) => {
                return Err(err(line("tick_hz"), "time.tick_hz", "must be at least 1 Hz".into()));
            }
            (TimeUnit::Ticks, Some(_)) => {}
            (unit, Some(_)) => {
                return Err(err(
                    line("tick_hz"),
                    "time.tick_hz",
                    format!("only with unit = \"ticks\", not {:?}", unit.name()),
                ));
            }
            (_, None) => {}
        }
        for (file, map, allowed) in [
            ("encoders", &run.columns.encoders, ENCODER_COLUMNS),
            ("sonar", &run.columns.sonar, SONAR_COLUMNS),
            ("wheels", &run.columns.wheels, WHEEL_COLUMNS),
            ("truth", &run.columns.truth, TRUTH_COLUMNS),
        ] {
            for key in map.keys() {
                if !allowed.iter().any(|(c, _)| c == key) {
                    let names: Vec<&str> = allowed.iter().map(|(c, _)| *c).collect();
                    return Err(err(
                        line(key),
                        &format!("columns.{file}.{key}"),
                        format!("not a column of {file}.csv (its columns: {})", names.join(", ")),
                    ));
                }
            }
        }
        if let Some(v) = run.checks.max_wheel_speed_m_s
            && !(v.is_finite() && v > 0.0)
        {
            return Err(err(
                line("max_wheel_speed_m_s"),
                "checks.max_wheel_speed_m_s",
                format!("must be a positive speed, got {v}"),
            ));
        }
        if let Some(v) = run.checks.gap_factor
            && !(v.is_finite() && v > 1.0)
        {
            return Err(err(
                line("gap_factor"),
                "checks.gap_factor",
                format!("must be a finite number above 1, got {v}"),
            ));
        }
        Ok(run)
    }

    /// The clock of the CSV files.
    pub(crate) fn clock(&self) -> Clock {
        Clock {
            unit: self.time.unit,
            tick_hz: self.time.tick_hz.unwrap_or(1),
            origin: self.time.origin,
            offset_ns: 0,
        }
    }

    /// The clock of truth.csv (the rig's, plus the offset).
    pub(crate) fn truth_clock(&self) -> Clock {
        Clock { offset_ns: self.time.truth_offset_ns, ..self.clock() }
    }
}

/// Raw times to log nanoseconds.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Clock {
    unit: TimeUnit,
    tick_hz: u64,
    origin: u64,
    offset_ns: i64,
}

/// A field's problem: its kind and what to say.
pub(crate) type FieldIssue = (IssueKind, String);

impl Clock {
    /// `field` (ASCII digits, for `ns`/`us`/`ms` optionally with a decimal
    /// fraction down to the nanosecond) as log time in ns.
    pub(crate) fn stamp_ns(&self, field: &[u8]) -> Result<u64, FieldIssue> {
        let malformed = || (IssueKind::Malformed, format!("{:?} is not a time", lossy(field)));
        if field.first() == Some(&b'-') {
            return Err((IssueKind::Negative, format!("time {} is negative", lossy(field))));
        }
        let (int, frac) = match field.iter().position(|&b| b == b'.') {
            Some(i) => (&field[..i], Some(&field[i + 1..])),
            None => (field, None),
        };
        if int.is_empty() {
            return Err(malformed());
        }
        let int = digits(int).ok_or_else(malformed)?;
        let scale_digits: u32 = match self.unit {
            TimeUnit::Ns => 0,
            TimeUnit::Us => 3,
            TimeUnit::Ms => 6,
            TimeUnit::Ticks => 0,
        };
        let mut frac_ns: u128 = 0;
        if let Some(frac) = frac {
            if frac.is_empty() || self.unit == TimeUnit::Ticks {
                return Err(malformed());
            }
            let len = frac.len() as u32;
            if len > scale_digits {
                return Err((
                    IssueKind::Malformed,
                    format!("time {} is finer than a nanosecond", lossy(field)),
                ));
            }
            frac_ns = digits(frac).ok_or_else(malformed)? * 10u128.pow(scale_digits - len);
        }
        if int < u128::from(self.origin) {
            return Err((
                IssueKind::BeforeOrigin,
                format!("time {} is before the origin {}", lossy(field), self.origin),
            ));
        }
        let since = int - u128::from(self.origin);
        let ns = match self.unit {
            TimeUnit::Ticks => {
                let hz = u128::from(self.tick_hz);
                (since * 1_000_000_000 + hz / 2) / hz
            }
            _ => since * 10u128.pow(scale_digits) + frac_ns,
        };
        let ns = i128::try_from(ns).unwrap_or(i128::MAX) + i128::from(self.offset_ns);
        if ns < 0 {
            return Err((
                IssueKind::BeforeOrigin,
                format!(
                    "time {} plus the truth offset {} ns is before 0",
                    lossy(field),
                    self.offset_ns
                ),
            ));
        }
        u64::try_from(ns).map_err(|_| {
            (IssueKind::OutOfRange, format!("time {} is beyond 2^64 ns", lossy(field)))
        })
    }
}

/// A run of ASCII digits as a number (at most 20 digits, so that times
/// scaled to nanoseconds stay far inside `u128`).
pub(crate) fn digits(s: &[u8]) -> Option<u128> {
    if s.is_empty() || s.len() > 20 {
        return None;
    }
    let mut v: u128 = 0;
    for &b in s {
        if !b.is_ascii_digit() {
            return None;
        }
        v = v * 10 + u128::from(b - b'0');
    }
    Some(v)
}

pub(crate) fn lossy(s: &[u8]) -> std::borrow::Cow<'_, str> {
    String::from_utf8_lossy(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn clock(unit: TimeUnit, tick_hz: u64, origin: u64) -> Clock {
        Clock { unit, tick_hz, origin, offset_ns: 0 }
    }

    #[test]
    fn times_convert_exactly_in_every_unit() {
        assert_eq!(clock(TimeUnit::Ns, 1, 0).stamp_ns(b"123"), Ok(123));
        assert_eq!(clock(TimeUnit::Us, 1, 0).stamp_ns(b"12.5"), Ok(12_500));
        assert_eq!(clock(TimeUnit::Ms, 1, 0).stamp_ns(b"100"), Ok(100_000_000));
        assert_eq!(clock(TimeUnit::Ms, 1, 100).stamp_ns(b"100.000001"), Ok(1));
        assert_eq!(clock(TimeUnit::Ticks, 1000, 0).stamp_ns(b"7"), Ok(7_000_000));
        assert_eq!(clock(TimeUnit::Ticks, 3, 0).stamp_ns(b"1"), Ok(333_333_333));
        assert_eq!(clock(TimeUnit::Ns, 1, 0).stamp_ns(b"-1").unwrap_err().0, IssueKind::Negative);
        assert_eq!(clock(TimeUnit::Ns, 1, 0).stamp_ns(b"1.5").unwrap_err().0, IssueKind::Malformed);
        assert_eq!(
            clock(TimeUnit::Ms, 1, 5).stamp_ns(b"4").unwrap_err().0,
            IssueKind::BeforeOrigin
        );
        assert_eq!(clock(TimeUnit::Ns, 1, 0).stamp_ns(b"x").unwrap_err().0, IssueKind::Malformed);
        let truth = Clock { offset_ns: -10, ..clock(TimeUnit::Ns, 1, 0) };
        assert_eq!(truth.stamp_ns(b"15"), Ok(5));
        assert_eq!(truth.stamp_ns(b"5").unwrap_err().0, IssueKind::BeforeOrigin);
    }

    #[test]
    fn run_toml_refuses_unknown_keys_and_bad_time_bases_naming_the_line() {
        let p = Path::new("run.toml");
        let e = RunToml::from_toml_str("board_search = true\nbogus = 1\n", p).unwrap_err();
        assert!(e.to_string().starts_with("run.toml:2:"), "{e}");
        let e = RunToml::from_toml_str("[time]\nunit = \"ticks\"\n", p).unwrap_err();
        assert!(e.to_string().contains("tick_hz"), "{e}");
        let e = RunToml::from_toml_str("[columns.encoders]\nleft = \"L\"\n", p).unwrap_err();
        assert!(e.to_string().contains("run.toml:2: columns.encoders.left"), "{e}");
        let ok = RunToml::from_toml_str(
            "path_start = { x_m = 1.0, y_m = 0.0, heading_rad = 0.0 }\n[time]\nunit = \"ticks\"\ntick_hz = 1000\n",
            p,
        )
        .unwrap();
        assert_eq!(ok.path_start, Some(Pose::new(1.0, 0.0, 0.0)));
    }
}
