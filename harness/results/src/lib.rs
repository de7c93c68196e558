//! Results of a run: the CSV of recorded signals, the figures beside the
//! papers', the energy ledger, and summary.json; with the frequency
//! weighting of the seat figures ([`weighting`]), the text of numbers
//! ([`number_text`]) and the plots ([`plot`]).

pub mod number_text;
pub mod plot;
pub mod weighting;

use harness_master::{Observer, RunResult};
use harness_system::scenario::{FigureKind, PaperClass, Scenario};
use serde::Serialize;
use std::io::Write;
use std::path::Path;

/// A figure of the run beside the paper's.
#[derive(Debug, Clone, Serialize)]
pub struct FigureValue {
    pub name: String,
    pub value: f64,
    pub unit: String,
    pub paper: Option<f64>,
    pub source: String,
    pub class: Option<PaperClass>,
    /// (ours - paper) / paper, when the paper gives one.
    pub relative_distance: Option<f64>,
}

/// Computes a figure from a recorded signal.
pub fn figure_value(kind: FigureKind, times: &[f64], values: &[f64], after: Option<f64>) -> f64 {
    let start = after.map_or(0, |a| times.iter().position(|&t| t >= a).unwrap_or(times.len()));
    let (t, v) = (&times[start..], &values[start..]);
    if v.is_empty() {
        return f64::NAN;
    }
    let integral = || t.windows(2).zip(v.windows(2)).map(|(t, v)| 0.5 * (t[1] - t[0]) * (v[0] + v[1])).sum::<f64>();
    let span = t[t.len() - 1] - t[0];
    match kind {
        FigureKind::Peak => v.iter().fold(0.0f64, |m, x| m.max(x.abs())),
        FigureKind::Min => v.iter().copied().fold(f64::INFINITY, f64::min),
        FigureKind::Max => v.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        FigureKind::Final => v[v.len() - 1],
        FigureKind::Seat => unreachable!("seat figures need their reference: see figures()"),
        FigureKind::TimeOfPeak => {
            let k = (0..v.len()).fold(0, |k, i| if v[i].abs() > v[k].abs() { i } else { k });
            t[k]
        }
        FigureKind::Integral => integral(),
        FigureKind::Range => {
            v.iter().copied().fold(f64::NEG_INFINITY, f64::max) - v.iter().copied().fold(f64::INFINITY, f64::min)
        }
        FigureKind::Mean => {
            if span > 0.0 {
                integral() / span
            } else {
                v[0]
            }
        }
        FigureKind::Rms => {
            if span > 0.0 {
                let sq: f64 = t
                    .windows(2)
                    .zip(v.windows(2))
                    .map(|(t, v)| 0.5 * (t[1] - t[0]) * (v[0] * v[0] + v[1] * v[1]))
                    .sum();
                (sq / span).sqrt()
            } else {
                v[0].abs()
            }
        }
    }
}

/// SEAT: Wd-weighted RMS of the seat over the floor, on a uniform grid
/// (linear interpolation where the run's steps were not uniform), after `settle` s.
pub fn seat_factor(times: &[f64], seat: &[f64], floor: &[f64], settle: f64) -> f64 {
    if times.len() < 3 {
        return f64::NAN;
    }
    let dt = times[1] - times[0];
    let n = ((times[times.len() - 1] - times[0]) / dt).floor() as usize + 1;
    let resample = |v: &[f64]| -> Vec<f64> {
        let mut k = 0;
        (0..n)
            .map(|i| {
                let t = times[0] + i as f64 * dt;
                while k + 2 < times.len() && times[k + 1] < t {
                    k += 1;
                }
                let w = ((t - times[k]) / (times[k + 1] - times[k])).clamp(0.0, 1.0);
                v[k] + w * (v[k + 1] - v[k])
            })
            .collect()
    };
    let settle = settle.max(5.0_f64.min(0.2 * (times[times.len() - 1] - times[0])));
    crate::weighting::wd_rms(&resample(seat), dt, settle) / crate::weighting::wd_rms(&resample(floor), dt, settle)
}

