//! Stage 5 of the loop, **select**: the verdict and the best model, from
//! the figures of the stages before it and no simulation.
//!
//! - `none`: the declared model is within [`FLOOR_FACTOR`] x the noise
//!   floor on both parts of the record.
//! - `parameter`: the calibrated model is, and pays by AIC.
//! - `effect`: the trace's chosen effects pay by AIC ([`pays`]) and end
//!   within the floor, or divide the held-out error of the model they are
//!   added to by [`FOUND_FACTOR`] (a real record always keeps a remainder
//!   above the floor of a perfect model).
//! - `unexplained`: nothing does; the best attempt is still reported.
//!
//! The best model found is "after" whatever the verdict.

use super::calibrate::{within, Calibrated};
use super::error::{Errors, NoiseFloor};
use super::trace::Traced;
use super::{Best, Calibration, Candidate, FitParam, Sensor, Setting, Verdict, AIC_MARGIN, FLOOR_FACTOR, FOUND_FACTOR};
use std::collections::BTreeMap;

/// The model kept as "after".
#[derive(Debug, Clone, Default)]
pub struct BestModel {
    /// `declared`, `calibrated`, or `effect on instance + ...`.
    pub name: String,
    pub settings: Vec<Setting>,
    pub sensor: Option<Sensor>,
    pub parameters: BTreeMap<String, f64>,
    /// Its fitted dimensions (refined when its step is made finer).
    pub dims: Vec<FitParam>,
}

impl BestModel {
    pub fn is_declared(&self) -> bool {
        self.settings.is_empty() && self.sensor.is_none()
    }
}

/// What the uncertainty of the selection is computed for.
#[derive(Debug, Clone)]
pub enum Explanation {
    /// No fix: `none` or `unexplained`.
    Nothing,
    /// The calibrated parameters (those that moved from their declared
    /// values are selected).
    Parameters(Candidate),
    /// The chosen effects, and one candidate that carries all their parameters.
    Effects(Vec<Candidate>, Candidate),
}

/// The select stage's result.
#[derive(Debug, Clone)]
pub struct Selection {
    pub verdict: Verdict,
    pub best: BestModel,
    pub explanation: Explanation,
    pub notes: Vec<String>,
    /// Findings that could be read two ways (a delay near half a period).
    pub ambiguous: Vec<String>,
}

/// An effect pays against what it is added to: a lower AIC by
/// [`AIC_MARGIN`] and a lower held-out error.
pub fn pays(c: &Candidate, aic: f64, held_out: f64) -> bool {
    c.error_after.is_finite() && c.aic < aic - AIC_MARGIN && c.held_out_after < held_out
}

/// The lowest AIC; among candidates within the margin of it, the one with
/// the fewest parameters (an effect that nests another, as asymmetric_well
/// nests cubic_stiffness, must pay for what it adds).
pub fn by_aic(cs: &[Candidate]) -> Option<Candidate> {
    let best = cs.iter().filter(|c| c.error_after.is_finite()).map(|c| c.aic).fold(f64::INFINITY, f64::min);
    cs.iter()
        .filter(|c| c.error_after.is_finite() && c.aic <= best + AIC_MARGIN)
        .min_by(|a, b| a.k.cmp(&b.k).then(a.aic.total_cmp(&b.aic)))
        .cloned()
}

/// A candidate whose held-out error is within the floor.
pub fn explained(c: &Candidate, floor: &NoiseFloor) -> bool {
    c.held_out_after <= FLOOR_FACTOR * floor.held_out
}

/// The calibrated model explains the record: within the floor, and it pays
/// by AIC against the declared one.
pub fn calibration_explains(cal: &Calibrated) -> bool {
    cal.fit.as_ref().is_some_and(|c| within(&c.errors, &cal.floor) && c.aic < cal.declared.aic - AIC_MARGIN)
}

