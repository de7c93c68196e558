//! The rule check of FMI 2.0 (standard section 2.2, mostly 2.2.7 "Definition
//! of Model Variables" and 2.2.8 "Definition of the Model Structure").
//!
//! [`check`] returns every violation found, each naming its subject: the
//! variable's name for rules about one variable, otherwise the element
//! (`CoSimulation`, `ModelStructure/Outputs`, `Unit "m"`, `SimpleType "T"`, ...).
//! [`Severity::Error`] marks what makes the description invalid according to
//! the standard or its schema; [`Severity::Warning`] what is allowed but odd.
//! [`Severity::Info`] is never a violation: it is the level of the findings
//! that report a check passed (`harness validate`), which share this type.

use std::collections::{BTreeMap, BTreeSet, HashMap, HashSet};
use std::fmt::Display;

use crate::{
    BaseType, Causality, DependencyKind, EnumerationType, Initial, ModelDescription, RealType, ScalarVariable,
    SimpleTypeKind, Unknown, Unknowns, Variability, VariableKind,
};

/// How bad a finding is, from a passed check up to a broken rule.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, serde::Serialize, serde::Deserialize)]
pub enum Severity {
    /// A check passed (never given by [`check`]).
    Info,
    Warning,
    Error,
}

/// One broken rule, naming the variable (or element) it concerns.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Violation {
    pub severity: Severity,
    /// The variable's name, or the element (e.g. `CoSimulation`) the rule is about.
    pub subject: String,
    pub message: String,
}

impl std::fmt::Display for Violation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let level = match self.severity {
            Severity::Info => "info",
            Severity::Warning => "warning",
            Severity::Error => "error",
        };
        write!(f, "{level}: {}: {}", self.subject, self.message)
    }
}

// ---------------------------------------------------------------------------
// The causality / variability / initial tables of section 2.2.7, as data.
// ---------------------------------------------------------------------------

/// The cases (A)–(E) of the standard's table "If initial is not present, its
/// value is defined by the following tables".
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InitialCase {
    /// default exact; possible: exact.
    A,
    /// default calculated; possible: approx, calculated.
    B,
    /// default calculated; possible: exact, approx, calculated.
    C,
    /// input: `initial` must not be given.
    D,
    /// independent: `initial` must not be given.
    E,
}

impl InitialCase {
    /// The default `initial`; `None` where `initial` must not be given.
    pub fn default_initial(self) -> Option<Initial> {
        match self {
            InitialCase::A => Some(Initial::Exact),
            InitialCase::B | InitialCase::C => Some(Initial::Calculated),
            InitialCase::D | InitialCase::E => None,
        }
    }

    /// The values `initial` may have; empty where it must not be given.
    pub fn allowed(self) -> &'static [Initial] {
        match self {
            InitialCase::A => &[Initial::Exact],
            InitialCase::B => &[Initial::Approx, Initial::Calculated],
            InitialCase::C => &[Initial::Exact, Initial::Approx, Initial::Calculated],
            InitialCase::D | InitialCase::E => &[],
        }
    }
}

/// The standard's reasons (a)–(e) why a causality/variability combination is
/// not allowed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NotAllowed {
    A,
    B,
    C,
    D,
    E,
}

impl NotAllowed {
    pub fn explanation(self) -> &'static str {
        match self {
            NotAllowed::A => {
                "(a) constant parameters, calculatedParameters and inputs make no sense: parameters \
                 and inputs are set from the environment, whereas a constant always has its value"
            }
            NotAllowed::B => {
                "(b) parameters and calculatedParameters do not depend on time, whereas discrete and \
                 continuous variables change during simulation"
            }
            NotAllowed::C => "(c) for an independent variable only variability=\"continuous\" makes sense",
            NotAllowed::D => {
                "(d) a fixed or tunable input is the same as a fixed or tunable parameter; only \
                 parameters shall be defined"
            }
            NotAllowed::E => {
                "(e) a fixed or tunable output is the same as a fixed or tunable calculatedParameter; \
                 only calculatedParameters shall be defined"
            }
        }
    }
}

/// One cell of the combination table.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Combination {
    Allowed(InitialCase),
    NotAllowed(NotAllowed),
}

/// The columns of [`COMBINATIONS`].
const VARIABILITIES: [Variability; 5] =
    [Variability::Constant, Variability::Fixed, Variability::Tunable, Variability::Discrete, Variability::Continuous];

// Short names so that the table below reads like the one in the standard.
const A: Combination = Combination::Allowed(InitialCase::A);
const B: Combination = Combination::Allowed(InitialCase::B);
const C: Combination = Combination::Allowed(InitialCase::C);
const D: Combination = Combination::Allowed(InitialCase::D);
const E: Combination = Combination::Allowed(InitialCase::E);
const NO_A: Combination = Combination::NotAllowed(NotAllowed::A);
const NO_B: Combination = Combination::NotAllowed(NotAllowed::B);
const NO_C: Combination = Combination::NotAllowed(NotAllowed::C);
const NO_D: Combination = Combination::NotAllowed(NotAllowed::D);
const NO_E: Combination = Combination::NotAllowed(NotAllowed::E);

/// FMI 2.0 section 2.2.7: the allowed causality/variability combinations and
/// their `initial` case; both tables of the standard merged into one.
#[rustfmt::skip]
const COMBINATIONS: [(Causality, [Combination; 5]); 6] = [
    //                               constant fixed  tunable discrete continuous
    (Causality::Parameter,           [NO_A,    A,     A,      NO_B,    NO_B]),
    (Causality::CalculatedParameter, [NO_A,    B,     B,      NO_B,    NO_B]),
    (Causality::Input,               [NO_A,    NO_D,  NO_D,   D,       D   ]),
    (Causality::Output,              [A,       NO_E,  NO_E,   C,       C   ]),
    (Causality::Local,               [A,       B,     B,      C,       C   ]),
    (Causality::Independent,         [NO_C,    NO_C,  NO_C,   NO_C,    E   ]),
];

