//! Declaring a unit's variables, once, in Rust.
//!
//! A unit builds each variable with [`Var`] and registers it with
//! [`Declarations`], which hands back a typed handle ([`Real`], [`Int`], [`Bool`],
//! [`Str`], [`Enum`], [`State`]). The handles index [`crate::Values`]; the
//! declarations are the single source of the model description, the
//! value-reference tables and the ModelStructure.

use model_description::{Causality, Initial, SearchScale, Signature, Variability};
use std::marker::PhantomData;

/// Handle of a Real variable (its value reference).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(transparent)]
pub struct Real(pub(crate) u32);

impl Real {
    /// Value references as handles, without a copy (`Real` is a `u32`).
    pub(crate) fn slice(vrs: &[u32]) -> &[Real] {
        // SAFETY: `Real` is `repr(transparent)` over `u32`: same size,
        // alignment and validity; the lifetime is the input's.
        unsafe { std::slice::from_raw_parts(vrs.as_ptr().cast::<Real>(), vrs.len()) }
    }
}
/// Handle of an Integer variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Int(pub(crate) u32);
/// Handle of a Boolean variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Bool(pub(crate) u32);
/// Handle of a String variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Str(pub(crate) u32);
/// Handle of an Enumeration variable (an Integer in the FMI API; items are 1-based).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Enum(pub(crate) u32);

impl Real {
    pub fn value_reference(self) -> u32 {
        self.0
    }
}

/// A continuous state: its position in the state vector, and its variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct State {
    pub index: usize,
    pub var: Real,
    pub der: Real,
}

/// Any variable, for dependency lists.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum VarRef {
    Real(u32),
    Integer(u32),
    Boolean(u32),
    String(u32),
}

impl From<Real> for VarRef {
    fn from(h: Real) -> Self {
        VarRef::Real(h.0)
    }
}
impl From<Int> for VarRef {
    fn from(h: Int) -> Self {
        VarRef::Integer(h.0)
    }
}
impl From<Enum> for VarRef {
    fn from(h: Enum) -> Self {
        VarRef::Integer(h.0)
    }
}
impl From<Bool> for VarRef {
    fn from(h: Bool) -> Self {
        VarRef::Boolean(h.0)
    }
}
impl From<Str> for VarRef {
    fn from(h: Str) -> Self {
        VarRef::String(h.0)
    }
}

/// Type-specific part of a declaration.
#[derive(Debug, Clone, PartialEq)]
pub enum Kind {
    Real {
        unit: String,
        start: Option<f64>,
        min: Option<f64>,
        max: Option<f64>,
        /// Strictly positive: a set of 0 or less is refused (min is written as 0).
        positive: bool,
        /// The maximum itself is refused (a set of max or more).
        below_max: bool,
        /// Index (0-based, in the state vector) of the state this is the derivative of.
        derivative_of: Option<usize>,
        /// The typical magnitude (FMI `nominal`): required of every state.
        nominal: Option<f64>,
        /// The unit tools show the value in by default (FMI `displayUnit`),
        /// one of the unit's display units (describe::DISPLAY_UNITS).
        display: Option<&'static str>,
    },
    Integer {
        start: Option<i32>,
        min: Option<i32>,
        max: Option<i32>,
    },
    Boolean {
        start: Option<bool>,
    },
    String {
        start: Option<String>,
    },
    Enumeration {
        type_name: String,
        start: Option<i32>,
    },
}

/// One declared variable.
#[derive(Debug, Clone, PartialEq)]
pub struct Decl {
    pub name: String,
    pub description: String,
    pub causality: Causality,
    pub variability: Variability,
    pub initial: Option<Initial>,
    pub kind: Kind,
    /// For outputs: the inputs it depends on directly (direct feedthrough).
    pub depends_on: Vec<VarRef>,
    pub value_reference: u32,
    /// The effects this parameter belongs to (off at its start value).
    pub effects: Vec<String>,
    /// For a Real effect parameter: the box the measured-data loop searches.
    pub search: Option<Search>,
    /// For an energy variable: its role in the unit's energy ledger.
    pub ledger: Option<LedgerRole>,
}

