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

/// Stationary point (ξ, η) of ½|x(ξ,η) − p|² on the bilinear surface of
/// the quad extended beyond its edges (|ξ|, |η| ≤ 3), if Newton converges.
fn minimise(x: &[Vec3; 4], p: &Vec3) -> Option<(f64, f64)> {
    minimise_from(x, p, [0.0, 0.0])
}

/// [`minimise`] started from `start` instead of the centre: a point moved
/// by a small perturbation (the node tangent's difference quotients) is
/// found again in one or two Newton iterations.
fn minimise_from(x: &[Vec3; 4], p: &Vec3, start: [f64; 2]) -> Option<(f64, f64)> {
    let twist = 0.25 * (x[0] - x[1] + x[2] - x[3]);
    let (mut xi, mut eta) = (start[0], start[1]);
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
    converged.then_some((xi, eta))
}

/// Tolerance in ξ, η within which a projection counts as inside its quad:
/// generous, so that a node exactly on a boundary edge of the master
/// (aligned meshes) does not flip between paired and unpaired with
/// round-off, which would make Newton chatter.
const INSIDE_TOL: f64 = 1e-3;

/// Closest point of `p` on the bilinear quad with corners `x`.
pub fn project_on_quad(x: &[Vec3; 4], p: &Vec3) -> QuadProjection {
    project_on_quad_from(x, p, [0.0, 0.0])
}

