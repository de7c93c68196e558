//! The FMU layer against third-party FMUs written in C by this test suite
//! (tests/c_fmus): loading, info, validate, exact stepping, all four types,
//! FMU states, error messages; and LoadError naming what is wrong.

mod common;

use harness_host::fmu::{Fmu, LoadError, Status, StepResult};
use harness_host::validate::{self, Probe, Severity};
use std::path::Path;

#[test]
fn probe_child_entry() {
    common::probe_child_entry();
}

fn vr(fmu: &Fmu, name: &str) -> u32 {
    fmu.variable(name).unwrap_or_else(|| panic!("no variable {name}")).value_reference
}

/// The Dahlquist unit's own recurrence: n = ceil(H / h_int) substeps of
/// x = x * (1 - k dt), as in dahlquist.c.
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
fn dahlquist_loads_and_steps_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let path = common::c_fmu("dahlquist", dir.path(), &[], None);
    let fmu = Fmu::load(&path).unwrap();
    assert_eq!(fmu.description.model_name, "Dahlquist");
    assert!(
        fmu.resource_uri().starts_with("file:///") && fmu.resource_uri().ends_with("/resources"),
        "{}",
        fmu.resource_uri()
    );

    let (x, k, x0, h_int) = (vr(&fmu, "x"), vr(&fmu, "k"), vr(&fmu, "x0"), vr(&fmu, "h_int"));
    let mut inst = fmu.instantiate("dq", false).unwrap();
    assert_eq!(inst.name(), "dq");
    inst.set_real(&[k, x0], &[2.0, 1.5]).unwrap();
    inst.setup_experiment(None, 0.0, Some(1.0)).unwrap();
    inst.enter_initialization_mode().unwrap();
    inst.exit_initialization_mode().unwrap();
    let mut out = [0.0];
    inst.get_real(&[x], &mut out).unwrap();
    assert_eq!(out[0], 1.5);

    let (kk, h, big_h) = (2.0, 0.01, 0.1);
    let mut expected = 1.5;
    let mut t = 0.0;
    for m in 1..=10 {
        assert_eq!(inst.do_step(t, big_h, true).unwrap(), StepResult::Ok);
        t += big_h;
        inst.get_real(&[x], &mut out).unwrap();
        expected = euler(expected, kk, h, big_h);
        assert_eq!(out[0].to_bits(), expected.to_bits(), "step {m}: {} vs {expected}", out[0]);
        // The closed form x0 (1 - k h)^(10 m), to rounding.
        let closed = 1.5 * (1.0 - kk * h).powi(10 * m);
        assert!((out[0] - closed).abs() <= 1e-12 * closed.abs(), "step {m}: {} vs closed form {closed}", out[0]);
    }
    let mut hint = [0.0];
    inst.get_real(&[h_int], &mut hint).unwrap();
    assert_eq!(hint[0], 0.01);
    assert!((inst.last_successful_time().unwrap() - 1.0).abs() < 1e-12);

    // FMU state: save, step, restore, the same step gives the same value;
    // serialized state likewise; update_state reuses the state.
    let mut state = inst.get_state().unwrap();
    inst.do_step(t, big_h, false).unwrap();
    inst.get_real(&[x], &mut out).unwrap();
    let after = out[0];
    inst.set_state(&state).unwrap();
    inst.do_step(t, big_h, false).unwrap();
    inst.get_real(&[x], &mut out).unwrap();
    assert_eq!(out[0].to_bits(), after.to_bits());
    let bytes = inst.serialize_state(&state).unwrap();
    let copy = inst.deserialize_state(&bytes).unwrap();
    inst.set_state(&copy).unwrap();
    inst.do_step(t, big_h, false).unwrap();
    inst.get_real(&[x], &mut out).unwrap();
    assert_eq!(out[0].to_bits(), after.to_bits());
    inst.update_state(&mut state).unwrap();

    // An error carries the FMU's logged reason.
    let err = inst.do_step(0.0, big_h, false).unwrap_err();
    assert_eq!(err.function, "fmi2DoStep");
    assert_eq!(err.status, Status::Error);
    assert_eq!(err.instance, "dq");
    assert!(err.message.contains("is not the FMU's time"), "{err}");
    let err = inst.set_real(&[x], &[1.0]).unwrap_err();
    assert!(err.message.contains("x is an output"), "{err}");
    assert!(!err.message.contains("FMU's time"), "messages of an earlier error are not repeated: {err}");
    // Slices of different lengths are refused before calling.
    let err = inst.get_real(&[x, k], &mut out).unwrap_err();
    assert!(err.message.contains("2 value references and 1 values"), "{err}");

    inst.terminate().unwrap();
    inst.reset().unwrap();
    // A state outliving its instance keeps the component alive until dropped.
    drop(inst);
    drop(state);
    drop(copy);
}

