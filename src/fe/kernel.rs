//! Element kernels: internal force, consistent tangent and energy of one
//! hexahedron (total-Lagrangian), and the follower-pressure face kernel.
//!
//! Mean dilatation (Q1/P0): the element energy is
//! Π_e = Σ_g W_iso(C_g) w_g J0_g + V U(θ), θ = v/V, with v the current
//! element volume. Its gradient and Hessian give
//! f_a = Σ_g F S_iso ∇₀N_a w J0 + U'(θ) ∂v/∂x_a,
//! K = K_iso + U''(θ)/V (∂v/∂x)(∂v/∂x)ᵀ + U'(θ) ∂²v/∂x∂x,
//! with ∂v/∂x_a = Σ_g J g_a w J0 and ∂²v/∂x_ai∂x_bj = Σ_g J (g_ai g_bj − g_aj g_bi) w J0,
//! g_a = F⁻ᵀ ∇₀N_a. Everything is a second derivative of one potential, so
//! the tangent is symmetric.

use nalgebra::{Matrix3, Vector3};

use super::FeError;
use super::element::{gauss_2x2x2, hex8_shape_derivs, quad4_shape};
use super::material::{Material, Tangent6, VOIGT};
use super::model::Formulation;

/// Output of the hexahedron kernel.
pub struct HexOutput {
    /// Internal force, `f[3a + i]`.
    pub f: [f64; 24],
    /// Tangent, row-major `k[(3a+i)*24 + 3b+j]` (empty when not requested).
    pub k: Vec<f64>,
    /// Stored energy of the element.
    pub energy: f64,
}

/// Element-averaged results.
pub struct HexStress {
    /// Volume-averaged Cauchy stress (Voigt 11, 22, 33, 12, 23, 13).
    pub cauchy: [f64; 6],
    /// Element volume ratio v/V.
    pub volume_ratio: f64,
}

struct GaussData {
    grad0: [[f64; 3]; 8],
    wdet: f64,
}

/// Reference gradients ∇₀N_a and weights at the 8 Gauss points.
fn reference_data(x0: &[[f64; 3]; 8]) -> Result<[GaussData; 8], FeError> {
    let gp = gauss_2x2x2();
    let mut out: [GaussData; 8] = std::array::from_fn(|_| GaussData {
        grad0: [[0.0; 3]; 8],
        wdet: 0.0,
    });
    for (g, o) in gp.iter().zip(out.iter_mut()) {
        let d = hex8_shape_derivs(*g);
        let mut j = Matrix3::<f64>::zeros();
        for a in 0..8 {
            for i in 0..3 {
                for k in 0..3 {
                    j[(i, k)] += x0[a][i] * d[a][k];
                }
            }
        }
        let det = j.determinant();
        if det.is_nan() || det <= 0.0 {
            return Err(FeError::InvertedElement {
                element: usize::MAX,
                jacobian: det,
            });
        }
        let jit = j.try_inverse().ok_or(FeError::InvertedElement {
            element: usize::MAX,
            jacobian: det,
        })?;
        // ∇₀N_a = J⁻ᵀ ∂N/∂ξ  →  component I: Σ_k jinv[k][I] d[a][k]
        for a in 0..8 {
            for ii in 0..3 {
                o.grad0[a][ii] = (0..3).map(|k| jit[(k, ii)] * d[a][k]).sum();
            }
        }
        o.wdet = det;
    }
    Ok(out)
}

fn deformation_gradient(x: &[[f64; 3]; 8], grad0: &[[f64; 3]; 8]) -> Matrix3<f64> {
    let mut f = Matrix3::zeros();
    for a in 0..8 {
        for i in 0..3 {
            for ii in 0..3 {
                f[(i, ii)] += x[a][i] * grad0[a][ii];
            }
        }
    }
    f
}

