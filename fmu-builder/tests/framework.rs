//! The framework through its exported C functions, on a test unit: a damped
//! oscillator with an external force, a zero-crossing counter and a switch
//! that panics on purpose. Results are compared with closed forms.

use fmu_builder::fmi_sys::fmi2::*;
use fmu_builder::{Declarations, Int, Method, Model, ModelError, ModelInfo, Real, State, Values, Var};
use std::ffi::{c_char, CStr, CString};
use std::sync::Mutex;

#[derive(Clone)]
pub struct Oscillator {
    k: Real,
    m: Real,
    c: Real,
    x0: Real,
    panic_at: Real,
    f: Real,
    x: State,
    v: State,
    a: Real,
    crossings: Int,
}

impl Model for Oscillator {
    fn info() -> ModelInfo {
        ModelInfo {
            name: "oscillator",
            description: "Test unit: m x'' + c x' + k x = f",
            version: "1",
            documentation: "# oscillator\nA test unit.",
            method: Method::DormandPrince,
            rel_tol: 1e-10,
            abs_tol: 1e-12,
            stop_time: 1.0,
            step_size: 0.01,
            max_output_derivative_order: 1,
        }
    }

    fn declare(d: &mut Declarations) -> Self {
        let f = d.add(Var::input("f", "N", 0.0, "External force"));
        let x = d.state(Var::output("x", "m", "Position").nominal(1.0));
        let v = d.state(Var::output("v", "m/s", "Velocity").nominal(1.0));
        let n = d.event_indicators(1);
        assert_eq!(n, 0);
        Oscillator {
            k: d.add(Var::parameter("k", "N/m", 4.0 * std::f64::consts::PI.powi(2), "Stiffness").positive()),
            m: d.add(Var::parameter("m", "kg", 1.0, "Mass").positive()),
            c: d.add(Var::parameter("c", "N.s/m", 0.0, "Damping").min(0.0)),
            x0: d.add(Var::parameter("x0", "m", 1.0, "Initial position")),
            panic_at: d.add(Var::parameter("panic_at", "s", 1e9, "Time after which outputs panic (tests fmi2Fatal)")),
            a: d.add(Var::output("a", "m/s2", "Acceleration").depends_on(&[f.into()])),
            crossings: d.add(Var::int_local("crossings", 0, "Zero crossings of x so far")),
            f,
            x,
            v,
        }
    }

    fn initialize(&mut self, v: &mut Values) -> Result<(), ModelError> {
        // As the units do: discrete variables start over at initialization.
        v[self.crossings] = 0;
        Ok(())
    }

    fn initial_state(&self, v: &Values, x: &mut [f64]) {
        x[self.x.index] = v[self.x0];
    }

    fn derivatives(&self, _t: f64, x: &[f64], v: &Values, dx: &mut [f64]) {
        dx[self.x.index] = x[self.v.index];
        dx[self.v.index] = (v[self.f] - v[self.c] * x[self.v.index] - v[self.k] * x[self.x.index]) / v[self.m];
    }

    fn outputs(&self, t: f64, x: &[f64], v: &mut Values) {
        if t > v[self.panic_at] {
            panic!("asked to panic at t = {t}");
        }
        v[self.a] = (v[self.f] - v[self.c] * x[self.v.index] - v[self.k] * x[self.x.index]) / v[self.m];
    }

    fn event_indicators(&self, _t: f64, x: &[f64], _v: &Values, z: &mut [f64]) {
        z[0] = x[self.x.index];
    }

    fn on_event(&self, _t: f64, _x: &mut [f64], v: &mut Values) -> Result<(), ModelError> {
        v[self.crossings] += 1;
        Ok(())
    }

    fn output_derivative(&self, _t: f64, x: &[f64], _v: &Values, output: Real) -> Option<f64> {
        (output == self.x.var).then(|| x[self.v.index])
    }
}

fmu_builder::export_fmu!(Oscillator);
use fmi2_exports::*;

/// Log messages captured from fmi-sys's C logger (which forwards to `log`).
static LOG: Mutex<Vec<(String, String)>> = Mutex::new(Vec::new());

struct Capture;
impl log::Log for Capture {
    fn enabled(&self, _: &log::Metadata) -> bool {
        true
    }
    fn log(&self, r: &log::Record) {
        LOG.lock().unwrap().push((r.target().to_string(), r.args().to_string()));
    }
    fn flush(&self) {}
}
static CAPTURE: Capture = Capture;

