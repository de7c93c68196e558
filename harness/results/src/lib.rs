//! Results of a run: the CSV of recorded signals ([`CsvStream`],
//! [`read_rows`]), results.parquet ([`write_parquet`]), the figures beside
//! the papers', the energy ledger, and summary.json; with the frequency
//! weighting of the seat figures ([`weighting`]), the text of numbers
//! ([`number_text`]), the plots ([`plot`]) and report.html ([`html`]).

pub mod html;
pub mod number_text;
mod parquet_file;
pub mod plot;
mod results_csv;
pub mod signal;
pub mod weighting;

pub use parquet_file::{write_parquet, ParquetWriteError};
pub use results_csv::{read_rows, write_csv, CsvStream};

use harness_master::RunResult;
use harness_system::scenario::{FigureKind, PaperClass, Scenario};
use serde::Serialize;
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

/// The unit of a Real variable, its own or its declared type's.
pub fn real_unit(md: &model_description::ModelDescription, var: &str) -> Option<String> {
    md.real_unit(var).map(str::to_string)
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
    /// `algorithm = "one-ode"`: the joint integrator's accepted and rejected
    /// steps and the joint events it handled.
    #[serde(skip_serializing_if = "Option::is_none")]
    one_ode: Option<OneOdeJson>,
    wall_seconds: f64,
    /// The unit of each column of results.csv, in its order (`null`: none).
    #[serde(skip_serializing_if = "Option::is_none")]
    units: Option<Units<'a>>,
}

/// summary.json's `one_ode`.
#[derive(Serialize)]
struct OneOdeJson {
    steps: u64,
    rejected: u64,
    events: u64,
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
        one_ode: r.one_ode.map(|(steps, rejected, events)| OneOdeJson { steps, rejected, events }),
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
