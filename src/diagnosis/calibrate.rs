//! Calibration: a study's parameters fitted to measurements (the study
//! language's `calibrate` statement).
//!
//! Every evaluation sets the fitted parameters in a copy of the study and
//! solves the calibrated cases through the ordinary runner, so each solve
//! is a cache entry keyed by its parameters: a calibration that is rerun
//! (or whose trajectory revisits a point) solves nothing. The objective is
//! the diagnosis's gap `J` ([`super`], "Objective") or `1 − CCC` of the
//! pressure maps. The search is bounded: a five-point scan of each
//! parameter, then golden-section refinement of the best bracket
//! (coordinate-wise, cycling, when several parameters are fitted), in log
//! space when both bounds are positive. The uncertainty is the
//! Gauss–Newton standard error at the optimum (central differences of the
//! residual vector), with independent residuals assumed: a lower bound.

use super::measured::{Measured, MeasuredErrors};
use crate::measure::sensor;
use crate::runner::{self, Pipeline, RunOptions, Status};
use crate::study::{Calibration, Objective, Study, units};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt::Write as _;

/// Why a calibration could not run.
#[derive(Debug, thiserror::Error)]
pub enum CalibrationError {
    /// The runner refused the cases (bad `cases` glob, no case).
    #[error("calibration `{name}`: {source}")]
    Run {
        /// The calibration.
        name: String,
        /// The runner's error.
        source: runner::RunError,
    },
    /// The measurements do not fit the study.
    #[error("calibration `{name}`: bad measurements:\n{source}")]
    Measured {
        /// The calibration.
        name: String,
        /// Every problem found.
        source: MeasuredErrors,
    },
    /// Nothing measured matches a calibrated case, or a measured metric is
    /// not produced by the model.
    #[error("calibration `{name}`: {message}")]
    Mismatch {
        /// The calibration.
        name: String,
        /// What does not match.
        message: String,
    },
}

/// One evaluation of the objective.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    /// Parameter values, SI, in the order of the calibration's fits.
    pub params: Vec<f64>,
    /// The objective (`+∞` when a case failed to solve).
    pub objective: f64,
    /// Stages computed for this evaluation (0: everything from the cache).
    pub computed: usize,
    /// Why it is infinite, when a case failed.
    pub failure: Option<String>,
}

/// One measured quantity next to the calibrated model's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Comparison {
    /// The case.
    pub case: String,
    /// A metric name, or for the pressure map `map_rms_residual` (sensel RMS
    /// residual over the measured mean pressure; ideal 0) and `map_ccc`
    /// (ideal 1).
    pub quantity: String,
    /// The model's value at the start (bounds' centre), SI.
    pub start: f64,
    /// The model's value at the optimum, SI.
    pub best: f64,
    /// The measured value, SI (for the map rows: the ideal value).
    pub measured: f64,
}

/// What a calibration found.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CalibrationResult {
    /// The calibration's name.
    pub name: String,
    /// The fitted parameters (`material.cartilage.G`, ...).
    pub parameters: Vec<String>,
    /// Their bounds, SI.
    pub bounds: Vec<[f64; 2]>,
    /// The objective's name.
    pub objective: String,
    /// The calibrated cases.
    pub cases: Vec<String>,
    /// Best parameter values, SI.
    pub best: Vec<f64>,
    /// The objective there.
    pub best_objective: f64,
    /// The objective at the start (the bounds' centre).
    pub start_objective: f64,
    /// Gauss–Newton standard errors, SI (`None` for `one_minus_ccc`, or
    /// when the residuals do not determine them).
    pub standard_error: Option<Vec<f64>>,
    /// Whether the search ended by the tolerance (every bracket narrower,
    /// and for several parameters a last cycle that moved none of them by
    /// more), not by the evaluation budget.
    pub converged: bool,
    /// Every evaluation in order (the objective's trajectory).
    pub trajectory: Vec<Evaluation>,
    /// Measured against modelled, at the start and at the optimum.
    pub comparisons: Vec<Comparison>,
}

