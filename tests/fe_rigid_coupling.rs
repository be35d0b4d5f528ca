//! Rigid body kinematic coupling.
//!
//! Reference: a rigid plate tied to the top face of a block must give the
//! same discrete solution as prescribing the plate kinematics directly on
//! the top nodes, x = X_ref + u + R(θ)(X − X_ref), for a translation and for
//! a finite rotation (θ = 0.25 rad, exponential map). Global equilibrium:
//! the applied rigid-body force equals minus the sum of the support
//! reactions, and the moments balance.
//! Mesh: 3×3×3 hexahedra, block 1×1×1 mm, compressible neo-Hookean
//! (K = 16.67, G = 1.37 MPa), bottom face fixed.
//! Tolerances: 1e-9 mm on displacements (both are the same discrete
//! problem, only Newton tolerance/round-off differ); 1e-8 relative on the
//! force and moment balances.

#![allow(clippy::needless_range_loop)]

use arthro::fe::mesh::BoxMesh;
use arthro::fe::{
    ElementBlock, Formulation, Material, Model, PrescribedDisplacement, RigidBody, RotationBc,
    SolverSettings, solve,
};

fn base() -> (BoxMesh, Model) {
    let mesh = BoxMesh::new([3, 3, 3], [1.0, 1.0, 1.0]);
    let mut model = Model {
        nodes: mesh.nodes.clone(),
        blocks: vec![ElementBlock {
            name: "block".into(),
            elements: mesh.elements.clone(),
            material: Material::NeoHookean {
                bulk_modulus: 16.67,
                shear_modulus: 1.37,
            },
            formulation: Formulation::Displacement,
            modulus_scale: None,
        }],
        ..Default::default()
    };
    for n in mesh.nodes_where(2, 0.0) {
        model.fix_node(n);
    }
    (mesh, model)
}

fn rot(theta: [f64; 3]) -> [[f64; 3]; 3] {
    let t = (theta[0].powi(2) + theta[1].powi(2) + theta[2].powi(2)).sqrt();
    let k = [theta[0] / t, theta[1] / t, theta[2] / t];
    let (s, c) = t.sin_cos();
    let mut r = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            let kx = [[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]];
            let kk: f64 = (0..3).map(|m| kx[i][m] * kx[m][j]).sum();
            r[i][j] = if i == j { 1.0 } else { 0.0 } + s * kx[i][j] + (1.0 - c) * kk;
        }
    }
    r
}

