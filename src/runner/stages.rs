//! The standard pipeline: how a case's entities become the typed inputs of
//! each stage, and how each stage is computed.
//!
//! Geometry and mesh work in millimetres (see `crate::geometry`); the study
//! holds SI, so lengths are converted here, at the boundary.
//!
//! The geometry stage's payload is the *recipe* of the variant geometry (the
//! resolved parameters): surfaces are analytic functions, cheap to rebuild
//! and not worth storing; its fits and thickness statistics are its metrics.
//! The mesh stage rebuilds the surfaces from that recipe and the geometry
//! stage's fits (refitting is the slow part) and stores the hex mesh.

use super::{PlannedStage, Product, StageError, StagePlan, salt};
use crate::geometry::hip::{self, HipParams};
use crate::geometry::variant::{self, Variant};
use crate::measure::{Metrics, Stage};
use crate::mesh::{self, HexMesh, MeshParams};
use crate::study::Case;
use crate::study::model::Entity;
use serde::{Deserialize, Serialize};
use serde_json::json;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Source modules each stage's result depends on (its code-version salt).
const GEOMETRY_CODE: &[&str] = &["src/geometry", "src/runner/stages", "Cargo.lock"];
const MESH_CODE: &[&str] = &[
    "src/geometry",
    "src/mesh",
    "src/runner/stages",
    "Cargo.lock",
];

/// The current salt of every stage (for `cache gc`).
pub fn salts() -> BTreeMap<&'static str, String> {
    BTreeMap::from([("geometry", salt(GEOMETRY_CODE)), ("mesh", salt(MESH_CODE))])
}

/// The hip (and, later, knee) pipeline of arthro.
pub struct StandardPipeline;

/// Everything the geometry stage needs: the specimen's resolved parameters
/// and the variant with its own.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GeometryRecipe {
    /// Synthetic hip parameters (mm, deg).
    pub hip: HipParams,
    /// Which of the six models.
    pub variant: Variant,
    /// Constant cartilage thickness override (mm) for Models 1, 4, 5.
    pub thickness: Option<f64>,
}

/// Everything the mesh stage needs besides the geometry.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MeshRecipe {
    /// Element size and layers (mm).
    pub mesh: MeshParams,
}

const MM: f64 = 1e3;

/// Map a specimen entity onto hip parameters: defaults, then what the study wrote.
pub fn hip_params(specimen: &Entity) -> HipParams {
    let mut p = HipParams::default();
    let mm = |k: &str| specimen.number(k).map(|v| v * MM);
    let deg = |k: &str| specimen.number(k).map(f64::to_degrees);
    if let Some(s) = specimen.number("seed") {
        p.seed = s as u64;
    }
    macro_rules! set {
        ($field:ident, $value:expr) => {
            if let Some(v) = $value {
                p.$field = v;
            }
        };
    }
    set!(femoral_articular_radius, mm("femoral_articular_radius"));
    set!(femoral_thickness, mm("femoral_thickness"));
    set!(acetabular_thickness, mm("acetabular_thickness"));
    set!(articular_irregularity, mm("articular_irregularity"));
    set!(
        femoral_thickness_variation,
        mm("femoral_thickness_variation")
    );
    set!(
        acetabular_thickness_variation,
        mm("acetabular_thickness_variation")
    );
    set!(incongruity, mm("incongruity"));
    set!(femoral_cortical_thickness, mm("femoral_cortical_thickness"));
    set!(
        acetabular_cortical_thickness,
        mm("acetabular_cortical_thickness")
    );
    set!(contact_polar_deg, deg("contact_polar"));
    set!(contact_azimuth_deg, deg("contact_azimuth"));
    set!(femoral_coverage_deg, deg("femoral_coverage"));
    set!(acetabular_inclination_deg, deg("acetabular_inclination"));
    set!(acetabular_anteversion_deg, deg("acetabular_anteversion"));
    set!(rim_deg, deg("rim"));
    set!(fossa_deg, deg("fossa"));
    set!(notch_width_deg, deg("notch_width"));
    p
}

/// The variant of a variant entity.
pub fn variant_of(e: &Entity) -> Variant {
    match e.kind.as_str() {
        "constant_thickness" => Variant::ConstantThickness,
        "rigid_bone" => Variant::RigidBone,
        "smoothed_cartilage" => Variant::SmoothedCartilage,
        "sphere" => Variant::Sphere,
        "conchoid" => Variant::Conchoid,
        _ => Variant::SubjectSpecific,
    }
}

