//! suspension: quarter car, two degrees of freedom (heave of the sprung mass,
//! wheel hop), about the static equilibrium. The strut law (spring, damper
//! with optional asymmetry, Coulomb friction, bump stop) and the tire law
//! (with optional lift-off) are in `strut.rs`; this file declares the FMU and
//! writes the equations of motion and the energy ledger.

pub mod strut;

use fmu_builder::{
    BondDomain, Bool, Declarations, LedgerRole, Method, Model, ModelError, ModelInfo, Real, Search, Signature, State,
    Values, Var,
};
use strut::{StrutParams, TireParams};

#[derive(Clone)]
pub struct Suspension {
    // parameters
    m_s: Real,
    m_u: Real,
    k_s: Real,
    c_s: Real,
    k_t: Real,
    c_t: Real,
    m_attached: Real,
    g: Real,
    f_coulomb: Real,
    v_coulomb: Real,
    bump_gap: Real,
    k_bump: Real,
    damper_asymmetry: Real,
    tire_liftoff: Bool,
    // calculated
    f_static: Real,
    m_wheel: Real,
    // inputs
    y_road: Real,
    y_road_dot: Real,
    f_unsprung: Real,
    f_strut: Real,
    // states
    z_s: State,
    v_s: State,
    z_u: State,
    v_u: State,
    e_road: State,
    e_ext: State,
    e_dissipated: State,
    // outputs
    a_s: Real,
    a_u: Real,
    defl: Real,
    defl_dot: Real,
    f_tire: Real,
    f_spring_damper: Real,
    e_kinetic: Real,
    e_potential: Real,
    // locals
    e_balance: Real,
    f_bump: Real,
    f_friction: Real,
    tire_contact: Real,
}

/// Everything the right-hand side needs at one (t, x), computed once.
#[derive(Debug, Clone, Copy)]
struct Forces {
    /// Strut force through spring, damper, friction and bump stop, + in compression.
    f_sd: f64,
    /// Power dissipated in the strut (damper + friction) [W], >= 0.
    p_strut: f64,
    f_bump: f64,
    f_friction: f64,
    /// Tire force about the static load, + in compression (pushes the wheel up).
    f_tire: f64,
    /// Power dissipated in the tire [W], >= 0.
    p_tire: f64,
    /// Stored energy of the tire about equilibrium [J].
    u_tire: f64,
    contact: bool,
    a_s: f64,
    a_u: f64,
}

impl Suspension {
    fn strut_params(&self, v: &Values) -> StrutParams {
        StrutParams {
            k_s: v[self.k_s],
            c_s: v[self.c_s],
            asymmetry: v[self.damper_asymmetry],
            f_coulomb: v[self.f_coulomb],
            v_coulomb: v[self.v_coulomb],
            bump_gap: v[self.bump_gap],
            k_bump: v[self.k_bump],
        }
    }

    fn tire_params(&self, v: &Values) -> TireParams {
        TireParams { k_t: v[self.k_t], c_t: v[self.c_t], liftoff: v[self.tire_liftoff], f_static: v[self.f_static] }
    }

    fn forces(&self, x: &[f64], v: &Values) -> Forces {
        let (z_s, v_s, z_u, v_u) = (x[self.z_s.index], x[self.v_s.index], x[self.z_u.index], x[self.v_u.index]);
        let sp = self.strut_params(v);
        let defl = z_s - z_u;
        let defl_dot = v_s - v_u;
        let s = sp.force(defl, defl_dot);
        let tp = self.tire_params(v);
        let t = tp.force(v[self.y_road] - z_u, v[self.y_road_dot] - v_u);
        let f_strut = v[self.f_strut];
        let a_s = (s.force + f_strut) / v[self.m_s];
        let a_u = (t.force - s.force - f_strut + v[self.f_unsprung]) / v[self.m_wheel];
        Forces {
            f_sd: s.force,
            p_strut: s.dissipated,
            f_bump: s.bump,
            f_friction: s.friction,
            f_tire: t.force,
            p_tire: t.dissipated,
            u_tire: t.stored,
            contact: t.contact,
            a_s,
            a_u,
        }
    }
}

