//! Configuration validation: issues are collected with their dotted key
//! path so that one load reports every problem at once.

use std::fmt;

use serde::de::DeserializeOwned;

/// One problem with one key.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ConfigIssue {
    /// Dotted key path, e.g. `geometry.wheelbase_m`.
    pub key: String,
    pub problem: String,
}

/// A configuration (or any TOML table document) that could not be loaded.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ConfigError {
    /// The text is not valid TOML or does not fit the schema (unknown key,
    /// wrong type).
    #[error("{file}: {place}: {message}")]
    Parse { file: String, place: String, message: String },
    /// The document parsed but values are out of range.
    #[error("{file}: invalid configuration:{}", format_issues(.issues))]
    Invalid { file: String, issues: Vec<ConfigIssue> },
}

fn format_issues(issues: &[ConfigIssue]) -> String {
    issues.iter().map(|i| format!("\n  {}: {}", i.key, i.problem)).collect()
}

impl fmt::Display for ConfigIssue {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.key, self.problem)
    }
}

/// Implemented by every configuration section.
pub trait Validate {
    fn validate(&self, issues: &mut Issues);
}

/// Collector of validation issues under a key prefix.
#[derive(Debug, Default)]
pub struct Issues {
    prefix: Vec<String>,
    found: Vec<ConfigIssue>,
}

impl Issues {
    fn key(&self, name: &str) -> String {
        let mut parts = self.prefix.clone();
        parts.push(name.to_string());
        parts.join(".")
    }

    /// Record a problem with key `name` under the current prefix.
    pub fn push(&mut self, name: &str, problem: impl Into<String>) {
        let key = self.key(name);
        self.found.push(ConfigIssue { key, problem: problem.into() });
    }

    /// Validate a nested section under `name`.
    pub fn section(&mut self, name: &str, f: impl FnOnce(&mut Issues)) {
        self.prefix.push(name.to_string());
        f(self);
        self.prefix.pop();
    }

    /// The value must be finite.
    pub fn finite(&mut self, name: &str, value: f64) -> bool {
        if value.is_finite() {
            true
        } else {
            self.push(name, format!("must be a finite number, got {value}"));
            false
        }
    }

    /// The value must be finite and > 0.
    pub fn positive(&mut self, name: &str, value: f64) {
        if self.finite(name, value) && value <= 0.0 {
            self.push(name, format!("must be greater than zero, got {value}"));
        }
    }

    /// The value must be finite and ≥ 0.
    pub fn non_negative(&mut self, name: &str, value: f64) {
        if self.finite(name, value) && value < 0.0 {
            self.push(name, format!("must not be negative, got {value}"));
        }
    }

    /// The value must be finite and within `[lo, hi]`.
    pub fn in_range(&mut self, name: &str, value: f64, lo: f64, hi: f64) {
        if self.finite(name, value) && !(lo..=hi).contains(&value) {
            self.push(name, format!("must lie in [{lo}, {hi}], got {value}"));
        }
    }

    pub fn is_empty(&self) -> bool {
        self.found.is_empty()
    }

    pub fn issues(&self) -> &[ConfigIssue] {
        &self.found
    }

    /// `Ok` when nothing was found, else [`ConfigError::Invalid`].
    pub fn into_result(self, source: &str) -> Result<(), ConfigError> {
        if self.found.is_empty() {
            Ok(())
        } else {
            Err(ConfigError::Invalid { file: source.to_string(), issues: self.found })
        }
    }
}

/// Deserialize TOML, turning parse and schema errors into
/// [`ConfigError::Parse`] with a 1-based line and column.
pub fn parse_toml<T: DeserializeOwned>(text: &str, source: &str) -> Result<T, ConfigError> {
    toml::from_str(text).map_err(|e| {
        let place = match e.span() {
            Some(span) => line_col(text, span.start),
            None => "document".to_string(),
        };
        ConfigError::Parse {
            file: source.to_string(),
            place,
            message: e.message().trim().to_string(),
        }
    })
}

/// The text before byte offset `offset` (all of it when the offset is
/// past the end or not on a character boundary).
fn before(text: &str, offset: usize) -> &str {
    text.get(..offset.min(text.len())).unwrap_or(text)
}

/// The 1-based line of byte offset `offset` in `text`.
pub fn line_of(text: &str, offset: usize) -> usize {
    before(text, offset).matches('\n').count() + 1
}

/// `line L, column C` (1-based) of byte offset `offset` in `text`.
pub fn line_col(text: &str, offset: usize) -> String {
    let line = line_of(text, offset);
    let column = before(text, offset).rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    format!("line {line}, column {column}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_and_column_are_one_based_and_count_characters() {
        let text = "a = 1\nθ = 2\n";
        assert_eq!(line_col(text, 0), "line 1, column 1");
        assert_eq!(line_of(text, 5), 1);
        assert_eq!(line_of(text, 6), 2);
        // "θ" is two bytes: the `=` at byte 9 is the third character.
        assert_eq!(line_col(text, 9), "line 2, column 3");
        // Past the end: the end; inside a character: the whole text.
        assert_eq!(line_col(text, 1000), "line 3, column 1");
        assert_eq!(line_of(text, 7), 3);
        assert_eq!(line_of("", 0), 1);
    }

    #[test]
    fn parse_errors_name_the_source_and_place() {
        let err = parse_toml::<toml::Table>("x = 1\ny = \n", "f.toml").unwrap_err();
        let ConfigError::Parse { file, place, .. } = err else { panic!("{err:?}") };
        assert_eq!(file, "f.toml");
        assert!(place.starts_with("line 2, column "), "{place}");
    }
}
