//! Correction boards (thesis §4.2, §6.2, §6.9): straight wooden boards 2–5 m
//! long with 10 cm × 4 cm notches at regular 1 m intervals.
//!
//! # Board map files (TOML)
//!
//! ```toml
//! [[boards]]
//! name = "lab-x-axis"
//! start_x_m = 0.0
//! start_y_m = -0.85
//! heading_deg = 0.0        # degrees in the file, radians inside
//! length_m = 5.0
//! # optional, defaults shown:
//! # notch_spacing_m = 1.0
//! # first_notch_m = 0.5    # half a spacing
//! # notch_length_m = 0.10
//! # notch_depth_m = 0.04
//! # or list the notch centres explicitly (distances from the start):
//! # notch_centres_m = [0.5, 1.5, 2.5]
//! ```
//!
//! The reflecting face runs from the start point along the heading for
//! `length_m`. **Default notch placement** (§4.2 says only "at regular (1m)
//! intervals"): centres at `first_notch_m + k·notch_spacing_m` for every
//! notch that lies wholly on the board, with the first notch half a
//! spacing from the start. So an n-metre board carries n notches placed
//! symmetrically (a 5 m board: 0.5, 1.5, …, 4.5 m), matching the 1 m
//! spacing of the notches at 0.6, 1.6 and 2.6 m seen in figure 8.9.
//!
//! Invariants of a checked map ([`BoardMap::check`], applied by
//! [`BoardMap::from_toml_str`]): names unique and non-empty, every number
//! finite, `length_m > 0`, heading in `[0, 2π)`, notches wholly on the
//! board, in increasing order and not overlapping.

use std::collections::BTreeMap;
use std::fmt;

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use toml::Spanned;

use crate::angle::wrap_two_pi;
use crate::config::line_of;

/// Notch length along the board (§4.2, §8.4: 10 cm).
pub const DEFAULT_NOTCH_LENGTH_M: f64 = 0.10;
/// Notch depth (§4.2, §8.4: 4 cm).
pub const DEFAULT_NOTCH_DEPTH_M: f64 = 0.04;
/// Notch spacing (§4.2: regular 1 m intervals).
pub const DEFAULT_NOTCH_SPACING_M: f64 = 1.0;
/// Most notches generated for one board.
pub const MAX_NOTCHES: usize = 10_000;
/// Longest board accepted (the thesis' boards are 2–5 m; longer ones are
/// allowed, but 100 m is surely a unit mistake).
pub const MAX_BOARD_LENGTH_M: f64 = 100.0;

/// One correction board. Its reflecting face is the segment from
/// `(start_x_m, start_y_m)` along `heading_rad` for `length_m`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Board {
    pub name: String,
    pub start_x_m: f64,
    pub start_y_m: f64,
    pub heading_rad: f64,
    pub length_m: f64,
    /// Distances of notch centres from the board start, along the board.
    pub notch_centres_m: Vec<f64>,
    /// Notch length along the board (§4.2: 10 cm).
    pub notch_length_m: f64,
    /// Notch depth (§4.2: 4 cm).
    pub notch_depth_m: f64,
}

impl Board {
    /// Unit vector along the board, `(cos θ_b, sin θ_b)`.
    pub fn direction(&self) -> (f64, f64) {
        (self.heading_rad.cos(), self.heading_rad.sin())
    }

    /// The far end of the board's face.
    pub fn end_point_m(&self) -> (f64, f64) {
        let (c, s) = self.direction();
        (self.start_x_m + self.length_m * c, self.start_y_m + self.length_m * s)
    }

    /// Global position of a point `along_m` from the board start.
    pub fn point_at_m(&self, along_m: f64) -> (f64, f64) {
        let (c, s) = self.direction();
        (self.start_x_m + along_m * c, self.start_y_m + along_m * s)
    }

