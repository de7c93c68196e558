//! `harness run --input-file TABLE.csv`: inputs from a table, by fmusim's rules.
//!
//! The file is CSV with a header row. The first column is time [s] (any
//! name), non-decreasing; each other column is named by an input variable
//! (`var` for a single FMU, `inst.var` in a scenario) that no connection
//! feeds. Values: numbers; Booleans as `0`/`1` or `true`/`false`.
//!
//! The master sets each input at the start time in Initialization Mode and
//! before every step at the step's start time t, the value held over the
//! step (as fmusim and fmpy do for Co-Simulation):
//! - a continuous Real input: linear interpolation between the rows around t;
//! - a discrete input (Integer, Boolean, Enumeration, a discrete Real):
//!   step-wise, the value of the last row at or before t;
//! - two rows with the same time are a jump: from that time on the later
//!   row holds (the step that starts there sees the value after the jump);
//! - before the first row the first row's value, after the last the last's.
//!
//! Times within 1e-9 s (relative to the time's magnitude, at least 1) of a
//! row count as at that row, so a grid time such as 0.30000000000000004
//! takes the row of 0.3.

use crate::scenario::{Port, Scenario};
use crate::var_name::VarName;
use model_description::{BaseType, Causality, Variability};
use std::path::{Path, PathBuf};

/// One column of the table, bound to an input port.
#[derive(Debug, Clone)]
pub struct Column {
    pub port: Port,
    pub values: Vec<f64>,
    /// Interpolated linearly (a continuous Real), else step-wise.
    pub continuous: bool,
}

/// The table, its columns bound to the scenario's inputs.
#[derive(Debug, Clone)]
pub struct InputTable {
    pub path: PathBuf,
    pub times: Vec<f64>,
    pub columns: Vec<Column>,
}

impl InputTable {
    /// The value of column `c` at time `t`, by the rules of the module doc.
    pub fn value(&self, c: usize, t: f64) -> f64 {
        let col = &self.columns[c];
        let eps = 1e-9 * t.abs().max(1.0);
        // Rows at or before t (after a jump at t: all its rows).
        let k = self.times.partition_point(|&x| x <= t + eps);
        if k == 0 {
            return col.values[0];
        }
        let k = k - 1;
        if !col.continuous || k + 1 == self.times.len() {
            return col.values[k];
        }
        let (t0, t1) = (self.times[k], self.times[k + 1]);
        let (x0, x1) = (col.values[k], col.values[k + 1]);
        if t <= t0 {
            return x0;
        }
        x0 + (t - t0) * (x1 - x0) / (t1 - t0)
    }

    /// Reads `path` and binds its columns to the inputs of `s`. `prefix` is
    /// prepended to the column names (`inst.` for a single FMU, whose
    /// columns name its variables directly).
    pub fn read(path: &Path, s: &Scenario, prefix: &str) -> Result<InputTable, InputTableError> {
        let file = path.to_path_buf();
        let mut reader = csv::ReaderBuilder::new()
            .trim(csv::Trim::All)
            .from_path(path)
            .map_err(|source| InputTableError::Open { file: file.clone(), source })?;
        let header =
            reader.headers().map_err(|source| InputTableError::Csv { file: file.clone(), line: 1, source })?.clone();
        if header.len() < 2 {
            return Err(InputTableError::Header { file, columns: header.len() });
        }
        let mut columns = bind_columns(s, &header, prefix).map_err(|(column, problem)| InputTableError::Column {
            file: file.clone(),
            line: 1,
            column,
            problem: Box::new(problem),
        })?;
        let mut times: Vec<f64> = Vec::new();
        for (k, record) in reader.records().enumerate() {
            let line = k + 2;
            let record = record.map_err(|source| InputTableError::Csv { file: file.clone(), line, source })?;
            let at = |column: &str, problem| InputTableError::Column {
                file: file.clone(),
                line,
                column: column.to_string(),
                problem: Box::new(problem),
            };
            if record.len() != header.len() {
                return Err(InputTableError::Fields { file, line, fields: record.len(), header: header.len() });
            }
            let t: f64 = record[0]
                .parse()
                .ok()
                .filter(|t: &f64| t.is_finite())
                .ok_or_else(|| at(&header[0], ColumnProblem::NotATime(record[0].to_string())))?;
            if let Some(&previous) = times.last() {
                if t < previous {
                    return Err(InputTableError::Decreasing { file, line, t, previous });
                }
            }
            times.push(t);
            for (c, text) in columns.iter_mut().zip(record.iter().skip(1)) {
                let value = parse_value(text, c.port.ty).ok_or_else(|| {
                    let name = c.port.name.strip_prefix(prefix).unwrap_or(&c.port.name);
                    at(name, ColumnProblem::NotAValue { text: text.to_string(), ty: c.port.ty })
                })?;
                c.values.push(value);
            }
        }
        if times.is_empty() {
            return Err(InputTableError::NoRows { file });
        }
        Ok(InputTable { path: path.to_path_buf(), times, columns })
    }
}

