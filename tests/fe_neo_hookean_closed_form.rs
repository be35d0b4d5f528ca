//! Homogeneous uniaxial stretch/compression and simple shear of neo-Hookean
//! cubes against closed-form solutions.
//!
//! Reference (uniaxial): F = diag(a, a, λ) with lateral Cauchy stress 0.
//! Coupled law (FEBio neo-Hookean): σ = G/J (b − I) + λ_L ln J / J I, so
//! G(a² − 1) + λ_L ln(a²λ) = 0 gives a; nominal stress P₃₃ = [G(λ² − 1) + λ_L ln J]/λ.
//! Uncoupled law (CalculiX NEO HOOKE): σ = G J^(−5/3)(b − I₁/3 I) + K(J − 1) I,
//! σ₁₁ = 0 gives a; P₃₃ = J σ₃₃ / λ. The scalar equation for a is solved by
//! Newton to machine precision in the test.
//! Mesh: 2×2×2 unit cube, symmetry planes x = 0, y = 0, z = 0 (normal
//! component fixed), top face z = 1 prescribed u_z = λ − 1 for λ = 1.3 and
//! 0.7 (±30 %). FE quantities: lateral stretch at the corner node and the
//! top-face reaction sum = P₃₃·A₀ (A₀ = 1).
//! Reference (simple shear, γ = 0.5): x = X + γY on all boundary nodes;
//! coupled: σ₁₂ = Gγ, σ₁₁ = Gγ², σ₂₂ = σ₃₃ = 0; uncoupled (J = 1):
//! σ₁₂ = Gγ, σ₁₁ = 2Gγ²/3, σ₂₂ = σ₃₃ = −Gγ²/3.
//! Tolerance: 1e-8 relative — the FE solution is exact for homogeneous
//! deformation, so only Newton tolerance and round-off remain.

#![allow(clippy::needless_range_loop)]

use arthro::fe::mesh::BoxMesh;
use arthro::fe::{
    ElementBlock, Formulation, Material, Model, PrescribedDisplacement, SolverSettings, solve,
};

fn uniaxial_closed_form(m: &Material, lam: f64) -> (f64, f64) {
    // returns (lateral stretch a, nominal stress P33)
    let sig = |a: f64| -> (f64, f64) {
        match *m {
            Material::NeoHookean {
                bulk_modulus: k,
                shear_modulus: g,
            } => {
                let ll = k - 2.0 * g / 3.0;
                let j = a * a * lam;
                let s11 = (g * (a * a - 1.0) + ll * j.ln()) / j;
                let s33 = (g * (lam * lam - 1.0) + ll * j.ln()) / j;
                (s11, s33)
            }
            Material::NeoHookeanUncoupled {
                shear_modulus: g,
                bulk_modulus: k,
            } => {
                let j = a * a * lam;
                let i1 = 2.0 * a * a + lam * lam;
                let c = g * j.powf(-5.0 / 3.0);
                (
                    c * (a * a - i1 / 3.0) + k * (j - 1.0),
                    c * (lam * lam - i1 / 3.0) + k * (j - 1.0),
                )
            }
            _ => unreachable!(),
        }
    };
    let mut a = 1.0 / lam.sqrt();
    for _ in 0..100 {
        let h = 1e-7;
        let f = sig(a).0;
        let df = (sig(a + h).0 - sig(a - h).0) / (2.0 * h);
        let da = f / df;
        a -= da;
        if da.abs() < 1e-15 {
            break;
        }
    }
    let j = a * a * lam;
    (a, j * sig(a).1 / lam)
}

fn cube_model(m: &Material, form: Formulation) -> (BoxMesh, Model) {
    let mesh = BoxMesh::new([2, 2, 2], [1.0, 1.0, 1.0]);
    let model = Model {
        nodes: mesh.nodes.clone(),
        blocks: vec![ElementBlock {
            name: "cube".into(),
            elements: mesh.elements.clone(),
            material: m.clone(),
            formulation: form,
            modulus_scale: None,
        }],
        ..Default::default()
    };
    (mesh, model)
}