pub fn figures(s: &Scenario, r: &RunResult) -> Vec<FigureValue> {
    s.figures
        .iter()
        .map(|f| {
            let col = r.column(&f.port.name).expect("figures are recorded");
            let value = match &f.reference {
                Some(reference) => {
                    let floor = r.column(&reference.name).expect("references are recorded");
                    seat_factor(&r.times, &col, &floor, f.spec.after.unwrap_or(0.0))
                }
                None => figure_value(f.spec.kind, &r.times, &col, f.spec.after),
            } * f.spec.scale;
            FigureValue {
                name: f.spec.name.clone(),
                value,
                unit: f.spec.unit.clone(),
                paper: f.spec.paper,
                source: f.spec.source.clone(),
                class: f.spec.class,
                relative_distance: f.spec.paper.filter(|s| *s != 0.0).map(|s| (value - s) / s.abs()),
            }
        })
        .collect()
}

/// A column of `results.csv` and `results.parquet` (not `time`): its header,
/// the recorded variable's name (`instance.variable`, or `variable` for one
/// FMU run alone, as fmusim, fmpy and libcosim write them), and the unit of
/// its model description (its own or its declared type's), if it has one.
/// The units are not in the CSV header (a header `name [unit]` breaks
/// readers that look a column up by name): they are in `results.units.csv`,
/// in summary.json's `units`, and in results.parquet's field metadata.
#[derive(Debug, Clone, PartialEq)]
pub struct Column {
    pub name: String,
    pub unit: Option<String>,
}

impl Column {
    /// The column of a recorded port, headed `name`.
    pub fn of(s: &Scenario, port: &harness_system::scenario::Port, name: &str) -> Column {
        let inst = &s.instances[port.instance];
        let var = port.name.strip_prefix(&format!("{}.", inst.name)).unwrap_or(&port.name);
        let unit = real_unit(&inst.fmu.description, var).filter(|u| !u.is_empty());
        Column { name: name.to_string(), unit }
    }
}

/// The unit of the time column.
pub const TIME_UNIT: &str = "s";

/// `time` and its unit, then the columns and theirs.
fn with_time(columns: &[Column]) -> impl Iterator<Item = (&str, Option<&str>)> {
    std::iter::once(("time", Some(TIME_UNIT))).chain(columns.iter().map(|c| (c.name.as_str(), c.unit.as_deref())))
}

/// `results.units.csv`: the unit of every column of results.csv, in its
/// order, `time` first; a header `column,unit`, then one row per column, the
/// unit empty where the variable has none.
pub fn write_units(path: &Path, columns: &[Column]) -> std::io::Result<()> {
    let e = |e: csv::Error| std::io::Error::other(format!("writing {}: {e}", path.display()));
    let mut w = csv::WriterBuilder::new().terminator(csv::Terminator::Any(b'\n')).from_path(path).map_err(e)?;
    w.write_record(["column", "unit"]).map_err(e)?;
    for (name, unit) in with_time(columns) {
        w.write_record([name, unit.unwrap_or("")]).map_err(e)?;
    }
    w.flush().map_err(|x| std::io::Error::new(x.kind(), format!("writing {}: {x}", path.display())))
}

/// Rows per row group of results.parquet (and per Arrow record batch).
const PARQUET_ROWS: usize = 65_536;

