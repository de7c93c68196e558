//! bldc_actuator: three-phase BLDC with trapezoidal back-EMF on a lever arm,
//! current-controlled motor or regenerative brake (Maciejewski Eq. 2.2-2.3, Fig. 3).
//! Equations, sources and departures from the paper: README.md.

use fmu_builder::{
    BondDomain, Bool, Declarations, ExactStep, InputLines, Int, Method, Model, ModelError, ModelInfo, Real, Search,
    Signature, State, Values, Var,
};
use std::f64::consts::PI;

mod electrical;

/// `x.rem_euclid(2 pi)`, bit for bit: std's is a software fmod, three of them
/// per evaluation were a tenth of a seat run; for |x| < 2 pi (the seat's
/// angles) fmod returns x itself, so the remainder is x or x + 2 pi.
#[inline]
fn reduce(x: f64) -> f64 {
    let two_pi = 2.0 * PI;
    if x.abs() < two_pi {
        if x < 0.0 {
            x + two_pi
        } else {
            x
        }
    } else {
        x.rem_euclid(two_pi)
    }
}

/// Normalised trapezoidal back-EMF shape of phase a (120 degrees flat top,
/// 60 degree ramps, zero crossing at theta_e = 0 rising).
pub fn trapezoid(theta_e: f64) -> f64 {
    let t = reduce(theta_e);
    let s = PI / 6.0;
    if t < s {
        t / s
    } else if t < 5.0 * s {
        1.0
    } else if t < 7.0 * s {
        1.0 - (t - 5.0 * s) / s
    } else if t < 11.0 * s {
        -1.0
    } else {
        -1.0 + (t - 11.0 * s) / s
    }
}

/// The three shapes Phi_a, Phi_b, Phi_c at electrical angle theta_e.
pub fn shapes(theta_e: f64) -> [f64; 3] {
    [trapezoid(theta_e), trapezoid(theta_e - 2.0 * PI / 3.0), trapezoid(theta_e + 2.0 * PI / 3.0)]
}

/// 120-degree block commutation: +1 on the phase whose shape is +1, -1 on the
/// one at -1, 0 on the phase in its ramp.
pub fn commutation(phi: &[f64; 3]) -> [f64; 3] {
    let mut c = [0.0; 3];
    // The ramping phase is the one with the smallest |phi| (exactly one is off the flats).
    let k = (0..3).min_by(|&a, &b| phi[a].abs().partial_cmp(&phi[b].abs()).unwrap()).unwrap();
    for j in 0..3 {
        if j != k {
            c[j] = phi[j].signum();
        }
    }
    c
}

/// Width of a commutation sector, rad electrical.
const SECTOR: f64 = PI / 3.0;

/// Lower bound of commutation sector `k`: sector k holds the electrical
/// angles [lower(k), lower(k + 1)). The bounds are the 30 + 60 k degrees
/// where a phase enters or leaves its ramp; both ends of a sector come from
/// the same integer formula, so one sector's upper end is bit for bit the
/// next one's lower end.
fn sector_lower(k: i32) -> f64 {
    k as f64 * SECTOR + PI / 6.0
}

/// The sector that holds `theta_e`, moved from the latched `k` (a few steps
/// at most: the angle moves continuously between events).
fn sector_of(theta_e: f64, mut k: i32) -> i32 {
    if !theta_e.is_finite() {
        return k;
    }
    if (theta_e - sector_lower(k)).abs() > 64.0 * SECTOR {
        k = ((theta_e - PI / 6.0) / SECTOR).floor() as i32;
    }
    while sector_lower(k + 1) <= theta_e {
        k += 1;
    }
    while theta_e < sector_lower(k) {
        k -= 1;
    }
    k
}

/// The block commutation of the six sectors of a period: sector k's is that
/// of the angle in its middle, 60 (k + 1) degrees (`commutation` of
/// `shapes` there; test `sector_table_is_the_commutation_of_the_middle`).
const SECTOR_COMMUTATION: [[f64; 3]; 6] =
    [[1.0, -1.0, 0.0], [1.0, 0.0, -1.0], [0.0, 1.0, -1.0], [-1.0, 1.0, 0.0], [-1.0, 0.0, 1.0], [0.0, -1.0, 1.0]];

/// The block commutation of sector `k`.
pub fn sector_commutation(k: i32) -> [f64; 3] {
    SECTOR_COMMUTATION[k.rem_euclid(6) as usize]
}

