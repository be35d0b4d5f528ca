//! Extension point for contact: a user-defined [`Contribution`] (here a
//! frictionless penalty contact of nodes against a rigid plane z = z₀)
//! adds residual and tangent terms whose sparsity pattern changes when the
//! active set changes; the solver must redo the symbolic factorisation
//! then and converge.
//! Reference: equilibrium of the whole body. Mesh: 2×2×2 cube (1 mm),
//! compressible neo-Hookean (K = 16.67, G = 1.37 MPa), bottom fixed, upward
//! nodal load 2 N total on the top nodes, ceiling at z₀ = 1.05 mm,
//! penalty k = 2000 N/mm per node. Expected: the top stops at the ceiling
//! (penetration ≤ F/k per node), support reactions + applied load +
//! contact forces = 0 to 1e-8 (relative), and more than one symbolic
//! factorisation (pattern changed when contact closed).

#![allow(clippy::needless_range_loop)]

use arthro::fe::mesh::BoxMesh;
use arthro::fe::{
    Contribution, ElementBlock, FeError, Formulation, LocalBlock, Material, Model, NodalForce,
    SolverSettings, StateView, solve_with,
};

struct Ceiling {
    nodes: Vec<usize>,
    z0: f64,
    k: f64,
}

impl Ceiling {
    fn force(&self, state: &StateView<'_>, n: usize) -> Option<f64> {
        let z = state.reference[n][2] + state.displacements[n][2];
        (z >= self.z0).then(|| -self.k * (z - self.z0))
    }
}

impl Contribution for Ceiling {
    fn assemble(
        &self,
        state: &StateView<'_>,
        want_tangent: bool,
        residual: &mut [f64],
        blocks: &mut Vec<LocalBlock>,
    ) -> Result<(), FeError> {
        for &n in &self.nodes {
            if let Some(f) = self.force(state, n) {
                residual[3 * n + 2] -= f;
                if want_tangent {
                    blocks.push(LocalBlock {
                        dofs: vec![3 * n + 2],
                        matrix: vec![self.k],
                    });
                }
            }
        }
        Ok(())
    }
}

#[test]
fn penalty_ceiling_contact_changes_pattern_and_balances() {
    let mesh = BoxMesh::new([2, 2, 2], [1.0, 1.0, 1.0]);
    let mut model = Model {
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
        model.fix_node(n);
    }
    let top = mesh.nodes_where(2, 1.0);
    let ftot = 2.0;
    for &n in &top {
        model.nodal_forces.push(NodalForce {
            node: n,
            force: [0.0, 0.0, ftot / top.len() as f64],
        });
    }
    let ceiling = Ceiling {
        nodes: top.clone(),
        z0: 1.05,
        k: 2000.0,
    };
    let sol = solve_with(
        &model,
        &SolverSettings {
            initial_step: 0.25,
            ..Default::default()
        },
        &[&ceiling],
        None,
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let view = StateView {
        reference: &model.nodes,
        displacements: &sol.displacements,
        load_factor: 1.0,
        rigid_translations: &[],
        rigid_rotations: &[],
    };

    let mut contact = 0.0;
    let mut zmax = f64::MIN;
    for &n in &top {
        if let Some(f) = ceiling.force(&view, n) {
            contact += f;
        }
        zmax = zmax.max(model.nodes[n][2] + sol.displacements[n][2]);
    }
    let support: f64 = mesh
        .nodes_where(2, 0.0)
        .iter()
        .map(|&n| sol.reactions[n][2])
        .sum();
    println!(
        "contact force {contact:.6} N, support reaction {support:.6} N, max z {zmax:.6} mm, symbolic factorisations {}, iterations {}",
        sol.history.symbolic_factorizations,
        sol.history.iterations.len()
    );
    assert!(zmax <= 1.05 + ftot / 2000.0 + 1e-12);
    assert!(contact < -0.1, "contact must carry load");
    assert!(
        (support + ftot + contact).abs() < 1e-8 * ftot,
        "balance {support} + {ftot} + {contact}"
    );
    assert!(sol.history.symbolic_factorizations >= 2);
}
