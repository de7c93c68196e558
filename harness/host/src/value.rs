//! Start values: the one type of what the harness sets before
//! initialization (a scenario's parameters, `--set`, an SSP binding,
//! `validate --set`, a repacked FMU's starts), and the one rule that reads a
//! value as written against the variable it is for ([`resolve`]):
//!
//! - Real: a number;
//! - Integer: a whole number (32-bit); a mode switch (an Integer with named
//!   items, docs/annotations.md) also takes an item by name;
//! - Boolean: `true` or `false`;
//! - String: the text (command-line text loses surrounding double quotes);
//! - Enumeration: an item by name, or by number (its value).
//!
//! A file's values are typed already (TOML, SSP) and must have the type the
//! rule reads. Command-line text is read as a file's value would be (a
//! whole number, a number, `true`/`false`, else a string), but for a String
//! variable, which takes the text itself.

use crate::fmu::{FmiError, Instance};
use model_description::{ModelDescription, ScalarVariable, VariableKind};

/// A value of one of FMI 2.0's types (an Enumeration's is its Integer).
#[derive(Debug, Clone, PartialEq)]
pub enum StartValue {
    Real(f64),
    Integer(i32),
    Boolean(bool),
    String(String),
}

impl StartValue {
    /// The start value the description declares for `v`, if any.
    pub fn declared(v: &ScalarVariable) -> Option<StartValue> {
        match &v.kind {
            VariableKind::Real(x) => x.start.map(StartValue::Real),
            VariableKind::Integer(x) => x.start.map(StartValue::Integer),
            VariableKind::Enumeration(x) => x.start.map(StartValue::Integer),
            VariableKind::Boolean(x) => x.start.map(StartValue::Boolean),
            VariableKind::String(x) => x.start.clone().map(StartValue::String),
        }
    }

    /// Sets it on an instance (the variable of value reference `vr`).
    pub fn set(&self, inst: &mut Instance, vr: u32) -> Result<(), FmiError> {
        match self {
            StartValue::Real(x) => inst.set_real(&[vr], &[*x]),
            StartValue::Integer(x) => inst.set_integer(&[vr], &[*x]),
            StartValue::Boolean(x) => inst.set_boolean(&[vr], &[*x]),
            StartValue::String(x) => inst.set_string(&[vr], &[x.as_str()]),
        }
    }

    /// Reads the variable of value reference `vr` as a value of this one's type.
    pub fn get_like(&self, inst: &mut Instance, vr: u32) -> Result<StartValue, FmiError> {
        Ok(match self {
            StartValue::Real(_) => {
                let mut x = [0.0];
                inst.get_real(&[vr], &mut x)?;
                StartValue::Real(x[0])
            }
            StartValue::Integer(_) => {
                let mut x = [0];
                inst.get_integer(&[vr], &mut x)?;
                StartValue::Integer(x[0])
            }
            StartValue::Boolean(_) => {
                let mut x = [false];
                inst.get_boolean(&[vr], &mut x)?;
                StartValue::Boolean(x[0])
            }
            StartValue::String(_) => StartValue::String(inst.get_string(&[vr])?.pop().unwrap_or_default()),
        })
    }
}

/// A value as written, before it is read against its variable.
#[derive(Debug, Clone, PartialEq)]
pub enum Given<'a> {
    /// Command-line text (`--set var=value`): read by the variable's type.
    Text(&'a str),
    /// The typed values of a file (a scenario's TOML, an SSP binding).
    Real(f64),
    Integer(i64),
    Boolean(bool),
    String(&'a str),
    /// Anything else a file holds (an array, a table, a date), as the file
    /// writes it: no variable takes it.
    Other(String),
}

impl std::fmt::Display for Given<'_> {
    /// As TOML writes the value (a refusal shows what it got so); text as
    /// the value it reads as.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Given::Text(t) => typed(t).fmt(f),
            Given::Real(x) => toml::Value::Float(*x).fmt(f),
            Given::Integer(i) => toml::Value::Integer(*i).fmt(f),
            Given::Boolean(b) => toml::Value::Boolean(*b).fmt(f),
            Given::String(s) => toml::Value::String(s.to_string()).fmt(f),
            Given::Other(text) => f.write_str(text),
        }
    }
}

