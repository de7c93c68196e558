//! piezo_stack: multilayer d33 stack in the suspension strut (Chater et al.
//! 2025, Eq. 3-4, Tables 1-3), a current source for `power_electronics`.
//! The constants are in `stack.rs`; this file declares the FMU, the two mounts
//! and the charge bookkeeping across macro steps.

pub mod stack;

use fmu_builder::{
    BondDomain, Bool, Declarations, Enum, Enumeration, Int, LedgerRole, Method, Model, ModelError, ModelInfo, Real,
    State, Values, Var,
};
use stack::{StackConstants, StackParams};

/// The `mount` enumeration.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Mount {
    Series,
    Parallel,
}

impl Enumeration for Mount {
    const ITEMS: &'static [(Self, &'static str, &'static str)] = &[
        (Mount::Series, "series", "In the strut's load path: the strut force f_load goes through the stack"),
        (
            Mount::Parallel,
            "parallel",
            "Beside spring and damper: the strut deflection drives the stack, which pushes back (f_strut)",
        ),
    ];
}

/// Spreading time of a force change seen before the first step is completed
/// [s]: the default communication step. Later steps use the previous step's length.
const FIRST_STEP: f64 = 1e-3;

/// The suspension spring the parallel-mount warning compares with (Chater Table 4).
const K_SUSPENSION: f64 = 15_000.0;

#[derive(Clone)]
pub struct PiezoStack {
    n_wafers: Int,
    area: Real,
    t_wafer: Real,
    eps33t_rel: Real,
    k33: Real,
    s33e: Real,
    mount: Enum,
    f_static: Real,
    // calculated
    c_p: Real,
    k_stack: Real,
    k_stack_oc: Real,
    d33: Real,
    theta: Real,
    // inputs
    f_load: Real,
    defl: Real,
    defl_dot: Real,
    v_p: Real,
    // outputs
    i_p: Real,
    x_stack: Real,
    f_total: Real,
    f_strut: Real,
    e_in: Real,
    e_strain: Real,
    e_dissipated: Real,
    // states
    e_elec: State,
    q_src: State,
    w_force: State,
    e_in_par: State,
    u0: State,
    // discrete bookkeeping of the macro steps (series mount)
    started: Bool,
    t_ref: Real,
    h_ref: Real,
    w_ref: Real,
    slope: Real,
    // derived in initialize
    c: Option<StackConstants>,
}

impl PiezoStack {
    fn params(&self, v: &Values) -> StackParams {
        StackParams {
            n_wafers: v[self.n_wafers] as f64,
            area: v[self.area],
            t_wafer: v[self.t_wafer],
            eps33t_rel: v[self.eps33t_rel],
            k33: v[self.k33],
            s33e: v[self.s33e],
        }
    }
    fn c(&self) -> &StackConstants {
        self.c.as_ref().expect("initialized")
    }
    fn series(&self, v: &Values) -> bool {
        v.item::<Mount>(self.mount) == Mount::Series
    }
    /// Stored energy of the stack's share (without c_p v^2 / 2, which lives in
    /// power_electronics) at total compressive force f and voltage v.
    fn u_series(&self, f: f64, v: f64) -> f64 {
        let c = self.c();
        0.5 * f * f / c.k_e - c.nd33 * f * v
    }
    /// Series mount: the force whose charge has been delivered so far.
    fn f_delivered(&self, x: &[f64], v: &Values) -> f64 {
        v[self.f_static] + x[self.q_src.index] / self.c().nd33
    }
    fn i_parallel(&self, v: &Values) -> f64 {
        -self.c().theta * v[self.defl_dot]
    }
}

impl Model for PiezoStack {
    fn info() -> ModelInfo {
        ModelInfo {
            name: "piezo_stack",
            description: "Multilayer d33 piezoelectric stack in the suspension strut (Chater 2025), current source",
            version: env!("CARGO_PKG_VERSION"),
            documentation: include_str!("../README.md"),
            method: Method::DormandPrince,
            rel_tol: 1e-8,
            abs_tol: 1e-14,
            stop_time: 1.0,
            step_size: FIRST_STEP,
            max_output_derivative_order: 0,
        }
    }