/// Internal force, tangent (if `want_k`) and energy of a hexahedron with
/// reference coordinates `x0` and current coordinates `x`.
pub fn hex8(
    x0: &[[f64; 3]; 8],
    x: &[[f64; 3]; 8],
    mat: &Material,
    form: Formulation,
    scale: f64,
    want_k: bool,
) -> Result<HexOutput, FeError> {
    let gd = reference_data(x0)?;
    let mut f = [0.0; 24];
    let mut k = if want_k { vec![0.0; 576] } else { Vec::new() };
    let mut energy = 0.0;
    let md = form == Formulation::MeanDilatation;
    // mean dilatation accumulators
    let mut vol0 = 0.0;
    let mut vol = 0.0;
    let mut dv = [0.0; 24];
    let mut spatial: Vec<([[f64; 3]; 8], f64)> = Vec::new();
    for g in gd.iter() {
        let fm = deformation_gradient(x, &g.grad0);
        let jac = fm.determinant();
        if (jac.is_nan() || jac <= 0.0) || !jac.is_finite() {
            return Err(FeError::InvertedElement {
                element: usize::MAX,
                jacobian: jac,
            });
        }
        let c = fm.transpose() * fm;
        let (s, d): (Matrix3<f64>, Tangent6) = if md {
            energy += mat.iso_energy(&c, scale)? * g.wdet;
            mat.iso_stress_tangent(&c, scale)?
        } else {
            energy += mat.energy(&c, scale)? * g.wdet;
            mat.stress_tangent(&c, scale)?
        };
        // P = F S ; f_a = P ∇₀N_a
        let p = fm * s;
        for a in 0..8 {
            for i in 0..3 {
                f[3 * a + i] += g.wdet * (0..3).map(|ii| p[(i, ii)] * g.grad0[a][ii]).sum::<f64>();
            }
        }
        if md {
            let finv_t = fm
                .try_inverse()
                .ok_or(FeError::InvertedElement {
                    element: usize::MAX,
                    jacobian: jac,
                })?
                .transpose();
            let mut ga = [[0.0; 3]; 8];
            for a in 0..8 {
                let v = finv_t * Vector3::from(g.grad0[a]);
                ga[a] = [v[0], v[1], v[2]];
                for i in 0..3 {
                    dv[3 * a + i] += jac * ga[a][i] * g.wdet;
                }
            }
            vol0 += g.wdet;
            vol += jac * g.wdet;
            if want_k {
                spatial.push((ga, jac * g.wdet));
            }
        }
        if want_k {
            // material part Bᵀ D B (B: 6×24, engineering shear rows) and
            // geometric part ∇₀N_a·S∇₀N_b δ_ij, upper triangle only (the
            // tangent is symmetric; the lower one is mirrored at the end)
            let mut bm = [[0.0f64; 24]; 6];
            for a in 0..8 {
                let gr = g.grad0[a];
                for (q, &(ii, jj)) in VOIGT.iter().enumerate() {
                    for kk in 0..3 {
                        bm[q][3 * a + kk] = if ii == jj {
                            fm[(kk, ii)] * gr[ii]
                        } else {
                            fm[(kk, ii)] * gr[jj] + fm[(kk, jj)] * gr[ii]
                        };
                    }
                }
            }
            let mut db = [[0.0f64; 24]; 6];
            for q in 0..6 {
                for r in 0..6 {
                    let dqr = d[(q, r)] * g.wdet;
                    if dqr != 0.0 {
                        for c in 0..24 {
                            db[q][c] += dqr * bm[r][c];
                        }
                    }
                }
            }
            for r in 0..24 {
                let row = &mut k[r * 24..r * 24 + 24];
                for q in 0..6 {
                    let b = bm[q][r];
                    if b != 0.0 {
                        for c in r..24 {
                            row[c] += b * db[q][c];
                        }
                    }
                }
            }
            let mut sg = [[0.0f64; 3]; 8];
            for (b, sgb) in sg.iter_mut().enumerate() {
                let v = s * Vector3::from(g.grad0[b]);
                *sgb = [v[0] * g.wdet, v[1] * g.wdet, v[2] * g.wdet];
            }
            for a in 0..8 {
                for bn in a..8 {
                    let geo: f64 = (0..3).map(|ii| g.grad0[a][ii] * sg[bn][ii]).sum();
                    for i in 0..3 {
                        let r = 3 * a + i;
                        let c = 3 * bn + i;
                        if c >= r {
                            k[r * 24 + c] += geo;
                        }
                    }
                }
            }
        }
    }
    if md {
        let theta = vol / vol0;
        let (u, up, upp) = mat.vol_energy(theta, scale);
        energy += vol0 * u;
        for (fi, dvi) in f.iter_mut().zip(dv.iter()) {
            *fi += up * dvi;
        }
        if want_k {
            let c1 = upp / vol0;
            for r in 0..24 {
                let cr = c1 * dv[r];
                for c in r..24 {
                    k[r * 24 + c] += cr * dv[c];
                }
            }
            for (ga, jw) in spatial.iter() {
                let w = up * jw;
                for a in 0..8 {
                    for bn in a..8 {
                        for i in 0..3 {
                            let r = 3 * a + i;
                            for j in 0..3 {
                                let c = 3 * bn + j;
                                if c >= r {
                                    k[r * 24 + c] +=
                                        w * (ga[a][i] * ga[bn][j] - ga[a][j] * ga[bn][i]);
                                }
                            }
                        }
                    }
                }
            }
        }
    }
    if want_k {
        for r in 1..24 {
            for c in 0..r {
                k[r * 24 + c] = k[c * 24 + r];
            }
        }
    }
    Ok(HexOutput { f, k, energy })
}

