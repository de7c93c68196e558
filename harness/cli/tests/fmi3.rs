//! FMI 3.0 Co-Simulation FMUs through the harness, on a C FMU of
//! tests/c_fmus written as another tool would (dahlquist3.c): the
//! description's view (what is kept, what is left out and said), stepping
//! against the unit's exact Euler recurrence through a scenario and
//! `harness run`, every exchanged type (Float64, Int32, Int64, Boolean,
//! String), FMU states, and the errors naming the file and what is missing.

mod common;

use harness_host::fmu::{Described, FmiVersion, Fmu, Interface, LoadError, StepResult};
use harness_master::Master;
use harness_system::scenario::{Overrides, Scenario};
use std::path::Path;
use std::process::Command;

/// dahlquist3.c's recurrence: n = ceil(H / h_int) Euler substeps.
fn euler(x: f64, k: f64, h_int: f64, big_h: f64) -> (f64, i64) {
    let n = ((big_h / h_int - 1e-9).ceil() as i32).max(1);
    let dt = big_h / n as f64;
    let mut x = x;
    for _ in 0..n {
        x *= 1.0 - k * dt;
    }
    (x, n as i64)
}

fn vr(d: &Described, name: &str) -> u32 {
    d.variable(name).unwrap_or_else(|| panic!("no variable {name}")).value_reference
}

#[test]
fn the_view_keeps_the_scalar_types_and_names_what_it_leaves_out() {
    let dir = tempfile::tempdir().unwrap();
    let path = common::c_fmu3("dahlquist3", dir.path(), &[]);
    let d = Described::read(&path).unwrap();
    assert_eq!(FmiVersion::of(&d.description), FmiVersion::V3);
    assert_eq!(d.description.guid, "{a1d3f5b7-9c2e-4f60-8b1a-3c5e7f9a2b4d}");
    assert_eq!(d.interface, Interface::CoSimulation);
    assert_eq!(d.model_identifier(), "dahlquist3");
    for name in ["x", "k", "x0", "h_int", "steps", "substeps", "halved", "flip", "label", "label_out", "offset"] {
        assert!(d.variable(name).is_some(), "{name} kept");
    }
    let left_out: Vec<String> = d.warnings.iter().map(|w| w.to_string()).collect();
    for (name, why) in [("gain32", "Float32"), ("byte", "UInt8"), ("vector", "array")] {
        assert!(d.variable(name).is_none(), "{name} left out");
        assert!(left_out.iter().any(|w| w.contains(name) && w.contains(why)), "{name}: {left_out:?}");
    }
    // ModelStructure by value reference became indices of the view.
    let outputs = &d.description.model_structure.outputs.as_ref().unwrap().unknowns;
    let x_index = d.description.index_of("x").unwrap();
    assert!(outputs.iter().any(|u| u.index == x_index && u.dependencies.as_deref() == Some(&[][..])));
    let caps = d.capabilities();
    assert_eq!(caps.can_get_and_set_fmu_state, Some(true));
}

