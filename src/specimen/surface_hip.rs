//! The surface hip (`surface_hip`): a real hip from segmented cartilage,
//! one closed surface per layer ([`crate::geometry::surface_hip`]), the
//! six models of Anderson et al. (2010) built on its real bone interfaces,
//! meshed with the synthetic hip's parts and sets
//! ([`crate::mesh::surface_hip`]) and solved by the synthetic hip's FE
//! contact solve ([`super::hip::fe`]) or (`method = dea`) its DEA solve
//! ([`super::hip::dea`]) with the real cartilage thickness under each
//! acetabular facet, its load mapped into the specimen frame; measured by
//! the hip's measure stage.
//!
//! The files' bytes are part of every key twice over: the geometry stage
//! lists the files (the runner hashes their bytes into its key), and each
//! stage's recipe carries their blake3, so the mesh and solve, which read
//! the files again, are keyed by them too. A stage refuses a file whose
//! bytes are no longer the planned ones. Paths are relative to the
//! directory arthro runs in. mm, N, MPa.

use super::hip::{
    HipFeRecipe, HipSolveRecipe, MeasureRecipe, acetabular_facets, dea_recipe, fe_recipe,
    fit_metrics, hip_fe_model, hip_variant, load_force, measure_hip, solve_dea, solve_hip_fe,
};
use super::{MeshRecipe, Recipe, Step, fail, from_params, mesh_quality_metrics, parts_summary};
use crate::geometry::hip::HipFits;
use crate::geometry::surface_hip::{
    FRAME_ASSUMPTION, Side, SurfaceHip, SurfaceHipGeometry, SurfaceHipParams, surface_stats,
    surface_variant,
};
use crate::geometry::trimesh::read::MAX_FILE_BYTES;
use crate::geometry::variant::Variant;
use crate::measure::Stage;
use crate::mesh::{self, HexMesh, MeshParams};
use crate::stage::{Product, Progress, StageError};
use crate::study::Case;
use crate::study::typed::{self, BoneSupport, Specimen as TypedSpecimen};
use serde::{Deserialize, Serialize};
use serde_json::json;
use std::sync::Arc;

const GEOMETRY_CODE: &[&str] = &[
    "src/geometry",
    "src/specimen/hip/mod",
    "src/specimen/surface_hip",
    "src/specimen/mod",
    "Cargo.lock",
];
const MESH_CODE: &[&str] = &[
    "src/geometry",
    "src/mesh",
    "src/specimen/surface_hip",
    "src/specimen/mod",
    "Cargo.lock",
];
const FE_CODE: &[&str] = &[
    "src/fe",
    "src/contact",
    "src/geometry",
    "src/specimen/hip/mod",
    "src/specimen/hip/fe",
    "src/specimen/surface_hip",
    "src/specimen/mod",
    "Cargo.lock",
];
const DEA_CODE: &[&str] = &[
    "src/dea",
    "src/geometry",
    "src/specimen/hip/mod",
    "src/specimen/hip/dea",
    "src/specimen/surface_hip",
    "src/specimen/mod",
    "Cargo.lock",
];
const MEASURE_CODE: &[&str] = &[
    "src/measure/contact",
    "src/specimen/hip/mod",
    "src/specimen/mod",
    "Cargo.lock",
];

/// The surface hip as a [`super::Specimen`]: geometry, mesh, FE solve,
/// measure.
pub struct SurfaceHipSpecimen;