    /// The default notch centres (see the module docs): every
    /// `first_notch_m + k·spacing_m`, `k ≥ 0`, whose notch lies wholly on
    /// a board of `length_m`. Empty for non-finite or non-positive input;
    /// at most [`MAX_NOTCHES`] centres.
    pub fn regular_notches_m(
        length_m: f64,
        first_notch_m: f64,
        spacing_m: f64,
        notch_length_m: f64,
    ) -> Vec<f64> {
        let inputs = [length_m, first_notch_m, spacing_m, notch_length_m];
        if !(inputs.iter().all(|v| v.is_finite()) && spacing_m > 0.0 && length_m > 0.0) {
            return Vec::new();
        }
        let half = notch_length_m / 2.0;
        let eps = 1e-9;
        let k_lo = ((half - first_notch_m - eps) / spacing_m).ceil().max(0.0);
        let k_hi = ((length_m - half - first_notch_m + eps) / spacing_m).floor();
        if k_hi < k_lo {
            return Vec::new();
        }
        let count = (k_hi - k_lo + 1.0).min(MAX_NOTCHES as f64) as usize;
        (0..count).map(|i| first_notch_m + (k_lo + i as f64) * spacing_m).collect()
    }

    /// Every problem with this board as `(key, problem)`, the rules of the
    /// board-map loader (also used for boards inlined in other files).
    pub fn check_into(&self, issues: &mut Vec<(String, String)>) {
        let mut push = |key: &str, problem: String| issues.push((key.to_string(), problem));
        if self.name.trim().is_empty() {
            push("name", "must not be empty".into());
        }
        for (key, v) in [("start_x_m", self.start_x_m), ("start_y_m", self.start_y_m)] {
            if !v.is_finite() {
                push(key, format!("must be a finite number, got {v}"));
            }
        }
        if !self.heading_rad.is_finite() {
            push("heading_deg", format!("must be a finite number, got {}", self.heading_rad));
        } else if !(0.0..std::f64::consts::TAU).contains(&self.heading_rad) {
            push("heading_deg", "must lie in [0, 360) degrees".into());
        }
        let length_ok =
            self.length_m.is_finite() && self.length_m > 0.0 && self.length_m <= MAX_BOARD_LENGTH_M;
        if !length_ok {
            push(
                "length_m",
                format!("must lie in (0, {MAX_BOARD_LENGTH_M}] m, got {}", self.length_m),
            );
        }
        let nl = self.notch_length_m;
        if !(nl.is_finite() && nl > 0.0 && nl <= 1.0) {
            push("notch_length_m", format!("must lie in (0, 1] m, got {nl}"));
        }
        let nd = self.notch_depth_m;
        if !(nd.is_finite() && nd > 0.0 && nd <= 0.5) {
            push("notch_depth_m", format!("must lie in (0, 0.5] m, got {nd}"));
        }
        let half = nl / 2.0;
        let mut previous: Option<f64> = None;
        for (i, &c) in self.notch_centres_m.iter().enumerate() {
            if !c.is_finite() {
                push("notch_centres_m", format!("notch {} is not a finite number", i + 1));
                continue;
            }
            if length_ok && (c - half < -1e-9 || c + half > self.length_m + 1e-9) {
                push(
                    "notch_centres_m",
                    format!("notch {} at {c} m does not lie wholly on the board", i + 1),
                );
            }
            if let Some(p) = previous
                && c - p < nl
            {
                push(
                    "notch_centres_m",
                    format!("notch {} at {c} m is not after notch {} by a notch length", i + 1, i),
                );
            }
            previous = Some(c);
        }
    }
}

/// One problem in a board map.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct BoardIssue {
    /// 1-based line in the TOML text, when known.
    pub line: Option<usize>,
    /// Key path, e.g. `boards[2].length_m`.
    pub key: String,
    pub problem: String,
}

impl fmt::Display for BoardIssue {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.line {
            Some(line) => write!(f, "line {line}: {}: {}", self.key, self.problem),
            None => write!(f, "{}: {}", self.key, self.problem),
        }
    }
}

/// A board map that could not be loaded; lists every problem.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{source_name}: invalid board map:{}", list(.issues))]
pub struct BoardMapError {
    pub source_name: String,
    pub issues: Vec<BoardIssue>,
}

fn list(issues: &[BoardIssue]) -> String {
    issues.iter().map(|i| format!("\n  {i}")).collect()
}