#[derive(Clone)]
pub struct Bldc {
    p: Int,
    lambda: Real,
    l_s: Real,
    r_s: Real,
    r_e: Real,
    v_bus: Real,
    f_bw: Real,
    r_open: Real,
    t_cog: Real,
    cog_order: Int,
    backlash: Real,
    k_f: Real,
    c_short: Real,
    travel: Real,
    travel_dot: Real,
    f_cmd: Real,
    r_set: Real,
    motoring: Bool,
    i_a: State,
    i_b: State,
    e_consumed: State,
    e_regen: State,
    e_copper: State,
    e_mech: State,
    f_act: Real,
    i_c: Real,
    t_e: Real,
    p_elec: Real,
    p_regen: Real,
    p_copper: Real,
    p_mech: Real,
    emf_a: Real,
    emf_b: Real,
    emf_c: Real,
    v_a: Real,
    v_b: Real,
    v_c: Real,
    e_magnetic: Real,
    e_cogging: Real,
    e_balance: Real,
    theta: Real,
    gap: Real,
    engaged: Bool,
    play_side: Int,
    r_hold: Real,
    lever_seg: Real,
    travel_dot_seg: Real,
    t_seg: Real,
    t_comm: Real,
    sector: Int,
}

/// Event indicators of the lever play (all constant 1 with backlash = 0).
/// The lever reaches the positive wall of the play (gap = +backlash/2) from inside.
const Z_WALL_POS: usize = 0;
/// The lever reaches the negative wall.
const Z_WALL_NEG: usize = 1;
/// In contact: the lever stops pushing (travel_dot reverses).
const Z_RELEASE: usize = 2;
/// In the play: take the lever's segment just after a communication point.
const Z_SEGMENT: usize = 3;
/// Motoring: f_cmd changes sign, the rotor changes wall.
const Z_CMD_SIGN: usize = 4;
/// Motoring: the electrical angle leaves the latched commutation sector
/// below (or, when an input jump at a communication point left the sector
/// behind, a hair after that point: re-synchronisation).
const Z_SECTOR_LO: usize = 5;
/// Motoring: the electrical angle leaves the latched sector above.
const Z_SECTOR_HI: usize = 6;
const N_Z: usize = 7;

/// Where the rotor is and whether the lever drives it.
#[derive(Debug, Clone, Copy)]
pub struct Kinematics {
    /// Rotor angle, rad.
    pub theta: f64,
    /// Rotor speed, rad/s.
    pub omega: f64,
    /// Lever and rotor in contact: the force is transmitted.
    pub contact: bool,
    /// Lever position minus rotor-side position, m.
    pub gap: f64,
}

/// Everything at one instant.
pub struct Point {
    pub i: [f64; 3],
    pub di: [f64; 2],
    pub emf: [f64; 3],
    /// Terminal voltages relative to the mean (star point), V.
    pub v: [f64; 3],
    pub t_e: f64,
    pub t_cog: f64,
    pub f_act: f64,
    pub p_elec: f64,
    pub p_regen: f64,
    pub p_copper: f64,
    pub p_mech: f64,
    pub kin: Kinematics,
}

impl Bldc {
    /// Half the play, m.
    fn half_play(&self, v: &Values) -> f64 {
        0.5 * v[self.backlash]
    }

    /// The lever position within the current segment of the play: from the
    /// segment start, the integral of travel_dot (trapezoidal: exact for a
    /// held or a linearly interpolated travel_dot). Before the segment is taken
    /// after a communication point (a hair later, event Z_SEGMENT): travel.
    fn lever(&self, t: f64, v: &Values) -> f64 {
        if v[self.t_seg] < v[self.t_comm] {
            v[self.travel]
        } else {
            v[self.lever_seg] + (t - v[self.t_seg]) * 0.5 * (v[self.travel_dot_seg] + v[self.travel_dot])
        }
    }

    /// The side the motor's torque presses the rotor against in motoring:
    /// f_cmd > 0 pushes the lever forward, so the rotor sits ahead of it
    /// (gap = -backlash/2, side -1); centred for f_cmd = 0.
    fn motoring_side(&self, v: &Values) -> i32 {
        let f = v[self.f_cmd];
        if f > 0.0 {
            -1
        } else if f < 0.0 {
            1
        } else {
            0
        }
    }

    /// Rotor angle and speed through the lever play (README, "Lever play").
    pub fn kinematics(&self, t: f64, v: &Values) -> Kinematics {
        let re = v[self.r_e];
        let (x, xd) = (v[self.travel], v[self.travel_dot]);
        let b2 = self.half_play(v);
        if b2 == 0.0 {
            return Kinematics { theta: x / re, omega: xd / re, contact: true, gap: 0.0 };
        }
        if v[self.motoring] {
            let gap = self.motoring_side(v) as f64 * b2;
            return Kinematics { theta: (x - gap) / re, omega: xd / re, contact: true, gap };
        }
        let side = v[self.play_side];
        if side != 0 {
            // At a wall; in contact while the lever pushes outward. Released
            // (a held travel_dot reversed at the communication point): at
            // rest at the wall until the release event a hair later.
            let gap = side as f64 * b2;
            let contact = side as f64 * xd > 0.0;
            return Kinematics { theta: (x - gap) / re, omega: if contact { xd / re } else { 0.0 }, contact, gap };
        }
        let r = v[self.r_hold];
        Kinematics { theta: r / re, omega: 0.0, contact: false, gap: self.lever(t, v) - r }
    }

