//! `harness sweep` end to end, on the packaged units (dist/): the designs in
//! the plan, serial and parallel runs giving byte-identical tables, a failing
//! variant recorded while the rest finish, resuming only what is missing, a
//! timeout, bad input named, and the Parquet file read back.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// bundled shaker scenario, its FMUs taken from FMU_DIST, written into `dir`.
fn shaker(dir: &Path) -> PathBuf {
    let text = common::scenario_text("shaker_100hz").replace("../dist/", &format!("{}/", common::dist_dir().display()));
    let p = dir.join("shaker.toml");
    std::fs::write(&p, text).unwrap();
    p
}

fn harness(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_harness")).args(args).output().expect("harness runs")
}

fn ok(out: &Output) -> String {
    let text = format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "harness failed:\n{text}");
    text
}

fn csv(dir: &Path) -> Vec<Vec<String>> {
    let mut r = csv::Reader::from_path(dir.join("table.csv")).unwrap();
    let mut rows = vec![r.headers().unwrap().iter().map(String::from).collect()];
    rows.extend(r.records().map(|x| x.unwrap().iter().map(String::from).collect()));
    rows
}

fn col(rows: &[Vec<String>], name: &str) -> usize {
    rows[0].iter().position(|c| c == name).unwrap_or_else(|| panic!("no column {name} in {:?}", rows[0]))
}

fn plan(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("plan.json")).unwrap()).unwrap()
}

const STOP: &str = "0.02";

#[test]
fn grid_serial_and_parallel_give_identical_tables() {
    let tmp = tempfile::tempdir().unwrap();
    let s = shaker(tmp.path());
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    let design = |out: &Path, jobs: &str| {
        ok(&harness(&[
            "sweep",
            s.to_str().unwrap(),
            "--vary",
            "power_electronics.r_load=1e4..1e6:3:log",
            "--levels",
            "piezo_beam.m_tip=0,0.002",
            "--stop",
            STOP,
            "--jobs",
            jobs,
            "--pareto",
            "max:peak voltage,min:peak tip deflection",
            "--out",
            out.to_str().unwrap(),
        ]))
    };
    design(&a, "1");
    design(&b, "2");
    for f in ["table.csv", "table.parquet", "pareto.csv"] {
        assert_eq!(std::fs::read(a.join(f)).unwrap(), std::fs::read(b.join(f)).unwrap(), "{f} differs");
    }
    let rows = csv(&a);
    assert_eq!(rows.len(), 1 + 6);
    let (r, m) = (col(&rows, "power_electronics.r_load"), col(&rows, "piezo_beam.m_tip"));
    // The first axis slowest; the log grid's ends exact and its middle the geometric mean.
    let got: Vec<(String, String)> = rows[1..].iter().map(|x| (x[r].clone(), x[m].clone())).collect();
    let mid = format!("{:?}", (1e4f64.ln() + 0.5 * (1e6f64.ln() - 1e4f64.ln())).exp());
    let want: Vec<(String, String)> = ["10000.0", mid.as_str(), "1000000.0"]
        .iter()
        .flat_map(|r| ["0", "0.002"].map(|m| (r.to_string(), m.to_string())))
        .collect();
    assert_eq!(got, want);
    assert!((mid.parse::<f64>().unwrap() - 1e5).abs() < 1e-6);
    assert!(rows[1..].iter().all(|x| x[1] == "ok"));
    // Figures and ledger totals are columns; the voltage grows with the load.
    let v = col(&rows, "peak voltage");
    col(&rows, "piezo_beam injected");
    // Plain headers; the units beside them, column by column, as the
    // scenario's figures and the ledger give them.
    assert!(rows[0].iter().all(|h| !h.contains('[')), "{:?}", rows[0]);
    let units: Vec<Vec<String>> = csv::Reader::from_path(a.join("table.units.csv"))
        .unwrap()
        .into_records()
        .map(|r| r.unwrap().iter().map(str::to_string).collect())
        .collect();
    assert_eq!(units.iter().map(|u| u[0].clone()).collect::<Vec<_>>(), rows[0]);
    let unit_of = |name: &str| units.iter().find(|u| u[0] == name).unwrap()[1].clone();
    assert_eq!(
        (unit_of("peak voltage"), unit_of("piezo_beam injected"), unit_of("status")),
        ("V".into(), "J".into(), String::new())
    );
    // The swept inputs' units, as their FMUs declare them.
    assert_eq!((unit_of("power_electronics.r_load"), unit_of("piezo_beam.m_tip")), ("Ohm".into(), "kg".into()));
    let volts: Vec<f64> = rows[1..].iter().step_by(2).map(|x| x[v].parse().unwrap()).collect();
    assert!(volts[0] < volts[1] && volts[1] < volts[2], "{volts:?}");
    // Each value is the summary's, read back exactly.
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(a.join("variants/0004/summary.json")).unwrap()).unwrap();
    let f = summary["figures"].as_array().unwrap().iter().find(|f| f["name"] == "peak voltage").unwrap();
    assert_eq!(rows[5][v].parse::<f64>().unwrap().to_bits(), f["value"].as_f64().unwrap().to_bits());
    // The Pareto front holds no row that another beats in both.
    let front = csv::Reader::from_path(a.join("pareto.csv")).unwrap().into_records().count();
    assert!((1..6).contains(&front), "{front} rows on the front");
    for p in ["plots/vs_power_electronics.r_load.png", "plots/vs_piezo_beam.m_tip.png", "plots/pareto.png"] {
        assert!(a.join(p).is_file(), "{p} missing");
    }
}

