//! power_electronics: the electrode node of a piezoelectric transducer (its
//! capacitance c_p, driven by the transducer's source current i_p) and the
//! circuit behind it: a resistor, a standard full-wave bridge (SEH), the
//! LTC3588 storage circuit of Lafarge et al. 2018 §4.2, or a parallel SSHI.
//!
//! Switching (diode conduction, UVLO, regulation, PGOOD, SSHI inversion, the
//! consumer's duty cycle) happens at located events inside `fmi2DoStep`, on
//! discrete locals; the ideal diodes are constraints, not stiff resistors.

use fmu_builder::{
    BondDomain, Bool, Declarations, Enum, Enumeration, Int, LedgerRole, Method, Model, ModelError, ModelInfo, Real,
    Search, Signature, State, Values, Var,
};

/// The `topology` enumeration.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Topology {
    Resistive,
    Seh,
    Ltc3588,
    Sshi,
}

impl Enumeration for Topology {
    const ITEMS: &'static [(Topology, &'static str, &'static str)] = &[
        (Topology::Resistive, "resistive", "Resistor r_load across the electrodes"),
        (Topology::Seh, "seh", "Standard energy harvesting: full-wave diode bridge onto c_rect with r_load across it"),
        (Topology::Ltc3588, "ltc3588", "LTC3588-style: bridge onto c_rect, UVLO, averaged hysteretic buck to v_out_set on c_store, PGOOD, duty-cycled consumer"),
        (Topology::Sshi, "sshi", "Parallel SSHI: the SEH bridge plus a voltage inversion v_p -> -gamma_sshi v_p at each zero crossing of i_p"),
    ];
}

/// The LTC3588's selectable output voltages [V].
const V_OUT_CHOICES: [f64; 4] = [1.8, 2.5, 3.3, 3.6];
/// PGOOD rises at this fraction of v_out_set and falls below PGOOD_FALL.
const PGOOD_RISE: f64 = 0.92;
const PGOOD_FALL: f64 = 0.90;
/// Below this input voltage the quiescent current fades out linearly [V]
/// (keeps c_rect from being driven negative by a constant current).
const V_QUIESCENT: f64 = 0.5;
/// Offset of the bridge's turn-on indicators [V].
const V_EPS: f64 = 1e-12;

/// Event indicators.
const Z_BRIDGE_POS: usize = 0;
const Z_BRIDGE_NEG: usize = 1;
const Z_UVLO: usize = 2;
const Z_REGULATION: usize = 3;
const Z_PGOOD: usize = 4;
const Z_SSHI: usize = 5;
const N_Z: usize = 6;

#[derive(Clone)]
pub struct PowerElectronics {
    // parameters
    c_p: Real,
    topology: Enum,
    r_load: Real,
    c_rect: Real,
    c_store: Real,
    uvlo_rise: Real,
    uvlo_fall: Real,
    v_out_set: Real,
    eta_buck: Real,
    i_quiescent: Real,
    i_buck_max: Real,
    v_shunt: Real,
    r_shunt: Real,
    v_f: Real,
    r_leak: Real,
    load_power: Real,
    load_on_time: Real,
    load_period: Real,
    gamma_sshi: Real,
    // input
    i_p: Real,
    // states
    v_p: State,
    v_c_rect: State,
    v_store: State,
    e_harvested: State,
    e_load: State,
    e_dissipated: State,
    // outputs
    v_rect: Real,
    v_out: Real,
    pgood: Bool,
    p_harvest: Real,
    e_stored: Real,
    // locals
    i_bridge: Real,
    p_load: Real,
    e_balance: Real,
    bridge: Int,
    buck_on: Bool,
    regulating: Bool,
    load_on: Bool,
    ip_sign: Int,
    inversions: Int,
    t_comm: Real,
}

/// Currents and powers at one (t, x), computed once for derivatives, outputs
/// and indicators.
#[derive(Debug, Clone, Copy, Default)]
struct Flows {
    /// dv/dt of the three capacitors.
    dv_p: f64,
    dv_rect: f64,
    dv_store: f64,
    /// Bridge current into c_rect (>= 0 while conducting).
    i_d: f64,
    /// Buck output current into c_store, its demand in regulation.
    i_out: f64,
    i_demand: f64,
    p_harvest: f64,
    p_load: f64,
    p_dissipated: f64,
}

