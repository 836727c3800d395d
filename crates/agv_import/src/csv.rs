//! Reading a raw CSV file record by record (docs/raw-format.md: comma
//! separation, RFC 4180 double quotes accepted, `#` comment lines and blank
//! lines skipped, a header line of column names first). The parsing is
//! `csv_core`'s state machine (no allocation per record); this module adds
//! the line numbers, the limits and the trimming the import reports by.
//!
//! Invariants: memory is one fixed record buffer (`MAX_LINE_BYTES`) and
//! `MAX_FIELDS` field ends, however long the file; line numbers are 1-based
//! physical lines of the file (a quoted field spanning lines is reported at
//! the line it ends on); fields come back trimmed of ASCII white space.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};

use csv_core::{ReadRecordResult, Reader, ReaderBuilder};

use crate::error::{ImportError, IssueKind};

/// Longest record accepted (a rig's line is tens of bytes; this bounds the
/// buffer against a file without newlines).
pub(crate) const MAX_LINE_BYTES: usize = 64 * 1024;

/// Most fields accepted in one record (the widest raw file has six
/// columns; a rig's dump may carry a few more, which are ignored).
pub(crate) const MAX_FIELDS: usize = 256;

/// One CSV file being read.
#[derive(Debug)]
pub(crate) struct CsvFile {
    pub(crate) path: PathBuf,
    reader: BufReader<File>,
    parser: Reader,
    /// The current record's unescaped bytes, fields back to back.
    out: Vec<u8>,
    /// End offset in `out` of each field of the current record.
    ends: Vec<usize>,
    /// (start, end) of each field of the current record, trimmed.
    fields: Vec<(usize, usize)>,
    /// Physical line number of the current record.
    pub(crate) line: u64,
}

impl CsvFile {
    pub(crate) fn open(path: &Path) -> Result<Self, ImportError> {
        let file = File::open(path)
            .map_err(|source| ImportError::Io { path: path.to_path_buf(), source })?;
        Ok(Self {
            path: path.to_path_buf(),
            reader: BufReader::with_capacity(1 << 16, file),
            parser: ReaderBuilder::new().comment(Some(b'#')).build(),
            out: vec![0; MAX_LINE_BYTES],
            ends: vec![0; MAX_FIELDS],
            fields: Vec::with_capacity(8),
            line: 0,
        })
    }

    fn too_long(&self, problem: String) -> ImportError {
        ImportError::Line {
            path: self.path.clone(),
            line: self.parser.line(),
            column: None,
            kind: IssueKind::Malformed,
            problem,
        }
    }

    /// Advance to the next record that is neither blank nor a comment;
    /// `false` at the end of the file.
    pub(crate) fn next_line(&mut self) -> Result<bool, ImportError> {
        let (mut out_len, mut n_ends) = (0usize, 0usize);
        loop {
            let input = self
                .reader
                .fill_buf()
                .map_err(|source| ImportError::Io { path: self.path.clone(), source })?;
            let (result, n_in, n_out, n_end) =
                self.parser.read_record(input, &mut self.out[out_len..], &mut self.ends[n_ends..]);
            let ended_by_newline = n_in > 0 && input[n_in - 1] == b'\n';
            self.reader.consume(n_in);
            out_len += n_out;
            n_ends += n_end;
            match result {
                ReadRecordResult::InputEmpty => continue,
                ReadRecordResult::End => return Ok(false),
                ReadRecordResult::OutputFull => {
                    return Err(self.too_long(format!("line longer than {MAX_LINE_BYTES} bytes")));
                }
                ReadRecordResult::OutputEndsFull => {
                    return Err(self.too_long(format!("more than {MAX_FIELDS} fields")));
                }
                ReadRecordResult::Record => {}
            }
            self.line = self.parser.line() - u64::from(ended_by_newline);
            self.fields.clear();
            let mut start = 0;
            for &end in &self.ends[..n_ends] {
                self.fields.push(trim(&self.out, start, end));
                start = end;
            }
            let first = self.fields.first().map(|&(s, e)| &self.out[s..e]);
            let skip = match first {
                None => true,
                // A line of white space, or a comment after white space.
                Some(f) => (f.is_empty() && self.fields.len() == 1) || f.first() == Some(&b'#'),
            };
            if skip {
                (out_len, n_ends) = (0, 0);
                continue;
            }
            return Ok(true);
        }
    }

    pub(crate) fn field_count(&self) -> usize {
        self.fields.len()
    }

    pub(crate) fn field(&self, i: usize) -> &[u8] {
        match self.fields.get(i) {
            Some(&(s, e)) => &self.out[s..e],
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