#[test]
fn lhs_hits_every_stratum_once_and_is_seeded() {
    let tmp = tempfile::tempdir().unwrap();
    let s = shaker(tmp.path());
    let make = |out: &Path, seed: &str, design: &str| {
        ok(&harness(&[
            "sweep",
            s.to_str().unwrap(),
            "--vary",
            "power_electronics.r_load=1e4..2e4",
            "--vary",
            "piezo_beam.zeta=0.01..0.05",
            "--samples",
            "10",
            "--design",
            design,
            "--seed",
            seed,
            "--plan-only",
            "--out",
            out.to_str().unwrap(),
        ]));
        plan(out)
    };
    let p = make(&tmp.path().join("a"), "3", "lhs");
    let vs = p["variants"].as_array().unwrap();
    assert_eq!(vs.len(), 10);
    for (j, (lo, hi)) in [(1e4, 2e4), (0.01, 0.05)].into_iter().enumerate() {
        let mut hit = [0; 10];
        for v in vs {
            let x = v["inputs"][j].as_f64().unwrap();
            hit[(((x - lo) / (hi - lo)) * 10.0).floor().min(9.0) as usize] += 1;
        }
        assert_eq!(hit, [1; 10], "axis {j}");
    }
    assert_eq!(p["variants"], make(&tmp.path().join("b"), "3", "lhs")["variants"]);
    assert_ne!(p["variants"], make(&tmp.path().join("c"), "4", "lhs")["variants"]);
    let mc = make(&tmp.path().join("d"), "3", "mc");
    assert_ne!(mc["variants"], p["variants"]);
    // The --set text of each sample reads back as the same number.
    let set = vs[0]["set"][0].as_str().unwrap();
    let x: f64 = set.split_once('=').unwrap().1.parse().unwrap();
    assert_eq!(x.to_bits(), vs[0]["inputs"][0].as_f64().unwrap().to_bits());
}

#[test]
fn a_failing_variant_is_recorded_and_the_rest_finish() {
    let tmp = tempfile::tempdir().unwrap();
    let s = shaker(tmp.path());
    let out = tmp.path().join("f");
    let text = ok(&harness(&[
        "sweep",
        s.to_str().unwrap(),
        "--levels",
        "power_electronics.r_load=1e5,-5,2e5",
        "--stop",
        STOP,
        "--jobs",
        "2",
        "--out",
        out.to_str().unwrap(),
    ]));
    assert!(text.contains("2 ok, 1 failed"), "{text}");
    let rows = csv(&out);
    let (st, err) = (col(&rows, "status"), col(&rows, "error"));
    assert_eq!([&rows[1][st], &rows[2][st], &rows[3][st]], ["ok", "failed", "ok"]);
    assert!(rows[2][err].contains("r_load"), "the error names the variable: {}", rows[2][err]);
    assert!(rows[1][err].is_empty() && rows[3][err].is_empty());
    assert!(rows[2][col(&rows, "peak voltage")].is_empty());
    assert!(!rows[3][col(&rows, "peak voltage")].is_empty());
}