impl PowerElectronics {
    fn top(&self, v: &Values) -> Topology {
        v.item(self.topology)
    }
    fn has_bridge(&self, v: &Values) -> bool {
        self.top(v) != Topology::Resistive
    }
    fn g_leak(&self, v: &Values) -> f64 {
        if v[self.r_leak] > 0.0 {
            1.0 / v[self.r_leak]
        } else {
            0.0
        }
    }
    /// Threshold for the bridge to conduct: v_rect plus two diode drops.
    fn v_threshold(&self, x: &[f64], v: &Values) -> f64 {
        x[self.v_c_rect.index] + 2.0 * v[self.v_f]
    }
    fn consumer_power(&self, v: &Values) -> f64 {
        if v[self.load_on] && v[self.pgood] {
            v[self.load_power]
        } else {
            0.0
        }
    }
    /// Current drawn from c_rect by what sits behind it, with the buck current
    /// given: (i_dc, power to the useful load, power dissipated behind c_rect).
    fn dc_side(&self, x: &[f64], v: &Values, i_out: f64) -> (f64, f64, f64) {
        let vr = x[self.v_c_rect.index];
        match self.top(v) {
            Topology::Seh | Topology::Sshi => {
                let i = vr / v[self.r_load];
                (i, vr * i, 0.0)
            }
            Topology::Ltc3588 => {
                let i_q = v[self.i_quiescent] * (vr / V_QUIESCENT).clamp(0.0, 1.0);
                let p_out = x[self.v_store.index] * i_out;
                let p_in = p_out / v[self.eta_buck];
                let i_in = if p_in > 0.0 { p_in / vr.max(1e-9) } else { 0.0 };
                // The input's protective shunt: sinks what lifts v_rect above v_shunt.
                let i_shunt = (vr - v[self.v_shunt]).max(0.0) / v[self.r_shunt];
                (i_q + i_in + i_shunt, 0.0, vr * (i_q + i_shunt) + (p_in - p_out))
            }
            _ => (0.0, 0.0, 0.0),
        }
    }

    fn flows(&self, x: &[f64], v: &Values) -> Flows {
        let cp = v[self.c_p];
        let vp = x[self.v_p.index];
        let ip = v[self.i_p];
        let i_leak = vp * self.g_leak(v);
        let mut f = Flows { p_harvest: vp * ip, ..Default::default() };
        if !self.has_bridge(v) {
            let i_r = vp / v[self.r_load];
            f.dv_p = (ip - i_leak - i_r) / cp;
            f.p_load = vp * i_r;
            f.p_dissipated = vp * i_leak;
            return f;
        }
        // Buck (ltc3588 only): output current into c_store.
        let vs = x[self.v_store.index];
        let p_cons = if self.top(v) == Topology::Ltc3588 { self.consumer_power(v) } else { 0.0 };
        let i_cons = if p_cons > 0.0 { p_cons / vs.max(1e-9) } else { 0.0 };
        f.i_demand = i_cons;
        f.i_out = if self.top(v) == Topology::Ltc3588 && v[self.buck_on] {
            if v[self.regulating] {
                i_cons.min(v[self.i_buck_max])
            } else {
                v[self.i_buck_max]
            }
        } else {
            0.0
        };
        f.dv_store = if self.top(v) == Topology::Ltc3588 { (f.i_out - i_cons) / v[self.c_store] } else { 0.0 };
        let (i_dc, p_dc_load, p_dc_diss) = self.dc_side(x, v, f.i_out);
        let cr = v[self.c_rect];
        let s = v[self.bridge] as f64;
        if s != 0.0 {
            // Conducting: v_p = s (v_rect + 2 v_f), so both capacitors move together.
            f.i_d = (cr * s * (ip - i_leak) + cp * i_dc) / (cp + cr);
            f.dv_rect = (f.i_d - i_dc) / cr;
            f.dv_p = s * f.dv_rect;
        } else {
            f.dv_p = (ip - i_leak) / cp;
            f.dv_rect = -i_dc / cr;
        }
        f.p_load = p_dc_load + p_cons;
        f.p_dissipated = vp * i_leak + 2.0 * v[self.v_f] * f.i_d.max(0.0) * s.abs() + p_dc_diss;
        f
    }

    fn stored(&self, x: &[f64], v: &Values) -> f64 {
        let mut e = 0.5 * v[self.c_p] * x[self.v_p.index].powi(2);
        if self.has_bridge(v) {
            e += 0.5 * v[self.c_rect] * x[self.v_c_rect.index].powi(2);
        }
        if self.top(v) == Topology::Ltc3588 {
            e += 0.5 * v[self.c_store] * x[self.v_store.index].powi(2);
        }
        e
    }

