//! Real spherical harmonics (fully normalised, "4π" convention: the mean of
//! `Y_lm²` over the sphere is 1) and seeded random smooth fields built from
//! them. Used for the irregular radial surfaces and thickness fields.

use super::rng::SplitMix64;

/// Evaluate all real spherical harmonics up to degree `lmax` at the unit
/// direction `u` (global frame, polar angle from +z). Output index
/// `l*l + l + m` for `m = -l..=l`; `m > 0` ↔ `cos(mφ)`, `m < 0` ↔ `sin(|m|φ)`.
pub fn real_sh(u: [f64; 3], lmax: usize, out: &mut Vec<f64>) {
    let n = (lmax + 1) * (lmax + 1);
    out.clear();
    out.resize(n, 0.0);
    let ct = u[2].clamp(-1.0, 1.0);
    let rxy = (u[0] * u[0] + u[1] * u[1]).sqrt();
    let st = rxy;
    // cos(mφ), sin(mφ) by recurrence from (x, y)/ρ (no trig calls).
    let (c1, s1) = if rxy > 0.0 {
        (u[0] / rxy, u[1] / rxy)
    } else {
        (1.0, 0.0)
    };
    let mut cm = vec![1.0; lmax + 1];
    let mut sm = vec![0.0; lmax + 1];
    for m in 1..=lmax {
        cm[m] = cm[m - 1] * c1 - sm[m - 1] * s1;
        sm[m] = sm[m - 1] * c1 + cm[m - 1] * s1;
    }
    // Fully normalised associated Legendre functions P̄_lm (geodesy convention).
    let idx = |l: usize, m: usize| l * (l + 1) / 2 + m;
    let mut p = vec![0.0; (lmax + 1) * (lmax + 2) / 2];
    p[0] = 1.0;
    for m in 0..=lmax {
        if m > 0 {
            let f = if m == 1 {
                3.0f64.sqrt()
            } else {
                ((2 * m + 1) as f64 / (2 * m) as f64).sqrt()
            };
            p[idx(m, m)] = f * st * p[idx(m - 1, m - 1)];
        }
        if m < lmax {
            p[idx(m + 1, m)] = ((2 * m + 3) as f64).sqrt() * ct * p[idx(m, m)];
        }
        for l in m + 2..=lmax {
            let (lf, mf) = (l as f64, m as f64);
            let a = ((2.0 * lf - 1.0) * (2.0 * lf + 1.0) / ((lf - mf) * (lf + mf))).sqrt();
            let b = ((2.0 * lf + 1.0) * (lf + mf - 1.0) * (lf - mf - 1.0)
                / ((lf - mf) * (lf + mf) * (2.0 * lf - 3.0)))
                .sqrt();
            p[idx(l, m)] = a * ct * p[idx(l - 1, m)] - b * p[idx(l - 2, m)];
        }
    }
    for l in 0..=lmax {
        out[l * l + l] = p[idx(l, 0)];
        for m in 1..=l {
            out[l * l + l + m] = p[idx(l, m)] * cm[m];
            out[l * l + l - m] = p[idx(l, m)] * sm[m];
        }
    }
}

/// A smooth random scalar field on the sphere of directions:
/// `f(u) = Σ c_lm Y_lm(u)` over degrees `lmin..=lmax`, coefficients seeded
/// and scaled by `l^(-decay)`, normalised so the RMS of `f` over the whole
/// sphere is exactly 1 (by orthonormality, `Σ c² = 1`).
#[derive(Debug, Clone, PartialEq)]
pub struct ShField {
    /// Highest degree.
    pub lmax: usize,
    /// Coefficients indexed `l*l + l + m` (zero below `lmin`).
    pub coeffs: Vec<f64>,
}

impl ShField {
    /// Seeded random field with unit full-sphere RMS.
    pub fn random(seed: u64, lmin: usize, lmax: usize, decay: f64) -> Self {
        let mut rng = SplitMix64::new(seed);
        let mut coeffs = vec![0.0; (lmax + 1) * (lmax + 1)];
        for l in lmin..=lmax {
            let w = (l.max(1) as f64).powf(-decay);
            for m in 0..(2 * l + 1) {
                coeffs[l * l + m] = w * rng.next_normal();
            }
        }
        let s = coeffs.iter().map(|c| c * c).sum::<f64>().sqrt();
        if s > 0.0 {
            coeffs.iter_mut().for_each(|c| *c /= s);
        }
        Self { lmax, coeffs }
    }

    /// Field value at unit direction `u`.
    pub fn eval(&self, u: [f64; 3]) -> f64 {
        let mut y = Vec::new();
        real_sh(u, self.lmax, &mut y);
        y.iter().zip(&self.coeffs).map(|(a, b)| a * b).sum()
    }
}

/// `n` quasi-uniform unit directions (Fibonacci lattice), deterministic.
pub fn fibonacci_directions(n: usize) -> Vec<[f64; 3]> {
    let golden = std::f64::consts::PI * (3.0 - 5.0f64.sqrt());
    (0..n)
        .map(|i| {
            let z = 1.0 - (2.0 * i as f64 + 1.0) / n as f64;
            let r = (1.0 - z * z).max(0.0).sqrt();
            let (s, c) = (golden * i as f64).sin_cos();
            [r * c, r * s, z]
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sh_orthonormal_on_fibonacci_quadrature() {
        let dirs = fibonacci_directions(40_000);
        let lmax = 6;
        let n = (lmax + 1) * (lmax + 1);
        let mut gram = vec![0.0; n * n];
        let mut y = Vec::new();
        for d in &dirs {
            real_sh(*d, lmax, &mut y);
            for i in 0..n {
                for j in 0..n {
                    gram[i * n + j] += y[i] * y[j] / dirs.len() as f64;
                }
            }
        }
        for i in 0..n {
            for j in 0..n {
                let e = if i == j { 1.0 } else { 0.0 };
                assert!(
                    (gram[i * n + j] - e).abs() < 2e-3,
                    "({i},{j}) {}",
                    gram[i * n + j]
                );
            }
        }
    }

    #[test]
    fn known_low_order_values() {
        let mut y = Vec::new();
        let u = [0.6, 0.0, 0.8];
        real_sh(u, 2, &mut y);
        assert!((y[0] - 1.0).abs() < 1e-15);
        assert!((y[2] - 3.0f64.sqrt() * 0.8).abs() < 1e-15); // Y10 ∝ z
        assert!((y[3] - 3.0f64.sqrt() * 0.6).abs() < 1e-15); // Y11 ∝ x
        assert!((y[6] - 5.0f64.sqrt() * 0.5 * (3.0 * 0.64 - 1.0)).abs() < 1e-14);
    }

    #[test]
    fn random_field_has_unit_rms_and_is_seeded() {
        let f = ShField::random(9, 2, 8, 1.0);
        let g = ShField::random(9, 2, 8, 1.0);
        assert_eq!(f, g);
        let dirs = fibonacci_directions(20_000);
        let ms = dirs.iter().map(|d| f.eval(*d).powi(2)).sum::<f64>() / dirs.len() as f64;
        assert!((ms - 1.0).abs() < 0.01, "{ms}");
        assert_ne!(f, ShField::random(10, 2, 8, 1.0));
    }
}
