//! Observed order of convergence of the displacement error in L2.
//!
//! Reference: Lamé's thick-walled cylinder under internal pressure, plane
//! strain (e.g. Timoshenko & Goodier, Theory of Elasticity, §28):
//! u_r(r) = (1 + ν) p a² / (E (b² − a²)) · [(1 − 2ν) r + b²/r].
//! Model: quarter annulus a = 1 mm, b = 2 mm, one element of thickness
//! 0.1 mm with u_z = 0 everywhere (plane strain), symmetry u_y = 0 on θ = 0
//! and u_x = 0 on θ = π/2, dead pressure p = 1e-3 MPa on r = a, St
//! Venant–Kirchhoff E = 1000 MPa, ν = 0.3. The load is tiny (strains ~1e-6)
//! so that geometric nonlinearity (relative size ~1e-6) is far below the
//! discretisation error. Meshes n_r × 2n_r × 1 for n_r = 2, 4, 8, 16 with
//! nodes on the exact circles.
//! Error: relative L2 norm ‖u_h − u‖/‖u‖ over the discrete domain with a
//! 3×3×3 Gauss rule. Expected: order 2 for trilinear elements; accepted
//! range for the two finest pairs: 1.8–2.2 (pre-asymptotic deviation).

#![allow(clippy::needless_range_loop)]

use arthro::fe::element::{HEX8_NODES, hex8_shape};
use arthro::fe::mesh::BoxMesh;
use arthro::fe::{
    ElementBlock, FacePressure, Formulation, Material, Model, PrescribedDisplacement, PressureKind,
    SolverSettings, solve,
};

const A: f64 = 1.0;
const B: f64 = 2.0;
const E: f64 = 1000.0;
const NU: f64 = 0.3;
const P: f64 = 1e-3;

fn exact(x: [f64; 3]) -> [f64; 3] {
    let r = (x[0] * x[0] + x[1] * x[1]).sqrt();
    let ur = (1.0 + NU) * P * A * A / (E * (B * B - A * A)) * ((1.0 - 2.0 * NU) * r + B * B / r);
    [ur * x[0] / r, ur * x[1] / r, 0.0]
}

fn l2_error(nr: usize) -> f64 {
    let nt = 2 * nr;
    let mesh = BoxMesh::with_map([nr, nt, 1], |i, j, k| {
        let r = A + (B - A) * i as f64 / nr as f64;
        let t = std::f64::consts::FRAC_PI_2 * j as f64 / nt as f64;
        [r * t.cos(), r * t.sin(), 0.1 * k as f64]
    });
    let mut model = Model {
        nodes: mesh.nodes.clone(),
        blocks: vec![ElementBlock {
            name: "cyl".into(),
            elements: mesh.elements.clone(),
            material: Material::StVenantKirchhoff {
                youngs_modulus: E,
                poisson_ratio: NU,
            },
            formulation: Formulation::Displacement,
            modulus_scale: None,
        }],
        ..Default::default()
    };
    for k in 0..=1 {
        for j in 0..=nt {
            for i in 0..=nr {
                let n = mesh.node(i, j, k);
                model.prescribed.push(PrescribedDisplacement {
                    node: n,
                    component: 2,
                    value: 0.0,
                });
                if j == 0 {
                    model.prescribed.push(PrescribedDisplacement {
                        node: n,
                        component: 1,
                        value: 0.0,
                    });
                }
                if j == nt {
                    model.prescribed.push(PrescribedDisplacement {
                        node: n,
                        component: 0,
                        value: 0.0,
                    });
                }
            }
        }
    }
    for j in 0..nt {
        // face S6 (ξ = −1) of the elements at i = 0 lies on r = a
        model.pressures.push(FacePressure {
            block: 0,
            element: mesh.element(0, j, 0),
            face: 5,
            pressure: P,
            kind: PressureKind::Dead,
        });
    }
    let sol = solve(&model, &SolverSettings::default(), None).unwrap_or_else(|e| panic!("{e}"));
    // 3-point Gauss–Legendre
    let g = [-(0.6f64).sqrt(), 0.0, (0.6f64).sqrt()];
    let w = [5.0 / 9.0, 8.0 / 9.0, 5.0 / 9.0];
    let (mut num, mut den) = (0.0, 0.0);
    for conn in &mesh.elements {
        for (a, &xa) in g.iter().enumerate() {
            for (b, &xb) in g.iter().enumerate() {
                for (c, &xc) in g.iter().enumerate() {
                    let xi = [xa, xb, xc];
                    let n = hex8_shape(xi);
                    // Jacobian by differentiating the map numerically-free: use analytic derivative
                    let mut jm = [[0.0; 3]; 3];
                    for (q, nd) in HEX8_NODES.iter().enumerate() {
                        let d = [
                            0.125 * nd[0] * (1.0 + nd[1] * xi[1]) * (1.0 + nd[2] * xi[2]),
                            0.125 * (1.0 + nd[0] * xi[0]) * nd[1] * (1.0 + nd[2] * xi[2]),
                            0.125 * (1.0 + nd[0] * xi[0]) * (1.0 + nd[1] * xi[1]) * nd[2],
                        ];
                        for r in 0..3 {
                            for s in 0..3 {
                                jm[r][s] += mesh.nodes[conn[q]][r] * d[s];
                            }
                        }
                    }
                    let det = jm[0][0] * (jm[1][1] * jm[2][2] - jm[1][2] * jm[2][1])
                        - jm[0][1] * (jm[1][0] * jm[2][2] - jm[1][2] * jm[2][0])
                        + jm[0][2] * (jm[1][0] * jm[2][1] - jm[1][1] * jm[2][0]);
                    let mut x = [0.0; 3];
                    let mut uh = [0.0; 3];
                    for q in 0..8 {
                        for r in 0..3 {
                            x[r] += n[q] * mesh.nodes[conn[q]][r];
                            uh[r] += n[q] * sol.displacements[conn[q]][r];
                        }
                    }
                    let ue = exact(x);
                    let wt = w[a] * w[b] * w[c] * det;
                    for r in 0..3 {
                        num += wt * (uh[r] - ue[r]).powi(2);
                        den += wt * ue[r].powi(2);
                    }
                }
            }
        }
    }
    (num / den).sqrt()
}

#[test]
fn lame_cylinder_l2_order_two() {
    let ns = [2usize, 4, 8, 16];
    let errs: Vec<f64> = ns.iter().map(|&n| l2_error(n)).collect();
    let mut orders = Vec::new();
    for k in 1..errs.len() {
        orders.push((errs[k - 1] / errs[k]).log2());
    }
    for (n, e) in ns.iter().zip(&errs) {
        println!("n_r = {n:2}: relative L2 error {e:.4e}");
    }
    println!("observed orders: {orders:?}");
    assert!(errs.windows(2).all(|w| w[1] < w[0]));
    for o in &orders[1..] {
        assert!((1.8..=2.2).contains(o), "order {o}");
    }
}