    /// The consumer's duty cycle: on during the last load_on_time of every
    /// load_period (Lafarge §4.2: harvest 66 s, then run 0.33 W for 2 s);
    /// always on when load_on_time = load_period.
    fn window(&self, t: f64, v: &Values) -> bool {
        let p = v[self.load_period];
        let phase = t - p * (t / p).floor();
        phase >= p - v[self.load_on_time]
    }

    /// Re-evaluates every switch from the present (t, x, inputs); called at
    /// each event, whichever indicator fired, so coincident events are consistent.
    fn switch(&self, t: f64, x: &mut [f64], v: &mut Values) {
        let top = self.top(v);
        if top == Topology::Resistive {
            return;
        }
        // SSHI: invert at a zero crossing of the source current (a displacement extremum).
        if top == Topology::Sshi {
            let sign = if v[self.i_p] > 0.0 {
                1
            } else if v[self.i_p] < 0.0 {
                -1
            } else {
                0
            };
            if sign != 0 && sign != v[self.ip_sign] {
                if v[self.ip_sign] != 0 {
                    let vp = x[self.v_p.index];
                    let g = v[self.gamma_sshi];
                    x[self.e_dissipated.index] += 0.5 * v[self.c_p] * vp * vp * (1.0 - g * g);
                    x[self.v_p.index] = -g * vp;
                    v[self.bridge] = 0;
                    v[self.inversions] += 1;
                }
                v[self.ip_sign] = sign;
            }
        }
        if top == Topology::Ltc3588 {
            let vr = x[self.v_c_rect.index];
            let on = if v[self.buck_on] { vr > v[self.uvlo_fall] } else { vr >= v[self.uvlo_rise] };
            v[self.buck_on] = on;
            let vs = x[self.v_store.index];
            let vset = v[self.v_out_set];
            let pg = on && if v[self.pgood] { vs > PGOOD_FALL * vset } else { vs >= PGOOD_RISE * vset };
            v[self.pgood] = pg;
            v[self.load_on] = self.window(t + 1e-9 * v[self.load_period], v);
            if !on {
                v[self.regulating] = false;
            } else if v[self.regulating] {
                let f = self.flows(x, v);
                if f.i_demand > v[self.i_buck_max] {
                    v[self.regulating] = false;
                }
            } else if vs >= vset {
                v[self.regulating] = true;
            }
        }
        // The bridge: leave conduction when its current stops, enter it when
        // the electrode reaches v_rect + 2 v_f with current to give.
        let s = v[self.bridge];
        if s != 0 {
            if self.flows(x, v).i_d <= 0.0 {
                v[self.bridge] = 0;
            }
        } else {
            let vth = self.v_threshold(x, v);
            let vp = x[self.v_p.index];
            for cand in [1, -1] {
                if cand as f64 * vp >= vth {
                    v[self.bridge] = cand;
                    if self.flows(x, v).i_d > 0.0 {
                        self.merge(x, v, cand as f64);
                        break;
                    }
                    v[self.bridge] = 0;
                }
            }
        }
    }

    /// The value of an indicator whose condition already holds: positive at
    /// the last communication point, negative just after it. An input jump
    /// there (a held i_p changing sign) makes the integrator re-evaluate the
    /// signs with the new input, so the condition must still produce a
    /// crossing; located a hair after the communication point.
    ///
    /// `t_comm` is the last time the outputs were computed while no such
    /// condition held (`outputs`, [`Self::pending`]). In Model Exchange and
    /// in the in-process composite the outputs are computed at every
    /// evaluation, at the same (t, x) as the indicators: were `t_comm` taken
    /// there too, the indicator would be +1e-12 instead of negative once the
    /// bridge current reaches 0, and the bridge would never leave conduction.
    fn jumped(&self, t: f64, v: &Values) -> f64 {
        let tc = v[self.t_comm];
        tc + 1e-12 * tc.abs().max(1.0) - t
    }