    /// An indicator that crosses zero a hair after the last communication
    /// point (positive there): for a condition that an input jump at that
    /// point made true, which fires no event by itself (the signs are
    /// re-evaluated with the new input).
    fn jumped(&self, t: f64, v: &Values) -> f64 {
        let tc = v[self.t_comm];
        tc + 1e-12 * tc.abs().max(1.0) - t
    }

    /// True when a condition holds whose indicator is [`Self::jumped`]: in
    /// motoring, the electrical angle outside the latched sector; at a wall
    /// of the play, the lever no longer pushing. `t_comm` is the last time
    /// the outputs were computed while none held (`outputs`). In Model
    /// Exchange and in the in-process composite the outputs are computed at
    /// every evaluation, at the same (t, x) as the indicators: were `t_comm`
    /// taken there too, the indicator would be +1e-12 instead of negative
    /// once the condition holds, and the sector (or the release) would never
    /// change. (The lever's segment, the other user of `t_comm`, is taken
    /// after each output evaluation there: the lever is `travel` itself.)
    fn pending(&self, t: f64, v: &Values) -> bool {
        if v[self.motoring] {
            let theta_e = v[self.p] as f64 * self.kinematics(t, v).theta;
            let k = v[self.sector];
            if !(sector_lower(k) <= theta_e && theta_e < sector_lower(k + 1)) {
                return true;
            }
            return false;
        }
        let side = v[self.play_side];
        self.half_play(v) > 0.0 && side != 0 && side as f64 * v[self.travel_dot] <= 0.0
    }

    /// Starts a segment of the lever in the play at (t, lever).
    fn start_segment(&self, t: f64, lever: f64, v: &mut Values) {
        v[self.lever_seg] = lever;
        v[self.travel_dot_seg] = v[self.travel_dot];
        v[self.t_seg] = t;
    }

    pub fn point(&self, t: f64, x: &[f64], v: &Values) -> Point {
        let pp = v[self.p] as f64;
        let (lam, l, r, re) = (v[self.lambda], v[self.l_s], v[self.r_s], v[self.r_e]);
        let kin = self.kinematics(t, v);
        let theta = kin.theta;
        let omega = kin.omega;
        let phi = shapes(pp * theta);
        let emf = [lam * pp * omega * phi[0], lam * pp * omega * phi[1], lam * pp * omega * phi[2]];
        let emf_mean = (emf[0] + emf[1] + emf[2]) / 3.0;
        let i = [x[self.i_a.index], x[self.i_b.index], -x[self.i_a.index] - x[self.i_b.index]];
        let motoring = v[self.motoring];
        let r_set = v[self.r_set];
        let braking = !motoring && r_set < v[self.r_open];
        // Terminal voltages relative to the star point of the windings
        // (only differences matter: sum(i) = 0).
        let mut vt = [0.0; 3];
        if braking {
            // Phases shorted through a star of three resistors r_set (Fig. 3).
            for k in 0..3 {
                vt[k] = -r_set.max(0.0) * i[k];
            }
        } else {
            // Averaged current-controlled inverter: reference from f_cmd (open: zero),
            // proportional loop with resistance and back-EMF feed-forward, limited to
            // +-v_bus/2 per phase leg.
            let i_ref_amp = if motoring { v[self.f_cmd] / v[self.k_f] } else { 0.0 };
            let com = sector_commutation(v[self.sector]);
            let w_c = 2.0 * PI * v[self.f_bw];
            let mut vs = [0.0; 3];
            for k in 0..3 {
                let i_ref = i_ref_amp * com[k];
                vs[k] = r * i_ref + (emf[k] - emf_mean) + l * w_c * (i_ref - i[k]);
            }
            let mean = (vs[0] + vs[1] + vs[2]) / 3.0;
            let mut peak: f64 = 0.0;
            for x in vs.iter_mut() {
                *x -= mean;
                peak = peak.max(x.abs());
            }
            let lim = 0.5 * v[self.v_bus];
            let scale = if peak > lim { lim / peak } else { 1.0 };
            for k in 0..3 {
                vt[k] = vs[k] * scale;
            }
        }
        let vmean = (vt[0] + vt[1] + vt[2]) / 3.0;
        let mut di = [0.0; 2];
        for k in 0..2 {
            di[k] = ((vt[k] - vmean) - r * i[k] - (emf[k] - emf_mean)) / l;
        }
        let t_e = lam * pp * (phi[0] * i[0] + phi[1] * i[1] + phi[2] * i[2]);
        let n_cog = v[self.cog_order] as f64;
        // Off by default: no sine then.
        let t_cog = if v[self.t_cog] == 0.0 { 0.0 } else { -v[self.t_cog] * (n_cog * theta).sin() };
        // In the play the massless rotor touches nothing: no force on m1.
        let f_act = if kin.contact { (t_e + t_cog) / re } else { 0.0 };
        let p_terminal = vt[0] * i[0] + vt[1] * i[1] + vt[2] * i[2];
        let (p_elec, p_regen) = if braking { (0.0, -p_terminal) } else { (p_terminal, 0.0) };
        Point {
            i,
            di,
            emf,
            v: [vt[0] - vmean, vt[1] - vmean, vt[2] - vmean],
            t_e,
            t_cog,
            f_act,
            p_elec,
            p_regen,
            p_copper: r * (i[0] * i[0] + i[1] * i[1] + i[2] * i[2]),
            p_mech: -f_act * v[self.travel_dot],
            kin,
        }
    }
}

