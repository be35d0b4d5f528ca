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

use super::recipe::{KneeBone, KneeMeasureRecipe, KneePayload, KneeRecipe, PadReading, check, err};
use crate::contact::{
    Augmentation, ContactParameters, GroundingSpring, NodeToSegment, Passes, Side,
};
use crate::fe::{
    Contribution, ElementBlock, Formulation, IterationReport, Material, Model, RigidBody,
    RotationBc,
};
use crate::geometry::knee::{Condyle, PinMaterial, synthesize_knee};
use crate::measure::Metrics;
use crate::measure::film::Side as PadSide;
use crate::measure::sensor::{self, Mask, PressureField};
use crate::mesh::knee::{KneeMesh, mesh_knee};
use crate::stage::{Product, Progress, StageError};
use crate::study::units::solver::{area_si, position_si, pressure_si};
use serde::{Deserialize, Serialize};
use serde_json::json;
use std::collections::BTreeMap;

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

/// Geometry, mesh and FE solve of one knee case (module docs): the solve
/// stage. Its payload is the raw field ([`KneeSolveFields`]); the measure
/// stage ([`measure_knee`]) thresholds it and reads the film.
pub fn solve_knee(recipe: &KneeRecipe, progress: &Progress<'_>) -> Result<Product, StageError> {
    check(recipe)?;
    if !recipe.tilt.is_zero() {
        return Err(err(format!(
            "the FE knee holds the femur at the nominal alignment: a load tilt (varus–valgus {} deg, flexion axis {} deg) is modelled by `solver {{ method = dea }}` only",
            recipe.tilt.varus_valgus_deg, recipe.tilt.flexion_axis_deg
        )));
    }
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

    // the femur's force on each tibial face (and, summed per compartment,
    // the axial forces); the face pressures are the measure stage's
    let mut fz = [0.0f64; 2];
    let mut face_force = vec![0.0f64; tib.len()];
    let mut tibial_faces = Vec::with_capacity(tib.len());
    for (fi, &(e, _)) in tib.iter().enumerate() {
        let v = face_vec[fi];
        let k = match km.element_condyle[e] {
            Condyle::Medial => 0,
            Condyle::Lateral => 1,
        };
        tibial_faces.push(TibialFace {
            force: v,
            area: areas[fi],
            compartment: k as u8,
        });
        if v == [0.0; 3] {
            continue;
        }
        // the face force is what the femur exerts on the tibia (downwards)
        fz[k] -= v[2];
        face_force[fi] = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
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
    crate::specimen::check_force_balance(contact_force, recipe.force)?;
    let mut m = Metrics::new();
    m.insert("contact_force".into(), contact_force);
    m.insert("contact_force_medial".into(), fz[0]);
    m.insert("contact_force_lateral".into(), fz[1]);
    m.insert("applied_force".into(), recipe.force);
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
                vertices.push([position_si(hex.nodes[n][0]), position_si(hex.nodes[n][1])]);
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
        .map(|(f, a)| if *a > 0.0 { pressure_si(f / a) } else { 0.0 })
        .collect();
    let field = PressureField::from_quads(vertices, values, &quads).map_err(err)?;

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
        "warnings": pair.update_limit_warning(max_penetration).into_iter().collect::<Vec<_>>(),
        "max_penetration_mm": max_penetration,
        "max_nodal_pressure_mpa": max_nodal_pressure,
        "contact_passes": res.len(),
        "grounding_spring_residual_n": spring.residual_force(),
        "fixture_reaction_n": [-total[0], -total[1]],
        "femur_translation_mm": sol.rigid_bodies.first().map(|b| b.translation),
    });
    let hole_centres: Vec<[f64; 2]> = km
        .holes
        .iter()
        .map(|h| [position_si(h.centre[0]), position_si(h.centre[1])])
        .collect();
    let payload = serde_json::to_vec(&KneeSolveFields {
        tibial_faces,
        tibial_pressure_field: field,
        hole_centres,
    })
    .map_err(err)?;
    Ok(Product {
        summary,
        metrics: m,
        payload,
    })
}

/// One tibial contact face of a solved knee.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TibialFace {
    /// The femur's force on it, N.
    pub force: [f64; 3],
    /// Its current area, mm².
    pub area: f64,
    /// 0 medial, 1 lateral.
    pub compartment: u8,
}