/// The geometry recipe of a case.
pub fn geometry_recipe(case: &Case) -> GeometryRecipe {
    GeometryRecipe {
        hip: hip_params(&case.specimen),
        variant: variant_of(&case.variant),
        thickness: case.variant.number("thickness").map(|t| t * MM),
    }
}

/// The mesh recipe of a case.
pub fn mesh_recipe(case: &Case) -> MeshRecipe {
    let n = |k: &str, d: f64| case.mesh.number(k).unwrap_or(d);
    MeshRecipe {
        mesh: MeshParams {
            element_size: n("element_size", 1.5e-3) * MM,
            cartilage_layers: n("cartilage_layers", 3.0) as usize,
            bone_layers: n("bone_layers", 1.0) as usize,
            acetabular_layout: mesh::AcetabularLayout::Conforming,
        },
    }
}

fn to_value<T: Serialize>(v: &T) -> serde_json::Value {
    serde_json::to_value(v).expect("stage inputs serialise")
}

fn fail(stage: Stage, e: impl std::fmt::Display) -> StageError {
    StageError {
        stage: stage.name().to_string(),
        message: e.to_string(),
    }
}

impl super::Pipeline for StandardPipeline {
    fn plan(&self, case: &Case) -> Vec<StagePlan> {
        vec![
            StagePlan::Run(PlannedStage {
                stage: Stage::Geometry,
                params: to_value(&geometry_recipe(case)),
                salt: salt(GEOMETRY_CODE),
                files: Vec::new(),
            }),
            StagePlan::Run(PlannedStage {
                stage: Stage::Mesh,
                params: to_value(&mesh_recipe(case)),
                salt: salt(MESH_CODE),
                files: Vec::new(),
            }),
            StagePlan::NotComputable {
                stage: Stage::Solve,
                reason: "the FE solver is not part of this version of arthro".into(),
            },
        ]
    }

    fn compute(
        &self,
        stage: &PlannedStage,
        upstream: Option<&[u8]>,
    ) -> Result<Product, StageError> {
        match stage.stage {
            Stage::Geometry => {
                let recipe: GeometryRecipe = serde_json::from_value(stage.params.clone())
                    .map_err(|e| fail(Stage::Geometry, e))?;
                compute_geometry(&recipe)
            }
            Stage::Mesh => {
                let recipe: MeshRecipe = serde_json::from_value(stage.params.clone())
                    .map_err(|e| fail(Stage::Mesh, e))?;
                let geometry: GeometryPayload =
                    serde_json::from_slice(upstream.unwrap_or_default())
                        .map_err(|e| fail(Stage::Mesh, format!("geometry payload: {e}")))?;
                compute_mesh(&geometry, &recipe).map(|(p, _)| p)
            }
            Stage::Solve => Err(fail(Stage::Solve, "not implemented in this version")),
        }
    }
}

/// What the geometry stage hands to the mesh stage: its recipe and the fits
/// of the subject-specific interfaces.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GeometryPayload {
    /// The recipe the geometry was built from.
    pub recipe: GeometryRecipe,
    /// Sphere and conchoid fits of the subject-specific bone interfaces.
    pub fits: hip::HipFits,
}

/// Build the variant geometry of a recipe (fitting the interfaces).
pub fn build_geometry(recipe: &GeometryRecipe) -> Result<hip::HipGeometry, StageError> {
    let ssm = hip::synthesize(&recipe.hip).map_err(|e| fail(Stage::Geometry, e))?;
    variant::apply_variant(&ssm, recipe.variant, recipe.thickness)
        .map_err(|e| fail(Stage::Geometry, e))
}

/// Rebuild the variant geometry from a geometry payload without refitting.
pub fn rebuild_geometry(payload: &GeometryPayload) -> Result<hip::HipGeometry, StageError> {
    let r = &payload.recipe;
    let ssm = hip::synthesize_with_fits(&r.hip, payload.fits).map_err(|e| fail(Stage::Mesh, e))?;
    variant::apply_variant(&ssm, r.variant, r.thickness).map_err(|e| fail(Stage::Mesh, e))
}