impl Model for Suspension {
    fn info() -> ModelInfo {
        ModelInfo {
            name: "suspension",
            description: "Quarter car, 2 DOF about static equilibrium, with strut friction, bump stop, damper asymmetry and tire lift-off (off by default)",
            version: env!("CARGO_PKG_VERSION"),
            documentation: include_str!("../README.md"),
            method: Method::DormandPrince,
            rel_tol: 1e-8,
            abs_tol: 1e-10,
            stop_time: 2.0,
            step_size: 1e-3,
            max_output_derivative_order: 1,
        }
    }

    fn declare(d: &mut Declarations) -> Self {
        let m_s =
            d.add(Var::parameter("m_s", "kg", 300.0, "Sprung mass (quarter of the body), Chater Table 4").positive());
        let m_u =
            d.add(Var::parameter("m_u", "kg", 30.0, "Unsprung mass (wheel, knuckle, arm), Chater Table 4").positive());
        let k_s = d.add(Var::parameter("k_s", "N/m", 15000.0, "Suspension spring stiffness, Chater Table 4").min(0.0));
        let c_s = d.add(
            Var::parameter(
                "c_s",
                "N.s/m",
                1000.0,
                "Suspension damping (mean of rebound and compression), Chater Table 4",
            )
            .min(0.0),
        );
        let k_t = d.add(Var::parameter("k_t", "N/m", 180000.0, "Tire vertical stiffness, Chater Table 4").positive());
        let c_t = d.add(Var::parameter("c_t", "N.s/m", 100.0, "Tire vertical damping, Chater Table 4").min(0.0));
        let m_attached = d.add(
            Var::parameter(
                "m_attached",
                "kg",
                0.0,
                "Rigid mass of devices carried by the wheel (e.g. piezo_beam.m_rigid), added to m_u",
            )
            .min(0.0),
        );
        let g = d.add(
            Var::parameter("g", "m/s2", 9.81, "Gravity, for the static tire load (tire_liftoff)")
                .display("g")
                .positive(),
        );
        let f_coulomb = d.add(
            Var::parameter(
                "f_coulomb",
                "N",
                0.0,
                "Effect strut_friction: Coulomb friction force of the strut (0 = off)",
            )
            .min(0.0)
            .effect("strut_friction", Search::log(1.0, 5e3)),
        );
        let v_coulomb = d.add(
            Var::parameter(
                "v_coulomb",
                "m/s",
                1e-3,
                "Regularisation speed of the friction law f_coulomb*tanh(v/v_coulomb)",
            )
            .positive(),
        );
        let bump_gap = d.add(
            Var::parameter(
                "bump_gap",
                "m",
                0.1,
                "Effect bump_stop: free travel before the stop engages, both in compression and rebound",
            )
            .positive()
            .effect("bump_stop", Search::linear(0.005, 0.15)),
        );
        let k_bump = d.add(
            Var::parameter(
                "k_bump",
                "N/m",
                0.0,
                "Effect bump_stop: stiffness of the bump/rebound stop beyond bump_gap (0 = off)",
            )
            .min(0.0)
            .effect("bump_stop", Search::log(1e3, 1e7)),
        );
        let damper_asymmetry = d.add(
            Var::parameter(
                "damper_asymmetry",
                "1",
                1.0,
                "Effect asymmetric_damping: rebound/compression damping ratio, mean kept at c_s (1 = symmetric, off)",
            )
            .positive()
            .effect("asymmetric_damping", Search::log(0.2, 5.0)),
        );
        let tire_liftoff = d.add(
            Var::bool_parameter(
                "tire_liftoff",
                false,
                "Effect tire_liftoff: the tire cannot pull (total tire force >= 0, i.e. f_tire >= -static load)",
            )
            .effect_switch("tire_liftoff"),
        );
        d.signature("strut_friction", &[Signature::RateSign]);
        d.signature("bump_stop", &[Signature::Asymmetry]);
        d.signature("asymmetric_damping", &[Signature::Asymmetry]);
        d.signature("tire_liftoff", &[Signature::Asymmetry]);
        let f_static = d.add(Var::calculated("f_static", "N", "Definition tire load (m_s + m_u + m_attached) * g"));
        let m_wheel = d.add(Var::calculated("m_wheel", "kg", "Moving unsprung mass m_u + m_attached"));

        let y_road = d.add(Var::input("y_road", "m", 0.0, "Road height under the tire about its start value"));
        let y_road_dot = d.add(Var::input("y_road_dot", "m/s", 0.0, "Time derivative of y_road"));
        let f_unsprung = d.add(Var::input(
            "f_unsprung",
            "N",
            0.0,
            "External force on the unsprung mass, + up (e.g. piezo_beam.f_base)",
        ));
        let f_strut = d.add(Var::input(
            "f_strut",
            "N",
            0.0,
            "External force between the masses, + pushes them apart (parallel stack or actuator)",
        ));

        let z_s = d.state(
            Var::output("z_s", "m", "Sprung mass displacement from static equilibrium, + up")
                .display("mm")
                .nominal(0.05),
        );
        let v_s = d.state(Var::output("v_s", "m/s", "Sprung mass velocity").nominal(0.5));
        let z_u = d.state(
            Var::output("z_u", "m", "Unsprung mass displacement from static equilibrium, + up")
                .display("mm")
                .nominal(0.05),
        );
        let v_u = d.state(Var::output("v_u", "m/s", "Unsprung mass velocity").nominal(1.0));
        let e_road = d.state(
            Var::output("e_road", "J", "Work done by the road on the tire, integral of f_tire * y_road_dot")
                .ledger(LedgerRole::Injected)
                .nominal(100.0),
        );
        let e_ext = d.state(
            Var::output("e_ext", "J", "Work of the external forces, integral of f_unsprung*v_u + f_strut*defl_dot")
                .ledger(LedgerRole::Injected)
                .nominal(0.01),
        );
        let e_dissipated = d.state(
            Var::output("e_dissipated", "J", "Energy dissipated in the damper, strut friction and tire")
                .ledger(LedgerRole::Dissipated)
                .nominal(100.0),
        );

        let a_s =
            d.add(Var::output("a_s", "m/s2", "Sprung mass acceleration").display("g").depends_on(&[f_strut.into()]));
        let a_u = d.add(
            Var::output("a_u", "m/s2", "Unsprung mass acceleration (absolute: the beam's clamp acceleration)")
                .display("g")
                .depends_on(&[y_road.into(), y_road_dot.into(), f_unsprung.into(), f_strut.into()]),
        );
        let defl = d.add(Var::output("defl", "m", "Suspension deflection z_s - z_u (+ in extension)"));
        let defl_dot = d.add(Var::output("defl_dot", "m/s", "Time derivative of defl"));
        // Its sides of the power bonds (docs/interfaces.md, "Bonds and connections").
        d.bond(
            "wheel",
            BondDomain::Translational,
            "Wheel: the beam's force on it, its velocity and acceleration",
            &[("force", f_unsprung.into()), ("velocity", v_u.var.into()), ("acceleration", a_u.into())],
        );
        d.bond(
            "strut",
            BondDomain::Translational,
            "Strut: a parallel stack's force, the deflection and its rate",
            &[("force", f_strut.into()), ("velocity", defl_dot.into()), ("displacement", defl.into())],
        );
        d.bond(
            "road",
            BondDomain::Translational,
            "Tire on the road: the road's height and rate (a motion source)",
            &[("displacement", y_road.into()), ("velocity", y_road_dot.into())],
        );
        let f_tire = d.add(
            Var::output("f_tire", "N", "Tire force about the static load, + in compression (pushes the wheel up)")
                .depends_on(&[y_road.into(), y_road_dot.into()]),
        );
        let f_spring_damper = d.add(Var::output(
            "f_spring_damper",
            "N",
            "Strut force through spring, damper, friction and bump stop, + in compression (derivative via fmi2GetRealOutputDerivatives)",
        ));
        let e_kinetic = d.add(
            Var::output("e_kinetic", "J", "Kinetic energy of the two masses (m_attached included)")
                .min(0.0)
                .ledger(LedgerRole::Stored),
        );
        let e_potential = d.add(
            Var::output("e_potential", "J", "Potential energy about equilibrium: spring, bump stop, tire")
                .ledger(LedgerRole::Stored),
        );
        let e_balance = d.add(Var::local(
            "e_balance",
            "J",
            "Ledger residual e_road + e_ext - (e_kinetic + e_potential + e_dissipated)",
        ));
        let f_bump = d.add(Var::local("f_bump", "N", "Bump-stop part of f_spring_damper, + in compression"));
        let f_friction = d.add(Var::local("f_friction", "N", "Friction part of f_spring_damper, + in compression"));
        let tire_contact = d.add(Var::local("tire_contact", "1", "1 while the tire touches the road, 0 in lift-off"));
        d.event_indicators(4);
        Suspension {
            m_s,
            m_u,
            k_s,
            c_s,
            k_t,
            c_t,
            m_attached,
            g,
            f_coulomb,
            v_coulomb,
            bump_gap,
            k_bump,
            damper_asymmetry,
            tire_liftoff,
            f_static,
            m_wheel,
            y_road,
            y_road_dot,
            f_unsprung,
            f_strut,
            z_s,
            v_s,
            z_u,
            v_u,
            e_road,
            e_ext,
            e_dissipated,
            a_s,
            a_u,
            defl,
            defl_dot,
            f_tire,
            f_spring_damper,
            e_kinetic,
            e_potential,
            e_balance,
            f_bump,
            f_friction,
            tire_contact,
        }
    }