/// Residuals and comparison values of one evaluation.
struct Outcome {
    objective: f64,
    residuals: Vec<f64>,
    values: Vec<(String, String, f64, f64)>,
    computed: usize,
    failure: Option<String>,
}

/// Fit `cal`'s parameters of `study` to `measured`, solving through
/// `pipeline` with `opts` (cache folder, threads). `progress` sees every
/// evaluation as it completes.
pub fn calibrate(
    study: &Study,
    cal: &Calibration,
    measured: &Measured,
    pipeline: &dyn Pipeline,
    opts: &RunOptions,
    progress: &dyn Fn(&Evaluation),
) -> Result<CalibrationResult, CalibrationError> {
    let name = cal.name.clone();
    let selected = runner::select_cases(study, cal.cases.as_deref()).map_err(|e| match e {
        runner::RunError::NoCase { pattern, example } => CalibrationError::Mismatch {
            name: name.clone(),
            message: format!(
                "`cases = \"{pattern}\"` matches no case of the study; cases are named like `{example}`"
            ),
        },
        source => CalibrationError::Run {
            name: name.clone(),
            source,
        },
    })?;
    let all: Vec<String> = crate::study::expand(study)
        .unwrap_or_default()
        .into_iter()
        .map(|c| c.name)
        .collect();
    let film = study_film(study);
    measured
        .check_against_film(&all, film.as_ref())
        .map_err(|source| CalibrationError::Measured {
            name: name.clone(),
            source,
        })?;
    let cases: Vec<String> = selected
        .iter()
        .map(|c| c.name.clone())
        .filter(|n| measured.cases.contains_key(n))
        .collect();
    if cases.is_empty() {
        return Err(CalibrationError::Mismatch {
            name,
            message: format!(
                "no calibrated case is measured in {} (calibrated: {}; measured: {})",
                measured.file,
                selected
                    .iter()
                    .map(|c| c.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", "),
                measured
                    .cases
                    .keys()
                    .map(String::as_str)
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        });
    }
    if let Some(c) = cases.iter().find(|c| {
        let m = &measured.cases[*c];
        m.map
            .iter()
            .chain(m.pads.iter().map(|p| &p.map))
            .any(|m| m.origin.is_some() || m.rotation.is_some())
    }) {
        return Err(CalibrationError::Mismatch {
            name,
            message: format!(
                "case `{c}` in {}: a map placed away from the nominal sensor (explicit origin or \
                 rotation) is not supported; export it on the study's sensor grid",
                measured.file
            ),
        });
    }
    if cal.objective == Objective::OneMinusCcc
        && !cases
            .iter()
            .any(|c| measured.cases[c].map.is_some() || !measured.cases[c].pads.is_empty())
    {
        return Err(CalibrationError::Mismatch {
            name,
            message: "objective `one_minus_ccc` needs measured pressure maps; the data have none"
                .into(),
        });
    }

    // `--only` for the runner: exactly the measured calibrated cases.
    let only = if cases.len() == all.len() {
        None
    } else {
        Some(format!("{{{}}}", cases.join(",")))
    };
    let run_opts = RunOptions {
        only,
        quiet: true,
        ..opts.clone()
    };
    let map_u = |u: &[f64]| -> Vec<f64> {
        cal.fits
            .iter()
            .zip(u)
            .map(|(f, &u)| from_unit(f.low, f.high, u))
            .collect()
    };

    let mut trajectory: Vec<Evaluation> = Vec::new();
    let mut outcomes: BTreeMap<Vec<u64>, Outcome> = BTreeMap::new();
    let evaluate = |u: &[f64],
                    trajectory: &mut Vec<Evaluation>,
                    outcomes: &mut BTreeMap<Vec<u64>, Outcome>|
     -> Result<f64, CalibrationError> {
        let key: Vec<u64> = u.iter().map(|x| x.to_bits()).collect();
        if let Some(o) = outcomes.get(&key) {
            return Ok(o.objective);
        }
        let x = map_u(u);
        let s = study.with_values(&cal.fits, &x);
        let report =
            runner::run(&s, pipeline, &run_opts).map_err(|source| CalibrationError::Run {
                name: cal.name.clone(),
                source,
            })?;
        let o = outcome(cal, &report, &cases, measured, film.as_ref())?;
        let e = Evaluation {
            params: x,
            objective: o.objective,
            computed: o.computed,
            failure: o.failure.clone(),
        };
        progress(&e);
        trajectory.push(e);
        let j = o.objective;
        outcomes.insert(key, o);
        Ok(j)
    };

    let p = cal.fits.len();
    let start_key: Vec<u64> = vec![0.5f64.to_bits(); p];
    let found = {
        let mut f = |u: &[f64]| -> Result<(f64, bool), CalibrationError> {
            let before = trajectory.len();
            let j = evaluate(u, &mut trajectory, &mut outcomes)?;
            Ok((j, trajectory.len() > before))
        };
        search(p, cal.max_evaluations, cal.tolerance, &mut f)?
    };
    let (start_objective, best, converged) = (found.start_objective, found.best, found.converged);
    let u = found.best_u;
    if !best.is_finite() {
        let why = trajectory
            .iter()
            .find_map(|e| e.failure.clone())
            .unwrap_or_else(|| "non-finite objective".into());
        return Err(CalibrationError::Mismatch {
            name,
            message: format!("no evaluation gave a finite objective (first failure: {why})"),
        });
    }
    let best_u = u.clone();
    let best_key: Vec<u64> = best_u.iter().map(|x| x.to_bits()).collect();

    // Gauss–Newton standard error from central differences of the residuals.
    let standard_error = if cal.objective == Objective::Rms && best.is_finite() {
        let h = (4.0 * cal.tolerance).clamp(1e-4, 0.02);
        let r0 = outcomes[&best_key].residuals.clone();
        let mut jac: Vec<Vec<f64>> = Vec::new();
        for k in 0..p {
            let (mut up, mut dn) = (best_u.clone(), best_u.clone());
            up[k] = (best_u[k] + h).min(1.0);
            dn[k] = (best_u[k] - h).max(0.0);
            evaluate(&up, &mut trajectory, &mut outcomes)?;
            evaluate(&dn, &mut trajectory, &mut outcomes)?;
            let ku: Vec<u64> = up.iter().map(|x| x.to_bits()).collect();
            let kd: Vec<u64> = dn.iter().map(|x| x.to_bits()).collect();
            let (ru, rd) = (&outcomes[&ku].residuals, &outcomes[&kd].residuals);
            // derivative with respect to the physical parameter
            let dx = from_unit(cal.fits[k].low, cal.fits[k].high, up[k])
                - from_unit(cal.fits[k].low, cal.fits[k].high, dn[k]);
            // an optimum on a bound is constrained: no interior error
            let on_bound = best_u[k] < h || best_u[k] > 1.0 - h;
            if ru.len() != r0.len() || rd.len() != r0.len() || dx == 0.0 || on_bound {
                jac.clear();
                break;
            }
            jac.push(ru.iter().zip(rd).map(|(a, b)| (a - b) / dx).collect());
        }
        // only residuals that carry information (sensels read zero by both
        // the model and the film everywhere nearby do not)
        let live: Vec<usize> = (0..r0.len())
            .filter(|&i| r0[i] != 0.0 || jac.iter().any(|c| c[i] != 0.0))
            .collect();
        let jac: Vec<Vec<f64>> = jac
            .iter()
            .map(|c| live.iter().map(|&i| c[i]).collect())
            .collect();
        let r0: Vec<f64> = live.iter().map(|&i| r0[i]).collect();
        gauss_newton_error(&jac, &r0)
    } else {
        None
    };

    let (o0, ob) = (&outcomes[&start_key], &outcomes[&best_key]);
    let comparisons = ob
        .values
        .iter()
        .map(|(case, q, best, meas)| Comparison {
            case: case.clone(),
            quantity: q.clone(),
            start: o0
                .values
                .iter()
                .find(|v| &v.0 == case && &v.1 == q)
                .map_or(f64::NAN, |v| v.2),
            best: *best,
            measured: *meas,
        })
        .collect();
    Ok(CalibrationResult {
        name: cal.name.clone(),
        parameters: cal.fits.iter().map(|f| f.target.to_string()).collect(),
        bounds: cal.fits.iter().map(|f| [f.low, f.high]).collect(),
        objective: cal.objective.name().to_string(),
        cases,
        best: map_u(&best_u),
        best_objective: best,
        start_objective,
        standard_error,
        converged,
        trajectory,
        comparisons,
    })
}

/// The objective [`search`] minimises: value at unit coordinates, and
/// whether it was a new evaluation.
type SearchObjective<'a, E> = dyn FnMut(&[f64]) -> Result<(f64, bool), E> + 'a;

/// What [`search`] found, in unit coordinates.
#[derive(Debug, Clone, PartialEq)]
struct Search {
    start_objective: f64,
    best_u: Vec<f64>,
    best: f64,
    converged: bool,
}

/// The bounded search of the module docs over `p` unit coordinates,
/// starting at the centre: per coordinate a five-point scan (the whole
/// range first, later a window around the current value of at least an
/// eighth of the range), then golden section of the best bracket to
/// `tolerance`; several coordinates cycle (at most six times) until a cycle
/// moves none by more than `tolerance`. `f` returns the objective and
/// whether it was a new evaluation (repeats are free); at most `budget` new
/// ones are made.
fn search<E>(
    p: usize,
    budget: usize,
    tolerance: f64,
    f: &mut SearchObjective<'_, E>,
) -> Result<Search, E> {
    let count = std::cell::Cell::new(0usize);
    let mut eval = |u: &[f64]| -> Result<f64, E> {
        let (j, new) = f(u)?;
        if new {
            count.set(count.get() + 1);
        }
        Ok(j)
    };
    let mut u = vec![0.5; p];
    let start_objective = eval(&u)?;
    let mut best = start_objective;
    // how far each coordinate moved in the last cycle (unit coordinates)
    let mut moved = vec![1.0f64; p];
    let mut cut = false;
    let mut narrow = true;
    let mut settled = false;
    let phi = 0.5 * (5f64.sqrt() - 1.0);
    'search: for cycle in 0..if p == 1 { 1 } else { 6 } {
        let mut moves = vec![0.0f64; p];
        narrow = true;
        for k in 0..p {
            let start_k = u[k];
            // five-point scan of coordinate k: the whole range on the first
            // cycle, then a window around the current value that does not
            // shrink below an eighth of the range
            let (lo, hi) = if cycle == 0 {
                (0.0, 1.0)
            } else {
                let w = (4.0 * moved[k]).clamp(0.125, 1.0);
                ((u[k] - w / 2.0).max(0.0), (u[k] + w / 2.0).min(1.0))
            };
            let grid: Vec<f64> = (0..5).map(|i| lo + (hi - lo) * i as f64 / 4.0).collect();
            let mut values = Vec::with_capacity(5);
            for &g in &grid {
                if count.get() >= budget {
                    cut = true;
                    break 'search;
                }
                let mut v = u.clone();
                v[k] = g;
                values.push(eval(&v)?);
            }
            let i = (0..5)
                .min_by(|&a, &b| values[a].total_cmp(&values[b]))
                .unwrap_or(2);
            let (mut a, mut b) = (grid[i.saturating_sub(1)], grid[(i + 1).min(4)]);
            if values[i] < best {
                best = values[i];
                u[k] = grid[i];
            }
            // golden section on [a, b]
            let at = |t: f64, u: &[f64]| {
                let mut v = u.to_vec();
                v[k] = t;
                v
            };
            if count.get() + 2 > budget {
                cut = true;
                break 'search;
            }
            let mut c = b - phi * (b - a);
            let mut d = a + phi * (b - a);
            let mut fc = eval(&at(c, &u))?;
            let mut fd = eval(&at(d, &u))?;
            while b - a > tolerance {
                if count.get() >= budget {
                    cut = true;
                    break;
                }
                if fc <= fd {
                    b = d;
                    d = c;
                    fd = fc;
                    c = b - phi * (b - a);
                    fc = eval(&at(c, &u))?;
                } else {
                    a = c;
                    c = d;
                    fc = fd;
                    d = a + phi * (b - a);
                    fd = eval(&at(d, &u))?;
                }
            }
            for (t, f) in [(c, fc), (d, fd)] {
                if f < best {
                    best = f;
                    u[k] = t;
                }
            }
            narrow &= b - a <= tolerance;
            moves[k] = (u[k] - start_k).abs();
            if cut {
                break 'search;
            }
        }
        moved = moves;
        if cycle > 0 && moved.iter().all(|m| *m <= tolerance) {
            settled = true;
            break;
        }
    }
    Ok(Search {
        start_objective,
        best_u: u,
        best,
        converged: !cut && narrow && (p == 1 || settled),
    })
}