impl Model for Bldc {
    fn info() -> ModelInfo {
        ModelInfo {
            name: "bldc_actuator",
            description:
                "BLDC motor on a lever arm: current-controlled motor or regenerative brake through set resistors",
            version: env!("CARGO_PKG_VERSION"),
            documentation: include_str!("../README.md"),
            method: Method::DormandPrince,
            rel_tol: 1e-8,
            abs_tol: 1e-10,
            stop_time: 1.0,
            step_size: 1e-3,
            max_output_derivative_order: 0,
        }
    }

    fn declare(d: &mut Declarations) -> Self {
        let p = d.add(Var::int_parameter("p", 3, "Number of pole pairs (Appendix A)").range(1, 64));
        let lambda = d.add(
            Var::parameter("lambda", "V.s", 0.00733, "Amplitude of the permanent-magnet flux linkage (Appendix A)")
                .positive(),
        );
        let l_s =
            d.add(Var::parameter("l_s", "H", 1e-4, "Inductance of a stator winding (Appendix A: L_e)").positive());
        let r_s =
            d.add(Var::parameter("r_s", "Ohm", 0.0675, "Resistance of a stator winding (Appendix A: R_e)").positive());
        let r_e = d.add(
            Var::parameter("r_e", "m", 0.045, "Lever arm of the motor: rotor angle = travel / r_e (Appendix A)")
                .positive(),
        );
        d.add(
            Var::parameter(
                "k_max",
                "1",
                1.0,
                "Coefficient of maximum braking force (Appendix A); used by the controller, reported here",
            )
            .min(0.0)
            .max(1.0),
        );
        let v_bus = d.add(
            Var::parameter("v_bus", "V", 48.0, "DC bus voltage of the servo drive (not in the paper: a 48 V drive)")
                .positive(),
        );
        let f_bw = d.add(
            Var::parameter("f_bw", "Hz", 500.0, "Bandwidth of the proportional current loop (beyond R/L)").positive(),
        );
        let r_open = d.add(
            Var::parameter(
                "r_open",
                "Ohm",
                10.0,
                "r_set at or above this is an open circuit (braking transistors off)",
            )
            .positive(),
        );
        let t_cog = d.add(
            Var::parameter("t_cog", "N.m", 0.0, "Cogging torque amplitude (effect cogging_torque; off)")
                .min(0.0)
                .effect("cogging_torque", Search::log(1e-4, 1.0)),
        );
        let cog_order = d.add(
            Var::int_parameter("cog_order", 18, "Cogging periods per mechanical revolution (effect cogging_torque)")
                .range(1, 1000),
        );
        let backlash = d.add(
            Var::parameter(
                "backlash",
                "m",
                0.0,
                "Total play between the lever and the rotor, at the lever radius (effect backlash; 0 = off)",
            )
            .min(0.0)
            .effect("backlash", Search::log(1e-5, 0.02)),
        );
        d.signature("cogging_torque", &[Signature::Ripple]);
        d.signature("backlash", &[Signature::DeadZone]);
        let k_f = d.add(Var::calculated("k_f", "N/A", "Force constant 2 p lambda / r_e (block commutation)"));
        let c_short = d.add(Var::calculated(
            "c_short",
            "N.s/m",
            "Mean braking damping with the phases shorted (r_set = 0): (20/9)(p lambda/r_e)^2 / r_s",
        ));
        let travel = d.add(Var::input("travel", "m", 0.0, "Suspension travel (rotor angle = travel / r_e)"));
        let travel_dot = d.add(Var::input("travel_dot", "m/s", 0.0, "Suspension travel rate"));
        let f_cmd = d.add(Var::input("f_cmd", "N", 0.0, "Commanded force (motoring)"));
        let r_set = d.add(Var::input("r_set", "Ohm", 1e6, "Braking resistance per phase (braking; >= r_open: open)"));
        let motoring =
            d.add(Var::bool_input("motoring", false, "true: current-controlled drive; false: braking through r_set"));
        let i_a = d.state(Var::output("i_a", "A", "Phase a current").nominal(100.0));
        let i_b = d.state(Var::output("i_b", "A", "Phase b current").nominal(100.0));
        let e_consumed =
            d.state(Var::output("e_consumed", "J", "Net energy from the supply, integral of p_elec").nominal(10000.0));
        let e_regen = d.state(
            Var::output("e_regen", "J", "Energy into the braking resistors, integral of p_regen").nominal(0.001),
        );
        let e_copper = d.state(Var::output("e_copper", "J", "Copper loss in the windings").nominal(10000.0));
        let e_mech = d.state(
            Var::output("e_mech", "J", "Mechanical work into the motor, integral of -f_act travel_dot").nominal(100.0),
        );
        // travel: the rotor angle; travel_dot, motoring, f_cmd: the contact and
        // the rotor's side in the play (backlash > 0).
        let tr: Vec<fmu_builder::VarRef> = vec![travel.into(), travel_dot.into(), f_cmd.into(), motoring.into()];
        let f_act = d.add(
            Var::output("f_act", "N", "Force on m1, (t_e + cogging)/r_e in contact, 0 in the lever play")
                .depends_on(&tr),
        );
        // Its side of the seat bond (docs/interfaces.md, "Bonds and connections").
        d.bond(
            "actuator",
            BondDomain::Translational,
            "Seat: the motor's force on m1, the travel and its rate",
            &[("force", f_act.into()), ("velocity", travel_dot.into()), ("displacement", travel.into())],
        );
        let i_c = d.add(Var::output("i_c", "A", "Phase c current, -(i_a + i_b)"));
        let t_e = d.add(Var::output("t_e", "N.m", "Electromagnetic torque p lambda sum(Phi_k i_k)").depends_on(&tr));
        let all: Vec<fmu_builder::VarRef> =
            vec![travel.into(), travel_dot.into(), f_cmd.into(), r_set.into(), motoring.into()];
        let p_elec = d.add(
            Var::output("p_elec", "W", "Power from the supply (negative when regenerating into it)").depends_on(&all),
        );
        let p_regen = d.add(
            Var::output("p_regen", "W", "Power into the braking resistors")
                .depends_on(&[r_set.into(), motoring.into()]),
        );
        let p_copper = d.add(Var::local("p_copper", "W", "Copper loss r_s sum(i^2)"));
        let p_mech = d.add(Var::local("p_mech", "W", "Mechanical power into the motor, -f_act travel_dot"));
        let emf_a = d.add(Var::local("emf_a", "V", "Back-EMF of phase a, lambda p omega Phi_a"));
        let emf_b = d.add(Var::local("emf_b", "V", "Back-EMF of phase b"));
        let emf_c = d.add(Var::local("emf_c", "V", "Back-EMF of phase c"));
        let v_a = d.add(Var::local("v_a", "V", "Terminal voltage of phase a to the star point"));
        let v_b = d.add(Var::local("v_b", "V", "Terminal voltage of phase b to the star point"));
        let v_c = d.add(Var::local("v_c", "V", "Terminal voltage of phase c to the star point"));
        let e_magnetic = d.add(Var::local("e_magnetic", "J", "Energy in the winding inductances, l_s sum(i^2)/2"));
        let e_cogging = d.add(Var::local("e_cogging", "J", "Potential energy of the cogging torque"));
        let e_balance =
            d.add(Var::local("e_balance", "J", "e_mech + e_consumed - e_copper - e_regen - e_magnetic - e_cogging"));
        let theta =
            d.add(Var::local("theta", "rad", "Rotor angle: (travel - gap)/r_e in contact, held in the lever play"));
        let gap = d.add(Var::local("gap", "m", "Lever position minus rotor-side position, in [-backlash/2, backlash/2] (past a wall by an input jump at a communication point until the event just after it)"));
        let engaged = d.add(Var::bool_local(
            "engaged",
            true,
            "Lever and rotor in contact, the force transmitted (always with backlash = 0)",
        ));
        let play_side = d.add(Var::int_local("play_side", 0, "Lever play, at the last event: +1 lever on the positive wall (gap = +backlash/2), -1 on the negative one, 0 inside"));
        let r_hold = d.add(
            Var::local("r_hold", "m", "Lever play: rotor-side position while the lever is inside (the rotor at rest)")
                .discrete(),
        );
        let lever_seg = d.add(
            Var::local("lever_seg", "m", "Lever play: lever position at the start of the current segment").discrete(),
        );
        let travel_dot_seg = d.add(
            Var::local("travel_dot_seg", "m/s", "Lever play: travel_dot at the start of the current segment")
                .discrete(),
        );
        let t_seg = d.add(
            Var::local(
                "t_seg",
                "s",
                "Lever play: start of the current segment (before t_comm: not yet taken, the lever is at travel)",
            )
            .discrete(),
        );
        let t_comm = d.add(
            Var::local(
                "t_comm",
                "s",
                "Time of the last communication point (for a contact released by an input jump there)",
            )
            .discrete(),
        );
        let sector = d.add(Var::int_local("sector", 0, "Commutation sector of the electrical angle p theta, latched between events (sector k: [30 + 60 k, 90 + 60 k) degrees)"));
        d.event_indicators(N_Z);
        Bldc {
            p,
            lambda,
            l_s,
            r_s,
            r_e,
            v_bus,
            f_bw,
            r_open,
            t_cog,
            cog_order,
            backlash,
            k_f,
            c_short,
            travel,
            travel_dot,
            f_cmd,
            r_set,
            motoring,
            i_a,
            i_b,
            e_consumed,
            e_regen,
            e_copper,
            e_mech,
            f_act,
            i_c,
            t_e,
            p_elec,
            p_regen,
            p_copper,
            p_mech,
            emf_a,
            emf_b,
            emf_c,
            v_a,
            v_b,
            v_c,
            e_magnetic,
            e_cogging,
            e_balance,
            theta,
            gap,
            engaged,
            play_side,
            r_hold,
            lever_seg,
            travel_dot_seg,
            t_seg,
            t_comm,
            sector,
        }
    }