fn init_log() {
    let _ = log::set_logger(&CAPTURE);
    log::set_max_level(log::LevelFilter::Trace);
}

/// Messages logged by the named instance that contain `needle`.
fn logged(instance: &str, needle: &str) -> bool {
    LOG.lock().unwrap().iter().any(|(t, m)| t == instance && m.contains(needle))
}

unsafe extern "C" fn alloc(n: usize, size: usize) -> *mut std::ffi::c_void {
    unsafe extern "C" {
        fn calloc(n: usize, size: usize) -> *mut std::ffi::c_void;
    }
    unsafe { calloc(n, size) }
}
unsafe extern "C" fn free(p: *mut std::ffi::c_void) {
    unsafe extern "C" {
        fn free(p: *mut std::ffi::c_void);
    }
    unsafe { free(p) }
}

fn callbacks() -> fmi2CallbackFunctions {
    fmi2CallbackFunctions {
        logger: Some(fmu_builder::fmi_sys::fmi2::logger::callback_logger_handler),
        allocateMemory: Some(alloc),
        freeMemory: Some(free),
        stepFinished: None,
        componentEnvironment: std::ptr::null_mut(),
    }
}

fn guid() -> String {
    let xml = unsafe { CStr::from_ptr(fmu_builder_model_description()) }.to_str().unwrap().to_string();
    model_description::from_str(&xml).unwrap().guid
}

fn vr(name: &str) -> u32 {
    let xml = unsafe { CStr::from_ptr(fmu_builder_model_description()) }.to_str().unwrap().to_string();
    model_description::from_str(&xml).unwrap().variable(name).unwrap().value_reference
}

struct Inst {
    c: fmi2Component,
    _cb: Box<fmi2CallbackFunctions>,
}

fn instantiate_with(name: &str, guid: &str, resources: &str, ty: fmi2Type) -> Option<Inst> {
    init_log();
    let cb = Box::new(callbacks());
    let name = CString::new(name).unwrap();
    let guid = CString::new(guid).unwrap();
    let res = CString::new(resources).unwrap();
    let c = unsafe { fmi2Instantiate(name.as_ptr(), ty, guid.as_ptr(), res.as_ptr(), &*cb, 0, 0) };
    (!c.is_null()).then_some(Inst { c, _cb: cb })
}

fn instantiate(name: &str) -> Inst {
    instantiate_with(name, &guid(), "file:///tmp", fmi2Type_fmi2CoSimulation).expect("instantiates")
}

impl Inst {
    fn set(&self, name: &str, value: f64) -> fmi2Status {
        unsafe { fmi2SetReal(self.c, &vr(name), 1, &value) }
    }
    fn get(&self, name: &str) -> f64 {
        let mut out = f64::NAN;
        assert_eq!(unsafe { fmi2GetReal(self.c, &vr(name), 1, &mut out) }, fmi2Status_fmi2OK, "get {name}");
        out
    }
    fn get_int(&self, name: &str) -> i32 {
        let mut out = -1;
        assert_eq!(unsafe { fmi2GetInteger(self.c, &vr(name), 1, &mut out) }, fmi2Status_fmi2OK);
        out
    }
    fn init(&self) {
        unsafe {
            assert_eq!(fmi2SetupExperiment(self.c, 0, 0.0, 0.0, 0, 0.0), fmi2Status_fmi2OK);
            assert_eq!(fmi2EnterInitializationMode(self.c), fmi2Status_fmi2OK);
            assert_eq!(fmi2ExitInitializationMode(self.c), fmi2Status_fmi2OK);
        }
    }
    fn run(&self, t0: f64, t1: f64, h: f64) -> f64 {
        let n = ((t1 - t0) / h).round() as usize;
        let mut t = t0;
        for _ in 0..n {
            assert_eq!(unsafe { fmi2DoStep(self.c, t, h, 1) }, fmi2Status_fmi2OK, "doStep at {t}");
            t += h;
        }
        t
    }
}

impl Drop for Inst {
    fn drop(&mut self) {
        unsafe { fmi2FreeInstance(self.c) };
    }
}

