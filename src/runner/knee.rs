//! The knee FE solve of Day et al. (2024): synthetic tibiofemoral joint
//! ([`crate::geometry::knee`]), hex mesh with holes, grafts and pins
//! ([`crate::mesh::knee`]), frictionless cartilage–cartilage contact under
//! an axial load, and the Tekscan view of the tibial contact pressure
//! ([`crate::measure::sensor`]). Geometry, mesh and solve run in one go
//! ([`compute_knee`]); the geometry and mesh are cheap next to the solve.
//!
//! Geometry and solver work in mm, N, MPa; metrics and the payload's
//! pressure field and sensor map are SI (m, N, Pa).
//!
//! # Boundary conditions (the experiment)
//! The tibia is potted and fixed: its deep bone plane (`tibia_fixed`) is
//! held (or, with rigid bone, the whole tibial bone is a fixed rigid body).
//! The femur is potted on the actuator of a materials-testing machine at a
//! set flexion angle and loaded axially: its deep cut surface
//! (`femur_coupling`) is tied to a rigid body whose rotation is prescribed
//! (the flexion is built into the placed mesh, so the prescribed rotation
//! is zero) and whose translation is free along the load axis `−z` only;
//! the in-plane translations are held, as by the machine's rigid fixtures
//! (a frictionless joint with free in-plane translation would have no
//! unique in-plane equilibrium on the nearly flat lateral plateau). The
//! axial load F is a force on that body; the in-plane force the fixture
//! carries is reported as `fixture_reaction_n` in the summary.
//!
//! # Contact
//! Node-to-segment, two half-weighted passes ([`Passes::TwoHalf`]): femoral
//! contact nodes (cartilage, grafts, pins) against the tibial cartilage
//! faces and tibial nodes against the femoral faces, because both sides
//! are deformable layers of similar mesh density. One pass lets the
//! tibial rim and the lateral compartment's convex surface poke into the
//! femoral layer; the released femoral nodes around them then chatter and
//! Newton stalls (measured: λ ≈ 0.31 of 500 N with one pass). Smoothed
//! master normals and augmented Lagrangian (gap tolerance
//! `gap_tolerance`); the rest overlap of the faceted surfaces is removed
//! strain-free ([`NodeToSegment::adjust_initial_overclosure`]) after the
//! geometric gap closure along the load axis; force control by a relaxing
//! grounding spring on the femoral body; Newton–Krylov (GMRES on the exact
//! Jacobian, the symmetric tangent as preconditioner) keeps Newton
//! quadratic.
//!
//! # Measures
//! * `contact_force`: the load-axis (−z) component of the total contact
//!   force on the femur (both passes) — it balances `applied_force`; the
//!   medial/lateral forces are the −z components of the tibial face forces
//!   per compartment and add up to it. The force of the femur on a tibial
//!   face is the pass-1 force on that face plus the pass-2 forces on its
//!   corner nodes, each node's force split over its tibial faces by
//!   current area.
//! * `contact_area` (medial/lateral): current area of the tibial faces
//!   whose pressure |F_face| / a_face exceeds `threshold`; `mean_pressure`
//!   = force on those faces / their area; `peak_pressure`: largest face
//!   pressure.
//! * Pressure field for the sensor: nodal pressure on the tibial contact
//!   surface, lumped from the face forces (each face's |F| split equally to
//!   its four corners, divided by the node's share of the reference face
//!   areas: Σ p_a A_a = total force), at the reference node positions
//!   projected onto the plateau plane `z = 0` (the film is fixed to the
//!   plateau).
//! * Sensor: a Tekscan 4000-like grid (1.27 mm pitch) centred on the
//!   plateau and covering both compartments with one sensel of margin
//!   (one grid instead of the film's two pads), threshold 0.1 MPa (the
//!   FE contact threshold; readings at or below it are 0), no noise or
//!   saturation. Medial = sensels whose centre has `x` below the midline
//!   between the compartments.

use super::{Product, StageError};
use crate::contact::{
    Augmentation, ContactParameters, GroundingSpring, NodeToSegment, Passes, Side,
};
use crate::fe::{
    Contribution, ElementBlock, Formulation, IterationReport, Material, Model, RigidBody,
    RotationBc, SolverSettings,
};
use crate::geometry::knee::{Condyle, Hole, KneeParams, PinMaterial, synthesize_knee};
use crate::measure::Metrics;
use crate::measure::sensor::{self, Mask, PressureField, SensorSpec, TEKSCAN_4000_PITCH};
use crate::mesh::knee::{KneeMesh, KneeMeshParams, mesh_knee};
use serde::{Deserialize, Serialize};
use serde_json::json;
use std::collections::BTreeMap;

/// Cartilage of Day et al. (2024): compressible neo-Hookean (MPa).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct KneeCartilage {
    /// Bulk modulus K, MPa (Day 2024: 16.67).
    pub bulk_modulus: f64,
    /// Shear modulus G, MPa (Day 2024: 1.37).
    pub shear_modulus: f64,
}