fn compare(translation: [f64; 3], theta: [f64; 3]) {
    let (mesh, mut coupled) = base();
    let (_, mut direct) = base();
    let top = mesh.nodes_where(2, 1.0);
    let xref = [0.5, 0.5, 1.0];
    let mut rb = RigidBody::new("plate", xref);
    rb.tied_nodes = top.clone();
    rb.translation = [
        Some(translation[0]),
        Some(translation[1]),
        Some(translation[2]),
    ];
    rb.rotation = RotationBc::Prescribed(theta);
    coupled.rigid_bodies.push(rb);
    let r = if theta == [0.0; 3] {
        [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
    } else {
        rot(theta)
    };
    for &n in &top {
        let x = mesh.nodes[n];
        let d = [x[0] - xref[0], x[1] - xref[1], x[2] - xref[2]];
        for i in 0..3 {
            let xi = xref[i] + translation[i] + (0..3).map(|j| r[i][j] * d[j]).sum::<f64>();
            direct.prescribed.push(PrescribedDisplacement {
                node: n,
                component: i,
                value: xi - x[i],
            });
        }
    }
    let s = SolverSettings::default();
    let a = solve(&coupled, &s, None).expect("coupled converges");
    let b = solve(&direct, &s, None).expect("direct converges");
    let mut err = 0.0f64;
    for n in 0..mesh.nodes.len() {
        for c in 0..3 {
            err = err.max((a.displacements[n][c] - b.displacements[n][c]).abs());
        }
    }
    println!(
        "translation {translation:?} rotation {theta:?}: max |u_coupled - u_direct| = {err:e}"
    );
    assert!(err < 1e-9, "{err:e}");
    // the plate reaction equals minus the sum of the support reactions
    let rb = &a.rigid_bodies[0];
    let mut sup = [0.0; 3];
    for n in mesh.nodes_where(2, 0.0) {
        for c in 0..3 {
            sup[c] += a.reactions[n][c];
        }
    }
    let scale = rb.reaction_force.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    for c in 0..3 {
        assert!(
            (rb.reaction_force[c] + sup[c]).abs() < 1e-8 * scale,
            "{:?} vs {:?}",
            rb.reaction_force,
            sup
        );
    }
}

#[test]
fn coupled_translation_equals_direct_prescription() {
    compare([0.05, -0.03, -0.2], [0.0; 3]);
}

#[test]
fn coupled_finite_rotation_equals_direct_prescription() {
    compare([0.0, 0.02, -0.1], [0.25, -0.1, 0.05]);
}

#[test]
fn applied_force_and_moment_balance_reactions() {
    let (mesh, mut model) = base();
    let top = mesh.nodes_where(2, 1.0);
    let xref = [0.5, 0.5, 1.0];
    let mut rb = RigidBody::new("plate", xref);
    rb.tied_nodes = top.clone();
    rb.force = [0.05, -0.02, -0.4];
    rb.moment = [0.03, 0.02, -0.01];
    model.rigid_bodies.push(rb.clone());
    let sol = solve(&model, &SolverSettings::default(), None).expect("converges");
    let st = &sol.rigid_bodies[0];
    // free body: constraint reaction on the body vanishes
    for c in 0..3 {
        assert!(
            st.reaction_force[c].abs() < 1e-8 && st.reaction_moment[c].abs() < 1e-8,
            "{st:?}"
        );
    }
    // global force balance: support reactions = − applied force
    let mut f = [0.0; 3];
    let mut m = [0.0; 3];
    let refp = [
        xref[0] + st.translation[0],
        xref[1] + st.translation[1],
        xref[2] + st.translation[2],
    ];
    for n in mesh.nodes_where(2, 0.0) {
        let r = sol.reactions[n];
        let x = mesh.nodes[n]; // fixed nodes do not move
        let d = [x[0] - refp[0], x[1] - refp[1], x[2] - refp[2]];
        for c in 0..3 {
            f[c] += r[c];
        }
        m[0] += d[1] * r[2] - d[2] * r[1];
        m[1] += d[2] * r[0] - d[0] * r[2];
        m[2] += d[0] * r[1] - d[1] * r[0];
    }
    println!(
        "applied F {:?} M {:?}; support sum F {f:?} M (about current ref) {m:?}; plate rotation {:?}",
        rb.force, rb.moment, st.rotation_vector
    );
    for c in 0..3 {
        assert!(
            (f[c] + rb.force[c]).abs() < 1e-8 * 0.4,
            "force {c}: {} vs {}",
            f[c],
            rb.force[c]
        );
        assert!(
            (m[c] + rb.moment[c]).abs() < 1e-8 * 0.4,
            "moment {c}: {} vs {}",
            m[c],
            rb.moment[c]
        );
    }
    // the plate really rotated (finite rotation, free rotational dofs active)
    let th = st.rotation_vector;
    assert!((th[0].powi(2) + th[1].powi(2) + th[2].powi(2)).sqrt() > 1e-3);
}

#[test]
fn rigid_block_material_ties_nodes() {
    // a stiff "indenter" modelled as a Material::Rigid block on top of the soft block
    let (mesh, mut model) = base();
    let nn = mesh.nodes.len();
    let top = BoxMesh::new([3, 3, 1], [1.0, 1.0, 0.2]);
    // reuse the top layer of nodes of the soft block
    let mut map = vec![0usize; top.nodes.len()];
    for (i, x) in top.nodes.iter().enumerate() {
        if x[2].abs() < 1e-12 {
            map[i] = mesh.node(
                (x[0] * 3.0).round() as usize,
                (x[1] * 3.0).round() as usize,
                3,
            );
        } else {
            map[i] = model.nodes.len();
            model.nodes.push([x[0], x[1], 1.0 + x[2]]);
        }
    }
    let elems: Vec<[usize; 8]> = top.elements.iter().map(|e| e.map(|a| map[a])).collect();
    model.blocks.push(ElementBlock {
        name: "indenter".into(),
        elements: elems,
        material: Material::Rigid { body: 0 },
        formulation: Formulation::Displacement,
        modulus_scale: None,
    });
    let mut rb = RigidBody::new("indenter", [0.5, 0.5, 1.1]);
    rb.translation = [Some(0.0), Some(0.0), Some(-0.15)];
    rb.rotation = RotationBc::Prescribed([0.0; 3]);
    model.rigid_bodies.push(rb);
    let sol = solve(&model, &SolverSettings::default(), None).expect("converges");
    for n in nn..model.nodes.len() {
        assert!((sol.displacements[n][2] + 0.15).abs() < 1e-12);
    }
    for n in mesh.nodes_where(2, 1.0) {
        assert!((sol.displacements[n][2] + 0.15).abs() < 1e-12);
    }
    assert!(sol.rigid_bodies[0].reaction_force[2] < 0.0);
}