#[test]
fn dahlquist_refuses_wrong_guid_with_reason() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = Fmu::load(&common::c_fmu("dahlquist", dir.path(), &[], None)).unwrap();
    let err = fmu.instantiate_with_guid("dq_guid", false, "{wrong}").unwrap_err();
    assert_eq!(err.function, "fmi2Instantiate");
    assert!(err.message.contains("wrong GUID {wrong}"), "{err}");
    let err = fmu.instantiate("dq_early", false).unwrap().do_step(0.0, 0.1, true).unwrap_err();
    assert!(err.message.contains("not allowed before fmi2ExitInitializationMode"), "{err}");
}

#[test]
fn instances_are_independent_and_send() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = std::sync::Arc::new(Fmu::load(&common::c_fmu("dahlquist", dir.path(), &[], None)).unwrap());
    let handles: Vec<_> = (0..4)
        .map(|i| {
            let mut inst = fmu.instantiate(&format!("dq_thread{i}"), false).unwrap();
            let (k, x) = (vr(&fmu, "k"), vr(&fmu, "x"));
            std::thread::spawn(move || {
                inst.set_real(&[k], &[i as f64]).unwrap();
                inst.setup_experiment(None, 0.0, None).unwrap();
                inst.enter_initialization_mode().unwrap();
                inst.exit_initialization_mode().unwrap();
                inst.do_step(0.0, 0.1, true).unwrap();
                let mut out = [0.0];
                inst.get_real(&[x], &mut out).unwrap();
                (i, out[0])
            })
        })
        .collect();
    for h in handles {
        let (i, x) = h.join().unwrap();
        assert_eq!(x.to_bits(), euler(1.0, i as f64, 0.01, 0.1).to_bits());
    }
}

#[test]
fn feedthrough_passes_all_four_types() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = Fmu::load(&common::c_fmu("feedthrough", dir.path(), &[], None)).unwrap();
    let mut inst = fmu.instantiate("ft", false).unwrap();
    inst.setup_experiment(None, 0.0, None).unwrap();
    inst.enter_initialization_mode().unwrap();
    inst.exit_initialization_mode().unwrap();
    let r = [vr(&fmu, "real_in"), vr(&fmu, "real_out")];
    let i = [vr(&fmu, "int_in"), vr(&fmu, "int_out")];
    let b = [vr(&fmu, "bool_in"), vr(&fmu, "bool_out")];
    let s = [vr(&fmu, "string_in"), vr(&fmu, "string_out")];
    let mut t = 0.0;
    for (n, (x, k, flag, text)) in
        [(1.25, -7, true, "héllo wörld"), (-3.5e300, i32::MAX, false, ""), (0.1, 42, true, "with space")]
            .into_iter()
            .enumerate()
    {
        inst.set_real(&r[..1], &[x]).unwrap();
        inst.set_integer(&i[..1], &[k]).unwrap();
        inst.set_boolean(&b[..1], &[flag]).unwrap();
        inst.set_string(&s[..1], &[text]).unwrap();
        assert_eq!(inst.do_step(t, 0.5, true).unwrap(), StepResult::Ok);
        t += 0.5;
        let mut ro = [0.0];
        let mut io = [0];
        let mut bo = [!flag];
        inst.get_real(&r[1..], &mut ro).unwrap();
        inst.get_integer(&i[1..], &mut io).unwrap();
        inst.get_boolean(&b[1..], &mut bo).unwrap();
        let so = inst.get_string(&s[1..]).unwrap();
        assert_eq!((ro[0], io[0], bo[0], so[0].as_str()), (x, k, flag, text), "round {n}");
    }
    // Several at once, and empty calls.
    let mut two = [false; 2];
    inst.get_boolean(&b, &mut two).unwrap();
    assert_eq!(two, [true, true]);
    inst.get_real(&[], &mut []).unwrap();
    assert!(inst.get_string(&[]).unwrap().is_empty());
    // No FMU state: the error says so.
    let err = inst.get_state().unwrap_err();
    assert!(err.message.contains("not supported"), "{err}");
    inst.terminate().unwrap();
}

