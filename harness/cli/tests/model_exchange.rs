//! FMI 2.0 Model Exchange FMUs run by the harness's own integrator
//! (harness-master's `integrating.rs`), on C FMUs of tests/c_fmus written
//! as another tool would: a bouncing ball (a state event per bounce)
//! against its closed form, the Dahlquist unit as ME with an input and a
//! time event against its exact solution, an ME unit fed by a Co-Simulation
//! unit through the master, the choice of the interface in an archive that
//! holds both, and the errors naming the file, the instance and what is
//! missing.

mod common;

use harness_host::fmu::{Described, Fmu, Interface, LoadError};
use harness_master::Master;
use harness_system::scenario::{Overrides, Scenario};
use model_description::Severity;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn harness(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_harness")).args(args).output().expect("harness runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// An ME-only FMU of a C unit: `<name>.xml` and binaries/linux64/<name>.so.
fn me_fmu(name: &str, dir: &Path, defines: &[&str]) -> PathBuf {
    common::c_fmu(name, dir, defines, None)
}

/// results.csv as columns by header.
fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let mut r = csv::Reader::from_path(path).unwrap();
    let headers: Vec<String> = r.headers().unwrap().iter().map(str::to_string).collect();
    let mut cols = vec![Vec::new(); headers.len()];
    for rec in r.records() {
        for (c, v) in cols.iter_mut().zip(rec.unwrap().iter()) {
            c.push(v.parse::<f64>().unwrap());
        }
    }
    (headers, cols)
}

fn column<'a>(h: &[String], c: &'a [Vec<f64>], name: &str) -> &'a [f64] {
    &c[h.iter().position(|x| x == name).unwrap_or_else(|| panic!("no column {name} in {h:?}"))]
}

/// The bouncing ball's closed form at t: (h, v, bounces so far), and the
/// bounce times up to `t`.
fn ball(t: f64, g: f64, e: f64, h0: f64) -> (f64, f64, i32, Vec<f64>) {
    let t1 = (2.0 * h0 / g).sqrt();
    let mut bounces = Vec::new();
    if t < t1 {
        return (h0 - 0.5 * g * t * t, -g * t, 0, bounces);
    }
    let (mut tb, mut vb, mut k) = (t1, e * (2.0 * g * h0).sqrt(), 1);
    bounces.push(tb);
    loop {
        let flight = 2.0 * vb / g;
        if t < tb + flight {
            let tau = t - tb;
            return (vb * tau - 0.5 * g * tau * tau, vb - g * tau, k, bounces);
        }
        tb += flight;
        vb *= e;
        k += 1;
        bounces.push(tb);
    }
}