/// The verdict and the best model. `declared_within` says the declared
/// model was within the floor before any calibration; `traced` is None
/// when the trace did not run; `f_dom` is the dominant frequency [Hz].
pub fn select(declared_within: bool, cal: &Calibrated, traced: Option<&Traced>, f_dom: f64) -> Selection {
    let mut out = Selection {
        verdict: Verdict::Unexplained,
        best: BestModel { name: "declared".into(), ..BestModel::default() },
        explanation: Explanation::Nothing,
        notes: Vec::new(),
        ambiguous: Vec::new(),
    };
    let calibrated = |c: &Candidate| BestModel {
        name: "calibrated".into(),
        settings: c.settings.clone(),
        sensor: None,
        parameters: c.parameters.clone(),
        dims: cal.params.clone(),
    };
    if declared_within {
        out.verdict = Verdict::None;
        return out;
    }
    if let Some(c) = cal.fit.as_ref().filter(|_| calibration_explains(cal)) {
        out.verdict = Verdict::Parameter;
        if let Some(at) = cal.calibration.as_ref().map(|k| &k.at_bound).filter(|b| !b.is_empty()) {
            out.notes.push(format!("{} ended at a bound of its box", at.join(", ")));
        }
        out.explanation = Explanation::Parameters(c.clone());
        out.best = calibrated(c);
        return out;
    }
    let (_, held_ref) = cal.reference();
    let reference = if cal.fit.is_some() { "calibrated" } else { "declared" };
    let floor = &cal.floor;
    if let Some(t) = traced {
        let chosen = &t.chosen;
        for c in chosen.iter().filter(|c| c.effect == "sensor_delay") {
            let tau = c.parameters["tau"];
            let period = 1.0 / f_dom;
            let phase = (tau / period).fract();
            if (phase - 0.5).abs() < 0.1 {
                out.ambiguous.push(format!("sensor_delay {tau:.4e} s on {} is within a tenth of a period of half the dominant period ({:.4e} s): on a narrow-band record it cannot be told from a reversed polarity", c.instance, 0.5 * period));
            }
        }
        let effects = |last: &Candidate| BestModel {
            name: chosen_name(chosen),
            settings: last.settings.clone(),
            sensor: last.sensor,
            parameters: chosen.iter().flat_map(|c| c.parameters.clone()).collect(),
            dims: union_of_dims(chosen),
        };
        match chosen.last() {
            Some(last) if explained(last, floor) || FOUND_FACTOR * last.held_out_after <= held_ref => {
                out.verdict = Verdict::Effect;
                let mut all = last.clone();
                for c in chosen {
                    all.parameters.extend(c.parameters.clone());
                }
                if !explained(last, floor) {
                    out.notes.push(format!(
                        "found, with a remainder: the held-out error falls from {held_ref:.4} ({reference}) to {:.4}, {:.1} times the noise floor {:.4}; what remains is outside the vocabulary or in the record",
                        last.held_out_after,
                        last.held_out_after / floor.held_out.max(1e-300),
                        floor.held_out
                    ));
                }
                out.best = BestModel { parameters: all.parameters.clone(), ..effects(last) };
                out.explanation = Explanation::Effects(chosen.clone(), all);
            }
            Some(last) => {
                out.notes.push(format!(
                    "best explanation {}: held-out error {:.4} against {held_ref:.4} {reference}, not within {FLOOR_FACTOR} x the noise floor ({:.4}) nor {FOUND_FACTOR} times lower; no fix is proposed",
                    chosen_name(chosen),
                    last.held_out_after,
                    FLOOR_FACTOR * floor.held_out
                ));
                out.best = effects(last);
            }
            None => {
                if let Some(b) = by_aic(&t.candidates) {
                    out.notes.push(format!(
                        "closest attempt {} on {}: held-out error {:.4} against {held_ref:.4} {reference} (noise floor {:.4})",
                        b.effect, b.instance, b.held_out_after, floor.held_out
                    ));
                }
            }
        }
    }
    // With no effect kept: the calibrated model when it pays against the
    // declared one.
    if out.best.is_declared() {
        if let Some(c) = cal
            .fit
            .as_ref()
            .filter(|c| c.aic < cal.declared.aic - AIC_MARGIN && c.held_out_after < cal.declared.errors.held_out)
        {
            out.best = calibrated(c);
        }
    }
    out
}

