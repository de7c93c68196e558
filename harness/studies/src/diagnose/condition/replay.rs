//! The replay of the record at any communication step ([`ReplayPlan`]):
//! the driving tables written at that step, and the overrides that run them
//! ([`ReplayTables`]).

use super::signal::{self, upsampling, with_lead_in, Periodic};
use crate::diagnose::record::{self, Driving};
use crate::diagnose::{DiagnoseError, Setting, FADE_SAMPLES};
use harness_system::scenario::{Overrides, StartValue};
use std::path::{Path, PathBuf};

/// How the record is replayed at any communication step: the driving
/// columns on a uniform grid, the lead-in and the periodic parts, and the
/// overrides every replay shares.
pub struct ReplayPlan {
    pub(super) driving: Vec<Driving>,
    pub(super) base: Overrides,
    pub(super) scenario_step: f64,
    /// The record's first time, and its window's first time and index.
    pub(super) first_time: f64,
    pub(super) record_start: f64,
    pub(super) window_start: usize,
    pub(super) dt: f64,
    /// Each driving column on the record's grid, and the row of the window's start.
    pub(super) uniforms: Vec<Vec<f64>>,
    pub(super) first_row: usize,
    pub(super) lead_samples: usize,
    pub(super) denoised: bool,
    pub(super) periodic: Vec<Periodic>,
    pub(super) at_rest: bool,
    pub(super) drive_sigma: Vec<f64>,
    pub(super) out: PathBuf,
}

impl ReplayPlan {
    /// The replay at a communication step: the driving tables (as recorded,
    /// faded in, and with a second draw of the drive's noise added) written
    /// as OUT/driving_<instance><suffix>.csv and the rest, and the overrides
    /// that run it.
    pub(super) fn tables(&self, step: f64, suffix: &str) -> Result<ReplayTables, DiagnoseError> {
        let (dt, lead_samples) = (self.dt, self.lead_samples);
        let mut o = self.base.clone();
        if (step - self.scenario_step).abs() > 1e-12 * self.scenario_step {
            o.step = Some(step);
        }
        let mut out = ReplayTables::default();
        let mut rng = NoiseSource::new(29);
        for (i, d) in self.driving.iter().enumerate() {
            let (t_start, uniform, fade) = if lead_samples > 0 && self.denoised {
                // The drive's periodic part over the lead-in and the record.
                let t = self.record_start - lead_samples as f64 * dt;
                let n = lead_samples + self.uniforms[i].len() - self.first_row;
                (t, (0..n).map(|k| self.periodic[i].at(t + k as f64 * dt)).collect(), FADE_SAMPLES)
            } else if lead_samples > 0 {
                let (t, u) = with_lead_in(
                    self.record_start,
                    dt,
                    &self.uniforms[i][self.first_row..],
                    &self.periodic[i],
                    lead_samples,
                );
                (t, u, FADE_SAMPLES)
            } else {
                (self.first_time, self.uniforms[i].clone(), self.window_start + FADE_SAMPLES)
            };
            let factor = upsampling(dt, step);
            let in_motion = !self.at_rest;
            let table = signal::drive(t_start, dt, &uniform, d.order, factor, None, in_motion);
            let write = |name: String, rows: &[(f64, f64)]| -> Result<(PathBuf, Vec<(f64, f64)>), DiagnoseError> {
                let p = self.out.join(name);
                let padded = record::pad(rows);
                record::write_table(&p, &padded)
                    .map_err(|e| DiagnoseError::Io(format!("writing {}: {e}", p.display())))?;
                Ok((p, padded))
            };
            let (path, rows) = write(format!("driving_{}{suffix}.csv", d.instance), &table.rows)?;
            let (faded, _) = write(
                format!("driving_{}_faded_in{suffix}.csv", d.instance),
                &signal::drive(t_start, dt, &uniform, d.order, factor, Some(fade), in_motion).rows,
            )?;
            // Over the record only: the lead-in is the drive's periodic part,
            // and a double well picks its orbit there.
            let noisy_column: Vec<f64> = uniform
                .iter()
                .enumerate()
                .map(|(k, x)| if k < lead_samples { *x } else { x + self.drive_sigma[i] * rng.gauss() })
                .collect();
            let (noisy, _) = write(
                format!("driving_{}_second_noise{suffix}.csv", d.instance),
                &signal::drive(t_start, dt, &noisy_column, d.order, factor, None, in_motion).rows,
            )?;
            for s in &d.replay.set {
                o.set.push(format!("{}.{}={}", d.instance, s.variable, s.value));
            }
            o.set.push(format!("{}.{}={}", d.instance, d.replay.file, path.display()));
            let swap = |p: &Path| Setting {
                instance: d.instance.clone(),
                variable: d.replay.file.clone(),
                value: StartValue::String(p.display().to_string()),
            };
            out.faded.push(swap(&faded));
            out.noisy.push(swap(&noisy));
            out.tables.push(DrivingTable { instance: d.instance.clone(), variable: d.replay.file.clone(), path, rows });
            out.meta.push((d.column.clone(), table.offset_removed, table.upsampling));
        }
        out.overrides = o;
        Ok(out)
    }
}

/// The replay of the record at one communication step (see `diagnose`).
#[derive(Default)]
pub(in crate::diagnose) struct ReplayTables {
    pub(in crate::diagnose) overrides: Overrides,
    /// The driving tables faded in over their first samples, and with a
    /// second draw of the drive's noise added, as start values that swap
    /// them in.
    pub(in crate::diagnose) faded: Vec<Setting>,
    pub(in crate::diagnose) noisy: Vec<Setting>,
    pub(in crate::diagnose) tables: Vec<DrivingTable>,
    pub(in crate::diagnose) meta: Vec<(String, Option<f64>, usize)>,
}

/// A driving table the replay wrote: the instance and its String variable
/// that name the file, the file, and its rows as written.
pub(in crate::diagnose) struct DrivingTable {
    pub(in crate::diagnose) instance: String,
    pub(in crate::diagnose) variable: String,
    pub(in crate::diagnose) path: PathBuf,
    pub(in crate::diagnose) rows: Vec<(f64, f64)>,
}

/// Gaussian numbers from a seed, for the second draw of a drive's noise.
pub(super) struct NoiseSource(rand_chacha::ChaCha8Rng);

impl NoiseSource {
    pub(super) fn new(seed: u64) -> NoiseSource {
        use rand::SeedableRng;
        NoiseSource(rand_chacha::ChaCha8Rng::seed_from_u64(seed))
    }
    /// A standard normal number (Box-Muller).
    pub(super) fn gauss(&mut self) -> f64 {
        use rand::RngExt;
        let u: f64 = self.0.random::<f64>().max(1e-300);
        let v: f64 = self.0.random::<f64>();
        (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
    }
}