/// The box an effect's parameter is searched in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Search {
    pub min: f64,
    pub max: f64,
    pub scale: SearchScale,
    /// The bounds are multiples of this variable of the same unit (its value
    /// in the model being diagnosed), not absolute.
    pub relative_to: Option<&'static str>,
}

impl Search {
    /// Linear in [min, max].
    pub const fn linear(min: f64, max: f64) -> Search {
        Search { min, max, scale: SearchScale::Linear, relative_to: None }
    }
    /// Logarithmic in [min, max] (0 < min < max).
    pub const fn log(min: f64, max: f64) -> Search {
        Search { min, max, scale: SearchScale::Log, relative_to: None }
    }
    /// Either sign, logarithmic in the magnitude from min to max (0 < min < max).
    pub const fn signed_log(min: f64, max: f64) -> Search {
        Search { min, max, scale: SearchScale::SignedLog, relative_to: None }
    }
    /// Logarithmic in [min, max] times the value of the variable `of`
    /// (a magnet's stiffness against the beam's own, say).
    pub const fn log_relative(of: &'static str, min: f64, max: f64) -> Search {
        Search { min, max, scale: SearchScale::Log, relative_to: Some(of) }
    }
}

/// Where an energy variable [J] stands in the unit's ledger:
/// injected = stored + dissipated + defect.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LedgerRole {
    /// Energy that entered the unit (work done on it through its ports).
    Injected,
    /// Energy held in the unit (kinetic, potential, electric), a function of its state.
    Stored,
    /// Energy that left the unit for good (damping, resistors) or passed on to another unit.
    Dissipated,
}

impl LedgerRole {
    pub fn as_str(self) -> &'static str {
        match self {
            LedgerRole::Injected => "injected",
            LedgerRole::Stored => "stored",
            LedgerRole::Dissipated => "dissipated",
        }
    }
}

/// How a record can replay a source unit: the outputs that are a signal and
/// its first and second time derivatives, the String parameter a
/// `time,<signal>` table is written to, and the start values a replay sets
/// (as text, by variable name).
#[derive(Debug, Clone, PartialEq)]
pub struct Replay {
    pub signal: Real,
    pub rate: Option<Real>,
    pub acceleration: Option<Real>,
    pub file: Str,
    pub set: Vec<(String, String)>,
}

/// Marker types for [`Var`].
pub mod kind {
    #[derive(Debug)]
    pub struct Real;
    #[derive(Debug)]
    pub struct Integer;
    #[derive(Debug)]
    pub struct Boolean;
    #[derive(Debug)]
    pub struct String;
    #[derive(Debug)]
    pub struct Enumeration;
}

/// A variable being declared. Build with the constructors, refine with the
/// chained methods, register with [`Declarations::add`].
#[derive(Debug)]
pub struct Var<K> {
    pub(crate) decl: Decl,
    /// Enumerations: the name of the start item, resolved against its type on `add`.
    start_item: Option<String>,
    _kind: PhantomData<K>,
}

fn decl(
    name: &str,
    description: &str,
    causality: Causality,
    variability: Variability,
    initial: Option<Initial>,
    kind: Kind,
) -> Decl {
    Decl {
        name: name.to_string(),
        description: description.to_string(),
        causality,
        variability,
        initial,
        kind,
        depends_on: Vec::new(),
        value_reference: 0,
        effects: Vec::new(),
        search: None,
        ledger: None,
    }
}

fn real_kind(unit: &str, start: Option<f64>) -> Kind {
    Kind::Real {
        unit: unit.to_string(),
        start,
        min: None,
        max: None,
        positive: false,
        below_max: false,
        derivative_of: None,
        nominal: None,
        display: None,
    }
}

impl<K> Var<K> {
    fn new(decl: Decl) -> Self {
        Var { decl, start_item: None, _kind: PhantomData }
    }

    /// Outputs: the inputs this output depends on directly. Without it an output
    /// depends on no input (no direct feedthrough), which the harness relies on.
    pub fn depends_on(mut self, inputs: &[VarRef]) -> Self {
        self.decl.depends_on = inputs.to_vec();
        self
    }

    /// Makes the variable discrete-time (changes only at events).
    pub fn discrete(mut self) -> Self {
        self.decl.variability = Variability::Discrete;
        self
    }