/// The geometry stage: build the variant, report fits and thickness.
pub fn compute_geometry(recipe: &GeometryRecipe) -> Result<Product, StageError> {
    let g = build_geometry(recipe)?;
    let stats = variant::geometry_stats(&g);
    let f = &g.fits;
    let mut m = Metrics::new();
    let mut put = |k: &str, mm: f64| {
        m.insert(k.to_string(), mm / MM);
    };
    put("femur_sphere_radius", f.femur_sphere.radius);
    put("femur_sphere_error", f.femur_sphere.fit_error);
    put("acetabulum_sphere_radius", f.acetabulum_sphere.radius);
    put("acetabulum_sphere_error", f.acetabulum_sphere.fit_error);
    put("femur_conchoid_a", f.femur_conchoid.a);
    put("femur_conchoid_b", f.femur_conchoid.b);
    put("femur_conchoid_error", f.femur_conchoid.fit_error);
    put("acetabulum_conchoid_a", f.acetabulum_conchoid.a);
    put("acetabulum_conchoid_b", f.acetabulum_conchoid.b);
    put("acetabulum_conchoid_error", f.acetabulum_conchoid.fit_error);
    put("femoral_thickness_mean", stats.femoral.mean);
    put("femoral_thickness_min", stats.femoral.min);
    put("femoral_thickness_max", stats.femoral.max);
    put("acetabular_thickness_mean", stats.acetabular.mean);
    put("acetabular_thickness_min", stats.acetabular.min);
    put("acetabular_thickness_max", stats.acetabular.max);
    Ok(Product {
        summary: json!({
            "variant": recipe.variant,
            "constant_thickness_mm": g.constant_thickness,
            "bone_rigid": g.bone_rigid,
            "stats_mm": stats,
        }),
        metrics: m,
        payload: serde_json::to_vec(&GeometryPayload {
            recipe: recipe.clone(),
            fits: g.fits,
        })
        .map_err(|e| fail(Stage::Geometry, e))?,
    })
}

/// The mesh stage: mesh the variant geometry and check its quality.
pub fn compute_mesh(
    geometry: &GeometryPayload,
    recipe: &MeshRecipe,
) -> Result<(Product, HexMesh), StageError> {
    let g = rebuild_geometry(geometry)?;
    let hex = mesh::mesh_hip(&g, &recipe.mesh).map_err(|e| fail(Stage::Mesh, e))?;
    let q = mesh::quality::check_quality(&hex).map_err(|e| fail(Stage::Mesh, e))?;
    let mut m = Metrics::new();
    m.insert("elements".into(), hex.elements.len() as f64);
    m.insert("nodes".into(), hex.nodes.len() as f64);
    m.insert("cartilage_elements".into(), hex.cartilage_elements() as f64);
    m.insert("min_scaled_jacobian".into(), q.min_scaled_jacobian);
    m.insert("max_aspect_ratio".into(), q.max_aspect_ratio);
    let parts: Vec<_> = hex
        .parts
        .iter()
        .zip(hex.part_counts())
        .map(|(p, n)| json!({"name": p.name, "kind": p.kind, "rigid": p.rigid, "elements": n}))
        .collect();
    let payload = serde_json::to_vec(&hex).map_err(|e| fail(Stage::Mesh, e))?;
    Ok((
        Product {
            summary: json!({"quality": q, "parts": parts}),
            metrics: m,
            payload,
        },
        hex,
    ))
}

/// Write the mesh of every selected case as VTU (through the cache).
pub fn export_vtu(
    study: &crate::study::Study,
    opts: &super::RunOptions,
    dir: &Path,
) -> Result<Vec<PathBuf>, String> {
    let report = super::run(study, &StandardPipeline, opts).map_err(|e| e.to_string())?;
    let cache = super::cache::Cache::new(&opts.cache_dir);
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let mut written = Vec::new();
    let mut done = std::collections::BTreeSet::new();
    for c in &report.cases {
        let Some(rec) = c.stages.iter().find(|s| s.stage == Stage::Mesh) else {
            continue;
        };
        let Some(key) = rec.key else { continue };
        if !done.insert(key) {
            continue;
        }
        let super::cache::Lookup::Hit(entry) = cache.get("mesh", &key) else {
            return Err(format!(
                "mesh of {} is not in the cache: {:?}",
                c.case.name, rec.status
            ));
        };
        let hex: HexMesh = serde_json::from_slice(&entry.payload).map_err(|e| e.to_string())?;
        // One file per mesh: named after the first case that uses it.
        let name = format!("{}.vtu", c.case.variant.name);
        let path = dir.join(name);
        let mut buf = Vec::new();
        mesh::vtu::write_vtu(&mut buf, &hex, &[], &[]).map_err(|e| e.to_string())?;
        let tmp = dir.join(format!(".partial-{}", std::process::id()));
        std::fs::write(&tmp, &buf).map_err(|e| format!("{}: {e}", tmp.display()))?;
        std::fs::rename(&tmp, &path).map_err(|e| format!("{}: {e}", path.display()))?;
        written.push(path);
    }
    Ok(written)
}