impl super::Specimen for SurfaceHipSpecimen {
    fn kind(&self) -> &'static str {
        "surface_hip"
    }

    fn plan(&self, case: &Case) -> Vec<Step> {
        let geometry = geometry_recipe(case)
            .map_err(|e| (Stage::Geometry, e))
            .and_then(|r| {
                let files = vec![
                    r.surface_hip.femoral_cartilage.clone().into(),
                    r.surface_hip.acetabular_cartilage.clone().into(),
                ];
                let mut recipe = Recipe::new(Stage::Geometry, &r, GEOMETRY_CODE)?;
                recipe.files = files;
                Ok(recipe)
            });
        let mesh = Recipe::new(Stage::Mesh, &mesh_recipe(case), MESH_CODE);
        let solve = match case.inputs.solver.method {
            typed::Method::Fe => Recipe::planned(Stage::Solve, solve_recipe(case), FE_CODE),
            typed::Method::Dea => Recipe::planned(Stage::Solve, dea_solve_recipe(case), DEA_CODE),
        };
        let measure = Recipe::new(
            Stage::Measure,
            &MeasureRecipe {
                threshold: case.inputs.solver.pressure_threshold,
            },
            MEASURE_CODE,
        );
        vec![geometry, mesh, solve, measure]
    }

    fn compute(
        &self,
        stage: Stage,
        params: &serde_json::Value,
        upstream: Option<&[u8]>,
        progress: &Progress<'_>,
    ) -> Result<Product, StageError> {
        let up = upstream.unwrap_or_default();
        match stage {
            Stage::Geometry => compute_geometry(&from_params(stage, params)?, progress),
            Stage::Mesh => {
                let g: SurfaceGeometryPayload = serde_json::from_slice(up)
                    .map_err(|e| fail(Stage::Mesh, format!("geometry payload: {e}")))?;
                compute_mesh(&g, &from_params(stage, params)?).map(|(p, _)| p)
            }
            Stage::Solve => {
                let m: SurfaceMeshPayload = serde_json::from_slice(up)
                    .map_err(|e| fail(Stage::Solve, format!("mesh payload: {e}")))?;
                if params.get("surface_hip_dea").is_some() {
                    compute_dea(&m, &from_params(stage, params)?, progress)
                } else {
                    compute_solve(&m.mesh, &from_params(stage, params)?, progress)
                }
            }
            Stage::Measure => measure_hip(up, &from_params(stage, params)?),
        }
    }

    fn code(&self) -> &'static [(Stage, &'static [&'static str])] {
        &[
            (Stage::Geometry, GEOMETRY_CODE),
            (Stage::Mesh, MESH_CODE),
            (Stage::Solve, FE_CODE),
            (Stage::Solve, DEA_CODE),
            (Stage::Measure, MEASURE_CODE),
        ]
    }
}

/// The geometry stage's recipe.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SurfaceGeometryRecipe {
    /// The specimen (files as written, mm).
    pub surface_hip: SurfaceHipParams,
    /// blake3 of the femoral cartilage file.
    pub femoral_blake3: String,
    /// blake3 of the acetabular cartilage file.
    pub acetabular_blake3: String,
    /// Which of the six models.
    pub variant: Variant,
    /// Constant cartilage thickness override (mm) for Models 1, 4, 5.
    pub thickness: Option<f64>,
}

/// What the geometry stage hands to the mesh stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SurfaceGeometryPayload {
    /// The recipe.
    pub recipe: SurfaceGeometryRecipe,
    /// The fits of the subject-specific interfaces.
    pub fits: HipFits,
}

/// What the mesh stage hands to the solve stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SurfaceMeshPayload {
    /// The geometry it was meshed from.
    pub geometry: SurfaceGeometryPayload,
    /// The hex mesh (mm, specimen frame).
    pub mesh: HexMesh,
}

/// The solve stage's recipe: the synthetic hip's FE recipe with the load
/// in the specimen frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SurfaceSolveRecipe {
    /// The FE recipe (force in the specimen frame, N).
    pub surface_hip_fe: HipFeRecipe,
    /// The load as the study gives it (a right hip's pelvic frame, N).
    pub pelvis_force: [f64; 3],
    /// The hip's side.
    pub side: Side,
}

/// The DEA solve stage's recipe: the synthetic hip's DEA recipe with the
/// load in the specimen frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SurfaceDeaRecipe {
    /// The DEA recipe (force in the specimen frame, N).
    pub surface_hip_dea: HipSolveRecipe,
    /// The load as the study gives it (a right hip's pelvic frame, N).
    pub pelvis_force: [f64; 3],
    /// The hip's side.
    pub side: Side,
}

