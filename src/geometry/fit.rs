//! Least-squares sphere and rotational-conchoid fits of point clouds (mm).
//!
//! Follows Anderson, Ellis, Maas & Weiss (2010, J Biomech):
//!
//! * **Sphere**: algebraic (Kåsa) initial guess, then a geometric
//!   Levenberg–Marquardt fit that minimises the sum of squared orthogonal
//!   distances `|p − c| − r`. The fit error is Eq. 4 of the paper: the RMS
//!   distance the nodes have to move to reach the fitted surface.
//! * **Rotational conchoid** `r(θ) = a + b cos θ` (limaçon of Pascal rotated
//!   about an axis `n`): `n` is the normalised mean of the unit vectors from
//!   the best-fit sphere centre to the nodes; the conchoid centre is the
//!   sphere centre translated along `n` by an offset `s` (1-D search: a coarse
//!   scan followed by a joint Gauss–Newton/LM polish of `s, a, b`), and `a`,
//!   `b` are optimised by LM. The distance from a node to the conchoid is the
//!   *true* closest-point distance in the node's meridian plane (Newton
//!   iteration on the polar angle of the limaçon), so the conchoid fit error
//!   is the same Eq. 4 quantity as the sphere fit error.
//!
//! The conchoid search starts at the sphere (`s = 0`, `a = r`, `b = 0`, whose
//! fit error equals the sphere fit error exactly) and only accepts
//! improvements, so the conchoid fit error never exceeds the sphere fit error.
//!
//! All quantities are in millimetres; everything is deterministic.

use crate::geometry::strictly_positive;
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Errors of the sphere/conchoid fits.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum FitError {
    /// Not enough points to determine the fit.
    #[error("need at least {needed} points for the fit, got {got}")]
    TooFewPoints {
        /// Minimum number of points.
        needed: usize,
        /// Points supplied.
        got: usize,
    },
    /// A point has a NaN or infinite coordinate.
    #[error("point {index} has a non-finite coordinate")]
    NonFinite {
        /// Index of the offending point.
        index: usize,
    },
    /// The point cloud does not determine the fit (e.g. coplanar points, or a
    /// cloud whose mean direction from the centre vanishes).
    #[error("degenerate point cloud: {0}")]
    Degenerate(&'static str),
}

/// Result of a least-squares sphere fit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SphereFit {
    /// Centre of the best-fit sphere (mm).
    pub centre: [f64; 3],
    /// Radius of the best-fit sphere (mm).
    pub radius: f64,
    /// Eq. 4: RMS orthogonal distance of the points to the sphere (mm).
    pub fit_error: f64,
    /// Largest orthogonal distance of a point to the sphere (mm).
    pub max_distance: f64,
    /// Number of points fitted.
    pub n_points: usize,
}

/// Result of a rotational-conchoid fit `r(θ) = a + b cos θ` about axis `n`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ConchoidFit {
    /// Conchoid centre (mm): sphere centre + `offset · axis`.
    pub centre: [f64; 3],
    /// Unit rotation axis `n` (θ is measured from it).
    pub axis: [f64; 3],
    /// Constant radius term `a` (mm).
    pub a: f64,
    /// Cosine term `b` (mm).
    pub b: f64,
    /// Translation of the centre along `axis` from the sphere centre (mm).
    pub offset: f64,
    /// Eq. 4: RMS closest-point distance of the points to the conchoid (mm).
    pub fit_error: f64,
    /// The sphere fit the conchoid started from.
    pub sphere: SphereFit,
}

// ---------------------------------------------------------------- helpers

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn norm(a: [f64; 3]) -> f64 {
    dot(a, a).sqrt()
}

fn check_points(points: &[[f64; 3]], needed: usize) -> Result<(), FitError> {
    if points.len() < needed {
        return Err(FitError::TooFewPoints {
            needed,
            got: points.len(),
        });
    }
    if let Some(index) = points.iter().position(|p| !p.iter().all(|c| c.is_finite())) {
        return Err(FitError::NonFinite { index });
    }
    Ok(())
}

