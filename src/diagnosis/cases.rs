//! A study's knee cases for a diagnosis: their recipes, the DEA forward
//! model, the candidate effects, and the FE fields solved through the
//! runner.

use super::*;

/// The named knee recipes of a checked study's cases (every case must be
/// a `synthetic_knee` case).
pub fn knee_cases_of_study(
    study: &crate::study::Study,
) -> Result<Vec<(String, crate::runner::knee::KneeRecipe)>, DiagnosisError> {
    crate::study::expand(study)
        .map_err(|e| DiagnosisError::Input(e.to_string()))?
        .iter()
        .map(|c| {
            if c.specimen.kind != "synthetic_knee" {
                return Err(DiagnosisError::Input(format!(
                    "case `{}`: the diagnosis needs synthetic_knee cases (got `{}`)",
                    c.name, c.specimen.kind
                )));
            }
            crate::runner::knee::knee_recipe(c)
                .map(|r| (c.name.clone(), r))
                .map_err(|e| DiagnosisError::Input(format!("case `{}`: {e}", c.name)))
        })
        .collect()
}

/// The knee forward model of a checked study (every case must be a
/// `synthetic_knee` case).
pub fn knee_model_of_study(
    study: &crate::study::Study,
    opts: crate::dea::knee::KneeDeaOptions,
) -> Result<forward::KneeDeaForward, DiagnosisError> {
    forward::KneeDeaForward::new(knee_cases_of_study(study)?, opts, 6)
}

/// The candidates of a diagnosis of `study` with the base model's DEA
/// settings: the library's effects, then the study's declared ones.
pub fn candidates_of_study<'a>(
    study: &'a crate::study::Study,
    opts: crate::dea::knee::KneeDeaOptions,
    subsamples: usize,
) -> Vec<Candidate<'a>> {
    let mut c = effects::library();
    c.extend(
        study
            .candidates
            .iter()
            .map(|e| Candidate::Declared(effects::Declared::new(e, study, opts, subsamples))),
    );
    c
}
/// What solving a set of FE cases through the runner cost.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct SolveCost {
    /// Cases.
    pub cases: usize,
    /// FE solves computed in this call.
    pub computed: usize,
    /// FE solves read from the cache.
    pub cached: usize,
    /// Wall time of the run, s.
    pub seconds: f64,
}

/// Solve the knee cases of `study` matching `only` (all when `None`)
/// through the runner with `pipeline` and `run` (every solve is a
/// content-keyed cache entry, so a rerun solves nothing) and return each
/// case's recipe and solved tibial pressure field. Every case must be a
/// `synthetic_knee` case that solves.
pub fn solved_knee_cases(
    study: &crate::study::Study,
    only: Option<&str>,
    pipeline: &dyn crate::runner::Pipeline,
    run: &crate::runner::RunOptions,
) -> Result<(Vec<forward::FeCase>, SolveCost), DiagnosisError> {
    use crate::runner::{self, Status};
    let opts = crate::runner::RunOptions {
        only: only.map(str::to_string),
        ..run.clone()
    };
    let report =
        runner::run(study, pipeline, &opts).map_err(|e| DiagnosisError::Input(e.to_string()))?;
    let mut cost = SolveCost {
        seconds: report.seconds,
        ..SolveCost::default()
    };
    let mut out = Vec::new();
    for c in &report.cases {
        if c.case.specimen.kind != "synthetic_knee" {
            return Err(DiagnosisError::Input(format!(
                "case `{}`: the diagnosis needs synthetic_knee cases (got `{}`)",
                c.case.name, c.case.specimen.kind
            )));
        }
        if let Some(st) = c
            .stages
            .iter()
            .find(|s| s.stage == crate::measure::Stage::Solve)
        {
            match &st.status {
                Status::Computed | Status::Recomputed => cost.computed += 1,
                Status::Hit => cost.cached += 1,
                Status::Failed(why) | Status::NotComputable(why) => {
                    return Err(DiagnosisError::Model(format!(
                        "case `{}`: FE solve failed: {why}",
                        c.case.name
                    )));
                }
                Status::Skipped => {}
            }
        }
        let recipe = crate::runner::knee::knee_recipe(&c.case)
            .map_err(|e| DiagnosisError::Input(format!("case `{}`: {e}", c.case.name)))?;
        let payload = runner::knee::knee_payload(c, &report.products).ok_or_else(|| {
            DiagnosisError::Model(format!("case `{}`: no solved knee field", c.case.name))
        })?;
        out.push(forward::FeCase {
            name: c.case.name.clone(),
            recipe,
            field: payload.tibial_pressure_field,
            hole_centres: payload.hole_centres,
        });
    }
    cost.cases = out.len();
    if out.is_empty() {
        return Err(DiagnosisError::Input("no case to diagnose".into()));
    }
    Ok((out, cost))
}

/// The forward model a diagnosis of `study` uses: `flag` (the command
/// line's `--forward`) when given, else the study's `diagnosis { forward }`
/// (by default the study's solver method).
pub fn forward_of_study(
    study: &crate::study::Study,
    flag: Option<crate::study::typed::Forward>,
) -> Result<crate::study::typed::Forward, DiagnosisError> {
    use crate::study::typed::{Forward, Solver};
    if let Some(f) = flag {
        return Ok(f);
    }
    let solver = Solver::build(&study.solver).map_err(|e| DiagnosisError::Input(e.to_string()))?;
    Forward::build(&study.diagnosis, &solver).map_err(|e| DiagnosisError::Input(e.to_string()))
}
