//! Reading a raw CSV file line by line (docs/raw-format.md: plain comma
//! separation, no quoting, `#` comment lines and blank lines skipped, a
//! header line of column names first).
//!
//! Invariants: memory is one line buffer plus its field offsets, however
//! long the file; line numbers are 1-based physical lines of the file;
//! fields come back trimmed of ASCII white space.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};

use crate::error::ImportError;

/// Longest line accepted (a rig's line is tens of bytes; this bounds the
/// buffer against a file without newlines).
pub(crate) const MAX_LINE_BYTES: usize = 64 * 1024;

/// One CSV file being read.
#[derive(Debug)]
pub(crate) struct CsvFile {
    pub(crate) path: PathBuf,
    reader: BufReader<File>,
    buf: Vec<u8>,
    /// (start, end) of each field of the current line, trimmed.
    fields: Vec<(usize, usize)>,
    /// Physical line number of the current line.
    pub(crate) line: u64,
}

impl CsvFile {
    pub(crate) fn open(path: &Path) -> Result<Self, ImportError> {
        let file = File::open(path)
            .map_err(|source| ImportError::Io { path: path.to_path_buf(), source })?;
        Ok(Self {
            path: path.to_path_buf(),
            reader: BufReader::with_capacity(1 << 16, file),
            buf: Vec::with_capacity(256),
            fields: Vec::with_capacity(8),
            line: 0,
        })
    }

    /// Advance to the next line that is neither blank nor a comment;
    /// `false` at the end of the file.
    pub(crate) fn next_line(&mut self) -> Result<bool, ImportError> {
        loop {
            self.buf.clear();
            let n = Read::take(&mut self.reader, MAX_LINE_BYTES as u64 + 1)
                .read_until(b'\n', &mut self.buf)
                .map_err(|source| ImportError::Io { path: self.path.clone(), source })?;
            if n == 0 {
                return Ok(false);
            }
            self.line += 1;
            if self.buf.len() > MAX_LINE_BYTES {
                return Err(ImportError::Line {
                    path: self.path.clone(),
                    line: self.line,
                    column: None,
                    kind: crate::error::IssueKind::Malformed,
                    problem: format!("line longer than {MAX_LINE_BYTES} bytes"),
                });
            }
            while matches!(self.buf.last(), Some(b'\n' | b'\r')) {
                self.buf.pop();
            }
            let first = self.buf.iter().position(|b| !b.is_ascii_whitespace());
            match first.map(|i| self.buf[i]) {
                None | Some(b'#') => continue,
                Some(_) => {}
            }
            self.fields.clear();
            let mut start = 0;
            for (i, &b) in self.buf.iter().enumerate() {
                if b == b',' {
                    self.fields.push(trim(&self.buf, start, i));
                    start = i + 1;
                }
            }
            self.fields.push(trim(&self.buf, start, self.buf.len()));
            return Ok(true);
        }
    }

    pub(crate) fn field_count(&self) -> usize {
        self.fields.len()
    }

    pub(crate) fn field(&self, i: usize) -> &[u8] {
        match self.fields.get(i) {
            Some(&(s, e)) => &self.buf[s..e],
            None => &[],
        }
    }
}

fn trim(buf: &[u8], mut s: usize, mut e: usize) -> (usize, usize) {
    while s < e && buf[s].is_ascii_whitespace() {
        s += 1;
    }
    while e > s && buf[e - 1].is_ascii_whitespace() {
        e -= 1;
    }
    (s, e)
}

/// Where each canonical column is in a file.
#[derive(Debug, Clone)]
pub(crate) struct Header {
    /// Index of each canonical column (in the order given), `None` for an
    /// optional one the file lacks.
    pub(crate) index: Vec<Option<usize>>,
    /// Number of fields of the header line (every line must have as many).
    pub(crate) width: usize,
    /// Columns of the file no canonical column maps to.
    pub(crate) ignored: Vec<String>,
}

impl Header {
    /// Read the header line of `csv` and find `columns` (canonical name,
    /// required) in it, through `rename` (canonical = name in the file).
    pub(crate) fn read(
        csv: &mut CsvFile,
        columns: &[(&str, bool)],
        rename: &BTreeMap<String, String>,
    ) -> Result<Self, ImportError> {
        if !csv.next_line()? {
            return Err(ImportError::Header {
                path: csv.path.clone(),
                line: csv.line,
                problem: "no header line (the file is empty)".into(),
            });
        }
        let names: Vec<String> = (0..csv.field_count())
            .map(|i| String::from_utf8_lossy(csv.field(i)).into_owned())
            .collect();
        let mut index = Vec::with_capacity(columns.len());
        let mut used = vec![false; names.len()];
        for (canonical, required) in columns {
            let wanted = rename.get(*canonical).map_or(*canonical, String::as_str);
            match names.iter().position(|n| n == wanted) {
                Some(i) => {
                    used[i] = true;
                    index.push(Some(i));
                }
                None if *required => {
                    let via = if wanted == *canonical {
                        String::new()
                    } else {
                        format!(" (run.toml [columns] names it {wanted:?})")
                    };
                    return Err(ImportError::Header {
                        path: csv.path.clone(),
                        line: csv.line,
                        problem: format!(
                            "no column {wanted:?}{via}; the header has {}",
                            names.join(", ")
                        ),
                    });
                }
                None => index.push(None),
            }
        }
        let ignored =
            names.iter().zip(&used).filter(|(_, u)| !**u).map(|(n, _)| n.clone()).collect();
        Ok(Self { index, width: names.len(), ignored })
    }
}