/// The environment's correction boards (the thesis' correction board
/// array, §6.2).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize, JsonSchema)]
pub struct BoardMap {
    pub boards: Vec<Board>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMap {
    #[serde(default)]
    boards: Vec<RawBoard>,
}

/// The `boards` of a document that has other keys too (unknown keys are
/// skipped here, not buffered, so the spans stay those of the document).
#[derive(Deserialize)]
struct RawDocument {
    #[serde(default)]
    boards: Vec<RawBoard>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawBoard {
    name: Spanned<String>,
    start_x_m: Spanned<f64>,
    start_y_m: Spanned<f64>,
    heading_deg: Spanned<f64>,
    length_m: Spanned<f64>,
    notch_spacing_m: Option<Spanned<f64>>,
    first_notch_m: Option<Spanned<f64>>,
    notch_centres_m: Option<Spanned<Vec<f64>>>,
    notch_length_m: Option<Spanned<f64>>,
    notch_depth_m: Option<Spanned<f64>>,
}

impl BoardMap {
    /// Parse and check a TOML board map (format in the module docs).
    /// `source_name` names the text in errors, which carry the line and
    /// the key of each problem.
    pub fn from_toml_str(text: &str, source_name: &str) -> Result<Self, BoardMapError> {
        let raw: RawMap = Self::parse(text, source_name)?;
        Self::from_raw(&raw.boards, text, source_name)
    }

    /// The `[[boards]]` of a larger TOML document (a simulator scenario, a
    /// rig set-up): the same keys, defaults, checks and line numbers as a
    /// board file (one vocabulary for a board wherever it is written);
    /// the document's other keys are left to its own parser.
    pub fn from_toml_document(text: &str, source_name: &str) -> Result<Self, BoardMapError> {
        let raw: RawDocument = Self::parse(text, source_name)?;
        Self::from_raw(&raw.boards, text, source_name)
    }

    fn parse<T: serde::de::DeserializeOwned>(
        text: &str,
        source_name: &str,
    ) -> Result<T, BoardMapError> {
        toml::from_str(text).map_err(|e| BoardMapError {
            source_name: source_name.to_string(),
            issues: vec![BoardIssue {
                line: e.span().map(|s| line_of(text, s.start)),
                key: "document".to_string(),
                problem: e.message().trim().to_string(),
            }],
        })
    }