/// The summary of the best model ("after"): the model it is measured
/// against, the share of that model's held-out error above the floor it
/// explains, its error in floors, and the calibration's flags.
pub fn best(model: &BestModel, after: &Errors, declared_held_out: f64, cal: &Calibrated) -> Best {
    let (reference, reference_held_out) = match model.name.as_str() {
        "declared" | "calibrated" => ("declared".to_string(), declared_held_out),
        _ => (if cal.fit.is_some() { "calibrated" } else { "declared" }.to_string(), cal.reference().1),
    };
    let f2 = cal.floor.held_out * cal.floor.held_out;
    let excess = |e: f64| (e * e - f2).max(0.0);
    let explained_share = if excess(reference_held_out) > 0.0 {
        (1.0 - excess(after.held_out) / excess(reference_held_out)).clamp(-1e6, 1.0)
    } else {
        1.0
    };
    Best {
        model: model.name.clone(),
        parameters: model.parameters.clone(),
        reference,
        reference_held_out,
        explained_share,
        floors: after.held_out / cal.floor.held_out.max(1e-300),
        flags: cal.calibration.as_ref().map(flags).unwrap_or_default(),
    }
}

/// What the calibration found on the way.
fn flags(c: &Calibration) -> Vec<String> {
    let mut out: Vec<String> = c
        .at_bound
        .iter()
        .map(|p| {
            if c.at_physical_limit.contains(p) {
                format!("{p} at its physical limit")
            } else {
                format!("{p} at the bound of its box")
            }
        })
        .collect();
    if c.worse_than_mean {
        out.push("the calibration alone is worse than the mean".into());
    }
    out
}

/// The fitted dimensions of a selection, each once.
fn union_of_dims(chosen: &[Candidate]) -> Vec<FitParam> {
    let mut out: Vec<FitParam> = Vec::new();
    for d in chosen.iter().flat_map(|c| c.dims.iter()) {
        if !out.iter().any(|p| p.0 == d.0 && p.1 == d.1) {
            out.push(d.clone());
        }
    }
    out
}