    fn declare(d: &mut Declarations) -> Self {
        let p = StackParams::default();
        d.enumeration_of::<Mount>("Mount", "Where the stack sits in the strut");
        let f_load = d.add(Var::input(
            "f_load",
            "N",
            0.0,
            "series: strut force through the stack, + in compression (suspension.f_spring_damper)",
        ));
        let defl = d.add(Var::input("defl", "m", 0.0, "parallel: strut deflection z_s - z_u (+ extended)"));
        let defl_dot = d.add(Var::input("defl_dot", "m/s", 0.0, "parallel: time derivative of defl"));
        let v_p = d.add(Var::input("v_p", "V", 0.0, "Electrode voltage (power_electronics.v_p)"));
        let n_wafers = d.add(
            Var::int_parameter("n_wafers", p.n_wafers as i32, "Number of wafers (Chater Table 1: 250)")
                .range(1, 1_000_000),
        );
        let area = d.add(Var::parameter("area", "m2", p.area, "Area of a wafer (Table 1: 10 x 10 mm2)").positive());
        let t_wafer =
            d.add(Var::parameter("t_wafer", "m", p.t_wafer, "Thickness of a wafer (Table 1: 0.07 mm)").positive());
        let eps33t_rel = d.add(
            Var::parameter("eps33t_rel", "1", p.eps33t_rel, "Relative free permittivity K33T (Table 1: 2900)")
                .positive(),
        );
        let k33 = d.add(
            Var::parameter("k33", "1", p.k33, "Coupling factor k33 (Table 1: 0.772), below 1").positive().below(1.0),
        );
        let s33e = d.add(
            Var::parameter("s33e", "m2/N", p.s33e, "Short-circuit compliance s33E (Table 1: 2.18e-11)").positive(),
        );
        let mount = d.add(Var::enum_parameter(
            "mount",
            "Mount",
            "series",
            "series (in the load path, default) or parallel (beside spring and damper)",
        ));
        let f_static = d.add(Var::parameter(
            "f_static",
            "N",
            0.0,
            "Definition preload through the stack, + in compression (series: added to f_total; produces no charge)",
        ));
        let c_p = d.add(Var::calculated("c_p", "F", "Electrode capacitance for power_electronics.c_p: free n eps33T A/t (series), clamped (1-k33^2) times that (parallel)"));
        let k_stack = d.add(Var::calculated("k_stack", "N/m", "Short-circuit axial stiffness A/(s33E n t)"));
        let k_stack_oc = d.add(Var::calculated("k_stack_oc", "N/m", "Open-circuit axial stiffness k_stack/(1-k33^2)"));
        let d33 = d.add(Var::calculated("d33", "C/N", "Charge constant k33 sqrt(s33E eps33T)"));
        let theta = d.add(Var::calculated(
            "theta",
            "N/V",
            "Coupling n d33 k_stack (parallel mount: force per volt, charge per metre)",
        ));
        let i_p = d.add(
            Var::output("i_p", "A", "Source current into the electrode node (+ out of the + electrode)")
                .depends_on(&[f_load.into(), defl_dot.into()]),
        );
        let x_stack = d.add(
            Var::output("x_stack", "m", "Elongation of the stack (Eq. 4); reported, not fed back").depends_on(&[
                f_load.into(),
                defl.into(),
                v_p.into(),
            ]),
        );
        let f_total = d.add(
            Var::output("f_total", "N", "Total compressive force in the stack, f_static included").depends_on(&[
                f_load.into(),
                defl.into(),
                v_p.into(),
            ]),
        );
        let f_strut = d.add(
            Var::output("f_strut", "N", "parallel: force of the stack on the masses, + pushes them apart (series: 0)")
                .depends_on(&[defl.into(), v_p.into()]),
        );
        // Its sides of the power bonds (docs/interfaces.md, "Bonds and connections").
        d.bond(
            "strut",
            BondDomain::Translational,
            "Strut (parallel mount): the stack's force, the deflection and its rate",
            &[("force", f_strut.into()), ("velocity", defl_dot.into()), ("displacement", defl.into())],
        );
        d.bond(
            "electrode",
            BondDomain::Electrical,
            "Electrodes: the circuit's voltage, the source current",
            &[("voltage", v_p.into()), ("current", i_p.into())],
        );
        let e_in = d.add(
            Var::output("e_in", "J", "Mechanical work done on the stack since the start")
                .display("mJ")
                .ledger(LedgerRole::Injected),
        );
        let e_strain = d.add(
            Var::output(
                "e_strain",
                "J",
                "Stored energy of the stack about its initial state (c_p v^2/2 excluded: it is in power_electronics)",
            )
            .display("mJ")
            .ledger(LedgerRole::Stored),
        );
        let e_dissipated = d.add(
            Var::output("e_dissipated", "J", "Dissipated energy (lossless model: 0)")
                .display("mJ")
                .ledger(LedgerRole::Dissipated),
        );
        let e_elec = d.state(
            Var::output("e_elec", "J", "Electrical energy delivered to the electrode node, integral of v_p i_p")
                .display("mJ")
                .ledger(LedgerRole::Dissipated)
                .nominal(0.01),
        );
        let q_src = d.state(
            Var::local("q_src", "C", "Source charge delivered, integral of i_p (series: starts at n d33 f_load)")
                .nominal(0.0001),
        );
        let w_force = d.state(
            Var::local("w_force", "N.s", "Integral of f_load (recovers the input's slope over a step)").nominal(1000.0),
        );
        let e_in_par =
            d.state(Var::local("e_in_par", "J", "parallel: integral of -f_strut defl_dot").display("mJ").nominal(0.01));
        let u0 =
            d.state(Var::local("u0", "J", "Series stored energy at the start (constant)").display("mJ").nominal(0.01));
        // The series rates read the published current, constant over each
        // step: the exact step takes it as such (`Model::linear`).
        d.held(i_p);
        let started = d.add(Var::bool_local("started", false, "The step bookkeeping has been initialised"));
        let t_ref = d.add(Var::local("t_ref", "s", "Time of the last communication point").discrete());
        let h_ref = d.add(Var::local("h_ref", "s", "Length of the last communication step").discrete());
        let w_ref = d.add(Var::local("w_ref", "N.s", "w_force at the last communication point").discrete());
        let slope = d.add(
            Var::local(
                "slope",
                "N/s",
                "Slope of f_load over the last step (nonzero when the master gives input derivatives)",
            )
            .discrete(),
        );
        PiezoStack {
            n_wafers,
            area,
            t_wafer,
            eps33t_rel,
            k33,
            s33e,
            mount,
            f_static,
            c_p,
            k_stack,
            k_stack_oc,
            d33,
            theta,
            i_p,
            x_stack,
            f_total,
            f_strut,
            e_in,
            e_strain,
            e_dissipated,
            e_elec,
            q_src,
            w_force,
            e_in_par,
            u0,
            started,
            t_ref,
            h_ref,
            w_ref,
            slope,
            f_load,
            defl,
            defl_dot,
            v_p,
            c: None,
        }
    }