#[test]
fn info_shows_variables_capabilities_and_feedthrough() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = Fmu::load(&common::c_fmu("dahlquist", dir.path(), &[], None)).unwrap();
    let text = harness_host::info::info(&fmu.described());
    for needle in [
        "Dahlquist",
        "{6f3b2a1e-0d4c-4b8e-9a57-2c1d0e9f8a11}",
        "OtherTool 3.1",
        "canGetAndSetFMUstate",
        "stepSize    0.1",
        "h_int",
        "internal Euler step",
        "1/s",
        "x <- nothing (no direct feedthrough)",
    ] {
        assert!(text.contains(needle), "info lacks {needle:?}:\n{text}");
    }
    let fmu = Fmu::load(&common::c_fmu("feedthrough", dir.path(), &[], None)).unwrap();
    let text = harness_host::info::info(&fmu.described());
    for needle in ["real_out <- real_in (input, dependent)", "string_out <- string_in", "Boolean", "discrete"] {
        assert!(text.contains(needle), "info lacks {needle:?}:\n{text}");
    }
}

fn assert_valid(path: &Path) {
    let report = validate::validate_with(path, Probe::Command(common::probe_command()));
    println!("{report}");
    assert!(report.ok(), "{report}");
    let probed: Vec<&str> = report.findings.iter().map(|f| f.check.as_str()).collect();
    for step in [
        "probe: symbols",
        "probe: wrong GUID",
        "probe: doStep before initialization",
        "probe: start values",
        "probe: initialization and one step",
        "probe: FMU state",
        "probe: free",
    ] {
        assert!(probed.contains(&step), "no finding of {step}:\n{report}");
    }
}

#[test]
fn validate_accepts_the_c_fmus() {
    let dir = tempfile::tempdir().unwrap();
    assert_valid(&common::c_fmu("dahlquist", dir.path(), &[], None));
    assert_valid(&common::c_fmu("feedthrough", dir.path(), &[], None));
}

fn errors_of(report: &validate::Report) -> String {
    report.errors().map(|f| format!("[{}] {}", f.check, f.message)).collect::<Vec<_>>().join("\n")
}

#[test]
fn validate_finds_missing_symbols_wrong_guid_and_survives_a_crash() {
    let dir = tempfile::tempdir().unwrap();
    let r = validate::validate_with(
        &common::c_fmu("dahlquist", dir.path(), &["OMIT_DOSTEP"], None),
        Probe::Command(common::probe_command()),
    );
    assert!(!r.ok());
    assert!(errors_of(&r).contains("fmi2DoStep"), "{r}");

    let r = validate::validate_with(
        &common::c_fmu("dahlquist", dir.path(), &["NO_GUID_CHECK"], None),
        Probe::Command(common::probe_command()),
    );
    assert!(errors_of(&r).contains("accepted a wrong GUID"), "{r}");
    assert_eq!(r.errors().count(), 1, "{r}");

    let r = validate::validate_with(
        &common::c_fmu("dahlquist", dir.path(), &["CRASH_ON_STEP"], None),
        Probe::Command(common::probe_command()),
    );
    let errors = errors_of(&r);
    assert!(errors.contains("SIGSEGV") && errors.contains("doStep before initialization"), "{r}");
    // What was found before the crash is kept.
    assert!(r.findings.iter().any(|f| f.check == "probe: wrong GUID" && f.severity == Severity::Info), "{r}");
}