/// `results.parquet`: the columns of results.csv (`time`, then `columns`),
/// DOUBLE, not nullable, with the same values (the rows read back from
/// results.csv); each field that has a unit carries it as the field
/// metadata `unit` (Arrow's schema in the file's `ARROW:schema`, which
/// pyarrow, pandas and polars read). Uncompressed, row groups of 65,536 rows.
pub fn write_parquet(path: &Path, columns: &[Column], r: &RunResult) -> Result<(), String> {
    use arrow_array::{ArrayRef, Float64Array, RecordBatch};
    use arrow_schema::{DataType, Field, Schema};
    let e = |e: &dyn std::fmt::Display| format!("writing {}: {e}", path.display());
    if columns.len() != r.columns.len() {
        return Err(e(&format!("{} columns named for the {} the run recorded", columns.len(), r.columns.len())));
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
    let file = std::fs::File::create(path).map_err(|x| e(&x))?;
    let mut w = parquet::arrow::ArrowWriter::try_new(file, schema.clone(), None).map_err(|x| e(&x))?;
    for (times, rows) in r.times.chunks(PARQUET_ROWS).zip(r.rows.chunks(PARQUET_ROWS)) {
        let mut arrays: Vec<ArrayRef> = Vec::with_capacity(1 + columns.len());
        arrays.push(std::sync::Arc::new(Float64Array::from(times.to_vec())));
        for k in 0..columns.len() {
            arrays.push(std::sync::Arc::new(Float64Array::from(rows.iter().map(|row| row[k]).collect::<Vec<f64>>())));
        }
        let batch = RecordBatch::try_new(schema.clone(), arrays).map_err(|x| e(&x))?;
        w.write(&batch).map_err(|x| e(&x))?;
        // One row group per batch.
        w.flush().map_err(|x| e(&x))?;
    }
    w.close().map_err(|x| e(&x))?;
    Ok(())
}

/// The unit of a Real variable, its own or its declared type's.
pub fn real_unit(md: &model_description::ModelDescription, var: &str) -> Option<String> {
    use model_description::{SimpleTypeKind, VariableKind};
    let v = md.variable(var)?;
    let VariableKind::Real(r) = &v.kind else { return None };
    r.unit.clone().or_else(|| {
        let t = v.kind.declared_type().and_then(|t| md.simple_type(t))?;
        match &t.kind {
            SimpleTypeKind::Real(t) => t.unit.clone(),
            _ => None,
        }
    })
}

fn header_text(columns: &[String]) -> std::io::Result<Vec<u8>> {
    let mut w = csv::WriterBuilder::new().terminator(csv::Terminator::Any(b'\n')).from_writer(Vec::new());
    w.write_field("time")
        .and_then(|()| {
            for c in columns {
                w.write_field(c)?;
            }
            w.write_record(None::<&[u8]>)
        })
        .map_err(|e| std::io::Error::other(e.to_string()))?;
    w.into_inner().map_err(|e| std::io::Error::other(e.to_string()))
}

/// A row of numbers: no cell needs quoting ([`crate::number_text`]).
fn write_row(w: &mut impl Write, row: &[f64]) -> std::io::Result<()> {
    let mut text = [0u8; crate::number_text::MAX_LEN];
    for (k, &v) in row.iter().enumerate() {
        if k > 0 {
            w.write_all(b",")?;
        }
        let n = crate::number_text::format(v, &mut text);
        w.write_all(&text[..n])?;
    }
    w.write_all(b"\n")
}

/// Rows per block handed to the writer thread; the writer flushes each block.
const BLOCK_ROWS: usize = 1024;
/// Blocks in all: one filled by the run, the others written or waiting.
const BLOCKS: usize = 3;

/// The blocks between the run and the writer thread: a mutex and a
/// condition variable (futexes, which allocate nothing; a channel's first
/// wait in a thread allocates).
struct Exchange {
    queues: std::sync::Mutex<Queues>,
    changed: std::sync::Condvar,
}

struct Queues {
    /// Blocks to write, oldest first.
    full: std::collections::VecDeque<Vec<f64>>,
    /// Blocks written, for the run to fill again.
    empty: Vec<Vec<f64>>,
    /// The run hands over no more blocks.
    closed: bool,
    /// The writer stopped at an error.
    failed: bool,
}

impl Exchange {
    fn lock(&self) -> std::sync::MutexGuard<'_, Queues> {
        // Neither side panics holding the lock.
        self.queues.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    fn wait<'a>(&self, q: std::sync::MutexGuard<'a, Queues>) -> std::sync::MutexGuard<'a, Queues> {
        self.changed.wait(q).unwrap_or_else(std::sync::PoisonError::into_inner)
    }
}

/// The writer thread: formats and writes the blocks as they come, flushing
/// after each, and gives them back.
fn write_blocks(mut sink: impl Write, width: usize, x: &Exchange) -> std::io::Result<()> {
    loop {
        let mut block = {
            let mut q = x.lock();
            loop {
                if let Some(b) = q.full.pop_front() {
                    break b;
                }
                if q.closed {
                    return sink.flush();
                }
                q = x.wait(q);
            }
        };
        let written =
            block.chunks_exact(width).try_for_each(|row| write_row(&mut sink, row)).and_then(|()| sink.flush());
        block.clear();
        let mut q = x.lock();
        q.empty.push(block);
        q.failed = written.is_err();
        x.changed.notify_all();
        drop(q);
        written?;
    }
}

