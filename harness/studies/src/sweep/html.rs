//! The sweep's report.html: the Pareto front (with a `--pareto` request),
//! each figure against each varied input, and the whole table, sortable.

use super::plan::Plan;
use super::table::{Cell, Role, Table};
use harness_results::html::{self, Axis, Block, Page, Plot, Section, Series};

fn cell(c: &Cell, role: Role) -> html::Cell {
    match (c, role) {
        (Cell::Text(t), Role::Status) => {
            html::Cell::Toned { text: t.clone(), tone: if t == "ok" { "good" } else { "bad" }.into() }
        }
        (Cell::Int(i), _) => html::Cell::Num(*i as f64),
        (Cell::Num(x), _) => html::Cell::Num(*x),
        (Cell::Text(t), _) => html::Cell::Text(t.clone()),
        (Cell::Empty, _) => html::Cell::Empty,
    }
}

fn axis(t: &Table, k: usize) -> Axis {
    Axis::new(&t.columns[k].name, &t.columns[k].unit)
}

/// The most figures drawn against each input.
const MAX_FIGURES: usize = 12;

/// A Pareto request's outcome: the rows on the front, and its two columns
/// (x, y) with their directions (true: more is better).
pub type Front<'a> = (&'a [usize], [(usize, bool); 2]);

/// The page, with the Pareto front when one was asked for.
pub fn page(t: &Table, plan: &Plan, front: Option<Front>) -> Page {
    let mut sections = Vec::new();
    let ok: Vec<usize> = (0..t.rows.len()).filter(|&k| t.rows[k][1] == Cell::Text("ok".into())).collect();
    let point = |k: usize, a: usize, b: usize| Some((t.rows[k][a].number()?, t.rows[k][b].number()?));
    if let Some((front, [(xa, xmore), (ya, ymore)])) = front {
        let dir = |more: bool| if more { "max" } else { "min" };
        let mut s = Section::new("Pareto front");
        s.push(Block::Text {
            text: format!(
                "Every finished variant, and in red the front of {} {} and {} {}: the variants no other beats in both. The front's rows are marked in the table below.",
                dir(xmore),
                t.columns[xa].name,
                dir(ymore),
                t.columns[ya].name
            ),
        });
        let all: Vec<(f64, f64)> = ok.iter().filter_map(|&k| point(k, xa, ya)).collect();
        let on: Vec<(f64, f64)> = front.iter().filter_map(|&k| point(k, xa, ya)).collect();
        let mut variants = Series::line("variant", &t.columns[ya].unit, html::BLUE, Vec::new());
        variants.points = true;
        let mut joined = Series::line("Pareto front", &t.columns[ya].unit, html::RED, Vec::new());
        joined.width = 2.0;
        let mut p = Plot::scatter("", axis(t, xa), axis(t, ya), vec![(variants, all), (joined, on)]);
        p.title = format!("{} against {}", t.columns[ya].label(), t.columns[xa].label());
        s.push(Block::Plot(p));
        sections.push(s);
    }
    let figures: Vec<usize> =
        (0..t.columns.len()).filter(|&k| t.columns[k].role == Role::Figure).take(MAX_FIGURES).collect();
    let log: Vec<&str> =
        plan.ranges.iter().filter(|r| r.scale == super::design::Scale::Log).map(|r| r.name.as_str()).collect();
    for (a, col) in t.columns.iter().enumerate() {
        if col.role != Role::Input || figures.is_empty() || !t.rows.iter().all(|r| r[a].number().is_some()) {
            continue;
        }
        let mut levels: Vec<f64> = t.rows.iter().filter_map(|r| r[a].number()).collect();
        levels.sort_by(f64::total_cmp);
        levels.dedup();
        if levels.len() < 2 {
            continue;
        }
        let mut s = Section::new(format!("Figures against {}", col.name));
        let plots = figures
            .iter()
            .map(|&f| {
                let mut pts = Series::line("variant", &t.columns[f].unit, html::BLUE, Vec::new());
                pts.points = true;
                let mut x = axis(t, a);
                x.log = log.contains(&col.name.as_str());
                let mut p = Plot::scatter(
                    &t.columns[f].name,
                    x,
                    axis(t, f),
                    vec![(pts, ok.iter().filter_map(|&k| point(k, a, f)).collect())],
                );
                p.height = 260;
                p
            })
            .collect();
        s.push(Block::Grid { plots });
        sections.push(s);
    }
    let mut s = Section::new("Table");
    s.push(Block::Table(html::Table {
        caption:
            "table.csv: one row per variant, its inputs, figures and ledger totals; a click on a header sorts by it."
                .into(),
        columns: t.columns.iter().map(|c| html::TableColumn::new(&c.name, &c.unit)).collect(),
        rows: t.rows.iter().map(|r| r.iter().zip(&t.columns).map(|(c, col)| cell(c, col.role)).collect()).collect(),
        sortable: true,
        marked: front.map(|(f, _)| f.to_vec()).unwrap_or_default(),
        marked_label: "on the Pareto front".into(),
    }));
    sections.push(s);
    let name = std::path::Path::new(&plan.scenario)
        .file_stem()
        .map_or(plan.scenario.clone(), |n| n.to_string_lossy().into_owned());
    let axes: Vec<String> = plan.axes.iter().map(|a| a.column.clone()).collect();
    Page {
        title: format!("{name}: sweep"),
        subtitle: format!("{} variants over {}", t.rows.len(), axes.join(", ")),
        facts: vec![
            ("scenario".into(), plan.scenario.clone()),
            ("design".into(), format!("{:?}", plan.design).to_lowercase()),
            (
                "variants".into(),
                format!(
                    "{} ok, {} failed, {} timed out, {} missing",
                    t.count("ok"),
                    t.count("failed"),
                    t.count("timeout"),
                    t.count("missing")
                ),
            ),
        ],
        sections,
    }
}