/// Bone model of the knee.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum KneeBone {
    /// Rigid bones: femoral bone (and grafts, rigid pins) on the loaded
    /// femoral body, tibial bone on a fixed body.
    Rigid,
    /// St Venant–Kirchhoff bone with E = `k`·BV/TV per element (the mesh's
    /// BV/TV field; grafts their own BV/TV).
    BvtvScaled {
        /// Modulus per unit BV/TV, MPa (Day 2024: 100.5).
        k: f64,
        /// Poisson's ratio (assumption: 0.3).
        nu: f64,
    },
}

/// Contact settings of the knee solve.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct KneeContact {
    /// Augmented-Lagrangian gap tolerance, mm.
    pub gap_tolerance: f64,
    /// Contact threshold for the FE area and mean pressure, MPa.
    pub threshold: f64,
}

/// Everything the knee solve needs (mm, N, MPa, deg).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct KneeRecipe {
    /// Synthetic knee parameters.
    pub knee: KneeParams,
    /// Holes with their fills (empty: intact).
    pub holes: Vec<Hole>,
    /// Flexion angle of the femur, deg.
    pub flexion_deg: f64,
    /// Axial load on the femur along −z, N.
    pub force: f64,
    /// Cartilage law.
    pub cartilage: KneeCartilage,
    /// Bone law.
    pub bone: KneeBone,
    /// Mesh resolution.
    pub mesh: KneeMeshParams,
    /// Contact settings.
    pub contact: KneeContact,
    /// Newton settings.
    pub settings: SolverSettings,
    /// Sensor (SI: m, Pa, in the plateau plane); `None`: the default grid
    /// of [`default_sensor`].
    pub sensor: Option<SensorSpec>,
}

/// Newton settings of the knee: Newton–Krylov with 10 GMRES iterations
/// (without them Newton converges linearly: 249 iterations instead of 51
/// for the rigid-bone intact case), a first load step of 1/16 (from point
/// contact; 1/4 fails and is cut back twice), up to 40 iterations per step,
/// relative tolerances 1e-6 on residual and displacement and 1e-12 on
/// energy (the force balance is then ~1e-6 of the load).
pub fn knee_solver_settings() -> SolverSettings {
    SolverSettings {
        krylov_iterations: 10,
        initial_step: 0.0625,
        max_iterations: 40,
        residual_tol: 1e-6,
        displacement_tol: 1e-6,
        energy_tol: 1e-12,
        ..SolverSettings::default()
    }
}

impl Default for KneeRecipe {
    /// The intact default knee at 0° under 500 N, Day et al. (2024)
    /// materials, coarse mesh (the density verified so far), gap
    /// tolerance 2e-3 mm (on the intact 0° case 1e-3 gives the same FE and
    /// film areas and peak to the printed 0.1 mm² and 0.01 MPa, with 19
    /// augmentations instead of 7), threshold 0.1 MPa, the default sensor.
    fn default() -> Self {
        Self {
            knee: KneeParams::default(),
            holes: Vec::new(),
            flexion_deg: 0.0,
            force: 500.0,
            cartilage: KneeCartilage {
                bulk_modulus: 16.67,
                shear_modulus: 1.37,
            },
            bone: KneeBone::BvtvScaled { k: 100.5, nu: 0.3 },
            mesh: KneeMeshParams::coarse(),
            contact: KneeContact {
                gap_tolerance: 2e-3,
                threshold: 0.1,
            },
            settings: knee_solver_settings(),
            sensor: None,
        }
    }
}

/// Detection threshold of the default sensor, Pa (0.1 MPa).
pub const DEFAULT_SENSOR_THRESHOLD: f64 = 0.1e6;

/// The default Tekscan 4000-like sensor of a knee (module docs): 1.27 mm
/// pitch, centred on the bounding box of the two tibial compartments,
/// covering it with one sensel of margin on every side, threshold 0.1 MPa.
pub fn default_sensor(p: &KneeParams) -> SensorSpec {
    let (m, l) = (&p.medial_plateau, &p.lateral_plateau);
    let x0 = (m.centre_x - m.semi_ml).min(l.centre_x - l.semi_ml);
    let x1 = (m.centre_x + m.semi_ml).max(l.centre_x + l.semi_ml);
    let y0 = (m.centre_y - m.semi_ap).min(l.centre_y - l.semi_ap);
    let y1 = (m.centre_y + m.semi_ap).max(l.centre_y + l.semi_ap);
    let pitch = TEKSCAN_4000_PITCH;
    let n = |len_mm: f64| ((len_mm * 1e-3 / pitch).ceil().max(1.0) as usize) + 2;
    let mut s = SensorSpec::centred(
        n(y1 - y0),
        n(x1 - x0),
        pitch,
        [0.5 * (x0 + x1) * 1e-3, 0.5 * (y0 + y1) * 1e-3],
        0.0,
    );
    s.threshold = DEFAULT_SENSOR_THRESHOLD;
    s
}

/// `x` (m) of the line between the medial and lateral compartments.
fn midline(p: &KneeParams) -> f64 {
    let (m, l) = (&p.medial_plateau, &p.lateral_plateau);
    0.5 * ((m.centre_x + m.semi_ml) + (l.centre_x - l.semi_ml)) * 1e-3
}

fn err(e: impl std::fmt::Display) -> StageError {
    StageError {
        stage: crate::measure::Stage::Solve.name().to_string(),
        message: e.to_string(),
    }
}