/// `results.csv` written during a run: an [`Observer`] of
/// [`harness_master::Master::run_observed`].
/// The run's thread only copies each row into a block of plain f64s; a
/// writer thread (named `results`) formats and writes the blocks and gives
/// them back (three blocks, allocated here: a row allocates nothing). The
/// first row is on disk before `row` returns, then each block of 1,024 rows
/// is flushed once written: a run an FMU crashes leaves its rows up to about
/// then. A stream dropped unfinished (the run failed) writes the rows it
/// holds. An error of the writer (disk full) stops it and is returned, with
/// the file's name, by the next `row` that hands over a block, or by `finish`.
pub struct CsvStream {
    path: std::path::PathBuf,
    width: usize,
    block: Vec<f64>,
    rows: u64,
    exchange: std::sync::Arc<Exchange>,
    writer: Option<std::thread::JoinHandle<std::io::Result<()>>>,
}

/// The stream observes a run's rows.
impl Observer for CsvStream {
    fn row(&mut self, t: f64, values: &[f64]) -> std::io::Result<()> {
        CsvStream::row(self, t, values)
    }
}

impl CsvStream {
    /// Creates the file, writes the header (`time`, then the column headers)
    /// and starts the writer.
    pub fn create(path: &Path, columns: &[String]) -> std::io::Result<CsvStream> {
        let file = std::fs::File::create(path).map_err(|e| Self::error(path, e))?;
        Self::to_writer(path, Box::new(file), columns)
    }

    /// As [`CsvStream::create`], into `w`; `path` names it in errors.
    fn to_writer(path: &Path, w: Box<dyn Write + Send>, columns: &[String]) -> std::io::Result<CsvStream> {
        let width = 1 + columns.len();
        let mut sink = std::io::BufWriter::with_capacity(1 << 16, w);
        sink.write_all(&header_text(columns)?).map_err(|e| Self::error(path, e))?;
        let mut empty = Vec::with_capacity(BLOCKS);
        empty.extend((1..BLOCKS).map(|_| Vec::with_capacity(BLOCK_ROWS * width)));
        let exchange = std::sync::Arc::new(Exchange {
            queues: std::sync::Mutex::new(Queues {
                full: std::collections::VecDeque::with_capacity(BLOCKS),
                empty,
                closed: false,
                failed: false,
            }),
            changed: std::sync::Condvar::new(),
        });
        let x = exchange.clone();
        let writer = std::thread::Builder::new()
            .name("results".into())
            .spawn(move || write_blocks(sink, width, &x))
            .map_err(|e| Self::error(path, e))?;
        Ok(CsvStream {
            path: path.to_path_buf(),
            width,
            block: Vec::with_capacity(BLOCK_ROWS * width),
            rows: 0,
            exchange,
            writer: Some(writer),
        })
    }

    fn error(path: &Path, e: std::io::Error) -> std::io::Error {
        std::io::Error::new(e.kind(), format!("writing {}: {e}", path.display()))
    }

    pub fn row(&mut self, t: f64, values: &[f64]) -> std::io::Result<()> {
        assert_eq!(1 + values.len(), self.width, "a row of {} values for {} columns", values.len(), self.width - 1);
        self.block.push(t);
        self.block.extend_from_slice(values);
        self.rows += 1;
        if self.rows == 1 {
            // On disk before the run steps.
            self.hand_over(BLOCKS)
        } else if self.block.len() == BLOCK_ROWS * self.width {
            self.hand_over(1)
        } else {
            Ok(())
        }
    }

    /// Hands the block to the writer and takes an empty one once `written`
    /// blocks are written and waiting (the writer may be behind). A writer
    /// that stopped: its error.
    fn hand_over(&mut self, written: usize) -> std::io::Result<()> {
        let x = self.exchange.clone();
        let mut q = x.lock();
        q.full.push_back(std::mem::take(&mut self.block));
        x.changed.notify_all();
        while q.empty.len() < written && !q.failed {
            q = x.wait(q);
        }
        if q.failed {
            drop(q);
            return self.close();
        }
        self.block = q.empty.pop().expect("waited for");
        Ok(())
    }