/// The table cell for a causality/variability combination.
pub fn combination(causality: Causality, variability: Variability) -> Combination {
    let row =
        COMBINATIONS.iter().find(|(c, _)| *c == causality).map(|(_, row)| row).expect("every causality has a row");
    let column = VARIABILITIES.iter().position(|v| *v == variability).expect("every variability has a column");
    row[column]
}

/// The default `initial` of a combination; `None` where `initial` is not
/// defined (inputs, independent) or the combination is not allowed.
pub fn default_initial(causality: Causality, variability: Variability) -> Option<Initial> {
    match combination(causality, variability) {
        Combination::Allowed(case) => case.default_initial(),
        Combination::NotAllowed(_) => None,
    }
}

/// The variabilities allowed together with `causality`.
pub fn allowed_variabilities(causality: Causality) -> Vec<Variability> {
    VARIABILITIES.into_iter().filter(|&v| matches!(combination(causality, v), Combination::Allowed(_))).collect()
}

// ---------------------------------------------------------------------------
// The check.
// ---------------------------------------------------------------------------

/// Every violation of the standard's rules found in `md`.
pub fn check(md: &ModelDescription) -> Vec<Violation> {
    let ctx = Context::new(md);
    let mut out = Report::default();
    check_root(&ctx, &mut out);
    check_interfaces(&ctx, &mut out);
    check_unit_definitions(&ctx, &mut out);
    check_type_definitions(&ctx, &mut out);
    check_log_categories(&ctx, &mut out);
    check_default_experiment(&ctx, &mut out);
    check_names(&ctx, &mut out);
    for (i, v) in ctx.vars.iter().enumerate() {
        check_variable(&ctx, i, v, &mut out);
    }
    check_independent_count(&ctx, &mut out);
    check_value_references(&ctx, &mut out);
    check_model_structure(&ctx, &mut out);
    out.violations
}

#[derive(Default)]
struct Report {
    violations: Vec<Violation>,
}

impl Report {
    fn error(&mut self, subject: impl Into<String>, message: impl Into<String>) {
        self.push(Severity::Error, subject, message);
    }

    fn warning(&mut self, subject: impl Into<String>, message: impl Into<String>) {
        self.push(Severity::Warning, subject, message);
    }

    fn push(&mut self, severity: Severity, subject: impl Into<String>, message: impl Into<String>) {
        self.violations.push(Violation { severity, subject: subject.into(), message: message.into() });
    }
}

/// What several rules look up, computed once.
struct Context<'a> {
    md: &'a ModelDescription,
    vars: &'a [ScalarVariable],
    /// Unit name -> its display unit names (first definition of a name wins).
    units: HashMap<&'a str, Vec<&'a str>>,
    /// Whether the FMU provides only Co-Simulation (attributes "only for
    /// ModelExchange" must then be absent).
    cs_only: bool,
    /// 1-based indices that some variable's `derivative` attribute points to:
    /// the continuous-time states as far as the variables tell.
    derivative_targets: BTreeSet<u32>,
    /// 1-based indices of the states of the derivatives listed in
    /// `ModelStructure/Derivatives`: the continuous-time states as the
    /// ModelStructure defines them.
    listed_states: BTreeSet<u32>,
}

impl<'a> Context<'a> {
    fn new(md: &'a ModelDescription) -> Self {
        let vars = md.model_variables.variables.as_slice();
        let mut units: HashMap<&str, Vec<&str>> = HashMap::new();
        for unit in md.unit_definitions.iter().flat_map(|u| &u.units) {
            units
                .entry(unit.name.as_str())
                .or_insert_with(|| unit.display_units.iter().map(|d| d.name.as_str()).collect());
        }
        let in_range = |i: u32| i >= 1 && (i as usize) <= vars.len();
        let derivative_targets = vars.iter().filter_map(derivative_of).filter(|&i| in_range(i)).collect();
        let listed_states = unknowns(&md.model_structure.derivatives)
            .iter()
            .filter_map(|u| md.variable_at(u.index))
            .filter_map(derivative_of)
            .filter(|&i| in_range(i))
            .collect();
        Context {
            md,
            vars,
            units,
            cs_only: md.model_exchange.is_none() && md.co_simulation.is_some(),
            derivative_targets,
            listed_states,
        }
    }

    fn var(&self, index: u32) -> Option<&'a ScalarVariable> {
        self.md.variable_at(index)
    }

    /// How rules name the variable at a 1-based index.
    fn subject(&self, index: u32) -> String {
        match self.var(index) {
            Some(v) => var_subject(index, v),
            None => format!("ScalarVariable {index}"),
        }
    }

    fn range_text(&self) -> String {
        match self.vars.len() {
            0 => "there are no ScalarVariables".to_string(),
            n => format!("valid indices are 1..={n}"),
        }
    }
}

fn var_subject(index: u32, v: &ScalarVariable) -> String {
    if v.name.is_empty() {
        format!("ScalarVariable {index}")
    } else {
        v.name.clone()
    }
}

fn derivative_of(v: &ScalarVariable) -> Option<u32> {
    match &v.kind {
        VariableKind::Real(r) => r.derivative,
        _ => None,
    }
}

fn unknowns(list: &Option<Unknowns>) -> &[Unknown] {
    list.as_ref().map_or(&[], |l| l.unknowns.as_slice())
}

fn quoted_list<T: Display>(items: impl IntoIterator<Item = T>) -> String {
    let items: Vec<String> = items.into_iter().map(|i| format!("\"{i}\"")).collect();
    match items.len() {
        0 => "none".to_string(),
        1 => items[0].clone(),
        n => format!("{} or {}", items[..n - 1].join(", "), items[n - 1]),
    }
}

