//! The thin-layer indentation model shared by the thin-layer contact test
//! and the DEA-versus-FE test: a layer of thickness 1 bonded to a rigid
//! base (quarter model, symmetry planes x = 0 and y = 0), indented by a
//! rigid sphere whose centre is displaced by δ (see
//! `tests/contact_thin_layer.rs` for the derivation of the references).

use arthro::contact::{Augmentation, ContactParameters, Penalty, RigidSphere};
use arthro::fe::{Contribution, Formulation, Material, Model, SolverSettings, solve_with};

use super::*;

/// Result of one indentation (full-model force).
pub struct Layer {
    pub p: f64,
    pub radial: Vec<(f64, f64)>,
    pub delta: f64,
    pub r: f64,
    pub balance: [f64; 2],
}

/// Solves the indentation: layer `l` × `l` quarter, `n` × `n` × 4 elements.
pub fn run(
    material: Material,
    formulation: Formulation,
    l: f64,
    n: usize,
    r: f64,
    delta: f64,
    penalty_factor: f64,
) -> Layer {
    let h = 1.0;
    let mesh = tensor_mesh(
        &uniform(0.0, l, n),
        &uniform(0.0, l, n),
        &uniform(0.0, h, 4),
    );
    let mut m = Model::default();
    add_block(&mut m, &mesh, "layer", material, formulation);
    let base = mesh.nodes_where(2, 0.0);
    for &b in &base {
        m.fix_node(b);
    }
    for k in mesh.nodes_where(0, 0.0) {
        prescribe(&mut m, k, 0, 0.0);
    }
    for k in mesh.nodes_where(1, 0.0) {
        prescribe(&mut m, k, 1, 0.0);
    }
    let c = m.nodes.len();
    m.nodes.push([0.0, 0.0, h + r]);
    prescribe(&mut m, c, 0, 0.0);
    prescribe(&mut m, c, 1, 0.0);
    prescribe(&mut m, c, 2, -delta);
    let params = ContactParameters {
        penalty: Penalty::Scaled {
            factor: penalty_factor,
            modulus: None,
        },
        augmentation: Some(Augmentation {
            gap_tolerance: 1e-3 * delta,
            max_updates: 30,
        }),
        ..Default::default()
    };
    let sphere = RigidSphere::new(&m, &top_faces(&mesh, 0, 0), c, r, &params).unwrap();
    let extras: [&dyn Contribution; 1] = [&sphere];
    let t0 = std::time::Instant::now();
    let settings = SolverSettings {
        initial_step: 0.25,
        ..Default::default()
    };
    let sol = solve_with(&m, &settings, &extras, None).unwrap();
    let res = sphere.results(&m, &sol.displacements).unwrap();
    let p = -4.0 * res.total_force[2];
    let p_sphere = -4.0 * sol.reactions[c][2];
    let p_base: f64 = 4.0 * base.iter().map(|&b| sol.reactions[b][2]).sum::<f64>();
    println!(
        "{} elements: {} Newton iterations, {} steps, {} AL updates, {:.2} s; \
         P = {p:.5e} (sphere {p_sphere:.5e}, base {p_base:.5e}), max penetration {:.2e}",
        m.element_count(),
        sol.history.iterations.len(),
        sol.history.steps.len(),
        sphere.final_updates(),
        t0.elapsed().as_secs_f64(),
        res.max_penetration
    );
    let radial = res
        .slave
        .iter()
        .map(|s| {
            let x = m.nodes[s.node];
            ((x[0] * x[0] + x[1] * x[1]).sqrt(), s.pressure)
        })
        .collect();
    Layer {
        p,
        radial,
        delta,
        r,
        balance: [(p_sphere - p).abs() / p, (p_base - p).abs() / p],
    }
}

/// Least-squares fit of y = c0 + c1 r² over the samples (returns c0, c1).
pub fn fit_r2(samples: &[(f64, f64)]) -> (f64, f64) {
    let n = samples.len() as f64;
    let (mut sx, mut sy, mut sxx, mut sxy) = (0.0, 0.0, 0.0, 0.0);
    for &(r, y) in samples {
        let x = r * r;
        sx += x;
        sy += y;
        sxx += x * x;
        sxy += x * y;
    }
    let c1 = (n * sxy - sx * sy) / (n * sxx - sx * sx);
    ((sy - c1 * sx) / n, c1)
}

/// Largest radius of a node with positive pressure.
pub fn edge(l: &Layer) -> f64 {
    l.radial
        .iter()
        .filter(|s| s.1 > 0.0)
        .fold(0.0f64, |a, s| a.max(s.0))
}
