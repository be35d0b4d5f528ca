//! Specimens as plug-ins: one module per specimen kind of the schema, each
//! implementing [`Specimen`], the one interface the runner knows.
//!
//! A specimen turns a case's typed inputs ([`crate::study::Inputs`]) into
//! its chain of keyed stages — geometry → mesh → solve → measure — and
//! computes each of them from its recipe and the payload of the stage
//! before it, using the generic libraries below it (`geometry`, `mesh`,
//! `fe`, `contact`, `dea`, `measure`). A recipe is a serialisable value in
//! solver units (mm, N, MPa); the runner keys it, caches the stage's
//! [`Product`] and hands the payload downstream. A specimen may run several
//! steps in one stage when the intermediate result is not worth caching
//! (the knee meshes and solves in one).
//!
//! Adding a specimen kind is: a row in the schema (`study/schema.rs`), its
//! typed value (`study/typed/`), a module here implementing [`Specimen`],
//! and a line in [`all`]. See `docs/architecture.md`.

pub mod block;
pub mod hip;
pub mod indentation;
pub mod knee;
pub mod surface_hip;

use crate::measure::Metrics;
use crate::mesh::{self, HexMesh};
use crate::stage::{Product, Progress, Stage, StageError};
use crate::study::Case;
pub use crate::study::typed::{INCOMPRESSIBLE_BULK_RATIO, MaterialLaw};
use serde::Serialize;
use std::path::PathBuf;

/// One stage of a case as its specimen plans it.
#[derive(Debug, Clone)]
pub struct Recipe {
    /// Which stage.
    pub stage: Stage,
    /// Everything the stage computes from besides the upstream payload, as
    /// a JSON object (the cache key covers all of it).
    pub params: serde_json::Value,
    /// The source modules the stage's result depends on (its code-version
    /// salt, `runner::salt`).
    pub code: &'static [&'static str],
    /// Input files whose bytes the result depends on.
    pub files: Vec<PathBuf>,
}

impl Recipe {
    /// A recipe of `stage` from a serialisable value.
    pub fn new<T: Serialize>(
        stage: Stage,
        params: &T,
        code: &'static [&'static str],
    ) -> Result<Recipe, (Stage, String)> {
        let params = serde_json::to_value(params).map_err(|e| (stage, e.to_string()))?;
        Ok(Recipe {
            stage,
            params,
            code,
            files: Vec::new(),
        })
    }

    /// A recipe of `stage` from the value a case plans for it, or why the
    /// case has none.
    pub fn planned<T: Serialize>(
        stage: Stage,
        params: Result<T, String>,
        code: &'static [&'static str],
    ) -> Step {
        params
            .map_err(|e| (stage, e))
            .and_then(|p| Recipe::new(stage, &p, code))
    }
}

/// A planned step of a case: its recipe, or the stage and why this version
/// cannot compute it.
pub type Step = Result<Recipe, (Stage, String)>;

/// What the runner needs from a specimen kind.
pub trait Specimen: Sync {
    /// The schema's kind name this module implements (`synthetic_hip`).
    fn kind(&self) -> &'static str;

    /// The stages of a case, upstream first (geometry, mesh, solve,
    /// measure; a specimen may merge steps into one stage).
    fn plan(&self, case: &Case) -> Vec<Step>;

    /// Compute one stage this specimen planned, from its recipe's `params`
    /// and the payload of the stage before it.
    fn compute(
        &self,
        stage: Stage,
        params: &serde_json::Value,
        upstream: Option<&[u8]>,
        progress: &Progress<'_>,
    ) -> Result<Product, StageError>;

    /// Every stage it plans with the source modules its salt names (for
    /// `cache gc` and the check that each names hashed source).
    fn code(&self) -> &'static [(Stage, &'static [&'static str])];

    /// Cross-case metrics of finished cases of this kind, each given with
    /// the payload of its last stage (`None` when it did not finish): one
    /// map per case, same order. Computed on every run, never cached. The
    /// default has none.
    fn compare(&self, cases: &[(&Case, Option<&[u8]>)]) -> Vec<Metrics> {
        vec![Metrics::new(); cases.len()]
    }

    /// Whether its solve reads the `solver` block's contact settings
    /// (`penalty`, `penalty_area`, `augmentation`); a specimen that does not
    /// refuses a case that sets them ([`contact_settings_written`]). The
    /// default: it does not (it chooses its own contact).
    fn reads_contact_settings(&self) -> bool {
        false
    }
}

/// Why a case whose specimen chooses its own contact cannot be solved as
/// written: the `solver` contact settings it sets other than their
/// defaults (`None`: it sets none).
pub fn contact_settings_written(case: &Case) -> Option<String> {
    let s = &case.inputs.solver;
    let mut set = Vec::new();
    if s.penalty.is_some() {
        set.push("`penalty`");
    }
    if s.penalty_area != crate::contact::PenaltyArea::Reference {
        set.push("`penalty_area`");
    }
    if !s.augmentation {
        set.push("`augmentation`");
    }
    (!set.is_empty()).then(|| {
        format!(
            "`solver` sets {}: only `indentation` specimens read the contact settings; a `{}` \
             chooses its own penalty and augmented Lagrangian (remove them, or solve an \
             `indentation` specimen)",
            set.join(", "),
            case.specimen.kind
        )
    })
}

/// Every specimen kind arthro computes.
pub fn all() -> &'static [&'static dyn Specimen] {
    &[
        &hip::SyntheticHipSpecimen,
        &block::LayeredBlockSpecimen,
        &knee::SyntheticKneeSpecimen,
        &surface_hip::SurfaceHipSpecimen,
        &indentation::IndentationSpecimen,
    ]
}