/// Solve the dense `n × n` system `a x = b` (n ≤ 4) by Gaussian elimination
/// with partial pivoting. Returns `None` if the matrix is numerically singular.
fn solve_small(mut a: [[f64; 4]; 4], mut b: [f64; 4], n: usize) -> Option<[f64; 4]> {
    let scale = (0..n)
        .flat_map(|i| (0..n).map(move |j| (i, j)))
        .map(|(i, j)| a[i][j].abs())
        .fold(0.0, f64::max);
    if scale == 0.0 || !scale.is_finite() {
        return None;
    }
    for col in 0..n {
        let piv = (col..n).max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))?;
        if a[piv][col].abs() <= 1e-14 * scale {
            return None;
        }
        a.swap(col, piv);
        b.swap(col, piv);
        for row in col + 1..n {
            let f = a[row][col] / a[col][col];
            let pivot_row = a[col];
            for (x, p) in a[row].iter_mut().zip(pivot_row.iter()).take(n).skip(col) {
                *x -= f * p;
            }
            b[row] -= f * b[col];
        }
    }
    let mut x = [0.0; 4];
    for row in (0..n).rev() {
        let mut s = b[row];
        for k in row + 1..n {
            s -= a[row][k] * x[k];
        }
        x[row] = s / a[row][row];
    }
    Some(x)
}

/// Normal equations of a least-squares problem with `n ≤ 4` parameters.
struct Normal {
    jtj: [[f64; 4]; 4],
    jtr: [f64; 4],
    ssq: f64,
}

/// Minimal Levenberg–Marquardt driver for ≤ 4 parameters. `eval(x)` returns
/// the normal equations at `x`, or `None` if `x` is not admissible. Only
/// strictly decreasing steps are accepted, so the returned sum of squares is
/// never above the one at `x0`.
fn levenberg_marquardt<F>(x0: [f64; 4], n: usize, mut eval: F, max_iter: usize) -> ([f64; 4], f64)
where
    F: FnMut(&[f64; 4]) -> Option<Normal>,
{
    let mut x = x0;
    let Some(mut cur) = eval(&x) else {
        return (x, f64::INFINITY);
    };
    let mut lambda = 1e-6;
    for _ in 0..max_iter {
        let mut improved = false;
        let mut tiny_step = false;
        for _ in 0..40 {
            let mut a = cur.jtj;
            for (i, row) in a.iter_mut().enumerate().take(n) {
                row[i] += lambda * cur.jtj[i][i].max(1e-12);
            }
            let rhs = cur.jtr.map(|v| -v);
            let Some(dx) = solve_small(a, rhs, n) else {
                lambda *= 10.0;
                continue;
            };
            let mut xn = x;
            let mut step = 0.0;
            let mut size = 0.0;
            for i in 0..n {
                xn[i] += dx[i];
                step += dx[i] * dx[i];
                size += x[i] * x[i];
            }
            if step <= 1e-30 * (1.0 + size) {
                tiny_step = true;
                break;
            }
            match eval(&xn) {
                Some(next) if next.ssq < cur.ssq => {
                    let rel = (cur.ssq - next.ssq) / cur.ssq.max(1e-300);
                    x = xn;
                    cur = next;
                    lambda = (lambda * 0.2).max(1e-12);
                    improved = true;
                    if rel < 1e-15 {
                        tiny_step = true;
                    }
                    break;
                }
                _ => lambda *= 10.0,
            }
        }
        if !improved || tiny_step {
            break;
        }
    }
    (x, cur.ssq)
}

// ---------------------------------------------------------------- sphere

/// Algebraic (Kåsa) sphere fit: linear least squares on
/// `|p|² = 2 c·p + k`, solved about the centroid for conditioning.
fn kasa(points: &[[f64; 3]], centroid: [f64; 3]) -> Result<([f64; 3], f64), FitError> {
    let mut a = [[0.0; 4]; 4];
    let mut b = [0.0; 4];
    for p in points {
        let q = sub(*p, centroid);
        let row = [2.0 * q[0], 2.0 * q[1], 2.0 * q[2], 1.0];
        let rhs = dot(q, q);
        for i in 0..4 {
            for j in 0..4 {
                a[i][j] += row[i] * row[j];
            }
            b[i] += row[i] * rhs;
        }
    }
    let x = solve_small(a, b, 4).ok_or(FitError::Degenerate(
        "points do not determine a sphere (coplanar or coincident)",
    ))?;
    let c = [x[0], x[1], x[2]];
    let r2 = x[3] + dot(c, c);
    if r2.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
        return Err(FitError::Degenerate("algebraic sphere fit has r² ≤ 0"));
    }
    Ok((
        [c[0] + centroid[0], c[1] + centroid[1], c[2] + centroid[2]],
        r2.sqrt(),
    ))
}

