//! Several units composed into one ODE, without the FMI boundary: the
//! monolithic reference that co-simulation is measured against (coupling
//! error, and the speed limit of a master).
//!
//! The state vector is the concatenation of the units' states. At every
//! evaluation the units' outputs are computed in an order in which each
//! unit's feedthrough inputs are already up to date (no algebraic loops);
//! then the inputs that come from a unit later in that order (the links of
//! a cycle through states: the beam's current into the circuit, the
//! circuit's voltage back) are copied, and those units' outputs computed
//! again, so that every unit's inputs, outputs and derivatives are those of
//! the one (t, x); then every unit's derivatives. Event indicators are
//! concatenated; an event is handed to the unit that owns the indicator.

use crate::declare::Kind;
use crate::instance::{InstanceError, Interface, UnitInstance, MAX_EVENTS_PER_STEP};
use crate::logger::Logger;
use crate::model::{Model, ModelError};
use crate::solver::{Advance, DormandPrince, Integrator, Method, OdeSystem, SolverError, Tolerances};
use model_description::BaseType;

/// The factor on every unit's tolerances in [`Composite::integrator`]. With
/// the nominal floor on the absolute tolerances, 0.3 keeps the reference's
/// error against a run 1000 times tighter at or below what the single
/// tolerance pair of the tightest unit (rel 1e-8, abs 1e-14 on every state)
/// gave before, on speed_bump and road_30kmh to 1 s (docs/performance.md,
/// "Round 3: the reference and the diagnosis"), with 1.6 to 2 times fewer
/// steps. (Measured while the inputs from later units still lagged a
/// stage behind; without that lag the reference's error at this factor is
/// 1e-6 of a signal's range or less on the bench scenarios.)
pub const TIGHTER: f64 = 0.3;

/// A unit behind a trait object, for composition.
pub trait Unit: Send {
    fn model_identifier(&self) -> &'static str;
    /// Value reference and type of a variable.
    fn variable(&self, name: &str) -> Option<(BaseType, u32)>;
    /// Sets a start value (parameters, inputs) before `initialize`.
    fn set_real(&mut self, vr: u32, v: f64) -> Result<(), InstanceError>;
    fn set_integer(&mut self, vr: u32, v: i32) -> Result<(), InstanceError>;
    fn set_boolean(&mut self, vr: u32, v: bool) -> Result<(), InstanceError>;
    fn set_string(&mut self, vr: u32, v: &str) -> Result<(), InstanceError>;
    /// Initialization: calculated parameters and initial states.
    fn initialize(&mut self, start: f64) -> Result<(), InstanceError>;
    fn method(&self) -> Method;
    fn tolerances(&self) -> Tolerances;
    fn n_states(&self) -> usize;
    fn n_events(&self) -> usize;
    fn states(&self) -> &[f64];
    /// Writes a connected input directly (no checks: the hot path).
    fn put_real(&mut self, vr: u32, v: f64);
    fn put_integer(&mut self, vr: u32, v: i32);
    fn put_boolean(&mut self, vr: u32, v: bool);
    fn real(&self, vr: u32) -> f64;
    fn integer(&self, vr: u32) -> i32;
    fn boolean(&self, vr: u32) -> bool;
    /// Outputs at (t, x) from the current inputs, into the unit's values.
    fn outputs(&mut self, t: f64, x: &[f64]);
    fn derivatives(&mut self, t: f64, x: &[f64], dx: &mut [f64]);
    fn event_indicators(&mut self, t: f64, x: &[f64], z: &mut [f64]);
    fn on_event(&mut self, t: f64, x: &mut [f64]) -> Result<(), ModelError>;
    fn next_time_event(&self, t: f64) -> Option<f64>;
    /// After a run: the final states back into the unit (for `real` of states).
    fn set_states(&mut self, t: f64, x: &[f64]);
    /// Which outputs depend directly on which inputs (value references).
    fn feedthrough(&self, output_vr: u32, input_vr: u32) -> bool;
    /// Why the unit's outputs have no meaning without communication steps,
    /// if they have none ([`Model::model_exchange_refusal`]): the composite
    /// then computes them at the communication points only.
    fn model_exchange_refusal(&self) -> Option<String>;
    /// The declared nominal of each state (FMI `nominal`), in state order.
    fn state_nominals(&self) -> Vec<f64>;
}