    /// Hands over the rows held, ends the writer and returns its error, if any.
    fn close(&mut self) -> std::io::Result<()> {
        let Some(writer) = self.writer.take() else { return Ok(()) };
        let mut q = self.exchange.lock();
        if !self.block.is_empty() {
            q.full.push_back(std::mem::take(&mut self.block));
        }
        q.closed = true;
        self.exchange.changed.notify_all();
        drop(q);
        match writer.join() {
            Ok(Ok(())) => Ok(()),
            Ok(Err(e)) => Err(Self::error(&self.path, e)),
            Err(_) => Err(Self::error(&self.path, std::io::Error::other("the writer thread panicked"))),
        }
    }

    pub fn finish(mut self) -> std::io::Result<()> {
        self.close()
    }
}

impl Drop for CsvStream {
    /// A run that failed: its rows are written all the same.
    fn drop(&mut self) {
        let _ = self.close();
    }
}

/// The rows of a `results.csv` (as [`CsvStream`] or [`write_csv`] wrote
/// it) into `r.times` and `r.rows`, for the figures and plots after a run.
pub fn read_rows(path: &Path, r: &mut RunResult) -> std::io::Result<()> {
    use std::io::BufRead;
    let bad = |line: usize, what: String| {
        std::io::Error::new(std::io::ErrorKind::InvalidData, format!("{}:{line}: {what}", path.display()))
    };
    let mut lines = std::io::BufReader::new(std::fs::File::open(path)?).lines();
    let header = lines.next().transpose()?.unwrap_or_default();
    let n = header.split(',').count().saturating_sub(1);
    if n != r.columns.len() {
        return Err(bad(1, format!("{n} columns; the run recorded {}", r.columns.len())));
    }
    r.times.clear();
    r.rows.clear();
    for (i, line) in lines.enumerate() {
        let line = line?;
        let mut cells = line.split(',').map(|c| c.parse::<f64>());
        let t = cells.next().and_then(Result::ok).ok_or_else(|| bad(i + 2, "no time".into()))?;
        let row: Vec<f64> = cells.map(|c| c.unwrap_or(f64::NAN)).collect();
        if row.len() != n {
            return Err(bad(i + 2, format!("{} values, {n} expected", row.len())));
        }
        r.times.push(t);
        r.rows.push(row);
    }
    Ok(())
}

/// `results.csv` of a run kept in memory (the in-process reference), in the
/// format of [`CsvStream`]; `r.columns` are the column headers.
pub fn write_csv(path: &Path, r: &RunResult) -> std::io::Result<()> {
    let mut w = std::io::BufWriter::with_capacity(1 << 16, std::fs::File::create(path)?);
    w.write_all(&header_text(&r.columns)?)?;
    let mut row = Vec::new();
    for (t, values) in r.times.iter().zip(&r.rows) {
        row.clear();
        row.push(*t);
        row.extend_from_slice(values);
        write_row(&mut w, &row)?;
    }
    w.flush()
}

#[derive(Serialize)]
struct LedgerJson {
    instance: String,
    injected: f64,
    stored: f64,
    dissipated: f64,
    /// injected - stored - dissipated
    defect: f64,
}

#[derive(Serialize)]
struct BondJson {
    bond: String,
    energy_a: f64,
    energy_b: f64,
    /// energy_a + energy_b: what the coupling created (+) or lost (-).
    defect: f64,
    /// Energy the bond carried in either direction.
    carried: f64,
}

#[derive(Serialize)]
struct Summary<'a> {
    scenario: String,
    description: &'a str,
    algorithm: String,
    step: f64,
    stop: f64,
    order: &'a [String],
    figures: &'a [FigureValue],
    ledger: Vec<LedgerJson>,
    bonds: Vec<BondJson>,
    /// Per bond: the sum over steps of each step's |defect| (what the adaptive step bounds).
    bond_defect_abs: &'a [f64],
    /// Algebraic loops solved by fixed-point iteration, with the work it took.
    loops: &'a [String],
    loop_solves: u64,
    loop_iterations: u64,
    steps: u64,
    rejected: u64,
    retried: u64,
    wall_seconds: f64,
    /// The unit of each column of results.csv, in its order (`null`: none).
    #[serde(skip_serializing_if = "Option::is_none")]
    units: Option<Units<'a>>,
}

/// The columns' units as a JSON object in the columns' order.
struct Units<'a>(&'a [Column]);

impl Serialize for Units<'_> {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        let mut m = serializer.serialize_map(Some(1 + self.0.len()))?;
        for (name, unit) in with_time(self.0) {
            m.serialize_entry(name, &unit)?;
        }
        m.end()
    }
}

