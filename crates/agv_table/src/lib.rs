//! Tables out: the frame table of a replay (`agvtool replay --out`) and
//! any other table held in `agv_replay`'s typed columns (an event or a
//! validation table), as CSV or Parquet — chosen by the file extension —
//! and polars data frames built elsewhere (calibrate's cell table). The
//! table crate of the design: polars stays here and in the analysis
//! crates, out of the core, the log layer, the simulator and the replay
//! driver, which builds its tables polars-free
//! (`agv_replay::table::FrameTable`).
//!
//! Invariants: one column per field in the table's order, one row per
//! table row; an absent value (`None`) is a null, never a sentinel number;
//! a file is written atomically (`agv_fs`): the destination holds either
//! its old content or the complete new table. The same table gives the
//! same bytes (no clock, no randomness in either format).
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used, clippy::panic))]

use std::path::{Path, PathBuf};

use agv_fs::AtomicError;
use agv_replay::table::{Column as TableColumn, ColumnData, FrameTable};
use polars::prelude::*;

/// A file format of tables.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TableFormat {
    Csv,
    Parquet,
}

impl TableFormat {
    /// The format named by `path`'s extension (`.csv`, `.parquet`, any
    /// case), if it names one.
    pub fn of_path(path: &Path) -> Option<Self> {
        let ext = path.extension()?.to_str()?.to_ascii_lowercase();
        match ext.as_str() {
            "csv" => Some(TableFormat::Csv),
            "parquet" => Some(TableFormat::Parquet),
            _ => None,
        }
    }
}

/// Why a table could not be written. The destination is unchanged.
#[derive(Debug, thiserror::Error)]
pub enum TableError {
    #[error("{path}: the extension must be .csv or .parquet")]
    Format { path: PathBuf },
    /// The columns do not make a data frame (e.g. unequal lengths).
    #[error("{path}: cannot build the table: {source}")]
    Build { path: PathBuf, source: PolarsError },
    #[error("{path}: cannot encode the table: {source}")]
    Encode { path: PathBuf, source: PolarsError },
    #[error(transparent)]
    Atomic(#[from] AtomicError),
}

/// Typed columns as a polars data frame (one column per field, nulls
/// where a row has no value).
pub fn dataframe(columns: &[TableColumn], rows: usize) -> PolarsResult<DataFrame> {
    let columns: Vec<Column> = columns
        .iter()
        .map(|c| match &c.data {
            ColumnData::F64(v) => Column::new(c.name.into(), v.clone()),
            ColumnData::U64(v) => Column::new(c.name.into(), v.clone()),
            ColumnData::Bool(v) => Column::new(c.name.into(), v.clone()),
            ColumnData::Str(v) => Column::new(c.name.into(), v.clone()),
        })
        .collect();
    DataFrame::new(rows, columns)
}

/// The replay frame table as a polars data frame.
pub fn frame_dataframe(table: &FrameTable) -> PolarsResult<DataFrame> {
    dataframe(table.columns(), table.rows())
}

fn format_of(path: &Path) -> Result<TableFormat, TableError> {
    TableFormat::of_path(path).ok_or_else(|| TableError::Format { path: path.to_path_buf() })
}

/// Write `df` to `path` in `format`, atomically.
pub fn write_dataframe_as(
    df: &mut DataFrame,
    path: &Path,
    format: TableFormat,
) -> Result<(), TableError> {
    agv_fs::write_atomic(path, |file| {
        let written = match format {
            TableFormat::Csv => CsvWriter::new(file).finish(df),
            TableFormat::Parquet => ParquetWriter::new(file).finish(df).map(drop),
        };
        written.map_err(|source| TableError::Encode { path: path.to_path_buf(), source })
    })
}

/// Write `df` to `path` (`.csv` or `.parquet`), atomically.
pub fn write_dataframe(df: &mut DataFrame, path: &Path) -> Result<(), TableError> {
    let format = format_of(path)?;
    write_dataframe_as(df, path, format)
}

/// Write typed columns of `rows` rows to `path` (`.csv` or `.parquet`).
pub fn write_columns(columns: &[TableColumn], rows: usize, path: &Path) -> Result<(), TableError> {
    let format = format_of(path)?;
    let mut df = dataframe(columns, rows)
        .map_err(|source| TableError::Build { path: path.to_path_buf(), source })?;
    write_dataframe_as(&mut df, path, format)
}

/// Write the replay frame table to `path` (`.csv` or `.parquet`).
pub fn write_frame_table(table: &FrameTable, path: &Path) -> Result<(), TableError> {
    write_columns(table.columns(), table.rows(), path)
}

/// The batched encoder of an open table file.
enum Batched {
    Parquet(Box<polars::io::parquet::write::BatchedWriter<std::fs::File>>),
    Csv(polars::io::csv::write::BatchedWriter<std::fs::File>),
}

/// A frame table written a row group at a time as frames arrive (`replay
/// --out`): memory holds one group, not the log. The file appears
/// atomically on [`FrameTableWriter::finish`]; dropped before, it leaves
/// nothing.
///
/// Invariant (tested): the file holds the same rows, columns and types as
/// [`write_frame_table`] of the whole table.
pub struct FrameTableWriter {
    path: PathBuf,
    format: TableFormat,
    file: agv_fs::AtomicFile,
    batched: Option<Batched>,
    /// The columns of an empty group, to write an empty table's header.
    first: Option<Vec<TableColumn>>,
}

impl std::fmt::Debug for FrameTableWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FrameTableWriter")
            .field("path", &self.path)
            .field("format", &self.format)
            .field("open", &self.batched.is_some())
            .finish_non_exhaustive()
    }
}