#[test]
fn generated_description_follows_the_rules() {
    let xml = unsafe { CStr::from_ptr(fmu_builder_model_description()) }.to_str().unwrap().to_string();
    let md = model_description::from_str(&xml).unwrap();
    let errors: Vec<_> = model_description::check(&md)
        .into_iter()
        .filter(|v| v.severity == model_description::Severity::Error)
        .collect();
    assert!(errors.is_empty(), "{errors:?}");
    // a depends directly on f; x and v on nothing.
    let outputs = &md.model_structure.outputs.as_ref().unwrap().unknowns;
    let f = md.index_of("f").unwrap();
    let deps =
        |name: &str| outputs.iter().find(|u| u.index == md.index_of(name).unwrap()).unwrap().dependencies.clone();
    assert_eq!(deps("a"), Some(vec![f]));
    assert_eq!(deps("x"), Some(vec![]));
    // The GUID is the hash of the rest: changing any attribute changes it.
    assert_eq!(fmu_builder::describe::guid_of(&md), md.guid);
    let mut other = md.clone();
    other.model_variables.variables[0].description = Some("changed".into());
    assert_ne!(fmu_builder::describe::guid_of(&other), md.guid);
    // The derivative attributes point at the states.
    let der_x = md.variable("der(x)").unwrap();
    match &der_x.kind {
        model_description::VariableKind::Real(r) => assert_eq!(r.derivative, md.index_of("x")),
        _ => panic!("der(x) is Real"),
    }
}

#[test]
fn instantiate_checks_its_arguments() {
    assert!(instantiate_with(
        "wrong_guid",
        "{00000000-0000-0000-0000-000000000000}",
        "file:///tmp",
        fmi2Type_fmi2CoSimulation
    )
    .is_none());
    assert!(logged("wrong_guid", "does not match"));
    // Model Exchange is offered beside Co-Simulation; another fmuType is refused.
    assert!(instantiate_with("me", &guid(), "file:///tmp", fmi2Type_fmi2ModelExchange).is_some());
    assert!(instantiate_with("fmu_type_7", &guid(), "file:///tmp", 7).is_none());
    assert!(logged("fmu_type_7", "neither fmi2ModelExchange"));
    assert!(instantiate_with("http", &guid(), "http://example.org/res", fmi2Type_fmi2CoSimulation).is_none());
    assert!(logged("http", "not a file URI"));
    assert!(instantiate_with("short_uri", &guid(), "file:/tmp/res", fmi2Type_fmi2CoSimulation).is_some());
    let null = unsafe {
        fmi2Instantiate(
            c"x".as_ptr(),
            fmi2Type_fmi2CoSimulation,
            c"g".as_ptr(),
            c"file:///".as_ptr(),
            std::ptr::null(),
            0,
            0,
        )
    };
    assert!(null.is_null());
}

#[test]
fn state_machine_refuses_calls_out_of_order() {
    let i = instantiate("order");
    unsafe {
        assert_eq!(fmi2DoStep(i.c, 0.0, 0.1, 1), fmi2Status_fmi2Error);
        assert!(logged("order", "fmi2DoStep is not allowed in the instantiated state"));
        let mut x = 0.0;
        assert_eq!(fmi2GetReal(i.c, &vr("x"), 1, &mut x), fmi2Status_fmi2Error);
        assert_eq!(fmi2ExitInitializationMode(i.c), fmi2Status_fmi2Error);
    }
    i.init();
    unsafe {
        assert_eq!(fmi2EnterInitializationMode(i.c), fmi2Status_fmi2Error);
        assert_eq!(fmi2SetupExperiment(i.c, 0, 0.0, 0.0, 0, 0.0), fmi2Status_fmi2Error);
    }
    assert_eq!(i.set("k", 10.0), fmi2Status_fmi2Error, "fixed parameter after initialization");
    assert!(logged("order", "parameter 'k' is fixed"));
    assert_eq!(i.set("x", 1.0), fmi2Status_fmi2Error, "an output");
    assert!(logged("order", "'x' is an Output variable and cannot be set"));
    unsafe {
        assert_eq!(fmi2DoStep(i.c, 0.5, 0.1, 1), fmi2Status_fmi2Error, "wrong communication point");
        assert!(logged("order", "does not match the instance's time"));
        assert_eq!(fmi2DoStep(i.c, 0.0, -0.1, 1), fmi2Status_fmi2Error);
        assert!(logged("order", "must be positive"));
        // Refused arguments changed nothing: the instance still steps.
        assert_eq!(fmi2DoStep(i.c, 0.0, 0.1, 1), fmi2Status_fmi2OK);
        assert_eq!(fmi2Terminate(i.c), fmi2Status_fmi2OK);
        assert_eq!(fmi2DoStep(i.c, 0.1, 0.1, 1), fmi2Status_fmi2Error, "after terminate");
    }
}

