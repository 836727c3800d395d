//! File helpers for the binary: reading text with the path in the error,
//! and atomic writes through `agv_fs` (temp file in the same directory,
//! fsync, rename), so a failed run never leaves a half-written file over a
//! good one.

use std::fs;
use std::path::Path;

use anyhow::{Context, Result};

/// Read a UTF-8 text file; the error names the path.
pub fn read_text(path: &Path) -> Result<String> {
    fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))
}

/// Write `value` as pretty JSON (with a final newline) to `path`
/// atomically, or to stdout when `path` is `-`: every `--json` option.
pub fn write_json<T: serde::Serialize>(path: &Path, value: &T) -> Result<()> {
    let mut json = serde_json::to_vec_pretty(value)?;
    json.push(b'\n');
    if path.as_os_str() == "-" {
        use std::io::Write;
        std::io::stdout().write_all(&json)?;
        Ok(())
    } else {
        write_atomic(path, &json).with_context(|| format!("writing {}", path.display()))
    }
}

/// Write `bytes` to `path` atomically.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    Ok(agv_fs::write_bytes_atomic(path, bytes)?)
}