    /// True when a switching condition already holds at (x, inputs): the
    /// bridge conducts with no current to give, or (sshi) the source current
    /// has left the sign of the last inversion. Its indicator is then
    /// [`Self::jumped`].
    fn pending(&self, x: &[f64], v: &Values) -> bool {
        let top = self.top(v);
        let bridge = top != Topology::Resistive && v[self.bridge] != 0 && self.flows(x, v).i_d <= 0.0;
        let (ip, sign) = (v[self.i_p], v[self.ip_sign] as f64);
        let sshi = top == Topology::Sshi && ip * sign <= 0.0 && !(ip == 0.0 && sign == 0.0);
        bridge || sshi
    }

    /// Connects c_p to c_rect through the bridge conserving charge: the event
    /// is located a hair past the threshold, and the few microvolts of
    /// mismatch are shared out; the energy this costs is booked as dissipated.
    fn merge(&self, x: &mut [f64], v: &Values, s: f64) {
        let (cp, cr, vf2) = (v[self.c_p], v[self.c_rect], 2.0 * v[self.v_f]);
        let e_before = self.stored(x, v);
        let q = cp * (s * x[self.v_p.index] - vf2) + cr * x[self.v_c_rect.index];
        let vr = q / (cp + cr);
        x[self.v_c_rect.index] = vr;
        x[self.v_p.index] = s * (vr + vf2);
        x[self.e_dissipated.index] += e_before - self.stored(x, v);
    }
}

impl Model for PowerElectronics {
    fn info() -> ModelInfo {
        ModelInfo {
            name: "power_electronics",
            description:
                "Electrode node (c_p) and harvesting circuit: resistor, SEH bridge, LTC3588 storage circuit, SSHI",
            version: env!("CARGO_PKG_VERSION"),
            documentation: include_str!("../README.md"),
            method: Method::TrBdf2,
            rel_tol: 1e-7,
            abs_tol: 1e-14,
            stop_time: 1.0,
            step_size: 1e-4,
            max_output_derivative_order: 0,
        }
    }