#[test]
fn bad_values_are_refused_and_change_nothing() {
    let i = instantiate("bad");
    assert_eq!(i.set("m", -1.0), fmi2Status_fmi2Error);
    assert!(logged("bad", "'m' = -1 kg must be greater than 0"));
    assert_eq!(i.set("m", 0.0), fmi2Status_fmi2Error);
    assert_eq!(i.set("c", -0.5), fmi2Status_fmi2Error);
    assert!(logged("bad", "'c' = -0.5 N.s/m is below its minimum 0"));
    assert_eq!(i.set("f", f64::NAN), fmi2Status_fmi2Error);
    assert!(logged("bad", "'f' = NaN is not a finite number"));
    // Two values, the second bad: neither is applied.
    let vrs = [vr("x0"), vr("m")];
    assert_eq!(unsafe { fmi2SetReal(i.c, vrs.as_ptr(), 2, [2.0, -1.0].as_ptr()) }, fmi2Status_fmi2Error);
    i.init();
    assert_eq!(i.get("x"), 1.0, "x0 was not applied by the refused call");
    assert_eq!(unsafe { fmi2SetReal(i.c, &123_456, 1, &1.0) }, fmi2Status_fmi2Error);
    assert!(logged("bad", "no Real variable with value reference 123456"));
}

#[test]
fn undamped_oscillator_matches_cos() {
    let i = instantiate("cos");
    i.init();
    let t = i.run(0.0, 1.25, 0.01);
    // omega = 2 pi: x = cos(2 pi t), v = -2 pi sin(2 pi t)
    let w = 2.0 * std::f64::consts::PI;
    assert!((i.get("x") - (w * t).cos()).abs() < 1e-7, "x = {}", i.get("x"));
    assert!((i.get("v") + w * (w * t).sin()).abs() < 1e-6, "v = {}", i.get("v"));
    // Zero crossings of cos(2 pi t) in (0, 1.25]: at 0.25, 0.75, 1.25 (the last
    // lies on the end point and may fall either side).
    let n = i.get_int("crossings");
    assert!(n == 2 || n == 3, "crossings = {n}");
    // Output derivative of x is v.
    let mut dx = 0.0;
    assert_eq!(unsafe { fmi2GetRealOutputDerivatives(i.c, &vr("x"), 1, &1, &mut dx) }, fmi2Status_fmi2OK);
    assert_eq!(dx, i.get("v"));
    assert_eq!(unsafe { fmi2GetRealOutputDerivatives(i.c, &vr("x"), 1, &2, &mut dx) }, fmi2Status_fmi2Error);
    assert_eq!(unsafe { fmi2GetRealOutputDerivatives(i.c, &vr("a"), 1, &1, &mut dx) }, fmi2Status_fmi2Error);
    // Several in one call (the default `output_derivatives`: one
    // `output_derivative` each); one not available fails the call.
    let (mut two, vrs) = ([0.0; 2], [vr("x"), vr("x")]);
    assert_eq!(
        unsafe { fmi2GetRealOutputDerivatives(i.c, vrs.as_ptr(), 2, [1, 1].as_ptr(), two.as_mut_ptr()) },
        fmi2Status_fmi2OK
    );
    assert_eq!(two, [i.get("v"); 2]);
    let vrs = [vr("x"), vr("a")];
    assert_eq!(
        unsafe { fmi2GetRealOutputDerivatives(i.c, vrs.as_ptr(), 2, [1, 1].as_ptr(), two.as_mut_ptr()) },
        fmi2Status_fmi2Error
    );
    assert!(logged("cos", "fmi2GetRealOutputDerivatives: the derivative of 'a' is not available"));
}

#[test]
fn direct_feedthrough_output_follows_a_new_input_without_a_step() {
    let i = instantiate("feedthrough");
    i.init();
    i.run(0.0, 0.1, 0.05);
    let a0 = i.get("a");
    assert_eq!(i.set("f", 3.0), fmi2Status_fmi2OK);
    assert!((i.get("a") - (a0 + 3.0)).abs() < 1e-12, "a must see the new f at once (m = 1)");
}