    fn initialize(&mut self, v: &mut Values) -> Result<(), ModelError> {
        // The rotor starts centred in the play on the lever's initial position.
        v[self.play_side] = 0;
        v[self.r_hold] = v[self.travel];
        v[self.lever_seg] = v[self.travel];
        v[self.travel_dot_seg] = v[self.travel_dot];
        v[self.t_seg] = f64::MIN; // no segment yet: taken just after the first communication point
        let pp = v[self.p] as f64;
        let a = pp * v[self.lambda] / v[self.r_e];
        v[self.k_f] = 2.0 * a;
        v[self.c_short] = 20.0 / 9.0 * a * a / v[self.r_s];
        let theta_e = pp * v[self.travel] / v[self.r_e];
        v[self.sector] = sector_of(theta_e, 0);
        Ok(())
    }

    fn derivatives(&self, t: f64, x: &[f64], v: &Values, dx: &mut [f64]) {
        let pt = self.point(t, x, v);
        dx[self.i_a.index] = pt.di[0];
        dx[self.i_b.index] = pt.di[1];
        dx[self.e_consumed.index] = pt.p_elec;
        dx[self.e_regen.index] = pt.p_regen;
        dx[self.e_copper.index] = pt.p_copper;
        dx[self.e_mech.index] = pt.p_mech;
    }