/// Why the composite could not advance: the integrator's error, chattering
/// events, or a unit's refusal of an event.
#[derive(Debug, thiserror::Error)]
pub enum CompositeError {
    #[error(transparent)]
    Solver(#[from] SolverError),
    #[error("more than {MAX_EVENTS_PER_STEP} events before t = {t_end} s: chattering at t = {t}")]
    Chattering { t_end: f64, t: f64 },
    /// A unit's `on_event` refused the event.
    #[error(transparent)]
    Event(#[from] ModelError),
}

/// A unit of type `M` for composition.
pub struct Composed<M: Model> {
    inst: UnitInstance<M>,
    /// The value reference of each state, in state order (looked up once:
    /// `outputs` writes the states into the values at every evaluation).
    state_vrs: Vec<usize>,
}

impl<M: Model> Default for Composed<M> {
    fn default() -> Self {
        Self::new()
    }
}

impl<M: Model> Composed<M> {
    pub fn new() -> Self {
        let definition = crate::runner::shared::<M>();
        let decls = &definition.decls;
        let state_vrs =
            decls.states.iter().map(|&(var_pos, _)| decls.variables[var_pos].value_reference as usize).collect();
        Composed {
            inst: UnitInstance::new(
                definition,
                Logger::new(None, std::ptr::null_mut(), M::info().name, false),
                Interface::CoSimulation,
            ),
            state_vrs,
        }
    }
}

impl<M: Model> Unit for Composed<M> {
    fn model_identifier(&self) -> &'static str {
        M::info().name
    }
    fn variable(&self, name: &str) -> Option<(BaseType, u32)> {
        let d = self.inst.definition.decls.by_name(name)?;
        let t = match d.kind {
            Kind::Real { .. } => BaseType::Real,
            Kind::Integer { .. } | Kind::Enumeration { .. } => BaseType::Integer,
            Kind::Boolean { .. } => BaseType::Boolean,
            Kind::String { .. } => BaseType::String,
        };
        Some((t, d.value_reference))
    }
    fn set_real(&mut self, vr: u32, v: f64) -> Result<(), InstanceError> {
        self.inst.set_reals(&[vr], &[v])
    }
    fn set_integer(&mut self, vr: u32, v: i32) -> Result<(), InstanceError> {
        self.inst.set_integers(&[vr], &[v])
    }
    fn set_boolean(&mut self, vr: u32, v: bool) -> Result<(), InstanceError> {
        self.inst.set_booleans(&[vr], [v])
    }
    fn set_string(&mut self, vr: u32, v: &str) -> Result<(), InstanceError> {
        self.inst.set_strings(&[vr], &[v.to_string()])
    }
    fn initialize(&mut self, start: f64) -> Result<(), InstanceError> {
        self.inst.setup_experiment(None, start, None)?;
        self.inst.enter_initialization_mode();
        self.inst.exit_initialization_mode()
    }
    fn method(&self) -> Method {
        M::info().method
    }
    fn tolerances(&self) -> Tolerances {
        let fw = self.inst.definition.framework;
        Tolerances {
            rel: fw.rel_tol.map_or(M::info().rel_tol, |h| self.inst.sim.values[h]),
            abs: fw.abs_tol.map_or(M::info().abs_tol, |h| self.inst.sim.values[h]),
            max_step: self.inst.sim.model.max_step(&self.inst.sim.values),
        }
    }
    fn n_states(&self) -> usize {
        self.inst.sim.x.len()
    }
    fn n_events(&self) -> usize {
        self.inst.definition.decls.n_event_indicators
    }
    fn states(&self) -> &[f64] {
        &self.inst.sim.x
    }
    fn put_real(&mut self, vr: u32, v: f64) {
        self.inst.sim.values.reals[vr as usize] = v;
    }
    fn put_integer(&mut self, vr: u32, v: i32) {
        self.inst.sim.values.ints[vr as usize] = v;
    }
    fn put_boolean(&mut self, vr: u32, v: bool) {
        self.inst.sim.values.bools[vr as usize] = v;
    }
    fn real(&self, vr: u32) -> f64 {
        self.inst.sim.values.reals[vr as usize]
    }
    fn integer(&self, vr: u32) -> i32 {
        self.inst.sim.values.ints[vr as usize]
    }
    fn boolean(&self, vr: u32) -> bool {
        self.inst.sim.values.bools[vr as usize]
    }
    fn outputs(&mut self, t: f64, x: &[f64]) {
        let sim = &mut self.inst.sim;
        // State variables are values too (a state may be a connected output).
        for (&vr, &xi) in self.state_vrs.iter().zip(x) {
            sim.values.reals[vr] = xi;
        }
        sim.model.outputs(t, x, &mut sim.values);
    }
    fn derivatives(&mut self, t: f64, x: &[f64], dx: &mut [f64]) {
        let sim = &self.inst.sim;
        sim.model.derivatives(t, x, &sim.values, dx);
    }
    fn event_indicators(&mut self, t: f64, x: &[f64], z: &mut [f64]) {
        let sim = &self.inst.sim;
        sim.model.event_indicators(t, x, &sim.values, z);
    }
    fn on_event(&mut self, t: f64, x: &mut [f64]) -> Result<(), ModelError> {
        let sim = &mut self.inst.sim;
        sim.model.on_event(t, x, &mut sim.values)
    }
    fn next_time_event(&self, t: f64) -> Option<f64> {
        self.inst.sim.model.next_time_event(t, &self.inst.sim.values)
    }
    fn set_states(&mut self, t: f64, x: &[f64]) {
        self.inst.sim.t = t;
        self.inst.sim.x.copy_from_slice(x);
        for (i, &(var_pos, _)) in self.inst.definition.decls.states.iter().enumerate() {
            let vr = self.inst.definition.decls.variables[var_pos].value_reference as usize;
            self.inst.sim.values.reals[vr] = x[i];
        }
    }
    fn feedthrough(&self, output_vr: u32, input_vr: u32) -> bool {
        let decls = &self.inst.definition.decls;
        decls.variables.iter().any(|d| {
            d.causality == model_description::Causality::Output
                && matches!(d.kind, Kind::Real { .. } | Kind::Integer { .. } | Kind::Boolean { .. } | Kind::Enumeration { .. })
                && d.value_reference == output_vr
                && d.depends_on.iter().any(|r| matches!(r, crate::declare::VarRef::Real(v) | crate::declare::VarRef::Integer(v) | crate::declare::VarRef::Boolean(v) if *v == input_vr))
        })
    }
    fn model_exchange_refusal(&self) -> Option<String> {
        self.inst.sim.model.model_exchange_refusal(&self.inst.sim.values)
    }
    fn state_nominals(&self) -> Vec<f64> {
        let decls = &self.inst.definition.decls;
        decls
            .states
            .iter()
            .map(|&(var_pos, _)| match decls.variables[var_pos].kind {
                Kind::Real { nominal: Some(n), .. } => n.abs(),
                _ => 1.0,
            })
            .collect()
    }
}

/// A connection inside the composite: (unit, type, vr) -> (unit, vr).
#[derive(Debug, Clone, Copy)]
pub struct Link {
    pub from: usize,
    pub to: usize,
    pub ty: BaseType,
    pub from_vr: u32,
    pub to_vr: u32,
}

/// The composed system.
pub struct Composite {
    pub units: Vec<Box<dyn Unit>>,
    links: Vec<Link>,
    /// Units in output-evaluation order, each with the links into it.
    order: Vec<(usize, Vec<usize>)>,
    /// The links whose source comes at or after their consumer in `order`
    /// (through states: an output without feedthrough; a cycle of the units
    /// has at least one). Copied once every unit's outputs are computed.
    /// Before, the consumer's derivatives read them as the previous
    /// evaluation had left them, at another stage's (t, x): every
    /// Runge-Kutta stage lagged one stage behind on them, and the method's
    /// order fell to about one (speed_bump's circuit: error about
    /// tolerance^0.5 and steps in proportion to tolerance^-0.5;
    /// docs/performance.md, "The in-process reference").
    late: Vec<usize>,
    /// The consumers of `late` links, in `order`: their outputs are computed
    /// again after those links are copied (a unit's outputs may read any
    /// input, and some keep values from them that their derivatives read:
    /// bldc_actuator's play).
    late_units: Vec<usize>,
    offsets: Vec<usize>,
    event_offsets: Vec<usize>,
    n_states: usize,
    n_events: usize,
    /// Per unit: the time its outputs were last computed, for sources (no
    /// states, no inputs), whose outputs depend on time alone: the integrator
    /// evaluates at the same time many times (stages, Jacobian columns).
    source_time: Vec<Option<f64>>,
    /// Per unit: its outputs are defined per communication step
    /// ([`Unit::model_exchange_refusal`], piezo_stack's series mount, whose
    /// current delivers over each step the charge its force input brought):
    /// computed at the communication points ([`Composite::evaluate`]) and
    /// held between them, while its states follow its inputs. Computed at
    /// every stage instead, its "step" would be the distance between two
    /// evaluations, and its current a correction with that time constant:
    /// the integrator's step then falls without end.
    sampled: Vec<bool>,
    /// True while [`Composite::advance`] integrates between communication
    /// points: the sampled units' outputs are then held.
    inside_step: bool,
}

impl Composite {
    /// `order`: units in an order in which every unit's feedthrough inputs
    /// come from units before it (the harness derives it from the declared
    /// dependencies; no algebraic loops).
    pub fn new(units: Vec<Box<dyn Unit>>, links: Vec<Link>, order: &[usize]) -> Self {
        let mut offsets = Vec::new();
        let mut event_offsets = Vec::new();
        let (mut n, mut ne) = (0, 0);
        for u in &units {
            offsets.push(n);
            event_offsets.push(ne);
            n += u.n_states();
            ne += u.n_events();
        }
        // One more: unit u's states are offsets[u]..offsets[u + 1].
        offsets.push(n);
        let mut position = vec![usize::MAX; units.len()];
        for (k, &u) in order.iter().enumerate() {
            position[u] = k;
        }
        let late: Vec<usize> = (0..links.len()).filter(|&k| position[links[k].from] >= position[links[k].to]).collect();
        let late_units = order.iter().copied().filter(|&u| late.iter().any(|&k| links[k].to == u)).collect();
        let order = order
            .iter()
            .map(|&u| (u, links.iter().enumerate().filter(|(_, l)| l.to == u).map(|(k, _)| k).collect()))
            .collect();
        let sampled: Vec<bool> = units.iter().map(|u| u.model_exchange_refusal().is_some()).collect();
        // A sampled source is not one: its outputs are skipped between the
        // communication points, so the time of the last evaluation (the
        // step's end) is not the time its outputs were computed.
        let source_time = (0..units.len())
            .map(|u| (units[u].n_states() == 0 && !links.iter().any(|l| l.to == u) && !sampled[u]).then_some(f64::NAN))
            .collect();
        Composite {
            units,
            links,
            order,
            late,
            late_units,
            offsets,
            event_offsets,
            n_states: n,
            n_events: ne,
            source_time,
            sampled,
            inside_step: false,
        }
    }