impl FrameTableWriter {
    /// Start the table at `path` (`.parquet` or `.csv`).
    pub fn create(path: &Path) -> Result<Self, TableError> {
        let format = format_of(path)?;
        let file = agv_fs::AtomicFile::create(path)?;
        Ok(Self { path: path.to_path_buf(), format, file, batched: None, first: None })
    }

    fn encode(&self, source: PolarsError) -> TableError {
        TableError::Encode { path: self.path.clone(), source }
    }

    /// Append the rows of `table` as one row group.
    pub fn write(&mut self, table: &FrameTable) -> Result<(), TableError> {
        self.write_columns(table.columns(), table.rows())
    }

    /// Append `rows` rows held as columns (the same columns every time) as
    /// one row group.
    pub fn write_columns(
        &mut self,
        columns: &[TableColumn],
        rows: usize,
    ) -> Result<(), TableError> {
        if rows == 0 {
            if self.first.is_none() {
                self.first = Some(columns.to_vec());
            }
            return Ok(());
        }
        let df = dataframe(columns, rows)
            .map_err(|source| TableError::Build { path: self.path.clone(), source })?;
        if self.batched.is_none() {
            let handle = self.file.file_mut().try_clone().map_err(|source| TableError::Encode {
                path: self.path.clone(),
                source: source.into(),
            })?;
            let schema = df.schema();
            let batched = match self.format {
                TableFormat::Parquet => ParquetWriter::new(handle)
                    .batched(schema)
                    .map(|w| Batched::Parquet(Box::new(w))),
                TableFormat::Csv => CsvWriter::new(handle).batched(schema).map(Batched::Csv),
            };
            self.batched = Some(batched.map_err(|e| self.encode(e))?);
        }
        let written = match self.batched.as_mut() {
            Some(Batched::Parquet(w)) => w.write_batch(&df),
            Some(Batched::Csv(w)) => w.write_batch(&df),
            None => Ok(()),
        };
        written.map_err(|e| self.encode(e))
    }

    /// Write the footer and move the file into place.
    pub fn finish(self) -> Result<(), TableError> {
        let Self { path, format, mut file, batched, first } = self;
        let encode = |source| TableError::Encode { path: path.clone(), source };
        match batched {
            Some(Batched::Parquet(w)) => w.finish().map(drop).map_err(encode)?,
            Some(Batched::Csv(mut w)) => w.finish().map_err(encode)?,
            None => {
                // No row: the columns (if any were seen) and no data.
                let mut df = dataframe(&first.unwrap_or_default(), 0)
                    .map_err(|source| TableError::Build { path: path.clone(), source })?;
                let handle = file.file_mut();
                let written = match format {
                    TableFormat::Csv => CsvWriter::new(handle).finish(&mut df),
                    TableFormat::Parquet => ParquetWriter::new(handle).finish(&mut df).map(drop),
                };
                written.map_err(encode)?;
            }
        }
        Ok(file.commit()?)
    }
}

impl agv_replay::table::RowGroups for FrameTableWriter {
    fn write(&mut self, rows: &FrameTable) -> Result<(), agv_replay::SinkError> {
        FrameTableWriter::write(self, rows).map_err(|e| agv_replay::SinkError::new("table", e))
    }

    fn finish(self: Box<Self>) -> Result<(), agv_replay::SinkError> {
        FrameTableWriter::finish(*self).map_err(|e| agv_replay::SinkError::new("table", e))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn columns() -> Vec<TableColumn> {
        vec![
            TableColumn { name: "frame", data: ColumnData::U64(vec![0, 1, 2]) },
            TableColumn { name: "y_m", data: ColumnData::F64(vec![Some(0.5), None, Some(-0.25)]) },
            TableColumn { name: "obstacle", data: ColumnData::Bool(vec![false, true, false]) },
            TableColumn {
                name: "status",
                data: ColumnData::Str(vec!["running".into(), "running".into(), "finished".into()]),
            },
        ]
    }

    fn leftovers(dir: &Path, keep: &[&str]) -> Vec<String> {
        std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| !keep.contains(&n.as_str()))
            .collect()
    }