fn is_c_identifier(s: &str) -> bool {
    let mut chars = s.chars();
    matches!(chars.next(), Some(c) if c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}

// --- fmiModelDescription --------------------------------------------------

fn check_root(ctx: &Context, out: &mut Report) {
    let md = ctx.md;
    let root = "fmiModelDescription";
    if md.fmi_version != "2.0" {
        out.error(
            root,
            format!("fmiVersion is \"{}\"; an FMI 2.0 description must say fmiVersion=\"2.0\"", md.fmi_version),
        );
    }
    if md.model_name.is_empty() {
        out.error(root, "modelName is missing or empty; it is required (the model's name in its modelling tool)");
    }
    if md.guid.is_empty() {
        out.error(root, "guid is missing or empty; it is required and must match the GUID compiled into the binary");
    }
    if let Some(convention) = &md.variable_naming_convention {
        if convention != "flat" && convention != "structured" {
            out.error(
                root,
                format!("variableNamingConvention=\"{convention}\" is not defined; use \"flat\" or \"structured\""),
            );
        }
    }
    // The schema requires at least one element in every list element present.
    if md.model_variables.variables.is_empty() {
        out.error("ModelVariables", "has no ScalarVariable; the schema requires at least one");
    }
    if md.unit_definitions.as_ref().is_some_and(|u| u.units.is_empty()) {
        out.error("UnitDefinitions", "is empty; the schema requires at least one Unit, or leave the element out");
    }
    if md.type_definitions.as_ref().is_some_and(|t| t.simple_types.is_empty()) {
        out.error("TypeDefinitions", "is empty; the schema requires at least one SimpleType, or leave the element out");
    }
    if md.log_categories.as_ref().is_some_and(|l| l.categories.is_empty()) {
        out.error("LogCategories", "is empty; the schema requires at least one Category, or leave the element out");
    }
    let structure = &md.model_structure;
    for (name, list) in [
        ("ModelStructure/Outputs", &structure.outputs),
        ("ModelStructure/Derivatives", &structure.derivatives),
        ("ModelStructure/InitialUnknowns", &structure.initial_unknowns),
    ] {
        if list.as_ref().is_some_and(|l| l.unknowns.is_empty()) {
            out.error(name, "is empty; the schema requires at least one Unknown, or leave the element out");
        }
    }
}

// --- ModelExchange / CoSimulation ----------------------------------------

fn check_interfaces(ctx: &Context, out: &mut Report) {
    let md = ctx.md;
    if md.model_exchange.is_none() && md.co_simulation.is_none() {
        out.error(
            "fmiModelDescription",
            "has neither ModelExchange nor CoSimulation; at least one must be present to say what kind of FMU this is",
        );
    }
    let identifiers = [
        md.model_exchange.as_ref().map(|me| ("ModelExchange", &me.model_identifier)),
        md.co_simulation.as_ref().map(|cs| ("CoSimulation", &cs.model_identifier)),
    ];
    for (element, id) in identifiers.into_iter().flatten() {
        if !is_c_identifier(id) {
            out.error(
                element,
                format!(
                    "modelIdentifier=\"{id}\" is not a valid C identifier; it prefixes the C function names and \
                     names the binary, so use letters, digits and '_' only, not starting with a digit"
                ),
            );
        }
    }
    if let Some(cs) = &md.co_simulation {
        if cs.can_serialize_fmu_state == Some(true) && cs.can_get_and_set_fmu_state != Some(true) {
            out.error(
                "CoSimulation",
                "canSerializeFMUstate=\"true\" requires canGetAndSetFMUstate=\"true\" (a state can only be \
                 serialized if it can be got); set canGetAndSetFMUstate or drop canSerializeFMUstate",
            );
        }
    }
}

// --- UnitDefinitions ------------------------------------------------------

fn check_unit_definitions(ctx: &Context, out: &mut Report) {
    let mut seen = HashSet::new();
    for unit in ctx.md.unit_definitions.iter().flat_map(|u| &u.units) {
        let subject = format!("Unit \"{}\"", unit.name);
        if !seen.insert(unit.name.as_str()) {
            out.error(&subject, "is defined more than once; unit names must be unique in UnitDefinitions");
        }
        let mut display = HashSet::new();
        for d in &unit.display_units {
            if !display.insert(d.name.as_str()) {
                out.error(
                    &subject,
                    format!(
                        "has DisplayUnit \"{}\" more than once; display unit names must be unique within a Unit",
                        d.name
                    ),
                );
            }
        }
    }
}

/// Rules for a `unit` / `displayUnit` pair of a variable or SimpleType.
/// `display_unit` is only what the element itself declares.
fn check_unit_use(ctx: &Context, subject: &str, unit: Option<&str>, display_unit: Option<&str>, out: &mut Report) {
    if let Some(unit) = unit {
        if !ctx.units.contains_key(unit) {
            out.error(
                subject,
                format!("unit \"{unit}\" is not defined; add <Unit name=\"{unit}\"> to UnitDefinitions"),
            );
        }
    }
    let Some(display) = display_unit else { return };
    match unit {
        None => out.error(
            subject,
            format!("displayUnit \"{display}\" is given without a unit; the standard makes this an error, give the unit too"),
        ),
        Some(unit) => match ctx.units.get(unit) {
            // An undefined unit is reported above.
            None => {}
            Some(displays) if displays.contains(&display) => {}
            Some(displays) => out.warning(
                subject,
                format!(
                    "displayUnit \"{display}\" is not a DisplayUnit of unit \"{unit}\" (defined: {}), so importers \
                     ignore it; add <DisplayUnit name=\"{display}\"> to that Unit",
                    quoted_list(displays)
                ),
            ),
        },
    }
}

// --- TypeDefinitions ------------------------------------------------------

fn check_type_definitions(ctx: &Context, out: &mut Report) {
    let mut seen = HashSet::new();
    for t in ctx.md.type_definitions.iter().flat_map(|t| &t.simple_types) {
        let subject = format!("SimpleType \"{}\"", t.name);
        if !seen.insert(t.name.as_str()) {
            out.error(&subject, "is defined more than once; SimpleType names must be unique");
        }
        if ctx.md.variable(&t.name).is_some() {
            out.error(&subject, "has the name of a ScalarVariable; type names must differ from all variable names");
        }
        match &t.kind {
            SimpleTypeKind::Real(r) => {
                check_unit_use(ctx, &subject, r.unit.as_deref(), r.display_unit.as_deref(), out);
                check_min_max(&subject, r.min, r.max, out);
            }
            SimpleTypeKind::Integer(i) => check_min_max(&subject, i.min, i.max, out),
            SimpleTypeKind::Boolean | SimpleTypeKind::String => {}
            SimpleTypeKind::Enumeration(e) => check_enumeration_type(&subject, e, out),
        }
    }
}

fn check_enumeration_type(subject: &str, e: &EnumerationType, out: &mut Report) {
    if e.items.is_empty() {
        out.error(subject, "Enumeration has no Item; at least one is required");
    }
    let mut values = HashMap::new();
    let mut names = HashSet::new();
    for item in &e.items {
        if let Some(first) = values.insert(item.value, item.name.as_str()) {
            out.error(
                subject,
                format!(
                    "Items \"{first}\" and \"{}\" both have value {}; item values must be unique so that names and values map one to one",
                    item.name, item.value
                ),
            );
        }
        if !names.insert(item.name.as_str()) {
            out.error(subject, format!("Item name \"{}\" occurs more than once; item names must be unique", item.name));
        }
    }
}

fn check_min_max<T: PartialOrd + Display>(subject: &str, min: Option<T>, max: Option<T>, out: &mut Report) {
    if let (Some(min), Some(max)) = (min, max) {
        if min > max {
            out.error(subject, format!("min={min} is greater than max={max}; min must be <= max"));
        }
    }
}

/// `start` within `[min, max]`, min <= max, for the effective bounds.
fn check_bounds<T: PartialOrd + Display + Copy>(
    subject: &str,
    min: Option<T>,
    max: Option<T>,
    start: Option<T>,
    out: &mut Report,
) {
    check_min_max(subject, min, max, out);
    let Some(start) = start else { return };
    if let Some(min) = min {
        if start < min {
            out.error(subject, format!("start={start} is below min={min}; the start value must lie within [min, max]"));
        }
    }
    if let Some(max) = max {
        if start > max {
            out.error(subject, format!("start={start} is above max={max}; the start value must lie within [min, max]"));
        }
    }
}

// --- LogCategories, DefaultExperiment --------------------------------------

fn check_log_categories(ctx: &Context, out: &mut Report) {
    let mut seen = HashSet::new();
    for c in ctx.md.log_categories.iter().flat_map(|l| &l.categories) {
        if !seen.insert(c.name.as_str()) {
            out.error(format!("Category \"{}\"", c.name), "is listed more than once; category names must be unique");
        }
    }
}

fn check_default_experiment(ctx: &Context, out: &mut Report) {
    let Some(de) = &ctx.md.default_experiment else {
        return;
    };
    let subject = "DefaultExperiment";
    for (name, value) in [
        ("startTime", de.start_time),
        ("stopTime", de.stop_time),
        ("tolerance", de.tolerance),
        ("stepSize", de.step_size),
    ] {
        if let Some(v) = value.filter(|v| !v.is_finite()) {
            out.error(subject, format!("{name}={v} is not a finite number"));
        }
    }
    if let (Some(start), Some(stop)) = (de.start_time, de.stop_time) {
        if stop < start {
            out.warning(
                subject,
                format!("stopTime={stop} is before startTime={start}; stopTime should be >= startTime"),
            );
        }
    }
    if let Some(tolerance) = de.tolerance {
        if tolerance <= 0.0 {
            out.warning(subject, format!("tolerance={tolerance} is not positive; a relative tolerance must be > 0"));
        }
    }
    if let Some(step) = de.step_size {
        if step <= 0.0 {
            out.warning(subject, format!("stepSize={step} is not positive; a step size must be > 0"));
        }
    }
}

// --- Variable names ---------------------------------------------------------

fn check_names(ctx: &Context, out: &mut Report) {
    let flat = ctx.md.variable_naming_convention.as_deref().is_none_or(|c| c == "flat");
    let mut first_index: HashMap<&str, u32> = HashMap::new();
    for (i, v) in ctx.vars.iter().enumerate() {
        let index = i as u32 + 1;
        let subject = var_subject(index, v);
        if v.name.is_empty() {
            out.error(&subject, "has an empty name; names must be unique, non-empty strings");
            continue;
        }
        if let Some(first) = first_index.get(v.name.as_str()) {
            out.error(
                &subject,
                format!(
                    "ScalarVariable {index} has the same name as ScalarVariable {first}; variable names must be unique"
                ),
            );
        } else {
            first_index.insert(&v.name, index);
        }
        // "flat" names are xs:normalizedString.
        if flat && v.name.contains(['\r', '\n', '\t']) {
            out.error(
                &subject,
                "name contains a carriage return, line feed or tab, which variableNamingConvention=\"flat\" forbids",
            );
        }
    }
}

// --- One variable -----------------------------------------------------------

fn check_variable(ctx: &Context, i: usize, v: &ScalarVariable, out: &mut Report) {
    let index = i as u32 + 1;
    let subject = var_subject(index, v);
    let subject = subject.as_str();
    check_combination(v, subject, out);
    check_start(v, subject, out);
    if v.variability() == Variability::Continuous && !matches!(v.kind, VariableKind::Real(_)) {
        let given = if v.variability.is_none() { " (variability not given, which means continuous)" } else { "" };
        out.error(
            subject,
            format!(
                "is of type {} with variability=\"continuous\"{given}; only Real variables can be continuous, \
                 give variability=\"discrete\" (or fixed, tunable, constant)",
                v.kind.element_name()
            ),
        );
    }
    if v.causality == Causality::Independent && !matches!(v.kind, VariableKind::Real(_)) {
        out.error(
            subject,
            format!("is independent but {}; the independent variable must be Real", v.kind.element_name()),
        );
    }
    check_declared_type(ctx, v, subject, out);
    check_type_attributes(ctx, index, v, subject, out);
    check_model_exchange_only_attributes(ctx, index, v, subject, out);
}

fn check_combination(v: &ScalarVariable, subject: &str, out: &mut Report) {
    let causality = v.causality.as_str();
    let variability = v.variability().as_str();
    match combination(v.causality, v.variability()) {
        Combination::NotAllowed(reason) => {
            let given = if v.variability.is_none() { " (not given, so continuous)" } else { "" };
            out.error(
                subject,
                format!(
                    "causality=\"{causality}\" with variability=\"{variability}\"{given} is not allowed: {}; \
                     with causality=\"{causality}\" the variability must be {}",
                    reason.explanation(),
                    quoted_list(allowed_variabilities(v.causality).iter().map(|v| v.as_str())),
                ),
            );
        }
        Combination::Allowed(case) => {
            let Some(initial) = v.initial else { return };
            if case.allowed().is_empty() {
                out.error(
                    subject,
                    format!(
                        "has initial=\"{}\", but initial must not be given for causality=\"{causality}\"; remove it",
                        initial.as_str()
                    ),
                );
            } else if !case.allowed().contains(&initial) {
                out.error(
                    subject,
                    format!(
                        "initial=\"{}\" is not allowed for causality=\"{causality}\", variability=\"{variability}\"; \
                         allowed is {} (default \"{}\")",
                        initial.as_str(),
                        quoted_list(case.allowed().iter().map(|i| i.as_str())),
                        case.default_initial().map_or("none", Initial::as_str),
                    ),
                );
            }
        }
    }
}

/// Section 2.2.7, `initial` and `start`: exact/approx and inputs need a start
/// value; calculated variables and the independent variable must not have one.
fn check_start(v: &ScalarVariable, subject: &str, out: &mut Report) {
    let has_start = v.kind.has_start();
    if let VariableKind::Real(r) = &v.kind {
        if let Some(x) = r.start.filter(|x| x.is_nan()) {
            out.error(subject, format!("start={x} is not a number; a Real start value must be a number"));
        }
    }
    let defaulted = if v.initial.is_none() { " (the default for this causality and variability)" } else { "" };
    match v.causality {
        Causality::Input if !has_start => {
            out.error(subject, "is an input without a start value; inputs must have one (used until the input is set)");
        }
        Causality::Independent if has_start => {
            out.error(subject, "is the independent variable and has a start value; it must not have one (startTime sets it)");
        }
        Causality::Input | Causality::Independent => {}
        _ => match v.initial() {
            Some(initial @ (Initial::Exact | Initial::Approx)) if !has_start => out.error(
                subject,
                format!(
                    "has initial=\"{}\"{defaulted} but no start value; give a start value or use initial=\"calculated\" where allowed",
                    initial.as_str()
                ),
            ),
            Some(Initial::Calculated) if has_start => out.error(
                subject,
                format!(
                    "has initial=\"calculated\"{defaulted} and a start value; a calculated variable must not have a \
                     start value, remove it or use initial=\"exact\"/\"approx\" where allowed"
                ),
            ),
            _ => {}
        },
    }
}

fn check_declared_type(ctx: &Context, v: &ScalarVariable, subject: &str, out: &mut Report) {
    if let VariableKind::Enumeration(e) = &v.kind {
        if e.declared_type.is_empty() {
            out.error(
                subject,
                "is an Enumeration without declaredType; it is required and must name an Enumeration SimpleType",
            );
            return;
        }
    }
    let Some(name) = v.kind.declared_type() else {
        return;
    };
    let element = v.kind.element_name();
    match ctx.md.simple_type(name) {
        None => out.error(
            subject,
            format!("declaredType \"{name}\" is not defined; add a SimpleType \"{name}\" with a <{element}> element to TypeDefinitions"),
        ),
        Some(t) if t.kind.element_name() != element => out.error(
            subject,
            format!(
                "is of type {element} but its declaredType \"{name}\" defines {}; the SimpleType must be of the same type",
                t.kind.element_name()
            ),
        ),
        Some(_) => {}
    }
}

fn check_type_attributes(ctx: &Context, index: u32, v: &ScalarVariable, subject: &str, out: &mut Report) {
    let declared = v.kind.declared_type().and_then(|n| ctx.md.simple_type(n)).map(|t| &t.kind);
    match &v.kind {
        VariableKind::Real(r) => {
            let base = match declared {
                Some(SimpleTypeKind::Real(t)) => t,
                _ => &RealType::default(),
            };
            // An attribute of the variable overrides the one of its declared type.
            let unit = r.unit.as_deref().or(base.unit.as_deref());
            check_unit_use(ctx, subject, unit, r.display_unit.as_deref(), out);
            check_bounds(subject, r.min.or(base.min), r.max.or(base.max), r.start, out);
            if let Some(d) = r.derivative {
                match ctx.var(d) {
                    None => out.error(
                        subject,
                        format!(
                            "derivative=\"{d}\" is not a ScalarVariable index ({}); it must point to the state",
                            ctx.range_text()
                        ),
                    ),
                    Some(state) if !matches!(state.kind, VariableKind::Real(_)) => out.error(
                        subject,
                        format!(
                            "derivative=\"{d}\" points to \"{}\" of type {}; the state must be Real",
                            state.name,
                            state.kind.element_name()
                        ),
                    ),
                    Some(_) if d == index => {
                        out.error(
                            subject,
                            format!("derivative=\"{d}\" points to the variable itself; it must point to the state"),
                        );
                    }
                    Some(_) => {}
                }
            }
        }
        VariableKind::Integer(int) => {
            let (min, max) = match declared {
                Some(SimpleTypeKind::Integer(t)) => (int.min.or(t.min), int.max.or(t.max)),
                _ => (int.min, int.max),
            };
            check_bounds(subject, min, max, int.start, out);
        }
        VariableKind::Enumeration(e) => {
            check_bounds(subject, e.min, e.max, e.start, out);
            let Some(SimpleTypeKind::Enumeration(t)) = declared else {
                return;
            };
            let values: Vec<i32> = t.items.iter().map(|i| i.value).collect();
            if let Some(start) = e.start {
                if !values.contains(&start) {
                    out.error(
                        subject,
                        format!(
                            "start={start} is not a value of enumeration \"{}\" (values: {values:?})",
                            e.declared_type
                        ),
                    );
                }
            }
            // The standard's own example (2.2.7, min/max) uses bounds between
            // item values, so this is only odd, not wrong.
            for (name, bound) in [("min", e.min), ("max", e.max)] {
                if let Some(bound) = bound.filter(|b| !values.contains(b)) {
                    out.warning(
                        subject,
                        format!(
                            "{name}={bound} is not a value of enumeration \"{}\" (values: {values:?})",
                            e.declared_type
                        ),
                    );
                }
            }
        }
        VariableKind::Boolean(_) | VariableKind::String(_) => {}
    }
}

/// `reinit` and `canHandleMultipleSetPerTimeInstant` are "only for
/// ModelExchange": absent in a Co-Simulation-only FMU, and only on
/// continuous-time states / inputs respectively.
fn check_model_exchange_only_attributes(
    ctx: &Context,
    index: u32,
    v: &ScalarVariable,
    subject: &str,
    out: &mut Report,
) {
    if let VariableKind::Real(r) = &v.kind {
        if r.reinit.is_some() {
            if ctx.cs_only {
                out.error(subject, "has reinit, which must not be present in a Co-Simulation-only FMU; remove it");
            } else if !ctx.derivative_targets.contains(&index) {
                out.error(
                    subject,
                    "has reinit but is not a continuous-time state (no derivative points to it); remove it",
                );
            }
        }
    }
    if v.can_handle_multiple_set_per_time_instant.is_some() {
        if ctx.cs_only {
            out.error(
                subject,
                "has canHandleMultipleSetPerTimeInstant, which must not be present in a Co-Simulation-only FMU; remove it",
            );
        } else if v.causality != Causality::Input {
            out.error(subject, "has canHandleMultipleSetPerTimeInstant, which is only for inputs; remove it");
        }
    }
}

fn check_independent_count(ctx: &Context, out: &mut Report) {
    let mut first = None;
    for (i, v) in ctx.vars.iter().enumerate() {
        if v.causality != Causality::Independent {
            continue;
        }
        match first {
            None => first = Some(v.name.as_str()),
            Some(first) => out.error(
                var_subject(i as u32 + 1, v),
                format!("is a second independent variable (\"{first}\" is one already); at most one variable may be independent"),
            ),
        }
    }
}

// --- Value references and aliases -------------------------------------------

/// Section 2.2.7: a value reference is unique per base type except for alias
/// variables. Aliases are allowed but worth a warning; they are an error where
/// the standard's alias restrictions are broken: two settable variables
/// (parameters, inputs) or a settable and the independent variable, more than
/// one non-constant start value, constants aliased to non-constants or with
/// different start values.
fn check_value_references(ctx: &Context, out: &mut Report) {
    let mut groups: BTreeMap<(BaseType, u32), Vec<u32>> = BTreeMap::new();
    for (i, v) in ctx.vars.iter().enumerate() {
        groups.entry((v.kind.base_type(), v.value_reference)).or_default().push(i as u32 + 1);
    }
    for ((base, vr), members) in groups.into_iter().filter(|(_, m)| m.len() > 1) {
        let var = |i: u32| ctx.var(i).expect("member indices are in range");
        let settable = |v: &ScalarVariable| match v.causality {
            Causality::Input => true,
            Causality::Parameter => v.variability() != Variability::Constant,
            _ => false,
        };
        let constant = |v: &ScalarVariable| v.variability() == Variability::Constant;
        let any_non_constant = members.iter().any(|&i| !constant(var(i)));
        let mut first_settable: Option<u32> = None;
        let mut first_start: Option<u32> = None;
        let mut first_constant: Option<u32> = None;
        let mut independent: Option<u32> =
            members.iter().copied().find(|&i| var(i).causality == Causality::Independent);
        for (n, &i) in members.iter().enumerate() {
            let v = var(i);
            let subject = ctx.subject(i);
            let mut problems = Vec::new();
            if settable(v) {
                if let Some(other) = first_settable {
                    problems.push(format!(
                        "it and \"{}\" can both be set (parameter or input), so they cannot be aliases",
                        var(other).name
                    ));
                } else if let Some(ind) = independent.take() {
                    problems.push(format!(
                        "it can be set and \"{}\" is the independent variable, so they cannot be aliases",
                        var(ind).name
                    ));
                }
                first_settable.get_or_insert(i);
            }
            if constant(v) {
                if any_non_constant {
                    problems.push("it is constant and a constant can only be aliased to other constants".to_string());
                } else if let Some(other) = first_constant {
                    if start_text(var(other)) != start_text(v) {
                        problems.push(format!(
                            "aliased constants must have identical start values, but \"{}\" differs",
                            var(other).name
                        ));
                    }
                }
                first_constant.get_or_insert(i);
            } else if v.kind.has_start() {
                if let Some(other) = first_start {
                    problems.push(format!(
                        "it and \"{}\" both have a start value; at most one non-constant variable of an alias set may have one",
                        var(other).name
                    ));
                }
                first_start.get_or_insert(i);
            }
            let others: Vec<String> =
                members.iter().filter(|&&m| m != i).map(|&m| format!("\"{}\"", var(m).name)).collect();
            let shared = format!("shares {base:?} valueReference {vr} with {}", others.join(", "));
            if !problems.is_empty() {
                out.error(
                    &subject,
                    format!("{shared}, but {}; give it its own valueReference", problems.join("; and ")),
                );
            } else if n > 0 {
                out.warning(&subject, format!("{shared} (alias variables); make sure this aliasing is intended"));
            }
        }
    }
}

fn start_text(v: &ScalarVariable) -> Option<String> {
    match &v.kind {
        VariableKind::Real(r) => r.start.map(|s| s.to_string()),
        VariableKind::Integer(i) => i.start.map(|s| s.to_string()),
        VariableKind::Boolean(b) => b.start.map(|s| s.to_string()),
        VariableKind::String(s) => s.start.clone(),
        VariableKind::Enumeration(e) => e.start.map(|s| s.to_string()),
    }
}

// --- ModelStructure -----------------------------------------------------------

/// Which list an Unknown is in: decides which variables are its knowns.
#[derive(Clone, Copy, PartialEq, Eq)]
enum List {
    Outputs,
    Derivatives,
    InitialUnknowns,
}

impl List {
    fn path(self) -> &'static str {
        match self {
            List::Outputs => "ModelStructure/Outputs",
            List::Derivatives => "ModelStructure/Derivatives",
            List::InitialUnknowns => "ModelStructure/InitialUnknowns",
        }
    }
}

