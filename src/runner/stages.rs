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
use crate::study::model::{Entity, Param};
use serde::{Deserialize, Serialize};
use serde_json::json;
use std::collections::BTreeMap;

/// Source modules each stage's result depends on (its code-version salt).
const GEOMETRY_CODE: &[&str] = &["src/geometry", "src/runner/stages", "Cargo.lock"];
const MESH_CODE: &[&str] = &[
    "src/geometry",
    "src/mesh",
    "src/runner/stages",
    "Cargo.lock",
];
const SOLVE_CODE: &[&str] = &["src/fe", "src/runner/stages", "Cargo.lock"];
const DEA_CODE: &[&str] = &["src/dea", "src/geometry", "src/runner/stages", "Cargo.lock"];
const HIP_FE_CODE: &[&str] = &["src/fe", "src/contact", "src/runner/stages", "Cargo.lock"];
const KNEE_CODE: &[&str] = &[
    "src/geometry",
    "src/mesh",
    "src/fe",
    "src/contact",
    "src/measure",
    "src/runner/knee",
    "Cargo.lock",
];
const KNEE_DEA_CODE: &[&str] = &[
    "src/dea",
    "src/geometry",
    "src/measure",
    "src/runner/knee",
    "Cargo.lock",
];

/// Every source path that some stage's salt names (checked by a test: a
/// misspelt path would silently never change its salt).
pub const CODE_PATHS: &[&[&str]] = &[
    GEOMETRY_CODE,
    MESH_CODE,
    SOLVE_CODE,
    DEA_CODE,
    HIP_FE_CODE,
    KNEE_CODE,
    KNEE_DEA_CODE,
];

/// The current salts of every stage (for `cache gc`); a stage has one per
/// implementation (the solve stage: FE and DEA).
pub fn salts() -> BTreeMap<&'static str, Vec<String>> {
    BTreeMap::from([
        ("geometry", vec![salt(GEOMETRY_CODE)]),
        ("mesh", vec![salt(MESH_CODE)]),
        (
            "solve",
            vec![
                salt(SOLVE_CODE),
                salt(DEA_CODE),
                salt(HIP_FE_CODE),
                salt(KNEE_CODE),
                salt(KNEE_DEA_CODE),
            ],
        ),
    ])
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
    set!(
        incongruity_variation,
        specimen.number("incongruity_variation")
    );
    set!(femoral_conchoid_amplitude, mm("femoral_conchoid_amplitude"));
    set!(dome_incongruity, mm("dome_incongruity"));
    set!(local_incongruity, mm("local_incongruity"));
    set!(
        sh_max_degree,
        specimen
            .number("irregularity_max_degree")
            .map(|l| l as usize)
    );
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

/// Default polar angle about the femoral head axis where a hollow femoral
/// shell ends and is held (deg): the head–neck junction, where the head
/// (radius ≈ 25 mm) narrows to a neck of about 0.65 of its radius
/// (sin 140° ≈ 0.64).
pub const HIP_FEMORAL_SHELL_EXTENT_DEG: f64 = 140.0;