/// der(x) and der(v) are computed when read (not with every output): they
/// are those of the current state and input, after a step, after a new
/// input, from a restored FMU state, in Initialization Mode and from a state
/// serialized without them having been read.
#[test]
fn state_derivatives_are_those_of_the_current_point() {
    let k = 4.0 * std::f64::consts::PI.powi(2);
    let i = instantiate("derivatives");
    unsafe {
        assert_eq!(fmi2SetupExperiment(i.c, 0, 0.0, 0.0, 0, 0.0), fmi2Status_fmi2OK);
        assert_eq!(fmi2EnterInitializationMode(i.c), fmi2Status_fmi2OK);
    }
    assert_eq!(i.get("der(v)"), -k * i.get("x"), "Initialization Mode: der(v) = -k x0");
    assert_eq!(i.get("x"), 1.0, "x0");
    assert_eq!(unsafe { fmi2ExitInitializationMode(i.c) }, fmi2Status_fmi2OK);
    let check = |i: &Inst, f: f64, what: &str| {
        let (x, v) = (i.get("x"), i.get("v"));
        assert_eq!(i.get("der(x)"), v, "{what}: der(x) = v");
        assert_eq!(i.get("der(v)"), f - k * x, "{what}: der(v) = f - k x (m = 1, c = 0)");
        assert_eq!(i.get("der(v)"), i.get("a"), "{what}: der(v) = a");
    };
    check(&i, 0.0, "at the start");
    i.run(0.0, 0.13, 0.01);
    check(&i, 0.0, "after 13 steps");
    let mut state: fmi2FMUstate = std::ptr::null_mut();
    assert_eq!(unsafe { fmi2GetFMUstate(i.c, &mut state) }, fmi2Status_fmi2OK);
    assert_eq!(i.set("f", 3.0), fmi2Status_fmi2OK);
    check(&i, 3.0, "after a new input, without a step");
    i.run(0.13, 0.2, 0.01);
    check(&i, 3.0, "after more steps");
    // Serialized after steps whose derivatives nobody read, restored into
    // an instance that never ran.
    i.run(0.2, 0.25, 0.01);
    let bytes = serialized_state(&i);
    let j = instantiate("derivatives2");
    let mut restored: fmi2FMUstate = std::ptr::null_mut();
    assert_eq!(unsafe { fmi2DeSerializeFMUstate(j.c, bytes.as_ptr(), bytes.len(), &mut restored) }, fmi2Status_fmi2OK);
    assert_eq!(unsafe { fmi2SetFMUstate(j.c, restored) }, fmi2Status_fmi2OK);
    check(&j, 3.0, "deserialized from 0.25 s");
    assert_eq!(unsafe { fmi2FreeFMUstate(j.c, &mut restored) }, fmi2Status_fmi2OK);
    assert_eq!(unsafe { fmi2SetFMUstate(i.c, state) }, fmi2Status_fmi2OK);
    check(&i, 0.0, "from the state saved at 0.13 s");
    assert_eq!(unsafe { fmi2FreeFMUstate(i.c, &mut state) }, fmi2Status_fmi2OK);
}

#[test]
fn input_derivatives_extrapolate_a_ramp() {
    // m x'' + k x = f0 + s t from rest at x0 = 0, with k = (2 pi)^2:
    // x = f0/k (1 - cos wt) + s/k (t - sin(wt)/w)
    let i = instantiate("ramp");
    assert_eq!(i.set("x0", 0.0), fmi2Status_fmi2OK);
    i.init();
    let (f0, s) = (1.0, 2.0);
    assert_eq!(i.set("f", f0), fmi2Status_fmi2OK);
    assert_eq!(unsafe { fmi2SetRealInputDerivatives(i.c, &vr("f"), 1, &1, &s) }, fmi2Status_fmi2OK);
    // One communication step of 0.5 s: the input is extrapolated inside it.
    assert_eq!(unsafe { fmi2DoStep(i.c, 0.0, 0.5, 1) }, fmi2Status_fmi2OK);
    let w = 2.0 * std::f64::consts::PI;
    let k = w * w;
    let t: f64 = 0.5;
    let exact = f0 / k * (1.0 - (w * t).cos()) + s / k * (t - (w * t).sin() / w);
    assert!((i.get("x") - exact).abs() < 1e-8, "x = {} exact {exact}", i.get("x"));
    assert_eq!(unsafe { fmi2SetRealInputDerivatives(i.c, &vr("x"), 1, &1, &s) }, fmi2Status_fmi2Error, "not an input");
    assert!(logged("ramp", "'x' is not a Real input: input derivatives are for inputs only"));
    assert_eq!(unsafe { fmi2SetRealInputDerivatives(i.c, &vr("f"), 1, &2, &s) }, fmi2Status_fmi2Error, "second order");
    assert!(logged("ramp", "'f': derivative order 2 given"));
    assert_eq!(
        unsafe { fmi2SetRealInputDerivatives(i.c, &vr("f"), 1, &1, &f64::INFINITY) },
        fmi2Status_fmi2Error,
        "not finite"
    );
    assert!(logged("ramp", "'f': derivative inf is not finite"));
    assert_eq!(unsafe { fmi2SetRealInputDerivatives(i.c, &77_777, 1, &1, &s) }, fmi2Status_fmi2Error);
    assert!(logged("ramp", "no Real variable with value reference 77777"));
    // A refused call changes nothing, its valid first value included: the
    // ramp goes on with the slope s over the next step.
    let vrs = [vr("f"), vr("x")];
    let refused = unsafe { fmi2SetRealInputDerivatives(i.c, vrs.as_ptr(), 2, [1, 1].as_ptr(), [-50.0, 0.0].as_ptr()) };
    assert_eq!(refused, fmi2Status_fmi2Error);
    assert_eq!(unsafe { fmi2DoStep(i.c, 0.5, 0.5, 1) }, fmi2Status_fmi2OK);
    let t: f64 = 1.0;
    let exact = f0 / k * (1.0 - (w * t).cos()) + s / k * (t - (w * t).sin() / w);
    assert!((i.get("x") - exact).abs() < 1e-8, "after the refused call: x = {} exact {exact}", i.get("x"));
}