/// Least-squares sphere fit: Kåsa initial guess, then geometric LM on the
/// orthogonal distances. Needs at least 4 non-coplanar points.
pub fn fit_sphere(points: &[[f64; 3]]) -> Result<SphereFit, FitError> {
    check_points(points, 4)?;
    let nf = points.len() as f64;
    let mut centroid = [0.0; 3];
    for p in points {
        for k in 0..3 {
            centroid[k] += p[k] / nf;
        }
    }
    let (c0, r0) = kasa(points, centroid)?;
    // Parameters relative to the centroid: (cx, cy, cz, r).
    let x0 = [
        c0[0] - centroid[0],
        c0[1] - centroid[1],
        c0[2] - centroid[2],
        r0,
    ];
    let eval = |x: &[f64; 4]| -> Option<Normal> {
        let c = [x[0], x[1], x[2]];
        let mut nrm = Normal {
            jtj: [[0.0; 4]; 4],
            jtr: [0.0; 4],
            ssq: 0.0,
        };
        for p in points {
            let d = sub(sub(*p, centroid), c);
            let l = norm(d);
            if l == 0.0 {
                return None;
            }
            let res = l - x[3];
            let j = [-d[0] / l, -d[1] / l, -d[2] / l, -1.0];
            for i in 0..4 {
                for k in 0..4 {
                    nrm.jtj[i][k] += j[i] * j[k];
                }
                nrm.jtr[i] += j[i] * res;
            }
            nrm.ssq += res * res;
        }
        Some(nrm)
    };
    let (x, ssq) = levenberg_marquardt(x0, 4, eval, 200);
    if !ssq.is_finite() {
        return Err(FitError::Degenerate("sphere fit did not converge"));
    }
    let centre = [x[0] + centroid[0], x[1] + centroid[1], x[2] + centroid[2]];
    let radius = x[3].abs();
    let mut max_distance: f64 = 0.0;
    let mut ss = 0.0;
    for p in points {
        let d = norm(sub(*p, centre)) - radius;
        ss += d * d;
        max_distance = max_distance.max(d.abs());
    }
    Ok(SphereFit {
        centre,
        radius,
        fit_error: (ss / nf).sqrt(),
        max_distance,
        n_points: points.len(),
    })
}

// ---------------------------------------------------------------- conchoid

/// Closest point on the meridian curve of `r(θ) = a + b cos θ` to the
/// meridian-plane point `(rho, z)` (`rho ≥ 0` distance from the axis, `z`
/// along the axis from the centre).
///
/// Returns `(signed distance, θ*, unit outward normal (n_rho, n_z))`; the
/// distance is positive outside the surface. Newton iteration on θ starting
/// at the polar angle of the point, safeguarded by step halving and clamped
/// to `[0, π]`. For `b = 0` this is exactly `|q| − a`.
pub fn conchoid_meridian_distance(rho: f64, z: f64, a: f64, b: f64) -> (f64, f64, [f64; 2]) {
    let curve = |t: f64| {
        let (s, c) = t.sin_cos();
        let r = a + b * c;
        [r * s, r * c]
    };
    let f = |t: f64| {
        let p = curve(t);
        let d = [rho - p[0], z - p[1]];
        0.5 * (d[0] * d[0] + d[1] * d[1])
    };
    let mut t = rho.atan2(z);
    if b != 0.0 {
        let mut ft = f(t);
        for _ in 0..60 {
            let (s, c) = t.sin_cos();
            let r = a + b * c;
            let dr = -b * s;
            let ddr = -b * c;
            let p = [r * s, r * c];
            let dp = [dr * s + r * c, dr * c - r * s];
            let ddp = [
                ddr * s + 2.0 * dr * c - r * s,
                ddr * c - 2.0 * dr * s - r * c,
            ];
            let q = [rho - p[0], z - p[1]];
            let g = -(q[0] * dp[0] + q[1] * dp[1]);
            let h = dp[0] * dp[0] + dp[1] * dp[1] - (q[0] * ddp[0] + q[1] * ddp[1]);
            let mut step = if h > 0.0 {
                -g / h
            } else {
                -g / (dp[0] * dp[0] + dp[1] * dp[1]).max(1e-300)
            };
            let mut accepted = false;
            for _ in 0..30 {
                let tn = (t + step).clamp(0.0, std::f64::consts::PI);
                let fn_ = f(tn);
                if fn_ <= ft {
                    let moved = (tn - t).abs();
                    t = tn;
                    ft = fn_;
                    accepted = moved > 0.0;
                    break;
                }
                step *= 0.5;
            }
            if !accepted || step.abs() < 1e-15 {
                break;
            }
        }
    }
    let (s, c) = t.sin_cos();
    let r = a + b * c;
    let dr = -b * s;
    let tangent = [dr * s + r * c, dr * c - r * s];
    let tl = (tangent[0] * tangent[0] + tangent[1] * tangent[1]).sqrt();
    let normal = if tl > 0.0 {
        [-tangent[1] / tl, tangent[0] / tl]
    } else {
        [s, c]
    };
    let q = [rho - r * s, z - r * c];
    let dist = (q[0] * q[0] + q[1] * q[1]).sqrt();
    let sign = if q[0] * normal[0] + q[1] * normal[1] >= 0.0 {
        1.0
    } else {
        -1.0
    };
    (sign * dist, t, normal)
}