    fn outputs(&self, t: f64, x: &[f64], v: &mut Values) {
        // Not while a condition holds whose indicator is `jumped`: it must
        // fall below 0 after the last time the condition did not hold.
        if !self.pending(t, v) {
            v[self.t_comm] = t;
        }
        let b2 = self.half_play(v);
        if b2 > 0.0 && v[self.motoring] {
            // Keep the play's state on the rotor's motoring position, so that
            // braking starts from it when `motoring` turns false here.
            let side = self.motoring_side(v);
            v[self.play_side] = side;
            v[self.r_hold] = v[self.travel] - side as f64 * b2;
            v[self.t_seg] = f64::MIN;
        }
        let pt = self.point(t, x, v);
        v[self.f_act] = pt.f_act;
        v[self.i_c] = pt.i[2];
        v[self.t_e] = pt.t_e;
        v[self.p_elec] = pt.p_elec;
        v[self.p_regen] = pt.p_regen;
        v[self.p_copper] = pt.p_copper;
        v[self.p_mech] = pt.p_mech;
        v[self.emf_a] = pt.emf[0];
        v[self.emf_b] = pt.emf[1];
        v[self.emf_c] = pt.emf[2];
        v[self.v_a] = pt.v[0];
        v[self.v_b] = pt.v[1];
        v[self.v_c] = pt.v[2];
        let w_mag = 0.5 * v[self.l_s] * (pt.i[0] * pt.i[0] + pt.i[1] * pt.i[1] + pt.i[2] * pt.i[2]);
        let n_cog = v[self.cog_order] as f64;
        let w_cog =
            if v[self.t_cog] == 0.0 { 0.0 } else { v[self.t_cog] / n_cog * (1.0 - (n_cog * pt.kin.theta).cos()) };
        v[self.e_magnetic] = w_mag;
        v[self.e_cogging] = w_cog;
        v[self.e_balance] = x[self.e_mech.index] + x[self.e_consumed.index]
            - x[self.e_copper.index]
            - x[self.e_regen.index]
            - w_mag
            - w_cog;
        v[self.theta] = pt.kin.theta;
        v[self.gap] = pt.kin.gap;
        v[self.engaged] = pt.kin.contact;
    }

    fn event_indicators(&self, t: f64, _x: &[f64], v: &Values, z: &mut [f64]) {
        z.iter_mut().for_each(|z| *z = 1.0);
        if v[self.motoring] {
            // The drive's commutation is latched per sector (README,
            // "Commutation sectors"): the integrator stops where the angle
            // leaves it, so that no step integrates across the switch.
            let theta_e = v[self.p] as f64 * self.kinematics(t, v).theta;
            let k = v[self.sector];
            let (lo, hi) = (sector_lower(k), sector_lower(k + 1));
            if lo <= theta_e && theta_e < hi {
                z[Z_SECTOR_LO] = theta_e - lo;
                z[Z_SECTOR_HI] = hi - theta_e;
            } else {
                z[Z_SECTOR_LO] = self.jumped(t, v);
            }
        }
        let b2 = self.half_play(v);
        if b2 == 0.0 {
            return;
        }
        if v[self.motoring] {
            z[Z_CMD_SIGN] = v[self.f_cmd];
            return;
        }
        let side = v[self.play_side];
        if side != 0 {
            let push = side as f64 * v[self.travel_dot];
            z[Z_RELEASE] = if push > 0.0 { push } else { self.jumped(t, v) };
            return;
        }
        // Inside: a wall is reached when the gap passes it (by a hair, so that
        // a lever released at a wall, gap = +-b/2 exactly, starts positive).
        let g = self.lever(t, v) - v[self.r_hold];
        let margin = b2 * (1.0 + 1e-9);
        z[Z_WALL_POS] = margin - g;
        z[Z_WALL_NEG] = margin + g;
        if v[self.t_seg] < v[self.t_comm] {
            z[Z_SEGMENT] = self.jumped(t, v);
        }
    }