/// What the knee FE solve stores (its payload): the raw contact field.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct KneeSolveFields {
    /// Every tibial contact face.
    pub tibial_faces: Vec<TibialFace>,
    /// Nodal tibial contact pressure (Pa) on the reference tibial contact
    /// surface projected onto the plateau plane (m).
    pub tibial_pressure_field: PressureField,
    /// Plateau-plane position (m) of each hole's drilling point.
    pub hole_centres: Vec<[f64; 2]>,
}

/// The measure stage of an FE knee: the tibial faces whose pressure
/// |F_face| / a_face exceeds the threshold give `contact_area` (whole and
/// per compartment) and `mean_pressure` (force over area); the largest face
/// pressure is `peak_pressure`; the film reads the nodal field. Payload: a
/// [`KneePayload`].
pub fn measure_knee(raw: &KneeSolveFields, r: &KneeMeasureRecipe) -> Result<Product, StageError> {
    let t = r.threshold;
    let (mut area, mut load, mut peak) = ([0.0f64; 2], [0.0f64; 2], 0.0f64);
    for f in &raw.tibial_faces {
        let v = f.force;
        if v == [0.0; 3] {
            continue;
        }
        let k = usize::from(f.compartment.min(1));
        let face_force = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        let pressure = if f.area > 0.0 {
            face_force / f.area
        } else {
            0.0
        };
        peak = peak.max(pressure);
        if pressure > t {
            area[k] += f.area;
            load[k] += face_force;
        }
    }
    let a = area[0] + area[1];
    let mut m = Metrics::new();
    m.insert("contact_area".into(), area_si(a));
    m.insert("contact_area_medial".into(), area_si(area[0]));
    m.insert("contact_area_lateral".into(), area_si(area[1]));
    m.insert("peak_pressure".into(), pressure_si(peak));
    m.insert(
        "mean_pressure".into(),
        if a > 0.0 {
            pressure_si((load[0] + load[1]) / a)
        } else {
            0.0
        },
    );
    let (film, summary, payload) = read_film(&raw.tibial_pressure_field, &raw.hole_centres, r)?;
    m.extend(film);
    Ok(Product {
        summary,
        metrics: m,
        payload,
    })
}

/// The film's reading of a tibial pressure field: its metrics (whole and
/// per compartment), summary, and the [`KneePayload`] bytes.
pub fn read_film(
    field: &PressureField,
    hole_centres: &[[f64; 2]],
    r: &KneeMeasureRecipe,
) -> Result<(Metrics, serde_json::Value, Vec<u8>), StageError> {
    let Some(film) = &r.pads else {
        return read_grid(field, hole_centres, r);
    };
    let maps = crate::measure::film::sense_film(film, field).map_err(err)?;
    let xm = r.midline;
    let medial = Mask::HalfPlane {
        point: [xm, 0.0],
        normal: [-1.0, 0.0],
    };
    let lateral = Mask::HalfPlane {
        point: [xm, 0.0],
        normal: [1.0, 0.0],
    };
    // a pad counts for the compartment it covers; a pad over both is
    // split at the midline like the one-grid film
    let (mut all, mut med, mut lat) = (
        Vec::with_capacity(maps.len()),
        Vec::with_capacity(maps.len()),
        Vec::with_capacity(maps.len()),
    );
    for (pad, map) in film.pads.iter().zip(&maps) {
        let whole = map.measures();
        all.push(whole);
        match pad.side {
            PadSide::Medial => med.push(whole),
            PadSide::Lateral => lat.push(whole),
            PadSide::Both => {
                med.push(map.measures_in(&medial));
                lat.push(map.measures_in(&lateral));
            }
        }
    }
    let sum = |v: &[sensor::MapMeasures], f: fn(&sensor::MapMeasures) -> f64| -> f64 {
        v.iter().map(f).sum()
    };
    let active: usize = all.iter().map(|m| m.active).sum();
    let force = sum(&all, |m| m.force);
    let mut m = Metrics::new();
    m.insert("sensor_contact_area".into(), sum(&all, |m| m.contact_area));
    m.insert(
        "sensor_contact_area_medial".into(),
        sum(&med, |m| m.contact_area),
    );
    m.insert(
        "sensor_contact_area_lateral".into(),
        sum(&lat, |m| m.contact_area),
    );
    m.insert("sensor_force".into(), force);
    m.insert("sensor_force_medial".into(), sum(&med, |m| m.force));
    m.insert("sensor_force_lateral".into(), sum(&lat, |m| m.force));
    m.insert(
        "sensor_peak_pressure".into(),
        all.iter().map(|m| m.peak).fold(0.0, f64::max),
    );
    // mean over all active sensels of all pads (equal pitch or not: force
    // over active area)
    let area = sum(&all, |m| m.contact_area);
    m.insert(
        "sensor_mean_pressure".into(),
        if area > 0.0 { force / area } else { 0.0 },
    );
    let summary = json!({
        "threshold_mpa": r.threshold,
        "sensor_active_sensels": active,
        "sensor_partial_sensels": all.iter().map(|m| m.partial).sum::<usize>(),
        "sensor_pads": film.pads.iter().zip(&maps).map(|(p, map)| json!({
            "pad": p.name,
            "side": p.side.name(),
            "rows": map.rows,
            "cols": map.cols,
        })).collect::<Vec<_>>(),
    });
    let pads: Vec<PadReading> = film
        .pads
        .iter()
        .zip(maps)
        .map(|(pad, map)| PadReading {
            pad: pad.clone(),
            map,
        })
        .collect();
    let payload = serde_json::to_vec(&KneePayload {
        tibial_pressure_field: field.clone(),
        sensor_spec: pads[0].pad.grid.clone(),
        sensor_map: pads[0].map.clone(),
        hole_centres: hole_centres.to_vec(),
        pads,
    })
    .map_err(err)?;
    Ok((m, summary, payload))
}

