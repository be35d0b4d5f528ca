//! Typed errors instead of panics on bad input, and the non-convergence
//! error carrying diagnostics.
//! Reference: the API contract (thiserror enums `FeError`, `SolveError`).
//! Cases: node index out of range, repeated node, inverted reference
//! element, wrong modulus-scale length, mean dilatation with a coupled
//! material, node tied to a rigid body and prescribed, unconstrained model
//! (singular tangent), and a solve forced to fail (1 iteration allowed,
//! no cut-back possible) which must return `NotConverged` with its history.

#![allow(clippy::needless_range_loop)]

use arthro::fe::mesh::BoxMesh;
use arthro::fe::{
    ElementBlock, FeError, Formulation, Material, Model, NodalForce, PrescribedDisplacement,
    RigidBody, SolveError, SolverSettings, solve,
};

fn cube() -> (BoxMesh, Model) {
    let mesh = BoxMesh::new([2, 2, 2], [1.0, 1.0, 1.0]);
    let mut m = Model {
        nodes: mesh.nodes.clone(),
        blocks: vec![ElementBlock {
            name: "c".into(),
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
        m.fix_node(n);
    }
    (mesh, m)
}

fn invalid(m: &Model) -> FeError {
    match solve(m, &SolverSettings::default(), None) {
        Err(SolveError::InvalidModel(e)) => e,
        other => panic!("expected InvalidModel, got {other:?}"),
    }
}

#[test]
fn bad_connectivity_is_a_typed_error() {
    let (_, mut m) = cube();
    m.blocks[0].elements[0][3] = 10_000;
    assert!(matches!(invalid(&m), FeError::InvalidMesh(_)));
    let (_, mut m) = cube();
    m.blocks[0].elements[0][3] = m.blocks[0].elements[0][2];
    assert!(matches!(invalid(&m), FeError::InvalidMesh(_)));
}

#[test]
fn inverted_reference_element_is_a_typed_error() {
    let (_, mut m) = cube();
    let e = m.blocks[0].elements[1];
    m.blocks[0].elements[1] = [e[4], e[5], e[6], e[7], e[0], e[1], e[2], e[3]];
    assert!(matches!(
        invalid(&m),
        FeError::InvertedElement { element: 1, .. }
    ));
}

#[test]
fn inconsistent_material_data_is_a_typed_error() {
    let (_, mut m) = cube();
    m.blocks[0].modulus_scale = Some(vec![1.0; 3]);
    assert!(matches!(invalid(&m), FeError::InvalidMaterial(_)));
    let (_, mut m) = cube();
    m.blocks[0].formulation = Formulation::MeanDilatation;
    assert!(matches!(invalid(&m), FeError::InvalidMaterial(_)));
}

#[test]
fn conflicting_constraints_are_a_typed_error() {
    let (mesh, mut m) = cube();
    let mut rb = RigidBody::new("p", [0.5, 0.5, 0.0]);
    rb.tied_nodes = mesh.nodes_where(2, 0.0);
    m.rigid_bodies.push(rb);
    assert!(matches!(invalid(&m), FeError::InvalidBoundaryCondition(_)));
}

#[test]
fn unconstrained_model_reports_singular_system() {
    let (mesh, mut m) = cube();
    m.prescribed.clear();
    m.nodal_forces.push(NodalForce {
        node: mesh.node(2, 2, 2),
        force: [0.0, 0.0, 1.0],
    });
    match solve(&m, &SolverSettings::default(), None) {
        Err(SolveError::Numerical(FeError::LinearSolver(msg))) => println!("singular: {msg}"),
        other => panic!("expected a singular-matrix error, got {other:?}"),
    }
}

#[test]
fn non_convergence_carries_diagnostics() {
    let (mesh, mut m) = cube();
    for n in mesh.nodes_where(2, 1.0) {
        m.prescribed.push(PrescribedDisplacement {
            node: n,
            component: 0,
            value: 0.8,
        });
    }
    let s = SolverSettings {
        max_iterations: 1,
        min_step: 0.5,
        ..Default::default()
    };
    match solve(&m, &s, None) {
        Err(SolveError::NotConverged(nc)) => {
            assert!(!nc.history.iterations.is_empty());
            assert!(nc.history.steps.iter().all(|st| !st.converged));
            assert_eq!(nc.last_converged_displacements.len(), mesh.nodes.len());
            println!("{}", SolveError::NotConverged(nc.clone()));
        }
        other => panic!("expected NotConverged, got {:?}", other.map(|_| ())),
    }
}

#[test]
fn progress_callback_sees_every_iteration_and_json_roundtrip() {
    let (mesh, mut m) = cube();
    for n in mesh.nodes_where(2, 1.0) {
        m.prescribed.push(PrescribedDisplacement {
            node: n,
            component: 2,
            value: -0.2,
        });
    }
    let count = std::sync::atomic::AtomicUsize::new(0);
    let cb = |_: &arthro::fe::IterationReport| {
        count.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    };
    let sol = solve(&m, &SolverSettings::default(), Some(&cb)).unwrap();
    assert_eq!(
        count.load(std::sync::atomic::Ordering::Relaxed),
        sol.history.iterations.len()
    );
    let js = serde_json::to_string(&m).unwrap();
    let back: Model = serde_json::from_str(&js).unwrap();
    assert_eq!(back, m);
    let js = serde_json::to_string(&sol).unwrap();
    let back: arthro::fe::Solution = serde_json::from_str(&js).unwrap();
    assert_eq!(back.displacements, sol.displacements);
}

/// An overload (a force 10^5 times what the cube carries: its first
/// correction is unbounded, though the model is constrained) is not
/// blamed on a missing constraint: the load is cut back, and the error
/// says where it stopped converging.
#[test]
fn an_overload_is_not_blamed_on_a_rigid_body_mode() {
    let (mesh, mut m) = cube();
    let top = mesh.nodes_where(2, 1.0);
    let n = top.len() as f64;
    for node in top {
        m.nodal_forces.push(NodalForce {
            node,
            force: [0.0, 0.0, -1e5 / n],
        });
    }
    match solve(&m, &SolverSettings::default(), None) {
        Err(e @ SolveError::NotConverged(_)) => {
            let msg = e.to_string();
            assert!(!msg.contains("rigid-body mode"), "{msg}");
        }
        other => panic!("expected NotConverged, got {:?}", other.map(|_| ())),
    }
}