    /// Its role in the unit's energy ledger (an energy in J).
    pub fn ledger(mut self, role: LedgerRole) -> Self {
        self.decl.ledger = Some(role);
        self
    }
}

impl Var<kind::Real> {
    /// A parameter of the effect `name` (off at the start value), searched in
    /// `search` by the measured-data loop. A parameter may belong to several
    /// effects (call again with the same box).
    pub fn effect(mut self, name: &str, search: Search) -> Self {
        self.decl.effects.push(name.to_string());
        self.decl.search = Some(search);
        self
    }
}

impl Var<kind::Boolean> {
    /// A switch set to true with the effect `name` (no fitted value).
    pub fn effect_switch(mut self, name: &str) -> Self {
        self.decl.effects.push(name.to_string());
        self
    }
}

impl Var<kind::Real> {
    /// A fixed parameter with its default.
    pub fn parameter(name: &str, unit: &str, start: f64, description: &str) -> Self {
        Self::new(decl(
            name,
            description,
            Causality::Parameter,
            Variability::Fixed,
            Some(Initial::Exact),
            real_kind(unit, Some(start)),
        ))
    }
    /// A continuous input with its start value.
    pub fn input(name: &str, unit: &str, start: f64, description: &str) -> Self {
        Self::new(decl(
            name,
            description,
            Causality::Input,
            Variability::Continuous,
            None,
            real_kind(unit, Some(start)),
        ))
    }
    /// A continuous output, calculated.
    pub fn output(name: &str, unit: &str, description: &str) -> Self {
        Self::new(decl(
            name,
            description,
            Causality::Output,
            Variability::Continuous,
            Some(Initial::Calculated),
            real_kind(unit, None),
        ))
    }
    /// A parameter computed from the others during initialization.
    pub fn calculated(name: &str, unit: &str, description: &str) -> Self {
        Self::new(decl(
            name,
            description,
            Causality::CalculatedParameter,
            Variability::Fixed,
            Some(Initial::Calculated),
            real_kind(unit, None),
        ))
    }
    /// A local variable, calculated (internal, visible for plotting).
    pub fn local(name: &str, unit: &str, description: &str) -> Self {
        Self::new(decl(
            name,
            description,
            Causality::Local,
            Variability::Continuous,
            Some(Initial::Calculated),
            real_kind(unit, None),
        ))
    }
    pub fn min(mut self, value: f64) -> Self {
        if let Kind::Real { min, .. } = &mut self.decl.kind {
            *min = Some(value);
        }
        self
    }
    pub fn max(mut self, value: f64) -> Self {
        if let Kind::Real { max, .. } = &mut self.decl.kind {
            *max = Some(value);
        }
        self
    }
    /// The typical magnitude of the variable (FMI `nominal`, which tools and
    /// solvers scale by); every continuous state declares one.
    pub fn nominal(mut self, value: f64) -> Self {
        if let Kind::Real { nominal, .. } = &mut self.decl.kind {
            *nominal = Some(value);
        }
        self
    }
    /// The display unit tools show the value in by default (`"mm"` for a
    /// variable in m): one of describe::DISPLAY_UNITS for its unit.
    pub fn display(mut self, unit: &'static str) -> Self {
        if let Kind::Real { display, .. } = &mut self.decl.kind {
            *display = Some(unit);
        }
        self
    }
    /// Strictly positive (masses, lengths, capacitances): min 0, and 0 refused.
    pub fn positive(mut self) -> Self {
        if let Kind::Real { min, positive, .. } = &mut self.decl.kind {
            *min = Some(0.0);
            *positive = true;
        }
        self
    }
    /// Strictly below `value` (a damping ratio, a coupling factor): max
    /// `value`, and `value` itself refused.
    pub fn below(mut self, value: f64) -> Self {
        if let Kind::Real { max, below_max, .. } = &mut self.decl.kind {
            *max = Some(value);
            *below_max = true;
        }
        self
    }
}