fn check_model_structure(ctx: &Context, out: &mut Report) {
    let structure = &ctx.md.model_structure;
    for (list, unknowns) in [
        (List::Outputs, &structure.outputs),
        (List::Derivatives, &structure.derivatives),
        (List::InitialUnknowns, &structure.initial_unknowns),
    ] {
        for u in self::unknowns(unknowns) {
            check_unknown(ctx, list, u, out);
        }
    }
    check_outputs(ctx, out);
    check_derivatives(ctx, out);
    check_initial_unknowns(ctx, out);
}

/// Rules for one `<Unknown>`: index and dependencies in range,
/// dependenciesKind consistent with dependencies, dependencies only on knowns.
fn check_unknown(ctx: &Context, list: List, u: &Unknown, out: &mut Report) {
    let Some(unknown) = ctx.var(u.index) else {
        out.error(
            list.path(),
            format!("Unknown index=\"{}\" is not a ScalarVariable index ({})", u.index, ctx.range_text()),
        );
        return;
    };
    let subject = ctx.subject(u.index);
    let in_list = format!("in {}", list.path());

    if let Some(kinds) = &u.dependencies_kind {
        match &u.dependencies {
            None => out.error(
                &subject,
                format!("{in_list}: dependenciesKind is given without dependencies; give dependencies with one index per kind"),
            ),
            Some(deps) if deps.len() != kinds.len() => out.error(
                &subject,
                format!(
                    "{in_list}: dependencies has {} entries but dependenciesKind has {}; they must have the same length",
                    deps.len(),
                    kinds.len()
                ),
            ),
            Some(_) => {}
        }
        for kind in kinds {
            let allowed = if list == List::InitialUnknowns {
                // Only dependent and constant for Initialization Mode.
                matches!(kind, DependencyKind::Dependent | DependencyKind::Constant)
            } else {
                true
            };
            if !allowed {
                out.error(
                    &subject,
                    format!("{in_list}: dependenciesKind \"{}\" is not allowed in InitialUnknowns; use \"dependent\" or \"constant\"", kind.as_str()),
                );
            } else if *kind != DependencyKind::Dependent && !matches!(unknown.kind, VariableKind::Real(_)) {
                out.error(
                    &subject,
                    format!(
                        "{in_list}: dependenciesKind \"{}\" is only for Real unknowns, this is {}; use \"dependent\"",
                        kind.as_str(),
                        unknown.kind.element_name()
                    ),
                );
            }
        }
    }

    let Some(deps) = &u.dependencies else { return };
    if deps.windows(2).any(|w| w[0] >= w[1]) {
        out.warning(
            &subject,
            format!(
                "{in_list}: dependencies {deps:?} are not in ascending order without repeats, as the standard asks"
            ),
        );
    }
    for &d in deps {
        let Some(known) = ctx.var(d) else {
            out.error(
                &subject,
                format!("{in_list}: dependency {d} is not a ScalarVariable index ({})", ctx.range_text()),
            );
            continue;
        };
        let is_known = match known.causality {
            Causality::Input | Causality::Independent => true,
            _ if list == List::InitialUnknowns => known.initial() == Some(Initial::Exact),
            _ => ctx.derivative_targets.contains(&d),
        };
        if !is_known {
            let knowns = if list == List::InitialUnknowns {
                "inputs, variables with initial=\"exact\" and the independent variable"
            } else {
                "inputs, continuous-time states (variables a derivative attribute points to) and the independent variable"
            };
            out.error(
                &subject,
                format!(
                    "{in_list}: depends on \"{}\" (index {d}), which is not a known here; the knowns are {knowns}",
                    known.name
                ),
            );
        }
    }
}