#[test]
fn validate_checks_the_archive_layout() {
    let dir = tempfile::tempdir().unwrap();
    let xml = std::fs::read(common::c_fmus().join("dahlquist.xml")).unwrap();
    let lib = std::fs::read(common::compile("dahlquist", dir.path(), &[])).unwrap();
    let bad = dir.path().join("bad.fmu");
    common::zip(
        &bad,
        &[
            ("modelDescription.xml", xml.clone()),
            ("binaries/linux64/dahlquist.so", lib.clone()),
            ("binaries/win64/other.dll", b"MZ".to_vec()),
            ("binaries/amiga/dahlquist.so", b"".to_vec()),
            ("../evil.txt", b"x".to_vec()),
            ("resources\\data.csv", b"x".to_vec()),
        ],
    );
    let r = validate::validate_with(&bad, Probe::Skip);
    let text = r.to_string();
    assert!(text.contains("\"../evil.txt\" has a \"..\" component"), "{text}");
    assert!(text.contains("backslashes"), "{text}");
    assert!(text.contains("binaries/win64 has no dahlquist.dll"), "{text}");
    assert!(text.contains("binaries/amiga is not an FMI 2.0 platform folder"), "{text}");
    assert!(!r.ok());

    let win = dir.path().join("win.fmu");
    common::zip(&win, &[("modelDescription.xml", xml), ("binaries/win64/dahlquist.dll", b"MZ".to_vec())]);
    let r = validate::validate_with(&win, Probe::Skip);
    assert!(errors_of(&r).contains("no binaries/linux64 folder: binary for win64 only"), "{r}");
    assert!(r.to_string().contains("dynamic probe skipped"), "{r}");
}

// --- LoadError names what is wrong ---------------------------------------

fn load_err(path: &Path) -> LoadError {
    match Fmu::load(path) {
        Ok(_) => panic!("{} loaded", path.display()),
        Err(e) => e,
    }
}

#[test]
fn load_error_missing_file_and_not_a_zip() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("nothing.fmu");
    let e = load_err(&missing);
    assert!(matches!(e, LoadError::MissingFile { .. }), "{e:?}");
    assert!(e.to_string().contains("nothing.fmu: no such file"), "{e}");

    let text = dir.path().join("text.fmu");
    std::fs::write(&text, "this is not a zip").unwrap();
    let e = load_err(&text);
    assert!(matches!(e, LoadError::NotZip { .. }), "{e:?}");
    assert!(e.to_string().contains("text.fmu: not a ZIP archive"), "{e}");
}

#[test]
fn load_error_no_description() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("empty.fmu");
    common::zip(&path, &[("binaries/linux64/x.so", vec![1, 2, 3])]);
    let e = load_err(&path);
    assert!(matches!(e, LoadError::NoDescription { .. }), "{e:?}");
    assert!(e.to_string().contains("empty.fmu: no modelDescription.xml at the root"), "{e}");

    // Zipped with its folder: the hint says where it is.
    let nested = dir.path().join("nested.fmu");
    common::zip(&nested, &[("dahlquist/modelDescription.xml", b"<x/>".to_vec())]);
    let e = load_err(&nested).to_string();
    assert!(e.contains("there is \"dahlquist/modelDescription.xml\""), "{e}");
}

#[test]
fn load_error_corrupt_description() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("corrupt.fmu");
    common::zip(
        &path,
        &[(
            "modelDescription.xml",
            b"<fmiModelDescription fmiVersion=\"2.0\" modelName=\"x\"><ModelVariables>".to_vec(),
        )],
    );
    let e = load_err(&path);
    assert!(matches!(e, LoadError::Description { .. }), "{e:?}");
    assert!(e.to_string().contains("corrupt.fmu: unreadable modelDescription.xml"), "{e}");

    let v3 = dir.path().join("fmi3.fmu");
    common::zip(
        &v3,
        &[("modelDescription.xml", b"<fmiModelDescription fmiVersion=\"3.0\" modelName=\"x\"/>".to_vec())],
    );
    assert!(load_err(&v3).to_string().contains("3.0"), "{}", load_err(&v3));
}

