//! Runs a unit in process through the same instance code as the FMU, without
//! the C boundary: for the units' Rust tests, and as the building block of
//! the harness's in-process reference.

use crate::instance::{Definition, DefinitionCell, InstanceError, Interface, Phase, UnitInstance};
use crate::logger::Logger;
use crate::model::Model;
use model_description::BaseType;
use std::any::{Any, TypeId};
use std::collections::HashMap;
use std::sync::{Mutex, OnceLock};

/// The shared, read-only part of model `M`'s FMU (declarations, description,
/// prototype), built once per process and kept for its life, as the `static`
/// of `export_fmu!` is in a unit's library. Every in-process instance of `M`
/// (a [`Runner`], a [`crate::composite::Composed`]) refers to this one, so an
/// instance leaves nothing behind when it is dropped: before, each one leaked
/// its own copy.
pub fn shared<M: Model>() -> &'static Definition<M> {
    type Registry = Mutex<HashMap<TypeId, &'static (dyn Any + Send + Sync)>>;
    static FMUS: OnceLock<Registry> = OnceLock::new();
    let fmu: &'static (dyn Any + Send + Sync) = {
        // A poisoned lock still holds a consistent map (insertion is one step).
        let mut map = FMUS.get_or_init(Default::default).lock().unwrap_or_else(|e| e.into_inner());
        *map.entry(TypeId::of::<M>()).or_insert_with(|| Box::leak(Box::new(DefinitionCell::<M>::new())))
    };
    fmu.downcast_ref::<DefinitionCell<M>>().expect("registered under its own TypeId").get()
}

