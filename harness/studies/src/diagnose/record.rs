//! The measured record: a CSV file with a header, `time` first and strictly
//! increasing, then `instance.variable` columns. Reading checks every cell;
//! [`classify`] resolves the columns against a scenario into driving and
//! measured ones. Every error names the file, the line and the column.

use harness_system::scenario::Scenario;
use model_description::{Causality, ReplayAnnotation};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// At least this many samples (the held-out part needs some of its own).
pub const MIN_SAMPLES: usize = 20;

/// A record error: file, line (1 = header; 0 = the file as a whole), column
/// (1-based; 0 = the whole line), what is wrong.
#[derive(Debug, Clone, thiserror::Error)]
#[error("{file}:{line}:{column}: {message}")]
pub struct RecordError {
    pub file: String,
    pub line: usize,
    pub column: usize,
    pub message: String,
}

/// A record as read: times and one vector per column (not `time`).
#[derive(Debug, Clone)]
pub struct Record {
    pub path: PathBuf,
    pub times: Vec<f64>,
    pub columns: Vec<String>,
    /// The unit a header gives a column (`name [unit]`, as fmpy titles its
    /// plots; results.csv has plain names), if any.
    pub units: Vec<Option<String>>,
    pub data: Vec<Vec<f64>>,
    /// The file line of each sample (for error messages).
    pub lines: Vec<usize>,
}

fn error(path: &Path, line: usize, column: usize, message: impl Into<String>) -> RecordError {
    RecordError { file: path.display().to_string(), line, column, message: message.into() }
}

impl Record {
    pub fn column(&self, name: &str) -> Option<&[f64]> {
        self.columns.iter().position(|c| c == name).map(|i| self.data[i].as_slice())
    }
}

/// A header cell: `name [unit]` (fmpy's plot titles) or `name`
/// (results.csv's form).
fn name_and_unit(cell: &str) -> (String, Option<String>) {
    match cell.strip_suffix(']').and_then(|c| c.rsplit_once(" [")) {
        Some((name, unit)) => (name.trim().to_string(), Some(unit.trim().to_string())),
        None => (cell.to_string(), None),
    }
}

/// The rows of a record's text as csv reads them, each with its line (1 =
/// the first), lines of whitespace alone skipped.
struct Rows<'a> {
    text: &'a str,
    reader: csv::Reader<&'a [u8]>,
    record: csv::StringRecord,
}