/// `σ_k = √(s² (JᵀJ)⁻¹_kk)` with `s² = |r|²/(n − p)`; `jac[k]` is the
/// derivative of the residual vector with respect to parameter `k`.
fn gauss_newton_error(jac: &[Vec<f64>], r: &[f64]) -> Option<Vec<f64>> {
    let p = jac.len();
    let n = r.len();
    if p == 0 || n <= p {
        return None;
    }
    let jtj = nalgebra::DMatrix::from_fn(p, p, |a, b| {
        jac[a].iter().zip(&jac[b]).map(|(x, y)| x * y).sum::<f64>()
    });
    let inv = jtj.try_inverse()?;
    let s2 = r.iter().map(|x| x * x).sum::<f64>() / (n - p) as f64;
    let se: Vec<f64> = (0..p).map(|k| (s2 * inv[(k, k)]).sqrt()).collect();
    se.iter().all(|x| x.is_finite()).then_some(se)
}

/// A parameter at unit coordinate `u ∈ [0, 1]`: geometric between
/// positive bounds, linear otherwise.
fn from_unit(low: f64, high: f64, u: f64) -> f64 {
    if low > 0.0 {
        low * (high / low).powf(u)
    } else {
        low + (high - low) * u
    }
}

/// The film every knee case of `study` reads (its pads in the study's
/// order), `None` for other studies.
fn study_film(study: &Study) -> Option<crate::measure::film::Film> {
    let case = crate::study::expand(study)
        .ok()?
        .into_iter()
        .find(|c| c.specimen.kind == "synthetic_knee")?;
    let r = crate::runner::knee::knee_recipe(&case).ok()?;
    Some(crate::runner::knee::KneeMeasureRecipe::of(&r).film())
}