/// Why a value does not fit its variable.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ValueError {
    #[error("'{variable}' is {want}; got {got}")]
    WrongType { variable: String, want: &'static str, got: String },
    #[error("enumeration type '{0}' is not defined")]
    UndefinedType(String),
    #[error("'{0}' has no named items (it is not a mode switch)")]
    NoItems(String),
    #[error("'{item}' is not an item of {variable} (items: {items})")]
    NoSuchItem { item: String, variable: String, items: String },
}

/// Command-line text without the double quotes around it.
fn unquoted(text: &str) -> &str {
    text.trim_matches('"')
}

/// Command-line text as the value a file would hold: a whole number, a
/// number, `true`/`false`, else a string (without surrounding double quotes).
fn typed(text: &str) -> Given<'_> {
    if let Ok(i) = text.parse::<i64>() {
        return Given::Integer(i);
    }
    if let Ok(x) = text.parse::<f64>() {
        return Given::Real(x);
    }
    match text {
        "true" => Given::Boolean(true),
        "false" => Given::Boolean(false),
        _ => Given::String(unquoted(text)),
    }
}

/// Reads `given` as a start value of `v`, a variable of `md`, by the rule of
/// the module documentation.
pub fn resolve(md: &ModelDescription, v: &ScalarVariable, given: &Given) -> Result<StartValue, ValueError> {
    let wrong = |want: &'static str| ValueError::WrongType { variable: v.name.clone(), want, got: given.to_string() };
    let whole = |i: i64| i32::try_from(i).map_err(|_| wrong("a 32-bit Integer"));
    let typed = match given {
        // A String variable takes the text as it is (a file name "12" too).
        Given::Text(t) if matches!(v.kind, VariableKind::String(_)) => Given::String(unquoted(t)),
        Given::Text(t) => typed(t),
        other => other.clone(),
    };
    Ok(match (&v.kind, &typed) {
        (VariableKind::Real(_), Given::Real(x)) => StartValue::Real(*x),
        (VariableKind::Real(_), Given::Integer(i)) => StartValue::Real(*i as f64),
        (VariableKind::Real(_), _) => return Err(wrong("a Real")),
        (VariableKind::Integer(_), Given::Integer(i)) => StartValue::Integer(whole(*i)?),
        // A mode switch (docs/annotations.md, `Mode`) takes its items by name.
        (VariableKind::Integer(_), Given::String(item)) if md.mode_items(v).is_some() => {
            StartValue::Integer(item_value(md, v, item)?)
        }
        (VariableKind::Integer(_), _) => return Err(wrong("an Integer")),
        (VariableKind::Boolean(_), Given::Boolean(b)) => StartValue::Boolean(*b),
        (VariableKind::Boolean(_), _) => return Err(wrong("a Boolean")),
        (VariableKind::String(_), Given::String(s)) => StartValue::String(s.to_string()),
        (VariableKind::String(_), _) => return Err(wrong("a String")),
        (VariableKind::Enumeration(_), Given::Integer(i)) => StartValue::Integer(whole(*i)?),
        (VariableKind::Enumeration(e), Given::String(item)) => {
            if md.enumeration(&e.declared_type).is_none() {
                return Err(ValueError::UndefinedType(e.declared_type.clone()));
            }
            StartValue::Integer(item_value(md, v, item)?)
        }
        (VariableKind::Enumeration(_), _) => return Err(wrong("an enumeration item name")),
    })
}

/// The value of item `item` of an Enumeration or of an Integer mode switch.
pub fn item_value(md: &ModelDescription, v: &ScalarVariable, item: &str) -> Result<i32, ValueError> {
    let items = md.mode_items(v).ok_or_else(|| ValueError::NoItems(v.name.clone()))?;
    let found = items.iter().find(|i| i.name == item).ok_or_else(|| ValueError::NoSuchItem {
        item: item.to_string(),
        variable: v.name.clone(),
        items: items.iter().map(|i| i.name.as_str()).collect::<Vec<_>>().join(", "),
    })?;
    Ok(found.value)
}

