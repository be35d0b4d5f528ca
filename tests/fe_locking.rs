//! Volumetric locking: Cook's membrane, nearly incompressible neo-Hookean.
//!
//! Reference problem: Cook's tapered membrane (vertices (0,0), (48,44),
//! (48,60), (0,44) mm), left edge clamped, total vertical shear load
//! F = 32 N on the right edge (thickness 1 mm), plane strain (u_z = 0, one
//! element through the thickness). Material: uncoupled neo-Hookean
//! G = 80.194 MPa, K = 400 889.8 MPa (ν = 0.4999), the parameters used in
//! the mixed-element literature for this benchmark (e.g. Schröder, Wriggers
//! & Balzani 2011; Auricchio et al. 2005).
//! Expected value: no literature number is hard-coded here; the reference
//! is the Richardson extrapolation u* of our own mean-dilatation sequence
//! N = 4, 8, 16, 32 (N × N elements), with the observed order printed.
//! Checks (tolerances chosen with margin around the behaviour of a
//! locking-free vs a locking element):
//! * mean dilatation converges monotonically: |u_32 − u*| < 1 % u*, and
//!   |u_8 − u*| < 7 % u* (measured: N=4 −15 %, N=8 −5.3 %; observed order
//!   ≈ 1.4, limited by the stress singularity at the clamped corner);
//! * the plain fully integrated element locks: u_4 < 0.5 u* and still
//!   u_16 < 0.5 u* (measured ≈ 0.28 u* and 0.31 u*);
//! * mean dilatation keeps the volume: max |J − 1| < 1e-3.

#![allow(clippy::needless_range_loop)]

use arthro::fe::mesh::BoxMesh;
use arthro::fe::{
    ElementBlock, Formulation, Material, Model, NodalForce, PrescribedDisplacement, SolverSettings,
    solve,
};

fn cook(n: usize, form: Formulation) -> (f64, f64, usize) {
    let mesh = BoxMesh::with_map([n, n, 1], |i, j, k| {
        let xi = i as f64 / n as f64;
        let eta = j as f64 / n as f64;
        [48.0 * xi, 44.0 * xi + eta * (44.0 - 28.0 * xi), k as f64]
    });
    let mut model = Model {
        nodes: mesh.nodes.clone(),
        blocks: vec![ElementBlock {
            name: "cook".into(),
            elements: mesh.elements.clone(),
            material: Material::NeoHookeanUncoupled {
                shear_modulus: 80.194,
                bulk_modulus: 400_889.8,
            },
            formulation: form,
            modulus_scale: None,
        }],
        ..Default::default()
    };
    for (a, x) in mesh.nodes.iter().enumerate() {
        if x[0].abs() < 1e-12 {
            model.fix_node(a);
        } else {
            model.prescribed.push(PrescribedDisplacement {
                node: a,
                component: 2,
                value: 0.0,
            });
        }
    }
    let f_face = 32.0 / n as f64 / 4.0;
    let mut f = vec![0.0; mesh.nodes.len()];
    for j in 0..n {
        for (dj, k) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
            f[mesh.node(n, j + dj, k)] += f_face;
        }
    }
    for (node, fy) in f.iter().enumerate() {
        if *fy != 0.0 {
            model.nodal_forces.push(NodalForce {
                node,
                force: [0.0, *fy, 0.0],
            });
        }
    }
    let s = SolverSettings {
        initial_step: 0.25,
        ..Default::default()
    };
    let sol = solve(&model, &s, None).unwrap_or_else(|e| panic!("N={n} {form:?}: {e}"));
    (
        sol.displacements[mesh.node(n, n, 0)][1],
        sol.max_volume_error,
        sol.history.iterations.len(),
    )
}

#[test]
fn cooks_membrane_mean_dilatation_converges_and_full_integration_locks() {
    let ns = [4usize, 8, 16, 32];
    let md: Vec<(f64, f64, usize)> = ns
        .iter()
        .map(|&n| cook(n, Formulation::MeanDilatation))
        .collect();
    let full: Vec<(f64, f64, usize)> = ns[..3]
        .iter()
        .map(|&n| cook(n, Formulation::Displacement))
        .collect();
    let u: Vec<f64> = md.iter().map(|m| m.0).collect();
    let r = (u[2] - u[1]) / (u[3] - u[2]);
    let p = r.abs().log2();
    let ustar = u[3] + (u[3] - u[2]) / (2f64.powf(p) - 1.0);
    for (k, n) in ns.iter().enumerate() {
        let fu = full
            .get(k)
            .map(|f| format!("{:.5}", f.0))
            .unwrap_or("-".into());
        println!(
            "N = {n:2}: mean dilatation tip u_y = {:.5} mm (max|J-1| {:.2e}, {} its), full integration {fu}",
            md[k].0, md[k].1, md[k].2
        );
    }
    println!("Richardson: observed order {p:.3}, extrapolated u* = {ustar:.5} mm");
    assert!(
        u.windows(2).all(|w| w[1] > w[0]),
        "mean dilatation sequence not monotone: {u:?}"
    );
    assert!(((u[3] - ustar) / ustar).abs() < 0.01);
    assert!(((u[1] - ustar) / ustar).abs() < 0.07);
    assert!(
        full[0].0 < 0.5 * ustar,
        "full integration should lock on the coarse mesh"
    );
    assert!(
        full[2].0 < 0.5 * ustar,
        "full integration should still lock at N=16"
    );
    assert!(md.iter().all(|m| m.1 < 1e-3));
}