fn check(recipe: &KneeRecipe) -> Result<(), StageError> {
    let pos = |v: f64| v.is_finite() && v > 0.0;
    if !pos(recipe.force) {
        return Err(err(format!(
            "knee load must be finite and > 0 N, got {}",
            recipe.force
        )));
    }
    let c = recipe.cartilage;
    if !(pos(c.bulk_modulus) && pos(c.shear_modulus)) {
        return Err(err("cartilage moduli must be finite and > 0"));
    }
    if let KneeBone::BvtvScaled { k, nu } = recipe.bone
        && !(pos(k) && nu.is_finite() && (-1.0..0.5).contains(&nu))
    {
        return Err(err(
            "bone: k must be finite and > 0, Poisson's ratio in (−1, 0.5)",
        ));
    }
    if !(pos(recipe.contact.gap_tolerance)
        && recipe.contact.threshold.is_finite()
        && recipe.contact.threshold >= 0.0)
    {
        return Err(err(
            "contact: gap tolerance must be > 0, threshold finite and ≥ 0",
        ));
    }
    Ok(())
}

/// The FE model of a meshed knee: blocks per part, bodies, the contact
/// face lists (slave femoral, master tibial) as `(block, element, face)`.
pub fn knee_model(
    km: &KneeMesh,
    recipe: &KneeRecipe,
) -> Result<
    (
        Model,
        Vec<crate::contact::HexFace>,
        Vec<crate::contact::HexFace>,
    ),
    StageError,
> {
    let hex = &km.mesh;
    let rigid_bone = recipe.bone == KneeBone::Rigid;
    let mut model = Model {
        nodes: hex.nodes.clone(),
        ..Model::default()
    };
    let mut femur = RigidBody::new("femur", km.placement.translation);
    femur.rotation = RotationBc::Prescribed([0.0; 3]);
    femur.translation = [Some(0.0), Some(0.0), None];
    femur.force = [0.0, 0.0, -recipe.force];
    let set = |name: &str| {
        hex.node_sets
            .get(name)
            .cloned()
            .ok_or_else(|| err(format!("knee mesh has no node set `{name}`")))
    };
    if !rigid_bone {
        femur.tied_nodes = set("femur_coupling")?;
    }
    model.rigid_bodies.push(femur);
    let tibia_body = if rigid_bone {
        let mut tibia = RigidBody::new("tibia", [0.0; 3]);
        tibia.rotation = RotationBc::Prescribed([0.0; 3]);
        tibia.translation = [Some(0.0); 3];
        model.rigid_bodies.push(tibia);
        1
    } else {
        0
    };
    let rigid_pin = hex.parts.iter().any(|p| p.name == "pin" && p.rigid);
    // a rigid pin in deformable bone is a free body of its own
    let pin_body = if rigid_pin && !rigid_bone {
        model.rigid_bodies.push(RigidBody::new("pin", [0.0; 3]));
        model.rigid_bodies.len() - 1
    } else {
        0
    };
    let cartilage = Material::NeoHookean {
        bulk_modulus: recipe.cartilage.bulk_modulus,
        shear_modulus: recipe.cartilage.shear_modulus,
    };
    let steel = PinMaterial::Steel.elastic().unwrap_or((200_000.0, 0.3));
    // element → (block, local index)
    let mut local = vec![(usize::MAX, 0usize); hex.elements.len()];
    for (pi, part) in hex.parts.iter().enumerate() {
        let ids: Vec<usize> = (0..hex.elements.len())
            .filter(|&e| hex.element_part[e] == pi)
            .collect();
        if ids.is_empty() {
            continue;
        }
        let bone_law = |body: usize| match recipe.bone {
            KneeBone::Rigid => (Material::Rigid { body }, None),
            KneeBone::BvtvScaled { k, nu } => (
                Material::StVenantKirchhoff {
                    youngs_modulus: k,
                    poisson_ratio: nu,
                },
                Some(km.part_bvtv(&part.name)),
            ),
        };
        let (material, modulus_scale) = match part.name.as_str() {
            "femur_cartilage" | "tibia_cartilage" | "graft_cartilage" => (cartilage.clone(), None),
            "femur_bone" | "graft_bone" => bone_law(0),
            "tibia_bone" => bone_law(tibia_body),
            "pin" if part.rigid => (Material::Rigid { body: pin_body }, None),
            "pin" => (
                Material::StVenantKirchhoff {
                    youngs_modulus: steel.0,
                    poisson_ratio: steel.1,
                },
                None,
            ),
            other => return Err(err(format!("unexpected knee part `{other}`"))),
        };
        let b = model.blocks.len();
        for (k, &e) in ids.iter().enumerate() {
            local[e] = (b, k);
        }
        model.blocks.push(ElementBlock {
            name: part.name.clone(),
            elements: ids.iter().map(|&e| hex.elements[e]).collect(),
            material,
            formulation: Formulation::Displacement,
            modulus_scale,
        });
    }
    if !rigid_bone {
        for n in set("tibia_fixed")? {
            model.fix_node(n);
        }
    }
    let faces = |name: &str| -> Result<Vec<crate::contact::HexFace>, StageError> {
        Ok(hex
            .face_sets
            .get(name)
            .ok_or_else(|| err(format!("knee mesh has no face set `{name}`")))?
            .iter()
            .map(|&(e, f)| (local[e].0, local[e].1, f as usize))
            .collect())
    };
    let slave = faces("femur_contact")?;
    let master = faces("tibia_contact")?;
    Ok((model, slave, master))
}