    fn declare(d: &mut Declarations) -> Self {
        d.enumeration_of::<Topology>("Topology", "Circuit behind the electrodes");
        let i_p = d.add(Var::input("i_p", "A", 0.0, "Source current of the transducer into the electrode node"));
        let c_p = d.add(Var::parameter("c_p", "F", 20e-9, "Electrode capacitance: set it from the transducer's calculatedParameter c_p (default: the Lafarge beam, series layers, about 20 nF)").positive());
        let topology =
            d.add(Var::enum_parameter("topology", "Topology", "resistive", "resistive | seh | ltc3588 | sshi"));
        let r_load = d.add(
            Var::parameter(
                "r_load",
                "Ohm",
                122e3,
                "resistive: load across the electrodes; seh, sshi: DC load across c_rect (Lafarge's optimum 122 kOhm)",
            )
            .positive(),
        );
        let c_rect = d.add(
            Var::parameter(
                "c_rect",
                "F",
                10e-6,
                "seh, sshi: storage capacitor after the bridge; ltc3588: input capacitor (V_IN)",
            )
            .positive(),
        );
        let c_store = d.add(Var::parameter("c_store", "F", 100e-6, "ltc3588: output (storage) capacitor").positive());
        let uvlo_rise = d.add(
            Var::parameter("uvlo_rise", "V", 5.05, "ltc3588: the buck turns on when v_rect rises to this").positive(),
        );
        let uvlo_fall = d.add(
            Var::parameter(
                "uvlo_fall",
                "V",
                4.04,
                "ltc3588: the buck turns off when v_rect falls to this (below uvlo_rise)",
            )
            .positive(),
        );
        let v_out_set = d.add(
            Var::parameter("v_out_set", "V", 3.3, "ltc3588: regulated output, one of 1.8, 2.5, 3.3, 3.6 V").positive(),
        );
        let eta_buck = d.add(
            Var::parameter("eta_buck", "1", 0.85, "ltc3588: buck efficiency, output over input power")
                .positive()
                .max(1.0),
        );
        let i_quiescent =
            d.add(Var::parameter("i_quiescent", "A", 450e-9, "ltc3588: quiescent current drawn from c_rect").min(0.0));
        let i_buck_max =
            d.add(Var::parameter("i_buck_max", "A", 0.1, "ltc3588: largest average buck output current").positive());
        let v_shunt = d.add(
            Var::parameter(
                "v_shunt",
                "V",
                20.0,
                "ltc3588: the input's protective shunt starts to conduct at this v_rect",
            )
            .positive(),
        );
        let r_shunt = d.add(
            Var::parameter(
                "r_shunt",
                "Ohm",
                20.0,
                "ltc3588: incremental resistance of the input shunt above v_shunt (25 mA at v_shunt + 0.5 V)",
            )
            .positive(),
        );
        let v_f = d.add(
            Var::parameter("v_f", "V", 0.0, "Forward drop of each bridge diode, 0 = ideal (effect diode_drop)")
                .min(0.0)
                .effect("diode_drop", Search::log(0.01, 2.0)),
        );
        let r_leak = d.add(
            Var::parameter(
                "r_leak",
                "Ohm",
                0.0,
                "Leakage resistance across the electrodes, 0 = none (effect leakage_resistance)",
            )
            .min(0.0)
            .effect("leakage_resistance", Search::log(1e3, 1e9)),
        );
        d.signature("diode_drop", &[Signature::Threshold]);
        d.signature("leakage_resistance", &[Signature::AmplitudeLoss]);
        let load_power = d.add(
            Var::parameter(
                "load_power",
                "W",
                0.33,
                "ltc3588: consumer power from v_out while on and PGOOD (Lafarge: 0.33 W)",
            )
            .display("mW")
            .min(0.0),
        );
        let load_on_time = d.add(
            Var::parameter("load_on_time", "s", 2.0, "ltc3588: consumer on-time per period, at most load_period (= load_period: always enabled; Lafarge: 2 s)").min(0.0),
        );
        let load_period = d.add(
            Var::parameter("load_period", "s", 68.0, "ltc3588: consumer period (Lafarge: 66 s charging + 2 s on)")
                .positive(),
        );
        let gamma_sshi = d.add(
            Var::parameter("gamma_sshi", "1", 0.7, "sshi: inversion factor, v_p -> -gamma v_p (0..1)")
                .min(0.0)
                .max(1.0),
        );
        let v_p = d.state(Var::output("v_p", "V", "Electrode voltage, the voltage of c_p").nominal(10.0));
        // Its side of the electrode bond (docs/interfaces.md, "Bonds and connections").
        d.bond(
            "electrode",
            BondDomain::Electrical,
            "Electrode node: its voltage, the transducer's source current",
            &[("voltage", v_p.var.into()), ("current", i_p.into())],
        );
        let v_c_rect = d.state(Var::local("v_c_rect", "V", "Voltage of c_rect").nominal(10.0));
        let v_store = d.state(Var::local("v_c_store", "V", "Voltage of c_store").nominal(10.0));
        let e_harvested = d.quadrature(
            Var::output("e_harvested", "J", "Energy delivered by the source current, integral of v_p i_p")
                .display("mJ")
                .ledger(LedgerRole::Injected)
                .nominal(0.01),
        );
        let e_load = d.quadrature(
            Var::output("e_load", "J", "Energy into the useful load (r_load or the consumer)")
                .display("mJ")
                .ledger(LedgerRole::Dissipated)
                .nominal(0.01),
        );
        let e_dissipated = d.quadrature(
            Var::output(
                "e_dissipated",
                "J",
                "Energy lost: diodes, leakage, buck, quiescent current, input shunt, SSHI inversions",
            )
            .display("mJ")
            .ledger(LedgerRole::Dissipated)
            .nominal(0.0001),
        );
        let v_rect = d.add(Var::output("v_rect", "V", "Rectified voltage (c_rect); resistive: v_p"));
        let v_out = d.add(Var::output("v_out", "V", "Output voltage: resistive v_p, seh/sshi v_rect, ltc3588 c_store"));
        let pgood = d.add(Var::bool_output("pgood", "ltc3588: output in regulation (PGOOD); false otherwise"));
        let p_harvest = d.add(
            Var::output("p_harvest", "W", "Power delivered by the source current, v_p i_p")
                .display("mW")
                .depends_on(&[i_p.into()]),
        );
        let e_stored = d.add(
            Var::output("e_stored", "J", "Energy in the capacitors (c_p, c_rect, c_store)")
                .min(0.0)
                .display("mJ")
                .ledger(LedgerRole::Stored),
        );
        let i_bridge = d.add(Var::local("i_bridge", "A", "Bridge current into c_rect"));
        let p_load = d.add(Var::local("p_load", "W", "Power into the useful load").display("mW"));
        let e_balance = d.add(
            Var::local("e_balance", "J", "e_harvested - e_stored - e_load - e_dissipated (0 up to the integrator)")
                .display("mJ"),
        );
        let bridge = d.add(Var::int_local("bridge", 0, "Bridge state: 0 off, 1 conducting on v_p > 0, -1 on v_p < 0"));
        let buck_on = d.add(Var::bool_local("buck_on", false, "ltc3588: out of UVLO"));
        let regulating = d.add(Var::bool_local("regulating", false, "ltc3588: v_out held at v_out_set"));
        let load_on = d.add(Var::bool_local("load_on", false, "ltc3588: consumer's duty window"));
        let ip_sign = d.add(Var::int_local("ip_sign", 0, "sshi: sign of i_p at the last inversion"));
        let inversions = d.add(Var::int_local("inversions", 0, "sshi: inversions so far"));
        let t_comm = d.add(
            Var::local(
                "t_comm",
                "s",
                "Time the outputs were last computed with no switching condition already holding (the last communication point in Co-Simulation; for switching caused by an input jump there)",
            )
            .discrete(),
        );
        let s = PowerElectronics {
            c_p,
            topology,
            r_load,
            c_rect,
            c_store,
            uvlo_rise,
            uvlo_fall,
            v_out_set,
            eta_buck,
            i_quiescent,
            i_buck_max,
            v_shunt,
            r_shunt,
            v_f,
            r_leak,
            load_power,
            load_on_time,
            load_period,
            gamma_sshi,
            v_p,
            v_c_rect,
            v_store,
            e_harvested,
            e_load,
            e_dissipated,
            v_rect,
            v_out,
            pgood,
            p_harvest,
            e_stored,
            i_bridge,
            p_load,
            e_balance,
            bridge,
            buck_on,
            regulating,
            load_on,
            ip_sign,
            inversions,
            t_comm,
            i_p,
        };
        d.event_indicators(N_Z);
        s
    }