/// summary.json; `columns`: those of the results.csv written beside it
/// (`units` in the file), none for a run that wrote no results.csv (a
/// sweep's variant).
pub fn write_summary(
    path: &Path,
    s: &Scenario,
    r: &RunResult,
    figures: &[FigureValue],
    columns: Option<&[Column]>,
) -> std::io::Result<()> {
    let summary = Summary {
        scenario: s.path.display().to_string(),
        description: &s.description,
        algorithm: format!("{:?}", s.experiment.algorithm),
        step: s.experiment.step,
        stop: s.experiment.stop,
        order: &r.order,
        figures,
        ledger: r
            .ledger
            .iter()
            .map(|(n, i, st, d)| LedgerJson {
                instance: n.clone(),
                injected: *i,
                stored: *st,
                dissipated: *d,
                defect: i - st - d,
            })
            .collect(),
        bonds: r
            .bond_energy
            .iter()
            .map(|(n, a, b, c)| BondJson { bond: n.clone(), energy_a: *a, energy_b: *b, defect: a + b, carried: *c })
            .collect(),
        bond_defect_abs: &r.bond_defect_abs,
        loops: &r.loops,
        loop_solves: r.loop_solves,
        loop_iterations: r.loop_iterations,
        steps: r.steps,
        rejected: r.rejected,
        retried: r.retried,
        wall_seconds: r.wall_seconds,
        units: columns.map(Units),
    };
    std::fs::write(path, serde_json::to_string_pretty(&summary)? + "\n")
}

fn si(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let a = v.abs();
    if (1e-3..1e4).contains(&a) {
        format!("{v:.4}")
    } else {
        format!("{v:.4e}")
    }
}

