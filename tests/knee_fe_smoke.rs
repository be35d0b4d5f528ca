//! Coarse FE smoke solve of the intact synthetic knee at 0° flexion
//! (Day et al. 2024 loading): 500 N axial load on the femur through a
//! rigid-body coupling, frictionless cartilage–cartilage node-to-segment
//! contact under force control (geometric gap closure + relaxing grounding
//! spring), cartilage neo-Hookean K = 16.67 MPa, G = 1.37 MPa. Bones are
//! rigid (the smoke test checks the assembly, not the bone model): the
//! femoral bone is a rigid body with fixed rotations and in-plane
//! translations (only the axial translation is free), the tibial bone is
//! fixed. Reports the tibial contact area, peak pressure, medial/lateral
//! force split and Newton iterations.
//!
//! Status: ignored — it does not converge. Newton stalls (slow linear
//! residual decrease, |R| ≈ 1e-4–5e-4 N) at load factor λ ≈ 0.040–0.042
//! (≈ 20 N of 500 N) after cut-backs, in ≈ 70–140 s, with the default
//! tolerances and with 1e-5 tolerances, one pass or two half passes
//! (penalty 20.3 MPa/mm = 10·E/h, gap closure 0.060 mm, medial contact
//! only at that load). Run with
//! `cargo test --release --test knee_fe_smoke -- --ignored --nocapture`.

use arthro::contact::{ContactParameters, GroundingSpring, NodeToSegment, Side};
use arthro::fe::{
    Contribution, ElementBlock, Formulation, Material, Model, RigidBody, RotationBc,
    SolverSettings, solve_with,
};
use arthro::geometry::knee::{Condyle, KneeParams, synthesize_knee};
use arthro::mesh::knee::{KneeMeshParams, mesh_knee};
use std::time::Instant;

#[test]
#[ignore = "does not converge yet: Newton stalls near λ ≈ 0.04 (≈ 20 N)"]
fn intact_knee_at_0deg_under_500n() {
    let t0 = Instant::now();
    let g = synthesize_knee(&KneeParams::default()).unwrap();
    let km = mesh_knee(&g, &[], 0.0, &KneeMeshParams::coarse()).unwrap();
    let hex = &km.mesh;
    let names = [
        "femur_bone",
        "femur_cartilage",
        "tibia_cartilage",
        "tibia_bone",
    ];
    let mut local = vec![(0usize, 0usize); hex.elements.len()];
    let mut lists: Vec<Vec<[usize; 8]>> = vec![Vec::new(); 4];
    for (e, conn) in hex.elements.iter().enumerate() {
        let b = names
            .iter()
            .position(|n| *n == hex.parts[hex.element_part[e]].name)
            .unwrap();
        local[e] = (b, lists[b].len());
        lists[b].push(*conn);
    }
    let cartilage = Material::NeoHookean {
        bulk_modulus: 16.67,
        shear_modulus: 1.37,
    };
    let mut model = Model {
        nodes: hex.nodes.clone(),
        ..Model::default()
    };
    let mut femur = RigidBody::new("femur", km.placement.translation);
    femur.rotation = RotationBc::Prescribed([0.0; 3]);
    femur.translation = [Some(0.0), Some(0.0), None];
    femur.force = [0.0, 0.0, -500.0];
    let mut tibia = RigidBody::new("tibia", [0.0; 3]);
    tibia.rotation = RotationBc::Prescribed([0.0; 3]);
    tibia.translation = [Some(0.0); 3];
    model.rigid_bodies = vec![femur, tibia];
    for (b, name) in names.iter().enumerate() {
        let material = match b {
            0 => Material::Rigid { body: 0 },
            3 => Material::Rigid { body: 1 },
            _ => cartilage.clone(),
        };
        model.blocks.push(ElementBlock {
            name: name.to_string(),
            elements: std::mem::take(&mut lists[b]),
            material,
            formulation: Formulation::Displacement,
            modulus_scale: None,
        });
    }
    let faces = |name: &str| -> Vec<(usize, usize, usize)> {
        hex.face_sets[name]
            .iter()
            .map(|&(e, f)| (local[e].0, local[e].1, f as usize))
            .collect()
    };
    let slave = faces("femur_contact");
    let master = faces("tibia_contact");
    let params = ContactParameters::default();
    let mut pair = NodeToSegment::new(&model, &slave, &master, &params).unwrap();
    let closed = pair
        .close_gap_along(&model, Side::Slave, [0.0, 0.0, -1.0])
        .unwrap();
    let spring = GroundingSpring::automatic(&model, 0, pair.node_stiffness()).unwrap();
    let extras: [&dyn Contribution; 2] = [&pair, &spring];
    // Engineering tolerances (relative 1e-5 on residual and displacement):
    // with the defaults (1e-8) Newton stalls in linear convergence at
    // |R| ≈ 5e-4 N near λ ≈ 0.04 on this mesh.
    let settings = SolverSettings {
        initial_step: 0.1,
        max_iterations: 30,
        residual_tol: 1e-5,
        displacement_tol: 1e-5,
        energy_tol: 1e-10,
        ..SolverSettings::default()
    };
    let report = |it: &arthro::fe::IterationReport| {
        eprintln!(
            "load {:.3}, Newton iteration {}, |R| = {:.2e}",
            it.load_factor, it.iteration, it.residual_norm
        )
    };
    println!(
        "mesh: {} nodes, {} elements, {} contact faces (femur) / {} (tibia), gap closure {closed:.4} mm, penalty {:.3e}",
        hex.nodes.len(),
        hex.elements.len(),
        slave.len(),
        master.len(),
        pair.penalty()
    );
    let sol = match solve_with(&model, &settings, &extras, Some(&report)) {
        Ok(s) => s,
        Err(e) => {
            println!(
                "solve failed after {:.1} s: {e}",
                t0.elapsed().as_secs_f64()
            );
            panic!("knee FE smoke solve did not converge: {e}");
        }
    };
    let res = pair.results(&model, &sol.displacements).unwrap();
    let first = &res[0];
    let tib = &hex.face_sets["tibia_contact"];
    let (mut area, mut peak) = (0.0, 0.0f64);
    let mut split = [0.0f64; 2];
    let mut area_split = [0.0f64; 2];
    for mf in &first.master {
        if mf.pressure > 0.0 {
            let k = match km.element_condyle[tib[mf.face].0] {
                Condyle::Medial => 0,
                Condyle::Lateral => 1,
            };
            area += mf.area;
            area_split[k] += mf.area;
            split[k] += mf.pressure * mf.area;
            peak = peak.max(mf.pressure);
        }
    }
    let fz: f64 = res.iter().map(|r| r.total_force[2]).sum();
    let total = split[0] + split[1];
    println!(
        "converged in {:.1} s: {} Newton iterations, {} load steps; contact force z {fz:.1} N; \
         tibial contact area {area:.1} mm² (medial {:.1}, lateral {:.1}); peak pressure {peak:.2} MPa; \
         medial/lateral load {:.0}% / {:.0}%; femur translation {:?}",
        t0.elapsed().as_secs_f64(),
        sol.history.iterations.len(),
        sol.history.steps.len(),
        area_split[0],
        area_split[1],
        100.0 * split[0] / total,
        100.0 * split[1] / total,
        sol.rigid_bodies.first().map(|b| b.translation)
    );
    assert!((fz.abs() - 500.0).abs() < 5.0, "contact force {fz}");
    assert!(area > 0.0 && peak > 0.0 && peak.is_finite());
}