/// The header's columns but the first, each bound to an input; Err with
/// the column's name and what is wrong.
fn bind_columns(
    s: &Scenario,
    header: &csv::StringRecord,
    prefix: &str,
) -> Result<Vec<Column>, (String, ColumnProblem)> {
    let mut columns: Vec<Column> = Vec::new();
    for name in header.iter().skip(1) {
        let full = format!("{prefix}{name}");
        let port = bind(s, &full).map_err(|e| (name.to_string(), ColumnProblem::Bind(e)))?;
        if columns.iter().any(|c| c.port.name == port.name) {
            return Err((name.to_string(), ColumnProblem::Twice));
        }
        let v = s.instances[port.instance].fmu.variable(port.variable());
        let continuous = port.ty == BaseType::Real && v.is_some_and(|v| v.variability() == Variability::Continuous);
        columns.push(Column { port, values: Vec::new(), continuous });
    }
    Ok(columns)
}

/// Why an input table is refused: the file, the line (and column), what.
#[derive(Debug, thiserror::Error)]
pub enum InputTableError {
    #[error("{file}: cannot read: {source}")]
    Open { file: PathBuf, source: csv::Error },
    #[error("{file}: line {line}: {source}")]
    Csv { file: PathBuf, line: usize, source: csv::Error },
    #[error("{file}: line 1: the header names {columns} column(s); expected time and at least one input")]
    Header { file: PathBuf, columns: usize },
    #[error("{file}: line {line}, column '{column}': {problem}")]
    Column { file: PathBuf, line: usize, column: String, problem: Box<ColumnProblem> },
    #[error("{file}: line {line}: {fields} fields, the header has {header}")]
    Fields { file: PathBuf, line: usize, fields: usize, header: usize },
    #[error("{file}: line {line}: time {t} s is before the previous row's {previous} s (times must not decrease)")]
    Decreasing { file: PathBuf, line: usize, t: f64, previous: f64 },
    #[error("{file}: no rows after the header")]
    NoRows { file: PathBuf },
}

/// What is wrong in a column.
#[derive(Debug, thiserror::Error)]
pub enum ColumnProblem {
    #[error(transparent)]
    Bind(#[from] BindError),
    #[error("given twice")]
    Twice,
    #[error("'{0}' is not a time")]
    NotATime(String),
    #[error("'{text}' is not {}", kind(*.ty))]
    NotAValue { text: String, ty: BaseType },
}

/// Why a column names no input the table can feed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum BindError {
    #[error("not of the form instance.variable")]
    NotVarName,
    #[error("no instance '{instance}' (instances: {known})")]
    NoInstance { instance: String, known: String },
    #[error("{instance} has no variable '{variable}' (its inputs: {inputs})")]
    NoVariable { instance: String, variable: String, inputs: String },
    #[error("'{variable}' is not an input of {instance} (its inputs: {inputs})")]
    NotAnInput { instance: String, variable: String, inputs: String },
    #[error("'{0}' is a String input; the table holds numbers")]
    StringInput(String),
    #[error("{name} is fed by the connection {connection}; an input comes from one place")]
    Connected { name: String, connection: String },
}

