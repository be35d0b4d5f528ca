//! Discrete-element analysis (DEA): rigid bones, cartilage as independent
//! compressive springs — the screening model of Genda et al. and Yoshida et
//! al. for the hip.
//!
//! Each facet of the contact surface carries a spring normal to it. A facet
//! whose point penetrates the rigid indenter by δ > 0 carries the pressure
//! p = M δ / h, where h is the cartilage thickness behind it (both layers, in
//! series) and M the constrained (confined-compression) modulus of the
//! layer, M = K + 4G/3 — the elastic-foundation model. Equilibrium of the
//! rigid indenter (translation only) under the applied force is solved by
//! Newton's method on its three translations.
//!
//! The model holds for thin, compressible layers, where lateral coupling
//! through the cartilage is small; it becomes wrong as ν → 0.5, where M → ∞
//! while a real incompressible layer still deforms by shear (bulging): DEA
//! then over-predicts peak pressure and under-predicts contact area.
//!
//! Units: any consistent system (arthro uses mm, N, MPa).

pub mod knee;

use serde::{Deserialize, Serialize};

/// One spring: a facet of the contact surface.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Facet {
    /// Facet centre, reference position (fixed bone side).
    pub centre: [f64; 3],
    /// Facet area.
    pub area: f64,
    /// Unit normal pointing from the fixed surface towards the indenter;
    /// the spring force on the indenter acts along it.
    pub normal: [f64; 3],
    /// Spring stiffness per area, M / h.
    pub stiffness: f64,
}

/// A rigid indenter: the signed distance of a point to its surface (positive
/// outside, negative inside) when it is translated by `u`.
pub trait Indenter: Sync {
    /// Signed distance of `x` from the surface of the indenter moved by `u`.
    fn signed_distance(&self, x: [f64; 3], u: [f64; 3]) -> f64;
}

/// A rigid sphere.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SphereIndenter {
    /// Centre before translation.
    pub centre: [f64; 3],
    /// Radius.
    pub radius: f64,
}

impl Indenter for SphereIndenter {
    fn signed_distance(&self, x: [f64; 3], u: [f64; 3]) -> f64 {
        let d = sub(x, add(self.centre, u));
        norm(d) - self.radius
    }
}

/// Why a DEA solve failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DeaError {
    /// No facets, non-finite or non-positive inputs.
    #[error("invalid DEA input: {0}")]
    Invalid(String),
    /// The indenter never touches the springs along the load direction
    /// (the travel tried, mm: the facets' bounding size).
    #[error(
        "no contact within {0:.1} mm of travel along the load direction (the cartilage's bounding size): the load does not press the two surfaces together"
    )]
    NoContact(f64),
    /// Newton did not converge.
    #[error(
        "DEA Newton did not converge in {iterations} iterations (force residual {residual:.3e})"
    )]
    NoConvergence {
        /// Iterations used.
        iterations: usize,
        /// Last force residual norm.
        residual: f64,
    },
}

/// The DEA result.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DeaSolution {
    /// Translation of the indenter.
    pub translation: [f64; 3],
    /// Pressure on each facet (0 where out of contact).
    pub pressure: Vec<f64>,
    /// Penetration of each facet (negative: gap).
    pub penetration: Vec<f64>,
    /// Total spring force on the indenter.
    pub contact_force: [f64; 3],
    /// Newton iterations.
    pub iterations: usize,
    /// Final residual |F_contact + F_applied|.
    pub residual: f64,
}