    fn initialize(&mut self, v: &mut Values) -> Result<(), ModelError> {
        let p = self.params(v);
        let c = p.constants();
        v[self.c_p] = if self.series(v) { c.c_free } else { c.c_clamped };
        v[self.k_stack] = c.k_e;
        v[self.k_stack_oc] = c.k_d;
        v[self.d33] = c.d33;
        v[self.theta] = c.theta;
        self.c = Some(c);
        Ok(())
    }

    fn initial_state(&self, v: &Values, x: &mut [f64]) {
        if self.series(v) {
            x[self.q_src.index] = self.c().nd33 * v[self.f_load];
            x[self.u0.index] = self.u_series(v[self.f_static] + v[self.f_load], v[self.v_p]);
        }
    }

    fn derivatives(&self, _t: f64, x: &[f64], v: &Values, dx: &mut [f64]) {
        let i = if self.series(v) { v[self.i_p] } else { self.i_parallel(v) };
        dx[self.q_src.index] = i;
        dx[self.e_elec.index] = v[self.v_p] * i;
        dx[self.w_force.index] = v[self.f_load];
        dx[self.u0.index] = 0.0;
        dx[self.e_in_par.index] = if self.series(v) {
            0.0
        } else {
            let c = self.c();
            -(-c.k_e * v[self.defl] + c.theta * v[self.v_p]) * v[self.defl_dot]
        };
        let _ = x;
    }