    fn from_raw(raw: &[RawBoard], text: &str, source_name: &str) -> Result<Self, BoardMapError> {
        let err = |issues| BoardMapError { source_name: source_name.to_string(), issues };
        let mut boards = Vec::with_capacity(raw.len());
        let mut issues = Vec::new();
        for (index, rb) in raw.iter().enumerate() {
            let mut lines: BTreeMap<&str, usize> = BTreeMap::new();
            let mut at = |key: &'static str, span: std::ops::Range<usize>| {
                lines.insert(key, line_of(text, span.start));
            };
            at("name", rb.name.span());
            at("start_x_m", rb.start_x_m.span());
            at("start_y_m", rb.start_y_m.span());
            at("heading_deg", rb.heading_deg.span());
            at("length_m", rb.length_m.span());
            let opt = |s: &Option<Spanned<f64>>| s.as_ref().map(|v| *v.get_ref());
            let notch_length_m = opt(&rb.notch_length_m).unwrap_or(DEFAULT_NOTCH_LENGTH_M);
            let notch_depth_m = opt(&rb.notch_depth_m).unwrap_or(DEFAULT_NOTCH_DEPTH_M);
            for (key, v) in
                [("notch_length_m", &rb.notch_length_m), ("notch_depth_m", &rb.notch_depth_m)]
            {
                if let Some(v) = v {
                    at(key, v.span());
                }
            }
            let length_m = *rb.length_m.get_ref();
            let notch_centres_m = match (
                &rb.notch_centres_m,
                &rb.notch_spacing_m,
                &rb.first_notch_m,
            ) {
                (Some(list), spacing, first) => {
                    at("notch_centres_m", list.span());
                    if spacing.is_some() || first.is_some() {
                        issues.push(BoardIssue {
                            line: Some(line_of(text, list.span().start)),
                            key: format!("boards[{}].notch_centres_m", index + 1),
                            problem: "give either notch_centres_m or notch_spacing_m/first_notch_m, not both".into(),
                        });
                    }
                    list.get_ref().clone()
                }
                (None, spacing, first) => {
                    let spacing_m = opt(spacing).unwrap_or(DEFAULT_NOTCH_SPACING_M);
                    let first_m = opt(first).unwrap_or(spacing_m / 2.0);
                    let spacing_line = spacing.as_ref().map(|s| line_of(text, s.span().start));
                    let first_line = first.as_ref().map(|s| line_of(text, s.span().start));
                    if !(spacing_m.is_finite() && spacing_m >= notch_length_m) {
                        issues.push(BoardIssue {
                            line: spacing_line,
                            key: format!("boards[{}].notch_spacing_m", index + 1),
                            problem: format!(
                                "must be finite and at least the notch length, got {spacing_m}"
                            ),
                        });
                    }
                    if !(first_m.is_finite() && first_m >= 0.0) {
                        issues.push(BoardIssue {
                            line: first_line,
                            key: format!("boards[{}].first_notch_m", index + 1),
                            problem: format!("must be finite and not negative, got {first_m}"),
                        });
                    }
                    if let Some(l) = first_line.or(spacing_line) {
                        lines.insert("notch_centres_m", l);
                    }
                    Board::regular_notches_m(length_m, first_m, spacing_m, notch_length_m)
                }
            };
            let heading_deg = *rb.heading_deg.get_ref();
            let board = Board {
                name: rb.name.get_ref().clone(),
                start_x_m: *rb.start_x_m.get_ref(),
                start_y_m: *rb.start_y_m.get_ref(),
                heading_rad: if heading_deg.is_finite() {
                    wrap_two_pi(heading_deg.to_radians())
                } else {
                    heading_deg
                },
                length_m,
                notch_centres_m,
                notch_length_m,
                notch_depth_m,
            };
            let mut found = Vec::new();
            board.check_into(&mut found);
            let name_line = lines.get("name").copied();
            issues.extend(found.into_iter().map(|(key, problem)| BoardIssue {
                line: lines.get(key.as_str()).copied().or(name_line),
                key: format!("boards[{}].{key}", index + 1),
                problem,
            }));
            boards.push(board);
        }
        let map = BoardMap { boards };
        for (key, problem) in map.duplicate_names() {
            let line = key
                .checked_sub(1)
                .and_then(|i| raw.get(i))
                .map(|rb| line_of(text, rb.name.span().start));
            issues.push(BoardIssue { line, key: format!("boards[{key}].name"), problem });
        }
        if issues.is_empty() { Ok(map) } else { Err(err(issues)) }
    }

    /// Check a map built in code (same rules as the TOML loader; keys
    /// name the radian field as `heading_deg` for uniformity).
    pub fn check(&self, source_name: &str) -> Result<(), BoardMapError> {
        let mut issues = Vec::new();
        for (index, board) in self.boards.iter().enumerate() {
            let mut found = Vec::new();
            board.check_into(&mut found);
            issues.extend(found.into_iter().map(|(key, problem)| BoardIssue {
                line: None,
                key: format!("boards[{}].{key}", index + 1),
                problem,
            }));
        }
        for (key, problem) in self.duplicate_names() {
            issues.push(BoardIssue { line: None, key: format!("boards[{key}].name"), problem });
        }
        if issues.is_empty() {
            Ok(())
        } else {
            Err(BoardMapError { source_name: source_name.to_string(), issues })
        }
    }