impl Var<kind::Integer> {
    pub fn int_parameter(name: &str, start: i32, description: &str) -> Self {
        Self::new(decl(
            name,
            description,
            Causality::Parameter,
            Variability::Fixed,
            Some(Initial::Exact),
            Kind::Integer { start: Some(start), min: None, max: None },
        ))
    }
    pub fn int_output(name: &str, description: &str) -> Self {
        Self::new(decl(
            name,
            description,
            Causality::Output,
            Variability::Discrete,
            Some(Initial::Calculated),
            Kind::Integer { start: None, min: None, max: None },
        ))
    }
    /// A discrete local (a counter, a mode), with its initial value.
    pub fn int_local(name: &str, start: i32, description: &str) -> Self {
        Self::new(decl(
            name,
            description,
            Causality::Local,
            Variability::Discrete,
            Some(Initial::Exact),
            Kind::Integer { start: Some(start), min: None, max: None },
        ))
    }
    pub fn range(mut self, lo: i32, hi: i32) -> Self {
        if let Kind::Integer { min, max, .. } = &mut self.decl.kind {
            *min = Some(lo);
            *max = Some(hi);
        }
        self
    }
}

impl Var<kind::Boolean> {
    pub fn bool_parameter(name: &str, start: bool, description: &str) -> Self {
        Self::new(decl(
            name,
            description,
            Causality::Parameter,
            Variability::Fixed,
            Some(Initial::Exact),
            Kind::Boolean { start: Some(start) },
        ))
    }
    pub fn bool_input(name: &str, start: bool, description: &str) -> Self {
        Self::new(decl(
            name,
            description,
            Causality::Input,
            Variability::Discrete,
            None,
            Kind::Boolean { start: Some(start) },
        ))
    }
    pub fn bool_output(name: &str, description: &str) -> Self {
        Self::new(decl(
            name,
            description,
            Causality::Output,
            Variability::Discrete,
            Some(Initial::Calculated),
            Kind::Boolean { start: None },
        ))
    }
    /// A discrete local (a switch state), with its initial value.
    pub fn bool_local(name: &str, start: bool, description: &str) -> Self {
        Self::new(decl(
            name,
            description,
            Causality::Local,
            Variability::Discrete,
            Some(Initial::Exact),
            Kind::Boolean { start: Some(start) },
        ))
    }
}

impl Var<kind::String> {
    pub fn string_parameter(name: &str, start: &str, description: &str) -> Self {
        Self::new(decl(
            name,
            description,
            Causality::Parameter,
            Variability::Fixed,
            Some(Initial::Exact),
            Kind::String { start: Some(start.to_string()) },
        ))
    }
}

impl Var<kind::Enumeration> {
    /// An enumeration parameter of the type declared with
    /// [`Declarations::enumeration`], starting at the item named `start`.
    pub fn enum_parameter(name: &str, type_name: &str, start: &str, description: &str) -> Self {
        let mut var = Self::new(decl(
            name,
            description,
            Causality::Parameter,
            Variability::Fixed,
            Some(Initial::Exact),
            Kind::Enumeration { type_name: type_name.to_string(), start: None },
        ));
        var.start_item = Some(start.to_string());
        var
    }
}

/// A Rust enum that stands for an FMI enumeration type. The unit declares
/// the type from its items ([`Declarations::enumeration_of`]) and reads a
/// variable of it as the enum ([`crate::Values::item`]), so comparisons go
/// through the type, not through bare integers, and the variants, the item
/// names and the FMI values cannot drift apart.
pub trait Enumeration: Copy + PartialEq + 'static {
    /// Each variant with its item's name and description, in FMI order:
    /// `ITEMS[k]` is the item of value k + 1.
    const ITEMS: &'static [(Self, &'static str, &'static str)];

    /// The variant of an FMI value (1-based), if it is one.
    fn from_fmi(value: i32) -> Option<Self> {
        let k = usize::try_from(value).ok()?.checked_sub(1)?;
        Self::ITEMS.get(k).map(|&(x, _, _)| x)
    }

    /// The FMI value (1-based) of a variant.
    fn fmi_value(self) -> i32 {
        Self::ITEMS.iter().position(|&(x, _, _)| x == self).map_or(0, |k| k as i32 + 1)
    }

    /// The item name of a variant, as in the model description.
    fn item_name(self) -> &'static str {
        Self::ITEMS.iter().find(|&&(x, _, _)| x == self).map_or("", |&(_, n, _)| n)
    }
}