    pub fn n_states(&self) -> usize {
        self.n_states
    }

    pub fn n_events(&self) -> usize {
        self.n_events
    }

    fn slice(&self, u: usize) -> std::ops::Range<usize> {
        self.offsets[u]..self.offsets[u + 1]
    }

    /// The initial state vector, from the initialized units.
    pub fn initial_state(&self) -> Vec<f64> {
        self.units.iter().flat_map(|u| u.states().to_vec()).collect()
    }

    /// Every unit's outputs at (t, x), inputs propagated along the links,
    /// and every unit's inputs those of (t, x) (a sampled unit's outputs
    /// only outside [`Composite::advance`]'s integration: at the
    /// communication points).
    pub fn evaluate(&mut self, t: f64, x: &[f64]) {
        for k in 0..self.order.len() {
            let u = self.order[k].0;
            if let Some(last) = self.source_time[u] {
                if last == t {
                    continue;
                }
                self.source_time[u] = Some(t);
            }
            for j in 0..self.order[k].1.len() {
                self.copy(self.order[k].1[j]);
            }
            self.unit_outputs(u, t, x);
        }
        // The inputs from units later in the order, now computed at (t, x);
        // their consumers' outputs again, from them. Those consumers'
        // connected outputs do not depend on these inputs (the order puts
        // the source of every feedthrough input first), so what the units
        // after them read is unchanged.
        for j in 0..self.late.len() {
            self.copy(self.late[j]);
        }
        for j in 0..self.late_units.len() {
            self.unit_outputs(self.late_units[j], t, x);
        }
    }