#[cfg(test)]
mod tests {
    use super::*;

    const XML: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="m" guid="{x}">
  <CoSimulation modelIdentifier="m"/>
  <TypeDefinitions>
    <SimpleType name="Mount"><Enumeration><Item name="series" value="1"/><Item name="parallel" value="2"/></Enumeration></SimpleType>
  </TypeDefinitions>
  <ModelVariables>
    <ScalarVariable name="k" valueReference="0" causality="parameter" variability="fixed"><Real start="1"/></ScalarVariable>
    <ScalarVariable name="n" valueReference="1" causality="parameter" variability="fixed"><Integer start="1"/></ScalarVariable>
    <ScalarVariable name="on" valueReference="2" causality="parameter" variability="fixed"><Boolean start="false"/></ScalarVariable>
    <ScalarVariable name="file" valueReference="3" causality="parameter" variability="fixed"><String start=""/></ScalarVariable>
    <ScalarVariable name="mount" valueReference="4" causality="parameter" variability="fixed"><Enumeration declaredType="Mount" start="1"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure/>
</fmiModelDescription>"#;

    fn check(name: &str, given: Given) -> Result<StartValue, ValueError> {
        let md = model_description::from_str(XML).unwrap();
        let v = md.variable(name).unwrap().clone();
        resolve(&md, &v, &given)
    }

    #[test]
    fn text_is_read_by_the_variables_type() {
        assert_eq!(check("k", Given::Text("2")), Ok(StartValue::Real(2.0)));
        assert_eq!(check("k", Given::Text("1e-3")), Ok(StartValue::Real(1e-3)));
        assert_eq!(check("n", Given::Text("-4")), Ok(StartValue::Integer(-4)));
        assert_eq!(check("on", Given::Text("true")), Ok(StartValue::Boolean(true)));
        assert_eq!(check("file", Given::Text("\"a b\"")), Ok(StartValue::String("a b".into())));
        assert_eq!(check("file", Given::Text("12")), Ok(StartValue::String("12".into())));
    }

    #[test]
    fn enumerations_take_an_item_by_name_or_by_number() {
        assert_eq!(check("mount", Given::Text("parallel")), Ok(StartValue::Integer(2)));
        assert_eq!(check("mount", Given::Text("2")), Ok(StartValue::Integer(2)));
        assert_eq!(check("mount", Given::String("series")), Ok(StartValue::Integer(1)));
        assert_eq!(check("mount", Given::Integer(1)), Ok(StartValue::Integer(1)));
        let e = check("mount", Given::Text("diagonal")).unwrap_err();
        assert_eq!(e.to_string(), "'diagonal' is not an item of mount (items: series, parallel)");
    }

    #[test]
    fn refusals_name_the_variable_and_what_it_got() {
        let e = check("k", Given::Text("abc")).unwrap_err();
        assert_eq!(e.to_string(), "'k' is a Real; got \"abc\"");
        assert_eq!(check("k", Given::String("1")).unwrap_err().to_string(), "'k' is a Real; got \"1\"");
        assert_eq!(check("n", Given::Real(2.5)).unwrap_err().to_string(), "'n' is an Integer; got 2.5");
        let e = check("n", Given::Text("4294967296")).unwrap_err();
        assert_eq!(e.to_string(), "'n' is a 32-bit Integer; got 4294967296");
        assert_eq!(check("on", Given::Text("1")).unwrap_err().to_string(), "'on' is a Boolean; got 1");
        assert_eq!(check("file", Given::Boolean(true)).unwrap_err().to_string(), "'file' is a String; got true");
        let e = check("n", Given::Text("low")).unwrap_err();
        assert_eq!(e.to_string(), "'n' is an Integer; got \"low\"");
        let e = check("n", Given::Text("1e40")).unwrap_err();
        assert_eq!(e.to_string(), "'n' is an Integer; got 10000000000000000000000000000000000000000.0");
        let e = check("k", Given::String("say \"hi\"")).unwrap_err();
        assert_eq!(e.to_string(), "'k' is a Real; got 'say \"hi\"'");
    }
}