#[test]
fn fmu_state_round_trips_bit_for_bit() {
    let i = instantiate("state");
    assert_eq!(i.set("c", 0.3), fmi2Status_fmi2OK);
    i.init();
    i.run(0.0, 0.5, 0.01);
    let mut s: fmi2FMUstate = std::ptr::null_mut();
    assert_eq!(unsafe { fmi2GetFMUstate(i.c, &mut s) }, fmi2Status_fmi2OK);
    i.run(0.5, 1.0, 0.01);
    let first = (i.get("x"), i.get("v"), i.get_int("crossings"));
    assert_eq!(unsafe { fmi2SetFMUstate(i.c, s) }, fmi2Status_fmi2OK);
    i.run(0.5, 1.0, 0.01);
    assert_eq!((i.get("x"), i.get("v"), i.get_int("crossings")), first);

    // Serialized, then deserialized into a new state.
    let mut size = 0usize;
    assert_eq!(unsafe { fmi2SerializedFMUstateSize(i.c, s, &mut size) }, fmi2Status_fmi2OK);
    let mut bytes = vec![0 as c_char; size];
    assert_eq!(unsafe { fmi2SerializeFMUstate(i.c, s, bytes.as_mut_ptr(), size) }, fmi2Status_fmi2OK);
    let mut s2: fmi2FMUstate = std::ptr::null_mut();
    assert_eq!(unsafe { fmi2DeSerializeFMUstate(i.c, bytes.as_ptr(), size, &mut s2) }, fmi2Status_fmi2OK);
    // Restored into a second instance that never ran.
    let j = instantiate("state2");
    assert_eq!(unsafe { fmi2SetFMUstate(j.c, s2) }, fmi2Status_fmi2OK);
    j.run(0.5, 1.0, 0.01);
    assert_eq!((j.get("x"), j.get("v"), j.get_int("crossings")), first);
    // A truncated buffer is refused.
    let mut s3: fmi2FMUstate = std::ptr::null_mut();
    assert_eq!(unsafe { fmi2DeSerializeFMUstate(i.c, bytes.as_ptr(), size / 2, &mut s3) }, fmi2Status_fmi2Error);
    assert!(logged("state", "truncated"));
    unsafe {
        assert_eq!(fmi2FreeFMUstate(i.c, &mut s), fmi2Status_fmi2OK);
        assert!(s.is_null());
        assert_eq!(fmi2FreeFMUstate(i.c, &mut s2), fmi2Status_fmi2OK);
    }
}

/// Saves the state of `i` (after 0.5 s, with zero crossings counted) into bytes.
fn serialized_state(i: &Inst) -> Vec<c_char> {
    let mut s: fmi2FMUstate = std::ptr::null_mut();
    assert_eq!(unsafe { fmi2GetFMUstate(i.c, &mut s) }, fmi2Status_fmi2OK);
    let mut size = 0usize;
    assert_eq!(unsafe { fmi2SerializedFMUstateSize(i.c, s, &mut size) }, fmi2Status_fmi2OK);
    let mut bytes = vec![0 as c_char; size];
    assert_eq!(unsafe { fmi2SerializeFMUstate(i.c, s, bytes.as_mut_ptr(), size) }, fmi2Status_fmi2OK);
    assert_eq!(unsafe { fmi2FreeFMUstate(i.c, &mut s) }, fmi2Status_fmi2OK);
    bytes
}

