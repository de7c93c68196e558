//! controller: passive, active (Eq. 2.4) and regenerative (Eq. 2.4 + 3.1)
//! control of the seat's BLDC actuator, sampled at its own rate.
//! Equations, sources and departures from the paper: README.md.

use fmu_builder::{Bool, Declarations, Enum, Enumeration, Method, Model, ModelError, ModelInfo, Real, Values, Var};

/// The control mode (the `mode` enumeration).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    Passive,
    Active,
    Regenerative,
}

impl Enumeration for Mode {
    const ITEMS: &'static [(Self, &'static str, &'static str)] = &[
        (Mode::Passive, "passive", "No force, phases open"),
        (Mode::Active, "active", "Eq. 2.4 force always, motoring in all four quadrants"),
        (
            Mode::Regenerative,
            "regenerative",
            "Eq. 2.4 force when motoring (quadrants I, III); braking through Eq. 3.1's resistance otherwise",
        ),
    ];
}

/// What the controller commands.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Command {
    pub f_cmd: f64,
    pub r_set: f64,
    pub motoring: bool,
}

/// The controller's law, for one sample.
#[allow(clippy::too_many_arguments)]
pub fn law(
    mode: Mode,
    k1: f64,
    k2: f64,
    k_max: f64,
    c_short: f64,
    r_s: f64,
    r_open: f64,
    v1: f64,
    travel: f64,
    travel_dot: f64,
) -> Command {
    let open = Command { f_cmd: 0.0, r_set: r_open, motoring: false };
    // Eq. 2.4: desired force from the absolute seat velocity and the travel.
    let f_des = -k1 * v1 - k2 * travel;
    match mode {
        Mode::Active => Command { f_cmd: f_des, r_set: r_open, motoring: true },
        Mode::Regenerative => {
            if f_des * travel_dot >= 0.0 {
                // Quadrants I and III: the force is along the motion; only the drive can make it.
                Command { f_cmd: f_des, r_set: r_open, motoring: true }
            } else {
                // Quadrants II and IV: braking. Eq. 3.1's intent: the braking force
                // F_b = min(|F_des|, k_max c_short |v|), realised by the resistance
                // that gives it: F_b = c_short r_s |v| / (r_s + R) -> R = r_s (c_short |v| / F_b - 1).
                let v = travel_dot.abs();
                let f_b = f_des.abs().min(k_max * c_short * v);
                if f_b <= 0.0 {
                    return open;
                }
                let r = r_s * (c_short * v / f_b - 1.0);
                Command { f_cmd: 0.0, r_set: r.clamp(0.0, r_open), motoring: false }
            }
        }
        Mode::Passive => open,
    }
}

#[derive(Clone)]
pub struct Controller {
    mode: Enum,
    k1: Real,
    k2: Real,
    k_max: Real,
    c_short: Real,
    r_s: Real,
    r_open: Real,
    sample_period: Real,
    v1: Real,
    travel: Real,
    travel_dot: Real,
    f_cmd: Real,
    r_set: Real,
    motoring: Bool,
    f_des: Real,
}

impl Controller {
    fn sample(&self, v: &mut Values) {
        let c = law(
            v.item(self.mode),
            v[self.k1],
            v[self.k2],
            v[self.k_max],
            v[self.c_short],
            v[self.r_s],
            v[self.r_open],
            v[self.v1],
            v[self.travel],
            v[self.travel_dot],
        );
        v[self.f_des] = -v[self.k1] * v[self.v1] - v[self.k2] * v[self.travel];
        v[self.f_cmd] = c.f_cmd;
        v[self.r_set] = c.r_set;
        v[self.motoring] = c.motoring;
    }

    /// Sample instants are k * sample_period + offset; the offset puts a sample that
    /// falls on a communication point just inside the step that starts there (see README).
    fn offset(&self, v: &Values) -> f64 {
        1e-9 * v[self.sample_period]
    }
}