    fn outputs(&self, t: f64, x: &[f64], v: &mut Values) {
        let c = *self.c();
        if self.series(v) {
            // The charge follows the force. What the circuit receives is this
            // output held (or extrapolated) over the next macro step, so the
            // current published at a communication point is the one that
            // delivers, over that step, the force change not yet delivered
            // (n d33 f_load - q_src) plus the force's slope when the master
            // gives input derivatives. q_src integrates exactly what was
            // published, so no charge is lost or invented.
            if !v[self.started] {
                v[self.started] = true;
                v[self.t_ref] = t;
                v[self.h_ref] = FIRST_STEP;
                v[self.w_ref] = x[self.w_force.index];
                v[self.slope] = 0.0;
            } else if t > v[self.t_ref] + 1e-12 * t.abs().max(1.0) {
                // A step was completed: with F(t) = F0 + s (t - t_ref) inside
                // it, W = h F0 + s h^2/2 and F(t) = F0 + s h give s.
                let h = t - v[self.t_ref];
                let w = x[self.w_force.index] - v[self.w_ref];
                v[self.slope] = 2.0 * (v[self.f_load] - w / h) / h;
                v[self.h_ref] = h;
                v[self.t_ref] = t;
                v[self.w_ref] = x[self.w_force.index];
            }
            let i_p = c.nd33 * v[self.slope] + (c.nd33 * v[self.f_load] - x[self.q_src.index]) / v[self.h_ref];
            v[self.i_p] = i_p;
            let f_tot = v[self.f_static] + v[self.f_load];
            v[self.f_total] = f_tot;
            v[self.f_strut] = 0.0;
            v[self.x_stack] = -f_tot / c.k_e + c.nd33 * v[self.v_p];
            let u = self.u_series(self.f_delivered(x, v), v[self.v_p]) - x[self.u0.index];
            v[self.e_strain] = u;
            v[self.e_in] = u + x[self.e_elec.index];
        } else {
            let f_strut = -c.k_e * v[self.defl] + c.theta * v[self.v_p];
            v[self.i_p] = self.i_parallel(v);
            v[self.f_strut] = f_strut;
            v[self.f_total] = v[self.f_static] + f_strut;
            v[self.x_stack] = v[self.defl];
            v[self.e_strain] = 0.5 * c.k_e * v[self.defl] * v[self.defl];
            v[self.e_in] = x[self.e_in_par.index];
        }
        v[self.e_dissipated] = 0.0;
    }

    /// Both mounts: the rates are the current (series: `i_p` as published
    /// at the communication point, held over the step; parallel: `-theta
    /// defl_dot`) and the force input, and the energies are products of
    /// them with the inputs (integrals). The framework steps them exactly.
    fn linear(&self, _v: &Values) -> bool {
        true
    }

    /// The series mount's current is the charge the force delivers over each
    /// communication step (`outputs`): without steps it has no meaning.
    fn model_exchange_refusal(&self, v: &Values) -> Option<String> {
        self.series(v).then(|| {
            "mount = series: the current i_p is the charge the force input delivers over each communication \
             step (the force is differentiated over the step), and Model Exchange has no steps; use \
             Co-Simulation, or mount = parallel"
                .to_string()
        })
    }

    fn warnings(&self, v: &Values) -> Vec<String> {
        let mut w = Vec::new();
        if !self.series(v) {
            let k = self.c().k_e;
            w.push(format!(
                "mount = parallel: the stack's stiffness k_stack = {k:.3e} N/m is {:.0} times the suspension spring \
                 (k_s = {K_SUSPENSION} N/m, Chater Table 4): beside spring and damper it locks the suspension \
                 (150 N of strut force moves it by {:.2} um). With a 30 kg wheel the strut mode sits near {:.0} Hz, \
                 so an explicit coupling needs communication steps well below {:.1e} s. The series mount (default) \
                 carries the strut force instead.",
                k / K_SUSPENSION,
                150.0 / k * 1e6,
                (k / 30.0).sqrt() / (2.0 * std::f64::consts::PI),
                0.2 / (k / 30.0).sqrt()
            ));
        }
        w
    }
}

/// The unit's model under the name every unit crate gives it: what the
/// harness's in-process reference composes (harness/reference/build.rs).
pub type UnitModel = PiezoStack;

#[cfg(feature = "fmi-export")]
fmu_builder::export_fmu!(PiezoStack);
