//! Closest-point search of slave nodes on master quads.
//!
//! * [`project_on_quad`]: closest point of a point on one bilinear quad —
//!   Newton on ½|x(ξ,η) − p|² from the centre (full Hessian with the
//!   twist term x,ξη, Gauss–Newton if that is not positive definite); if
//!   the minimiser leaves [−1,1]², the four straight edges are searched
//!   (closed form on each segment, vertices included as segment ends).
//! * [`BucketGrid`]: uniform bucket grid over the quads' bounding boxes
//!   padded by the search radius; each cell lists the quads (ascending
//!   index) whose padded box overlaps it, so a query returns every quad
//!   within the search radius of the point in a fixed order.
//! * [`closest_master`]: the selection rule (documented there).
//!
//! The grid is rebuilt from the current coordinates at every assembly,
//! so the search follows arbitrary sliding; nothing depends on thread
//! scheduling (per-node searches are independent and results are
//! collected in node order).

use super::surface::{Surface, Vec3};
use crate::fe::element::quad4_shape;

/// Closest point of a point on one quad.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QuadProjection {
    /// Natural coordinates of the closest point, in [−1, 1]².
    pub xi: [f64; 2],
    /// Closest point.
    pub point: Vec3,
    /// Euclidean distance from the query point.
    pub distance: f64,
    /// True if the unconstrained minimiser lies in the quad (tolerance 1e-3 in ξ, η).
    pub inside: bool,
    /// Unit normal x,ξ × x,η / |…| at `xi` (outward for a well-ordered quad).
    pub face_normal: Vec3,
    /// Bilinear shape functions at `xi`.
    pub shape: [f64; 4],
}

fn eval(x: &[Vec3; 4], xi: f64, eta: f64) -> ([f64; 4], Vec3, Vec3, Vec3) {
    let (n, dxi, deta) = quad4_shape(xi, eta);
    let mut p = Vec3::zeros();
    let mut tx = Vec3::zeros();
    let mut te = Vec3::zeros();
    for a in 0..4 {
        p += n[a] * x[a];
        tx += dxi[a] * x[a];
        te += deta[a] * x[a];
    }
    (n, p, tx, te)
}

fn finish(x: &[Vec3; 4], p: &Vec3, xi: f64, eta: f64, inside: bool) -> QuadProjection {
    let (n, pt, tx, te) = eval(x, xi, eta);
    let c = tx.cross(&te);
    let l = c.norm();
    QuadProjection {
        xi: [xi, eta],
        point: pt,
        distance: (p - pt).norm(),
        inside,
        face_normal: if l > 0.0 { c / l } else { Vec3::zeros() },
        shape: n,
    }
}

