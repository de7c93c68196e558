//! The collector: one table of every variant's inputs, figures and ledger
//! totals, built from the variants' summary.json / error.json in plan order
//! (whoever ran them: local children or Dask workers), as CSV and Parquet.
//! Numbers are printed with `{:?}`, the shortest text that reads back as the
//! same f64, so equal runs give byte-identical files.

use super::plan::{Input, Plan};
use super::runner;
use std::path::Path;

#[derive(Debug, Clone, PartialEq)]
pub enum Cell {
    Int(i64),
    Num(f64),
    Text(String),
    Empty,
}

impl Cell {
    /// The number in the cell (a numeric text such as a level "3" included).
    pub fn number(&self) -> Option<f64> {
        match self {
            Cell::Int(i) => Some(*i as f64),
            Cell::Num(x) => Some(*x),
            Cell::Text(t) => t.parse::<f64>().ok(),
            Cell::Empty => None,
        }
    }

    pub fn text(&self) -> String {
        match self {
            Cell::Int(i) => i.to_string(),
            Cell::Num(x) => super::plan::real_text(*x),
            Cell::Text(t) => t.clone(),
            Cell::Empty => String::new(),
        }
    }
}

/// What a column holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    Index,
    Status,
    Input,
    Figure,
    Ledger,
    Error,
}

#[derive(Debug, Clone)]
pub struct Column {
    /// The header: plain, as pandas and every CSV reader name a column.
    pub name: String,
    pub role: Role,
    /// Empty for none; in table.units.csv and the Parquet file's `units`.
    pub unit: String,
}

impl Column {
    fn plain(name: &str, role: Role) -> Column {
        Column { name: name.to_string(), role, unit: String::new() }
    }

    /// `name [unit]`, for axis titles.
    pub fn label(&self) -> String {
        if self.unit.is_empty() {
            self.name.clone()
        } else {
            format!("{} [{}]", self.name, self.unit)
        }
    }
}

#[derive(Debug, Clone)]
pub struct Table {
    pub columns: Vec<Column>,
    pub rows: Vec<Vec<Cell>>,
}

impl Table {
    pub fn column(&self, name: &str) -> Option<usize> {
        self.columns.iter().position(|c| c.name == name)
    }

    /// Rows whose status is ok.
    pub fn ok_rows(&self) -> impl Iterator<Item = &Vec<Cell>> {
        self.rows.iter().filter(|r| r[1] == Cell::Text("ok".into()))
    }

    pub fn count(&self, status: &str) -> usize {
        self.rows.iter().filter(|r| r[1] == Cell::Text(status.into())).count()
    }
}

fn number(v: Option<&serde_json::Value>) -> Cell {
    match v.and_then(|v| v.as_f64()) {
        Some(x) => Cell::Num(x),
        None => Cell::Empty,
    }
}

/// Builds the table from the variants' records, in plan order.
pub fn collect(dir: &Path, plan: &Plan) -> Table {
    let mut columns = vec![Column::plain("index", Role::Index), Column::plain("status", Role::Status)];
    columns.extend(plan.axes.iter().map(|a| Column {
        name: a.column.clone(),
        role: Role::Input,
        unit: a.unit.clone(),
    }));
    let n_fixed = columns.len();
    // Per variant: status, error, (column, unit, role, value) in its summary's order.
    struct Record {
        status: &'static str,
        error: Option<String>,
        values: Vec<(String, String, Role, Cell)>,
    }
    let records: Vec<Record> = plan
        .variants
        .iter()
        .map(|v| {
            let vdir = dir.join(&v.dir);
            if let Some(s) = runner::read_summary(&vdir) {
                let mut values = Vec::new();
                for f in s["figures"].as_array().into_iter().flatten() {
                    let name = f["name"].as_str().unwrap_or("").to_string();
                    let unit = f["unit"].as_str().unwrap_or("").to_string();
                    values.push((name, unit, Role::Figure, number(f.get("value"))));
                }
                for l in s["ledger"].as_array().into_iter().flatten() {
                    let inst = l["instance"].as_str().unwrap_or("");
                    for part in ["injected", "stored", "dissipated"] {
                        values.push((format!("{inst} {part}"), "J".to_string(), Role::Ledger, number(l.get(part))));
                    }
                }
                Record { status: "ok", error: None, values }
            } else if let Some(e) = runner::read_error(&vdir) {
                let status = if e.status == "timeout" { "timeout" } else { "failed" };
                Record { status, error: Some(e.error), values: Vec::new() }
            } else {
                Record { status: "missing", error: None, values: Vec::new() }
            }
        })
        .collect();
    // Figures first, then the ledger, each in order of first appearance.
    for role in [Role::Figure, Role::Ledger] {
        for r in &records {
            for (name, unit, ro, _) in &r.values {
                if *ro == role && !columns.iter().any(|c| &c.name == name) {
                    columns.push(Column { name: name.clone(), role, unit: unit.clone() });
                }
            }
        }
    }
    columns.push(Column::plain("error", Role::Error));
    let rows = plan
        .variants
        .iter()
        .zip(&records)
        .map(|(v, r)| {
            let mut row = vec![Cell::Int(v.index as i64), Cell::Text(r.status.into())];
            row.extend(v.inputs.iter().map(|i| match i {
                Input::Number(x) => Cell::Num(*x),
                Input::Text(t) => Cell::Text(t.clone()),
            }));
            for c in &columns[n_fixed..columns.len() - 1] {
                row.push(r.values.iter().find(|(n, ..)| n == &c.name).map_or(Cell::Empty, |(.., x)| x.clone()));
            }
            row.push(r.error.clone().map_or(Cell::Empty, Cell::Text));
            row
        })
        .collect();
    Table { columns, rows }
}

/// The table as CSV (RFC 4180 quoting where a cell needs it).
pub fn csv_bytes(t: &Table) -> Result<Vec<u8>, TableError> {
    let mut w = csv::WriterBuilder::new().terminator(csv::Terminator::Any(b'\n')).from_writer(Vec::new());
    w.write_record(t.columns.iter().map(|c| c.name.as_str()))?;
    for row in &t.rows {
        w.write_record(row.iter().map(Cell::text))?;
    }
    w.into_inner().map_err(|e| TableError::Flush(e.into_error()))
}

/// table.units.csv: `column,unit`, a row per column of table.csv in its
/// order, the unit empty where there is none (as results.units.csv).
pub fn units_csv_bytes(t: &Table) -> Result<Vec<u8>, TableError> {
    let mut w = csv::WriterBuilder::new().terminator(csv::Terminator::Any(b'\n')).from_writer(Vec::new());
    w.write_record(["column", "unit"])?;
    for c in &t.columns {
        w.write_record([c.name.as_str(), c.unit.as_str()])?;
    }
    w.into_inner().map_err(|e| TableError::Flush(e.into_error()))
}

/// Why the table could not be written out (CSV or Parquet).
#[derive(Debug, thiserror::Error)]
pub enum TableError {
    #[error(transparent)]
    Csv(#[from] csv::Error),
    #[error(transparent)]
    Flush(std::io::Error),
    #[error(transparent)]
    Parquet(#[from] parquet::errors::ParquetError),
}

/// The rows of `rows` (indices into t.rows) as a table of their own.
pub fn subset(t: &Table, rows: &[usize]) -> Table {
    Table { columns: t.columns.clone(), rows: rows.iter().map(|&k| t.rows[k].clone()).collect() }
}
