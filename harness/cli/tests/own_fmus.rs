//! The FMU layer against our own FMUs, when they have been packaged
//! (`cd /work/main && cargo run --release -p fmu-pack -- road --out dist`).
//! Without dist/road.fmu the tests say so and pass.

mod common;
use harness_host::fmu::{Fmu, StepResult};
use harness_host::validate::{self, Probe};
use model_description::VariableKind;

#[test]
fn probe_child_entry() {
    common::probe_child_entry();
}

fn real_start(fmu: &Fmu, name: &str) -> f64 {
    match &fmu.variable(name).unwrap_or_else(|| panic!("road has no {name}")).kind {
        VariableKind::Real(r) => r.start.unwrap_or_else(|| panic!("{name} has no start")),
        k => panic!("{name} is {k:?}"),
    }
}

#[test]
fn road_harmonic_profile_is_a_sine() {
    let path = common::fmu("road");
    let fmu = Fmu::load(&path).unwrap();
    let profile = fmu.variable("profile").unwrap();
    assert!(matches!(profile.kind, VariableKind::Integer(_)), "profile is an Integer mode switch");
    let harmonic = fmu.description.mode_items(profile).unwrap().iter().find(|i| i.name == "harmonic").unwrap().value;
    assert_eq!(harmonic, 4);
    let (amplitude, frequency) = (real_start(&fmu, "amplitude"), real_start(&fmu, "frequency"));
    let de = fmu.description.default_experiment.clone().unwrap();
    let (start, stop, h) = (de.start_time.unwrap_or(0.0), de.stop_time.unwrap(), de.step_size.unwrap());
    let y_ddot = fmu.variable("y_ddot").unwrap().value_reference;

    let mut inst = fmu.instantiate("road_test", false).unwrap();
    inst.set_integer(&[profile.value_reference], &[harmonic]).unwrap();
    inst.setup_experiment(de.tolerance, start, Some(stop)).unwrap();
    inst.enter_initialization_mode().unwrap();
    inst.exit_initialization_mode().unwrap();
    let steps = (((stop - start) / h).round() as usize).min(500);
    let mut out = [0.0];
    let mut worst: f64 = 0.0;
    for n in 0..steps {
        let t = start + n as f64 * h;
        assert_eq!(inst.do_step(t, h, true).unwrap(), StepResult::Ok);
        inst.get_real(&[y_ddot], &mut out).unwrap();
        let t1 = start + (n + 1) as f64 * h;
        let expected = amplitude * (2.0 * std::f64::consts::PI * frequency * t1).sin();
        worst = worst.max((out[0] - expected).abs());
    }
    assert!(
        worst <= 1e-6 * amplitude.max(1.0),
        "y_ddot departs from {amplitude} sin(2 pi {frequency} t) by up to {worst}"
    );
    inst.terminate().unwrap();
}

#[test]
fn road_info_and_validate() {
    let path = common::fmu("road");
    let fmu = Fmu::load(&path).unwrap();
    let text = harness_host::info::info(&fmu.described());
    assert!(text.contains("fmu-builder") && text.contains("y_ddot") && text.contains("4=harmonic"), "{text}");
    let report = validate::validate_with(&path, Probe::Command(common::probe_command()));
    println!("{report}");
    assert!(report.ok(), "{report}");
}