/// The mesh recipe of a case.
pub fn mesh_recipe(case: &Case) -> MeshRecipe {
    let n = |k: &str, d: f64| case.mesh.number(k).unwrap_or(d);
    // hollow shells are meshed past the cartilage (trabecular bone omitted,
    // each shell held far from the contact, as the paper's whole bones were)
    let bone_shells = match case.specimen.text("bone_support") {
        Some("hollow") => mesh::BoneShells::Extended {
            femoral_extent: case
                .specimen
                .number("femoral_shell_extent")
                .unwrap_or(HIP_FEMORAL_SHELL_EXTENT_DEG.to_radians()),
        },
        _ => mesh::BoneShells::UnderCartilage,
    };
    MeshRecipe {
        mesh: MeshParams {
            element_size: n("element_size", 1.5e-3) * MM,
            cartilage_layers: n("cartilage_layers", 3.0) as usize,
            bone_layers: n("bone_layers", 1.0) as usize,
            acetabular_layout: mesh::AcetabularLayout::Conforming,
            bone_shells,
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
        let stage = |stage, params, code: &[&str]| {
            StagePlan::Run(PlannedStage {
                stage,
                params,
                salt: salt(code),
                files: Vec::new(),
            })
        };
        match case.specimen.kind.as_str() {
            // geometry, mesh and solve of a knee run in one stage
            "synthetic_knee" => vec![match super::knee::knee_recipe(case) {
                Ok(r) if case.solver.text("method") == Some("dea") => {
                    stage(Stage::Solve, json!({ "knee_dea": r }), KNEE_DEA_CODE)
                }
                Ok(r) => stage(Stage::Solve, to_value(&r), KNEE_CODE),
                Err(reason) => StagePlan::NotComputable {
                    stage: Stage::Solve,
                    reason,
                },
            }],
            "layered_block" => vec![
                stage(
                    Stage::Geometry,
                    to_value(&block_recipe(case)),
                    GEOMETRY_CODE,
                ),
                stage(Stage::Mesh, to_value(&mesh_recipe(case)), MESH_CODE),
                match block_solve_recipe(case) {
                    Ok(r) => stage(Stage::Solve, to_value(&r), SOLVE_CODE),
                    Err(reason) => StagePlan::NotComputable {
                        stage: Stage::Solve,
                        reason,
                    },
                },
            ],
            _ => vec![
                stage(
                    Stage::Geometry,
                    to_value(&geometry_recipe(case)),
                    GEOMETRY_CODE,
                ),
                stage(Stage::Mesh, to_value(&mesh_recipe(case)), MESH_CODE),
                match (case.solver.text("method"), hip_solve_recipe(case)) {
                    (Some("dea"), Ok(r)) => stage(Stage::Solve, to_value(&r), DEA_CODE),
                    (Some("dea"), Err(reason)) => StagePlan::NotComputable {
                        stage: Stage::Solve,
                        reason,
                    },
                    (_, _) => match hip_fe_recipe(case) {
                        Ok(r) => stage(Stage::Solve, to_value(&r), HIP_FE_CODE),
                        Err(reason) => StagePlan::NotComputable {
                            stage: Stage::Solve,
                            reason,
                        },
                    },
                },
            ],
        }
    }

    fn compute(
        &self,
        stage: &PlannedStage,
        upstream: Option<&[u8]>,
        progress: &super::Progress<'_>,
    ) -> Result<Product, StageError> {
        match (stage.stage, stage.params.get("block").is_some()) {
            (Stage::Geometry, true) => {
                let r: BlockRecipe = from_params(stage)?;
                Ok(Product {
                    summary: json!({"block_mm": r.block}),
                    metrics: Metrics::new(),
                    payload: serde_json::to_vec(&r).map_err(|e| fail(Stage::Geometry, e))?,
                })
            }
            (Stage::Geometry, false) => compute_geometry(&from_params(stage)?),
            (Stage::Mesh, _) => {
                let recipe: MeshRecipe = from_params(stage)?;
                let up = upstream.unwrap_or_default();
                if let Ok(block) = serde_json::from_slice::<BlockRecipe>(up) {
                    return compute_block_mesh(&block, &recipe);
                }
                let geometry: GeometryPayload = serde_json::from_slice(up)
                    .map_err(|e| fail(Stage::Mesh, format!("geometry payload: {e}")))?;
                compute_mesh(&geometry, &recipe).map(|(p, _)| p)
            }
            (Stage::Solve, _) if stage.params.get("knee_dea").is_some() => {
                let recipe = serde_json::from_value(stage.params["knee_dea"].clone())
                    .map_err(|e| fail(Stage::Solve, format!("parameters: {e}")))?;
                crate::dea::knee::compute_knee_dea_stage(&recipe)
            }
            (Stage::Solve, _) if stage.params.get("knee").is_some() => {
                super::knee::compute_knee(&from_params(stage)?, progress)
            }
            (Stage::Solve, _) if stage.params.get("hip_fe").is_some() => {
                let recipe: HipFeRecipe = from_params(stage)?;
                let up: HipMeshPayload = serde_json::from_slice(upstream.unwrap_or_default())
                    .map_err(|e| fail(Stage::Solve, format!("mesh payload: {e}")))?;
                compute_hip_fe(&up, &recipe, progress)
            }
            (Stage::Solve, _) if stage.params.get("dea").is_some() => {
                let recipe: HipSolveRecipe = from_params(stage)?;
                let up: HipMeshPayload = serde_json::from_slice(upstream.unwrap_or_default())
                    .map_err(|e| fail(Stage::Solve, format!("mesh payload: {e}")))?;
                compute_hip_dea(&up, &recipe)
            }
            (Stage::Solve, _) => {
                let recipe: BlockSolveRecipe = from_params(stage)?;
                let hex =
                    decode_mesh(upstream.unwrap_or_default()).map_err(|e| fail(Stage::Solve, e))?;
                compute_block_solve(&hex, &recipe, progress)
            }
        }
    }

    fn compare(&self, cases: &[super::CaseResult], products: &super::Products) -> Vec<Metrics> {
        super::knee::compare_knee_cases(cases, products)
    }
}

fn from_params<T: serde::de::DeserializeOwned>(stage: &PlannedStage) -> Result<T, StageError> {
    serde_json::from_value(stage.params.clone())
        .map_err(|e| fail(stage.stage, format!("parameters: {e}")))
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

/// What the hip mesh stage hands on: the mesh, and the geometry it was made
/// from (the DEA solve uses the analytic surfaces).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HipMeshPayload {
    /// Geometry recipe and fits.
    pub geometry: GeometryPayload,
    /// The hex mesh (mm).
    pub mesh: HexMesh,
}

/// Geometry and mesh stages of one hip case computed directly (no cache):
/// what the solve stage receives. For harnesses and peer cross-checks.
pub fn hip_mesh_payload(case: &Case) -> Result<HipMeshPayload, StageError> {
    let geometry = compute_geometry(&geometry_recipe(case))?;
    let payload: GeometryPayload = serde_json::from_slice(&geometry.payload)
        .map_err(|e| fail(Stage::Geometry, format!("geometry payload: {e}")))?;
    let (_, mesh) = compute_mesh(&payload, &mesh_recipe(case))?;
    Ok(HipMeshPayload {
        geometry: payload,
        mesh,
    })
}

/// The hex mesh inside a mesh-stage payload (hip or block).
pub fn decode_mesh(payload: &[u8]) -> Result<HexMesh, String> {
    if let Ok(h) = serde_json::from_slice::<HipMeshPayload>(payload) {
        return Ok(h.mesh);
    }
    serde_json::from_slice::<HexMesh>(payload).map_err(|e| format!("mesh payload: {e}"))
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
    let (q, m) = mesh_quality_metrics(&hex)?;
    let parts: Vec<_> = hex
        .parts
        .iter()
        .zip(hex.part_counts())
        .map(|(p, n)| json!({"name": p.name, "kind": p.kind, "rigid": p.rigid, "elements": n}))
        .collect();
    let payload = serde_json::to_vec(&HipMeshPayload {
        geometry: geometry.clone(),
        mesh: hex.clone(),
    })
    .map_err(|e| fail(Stage::Mesh, e))?;
    Ok((
        Product {
            summary: json!({"quality": q, "parts": parts}),
            metrics: m,
            payload,
        },
        hex,
    ))
}

/// Check a mesh's quality and report its size and quality metrics.
fn mesh_quality_metrics(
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

// ---------------------------------------------------------------- blocks

/// The geometry of a layered block (mm).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BlockRecipe {
    /// Width, depth and layer thicknesses (element size and layers unused here).
    pub block: BlockDims,
}

/// Block dimensions (mm).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BlockDims {
    /// Extent in x.
    pub width: f64,
    /// Extent in y.
    pub depth: f64,
    /// Cartilage thickness.
    pub cartilage_thickness: f64,
    /// Bone thickness.
    pub bone_thickness: f64,
}

/// The geometry recipe of a block case.
pub fn block_recipe(case: &Case) -> BlockRecipe {
    let mm = |k: &str, d: f64| case.specimen.number(k).unwrap_or(d) * MM;
    BlockRecipe {
        block: BlockDims {
            width: mm("width", 10e-3),
            depth: mm("depth", 10e-3),
            cartilage_thickness: mm("cartilage_thickness", 2e-3),
            bone_thickness: mm("bone_thickness", 2e-3),
        },
    }
}

fn compute_block_mesh(block: &BlockRecipe, recipe: &MeshRecipe) -> Result<Product, StageError> {
    let d = block.block;
    let hex = mesh::block::mesh_block(&mesh::block::BlockParams {
        width: d.width,
        depth: d.depth,
        bone_thickness: d.bone_thickness,
        cartilage_thickness: d.cartilage_thickness,
        element_size: recipe.mesh.element_size,
        cartilage_layers: recipe.mesh.cartilage_layers,
        bone_layers: recipe.mesh.bone_layers,
    })
    .map_err(|e| fail(Stage::Mesh, e))?;
    let (q, m) = mesh_quality_metrics(&hex)?;
    Ok(Product {
        summary: json!({"quality": q}),
        metrics: m,
        payload: serde_json::to_vec(&hex).map_err(|e| fail(Stage::Mesh, e))?,
    })
}