    fn initialize(&mut self, v: &mut Values) -> Result<(), ModelError> {
        if self.top(v) == Topology::Ltc3588 {
            let vset = v[self.v_out_set];
            if !V_OUT_CHOICES.iter().any(|c| (c - vset).abs() < 1e-9) {
                return Err(ModelError::Rejected(format!(
                    "v_out_set = {vset} V is not an LTC3588 output: choose 1.8, 2.5, 3.3 or 3.6 V"
                )));
            }
            if v[self.uvlo_fall] >= v[self.uvlo_rise] {
                return Err(ModelError::Rejected(format!(
                    "uvlo_fall = {} V must be below uvlo_rise = {} V (UVLO hysteresis)",
                    v[self.uvlo_fall], v[self.uvlo_rise]
                )));
            }
            if v[self.uvlo_fall] <= vset {
                return Err(ModelError::Rejected(format!(
                    "uvlo_fall = {} V must be above v_out_set = {vset} V (a buck steps down)",
                    v[self.uvlo_fall]
                )));
            }
            if v[self.v_shunt] <= v[self.uvlo_rise] {
                return Err(ModelError::Rejected(format!(
                    "v_shunt = {} V must be above uvlo_rise = {} V (the shunt would hold the input in UVLO)",
                    v[self.v_shunt], v[self.uvlo_rise]
                )));
            }
            if v[self.load_on_time] > v[self.load_period] {
                return Err(ModelError::Rejected(format!(
                    "load_on_time = {} s must not exceed load_period = {} s (equal: the consumer is always enabled)",
                    v[self.load_on_time], v[self.load_period]
                )));
            }
        }
        Ok(())
    }

    fn derivatives(&self, _t: f64, x: &[f64], v: &Values, dx: &mut [f64]) {
        let f = self.flows(x, v);
        dx[self.v_p.index] = f.dv_p;
        dx[self.v_c_rect.index] = f.dv_rect;
        dx[self.v_store.index] = f.dv_store;
        dx[self.e_harvested.index] = f.p_harvest;
        dx[self.e_load.index] = f.p_load;
        dx[self.e_dissipated.index] = f.p_dissipated;
    }