fn kind(ty: BaseType) -> &'static str {
    match ty {
        BaseType::Real => "a finite number",
        BaseType::Integer => "a whole number (an Integer or Enumeration input)",
        BaseType::Boolean => "a Boolean (0, 1, true, false)",
        BaseType::String => "a value",
    }
}

fn parse_value(text: &str, ty: BaseType) -> Option<f64> {
    match ty {
        BaseType::Real => text.parse::<f64>().ok().filter(|v| v.is_finite()),
        BaseType::Integer => text.parse::<i32>().ok().map(f64::from),
        BaseType::Boolean => match text {
            "1" | "true" => Some(1.0),
            "0" | "false" => Some(0.0),
            _ => None,
        },
        BaseType::String => None,
    }
}

/// The input port `name` (`inst.var`) of `s`, which no connection feeds.
fn bind(s: &Scenario, name: &str) -> Result<Port, BindError> {
    let VarName { instance: inst, variable: var } = VarName::parse(name).ok_or(BindError::NotVarName)?;
    let i = s.instances.iter().position(|x| x.name == inst).ok_or_else(|| {
        let known: Vec<&str> = s.instances.iter().map(|x| x.name.as_str()).collect();
        BindError::NoInstance { instance: inst.clone(), known: known.join(", ") }
    })?;
    let fmu = &s.instances[i].fmu;
    let inputs: Vec<&str> = fmu
        .description
        .model_variables
        .variables
        .iter()
        .filter(|v| v.causality == Causality::Input)
        .map(|v| v.name.as_str())
        .collect();
    let inputs = inputs.join(", ");
    let Some(v) = fmu.variable(&var) else {
        return Err(BindError::NoVariable { instance: inst, variable: var, inputs });
    };
    if v.causality != Causality::Input {
        return Err(BindError::NotAnInput { instance: inst, variable: var, inputs });
    }
    let ty = v.kind.base_type();
    if ty == BaseType::String {
        return Err(BindError::StringInput(var));
    }
    if let Some(c) = s.connections.iter().find(|c| c.to.name == name) {
        return Err(BindError::Connected { name: name.to_string(), connection: c.text.clone() });
    }
    Ok(Port { instance: i, name: name.to_string(), vr: v.value_reference, ty, causality: v.causality })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(continuous: bool) -> InputTable {
        let port = Port { instance: 0, name: "u.x".into(), vr: 0, ty: BaseType::Real, causality: Causality::Input };
        // A ramp 0 -> 10 over [0, 1], a jump to 20 at 1, held to 2.
        InputTable {
            path: PathBuf::from("t.csv"),
            times: vec![0.0, 1.0, 1.0, 2.0],
            columns: vec![Column { port, values: vec![0.0, 10.0, 20.0, 20.0], continuous }],
        }
    }

    #[test]
    fn continuous_columns_interpolate_and_jump_to_the_later_row() {
        let t = table(true);
        assert_eq!(t.value(0, -1.0), 0.0); // before the first row: its value
        assert_eq!(t.value(0, 0.25), 2.5);
        assert!((t.value(0, 0.99) - 9.9).abs() < 1e-12);
        assert_eq!(t.value(0, 1.0), 20.0); // at the jump: the later row
        assert_eq!(t.value(0, 1.0 - 1e-12), 20.0); // a grid time a few ulps short counts as at it
        assert_eq!(t.value(0, 1.5), 20.0);
        assert_eq!(t.value(0, 9.0), 20.0); // after the last row: its value
    }

    #[test]
    fn discrete_columns_hold_the_last_row_at_or_before_t() {
        let t = table(false);
        assert_eq!(t.value(0, 0.25), 0.0);
        assert_eq!(t.value(0, 0.999), 0.0);
        assert_eq!(t.value(0, 1.0), 20.0);
        assert_eq!(t.value(0, 0.3 + 1e-13), 0.0);
    }
}