    /// `(1-based index, problem)` for every board whose name repeats an
    /// earlier one.
    fn duplicate_names(&self) -> Vec<(usize, String)> {
        let mut seen: BTreeMap<&str, usize> = BTreeMap::new();
        let mut out = Vec::new();
        for (i, b) in self.boards.iter().enumerate() {
            if let Some(first) = seen.get(b.name.as_str()) {
                out.push((i + 1, format!("`{}` is already the name of board {first}", b.name)));
            } else {
                seen.insert(&b.name, i + 1);
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MAP: &str = "\
# two boards
[[boards]]
name = \"a\"
start_x_m = 0.0
start_y_m = -0.85
heading_deg = 0.0
length_m = 5.0

[[boards]]
name = \"b\"
start_x_m = 3.75
start_y_m = 1
heading_deg = 450.0
length_m = 2.0
notch_centres_m = [0.3, 1.7]
notch_depth_m = 0.05
";

    #[test]
    fn loads_with_defaults() {
        let map = BoardMap::from_toml_str(MAP, "m.toml").unwrap();
        let a = &map.boards[0];
        assert_eq!(a.notch_centres_m, vec![0.5, 1.5, 2.5, 3.5, 4.5]);
        assert_eq!((a.notch_length_m, a.notch_depth_m), (0.10, 0.04));
        let b = &map.boards[1];
        assert!((b.heading_rad - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert_eq!(b.start_y_m, 1.0);
        assert_eq!(b.notch_centres_m, vec![0.3, 1.7]);
        let (ex, ey) = b.end_point_m();
        assert!((ex - 3.75).abs() < 1e-12 && (ey - 3.0).abs() < 1e-12);
        map.check("again").unwrap();
    }

    #[test]
    fn regular_notches_fit_on_the_board() {
        assert_eq!(Board::regular_notches_m(2.0, 0.5, 1.0, 0.1), vec![0.5, 1.5]);
        assert_eq!(Board::regular_notches_m(2.5, 0.5, 1.0, 0.1), vec![0.5, 1.5]);
        assert_eq!(Board::regular_notches_m(2.0, 0.0, 1.0, 0.1), vec![1.0]);
        assert!(Board::regular_notches_m(0.05, 0.5, 1.0, 0.1).is_empty());
        assert_eq!(Board::regular_notches_m(3.0, -1.5, 1.0, 0.1), vec![0.5, 1.5, 2.5]);
        assert!(Board::regular_notches_m(3.0, -1e300, 1.0, 0.1).len() <= MAX_NOTCHES);
        assert!(Board::regular_notches_m(3.0, 0.5, 0.0, 0.1).is_empty());
        assert!(Board::regular_notches_m(f64::NAN, 0.5, 1.0, 0.1).is_empty());
    }

    #[test]
    fn errors_name_line_and_key() {
        let bad = MAP.replace("length_m = 2.0", "length_m = -2.0");
        let err = BoardMap::from_toml_str(&bad, "m.toml").unwrap_err();
        let msg = err.to_string();
        assert!(msg.contains("m.toml") && msg.contains("line 14: boards[2].length_m"), "{msg}");

        let bad = MAP.replace("notch_depth_m = 0.05", "notch_deep_m = 0.05");
        let msg = BoardMap::from_toml_str(&bad, "m.toml").unwrap_err().to_string();
        assert!(msg.contains("line 16") && msg.contains("notch_deep_m"), "{msg}");

        let bad = MAP.replace("[0.3, 1.7]", "[0.3, 0.35, 2.5]");
        let err = BoardMap::from_toml_str(&bad, "m.toml").unwrap_err();
        assert_eq!(err.issues.len(), 2, "{err}");
        assert!(
            err.issues.iter().all(|i| i.line == Some(15) && i.key == "boards[2].notch_centres_m")
        );

        let bad = MAP.replace("name = \"b\"", "name = \"a\"");
        let err = BoardMap::from_toml_str(&bad, "m.toml").unwrap_err();
        assert_eq!(err.issues[0].line, Some(10), "{err}");

        let bad = MAP.replace("start_x_m = 3.75", "start_x_m = nan");
        let err = BoardMap::from_toml_str(&bad, "m.toml").unwrap_err();
        assert_eq!(err.issues[0].key, "boards[2].start_x_m", "{err}");
        assert_eq!(err.issues[0].line, Some(11), "{err}");

        let bad = MAP.replace("heading_deg = 0.0\n", "");
        let msg = BoardMap::from_toml_str(&bad, "m.toml").unwrap_err().to_string();
        assert!(msg.contains("heading_deg"), "{msg}");

        let bad = MAP.replace(
            "notch_centres_m = [0.3, 1.7]",
            "notch_centres_m = [0.3]\nnotch_spacing_m = 0.5",
        );
        assert!(BoardMap::from_toml_str(&bad, "m.toml").is_err());
    }

    #[test]
    fn empty_map_is_valid() {
        assert!(BoardMap::from_toml_str("", "e").unwrap().boards.is_empty());
    }
}
