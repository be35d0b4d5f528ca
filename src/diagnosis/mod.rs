//! Sim-to-real gap diagnosis: given measurements of a study's cases, say
//! **where** the model misses them, **which** candidate effect explains the
//! miss best on held-out cases, and **how far** adding it closes the gap.
//!
//! # Objective
//! Per case `i` with measured map `t` and predicted map `o` (Pa, same
//! grid), the residual vector is
//! `r = [(o_k − t_k)/(p̄·√N)]_k ∪ [(ô_m − s_m)/(|s_m|·√M)]_m`: every sensel
//! `k`, scaled by the measured mean pressure `p̄` and the number `N` of
//! measured active sensels, and every measured sensor scalar `m` (M of them)
//! as a relative error. The gap of a set of cases is the RMS
//! `J = √(mean_i |r_i|²)`. A candidate's explained share on a case set is
//! `1 − J(θ*)²/J(θ₀)²` (θ₀ its no-effect values).
//!
//! # Which
//! The cases are split into a fit subset and a held-out subset
//! ([`DiagnosisOptions::held_out_every`]). Every candidate is screened by
//! a linearised (Gauss–Newton, secant-sensitivity) prediction of its
//! explained share on the fit cases; the `leaders` best are calibrated
//! (bounded coarse scan, then golden section in 1-D or pattern search in
//! 2-D, in log space for scale factors) on the fit cases and scored on the
//! held-out cases. The winner is the leader with the largest held-out
//! explained share; below [`DiagnosisOptions::unexplained_below`] the
//! verdict is "unexplained". The parameter uncertainty is the Gauss–Newton
//! standard error at the optimum, `σ² = s²(JᵀJ)⁻¹` with `s² = |r|²/(n − p)`,
//! treating sensel residuals as independent: neighbouring sensels are
//! correlated, so it is a lower bound.
//!
//! # Forward models and model-form error
//! The forward model is the knee DEA ([`forward::KneeDeaForward`], exact
//! only against itself) or each case's solved FE field
//! ([`forward::KneeFeForward`], sensor effects on the field, model effects
//! by the DEA's multi-fidelity correction). Against measurements the FE
//! field never matches exactly, so [`DiagnosisOptions::model_form`]
//! cross-validates over whole cases and names the best candidate only
//! when its held-out improvement beats its null under nuisance model-form
//! perturbations ([`discrepancy`]).

pub mod blindtest;
pub mod calibrate;
mod cases;
pub mod discrepancy;
pub mod effects;
mod fit;
pub mod forward;
mod maps;
pub mod measured;
mod noise;
mod regions;
mod render;
mod results;

pub use cases::{
    SolveCost, candidates_of_study, forward_of_study, knee_cases_of_study, knee_model_of_study,
    solved_knee_cases,
};
use discrepancy::{Attribution, Discrepancy, NullCache, NullStat};
use effects::{Augment, Candidate, Setting};
use fit::{calibrate, inert, screen, std_errors, values_at};
use forward::{ForwardModel, Observation};
pub use maps::write_maps;
use measured::{Measured, MeasuredErrors};
pub(crate) use noise::film_residual_correlation;
use noise::held_correlation;
pub use noise::{film_noise_floor, noise_floor, residual_correlation};
use rayon::prelude::*;
pub use regions::where_analysis;
pub use results::{CandidateResult, CaseGap, Diagnosis, RegionGap, TrajectoryPoint};
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;