/// A material law in solver units (MPa), with the element formulation it needs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum MaterialLaw {
    /// Compressible (coupled) neo-Hookean.
    NeoHookean {
        /// Shear modulus, MPa.
        g: f64,
        /// Bulk modulus, MPa.
        k: f64,
    },
    /// Nearly incompressible neo-Hookean: uncoupled, penalty bulk modulus
    /// K = 1000 G, mean-dilatation elements.
    NeoHookeanIncompressible {
        /// Shear modulus, MPa.
        g: f64,
        /// Penalty bulk modulus, MPa.
        k: f64,
    },
    /// St Venant–Kirchhoff.
    Elastic {
        /// Young's modulus, MPa.
        e: f64,
        /// Poisson's ratio.
        nu: f64,
    },
    /// Rigid (held fixed in a block test).
    Rigid,
}

/// Penalty ratio K/G used for `incompressible` neo-Hookean materials
/// (volume error J - 1 is about p/K, reported as `max_volume_change`).
pub const INCOMPRESSIBLE_BULK_RATIO: f64 = 1000.0;

/// The law of a material entity in MPa.
pub fn material_law(m: &Entity) -> MaterialLaw {
    let mpa = |k: &str| m.number(k).map(|v| v * 1e-6);
    match m.kind.as_str() {
        "neo_hookean" => {
            let g = mpa("G").unwrap_or(0.0);
            if m.flag("incompressible") {
                MaterialLaw::NeoHookeanIncompressible {
                    g,
                    k: INCOMPRESSIBLE_BULK_RATIO * g,
                }
            } else if let Some(k) = mpa("K") {
                MaterialLaw::NeoHookean { g, k }
            } else {
                let nu = m.number("nu").unwrap_or(0.3);
                MaterialLaw::NeoHookean {
                    g,
                    k: 2.0 * g * (1.0 + nu) / (3.0 * (1.0 - 2.0 * nu)),
                }
            }
        }
        "elastic" => MaterialLaw::Elastic {
            e: mpa("E").unwrap_or(0.0),
            nu: m.number("nu").unwrap_or(0.3),
        },
        _ => MaterialLaw::Rigid,
    }
}

/// How the top of a block is loaded (mm, MPa).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum BlockLoading {
    /// Top face moved down by this much (mm).
    Displacement(f64),
    /// Uniform pressure on the top face (MPa), dead load.
    Pressure(f64),
}

/// Everything the block solve needs besides the mesh.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BlockSolveRecipe {
    /// Cartilage law.
    pub cartilage: MaterialLaw,
    /// Bone law.
    pub bone: MaterialLaw,
    /// Lateral faces held in their normal direction.
    pub confined: bool,
    /// The load.
    pub loading: BlockLoading,
    /// Newton settings (defaults of `fe::SolverSettings` with the study's tolerance).
    pub settings: crate::fe::SolverSettings,
}

/// Newton settings of a case: the solver's defaults with the study's
/// `tolerance`, `max_iterations` and `load_steps`.
pub fn newton_settings(case: &Case) -> crate::fe::SolverSettings {
    let mut settings = crate::fe::SolverSettings::default();
    if let Some(t) = case.solver.number("tolerance") {
        settings.residual_tol = t;
    }
    if let Some(n) = case.solver.number("max_iterations") {
        settings.max_iterations = n as usize;
    }
    if let Some(n) = case.solver.number("load_steps") {
        settings.initial_step = 1.0 / n.max(1.0);
    }
    settings
}

/// The law of the material a specimen field (`cartilage`, `bone`) names.
pub fn case_material(case: &Case, key: &str) -> Result<MaterialLaw, String> {
    let name = case.specimen.text(key).unwrap_or("");
    case.material(name)
        .map(material_law)
        .ok_or_else(|| format!("material `{name}` is not defined"))
}

/// The solve recipe of a block case, or why it cannot be solved.
pub fn block_solve_recipe(case: &Case) -> Result<BlockSolveRecipe, String> {
    let material = |key: &str| case_material(case, key);
    let height = (case.specimen.number("cartilage_thickness").unwrap_or(2e-3)
        + case.specimen.number("bone_thickness").unwrap_or(2e-3))
        * MM;
    let l = &case.load;
    let loading = if let Some(d) = l.number("displacement") {
        BlockLoading::Displacement(d * MM)
    } else if let Some(e) = l.number("strain") {
        BlockLoading::Displacement(e * height)
    } else if let Some(p) = l.number("pressure") {
        BlockLoading::Pressure(p * 1e-6)
    } else {
        return Err(format!("load `{}` gives no compression", l.name));
    };
    let settings = newton_settings(case);
    Ok(BlockSolveRecipe {
        cartilage: material("cartilage")?,
        bone: material("bone")?,
        confined: case.variant.kind == "confined",
        loading,
        settings,
    })
}