/// An enumeration type: name, description, items (value = 1-based position).
#[derive(Debug, Clone, PartialEq)]
pub struct EnumType {
    pub name: String,
    pub description: String,
    pub items: Vec<(String, String)>,
}

impl EnumType {
    /// 1-based value of the item with this name.
    pub fn value_of(&self, item: &str) -> Option<i32> {
        self.items.iter().position(|(n, _)| n == item).map(|i| i as i32 + 1)
    }
}

/// Everything a unit declares: variables in declaration order, states,
/// enumeration types, event indicators.
/// The physical domain of a power bond: what its effort and flow are.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BondDomain {
    /// Force [N] and velocity [m/s] (or the velocity's derivative, where a
    /// unit takes the acceleration).
    Translational,
    /// Voltage [V] and current [A].
    Electrical,
}

impl BondDomain {
    pub fn as_str(self) -> &'static str {
        match self {
            BondDomain::Translational => "translational",
            BondDomain::Electrical => "electrical",
        }
    }
}

/// One side of a power bond (docs/interfaces.md, "Bonds and connections"):
/// the unit's variables that carry it, each under the name of the quantity
/// it is (`force`, `velocity`, `acceleration`, `voltage`, `current`), so that
/// the two sides of a bond match by those names. Written as an FMI 3.0
/// `<Terminal>` (`terminalsAndIcons.xml`).
#[derive(Debug, Clone, PartialEq)]
pub struct Bond {
    pub name: String,
    pub domain: BondDomain,
    pub description: String,
    /// (quantity, variable)
    pub members: Vec<(&'static str, VarRef)>,
}

#[derive(Debug, Clone, Default)]
pub struct Declarations {
    pub variables: Vec<Decl>,
    /// The unit's sides of power bonds ([`Declarations::bond`]).
    pub bonds: Vec<Bond>,
    pub enum_types: Vec<EnumType>,
    /// Per state: the index in `variables` of the state and of its derivative.
    pub states: Vec<(usize, usize)>,
    /// The states declared with [`Declarations::quadrature`], by state index.
    pub quadratures: Vec<usize>,
    /// The Reals declared with [`Declarations::held`], in that order.
    pub held: Vec<Real>,
    pub n_event_indicators: usize,
    /// A source's replay from a record (see [`Replay`]).
    pub replay: Option<Replay>,
    /// Per effect, the evidence it leaves in a record (see [`Declarations::signature`]).
    pub signatures: Vec<(String, Vec<Signature>)>,
    pub(crate) counts: [u32; 4],
}

/// What `Declarations::add` returns for each kind.
pub trait Handle {
    type Handle;
    #[doc(hidden)]
    fn base(&self) -> usize;
    #[doc(hidden)]
    fn make(vr: u32) -> Self::Handle;
}

impl Handle for Var<kind::Real> {
    type Handle = Real;
    fn base(&self) -> usize {
        0
    }
    fn make(vr: u32) -> Real {
        Real(vr)
    }
}
impl Handle for Var<kind::Integer> {
    type Handle = Int;
    fn base(&self) -> usize {
        1
    }
    fn make(vr: u32) -> Int {
        Int(vr)
    }
}
impl Handle for Var<kind::Enumeration> {
    type Handle = Enum;
    fn base(&self) -> usize {
        1
    }
    fn make(vr: u32) -> Enum {
        Enum(vr)
    }
}
impl Handle for Var<kind::Boolean> {
    type Handle = Bool;
    fn base(&self) -> usize {
        2
    }
    fn make(vr: u32) -> Bool {
        Bool(vr)
    }
}
impl Handle for Var<kind::String> {
    type Handle = Str;
    fn base(&self) -> usize {
        3
    }
    fn make(vr: u32) -> Str {
        Str(vr)
    }
}

impl Declarations {
    /// Registers a variable and returns its handle. Panics on a name declared
    /// twice or an unknown enumeration item: both are programming errors of the
    /// unit, caught by its first test (and by the packager), never at run time
    /// in a user's tool.
    pub fn add<K>(&mut self, var: Var<K>) -> <Var<K> as Handle>::Handle
    where
        Var<K>: Handle,
    {
        let base = var.base();
        let start_item = var.start_item;
        let mut decl = var.decl;
        assert!(self.variables.iter().all(|v| v.name != decl.name), "variable '{}' declared twice", decl.name);
        if let (Kind::Enumeration { type_name, start }, Some(item)) = (&mut decl.kind, start_item) {
            let et = self
                .enum_types
                .iter()
                .find(|e| &e.name == type_name)
                .unwrap_or_else(|| panic!("enumeration type '{type_name}' of '{}' is not declared", decl.name));
            *start = Some(
                et.value_of(&item).unwrap_or_else(|| panic!("'{item}' is not an item of enumeration '{type_name}'")),
            );
        }
        let vr = self.counts[base];
        self.counts[base] += 1;
        decl.value_reference = vr;
        self.variables.push(decl);
        <Var<K> as Handle>::make(vr)
    }

