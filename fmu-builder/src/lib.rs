//! fmu-builder: FMI 2.0 Co-Simulation export for Rust units.
//!
//! A unit implements [`Model`]: it declares its variables once with
//! [`Declarations`] and [`Var`], and gives its dynamics in ODE form. The
//! framework derives the model description, runs the FMI state machine,
//! integrates inside `fmi2DoStep` with a shared [`solver`], and
//! [`export_fmu!`] defines the C symbols. The `fmu-pack` binary packages a
//! built unit into `dist/<unit>.fmu`.

/// `Clone` whose `clone_from` is field by field, so that copying into an
/// existing value (an FMU state saved again, `fmi2GetFMUstate` on a state
/// the master already holds) reuses every vector instead of allocating new
/// ones; `#[derive(Clone)]`'s `clone_from` clones the whole value. The
/// destructuring lists every field: a field added to the struct and not here
/// is a compile error.
macro_rules! clone_reusing {
    ($ty:ident { $($f:ident),* $(,)? }) => {
        impl Clone for $ty {
            fn clone(&self) -> Self {
                let Self { $($f),* } = self;
                Self { $($f: $f.clone()),* }
            }
            fn clone_from(&mut self, source: &Self) {
                let Self { $($f),* } = self;
                $( $f.clone_from(&source.$f); )*
            }
        }
    };
}
pub(crate) use clone_reusing;

pub mod alloc_count;
pub mod calibration;
pub mod composite;
pub mod declare;
pub mod describe;
mod export;
pub mod ffi;
pub mod fmi3;
pub mod instance;
pub mod logger;
pub mod model;
pub mod runner;
pub mod solver;
pub mod values;

pub use declare::{
    kind, Bond, BondDomain, Bool, Declarations, Enum, Enumeration, Int, LedgerRole, Real, Replay, Search, State, Str,
    Var, VarRef,
};
pub use fmi_sys;
pub use model::{ExactStep, InputLines, Model, ModelError, ModelInfo};
pub use model_description::Signature;
pub use runner::Runner;
pub use solver::Method;
pub use values::Values;