    /// Copies link `k`'s value from its source into its consumer.
    fn copy(&mut self, k: usize) {
        let l = self.links[k];
        match l.ty {
            BaseType::Real => {
                let v = self.units[l.from].real(l.from_vr);
                self.units[l.to].put_real(l.to_vr, v);
            }
            BaseType::Integer => {
                let v = self.units[l.from].integer(l.from_vr);
                self.units[l.to].put_integer(l.to_vr, v);
            }
            BaseType::Boolean => {
                let v = self.units[l.from].boolean(l.from_vr);
                self.units[l.to].put_boolean(l.to_vr, v);
            }
            BaseType::String => {}
        }
    }

    /// Unit u's outputs at (t, x), unless it is sampled and the composite
    /// is between communication points.
    fn unit_outputs(&mut self, u: usize, t: f64, x: &[f64]) {
        if self.inside_step && self.sampled[u] {
            return;
        }
        let r = self.slice(u);
        self.units[u].outputs(t, &x[r]);
    }

    /// The integrator for the composite: Dormand-Prince, each unit's states
    /// held to that unit's own tolerances times [`TIGHTER`], a state's
    /// absolute one at least the relative one times its declared nominal
    /// (an energy ledger's integral, which starts at 0 J, is then not held
    /// to 1e-10 J), under the smallest maximum step of the units. A unit that
    /// asks for TR-BDF2 on its own (the circuits) is not stiff in the coupled
    /// system: its switching is event-located and its time constants are far
    /// above the step cap it declares; a second-order implicit method at the
    /// mechanical units' 1e-8 tolerance would take hundreds of times the steps.
    pub fn integrator(&self) -> Integrator {
        let mut per_state = Vec::with_capacity(self.n_states);
        let mut tol = Tolerances { rel: 1e-3, abs: 1.0, max_step: f64::INFINITY };
        for u in self.units.iter().filter(|u| u.n_states() > 0) {
            let t = u.tolerances();
            let (rel, abs) = (t.rel * TIGHTER, t.abs * TIGHTER);
            for nom in u.state_nominals() {
                per_state.push((rel, abs.max(rel * nom)));
            }
            tol = Tolerances { rel: tol.rel.min(rel), abs: tol.abs.min(abs), max_step: tol.max_step.min(t.max_step) };
        }
        Integrator::DormandPrince(
            DormandPrince::new(self.n_states, self.n_events, tol).with_state_tolerances(&per_state),
        )
    }