    /// Declares the enumeration type of the Rust enum `T`, its items from
    /// `T::ITEMS` (values 1, 2, ... in that order).
    pub fn enumeration_of<T: Enumeration>(&mut self, name: &str, description: &str) {
        let items: Vec<(&str, &str)> = T::ITEMS.iter().map(|&(_, n, d)| (n, d)).collect();
        self.enumeration(name, description, &items);
    }

    /// Declares an enumeration type; items get the values 1, 2, ...
    pub fn enumeration(&mut self, name: &str, description: &str, items: &[(&str, &str)]) {
        self.enum_types.push(EnumType {
            name: name.to_string(),
            description: description.to_string(),
            items: items.iter().map(|(n, d)| (n.to_string(), d.to_string())).collect(),
        });
    }

    /// Declares a continuous state. `var` is the state variable itself: a
    /// `Var::local` (internal) or a `Var::output` (also an output, e.g. a
    /// position). A local `der(name)` variable is declared beside it. The
    /// initial value comes from `Model::initial_state`.
    pub fn state(&mut self, var: Var<kind::Real>) -> State {
        let unit = match &var.decl.kind {
            Kind::Real { unit, .. } => unit.clone(),
            _ => unreachable!(),
        };
        let name = var.decl.name.clone();
        let index = self.states.len();
        let var_pos = self.variables.len();
        let var = self.add(var);
        let der_unit = if unit.is_empty() { "1/s".to_string() } else { format!("{unit}/s") };
        let der_unit = simplify_rate_unit(&der_unit);
        let mut der =
            Var::<kind::Real>::local(&format!("der({name})"), &der_unit, &format!("Time derivative of {name}"));
        if let Kind::Real { derivative_of, .. } = &mut der.decl.kind {
            *derivative_of = Some(index);
        }
        let der_pos = self.variables.len();
        let der = self.add(der);
        self.states.push((var_pos, der_pos));
        State { index, var, der }
    }

    /// Declares a continuous state that is a quadrature: a running integral
    /// (an accumulated energy, a charge count) that no derivative depends on,
    /// its own included. It is a state like any other for the FMI side and
    /// the model (`derivatives` gives its rate); an implicit integrator
    /// (TR-BDF2) leaves it out of its Newton iteration and integrates it from
    /// the converged stages, with the same formulas and error control. The
    /// declaration is checked at every Jacobian: a derivative that moves with
    /// a quadrature stops the step with an error naming its index.
    pub fn quadrature(&mut self, var: Var<kind::Real>) -> State {
        let s = self.state(var);
        self.quadratures.push(s.index);
        s
    }

