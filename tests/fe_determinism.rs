//! Determinism: the same solve in a 1-thread and a 2-thread rayon pool
//! must give bit-identical displacements, stresses and iteration norms.
//! Reference: the assembly computes element contributions in parallel into
//! per-element slots and scatters them serially in element order; the
//! Cholesky factorisation runs with `Par::Seq`.
//! Mesh: 12×12×4 two-layer slab (cartilage neo-Hookean mean dilatation on
//! St Venant–Kirchhoff bone with a per-element modulus field), compressed
//! by a rigid plate. Small assembly chunks (64) so that 2 threads really
//! interleave. Tolerance: exact equality of the f64 bit patterns.

#![allow(clippy::needless_range_loop)]

use arthro::fe::mesh::BoxMesh;
use arthro::fe::{
    ElementBlock, Formulation, Material, Model, RigidBody, RotationBc, Solution, SolverSettings,
    solve,
};

fn model() -> Model {
    let mesh = BoxMesh::new([12, 12, 4], [6.0, 6.0, 2.0]);
    let mut cart = Vec::new();
    let mut bone = Vec::new();
    for k in 0..4 {
        for j in 0..12 {
            for i in 0..12 {
                let e = mesh.elements[mesh.element(i, j, k)];
                if k < 2 { bone.push(e) } else { cart.push(e) }
            }
        }
    }
    let scale: Vec<f64> = (0..bone.len())
        .map(|i| 0.5 + 0.5 * ((i as f64) * 0.37).sin().abs())
        .collect();
    let mut m = Model {
        nodes: mesh.nodes.clone(),
        blocks: vec![
            ElementBlock {
                name: "bone".into(),
                elements: bone,
                material: Material::StVenantKirchhoff {
                    youngs_modulus: 500.0,
                    poisson_ratio: 0.3,
                },
                formulation: Formulation::Displacement,
                modulus_scale: Some(scale),
            },
            ElementBlock {
                name: "cartilage".into(),
                elements: cart,
                material: Material::nearly_incompressible_neo_hookean(13.6),
                formulation: Formulation::MeanDilatation,
                modulus_scale: None,
            },
        ],
        ..Default::default()
    };
    for n in mesh.nodes_where(2, 0.0) {
        m.fix_node(n);
    }
    let mut rb = RigidBody::new("plate", [3.0, 3.0, 2.0]);
    rb.tied_nodes = mesh.nodes_where(2, 2.0);
    rb.translation = [Some(0.1), Some(0.0), Some(-0.15)];
    rb.rotation = RotationBc::Prescribed([0.02, 0.0, 0.0]);
    m.rigid_bodies.push(rb);
    m
}

fn run(threads: usize) -> Solution {
    run_with(threads, 1)
}

fn run_with(threads: usize, factor_threads: usize) -> Solution {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    let m = model();
    let s = SolverSettings {
        assembly_chunk: 64,
        factor_threads,
        initial_step: 0.5,
        ..Default::default()
    };
    pool.install(|| solve(&m, &s, None).expect("converges"))
}

#[test]
fn one_and_two_threads_are_bit_identical() {
    let a = run(1);
    let b = run(2);
    let bits = |s: &Solution| -> Vec<u64> {
        s.displacements
            .iter()
            .flatten()
            .map(|v| v.to_bits())
            .collect()
    };
    assert_eq!(bits(&a), bits(&b));
    let sb = |s: &Solution| -> Vec<u64> {
        s.elements
            .iter()
            .flat_map(|e| e.cauchy)
            .map(|v| v.to_bits())
            .collect()
    };
    assert_eq!(sb(&a), sb(&b));
    let rn = |s: &Solution| -> Vec<u64> {
        s.history
            .iterations
            .iter()
            .map(|r| r.residual_norm.to_bits())
            .collect()
    };
    assert_eq!(rn(&a), rn(&b));
    println!(
        "iterations {}, max |J-1| {:e}",
        a.history.iterations.len(),
        a.max_volume_error
    );
}

#[test]
fn fe_solve_with_parallel_factorisation_is_pool_independent() {
    let a = run_with(1, 2);
    let b = run_with(2, 2);
    let bits = |s: &Solution| -> Vec<u64> {
        s.displacements
            .iter()
            .flatten()
            .map(|v| v.to_bits())
            .collect()
    };
    assert_eq!(bits(&a), bits(&b));
}

/// faer `Par::rayon(2)` on a 3D 7-point Laplacian (27 000 unknowns, large
/// supernodes so that the parallel code paths are taken): the factor and
/// the solution must have the same bits in a 1-thread and a 2-thread pool.
#[test]
fn parallel_factorisation_bits_do_not_depend_on_pool_size() {
    use arthro::fe::linear::{CholeskySolver, SymmetricCsc};
    let m = 30usize;
    let id = |i: usize, j: usize, k: usize| i + m * (j + m * k);
    let n = m * m * m;
    let mut cols = vec![Vec::new(); n];
    for k in 0..m {
        for j in 0..m {
            for i in 0..m {
                let c = id(i, j, k);
                if i > 0 {
                    cols[c].push(id(i - 1, j, k) as u32);
                }
                if j > 0 {
                    cols[c].push(id(i, j - 1, k) as u32);
                }
                if k > 0 {
                    cols[c].push(id(i, j, k - 1) as u32);
                }
            }
        }
    }
    let mut a = SymmetricCsc::from_columns(cols);
    for c in 0..n {
        for p in a.col_ptr[c]..a.col_ptr[c + 1] {
            a.values[p] = if a.row_idx[p] == c {
                6.1 + (c % 7) as f64 * 0.01
            } else {
                -1.0
            };
        }
    }
    let rhs: Vec<f64> = (0..n).map(|i| ((i as f64) * 0.37).sin()).collect();
    let solve_in = |threads: usize| -> Vec<u64> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut s = CholeskySolver::with_threads(2);
            s.analyze(&a).unwrap();
            s.factorize(&a).unwrap();
            let mut x = rhs.clone();
            s.solve_in_place(&mut x).unwrap();
            x.iter().map(|v| v.to_bits()).collect()
        })
    };
    let x1 = solve_in(1);
    let x2 = solve_in(2);
    assert_eq!(x1, x2);
}
