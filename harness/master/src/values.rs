//! The values the master exchanges: one batched get and set per FMI kind,
//! and the signal table the outputs are published to.

use crate::slave::Slave;
use harness_host::fmu::FmiError;
use model_description::BaseType;

/// The FMI value kinds the master exchanges between instances and observes:
/// Real, Integer and Boolean (String variables are never connected). One
/// batched get and set per kind, and the kind's value as an observed number.
pub(crate) trait FmiValue: Copy + Default + PartialEq {
    fn get<S: Slave>(inst: &mut S, vr: &[u32], out: &mut [Self]) -> Result<(), FmiError>;
    fn set<S: Slave>(inst: &mut S, vr: &[u32], values: &[Self]) -> Result<(), FmiError>;
    /// The value as it is recorded (Boolean: 0 or 1).
    fn observed(self) -> f64;
    /// The same value to the bit (a Real: -0.0 is not 0.0, a NaN is itself).
    fn same(self, other: Self) -> bool;
}

impl FmiValue for f64 {
    fn get<S: Slave>(inst: &mut S, vr: &[u32], out: &mut [f64]) -> Result<(), FmiError> {
        inst.get_real(vr, out)
    }
    fn set<S: Slave>(inst: &mut S, vr: &[u32], values: &[f64]) -> Result<(), FmiError> {
        inst.set_real(vr, values)
    }
    fn observed(self) -> f64 {
        self
    }
    fn same(self, other: f64) -> bool {
        self.to_bits() == other.to_bits()
    }
}

impl FmiValue for i32 {
    fn get<S: Slave>(inst: &mut S, vr: &[u32], out: &mut [i32]) -> Result<(), FmiError> {
        inst.get_integer(vr, out)
    }
    fn set<S: Slave>(inst: &mut S, vr: &[u32], values: &[i32]) -> Result<(), FmiError> {
        inst.set_integer(vr, values)
    }
    fn observed(self) -> f64 {
        self as f64
    }
    fn same(self, other: i32) -> bool {
        self == other
    }
}

impl FmiValue for bool {
    fn get<S: Slave>(inst: &mut S, vr: &[u32], out: &mut [bool]) -> Result<(), FmiError> {
        inst.get_boolean(vr, out)
    }
    fn set<S: Slave>(inst: &mut S, vr: &[u32], values: &[bool]) -> Result<(), FmiError> {
        inst.set_boolean(vr, values)
    }
    fn observed(self) -> f64 {
        self as u8 as f64
    }
    fn same(self, other: bool) -> bool {
        self == other
    }
}

/// A batch of one instance's inputs of one kind: their value references,
/// the signal slot each comes from, and a buffer holding the values last
/// set, so that the whole batch is one FMI set.
#[derive(Debug, Default)]
pub(crate) struct Batch<T> {
    pub(crate) vr: Vec<u32>,
    pub(crate) slot: Vec<usize>,
    pub(crate) buf: Vec<T>,
}

impl<T: FmiValue> Batch<T> {
    pub(crate) fn push(&mut self, vr: u32, slot: usize) {
        self.vr.push(vr);
        self.slot.push(slot);
        self.buf.push(T::default());
    }

    /// Sets the variables to the values in their slots of `table` (inputs).
    pub(crate) fn set_from<S: Slave>(&mut self, inst: &mut S, table: &[T]) -> Result<(), FmiError> {
        if self.vr.is_empty() {
            return Ok(());
        }
        self.load(table);
        self.send(inst)
    }

    /// Takes the values of `table` into the buffer; whether one differs
    /// (to the bit) from the buffer's value before.
    pub(crate) fn load(&mut self, table: &[T]) -> bool {
        let mut changed = false;
        for (b, &s) in self.buf.iter_mut().zip(&self.slot) {
            let v = table[s];
            changed |= !v.same(*b);
            *b = v;
        }
        changed
    }

    /// Sets the variables to the buffer's values (no call when the batch is empty).
    pub(crate) fn send<S: Slave>(&self, inst: &mut S) -> Result<(), FmiError> {
        if self.vr.is_empty() {
            return Ok(());
        }
        T::set(inst, &self.vr, &self.buf)
    }
}

/// One batch of inputs per value kind, set in the order Real, Integer, Boolean.
#[derive(Debug, Default)]
pub(crate) struct Batches {
    pub(crate) real: Batch<f64>,
    pub(crate) int: Batch<i32>,
    pub(crate) bool: Batch<bool>,
}