/// Score one evaluation's run against the measurements.
fn outcome(
    cal: &Calibration,
    report: &runner::RunReport,
    cases: &[String],
    measured: &Measured,
    film: Option<&crate::measure::film::Film>,
) -> Result<Outcome, CalibrationError> {
    let computed = report
        .counts()
        .iter()
        .filter(|(k, _)| matches!(**k, "computed" | "recomputed"))
        .map(|(_, v)| *v)
        .sum();
    let mut residuals = Vec::new();
    let mut values = Vec::new();
    let mut per_case_j2 = Vec::new();
    let mut cccs = Vec::new();
    for name in cases {
        let Some(c) = report.cases.iter().find(|c| &c.case.name == name) else {
            continue;
        };
        if let Some(bad) = c.stages.iter().find_map(|s| match &s.status {
            Status::Failed(m) | Status::NotComputable(m) => Some(m.clone()),
            _ => None,
        }) {
            return Ok(Outcome {
                objective: f64::INFINITY,
                residuals: Vec::new(),
                values: Vec::new(),
                computed,
                failure: Some(format!("{name}: {bad}")),
            });
        }
        let m = c.metrics();
        let meas = &measured.cases[name];
        let mut r_case = Vec::new();
        // as the diagnosis: zero scalars have no relative error
        let n_scalars = meas.scalars.values().filter(|v| **v != 0.0).count().max(1) as f64;
        for (k, &v) in meas.scalars.iter().filter(|(_, v)| **v != 0.0) {
            let Some(&model) = m.get(k) else {
                return Err(CalibrationError::Mismatch {
                    name: cal.name.clone(),
                    message: format!(
                        "case `{name}`: the model has no metric `{k}` to compare with the measured one"
                    ),
                });
            };
            r_case.push((model - v) / (v.abs() * n_scalars.sqrt()));
            values.push((name.clone(), k.clone(), model, v));
        }
        // the film's reading pad by pad (one grid: its map)
        if meas.map.is_some() || !meas.pads.is_empty() {
            let no_film = || CalibrationError::Mismatch {
                name: cal.name.clone(),
                message: format!("case `{name}`: a map is measured but the model has no film"),
            };
            let measured_map = film.and_then(|f| meas.film_values(f)).ok_or_else(no_film)?;
            let payload = runner::knee::knee_payload(c, &report.products).ok_or_else(no_film)?;
            let model: Vec<f64> = payload
                .maps()
                .iter()
                .flat_map(|m| m.values.iter().copied())
                .collect();
            let map = &measured_map;
            if model.len() != map.len() {
                return Err(CalibrationError::Mismatch {
                    name: cal.name.clone(),
                    message: format!(
                        "case `{name}`: measured map has {} sensels, the model's film {}",
                        map.len(),
                        model.len()
                    ),
                });
            }
            let active: Vec<f64> = map.iter().copied().filter(|v| *v > 0.0).collect();
            let n = active.len().max(1) as f64;
            // an empty film is scaled by 1 MPa (as the diagnosis does)
            let p_bar = if active.is_empty() {
                1e6
            } else {
                active.iter().sum::<f64>() / n
            };
            let mut ss = 0.0;
            for (o, t) in model.iter().zip(map) {
                let r = (o - t) / (p_bar * n.sqrt());
                ss += r * r;
                r_case.push(r);
            }
            let ccc = sensor::ccc(&model, map);
            cccs.push(ccc);
            values.push((name.clone(), "map_rms_residual".into(), ss.sqrt(), 0.0));
            values.push((name.clone(), "map_ccc".into(), ccc, 1.0));
        }
        per_case_j2.push(r_case.iter().map(|r| r * r).sum::<f64>());
        residuals.extend(r_case);
    }
    let objective = match cal.objective {
        Objective::Rms => {
            (per_case_j2.iter().sum::<f64>() / per_case_j2.len().max(1) as f64).sqrt()
        }
        Objective::OneMinusCcc => 1.0 - cccs.iter().sum::<f64>() / cccs.len().max(1) as f64,
    };
    if !objective.is_finite() {
        return Ok(Outcome {
            objective: f64::INFINITY,
            residuals: Vec::new(),
            values: Vec::new(),
            computed,
            failure: Some("the model gave a non-finite value".into()),
        });
    }
    Ok(Outcome {
        objective,
        residuals,
        values,
        computed,
        failure: None,
    })
}