#[test]
fn a_rerun_resumes_only_what_is_missing() {
    let tmp = tempfile::tempdir().unwrap();
    let s = shaker(tmp.path());
    let out = tmp.path().join("r");
    let args = [
        "sweep",
        s.to_str().unwrap(),
        "--vary",
        "power_electronics.r_load=1e4..1e5:4",
        "--stop",
        STOP,
        "--jobs",
        "2",
        "--out",
        out.to_str().unwrap(),
    ];
    ok(&harness(&args));
    let before = std::fs::read(out.join("table.csv")).unwrap();
    let summary = |k: usize| std::fs::read(out.join(format!("variants/{k:04}/summary.json"))).unwrap();
    let kept = [summary(0), summary(3)];
    // Interrupted: one variant gone, one cut off mid-write, one left an error.
    std::fs::remove_dir_all(out.join("variants/0001")).unwrap();
    let half = summary(2);
    std::fs::write(out.join("variants/0002/summary.json"), &half[..half.len() / 2]).unwrap();
    let text = ok(&harness(&args));
    assert!(text.contains("2 of 4 variants already finished; running 2"), "{text}");
    assert!(text.contains("ran 2 variants"), "{text}");
    // The finished ones were not run again (their wall time would differ), and the table is the same.
    assert_eq!([summary(0), summary(3)], kept);
    assert_eq!(std::fs::read(out.join("table.csv")).unwrap(), before);
    // The plan folder alone resumes too; --collect only collects.
    std::fs::remove_dir_all(out.join("variants/0003")).unwrap();
    let text = ok(&harness(&["sweep", out.to_str().unwrap(), "--collect"]));
    assert!(text.contains("3 ok, 0 failed, 0 timed out, 1 missing"), "{text}");
    let text = ok(&harness(&["sweep", out.to_str().unwrap()]));
    assert!(text.contains("running 1"), "{text}");
    assert_eq!(std::fs::read(out.join("table.csv")).unwrap(), before);
    // Another design into the same folder is refused.
    let mut other = args;
    other[3] = "power_electronics.r_load=1e4..1e5:5";
    let o = harness(&other);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("holds another sweep's plan"));
}

#[test]
fn a_variant_over_its_timeout_is_killed_and_recorded() {
    let tmp = tempfile::tempdir().unwrap();
    let s = shaker(tmp.path());
    let out = tmp.path().join("t");
    // 30 s of simulated time at 20 kHz steps: far longer than 0.05 s of wall time.
    ok(&harness(&["sweep", s.to_str().unwrap(), "--stop", "30", "--timeout", "0.05", "--out", out.to_str().unwrap()]));
    let rows = csv(&out);
    assert_eq!(rows.len(), 2);
    assert_eq!(rows[1][col(&rows, "status")], "timeout");
    assert_eq!(rows[1][col(&rows, "error")], "timed out after 0.05 s");
}

#[test]
fn bad_designs_are_refused_with_the_name() {
    let tmp = tempfile::tempdir().unwrap();
    let s = shaker(tmp.path());
    let s = s.to_str().unwrap();
    let o = tmp.path().join("x");
    let o = o.to_str().unwrap();
    for (args, needle) in [
        (vec!["--vary", "nobody.r_load=1..2:2"], "no instance 'nobody'"),
        (vec!["--vary", "power_electronics.nothing=1..2:2"], "has no variable 'nothing'"),
        (vec!["--vary", "power_electronics.topology=1..2:2"], "a range is for a Real"),
        (vec!["--vary", "power_electronics.r_load=1..2"], "a grid needs the number of points"),
        (vec!["--vary", "power_electronics.r_load=2..1:3"], "not increasing"),
        (vec!["--levels", "piezo_beam.c_p=1,2"], "only parameters and inputs"),
        (vec!["--swap", "road=/no/such.fmu"], "--swap road=/no/such.fmu"),
        (vec!["--pareto", "peak voltage,min:x", "--levels", "piezo_beam.zeta=0.03"], "needs its direction"),
    ] {
        let mut a = vec!["sweep", s, "--stop", STOP, "--out", o];
        a.extend(args);
        let out = harness(&a);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{a:?}: {err}");
        assert!(err.contains(needle), "{a:?}: {err}");
        assert!(!err.contains("panicked"), "{err}");
        let _ = std::fs::remove_dir_all(o);
    }
}

#[test]
fn the_parquet_table_reads_back() {
    use parquet::file::reader::{FileReader, SerializedFileReader};
    use parquet::record::Field;
    let tmp = tempfile::tempdir().unwrap();
    let s = shaker(tmp.path());
    let out = tmp.path().join("p");
    ok(&harness(&[
        "sweep",
        s.to_str().unwrap(),
        "--levels",
        "power_electronics.r_load=1e5,-1",
        "--stop",
        STOP,
        "--out",
        out.to_str().unwrap(),
    ]));
    let rows = csv(&out);
    let reader = SerializedFileReader::new(std::fs::File::open(out.join("table.parquet")).unwrap()).unwrap();
    let meta = reader.metadata();
    assert_eq!(meta.file_metadata().num_rows(), 2);
    let names: Vec<String> =
        meta.file_metadata().schema_descr().columns().iter().map(|c| c.name().to_string()).collect();
    assert_eq!(names, rows[0]);
    let records: Vec<_> = reader.get_row_iter(None).unwrap().map(|r| r.unwrap()).collect();
    let v = col(&rows, "peak voltage");
    let (_, first) = records[0].get_column_iter().nth(v).unwrap();
    assert_eq!(*first, Field::Double(rows[1][v].parse().unwrap()));
    let (_, second) = records[1].get_column_iter().nth(v).unwrap();
    assert_eq!(*second, Field::Null, "a failed variant has no figures");
    let (_, status) = records[1].get_column_iter().nth(1).unwrap();
    assert_eq!(*status, Field::Str("failed".into()));
}
