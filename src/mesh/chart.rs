//! Charts from the 2-D parameter plane to the sphere of directions about the
//! joint centre (azimuthal equidistant projection: parameter radius = polar
//! angle ψ from the chart pole in radians, parameter angle = azimuth φ).
//!
//! The frame `(e1, e2, pole)` is right-handed, so counter-clockwise cells in
//! the parameter plane are counter-clockwise seen from outside the sphere.

use crate::geometry::hip::{cross, dot, normalize};

/// Azimuthal-equidistant chart about `pole`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SphereChart {
    /// Unit pole (ψ = 0).
    pub pole: [f64; 3],
    /// Unit reference direction (φ = 0), ⟂ pole.
    pub e1: [f64; 3],
    /// `pole × e1` (φ = 90°).
    pub e2: [f64; 3],
}

impl SphereChart {
    /// Chart about `pole` with `φ = 0` towards the projection of `reference`
    /// (any direction not parallel to the pole).
    pub fn new(pole: [f64; 3], reference: [f64; 3]) -> Self {
        let pole = normalize(pole);
        let mut r = reference;
        let rp = dot(r, pole);
        if (dot(r, r).sqrt() - rp.abs()).abs() < 1e-9 {
            r = if pole[0].abs() < 0.9 {
                [1.0, 0.0, 0.0]
            } else {
                [0.0, 1.0, 0.0]
            };
        }
        let rp = dot(r, pole);
        let e1 = normalize([
            r[0] - rp * pole[0],
            r[1] - rp * pole[1],
            r[2] - rp * pole[2],
        ]);
        Self {
            pole,
            e1,
            e2: cross(pole, e1),
        }
    }

    /// Unit direction of the parameter point `x`.
    pub fn direction(&self, x: [f64; 2]) -> [f64; 3] {
        let psi = (x[0] * x[0] + x[1] * x[1]).sqrt();
        let (sp, cp) = psi.sin_cos();
        let (c, s) = if psi > 0.0 {
            (x[0] / psi, x[1] / psi)
        } else {
            (1.0, 0.0)
        };
        let (p, a, b) = (self.pole, self.e1, self.e2);
        normalize([
            cp * p[0] + sp * (c * a[0] + s * b[0]),
            cp * p[1] + sp * (c * a[1] + s * b[1]),
            cp * p[2] + sp * (c * a[2] + s * b[2]),
        ])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chart_maps_pole_and_angles() {
        let c = SphereChart::new([0.0, 0.0, 1.0], [1.0, 0.0, 0.0]);
        let d = c.direction([0.0, 0.0]);
        assert!((d[2] - 1.0).abs() < 1e-15);
        let d = c.direction([0.0, std::f64::consts::FRAC_PI_2]);
        assert!((d[1] - 1.0).abs() < 1e-15, "{d:?}");
        let c2 = SphereChart::new([0.0, 0.0, 1.0], [0.0, 0.0, 2.0]);
        assert!(dot(c2.e1, c2.pole).abs() < 1e-15);
    }
}
