//! `Declarations::quadrature` through an instance: a decaying v = e^(-k t)
//! with its integral of v^2 declared a quadrature matches the closed form
//! (1 - e^(-2 k t)) / (2 k); the same unit with v declared a quadrature (its
//! own derivative reads it) fails its step with a message naming v.

use fmu_builder::{Declarations, Method, Model, ModelError, ModelInfo, Runner, State, Values, Var};

const K: f64 = 3.0;

macro_rules! decay {
    ($name:ident, $v_is_quadrature:expr) => {
        #[derive(Clone)]
        pub struct $name {
            v: State,
            e: State,
        }

        impl Model for $name {
            fn info() -> ModelInfo {
                ModelInfo {
                    name: "decay",
                    description: "Test unit: v' = -k v, e' = v^2",
                    version: "1",
                    documentation: "# decay\nA test unit.",
                    method: Method::TrBdf2,
                    rel_tol: 1e-8,
                    abs_tol: 1e-12,
                    stop_time: 1.0,
                    step_size: 0.1,
                    max_output_derivative_order: 0,
                }
            }
            fn declare(d: &mut Declarations) -> Self {
                let v = Var::output("v", "1", "Decaying value").nominal(1.0);
                let v = if $v_is_quadrature { d.quadrature(v) } else { d.state(v) };
                let e = d.quadrature(Var::output("e", "s", "Integral of v^2").nominal(0.1));
                $name { v, e }
            }
            fn initialize(&mut self, _v: &mut Values) -> Result<(), ModelError> {
                Ok(())
            }
            fn initial_state(&self, _v: &Values, x: &mut [f64]) {
                x[self.v.index] = 1.0;
            }
            fn derivatives(&self, _t: f64, x: &[f64], _v: &Values, dx: &mut [f64]) {
                dx[self.v.index] = -K * x[self.v.index];
                dx[self.e.index] = x[self.v.index].powi(2);
            }
            fn outputs(&self, _t: f64, _x: &[f64], _v: &mut Values) {}
        }
    };
}

decay!(Decay, false);
decay!(DecayWronglyDeclared, true);

#[test]
fn a_declared_quadrature_matches_its_closed_form() {
    let mut r: Runner<Decay> = Runner::new();
    r.init(0.0).expect("init");
    let mut worst: f64 = 0.0;
    for k in 1..=10 {
        r.step(0.1).expect("step");
        let t = 0.1 * k as f64;
        let exact = (1.0 - (-2.0 * K * t).exp()) / (2.0 * K);
        worst = worst.max((r.get("e").expect("e") - exact).abs() / exact);
    }
    eprintln!("quadrature of e^(-2kt): worst relative error {worst:e}");
    // TR-BDF2 at rel 1e-8: the global error is about (steps x tolerance).
    assert!(worst < 1e-5, "worst relative error {worst:e}");
}

#[test]
fn a_wrong_quadrature_declaration_fails_the_step_and_names_the_state() {
    let mut r: Runner<DecayWronglyDeclared> = Runner::new();
    r.init(0.0).expect("init");
    let err = r.step(0.1).expect_err("v' reads v, so v is no quadrature").to_string();
    assert!(err.starts_with("v: ") && err.contains("quadrature"), "{err}");
}