impl Batches {
    /// Adds a variable of type `ty` with its slot (String: nothing, the master
    /// neither connects nor records String variables).
    pub(crate) fn push(&mut self, ty: BaseType, vr: u32, slot: usize) {
        match ty {
            BaseType::Real => self.real.push(vr, slot),
            BaseType::Integer => self.int.push(vr, slot),
            BaseType::Boolean => self.bool.push(vr, slot),
            BaseType::String => {}
        }
    }

    pub(crate) fn set_from<S: Slave>(&mut self, inst: &mut S, sig: &Signals) -> Result<(), FmiError> {
        self.real.set_from(inst, &sig.reals)?;
        self.set_discrete_from(inst, sig)
    }

    /// The Integer and Boolean inputs only.
    #[inline]
    pub(crate) fn set_discrete_from<S: Slave>(&mut self, inst: &mut S, sig: &Signals) -> Result<(), FmiError> {
        if !self.has_discrete() {
            return Ok(());
        }
        self.int.set_from(inst, &sig.ints)?;
        self.bool.set_from(inst, &sig.bools)
    }

    /// Whether there are Integer or Boolean inputs.
    #[inline]
    pub(crate) fn has_discrete(&self) -> bool {
        !self.int.vr.is_empty() || !self.bool.vr.is_empty()
    }
}

/// What the master reads of one instance, of one kind, in one get: the
/// outputs other instances read (the first `sig.len()` entries, each with
/// its signal slot), then the observed variables that are not among them;
/// each observed variable (recorded, a bond's, a ledger's) with the entry
/// it is read in and its observed slot.
#[derive(Debug, Default)]
pub(crate) struct Read<T> {
    vr: Vec<u32>,
    buf: Vec<T>,
    pub(crate) sig: Vec<usize>,
    obs: Vec<(usize, usize)>,
}

impl<T: FmiValue> Read<T> {
    /// An output into signal slot `slot`; every output comes before the
    /// first observed variable.
    fn push_output(&mut self, vr: u32, slot: usize) {
        assert_eq!(self.vr.len(), self.sig.len(), "the outputs are added before the observed variables");
        self.vr.push(vr);
        self.buf.push(T::default());
        self.sig.push(slot);
    }

    /// An observed variable into observed slot `slot`: read with the output
    /// of that reference if it is one, else after the outputs.
    fn push_observed(&mut self, vr: u32, slot: usize) {
        let k = match self.vr[..self.sig.len()].iter().position(|&v| v == vr) {
            Some(k) => k,
            None => {
                self.vr.push(vr);
                self.buf.push(T::default());
                self.vr.len() - 1
            }
        };
        self.obs.push((k, slot));
    }

    /// Gets the first `n` entries into the buffer (no call when `n` is 0).
    #[inline]
    fn get<S: Slave>(&mut self, inst: &mut S, n: usize) -> Result<(), FmiError> {
        if n == 0 {
            return Ok(());
        }
        T::get(inst, &self.vr[..n], &mut self.buf[..n])
    }

    /// The outputs' values into their slots of `table`.
    fn to_signals(&self, table: &mut [T]) {
        for (&v, &d) in self.buf.iter().zip(&self.sig) {
            table[d] = v;
        }
    }

    /// The observed values, as numbers, into their slots of `obs`.
    fn to_observed(&self, obs: &mut [f64]) {
        for &(k, d) in &self.obs {
            obs[d] = self.buf[k].observed();
        }
    }

    /// The entries to get for the outputs (and, `observe`, the observed ones).
    fn count(&self, observe: bool) -> usize {
        if observe && !self.obs.is_empty() {
            self.vr.len()
        } else {
            self.sig.len()
        }
    }
}

/// What the master reads of one instance, per value kind (in the order
/// Real, Integer, Boolean): publishing its outputs into the signal table and
/// observing its recorded, bond and ledger variables is one get per kind.
#[derive(Debug, Default)]
pub(crate) struct Reads {
    pub(crate) real: Read<f64>,
    pub(crate) int: Read<i32>,
    pub(crate) bool: Read<bool>,
    /// The Real outputs whose slot gets `factor * value + offset` (a
    /// connection's linear map): (entry in `real`, factor, offset).
    real_linear: Vec<(usize, f64, f64)>,
    /// Whether there are Integer or Boolean entries.
    discrete: bool,
}

