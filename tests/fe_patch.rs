//! Patch tests (Taylor/Irons patch test, extended to finite strain).
//!
//! Reference: an affine displacement u = A X + b makes F constant, hence the
//! stress constant and the discrete equilibrium of interior nodes exact for
//! isoparametric Q1 elements on any (distorted) mesh; homogeneous
//! deformation is therefore reproduced exactly for every hyperelastic law.
//! Mesh: 3×3×3 hexahedra on the unit cube with the 8 interior nodes moved
//! randomly by up to 0.12 (distorted elements). BCs: all boundary nodes
//! prescribed to the affine field, interior nodes free.
//! Expected: interior displacements equal the affine field.
//! Tolerance: 1e-10 relative to ‖A‖ (round-off level after Newton
//! convergence; tolerances of the solver are tightened accordingly).

#![allow(clippy::needless_range_loop)]

use arthro::fe::mesh::BoxMesh;
use arthro::fe::{
    ElementBlock, Formulation, Material, Model, PrescribedDisplacement, SolverSettings, solve,
};

fn distorted_cube() -> BoxMesh {
    let mut m = BoxMesh::new([3, 3, 3], [1.0, 1.0, 1.0]);
    let mut seed = 12345u64;
    let mut rnd = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((seed >> 11) as f64 / (1u64 << 53) as f64) - 0.5
    };
    for k in 1..3 {
        for j in 1..3 {
            for i in 1..3 {
                let n = m.node(i, j, k);
                for c in 0..3 {
                    m.nodes[n][c] += 0.24 * rnd();
                }
            }
        }
    }
    m
}

fn run(material: Material, formulation: Formulation, a: [[f64; 3]; 3]) -> f64 {
    let mesh = distorted_cube();
    let b = [0.01, -0.02, 0.03];
    let affine = |x: [f64; 3]| -> [f64; 3] {
        let mut u = b;
        for i in 0..3 {
            for j in 0..3 {
                u[i] += a[i][j] * x[j];
            }
        }
        u
    };
    let mut model = Model {
        nodes: mesh.nodes.clone(),
        blocks: vec![ElementBlock {
            name: "cube".into(),
            elements: mesh.elements.clone(),
            material,
            formulation,
            modulus_scale: None,
        }],
        ..Default::default()
    };
    let mut interior = Vec::new();
    for (n, x) in mesh.nodes.iter().enumerate() {
        let on_boundary = (0..3).any(|c| x[c].abs() < 1e-12 || (x[c] - 1.0).abs() < 1e-12);
        if on_boundary {
            let u = affine(*x);
            for component in 0..3 {
                model.prescribed.push(PrescribedDisplacement {
                    node: n,
                    component,
                    value: u[component],
                });
            }
        } else {
            interior.push(n);
        }
    }
    assert_eq!(interior.len(), 8);
    let settings = SolverSettings {
        initial_step: 0.25,
        ..Default::default()
    };
    let sol = solve(&model, &settings, None).expect("patch test must converge");
    let amax = a.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
    let mut err = 0.0f64;
    for &n in &interior {
        let u = affine(mesh.nodes[n]);
        for c in 0..3 {
            err = err.max((sol.displacements[n][c] - u[c]).abs());
        }
    }
    err / amax
}

const SMALL: [[f64; 3]; 3] = [
    [1e-4, 2e-5, -3e-5],
    [0.5e-4, -1e-4, 2e-5],
    [-1e-5, 3e-5, 2e-4],
];
const FINITE: [[f64; 3]; 3] = [[0.25, 0.1, -0.05], [0.05, -0.2, 0.1], [-0.1, 0.15, 0.3]];

fn materials() -> Vec<(Material, Formulation)> {
    vec![
        (
            Material::StVenantKirchhoff {
                youngs_modulus: 1000.0,
                poisson_ratio: 0.3,
            },
            Formulation::Displacement,
        ),
        (
            Material::NeoHookean {
                bulk_modulus: 16.67,
                shear_modulus: 1.37,
            },
            Formulation::Displacement,
        ),
        (
            Material::NeoHookeanUncoupled {
                shear_modulus: 13.6,
                bulk_modulus: 136.0,
            },
            Formulation::Displacement,
        ),
        (
            Material::nearly_incompressible_neo_hookean(13.6),
            Formulation::MeanDilatation,
        ),
    ]
}

#[test]
fn small_strain_affine_patch() {
    for (m, f) in materials() {
        let e = run(m.clone(), f, SMALL);
        println!("small strain {m:?} {f:?}: rel err {e:e}");
        assert!(e < 1e-10, "{m:?} {f:?}: {e:e}");
    }
}

#[test]
fn finite_strain_affine_patch() {
    for (m, f) in materials() {
        let e = run(m.clone(), f, FINITE);
        println!("finite strain {m:?} {f:?}: rel err {e:e}");
        assert!(e < 1e-10, "{m:?} {f:?}: {e:e}");
    }
}
