//! full_vehicle: ride model of a whole car, seven degrees of freedom (body
//! heave, pitch, roll; four wheel hops), about the static equilibrium. The
//! force laws and geometry are in `ride.rs`; this file declares the FMU and
//! writes the equations of motion and the energy ledger.
//!
//! Per corner (suffix fl, fr, rl, rr) the ports are those of `suspension`.

pub mod ride;

use fmu_builder::{
    BondDomain, Declarations, LedgerRole, Method, Model, ModelError, ModelInfo, Real, State, Values, Var,
};
use ride::{is_front, Body, Inputs, Params, Response, CORNERS};

/// One corner's handles: inputs, wheel states, outputs.
#[derive(Clone, Copy)]
struct Corner {
    m_attached: Real,
    m_wheel: Real,
    y_road: Real,
    y_road_dot: Real,
    f_unsprung: Real,
    f_strut: Real,
    z_u: State,
    v_u: State,
    a_u: Real,
    defl: Real,
    defl_dot: Real,
    f_tire: Real,
    f_spring_damper: Real,
    z_s: Real,
    v_s: Real,
    a_s: Real,
}

#[derive(Clone)]
pub struct FullVehicle {
    // parameters
    m_b: Real,
    i_pitch: Real,
    i_roll: Real,
    a: Real,
    b: Real,
    t_f: Real,
    t_r: Real,
    m_u_front: Real,
    m_u_rear: Real,
    k_s_front: Real,
    k_s_rear: Real,
    c_s_front: Real,
    c_s_rear: Real,
    k_t: Real,
    c_t: Real,
    g: Real,
    // calculated
    wheelbase: Real,
    f_static_front: Real,
    f_static_rear: Real,
    // per corner
    corners: [Corner; 4],
    // body states
    z: State,
    v: State,
    theta: State,
    theta_dot: State,
    phi: State,
    phi_dot: State,
    e_road: State,
    e_ext: State,
    e_dissipated: State,
    // body outputs
    a_s: Real,
    e_kinetic: Real,
    e_potential: Real,
    // locals
    theta_ddot: Real,
    phi_ddot: Real,
    e_balance: Real,
    /// The model's parameters, built from the values in `initialize`: every
    /// parameter is fixed after initialization (FMI 2.0 forbids setting it
    /// then, and the framework refuses it), so the rates and outputs read
    /// this instead of building it again at each evaluation. NaN until
    /// `initialize`.
    params: Params,
}

impl FullVehicle {
    /// The parameter struct from the values (`initialize`).
    fn params_of(&self, v: &Values) -> Params {
        let (x, y) = Params::geometry(v[self.a], v[self.b], v[self.t_f], v[self.t_r]);
        let axle = |front: Real, rear: Real| -> [f64; 4] {
            std::array::from_fn(|i| if is_front(i) { v[front] } else { v[rear] })
        };
        Params {
            m_b: v[self.m_b],
            i_pitch: v[self.i_pitch],
            i_roll: v[self.i_roll],
            x,
            y,
            // Written into the calculated m_wheel by `initialize`.
            m_w: std::array::from_fn(
                |i| if is_front(i) { v[self.m_u_front] } else { v[self.m_u_rear] } + v[self.corners[i].m_attached],
            ),
            k_s: axle(self.k_s_front, self.k_s_rear),
            c_s: axle(self.c_s_front, self.c_s_rear),
            k_t: v[self.k_t],
            c_t: v[self.c_t],
        }
    }

    #[inline(always)]
    fn inputs(&self, v: &Values) -> Inputs {
        let c = &self.corners;
        Inputs {
            y_road: std::array::from_fn(|i| v[c[i].y_road]),
            y_road_dot: std::array::from_fn(|i| v[c[i].y_road_dot]),
            f_unsprung: std::array::from_fn(|i| v[c[i].f_unsprung]),
            f_strut: std::array::from_fn(|i| v[c[i].f_strut]),
        }
    }