/// Why a diagnosis failed.
#[derive(Debug, thiserror::Error)]
pub enum DiagnosisError {
    /// Bad input (study, options, measurements that do not fit the study).
    #[error("{0}")]
    Input(String),
    /// The forward model failed.
    #[error("forward model: {0}")]
    Model(String),
    /// Measurement file problems.
    #[error("{0}")]
    Measured(#[from] MeasuredErrors),
}

/// Settings of a diagnosis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DiagnosisOptions {
    /// Case `i` is held out when `i % held_out_every == held_out_every / 2`
    /// (3: the middle load of every variant of the knee study).
    pub held_out_every: usize,
    /// How many screened candidates are calibrated.
    pub leaders: usize,
    /// Held-out explained share below which the gap is "unexplained".
    pub unexplained_below: f64,
    /// Restrict the library to these effects (empty: all).
    pub only: Vec<String>,
    /// A winner must also leave held-out map residuals that look like
    /// noise: their neighbour correlation ([`residual_correlation`]) at most
    /// this ([`Attribution::Whiteness`] only).
    pub max_residual_correlation: f64,
    /// Cross-validation over whole cases: with `folds ≥ 2` every measured
    /// case is held out once ([`discrepancy`]); otherwise the one split of
    /// `held_out_every`.
    #[serde(default)]
    pub folds: usize,
    /// How a winner is decided.
    #[serde(default)]
    pub attribution: Attribution,
}

impl DiagnosisOptions {
    /// The settings for a forward model that is not exact (the FE knee
    /// against measurements): 3-fold cross-validation over cases, a winner
    /// must explain ≥ 30 % of the held-out gap and improve it by more than
    /// any nuisance model-form perturbation lets it ([`Attribution::NuisanceNull`]).
    pub fn model_form() -> Self {
        Self {
            folds: 3,
            unexplained_below: 0.3,
            attribution: Attribution::NuisanceNull(Default::default()),
            ..Self::default()
        }
    }
}

impl Default for DiagnosisOptions {
    /// Every third case held out, 4 leaders, unexplained below 50 % or
    /// when the winner leaves spatially correlated residuals (> 0.3).
    fn default() -> Self {
        Self {
            held_out_every: 3,
            leaders: 4,
            unexplained_below: 0.5,
            only: Vec::new(),
            max_residual_correlation: 0.3,
            folds: 0,
            attribution: Attribution::Whiteness,
        }
    }
}

/// A measured target of one case on the nominal grid.
#[derive(Debug, Clone, PartialEq)]
struct Target {
    map: Option<Vec<f64>>,
    scalars: Vec<(String, f64)>,
    p_ref: f64,
    n_ref: f64,
    /// Estimated noise part of this case's `J²` (see [`noise_floor`]).
    noise: f64,
}

/// Residual vector of one case (module docs).
fn residual(o: &Observation, t: &Target) -> Vec<f64> {
    let mut r = Vec::new();
    if let Some(m) = &t.map {
        let w = 1.0 / (t.p_ref * t.n_ref.sqrt());
        r.extend(o.map.iter().zip(m).map(|(a, b)| (a - b) * w));
    }
    let ws = 1.0 / (t.scalars.len().max(1) as f64).sqrt();
    for (k, s) in &t.scalars {
        let pred = o.scalars.get(k).copied().unwrap_or(0.0);
        r.push((pred - s) / s.abs().max(1e-30) * ws);
    }
    r
}

fn sq(r: &[f64]) -> f64 {
    r.iter().map(|x| x * x).sum()
}

struct Problem<'a> {
    model: &'a dyn ForwardModel,
    targets: Vec<Option<Target>>,
}

impl Problem<'_> {
    /// Candidate `c` at parameter values `v`.
    fn at(&self, c: &Candidate<'_>, v: &[f64]) -> Result<Setting, DiagnosisError> {
        c.setting(v, self.model.case_names())
    }

    fn residuals(&self, cases: &[usize], a: &Setting) -> Result<Vec<Vec<f64>>, DiagnosisError> {
        cases
            .par_iter()
            .map(|&i| {
                let o = a.predict(self.model, i)?;
                Ok(self.targets[i]
                    .as_ref()
                    .map_or(Vec::new(), |t| residual(&o, t)))
            })
            .collect()
    }

    fn objective(&self, cases: &[usize], a: &Setting) -> Result<f64, DiagnosisError> {
        let r = self.residuals(cases, a)?;
        Ok((r.iter().map(|x| sq(x)).sum::<f64>() / cases.len().max(1) as f64).sqrt())
    }

    fn stacked(&self, cases: &[usize], a: &Setting) -> Result<Vec<f64>, DiagnosisError> {
        Ok(self.residuals(cases, a)?.concat())
    }
}