/// The typed surface hip of a case, or why the case is not one.
pub fn surface_hip_of(case: &Case) -> Result<&typed::SurfaceHip, String> {
    match &case.inputs.specimen {
        TypedSpecimen::SurfaceHip(h) => Ok(h.as_ref()),
        other => Err(format!(
            "specimen kind `{}` is not a surface hip",
            other.kind()
        )),
    }
}

/// A file's bytes (size-capped).
fn read_file(path: &str) -> Result<Vec<u8>, String> {
    let len = std::fs::metadata(path)
        .map_err(|e| format!("surface `{path}`: cannot read it: {e}"))?
        .len();
    if len > MAX_FILE_BYTES {
        return Err(format!(
            "surface `{path}`: {len} bytes is more than the {MAX_FILE_BYTES} bytes arthro reads"
        ));
    }
    std::fs::read(path).map_err(|e| format!("surface `{path}`: cannot read it: {e}"))
}

/// A file's bytes, refused if they are not the ones planned.
fn read_planned(path: &str, blake3_hex: &str, stage: Stage) -> Result<Vec<u8>, StageError> {
    let bytes = read_file(path).map_err(|e| fail(stage, e))?;
    if blake3::hash(&bytes).to_hex().as_str() != blake3_hex {
        return Err(fail(
            stage,
            format!("surface `{path}` changed after the run was planned; run again"),
        ));
    }
    Ok(bytes)
}

/// The geometry recipe of a surface hip case (reads and hashes the files).
pub fn geometry_recipe(case: &Case) -> Result<SurfaceGeometryRecipe, String> {
    let p = surface_hip_of(case)?.params.clone();
    let (model, thickness) = hip_variant(case)?;
    let hash = |f: &str| read_file(f).map(|b| blake3::hash(&b).to_hex().to_string());
    Ok(SurfaceGeometryRecipe {
        femoral_blake3: hash(&p.femoral_cartilage)?,
        acetabular_blake3: hash(&p.acetabular_cartilage)?,
        surface_hip: p,
        variant: model,
        thickness,
    })
}

/// The mesh recipe of a surface hip case: the study's density, the
/// synthetic hip's conforming lunate, cortical shells under the cartilage.
pub fn mesh_recipe(case: &Case) -> MeshRecipe {
    let m = &case.inputs.mesh;
    MeshRecipe {
        mesh: MeshParams {
            element_size: m.element_size,
            cartilage_layers: m.cartilage_layers,
            bone_layers: m.bone_layers,
            acetabular_layout: mesh::AcetabularLayout::Conforming,
            bone_shells: mesh::BoneShells::UnderCartilage,
        },
    }
}

/// The FE solve recipe of a surface hip case: the hip's FE recipe (bones
/// backed: the files hold no bone beyond the cartilage), the load mapped
/// from a right hip's pelvic frame into the specimen frame.
pub fn solve_recipe(case: &Case) -> Result<SurfaceSolveRecipe, String> {
    let h = surface_hip_of(case)?;
    let force = load_force(case)?;
    let side = h.params.side;
    let fe = fe_recipe(
        case,
        &h.cartilage,
        &h.bone,
        BoneSupport::Backed,
        side.load_to_specimen(force),
    )?;
    Ok(SurfaceSolveRecipe {
        surface_hip_fe: fe,
        pelvis_force: force,
        side,
    })
}

/// The DEA solve recipe of a surface hip case: rigid bones, cartilage
/// springs, the load mapped as for the FE solve.
pub fn dea_solve_recipe(case: &Case) -> Result<SurfaceDeaRecipe, String> {
    let h = surface_hip_of(case)?;
    let force = load_force(case)?;
    let side = h.params.side;
    Ok(SurfaceDeaRecipe {
        surface_hip_dea: dea_recipe(case, &h.cartilage, side.load_to_specimen(force))?,
        pelvis_force: force,
        side,
    })
}

