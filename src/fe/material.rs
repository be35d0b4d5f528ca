//! Hyperelastic material laws in the total-Lagrangian setting: strain energy
//! W(C), second Piola–Kirchhoff stress S = 2 ∂W/∂C and the material tangent
//! 𝔻 = 4 ∂²W/∂C∂C (Voigt 6×6, order 11, 22, 33, 12, 23, 13; tensor components,
//! to be paired with engineering shear strains).
//!
//! All moduli are multiplied by a per-element `scale` (1.0 unless the block
//! carries a modulus field), which is how a bone modulus E = k·BV/TV per
//! element is represented.

use nalgebra::{Matrix3, SMatrix};
use serde::{Deserialize, Serialize};

use super::FeError;

/// 6×6 material tangent in Voigt notation.
pub type Tangent6 = SMatrix<f64, 6, 6>;

/// Voigt index pairs, order 11, 22, 33, 12, 23, 13.
pub const VOIGT: [(usize, usize); 6] = [(0, 0), (1, 1), (2, 2), (0, 1), (1, 2), (0, 2)];

/// Default ratio K/G used by [`Material::nearly_incompressible_neo_hookean`]:
/// K = 1000·G, i.e. ν = (3K − 2G)/(6K + 2G) ≈ 0.4995. The volume error
/// |J − 1| then scales like p/K, i.e. about 1e-3 of the shear strain level.
pub const DEFAULT_PENALTY_RATIO: f64 = 1000.0;

/// A constitutive law. Moduli in any consistent unit system (MPa in docs).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub enum Material {
    /// Compressible (coupled) neo-Hookean, FEBio's "neo-Hookean":
    /// W = G/2 (I₁ − 3) − G ln J + λ/2 (ln J)², λ = K − 2G/3.
    /// Used for the knee cartilage (K = 16.67 MPa, G = 1.37 MPa).
    NeoHookean {
        /// Small-strain bulk modulus K.
        bulk_modulus: f64,
        /// Small-strain shear modulus G.
        shear_modulus: f64,
    },
    /// Neo-Hookean with uncoupled volumetric part (CalculiX/Abaqus NEO HOOKE):
    /// W = G/2 (Ī₁ − 3) + K/2 (J − 1)², Ī₁ = J^(−2/3) I₁. With a large K this
    /// is the penalty form of the incompressible law (hip: G = 13.6 MPa).
    /// Use with [`super::Formulation::MeanDilatation`] to avoid locking.
    NeoHookeanUncoupled {
        /// Shear modulus G (C10 = G/2).
        shear_modulus: f64,
        /// Penalty bulk modulus K (D1 = 2/K).
        bulk_modulus: f64,
    },
    /// St Venant–Kirchhoff, W = λ/2 (tr E)² + μ E:E, for bone (small strain).
    StVenantKirchhoff {
        /// Young's modulus E (multiplied by the per-element scale).
        youngs_modulus: f64,
        /// Poisson's ratio ν.
        poisson_ratio: f64,
    },
    /// Rigid part: every node of the block is tied to rigid body `body`
    /// (index into `Model::rigid_bodies`); the elements add no stiffness.
    Rigid {
        /// Index of the rigid body.
        body: usize,
    },
}

fn sym_identity_tensor(a: &Matrix3<f64>) -> Tangent6 {
    let mut d = Tangent6::zeros();
    for (p, &(i, j)) in VOIGT.iter().enumerate() {
        for (q, &(k, l)) in VOIGT.iter().enumerate() {
            d[(p, q)] = 0.5 * (a[(i, k)] * a[(j, l)] + a[(i, l)] * a[(j, k)]);
        }
    }
    d
}

fn outer(a: &Matrix3<f64>, b: &Matrix3<f64>) -> Tangent6 {
    let mut d = Tangent6::zeros();
    for (p, &(i, j)) in VOIGT.iter().enumerate() {
        for (q, &(k, l)) in VOIGT.iter().enumerate() {
            d[(p, q)] = a[(i, j)] * b[(k, l)];
        }
    }
    d
}

/// Volumetric energy U(J) = K/2 (J − 1)² and its first two derivatives.
fn vol_penalty(k: f64, j: f64) -> (f64, f64, f64) {
    (0.5 * k * (j - 1.0).powi(2), k * (j - 1.0), k)
}

impl Material {
    /// Nearly incompressible neo-Hookean with the default penalty
    /// K = [`DEFAULT_PENALTY_RATIO`]·G.
    pub fn nearly_incompressible_neo_hookean(shear_modulus: f64) -> Self {
        Material::NeoHookeanUncoupled {
            shear_modulus,
            bulk_modulus: DEFAULT_PENALTY_RATIO * shear_modulus,
        }
    }