/// A calibration's result: the fitted values with their standard errors,
/// the objective before and after, and measured against modelled per
/// case. `units` gives each parameter's display unit and SI factor.
pub fn calibration_table(r: &CalibrationResult, units: &[(&str, f64)]) -> String {
    let mut out = String::new();
    let computed: usize = r.trajectory.iter().map(|e| e.computed).sum();
    let _ = writeln!(
        out,
        "calibration `{}` (objective {}, {} case{}: {})",
        r.name,
        r.objective,
        r.cases.len(),
        if r.cases.len() == 1 { "" } else { "s" },
        r.cases.join(", ")
    );
    for (k, p) in r.parameters.iter().enumerate() {
        let (u, f) = units.get(k).copied().unwrap_or(("", 1.0));
        let se = r.standard_error.as_ref().map_or(String::new(), |s| {
            format!(" ± {}", units::format_number(s[k] * f))
        });
        let _ = writeln!(
            out,
            "    {p} = {}{se} {u}   (bounds {} – {} {u})",
            units::format_number(r.best[k] * f),
            units::format_number(r.bounds[k][0] * f),
            units::format_number(r.bounds[k][1] * f),
        );
    }
    let _ = writeln!(
        out,
        "    objective {} at the bounds' centre → {} after {} evaluations ({}); {} stages computed, the rest from the cache",
        units::format_number(r.start_objective),
        units::format_number(r.best_objective),
        r.trajectory.len(),
        if r.converged {
            "converged"
        } else {
            "budget reached before the tolerance"
        },
        computed
    );
    let mut table = vec![vec![
        "case".to_string(),
        "quantity".to_string(),
        "measured".to_string(),
        "start".to_string(),
        "calibrated".to_string(),
    ]];
    for c in &r.comparisons {
        let (scale, unit) = match crate::measure::metric(&c.quantity) {
            Some(m) => {
                let (u, f) = m.dim.display_unit();
                (f, u)
            }
            None => (1.0, ""),
        };
        let show = |v: f64| format!("{} {unit}", units::format_number(v * scale));
        table.push(vec![
            format!("    {}", c.case),
            c.quantity.clone(),
            show(c.measured),
            show(c.start),
            show(c.best),
        ]);
    }
    out.push_str(&crate::report::render(&table));
    out
}