    fn exact_step(&self, t0: f64, t_end: f64, x: &mut [f64], v: &Values, lines: &InputLines) -> ExactStep {
        self.electrical_step(t0, t_end, x, v, lines)
    }

    fn on_event(&self, t: f64, x: &mut [f64], v: &mut Values) -> Result<(), ModelError> {
        self.on_play_event(t, x, v);
        let theta_e = v[self.p] as f64 * self.kinematics(t, v).theta;
        v[self.sector] = sector_of(theta_e, v[self.sector]);
        Ok(())
    }
}

impl Bldc {
    /// The lever play's switches (README, "Lever play").
    fn on_play_event(&self, t: f64, _x: &mut [f64], v: &mut Values) {
        let b2 = self.half_play(v);
        if b2 == 0.0 || v[self.motoring] {
            return;
        }
        let xd = v[self.travel_dot];
        let side = v[self.play_side];
        if side != 0 {
            if side as f64 * xd <= 0.0 {
                // Release: the rotor stays where the lever left it.
                let x = v[self.travel];
                v[self.r_hold] = x - side as f64 * b2;
                self.start_segment(t, x, v);
                v[self.play_side] = 0;
            }
            return;
        }
        let lever = self.lever(t, v);
        if v[self.t_seg] < v[self.t_comm] {
            self.start_segment(t, lever, v);
        }
        let g = lever - v[self.r_hold];
        if g >= b2 {
            if xd > 0.0 {
                v[self.play_side] = 1;
            } else {
                // Past the wall but moving back (a jump of the input at the
                // communication point): the rotor was pushed to the wall.
                v[self.r_hold] = lever - b2;
            }
        } else if g <= -b2 {
            if xd < 0.0 {
                v[self.play_side] = -1;
            } else {
                v[self.r_hold] = lever + b2;
            }
        }
    }
}