    /// Checks that the parameters are finite and physically admissible.
    pub fn validate(&self) -> Result<(), FeError> {
        let bad = |m: &str| Err(FeError::InvalidMaterial(m.to_string()));
        match *self {
            Material::NeoHookean {
                bulk_modulus: k,
                shear_modulus: g,
            }
            | Material::NeoHookeanUncoupled {
                shear_modulus: g,
                bulk_modulus: k,
            } => {
                if !(g.is_finite() && k.is_finite() && g > 0.0 && k > 0.0) {
                    return bad("neo-Hookean needs finite G > 0 and K > 0");
                }
                if matches!(self, Material::NeoHookean { .. }) && k - 2.0 * g / 3.0 <= 0.0 {
                    return bad("coupled neo-Hookean needs lambda = K - 2G/3 > 0 (nu > 0)");
                }
                Ok(())
            }
            Material::StVenantKirchhoff {
                youngs_modulus: e,
                poisson_ratio: nu,
            } => {
                if !(e.is_finite() && e > 0.0 && nu.is_finite() && nu > -1.0 && nu < 0.5) {
                    return bad("St Venant-Kirchhoff needs E > 0 and -1 < nu < 0.5");
                }
                Ok(())
            }
            Material::Rigid { .. } => Ok(()),
        }
    }

    /// True when W = W_iso(C̄) + U(J) so that the mean-dilatation element applies.
    pub fn is_uncoupled(&self) -> bool {
        matches!(self, Material::NeoHookeanUncoupled { .. })
    }

    /// Strain energy density W(C) per reference volume (full law).
    pub fn energy(&self, c: &Matrix3<f64>, scale: f64) -> Result<f64, FeError> {
        let j = jacobian_from_c(c)?;
        Ok(match *self {
            Material::NeoHookean {
                bulk_modulus,
                shear_modulus,
            } => {
                let g = scale * shear_modulus;
                let lam = scale * (bulk_modulus - 2.0 * shear_modulus / 3.0);
                let lj = j.ln();
                0.5 * g * (c.trace() - 3.0) - g * lj + 0.5 * lam * lj * lj
            }
            Material::NeoHookeanUncoupled { .. } => {
                self.iso_energy(c, scale)? + self.vol_energy(j, scale).0
            }
            Material::StVenantKirchhoff {
                youngs_modulus,
                poisson_ratio: nu,
            } => {
                let (lam, mu) = lame(scale * youngs_modulus, nu);
                let e = 0.5 * (c - Matrix3::identity());
                0.5 * lam * e.trace().powi(2) + mu * e.component_mul(&e).sum()
            }
            Material::Rigid { .. } => 0.0,
        })
    }

    /// Full second Piola–Kirchhoff stress S and tangent 𝔻 at C.
    pub fn stress_tangent(
        &self,
        c: &Matrix3<f64>,
        scale: f64,
    ) -> Result<(Matrix3<f64>, Tangent6), FeError> {
        let j = jacobian_from_c(c)?;
        match *self {
            Material::NeoHookean {
                bulk_modulus,
                shear_modulus,
            } => {
                let g = scale * shear_modulus;
                let lam = scale * (bulk_modulus - 2.0 * shear_modulus / 3.0);
                let ci = inverse(c)?;
                let lj = j.ln();
                let s = g * (Matrix3::identity() - ci) + lam * lj * ci;
                let d = lam * outer(&ci, &ci) + 2.0 * (g - lam * lj) * sym_identity_tensor(&ci);
                Ok((s, d))
            }
            Material::NeoHookeanUncoupled { .. } => {
                let (si, di) = self.iso_stress_tangent(c, scale)?;
                let (_, up, upp) = self.vol_energy(j, scale);
                let ci = inverse(c)?;
                let s = si + up * j * ci;
                let d = di + (up * j + upp * j * j) * outer(&ci, &ci)
                    - 2.0 * up * j * sym_identity_tensor(&ci);
                Ok((s, d))
            }
            Material::StVenantKirchhoff {
                youngs_modulus,
                poisson_ratio: nu,
            } => {
                let (lam, mu) = lame(scale * youngs_modulus, nu);
                let i = Matrix3::identity();
                let e = 0.5 * (c - i);
                let s = lam * e.trace() * i + 2.0 * mu * e;
                let d = lam * outer(&i, &i) + 2.0 * mu * sym_identity_tensor(&i);
                Ok((s, d))
            }
            Material::Rigid { .. } => Ok((Matrix3::zeros(), Tangent6::zeros())),
        }
    }