/// Solve the equilibrium of a rigid indenter pushed by `force` onto the
/// springs. `tolerance` is relative to |force|.
pub fn solve(
    facets: &[Facet],
    indenter: &dyn Indenter,
    force: [f64; 3],
    tolerance: f64,
) -> Result<DeaSolution, DeaError> {
    if facets.is_empty() {
        return Err(DeaError::Invalid("no facets".into()));
    }
    let load = norm(force);
    if !(load.is_finite() && load > 0.0) {
        return Err(DeaError::Invalid(
            "the applied force must be finite and non-zero".into(),
        ));
    }
    for (i, f) in facets.iter().enumerate() {
        let finite = f.centre.iter().chain(&f.normal).all(|x| x.is_finite());
        let positive =
            f.area > 0.0 && f.stiffness > 0.0 && f.area.is_finite() && f.stiffness.is_finite();
        if !(finite && positive) {
            return Err(DeaError::Invalid(format!(
                "facet {i} has a non-finite or non-positive value"
            )));
        }
    }
    let dir = scale(force, 1.0 / load);
    // Contact force and tangent at translation u (sums in facet order: deterministic).
    let eval = |u: [f64; 3]| {
        let mut f = [0.0; 3];
        let mut k = [[0.0; 3]; 3];
        let mut pen = Vec::with_capacity(facets.len());
        for fc in facets {
            let d = -indenter.signed_distance(fc.centre, u);
            pen.push(d);
            if d > 0.0 {
                let p = fc.stiffness * d;
                // d(penetration)/du = −n for a facet facing the indenter,
                // so the tangent is Σ k A n nᵀ.
                for (a, row) in k.iter_mut().enumerate() {
                    f[a] += p * fc.area * fc.normal[a];
                    for (b, kab) in row.iter_mut().enumerate() {
                        *kab += fc.stiffness * fc.area * fc.normal[a] * fc.normal[b];
                    }
                }
            }
        }
        (f, k, pen)
    };
    let residual = |u: [f64; 3]| {
        let (f, _, _) = eval(u);
        add(f, force)
    };
    // Pre-contact: move along the load until the springs carry the load
    // component along it (bisection on t, no tuning needed).
    let along = |t: f64| -dot(eval(scale(dir, t)).0, dir);
    let mut hi = 1e-3 * bounding_size(facets).max(1e-12);
    let limit = bounding_size(facets);
    while along(hi) < load {
        hi *= 2.0;
        if hi > limit {
            return Err(DeaError::NoContact(limit));
        }
    }
    let mut lo = if along(0.0) >= load { -hi } else { 0.0 };
    while along(lo) > load {
        lo -= hi;
        if lo < -limit {
            return Err(DeaError::NoContact(limit));
        }
    }
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if along(mid) < load {
            lo = mid
        } else {
            hi = mid
        }
    }
    let mut u = scale(dir, 0.5 * (lo + hi));
    // Newton on the full translation, with a backtracking line search.
    let tol = tolerance * load;
    for it in 0..100 {
        let (f, k, _) = eval(u);
        let r = add(f, force);
        let rn = norm(r);
        if rn <= tol {
            let (f, _, pen) = eval(u);
            let pressure = facets
                .iter()
                .zip(&pen)
                .map(|(fc, d)| if *d > 0.0 { fc.stiffness * d } else { 0.0 })
                .collect();
            return Ok(DeaSolution {
                translation: u,
                pressure,
                penetration: pen,
                contact_force: f,
                iterations: it,
                residual: rn,
            });
        }
        // r(u) = f(u) + F; df/du = −K (springs push back as u goes in).
        let Some(du) = solve3(k, r) else {
            return Err(DeaError::NoConvergence {
                iterations: it,
                residual: rn,
            });
        };
        let mut eta = 1.0;
        loop {
            let trial = add(u, scale(du, eta));
            if norm(residual(trial)) < rn || eta < 1e-6 {
                u = trial;
                break;
            }
            eta *= 0.5;
        }
    }
    Err(DeaError::NoConvergence {
        iterations: 100,
        residual: norm(residual(u)),
    })
}

fn bounding_size(facets: &[Facet]) -> f64 {
    let mut lo = [f64::MAX; 3];
    let mut hi = [f64::MIN; 3];
    for f in facets {
        for a in 0..3 {
            lo[a] = lo[a].min(f.centre[a]);
            hi[a] = hi[a].max(f.centre[a]);
        }
    }
    norm(sub(hi, lo))
}

/// Solve the 3×3 system K x = r (None when singular). A relative
/// regularisation of 1e-10·tr K keeps directions without stiffness (a flat
/// layer has none sideways) from making it singular; it does not change the
/// converged answer, which is judged by the residual alone.
fn solve3(k: [[f64; 3]; 3], r: [f64; 3]) -> Option<[f64; 3]> {
    let tr = k[0][0] + k[1][1] + k[2][2];
    let m = nalgebra::Matrix3::from_fn(|i, j| k[i][j] + if i == j { 1e-10 * tr } else { 0.0 });

    let v = nalgebra::Vector3::new(r[0], r[1], r[2]);
    let x = m.lu().solve(&v)?;
    x.iter().all(|c| c.is_finite()).then(|| [x[0], x[1], x[2]])
}

fn add(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn scale(a: [f64; 3], s: f64) -> [f64; 3] {
    [a[0] * s, a[1] * s, a[2] * s]
}
fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn norm(a: [f64; 3]) -> f64 {
    dot(a, a).sqrt()
}

/// Constrained (confined-compression) modulus M = K + 4G/3 of a layer.
pub fn constrained_modulus(bulk: f64, shear: f64) -> f64 {
    bulk + 4.0 * shear / 3.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flat_springs_under_a_flat_load_share_it_evenly() {
        // A flat indenter on flat springs: every facet gets the same pressure.
        let facets: Vec<Facet> = (0..10)
            .flat_map(|i| (0..10).map(move |j| (i, j)))
            .map(|(i, j)| Facet {
                centre: [i as f64 * 0.1 - 0.45, j as f64 * 0.1 - 0.45, 0.0],
                area: 0.01,
                normal: [0.0, 0.0, 1.0],
                stiffness: 100.0,
            })
            .collect();
        struct Plane;
        impl Indenter for Plane {
            fn signed_distance(&self, x: [f64; 3], u: [f64; 3]) -> f64 {
                0.5 + u[2] - x[2]
            }
        }
        let s = solve(&facets, &Plane, [0.0, 0.0, -1.0], 1e-12).unwrap();
        let p0 = s.pressure[0];
        assert!(s.pressure.iter().all(|p| (p - p0).abs() < 1e-12));
        assert!((p0 - 1.0).abs() < 1e-10, "{p0}");
        assert!((s.contact_force[2] - 1.0).abs() < 1e-9);
    }

    #[test]
    fn bad_input_is_an_error() {
        let sphere = SphereIndenter {
            centre: [0.0; 3],
            radius: 1.0,
        };
        assert!(solve(&[], &sphere, [0.0, 0.0, -1.0], 1e-9).is_err());
        let f = Facet {
            centre: [0.0; 3],
            area: -1.0,
            normal: [0.0, 0.0, 1.0],
            stiffness: 1.0,
        };
        assert!(solve(&[f], &sphere, [0.0, 0.0, -1.0], 1e-9).is_err());
    }
}
