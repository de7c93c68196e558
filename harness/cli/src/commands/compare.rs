//! `harness compare`: a scenario and variants of it, their figures side by side.

use super::run::{run, Format};
use crate::failure::{bad, Failure};
use harness_master::RunResult;
use harness_results as results;
use harness_system::scenario::{Overrides, Scenario};
use std::path::{Path, PathBuf};

/// Run a scenario and variants of it, and set their figures side by side.
#[derive(clap::Args)]
pub struct Args {
    /// The base scenario (.toml).
    pub scenario: PathBuf,
    /// NAME:inst=FILE.fmu[,inst.var=value]... (an instance swapped, or
    /// re-parameterised), or NAME:scenario=FILE.toml[,inst.var=value]...
    /// (another design of the same system)
    #[arg(long = "variant", required = true)]
    pub variants: Vec<String>,
    /// Folder for each variant's run, compare.json, compare.txt and report.html.
    #[arg(long, default_value = "out/compare")]
    pub out: PathBuf,
    /// Each run's signal files, as `run --format`: csv, parquet or csv,parquet.
    #[arg(long, value_enum, value_name = "FORMATS", value_delimiter = ',', default_value = "csv")]
    pub format: Vec<Format>,
}

pub fn main(a: Args) -> Result<(), Failure> {
    compare(&a.scenario, &a.variants, &a.out, &a.format)
}

fn compare(scenario: &Path, variants: &[String], out: &Path, formats: &[Format]) -> Result<(), Failure> {
    let mut rows: Vec<(String, Vec<results::FigureValue>)> = Vec::new();
    let mut runs: Vec<(String, Scenario, RunResult)> = Vec::new();
    let (base, r) = run(scenario, &out.join("base"), &Overrides::default(), false, formats)?;
    rows.push(("base".into(), results::figures(&base, &r)));
    runs.push(("base".into(), base, r));
    let usage = "expected NAME:inst=FILE.fmu[,inst.var=value]... or NAME:scenario=FILE.toml[,inst.var=value]...";
    for v in variants {
        let (name, spec) = v.split_once(':').ok_or_else(|| bad(anyhow::anyhow!("--variant {v}: {usage}")))?;
        let mut o = Overrides::default();
        // A variant may be another scenario file: another design whose wiring
        // differs (a stack in parallel instead of in series, a beam instead).
        let mut target = scenario.to_path_buf();
        for part in spec.split(',') {
            let (lhs, rhs) =
                part.split_once('=').ok_or_else(|| bad(anyhow::anyhow!("--variant {v}: '{part}': {usage}")))?;
            if lhs == "scenario" {
                target = PathBuf::from(rhs);
            } else if lhs.contains('.') {
                o.set.push(part.to_string());
            } else if rhs.ends_with(".fmu") {
                o.swap.push(part.to_string());
            } else {
                return Err(bad(anyhow::anyhow!("--variant {v}: '{part}': {usage}")));
            }
        }
        let (s, r) = run(&target, &out.join(name), &o, false, formats)?;
        rows.push((name.to_string(), results::figures(&s, &r)));
        runs.push((name.to_string(), s, r));
    }
    // Side by side, figures matched by name (a variant scenario may report
    // figures the base does not, and lack some of its).
    let mut names: Vec<(String, String)> = Vec::new();
    for (_, figs) in &rows {
        for f in figs {
            if !names.iter().any(|(n, _)| n == &f.name) {
                names.push((f.name.clone(), f.unit.clone()));
            }
        }
    }
    let mut table = format!("{:<48}", "figure");
    for (name, _) in &rows {
        table.push_str(&format!(" {name:>14}"));
    }
    table.push('\n');
    for (figure, unit) in &names {
        table.push_str(&format!("{:<48}", format!("{figure} [{unit}]")));
        for (_, figs) in &rows {
            match figs.iter().find(|f| &f.name == figure) {
                Some(f) => table.push_str(&format!(" {:>14.6e}", f.value)),
                None => table.push_str(&format!(" {:>14}", "-")),
            }
        }
        table.push('\n');
    }
    print!("{table}");
    let json: serde_json::Value = rows
        .iter()
        .map(|(n, f)| (n.clone(), serde_json::to_value(f).expect("serializable")))
        .collect::<serde_json::Map<_, _>>()
        .into();
    std::fs::write(out.join("compare.json"), serde_json::to_string_pretty(&json)? + "\n")?;
    std::fs::write(out.join("compare.txt"), &table)?;
    // The runs overlaid and their figures side by side.
    let units: Vec<Vec<Option<String>>> = runs
        .iter()
        .map(|(_, s, _)| s.record.iter().map(|p| results::Column::of(s, p, &p.name).unit).collect())
        .collect();
    let reports: Vec<(String, results::html::RunReport)> = runs
        .iter()
        .zip(&rows)
        .zip(&units)
        .map(|(((name, s, r), (_, figures)), units)| {
            (name.clone(), results::html::RunReport { scenario: s, result: r, figures, units })
        })
        .collect();
    let name = scenario.file_stem().map_or("compare".into(), |n| n.to_string_lossy().into_owned());
    let html = out.join("report.html");
    results::html::write(&html, &results::html::compare_page(&name, &reports))?;
    println!("comparison in {} (and compare.json, compare.txt)", html.display());
    Ok(())
}