#[test]
fn a_deserialized_state_keeps_the_discrete_variables() {
    // `initialize` resets `crossings`; deserializing must not call it on the
    // saved values (the count went back to 0 before the fix).
    let i = instantiate("discrete");
    i.init();
    i.run(0.0, 0.5, 0.01);
    let crossings = i.get_int("crossings");
    assert!(crossings > 0, "x = cos(2 pi t) crosses zero at 0.25 s");
    let bytes = serialized_state(&i);
    let j = instantiate("discrete2");
    j.init();
    let mut s: fmi2FMUstate = std::ptr::null_mut();
    assert_eq!(unsafe { fmi2DeSerializeFMUstate(j.c, bytes.as_ptr(), bytes.len(), &mut s) }, fmi2Status_fmi2OK);
    assert_eq!(unsafe { fmi2SetFMUstate(j.c, s) }, fmi2Status_fmi2OK);
    assert_eq!(j.get_int("crossings"), crossings);
    i.run(0.5, 1.0, 0.01);
    j.run(0.5, 1.0, 0.01);
    assert_eq!((j.get("x"), j.get("v"), j.get_int("crossings")), (i.get("x"), i.get("v"), i.get_int("crossings")));
    assert_eq!(unsafe { fmi2FreeFMUstate(j.c, &mut s) }, fmi2Status_fmi2OK);
}

#[test]
fn state_pointers_are_checked_like_instance_pointers() {
    let i = instantiate("states");
    i.init();
    i.run(0.0, 0.2, 0.01);
    let mut s: fmi2FMUstate = std::ptr::null_mut();
    assert_eq!(unsafe { fmi2GetFMUstate(i.c, &mut s) }, fmi2Status_fmi2OK);
    let freed = s;
    assert_eq!(unsafe { fmi2FreeFMUstate(i.c, &mut s) }, fmi2Status_fmi2OK);
    // Freed twice: refused (it aborted in free() before).
    let mut again = freed;
    assert_eq!(unsafe { fmi2FreeFMUstate(i.c, &mut again) }, fmi2Status_fmi2Error);
    assert!(logged("states", "is not a live state of this FMU"));
    // A freed state: refused (it returned fmi2OK before).
    assert_eq!(unsafe { fmi2SetFMUstate(i.c, freed) }, fmi2Status_fmi2Error);
    let mut size = 0usize;
    assert_eq!(unsafe { fmi2SerializedFMUstateSize(i.c, freed, &mut size) }, fmi2Status_fmi2Error);
    // Memory that is no state of this FMU (another FMU's state, say).
    let mut foreign = vec![0u64; 64];
    let p = foreign.as_mut_ptr() as fmi2FMUstate;
    assert_eq!(unsafe { fmi2SetFMUstate(i.c, p) }, fmi2Status_fmi2Error);
    let mut q = p;
    assert_eq!(unsafe { fmi2FreeFMUstate(i.c, &mut q) }, fmi2Status_fmi2Error);
    assert_eq!(unsafe { fmi2GetFMUstate(i.c, &mut q) }, fmi2Status_fmi2Error, "reusing a foreign state");
    assert!(foreign.iter().all(|&w| w == 0), "the foreign memory was not written");
    // The instance still works, and a state of it frees with it.
    i.run(0.2, 0.3, 0.01);
    let mut kept: fmi2FMUstate = std::ptr::null_mut();
    assert_eq!(unsafe { fmi2GetFMUstate(i.c, &mut kept) }, fmi2Status_fmi2OK);
    drop(i);
    let j = instantiate("states2");
    assert_eq!(unsafe { fmi2SetFMUstate(j.c, kept) }, fmi2Status_fmi2Error, "freed with its instance");
}