/// Closest point of `p` on the bilinear quad with corners `x`.
pub fn project_on_quad(x: &[Vec3; 4], p: &Vec3) -> QuadProjection {
    let twist = 0.25 * (x[0] - x[1] + x[2] - x[3]);
    let (mut xi, mut eta) = (0.0f64, 0.0f64);
    let mut converged = false;
    for _ in 0..30 {
        let (_, pt, tx, te) = eval(x, xi, eta);
        let r = pt - p;
        let g = [r.dot(&tx), r.dot(&te)];
        let mut h = [tx.dot(&tx), tx.dot(&te) + r.dot(&twist), te.dot(&te)];
        let mut det = h[0] * h[2] - h[1] * h[1];
        if !(h[0] > 0.0 && det > 0.0) {
            h[1] = tx.dot(&te);
            det = h[0] * h[2] - h[1] * h[1];
        }
        if det.is_nan() || det <= 0.0 || !det.is_finite() {
            break;
        }
        let dxi = -(h[2] * g[0] - h[1] * g[1]) / det;
        let deta = -(-h[1] * g[0] + h[0] * g[1]) / det;
        xi = (xi + dxi).clamp(-3.0, 3.0);
        eta = (eta + deta).clamp(-3.0, 3.0);
        if dxi.abs().max(deta.abs()) < 1e-13 {
            converged = true;
            break;
        }
    }
    // generous tolerance: a node exactly on a boundary edge of the master
    // (aligned meshes) must not flip between paired and unpaired with
    // round-off, which would make Newton chatter
    let tol = 1e-3;
    if converged && xi.abs() <= 1.0 + tol && eta.abs() <= 1.0 + tol {
        return finish(x, p, xi.clamp(-1.0, 1.0), eta.clamp(-1.0, 1.0), true);
    }
    // edges (vertices are their end points)
    const CORNER: [[f64; 2]; 4] = [[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]];
    let mut best: Option<(f64, f64, f64)> = None;
    for e in 0..4 {
        let (a, b) = (x[e], x[(e + 1) % 4]);
        let d = b - a;
        let l2 = d.norm_squared();
        let t = if l2 > 0.0 {
            ((p - a).dot(&d) / l2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let q = a + t * d;
        let dist = (p - q).norm();
        let (ca, cb) = (CORNER[e], CORNER[(e + 1) % 4]);
        let s = [ca[0] + t * (cb[0] - ca[0]), ca[1] + t * (cb[1] - ca[1])];
        if best.is_none_or(|bb| dist < bb.0) {
            best = Some((dist, s[0], s[1]));
        }
    }
    let (_, bx, by) = best.unwrap_or((0.0, 0.0, 0.0));
    finish(x, p, bx, by, false)
}

/// Uniform bucket grid over padded quad bounding boxes.
#[derive(Debug, Clone)]
pub struct BucketGrid {
    origin: Vec3,
    cell: f64,
    dims: [usize; 3],
    offsets: Vec<usize>,
    items: Vec<u32>,
}

impl BucketGrid {
    /// Builds the grid for quads at `xq`, padding each box by `pad`.
    pub fn build(xq: &[[Vec3; 4]], pad: f64) -> Self {
        let mut lo = Vec3::repeat(f64::INFINITY);
        let mut hi = Vec3::repeat(f64::NEG_INFINITY);
        let mut size = 0.0;
        let boxes: Vec<(Vec3, Vec3)> = xq
            .iter()
            .map(|q| {
                let mut a = q[0];
                let mut b = q[0];
                for p in &q[1..] {
                    a = a.inf(p);
                    b = b.sup(p);
                }
                size += (b - a).norm();
                a -= Vec3::repeat(pad);
                b += Vec3::repeat(pad);
                lo = lo.inf(&a);
                hi = hi.sup(&b);
                (a, b)
            })
            .collect();
        let n = xq.len().max(1);
        let mut cell = (size / n as f64).max(pad).max(1e-300);
        let ext = hi - lo;
        // keep the number of cells ≲ 8 per quad
        loop {
            let cells: f64 = (0..3).map(|i| (ext[i] / cell).floor() + 1.0).product();
            if cells <= 8.0 * n as f64 + 64.0 {
                break;
            }
            cell *= 1.5;
        }
        let dims = [0, 1, 2].map(|i| ((ext[i] / cell).floor() as usize + 1).max(1));
        let ncell = dims[0] * dims[1] * dims[2];
        let idx = |p: &Vec3| -> [usize; 3] {
            [0, 1, 2].map(|i| (((p[i] - lo[i]) / cell).floor().max(0.0) as usize).min(dims[i] - 1))
        };
        let mut count = vec![0usize; ncell + 1];
        let mut ranges = Vec::with_capacity(boxes.len());
        for (a, b) in &boxes {
            let (ia, ib) = (idx(a), idx(b));
            ranges.push((ia, ib));
            for k in ia[2]..=ib[2] {
                for j in ia[1]..=ib[1] {
                    for i in ia[0]..=ib[0] {
                        count[i + dims[0] * (j + dims[1] * k) + 1] += 1;
                    }
                }
            }
        }
        for c in 0..ncell {
            count[c + 1] += count[c];
        }
        let mut fill = count.clone();
        let mut items = vec![0u32; count[ncell]];
        for (q, (ia, ib)) in ranges.iter().enumerate() {
            for k in ia[2]..=ib[2] {
                for j in ia[1]..=ib[1] {
                    for i in ia[0]..=ib[0] {
                        let c = i + dims[0] * (j + dims[1] * k);
                        items[fill[c]] = q as u32;
                        fill[c] += 1;
                    }
                }
            }
        }
        Self {
            origin: lo,
            cell,
            dims,
            offsets: count,
            items,
        }
    }

    /// Quads (ascending index) whose padded box may contain `p`.
    pub fn candidates(&self, p: &Vec3) -> &[u32] {
        let mut c = [0usize; 3];
        for i in 0..3 {
            let t = (p[i] - self.origin[i]) / self.cell;
            if t.is_nan() || t < 0.0 || t >= self.dims[i] as f64 {
                return &[];
            }
            c[i] = t as usize;
        }
        let k = c[0] + self.dims[0] * (c[1] + self.dims[1] * c[2]);
        &self.items[self.offsets[k]..self.offsets[k + 1]]
    }
}

/// The master point paired with a slave node.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MasterHit {
    /// Master quad index (into `Surface::quads`).
    pub quad: usize,
    /// Projection on that quad.
    pub projection: QuadProjection,
    /// Contact normal: unit, pointing from the master towards the slave side.
    pub normal: Vec3,
    /// Signed normal gap (x_s − x_m)·n; negative = penetration.
    pub gap: f64,
}

/// Closest master point of slave point `p`.
///
/// Candidates are the quads the grid returns (all quads within the pad
/// radius). A quad whose outward normal at the projection is not opposed
/// to the slave normal `slave_normal` (n_m·n_s ≥ −0.1, i.e. a back face
/// or a face at more than ~84° to the slave surface) is skipped. Among
/// projections inside their quad, the one with the smallest distance wins;
/// if none is inside, the closest edge/vertex point wins (ties: lower
/// quad index). An edge/vertex point on the *boundary* of the master
/// surface means the slave node is beyond the master: no pairing. For an
/// interior edge/vertex (convex ridge) the normal is the direction
/// ±(p − x_m)/|p − x_m| that agrees with the face normal.
pub fn closest_master(
    master: &Surface,
    xq: &[[Vec3; 4]],
    grid: &BucketGrid,
    p: &Vec3,
    slave_normal: &Vec3,
) -> Option<MasterHit> {
    let mut best_in: Option<(usize, QuadProjection)> = None;
    let mut best_out: Option<(usize, QuadProjection)> = None;
    for &q in grid.candidates(p) {
        let q = q as usize;
        let pr = project_on_quad(&xq[q], p);
        if pr.face_normal.dot(slave_normal) >= -0.1 {
            continue;
        }
        let slot = if pr.inside {
            &mut best_in
        } else {
            &mut best_out
        };
        if slot.is_none_or(|(_, b)| pr.distance < b.distance) {
            *slot = Some((q, pr));
        }
    }
    if let Some((q, pr)) = best_in {
        let n = pr.face_normal;
        return Some(MasterHit {
            quad: q,
            projection: pr,
            normal: n,
            gap: (p - pr.point).dot(&n),
        });
    }
    let (q, pr) = best_out?;
    // which edges does the clamped point lie on?
    let on = |e: usize| -> bool {
        let t = 1.0 - 1e-12;
        match e {
            0 => pr.xi[1] <= -t,
            1 => pr.xi[0] >= t,
            2 => pr.xi[1] >= t,
            _ => pr.xi[0] <= -t,
        }
    };
    if (0..4).any(|e| on(e) && master.boundary_edge[q][e]) {
        return None;
    }
    let d = p - pr.point;
    let l = d.norm();
    let n = if l > 1e-12 * (1.0 + p.norm()) {
        let v = d / l;
        if v.dot(&pr.face_normal) >= 0.0 { v } else { -v }
    } else {
        pr.face_normal
    };
    Some(MasterHit {
        quad: q,
        projection: pr,
        normal: n,
        gap: d.dot(&n),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn warped() -> [Vec3; 4] {
        [
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(2.0, 0.1, 0.2),
            Vec3::new(2.2, 1.9, -0.1),
            Vec3::new(-0.1, 2.0, 0.3),
        ]
    }

    #[test]
    fn projection_is_orthogonal_inside_and_closest_outside() {
        let x = warped();
        let (_, c, tx, te) = eval(&x, 0.3, -0.4);
        let nrm = tx.cross(&te).normalize();
        let p = c + 0.7 * nrm;
        let pr = project_on_quad(&x, &p);
        assert!(pr.inside);
        assert!((pr.xi[0] - 0.3).abs() < 1e-9 && (pr.xi[1] + 0.4).abs() < 1e-9);
        assert!((pr.distance - 0.7).abs() < 1e-9);
        // outside: brute force over a fine grid of the quad
        let q = Vec3::new(3.0, -1.0, 0.5);
        let pr = project_on_quad(&x, &q);
        assert!(!pr.inside);
        let mut dmin = f64::INFINITY;
        for i in 0..=400 {
            for j in 0..=400 {
                let (_, c, _, _) = eval(&x, -1.0 + i as f64 / 200.0, -1.0 + j as f64 / 200.0);
                dmin = dmin.min((q - c).norm());
            }
        }
        assert!(pr.distance <= dmin + 1e-9 && pr.distance > dmin - 1e-3);
    }

    #[test]
    fn grid_finds_all_quads_within_pad() {
        let mut xq = Vec::new();
        for i in 0..10 {
            for j in 0..10 {
                let (a, b) = (i as f64, j as f64);
                xq.push([
                    Vec3::new(a, b, 0.0),
                    Vec3::new(a + 1.0, b, 0.0),
                    Vec3::new(a + 1.0, b + 1.0, 0.0),
                    Vec3::new(a, b + 1.0, 0.0),
                ]);
            }
        }
        let g = BucketGrid::build(&xq, 0.5);
        let p = Vec3::new(4.3, 6.7, 0.2);
        let c = g.candidates(&p);
        // the quad containing p must be listed, list ascending
        assert!(c.contains(&((4 * 10 + 6) as u32)));
        assert!(c.windows(2).all(|w| w[0] < w[1]));
        assert!(g.candidates(&Vec3::new(100.0, 0.0, 0.0)).is_empty());
    }
}