/// Signed closest-point distance (mm, positive outside) from `p` to the
/// conchoid of revolution with the given centre, unit axis, `a` and `b`.
pub fn conchoid_distance(p: [f64; 3], centre: [f64; 3], axis: [f64; 3], a: f64, b: f64) -> f64 {
    let (rho, z) = meridian_coords(p, centre, axis);
    conchoid_meridian_distance(rho, z, a, b).0
}

fn meridian_coords(p: [f64; 3], centre: [f64; 3], axis: [f64; 3]) -> (f64, f64) {
    let d = sub(p, centre);
    let z = dot(d, axis);
    let perp = [d[0] - z * axis[0], d[1] - z * axis[1], d[2] - z * axis[2]];
    (norm(perp), z)
}

/// Meridian coordinates of the points relative to the sphere centre.
struct Meridian {
    rho: Vec<f64>,
    z: Vec<f64>,
}

impl Meridian {
    /// Normal equations for parameters `(a, b)` (n = 2) or `(a, b, s)` (n = 3)
    /// where the centre sits at `z = s` on the axis.
    fn normal(&self, x: &[f64; 4], with_offset: bool) -> Option<Normal> {
        let (a, b) = (x[0], x[1]);
        let s = if with_offset { x[2] } else { 0.0 };
        if !strictly_positive(a) || b.abs() >= 0.9 * a {
            return None;
        }
        let mut nrm = Normal {
            jtj: [[0.0; 4]; 4],
            jtr: [0.0; 4],
            ssq: 0.0,
        };
        let n = if with_offset { 3 } else { 2 };
        for (&rho, &z) in self.rho.iter().zip(&self.z) {
            let (d, t, nv) = conchoid_meridian_distance(rho, z - s, a, b);
            let (st, ct) = t.sin_cos();
            let radial = st * nv[0] + ct * nv[1];
            let j = [-radial, -ct * radial, -nv[1], 0.0];
            for i in 0..n {
                for k in 0..n {
                    nrm.jtj[i][k] += j[i] * j[k];
                }
                nrm.jtr[i] += j[i] * d;
            }
            nrm.ssq += d * d;
        }
        Some(nrm)
    }
}

/// Rotational conchoid fit following Anderson et al. (2010); runs the sphere
/// fit first. Needs at least 4 points whose mean direction from the sphere
/// centre is well defined (a patch, not a closed surface).
pub fn fit_conchoid(points: &[[f64; 3]]) -> Result<ConchoidFit, FitError> {
    let sphere = fit_sphere(points)?;
    fit_conchoid_from_sphere(points, &sphere)
}