    /// Integrates from t to t_end with events; outputs are evaluated at t_end.
    pub fn advance(
        &mut self,
        integrator: &mut Integrator,
        t: &mut f64,
        x: &mut [f64],
        t_end: f64,
    ) -> Result<(), CompositeError> {
        let mut events = 0usize;
        self.inside_step = true;
        let advanced = self.advance_inside(integrator, t, x, t_end, &mut events);
        self.inside_step = false;
        advanced?;
        *t = t_end;
        self.evaluate(t_end, x);
        if self.sampled.contains(&true) {
            // The sampled units' outputs have moved to this point's values:
            // f(t, x) as the integrator kept it (its first stage of the next
            // step) is the one from before, and the next step's error
            // estimate would be that jump's (full_vehicle_stack: 35,507
            // rejected steps beside 15,333 accepted in 1 s).
            integrator.inputs_changed();
        }
        for u in 0..self.units.len() {
            let r = self.slice(u);
            self.units[u].set_states(t_end, &x[r]);
        }
        Ok(())
    }

    fn advance_inside(
        &mut self,
        integrator: &mut Integrator,
        t: &mut f64,
        x: &mut [f64],
        t_end: f64,
        events: &mut usize,
    ) -> Result<(), CompositeError> {
        while *t < t_end {
            let t_event = self
                .units
                .iter()
                .filter_map(|u| u.next_time_event(*t))
                .filter(|&te| te > *t && te <= t_end)
                .fold(None, |m: Option<f64>, te| Some(m.map_or(te, |m| m.min(te))));
            let target = t_event.unwrap_or(t_end);
            let hit = integrator.advance(self, t, x, target)?;
            let owner: Option<Option<usize>> = match hit {
                Advance::Event { indicator } => Some(Some(
                    self.event_offsets.iter().rposition(|&o| o <= indicator).expect("indicator belongs to a unit"),
                )),
                Advance::Reached if t_event.is_some() => {
                    *t = target;
                    Some(None)
                }
                Advance::Reached => None,
            };
            if let Some(owner) = owner {
                *events += 1;
                if *events > MAX_EVENTS_PER_STEP {
                    return Err(CompositeError::Chattering { t_end, t: *t });
                }
                self.evaluate(*t, x);
                let units: Vec<usize> = match owner {
                    Some(u) => vec![u],
                    None => (0..self.units.len()).collect(),
                };
                for u in units {
                    let r = self.slice(u);
                    self.units[u].on_event(*t, &mut x[r])?;
                }
                integrator.restart();
            }
        }
        Ok(())
    }
}

impl OdeSystem for Composite {
    fn rhs(&mut self, t: f64, x: &[f64], dx: &mut [f64]) {
        self.evaluate(t, x);
        for u in 0..self.units.len() {
            let r = self.slice(u);
            self.units[u].derivatives(t, &x[r.clone()], &mut dx[r]);
        }
    }

