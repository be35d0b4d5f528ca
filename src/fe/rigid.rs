//! Finite rotations for rigid bodies: exponential map (Rodrigues), its
//! inverse, and the skew operator.
//!
//! Rigid body rotations are updated multiplicatively, R ← exp(Δω) R, with
//! Δω the *spatial* incremental rotation solved for by Newton. This avoids
//! the singularities of additive rotation-vector updates for large angles.

use nalgebra::{Matrix3, Vector3};

/// Skew-symmetric matrix `[a]×` with `[a]× b = a × b`.
pub fn skew(a: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -a[2], a[1], a[2], 0.0, -a[0], -a[1], a[0], 0.0)
}

/// Rotation matrix `exp([θ]×)` by Rodrigues' formula (series near θ = 0).
pub fn exp_map(theta: &Vector3<f64>) -> Matrix3<f64> {
    let t2 = theta.norm_squared();
    let k = skew(theta);
    let (a, b) = if t2 < 1e-12 {
        (1.0 - t2 / 6.0, 0.5 - t2 / 24.0)
    } else {
        let t = t2.sqrt();
        (t.sin() / t, (1.0 - t.cos()) / t2)
    };
    Matrix3::identity() + a * k + b * k * k
}

/// Rotation vector θ with `exp([θ]×) = R`, |θ| ≤ π.
pub fn log_map(r: &Matrix3<f64>) -> Vector3<f64> {
    let c = ((r.trace() - 1.0) * 0.5).clamp(-1.0, 1.0);
    let angle = c.acos();
    let w = Vector3::new(
        r[(2, 1)] - r[(1, 2)],
        r[(0, 2)] - r[(2, 0)],
        r[(1, 0)] - r[(0, 1)],
    );
    if angle < 1e-6 {
        return 0.5 * w;
    }
    if std::f64::consts::PI - angle < 1e-6 {
        // axis from the symmetric part: R ≈ 2 n nᵀ − I
        let m = (r + Matrix3::identity()) * 0.5;
        let mut best = 0;
        for i in 1..3 {
            if m[(i, i)] > m[(best, best)] {
                best = i;
            }
        }
        let mut n = m.column(best).into_owned();
        n /= n.norm();
        return angle * n;
    }
    w * (angle / (2.0 * angle.sin()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exp_log_roundtrip_and_orthogonality() {
        for th in [
            Vector3::new(0.0, 0.0, 0.0),
            Vector3::new(1e-9, -2e-9, 0.0),
            Vector3::new(0.3, -0.2, 0.9),
            Vector3::new(2.5, 0.1, -0.4),
        ] {
            let r = exp_map(&th);
            assert!((r.transpose() * r - Matrix3::identity()).abs().max() < 1e-14);
            assert!((r.determinant() - 1.0).abs() < 1e-14);
            assert!((log_map(&r) - th).norm() < 1e-10);
        }
    }

    #[test]
    fn exp_derivative_is_spin() {
        // d/dε exp(ε w) R at ε = 0 equals [w]× R
        let w = Vector3::new(0.2, -0.5, 0.3);
        let r = exp_map(&Vector3::new(0.4, 0.1, -0.7));
        let h = 1e-7;
        let d = (exp_map(&(h * w)) * r - exp_map(&(-h * w)) * r) / (2.0 * h);
        assert!((d - skew(&w) * r).abs().max() < 1e-8);
    }
}