    /// Isochoric energy W_iso(C) (uncoupled laws only; 0 otherwise).
    pub fn iso_energy(&self, c: &Matrix3<f64>, scale: f64) -> Result<f64, FeError> {
        let j = jacobian_from_c(c)?;
        Ok(match *self {
            Material::NeoHookeanUncoupled { shear_modulus, .. } => {
                0.5 * scale * shear_modulus * (j.powf(-2.0 / 3.0) * c.trace() - 3.0)
            }
            _ => 0.0,
        })
    }

    /// Isochoric stress and tangent (uncoupled laws only; zeros otherwise).
    pub fn iso_stress_tangent(
        &self,
        c: &Matrix3<f64>,
        scale: f64,
    ) -> Result<(Matrix3<f64>, Tangent6), FeError> {
        let j = jacobian_from_c(c)?;
        match *self {
            Material::NeoHookeanUncoupled { shear_modulus, .. } => {
                let g = scale * shear_modulus;
                let ci = inverse(c)?;
                let i = Matrix3::identity();
                let j23 = j.powf(-2.0 / 3.0);
                let i1 = c.trace();
                let s = g * j23 * (i - i1 / 3.0 * ci);
                let d = (2.0 * g / 3.0)
                    * j23
                    * (-outer(&i, &ci) - outer(&ci, &i)
                        + (i1 / 3.0) * outer(&ci, &ci)
                        + i1 * sym_identity_tensor(&ci));
                Ok((s, d))
            }
            _ => Ok((Matrix3::zeros(), Tangent6::zeros())),
        }
    }

    /// Volumetric energy U(J), U'(J), U''(J) (uncoupled laws only; zeros otherwise).
    pub fn vol_energy(&self, j: f64, scale: f64) -> (f64, f64, f64) {
        match *self {
            Material::NeoHookeanUncoupled { bulk_modulus, .. } => {
                vol_penalty(scale * bulk_modulus, j)
            }
            _ => (0.0, 0.0, 0.0),
        }
    }
}

/// Lamé constants from E and ν.
pub fn lame(e: f64, nu: f64) -> (f64, f64) {
    let lam = e * nu / ((1.0 + nu) * (1.0 - 2.0 * nu));
    let mu = e / (2.0 * (1.0 + nu));
    (lam, mu)
}

fn jacobian_from_c(c: &Matrix3<f64>) -> Result<f64, FeError> {
    let d = c.determinant();
    if !(d.is_finite() && d > 0.0) {
        return Err(FeError::InvertedElement {
            element: usize::MAX,
            jacobian: if d.is_finite() {
                d.max(0.0).sqrt()
            } else {
                f64::NAN
            },
        });
    }
    Ok(d.sqrt())
}