/// Geometry, mesh, FE solve and sensor view of one knee case (module docs).
pub fn compute_knee(
    recipe: &KneeRecipe,
    progress: &super::Progress<'_>,
) -> Result<Product, StageError> {
    check(recipe)?;
    let g = synthesize_knee(&recipe.knee).map_err(err)?;
    let km = mesh_knee(&g, &recipe.holes, recipe.flexion_deg, &recipe.mesh).map_err(err)?;
    let hex = &km.mesh;
    let (model, slave, master) = knee_model(&km, recipe)?;
    progress(&format!(
        "knee mesh: {} nodes, {} elements, {} femoral / {} tibial contact faces",
        hex.nodes.len(),
        hex.elements.len(),
        slave.len(),
        master.len()
    ));
    let params = ContactParameters {
        augmentation: Some(Augmentation {
            gap_tolerance: recipe.contact.gap_tolerance,
            max_updates: 50,
        }),
        smooth_normals: true,
        passes: Passes::TwoHalf,
        ..ContactParameters::default()
    };
    let mut pair = NodeToSegment::new(&model, &slave, &master, &params).map_err(err)?;
    // The femur is placed `placement_gap` above the plateau: close that gap
    // by a stress-free rigid shift along the load axis, then remove the
    // sub-element faceting overlaps of the two curved surfaces.
    let closure = pair
        .close_gap_along(&model, Side::Slave, [0.0, 0.0, -1.0])
        .map_err(err)?;
    let overclosure = pair.adjust_initial_overclosure(&model).map_err(err)?;
    progress(&format!(
        "gap closure {closure:.4} mm, largest rest overlap removed {overclosure:.4} mm, penalty {:.3e} MPa/mm",
        pair.penalty()
    ));
    let spring = GroundingSpring::automatic(&model, 0, pair.node_stiffness()).map_err(err)?;
    let extras: [&dyn Contribution; 2] = [&pair, &spring];
    let report = |it: &IterationReport| {
        progress(&format!(
            "load {:.4}, Newton iteration {}, |R| = {:.2e}, |du| = {:.2e}, eta {:.2} \
             (assembly {:.2} s, symbolic {:.2} s, numeric {:.2} s {:?}, solve {:.2} s)",
            it.load_factor,
            it.iteration,
            it.residual_norm,
            it.displacement_norm,
            it.line_search,
            it.t_assembly,
            it.t_symbolic,
            it.t_numeric,
            it.factor,
            it.t_solve
        ))
    };
    let sol =
        crate::fe::solve_with(&model, &recipe.settings, &extras, Some(&report)).map_err(err)?;
    let res = pair.results(&model, &sol.displacements).map_err(err)?;
    let first = res.first().ok_or_else(|| err("no contact result"))?;
    let tib = hex
        .face_sets
        .get("tibia_contact")
        .ok_or_else(|| err("knee mesh has no face set `tibia_contact`"))?;

    // Force of the femur on each tibial contact face: pass 1 (femoral
    // nodes on tibial faces) gives it per face; pass 2 (tibial nodes on
    // femoral faces, if two passes) per tibial node, split over the node's
    // tibial faces in proportion to their current quarter areas.
    let current =
        |n: usize| -> [f64; 3] { [0, 1, 2].map(|k| hex.nodes[n][k] + sol.displacements[n][k]) };
    let corners_of =
        |e: usize, f: u8| crate::mesh::HEX_FACES[f as usize].map(|i| hex.elements[e][i]);
    let face_area = |c: [usize; 4]| quad_area(c.map(current));
    let areas: Vec<f64> = tib
        .iter()
        .map(|&(e, f)| face_area(corners_of(e, f)))
        .collect();
    let mut face_vec = vec![[0.0f64; 3]; tib.len()];
    for mf in &first.master {
        let v = face_vec
            .get_mut(mf.face)
            .ok_or_else(|| err("contact face out of range"))?;
        for (vk, fk) in v.iter_mut().zip(mf.force) {
            *vk += fk;
        }
    }
    if let Some(second) = res.get(1) {
        let mut node_faces: BTreeMap<usize, Vec<usize>> = BTreeMap::new();
        for (fi, &(e, f)) in tib.iter().enumerate() {
            for n in corners_of(e, f) {
                node_faces.entry(n).or_default().push(fi);
            }
        }
        for sn in &second.slave {
            if sn.force == [0.0; 3] {
                continue;
            }
            let faces = node_faces
                .get(&sn.node)
                .ok_or_else(|| err("tibial contact node without a tibial face"))?;
            let share: f64 = faces.iter().map(|&fi| areas[fi]).sum();
            for &fi in faces {
                let w = if share > 0.0 {
                    areas[fi] / share
                } else {
                    1.0 / faces.len() as f64
                };
                for (vk, fk) in face_vec[fi].iter_mut().zip(sn.force) {
                    *vk += w * fk;
                }
            }
        }
    }

    // FE measures on the tibial faces
    let t = recipe.contact.threshold;
    let (mut area, mut load, mut peak) = ([0.0f64; 2], [0.0f64; 2], 0.0f64);
    let mut fz = [0.0f64; 2];
    let mut face_force = vec![0.0f64; tib.len()];
    for (fi, &(e, _)) in tib.iter().enumerate() {
        let v = face_vec[fi];
        if v == [0.0; 3] {
            continue;
        }
        let k = match km.element_condyle[e] {
            Condyle::Medial => 0,
            Condyle::Lateral => 1,
        };
        // the face force is what the femur exerts on the tibia (downwards)
        fz[k] -= v[2];
        face_force[fi] = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        let pressure = if areas[fi] > 0.0 {
            face_force[fi] / areas[fi]
        } else {
            0.0
        };
        peak = peak.max(pressure);
        if pressure > t {
            area[k] += areas[fi];
            load[k] += face_force[fi];
        }
    }
    // total contact force on the femur (pass 1 acts on femoral nodes,
    // pass 2 on tibial nodes: the femur feels its reaction)
    let mut total = first.total_force;
    if let Some(second) = res.get(1) {
        for (tk, sk) in total.iter_mut().zip(second.total_force) {
            *tk -= sk;
        }
    }
    let max_penetration = res.iter().map(|r| r.max_penetration).fold(0.0, f64::max);
    let max_nodal_pressure = res.iter().map(|r| r.max_pressure).fold(0.0, f64::max);
    let contact_force = total[2];
    super::stages::check_force_balance(contact_force, recipe.force)?;
    let a = area[0] + area[1];
    let mut m = Metrics::new();
    m.insert("contact_area".into(), a * 1e-6);
    m.insert("contact_area_medial".into(), area[0] * 1e-6);
    m.insert("contact_area_lateral".into(), area[1] * 1e-6);
    m.insert("contact_force".into(), contact_force);
    m.insert("contact_force_medial".into(), fz[0]);
    m.insert("contact_force_lateral".into(), fz[1]);
    m.insert("applied_force".into(), recipe.force);
    m.insert("peak_pressure".into(), peak * 1e6);
    m.insert(
        "mean_pressure".into(),
        if a > 0.0 {
            (load[0] + load[1]) / a * 1e6
        } else {
            0.0
        },
    );
    m.insert(
        "newton_iterations".into(),
        sol.history.iterations.len() as f64,
    );

    // nodal pressure field on the tibial surface, SI, projected onto z = 0
    let mut vertex: BTreeMap<usize, usize> = BTreeMap::new();
    let mut vertices = Vec::new();
    let mut quads = Vec::with_capacity(tib.len());
    let mut num = Vec::new();
    let mut den = Vec::new();
    for (fi, &(e, f)) in tib.iter().enumerate() {
        let conn = hex.elements[e];
        let corners = crate::mesh::HEX_FACES[f as usize].map(|i| conn[i]);
        let face_area = quad_area(corners.map(|n| hex.nodes[n]));
        let mut q = [0usize; 4];
        for (j, &n) in corners.iter().enumerate() {
            let v = *vertex.entry(n).or_insert_with(|| {
                vertices.push([hex.nodes[n][0] * 1e-3, hex.nodes[n][1] * 1e-3]);
                num.push(0.0);
                den.push(0.0);
                vertices.len() - 1
            });
            num[v] += 0.25 * face_force[fi];
            den[v] += 0.25 * face_area;
            q[j] = v;
        }
        quads.push(q);
    }
    let values: Vec<f64> = num
        .iter()
        .zip(&den)
        .map(|(f, a)| if *a > 0.0 { f / a * 1e6 } else { 0.0 })
        .collect();
    let field = PressureField::from_quads(vertices, values, &quads).map_err(err)?;

    // sensor view
    let spec = recipe
        .sensor
        .clone()
        .unwrap_or_else(|| default_sensor(&recipe.knee));
    let map = sensor::sense(&spec, &field).map_err(err)?;
    let xm = midline(&recipe.knee);
    let medial = Mask::HalfPlane {
        point: [xm, 0.0],
        normal: [-1.0, 0.0],
    };
    let lateral = Mask::HalfPlane {
        point: [xm, 0.0],
        normal: [1.0, 0.0],
    };
    let all = map.measures();
    let (mm, ml) = (map.measures_in(&medial), map.measures_in(&lateral));
    m.insert("sensor_contact_area".into(), all.contact_area);
    m.insert("sensor_contact_area_medial".into(), mm.contact_area);
    m.insert("sensor_contact_area_lateral".into(), ml.contact_area);
    m.insert("sensor_force".into(), all.force);
    m.insert("sensor_force_medial".into(), mm.force);
    m.insert("sensor_force_lateral".into(), ml.force);
    m.insert("sensor_peak_pressure".into(), all.peak);
    m.insert("sensor_mean_pressure".into(), all.mean_pressure);

    let summary = json!({
        "method": "fe",
        "model": "knee",
        "flexion_deg": recipe.flexion_deg,
        "holes": recipe.holes.len(),
        "nodes": hex.nodes.len(),
        "elements": hex.elements.len(),
        "gap_closure_mm": closure,
        "initial_overclosure_removed_mm": overclosure,
        "penalty_mpa_per_mm": pair.penalty(),
        "newton_iterations": sol.history.iterations.len(),
        "load_steps": sol.history.steps.len(),
        "augmentations_at_end": pair.final_updates(),
        "max_penetration_mm": max_penetration,
        "max_nodal_pressure_mpa": max_nodal_pressure,
        "contact_passes": res.len(),
        "grounding_spring_residual_n": spring.residual_force(),
        "fixture_reaction_n": [-total[0], -total[1]],
        "femur_translation_mm": sol.rigid_bodies.first().map(|b| b.translation),
        "sensor_active_sensels": all.active,
        "sensor_partial_sensels": all.partial,
        "sensor_rows": map.rows,
        "sensor_cols": map.cols,
    });
    let hole_centres: Vec<[f64; 2]> = km
        .holes
        .iter()
        .map(|h| [h.centre[0] * 1e-3, h.centre[1] * 1e-3])
        .collect();
    let payload = serde_json::to_vec(&json!({
        "tibial_pressure_field": field,
        "sensor_spec": spec,
        "sensor_map": map,
        "hole_centres": hole_centres,
    }))
    .map_err(err)?;
    Ok(Product {
        summary,
        metrics: m,
        payload,
    })
}

