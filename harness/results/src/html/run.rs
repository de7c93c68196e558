//! The pages of `run` and `compare`.

use super::{Axis, Block, Cell, Page, Plot, Section, Series, Table, TableColumn, PALETTE};
use crate::FigureValue;
use harness_master::RunResult;
use harness_system::scenario::{PaperClass, Scenario};

/// What a run's page shows: the scenario, the result (its columns named as
/// in results.csv), its figures and each column's unit.
pub struct RunReport<'a> {
    pub scenario: &'a Scenario,
    pub result: &'a RunResult,
    pub figures: &'a [FigureValue],
    pub units: &'a [Option<String>],
}

fn tone(c: Option<PaperClass>) -> &'static str {
    match c {
        Some(PaperClass::Reproduced) => "good",
        Some(PaperClass::PaperInconsistent) => "warn",
        Some(PaperClass::InputNotGiven) => "plain",
        None => "plain",
    }
}

fn axis_label(unit: &str) -> String {
    let q = crate::plot::quantity(unit);
    if q.is_empty() {
        "value".into()
    } else {
        q.into()
    }
}

/// The figures beside the paper's, with the distance and its class.
fn figures_table(figures: &[FigureValue]) -> Table {
    Table {
        caption: "Each figure of the run beside the paper's; the distance is (ours - paper) / |paper|, its class explained in docs/paper_figures.md.".into(),
        columns: ["figure", "ours", "unit", "paper", "distance", "class", "source"]
            .iter()
            .map(|c| TableColumn::new(*c, if *c == "distance" { "%" } else { "" }))
            .collect(),
        rows: figures
            .iter()
            .map(|f| {
                vec![
                    Cell::text(&f.name),
                    Cell::num(f.value),
                    Cell::text(&f.unit),
                    Cell::opt(f.paper),
                    Cell::opt(f.relative_distance.map(|d| 100.0 * d)),
                    match f.class {
                        Some(c) => Cell::Toned { text: c.to_string(), tone: tone(Some(c)).into() },
                        None => Cell::Empty,
                    },
                    Cell::text(&f.source),
                ]
            })
            .collect(),
        sortable: true,
        ..Table::default()
    }
}

/// The energy ledger per unit and the energy each side of every bond saw.
fn energy_section(r: &RunResult) -> Option<Section> {
    if r.ledger.is_empty() && r.bond_energy.is_empty() {
        return None;
    }
    let mut s = Section::new("Energy");
    if !r.ledger.is_empty() {
        let j = |n: &str| TableColumn::new(n, "J");
        s.push(Block::Table(Table {
            caption: "The energy ledger of each unit at the end of the run: the defect is injected - stored - dissipated, what the unit's own integration lost or made.".into(),
            columns: vec![
                TableColumn::new("unit", ""),
                j("injected"),
                j("stored"),
                j("dissipated"),
                j("defect"),
                TableColumn::new("defect / injected", ""),
            ],
            rows: r
                .ledger
                .iter()
                .map(|(n, i, st, d)| {
                    let defect = i - st - d;
                    vec![
                        Cell::text(n),
                        Cell::num(*i),
                        Cell::num(*st),
                        Cell::num(*d),
                        Cell::num(defect),
                        Cell::opt((*i != 0.0).then(|| defect / i)),
                    ]
                })
                .collect(),
            sortable: true,
            ..Table::default()
        }));
    }
    if !r.bond_energy.is_empty() {
        let j = |n: &str| TableColumn::new(n, "J");
        s.push(Block::Table(Table {
            caption: "The power bonds: the energy each side saw (power into its unit), the defect side a + side b (what the coupling made (+) or lost (-)), the energy the bond carried either way, and the sum of each step's |defect|.".into(),
            columns: vec![
                TableColumn::new("bond", ""),
                j("side a"),
                j("side b"),
                j("defect"),
                j("carried"),
                TableColumn::new("defect / carried", ""),
                j("sum of |step defect|"),
            ],
            rows: r
                .bond_energy
                .iter()
                .enumerate()
                .map(|(k, (n, a, b, c))| {
                    vec![
                        Cell::text(n),
                        Cell::num(*a),
                        Cell::num(*b),
                        Cell::num(a + b),
                        Cell::num(*c),
                        Cell::opt((*c != 0.0).then(|| (a + b) / c)),
                        Cell::opt(r.bond_defect_abs.get(k).copied()),
                    ]
                })
                .collect(),
            sortable: true,
            ..Table::default()
        }));
    }
    Some(s)
}

/// The signals: a plot per group of columns of one unit and size (as
/// signals.png groups them), all zooming together in time.
fn signal_plots(r: &RunResult, units: &[Option<String>], group: &str) -> Vec<Plot> {
    crate::plot::groups_of(r, units)
        .into_iter()
        .map(|(unit, ks)| {
            let series = ks
                .iter()
                .enumerate()
                .map(|(i, &k)| {
                    Series::line(
                        &r.columns[k],
                        &unit,
                        PALETTE[i % PALETTE.len()],
                        r.rows.iter().map(|row| row[k]).collect(),
                    )
                })
                .collect();
            let names: Vec<&str> = ks.iter().map(|&k| r.columns[k].as_str()).collect();
            let mut p = Plot::lines(
                names.join(", "),
                Axis::new("time", "s"),
                Axis::new(axis_label(&unit), &unit),
                &r.times,
                series,
            );
            p.group = group.into();
            p
        })
        .collect()
}