    fn outputs(&self, t: f64, x: &[f64], v: &mut Values) {
        // Not while a condition holds: its indicator must fall below 0
        // after the last time it did not (see `jumped`).
        if !self.pending(x, v) {
            v[self.t_comm] = t;
        }
        let f = self.flows(x, v);
        let vp = x[self.v_p.index];
        let (vr, vo) = match self.top(v) {
            Topology::Resistive => (vp, vp),
            Topology::Ltc3588 => (x[self.v_c_rect.index], x[self.v_store.index]),
            _ => (x[self.v_c_rect.index], x[self.v_c_rect.index]),
        };
        v[self.v_rect] = vr;
        v[self.v_out] = vo;
        v[self.p_harvest] = f.p_harvest;
        v[self.p_load] = f.p_load;
        v[self.i_bridge] = if v[self.bridge] != 0 { f.i_d } else { 0.0 };
        let stored = self.stored(x, v);
        v[self.e_stored] = stored;
        v[self.e_balance] = x[self.e_harvested.index] - stored - x[self.e_load.index] - x[self.e_dissipated.index];
    }

    fn event_indicators(&self, t: f64, x: &[f64], v: &Values, z: &mut [f64]) {
        z.iter_mut().for_each(|z| *z = 1.0);
        let top = self.top(v);
        if top == Topology::Resistive {
            return;
        }
        let vp = x[self.v_p.index];
        let vth = self.v_threshold(x, v);
        match v[self.bridge] {
            0 => {
                // Offset by a picovolt so that an indicator starting at 0
                // (v_p = v_rect = 0) has a sign and fires when v_p moves off.
                z[Z_BRIDGE_POS] = vp - vth - V_EPS;
                z[Z_BRIDGE_NEG] = -vp - vth - V_EPS;
            }
            s => {
                let i_d = self.flows(x, v).i_d;
                let zc = if i_d > 0.0 { i_d } else { self.jumped(t, v) };
                if s > 0 {
                    z[Z_BRIDGE_POS] = zc;
                } else {
                    z[Z_BRIDGE_NEG] = zc;
                }
            }
        }
        if top == Topology::Ltc3588 {
            let vr = x[self.v_c_rect.index];
            let vs = x[self.v_store.index];
            let vset = v[self.v_out_set];
            z[Z_UVLO] = if v[self.buck_on] { vr - v[self.uvlo_fall] } else { vr - v[self.uvlo_rise] };
            if v[self.buck_on] {
                z[Z_REGULATION] =
                    if v[self.regulating] { v[self.i_buck_max] - self.flows(x, v).i_demand } else { vs - vset };
                z[Z_PGOOD] = if v[self.pgood] { vs - PGOOD_FALL * vset } else { vs - PGOOD_RISE * vset };
            }
        }
        if top == Topology::Sshi {
            let (ip, sign) = (v[self.i_p], v[self.ip_sign] as f64);
            z[Z_SSHI] = if ip * sign > 0.0 {
                ip.abs()
            } else if ip == 0.0 && sign == 0.0 {
                1.0
            } else {
                self.jumped(t, v)
            };
        }
    }

    /// The resistor is a linear RC node with quadratic powers: the
    /// framework steps it exactly. The bridge topologies switch at events,
    /// and TR-BDF2 takes them.
    fn linear(&self, v: &Values) -> bool {
        !self.has_bridge(v)
    }

    /// The energies are cumulative, so a relative tolerance on them lets
    /// their per-step error grow with the total, and the ledger's accuracy is
    /// set by the step (TR-BDF2's h^3 error on v i). Behind the bridge that
    /// error piles up at the bridge's switching events, hence a cap; the
    /// resistor has no events, its smooth power's quadrature errors cancel
    /// from step to step, and the voltages' error control is enough (README,
    /// "Round 3: no step cap for the resistor").
    fn max_step(&self, v: &Values) -> f64 {
        if self.has_bridge(v) {
            2e-5
        } else {
            f64::INFINITY
        }
    }

    fn next_time_event(&self, t: f64, v: &Values) -> Option<f64> {
        if self.top(v) != Topology::Ltc3588 {
            return None;
        }
        let p = v[self.load_period];
        let on = v[self.load_on_time];
        if on <= 0.0 {
            return None;
        }
        let k = (t / p).floor();
        let margin = 1e-12 * p.max(t.abs());
        [k * p + p - on, (k + 1.0) * p, (k + 1.0) * p + p - on].into_iter().find(|&b| b > t + margin)
    }

    fn on_event(&self, t: f64, x: &mut [f64], v: &mut Values) -> Result<(), ModelError> {
        self.switch(t, x, v);
        Ok(())
    }
}

/// The unit's model under the name every unit crate gives it: what the
/// harness's in-process reference composes (harness/reference/build.rs).
pub type UnitModel = PowerElectronics;

#[cfg(feature = "fmi-export")]
fmu_builder::export_fmu!(PowerElectronics);