impl Bldc {
    /// The electrical step in closed form (README, "The electrical step"):
    /// without the lever play and the cogging torque, with f_cmd held, and,
    /// braking or open, r_set held. Declined where the drive could saturate.
    fn electrical_step(&self, t0: f64, t_end: f64, x: &mut [f64], v: &Values, lines: &InputLines) -> ExactStep {
        let motoring = v[self.motoring];
        if v[self.backlash] != 0.0
            || v[self.t_cog] != 0.0
            || lines.slope(self.f_cmd) != 0.0
            || (!motoring && lines.slope(self.r_set) != 0.0)
        {
            return ExactStep::Declined;
        }
        let pp = v[self.p] as f64;
        let (lam, l, r, re) = (v[self.lambda], v[self.l_s], v[self.r_s], v[self.r_e]);
        let r_set = v[self.r_set];
        let braking = !motoring && r_set < v[self.r_open];
        // The electrical angle as `point` computes it at t.
        let theta_e = |t: f64| pp * (lines.at(self.travel, t) / re);
        let rate = pp * lines.slope(self.travel) / re;
        let th0 = theta_e(t0);

        // Where this part ends: at the sector event (motoring), else t_end.
        let (mut t1, mut event) = (t_end, false);
        if motoring {
            let k = v[self.sector];
            let (lo, hi) = (sector_lower(k), sector_lower(k + 1));
            let outside = |t: f64| {
                let th = theta_e(t);
                !(lo <= th && th < hi)
            };
            // Z_SECTOR_LO is `jumped` while outside: it crosses at tj.
            let tc = v[self.t_comm];
            let tj = tc + 1e-12 * tc.abs().max(1.0);
            if outside(t0) {
                if tj > t0 && tj <= t_end {
                    (t1, event) = (tj, true);
                }
            } else if outside(t_end) {
                // The first time outside: from the line's crossing, then to
                // the neighbouring floats.
                let bound = if theta_e(t_end) >= hi { hi } else { lo };
                let (mut a, mut b) = (t0, t_end);
                let guess = t0 + (bound - th0) / rate;
                let d = 4.0 * f64::EPSILON * t_end.abs().max(1.0);
                for m in [guess, guess - d, guess + d] {
                    if m > a && m < b {
                        if outside(m) {
                            b = m;
                        } else {
                            a = m;
                        }
                    }
                }
                loop {
                    let m = 0.5 * (a + b);
                    if m <= a || m >= b {
                        break;
                    }
                    if outside(m) {
                        b = m;
                    } else {
                        a = m;
                    }
                }
                let te = b.max(tj);
                if te <= t_end {
                    (t1, event) = (te, true);
                }
            }
        }

        // The rates: i_k' = -gamma i_k + g_k.
        let w_c = 2.0 * PI * v[self.f_bw];
        let r_brake = r_set.max(0.0);
        let gamma = if braking { (r_brake + r) / l } else { r / l + w_c };
        let i_ref_amp = if motoring { v[self.f_cmd] / v[self.k_f] } else { 0.0 };
        let com = sector_commutation(v[self.sector]);
        let i_ref = [i_ref_amp * com[0], i_ref_amp * com[1], i_ref_amp * com[2]];
        let lim = 0.5 * v[self.v_bus];
        let kemf = lam * pp / re;

        let mut i = [x[self.i_a.index], x[self.i_b.index], -x[self.i_a.index] - x[self.i_b.index]];
        let (mut e_copper, mut e_regen, mut e_consumed, mut e_mech) = (0.0, 0.0, 0.0, 0.0);
        // Pieces: where the angle crosses a sector bound inside [t0, t1],
        // the back-EMF shapes change their slopes.
        let (k0, k1) = (sector_of(th0, v[self.sector]), sector_of(theta_e(t1), v[self.sector]));
        let mut ta = t0;
        let mut k = k0;
        loop {
            let tb = if k == k1 {
                t1
            } else {
                let bound = if k1 > k { sector_lower(k + 1) } else { sector_lower(k) };
                (t0 + (bound - th0) / rate).clamp(ta, t1)
            };
            let h = tb - ta;
            if h > 0.0 {
                let (wa, sw) = (lines.at(self.travel_dot, ta), lines.slope(self.travel_dot));
                let (phi_a, phi_b) = (shapes(theta_e(ta)), shapes(theta_e(tb)));
                // e_k(tau) = kemf w(tau) phi_k(tau), phi_k affine on the piece.
                let mut e = [[0.0; 3]; 3];
                for j in 0..3 {
                    let dphi = (phi_b[j] - phi_a[j]) / h;
                    e[j] = [kemf * wa * phi_a[j], kemf * (wa * dphi + sw * phi_a[j]), kemf * sw * dphi];
                }
                let mean = |n: usize| (e[0][n] + e[1][n] + e[2][n]) / 3.0;
                let e_mean = [mean(0), mean(1), mean(2)];
                let g: [[f64; 3]; 3] = if braking {
                    std::array::from_fn(|j| std::array::from_fn(|n| -(e[j][n] - e_mean[n]) / l))
                } else {
                    // The current loop cancels the back-EMF: unsaturated,
                    // i' = gamma (i_ref - i). The drive's voltage
                    // r i_ref + (e - mean e) - l w_c c e^(-gamma tau) must
                    // stay within the bus for every phase.
                    let w_max = wa.abs().max((wa + sw * h).abs());
                    for j in 0..3 {
                        let c = i[j] - i_ref[j];
                        if (r * i_ref[j]).abs() + 2.0 * kemf * w_max + l * w_c * c.abs() > lim {
                            return ExactStep::Declined;
                        }
                    }
                    std::array::from_fn(|j| [gamma * i_ref[j], 0.0, 0.0])
                };
                let piece = electrical::Piece::new(gamma, h);
                let (mut sum_i2, mut sum_ei, mut sum_ref_i) = (0.0, 0.0, 0.0);
                for j in 0..3 {
                    let ph = piece.phase(i[j], &g[j], &e[j]);
                    i[j] = ph.i_end;
                    sum_i2 += ph.int_i2;
                    sum_ei += ph.int_ei;
                    sum_ref_i += i_ref[j] * ph.int_i;
                }
                e_copper += r * sum_i2;
                if braking {
                    e_regen += r_brake * sum_i2;
                } else {
                    // p_elec = sum v_k i_k with v_k = (r + l w_c) i_ref,k
                    // - l w_c i_k + (e_k - mean e)
                    e_consumed += (r + l * w_c) * sum_ref_i - l * w_c * sum_i2 + sum_ei;
                }
                // p_mech = -f_act travel_dot = -t_e omega = -sum e_k i_k
                e_mech -= sum_ei;
            }
            if k == k1 {
                break;
            }
            ta = tb;
            k += if k1 > k { 1 } else { -1 };
        }
        x[self.i_a.index] = i[0];
        x[self.i_b.index] = i[1];
        x[self.e_copper.index] += e_copper;
        x[self.e_regen.index] += e_regen;
        x[self.e_consumed.index] += e_consumed;
        x[self.e_mech.index] += e_mech;
        if event {
            ExactStep::Event { t: t1, indicator: Z_SECTOR_LO }
        } else {
            ExactStep::Reached
        }
    }
}

/// The unit's model under the name every unit crate gives it: what the
/// harness's in-process reference composes (harness/reference/build.rs).
pub type UnitModel = Bldc;

#[cfg(feature = "fmi-export")]
fmu_builder::export_fmu!(Bldc);