/// [`read_film`] of the one-grid film.
fn read_grid(
    field: &PressureField,
    hole_centres: &[[f64; 2]],
    r: &KneeMeasureRecipe,
) -> Result<(Metrics, serde_json::Value, Vec<u8>), StageError> {
    let spec = r.sensor.clone();
    let map = sensor::sense(&spec, field).map_err(err)?;
    let xm = r.midline;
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
    let mut m = Metrics::new();
    m.insert("sensor_contact_area".into(), all.contact_area);
    m.insert("sensor_contact_area_medial".into(), mm.contact_area);
    m.insert("sensor_contact_area_lateral".into(), ml.contact_area);
    m.insert("sensor_force".into(), all.force);
    m.insert("sensor_force_medial".into(), mm.force);
    m.insert("sensor_force_lateral".into(), ml.force);
    m.insert("sensor_peak_pressure".into(), all.peak);
    m.insert("sensor_mean_pressure".into(), all.mean_pressure);
    let summary = json!({
        "threshold_mpa": r.threshold,
        "sensor_active_sensels": all.active,
        "sensor_partial_sensels": all.partial,
        "sensor_rows": map.rows,
        "sensor_cols": map.cols,
    });
    let payload = serde_json::to_vec(&KneePayload {
        tibial_pressure_field: field.clone(),
        sensor_spec: spec,
        sensor_map: map,
        hole_centres: hole_centres.to_vec(),
        pads: Vec::new(),
    })
    .map_err(err)?;
    Ok((m, summary, payload))
}

/// Solve and measure one knee case in one go, without the cache (for
/// harnesses and tests): the solve's and the measure's metrics together,
/// the solve's summary with the measure's under `measure`, and the
/// measure's payload (a [`KneePayload`]).
pub fn compute_knee(recipe: &KneeRecipe, progress: &Progress<'_>) -> Result<Product, StageError> {
    let solved = solve_knee(recipe, progress)?;
    let raw: KneeSolveFields = serde_json::from_slice(&solved.payload).map_err(err)?;
    let measured = measure_knee(&raw, &KneeMeasureRecipe::of(recipe))?;
    let mut metrics = solved.metrics;
    metrics.extend(measured.metrics);
    let mut summary = solved.summary;
    if let Some(o) = summary.as_object_mut() {
        o.insert("measure".into(), measured.summary);
    }
    Ok(Product {
        summary,
        metrics,
        payload: measured.payload,
    })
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