#[test]
fn bouncing_ball_through_harness_run_matches_its_closed_form() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = me_fmu("ball", dir.path(), &[]);
    let out = dir.path().join("out");
    // An ME-only archive runs as Model Exchange without being told.
    let o = harness(&["run", fmu.to_str().unwrap(), "--stop", "2", "--step", "0.01", "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let (h, c) = read_csv(&out.join("results.csv"));
    let (t, hh, vv, nb) = (column(&h, &c, "time"), column(&h, &c, "h"), column(&h, &c, "v"), column(&h, &c, "bounces"));
    assert_eq!(t.len(), 201);
    let (g, e, h0) = (9.81, 0.7, 1.0);
    let (_, _, _, bounce_times) = ball(2.0, g, e, h0);
    assert_eq!(bounce_times.len(), 4, "{bounce_times:?}");
    let (mut worst_h, mut worst_v) = (0.0f64, 0.0f64);
    for i in 0..t.len() {
        let (he, ve, ne, _) = ball(t[i], g, e, h0);
        assert_eq!(nb[i] as i32, ne, "bounces at t = {}", t[i]);
        worst_h = worst_h.max((hh[i] - he).abs());
        worst_v = worst_v.max((vv[i] - ve).abs());
    }
    // DOPRI5 is exact on the parabolas (polynomials of degree 2); what is
    // left is the location of each bounce (about 1e-12 s, times |v| < 5 m/s)
    // and rounding: far below 1e-9 m.
    eprintln!("ball: largest |h - closed form| {worst_h:.3e} m, |v - closed form| {worst_v:.3e} m/s");
    assert!(worst_h < 1e-9 && worst_v < 1e-8, "h off by {worst_h:e} m, v by {worst_v:e} m/s");
    // Between bounces the apex is e^(2k) h0.
    let apex = hh
        .iter()
        .zip(t)
        .filter(|(_, &tt)| tt > bounce_times[1] && tt < bounce_times[2])
        .fold(0.0f64, |m, (h, _)| m.max(*h));
    assert!((apex - e.powi(4) * h0).abs() < 2e-3, "apex after the 2nd bounce {apex} vs {}", e.powi(4) * h0);
}

/// x' = -k x + u, with a kick of `kick` at `tk`: the exact solution.
fn dahlquist_exact(t: f64, k: f64, x0: f64, u: f64, tk: f64, kick: f64) -> f64 {
    let free = |x0: f64, t: f64| u / k + (x0 - u / k) * (-k * t).exp();
    if t < tk {
        free(x0, t)
    } else {
        free(free(x0, tk) + kick, t - tk)
    }
}

/// A recorded column of a run.
fn col(r: &harness_master::RunResult, name: &str) -> Vec<f64> {
    let j = r.columns.iter().position(|n| n == name).unwrap_or_else(|| panic!("no column {name} in {:?}", r.columns));
    r.rows.iter().map(|row| row[j]).collect()
}

fn write(path: &Path, text: &str) -> PathBuf {
    std::fs::write(path, text).unwrap();
    path.to_path_buf()
}

#[test]
fn dahlquist_me_with_input_and_time_event_matches_the_exact_solution() {
    let dir = tempfile::tempdir().unwrap();
    me_fmu("dahlquist_me", dir.path(), &[]);
    let scenario = write(
        &dir.path().join("dq.toml"),
        r#"
record = ["dq.x"]
[experiment]
start = 0.0
stop = 2.0
step = 0.1
[instances.dq]
fmu = "dahlquist_me.fmu"
interface = "model-exchange"
tolerance = 1e-10
parameters = { k = 2.0, x0 = 1.5, u = 0.5, t_kick = 0.55, kick = 1.0 }
"#,
    );
    let s = Scenario::load(&scenario, &Overrides::default()).unwrap();
    assert_eq!(s.instances[0].fmu.interface, Interface::ModelExchange);
    let r = Master::new(&s).unwrap().run(|_| {}).unwrap();
    let x = col(&r, "dq.x");
    let mut worst = 0.0f64;
    for (i, &t) in r.times.iter().enumerate() {
        worst = worst.max((x[i] - dahlquist_exact(t, 2.0, 1.5, 0.5, 0.55, 1.0)).abs());
    }
    eprintln!("dahlquist ME: largest |x - exact| {worst:.3e}");
    // The kick is there (x jumps by 1 at 0.55 s: without it x(2) = 0.25 + 1.25 e^-4).
    let last = *x.last().unwrap();
    assert!((last - dahlquist_exact(2.0, 2.0, 1.5, 0.5, 0.55, 1.0)).abs() < 1e-8, "x(2) = {last}");
    assert!((last - dahlquist_exact(2.0, 2.0, 1.5, 0.5, 1e300, 0.0)).abs() > 0.05);
    // DOPRI5 at rel 1e-10: the global error stays near the tolerance.
    assert!(worst < 1e-8, "x off the exact solution by {worst:e}");
}

/// The Co-Simulation Dahlquist unit's recurrence (dahlquist.c): n =
/// ceil(H / h_int) Euler substeps.
fn euler(x: f64, k: f64, h_int: f64, big_h: f64) -> f64 {
    let n = ((big_h / h_int - 1e-9).ceil() as i32).max(1);
    let dt = big_h / n as f64;
    let mut x = x;
    for _ in 0..n {
        x *= 1.0 - k * dt;
    }
    x
}

#[test]
fn an_me_unit_fed_by_a_cs_unit_through_the_master() {
    let dir = tempfile::tempdir().unwrap();
    me_fmu("dahlquist_me", dir.path(), &[]);
    common::c_fmu("dahlquist", dir.path(), &[], None);
    let scenario = write(
        &dir.path().join("coupled.toml"),
        r#"
connections = ["src.x -> me.u"]
record = ["src.x", "me.x"]
[experiment]
start = 0.0
stop = 1.0
step = 0.05
algorithm = "jacobi"
[instances.src]
fmu = "dahlquist.fmu"
parameters = { k = 1.0, x0 = 2.0 }
[instances.me]
fmu = "dahlquist_me.fmu"
tolerance = 1e-10
parameters = { k = 3.0, x0 = 0.0 }
"#,
    );
    let s = Scenario::load(&scenario, &Overrides::default()).unwrap();
    let r = Master::new(&s).unwrap().run(|_| {}).unwrap();
    let (src, me) = (col(&r, "src.x"), col(&r, "me.x"));
    // Jacobi: over [t_n, t_n + h] the ME unit holds u = src.x(t_n), so
    // x_{n+1} = u/k + (x_n - u/k) e^{-k h} exactly.
    let (k, h) = (3.0, 0.05);
    let (mut xs, mut xm, mut worst) = (2.0f64, 0.0f64, 0.0f64);
    for i in 0..r.times.len() {
        assert_eq!(src[i].to_bits(), xs.to_bits(), "the Co-Simulation side at t = {}", r.times[i]);
        worst = worst.max((me[i] - xm).abs());
        xm = xs / k + (xm - xs / k) * (-k * h).exp();
        xs = euler(xs, 1.0, 0.01, h);
    }
    eprintln!("ME fed by CS: largest |x - held-input solution| {worst:.3e}");
    assert!(worst < 1e-8, "{worst:e}");
    assert!(me[r.times.len() - 1] > 0.2, "the input reached the ME unit: {:?}", me.last());
}

/// An archive with both kinds: the Co-Simulation Dahlquist (Euler inside
/// fmi2DoStep) and the Model Exchange one (integrated by the harness).
fn both_kinds(dir: &Path) -> PathBuf {
    let cs = common::compile("dahlquist", dir, &[]);
    let me = common::compile("dahlquist_me", dir, &[]);
    let xml = std::fs::read_to_string(common::c_fmus().join("dahlquist_me.xml")).unwrap().replace(
        "<ModelExchange modelIdentifier=\"dahlquist_me\"/>",
        "<ModelExchange modelIdentifier=\"dahlquist_me\"/>\n  <CoSimulation modelIdentifier=\"dahlquist\" canHandleVariableCommunicationStepSize=\"true\"/>",
    );
    let path = dir.join("both.fmu");
    common::zip(
        &path,
        &[
            ("modelDescription.xml", xml.into_bytes()),
            ("binaries/linux64/dahlquist.so", std::fs::read(cs).unwrap()),
            ("binaries/linux64/dahlquist_me.so", std::fs::read(me).unwrap()),
        ],
    );
    path
}

#[test]
fn an_archive_with_both_kinds_runs_co_simulation_unless_told() {
    let dir = tempfile::tempdir().unwrap();
    both_kinds(dir.path());
    let text = |interface: &str| {
        format!(
            "record = [\"dq.x\"]\n[experiment]\nstop = 1.0\nstep = 0.1\n[instances.dq]\nfmu = \"both.fmu\"\n{interface}\nparameters = {{ k = 2.0, x0 = 1.5 }}\n"
        )
    };
    let run = |name: &str, interface: &str| {
        let p = write(&dir.path().join(name), &text(interface));
        let s = Scenario::load(&p, &Overrides::default()).unwrap();
        let interface = s.instances[0].fmu.interface;
        let r = Master::new(&s).unwrap().run(|_| {}).unwrap();
        (interface, col(&r, "dq.x"), r.times.clone())
    };
    let (kind, cs, time) = run("default.toml", "");
    assert_eq!(kind, Interface::CoSimulation);
    let mut x = 1.5;
    for (i, v) in cs.iter().enumerate().skip(1) {
        x = euler(x, 2.0, 0.01, 0.1);
        assert_eq!(v.to_bits(), x.to_bits(), "Co-Simulation at t = {}", time[i]);
    }
    let (kind, me, time) = run("me.toml", "interface = \"model-exchange\"\ntolerance = 1e-10");
    assert_eq!(kind, Interface::ModelExchange);
    for (i, v) in me.iter().enumerate() {
        let exact = 1.5 * (-2.0 * time[i]).exp();
        assert!((v - exact).abs() < 1e-8, "Model Exchange at t = {}: {v} vs {exact}", time[i]);
    }
    // The two kinds differ by Euler's error (first order in h_int = 0.01).
    let end = cs.len() - 1;
    assert!((cs[end] - me[end]).abs() > 1e-4, "{} vs {}", cs[end], me[end]);
    let (kind, _, _) = run("cs.toml", "interface = \"co-simulation\"");
    assert_eq!(kind, Interface::CoSimulation);

    // One FMU: --interface.
    let out = dir.path().join("out");
    let both = dir.path().join("both.fmu");
    let o = harness(&[
        "run",
        both.to_str().unwrap(),
        "--interface",
        "model-exchange",
        "--set",
        "k=2",
        "--set",
        "x0=1.5",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let (h, c) = read_csv(&out.join("results.csv"));
    let (t, x) = (column(&h, &c, "time"), column(&h, &c, "x"));
    let worst = t.iter().zip(x).map(|(t, x)| (x - 1.5 * (-2.0 * t).exp()).abs()).fold(0.0, f64::max);
    // The default tolerance, 1e-6 relative.
    assert!(worst < 1e-5, "--interface model-exchange: {worst:e}");
    let euler_end = (0..10).fold(1.5, |x, _| euler(x, 2.0, 0.01, 0.1));
    assert!((x[x.len() - 1] - euler_end).abs() > 1e-4, "ran the Co-Simulation side");
}

#[test]
fn a_missing_kind_or_function_is_refused_naming_the_file_and_what_is_missing() {
    let dir = tempfile::tempdir().unwrap();
    let cs_only = common::c_fmu("dahlquist", dir.path(), &[], None);
    // The scenario names the file, the instance and its entry.
    let p = write(
        &dir.path().join("wrong.toml"),
        "[experiment]\nstop = 1.0\nstep = 0.1\n[instances.dq]\nfmu = \"dahlquist.fmu\"\ninterface = \"model-exchange\"\n",
    );
    let e = Scenario::load(&p, &Overrides::default()).err().expect("refused").to_string();
    assert!(e.contains("wrong.toml: instances.dq.interface:"), "{e}");
    assert!(
        e.contains("dahlquist.fmu: not a Model Exchange FMU: modelDescription.xml has no <ModelExchange> element"),
        "{e}"
    );
    let o = harness(&["run", p.to_str().unwrap(), "--out", dir.path().join("o1").to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("instances.dq.interface"), "{}", stderr(&o));

    let o = harness(&[
        "run",
        cs_only.to_str().unwrap(),
        "--interface",
        "model-exchange",
        "--out",
        dir.path().join("o2").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("dahlquist.fmu: not a Model Exchange FMU"), "{}", stderr(&o));

    // An unknown kind; a tolerance on a Co-Simulation instance.
    let p = write(
        &dir.path().join("bogus.toml"),
        "[experiment]\nstop = 1.0\nstep = 0.1\n[instances.dq]\nfmu = \"dahlquist.fmu\"\ninterface = \"model_exchange\"\n",
    );
    let e = Scenario::load(&p, &Overrides::default()).err().expect("refused").to_string();
    assert!(
        e.contains("instances.dq.interface: \"model_exchange\" is not an interface (co-simulation, model-exchange)"),
        "{e}"
    );
    let p = write(
        &dir.path().join("tol.toml"),
        "[experiment]\nstop = 1.0\nstep = 0.1\n[instances.dq]\nfmu = \"dahlquist.fmu\"\ntolerance = 1e-8\n",
    );
    let e = Scenario::load(&p, &Overrides::default()).err().expect("refused").to_string();
    assert!(
        e.contains("instances.dq.tolerance: a tolerance is for the harness's integrator of a Model Exchange instance"),
        "{e}"
    );

    // An ME FMU without fmi2GetDerivatives: the load names the function.
    let sub = dir.path().join("omit");
    std::fs::create_dir(&sub).unwrap();
    let omitted = me_fmu("dahlquist_me", &sub, &["OMIT_GET_DERIVATIVES"]);
    match Fmu::load_as(&omitted, Interface::ModelExchange) {
        Err(e @ LoadError::MissingSymbols { .. }) => {
            assert!(
                e.to_string().contains("binaries/linux64/dahlquist_me.so does not export fmi2GetDerivatives"),
                "{e}"
            )
        }
        other => panic!("{other:?}"),
    }
    let o = harness(&["run", omitted.to_str().unwrap(), "--out", dir.path().join("o3").to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("does not export fmi2GetDerivatives"), "{}", stderr(&o));

    // Loading an ME-only FMU as Co-Simulation keeps its old error.
    let ball = me_fmu("ball", dir.path(), &[]);
    assert!(matches!(Fmu::load(&ball), Err(LoadError::NotCoSimulation { model_exchange: true, .. })));
    let d = Described::read(&ball).unwrap();
    assert_eq!(d.interface, Interface::ModelExchange);
    assert!(d.with_interface(Interface::CoSimulation).is_err());
}

/// exp(M t) w0 for a small matrix M: scaling and squaring of the Taylor
/// series (30 terms on M t / 2^12), to rounding for the norms used here.
fn expm_apply(m: &[Vec<f64>], t: f64, w0: &[f64]) -> Vec<f64> {
    let n = w0.len();
    let mul = |a: &[Vec<f64>], b: &[Vec<f64>]| -> Vec<Vec<f64>> {
        (0..n).map(|i| (0..n).map(|j| (0..n).map(|k| a[i][k] * b[k][j]).sum()).collect()).collect()
    };
    let s = 2f64.powi(12);
    let a: Vec<Vec<f64>> = m.iter().map(|r| r.iter().map(|v| v * t / s).collect()).collect();
    let mut e: Vec<Vec<f64>> = (0..n).map(|i| (0..n).map(|j| if i == j { 1.0 } else { 0.0 }).collect()).collect();
    let mut term = e.clone();
    for k in 1..30 {
        term = mul(&term, &a).into_iter().map(|r| r.into_iter().map(|v| v / k as f64).collect()).collect();
        for i in 0..n {
            for j in 0..n {
                e[i][j] += term[i][j];
            }
        }
    }
    for _ in 0..12 {
        e = mul(&e, &e);
    }
    (0..n).map(|i| (0..n).map(|j| e[i][j] * w0[j]).sum()).collect()
}

/// Two Model Exchange Dahlquist units in a feedback through a linear map,
/// `a.x -> b.u` and `b.x * -2 + 0.5 -> a.u`, with a's kick at 0.55 s (a
/// time event of one instance):
///   a' = -a - 2 b + 0.5,  b' = -3 b + a,  a(0) = 1, b(0) = 0, a += 1 at 0.55 s.
/// The exact solution is exp(M t) of the affine system.
fn feedback_exact(t: f64) -> (f64, f64) {
    let m = vec![vec![-1.0, -2.0, 0.5], vec![1.0, -3.0, 0.0], vec![0.0, 0.0, 0.0]];
    let tk = 0.55;
    let w = if t < tk {
        expm_apply(&m, t, &[1.0, 0.0, 1.0])
    } else {
        let mut w = expm_apply(&m, tk, &[1.0, 0.0, 1.0]);
        w[0] += 1.0;
        expm_apply(&m, t - tk, &w)
    };
    (w[0], w[1])
}

const FEEDBACK: &str = r#"
connections = ["a.x -> b.u", "b.x * -2 + 0.5 -> a.u"]
record = ["a.x", "b.x"]
[experiment]
start = 0.0
stop = 2.0
step = 0.1
algorithm = "one-ode"
[instances.a]
fmu = "dahlquist_me.fmu"
tolerance = 1e-10
parameters = { k = 1.0, x0 = 1.0, t_kick = 0.55, kick = 1.0 }
[instances.b]
fmu = "dahlquist_me.fmu"
tolerance = 1e-10
parameters = { k = 3.0, x0 = 0.0 }
"#;

#[test]
fn one_ode_couples_model_exchange_units_as_their_exact_joint_solution() {
    let dir = tempfile::tempdir().unwrap();
    me_fmu("dahlquist_me", dir.path(), &[]);
    let p = write(&dir.path().join("feedback.toml"), FEEDBACK);
    let s = Scenario::load(&p, &Overrides::default()).unwrap();
    let r = Master::new(&s).unwrap().run(|_| {}).unwrap();
    let (a, b) = (col(&r, "a.x"), col(&r, "b.x"));
    let mut worst = 0.0f64;
    for (i, &t) in r.times.iter().enumerate() {
        let (ea, eb) = feedback_exact(t);
        worst = worst.max((a[i] - ea).abs()).max((b[i] - eb).abs());
    }
    let (steps, _, events) = r.one_ode.expect("the one-ODE counts");
    eprintln!("one ODE, two Dahlquist units in feedback: largest error {worst:.3e}, {steps} steps, {events} events");
    // The kick is a's time event, handled once by the joint integration.
    assert_eq!(events, 1);
    assert!(worst < 1e-8, "one ODE off the exact joint solution by {worst:e}");

    // The same scenario co-simulated (inputs held over 0.1 s) is off by the
    // coupling error: what the one ODE removes.
    let o = Overrides { algorithm: Some(harness_system::scenario::Algorithm::GaussSeidel), ..Overrides::default() };
    let s = Scenario::load(&p, &o).unwrap();
    let r = Master::new(&s).unwrap().run(|_| {}).unwrap();
    let b_cs = col(&r, "b.x");
    let cs = r.times.iter().enumerate().map(|(i, &t)| (b_cs[i] - feedback_exact(t).1).abs()).fold(0.0, f64::max);
    eprintln!("the same co-simulated (Gauss-Seidel, 0.1 s): largest error of b {cs:.3e}");
    assert!(cs > 1e-3, "{cs:e}");
}

/// The bouncing ball feeding a Dahlquist unit, `ball.h -> dq.u`, in one
/// ODE: each bounce (a state event of the ball) stops the joint
/// integration, and dq integrates the ball's exact height,
/// x(t) = int_0^t e^{-k (t - s)} h(s) ds.
#[test]
fn one_ode_stops_at_every_state_event_of_one_instance() {
    let dir = tempfile::tempdir().unwrap();
    me_fmu("ball", dir.path(), &[]);
    me_fmu("dahlquist_me", dir.path(), &[]);
    let p = write(
        &dir.path().join("ball_dq.toml"),
        r#"
connections = ["ball.h -> dq.u"]
record = ["ball.h", "ball.bounces", "dq.x"]
[experiment]
start = 0.0
stop = 2.0
step = 0.1
algorithm = "one-ode"
[instances.ball]
fmu = "ball.fmu"
tolerance = 1e-10
[instances.dq]
fmu = "dahlquist_me.fmu"
parameters = { k = 2.0, x0 = 0.0 }
"#,
    );
    let s = Scenario::load(&p, &Overrides::default()).unwrap();
    let r = Master::new(&s).unwrap().run(|_| {}).unwrap();
    let (g, e, h0, k) = (9.81, 0.7, 1.0, 2.0);
    let (h, nb, x) = (col(&r, "ball.h"), col(&r, "ball.bounces"), col(&r, "dq.x"));
    // x by Simpson's rule between the bounces (h is a parabola there).
    let truth = |t: f64| {
        let (_, _, _, bounces) = ball(t, g, e, h0);
        let mut edges = vec![0.0];
        edges.extend(bounces.iter().copied().filter(|&b| b < t));
        edges.push(t);
        let mut sum = 0.0;
        for w in edges.windows(2) {
            let (a, b, m) = (w[0], w[1], 2000);
            let dt = (b - a) / m as f64;
            let f = |s: f64| (-k * (t - s)).exp() * ball(s.min(b - 1e-15).max(a), g, e, h0).0.max(0.0);
            let mut part = f(a) + f(b);
            for i in 1..m {
                part += if i % 2 == 1 { 4.0 } else { 2.0 } * f(a + i as f64 * dt);
            }
            sum += part * dt / 3.0;
        }
        sum
    };
    let (mut worst_h, mut worst_x) = (0.0f64, 0.0f64);
    for (i, &t) in r.times.iter().enumerate() {
        let (hc, _, nc, _) = ball(t, g, e, h0);
        assert_eq!(nb[i] as i32, nc, "bounces at t = {t}");
        worst_h = worst_h.max((h[i] - hc).abs());
        worst_x = worst_x.max((x[i] - truth(t)).abs());
    }
    let (_, _, events) = r.one_ode.expect("the one-ODE counts");
    let bounces = ball(2.0, g, e, h0).2;
    eprintln!("ball -> dq in one ODE: {events} events for {bounces} bounces, |h - exact| {worst_h:.3e}, |x - exact| {worst_x:.3e}");
    assert_eq!(events, bounces as u64, "one joint event per bounce");
    assert!(bounces >= 4);
    assert!(worst_h < 1e-8, "{worst_h:e}");
    assert!(worst_x < 1e-8, "{worst_x:e}");
}

#[test]
fn one_ode_refuses_a_loop_through_direct_feedthrough_and_co_simulation_instances() {
    let dir = tempfile::tempdir().unwrap();
    // Dahlquist's x declared to depend directly on u: a.x -> b.u -> b.x -> a.u
    // closes a loop through direct feedthrough.
    let xml = std::fs::read_to_string(common::c_fmus().join("dahlquist_me.xml"))
        .unwrap()
        .replace(r#"<Unknown index="1" dependencies=""/>"#, r#"<Unknown index="1" dependencies="6"/>"#);
    common::c_fmu("dahlquist_me", dir.path(), &[], Some(&xml));
    let p = write(&dir.path().join("loop.toml"), FEEDBACK);
    let s = Scenario::load(&p, &Overrides::default()).unwrap();
    let e = Master::new(&s).err().expect("refused").to_string();
    assert!(e.contains("loop.toml: algebraic loop through direct feedthrough"), "{e}");
    assert!(e.contains("(instances a, b)") || e.contains("(instances b, a)"), "{e}");

    // A Co-Simulation-only FMU, and an instance told to co-simulate.
    let dir = tempfile::tempdir().unwrap();
    common::c_fmu("dahlquist", dir.path(), &[], None);
    let text =
        "[experiment]\nstop = 1.0\nstep = 0.1\nalgorithm = \"one-ode\"\n[instances.dq]\nfmu = \"dahlquist.fmu\"\n";
    let p = write(&dir.path().join("cs.toml"), text);
    let e = Scenario::load(&p, &Overrides::default()).err().expect("refused").to_string();
    assert!(e.contains("cs.toml: instances.dq.fmu:") && e.contains("not a Model Exchange FMU"), "{e}");
    let p = write(&dir.path().join("told.toml"), &format!("{text}interface = \"co-simulation\"\n"));
    let e = Scenario::load(&p, &Overrides::default()).err().expect("refused").to_string();
    assert!(e.contains("told.toml: instances.dq.interface:") && e.contains("cannot join it"), "{e}");
}

#[test]
fn probe_child_entry() {
    common::probe_child_entry();
}

fn validate_me(fmu: &Path) -> harness_host::validate::Report {
    harness_host::validate::validate_with(fmu, harness_host::validate::Probe::Command(common::probe_command()))
}

fn errors(r: &harness_host::validate::Report) -> String {
    r.errors().map(|f| format!("[{}] {}", f.check, f.message)).collect::<Vec<_>>().join("\n")
}

/// `harness validate` on Model Exchange archives: the ball passes the
/// static checks and the Model Exchange probe (its functions, the event
/// iteration, states, derivatives and indicators finite, Euler steps with
/// fmi2CompletedIntegratorStep); a Derivatives entry that is no derivative
/// and a binary without fmi2GetDerivatives are errors naming them.
#[test]
fn validate_checks_model_exchange_archives() {
    let dir = tempfile::tempdir().unwrap();
    let r = validate_me(&me_fmu("ball", dir.path(), &[]));
    assert!(r.ok(), "{r}");
    for step in [
        "probe: Model Exchange: symbols",
        "probe: Model Exchange: initialization and event iteration",
        "probe: Model Exchange: states, derivatives and indicators",
        "probe: Model Exchange: integration steps",
    ] {
        assert!(r.findings.iter().any(|f| f.check == step && f.severity == Severity::Info), "no {step}:\n{r}");
    }
    assert!(r.to_string().contains("2 states (ModelStructure/Derivatives), 1 event indicators"), "{r}");

    // Derivatives lists h itself (index 1), not der(h).
    let xml = std::fs::read_to_string(common::c_fmus().join("ball.xml"))
        .unwrap()
        .replace(r#"<Unknown index="2" dependencies="3"/>"#, r#"<Unknown index="1" dependencies="3"/>"#);
    let broken = tempfile::tempdir().unwrap();
    let r = validate_me(&common::c_fmu("ball", broken.path(), &[], Some(&xml)));
    assert!(!r.ok(), "{r}");
    assert!(errors(&r).contains("[rules]") && errors(&r).contains("Derivatives"), "{r}");

    let r = validate_me(&me_fmu("dahlquist_me", dir.path(), &["OMIT_GET_DERIVATIVES"]));
    assert!(errors(&r).contains("fmi2GetDerivatives"), "{r}");
}