/// Projects the symmetric row-major `m`×`m` matrix `k` onto the positive
/// semidefinite cone (negative eigenvalues set to zero), for a projected
/// Newton step: a sum of such blocks is positive semidefinite, so with the
/// boundary conditions the assembled tangent is positive definite, its
/// Cholesky factorisation exists and −K⁻¹R descends the energy.
pub fn project_psd(k: &mut [f64], m: usize) {
    if m == 24 {
        project_24(k);
        return;
    }
    let a = nalgebra::DMatrix::from_row_slice(m, m, k);
    let a = 0.5 * (&a + a.transpose());
    let eig = nalgebra::SymmetricEigen::new(a);
    if eig.eigenvalues.iter().all(|&l| l >= 0.0) {
        return;
    }
    let q = &eig.eigenvectors;
    let lam = eig.eigenvalues.map(|l| l.max(0.0));
    let p = q * nalgebra::DMatrix::from_diagonal(&lam) * q.transpose();
    for r in 0..m {
        for c in 0..m {
            k[r * m + c] = p[(r, c)];
        }
    }
}

/// [`project_psd`] of the element tangent's size, on the stack.
fn project_24(k: &mut [f64]) {
    const M: usize = 24;
    let a = nalgebra::SMatrix::<f64, M, M>::from_row_slice(k);
    let a = 0.5 * (a + a.transpose());
    let eig = nalgebra::SymmetricEigen::new(a);
    if eig.eigenvalues.iter().all(|&l| l >= 0.0) {
        return;
    }
    let q = &eig.eigenvectors;
    let mut qs = *q;
    for (c, &l) in eig.eigenvalues.iter().enumerate() {
        qs.column_mut(c).scale_mut(l.max(0.0));
    }
    let p = qs * q.transpose();
    for r in 0..M {
        for c in 0..M {
            k[r * M + c] = p[(r, c)];
        }
    }
}

/// Volume-averaged Cauchy stress and volume ratio of a hexahedron.
pub fn hex8_stress(
    x0: &[[f64; 3]; 8],
    x: &[[f64; 3]; 8],
    mat: &Material,
    form: Formulation,
    scale: f64,
) -> Result<HexStress, FeError> {
    let gd = reference_data(x0)?;
    let md = form == Formulation::MeanDilatation;
    let mut vol0 = 0.0;
    let mut vol = 0.0;
    let mut sig = Matrix3::<f64>::zeros();
    for g in gd.iter() {
        let fm = deformation_gradient(x, &g.grad0);
        let jac = fm.determinant();
        if jac.is_nan() || jac <= 0.0 {
            return Err(FeError::InvertedElement {
                element: usize::MAX,
                jacobian: jac,
            });
        }
        let c = fm.transpose() * fm;
        let s = if md {
            mat.iso_stress_tangent(&c, scale)?.0
        } else {
            mat.stress_tangent(&c, scale)?.0
        };
        // σ j dV0 = F S Fᵀ dV0
        sig += fm * s * fm.transpose() * g.wdet;
        vol0 += g.wdet;
        vol += jac * g.wdet;
    }
    let theta = vol / vol0;
    let mut cauchy = sig / vol;
    if md {
        let (_, up, _) = mat.vol_energy(theta, scale);
        cauchy += Matrix3::identity() * up;
    }
    Ok(HexStress {
        cauchy: [
            cauchy[(0, 0)],
            cauchy[(1, 1)],
            cauchy[(2, 2)],
            cauchy[(0, 1)],
            cauchy[(1, 2)],
            cauchy[(0, 2)],
        ],
        volume_ratio: theta,
    })
}