/// Indices listed more than once in a list.
fn report_duplicates(ctx: &Context, list: List, indices: &[u32], out: &mut Report) {
    let mut seen = HashSet::new();
    for &i in indices {
        if !seen.insert(i) {
            out.error(ctx.subject(i), format!("is listed more than once in {}; list it once", list.path()));
        }
    }
}

/// Indices of a list that refer to variables (out-of-range ones are reported
/// by `check_unknown`).
fn valid_indices(ctx: &Context, list: &Option<Unknowns>) -> Vec<u32> {
    unknowns(list).iter().map(|u| u.index).filter(|&i| ctx.var(i).is_some()).collect()
}

/// Outputs lists exactly the variables with causality output. The standard
/// leaves their order to the exporting tool; a different order than
/// ModelVariables is reported as a warning.
fn check_outputs(ctx: &Context, out: &mut Report) {
    let list = List::Outputs;
    let listed = valid_indices(ctx, &ctx.md.model_structure.outputs);
    report_duplicates(ctx, list, &listed, out);
    let expected: Vec<u32> =
        (1..=ctx.vars.len() as u32).filter(|&i| ctx.var(i).is_some_and(|v| v.causality == Causality::Output)).collect();
    for &i in &expected {
        if !listed.contains(&i) {
            out.error(
                ctx.subject(i),
                "has causality=\"output\" but is not listed in ModelStructure/Outputs; every output must be",
            );
        }
    }
    for &i in &listed {
        let v = ctx.var(i).expect("valid index");
        if v.causality != Causality::Output {
            out.error(
                ctx.subject(i),
                format!(
                    "is listed in ModelStructure/Outputs but has causality=\"{}\"; only outputs belong there",
                    v.causality.as_str()
                ),
            );
        }
    }
    // ModelVariables order is ascending index order (duplicates reported above).
    let mut unique = Vec::new();
    for &i in &listed {
        if !unique.contains(&i) {
            unique.push(i);
        }
    }
    let mut sorted = unique.clone();
    sorted.sort_unstable();
    if unique != sorted {
        out.warning(
            list.path(),
            format!(
                "lists the outputs in the order {unique:?}, not in ModelVariables order {sorted:?}; the standard \
                 leaves the order to the exporter, but it defines the output vector, so keep ModelVariables order"
            ),
        );
    }
}

