//! The standard pipeline: every case's stages come from its specimen
//! ([`crate::specimen`]); the runner keys and caches them. The specimens'
//! stage functions and recipes are re-exported here under their old paths.

use super::{PlannedStage, Product, StageError, StagePlan, salt};
use crate::measure::{Metrics, Stage};
use crate::specimen::{self, Specimen};
use crate::study::Case;
use std::collections::BTreeMap;

pub use crate::specimen::block::*;
pub use crate::specimen::hip::*;
pub use crate::specimen::{
    FORCE_BALANCE, INCOMPRESSIBLE_BULK_RATIO, MaterialLaw, MeshRecipe, check_force_balance,
    decode_mesh, fe_block, newton_settings,
};

/// The params key naming the specimen kind that planned a stage (so that
/// [`StandardPipeline::compute`] hands the stage back to it).
const SPECIMEN_KEY: &str = "specimen";

/// The current salts of every stage (for `cache gc`), by stage name: one
/// per source-module list a specimen salts the stage with.
pub fn salts() -> BTreeMap<&'static str, Vec<String>> {
    let mut out: BTreeMap<&'static str, Vec<String>> = BTreeMap::new();
    for s in specimen::all() {
        for (stage, code) in s.code() {
            let v = out.entry(stage.name()).or_default();
            let x = salt(code);
            if !v.contains(&x) {
                v.push(x);
            }
        }
    }
    out
}

/// Every source-module list some stage's salt names (checked by a test: a
/// misspelt path would silently never change its salt).
pub fn code_paths() -> Vec<&'static [&'static str]> {
    specimen::all()
        .iter()
        .flat_map(|s| s.code().iter().map(|(_, c)| *c))
        .collect()
}

/// The pipeline of arthro: each case's specimen plans and computes its stages.
pub struct StandardPipeline;

fn specimen_of(kind: &str, stage: Stage) -> Result<&'static dyn Specimen, StageError> {
    specimen::of_kind(kind)
        .ok_or_else(|| StageError::new(stage, format!("no specimen implements kind `{kind}`")))
}

impl super::Pipeline for StandardPipeline {
    fn plan(&self, case: &Case) -> Vec<StagePlan> {
        let Some(s) = specimen::of_kind(case.inputs.specimen.kind()) else {
            return vec![StagePlan::NotComputable {
                stage: Stage::Geometry,
                reason: format!("no specimen implements kind `{}`", case.specimen.kind),
            }];
        };
        let foreign = (!s.reads_contact_settings())
            .then(|| specimen::contact_settings_written(case))
            .flatten();
        s.plan(case)
            .into_iter()
            .map(|step| match (step, &foreign) {
                (Ok(r), Some(why)) if r.stage == Stage::Solve => Err((r.stage, why.clone())),
                (step, _) => step,
            })
            .map(|step| match step {
                Ok(mut r) => {
                    if let Some(o) = r.params.as_object_mut() {
                        o.insert(SPECIMEN_KEY.into(), s.kind().into());
                    }
                    StagePlan::Run(PlannedStage {
                        stage: r.stage,
                        params: r.params,
                        salt: salt(r.code),
                        files: r.files,
                    })
                }
                Err((stage, reason)) => StagePlan::NotComputable { stage, reason },
            })
            .collect()
    }

    fn compute(
        &self,
        stage: &PlannedStage,
        upstream: Option<&[u8]>,
        progress: &super::Progress<'_>,
    ) -> Result<Product, StageError> {
        let kind = stage
            .params
            .get(SPECIMEN_KEY)
            .and_then(|k| k.as_str())
            .unwrap_or_default();
        specimen_of(kind, stage.stage)?.compute(stage.stage, &stage.params, upstream, progress)
    }

    fn compare(&self, cases: &[super::CaseResult], products: &super::Products) -> Vec<Metrics> {
        let mut out = vec![Metrics::new(); cases.len()];
        for s in specimen::all() {
            let idx: Vec<usize> = (0..cases.len())
                .filter(|&i| cases[i].case.inputs.specimen.kind() == s.kind())
                .collect();
            if idx.is_empty() {
                continue;
            }
            let with_payload: Vec<(&Case, Option<&[u8]>)> = idx
                .iter()
                .map(|&i| {
                    let c = &cases[i];
                    let last = c
                        .stages
                        .last()
                        .filter(|st| st.status.ok())
                        .and_then(|st| st.key)
                        .and_then(|k| products.get(&k))
                        .map(|p| p.as_slice());
                    (&c.case, last)
                })
                .collect();
            for (&i, m) in idx.iter().zip(s.compare(&with_payload)) {
                out[i] = m;
            }
        }
        out
    }
}