/// The report printed after a run.
pub fn report(s: &Scenario, r: &RunResult, figures: &[FigureValue]) -> String {
    let mut out = String::new();
    out.push_str(&format!(
        "scenario {} ({:?}, step {} s, {} steps",
        s.name, s.experiment.algorithm, s.experiment.step, r.steps
    ));
    if r.rejected + r.retried > 0 {
        out.push_str(&format!(", {} rejected, {} retried", r.rejected, r.retried));
    }
    out.push_str(&format!(", {:.3} s wall)\n", r.wall_seconds));
    if !figures.is_empty() {
        out.push_str(&format!(
            "{:<44} {:>14} {:<6} {:>12} {:>9}  {:<18}  {}\n",
            "figure", "ours", "unit", "paper", "distance", "class", "source"
        ));
        for f in figures {
            out.push_str(&format!(
                "{:<44} {:>14} {:<6} {:>12} {:>9}  {:<18}  {}\n",
                f.name,
                si(f.value),
                f.unit,
                f.paper.map_or("-".into(), si),
                f.relative_distance.map_or("-".into(), |d| format!("{:+.1}%", 100.0 * d)),
                f.class.map_or("-".into(), |c| c.to_string()),
                f.source
            ));
        }
    }
    if !r.ledger.is_empty() {
        out.push_str(&format!(
            "{:<22} {:>13} {:>13} {:>13} {:>13}\n",
            "energy ledger [J]", "injected", "stored", "dissipated", "defect"
        ));
        for (n, i, st, d) in &r.ledger {
            out.push_str(&format!("{:<22} {:>13} {:>13} {:>13} {:>13}\n", n, si(*i), si(*st), si(*d), si(i - st - d)));
        }
    }
    if !r.bond_energy.is_empty() {
        out.push_str(&format!(
            "{:<22} {:>13} {:>13} {:>13} {:>13}\n",
            "power bond [J]", "side a", "side b", "defect", "carried"
        ));
        for (n, a, b, c) in &r.bond_energy {
            out.push_str(&format!("{:<22} {:>13} {:>13} {:>13} {:>13}\n", n, si(*a), si(*b), si(a + b), si(*c)));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::{Arc, Mutex};

    /// A file that takes `room` bytes, then reports a full disk.
    struct Disk {
        bytes: Arc<Mutex<Vec<u8>>>,
        room: usize,
    }

    impl Write for Disk {
        fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
            let mut bytes = self.bytes.lock().unwrap();
            if bytes.len() + buf.len() > self.room {
                return Err(std::io::Error::new(std::io::ErrorKind::StorageFull, "no space left on device"));
            }
            bytes.extend_from_slice(buf);
            Ok(buf.len())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    fn stream(room: usize) -> (CsvStream, Arc<Mutex<Vec<u8>>>) {
        let bytes = Arc::new(Mutex::new(Vec::new()));
        let disk = Disk { bytes: bytes.clone(), room };
        let s =
            CsvStream::to_writer(Path::new("out/results.csv"), Box::new(disk), &["a".into(), "b, c".into()]).unwrap();
        (s, bytes)
    }

    /// Rows with numbers of every size, and the file as std's `{}` and
    /// `{:e}` write them (whichever is shorter where `{}` has a run of zeros).
    fn rows(n: usize) -> (Vec<[f64; 3]>, String) {
        let std_text = |v: f64| {
            let (a, b) = (format!("{v}"), format!("{v:e}"));
            if a.contains("00") && b.len() < a.len() {
                b
            } else {
                a
            }
        };
        let mut text = "time,a,\"b, c\"\n".to_string();
        let rows: Vec<[f64; 3]> = (0..n)
            .map(|i| {
                let x = i as f64;
                [x * 1e-4, (x * 0.37).sin() * 10f64.powi(i as i32 % 40 - 20), -1.0 / (1.0 + x)]
            })
            .collect();
        for r in &rows {
            text.push_str(&r.iter().map(|&v| std_text(v)).collect::<Vec<_>>().join(","));
            text.push('\n');
        }
        (rows, text)
    }

    #[test]
    fn the_stream_writes_every_row_in_order_across_blocks() {
        for n in [0, 1, 2, BLOCK_ROWS, BLOCK_ROWS + 1, BLOCK_ROWS + 2, 5 * BLOCK_ROWS + 17] {
            let (s, bytes) = stream(usize::MAX);
            let mut s = s;
            let (rows, expected) = rows(n);
            for r in &rows {
                s.row(r[0], &r[1..]).unwrap();
            }
            s.finish().unwrap();
            assert_eq!(String::from_utf8(bytes.lock().unwrap().clone()).unwrap(), expected, "{n} rows");
        }
    }

    #[test]
    fn the_first_row_is_on_disk_before_the_second_comes() {
        let (mut s, bytes) = stream(usize::MAX);
        s.row(0.0, &[1.5, 2.0]).unwrap();
        assert_eq!(String::from_utf8(bytes.lock().unwrap().clone()).unwrap(), "time,a,\"b, c\"\n0,1.5,2\n");
        s.finish().unwrap();
    }

    #[test]
    fn a_stream_dropped_unfinished_writes_its_rows() {
        let (mut s, bytes) = stream(usize::MAX);
        let (rows, expected) = rows(3 * BLOCK_ROWS + 5);
        for r in &rows {
            s.row(r[0], &r[1..]).unwrap();
        }
        drop(s);
        assert_eq!(String::from_utf8(bytes.lock().unwrap().clone()).unwrap(), expected);
    }

    /// A full disk under the writer thread: the error reaches the run, with
    /// the file's name, by a later row or by finish; the rows before it are
    /// on disk.
    #[test]
    fn a_full_disk_is_reported_with_the_file_name() {
        let (rows, expected) = rows(10 * BLOCK_ROWS);
        for room in [expected.len() / 2, 200] {
            let (mut s, bytes) = stream(room);
            let error = rows.iter().find_map(|r| s.row(r[0], &r[1..]).err()).or_else(|| s.finish().err());
            let error = error.expect("the full disk is reported");
            assert_eq!(error.kind(), std::io::ErrorKind::StorageFull);
            assert!(error.to_string().starts_with("writing out/results.csv: no space left"), "{error}");
            let written = String::from_utf8(bytes.lock().unwrap().clone()).unwrap();
            assert!(expected.starts_with(&written) && written.len() <= room, "{} bytes of {room}", written.len());
        }
    }

    /// The disk fills while the header and first row are written.
    #[test]
    fn a_full_disk_at_the_first_row_is_reported_there() {
        let (mut s, _) = stream(10);
        let error = s.row(0.0, &[1.0, 2.0]).unwrap_err();
        assert!(error.to_string().starts_with("writing out/results.csv: no space left"), "{error}");
    }
}