impl Reads {
    /// Adds an output of type `ty` with its signal slot (String: nothing,
    /// the master neither connects nor records String variables).
    pub(crate) fn push_output(&mut self, ty: BaseType, vr: u32, slot: usize) {
        self.discrete |= matches!(ty, BaseType::Integer | BaseType::Boolean);
        match ty {
            BaseType::Real => self.real.push_output(vr, slot),
            BaseType::Integer => self.int.push_output(vr, slot),
            BaseType::Boolean => self.bool.push_output(vr, slot),
            BaseType::String => {}
        }
    }

    /// Adds a Real output whose slot gets `factor * value + offset`.
    pub(crate) fn push_linear(&mut self, vr: u32, slot: usize, factor: f64, offset: f64) {
        self.real_linear.push((self.real.sig.len(), factor, offset));
        self.real.push_output(vr, slot);
    }

    /// Adds an observed variable with its observed slot.
    pub(crate) fn push_observed(&mut self, ty: BaseType, vr: u32, slot: usize) {
        self.discrete |= matches!(ty, BaseType::Integer | BaseType::Boolean);
        match ty {
            BaseType::Real => self.real.push_observed(vr, slot),
            BaseType::Integer => self.int.push_observed(vr, slot),
            BaseType::Boolean => self.bool.push_observed(vr, slot),
            BaseType::String => {}
        }
    }

    /// Gets the outputs into their slots of the signal table; with
    /// `obs`, in the same get, the observed values into theirs.
    pub(crate) fn publish<S: Slave>(
        &mut self,
        inst: &mut S,
        sig: &mut Signals,
        obs: Option<&mut [f64]>,
    ) -> Result<(), FmiError> {
        let observe = obs.is_some();
        self.real.get(inst, self.real.count(observe))?;
        if self.discrete {
            self.int.get(inst, self.int.count(observe))?;
            self.bool.get(inst, self.bool.count(observe))?;
        }
        self.real.to_signals(&mut sig.reals);
        for &(k, factor, offset) in &self.real_linear {
            sig.reals[self.real.sig[k]] = factor * self.real.buf[k] + offset;
        }
        if self.discrete {
            self.int.to_signals(&mut sig.ints);
            self.bool.to_signals(&mut sig.bools);
        }
        if let Some(obs) = obs {
            self.real.to_observed(obs);
            if self.discrete {
                self.int.to_observed(obs);
                self.bool.to_observed(obs);
            }
        }
        Ok(())
    }

    /// Gets the observed values into their slots of `obs` (one get per
    /// kind, of every entry: observed outputs are among the outputs); the
    /// signal table is left as it is.
    pub(crate) fn observe<S: Slave>(&mut self, inst: &mut S, obs: &mut [f64]) -> Result<(), FmiError> {
        fn one<T: FmiValue, S: Slave>(r: &mut Read<T>, inst: &mut S, obs: &mut [f64]) -> Result<(), FmiError> {
            if r.obs.is_empty() {
                return Ok(());
            }
            r.get(inst, r.vr.len())?;
            r.to_observed(obs);
            Ok(())
        }
        one(&mut self.real, inst, obs)?;
        one(&mut self.int, inst, obs)?;
        one(&mut self.bool, inst, obs)
    }
}

/// The signal table: one slot per connected output, per kind.
#[derive(Debug, Default)]
pub(crate) struct Signals {
    pub(crate) reals: Vec<f64>,
    pub(crate) ints: Vec<i32>,
    pub(crate) bools: Vec<bool>,
}

/// `clone_from` field by field: saving the table before each step reuses
/// the saved one's vectors (derive(Clone)'s `clone_from` would allocate).
impl Clone for Signals {
    fn clone(&self) -> Self {
        Signals { reals: self.reals.clone(), ints: self.ints.clone(), bools: self.bools.clone() }
    }

    fn clone_from(&mut self, s: &Self) {
        self.reals.clone_from(&s.reals);
        self.ints.clone_from(&s.ints);
        self.bools.clone_from(&s.bools);
    }
}

impl Signals {
    /// A new slot of kind `ty`, initially zero or false; none for String.
    pub(crate) fn add_slot(&mut self, ty: BaseType) -> Option<usize> {
        fn add<T: Default>(v: &mut Vec<T>) -> Option<usize> {
            v.push(T::default());
            Some(v.len() - 1)
        }
        match ty {
            BaseType::Real => add(&mut self.reals),
            BaseType::Integer => add(&mut self.ints),
            BaseType::Boolean => add(&mut self.bools),
            BaseType::String => None,
        }
    }
}