#[test]
fn a_scenario_steps_the_fmi3_unit_exactly_with_every_type() {
    let dir = tempfile::tempdir().unwrap();
    common::c_fmu3("dahlquist3", dir.path(), &[]);
    let p = dir.path().join("dq3.toml");
    std::fs::write(
        &p,
        r#"
record = ["dq.x", "dq.steps", "dq.substeps", "dq.halved"]
[experiment]
stop = 1.0
step = 0.1
[instances.dq]
fmu = "dahlquist3.fmu"
parameters = { k = 2.0, x0 = 1.5, offset = 1000, flip = false, label = "hello" }
"#,
    )
    .unwrap();
    let s = Scenario::load(&p, &Overrides::default()).unwrap();
    let r = Master::new(&s).unwrap().run(|_| {}).unwrap();
    assert_eq!(r.rows.len(), 11);
    let (mut x, mut sub) = (1.5, 1000i64);
    for (i, row) in r.rows.iter().enumerate() {
        if i > 0 {
            let (nx, n) = euler(x, 2.0, 0.01, 0.1);
            x = nx;
            sub += n;
        }
        assert_eq!(row[0].to_bits(), x.to_bits(), "x at t = {}", r.times[i]);
        assert_eq!(row[1], i as f64, "steps (Int32) at t = {}", r.times[i]);
        assert_eq!(row[2], sub as f64, "substeps (Int64) at t = {}", r.times[i]);
        assert_eq!(row[3], if x.abs() < 0.75 { 1.0 } else { 0.0 }, "halved (Boolean) at t = {}", r.times[i]);
    }
    // The closed form of the recurrence: x0 (1 - k h)^(10 m).
    let closed = 1.5 * (1.0f64 - 0.02).powi(100);
    assert!((x - closed).abs() < 1e-12, "{x} vs {closed}");

    // One FMU through the command line: the same numbers in results.csv.
    let out = dir.path().join("out");
    let o = Command::new(env!("CARGO_BIN_EXE_harness"))
        .args(["run", dir.path().join("dahlquist3.fmu").to_str().unwrap(), "--set", "k=2", "--set", "x0=1.5"])
        .args(["--set", "flip=true", "--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let mut rd = csv::Reader::from_path(out.join("results.csv")).unwrap();
    let headers: Vec<String> = rd.headers().unwrap().iter().map(str::to_string).collect();
    let xi = headers.iter().position(|h| h == "x").unwrap();
    let last: Vec<f64> = rd.records().last().unwrap().unwrap().iter().map(|v| v.parse().unwrap()).collect();
    // flip = true starts from -x0 (a Boolean parameter set through fmi3SetBoolean).
    assert_eq!(last[xi].to_bits(), (-x).to_bits(), "{} vs {}", last[xi], -x);
}

#[test]
fn states_strings_and_the_instance_api() {
    let dir = tempfile::tempdir().unwrap();
    let path = common::c_fmu3("dahlquist3", dir.path(), &[]);
    let d = Described::read(&path).unwrap();
    let fmu = Fmu::load(&path).unwrap();
    assert_eq!(fmu.fmi_version(), FmiVersion::V3);
    assert!(fmu.library_path().ends_with("binaries/x86_64-linux/dahlquist3.so"));
    assert!(fmu.instantiate("v2", false).is_err(), "an FMI 3.0 FMU is not instantiated through fmi2Instantiate");
    let mut inst = fmu.instantiate3("dq", false).unwrap();
    let (x, label, out) = (vr(&d, "x"), vr(&d, "label"), vr(&d, "label_out"));
    inst.set_string(&[label], &["a label"]).unwrap();
    inst.setup_experiment(None, 0.0, None).unwrap();
    inst.enter_initialization_mode().unwrap();
    inst.exit_initialization_mode().unwrap();
    assert_eq!(inst.get_string(&[out]).unwrap(), vec!["a label".to_string()]);
    assert_eq!(inst.do_step(0.0, 0.1, false).unwrap(), StepResult::Ok);
    let state = inst.get_state().unwrap();
    let mut v = [0.0];
    inst.do_step(0.1, 0.1, false).unwrap();
    inst.get_real(&[x], &mut v).unwrap();
    let after = v[0];
    inst.set_state(&state).unwrap();
    inst.do_step(0.1, 0.1, false).unwrap();
    inst.get_real(&[x], &mut v).unwrap();
    assert_eq!(v[0].to_bits(), after.to_bits(), "the restored state steps the same");
    let expected = euler(euler(1.0, 1.0, 0.01, 0.1).0, 1.0, 0.01, 0.1).0;
    assert_eq!(after.to_bits(), expected.to_bits());
    // A wrong step start is the FMU's error, with its message.
    let e = inst.do_step(5.0, 0.1, false).unwrap_err();
    assert!(e.to_string().contains("dq: fmi3DoStep returned fmi3Error: fmi3DoStep: currentCommunicationPoint"), "{e}");
    inst.terminate().unwrap();
}

fn load_err(path: &Path) -> String {
    match Fmu::load(path) {
        Ok(_) => panic!("{} loaded", path.display()),
        Err(e) => e.to_string(),
    }
}

#[test]
fn fmi3_archives_without_what_they_need_are_refused_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let omit = common::c_fmu3("dahlquist3", dir.path(), &["OMIT_DOSTEP"]);
    let e = load_err(&omit);
    assert!(e.contains("binaries/x86_64-linux/dahlquist3.so does not export fmi3DoStep"), "{e}");

    // The binary in the FMI 2.0 folder only.
    let xml = std::fs::read(common::c_fmus().join("dahlquist3.xml")).unwrap();
    let lib = common::compile("dahlquist3", dir.path(), &[]);
    let wrong = dir.path().join("wrong_folder.fmu");
    common::zip(
        &wrong,
        &[("modelDescription.xml", xml.clone()), ("binaries/linux64/dahlquist3.so", std::fs::read(&lib).unwrap())],
    );
    let e = load_err(&wrong);
    assert!(
        e.contains("wrong_folder.fmu: no binaries/x86_64-linux/dahlquist3.so: binary for linux64 (dahlquist3.so) only"),
        "{e}"
    );

    // A ModelExchange element whose binary lacks the Model Exchange
    // functions: loading it as Model Exchange names them, exit code 2.
    let text = String::from_utf8(xml)
        .unwrap()
        .replace("<CoSimulation", "<ModelExchange modelIdentifier=\"dahlquist3\"/>\n  <CoSimulation");
    let sub = dir.path().join("no_me");
    std::fs::create_dir(&sub).unwrap();
    let no_me = std::fs::read(common::compile("dahlquist3", &sub, &["NO_ME_STUBS"])).unwrap();
    let both = dir.path().join("both3.fmu");
    common::zip(&both, &[("modelDescription.xml", text.into_bytes()), ("binaries/x86_64-linux/dahlquist3.so", no_me)]);
    let e = match Fmu::load_as(&both, Interface::ModelExchange) {
        Err(e) => e.to_string(),
        Ok(_) => panic!("loaded"),
    };
    assert!(
        e.contains("both3.fmu: binaries/x86_64-linux/dahlquist3.so does not export fmi3UpdateDiscreteStates"),
        "{e}"
    );
    assert!(e.contains("fmi3GetContinuousStateDerivatives"), "{e}");
    let p = dir.path().join("me3.toml");
    std::fs::write(
        &p,
        "[experiment]\nstop = 1.0\nstep = 0.1\n[instances.dq]\nfmu = \"both3.fmu\"\ninterface = \"model-exchange\"\n",
    )
    .unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_harness"))
        .args(["run", p.to_str().unwrap(), "--out", dir.path().join("o").to_str().unwrap()])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("instances.dq.fmu") && err.contains("does not export fmi3UpdateDiscreteStates"), "{err}");
    // Its Co-Simulation still runs by default.
    assert!(Fmu::load(&both).is_ok());
    // A description of neither kind names its version.
    let none = dir.path().join("none.fmu");
    common::zip(
        &none,
        &[(
            "modelDescription.xml",
            b"<fmiModelDescription fmiVersion=\"3.0\" modelName=\"x\" instantiationToken=\"t\"/>".to_vec(),
        )],
    );
    assert!(matches!(Fmu::load(&none), Err(LoadError::NoInterface { .. })));
    assert!(load_err(&none).contains("fmiVersion=\"3.0\""), "{}", load_err(&none));
}