impl<'a> Rows<'a> {
    fn new(text: &'a str) -> Rows<'a> {
        // Lines end at LF alone, as str::lines ends them: a CRLF line's last
        // cell keeps its CR, which the cells' trim removes.
        let reader = csv::ReaderBuilder::new()
            .has_headers(false)
            .flexible(true)
            .terminator(csv::Terminator::Any(b'\n'))
            .from_reader(text.as_bytes());
        Rows { text, reader, record: csv::StringRecord::new() }
    }

    /// The next row and its line; None at the end.
    fn next(&mut self, path: &Path) -> Result<Option<(usize, &csv::StringRecord)>, RecordError> {
        loop {
            let at = self.reader.position().clone();
            match self.reader.read_record(&mut self.record) {
                Ok(true) => {}
                Ok(false) => return Ok(None),
                Err(e) => {
                    return Err(error(
                        path,
                        e.position().map_or(at.line(), csv::Position::line) as usize,
                        0,
                        e.to_string(),
                    ))
                }
            }
            // csv's position of a row is where it began reading it, before
            // the empty lines it skips.
            let p = self.record.position().unwrap_or(&at);
            let from = &self.text[p.byte() as usize..];
            let skipped = from.len() - from.trim_start_matches('\n').len();
            let line = p.line() as usize + skipped;
            let raw = from[skipped..].split('\n').next().unwrap_or("");
            if !raw.trim().is_empty() {
                return Ok(Some((line, &self.record)));
            }
        }
    }
}

/// The header's cells (name and unit each), checked: `time` [s] first, at
/// least one column besides, every name given once.
fn header(path: &Path, row: &csv::StringRecord) -> Result<Vec<(String, Option<String>)>, RecordError> {
    let cells: Vec<(String, Option<String>)> = row.iter().map(|s| name_and_unit(s.trim().trim_matches('"'))).collect();
    let names: Vec<&String> = cells.iter().map(|c| &c.0).collect();
    if names[0] != "time" {
        return Err(error(path, 1, 1, format!("the first column must be 'time' [s]; found '{}'", names[0])));
    }
    if let Some(unit) = cells[0].1.as_ref().filter(|u| *u != "s") {
        return Err(error(path, 1, 1, format!("'time [{unit}]': the time column is in seconds")));
    }
    if names.len() < 2 {
        return Err(error(path, 1, 0, "no column besides 'time'"));
    }
    let mut seen = BTreeSet::new();
    for (k, n) in names.iter().enumerate().skip(1) {
        if n.is_empty() {
            return Err(error(path, 1, k + 1, "empty column name"));
        }
        if *n == "time" {
            return Err(error(path, 1, k + 1, "a second 'time' column"));
        }
        if !seen.insert(n.as_str()) {
            return Err(error(path, 1, k + 1, format!("column '{n}' appears twice")));
        }
    }
    Ok(cells)
}

/// The number in a cell of column `what`: finite.
fn number(path: &Path, line: usize, column: usize, cell: &str, what: &str) -> Result<f64, RecordError> {
    if cell.is_empty() {
        return Err(error(path, line, column, format!("empty cell in column '{what}'")));
    }
    let v: f64 =
        cell.parse().map_err(|_| error(path, line, column, format!("'{cell}' in column '{what}' is not a number")))?;
    if !v.is_finite() {
        return Err(error(
            path,
            line,
            column,
            format!("{cell} in column '{what}': only finite numbers are allowed (NaN and infinity are not)"),
        ));
    }
    Ok(v)
}

/// Reads and checks a record: the header, `time` first, every cell a finite
/// number, time strictly increasing, at least [`MIN_SAMPLES`] rows.
pub fn read(path: &Path) -> Result<Record, RecordError> {
    let text = std::fs::read_to_string(path).map_err(|e| error(path, 0, 0, format!("cannot read: {e}")))?;
    let mut rows = Rows::new(&text);
    let (_, first) = rows
        .next(path)?
        .ok_or_else(|| error(path, 1, 0, "the file is empty: expected a header row starting with 'time'"))?;
    let cells = header(path, first)?;
    let names: Vec<String> = cells.iter().map(|c| c.0.clone()).collect();
    let mut rec = Record {
        path: path.to_path_buf(),
        times: Vec::new(),
        columns: names[1..].to_vec(),
        units: cells[1..].iter().map(|c| c.1.clone()).collect(),
        data: vec![Vec::new(); names.len() - 1],
        lines: Vec::new(),
    };
    while let Some((line, row)) = rows.next(path)? {
        if row.len() != names.len() {
            return Err(error(
                path,
                line,
                row.len().min(names.len()) + 1,
                format!("{} cells where the header has {}", row.len(), names.len()),
            ));
        }
        for (k, cell) in row.iter().enumerate() {
            let v = number(path, line, k + 1, cell.trim(), &names[k])?;
            if k > 0 {
                rec.data[k - 1].push(v);
                continue;
            }
            if let Some(&prev) = rec.times.last() {
                if v <= prev {
                    return Err(error(
                        path,
                        line,
                        1,
                        format!("time {v} s is not after the previous row's {prev} s: time must increase strictly"),
                    ));
                }
            }
            rec.times.push(v);
        }
        rec.lines.push(line);
    }
    if rec.times.len() < MIN_SAMPLES {
        let last = rec.lines.last().copied().unwrap_or(1);
        return Err(error(path, last, 0, format!("{} samples; at least {MIN_SAMPLES} are needed", rec.times.len())));
    }
    Ok(rec)
}

/// An instance replaced by the record: a source (no connected input) that
/// declares how it is replayed (docs/annotations.md), one of whose replay
/// outputs the record holds.
#[derive(Debug, Clone)]
pub struct Driving {
    pub instance: String,
    /// The column used: the replay's signal (order 0), rate (1) or acceleration (2).
    pub column: String,
    pub order: usize,
    pub replay: ReplayAnnotation,
    /// Other columns of that instance in the record (not compared).
    pub also: Vec<String>,
}

/// What each column of the record is, against a scenario.
#[derive(Debug, Clone)]
pub struct Roles {
    pub driving: Vec<Driving>,
    /// Measured columns (outputs of non-source instances), in record order.
    pub measured: Vec<String>,
    /// Indices of the record samples inside [start, stop] of the experiment
    /// (the record's own end when it is shorter).
    pub window: std::ops::Range<usize>,
    /// The record's last time when it ends before the scenario's stop: the
    /// diagnosis runs over the record's own span.
    pub stop: Option<f64>,
}

/// The source instances of a scenario: no connected input.
pub fn sources(s: &Scenario) -> Vec<usize> {
    (0..s.instances.len()).filter(|&i| !s.connections.iter().any(|c| c.to.instance == i)).collect()
}

/// The replay outputs of a declaration, by order (signal, rate, acceleration).
fn replay_outputs(r: &ReplayAnnotation) -> [Option<&str>; 3] {
    [Some(r.signal.as_str()), r.rate.as_deref(), r.acceleration.as_deref()]
}

/// Resolves the columns: driving (outputs of a source that declares a
/// replay) and measured (other outputs).
pub fn classify(rec: &Record, s: &Scenario) -> Result<Roles, RecordError> {
    let path = &rec.path;
    let src = sources(s);
    let mut driving: Vec<Driving> = Vec::new();
    let mut measured = Vec::new();
    for (k, name) in rec.columns.iter().enumerate() {
        let col = k + 2;
        let (inst, var) = name
            .split_once('.')
            .ok_or_else(|| error(path, 1, col, format!("column '{name}' is not of the form instance.variable")))?;
        let i = s.instances.iter().position(|x| x.name == inst).ok_or_else(|| {
            error(
                path,
                1,
                col,
                format!(
                    "column '{name}' matches nothing: no instance '{inst}' in {} (instances: {})",
                    s.path.display(),
                    s.instances.iter().map(|x| x.name.as_str()).collect::<Vec<_>>().join(", ")
                ),
            )
        })?;
        let v = s.instances[i].fmu.variable(var).ok_or_else(|| {
            error(
                path,
                1,
                col,
                format!(
                    "column '{name}' matches nothing: {inst} ({}) has no variable '{var}'",
                    s.instances[i].fmu_path.display()
                ),
            )
        })?;
        if let Some(unit) = &rec.units[k] {
            let declared = harness_results::real_unit(&s.instances[i].fmu.description, var).unwrap_or_default();
            if *unit != declared {
                return Err(error(
                    path,
                    1,
                    col,
                    format!(
                        "column '{name} [{unit}]': {name} is in {} in {}; a record holds each variable in the model's own unit",
                        if declared.is_empty() { "no unit" } else { declared.as_str() },
                        s.instances[i].fmu_path.display()
                    ),
                ));
            }
        }
        if v.causality != Causality::Output {
            return Err(error(
                path,
                1,
                col,
                format!(
                    "column '{name}' matches nothing a record can hold: '{var}' is a {:?} variable, not an output",
                    v.causality
                ),
            ));
        }
        if src.contains(&i) {
            let fmu = &s.instances[i].fmu;
            let replay = fmu.description.harvest_annotations().and_then(|t| t.replay.clone());
            let order = replay.as_ref().and_then(|r| replay_outputs(r).iter().position(|o| *o == Some(var)));
            let (Some(replay), Some(order)) = (replay.clone(), order) else {
                let how = match &replay {
                    Some(r) => format!(
                        "it replays from {}",
                        replay_outputs(r).iter().flatten().copied().collect::<Vec<_>>().join(", ")
                    ),
                    None => "its FMU declares no replay".to_string(),
                };
                return Err(error(
                    path,
                    1,
                    col,
                    format!(
                        "column '{name}' drives source instance '{inst}' ({}), but {how}",
                        s.instances[i].fmu_path.display()
                    ),
                ));
            };
            match driving.iter_mut().find(|d| d.instance == inst) {
                Some(d) if order < d.order => {
                    d.also.push(std::mem::replace(&mut d.column, name.clone()));
                    d.order = order;
                }
                Some(d) => d.also.push(name.clone()),
                None => driving.push(Driving {
                    instance: inst.to_string(),
                    column: name.clone(),
                    order,
                    replay,
                    also: Vec::new(),
                }),
            }
        } else {
            measured.push(name.clone());
        }
    }
    check_driven(path, s, &src, &driving)?;
    if measured.is_empty() {
        return Err(error(path, 1, 0, "no measured column: every column drives a source, nothing is compared"));
    }
    let (window, stop) = window(rec, s)?;
    Ok(Roles { driving, measured, window, stop })
}

/// Every source output the scenario connects is driven by a column of the
/// record (one of the outputs its replay declares).
fn check_driven(path: &Path, s: &Scenario, src: &[usize], driving: &[Driving]) -> Result<(), RecordError> {
    // Every connected source output must be driven.
    let mut missing = BTreeSet::new();
    for c in &s.connections {
        if src.contains(&c.from.instance) {
            let inst = &s.instances[c.from.instance].name;
            let var = c.from.name.split_once('.').map_or("", |x| x.1);
            let driven = driving.iter().any(|d| &d.instance == inst && replay_outputs(&d.replay).contains(&Some(var)));
            if !driven {
                missing.insert(c.from.name.clone());
            }
        }
    }
    if !missing.is_empty() {
        return Err(error(
            path,
            1,
            0,
            format!("the record lacks the source output(s) the scenario connects: {} (a record must drive every connected source with one of the outputs its replay declares)", missing.into_iter().collect::<Vec<_>>().join(", ")),
        ));
    }
    Ok(())
}

/// The record's samples inside the experiment, and the record's last time
/// when it ends before the scenario's stop.
fn window(rec: &Record, s: &Scenario) -> Result<(std::ops::Range<usize>, Option<f64>), RecordError> {
    let path = &rec.path;
    let e = &s.experiment;
    let tol = 1e-9 * (1.0 + e.stop.abs());
    let first = rec.times[0];
    let last = *rec.times.last().expect("MIN_SAMPLES rows");
    if first > e.start + tol {
        return Err(error(
            path,
            rec.lines[0],
            1,
            format!("the record starts at {first} s, after the scenario's start {} s", e.start),
        ));
    }
    let stop = (last < e.stop - tol).then_some(last);
    let end = stop.unwrap_or(e.stop);
    let lo = rec.times.iter().position(|&t| t >= e.start - tol).unwrap_or(0);
    let hi = rec.times.iter().rposition(|&t| t <= end + tol).map_or(rec.times.len(), |k| k + 1);
    if hi - lo < MIN_SAMPLES {
        return Err(error(
            path,
            rec.lines[lo.min(rec.lines.len() - 1)],
            1,
            format!(
                "{} samples inside the experiment [{}, {end}] s; at least {MIN_SAMPLES} are needed",
                hi - lo,
                e.start
            ),
        ));
    }
    Ok((lo..hi, stop))
}

/// Rows added before the first and after the last sample.
pub const PAD_ROWS: usize = 8;

/// Extends a table by [`PAD_ROWS`] rows at each end on the parabola through
/// the three samples there: the unit's spline is clamped to zero slope at its
/// ends, and the clamp's error decays by about 0.27 per row, so that inside
/// the record the spline's slope is the data's, not zero.
pub fn pad(rows: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let n = rows.len();
    if n < 3 {
        return rows.to_vec();
    }
    let parabola = |p: [(f64, f64); 3], t: f64| -> f64 {
        let [(t0, y0), (t1, y1), (t2, y2)] = p;
        y0 * (t - t1) * (t - t2) / ((t0 - t1) * (t0 - t2))
            + y1 * (t - t0) * (t - t2) / ((t1 - t0) * (t1 - t2))
            + y2 * (t - t0) * (t - t1) / ((t2 - t0) * (t2 - t1))
    };
    let head = [rows[0], rows[1], rows[2]];
    let tail = [rows[n - 3], rows[n - 2], rows[n - 1]];
    let (h0, h1) = (rows[1].0 - rows[0].0, rows[n - 1].0 - rows[n - 2].0);
    let mut out = Vec::with_capacity(n + 2 * PAD_ROWS);
    for j in (1..=PAD_ROWS).rev() {
        let t = rows[0].0 - j as f64 * h0;
        out.push((t, parabola(head, t)));
    }
    out.extend_from_slice(rows);
    for j in 1..=PAD_ROWS {
        let t = rows[n - 1].0 + j as f64 * h1;
        out.push((t, parabola(tail, t)));
    }
    out
}

/// Writes a (time, y) table for the road unit's `table` profile.
pub fn write_table(path: &Path, rows: &[(f64, f64)]) -> std::io::Result<()> {
    use std::io::Write;
    let mut f = std::io::BufWriter::new(std::fs::File::create(path)?);
    writeln!(f, "time,y")?;
    for (t, y) in rows {
        writeln!(f, "{t:e},{y:e}")?;
    }
    f.flush()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// read as it was before csv read the file: lines split at commas.
    fn split_at_commas(path: &Path) -> Result<Record, RecordError> {
        let text = std::fs::read_to_string(path).map_err(|e| error(path, 0, 0, format!("cannot read: {e}")))?;
        let mut lines = text.lines().enumerate().map(|(i, l)| (i + 1, l)).filter(|(_, l)| !l.trim().is_empty());
        let (_, header) = lines
            .next()
            .ok_or_else(|| error(path, 1, 0, "the file is empty: expected a header row starting with 'time'"))?;
        let cells: Vec<(String, Option<String>)> =
            header.split(',').map(|s| name_and_unit(s.trim().trim_matches('"'))).collect();
        let names: Vec<String> = cells.iter().map(|c| c.0.clone()).collect();
        if names[0] != "time" {
            return Err(error(path, 1, 1, format!("the first column must be 'time' [s]; found '{}'", names[0])));
        }
        if let Some(unit) = cells[0].1.as_ref().filter(|u| *u != "s") {
            return Err(error(path, 1, 1, format!("'time [{unit}]': the time column is in seconds")));
        }
        if names.len() < 2 {
            return Err(error(path, 1, 0, "no column besides 'time'"));
        }
        let mut seen = BTreeSet::new();
        for (k, n) in names.iter().enumerate().skip(1) {
            if n.is_empty() {
                return Err(error(path, 1, k + 1, "empty column name"));
            }
            if n == "time" {
                return Err(error(path, 1, k + 1, "a second 'time' column"));
            }
            if !seen.insert(n.clone()) {
                return Err(error(path, 1, k + 1, format!("column '{n}' appears twice")));
            }
        }
        let mut rec = Record {
            path: path.to_path_buf(),
            times: Vec::new(),
            columns: names[1..].to_vec(),
            units: cells[1..].iter().map(|c| c.1.clone()).collect(),
            data: vec![Vec::new(); names.len() - 1],
            lines: Vec::new(),
        };
        for (line, text) in lines {
            let cells: Vec<&str> = text.split(',').collect();
            if cells.len() != names.len() {
                return Err(error(
                    path,
                    line,
                    cells.len().min(names.len()) + 1,
                    format!("{} cells where the header has {}", cells.len(), names.len()),
                ));
            }
            for (k, cell) in cells.iter().enumerate() {
                let cell = cell.trim();
                let what = &names[k];
                if cell.is_empty() {
                    return Err(error(path, line, k + 1, format!("empty cell in column '{what}'")));
                }
                let v: f64 = cell
                    .parse()
                    .map_err(|_| error(path, line, k + 1, format!("'{cell}' in column '{what}' is not a number")))?;
                if !v.is_finite() {
                    return Err(error(
                        path,
                        line,
                        k + 1,
                        format!(
                            "{cell} in column '{what}': only finite numbers are allowed (NaN and infinity are not)"
                        ),
                    ));
                }
                if k == 0 {
                    if let Some(&prev) = rec.times.last() {
                        if v <= prev {
                            return Err(error(
                                path,
                                line,
                                1,
                                format!(
                                    "time {v} s is not after the previous row's {prev} s: time must increase strictly"
                                ),
                            ));
                        }
                    }
                    rec.times.push(v);
                } else {
                    rec.data[k - 1].push(v);
                }
            }
            rec.lines.push(line);
        }
        if rec.times.len() < MIN_SAMPLES {
            let last = rec.lines.last().copied().unwrap_or(1);
            return Err(error(
                path,
                last,
                0,
                format!("{} samples; at least {MIN_SAMPLES} are needed", rec.times.len()),
            ));
        }
        Ok(rec)
    }

    /// What a read gave: the columns, units, samples' bits and lines, or the
    /// error's words.
    type Outcome = Result<(Vec<String>, Vec<Option<String>>, Vec<Vec<u64>>, Vec<usize>), String>;

    fn outcome(r: Result<Record, RecordError>) -> Outcome {
        r.map(|rec| {
            let mut bits = vec![rec.times.iter().map(|t| t.to_bits()).collect::<Vec<u64>>()];
            bits.extend(rec.data.iter().map(|c| c.iter().map(|v| v.to_bits()).collect()));
            (rec.columns, rec.units, bits, rec.lines)
        })
        .map_err(|e| e.to_string())
    }

    /// `text` with 25 rows of samples after the header.
    fn with_rows(header: &str, row: impl Fn(usize) -> String) -> String {
        let mut text = format!("{header}\n");
        for k in 0..25 {
            text += &row(k);
            text.push('\n');
        }
        text
    }

    /// The same samples, bit for bit, and the same errors with the same
    /// line and column, as the lines split at commas gave.
    #[test]
    fn read_reads_what_splitting_at_commas_read() {
        let rows = |k: usize| format!("{},{:e},{}", k as f64 * 0.01, (k as f64).sin() * 1e-7, -(k as f64) / 3.0);
        let good = with_rows("time,a.x,b.y", rows);
        let mut cases = vec![
            good.clone(),
            good.replace('\n', "\r\n"),
            with_rows("time [s], a.x [m] , \"b.y\"", rows),
            format!("\n  \n{}", good.replacen('\n', "\n\n \t\n", 3)),
            good.trim_end().to_string(),
            format!("{good}\n\n"),
            good.replacen("0.01,", "0.01, ,", 1),
            good.replacen("0.01,", " ,", 1),
            good.replacen(",-0.6666666666666666", ",-0.6666666666666666,7", 1),
            good.replacen(",-1\n", "\n", 1),
            good.replacen("0.05,", "0.04,", 1),
            good.replacen("0.05,", "x,", 1),
            good.replacen("0.06,", "NaN,", 1),
            good.replacen(",-2\n", ",inf\n", 1),
            good.replacen(",-2\n", ",\n", 1),
            with_rows("t,a.x", |k| format!("{k},1")),
            with_rows("time [ms],a.x", |k| format!("{k},1")),
            with_rows("time", |k| format!("{k}")),
            with_rows("time,a.x,,b", |k| format!("{k},1,2,3")),
            with_rows("time,a.x,time", |k| format!("{k},1,2")),
            with_rows("time,a.x,a.x", |k| format!("{k},1,2")),
            with_rows("time,a.x", |k| format!("{},1", k % 20)),
            "time,a.x\n0,1\n1,2\n".into(),
            String::new(),
            " \n\n".into(),
        ];
        cases.push(cases[0].lines().take(21).collect::<Vec<_>>().join("\n"));
        let dir = tempfile::tempdir().expect("temp dir");
        let path = dir.path().join("record.csv");
        for (k, text) in cases.iter().enumerate() {
            std::fs::write(&path, text).expect("written");
            let (csv, split) = (outcome(read(&path)), outcome(split_at_commas(&path)));
            assert_eq!(csv, split, "case {k}: {:?}", &text[..text.len().min(80)]);
            assert!(k > 5 || csv.is_ok(), "case {k}: {csv:?}");
        }
        std::fs::write(&path, b"time,a.x\n\xff\n").expect("written");
        assert_eq!(outcome(read(&path)), outcome(split_at_commas(&path)));
    }

    /// Where csv reads the file as CSV and the commas did not: a quoted
    /// cell is one cell, commas and all, and its number is read.
    #[test]
    fn read_reads_quoted_cells_as_one() {
        let dir = tempfile::tempdir().expect("temp dir");
        let path = dir.path().join("record.csv");
        let text = with_rows("time,\"a.x [m]\",\"b,c\"", |k| format!("{k},\"1.5\",2"));
        std::fs::write(&path, text).expect("written");
        let rec = read(&path).expect("read");
        assert_eq!(rec.columns, ["a.x", "b,c"]);
        assert_eq!(rec.units, [Some("m".to_string()), None]);
        assert_eq!(rec.data[0][3], 1.5);
        let e = split_at_commas(&path).expect_err("split in two");
        assert!(e.to_string().ends_with(":2:4: 3 cells where the header has 4"), "{e}");
    }
}