fn fe_block(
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

/// Build the FE model of a block compression case (mm, N, MPa).
pub fn block_model(hex: &HexMesh, r: &BlockSolveRecipe) -> Result<crate::fe::Model, StageError> {
    use crate::fe::{
        FacePressure, Model, PrescribedDisplacement, PressureKind, RigidBody, RotationBc,
    };
    let set = |name: &str| {
        hex.node_sets
            .get(name)
            .cloned()
            .ok_or_else(|| fail(Stage::Solve, format!("mesh has no node set `{name}`")))
    };
    let mut bone = Vec::new();
    let mut cart = Vec::new();
    for (e, conn) in hex.elements.iter().enumerate() {
        if hex
            .parts
            .get(hex.element_part[e])
            .is_some_and(|p| p.kind == mesh::PartKind::Cartilage)
        {
            cart.push(*conn);
        } else {
            bone.push(*conn);
        }
    }
    let n_bone = bone.len();
    let mut model = Model {
        nodes: hex.nodes.clone(),
        blocks: vec![
            fe_block("bone", bone, &r.bone, 0),
            fe_block("cartilage", cart, &r.cartilage, 0),
        ],
        ..Model::default()
    };
    if r.bone == MaterialLaw::Rigid {
        let mut body = RigidBody::new("bone", [0.0; 3]);
        body.translation = [Some(0.0); 3];
        body.rotation = RotationBc::Prescribed([0.0; 3]);
        model.rigid_bodies.push(body);
    }
    let mut fix = |node: usize, component: usize, value: f64| {
        model.prescribed.push(PrescribedDisplacement {
            node,
            component,
            value,
        });
    };
    let bottom = set("bottom")?;
    if r.bone != MaterialLaw::Rigid {
        for &n in &bottom {
            fix(n, 2, 0.0);
        }
        if r.confined {
            for &n in &set("x_min")? {
                fix(n, 0, 0.0);
            }
            for &n in &set("y_min")? {
                fix(n, 1, 0.0);
            }
        } else {
            // Frictionless base: remove the in-plane rigid motions only.
            let corner = bottom[0];
            let next = *bottom.get(1).unwrap_or(&corner);
            fix(corner, 0, 0.0);
            fix(corner, 1, 0.0);
            fix(next, 1, 0.0);
        }
    }
    if r.confined {
        // x_min / y_min are fixed above (or rigid); the far faces too.
        for &n in &set("x_max")? {
            if !hex.node_sets["bottom"].contains(&n) || r.bone != MaterialLaw::Rigid {
                fix(n, 0, 0.0);
            }
        }
        for &n in &set("y_max")? {
            fix(n, 1, 0.0);
        }
        if r.bone == MaterialLaw::Rigid {
            for &n in &set("x_min")? {
                fix(n, 0, 0.0);
            }
            for &n in &set("y_min")? {
                fix(n, 1, 0.0);
            }
        }
    }
    match r.loading {
        BlockLoading::Displacement(d) => {
            for &n in &set("top")? {
                fix(n, 2, -d);
            }
        }
        BlockLoading::Pressure(p) => {
            let faces = hex
                .face_sets
                .get("top")
                .ok_or_else(|| fail(Stage::Solve, "mesh has no face set `top`"))?;
            for &(e, f) in faces {
                model.pressures.push(FacePressure {
                    block: 1,
                    element: e - n_bone,
                    face: f as usize,
                    pressure: p,
                    kind: PressureKind::Dead,
                });
            }
        }
    }
    // Rigid-bone nodes are tied to the body: drop prescriptions on them.
    if r.bone == MaterialLaw::Rigid {
        let tied: std::collections::BTreeSet<usize> =
            model.blocks[0].elements.iter().flatten().copied().collect();
        model.prescribed.retain(|p| !tied.contains(&p.node));
    }
    model.prescribed.sort_by_key(|p| (p.node, p.component));
    model.prescribed.dedup_by_key(|p| (p.node, p.component));
    Ok(model)
}

/// The solve stage of a block: displacements, reaction, stiffness.
pub fn compute_block_solve(
    hex: &HexMesh,
    r: &BlockSolveRecipe,
    progress: &super::Progress<'_>,
) -> Result<Product, StageError> {
    let model = block_model(hex, r)?;
    let report = |it: &crate::fe::IterationReport| {
        progress(&format!(
            "load {:.3}, Newton iteration {}, |R| = {:.2e}",
            it.load_factor, it.iteration, it.residual_norm
        ))
    };
    let mut sol =
        crate::fe::solve(&model, &r.settings, Some(&report)).map_err(|e| fail(Stage::Solve, e))?;
    // Wall times are not results: keep them out of the cached entry.
    for it in &mut sol.history.iterations {
        it.t_assembly = 0.0;
        it.t_symbolic = 0.0;
        it.t_numeric = 0.0;
        it.t_solve = 0.0;
    }
    sol.history.t_symbolic = 0.0;
    sol.history.t_pattern = 0.0;
    sol.history.t_predictor = 0.0;
    sol.history.t_line_search = 0.0;
    let top = &hex.node_sets["top"];
    let uz: f64 =
        top.iter().map(|&n| -sol.displacements[n][2]).sum::<f64>() / top.len().max(1) as f64;
    let force = match r.loading {
        BlockLoading::Displacement(_) => {
            top.iter().map(|&n| sol.reactions[n][2]).sum::<f64>().abs()
        }
        BlockLoading::Pressure(p) => {
            let (x0, x1, y0, y1) = hex
                .nodes
                .iter()
                .fold((f64::MAX, f64::MIN, f64::MAX, f64::MIN), |a, x| {
                    (a.0.min(x[0]), a.1.max(x[0]), a.2.min(x[1]), a.3.max(x[1]))
                });
            p * (x1 - x0) * (y1 - y0)
        }
    };
    let cart_block = &model.blocks[1];
    let n_bone = model.blocks[0].elements.len();
    let max_dv = (0..cart_block.elements.len())
        .map(|e| (sol.elements[n_bone + e].volume_ratio - 1.0).abs())
        .fold(0.0, f64::max);
    let iterations = sol.history.iterations.len();
    let mut m = Metrics::new();
    m.insert("reaction_force".into(), force);
    m.insert("top_displacement".into(), uz / MM);
    m.insert(
        "apparent_stiffness".into(),
        if uz > 0.0 { force / (uz / MM) } else { 0.0 },
    );
    m.insert("max_volume_change".into(), max_dv);
    m.insert("newton_iterations".into(), iterations as f64);
    Ok(Product {
        summary: json!({
            "newton_iterations": iterations,
            "load_steps": sol.history.steps.len(),
            "residual_norms": sol.history.iterations.iter().map(|i| i.residual_norm).collect::<Vec<_>>(),
            "symbolic_factorizations": sol.history.symbolic_factorizations,
        }),
        metrics: m,
        payload: serde_json::to_vec(&sol).map_err(|e| fail(Stage::Solve, e))?,
    })
}

// ---------------------------------------------------------------- hip DEA

/// Everything the hip DEA solve needs besides the mesh and geometry (mm, N, MPa).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HipSolveRecipe {
    /// DEA settings: the constrained modulus and the pressure threshold.
    pub dea: DeaSettings,
    /// Joint force applied to the femur (N), pushing the head into the acetabulum.
    pub force: [f64; 3],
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

/// DEA parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DeaSettings {
    /// Constrained modulus M = K + 4G/3 of the cartilage (MPa).
    pub modulus: f64,
    /// Contact threshold for area and mean pressure (MPa).
    pub threshold: f64,
    /// Force-balance tolerance, relative to the load.
    pub tolerance: f64,
}

/// The DEA solve recipe of a hip case, or why it cannot be solved.
pub fn hip_solve_recipe(case: &Case) -> Result<HipSolveRecipe, String> {
    let law = case_material(case, "cartilage")?;

    let modulus = match law {
        MaterialLaw::NeoHookean { g, k } | MaterialLaw::NeoHookeanIncompressible { g, k } => {
            crate::dea::constrained_modulus(k, g)
        }
        MaterialLaw::Elastic { e, nu } => e * (1.0 - nu) / ((1.0 + nu) * (1.0 - 2.0 * nu)),
        MaterialLaw::Rigid => return Err("DEA needs a deformable cartilage material".into()),
    };
    Ok(HipSolveRecipe {
        dea: DeaSettings {
            modulus,
            threshold: case.solver.number("pressure_threshold").unwrap_or(0.1e6) * 1e-6,
            tolerance: case.solver.number("tolerance").unwrap_or(1e-8).max(1e-12),
        },
        force: load_force(case)?,
    })
}