    #[inline(always)]
    fn body(&self, x: &[f64]) -> Body {
        Body {
            z: x[self.z.index],
            theta: x[self.theta.index],
            phi: x[self.phi.index],
            v: x[self.v.index],
            theta_dot: x[self.theta_dot.index],
            phi_dot: x[self.phi_dot.index],
        }
    }

    fn wheels(&self, x: &[f64]) -> ([f64; 4], [f64; 4]) {
        let c = &self.corners;
        (std::array::from_fn(|i| x[c[i].z_u.index]), std::array::from_fn(|i| x[c[i].v_u.index]))
    }

    /// Inputs, body, wheel velocities and the response at (t, x).
    #[inline(always)]
    fn evaluate(&self, x: &[f64], v: &Values) -> (Inputs, Body, [f64; 4], Response) {
        let u = self.inputs(v);
        let body = self.body(x);
        let (z_u, v_u) = self.wheels(x);
        let r = Response::new(&self.params, &body, &z_u, &v_u, &u);
        (u, body, v_u, r)
    }
}

const SOURCE_CAR: &str = "Abid, Chen & Nassar 2015 (Int. Sch. Res. Notices, art. 974020), Table 2";
const SOURCE_AXLE: &str = "Chater et al. 2025, Table 5";

impl Model for FullVehicle {
    fn info() -> ModelInfo {
        ModelInfo {
            name: "full_vehicle",
            description: "Full-vehicle ride model, 7 DOF (body heave, pitch, roll; four wheel hops) about static equilibrium, suspension ports per corner",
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
        let m_b = d.add(Var::parameter("m_b", "kg", 1460.0, &format!("Body (sprung) mass, {SOURCE_CAR}")).positive());
        let i_pitch = d.add(
            Var::parameter(
                "i_pitch",
                "kg.m2",
                2460.0,
                &format!("Body pitch moment of inertia about the lateral axis through the CG, {SOURCE_CAR}"),
            )
            .positive(),
        );
        let i_roll = d.add(
            Var::parameter(
                "i_roll",
                "kg.m2",
                460.0,
                &format!("Body roll moment of inertia about the longitudinal axis through the CG, {SOURCE_CAR}"),
            )
            .positive(),
        );
        let a = d.add(
            Var::parameter("a", "m", 1.011, &format!("Distance from the CG to the front axle, {SOURCE_CAR}"))
                .positive(),
        );
        let b = d.add(
            Var::parameter("b", "m", 1.803, &format!("Distance from the CG to the rear axle, {SOURCE_CAR}")).positive(),
        );
        let t_f = d.add(
            Var::parameter("t_f", "m", 1.51, &format!("Front track width (strut to strut), {SOURCE_CAR}")).positive(),
        );
        let t_r = d.add(
            Var::parameter("t_r", "m", 1.51, &format!("Rear track width (strut to strut), {SOURCE_CAR}")).positive(),
        );
        let m_u_front = d.add(
            Var::parameter("m_u_front", "kg", 18.0, &format!("Unsprung mass of each front wheel, {SOURCE_AXLE}"))
                .positive(),
        );
        let m_u_rear = d.add(
            Var::parameter("m_u_rear", "kg", 14.0, &format!("Unsprung mass of each rear wheel, {SOURCE_AXLE}"))
                .positive(),
        );
        let k_s_front = d.add(
            Var::parameter(
                "k_s_front",
                "N/m",
                21000.0,
                &format!("Suspension spring stiffness per front corner, {SOURCE_AXLE}"),
            )
            .min(0.0),
        );
        let k_s_rear = d.add(
            Var::parameter(
                "k_s_rear",
                "N/m",
                21000.0,
                &format!("Suspension spring stiffness per rear corner, {SOURCE_AXLE}"),
            )
            .min(0.0),
        );
        let c_s_front = d.add(
            Var::parameter(
                "c_s_front",
                "N.s/m",
                2000.0,
                &format!("Suspension damping per front corner, {SOURCE_AXLE}"),
            )
            .min(0.0),
        );
        let c_s_rear = d.add(
            Var::parameter("c_s_rear", "N.s/m", 1500.0, &format!("Suspension damping per rear corner, {SOURCE_AXLE}"))
                .min(0.0),
        );
        let k_t = d.add(
            Var::parameter("k_t", "N/m", 175500.0, &format!("Tire vertical stiffness, every wheel, {SOURCE_CAR}"))
                .positive(),
        );
        let c_t = d.add(
            Var::parameter("c_t", "N.s/m", 14.6, &format!("Tire vertical damping, every wheel, {SOURCE_CAR}")).min(0.0),
        );
        let g = d
            .add(Var::parameter("g", "m/s2", 9.81, "Gravity, for the static strut loads only").display("g").positive());
        let wheelbase = d.add(Var::calculated("wheelbase", "m", "Wheelbase a + b"));
        let f_static_front = d.add(Var::calculated(
            "f_static_front",
            "N",
            "Definition body load through each front strut, m_b g b / (2 (a + b)) (CG on the centreline)",
        ));
        let f_static_rear = d.add(Var::calculated(
            "f_static_rear",
            "N",
            "Definition body load through each rear strut, m_b g a / (2 (a + b))",
        ));

        let mut corners = Vec::with_capacity(4);
        for c in CORNERS {
            let m_attached = d.add(
                Var::parameter(&format!("m_attached_{c}"), "kg", 0.0, &format!("Rigid mass of devices carried by wheel {c} (e.g. piezo_beam.m_rigid), added to its unsprung mass")).min(0.0),
            );
            let m_wheel = d.add(Var::calculated(
                &format!("m_wheel_{c}"),
                "kg",
                &format!("Moving unsprung mass of wheel {c}: m_u of its axle + m_attached_{c}"),
            ));
            let y_road = d.add(Var::input(
                &format!("y_road_{c}"),
                "m",
                0.0,
                &format!("Road height under tire {c} about its start value"),
            ));
            let y_road_dot =
                d.add(Var::input(&format!("y_road_dot_{c}"), "m/s", 0.0, &format!("Time derivative of y_road_{c}")));
            let f_unsprung = d.add(Var::input(
                &format!("f_unsprung_{c}"),
                "N",
                0.0,
                &format!("External force on wheel {c}, + up (e.g. piezo_beam.f_base)"),
            ));
            let f_strut = d.add(Var::input(
                &format!("f_strut_{c}"),
                "N",
                0.0,
                &format!("External force between body and wheel {c}, + pushes them apart (parallel stack or actuator)"),
            ));
            corners.push((c, m_attached, m_wheel, y_road, y_road_dot, f_unsprung, f_strut));
        }

        let z = d.state(
            Var::output("z_s", "m", "Body heave at the CG from static equilibrium, + up").display("mm").nominal(0.01),
        );
        let v = d.state(Var::output("v_s", "m/s", "Body heave velocity at the CG").nominal(0.1));
        let theta = d.state(Var::output("theta", "rad", "Body pitch angle, + nose up (front rises)").nominal(0.01));
        let theta_dot = d.state(Var::output("theta_dot", "rad/s", "Body pitch rate").nominal(0.1));
        let phi = d.state(Var::output("phi", "rad", "Body roll angle, + left side up").nominal(0.01));
        let phi_dot = d.state(Var::output("phi_dot", "rad/s", "Body roll rate").nominal(0.1));
        let e_road = d.state(
            Var::output(
                "e_road",
                "J",
                "Work done by the road on the four tires, integral of sum f_tire_i * y_road_dot_i",
            )
            .ledger(LedgerRole::Injected)
            .nominal(100.0),
        );
        let e_ext = d.state(
            Var::output(
                "e_ext",
                "J",
                "Work of the external forces, integral of sum (f_unsprung_i*v_u_i + f_strut_i*defl_dot_i)",
            )
            .ledger(LedgerRole::Injected)
            .nominal(1.0),
        );
        let e_dissipated = d.state(
            Var::output("e_dissipated", "J", "Energy dissipated in the four dampers and tires")
                .ledger(LedgerRole::Dissipated)
                .nominal(100.0),
        );

        let struts: Vec<_> = corners.iter().map(|c| c.6.into()).collect();
        let a_s =
            d.add(Var::output("a_s", "m/s2", "Body heave acceleration at the CG").display("g").depends_on(&struts));

        let corners: [Corner; 4] = std::array::from_fn(|i| {
            let (c, m_attached, m_wheel, y_road, y_road_dot, f_unsprung, f_strut) = corners[i];
            let z_u = d.state(
                Var::output(&format!("z_u_{c}"), "m", &format!("Wheel {c} displacement from static equilibrium, + up"))
                    .display("mm")
                    .nominal(0.01),
            );
            let v_u = d.state(Var::output(&format!("v_u_{c}"), "m/s", &format!("Wheel {c} velocity")).nominal(0.1));
            let a_u = d.add(
                Var::output(
                    &format!("a_u_{c}"),
                    "m/s2",
                    &format!("Wheel {c} acceleration (absolute: the beam's clamp acceleration)"),
                )
                .display("g")
                .depends_on(&[y_road.into(), y_road_dot.into(), f_unsprung.into(), f_strut.into()]),
            );
            let defl = d.add(Var::output(
                &format!("defl_{c}"),
                "m",
                &format!("Suspension deflection z_s_{c} - z_u_{c} (+ in extension)"),
            ));
            let defl_dot = d.add(Var::output(&format!("defl_dot_{c}"), "m/s", &format!("Time derivative of defl_{c}")));
            // Corner c's sides of the power bonds (docs/interfaces.md, "Bonds and connections").
            d.bond(
                &format!("wheel_{c}"),
                BondDomain::Translational,
                "Wheel: the beam's force on it, its velocity and acceleration",
                &[("force", f_unsprung.into()), ("velocity", v_u.var.into()), ("acceleration", a_u.into())],
            );
            d.bond(
                &format!("strut_{c}"),
                BondDomain::Translational,
                "Strut: a parallel stack's force, the deflection and its rate",
                &[("force", f_strut.into()), ("velocity", defl_dot.into()), ("displacement", defl.into())],
            );
            d.bond(
                &format!("road_{c}"),
                BondDomain::Translational,
                "Tire on the road: the road's height and rate (a motion source)",
                &[("displacement", y_road.into()), ("velocity", y_road_dot.into())],
            );
            let f_tire = d.add(
                Var::output(
                    &format!("f_tire_{c}"),
                    "N",
                    &format!("Tire {c} force about the static load, + in compression (pushes the wheel up)"),
                )
                .depends_on(&[y_road.into(), y_road_dot.into()]),
            );
            let f_spring_damper = d.add(Var::output(
                &format!("f_spring_damper_{c}"),
                "N",
                &format!("Strut {c} force through spring and damper, + in compression (derivative via fmi2GetRealOutputDerivatives)"),
            ));
            let z_s = d.add(Var::output(
                &format!("z_s_{c}"),
                "m",
                &format!("Body vertical displacement at strut {c}, z_s + x theta + y phi"),
            ));
            let v_s = d.add(Var::output(&format!("v_s_{c}"), "m/s", &format!("Body vertical velocity at strut {c}")));
            let a_s = d.add(
                Var::output(&format!("a_s_{c}"), "m/s2", &format!("Body vertical acceleration at strut {c}"))
                    .display("g")
                    .depends_on(&struts),
            );
            Corner {
                m_attached,
                m_wheel,
                y_road,
                y_road_dot,
                f_unsprung,
                f_strut,
                z_u,
                v_u,
                a_u,
                defl,
                defl_dot,
                f_tire,
                f_spring_damper,
                z_s,
                v_s,
                a_s,
            }
        });

        let e_kinetic = d.add(
            Var::output(
                "e_kinetic",
                "J",
                "Kinetic energy: body heave, pitch, roll and the four wheels (m_attached included)",
            )
            .min(0.0)
            .ledger(LedgerRole::Stored),
        );
        let e_potential = d.add(
            Var::output("e_potential", "J", "Strain energy about equilibrium of the four springs and tires")
                .ledger(LedgerRole::Stored),
        );
        let theta_ddot = d.add(Var::local("theta_ddot", "rad/s2", "Body pitch acceleration"));
        let phi_ddot = d.add(Var::local("phi_ddot", "rad/s2", "Body roll acceleration"));
        let e_balance = d.add(Var::local(
            "e_balance",
            "J",
            "Ledger residual e_road + e_ext - (e_kinetic + e_potential + e_dissipated)",
        ));

        FullVehicle {
            m_b,
            i_pitch,
            i_roll,
            a,
            b,
            t_f,
            t_r,
            m_u_front,
            m_u_rear,
            k_s_front,
            k_s_rear,
            c_s_front,
            c_s_rear,
            k_t,
            c_t,
            g,
            wheelbase,
            f_static_front,
            f_static_rear,
            corners,
            z,
            v,
            theta,
            theta_dot,
            phi,
            phi_dot,
            e_road,
            e_ext,
            e_dissipated,
            a_s,
            e_kinetic,
            e_potential,
            theta_ddot,
            phi_ddot,
            e_balance,
            params: Params::unset(),
        }
    }

    fn initialize(&mut self, v: &mut Values) -> Result<(), ModelError> {
        // The framework refuses values <= 0 of the positive parameters at set
        // time; checked again here for start values of a modified description.
        let positive = [
            (self.m_b, "m_b"),
            (self.i_pitch, "i_pitch"),
            (self.i_roll, "i_roll"),
            (self.a, "a"),
            (self.b, "b"),
            (self.t_f, "t_f"),
            (self.t_r, "t_r"),
            (self.m_u_front, "m_u_front"),
            (self.m_u_rear, "m_u_rear"),
            (self.k_t, "k_t"),
            (self.g, "g"),
        ];
        for (h, name) in positive {
            if !(v[h] > 0.0 && v[h].is_finite()) {
                return Err(ModelError::out_of_range(name, v[h], "", "must be a finite value greater than 0"));
            }
        }
        let non_negative = [
            (self.k_s_front, "k_s_front"),
            (self.k_s_rear, "k_s_rear"),
            (self.c_s_front, "c_s_front"),
            (self.c_s_rear, "c_s_rear"),
            (self.c_t, "c_t"),
        ];
        for (h, name) in non_negative {
            if !(v[h] >= 0.0 && v[h].is_finite()) {
                return Err(ModelError::out_of_range(name, v[h], "", "must be finite and not negative"));
            }
        }
        for (c, name) in self.corners.iter().zip(CORNERS) {
            if !(v[c.m_attached] >= 0.0 && v[c.m_attached].is_finite()) {
                let name = format!("m_attached_{name}");
                return Err(ModelError::out_of_range(name, v[c.m_attached], "", "must be finite and not negative"));
            }
        }
        let p = self.params_of(v);
        self.params = p;
        for (c, m_w) in self.corners.iter().zip(p.m_w) {
            v[c.m_wheel] = m_w;
        }
        let l = v[self.a] + v[self.b];
        v[self.wheelbase] = l;
        v[self.f_static_front] = v[self.m_b] * v[self.g] * v[self.b] / (2.0 * l);
        v[self.f_static_rear] = v[self.m_b] * v[self.g] * v[self.a] / (2.0 * l);
        Ok(())
    }

    fn derivatives(&self, _t: f64, x: &[f64], v: &Values, dx: &mut [f64]) {
        let p = &self.params;
        let (u, body, v_u, r) = self.evaluate(x, v);
        dx[self.z.index] = body.v;
        dx[self.v.index] = r.z_ddot;
        dx[self.theta.index] = body.theta_dot;
        dx[self.theta_dot.index] = r.theta_ddot;
        dx[self.phi.index] = body.phi_dot;
        dx[self.phi_dot.index] = r.phi_ddot;
        for (i, c) in self.corners.iter().enumerate() {
            dx[c.z_u.index] = v_u[i];
            dx[c.v_u.index] = r.a_u[i];
        }
        dx[self.e_road.index] = r.p_road(&u);
        dx[self.e_ext.index] = r.p_ext(&u, &v_u);
        dx[self.e_dissipated.index] = r.p_dissipated(p);
    }

    fn outputs(&self, _t: f64, x: &[f64], v: &mut Values) {
        let p = &self.params;
        let (_u, body, v_u, r) = self.evaluate(x, v);
        v[self.a_s] = r.z_ddot;
        v[self.theta_ddot] = r.theta_ddot;
        v[self.phi_ddot] = r.phi_ddot;
        for (i, c) in self.corners.iter().enumerate() {
            v[c.a_u] = r.a_u[i];
            v[c.defl] = r.defl[i];
            v[c.defl_dot] = r.defl_dot[i];
            v[c.f_tire] = r.f_tire[i];
            v[c.f_spring_damper] = r.f_sd[i];
            v[c.z_s] = r.z_s[i];
            v[c.v_s] = r.v_s[i];
            v[c.a_s] = r.a_s[i];
        }
        let e_kin = ride::kinetic(p, &body, &v_u);
        let e_pot = r.potential(p);
        v[self.e_kinetic] = e_kin;
        v[self.e_potential] = e_pot;
        v[self.e_balance] = x[self.e_road.index] + x[self.e_ext.index] - (e_kin + e_pot + x[self.e_dissipated.index]);
    }

    fn output_derivative(&self, _t: f64, x: &[f64], v: &Values, output: Real) -> Option<f64> {
        self.rate(&self.evaluate(x, v), output)
    }

    /// The model evaluated once for every output asked.
    fn output_derivatives(
        &self,
        _t: f64,
        x: &[f64],
        v: &Values,
        outputs: &[Real],
        out: &mut [f64],
    ) -> Result<(), Real> {
        let e = self.evaluate(x, v);
        for (o, &output) in out.iter_mut().zip(outputs) {
            *o = self.rate(&e, output).ok_or(output)?;
        }
        Ok(())
    }
}

impl FullVehicle {
    /// The time derivative of `output` from an evaluation (`evaluate`), if
    /// the unit gives it (fmi2GetRealOutputDerivatives).
    fn rate(&self, e: &(Inputs, Body, [f64; 4], Response), output: Real) -> Option<f64> {
        let p = &self.params;
        let (_u, body, v_u, r) = e;
        let body_rates = [
            (self.z.var, body.v),
            (self.v.var, r.z_ddot),
            (self.theta.var, body.theta_dot),
            (self.theta_dot.var, r.theta_ddot),
            (self.phi.var, body.phi_dot),
            (self.phi_dot.var, r.phi_ddot),
        ];
        if let Some(&(_, rate)) = body_rates.iter().find(|(h, _)| *h == output) {
            return Some(rate);
        }
        for (i, c) in self.corners.iter().enumerate() {
            let rate = if output == c.f_spring_damper {
                r.f_sd_rate(p, i)
            } else if output == c.z_u.var {
                v_u[i]
            } else if output == c.v_u.var {
                r.a_u[i]
            } else if output == c.defl {
                r.defl_dot[i]
            } else if output == c.defl_dot {
                r.a_s[i] - r.a_u[i]
            } else if output == c.z_s {
                r.v_s[i]
            } else if output == c.v_s {
                r.a_s[i]
            } else {
                continue;
            };
            return Some(rate);
        }
        None
    }
}

/// The unit's model under the name every unit crate gives it: what the
/// harness's in-process reference composes (harness/reference/build.rs).
pub type UnitModel = FullVehicle;

#[cfg(feature = "fmi-export")]
fmu_builder::export_fmu!(FullVehicle);
