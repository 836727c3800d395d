//! Tables out: the replay frame table (`agvtool replay --out`) as CSV or
//! Parquet, chosen by the file extension, written atomically (a temporary
//! file beside the target, then a rename).

use std::fs;
use std::path::{Path, PathBuf};

use agv_replay::table::{ColumnData, FrameTable};
use polars::prelude::*;

/// Why a table could not be written.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    #[error("{path}: the extension must be .csv or .parquet")]
    Format { path: PathBuf },
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{path}: {source}")]
    Polars { path: PathBuf, source: PolarsError },
}

/// The frame table as a polars DataFrame (one column per field, nulls
/// where a frame has no value).
pub fn frame_dataframe(table: &FrameTable) -> PolarsResult<DataFrame> {
    let columns: Vec<Column> = table
        .columns()
        .iter()
        .map(|c| match &c.data {
            ColumnData::F64(v) => Column::new(c.name.into(), v.clone()),
            ColumnData::U64(v) => Column::new(c.name.into(), v.clone()),
            ColumnData::Bool(v) => Column::new(c.name.into(), v.clone()),
            ColumnData::Str(v) => Column::new(c.name.into(), v.clone()),
        })
        .collect();
    DataFrame::new(table.rows(), columns)
}

/// Write the frame table to `path` (`.csv` or `.parquet`).
pub fn write_frame_table(table: &FrameTable, path: &Path) -> Result<(), ExportError> {
    let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    let parquet = match ext.as_deref() {
        Some("csv") => false,
        Some("parquet") => true,
        _ => return Err(ExportError::Format { path: path.to_path_buf() }),
    };
    let polars_err = |source| ExportError::Polars { path: path.to_path_buf(), source };
    let mut df = frame_dataframe(table).map_err(polars_err)?;
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let tmp = dir.join(format!(".{name}.{}.tmp", std::process::id()));
    let io_err = |source| ExportError::Io { path: tmp.clone(), source };
    let result = (|| {
        let mut f = fs::File::create(&tmp).map_err(io_err)?;
        if parquet {
            ParquetWriter::new(&mut f).finish(&mut df).map_err(polars_err)?;
        } else {
            CsvWriter::new(&mut f).finish(&mut df).map_err(polars_err)?;
        }
        f.sync_all().map_err(io_err)?;
        fs::rename(&tmp, path)
            .map_err(|source| ExportError::Io { path: path.to_path_buf(), source })
    })();
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    result
}
