//! Results of a run: the CSV of recorded signals, the figures beside the
//! papers', the energy ledger, and summary.json.

use crate::master::RunResult;
use crate::scenario::{FigureKind, PaperClass, Scenario};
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

/// The header cell of a recorded column: `name [unit]` when the variable
/// has a unit (its own or its declared type's), as fmpy titles its plots,
/// else `name`; the time column is `time`, as fmpy and fmusim name it.
/// Readers that look columns up by variable name strip the ` [unit]`
/// suffix (docs/architecture.md, "results.csv").
pub fn column_header(s: &Scenario, port: &crate::scenario::Port, name: &str) -> String {
    let inst = &s.instances[port.instance];
    let var = port.name.strip_prefix(&format!("{}.", inst.name)).unwrap_or(&port.name);
    match real_unit(&inst.fmu.description, var) {
        Some(u) if !u.is_empty() => format!("{name} [{u}]"),
        _ => name.to_string(),
    }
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

/// A number as its shortest text that reads back to the same f64: Rust's
/// shortest round-trip digits, in positional (`0.25`, `120`) or exponent
/// (`1.5e-7`) notation, whichever is shorter. Formatted on the stack.
fn write_number<W: std::io::Write>(w: &mut csv::Writer<W>, v: f64) -> csv::Result<()> {
    let mut a = [0u8; 400];
    let mut c = std::io::Cursor::new(&mut a[..]);
    if write!(c, "{v}").is_err() {
        return w.write_field(v.to_string());
    }
    let la = c.position() as usize;
    // The exponent form is shorter only where the positional one has a run
    // of zeros ("0.00012", "1200000"): only then is it written too.
    if a[..la].windows(2).any(|z| z == b"00") {
        let mut b = [0u8; 32];
        let mut c = std::io::Cursor::new(&mut b[..]);
        if write!(c, "{v:e}").is_ok() && (c.position() as usize) < la {
            let lb = c.position() as usize;
            return w.write_field(&b[..lb]);
        }
    }
    w.write_field(&a[..la])
}

fn csv_writer(path: &Path) -> std::io::Result<csv::Writer<std::fs::File>> {
    Ok(csv::WriterBuilder::new()
        .terminator(csv::Terminator::Any(b'\n'))
        .buffer_capacity(1 << 16)
        .from_writer(std::fs::File::create(path)?))
}

fn write_header<W: std::io::Write>(w: &mut csv::Writer<W>, columns: &[String]) -> csv::Result<()> {
    w.write_field("time")?;
    for c in columns {
        w.write_field(c)?;
    }
    w.write_record(None::<&[u8]>)
}

fn write_row<W: std::io::Write>(w: &mut csv::Writer<W>, t: f64, values: &[f64]) -> csv::Result<()> {
    write_number(w, t)?;
    for &v in values {
        write_number(w, v)?;
    }
    w.write_record(None::<&[u8]>)
}

fn io(e: csv::Error) -> std::io::Error {
    match e.into_kind() {
        csv::ErrorKind::Io(e) => e,
        k => std::io::Error::other(format!("{k:?}")),
    }
}

/// `results.csv` written row by row during a run ([`crate::master::Master::run_to`]),
/// through the `csv` crate's 64 KiB buffer: a row costs its number
/// formatting (on the stack, no allocation). Flushed after the first row and
/// every 1,024 rows, so that a run an FMU crashes leaves its rows up to about then.
pub struct CsvStream {
    w: csv::Writer<std::fs::File>,
    rows: u64,
}

impl CsvStream {
    /// Creates the file and writes the header (`time`, then the column headers).
    pub fn create(path: &Path, columns: &[String]) -> std::io::Result<CsvStream> {
        let mut w = csv_writer(path)?;
        write_header(&mut w, columns).map_err(io)?;
        Ok(CsvStream { w, rows: 0 })
    }

    pub fn row(&mut self, t: f64, values: &[f64]) -> std::io::Result<()> {
        write_row(&mut self.w, t, values).map_err(io)?;
        self.rows += 1;
        if self.rows % 1024 == 1 {
            self.w.flush()?;
        }
        Ok(())
    }

    pub fn finish(mut self) -> std::io::Result<()> {
        self.w.flush()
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
    let mut w = csv_writer(path)?;
    write_header(&mut w, &r.columns).map_err(io)?;
    for (t, row) in r.times.iter().zip(&r.rows) {
        write_row(&mut w, *t, row).map_err(io)?;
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
}

pub fn write_summary(path: &Path, s: &Scenario, r: &RunResult, figures: &[FigureValue]) -> std::io::Result<()> {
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