fn targets(
    model: &dyn ForwardModel,
    measured: &Measured,
) -> Result<Vec<Option<Target>>, DiagnosisError> {
    let names = model.case_names();
    let film = model.film();
    measured.check_against_film(names, Some(film))?;
    let mut out = Vec::new();
    for (i, n) in names.iter().enumerate() {
        let Some(c) = measured.cases.get(n) else {
            out.push(None);
            continue;
        };
        // a placement in the data places the model's pads there (the
        // registration effects then act from it)
        model.place(i, c.placements(film));
        let values = c.film_values(film);
        let active: Vec<f64> = values
            .as_ref()
            .map(|m| m.iter().copied().filter(|&v| v > 0.0).collect())
            .unwrap_or_default();
        let p_ref = if active.is_empty() {
            1e6
        } else {
            active.iter().sum::<f64>() / active.len() as f64
        };
        let scalars = c
            .scalars
            .iter()
            .filter(|(k, v)| k.starts_with("sensor_") && v.abs() > 0.0)
            .map(|(k, v)| (k.clone(), *v))
            .collect();
        out.push(Some(Target {
            noise: values
                .as_ref()
                .map_or(0.0, |m| film_noise_floor(m, film, p_ref)),
            map: values,
            scalars,
            p_ref,
            n_ref: active.len().max(1) as f64,
        }));
    }
    if out.iter().all(Option::is_none) {
        return Err(DiagnosisError::Input(
            "no measured case matches the study".into(),
        ));
    }
    Ok(out)
}

/// Diagnose the gap between `model` and `measured` with the library's
/// effects (module docs).
pub fn diagnose(
    model: &dyn ForwardModel,
    measured: &Measured,
    opts: &DiagnosisOptions,
) -> Result<Diagnosis, DiagnosisError> {
    diagnose_with(model, measured, &effects::library(), opts)
}