    fn event_indicators(&mut self, t: f64, x: &[f64], z: &mut [f64]) {
        self.evaluate(t, x);
        for u in 0..self.units.len() {
            let r = self.slice(u);
            let e = self.event_offsets[u]..self.event_offsets[u] + self.units[u].n_events();
            self.units[u].event_indicators(t, &x[r], &mut z[e]);
        }
    }
}

#[cfg(test)]
mod tests {
    //! Units coupled through their states, against closed forms the
    //! composite does not compute.

    use super::*;
    use crate::declare::State;
    use crate::{Declarations, ModelInfo, Real, Values, Var};
    use std::f64::consts::PI;

    fn info(name: &'static str) -> ModelInfo {
        ModelInfo {
            name,
            description: "Test unit",
            version: "1",
            documentation: "# test\nA test unit.",
            method: Method::DormandPrince,
            rel_tol: 1e-8,
            abs_tol: 1e-10,
            stop_time: 1.0,
            step_size: 0.1,
            max_output_derivative_order: 0,
        }
    }

    /// x' = v_in, x(0) = 1; outputs x and p = x v_in (a feedthrough output
    /// no other unit reads).
    #[derive(Clone)]
    struct Position {
        x: State,
        v_in: Real,
        p: Real,
    }

    impl Model for Position {
        fn info() -> ModelInfo {
            info("position")
        }
        fn declare(d: &mut Declarations) -> Self {
            let v_in = d.add(Var::input("v_in", "m/s", 0.0, "Velocity"));
            Position {
                x: d.state(Var::output("x", "m", "Position").nominal(1.0)),
                p: d.add(Var::output("p", "m2/s", "x v_in").depends_on(&[v_in.into()])),
                v_in,
            }
        }
        fn initialize(&mut self, _v: &mut Values) -> Result<(), ModelError> {
            Ok(())
        }
        fn initial_state(&self, _v: &Values, x: &mut [f64]) {
            x[self.x.index] = 1.0;
        }
        fn derivatives(&self, _t: f64, _x: &[f64], v: &Values, dx: &mut [f64]) {
            dx[self.x.index] = v[self.v_in];
        }
        fn outputs(&self, _t: f64, x: &[f64], v: &mut Values) {
            v[self.p] = x[self.x.index] * v[self.v_in];
        }
    }

    /// v' = -x_in, v(0) = 0; output v.
    #[derive(Clone)]
    struct Velocity {
        v: State,
        x_in: Real,
    }