/// The subject-specific hip of a recipe, from its files (with `fits` when
/// the geometry stage computed them already).
fn build_ssm(
    r: &SurfaceGeometryRecipe,
    stage: Stage,
    fits: Option<HipFits>,
) -> Result<SurfaceHip, StageError> {
    let p = &r.surface_hip;
    let fc = read_planned(&p.femoral_cartilage, &r.femoral_blake3, stage)?;
    let ac = read_planned(&p.acetabular_cartilage, &r.acetabular_blake3, stage)?;
    match fits {
        Some(f) => SurfaceHip::build_with_fits(p, &fc, &ac, f),
        None => SurfaceHip::build(p, &fc, &ac),
    }
    .map_err(|e| fail(stage, e))
}

/// The model of a geometry payload (the files read again, the fits reused).
pub fn rebuild(g: &SurfaceGeometryPayload, stage: Stage) -> Result<SurfaceHipGeometry, StageError> {
    let ssm = Arc::new(build_ssm(&g.recipe, stage, Some(g.fits))?);
    surface_variant(&ssm, g.recipe.variant, g.recipe.thickness).map_err(|e| fail(stage, e))
}

/// The geometry stage: read, check, split and fit; build the variant;
/// report the fits, thickness and what was read and repaired.
pub fn compute_geometry(
    r: &SurfaceGeometryRecipe,
    progress: &Progress<'_>,
) -> Result<Product, StageError> {
    let ssm = Arc::new(build_ssm(r, Stage::Geometry, None)?);
    for rep in &ssm.reports {
        for repair in &rep.repairs {
            progress(&format!("surface `{}`: {repair}", rep.file));
        }
    }
    let g = surface_variant(&ssm, r.variant, r.thickness).map_err(|e| fail(Stage::Geometry, e))?;
    for note in &g.floored {
        progress(note);
    }
    let stats = surface_stats(&g);
    let m = fit_metrics(&ssm.fits, &stats);
    let p = &r.surface_hip;
    Ok(Product {
        summary: json!({
            "variant": r.variant,
            "constant_thickness_mm": g.constant_thickness,
            "bone_rigid": g.bone_rigid,
            "model3_floor": g.floored,
            "stats_mm": stats,
            "surfaces": ssm.reports,
            "specimen_frame": "patient right, anterior, superior (RAS); origin at the femoral head centre",
            "head_centre_in_file": ssm.input_point([0.0; 3]),
            "file_units": p.units.name(),
            "file_frame": p.frame,
            "side": p.side.name(),
            "assumption": FRAME_ASSUMPTION,
        }),
        metrics: m,
        payload: serde_json::to_vec(&SurfaceGeometryPayload {
            recipe: r.clone(),
            fits: ssm.fits,
        })
        .map_err(|e| fail(Stage::Geometry, e))?,
    })
}

/// The mesh stage: mesh the variant, check its quality.
pub fn compute_mesh(
    g: &SurfaceGeometryPayload,
    r: &MeshRecipe,
) -> Result<(Product, HexMesh), StageError> {
    let geometry = rebuild(g, Stage::Mesh)?;
    let hex = mesh::surface_hip::mesh_surface_hip(&geometry, &r.mesh)
        .map_err(|e| fail(Stage::Mesh, e))?;
    let (q, m) = mesh_quality_metrics(&hex)?;
    let parts = parts_summary(&hex);
    let payload = serde_json::to_vec(&SurfaceMeshPayload {
        geometry: g.clone(),
        mesh: hex.clone(),
    })
    .map_err(|e| fail(Stage::Mesh, e))?;
    Ok((
        Product {
            summary: json!({
                "quality": q,
                "parts": parts,
                "bone": "cortical shells under the cartilage, held on their far faces (backed)",
            }),
            metrics: m,
            payload,
        },
        hex,
    ))
}