fn cases() -> Vec<(Material, Formulation)> {
    vec![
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
            Material::NeoHookeanUncoupled {
                shear_modulus: 13.6,
                bulk_modulus: 136.0,
            },
            Formulation::MeanDilatation,
        ),
        (
            Material::nearly_incompressible_neo_hookean(13.6),
            Formulation::MeanDilatation,
        ),
    ]
}

#[test]
fn uniaxial_stretch_and_compression() {
    for (m, form) in cases() {
        for lam in [1.3, 0.7] {
            let (mesh, mut model) = cube_model(&m, form);
            for axis in 0..3 {
                for n in mesh.nodes_where(axis, 0.0) {
                    model.prescribed.push(PrescribedDisplacement {
                        node: n,
                        component: axis,
                        value: 0.0,
                    });
                }
            }
            let top = mesh.nodes_where(2, 1.0);
            for &n in &top {
                model.prescribed.push(PrescribedDisplacement {
                    node: n,
                    component: 2,
                    value: lam - 1.0,
                });
            }
            let sol = solve(&model, &SolverSettings::default(), None).expect("converges");
            let (a, p33) = uniaxial_closed_form(&m, lam);
            let corner = mesh.node(2, 2, 2);
            let a_fe = 1.0 + sol.displacements[corner][0];
            let f_fe: f64 = top.iter().map(|&n| sol.reactions[n][2]).sum();
            let ea = (a_fe - a).abs() / a;
            let ep = (f_fe - p33).abs() / p33.abs();
            println!(
                "{m:?} {form:?} stretch {lam}: a {a_fe:.12} vs {a:.12} (rel {ea:.2e}), P33 {f_fe:.10} vs {p33:.10} (rel {ep:.2e}), steps {}",
                sol.history.steps.len()
            );
            assert!(
                ea < 1e-8 && ep < 1e-8,
                "{m:?} {form:?} {lam}: ea {ea:e} ep {ep:e}"
            );
        }
    }
}

#[test]
fn simple_shear_cauchy_stress() {
    let gamma = 0.5;
    for (m, form) in cases() {
        let (mesh, mut model) = cube_model(&m, form);
        for (n, x) in mesh.nodes.iter().enumerate() {
            let boundary = (0..3).any(|c| x[c].abs() < 1e-12 || (x[c] - 1.0).abs() < 1e-12);
            if boundary {
                let u = [gamma * x[1], 0.0, 0.0];
                for component in 0..3 {
                    model.prescribed.push(PrescribedDisplacement {
                        node: n,
                        component,
                        value: u[component],
                    });
                }
            }
        }
        let sol = solve(&model, &SolverSettings::default(), None).expect("converges");
        let (g, expected) = match m {
            Material::NeoHookean {
                shear_modulus: g, ..
            } => (g, [g * gamma * gamma, 0.0, 0.0, g * gamma]),
            Material::NeoHookeanUncoupled {
                shear_modulus: g, ..
            } => (
                g,
                [
                    2.0 * g * gamma * gamma / 3.0,
                    -g * gamma * gamma / 3.0,
                    -g * gamma * gamma / 3.0,
                    g * gamma,
                ],
            ),
            _ => unreachable!(),
        };
        for e in &sol.elements {
            let got = [e.cauchy[0], e.cauchy[1], e.cauchy[2], e.cauchy[3]];
            for k in 0..4 {
                assert!(
                    (got[k] - expected[k]).abs() < 1e-8 * g,
                    "{m:?} {form:?}: component {k} {} vs {}",
                    got[k],
                    expected[k]
                );
            }
            assert!(e.cauchy[4].abs() < 1e-8 * g && e.cauchy[5].abs() < 1e-8 * g);
            assert!((e.volume_ratio - 1.0).abs() < 1e-10);
        }
        println!(
            "{m:?} {form:?}: sigma12 = {} (G gamma = {})",
            sol.elements[0].cauchy[3],
            g * gamma
        );
    }
}