#[test]
fn a_damaged_serialized_state_is_refused() {
    let i = instantiate("damaged");
    i.init();
    i.run(0.0, 0.5, 0.01);
    let bytes = serialized_state(&i);
    let mut refused = 0;
    // Every byte flipped in turn (the state is a few hundred bytes).
    for k in 0..bytes.len() {
        let mut bad = bytes.clone();
        bad[k] ^= 0x10;
        let mut s: fmi2FMUstate = std::ptr::null_mut();
        let status = unsafe { fmi2DeSerializeFMUstate(i.c, bad.as_ptr(), bad.len(), &mut s) };
        if status == fmi2Status_fmi2Error {
            refused += 1;
            assert!(s.is_null());
        } else {
            unsafe { fmi2FreeFMUstate(i.c, &mut s) };
        }
    }
    assert_eq!(refused, bytes.len(), "every damaged copy must be refused");
    assert!(logged("damaged", "checksum does not match"));
    // The intact bytes still deserialize.
    let mut s: fmi2FMUstate = std::ptr::null_mut();
    assert_eq!(unsafe { fmi2DeSerializeFMUstate(i.c, bytes.as_ptr(), bytes.len(), &mut s) }, fmi2Status_fmi2OK);
    assert_eq!(unsafe { fmi2FreeFMUstate(i.c, &mut s) }, fmi2Status_fmi2OK);
}

#[test]
fn instances_share_nothing_across_threads() {
    fn trajectory(k: f64) -> Vec<f64> {
        let i = instantiate(&format!("thread{k}"));
        assert_eq!(i.set("k", k), fmi2Status_fmi2OK);
        i.init();
        let mut out = Vec::new();
        let mut t = 0.0;
        for _ in 0..50 {
            assert_eq!(unsafe { fmi2DoStep(i.c, t, 0.02, 1) }, fmi2Status_fmi2OK);
            t += 0.02;
            out.push(i.get("x"));
        }
        out
    }
    let ks = [10.0, 20.0, 30.0, 40.0];
    let alone: Vec<Vec<f64>> = ks.iter().map(|&k| trajectory(k)).collect();
    let together: Vec<Vec<f64>> = std::thread::scope(|s| {
        let hs: Vec<_> = ks.iter().map(|&k| s.spawn(move || trajectory(k))).collect();
        hs.into_iter().map(|h| h.join().unwrap()).collect()
    });
    assert_eq!(alone, together);
    assert_ne!(alone[0], alone[1], "different parameters give different results");
}

#[test]
fn a_panic_becomes_fatal_and_a_double_free_is_harmless() {
    let i = instantiate("panics");
    assert_eq!(i.set("panic_at", 0.05), fmi2Status_fmi2OK);
    i.init();
    assert_eq!(unsafe { fmi2DoStep(i.c, 0.0, 0.1, 1) }, fmi2Status_fmi2Fatal);
    assert!(logged("panics", "internal error (panic): asked to panic"));
    assert_eq!(unsafe { fmi2DoStep(i.c, 0.1, 0.1, 1) }, fmi2Status_fmi2Fatal, "only free after fatal");
    let c = i.c;
    drop(i);
    unsafe { fmi2FreeInstance(c) }; // second free: refused silently, no crash
    let mut x = 0.0;
    assert_eq!(unsafe { fmi2GetReal(c, &vr("x"), 1, &mut x) }, fmi2Status_fmi2Error, "freed pointer");
}

#[test]
fn unsupported_functions_say_why() {
    let i = instantiate("unsupported");
    i.init();
    let mut out = 0.0;
    assert_eq!(
        unsafe { fmi2GetDirectionalDerivative(i.c, &vr("x"), 1, &vr("f"), 1, &1.0, &mut out) },
        fmi2Status_fmi2Error
    );
    assert!(logged("unsupported", "directional derivatives are not provided"));
    assert_eq!(unsafe { fmi2CancelStep(i.c) }, fmi2Status_fmi2Error);
    let mut t = -1.0;
    assert_eq!(unsafe { fmi2GetRealStatus(i.c, fmi2StatusKind_fmi2LastSuccessfulTime, &mut t) }, fmi2Status_fmi2OK);
    assert_eq!(t, 0.0);
}

#[test]
fn debug_logging_filters_by_category() {
    let i = instantiate("cats");
    unsafe {
        let cats = [c"logEvents".as_ptr()];
        assert_eq!(fmi2SetDebugLogging(i.c, 1, 1, cats.as_ptr()), fmi2Status_fmi2OK);
        let bad = [c"noSuchCategory".as_ptr()];
        assert_eq!(fmi2SetDebugLogging(i.c, 1, 1, bad.as_ptr()), fmi2Status_fmi2Error);
    }
    assert!(logged("cats", "unknown log category 'noSuchCategory'"));
    i.init();
    i.run(0.0, 0.5, 0.1);
    assert!(logged("cats", "state event"), "events are logged when logEvents is on");
    assert!(!logged("cats", "fmi2DoStep"), "calls are not logged when only logEvents is on");
}