/// `harness validate` on FMI 3.0 archives: the description's consistency
/// (value references, ModelStructure, derivatives), the binaries of the
/// platform tuples read for their FMI 3.0 functions; the probe, which
/// drives FMI 2.0 instances, is said not to run. A description with a
/// duplicated value reference, a derivative naming no variable and an
/// Output that is a parameter is refused naming each.
#[test]
fn validate_checks_fmi3_archives() {
    use harness_host::validate::{validate_with, Probe};
    let dir = tempfile::tempdir().unwrap();
    let fmu = common::c_fmu3("dahlquist3", dir.path(), &[]);
    let r = validate_with(&fmu, Probe::Skip);
    assert!(r.ok(), "{r}");
    let text = r.to_string();
    assert!(text.contains("the FMI 3.0 description is consistent"), "{text}");
    assert!(text.contains("binaries/x86_64-linux/dahlquist3.so exports all"), "{text}");
    assert!(text.contains("dynamic probe not run"), "{text}");
    // The arrays and types the harness leaves out are said.
    assert!(text.contains("vector") && text.contains("left out"), "{text}");

    let xml = std::fs::read_to_string(common::c_fmus().join("dahlquist3.xml"))
        .unwrap()
        .replace(r#"name="x0" valueReference="2""#, r#"name="x0" valueReference="1""#)
        .replace(r#"name="h_int" valueReference="3""#, r#"name="h_int" valueReference="3" derivative="99""#)
        .replace(r#"<Output valueReference="4" dependencies=""/>"#, r#"<Output valueReference="3" dependencies=""/>"#);
    let bad = dir.path().join("bad3.fmu");
    let lib = std::fs::read(common::compile("dahlquist3", dir.path(), &[])).unwrap();
    common::zip(&bad, &[("modelDescription.xml", xml.into_bytes()), ("binaries/x86_64-linux/dahlquist3.so", lib)]);
    let r = validate_with(&bad, Probe::Skip);
    let errors: Vec<String> = r.errors().map(|f| f.message.clone()).collect();
    let has = |s: &str| errors.iter().any(|e| e.contains(s));
    assert!(has("valueReference 1 is used by \"k\" and \"x0\""), "{r}");
    assert!(has("\"h_int\": derivative=\"99\" is not the valueReference of a variable"), "{r}");
    assert!(has("ModelStructure/Output lists \"h_int\", which is not of causality output"), "{r}");
    assert!(has("the output \"steps\" is not listed in ModelStructure/Output"), "{r}");
    assert!(!r.ok());
}
