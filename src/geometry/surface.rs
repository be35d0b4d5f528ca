//! Star-shaped radial surfaces about the joint centre (the origin of the
//! anatomical frame, mm). Every surface is queried as `r(u)`: the distance
//! from the joint centre to the surface along the unit direction `u`. This is
//! what the mesher needs: nodes are placed at `r(u)·u` along fixed rays.

use std::sync::Arc;

use super::ssm::SsmFields;
pub use super::ssm::SsmLayer;

/// A radial surface `r(u)` about the joint centre.
#[derive(Debug, Clone, PartialEq)]
pub enum Surface {
    /// One layer of the synthetic subject-specific hip.
    Ssm {
        /// Shared field definition.
        fields: Arc<SsmFields>,
        /// Which layer.
        layer: SsmLayer,
    },
    /// Sphere with arbitrary centre (must contain the joint centre).
    Sphere {
        /// Centre (mm).
        centre: [f64; 3],
        /// Radius (mm).
        radius: f64,
    },
    /// Rotational conchoid `ρ = a + b cos θ` about `centre`, θ from `axis`.
    Conchoid {
        /// Centre (mm).
        centre: [f64; 3],
        /// Unit axis.
        axis: [f64; 3],
        /// Constant term (mm).
        a: f64,
        /// Cosine term (mm).
        b: f64,
    },
    /// A triangle sheet read from a segmentation (first crossing along the
    /// ray).
    Sheet(Arc<super::trimesh::sheet::Sheet>),
    /// `r(u) = base(u) + offset` (radial offset along the ray, mm).
    RadialOffset {
        /// Base surface.
        base: Box<Surface>,
        /// Signed offset (mm).
        offset: f64,
    },
    /// `surface` kept on one side of `limit` along every ray:
    /// `max(surface, limit)` (`above`) or `min(surface, limit)`.
    Clamped {
        /// The surface.
        surface: Box<Surface>,
        /// The surface it may not cross.
        limit: Box<Surface>,
        /// Kept outside `limit` (true) or inside it.
        above: bool,
    },
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

impl Surface {
    /// Distance (mm) from the joint centre to the surface along unit `u`.
    /// Returns NaN if the ray does not meet the surface (joint centre outside).
    pub fn radius(&self, u: [f64; 3]) -> f64 {
        match self {
            Surface::Ssm { fields, layer } => fields.radius(*layer, u),
            Surface::Sphere { centre, radius } => {
                let uc = dot(u, *centre);
                let disc = uc * uc - dot(*centre, *centre) + radius * radius;
                if disc < 0.0 {
                    f64::NAN
                } else {
                    uc + disc.sqrt()
                }
            }
            Surface::Conchoid { centre, axis, a, b } => conchoid_ray(u, *centre, *axis, *a, *b),
            Surface::Sheet(sheet) => sheet.radius(u),
            Surface::RadialOffset { base, offset } => base.radius(u) + offset,
            Surface::Clamped {
                surface,
                limit,
                above,
            } => {
                let (s, l) = (surface.radius(u), limit.radius(u));
                match (s.is_nan() || l.is_nan(), *above) {
                    (true, _) => s,
                    (false, true) => s.max(l),
                    (false, false) => s.min(l),
                }
            }
        }
    }
}

/// Ray–conchoid intersection by bisection on `g(r) = |p − c| − (a + b cos θ)`.
fn conchoid_ray(u: [f64; 3], c: [f64; 3], n: [f64; 3], a: f64, b: f64) -> f64 {
    let g = |r: f64| {
        let d = [r * u[0] - c[0], r * u[1] - c[1], r * u[2] - c[2]];
        let l = dot(d, d).sqrt();
        if l == 0.0 {
            return -(a - b.abs());
        }
        l - a - b * dot(d, n) / l
    };
    let mut lo = 0.0;
    let mut hi = dot(c, c).sqrt() + a.abs() + b.abs() + 1.0;
    if g(lo) >= 0.0 || g(hi) <= 0.0 {
        return f64::NAN;
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if g(mid) < 0.0 { lo = mid } else { hi = mid }
    }
    0.5 * (lo + hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clamped_surfaces_stay_on_their_side_of_the_limit() {
        let sphere = |r: f64| Surface::Sphere {
            centre: [0.0, 0.0, 0.5],
            radius: r,
        };
        let above = Surface::Clamped {
            surface: Box::new(sphere(25.0)),
            limit: Box::new(Surface::RadialOffset {
                base: Box::new(sphere(24.9)),
                offset: 0.3,
            }),
            above: true,
        };
        let below = Surface::Clamped {
            surface: Box::new(sphere(25.0)),
            limit: Box::new(sphere(25.2)),
            above: false,
        };
        for u in [[0.0, 0.0, 1.0], [0.6, 0.0, 0.8], [0.0, -1.0, 0.0]] {
            let (s, b) = (sphere(25.0).radius(u), sphere(24.9).radius(u));
            assert_eq!(above.radius(u), s.max(b + 0.3));
            assert!(above.radius(u) - b >= 0.3 - 1e-12);
            assert_eq!(below.radius(u), s.min(sphere(25.2).radius(u)));
        }
        // a limit the ray misses leaves the surface as it is
        let missed = Surface::Clamped {
            surface: Box::new(sphere(25.0)),
            limit: Box::new(Surface::Sphere {
                centre: [100.0, 0.0, 0.0],
                radius: 1.0,
            }),
            above: true,
        };
        assert_eq!(
            missed.radius([0.0, 0.0, 1.0]),
            sphere(25.0).radius([0.0, 0.0, 1.0])
        );
    }

    #[test]
    fn sphere_and_conchoid_rays() {
        let s = Surface::Sphere {
            centre: [0.5, -0.3, 0.2],
            radius: 25.0,
        };
        let u = [0.0, 0.6, 0.8];
        let r = s.radius(u);
        let p = [r * u[0] - 0.5, r * u[1] + 0.3, r * u[2] - 0.2];
        assert!((dot(p, p).sqrt() - 25.0).abs() < 1e-12);
        let c = Surface::Conchoid {
            centre: [0.0, 0.0, -2.0],
            axis: [0.0, 0.0, 1.0],
            a: 24.0,
            b: 3.0,
        };
        let r = c.radius([0.0, 0.0, 1.0]);
        assert!((r - 25.0).abs() < 1e-12, "{r}");
        let o = Surface::RadialOffset {
            base: Box::new(c),
            offset: 1.5,
        };
        assert!((o.radius([0.0, 0.0, 1.0]) - 26.5).abs() < 1e-12);
        let out = Surface::Sphere {
            centre: [100.0, 0.0, 0.0],
            radius: 1.0,
        };
        assert!(out.radius([0.0, 0.0, 1.0]).is_nan());
    }
}