#[test]
fn load_error_not_co_simulation() {
    let dir = tempfile::tempdir().unwrap();
    let xml = std::fs::read_to_string(common::c_fmus().join("dahlquist.xml")).unwrap();
    let start = xml.find("<CoSimulation").unwrap();
    let end = xml.find("</CoSimulation>").unwrap() + "</CoSimulation>".len();
    let me = format!("{}<ModelExchange modelIdentifier=\"dahlquist\"/>{}", &xml[..start], &xml[end..]);
    let path = dir.path().join("me.fmu");
    common::zip(&path, &[("modelDescription.xml", me.into_bytes())]);
    let e = load_err(&path);
    assert!(matches!(e, LoadError::NotCoSimulation { model_exchange: true, .. }), "{e:?}");
    assert!(e.to_string().contains("Model Exchange FMU"), "{e}");
}

#[test]
fn load_error_binary_for_another_platform_only() {
    let dir = tempfile::tempdir().unwrap();
    let xml = std::fs::read(common::c_fmus().join("dahlquist.xml")).unwrap();
    let path = dir.path().join("win.fmu");
    common::zip(&path, &[("modelDescription.xml", xml.clone()), ("binaries/win64/dahlquist.dll", b"MZ".to_vec())]);
    let e = load_err(&path);
    assert!(matches!(e, LoadError::NoBinary { .. }), "{e:?}");
    assert!(e.to_string().contains("no binaries/linux64/dahlquist.so: binary for win64 (dahlquist.dll) only"), "{e}");

    let wrong_name = dir.path().join("name.fmu");
    common::zip(
        &wrong_name,
        &[("modelDescription.xml", xml.clone()), ("binaries/linux64/Dahlquist.so", b"x".to_vec())],
    );
    assert!(
        load_err(&wrong_name).to_string().contains("binaries/linux64 has Dahlquist.so"),
        "{}",
        load_err(&wrong_name)
    );

    let source_only = dir.path().join("src.fmu");
    common::zip(&source_only, &[("modelDescription.xml", xml), ("sources/dahlquist.c", b"int x;".to_vec())]);
    assert!(load_err(&source_only).to_string().contains("source-code FMU"), "{}", load_err(&source_only));
}

#[test]
fn load_error_dlopen_failure() {
    let dir = tempfile::tempdir().unwrap();
    let xml = std::fs::read(common::c_fmus().join("dahlquist.xml")).unwrap();
    let path = dir.path().join("garbage.fmu");
    common::zip(
        &path,
        &[("modelDescription.xml", xml), ("binaries/linux64/dahlquist.so", b"not an ELF file".to_vec())],
    );
    let e = load_err(&path);
    assert!(matches!(e, LoadError::Dlopen { .. }), "{e:?}");
    let text = e.to_string();
    assert!(text.contains("garbage.fmu: cannot load") && text.contains("dahlquist.so"), "{text}");
}

#[test]
fn load_error_missing_symbol() {
    let dir = tempfile::tempdir().unwrap();
    let e = load_err(&common::c_fmu("dahlquist", dir.path(), &["OMIT_DOSTEP"], None));
    match &e {
        LoadError::MissingSymbols { missing, .. } => assert_eq!(missing, &["fmi2DoStep".to_string()]),
        other => panic!("{other:?}"),
    }
    assert!(e.to_string().contains("binaries/linux64/dahlquist.so does not export fmi2DoStep"), "{e}");
}

#[test]
fn load_error_rules_the_harness_relies_on() {
    let dir = tempfile::tempdir().unwrap();
    let xml = std::fs::read_to_string(common::c_fmus().join("dahlquist.xml"))
        .unwrap()
        .replace("<Unknown index=\"1\" dependencies=\"\"/>", "<Unknown index=\"9\" dependencies=\"\"/>")
        .replace("name=\"k\"", "name=\"x\"");
    let e = load_err(&common::c_fmu("dahlquist", dir.path(), &[], Some(&xml)));
    let text = e.to_string();
    assert!(matches!(e, LoadError::Rules { .. }), "{e:?}");
    assert!(text.contains("Unknown index=\"9\" is not a ScalarVariable index"), "{text}");
    assert!(text.contains("have the same name"), "{text}");
}