/// The joint force of a hip load case in N.
pub fn load_force(case: &Case) -> Result<[f64; 3], String> {
    let l = &case.load;
    let bw = case.specimen.number("body_weight");
    if let Some(f) = l.vector("force") {
        return Ok(f);
    }
    if let Some(Param::Vector(f, _)) = l.params.get("force_bw") {
        let bw = bw.ok_or("a %BW load needs the specimen's body weight")?;
        return Ok([f[0] * bw, f[1] * bw, f[2] * bw]);
    }
    let magnitude = match (l.number("magnitude"), l.number("magnitude_bw")) {
        (Some(m), _) => m,
        (None, Some(f)) => f * bw.ok_or("a %BW load needs the specimen's body weight")?,
        _ => return Err(format!("load `{}` has no force", l.name)),
    };
    let d = l
        .vector("direction")
        .ok_or_else(|| format!("load `{}` has no direction", l.name))?;
    Ok([d[0] * magnitude, d[1] * magnitude, d[2] * magnitude])
}

/// The femoral articular surface as a DEA indenter (rigid femur).
struct FemoralHead<'g> {
    surface: &'g crate::geometry::surface::Surface,
}

impl crate::dea::Indenter for FemoralHead<'_> {
    fn signed_distance(&self, x: [f64; 3], u: [f64; 3]) -> f64 {
        let d = [x[0] - u[0], x[1] - u[1], x[2] - u[2]];
        let r = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        r - self.surface.radius([d[0] / r, d[1] / r, d[2] / r])
    }
}

/// DEA springs on the acetabular articular faces of a hip mesh.
pub fn hip_facets(up: &HipMeshPayload, modulus: f64) -> Result<Vec<crate::dea::Facet>, StageError> {
    let g = rebuild_geometry(&up.geometry).map_err(|e| fail(Stage::Solve, e.message))?;
    let hex = &up.mesh;
    let faces = hex
        .face_sets
        .get("acetabular_articular")
        .ok_or_else(|| fail(Stage::Solve, "mesh has no face set `acetabular_articular`"))?;
    let mut facets = Vec::with_capacity(faces.len());
    for &(e, f) in faces {
        let conn = hex.elements[e];
        let q: Vec<[f64; 3]> = crate::fe::element::HEX8_FACES[f as usize]
            .iter()
            .map(|&i| hex.nodes[conn[i]])
            .collect();
        let c = [0, 1, 2].map(|a| 0.25 * (q[0][a] + q[1][a] + q[2][a] + q[3][a]));
        let d1 = [0, 1, 2].map(|a| q[2][a] - q[0][a]);
        let d2 = [0, 1, 2].map(|a| q[3][a] - q[1][a]);
        let mut n = [
            d1[1] * d2[2] - d1[2] * d2[1],
            d1[2] * d2[0] - d1[0] * d2[2],
            d1[0] * d2[1] - d1[1] * d2[0],
        ];
        let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
        let area = 0.5 * len;
        // Orient towards the joint centre (the femoral head).
        if n[0] * c[0] + n[1] * c[1] + n[2] * c[2] > 0.0 {
            n = n.map(|x| -x);
        }
        let n = n.map(|x| x / len);
        let r = (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt();
        let u = c.map(|x| x / r);
        let ha = g.acetabular_bone.radius(u) - g.acetabular_articular.radius(u);
        let hf = if g.femoral_cap.contains(u) {
            g.femoral_articular.radius(u) - g.femoral_bone.radius(u)
        } else {
            0.0
        };
        let h = ha.max(0.0) + hf.max(0.0);
        if !(h > 0.0 && area > 0.0) {
            continue;
        }
        facets.push(crate::dea::Facet {
            centre: c,
            area,
            normal: n,
            stiffness: modulus / h,
        });
    }
    Ok(facets)
}

/// The femoral head of the DEA after the FE solve's positioning rule:
/// translated by the seating `shift`, with the strain-free overlap that
/// remains at each facet (keyed by the facet centre's bits) removed.
struct SeatedHead<'g> {
    head: FemoralHead<'g>,
    shift: [f64; 3],
    overlap: BTreeMap<[u64; 3], f64>,
}

impl crate::dea::Indenter for SeatedHead<'_> {
    fn signed_distance(&self, x: [f64; 3], u: [f64; 3]) -> f64 {
        let v = [0, 1, 2].map(|k| u[k] + self.shift[k]);
        let off = self
            .overlap
            .get(&x.map(f64::to_bits))
            .copied()
            .unwrap_or(0.0);
        self.head.signed_distance(x, v) + off
    }
}

/// Seat the DEA femoral head as the FE solve seats the femur
/// ([`crate::contact::NodeToSegment::seat`] then
/// `adjust_initial_overclosure`): the translation t minimising
/// Σ A (g + n·t)² over the facets opposite femoral cartilage (Gauss–Newton,
/// repeated while it moves, at most 4 times; unconstrained directions left
/// alone), then the overlap still left at each facet is removed strain-free.
/// Returns the seated head, t and the largest removed overlap (mm).
fn seat_femoral_head<'g>(
    head: FemoralHead<'g>,
    facets: &[crate::dea::Facet],
    g: &hip::HipGeometry,
) -> (SeatedHead<'g>, [f64; 3], f64) {
    use crate::dea::Indenter;
    let opposite: Vec<bool> = facets
        .iter()
        .map(|f| {
            let r =
                (f.centre[0] * f.centre[0] + f.centre[1] * f.centre[1] + f.centre[2] * f.centre[2])
                    .sqrt();
            r > 0.0 && g.femoral_cap.contains(f.centre.map(|x| x / r))
        })
        .collect();
    let mut t = nalgebra::Vector3::<f64>::zeros();
    for _ in 0..4 {
        let mut a = nalgebra::Matrix3::<f64>::zeros();
        let mut b = nalgebra::Vector3::<f64>::zeros();
        for (f, _) in facets.iter().zip(&opposite).filter(|(_, o)| **o) {
            let n = nalgebra::Vector3::from(f.normal);
            let gap = head.signed_distance(f.centre, [t[0], t[1], t[2]]);
            a += f.area * n * n.transpose();
            b -= f.area * gap * n;
        }
        let Some(dt) = crate::contact::least_squares_translation(&a, &b) else {
            break;
        };
        t += dt;
        if dt.norm() <= 1e-9 * (1.0 + t.norm()) {
            break;
        }
    }
    let shift = [t[0], t[1], t[2]];
    let mut overlap = BTreeMap::new();
    let mut worst = 0.0f64;
    for f in facets {
        let gap = head.signed_distance(f.centre, shift);
        if gap < 0.0 {
            worst = worst.max(-gap);
            overlap.insert(f.centre.map(f64::to_bits), -gap);
        }
    }
    (
        SeatedHead {
            head,
            shift,
            overlap,
        },
        shift,
        worst,
    )
}