/// Derivatives: every entry has a `derivative` attribute, its state is local
/// or output; a variable with a `derivative` attribute that is not listed is
/// odd (it may be the derivative of an input or output).
fn check_derivatives(ctx: &Context, out: &mut Report) {
    let list = List::Derivatives;
    let listed = valid_indices(ctx, &ctx.md.model_structure.derivatives);
    report_duplicates(ctx, list, &listed, out);
    for &i in &listed {
        let v = ctx.var(i).expect("valid index");
        match derivative_of(v) {
            None => out.error(
                ctx.subject(i),
                "is listed in ModelStructure/Derivatives but has no derivative attribute; give it derivative=\"<index of its state>\"",
            ),
            Some(s) => {
                if let Some(state) = ctx.var(s) {
                    if !matches!(state.causality, Causality::Local | Causality::Output) {
                        out.error(
                            ctx.subject(s),
                            format!(
                                "is a continuous-time state (of \"{}\") with causality=\"{}\"; a state must be local or output",
                                v.name,
                                state.causality.as_str()
                            ),
                        );
                    }
                }
            }
        }
    }
    // A Co-Simulation FMU need not expose its derivatives at all.
    if ctx.cs_only && ctx.md.model_structure.derivatives.is_none() {
        return;
    }
    for (i, v) in ctx.vars.iter().enumerate() {
        let index = i as u32 + 1;
        if derivative_of(v).is_some() && !listed.contains(&index) {
            out.warning(
                var_subject(index, v),
                "has a derivative attribute but is not listed in ModelStructure/Derivatives; list it if it is a state derivative",
            );
        }
    }
}