/// Run the study's `calibrate` statements after its cases (a study file
/// at `file` names its measurement files relative to itself): each fit's
/// evaluations go to `progress` as lines, its result table, a
/// `/calibration` message for the run log and
/// `<stamp>-calibration-<name>.json` beside `run_log`. Returns the
/// messages, the lines to print and whether every calibration ran.
pub fn run_study_calibrations(
    file: &std::path::Path,
    s: &Study,
    pipeline: &dyn Pipeline,
    opts: &RunOptions,
    run_log: &std::path::Path,
    progress: &dyn Fn(&str),
) -> (
    Vec<(String, serde_json::Value)>,
    Vec<crate::report::outputs::Line>,
    bool,
) {
    use crate::report::outputs::Line;
    let (mut messages, mut lines, mut ok) = (Vec::new(), Vec::new(), true);
    let base = file.parent().unwrap_or(std::path::Path::new("."));
    for cal in &s.calibrations {
        if opts.only.is_some() {
            lines.push(Line::Out(format!(
                "calibration `{}` skipped: --only runs a subset of the cases",
                cal.name
            )));
            continue;
        }
        let data = base.join(&cal.measured);
        let measured = match super::measured::read_measured(&data) {
            Ok(m) => m,
            Err(e) => {
                lines.push(Line::Warn(format!(
                    "error: calibration `{}`: {e}",
                    cal.name
                )));
                ok = false;
                continue;
            }
        };
        let count = std::cell::Cell::new(0usize);
        let units: Vec<(&str, f64)> = cal.fits.iter().map(|f| f.dim.display_unit()).collect();
        let show = |x: &[f64]| -> String {
            cal.fits
                .iter()
                .zip(x)
                .zip(&units)
                .map(|((f, v), (u, k))| format!("{} = {:.6} {u}", f.target, v * k))
                .collect::<Vec<_>>()
                .join(", ")
        };
        let each = |e: &Evaluation| {
            count.set(count.get() + 1);
            progress(&format!(
                "calibrate {}: evaluation {}: {} -> {} = {:.6e} ({} stages computed)",
                cal.name,
                count.get(),
                show(&e.params),
                cal.objective.name(),
                e.objective,
                e.computed
            ));
        };
        let r: CalibrationResult = match calibrate(s, cal, &measured, pipeline, opts, &each) {
            Ok(r) => r,
            Err(e) => {
                lines.push(Line::Warn(format!("error: {e}")));
                ok = false;
                continue;
            }
        };
        lines.push(Line::Out(String::new()));
        lines.push(Line::Out(
            calibration_table(&r, &units)
                .trim_end_matches('\n')
                .to_string(),
        ));
        let json = serde_json::to_value(&r).unwrap_or_default();
        messages.push(("/calibration".to_string(), json.clone()));
        let out = std::path::PathBuf::from(format!(
            "{}-calibration-{}.json",
            run_log.with_extension("").display(),
            cal.name
        ));
        let text = format!(
            "{}\n",
            serde_json::to_string_pretty(&json).unwrap_or_default()
        );
        match crate::report::paraview::write_atomic(&out, text.as_bytes()) {
            Ok(()) => lines.push(Line::Out(format!("calibration: {}", out.display()))),
            Err(e) => lines.push(Line::Warn(format!(
                "warning: could not write {}: {e}",
                out.display()
            ))),
        }
    }
    (messages, lines, ok)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unit_coordinates_are_geometric_for_positive_bounds() {
        assert_eq!(from_unit(10.0, 1000.0, 0.0), 10.0);
        assert!((from_unit(10.0, 1000.0, 0.5) - 100.0).abs() < 1e-12);
        assert!((from_unit(10.0, 1000.0, 1.0) - 1000.0).abs() < 1e-9);
        assert_eq!(from_unit(-2.0, 2.0, 0.25), -1.0);
    }

    fn run_search(p: usize, budget: usize, f: impl Fn(&[f64]) -> f64) -> (Search, usize) {
        let mut seen = std::collections::BTreeSet::new();
        let mut n = 0;
        let mut g = |u: &[f64]| -> Result<(f64, bool), ()> {
            let new = seen.insert(u.iter().map(|x| x.to_bits()).collect::<Vec<_>>());
            n += usize::from(new);
            Ok((f(u), new))
        };
        let s = search(p, budget, 1e-3, &mut g).unwrap();
        (s, n)
    }

    #[test]
    fn search_finds_a_one_dimensional_minimum_within_the_tolerance() {
        let (s, n) = run_search(1, 40, |u| (u[0] - 0.3137).powi(2));
        assert!((s.best_u[0] - 0.3137).abs() < 1e-3, "{:?}", s);
        assert!(s.converged && n <= 40);
        assert_eq!(s.start_objective, (0.5f64 - 0.3137).powi(2));
    }

    /// Two coupled coordinates (a tilted valley): later cycles must still
    /// move the coordinates by more than the tolerance.
    #[test]
    fn search_follows_a_coupled_valley_in_two_dimensions() {
        let f = |u: &[f64]| (u[0] + u[1] - 1.3).powi(2) + 0.1 * (u[0] - u[1] - 0.1).powi(2);
        let (s, n) = run_search(2, 400, f);
        assert!(
            (s.best_u[0] - 0.7).abs() < 0.02 && (s.best_u[1] - 0.6).abs() < 0.02,
            "{s:?} after {n}"
        );
        assert!(s.best < 1e-4, "{s:?}");
    }

    #[test]
    fn search_respects_the_budget_and_reports_it() {
        let (s, n) = run_search(2, 12, |u| (u[0] - 0.2).powi(2) + (u[1] - 0.9).powi(2));
        assert!(n <= 12, "{n}");
        assert!(!s.converged);
        // every evaluation failed: nothing finite to report
        let (s, _) = run_search(1, 40, |_| f64::INFINITY);
        assert!(!s.best.is_finite());
    }

    /// r = a·x − t with known noise: the standard error of the slope fit
    /// is s/√(Σx²) (ordinary least squares).
    #[test]
    fn gauss_newton_error_matches_least_squares() {
        let xs = [1.0, 2.0, 3.0, 4.0];
        let r = [0.1, -0.2, 0.15, -0.05];
        let jac = vec![xs.to_vec()];
        let se = gauss_newton_error(&jac, &r).unwrap();
        let s2 = r.iter().map(|x| x * x).sum::<f64>() / 3.0;
        let want = (s2 / xs.iter().map(|x| x * x).sum::<f64>()).sqrt();
        assert!((se[0] - want).abs() < 1e-15, "{} vs {want}", se[0]);
        assert!(gauss_newton_error(&jac, &r[..1]).is_none());
    }
}