/// The DEA solve of a hip case: rigid bones, cartilage springs; the
/// femoral head positioned by the FE solve's seating rule.
pub fn compute_hip_dea(up: &HipMeshPayload, r: &HipSolveRecipe) -> Result<Product, StageError> {
    let facets = hip_facets(up, r.dea.modulus)?;
    let g = rebuild_geometry(&up.geometry).map_err(|e| fail(Stage::Solve, e.message))?;
    let head = FemoralHead {
        surface: &g.femoral_articular,
    };
    let (seated, seat, overlap) = seat_femoral_head(head, &facets, &g);
    let sol = crate::dea::solve(&facets, &seated, r.force, r.dea.tolerance)
        .map_err(|e| fail(Stage::Solve, e))?;
    let t = r.dea.threshold;
    let (mut area, mut load, mut peak, mut ap, mut w) = (0.0, 0.0, 0.0f64, 0.0, 0.0);
    for (f, p) in facets.iter().zip(&sol.pressure) {
        peak = peak.max(*p);
        if *p > t {
            area += f.area;
            load += p * f.area;
            ap += p * f.area * f.centre[1];
            w += p * f.area;
        }
    }
    let mean = if area > 0.0 { load / area } else { 0.0 };
    let force = sol.contact_force;
    let mut m = Metrics::new();
    m.insert("peak_pressure".into(), peak * 1e6);
    m.insert("mean_pressure".into(), mean * 1e6);
    m.insert("contact_area".into(), area * 1e-6);
    m.insert(
        "contact_force".into(),
        (force[0] * force[0] + force[1] * force[1] + force[2] * force[2]).sqrt(),
    );
    m.insert("contact_ap".into(), if w > 0.0 { ap / w / MM } else { 0.0 });
    let f = r.force;
    m.insert(
        "applied_force".into(),
        (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt(),
    );
    Ok(Product {
        summary: json!({
            "method": "dea",
            "constrained_modulus_mpa": r.dea.modulus,
            "facets": facets.len(),
            "femur_translation_mm": sol.translation,
            "seat_mm": seat,
            "initial_overlap_removed_mm": overlap,
            "newton_iterations": sol.iterations,
            "force_residual_n": sol.residual,
        }),
        metrics: m,
        payload: serde_json::to_vec(&sol).map_err(|e| fail(Stage::Solve, e))?,
    })
}

// ---------------------------------------------------------------- hip FE

/// Everything the hip FE solve needs besides the mesh (mm, N, MPa).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HipFeRecipe {
    /// Marker and contact settings.
    pub hip_fe: HipFeSettings,
    /// Cartilage law.
    pub cartilage: MaterialLaw,
    /// Bone law (rigid for Model 2).
    pub bone: MaterialLaw,
    /// How the (deformable) cortical shells are held.
    pub bone_support: BoneSupport,
    /// Joint force on the femur (N).
    pub force: [f64; 3],
    /// Newton settings.
    pub settings: crate::fe::SolverSettings,
}

/// How the hip's deformable cortical shells are held.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum BoneSupport {
    /// On their whole support: the femoral shell's inner surface tied to
    /// the femur, the acetabular shell's outer surface fixed (bone backed by
    /// stiff trabecular bone).
    Backed,
    /// Hollow shells (trabecular bone omitted, as in Anderson 2010): meshed
    /// past the cartilage ([`mesh::BoneShells::Extended`]) and held only
    /// along their far edges, through the thickness (femoral at the head–neck
    /// junction, acetabular at the cup's rim), so they bend under the
    /// contact.
    Hollow,
}

/// Contact and measurement settings of the hip FE solve.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HipFeSettings {
    /// Augmented-Lagrangian gap tolerance (mm).
    pub gap_tolerance: f64,
    /// Contact threshold for area and mean pressure (MPa).
    pub threshold: f64,
}

/// Newton iterations a factorised tangent serves the hip solve as GMRES
/// preconditioner (`SolverSettings::factor_reuse`).
pub const HIP_FACTOR_REUSE: usize = 4;

/// Iterations over which a hip increment that is not converging is
/// detected and cut back (`SolverSettings::stall_window`).
pub const HIP_STALL_WINDOW: usize = 5;

/// The FE recipe of a hip case.
pub fn hip_fe_recipe(case: &Case) -> Result<HipFeRecipe, String> {
    let material = |key: &str| case_material(case, key);
    let mut bone = material("bone")?;
    if case.variant.kind == "rigid_bone" {
        bone = MaterialLaw::Rigid;
    }
    let mut settings = newton_settings(case);
    // node-to-segment contact on the curved, deforming acetabulum has a
    // non-symmetric exact tangent: Newton–Krylov keeps Newton quadratic
    settings.krylov_iterations = 10;
    // at full density one factorisation costs as much as about 40 GMRES
    // iterations: keep it as preconditioner for up to 4 Newton iterations
    settings.factor_reuse = HIP_FACTOR_REUSE;
    // a first increment that overshoots into the rim otherwise crawls at the
    // line search's floor for the whole iteration budget before it is cut
    settings.stall_window = HIP_STALL_WINDOW;
    // smoothed-normal contact: the exact Jacobian GMRES solves with is not
    // symmetric, and its Newton direction can climb the energy
    settings.residual_merit = true;
    // the edge band's energy is not convex: factorise the convexified
    // contact tangent and keep its descending direction when GMRES's is not
    settings.descent_fallback = true;
    // a contact kink inside the step: keep the line minimum bracketed
    settings.bracketing_line_search = true;
    Ok(HipFeRecipe {
        hip_fe: HipFeSettings {
            gap_tolerance: case.solver.number("gap_tolerance").unwrap_or(1e-6) * MM,
            threshold: case.solver.number("pressure_threshold").unwrap_or(0.1e6) * 1e-6,
        },
        cartilage: material("cartilage")?,
        bone,
        bone_support: match case.specimen.text("bone_support") {
            Some("hollow") => BoneSupport::Hollow,
            _ => BoneSupport::Backed,
        },
        force: load_force(case)?,
        settings,
    })
}

/// The FE model of a hip case: four parts, the femur driven through a rigid
/// coupling at the joint centre, the pelvis side held, and the contact pair
/// (slave: acetabular articular faces; master: femoral articular faces).
///
/// Why this way round: the femoral head is convex and its cartilage
/// (115° about the head axis) overhangs the acetabular lunate, so an
/// acetabular node stays over the master under load and its closest
/// point moves continuously. With the femoral cartilage as slave the
/// master had edges inside the loaded zone (rim, fossa, notch) that
/// femoral nodes slid over, which needed a fading band past those edges
/// whose corners made the contact force jump; full-density Model 1 and
/// hollow SSM stair ascent did not converge (docs/hip-fe-contact.md,
/// items 7–10).
pub fn hip_fe_model(
    hex: &HexMesh,
    r: &HipFeRecipe,
) -> Result<
    (
        crate::fe::Model,
        Vec<crate::contact::HexFace>,
        Vec<crate::contact::HexFace>,
    ),
    StageError,