/// InitialUnknowns lists exactly: outputs with initial approx/calculated, all
/// calculatedParameters, and the states and derivatives of
/// ModelStructure/Derivatives with initial approx/calculated; sorted by index.
fn check_initial_unknowns(ctx: &Context, out: &mut Report) {
    let list = List::InitialUnknowns;
    let listed = valid_indices(ctx, &ctx.md.model_structure.initial_unknowns);
    report_duplicates(ctx, list, &listed, out);

    let not_exact = |v: &ScalarVariable| matches!(v.initial(), Some(Initial::Approx | Initial::Calculated));
    let mut expected: BTreeMap<u32, &str> = BTreeMap::new();
    for (i, v) in ctx.vars.iter().enumerate() {
        let index = i as u32 + 1;
        if v.causality == Causality::Output && not_exact(v) {
            expected.insert(index, "it is an output with initial approx or calculated");
        }
        if v.causality == Causality::CalculatedParameter {
            expected.insert(index, "it is a calculatedParameter");
        }
    }
    for u in unknowns(&ctx.md.model_structure.derivatives) {
        if ctx.var(u.index).is_some_and(not_exact) {
            expected.entry(u.index).or_insert("it is a state derivative with initial approx or calculated");
        }
    }
    for &s in &ctx.listed_states {
        if ctx.var(s).is_some_and(not_exact) {
            expected.entry(s).or_insert("it is a continuous-time state with initial approx or calculated");
        }
    }

    for (&i, why) in &expected {
        if !listed.contains(&i) {
            out.error(ctx.subject(i), format!("is not listed in ModelStructure/InitialUnknowns, but must be: {why}"));
        }
    }
    for &i in &listed {
        if !expected.contains_key(&i) {
            out.error(
                ctx.subject(i),
                "is listed in ModelStructure/InitialUnknowns but is none of: output or state or state derivative with \
                 initial approx/calculated, calculatedParameter; remove it",
            );
        }
    }
    if listed.windows(2).any(|w| w[0] > w[1]) {
        let mut sorted = listed.clone();
        sorted.sort_unstable();
        out.error(
            list.path(),
            format!("lists {listed:?}; InitialUnknowns must be sorted by ScalarVariable index: {sorted:?}"),
        );
    }
}