fn inverse(c: &Matrix3<f64>) -> Result<Matrix3<f64>, FeError> {
    c.try_inverse().ok_or(FeError::InvertedElement {
        element: usize::MAX,
        jacobian: 0.0,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn test_f() -> Matrix3<f64> {
        Matrix3::new(1.1, 0.2, -0.05, 0.03, 0.9, 0.1, -0.08, 0.04, 1.2)
    }

    fn materials() -> Vec<Material> {
        vec![
            Material::NeoHookean {
                bulk_modulus: 16.67,
                shear_modulus: 1.37,
            },
            Material::NeoHookeanUncoupled {
                shear_modulus: 13.6,
                bulk_modulus: 136.0,
            },
            Material::StVenantKirchhoff {
                youngs_modulus: 1000.0,
                poisson_ratio: 0.3,
            },
        ]
    }

    /// First Piola stress P = F S from the material routine.
    fn pk1(m: &Material, f: &Matrix3<f64>, full: bool) -> Matrix3<f64> {
        let c = f.transpose() * f;
        let s = if full {
            m.stress_tangent(&c, 0.7).unwrap().0
        } else {
            m.iso_stress_tangent(&c, 0.7).unwrap().0
        };
        f * s
    }

    /// 4th-order A_iJkL = ∂P_iJ/∂F_kL from S and 𝔻.
    fn a_tensor(
        m: &Material,
        f: &Matrix3<f64>,
        full: bool,
        i: usize,
        jj: usize,
        k: usize,
        l: usize,
    ) -> f64 {
        let c = f.transpose() * f;
        let (s, d) = if full {
            m.stress_tangent(&c, 0.7).unwrap()
        } else {
            m.iso_stress_tangent(&c, 0.7).unwrap()
        };
        let vidx = |a: usize, b: usize| {
            VOIGT
                .iter()
                .position(|&(x, y)| (x == a && y == b) || (x == b && y == a))
                .unwrap()
        };
        let mut v = if i == k { s[(jj, l)] } else { 0.0 };
        for ii in 0..3 {
            for kk in 0..3 {
                v += f[(i, ii)] * f[(k, kk)] * d[(vidx(ii, jj), vidx(kk, l))];
            }
        }
        v
    }

    #[test]
    fn stress_is_derivative_of_energy() {
        let f0 = test_f();
        for m in materials() {
            for full in [true, false] {
                if !full && !m.is_uncoupled() {
                    continue;
                }
                let w = |f: &Matrix3<f64>| {
                    let c = f.transpose() * f;
                    if full {
                        m.energy(&c, 0.7).unwrap()
                    } else {
                        m.iso_energy(&c, 0.7).unwrap()
                    }
                };
                let p = pk1(&m, &f0, full);
                let h = 1e-6;
                for i in 0..3 {
                    for j in 0..3 {
                        let mut fp = f0;
                        let mut fm = f0;
                        fp[(i, j)] += h;
                        fm[(i, j)] -= h;
                        let fd = (w(&fp) - w(&fm)) / (2.0 * h);
                        let tol = 1e-6 * (1.0 + p.abs().max());
                        assert!(
                            (fd - p[(i, j)]).abs() < tol,
                            "{m:?} full={full} P[{i}{j}] fd {fd} vs {}",
                            p[(i, j)]
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn tangent_is_derivative_of_stress() {
        let f0 = test_f();
        for m in materials() {
            for full in [true, false] {
                if !full && !m.is_uncoupled() {
                    continue;
                }
                let h = 1e-6;
                for k in 0..3 {
                    for l in 0..3 {
                        let mut fp = f0;
                        let mut fm = f0;
                        fp[(k, l)] += h;
                        fm[(k, l)] -= h;
                        let dp = (pk1(&m, &fp, full) - pk1(&m, &fm, full)) / (2.0 * h);
                        for i in 0..3 {
                            for j in 0..3 {
                                let a = a_tensor(&m, &f0, full, i, j, k, l);
                                assert!(
                                    (dp[(i, j)] - a).abs() < 1e-5 * (1.0 + a.abs()),
                                    "{m:?} full={full} A[{i}{j}{k}{l}] fd {} vs {a}",
                                    dp[(i, j)]
                                );
                            }
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn volumetric_derivatives() {
        let m = Material::nearly_incompressible_neo_hookean(2.0);
        let h = 1e-6;
        let j = 0.97;
        let (_, up, upp) = m.vol_energy(j, 1.0);
        let fd1 = (m.vol_energy(j + h, 1.0).0 - m.vol_energy(j - h, 1.0).0) / (2.0 * h);
        let fd2 = (m.vol_energy(j + h, 1.0).1 - m.vol_energy(j - h, 1.0).1) / (2.0 * h);
        assert!((fd1 - up).abs() < 1e-6 * up.abs().max(1.0));
        assert!((fd2 - upp).abs() < 1e-6 * upp.abs());
    }

    #[test]
    fn stress_free_reference_and_small_strain_moduli() {
        let i = Matrix3::identity();
        for m in materials() {
            let (s, d) = m.stress_tangent(&i, 1.0).unwrap();
            assert!(s.abs().max() < 1e-12, "{m:?}");
            // shear modulus = D[3][3] (tensor component 1212)
            let g = match m {
                Material::NeoHookean { shear_modulus, .. } => shear_modulus,
                Material::NeoHookeanUncoupled { shear_modulus, .. } => shear_modulus,
                Material::StVenantKirchhoff {
                    youngs_modulus,
                    poisson_ratio,
                } => youngs_modulus / (2.0 * (1.0 + poisson_ratio)),
                Material::Rigid { .. } => 0.0,
            };
            assert!((d[(3, 3)] - g).abs() < 1e-9 * g);
        }
    }

    #[test]
    fn invalid_parameters_are_rejected() {
        assert!(
            Material::NeoHookean {
                bulk_modulus: -1.0,
                shear_modulus: 1.0
            }
            .validate()
            .is_err()
        );
        assert!(
            Material::StVenantKirchhoff {
                youngs_modulus: 1.0,
                poisson_ratio: 0.5
            }
            .validate()
            .is_err()
        );
        let c = Matrix3::from_diagonal(&nalgebra::Vector3::new(1.0, 1.0, -1.0));
        assert!(
            Material::nearly_incompressible_neo_hookean(1.0)
                .energy(&c, 1.0)
                .is_err()
        );
    }
}