> {
    use crate::fe::{Model, RigidBody, RotationBc};
    let names = [
        "femoral_cartilage",
        "acetabular_cartilage",
        "femoral_bone",
        "acetabular_bone",
    ];
    let mut local = vec![(0usize, 0usize); hex.elements.len()];
    let mut lists: Vec<Vec<[usize; 8]>> = vec![Vec::new(); 4];
    for (e, conn) in hex.elements.iter().enumerate() {
        let part = &hex.parts[hex.element_part[e]].name;
        let b = names
            .iter()
            .position(|n| n == part)
            .ok_or_else(|| fail(Stage::Solve, format!("unexpected part `{part}`")))?;
        local[e] = (b, lists[b].len());
        lists[b].push(*conn);
    }
    let rigid = r.bone == MaterialLaw::Rigid;
    let mut model = Model {
        nodes: hex.nodes.clone(),
        ..Model::default()
    };
    let mut femur = RigidBody::new("femur", [0.0; 3]);
    femur.rotation = RotationBc::Prescribed([0.0; 3]);
    femur.force = r.force;
    let set = |name: &str| {
        hex.node_sets
            .get(name)
            .cloned()
            .ok_or_else(|| fail(Stage::Solve, format!("mesh has no node set `{name}`")))
    };
    let hollow = r.bone_support == BoneSupport::Hollow;
    if !rigid {
        femur.tied_nodes = set(if hollow {
            "femoral_bone_rim"
        } else {
            "femoral_bone_inner"
        })?;
    }
    model.rigid_bodies.push(femur);
    if rigid {
        let mut pelvis = RigidBody::new("pelvis", [0.0; 3]);
        pelvis.translation = [Some(0.0); 3];
        pelvis.rotation = RotationBc::Prescribed([0.0; 3]);
        model.rigid_bodies.push(pelvis);
    }
    for (b, name) in names.iter().enumerate() {
        let law = if b < 2 { &r.cartilage } else { &r.bone };
        let body = if b == 2 { 0 } else { 1 };
        model
            .blocks
            .push(fe_block(name, std::mem::take(&mut lists[b]), law, body));
    }
    if !rigid {
        for n in set(if hollow {
            "acetabular_bone_rim"
        } else {
            "acetabular_bone_outer"
        })? {
            model.fix_node(n);
        }
    }
    let faces = |name: &str| -> Result<Vec<crate::contact::HexFace>, StageError> {
        Ok(hex
            .face_sets
            .get(name)
            .ok_or_else(|| fail(Stage::Solve, format!("mesh has no face set `{name}`")))?
            .iter()
            .map(|&(e, f)| (local[e].0, local[e].1, f as usize))
            .collect())
    };
    let femoral = faces("femoral_articular")?;
    let acetabular = faces("acetabular_articular")?;
    Ok((model, acetabular, femoral))
}

/// Pressure of every face in `faces` (index into `faces`, pressure in MPa,
/// area in mm² at the positions `x`): the mean of its four nodes' pressures
/// (`nodal`, by global node), i.e. the face average of the bilinearly
/// interpolated nodal pressure, as element-based post-processing reports
/// it (the paper's threshold applies per face). The hip's acetabular
/// measure; `tests/contact_calculix.rs` applies it to CalculiX's stress.
pub fn face_mean_pressures(
    hex: &HexMesh,
    faces: &[(usize, u8)],
    nodal: &[f64],
    x: &[crate::contact::Vec3],
) -> Vec<(usize, f64, f64)> {
    faces
        .iter()
        .enumerate()
        .map(|(k, &(e, f))| {
            let conn = hex.elements[e];
            let ids = crate::fe::element::HEX8_FACES[f as usize].map(|i| conn[i]);
            let a = 0.5
                * (x[ids[2]] - x[ids[0]])
                    .cross(&(x[ids[3]] - x[ids[1]]))
                    .norm();
            let p = ids.iter().map(|&n| nodal[n]).sum::<f64>() / 4.0;
            (k, p, a)
        })
        .collect()
}

/// The FE solve of a hip case with frictionless cartilage contact.
pub fn compute_hip_fe(
    up: &HipMeshPayload,
    r: &HipFeRecipe,
    progress: &super::Progress<'_>,
) -> Result<Product, StageError> {
    let (model, slave, master) = hip_fe_model(&up.mesh, r)?;
    solve_hip_fe(&up.mesh, &model, &slave, &master, r, progress)
}

/// The hip's contact pair settings: augmented Lagrangian to the study's gap
/// tolerance, smoothed normals, the solver's tangent choice (one statement
/// for the solve and the CalculiX deck).
pub fn hip_contact_parameters(r: &HipFeRecipe) -> crate::contact::ContactParameters {
    use crate::contact::{Augmentation, ContactParameters};
    ContactParameters {
        augmentation: Some(Augmentation {
            gap_tolerance: r.hip_fe.gap_tolerance.max(1e-6),
            max_updates: 50,
        }),
        smooth_normals: true,
        convex_tangent: r.settings.descent_fallback,
        ..ContactParameters::default()
    }
}