    impl Model for Velocity {
        fn info() -> ModelInfo {
            info("velocity")
        }
        fn declare(d: &mut Declarations) -> Self {
            Velocity {
                x_in: d.add(Var::input("x_in", "m", 0.0, "Position")),
                v: d.state(Var::output("v", "m/s", "Velocity").nominal(1.0)),
            }
        }
        fn initialize(&mut self, _v: &mut Values) -> Result<(), ModelError> {
            Ok(())
        }
        fn derivatives(&self, _t: f64, _x: &[f64], v: &Values, dx: &mut [f64]) {
            dx[self.v.index] = -v[self.x_in];
        }
        fn outputs(&self, _t: f64, _x: &[f64], _v: &mut Values) {}
    }

    fn vr(u: &dyn Unit, name: &str) -> u32 {
        u.variable(name).unwrap_or_else(|| panic!("no variable {name}")).1
    }

    fn link(units: &[Box<dyn Unit>], from: (usize, &str), to: (usize, &str)) -> Link {
        Link {
            from: from.0,
            to: to.0,
            ty: BaseType::Real,
            from_vr: vr(units[from.0].as_ref(), from.1),
            to_vr: vr(units[to.0].as_ref(), to.1),
        }
    }

    /// The oscillator x' = v, v' = -x split over two units, each reading
    /// the other's state: Position first in the order, so its input v_in
    /// comes from a unit after it. Advances to t = 2 pi on communication
    /// points 1 s apart at the given tolerance; returns the largest error
    /// against cos t, -sin t and cos t (-sin t) over the communication
    /// points, the largest error of p against x v as recorded there, and
    /// the integrator's (accepted, rejected) steps.
    fn split_oscillator(rel: f64) -> (f64, f64, (u64, u64)) {
        let mut units: Vec<Box<dyn Unit>> =
            vec![Box::new(Composed::<Position>::new()), Box::new(Composed::<Velocity>::new())];
        for u in units.iter_mut() {
            u.initialize(0.0).unwrap();
        }
        let links = vec![link(&units, (1, "v"), (0, "v_in")), link(&units, (0, "x"), (1, "x_in"))];
        let mut c = Composite::new(units, links, &[0, 1]);
        assert_eq!(c.late, vec![0], "v -> v_in comes from a unit later in the order");
        let tol = Tolerances { rel, abs: rel * 1e-2, max_step: f64::INFINITY };
        let mut integrator = Integrator::DormandPrince(DormandPrince::new(2, 0, tol));
        let (mut t, mut x) = (0.0, c.initial_state());
        assert_eq!(x, [1.0, 0.0]);
        c.evaluate(t, &x);
        let (p_vr, x_vr, v_vr) =
            (vr(c.units[0].as_ref(), "p"), vr(c.units[0].as_ref(), "x"), vr(c.units[1].as_ref(), "v"));
        let (mut err, mut p_err) = (0.0f64, 0.0f64);
        for k in 1..=7 {
            let t_end = (k as f64).min(2.0 * PI);
            c.advance(&mut integrator, &mut t, &mut x, t_end).unwrap();
            let (xe, ve) = (t.cos(), -t.sin());
            err = err.max((x[0] - xe).abs()).max((x[1] - ve).abs());
            let p = c.units[0].real(p_vr);
            err = err.max((p - xe * ve).abs());
            // As recorded: the state values and p, all of this (t, x).
            let (xr, vr_) = (c.units[0].real(x_vr), c.units[1].real(v_vr));
            assert_eq!((xr, vr_), (x[0], x[1]), "the recorded states are the integrator's");
            p_err = p_err.max((p - xr * vr_).abs());
        }
        (err, p_err, integrator.counts())
    }

    /// Before the inputs from later units were copied, Position's v_in was
    /// the one the previous stage had left: at rel 1e-6 and 1e-9 the error
    /// was 7.6e-3 and 2.4e-4 in 914 and 28,812 steps (an order of about
    /// one); now 7.2e-7 and 7.5e-10 in 36 and 128.
    #[test]
    fn units_coupled_through_their_states_keep_the_order_of_the_method() {
        let (e6, p6, (s6, _)) = split_oscillator(1e-6);
        let (e9, p9, (s9, _)) = split_oscillator(1e-9);
        eprintln!("split oscillator: rel 1e-6: error {e6:e}, {s6} steps; rel 1e-9: error {e9:e}, {s9} steps");
        // Dormand-Prince's global error about in proportion to the
        // tolerance, its steps to tolerance^(-1/5): 1000 times tighter is
        // about 4 times the steps (with a stage lagging behind, an order of
        // one: about 30 times).
        assert!(e6 < 1e-5 && e9 < 1e-8, "errors {e6:e} at rel 1e-6, {e9:e} at rel 1e-9");
        assert!(e6 / e9 > 100.0, "error ratio {} for a tolerance 1000 times tighter", e6 / e9);
        assert!((s9 as f64) < 8.0 * s6 as f64, "{s9} steps against {s6}");
        // p = x v_in at the communication points is computed from v_in of
        // the same (t, x), not of an earlier evaluation.
        assert_eq!((p6, p9), (0.0, 0.0), "p against x v: {p6:e}, {p9:e}");
    }