    fn initialize(&mut self, v: &mut Values) -> Result<(), ModelError> {
        // The framework refuses m_s, m_u <= 0 at set time; checked again here
        // for values that come from the start values of a modified description.
        for (h, name) in [(self.m_s, "m_s"), (self.m_u, "m_u"), (self.k_t, "k_t")] {
            if !(v[h] > 0.0) {
                return Err(ModelError::out_of_range(name, v[h], "", "must be greater than 0"));
            }
        }
        for (h, name) in [
            (self.k_s, "k_s"),
            (self.c_s, "c_s"),
            (self.c_t, "c_t"),
            (self.m_attached, "m_attached"),
            (self.f_coulomb, "f_coulomb"),
            (self.k_bump, "k_bump"),
        ] {
            if !(v[h] >= 0.0) {
                return Err(ModelError::out_of_range(name, v[h], "", "must not be negative"));
            }
        }
        if !(v[self.damper_asymmetry] > 0.0) {
            return Err(ModelError::out_of_range(
                "damper_asymmetry",
                v[self.damper_asymmetry],
                "",
                "the rebound/compression ratio must be greater than 0",
            ));
        }
        v[self.m_wheel] = v[self.m_u] + v[self.m_attached];
        v[self.f_static] = (v[self.m_s] + v[self.m_wheel]) * v[self.g];
        Ok(())
    }