/// Why a [`Runner`] call failed: a variable it cannot find by name, or the
/// instance's refusal.
#[derive(Debug, thiserror::Error)]
pub enum RunnerError {
    /// `model`: the unit's name, where the message gives it.
    #[error("no variable '{name}'{}", .model.map(|m| format!(" in {m}")).unwrap_or_default())]
    NoVariable { name: String, model: Option<&'static str> },
    #[error("'{name}' is not a {ty:?} variable")]
    WrongType { name: String, ty: BaseType },
    #[error("'{name}' is not an enumeration")]
    NotAnEnumeration { name: String },
    #[error("'{item}' is not an item of {type_name}")]
    NotAnItem { item: String, type_name: String },
    #[error("step before init")]
    NotInitialized,
    #[error(transparent)]
    Instance(#[from] InstanceError),
}

pub struct Runner<M: Model> {
    inst: UnitInstance<M>,
}

impl<M: Model> Default for Runner<M> {
    fn default() -> Self {
        Self::new()
    }
}

impl<M: Model> Runner<M> {
    /// A fresh instance with the declared start values.
    pub fn new() -> Self {
        Runner {
            inst: UnitInstance::new(
                shared::<M>(),
                Logger::new(None, std::ptr::null_mut(), "runner", false),
                Interface::CoSimulation,
            ),
        }
    }

    /// The resources folder an FMU's instantiation would give: where the
    /// unit opens a relative file name (`Values::file`). Without one, the
    /// working directory.
    pub fn set_resources(&mut self, dir: &std::path::Path) {
        self.inst.set_resources(dir.to_path_buf());
    }

    fn vr(&self, name: &str, ty: BaseType) -> Result<u32, RunnerError> {
        let no_variable = || RunnerError::NoVariable { name: name.to_string(), model: Some(M::info().name) };
        let d = self.inst.definition.decls.by_name(name).ok_or_else(no_variable)?;
        if crate::instance::base_type(d) != ty {
            return Err(RunnerError::WrongType { name: name.to_string(), ty });
        }
        Ok(d.value_reference)
    }

    /// Sets a Real parameter or input.
    pub fn set(&mut self, name: &str, value: f64) -> Result<(), RunnerError> {
        let vr = self.vr(name, BaseType::Real)?;
        Ok(self.inst.set_reals(&[vr], &[value])?)
    }

    pub fn set_int(&mut self, name: &str, value: i32) -> Result<(), RunnerError> {
        let vr = self.vr(name, BaseType::Integer)?;
        Ok(self.inst.set_integers(&[vr], &[value])?)
    }

    pub fn set_bool(&mut self, name: &str, value: bool) -> Result<(), RunnerError> {
        let vr = self.vr(name, BaseType::Boolean)?;
        Ok(self.inst.set_booleans(&[vr], [value])?)
    }

    pub fn set_string(&mut self, name: &str, value: &str) -> Result<(), RunnerError> {
        let vr = self.vr(name, BaseType::String)?;
        Ok(self.inst.set_strings(&[vr], &[value.to_string()])?)
    }

    /// Sets an enumeration by item name.
    pub fn set_enum(&mut self, name: &str, item: &str) -> Result<(), RunnerError> {
        let no_variable = || RunnerError::NoVariable { name: name.to_string(), model: None };
        let d = self.inst.definition.decls.by_name(name).ok_or_else(no_variable)?;
        let crate::declare::Kind::Enumeration { type_name, .. } = &d.kind else {
            return Err(RunnerError::NotAnEnumeration { name: name.to_string() });
        };
        let et = self.inst.definition.decls.enum_types.iter().find(|e| &e.name == type_name).expect("declared");
        let not_an_item = || RunnerError::NotAnItem { item: item.to_string(), type_name: type_name.clone() };
        let value = et.value_of(item).ok_or_else(not_an_item)?;
        Ok(self.inst.set_integers(&[d.value_reference], &[value])?)
    }

    /// Sets the slope of a Real input (fmi2SetRealInputDerivatives, order 1).
    pub fn set_input_derivative(&mut self, name: &str, slope: f64) -> Result<(), RunnerError> {
        let vr = self.vr(name, BaseType::Real)?;
        Ok(self.inst.set_input_derivatives(&[vr], &[1], &[slope])?)
    }

    /// setupExperiment(start), enter and exit initialization mode.
    pub fn init(&mut self, start: f64) -> Result<(), RunnerError> {
        self.inst.setup_experiment(None, start, None)?;
        self.inst.enter_initialization_mode();
        Ok(self.inst.exit_initialization_mode()?)
    }

    pub fn step(&mut self, h: f64) -> Result<(), RunnerError> {
        if self.inst.phase() != Phase::StepComplete {
            return Err(RunnerError::NotInitialized);
        }
        let t = self.inst.sim.t;
        Ok(self.inst.do_step(t, h)?)
    }

    /// Whether the unit's own closed-form step (`Model::exact_step`) is
    /// asked before the integrator (true, as in the FMU): false makes the
    /// integrator take every step, to compare the two.
    pub fn set_exact_steps(&mut self, on: bool) {
        self.inst.exact_steps = on;
        if let Some(i) = self.inst.sim.integrator.as_mut() {
            i.restart();
        }
    }

    pub fn time(&self) -> f64 {
        self.inst.sim.t
    }

    /// A Real value (outputs brought up to date first).
    pub fn get(&mut self, name: &str) -> Result<f64, RunnerError> {
        let vr = self.vr(name, BaseType::Real)?;
        self.inst.refresh_reals(&[vr])?;
        Ok(self.inst.sim.values.reals[vr as usize])
    }

    pub fn get_int(&mut self, name: &str) -> Result<i32, RunnerError> {
        let vr = self.vr(name, BaseType::Integer)?;
        self.inst.refresh()?;
        Ok(self.inst.sim.values.ints[vr as usize])
    }

    pub fn get_bool(&mut self, name: &str) -> Result<bool, RunnerError> {
        let vr = self.vr(name, BaseType::Boolean)?;
        self.inst.refresh()?;
        Ok(self.inst.sim.values.bools[vr as usize])
    }

    /// First time derivative of an output.
    pub fn get_output_derivative(&mut self, name: &str) -> Result<f64, RunnerError> {
        let vr = self.vr(name, BaseType::Real)?;
        let mut out = [0.0];
        self.inst.get_output_derivatives(&[vr], &[1], &mut out)?;
        Ok(out[0])
    }

    /// First time derivatives of several outputs, from one
    /// fmi2GetRealOutputDerivatives (`Model::output_derivatives`).
    pub fn get_output_derivatives(&mut self, names: &[&str]) -> Result<Vec<f64>, RunnerError> {
        let vrs = names.iter().map(|n| self.vr(n, BaseType::Real)).collect::<Result<Vec<_>, _>>()?;
        let mut out = vec![0.0; vrs.len()];
        self.inst.get_output_derivatives(&vrs, &vec![1; vrs.len()], &mut out)?;
        Ok(out)
    }

    /// The instance, for what the helpers above do not cover.
    pub fn instance(&mut self) -> &mut UnitInstance<M> {
        &mut self.inst
    }
}
