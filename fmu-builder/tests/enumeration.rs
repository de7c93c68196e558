//! A unit reads an enumeration variable through its Rust enum
//! (`Values::item`), declared from the same items (`enumeration_of`): the
//! declared items, the values and the variants agree, and values outside the
//! type never reach the unit.

use fmu_builder::{Declarations, Enum, Enumeration, Method, Model, ModelError, ModelInfo, Real, Runner, Values, Var};

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Colour {
    Red,
    Green,
    Blue,
}

impl Enumeration for Colour {
    const ITEMS: &'static [(Self, &'static str, &'static str)] = &[
        (Colour::Red, "red", "The first"),
        (Colour::Green, "green", "The second"),
        (Colour::Blue, "blue", "The third"),
    ];
}

#[derive(Clone)]
struct Picker {
    colour: Enum,
    code: Real,
}

impl Model for Picker {
    fn info() -> ModelInfo {
        ModelInfo {
            name: "picker",
            description: "Test unit: an output coded from an enumeration parameter",
            version: "1",
            documentation: "# picker\nA test unit.",
            method: Method::DormandPrince,
            rel_tol: 1e-10,
            abs_tol: 1e-12,
            stop_time: 1.0,
            step_size: 0.1,
            max_output_derivative_order: 0,
        }
    }
    fn declare(d: &mut Declarations) -> Self {
        d.enumeration_of::<Colour>("Colour", "A colour");
        let colour = d.add(Var::enum_parameter("colour", "Colour", "green", "Which colour"));
        let code = d.add(Var::output("code", "1", "10 red, 20 green, 30 blue"));
        Picker { colour, code }
    }
    fn initialize(&mut self, _v: &mut Values) -> Result<(), ModelError> {
        Ok(())
    }
    fn derivatives(&self, _t: f64, _x: &[f64], _v: &Values, _dx: &mut [f64]) {}
    fn outputs(&self, _t: f64, _x: &[f64], v: &mut Values) {
        v[self.code] = match v.item::<Colour>(self.colour) {
            Colour::Red => 10.0,
            Colour::Green => 20.0,
            Colour::Blue => 30.0,
        };
    }
}

#[test]
fn the_rust_enum_and_the_declared_items_agree() {
    for (k, &(c, name, _)) in Colour::ITEMS.iter().enumerate() {
        assert_eq!(c.fmi_value(), k as i32 + 1);
        assert_eq!(Colour::from_fmi(k as i32 + 1), Some(c));
        assert_eq!(c.item_name(), name);
    }
    assert_eq!(Colour::from_fmi(0), None);
    assert_eq!(Colour::from_fmi(4), None);
    assert_eq!(Colour::from_fmi(i32::MIN), None);
    // The model description lists the items in the same order.
    let r: Runner<Picker> = Runner::new();
    let definition = fmu_builder::runner::shared::<Picker>();
    let et = definition.decls.enum_types.iter().find(|e| e.name == "Colour").expect("declared");
    let names: Vec<&str> = et.items.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(names, ["red", "green", "blue"]);
    drop(r);
}

#[test]
fn the_unit_sees_the_variant_set_and_nothing_outside_the_type() {
    // The start item, by name.
    let mut r: Runner<Picker> = Runner::new();
    r.init(0.0).unwrap();
    assert_eq!(r.get("code").unwrap(), 20.0);
    for (item, code) in [("red", 10.0), ("blue", 30.0)] {
        let mut r: Runner<Picker> = Runner::new();
        r.set_enum("colour", item).unwrap();
        r.init(0.0).unwrap();
        r.step(0.1).unwrap();
        assert_eq!(r.get("code").unwrap(), code, "{item}");
    }
    // Outside the type: refused, the value set before stays.
    let mut r: Runner<Picker> = Runner::new();
    r.set_int("colour", 1).unwrap();
    for bad in [0, 4, -1] {
        let e = r.set_int("colour", bad).unwrap_err().to_string();
        assert!(e.contains("not an item of Colour"), "{e}");
    }
    r.init(0.0).unwrap();
    assert_eq!(r.get("code").unwrap(), 10.0);
}

/// The model description writes the switch as an Integer 1..3 (a type every
/// master sets), its items in the description and in a `<Mode>` annotation
/// that a reader resolves by name (docs/annotations.md).
#[test]
fn the_description_writes_an_integer_mode_switch_with_its_items() {
    let md = fmu_builder::describe::model_description::<Picker>();
    let xml = model_description::to_xml(&md).unwrap();
    let back = model_description::from_str(&xml).unwrap();
    let v = back.model_variables.variables.iter().find(|v| v.name == "colour").expect("declared");
    let model_description::VariableKind::Integer(i) = &v.kind else { panic!("colour is {:?}", v.kind) };
    assert_eq!((i.start, i.min, i.max), (Some(2), Some(1), Some(3)));
    assert_eq!(v.description.as_deref(), Some("Which colour (1 = red, 2 = green, 3 = blue)"));
    assert!(back.type_definitions.is_none(), "no Enumeration type is written");
    assert!(!xml.contains("<Enumeration"), "{xml}");
    let items: Vec<(String, i32)> =
        back.mode_items(v).expect("a mode").iter().map(|i| (i.name.clone(), i.value)).collect();
    assert_eq!(items, [("red".to_string(), 1), ("green".to_string(), 2), ("blue".to_string(), 3)]);
    // The model description rules accept it.
    let errors: Vec<_> = model_description::check(&back)
        .into_iter()
        .filter(|x| x.severity == model_description::Severity::Error)
        .collect();
    assert!(errors.is_empty(), "{errors:?}");
}
