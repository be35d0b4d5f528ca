//! Charts: maps from the 2-D parameter plane to 3-D *rays* along which the
//! extruder places its node layers.
//!
//! * [`SphereChart`]: rays from a centre through the sphere of directions
//!   (azimuthal equidistant projection: parameter radius = polar angle ψ from
//!   the chart pole in radians, parameter angle = azimuth φ). Hip.
//! * [`PlaneChart`]: parallel rays along the normal of a plane (parameter
//!   coordinates in mm). For flat-ish patches such as knee plateaus/grafts.
//!
//! Both frames are right-handed, so counter-clockwise parameter cells are
//! counter-clockwise seen from the side the rays point to, which gives
//! positive hex Jacobians when extruding towards increasing ray distance.

use crate::geometry::hip::{cross, dot, normalize};

/// A ray of a chart: node layers sit at `origin + s·dir`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ray {
    /// The parameter-plane point the ray belongs to.
    pub param: [f64; 2],
    /// Ray origin (mm).
    pub origin: [f64; 3],
    /// Unit direction.
    pub dir: [f64; 3],
}

impl Ray {
    /// Point at distance `s` (mm) along the ray.
    pub fn at(&self, s: f64) -> [f64; 3] {
        [
            self.origin[0] + s * self.dir[0],
            self.origin[1] + s * self.dir[1],
            self.origin[2] + s * self.dir[2],
        ]
    }
}

/// Map from the parameter plane to rays.
pub trait Chart {
    /// Ray of parameter point `x`.
    fn ray(&self, x: [f64; 2]) -> Ray;
}

impl Chart for SphereChart {
    fn ray(&self, x: [f64; 2]) -> Ray {
        Ray {
            param: x,
            origin: self.centre,
            dir: self.direction(x),
        }
    }
}

/// Planar chart: `x ↦ origin + x0·e1 + x1·e2`, rays along `normal = e1 × e2`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlaneChart {
    /// Plane origin (mm).
    pub origin: [f64; 3],
    /// Unit in-plane axis 1.
    pub e1: [f64; 3],
    /// Unit in-plane axis 2 (⟂ e1).
    pub e2: [f64; 3],
    /// `e1 × e2`.
    pub normal: [f64; 3],
}

impl PlaneChart {
    /// Plane through `origin` with unit `normal`, `e1` towards the projection
    /// of `reference`.
    pub fn new(origin: [f64; 3], normal: [f64; 3], reference: [f64; 3]) -> Self {
        let s = SphereChart::new(origin, normal, reference);
        Self {
            origin,
            e1: s.e1,
            e2: s.e2,
            normal: s.pole,
        }
    }
}

impl Chart for PlaneChart {
    fn ray(&self, x: [f64; 2]) -> Ray {
        let (o, a, b) = (self.origin, self.e1, self.e2);
        Ray {
            param: x,
            origin: [
                o[0] + x[0] * a[0] + x[1] * b[0],
                o[1] + x[0] * a[1] + x[1] * b[1],
                o[2] + x[0] * a[2] + x[1] * b[2],
            ],
            dir: self.normal,
        }
    }
}

/// Azimuthal-equidistant chart about `pole`, rays from `centre`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SphereChart {
    /// Ray origin (mm); the joint centre for the hip.
    pub centre: [f64; 3],
    /// Unit pole (ψ = 0).
    pub pole: [f64; 3],
    /// Unit reference direction (φ = 0), ⟂ pole.
    pub e1: [f64; 3],
    /// `pole × e1` (φ = 90°).
    pub e2: [f64; 3],
}

impl SphereChart {
    /// Chart about `pole` (rays from `centre`) with `φ = 0` towards the
    /// projection of `reference` (any direction not parallel to the pole).
    pub fn new(centre: [f64; 3], pole: [f64; 3], reference: [f64; 3]) -> Self {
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
            centre,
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
        let c = SphereChart::new([0.0; 3], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]);
        let d = c.direction([0.0, 0.0]);
        assert!((d[2] - 1.0).abs() < 1e-15);
        let d = c.direction([0.0, std::f64::consts::FRAC_PI_2]);
        assert!((d[1] - 1.0).abs() < 1e-15, "{d:?}");
        let c2 = SphereChart::new([0.0; 3], [0.0, 0.0, 1.0], [0.0, 0.0, 2.0]);
        assert!(dot(c2.e1, c2.pole).abs() < 1e-15);
        let p = PlaneChart::new([1.0, 2.0, 3.0], [0.0, 0.0, 2.0], [1.0, 0.0, 0.0]);
        let r = p.ray([0.5, -1.0]);
        assert_eq!(r.origin, [1.5, 1.0, 3.0]);
        assert_eq!(r.at(2.0), [1.5, 1.0, 5.0]);
    }
}
