//! `results.parquet`: the columns of results.csv with their units.

use crate::{with_time, Column};
use harness_master::RunResult;
use std::path::{Path, PathBuf};

/// Why results.parquet was not written. Each names the file; the cause is
/// the error's source and not in its own words, so that the chain, as the
/// command line prints it (`{:#}`), reads `writing PATH: CAUSE`, the words
/// of the String this replaced.
#[derive(Debug, thiserror::Error)]
pub enum ParquetWriteError {
    #[error("writing {}: {named} columns named for the {recorded} the run recorded", .path.display())]
    Columns { path: PathBuf, named: usize, recorded: usize },
    #[error("writing {}", .path.display())]
    Create { path: PathBuf, source: std::io::Error },
    #[error("writing {}", .path.display())]
    Arrow { path: PathBuf, source: arrow_schema::ArrowError },
    #[error("writing {}", .path.display())]
    Parquet { path: PathBuf, source: parquet::errors::ParquetError },
    /// The file's own I/O under the Parquet writer (parquet's `External`
    /// error, whose words are `External: ` and its cause's): the cause.
    #[error("writing {}: External", .path.display())]
    External { path: PathBuf, source: Box<dyn std::error::Error + Send + Sync> },
}

impl ParquetWriteError {
    fn parquet(path: &Path, e: parquet::errors::ParquetError) -> ParquetWriteError {
        match e {
            parquet::errors::ParquetError::External(source) => {
                ParquetWriteError::External { path: path.to_path_buf(), source }
            }
            source => ParquetWriteError::Parquet { path: path.to_path_buf(), source },
        }
    }
}

/// Rows per row group of results.parquet (and per Arrow record batch).
const PARQUET_ROWS: usize = 65_536;

/// `results.parquet`: the columns of results.csv (`time`, then `columns`),
/// DOUBLE, not nullable, with the same values (the rows read back from
/// results.csv); each field that has a unit carries it as the field
/// metadata `unit` (Arrow's schema in the file's `ARROW:schema`, which
/// pyarrow, pandas and polars read). Uncompressed, row groups of 65,536 rows.
pub fn write_parquet(path: &Path, columns: &[Column], r: &RunResult) -> Result<(), ParquetWriteError> {
    use arrow_array::{ArrayRef, Float64Array, RecordBatch};
    use arrow_schema::{DataType, Field, Schema};
    let file_path = || path.to_path_buf();
    let arrow = |source| ParquetWriteError::Arrow { path: file_path(), source };
    let parquet = |e| ParquetWriteError::parquet(path, e);
    if columns.len() != r.columns.len() {
        return Err(ParquetWriteError::Columns { path: file_path(), named: columns.len(), recorded: r.columns.len() });
    }
    let fields: Vec<Field> = with_time(columns)
        .map(|(name, unit)| {
            let f = Field::new(name, DataType::Float64, false);
            match unit {
                Some(u) => f.with_metadata([("unit".to_string(), u.to_string())].into()),
                None => f,
            }
        })
        .collect();
    let schema = std::sync::Arc::new(Schema::new(fields));
    let file = std::fs::File::create(path).map_err(|source| ParquetWriteError::Create { path: file_path(), source })?;
    let mut w = parquet::arrow::ArrowWriter::try_new(file, schema.clone(), None).map_err(parquet)?;
    for (times, rows) in r.times.chunks(PARQUET_ROWS).zip(r.rows.chunks(PARQUET_ROWS)) {
        let mut arrays: Vec<ArrayRef> = Vec::with_capacity(1 + columns.len());
        arrays.push(std::sync::Arc::new(Float64Array::from(times.to_vec())));
        for k in 0..columns.len() {
            arrays.push(std::sync::Arc::new(Float64Array::from(rows.iter().map(|row| row[k]).collect::<Vec<f64>>())));
        }
        let batch = RecordBatch::try_new(schema.clone(), arrays).map_err(arrow)?;
        w.write(&batch).map_err(parquet)?;
        // One row group per batch.
        w.flush().map_err(parquet)?;
    }
    w.close().map_err(parquet)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The error and its sources, as the command line prints them (`{:#}`
    /// of an anyhow::Error).
    fn chain(e: &dyn std::error::Error) -> String {
        let mut text = e.to_string();
        let mut source = e.source();
        while let Some(s) = source {
            text += &format!(": {s}");
            source = s.source();
        }
        text
    }

    fn run(columns: usize) -> RunResult {
        RunResult {
            columns: (0..columns).map(|k| format!("a.x{k}")).collect(),
            times: vec![0.0, 0.1],
            rows: vec![vec![1.0; columns], vec![2.0; columns]],
            ..RunResult::default()
        }
    }

    #[test]
    fn the_errors_read_as_the_strings_they_replaced() {
        let dir = tempfile::tempdir().expect("temp dir");
        let columns = [Column { name: "a.x0".into(), unit: Some("m".into()) }];
        let path = dir.path().join("results.parquet");
        let e = write_parquet(&path, &columns, &run(2)).expect_err("two recorded, one named");
        assert_eq!(chain(&e), format!("writing {}: 1 columns named for the 2 the run recorded", path.display()));
        let missing = dir.path().join("missing").join("results.parquet");
        let e = write_parquet(&missing, &columns, &run(1)).expect_err("no such directory");
        let io = std::fs::File::create(&missing).expect_err("no such directory");
        assert!(matches!(&e, ParquetWriteError::Create { source, .. } if source.kind() == io.kind()), "{e:?}");
        assert_eq!(chain(&e), format!("writing {}: {io}", missing.display()));
        let e = ParquetWriteError::parquet(&path, parquet::errors::ParquetError::External(Box::new(io)));
        let words = format!(
            "writing {}: {}",
            path.display(),
            parquet::errors::ParquetError::External(Box::new(
                std::fs::File::create(&missing).expect_err("no such directory"),
            ))
        );
        assert_eq!(chain(&e), words);
        let e = ParquetWriteError::parquet(&path, parquet::errors::ParquetError::General("bad".into()));
        assert_eq!(chain(&e), format!("writing {}: Parquet error: bad", path.display()));
        write_parquet(&path, &columns, &run(1)).expect("written");
    }
}
