//! The synthetic hip's FE solve: four deformable (or rigid-bone) parts,
//! the femur driven through a rigid coupling at the joint centre, and
//! frictionless node-to-segment contact of the acetabular on the femoral
//! articular faces. The solve stores its raw contact field (per face and
//! slave node); the measure stage ([`super::measure`]) thresholds it.
//! mm, N, MPa.

use super::HipMeshPayload;
use crate::geometry::variant::Variant;
use crate::measure::contact::ContactFace;
use crate::measure::{Metrics, Stage};
use crate::mesh::HexMesh;
use crate::specimen::{check_force_balance, fail, fe_block, newton_settings};
use crate::stage::{Product, Progress, StageError};
use crate::study::Case;
use crate::study::typed::{self, BoneSupport, MaterialLaw};
use serde::{Deserialize, Serialize};
use serde_json::json;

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

/// Contact settings of the hip FE solve.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HipFeSettings {
    /// Augmented-Lagrangian gap tolerance (mm).
    pub gap_tolerance: f64,
}

/// One acetabular (slave) contact node of a solved hip: its contact
/// pressure (MPa, true) and gap (mm; `None` when it has no master face).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SlaveNode {
    /// Global node index.
    pub node: usize,
    /// Contact pressure, MPa.
    pub pressure: f64,
    /// Signed gap, mm (negative: penetration).
    pub gap: Option<f64>,
}

/// Newton iterations a factorised tangent serves the hip solve as GMRES
/// preconditioner (`SolverSettings::factor_reuse`).
pub const HIP_FACTOR_REUSE: usize = 4;

/// Relative residual tolerance of the hip's increments before λ = 1
/// ([`crate::fe::SolverSettings::intermediate_tolerance`]).
pub const HIP_INTERMEDIATE_TOLERANCE: f64 = 1e-4;

/// Iterations over which a hip increment that is not converging is
/// detected and cut back (`SolverSettings::stall_window`).
pub const HIP_STALL_WINDOW: usize = 5;

/// The FE recipe of a hip case.
pub fn hip_fe_recipe(case: &Case) -> Result<HipFeRecipe, String> {
    let h = super::hip_of(case)?;
    fe_recipe(
        case,
        &h.cartilage,
        &h.bone,
        h.bone_support,
        super::load_force(case)?,
    )
}

/// The hip FE recipe of a case with these materials, bone support and
/// joint force (N): the Newton and contact settings every hip solve uses
/// (the synthetic hip's and the surface hip's). Model 2 makes the bone
/// rigid.
pub fn fe_recipe(
    case: &Case,
    cartilage: &MaterialLaw,
    bone: &MaterialLaw,
    bone_support: BoneSupport,
    force: [f64; 3],
) -> Result<HipFeRecipe, String> {
    let mut bone = bone.clone();
    if let typed::Variant::Hip {
        model: Variant::RigidBone,
        ..
    } = case.inputs.variant
    {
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
    // only the last increment's equilibrium is reported: the ones on the way
    // need not be tight (SSM walking coarse: 20 Newton iterations and 6
    // factorisations instead of 26 and 8, the same answer)
    settings.intermediate_tolerance = Some(HIP_INTERMEDIATE_TOLERANCE);
    Ok(HipFeRecipe {
        hip_fe: HipFeSettings {
            gap_tolerance: case.inputs.solver.gap_tolerance,
        },
        cartilage: cartilage.clone(),
        bone,
        bone_support,
        force,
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
    progress: &Progress<'_>,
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
    progress: &Progress<'_>,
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
    let mut nodal = vec![0.0; hex.nodes.len()];
    for n in &first.slave {
        nodal[n.node] = n.pressure;
    }
    let x = crate::contact::current_positions(&hex.nodes, &sol.displacements);
    let face_pressures = face_mean_pressures(hex, faces, &nodal, &x);
    // the raw contact field the measure stage reads: every acetabular
    // articular face's mean pressure, current area and reference centre y
    let contact_faces: Vec<ContactFace> = face_pressures
        .iter()
        .map(|&(face, pressure, area)| {
            let (e, f) = faces[face];
            let conn = hex.elements[e];
            let y: f64 = crate::fe::element::HEX8_FACES[f as usize]
                .iter()
                .map(|&i| hex.nodes[conn[i]][1])
                .sum::<f64>()
                / 4.0;
            ContactFace { pressure, area, y }
        })
        .collect();
    let fc = first.total_force;
    let mut m = Metrics::new();
    m.insert(
        "contact_force".into(),
        (fc[0] * fc[0] + fc[1] * fc[1] + fc[2] * fc[2]).sqrt(),
    );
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
            "warnings": pair.update_limit_warning(first.max_penetration).into_iter().collect::<Vec<_>>(),
            "unpaired_slave_nodes": first.slave.iter().filter(|n| n.master_face.is_none()).count(),
            "slave_nodes": first.slave.len(),
            "grounding_spring_residual_n": spring.residual_force(),
            "femur_translation_mm": sol.rigid_bodies.first().map(|b| b.translation),
            "max_volume_error": sol.max_volume_error,
        }),
        metrics: m,
        payload: serde_json::to_vec(&json!({
            "acetabular_face_pressure_mpa": faces_p,
            "displacements_mm": sol.displacements,
            "contact_faces": contact_faces,
            "slave_nodes": first.slave.iter().map(|n| SlaveNode {
                node: n.node,
                pressure: n.pressure,
                gap: n.gap.is_finite().then_some(n.gap),
            }).collect::<Vec<_>>(),
        }))
        .map_err(|e| fail(Stage::Solve, e))?,
    })
}