/// Equivalent nodal forces of a uniform pressure `p` on a quadrilateral face
/// with nodes `x` (outward right-hand order) — force `f[3a+i]` *applied* to
/// the structure, f_a = −p ∫ N_a n da — and, if `want_k`, the symmetric
/// part of the load stiffness −∂f/∂x (row-major 12×12) for follower loads.
pub fn quad_pressure(x: &[[f64; 3]; 4], p: f64, want_k: bool) -> ([f64; 12], Vec<f64>) {
    let mut f = [0.0; 12];
    let mut k = if want_k { vec![0.0; 144] } else { Vec::new() };
    for &xi in &[-super::element::GAUSS2, super::element::GAUSS2] {
        for &eta in &[-super::element::GAUSS2, super::element::GAUSS2] {
            let (n, dxi, deta) = quad4_shape(xi, eta);
            let mut t1 = Vector3::zeros();
            let mut t2 = Vector3::zeros();
            for a in 0..4 {
                let xa = Vector3::from(x[a]);
                t1 += dxi[a] * xa;
                t2 += deta[a] * xa;
            }
            let nda = t1.cross(&t2); // area-weighted normal
            for a in 0..4 {
                for i in 0..3 {
                    f[3 * a + i] -= p * n[a] * nda[i];
                }
            }
            if want_k {
                // ∂(t1×t2)/∂x_b = dxi_b [−t2]× ... : d(t1×t2) = dt1×t2 + t1×dt2
                // = −[t2]× dt1 + [t1]× dt2 with dt1 = dxi_b dx_b, dt2 = deta_b dx_b
                let s1 = super::rigid::skew(&t1);
                let s2 = super::rigid::skew(&t2);
                for a in 0..4 {
                    for b in 0..4 {
                        let m = (-dxi[b]) * s2 + deta[b] * s1;
                        for i in 0..3 {
                            for j in 0..3 {
                                // stiffness of the residual r = f_int − f_ext: +p N_a ∂(nda)/∂x_b
                                k[(3 * a + i) * 12 + 3 * b + j] += p * n[a] * m[(i, j)];
                            }
                        }
                    }
                }
            }
        }
    }
    if want_k {
        for r in 0..12 {
            for c in r + 1..12 {
                let s = 0.5 * (k[r * 12 + c] + k[c * 12 + r]);
                k[r * 12 + c] = s;
                k[c * 12 + r] = s;
            }
        }
    }
    (f, k)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn distorted_hex() -> [[f64; 3]; 8] {
        [
            [0.0, 0.0, 0.0],
            [1.1, 0.05, 0.0],
            [1.0, 0.9, 0.1],
            [-0.1, 1.0, 0.0],
            [0.05, 0.0, 1.0],
            [1.0, 0.1, 1.2],
            [1.1, 1.0, 0.9],
            [0.0, 1.1, 1.0],
        ]
    }

    fn deformed(x0: &[[f64; 3]; 8]) -> [[f64; 3]; 8] {
        let mut x = *x0;
        for (a, p) in x.iter_mut().enumerate() {
            let s = a as f64;
            p[0] += 0.05 * (s * 0.7).sin() + 0.1 * p[1];
            p[1] += 0.04 * (s * 1.3).cos() - 0.05 * p[2];
            p[2] += -0.08 * p[2] + 0.02 * (s * 0.4).sin();
        }
        x
    }

    fn check_consistency(mat: Material, form: Formulation) {
        let x0 = distorted_hex();
        let x = deformed(&x0);
        let out = hex8(&x0, &x, &mat, form, 0.8, true).unwrap();
        let h = 1e-6;
        let mut kmax: f64 = 0.0;
        for v in &out.k {
            kmax = kmax.max(v.abs());
        }
        for b in 0..8 {
            for j in 0..3 {
                let mut xp = x;
                let mut xm = x;
                xp[b][j] += h;
                xm[b][j] -= h;
                let op = hex8(&x0, &xp, &mat, form, 0.8, false).unwrap();
                let om = hex8(&x0, &xm, &mat, form, 0.8, false).unwrap();
                // force = dE/dx
                let fd_e = (op.energy - om.energy) / (2.0 * h);
                assert!(
                    (fd_e - out.f[3 * b + j]).abs() < 1e-6 * (1.0 + kmax),
                    "{mat:?} {form:?} f[{b},{j}] fd {fd_e} vs {}",
                    out.f[3 * b + j]
                );
                for r in 0..24 {
                    let fd = (op.f[r] - om.f[r]) / (2.0 * h);
                    let kv = out.k[r * 24 + 3 * b + j];
                    assert!(
                        (fd - kv).abs() < 1e-6 * kmax,
                        "{mat:?} {form:?} K[{r},{}] fd {fd} vs {kv}",
                        3 * b + j
                    );
                }
            }
        }
        // symmetry
        for r in 0..24 {
            for c in 0..24 {
                assert!((out.k[r * 24 + c] - out.k[c * 24 + r]).abs() < 1e-10 * kmax);
            }
        }
    }

    #[test]
    fn hex_tangent_matches_finite_differences() {
        check_consistency(
            Material::NeoHookean {
                bulk_modulus: 16.67,
                shear_modulus: 1.37,
            },
            Formulation::Displacement,
        );
        check_consistency(
            Material::NeoHookeanUncoupled {
                shear_modulus: 1.0,
                bulk_modulus: 50.0,
            },
            Formulation::Displacement,
        );
        check_consistency(
            Material::NeoHookeanUncoupled {
                shear_modulus: 1.0,
                bulk_modulus: 50.0,
            },
            Formulation::MeanDilatation,
        );
        check_consistency(
            Material::StVenantKirchhoff {
                youngs_modulus: 100.0,
                poisson_ratio: 0.3,
            },
            Formulation::Displacement,
        );
    }

    #[test]
    fn rigid_rotation_is_stress_free() {
        let x0 = distorted_hex();
        let r = super::super::rigid::exp_map(&Vector3::new(0.3, 1.2, -0.4));
        let mut x = x0;
        for p in x.iter_mut() {
            let v = r * Vector3::from(*p) + Vector3::new(1.0, 2.0, 3.0);
            *p = [v[0], v[1], v[2]];
        }
        for form in [Formulation::Displacement, Formulation::MeanDilatation] {
            let m = Material::nearly_incompressible_neo_hookean(1.0);
            let o = hex8(&x0, &x, &m, form, 1.0, false).unwrap();
            assert!(o.f.iter().all(|v| v.abs() < 1e-10));
        }
    }

    #[test]
    fn inverted_element_is_an_error() {
        let x0 = distorted_hex();
        let mut x = x0;
        x[6] = [-1.0, -1.0, -1.0];
        let m = Material::nearly_incompressible_neo_hookean(1.0);
        assert!(matches!(
            hex8(&x0, &x, &m, Formulation::Displacement, 1.0, true),
            Err(FeError::InvertedElement { .. })
        ));
    }

    #[test]
    fn pressure_load_resultant_and_tangent() {
        let x = [
            [0.0, 0.0, 0.0],
            [2.0, 0.0, 0.1],
            [2.1, 1.0, 0.0],
            [0.0, 1.2, -0.1],
        ];
        let (f, k) = quad_pressure(&x, 3.0, true);
        // resultant = −p × (area vector) ; area vector of a planar-ish quad = ½ d1 × d2
        let d1 = Vector3::from(x[2]) - Vector3::from(x[0]);
        let d2 = Vector3::from(x[3]) - Vector3::from(x[1]);
        let av = 0.5 * d1.cross(&d2);
        for i in 0..3 {
            let s: f64 = (0..4).map(|a| f[3 * a + i]).sum();
            assert!((s + 3.0 * av[i]).abs() < 1e-12);
        }
        // symmetric part of −∂f/∂x by finite differences
        let h = 1e-6;
        let mut full = [0.0; 144];
        for b in 0..4 {
            for j in 0..3 {
                let mut xp = x;
                let mut xm = x;
                xp[b][j] += h;
                xm[b][j] -= h;
                let (fp, _) = quad_pressure(&xp, 3.0, false);
                let (fm, _) = quad_pressure(&xm, 3.0, false);
                for r in 0..12 {
                    full[r * 12 + 3 * b + j] = -(fp[r] - fm[r]) / (2.0 * h);
                }
            }
        }
        for r in 0..12 {
            for c in 0..12 {
                let s = 0.5 * (full[r * 12 + c] + full[c * 12 + r]);
                assert!((s - k[r * 12 + c]).abs() < 1e-6, "{r} {c}");
            }
        }
    }
}
