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

/// Write `bytes` to `path` atomically.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    Ok(agv_fs::write_bytes_atomic(path, bytes)?)
}