#[test]
fn lenient_rules_become_warnings() {
    // An undeclared unit breaks a rule of the standard but not the harness.
    let dir = tempfile::tempdir().unwrap();
    let xml = std::fs::read_to_string(common::c_fmus().join("dahlquist.xml"))
        .unwrap()
        .replace("unit=\"1/s\"", "unit=\"furlong/fortnight\"");
    let fmu = Fmu::load(&common::c_fmu("dahlquist", dir.path(), &[], Some(&xml))).unwrap();
    assert!(fmu.warnings.iter().any(|w| w.message.contains("furlong/fortnight")), "{:?}", fmu.warnings);
}

/// The cost of the hot path (run with --release --ignored --nocapture):
/// set_real + do_step + get_real on Dahlquist with one internal substep.
#[test]
#[ignore]
fn hot_path_cost() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = Fmu::load(&common::c_fmu("dahlquist", dir.path(), &[], None)).unwrap();
    let (x, k, h_int) = (vr(&fmu, "x"), vr(&fmu, "k"), vr(&fmu, "h_int"));
    let mut inst = fmu.instantiate("dq_bench", false).unwrap();
    inst.set_real(&[h_int], &[1e-3]).unwrap();
    inst.setup_experiment(None, 0.0, None).unwrap();
    inst.enter_initialization_mode().unwrap();
    inst.exit_initialization_mode().unwrap();
    let n = 2_000_000;
    let mut out = [0.0];
    let started = std::time::Instant::now();
    let mut t = 0.0;
    for _ in 0..n {
        inst.set_real(&[k], &[1e-3]).unwrap();
        inst.do_step(t, 1e-3, true).unwrap();
        t += 1e-3;
        inst.get_real(&[x], &mut out).unwrap();
    }
    let ns = started.elapsed().as_nanos() as f64 / n as f64;
    println!("set_real + do_step + get_real: {ns:.1} ns per round (x = {})", out[0]);
}

#[test]
fn thread_safety_markers() {
    fn send_sync<T: Send + Sync>() {}
    fn send<T: Send>() {}
    send_sync::<Fmu>();
    send_sync::<LoadError>();
    send_sync::<harness_host::fmu::FmiError>();
    send::<harness_host::fmu::Instance>();
    send::<harness_host::fmu::FmuState>();
}

/// Two threads, instances of the same name, one failing FMU: each instance
/// keeps its own messages. Thread A's instance logs a warning on a step that
/// succeeds; thread B then creates, fails and drops an instance of the same
/// name. A's warning is still A's to take, and B's error carries B's reason only.
#[test]
fn messages_stay_with_their_instance_across_threads() {
    use std::sync::mpsc;
    let dir = tempfile::tempdir().unwrap();
    let warning = Fmu::load(&common::c_fmu("dahlquist", dir.path(), &["WARN_ON_STEP"], None)).unwrap();
    let failing = Fmu::load(&common::c_fmu("dahlquist", dir.path(), &[], None)).unwrap();
    let x = vr(&failing, "x");
    let (warning, failing) = (&warning, &failing);
    let (stepped, after_step) = mpsc::channel();
    let (failed, after_failure) = mpsc::channel();
    let (kept_by_a, error_of_b) = std::thread::scope(|s| {
        let a = s.spawn(move || {
            let mut inst = warning.instantiate("unit", false).unwrap();
            inst.setup_experiment(None, 0.0, None).unwrap();
            inst.enter_initialization_mode().unwrap();
            inst.exit_initialization_mode().unwrap();
            assert_eq!(inst.do_step(0.0, 0.1, true).unwrap(), StepResult::Ok);
            stepped.send(()).unwrap();
            after_failure.recv().unwrap();
            inst.take_messages()
        });
        let b = s.spawn(move || {
            after_step.recv().unwrap();
            let mut inst = failing.instantiate("unit", false).unwrap();
            let err = inst.set_real(&[x], &[1.0]).unwrap_err();
            drop(inst);
            failed.send(()).unwrap();
            err
        });
        (a.join().unwrap(), b.join().unwrap())
    });
    assert_eq!(kept_by_a, "warning: fmi2DoStep: a warning at t = 0", "A's messages");
    assert_eq!(error_of_b.instance, "unit");
    assert_eq!(error_of_b.status, Status::Error);
    assert_eq!(error_of_b.message, "fmi2SetReal: x is an output", "B's error: {error_of_b}");
}