    /// u = sin(t_k) at the communication points t_k, held between them
    /// (refuses Model Exchange).
    #[derive(Clone)]
    struct Sampler {
        u: Real,
    }

    impl Model for Sampler {
        fn info() -> ModelInfo {
            info("sampler")
        }
        fn declare(d: &mut Declarations) -> Self {
            Sampler { u: d.add(Var::output("u", "1", "sin t at the last communication point")) }
        }
        fn initialize(&mut self, _v: &mut Values) -> Result<(), ModelError> {
            Ok(())
        }
        fn outputs(&self, t: f64, _x: &[f64], v: &mut Values) {
            v[self.u] = t.sin();
        }
        fn model_exchange_refusal(&self, _v: &Values) -> Option<String> {
            Some("a sample and hold".into())
        }
    }

    /// y' = u_in, y(0) = 0.
    #[derive(Clone)]
    struct Accumulator {
        y: State,
        u_in: Real,
    }

    impl Model for Accumulator {
        fn info() -> ModelInfo {
            info("accumulator")
        }
        fn declare(d: &mut Declarations) -> Self {
            Accumulator {
                u_in: d.add(Var::input("u_in", "1", 0.0, "Rate")),
                y: d.state(Var::output("y", "s", "Integral of u_in").nominal(1.0)),
            }
        }
        fn initialize(&mut self, _v: &mut Values) -> Result<(), ModelError> {
            Ok(())
        }
        fn derivatives(&self, _t: f64, _x: &[f64], v: &Values, dx: &mut [f64]) {
            dx[self.y.index] = v[self.u_in];
        }
        fn outputs(&self, _t: f64, _x: &[f64], _v: &mut Values) {}
    }

    /// A sampled unit's output moves at every communication point: the
    /// integrator's f(t, x) from before is dropped there. Before, the next
    /// step's first stage kept the old rate: y(0.02) was 9.97918e-5 against
    /// 9.99983e-5 (an error estimate that sees the jump rejects the steps
    /// until they are small enough for it instead: full_vehicle_stack).
    #[test]
    fn a_sampled_output_is_held_between_communication_points_and_moves_at_them() {
        for order in [[0, 1], [1, 0]] {
            let mut units: Vec<Box<dyn Unit>> =
                vec![Box::new(Composed::<Sampler>::new()), Box::new(Composed::<Accumulator>::new())];
            for u in units.iter_mut() {
                u.initialize(0.0).unwrap();
            }
            let links = vec![link(&units, (0, "u"), (1, "u_in"))];
            let mut c = Composite::new(units, links, &order);
            let mut integrator = c.integrator();
            let (mut t, mut x) = (0.0, c.initial_state());
            c.evaluate(t, &x);
            let h = 0.01;
            // y(t_k) = h (sin t_0 + ... + sin t_(k-1)): the rectangle rule.
            let mut y = 0.0;
            for k in 1..=300 {
                y += h * ((k - 1) as f64 * h).sin();
                c.advance(&mut integrator, &mut t, &mut x, k as f64 * h).unwrap();
                assert!((x[0] - y).abs() < 1e-12, "order {order:?}, t = {t}: y = {} against {y}", x[0]);
            }
            // One step per communication step but for the first few (the
            // first step's guess from u(0) = 0), none rejected.
            let (accepted, rejected) = integrator.counts();
            assert!(accepted <= 305 && rejected == 0, "order {order:?}: {accepted} steps, {rejected} rejected");
        }
    }
}