    fn derivatives(&self, _t: f64, x: &[f64], v: &Values, dx: &mut [f64]) {
        let f = self.forces(x, v);
        let (v_s, v_u) = (x[self.v_s.index], x[self.v_u.index]);
        dx[self.z_s.index] = v_s;
        dx[self.v_s.index] = f.a_s;
        dx[self.z_u.index] = v_u;
        dx[self.v_u.index] = f.a_u;
        dx[self.e_road.index] = f.f_tire * v[self.y_road_dot];
        dx[self.e_ext.index] = v[self.f_unsprung] * v_u + v[self.f_strut] * (v_s - v_u);
        dx[self.e_dissipated.index] = f.p_strut + f.p_tire;
    }

    fn outputs(&self, _t: f64, x: &[f64], v: &mut Values) {
        let f = self.forces(x, v);
        let (z_s, v_s, z_u, v_u) = (x[self.z_s.index], x[self.v_s.index], x[self.z_u.index], x[self.v_u.index]);
        let defl = z_s - z_u;
        v[self.a_s] = f.a_s;
        v[self.a_u] = f.a_u;
        v[self.defl] = defl;
        v[self.defl_dot] = v_s - v_u;
        v[self.f_tire] = f.f_tire;
        v[self.f_spring_damper] = f.f_sd;
        v[self.f_bump] = f.f_bump;
        v[self.f_friction] = f.f_friction;
        v[self.tire_contact] = if f.contact { 1.0 } else { 0.0 };
        let e_kin = 0.5 * v[self.m_s] * v_s * v_s + 0.5 * v[self.m_wheel] * v_u * v_u;
        let e_pot = self.strut_params(v).stored(defl) + f.u_tire;
        v[self.e_kinetic] = e_kin;
        v[self.e_potential] = e_pot;
        v[self.e_balance] = x[self.e_road.index] + x[self.e_ext.index] - (e_kin + e_pot + x[self.e_dissipated.index]);
    }