/// The effects of a selection, as `effect on instance + ...`.
fn chosen_name(chosen: &[Candidate]) -> String {
    chosen.iter().map(|c| format!("{} on {}", c.effect, c.instance)).collect::<Vec<_>>().join(" + ")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::diagnose::condition::Declared;
    use crate::diagnose::evaluate::Context;
    use harness_master::RunResult;

    fn floor(held_out: f64) -> NoiseFloor {
        NoiseFloor {
            fit: held_out,
            held_out,
            measured_fit: held_out,
            measured_held_out: held_out,
            drive_fit: 0.0,
            drive_held_out: 0.0,
            sigma: BTreeMap::new(),
        }
    }

    /// A declared model with this held-out error and AIC, no calibration.
    fn calibrated(held_out: f64, aic: f64, floor_held_out: f64) -> Calibrated {
        let channels = vec!["a.x".to_string()];
        let times: Vec<f64> = (0..100).map(|k| k as f64).collect();
        let cx = Context::new(&channels, &times, std::slice::from_ref(&times), 0, 0.3, false);
        let declared = Declared {
            run: RunResult::default(),
            cx,
            skip: 0.0,
            skip_source: "--skip".into(),
            errors: Errors { total: held_out, held_out, ..Errors::default() },
            layer: BTreeMap::new(),
            aic,
        };
        Calibrated::none(declared, floor(floor_held_out), Vec::new())
    }

    fn effect(name: &str, k: usize, aic: f64, held_out: f64) -> Candidate {
        Candidate {
            effect: name.into(),
            instance: "a".into(),
            parameters: BTreeMap::from([(format!("{name}_p"), 1.0)]),
            settings: vec![Setting {
                instance: "a".into(),
                variable: format!("{name}_p"),
                value: harness_system::scenario::StartValue::Real(1.0),
            }],
            k,
            aic,
            error_after: held_out,
            held_out_after: held_out,
            ..Candidate::default()
        }
    }

    fn traced(chosen: Vec<Candidate>, others: Vec<Candidate>) -> Traced {
        let mut candidates = chosen.clone();
        candidates.extend(others);
        Traced { candidates, chosen, notes: Vec::new() }
    }

    #[test]
    fn an_effect_that_nests_another_must_pay_for_its_extra_parameters() {
        // Within the margin of the lowest AIC the fewer parameters win;
        // beyond it the lower AIC does; a candidate that failed never does.
        let cubic = effect("cubic", 1, -500.0, 0.01);
        let asymmetric = effect("asymmetric", 2, -505.0, 0.009);
        let failed = effect("failed", 1, -900.0, f64::NAN);
        assert_eq!(by_aic(&[asymmetric.clone(), cubic.clone(), failed.clone()]).unwrap().effect, "cubic");
        let far_better = effect("asymmetric", 2, -500.0 - 2.0 * AIC_MARGIN, 0.009);
        assert_eq!(by_aic(&[far_better, cubic.clone()]).unwrap().effect, "asymmetric");
        assert!(by_aic(&[failed]).is_none());
        // Paying needs both the AIC margin and a lower held-out error.
        assert!(pays(&cubic, -500.0 + AIC_MARGIN + 1.0, 0.02));
        assert!(!pays(&cubic, -500.0 + AIC_MARGIN - 1.0, 0.02));
        assert!(!pays(&cubic, 0.0, 0.005));
    }

    #[test]
    fn the_declared_model_within_the_floor_is_none() {
        let cal = calibrated(0.011, 0.0, 0.01);
        let s = select(true, &cal, None, 1.0);
        assert_eq!(s.verdict, Verdict::None);
        assert!(s.best.is_declared());
    }

    #[test]
    fn an_effect_that_divides_the_error_by_the_factor_is_found_with_its_remainder() {
        // Held-out 0.157 -> 0.008 against a floor of 0.0019: above 1.5
        // floors, but 19.6 times lower (the Silverbox case).
        let cal = calibrated(0.157, 0.0, 0.0019);
        let cubic = effect("cubic_stiffness", 1, -900.0, 0.008);
        let s = select(false, &cal, Some(&traced(vec![cubic.clone()], vec![])), 1.0);
        assert_eq!(s.verdict, Verdict::Effect, "{:?}", s.notes);
        assert_eq!(s.best.name, "cubic_stiffness on a");
        assert!(s.notes.iter().any(|n| n.starts_with("found, with a remainder")), "{:?}", s.notes);
        let b = best(&s.best, &Errors { held_out: 0.008, ..Errors::default() }, 0.157, &cal);
        assert_eq!(b.reference, "declared");
        // Of the mean square above the floor, 0.157^2 - f^2 against 0.008^2 - f^2.
        let f2 = 0.0019f64.powi(2);
        let share = 1.0 - (0.008f64.powi(2) - f2) / (0.157f64.powi(2) - f2);
        assert!((b.explained_share - share).abs() < 1e-12, "{}", b.explained_share);
        assert!((b.floors - 0.008 / 0.0019).abs() < 1e-12);
    }

    #[test]
    fn an_effect_that_helps_too_little_is_unexplained_but_still_the_best() {
        // 0.157 -> 0.05: not within the floor, and only 3.1 times lower.
        let cal = calibrated(0.157, 0.0, 0.0019);
        let weak = effect("cubic_stiffness", 1, -100.0, 0.05);
        let s = select(false, &cal, Some(&traced(vec![weak], vec![])), 1.0);
        assert_eq!(s.verdict, Verdict::Unexplained);
        assert_eq!(s.best.name, "cubic_stiffness on a");
        assert!(matches!(s.explanation, Explanation::Nothing));
        assert!(s.notes.iter().any(|n| n.starts_with("best explanation")), "{:?}", s.notes);
    }

    #[test]
    fn with_nothing_chosen_the_closest_attempt_is_named() {
        let cal = calibrated(0.157, 0.0, 0.0019);
        let s = select(false, &cal, Some(&traced(vec![], vec![effect("gap", 1, 5.0, 0.2)])), 1.0);
        assert_eq!(s.verdict, Verdict::Unexplained);
        assert!(s.best.is_declared());
        assert!(s.notes.iter().any(|n| n.starts_with("closest attempt gap on a")), "{:?}", s.notes);
    }

    #[test]
    fn a_delay_near_half_a_period_is_ambiguous() {
        let cal = calibrated(0.157, 0.0, 0.0019);
        let mut delay = effect("sensor_delay", 1, -900.0, 0.002);
        delay.parameters = BTreeMap::from([("tau".to_string(), 0.52)]);
        let s = select(false, &cal, Some(&traced(vec![delay.clone()], vec![])), 1.0);
        assert_eq!(s.ambiguous.len(), 1, "{:?}", s.ambiguous);
        delay.parameters = BTreeMap::from([("tau".to_string(), 0.2)]);
        let s = select(false, &cal, Some(&traced(vec![delay], vec![])), 1.0);
        assert!(s.ambiguous.is_empty());
    }
}