    #[test]
    fn columns_keep_their_names_order_types_and_nulls() {
        let df = dataframe(&columns(), 3).unwrap();
        let names: Vec<&str> = df.get_column_names().iter().map(|n| n.as_str()).collect();
        assert_eq!(names, ["frame", "y_m", "obstacle", "status"]);
        assert_eq!(df.height(), 3);
        let y = df.column("y_m").unwrap().f64().unwrap();
        assert_eq!(y.get(0), Some(0.5));
        assert_eq!(y.get(1), None);
        assert_eq!(df.column("frame").unwrap().dtype(), &DataType::UInt64);
        assert_eq!(df.column("obstacle").unwrap().dtype(), &DataType::Boolean);
        assert_eq!(df.column("status").unwrap().dtype(), &DataType::String);
    }

    #[test]
    fn csv_has_a_header_one_line_per_row_and_empty_nulls() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("frames.CSV");
        write_columns(&columns(), 3, &path).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(
            lines,
            [
                "frame,y_m,obstacle,status",
                "0,0.5,false,running",
                "1,,true,running",
                "2,-0.25,false,finished"
            ]
        );
        assert_eq!(leftovers(dir.path(), &["frames.CSV"]), Vec::<String>::new());
    }

    #[test]
    fn parquet_reads_back_the_same_frame() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("frames.parquet");
        write_columns(&columns(), 3, &path).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        assert!(bytes.starts_with(b"PAR1") && bytes.ends_with(b"PAR1"));
        let back = ParquetReader::new(std::fs::File::open(&path).unwrap()).finish().unwrap();
        assert!(back.equals_missing(&dataframe(&columns(), 3).unwrap()), "{back}");
        // Same table, same bytes.
        write_columns(&columns(), 3, &path).unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), bytes);
    }

    /// Rows `range` of the fixture, as a row group.
    fn slice(range: std::ops::Range<usize>) -> Vec<TableColumn> {
        columns()
            .into_iter()
            .map(|c| TableColumn {
                name: c.name,
                data: match c.data {
                    ColumnData::F64(v) => ColumnData::F64(v[range.clone()].to_vec()),
                    ColumnData::U64(v) => ColumnData::U64(v[range.clone()].to_vec()),
                    ColumnData::Bool(v) => ColumnData::Bool(v[range.clone()].to_vec()),
                    ColumnData::Str(v) => ColumnData::Str(v[range.clone()].to_vec()),
                },
            })
            .collect()
    }

    #[test]
    fn row_groups_written_as_they_come_make_the_whole_table() {
        let dir = tempfile::tempdir().unwrap();
        for name in ["groups.parquet", "groups.csv"] {
            let whole = dir.path().join(format!("whole-{name}"));
            write_columns(&columns(), 3, &whole).unwrap();
            let path = dir.path().join(name);
            let mut w = FrameTableWriter::create(&path).unwrap();
            w.write_columns(&slice(0..2), 2).unwrap();
            // Nothing is at the destination until finish.
            assert!(!path.exists());
            w.write_columns(&slice(2..3), 1).unwrap();
            w.finish().unwrap();
            if name.ends_with(".csv") {
                assert_eq!(std::fs::read(&path).unwrap(), std::fs::read(&whole).unwrap());
            } else {
                let back =
                    ParquetReader::new(std::fs::File::open(&path).unwrap()).finish().unwrap();
                assert!(back.equals_missing(&dataframe(&columns(), 3).unwrap()), "{back}");
                let meta = ParquetReader::new(std::fs::File::open(&path).unwrap())
                    .get_metadata()
                    .unwrap()
                    .row_groups
                    .len();
                assert_eq!(meta, 2, "one row group per write");
            }
        }
        // Dropped before finish: nothing left behind.
        let path = dir.path().join("dropped.parquet");
        let mut w = FrameTableWriter::create(&path).unwrap();
        w.write_columns(&slice(0..2), 2).unwrap();
        drop(w);
        assert!(!path.exists());
        let mut names = leftovers(dir.path(), &[]);
        names.sort();
        assert_eq!(names.len(), 4, "{names:?}");
    }

    #[test]
    fn an_unknown_extension_is_refused_and_writes_nothing() {
        let dir = tempfile::tempdir().unwrap();
        for name in ["frames.xlsx", "frames"] {
            let path = dir.path().join(name);
            let e = write_columns(&columns(), 3, &path).unwrap_err();
            assert!(matches!(e, TableError::Format { .. }), "{e:?}");
            assert!(e.to_string().contains(name), "{e}");
        }
        assert_eq!(leftovers(dir.path(), &[]), Vec::<String>::new());
    }

    #[test]
    fn a_table_that_cannot_be_built_leaves_the_old_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("frames.csv");
        std::fs::write(&path, "old\n").unwrap();
        let mut ragged = columns();
        ragged.push(TableColumn { name: "short", data: ColumnData::U64(vec![1]) });
        let e = write_columns(&ragged, 3, &path).unwrap_err();
        assert!(matches!(e, TableError::Build { .. }), "{e:?}");
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "old\n");
        assert_eq!(leftovers(dir.path(), &["frames.csv"]), Vec::<String>::new());
    }
}
