//! A Boolean input that changes at a communication point must reach the
//! integrator as a Real input does: the cached first stage (FSAL) computed
//! with the old value is dropped. The test unit integrates a switched rate,
//! dx/dt = rate when `on`, else 0: piecewise linear, which Dormand-Prince and
//! TR-BDF2 integrate exactly when every stage sees the new input.

use fmu_builder::{Bool, Declarations, Method, Model, ModelError, ModelInfo, Real, Runner, State, Values, Var};

macro_rules! switched {
    ($name:ident, $method:expr) => {
        #[derive(Clone)]
        pub struct $name {
            rate: Real,
            on: Bool,
            x: State,
        }

        impl Model for $name {
            fn info() -> ModelInfo {
                ModelInfo {
                    name: "switched",
                    description: "Test unit: dx/dt = rate while on",
                    version: "1",
                    documentation: "# switched\nA test unit.",
                    method: $method,
                    rel_tol: 1e-10,
                    abs_tol: 1e-12,
                    stop_time: 1.0,
                    step_size: 0.1,
                    max_output_derivative_order: 0,
                }
            }
            fn declare(d: &mut Declarations) -> Self {
                let rate = d.add(Var::parameter("rate", "1/s", 3.0, "Rate while on"));
                let on = d.add(Var::bool_input("on", false, "Integrate"));
                let x = d.state(Var::output("x", "1", "The integral").nominal(1.0));
                $name { rate, on, x }
            }
            fn initialize(&mut self, _v: &mut Values) -> Result<(), ModelError> {
                Ok(())
            }
            fn derivatives(&self, _t: f64, _x: &[f64], v: &Values, dx: &mut [f64]) {
                dx[self.x.index] = if v[self.on] { v[self.rate] } else { 0.0 };
            }
            fn outputs(&self, _t: f64, _x: &[f64], _v: &mut Values) {}
        }
    };
}

switched!(SwitchedDopri, Method::DormandPrince);
switched!(SwitchedTrBdf2, Method::TrBdf2);

/// Off for 0.5 s, on for 0.7 s, off for 0.3 s, in steps of 0.1 s: x = 0.7 rate.
fn run<M: Model>() -> f64 {
    let mut r: Runner<M> = Runner::new();
    r.init(0.0).expect("init");
    for k in 0..15 {
        r.set_bool("on", (5..12).contains(&k)).expect("set on");
        r.step(0.1).expect("step");
    }
    r.get("x").expect("x")
}

#[test]
fn a_boolean_input_switched_at_a_communication_point_is_seen_by_every_stage() {
    for (name, x) in [("Dormand-Prince", run::<SwitchedDopri>()), ("TR-BDF2", run::<SwitchedTrBdf2>())] {
        assert!((x - 2.1).abs() < 1e-12, "{name}: x = {x}, exact 2.1");
    }
}

/// In-process instances share their model's read-only part, built once:
/// making and dropping runners leaks nothing per instance (`Composed`, the
/// reference's wrapper, takes the same `shared`), and two models never
/// share one.
#[test]
fn in_process_instances_share_one_static_per_model() {
    let mut a: Runner<SwitchedDopri> = Runner::new();
    let mut b: Runner<SwitchedDopri> = Runner::new();
    let mut c: Runner<SwitchedTrBdf2> = Runner::new();
    let shared = fmu_builder::runner::shared::<SwitchedDopri>();
    assert!(std::ptr::eq(a.instance().definition, b.instance().definition));
    assert!(std::ptr::eq(a.instance().definition, shared));
    assert!(!std::ptr::eq(
        a.instance().definition as *const _ as *const u8,
        c.instance().definition as *const _ as *const u8
    ));
    for _ in 0..1000 {
        drop(Runner::<SwitchedDopri>::new());
    }
    assert!(std::ptr::eq(fmu_builder::runner::shared::<SwitchedDopri>(), shared));
    // The instances still work after the others were dropped.
    a.init(0.0).expect("init");
    a.step(0.1).expect("step");
    assert_eq!(a.time(), 0.1);
}