/// What [`compute_knee`] stores as payload (SI).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct KneePayload {
    /// Nodal tibial contact pressure (Pa) on the reference tibial contact
    /// surface projected onto the plateau plane (m).
    pub tibial_pressure_field: PressureField,
    /// The sensor that was applied.
    pub sensor_spec: SensorSpec,
    /// Its reading.
    pub sensor_map: sensor::SensorMap,
    /// Plateau-plane position (m) of each hole's drilling point, projected
    /// along the load axis (the hole axis at the case's flexion).
    #[serde(default)]
    pub hole_centres: Vec<[f64; 2]>,
}

impl KneePayload {
    /// Decode a knee solve payload.
    pub fn decode(payload: &[u8]) -> Result<Self, StageError> {
        serde_json::from_slice(payload).map_err(|e| err(format!("knee payload: {e}")))
    }
}

/// Area of a (possibly warped) quad: half the norm of the cross product of
/// its diagonals.
fn quad_area(x: [[f64; 3]; 4]) -> f64 {
    let d1 = [0, 1, 2].map(|k| x[2][k] - x[0][k]);
    let d2 = [0, 1, 2].map(|k| x[3][k] - x[1][k]);
    let c = [
        d1[1] * d2[2] - d1[2] * d2[1],
        d1[2] * d2[0] - d1[0] * d2[2],
        d1[0] * d2[1] - d1[1] * d2[0],
    ];
    0.5 * (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt()
}

// ---------------------------------------------------------------- study cases

const MM: f64 = 1e3;

/// The knee recipe of a study case (`synthetic_knee` specimen, `intact` /
/// `defect` / `graft` / `pin` variant, `axial` load), or why it cannot be
/// solved. Study values are SI; the recipe is in mm, MPa, deg. A hole's
/// site flexion defaults to the load's flexion (drilled where it is
/// loaded along its axis); a graft or pin without `recess` sits on the
/// hole bottom (recess = depth − length, so "drilled 11.1 mm, 10 mm
/// graft" is 1.1 mm below flush). Solver: the study's `tolerance` on residual and
/// displacement (its square on energy), `max_iterations`, `load_steps`,
/// Newton–Krylov with 10 GMRES iterations.
pub fn knee_recipe(case: &crate::study::Case) -> Result<KneeRecipe, String> {
    use super::stages::{MaterialLaw, case_material, newton_settings};
    use crate::geometry::knee::{Fill, HoleSite};
    let s = &case.specimen;
    let mut knee = KneeParams::default();
    if let Some(v) = s.number("seed") {
        knee.seed = v as u64;
    }
    if let Some(v) = s.number("placement_gap") {
        knee.placement_gap = v * MM;
    }
    let cartilage = match case_material(case, "cartilage")? {
        MaterialLaw::NeoHookean { g, k } => KneeCartilage {
            bulk_modulus: k,
            shear_modulus: g,
        },
        other => {
            return Err(format!(
                "knee cartilage must be a compressible neo_hookean (G with K or nu), got {other:?}"
            ));
        }
    };
    let bone = if s.flag("rigid_bone") {
        KneeBone::Rigid
    } else {
        KneeBone::BvtvScaled {
            k: s.number("bone_k").unwrap_or(100.5e6) * 1e-6,
            nu: s.number("bone_nu").unwrap_or(0.3),
        }
    };
    let l = &case.load;
    if l.kind != "axial" {
        return Err(format!("knee load `{}` must be `axial`", l.name));
    }
    let force = l
        .number("force")
        .ok_or_else(|| format!("load `{}` has no force", l.name))?;
    let flexion_deg = l.number("flexion").unwrap_or(0.0).to_degrees();
    let v = &case.variant;
    let mm = |k: &str, d: f64| v.number(k).unwrap_or(d) * MM;
    let site = || HoleSite {
        condyle: if v.text("condyle") == Some("lateral") {
            Condyle::Lateral
        } else {
            Condyle::Medial
        },
        flexion_deg: v
            .number("site_flexion")
            .map_or(flexion_deg, f64::to_degrees),
        offset: mm("offset", 0.0),
    };
    // a fill sits on the hole bottom unless a recess is given
    let seated_recess = || {
        v.number("recess").map_or_else(
            || (mm("depth", 10e-3) - mm("length", 10e-3)).max(0.0),
            |r| r * MM,
        )
    };
    let fill = match v.kind.as_str() {
        "intact" => None,
        "defect" => Some(Fill::Empty),
        "graft" => Some(Fill::Graft {
            length: mm("length", 10e-3),
            recess: seated_recess(),
            bvtv: v.number("bvtv").unwrap_or(0.646),
        }),
        "pin" => Some(Fill::Pin {
            material: if v.text("material") == Some("rigid") {
                PinMaterial::Rigid
            } else {
                PinMaterial::Steel
            },
            length: mm("length", 10e-3),
            recess: seated_recess(),
        }),
        other => return Err(format!("variant kind `{other}` does not apply to a knee")),
    };
    let holes = fill
        .map(|fill| Hole {
            site: site(),
            diameter: mm("diameter", 6.35e-3),
            depth: mm("depth", 10e-3),
            fill,
        })
        .into_iter()
        .collect();
    let mut mesh = KneeMeshParams::coarse();
    if let Some(h) = case.mesh.number("element_size") {
        mesh.element_size = h * MM;
    }
    if let Some(n) = case.mesh.number("cartilage_layers") {
        mesh.cartilage_layers = n as usize;
    }
    let mut settings = newton_settings(case);
    settings.krylov_iterations = 10;
    settings.displacement_tol = settings.residual_tol;
    settings.energy_tol = settings.residual_tol * settings.residual_tol;
    let recipe = KneeRecipe {
        knee,
        holes,
        flexion_deg,
        force,
        cartilage,
        bone,
        mesh,
        contact: KneeContact {
            gap_tolerance: case.solver.number("gap_tolerance").unwrap_or(1e-6) * MM,
            threshold: case.solver.number("pressure_threshold").unwrap_or(0.1e6) * 1e-6,
        },
        settings,
        sensor: None,
    };
    check(&recipe).map_err(|e| e.message)?;
    Ok(recipe)
}

// ------------------------------------------------------ cross-case comparison

/// Radius of the disc around a hole in which [`compare_knee_cases`]
/// compares a case's film with the intact one's, in hole diameters.
pub const HOLE_DISC_DIAMETERS: f64 = 1.0;

/// A sensel counts as part of a defect's low-pressure spot when it reads
/// below this fraction of the intact reading there.
pub const SPOT_FRACTION: f64 = 0.5;

/// The solve payload (film, pressure field) of a knee case, FE or DEA,
/// from the run's `products`; `None` when the case has no solved knee
/// result.
pub fn knee_payload(c: &super::CaseResult, products: &super::Products) -> Option<KneePayload> {
    use crate::measure::Stage;
    let st = c
        .stages
        .iter()
        .find(|s| s.stage == Stage::Solve && s.status.ok())?;
    if st.params.get("knee").is_none() && st.params.get("knee_dea").is_none() {
        return None;
    }
    KneePayload::decode(products.get(st.key.as_ref()?)?).ok()
}

/// Cross-case metrics of knee cases, from their solve payloads (the run's products):
/// each case with a hole or fill is compared with the `intact` case of the
/// same specimen, load and sweep point (the paper's comparisons):
/// * `sensor_ccc_vs_intact` — Lin's concordance correlation coefficient
///   of the two film maps, all sensels (Day et al.: a repair "restores"
///   the map when CCC ≥ 0.95);
/// * `hole_force_change` — relative change of the film force inside a
///   disc of one hole diameter radius around the (first) hole's
///   projection, (F − F_intact) / F_intact;
/// * `defect_spot_sensels` — equivalent diameter, in sensels, of the spot
///   inside that disc where the film reads below half the intact reading
///   (√(4N/π) for N such sensels; a 6.35 mm hole on a 1.27 mm film is
///   ≈ 5 across).
///
/// Cases without a hole, without an intact partner, or whose solve
/// failed get no entries.
pub fn compare_knee_cases(
    cases: &[super::CaseResult],
    products: &super::Products,
) -> Vec<crate::measure::Metrics> {
    let payload = |c: &super::CaseResult| knee_payload(c, products);
    let group = |c: &super::CaseResult| {
        (
            c.case.specimen.name.clone(),
            c.case.load.name.clone(),
            c.case.sweep_label(),
        )
    };
    let mut intact: BTreeMap<(String, String, String), KneePayload> = BTreeMap::new();
    for c in cases {
        if c.case.variant.kind == "intact"
            && let Some(p) = payload(c)
        {
            intact.entry(group(c)).or_insert(p);
        }
    }
    cases
        .iter()
        .map(|c| {
            let mut m = crate::measure::Metrics::new();
            if c.case.variant.kind == "intact" {
                return m;
            }
            let (Some(reference), Some(p)) = (intact.get(&group(c)), payload(c)) else {
                return m;
            };
            let diameter = c.case.variant.number("diameter").unwrap_or(6.35e-3);
            if let Some(d) = compare_maps(&p, reference, diameter) {
                m.extend(d);
            }
            m
        })
        .collect()
}

/// The metrics of [`compare_knee_cases`] for one case's payload `p`
/// against the intact `reference`, hole diameter in m; `None` when the
/// two films differ in layout.
fn compare_maps(
    p: &KneePayload,
    reference: &KneePayload,
    diameter: f64,
) -> Option<crate::measure::Metrics> {
    let (a, b) = (&p.sensor_map, &reference.sensor_map);
    if a.rows != b.rows || a.cols != b.cols || a.pitch != b.pitch || a.origin != b.origin {
        return None;
    }
    let mut m = crate::measure::Metrics::new();
    m.insert(
        "sensor_ccc_vs_intact".into(),
        sensor::ccc(&a.values, &b.values),
    );
    let Some(&centre) = p.hole_centres.first() else {
        return Some(m);
    };
    let radius = HOLE_DISC_DIAMETERS * diameter;
    let (mut f, mut f0, mut spot) = (0.0f64, 0.0f64, 0usize);
    for r in 0..a.rows {
        for col in 0..a.cols {
            let x = a.sensel_centre(r, col);
            if (x[0] - centre[0]).hypot(x[1] - centre[1]) > radius {
                continue;
            }
            let (v, v0) = (a.values[r * a.cols + col], b.values[r * b.cols + col]);
            f += v;
            f0 += v0;
            if v0 > 0.0 && v < SPOT_FRACTION * v0 {
                spot += 1;
            }
        }
    }
    // equal pitch: the force ratio is the ratio of the reading sums
    if f0 > 0.0 {
        m.insert("hole_force_change".into(), (f - f0) / f0);
    }
    m.insert(
        "defect_spot_sensels".into(),
        (4.0 * spot as f64 / std::f64::consts::PI).sqrt(),
    );
    Some(m)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn payload(values: impl Fn([f64; 2]) -> f64, holes: Vec<[f64; 2]>) -> KneePayload {
        let spec = SensorSpec::centred(24, 24, TEKSCAN_4000_PITCH, [0.0, 0.0], 0.0);
        let mut map = sensor::sense(
            &spec,
            &PressureField::from_quads(
                vec![[-0.1, -0.1], [0.1, -0.1], [0.1, 0.1], [-0.1, 0.1]],
                vec![0.0; 4],
                &[[0, 1, 2, 3]],
            )
            .unwrap(),
        )
        .unwrap();
        for r in 0..map.rows {
            for c in 0..map.cols {
                map.values[r * map.cols + c] = values(map.sensel_centre(r, c));
            }
        }
        KneePayload {
            tibial_pressure_field: PressureField::from_quads(
                vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]],
                vec![0.0; 4],
                &[[0, 1, 2, 3]],
            )
            .unwrap(),
            sensor_spec: spec,
            sensor_map: map,
            hole_centres: holes,
        }
    }

    /// An empty 6.35 mm hole in a uniform 1 MPa film is a spot of
    /// ≈ π (6.35/2)² / 1.27² ≈ 19.6 sensels: ≈ 5 across; the film force
    /// within one diameter of the hole (≈ 78.5 sensels) drops by ≈ 25 %.
    #[test]
    fn a_hole_in_a_uniform_film_is_about_five_sensels_across() {
        let intact = payload(|_| 1e6, Vec::new());
        let r = 6.35e-3 / 2.0;
        let defect = payload(
            |x| if x[0].hypot(x[1]) < r { 0.0 } else { 1e6 },
            vec![[0.0, 0.0]],
        );
        let m = compare_maps(&defect, &intact, 6.35e-3).unwrap();
        // independent lattice count of the sensel centres in the spot and
        // in the comparison disc
        let map = &intact.sensor_map;
        let (mut spot, mut disc) = (0usize, 0usize);
        for row in 0..map.rows {
            for col in 0..map.cols {
                let x = map.sensel_centre(row, col);
                spot += usize::from(x[0].hypot(x[1]) < r);
                disc += usize::from(x[0].hypot(x[1]) <= 2.0 * r);
            }
        }
        let d = m["defect_spot_sensels"];
        assert_eq!(d, (4.0 * spot as f64 / std::f64::consts::PI).sqrt());
        assert!((4.5..5.5).contains(&d), "{d}");
        let change = m["hole_force_change"];
        assert!(
            (change + spot as f64 / disc as f64).abs() < 1e-12,
            "{change}"
        );
        assert!(m["sensor_ccc_vs_intact"] < 0.95);
        // identical maps: CCC 1 (uniform maps have zero variance: CCC is
        // defined as 1 for equal maps), no spot, no change
        let same = compare_maps(&intact, &intact, 6.35e-3).unwrap();
        assert!(!same.contains_key("defect_spot_sensels"));
        assert_eq!(same["sensor_ccc_vs_intact"], 1.0);
        // a film of another layout is not compared
        let mut other = intact.clone();
        other.sensor_map.origin[0] += 1e-3;
        assert!(compare_maps(&defect, &other, 6.35e-3).is_none());
    }
}
