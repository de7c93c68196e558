//! The values of an instance's variables, indexed by their handles.

use crate::declare::{Bool, Declarations, Enum, Enumeration, Int, Kind, Real, Str};
use std::ops::{Index, IndexMut};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Every variable's current value, one vector per FMI base type, indexed by
/// value reference. Parameters, inputs, outputs and discrete locals all live
/// here, so an FMU state is this plus the continuous states and the time.
#[derive(Debug, PartialEq, Default)]
pub struct Values {
    pub(crate) reals: Vec<f64>,
    pub(crate) ints: Vec<i32>,
    pub(crate) bools: Vec<bool>,
    pub(crate) strings: Vec<String>,
    /// The FMU's resources folder, where a relative file name is opened
    /// ([`Values::file`]); none outside an FMU. Not a variable: an FMU state
    /// keeps the instance's own.
    pub(crate) resources: Option<Arc<Path>>,
}

crate::clone_reusing!(Values { reals, ints, bools, strings, resources });

impl Values {
    /// The start values of the declarations (0 / false / "" where none).
    pub fn from_declarations(d: &Declarations) -> Self {
        let [nr, ni, nb, ns] = d.counts;
        let mut v = Values {
            reals: vec![0.0; nr as usize],
            ints: vec![0; ni as usize],
            bools: vec![false; nb as usize],
            strings: vec![String::new(); ns as usize],
            resources: None,
        };
        for decl in &d.variables {
            let vr = decl.value_reference as usize;
            match &decl.kind {
                Kind::Real { start, .. } => v.reals[vr] = start.unwrap_or(0.0),
                Kind::Integer { start, .. } | Kind::Enumeration { start, .. } => v.ints[vr] = start.unwrap_or(0),
                Kind::Boolean { start } => v.bools[vr] = start.unwrap_or(false),
                Kind::String { start } => v.strings[vr] = start.clone().unwrap_or_default(),
            }
        }
        v
    }
}

impl Values {
    /// The file a String parameter names, as the unit opens it: an absolute
    /// path as it is; a relative one in the FMU's resources folder (from
    /// fmi2Instantiate's `fmuResourceLocation` or fmi3Instantiate*'s
    /// `resourcePath`), so that a file packed into `resources/` travels
    /// with the FMU into any tool. Outside an FMU (`Runner`, the composite
    /// reference), where there is no resources folder, a relative path is
    /// returned as it is and so opened against the working directory; the
    /// harness hands such units the absolute path of a file named relative
    /// to the scenario.
    pub fn file(&self, h: Str) -> PathBuf {
        let name = Path::new(&self[h]);
        match &self.resources {
            Some(dir) if name.is_relative() => dir.join(name),
            _ => name.to_path_buf(),
        }
    }

    /// The FMU's resources folder, if the unit runs in an FMU.
    pub fn resources(&self) -> Option<&Path> {
        self.resources.as_deref()
    }
}

impl Index<Real> for Values {
    type Output = f64;
    fn index(&self, h: Real) -> &f64 {
        &self.reals[h.0 as usize]
    }
}
impl IndexMut<Real> for Values {
    fn index_mut(&mut self, h: Real) -> &mut f64 {
        &mut self.reals[h.0 as usize]
    }
}
impl Index<Int> for Values {
    type Output = i32;
    fn index(&self, h: Int) -> &i32 {
        &self.ints[h.0 as usize]
    }
}
impl IndexMut<Int> for Values {
    fn index_mut(&mut self, h: Int) -> &mut i32 {
        &mut self.ints[h.0 as usize]
    }
}
impl Values {
    /// An enumeration variable's value as the Rust enum of its type. The
    /// framework holds only items of the type there (a start value is an item
    /// by name, fmi2SetInteger is checked against the item count), so the
    /// first item, the fallback, is never taken for a declared variable.
    pub fn item<T: Enumeration>(&self, h: Enum) -> T {
        const { assert!(!T::ITEMS.is_empty(), "an enumeration has at least one item") };
        T::from_fmi(self[h]).unwrap_or(T::ITEMS[0].0)
    }
}

impl Index<Enum> for Values {
    type Output = i32;
    fn index(&self, h: Enum) -> &i32 {
        &self.ints[h.0 as usize]
    }
}
impl Index<Bool> for Values {
    type Output = bool;
    fn index(&self, h: Bool) -> &bool {
        &self.bools[h.0 as usize]
    }
}
impl IndexMut<Bool> for Values {
    fn index_mut(&mut self, h: Bool) -> &mut bool {
        &mut self.bools[h.0 as usize]
    }
}
impl Index<Str> for Values {
    type Output = String;
    fn index(&self, h: Str) -> &String {
        &self.strings[h.0 as usize]
    }
}