/// The hip contact solve and its measures on a model already built from
/// `hex` (what [`compute_hip_fe`] does after [`hip_fe_model`]). Public so
/// that a cross-check can change the model — e.g. the cartilage's element
/// formulation — and keep the seating, contact and measures of the runner.
pub fn solve_hip_fe(
    hex: &HexMesh,
    model: &crate::fe::Model,
    slave: &[crate::contact::HexFace],
    master: &[crate::contact::HexFace],
    r: &HipFeRecipe,
    progress: &super::Progress<'_>,
) -> Result<Product, StageError> {
    use crate::contact::{GroundingSpring, NodeToSegment};
    let params = hip_contact_parameters(r);
    let mut pair =
        NodeToSegment::new(model, slave, master, &params).map_err(|e| fail(Stage::Solve, e))?;
    // Femur positioning (one rule for every variant): the femur is seated
    // by the rigid translation that best closes the joint space in the
    // least-squares sense (`NodeToSegment::seat`; ≈ 0 for the SSM, whose
    // surfaces touch at rest; it makes the equal-radius spheres of Model 4
    // concentric). What still overlaps — the sub-element faceting of two
    // touching curved surfaces (≤ h²/4R), and the bumps of Model 1's
    // constant-thickness layers on irregular bone — is removed strain-free
    // per slave node (the "adjust" practice of commercial codes: there
    // the cartilage starts exactly touching, i.e. locally thinner by the
    // overlap). Translation and largest removed overlap are reported.
    let shift = pair.seat(model).map_err(|e| fail(Stage::Solve, e))?;
    // `seat` moves the slave (acetabular) side; reported as the femur's move
    let seat = shift.map(|v| -v);
    let overclosure = pair
        .adjust_initial_overclosure(model)
        .map_err(|e| fail(Stage::Solve, e))?;
    progress(&format!(
        "femur seated by ({:.3}, {:.3}, {:.3}) mm; largest initial overlap removed: {overclosure:.3} mm",
        seat[0], seat[1], seat[2]
    ));
    let spring = GroundingSpring::automatic(model, 0, pair.node_stiffness())
        .map_err(|e| fail(Stage::Solve, e))?;
    let extras: [&dyn crate::fe::Contribution; 2] = [&pair, &spring];
    let report = |it: &crate::fe::IterationReport| {
        progress(&format!(
            "load {:.4}, Newton iteration {}, |R| = {:.2e}, |du| = {:.2e}, E = {:.2e}, eta {:.2} \
             (assembly {:.2} s, {} {:.2} s, solve {:.2} s)",
            it.load_factor,
            it.iteration,
            it.residual_norm,
            it.displacement_norm,
            it.energy_norm,
            it.line_search,
            it.t_assembly,
            if it.factorised {
                format!("{:?} factorisation", it.factor)
            } else {
                "factorisation reused".to_string()
            },
            it.t_numeric,
            it.t_solve
        ))
    };
    let sol = crate::fe::solve_with(model, &r.settings, &extras, Some(&report))
        .map_err(|e| fail(Stage::Solve, e))?;
    progress(&format!(
        "solved: {} Newton iterations, {} factorisations ({} LDLT), {} descent fallbacks, \
         {} residual-merit line searches",
        sol.history.iterations.len(),
        sol.history.numeric_factorizations,
        sol.history.ldlt_fallbacks,
        sol.history.descent_fallbacks,
        sol.history.residual_merit_steps
    ));
    let res = pair
        .results(model, &sol.displacements)
        .map_err(|e| fail(Stage::Solve, e))?;
    let first = res
        .first()
        .ok_or_else(|| fail(Stage::Solve, "no contact result"))?;
    let faces = &hex.face_sets["acetabular_articular"];
    let t = r.hip_fe.threshold;
    let mut nodal = vec![0.0; hex.nodes.len()];
    for n in &first.slave {
        nodal[n.node] = n.pressure;
    }
    let x = crate::contact::current_positions(&hex.nodes, &sol.displacements);
    let face_pressures = face_mean_pressures(hex, faces, &nodal, &x);
    let (mut area, mut load, mut peak, mut ap, mut w) = (0.0, 0.0, 0.0f64, 0.0, 0.0);
    for &(face, pressure, face_area) in &face_pressures {
        peak = peak.max(pressure);
        if pressure > t {
            let (e, f) = faces[face];
            let conn = hex.elements[e];
            let yc: f64 = crate::fe::element::HEX8_FACES[f as usize]
                .iter()
                .map(|&i| hex.nodes[conn[i]][1])
                .sum::<f64>()
                / 4.0;
            area += face_area;
            load += pressure * face_area;
            ap += pressure * face_area * yc;
            w += pressure * face_area;
        }
    }
    let fc = first.total_force;
    let mut m = Metrics::new();
    m.insert("peak_pressure".into(), peak * 1e6);
    m.insert(
        "mean_pressure".into(),
        if area > 0.0 { load / area * 1e6 } else { 0.0 },
    );
    m.insert("contact_area".into(), area * 1e-6);
    m.insert(
        "contact_force".into(),
        (fc[0] * fc[0] + fc[1] * fc[1] + fc[2] * fc[2]).sqrt(),
    );
    m.insert("contact_ap".into(), if w > 0.0 { ap / w / MM } else { 0.0 });
    let f = r.force;
    m.insert(
        "applied_force".into(),
        (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt(),
    );
    m.insert(
        "newton_iterations".into(),
        sol.history.iterations.len() as f64,
    );
    check_force_balance(m["contact_force"], m["applied_force"])?;
    let faces_p: Vec<(usize, f64)> = face_pressures
        .iter()
        .filter(|fp| fp.1 > 0.0)
        .map(|fp| (fp.0, fp.1))
        .collect();
    Ok(Product {
        summary: json!({
            "method": "fe",
            "femur_seating_mm": seat,
            "initial_overclosure_removed_mm": overclosure,
            "newton_iterations": sol.history.iterations.len(),
            "load_steps": sol.history.steps.len(),
            "max_penetration_mm": first.max_penetration,
            "unpaired_slave_nodes": first.slave.iter().filter(|n| n.master_face.is_none()).count(),
            "slave_nodes": first.slave.len(),
            "grounding_spring_residual_n": spring.residual_force(),
            "femur_translation_mm": sol.rigid_bodies.first().map(|b| b.translation),
            "max_volume_error": sol.max_volume_error,
        }),
        metrics: m,
        payload: serde_json::to_vec(&json!({"acetabular_face_pressure_mpa": faces_p, "displacements_mm": sol.displacements}))
            .map_err(|e| fail(Stage::Solve, e))?,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every specimen field the study may set reaches `HipParams` in the
    /// geometry's units (mm, degrees, plain numbers).
    #[test]
    fn specimen_fields_reach_the_hip_parameters() {
        let src = r#"
study t { title = "t" }
material cartilage = neo_hookean { G = 13.6 MPa, incompressible }
material cortical  = elastic { E = 17 GPa, nu = 0.29 }
specimen hip = synthetic_hip {
    seed = 7
    cartilage = cartilage
    bone = cortical
    incongruity = 0.3 mm
    incongruity_variation = 0.8
    femoral_conchoid_amplitude = 0.05 mm
    articular_irregularity = 0.1 mm
    irregularity_max_degree = 16
    dome_incongruity = 0.4 mm
    local_incongruity = 0.1 mm
    contact_polar = 35 deg
}
variant ssm = subject_specific
load walking = walking { magnitude = 2000 N, direction = (0, 0, 1) }
"#;
        let study = crate::study::check_source(src).expect("the study checks");
        let case = &crate::study::expand(&study)[0];
        let p = hip_params(&case.specimen);
        let d = HipParams::default();
        assert_eq!(p.seed, 7);
        assert!((p.incongruity - 0.3).abs() < 1e-12);
        assert!((p.incongruity_variation - 0.8).abs() < 1e-12);
        assert!((p.femoral_conchoid_amplitude - 0.05).abs() < 1e-12);
        assert!((p.articular_irregularity - 0.1).abs() < 1e-12);
        assert!((p.contact_polar_deg - 35.0).abs() < 1e-9);
        assert_eq!(p.sh_max_degree, 16);
        assert!((p.dome_incongruity - 0.4).abs() < 1e-12);
        assert!((p.local_incongruity - 0.1).abs() < 1e-12);
        assert_eq!(p.femoral_thickness, d.femoral_thickness);
        assert_eq!(p.sh_min_degree, d.sh_min_degree);
    }
}