impl Model for Controller {
    fn info() -> ModelInfo {
        ModelInfo {
            name: "controller",
            description: "Seat actuator controller: passive, active (Eq. 2.4), regenerative (Eq. 2.4 + 3.1), sampled",
            version: env!("CARGO_PKG_VERSION"),
            documentation: include_str!("../README.md"),
            method: Method::DormandPrince,
            rel_tol: 1e-6,
            abs_tol: 1e-9,
            stop_time: 1.0,
            step_size: 1e-3,
            max_output_derivative_order: 0,
        }
    }

    fn declare(d: &mut Declarations) -> Self {
        d.enumeration_of::<Mode>("Mode", "Control mode of the seat actuator");
        let mode = d.add(Var::enum_parameter("mode", "Mode", "regenerative", "passive, active or regenerative"));
        let k1 = d.add(
            Var::parameter(
                "k1",
                "N.s/m",
                1000.0,
                "Eq. 2.4 gain on the absolute seat velocity v1 (not given in the paper; see README)",
            )
            .min(0.0),
        );
        let k2 = d.add(
            Var::parameter(
                "k2",
                "N/m",
                2000.0,
                "Eq. 2.4 gain on the travel x1 - x_s (not given in the paper; see README)",
            )
            .min(0.0),
        );
        let k_max = d.add(
            Var::parameter(
                "k_max",
                "1",
                1.0,
                "Eq. 3.1: largest braking force as a fraction of the shorted-phase force (Appendix A)",
            )
            .min(0.0)
            .max(1.0),
        );
        let c_short = d.add(
            Var::parameter(
                "c_short",
                "N.s/m",
                20.0 / 9.0 * (3.0f64 * 0.00733 / 0.045).powi(2) / 0.0675,
                "Braking damping of the motor with shorted phases (bldc_actuator.c_short)",
            )
            .positive(),
        );
        let r_s = d.add(
            Var::parameter("r_s", "Ohm", 0.0675, "Winding resistance of the motor (bldc_actuator.r_s)").positive(),
        );
        let r_open = d.add(Var::parameter("r_open", "Ohm", 1e6, "r_set sent for open phases").positive());
        let sample_period =
            d.add(Var::parameter("sample_period", "s", 1e-3, "Sampling period of the controller").positive());
        let v1 = d.add(Var::input("v1", "m/s", 0.0, "Absolute seat velocity (seat.v1)"));
        let travel = d.add(Var::input("travel", "m", 0.0, "Suspension travel x1 - x_s (seat.travel)"));
        let travel_dot = d.add(Var::input("travel_dot", "m/s", 0.0, "Suspension travel rate (seat.travel_dot)"));
        let f_cmd = d.add(Var::output("f_cmd", "N", "Commanded motor force (held between samples)").discrete());
        let r_set =
            d.add(Var::output("r_set", "Ohm", "Braking resistance per phase (held between samples)").discrete());
        let motoring = d.add(Var::bool_output("motoring", "true: drive the motor; false: brake through r_set (held)"));
        let f_des = d.add(Var::local("f_des", "N", "Eq. 2.4 desired force at the last sample").discrete());
        Controller {
            mode,
            k1,
            k2,
            k_max,
            c_short,
            r_s,
            r_open,
            sample_period,
            v1,
            travel,
            travel_dot,
            f_cmd,
            r_set,
            motoring,
            f_des,
        }
    }

    fn initialize(&mut self, v: &mut Values) -> Result<(), ModelError> {
        // The first sample is taken at the start, from the initial inputs.
        self.sample(v);
        Ok(())
    }

    fn outputs(&self, _t: f64, _x: &[f64], _v: &mut Values) {
        // All outputs are held samples, written in `on_event` and `initialize`.
    }

    fn next_time_event(&self, t: f64, v: &Values) -> Option<f64> {
        let ts = v[self.sample_period];
        let off = self.offset(v);
        let mut te = (((t - off) / ts).floor() + 1.0) * ts + off;
        while te <= t {
            te += ts;
        }
        Some(te)
    }

    fn on_event(&self, _t: f64, _x: &mut [f64], v: &mut Values) -> Result<(), ModelError> {
        self.sample(v);
        Ok(())
    }
}

/// The unit's model under the name every unit crate gives it: what the
/// harness's in-process reference composes (harness/reference/build.rs).
pub type UnitModel = Controller;

#[cfg(feature = "fmi-export")]
fmu_builder::export_fmu!(Controller);