fn facts(s: &Scenario, r: &RunResult) -> Vec<(String, String)> {
    let mut f = vec![
        ("scenario".to_string(), s.path.display().to_string()),
        ("algorithm".to_string(), format!("{:?}", s.experiment.algorithm)),
        ("step".to_string(), format!("{} s", s.experiment.step)),
        ("stop".to_string(), format!("{} s", s.experiment.stop)),
        ("communication steps".to_string(), r.steps.to_string()),
        ("wall time".to_string(), format!("{:.3} s", r.wall_seconds)),
    ];
    if r.rejected + r.retried > 0 {
        f.push(("rejected, retried".into(), format!("{}, {}", r.rejected, r.retried)));
    }
    if !r.loops.is_empty() {
        f.push((
            "algebraic loops".into(),
            format!("{} ({} solves, {} sweeps)", r.loops.join(", "), r.loop_solves, r.loop_iterations),
        ));
    }
    if !r.order.is_empty() {
        f.push(("order".into(), r.order.join(" → ")));
    }
    f
}

/// The page of one run: its figures beside the paper's, its signals, its
/// energy ledger and bonds.
pub fn run_page(rep: &RunReport) -> Page {
    let (s, r) = (rep.scenario, rep.result);
    let mut sections = Vec::new();
    if !rep.figures.is_empty() {
        let mut f = Section::new("Figures beside the paper's");
        f.push(Block::Table(figures_table(rep.figures)));
        sections.push(f);
    }
    let mut sig = Section::new("Signals");
    sig.push(Block::Text {
        text: "Drag across a plot to zoom in time (every plot follows), double-click to zoom out; a click on a legend entry hides its series. Signals of one unit and size share a plot.".into(),
    });
    for p in signal_plots(r, rep.units, "time") {
        sig.push(Block::Plot(p));
    }
    sections.push(sig);
    sections.extend(energy_section(r));
    Page { title: format!("{}: run", s.name), subtitle: s.description.clone(), facts: facts(s, r), sections }
}

/// The page of a comparison: the figures side by side, and each signal
/// the runs share overlaid, one colour per run; each run's own page beside
/// it in NAME/report.html.
pub fn compare_page(title: &str, runs: &[(String, RunReport)]) -> Page {
    let mut sections = Vec::new();
    // Figures matched by name (a variant scenario may report figures the base does not).
    let mut names: Vec<(String, String, Option<f64>)> = Vec::new();
    for (_, rep) in runs {
        for f in rep.figures {
            if !names.iter().any(|(n, _, _)| n == &f.name) {
                names.push((f.name.clone(), f.unit.clone(), f.paper));
            }
        }
    }
    if !names.is_empty() {
        let mut columns =
            vec![TableColumn::new("figure", ""), TableColumn::new("unit", ""), TableColumn::new("paper", "")];
        columns.extend(runs.iter().map(|(n, _)| TableColumn::new(n.clone(), "")));
        let rows = names
            .iter()
            .map(|(name, unit, paper)| {
                let mut row = vec![Cell::text(name), Cell::text(unit), Cell::opt(*paper)];
                row.extend(
                    runs.iter()
                        .map(|(_, rep)| Cell::opt(rep.figures.iter().find(|f| &f.name == name).map(|f| f.value))),
                );
                row
            })
            .collect();
        let mut f = Section::new("Figures side by side");
        f.push(Block::Table(Table {
            caption: "Each run's figures, matched by name; - where a run does not report one.".into(),
            columns,
            rows,
            sortable: true,
            ..Table::default()
        }));
        sections.push(f);
    }
    let mut sig = Section::new("Signals overlaid");
    sig.push(Block::Text {
        text: "Each signal the runs record under one name, one colour per run. Drag to zoom in time (every plot follows), double-click to zoom out. Each run's own report: ".to_string()
            + &runs.iter().map(|(n, _)| format!("{n}/report.html")).collect::<Vec<_>>().join(", ")
            + ".",
    });
    let first = &runs[0].1;
    let mut plots = Vec::new();
    for (k, column) in first.result.columns.iter().enumerate() {
        let unit = first.units.get(k).cloned().flatten().unwrap_or_default();
        let traces: Vec<(Vec<f64>, Series)> = runs
            .iter()
            .enumerate()
            .filter_map(|(i, (name, rep))| {
                let y = rep.result.column(column)?;
                let mut s = Series::line(name, &unit, PALETTE[i % PALETTE.len()], y);
                // The first runs drawn wider: a run on top of another leaves its edges seen.
                s.width = (3.0 - 0.75 * i as f64).max(1.25);
                Some((rep.result.times.clone(), s))
            })
            .collect();
        if traces.len() < 2 {
            continue;
        }
        let mut p = Plot::overlay(column, Axis::new("time", "s"), Axis::new(axis_label(&unit), &unit), traces);
        p.group = "time".into();
        plots.push(p);
    }
    sig.push(Block::Grid { plots });
    sections.push(sig);
    let mut energy = Section::new("Energy ledgers");
    let mut rows = Vec::new();
    for (name, rep) in runs {
        for (n, i, st, d) in &rep.result.ledger {
            rows.push(vec![
                Cell::text(name),
                Cell::text(n),
                Cell::num(*i),
                Cell::num(*st),
                Cell::num(*d),
                Cell::num(i - st - d),
            ]);
        }
    }
    if !rows.is_empty() {
        let j = |n: &str| TableColumn::new(n, "J");
        energy.push(Block::Table(Table {
            caption: "Each run's energy ledger per unit at the end of the run.".into(),
            columns: vec![
                TableColumn::new("run", ""),
                TableColumn::new("unit", ""),
                j("injected"),
                j("stored"),
                j("dissipated"),
                j("defect"),
            ],
            rows,
            sortable: true,
            ..Table::default()
        }));
        sections.push(energy);
    }
    let facts = runs.iter().map(|(n, rep)| (n.clone(), rep.scenario.path.display().to_string())).collect();
    Page { title: format!("{title}: comparison"), subtitle: first.scenario.description.clone(), facts, sections }
}