/// Geometry and mesh stages of one surface hip case computed directly (no
/// cache): what the solve stage receives. For harnesses and tests.
pub fn mesh_payload(case: &Case) -> Result<SurfaceMeshPayload, StageError> {
    let r = geometry_recipe(case).map_err(|e| fail(Stage::Geometry, e))?;
    let geometry = compute_geometry(&r, &|_| {})?;
    let g: SurfaceGeometryPayload = serde_json::from_slice(&geometry.payload)
        .map_err(|e| fail(Stage::Geometry, format!("geometry payload: {e}")))?;
    let (_, mesh) = compute_mesh(&g, &mesh_recipe(case))?;
    Ok(SurfaceMeshPayload { geometry: g, mesh })
}

/// The load line of a solve's progress.
fn load_line(side: Side, f: [f64; 3], p: [f64; 3]) -> String {
    format!(
        "{} hip: load ({:.1}, {:.1}, {:.1}) N in the specimen frame (RAS) from ({:.1}, {:.1}, \
         {:.1}) N in a right hip's pelvic frame; {FRAME_ASSUMPTION}",
        side.name(),
        f[0],
        f[1],
        f[2],
        p[0],
        p[1],
        p[2]
    )
}

/// The DEA solve stage: springs on the model's acetabular articular faces,
/// each as stiff as the model's acetabular and femoral cartilage along its
/// ray (femoral cartilage only where the real femur has it: at least
/// `min_thickness` between its sheets), the rigid femoral head's articular
/// surface seated and pushed by the load in the specimen frame.
pub fn compute_dea(
    m: &SurfaceMeshPayload,
    r: &SurfaceDeaRecipe,
    progress: &Progress<'_>,
) -> Result<Product, StageError> {
    let d = &r.surface_hip_dea;
    progress(&load_line(r.side, d.force, r.pelvis_force));
    let g = rebuild(&m.geometry, Stage::Solve)?;
    let min = g.ssm.params.min_thickness;
    let femoral = |u: [f64; 3]| g.ssm.femoral_thickness(u) >= min;
    let facets = acetabular_facets(&m.mesh, d.dea.modulus, &|u| {
        let ha = g.acetabular_bone.radius(u) - g.acetabular_articular.radius(u);
        let hf = if femoral(u) {
            g.femoral_articular.radius(u) - g.femoral_bone.radius(u)
        } else {
            0.0
        };
        (ha, hf)
    })?;
    let mut product = solve_dea(&facets, &g.femoral_articular, &femoral, d)?;
    if let Some(s) = product.summary.as_object_mut() {
        s.insert("force_specimen_frame_n".into(), json!(d.force));
        s.insert("force_pelvis_frame_n".into(), json!(r.pelvis_force));
        s.insert("side".into(), json!(r.side.name()));
        s.insert("assumption".into(), json!(FRAME_ASSUMPTION));
    }
    Ok(product)
}

/// The solve stage: the synthetic hip's FE contact problem on the real
/// mesh, the load in the specimen frame (shown, with the assumption).
pub fn compute_solve(
    hex: &HexMesh,
    r: &SurfaceSolveRecipe,
    progress: &Progress<'_>,
) -> Result<Product, StageError> {
    let f = r.surface_hip_fe.force;
    let p = r.pelvis_force;
    progress(&load_line(r.side, f, p));
    let (model, slave, master) = hip_fe_model(hex, &r.surface_hip_fe)?;
    let mut product = solve_hip_fe(hex, &model, &slave, &master, &r.surface_hip_fe, progress)?;
    if let Some(s) = product.summary.as_object_mut() {
        s.insert("force_specimen_frame_n".into(), json!(f));
        s.insert("force_pelvis_frame_n".into(), json!(p));
        s.insert("side".into(), json!(r.side.name()));
        s.insert("assumption".into(), json!(FRAME_ASSUMPTION));
    }
    Ok(product)
}