/// Conchoid fit starting from a given sphere fit of the same points.
pub fn fit_conchoid_from_sphere(
    points: &[[f64; 3]],
    sphere: &SphereFit,
) -> Result<ConchoidFit, FitError> {
    check_points(points, 4)?;
    let c = sphere.centre;
    let mut mean = [0.0; 3];
    for p in points {
        let d = sub(*p, c);
        let l = norm(d);
        if l == 0.0 {
            return Err(FitError::Degenerate(
                "a point coincides with the sphere centre",
            ));
        }
        for k in 0..3 {
            mean[k] += d[k] / l;
        }
    }
    let ml = norm(mean);
    if ml < 1e-6 * points.len() as f64 {
        return Err(FitError::Degenerate(
            "mean direction from the sphere centre vanishes (closed surface?)",
        ));
    }
    let axis = [mean[0] / ml, mean[1] / ml, mean[2] / ml];
    let mut mer = Meridian {
        rho: Vec::with_capacity(points.len()),
        z: Vec::with_capacity(points.len()),
    };
    for p in points {
        let (rho, z) = meridian_coords(*p, c, axis);
        mer.rho.push(rho);
        mer.z.push(z);
    }
    let nf = points.len() as f64;
    let r = sphere.radius;
    // Start exactly at the sphere: s = 0, a = r, b = 0.
    let fit_ab = |s: f64, start: [f64; 2]| -> ([f64; 2], f64) {
        let shifted = Meridian {
            rho: mer.rho.clone(),
            z: mer.z.iter().map(|z| z - s).collect(),
        };
        let (x, ssq) = levenberg_marquardt(
            [start[0], start[1], 0.0, 0.0],
            2,
            |x| shifted.normal(x, false),
            100,
        );
        ([x[0], x[1]], ssq)
    };
    let (ab0, ssq0) = fit_ab(0.0, [r, 0.0]);
    let mut best = (0.0, ab0, ssq0);
    // Coarse scan of the offset along n, warm-started outward from s = 0.
    const K: usize = 12;
    let ds = 0.5 * r / K as f64;
    for dir in [-1.0, 1.0] {
        let mut start = ab0;
        for k in 1..=K {
            let s = dir * ds * k as f64;
            let (ab, ssq) = fit_ab(s, start);
            if ssq.is_finite() {
                start = ab;
                if ssq < best.2 {
                    best = (s, ab, ssq);
                }
            }
        }
    }
    // Joint polish of (a, b, s).
    let (x, ssq) = levenberg_marquardt(
        [best.1[0], best.1[1], best.0, 0.0],
        3,
        |x| mer.normal(x, true),
        200,
    );
    let (s, a, b, ssq) = if ssq < best.2 {
        (x[2], x[0], x[1], ssq)
    } else {
        (best.0, best.1[0], best.1[1], best.2)
    };
    let fit_error = (ssq / nf).sqrt();
    // The sphere is the member b = 0, s = 0 of the family: when the search
    // ends no better (round-off, or sphere data), the sphere is the answer.
    if fit_error.is_nan() || fit_error >= sphere.fit_error {
        return Ok(ConchoidFit {
            centre: c,
            axis,
            a: r,
            b: 0.0,
            offset: 0.0,
            fit_error: sphere.fit_error,
            sphere: *sphere,
        });
    }
    Ok(ConchoidFit {
        centre: [c[0] + s * axis[0], c[1] + s * axis[1], c[2] + s * axis[2]],
        axis,
        a,
        b,
        offset: s,
        fit_error,
        sphere: *sphere,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solve_small_matches_known_solution() {
        let a = [
            [4.0, 1.0, 0.0, 0.0],
            [1.0, 3.0, 1.0, 0.0],
            [0.0, 1.0, 2.0, 0.0],
            [0.0; 4],
        ];
        let x = solve_small(a, [1.0, 2.0, 3.0, 0.0], 3).unwrap();
        assert!((4.0 * x[0] + x[1] - 1.0).abs() < 1e-14);
        assert!((x[0] + 3.0 * x[1] + x[2] - 2.0).abs() < 1e-14);
        assert!((x[1] + 2.0 * x[2] - 3.0).abs() < 1e-14);
        assert!(solve_small([[0.0; 4]; 4], [1.0; 4], 2).is_none());
    }

    #[test]
    fn meridian_distance_of_circle_is_radial() {
        let (d, t, n) = conchoid_meridian_distance(3.0, 4.0, 4.0, 0.0);
        assert!((d - 1.0).abs() < 1e-15);
        assert!((t - 3.0f64.atan2(4.0)).abs() < 1e-15);
        assert!((n[0] - 0.6).abs() < 1e-15 && (n[1] - 0.8).abs() < 1e-15);
    }

    #[test]
    fn meridian_distance_is_orthogonal_and_minimal() {
        let (a, b) = (24.0, 7.5);
        for &(rho, z) in &[(10.0, 30.0), (25.0, 1.0), (20.0, -15.0), (3.0, 31.0)] {
            let (d, t, _) = conchoid_meridian_distance(rho, z, a, b);
            // brute-force minimum over θ
            let mut best = f64::INFINITY;
            for i in 0..=200_000 {
                let th = std::f64::consts::PI * i as f64 / 200_000.0;
                let r = a + b * th.cos();
                let dd = ((rho - r * th.sin()).powi(2) + (z - r * th.cos()).powi(2)).sqrt();
                best = best.min(dd);
            }
            assert!((d.abs() - best).abs() < 1e-6, "{d} vs {best} at θ*={t}");
        }
    }
}