/// [`project_on_quad`] with the minimisation started at `start`.
pub fn project_on_quad_from(x: &[Vec3; 4], p: &Vec3, start: [f64; 2]) -> QuadProjection {
    if let Some((xi, eta)) = minimise_from(x, p, start)
        && xi.abs() <= 1.0 + INSIDE_TOL
        && eta.abs() <= 1.0 + INSIDE_TOL
    {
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

/// How far past each edge of a quad the natural coordinates (ξ, η) lie:
/// edges 0..4 are η = −1, ξ = +1, η = +1, ξ = −1 (the corner order).
fn edge_excess(xi: f64, eta: f64) -> [f64; 4] {
    [
        (-1.0 - eta).max(0.0),
        (xi - 1.0).max(0.0),
        (eta - 1.0).max(0.0),
        (-1.0 - xi).max(0.0),
    ]
}

/// Weight of a pairing past the boundary edges of the master: 1 up to the
/// edge, falling as 1 − 3s² + 2s³ (continuous with its slope at both
/// ends) to 0 at `taper` beyond it in natural coordinates, s the excess
/// over `taper`. See [`project_past_boundary`].
pub fn edge_weight(xi: [f64; 2], boundary: &[bool; 4], taper: f64) -> f64 {
    let ex = edge_excess(xi[0], xi[1]);
    let s = (0..4)
        .filter(|&e| boundary[e])
        .map(|e| ex[e] / taper)
        .fold(0.0f64, f64::max)
        .min(1.0);
    1.0 - s * s * (3.0 - 2.0 * s)
}

/// Projection of `p` on the bilinear extension of a quad past its
/// boundary edges (`boundary[e]`: edge e has no neighbour on the master),
/// up to `taper` in natural coordinates, with its [`edge_weight`].
///
/// Why: a slave node released the moment it slides past the edge of the
/// master drops its whole contact force at once; where that happens under
/// load (the rim and the fossa edge of the acetabular lunate) Newton cannot
/// converge, because no load increment is small enough to step over the
/// jump. Over the band the node keeps a fading contact with the extended
/// surface, so its force goes to zero smoothly. The band starts at the
/// edge itself (not at the 1e-3 inside tolerance of [`project_on_quad`]):
/// a node clamped onto the edge up to that tolerance and then moved onto
/// the extension would jump by 1e-3 in ξ, a discontinuity of the
/// residual. A point past a boundary edge and past an edge with a
/// neighbour is clamped onto the latter's extension: returning no pairing
/// there (as before) left nodes unpaired at the corners of the master's
/// boundary, and one sliding back came into contact at weight 0.2 at once
/// (full-density hip, Model 1: 0 → 1.3 N). `None` if the point lies on the
/// quad or outside the band.
pub fn project_past_boundary(
    x: &[Vec3; 4],
    p: &Vec3,
    boundary: &[bool; 4],
    taper: f64,
) -> Option<(QuadProjection, f64)> {
    project_past_boundary_from(x, p, boundary, taper, [0.0, 0.0])
}

/// [`project_past_boundary`] with the minimisation started at `start`.
fn project_past_boundary_from(
    x: &[Vec3; 4],
    p: &Vec3,
    boundary: &[bool; 4],
    taper: f64,
    start: [f64; 2],
) -> Option<(QuadProjection, f64)> {
    if taper <= 0.0 || !boundary.iter().any(|b| *b) {
        return None;
    }
    let (xi, eta) = minimise_from(x, p, start)?;
    let ex = edge_excess(xi, eta);
    let mut past = false;
    for e in 0..4 {
        if !boundary[e] || ex[e] <= 0.0 {
            continue;
        }
        if ex[e] >= taper {
            return None;
        }
        past = true;
    }
    if !past {
        return None;
    }
    // past an edge with a neighbour as well: on the extension of that edge
    // (the neighbour's own extension meets it there, so a node crossing
    // over keeps a continuous pairing; the closer of the two is taken)
    let [xi, eta] = onto_neighbour_edges(xi, eta, boundary);
    let w = edge_weight([xi, eta], boundary, taper);
    Some((finish(x, p, xi, eta, true), w))
}

/// Natural coordinates (ξ, η) past a quad's edges with a neighbour moved
/// back onto those edges; past boundary edges (`boundary`) they stay.
fn onto_neighbour_edges(xi: f64, eta: f64, boundary: &[bool; 4]) -> [f64; 2] {
    let onto = |v: f64, lo_open: bool, hi_open: bool| {
        if (v < -1.0 && !lo_open) || (v > 1.0 && !hi_open) {
            v.clamp(-1.0, 1.0)
        } else {
            v
        }
    };
    [
        onto(xi, boundary[3], boundary[1]),
        onto(eta, boundary[0], boundary[2]),
    ]
}

/// The edge-band weight of `p` against quad `x` as a continuous function
/// of the positions, for differentiating the band energy: as the weight of
/// [`project_past_boundary`] inside the band, 1 over the quad, and 0 (not
/// "no pairing") past the band's far end; sides with a neighbour clamp onto
/// their edge. Why: [`project_tapered`] falls back to weight 1 wherever the
/// extension does not apply, so a difference quotient taken across the
/// band's far end saw a jump 0 → 1 over 2h, a force of 1/(2h) times the
/// band energy (full-density hip: |R| 4e5 N against a 2e3 N load).
/// `None` if the closest point cannot be found.
pub fn band_weight(x: &[Vec3; 4], p: &Vec3, boundary: &[bool; 4], taper: f64) -> Option<f64> {
    if taper <= 0.0 {
        return Some(1.0);
    }
    let (xi, eta) = minimise(x, p)?;
    let [xi, eta] = onto_neighbour_edges(xi, eta, boundary);
    Some(edge_weight([xi, eta], boundary, taper))
}

/// Projection of `p` on quad `x` as tapered contact sees it, with the
/// share of the contact force that acts: within the band past a boundary
/// edge, on the extension ([`project_past_boundary`]); otherwise the
/// closest point of the quad, weight 1. One rule for the pairing search
/// and for the node tangent, so the two agree.
pub fn project_tapered(
    x: &[Vec3; 4],
    p: &Vec3,
    boundary: &[bool; 4],
    taper: f64,
) -> (QuadProjection, f64) {
    project_tapered_from(x, p, boundary, taper, [0.0, 0.0])
}

/// [`project_tapered`] with the closest-point minimisation started at
/// `start` (the same stationary point is found; fewer iterations when
/// `start` is near it).
pub fn project_tapered_from(
    x: &[Vec3; 4],
    p: &Vec3,
    boundary: &[bool; 4],
    taper: f64,
    start: [f64; 2],
) -> (QuadProjection, f64) {
    match project_past_boundary_from(x, p, boundary, taper, start) {
        Some(hit) => hit,
        None => (project_on_quad_from(x, p, start), 1.0),
    }
}

/// A sphere (centre, radius) holding each quad at `xq`, and for a quad
/// with a boundary edge (`boundary`) its bilinear extension by `taper` in
/// natural coordinates (the band [`project_past_boundary`] pairs with): a
/// bilinear patch lies in the convex hull of its corners, so no point of it
/// is farther from the centre than the farthest corner.
pub fn bounding_spheres(xq: &[[Vec3; 4]], boundary: &[[bool; 4]], taper: f64) -> Vec<(Vec3, f64)> {
    xq.iter()
        .zip(boundary)
        .map(|(x, b)| {
            let c = 0.25 * (x[0] + x[1] + x[2] + x[3]);
            let t = if taper > 0.0 && b.iter().any(|&e| e) {
                1.0 + taper
            } else {
                1.0
            };
            let corners = [[-t, -t], [t, -t], [t, t], [-t, t]];
            let r = corners
                .iter()
                .map(|&[xi, eta]| {
                    let (n, _, _) = quad4_shape(xi, eta);
                    let q = n[0] * x[0] + n[1] * x[1] + n[2] * x[2] + n[3] * x[3];
                    (q - c).norm()
                })
                .fold(0.0f64, f64::max);
            // round-off margin
            (c, r * (1.0 + 1e-12) + 1e-300)
        })
        .collect()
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
    /// Share of the node's contact force that acts: 1, or less in the
    /// band past a boundary edge of the master ([`project_past_boundary`]).
    pub weight: f64,
}

impl MasterHit {
    /// Pairing of slave point `p` with the face point `pr` of quad `quad`:
    /// the face normal is the contact normal.
    fn on_face(quad: usize, pr: QuadProjection, p: &Vec3, weight: f64) -> Self {
        let n = pr.face_normal;
        Self {
            quad,
            projection: pr,
            normal: n,
            gap: (p - pr.point).dot(&n),
            weight,
        }
    }
}

/// Closest master point of slave point `p`.
///
/// Candidates are the quads the grid returns (all quads within the pad
/// radius). A quad whose outward normal at the projection is not opposed
/// to the slave normal `slave_normal` (n_m·n_s ≥ −0.1, i.e. a back face
/// or a face at more than ~84° to the slave surface) is skipped. Among
/// projections inside their quad, the one with the smallest distance wins;
/// if none is inside, the closest edge/vertex point wins (ties: lower
/// quad index). The band of width `taper` past a boundary edge of the
/// master counts as part of its quad, with a weight below 1
/// ([`project_tapered`]). An edge/vertex point on the *boundary* of the
/// master surface outside every band means the slave node is beyond the
/// master: it is not paired (nor past the edge at all when `taper` is 0). For an
/// interior edge/vertex (convex ridge) the normal is the direction
/// ±(p − x_m)/|p − x_m| that agrees with the face normal.
pub fn closest_master(
    master: &Surface,
    xq: &[[Vec3; 4]],
    grid: &BucketGrid,
    spheres: &[(Vec3, f64)],
    p: &Vec3,
    slave_normal: &Vec3,
    taper: f64,
) -> Option<MasterHit> {
    // Candidates in order of the lower bound |p − c| − r of their distance
    // (c, r: a sphere holding the quad and its band): once an inside
    // projection is closer than the next bound, no later candidate can win.
    // Ties are broken by quad index whatever the order, so the pairing is
    // that of the plain scan in index order.
    let mut order: Vec<(f64, u32)> = grid
        .candidates(p)
        .iter()
        .map(|&q| {
            let (c, r) = spheres[q as usize];
            ((p - c).norm() - r, q)
        })
        .collect();
    order.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let better = |d: f64, q: usize, bd: f64, bq: usize| d < bd || (d == bd && q < bq);
    let mut best_in: Option<(usize, QuadProjection, f64)> = None;
    let mut best_out: Option<(usize, QuadProjection)> = None;
    for &(bound, q) in &order {
        if best_in.is_some_and(|(_, b, _)| bound > b.distance) {
            break;
        }
        let q = q as usize;
        let (pr, w) = project_tapered(&xq[q], p, &master.boundary_edge[q], taper);
        if pr.face_normal.dot(slave_normal) >= -0.1 {
            continue;
        }
        if pr.inside {
            if best_in.is_none_or(|(bq, b, _)| better(pr.distance, q, b.distance, bq)) {
                best_in = Some((q, pr, w));
            }
        } else if best_out.is_none_or(|(bq, b)| better(pr.distance, q, b.distance, bq)) {
            best_out = Some((q, pr));
        }
    }
    if let Some((q, pr, w)) = best_in {
        return Some(MasterHit::on_face(q, pr, p, w));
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
        // past the master and beyond every quad's band: no pairing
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
        weight: 1.0,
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

    #[test]
    fn extension_past_a_boundary_edge_fades_out_and_stops_at_the_band() {
        let x = [
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(2.0, 0.0, 0.0),
            Vec3::new(2.0, 2.0, 0.0),
            Vec3::new(0.0, 2.0, 0.0),
        ];
        // edge 1 (ξ = +1, x = 2) is a boundary; the others have neighbours
        let open = [false, true, false, false];
        let at =
            |px: f64, py: f64| project_past_boundary(&x, &Vec3::new(px, py, -0.05), &open, 0.5);
        assert!(
            at(1.5, 1.0).is_none(),
            "inside: the ordinary projection applies"
        );
        let (pr, w) = at(2.25, 1.0).unwrap();
        assert!((pr.xi[0] - 1.25).abs() < 1e-9 && (pr.distance - 0.05).abs() < 1e-9);
        assert!((w - 0.5).abs() < 1e-12, "midway across the band: {w}");
        let (_, w_near) = at(2.01, 1.0).unwrap();
        assert!(
            w_near > 0.998,
            "just past the edge the weight is ~1: {w_near}"
        );
        assert!(at(2.6, 1.0).is_none(), "beyond the band");
        assert!(at(1.0, -0.2).is_none(), "past an edge with a neighbour");
        // past the boundary and past a neighbour's edge: on the neighbour
        // edge's extension, continuous with the band just inside it
        let (pc, wc) = at(2.25, -0.1).unwrap();
        let (pe, we) = at(2.25, 0.0).unwrap();
        assert!((pc.xi[1] + 1.0).abs() < 1e-12 && (pc.point - pe.point).norm() < 1e-9);
        assert!((wc - we).abs() < 1e-12 && (wc - 0.5).abs() < 1e-12);
        assert!(project_past_boundary(&x, &Vec3::new(2.25, 1.0, 0.0), &open, 0.0).is_none());
        // the weight is monotone and smooth at both ends of the band
        assert_eq!(edge_weight([1.0, 0.0], &open, 0.5), 1.0);
        assert_eq!(edge_weight([1.5, 0.0], &open, 0.5), 0.0);
        let slope = |xi: f64| {
            (edge_weight([xi + 1e-6, 0.0], &open, 0.5) - edge_weight([xi, 0.0], &open, 0.5)) / 1e-6
        };
        assert!(slope(1.0).abs() < 1e-4 && slope(1.5 - 2e-6).abs() < 1e-4);
        assert!(
            (slope(1.25) + 3.0).abs() < 1e-3,
            "steepest at mid-band: 1.5/taper"
        );
    }

    /// A node sliding across a boundary edge in steps of 1e-5 (ξ units)
    /// moves its contact point continuously, through the 1e-3 inside
    /// tolerance of `project_on_quad`, where the point used to jump from
    /// the clamped edge onto the extension by 1e-3.
    #[test]
    fn crossing_a_boundary_edge_moves_the_contact_point_continuously() {
        let x = [
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(2.0, 0.0, 0.1),
            Vec3::new(2.0, 2.0, 0.0),
            Vec3::new(0.0, 2.0, 0.0),
        ];
        let open = [false, true, false, false];
        let mut prev: Option<(Vec3, f64)> = None;
        let mut largest = 0.0f64;
        for i in 0..3000 {
            let p = Vec3::new(1.995 + 1e-5 * i as f64, 1.0, 0.2);
            let (pr, w) = project_tapered(&x, &p, &open, 0.5);
            if let Some((q, wq)) = prev {
                largest = largest.max((pr.point - q).norm());
                assert!(
                    (w - wq).abs() < 1e-5,
                    "weight jumps at step {i}: {wq} -> {w}"
                );
            }
            prev = Some((pr.point, w));
        }
        assert!(
            largest < 5e-5,
            "the contact point jumps by {largest} for a 1e-5 move"
        );
        // without a taper the point stays clamped on the edge
        let (pr, w) = project_tapered(&x, &Vec3::new(2.003, 1.0, 0.2), &open, 0.0);
        assert!(w == 1.0 && (pr.xi[0] - 1.0).abs() < 1e-12 && !pr.inside);
    }
}