/// Diagnose the gap between `model` and `measured`, trying `candidates`
/// (the library's and a study's own; module docs).
pub fn diagnose_with(
    model: &dyn ForwardModel,
    measured: &Measured,
    candidates: &[Candidate<'_>],
    opts: &DiagnosisOptions,
) -> Result<Diagnosis, DiagnosisError> {
    diagnose_cached(model, measured, candidates, opts, &NullCache::new())
}

/// [`diagnose_with`], with the nuisance nulls of [`Attribution::NuisanceNull`]
/// taken from and added to `nulls` (shared by the diagnoses of one model).
pub fn diagnose_cached(
    model: &dyn ForwardModel,
    measured: &Measured,
    candidates: &[Candidate<'_>],
    opts: &DiagnosisOptions,
    nulls: &NullCache,
) -> Result<Diagnosis, DiagnosisError> {
    let started = std::time::Instant::now();
    if opts.held_out_every < 2 || opts.leaders == 0 {
        return Err(DiagnosisError::Input(
            "held_out_every must be ≥ 2 and leaders ≥ 1".into(),
        ));
    }
    let p = Problem {
        model,
        targets: targets(model, measured)?,
    };
    let names = model.case_names();
    let measured_ids: Vec<usize> = (0..names.len())
        .filter(|&i| p.targets[i].is_some())
        .collect();
    let splits = discrepancy::splits_of(&measured_ids, opts)?;
    let cv = opts.folds >= 2;
    let (fit, held) = if cv {
        (measured_ids.clone(), measured_ids.clone())
    } else {
        splits[0].clone()
    };
    let any_fill = measured_ids.iter().any(|&i| model.has_fill(i));
    // a film of several pads: each pad's registration is a candidate too
    let pad_effects: Vec<Candidate<'_>> = effects::pad_effects(model.film().pads.len())
        .into_iter()
        .filter(|e| candidates.iter().all(|c| c.name() != e.name()))
        .collect();
    let lib: Vec<&Candidate<'_>> = candidates
        .iter()
        .chain(&pad_effects)
        .filter(|e| opts.only.is_empty() || opts.only.iter().any(|n| n == e.name()))
        .filter(|e| !e.needs_fill() || any_fill)
        .collect();
    if lib.is_empty() {
        return Err(DiagnosisError::Input("no candidate effect applies".into()));
    }
    let base = Setting::Augment(Augment::default());
    let r0 = p.stacked(&fit, &base)?;
    let (j0_fit, j0_held) = (p.objective(&fit, &base)?, p.objective(&held, &base)?);
    let mut results = Vec::new();
    for e in &lib {
        let screened = screen(&p, &fit, e, &r0)
            .and_then(|(share, moved)| Ok((share, !moved && inert(&p, &fit, e, &r0)?)));
        let (screening_share, inert, failure) = match screened {
            Ok((share, inert)) => (share, inert, None),
            Err(err) if e.is_declared() => (0.0, false, Some(format!("screening: {err}"))),
            Err(err) => return Err(err),
        };
        results.push(CandidateResult {
            effect: e.name().into(),
            declared: e.is_declared(),
            inert,
            failure,
            param_names: e
                .params()
                .iter()
                .map(|q| {
                    if q.unit.is_empty() {
                        q.name.to_string()
                    } else {
                        format!("{} ({})", q.name, q.unit)
                    }
                })
                .collect(),
            screening_share,
            calibrated: false,
            params: e.base(),
            std_error: vec![0.0; e.params().len()],
            fit_share: 0.0,
            held_out_share: 0.0,
            trajectory: Vec::new(),
        });
    }
    let mut order: Vec<usize> = (0..results.len()).collect();
    order.sort_by(|&a, &b| {
        results[b]
            .screening_share
            .total_cmp(&results[a].screening_share)
            .then(a.cmp(&b))
    });
    order.retain(|&ci| !results[ci].inert && results[ci].failure.is_none());
    for &ci in order.iter().take(opts.leaders) {
        let e = lib[ci];
        let fitted = (|| {
            let (u, jfit, traj) = calibrate(&p, &fit, e)?;
            let v = values_at(e, &u);
            let jh = if cv {
                discrepancy::cv_held(&p, &splits, Some(e))?
            } else {
                p.objective(&held, &p.at(e, &v)?)?
            };
            let se = std_errors(&p, &fit, e, &u)?;
            Ok::<_, DiagnosisError>((v, jfit, jh, se, traj))
        })();
        let (v, jfit, jh, se, traj) = match fitted {
            Ok(f) => f,
            // a study's candidate may reach parameter values its model
            // cannot solve: reported, not fatal
            Err(err) if e.is_declared() => {
                results[ci].failure = Some(format!("calibration: {err}"));
                continue;
            }
            Err(err) => return Err(err),
        };
        let share = |j: f64, j0: f64| {
            if j0 > 0.0 {
                1.0 - (j * j) / (j0 * j0)
            } else {
                0.0
            }
        };
        let res = &mut results[ci];
        res.calibrated = true;
        res.fit_share = share(jfit, j0_fit);
        res.held_out_share = share(jh, j0_held);
        res.std_error = se;
        res.params = v;
        res.trajectory = traj;
    }
    results.sort_by(|a, b| {
        b.calibrated
            .cmp(&a.calibrated)
            .then(b.held_out_share.total_cmp(&a.held_out_share))
            .then(b.screening_share.total_cmp(&a.screening_share))
            .then(a.effect.cmp(&b.effect))
    });
    let noise_held = (held
        .iter()
        .filter_map(|&i| p.targets[i].as_ref().map(|t| t.noise))
        .sum::<f64>()
        / held.len() as f64)
        .sqrt();
    let by_name = |n: &str| {
        lib.iter()
            .copied()
            .find(|c| c.name() == n)
            .ok_or_else(|| DiagnosisError::Input(format!("no effect `{n}`")))
    };
    // only the best calibrated candidate can win: when it fails its null
    // the gap is unexplained (a runner-up that passes its own null would
    // be named for a gap that a better-fitting nuisance-like effect explains)
    let mut null = None;
    if let Attribution::NuisanceNull(spec) = &opts.attribution
        && let Some(r) = results.first().filter(|r| r.calibrated)
    {
        let st =
            discrepancy::null_stat(&p, &measured_ids, &splits, by_name(&r.effect)?, spec, nulls)?;
        null = Some((r.effect.clone(), st));
    }
    let after = results
        .first()
        .filter(|r| r.calibrated)
        .map(|r| j0_held * (1.0 - r.held_out_share).max(0.0).sqrt());
    let best_setting = match results.first().filter(|r| r.calibrated) {
        Some(r) => Some(p.at(by_name(&r.effect)?, &r.params)?),
        None => None,
    };
    let correlation = match &best_setting {
        Some(a) => held_correlation(&p, &held, a)?,
        None => f64::NAN,
    };
    let base_correlation = held_correlation(&p, &held, &base)?;
    let improvement = results
        .first()
        .filter(|r| r.calibrated)
        .map(|r| j0_held * j0_held * r.held_out_share);
    let winner = results
        .first()
        .filter(|r| {
            r.calibrated
                && r.held_out_share >= opts.unexplained_below
                && match &opts.attribution {
                    Attribution::Whiteness => correlation <= opts.max_residual_correlation,
                    Attribution::NuisanceNull(_) => null.as_ref().is_some_and(|(n, st)| {
                        *n == r.effect && improvement.is_some_and(|g| g > st.threshold)
                    }),
                }
        })
        .map(|r| r.effect.clone());
    let win_aug = if winner.is_some() { best_setting } else { None };
    let discrepancy = discrepancy::discrepancy_of(
        &p,
        &measured_ids,
        win_aug.as_ref().unwrap_or(&base),
        winner.as_deref().unwrap_or("base"),
    )?;
    let film = model.film();
    let mut cases = Vec::new();
    for &i in &measured_ids {
        let Some(t) = &p.targets[i] else { continue };
        let ob = base.predict(model, i)?;
        let ow = win_aug.as_ref().map(|a| a.predict(model, i)).transpose()?;
        let mut metrics = Vec::new();
        for (kname, s) in &t.scalars {
            metrics.push((
                kname.clone(),
                *s,
                ob.scalars.get(kname).copied().unwrap_or(0.0),
                ow.as_ref()
                    .map(|o| o.scalars.get(kname).copied().unwrap_or(0.0)),
            ));
        }
        let (regions, residual_map) = match &t.map {
            Some(m) => (
                where_analysis(film, m, &ob.map, model.landmarks(i)),
                m.iter().zip(&ob.map).map(|(a, b)| a - b).collect(),
            ),
            None => (Vec::new(), Vec::new()),
        };
        cases.push(CaseGap {
            case: names[i].clone(),
            held_out: held.contains(&i),
            metrics,
            regions,
            objective: (
                sq(&residual(&ob, t)).sqrt(),
                ow.as_ref().map(|o| sq(&residual(o, t)).sqrt()),
            ),
            residual_map,
        });
    }
    Ok(Diagnosis {
        fit_cases: fit.iter().map(|&i| names[i].clone()).collect(),
        held_out_cases: held.iter().map(|&i| names[i].clone()).collect(),
        base_objective: (j0_fit, j0_held),
        candidates: results,
        winner,
        unexplained_below: opts.unexplained_below,
        max_residual_correlation: opts.max_residual_correlation,
        held_out_noise: noise_held,
        residual_correlation: (base_correlation, correlation),
        held_out_after: after,
        cases,
        folds: if cv { splits.len() } else { 0 },
        held_out_improvement: improvement,
        null,
        discrepancy: Some(discrepancy),
        seconds: started.elapsed().as_secs_f64(),
    })
}