    /// Declares that the rates (`Model::derivatives`) read `r`, a Real the
    /// unit computes itself (an output or a local written by
    /// `Model::outputs`) and which stays as it is over a Co-Simulation step:
    /// the framework computes the outputs at communication points (and when
    /// a get follows a set), never inside `fmi2DoStep`, so the integrator
    /// sees it constant over the step. The exact step of a linear unit
    /// (`Model::linear`) then takes it as such a constant, a coordinate of
    /// the step beside the inputs; without this declaration a rate that
    /// reads it is refused there (the probes see the unit's own Reals as
    /// NaN). piezo_stack's series current `i_p` is one: published at each
    /// communication point, integrated over the step into its charge. Panics
    /// on anything but a Real output or local that is not a state (a
    /// programming error of the unit, caught by its first test).
    pub fn held(&mut self, r: Real) {
        let d = self.find(r.into()).expect("held: the variable is declared before");
        assert!(
            matches!(d.causality, Causality::Output | Causality::Local) && matches!(d.kind, Kind::Real { .. }),
            "held: '{}' is not a Real output or local",
            d.name
        );
        let name = d.name.clone();
        let is_state = self.states.iter().any(|&(var, der)| {
            self.variables[var].value_reference == r.0 || self.variables[der].value_reference == r.0
        });
        assert!(!is_state, "held: '{name}' is a state or a state's derivative, which the step moves");
        assert!(!self.held.contains(&r), "held: '{name}' declared twice");
        self.held.push(r);
    }

    /// Declares how a record replays this source unit (see [`Replay`]).
    pub fn replay(&mut self, replay: Replay) {
        self.replay = Some(replay);
    }

    /// Declares the evidence the effect `name` leaves in a record (odd
    /// harmonics, switching with the sign of a rate, ...): the measured-data
    /// loop reads the record for these kinds and tries the effects whose
    /// signature it finds first. The effect must be declared on a variable
    /// (`Var::effect`); a signature of an undeclared effect panics when the
    /// description is written.
    pub fn signature(&mut self, name: &str, kinds: &[Signature]) {
        match self.signatures.iter_mut().find(|(n, _)| n == name) {
            Some((_, k)) => k.extend_from_slice(kinds),
            None => self.signatures.push((name.to_string(), kinds.to_vec())),
        }
    }

    /// Declares the unit's side of a power bond: its variables by quantity,
    /// `d.bond("electrode", BondDomain::Electrical, "...", &[("voltage", v_p.into()), ("current", i_p.into())])`.
    /// Panics on a variable not declared before or a quantity named twice.
    pub fn bond(&mut self, name: &str, domain: BondDomain, description: &str, members: &[(&'static str, VarRef)]) {
        assert!(self.bonds.iter().all(|b| b.name != name), "bond '{name}' declared twice");
        for (k, (quantity, r)) in members.iter().enumerate() {
            assert!(self.find(*r).is_some(), "bond '{name}': its {quantity} is not a declared variable");
            assert!(members[..k].iter().all(|(q, _)| q != quantity), "bond '{name}': {quantity} given twice");
        }
        self.bonds.push(Bond {
            name: name.to_string(),
            domain,
            description: description.to_string(),
            members: members.to_vec(),
        });
    }

    /// Declares `n` more event indicators and returns the index of the first.
    pub fn event_indicators(&mut self, n: usize) -> usize {
        let first = self.n_event_indicators;
        self.n_event_indicators += n;
        first
    }

    pub fn n_states(&self) -> usize {
        self.states.len()
    }

    /// The declaration behind a handle.
    pub fn find(&self, r: VarRef) -> Option<&Decl> {
        self.variables.iter().find(|d| var_ref(d) == r)
    }

    pub fn by_name(&self, name: &str) -> Option<&Decl> {
        self.variables.iter().find(|d| d.name == name)
    }
}

/// The `VarRef` of a declaration.
pub fn var_ref(d: &Decl) -> VarRef {
    match d.kind {
        Kind::Real { .. } => VarRef::Real(d.value_reference),
        Kind::Integer { .. } | Kind::Enumeration { .. } => VarRef::Integer(d.value_reference),
        Kind::Boolean { .. } => VarRef::Boolean(d.value_reference),
        Kind::String { .. } => VarRef::String(d.value_reference),
    }
}

/// "m/s/s" -> "m/s2", "J/s" -> "W", so derivative units are ones people write.
fn simplify_rate_unit(u: &str) -> String {
    match u {
        "m/s/s" => "m/s2".into(),
        "m/s2/s" => "m/s3".into(),
        "J/s" => "W".into(),
        "C/s" => "A".into(),
        "V/s" => "V/s".into(),
        "rad/s/s" => "rad/s2".into(),
        other => other.into(),
    }
}