    fn event_indicators(&self, _t: f64, x: &[f64], v: &Values, z: &mut [f64]) {
        // Kinks of the force laws: the integrator restarts there instead of
        // stepping across them (no discrete state changes).
        let defl = x[self.z_s.index] - x[self.z_u.index];
        let defl_dot = x[self.v_s.index] - x[self.v_u.index];
        let bump_on = v[self.k_bump] > 0.0;
        z[0] = if bump_on { defl - v[self.bump_gap] } else { 1.0 };
        z[1] = if bump_on { defl + v[self.bump_gap] } else { 1.0 };
        z[2] = if v[self.damper_asymmetry] != 1.0 { defl_dot } else { 1.0 };
        z[3] = if v[self.tire_liftoff] {
            let tp = self.tire_params(v);
            tp.raw(v[self.y_road] - x[self.z_u.index], v[self.y_road_dot] - x[self.v_u.index]) + tp.f_static
        } else {
            1.0
        };
    }

    fn output_derivative(&self, _t: f64, x: &[f64], v: &Values, output: Real) -> Option<f64> {
        self.rate(x, v, &self.forces(x, v), output)
    }

    /// The forces evaluated once for every output asked.
    fn output_derivatives(
        &self,
        _t: f64,
        x: &[f64],
        v: &Values,
        outputs: &[Real],
        out: &mut [f64],
    ) -> Result<(), Real> {
        let f = self.forces(x, v);
        for (o, &output) in out.iter_mut().zip(outputs) {
            *o = self.rate(x, v, &f, output).ok_or(output)?;
        }
        Ok(())
    }

    /// Without friction, bump stop, damper asymmetry and lift-off (the
    /// defaults) the quarter car is linear and its ledger quadratic: the
    /// framework steps it exactly.
    fn linear(&self, v: &Values) -> bool {
        v[self.f_coulomb] == 0.0 && v[self.k_bump] == 0.0 && v[self.damper_asymmetry] == 1.0 && !v[self.tire_liftoff]
    }

    fn warnings(&self, v: &Values) -> Vec<String> {
        let mut w = Vec::new();
        if v[self.f_coulomb] > 0.0 {
            let c_eq = v[self.f_coulomb] / v[self.v_coulomb];
            w.push(format!(
                "strut friction on: f_coulomb = {} N regularised over v_coulomb = {} m/s (slope {:.3e} N.s/m at rest)",
                v[self.f_coulomb], v[self.v_coulomb], c_eq
            ));
        }
        w
    }
}

impl Suspension {
    /// The time derivative of `output` from the forces at (x, v), if the
    /// unit gives it (fmi2GetRealOutputDerivatives).
    fn rate(&self, x: &[f64], v: &Values, f: &Forces, output: Real) -> Option<f64> {
        let defl = x[self.z_s.index] - x[self.z_u.index];
        let defl_dot = x[self.v_s.index] - x[self.v_u.index];
        let defl_ddot = f.a_s - f.a_u;
        if output == self.f_spring_damper {
            Some(self.strut_params(v).force_rate(defl, defl_dot, defl_ddot))
        } else if output == self.z_s.var {
            Some(x[self.v_s.index])
        } else if output == self.z_u.var {
            Some(x[self.v_u.index])
        } else if output == self.v_s.var {
            Some(f.a_s)
        } else if output == self.v_u.var {
            Some(f.a_u)
        } else if output == self.defl {
            Some(defl_dot)
        } else if output == self.defl_dot {
            Some(defl_ddot)
        } else {
            None
        }
    }
}

/// The unit's model under the name every unit crate gives it: what the
/// harness's in-process reference composes (harness/reference/build.rs).
pub type UnitModel = Suspension;

#[cfg(feature = "fmi-export")]
fmu_builder::export_fmu!(Suspension);