/// The specimen implementing a schema kind.
pub fn of_kind(kind: &str) -> Option<&'static dyn Specimen> {
    all().iter().copied().find(|s| s.kind() == kind)
}

// ------------------------------------------------------- shared stage parts

/// A stage failure with a message.
pub(crate) fn fail(stage: Stage, e: impl std::fmt::Display) -> StageError {
    StageError::new(stage, e)
}

/// A recipe's params as its typed value.
pub(crate) fn from_params<T: serde::de::DeserializeOwned>(
    stage: Stage,
    params: &serde_json::Value,
) -> Result<T, StageError> {
    T::deserialize(params).map_err(|e| fail(stage, format!("parameters: {e}")))
}

/// The hex mesh inside a mesh-stage payload (hip or block).
pub fn decode_mesh(payload: &[u8]) -> Result<HexMesh, String> {
    /// Any hip mesh payload: its `mesh` beside the geometry.
    #[derive(serde::Deserialize)]
    struct WithMesh {
        mesh: HexMesh,
    }
    if let Ok(h) = serde_json::from_slice::<WithMesh>(payload) {
        return Ok(h.mesh);
    }
    serde_json::from_slice::<HexMesh>(payload).map_err(|e| format!("mesh payload: {e}"))
}

/// Everything a hex mesh stage needs besides the geometry.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MeshRecipe {
    /// Element size and layers (mm).
    pub mesh: mesh::MeshParams,
}

/// A mesh's parts for a mesh stage's summary: name, kind, whether rigid,
/// element count.
pub(crate) fn parts_summary(hex: &crate::mesh::HexMesh) -> Vec<serde_json::Value> {
    hex.parts
        .iter()
        .zip(hex.part_counts())
        .map(|(p, n)| serde_json::json!({"name": p.name, "kind": p.kind, "rigid": p.rigid, "elements": n}))
        .collect()
}

/// Check a mesh's quality and report its size and quality metrics.
pub(crate) fn mesh_quality_metrics(
    hex: &HexMesh,
) -> Result<(mesh::quality::MeshQuality, Metrics), StageError> {
    let q = mesh::quality::check_quality(hex).map_err(|e| fail(Stage::Mesh, e))?;
    let mut m = Metrics::new();
    m.insert("elements".into(), hex.elements.len() as f64);
    m.insert("nodes".into(), hex.nodes.len() as f64);
    m.insert("cartilage_elements".into(), hex.cartilage_elements() as f64);
    m.insert("min_scaled_jacobian".into(), q.min_scaled_jacobian);
    m.insert("max_aspect_ratio".into(), q.max_aspect_ratio);
    Ok((q, m))
}

/// Newton settings of a case: the solver's defaults with the study's
/// `tolerance`, `max_iterations` and `load_steps`.
pub fn newton_settings(case: &Case) -> crate::fe::SolverSettings {
    let s = &case.inputs.solver;
    crate::fe::SolverSettings {
        residual_tol: s.tolerance,
        max_iterations: s.max_iterations,
        initial_step: 1.0 / (s.load_steps as f64).max(1.0),
        ..crate::fe::SolverSettings::default()
    }
}

/// Largest relative difference between the contact force and the applied
/// load that a contact solve may end with; beyond it the solve fails (and
/// caches nothing) instead of reporting a load the joint did not carry.
pub const FORCE_BALANCE: f64 = 1e-4;

/// Fail a contact solve whose contact force (N) does not carry the applied
/// load (N) to [`FORCE_BALANCE`].
pub fn check_force_balance(contact: f64, applied: f64) -> Result<(), StageError> {
    if (contact - applied).abs() > FORCE_BALANCE * applied {
        return Err(StageError {
            stage: Stage::Solve.name().into(),
            message: format!(
                "contact carries {contact:.6} N of the applied {applied:.6} N: the femur is not \
                 held by contact at the end (the force-control spring carries the rest)"
            ),
        });
    }
    Ok(())
}

/// The FE element block of a material law (`rigid_body`: the body a rigid
/// law's elements belong to).
pub fn fe_block(
    name: &str,
    elements: Vec<[usize; 8]>,
    law: &MaterialLaw,
    rigid_body: usize,
) -> crate::fe::ElementBlock {
    use crate::fe::{Formulation, Material};
    let (material, formulation) = match *law {
        MaterialLaw::NeoHookean { g, k } => (
            Material::NeoHookean {
                bulk_modulus: k,
                shear_modulus: g,
            },
            Formulation::Displacement,
        ),
        MaterialLaw::NeoHookeanIncompressible { g, k } => (
            Material::NeoHookeanUncoupled {
                shear_modulus: g,
                bulk_modulus: k,
            },
            Formulation::MeanDilatation,
        ),
        MaterialLaw::NeoHookeanWith {
            g,
            k,
            uncoupled,
            formulation,
        } => (
            if uncoupled {
                Material::NeoHookeanUncoupled {
                    shear_modulus: g,
                    bulk_modulus: k,
                }
            } else {
                Material::NeoHookean {
                    bulk_modulus: k,
                    shear_modulus: g,
                }
            },
            formulation,
        ),
        MaterialLaw::Elastic { e, nu } => (
            Material::StVenantKirchhoff {
                youngs_modulus: e,
                poisson_ratio: nu,
            },
            Formulation::Displacement,
        ),
        MaterialLaw::Rigid => (
            Material::Rigid { body: rigid_body },
            Formulation::Displacement,
        ),
    };
    crate::fe::ElementBlock {
        name: name.to_string(),
        elements,
        material,
        formulation,
        modulus_scale: None,
    }
}
