//! A bounding-volume hierarchy over a triangle surface: ray casts (every
//! crossing along a ray, for the radial surfaces of the hip) and box
//! queries (candidate pairs for the self-intersection check).
//!
//! Axis-aligned boxes, median split on the longest axis of the triangle
//! centroids, leaves of at most [`LEAF`] triangles; traversal with an
//! explicit stack. Ray–triangle tests are Möller–Trumbore in double
//! precision with a small inclusive tolerance on the barycentric
//! coordinates, so a ray through a shared edge or corner is never lost
//! between its triangles (duplicate crossings at the same distance are
//! merged).

use super::TriMesh;

/// Most triangles in a leaf.
pub const LEAF: usize = 4;

#[derive(Debug, Clone, Copy, PartialEq)]
struct Node {
    lo: [f64; 3],
    hi: [f64; 3],
    /// Leaf: first index into `order`; inner: index of the first child
    /// (the second is `first + 1`).
    first: u32,
    /// Triangles in a leaf; 0 for an inner node.
    count: u32,
}

/// One crossing of a ray with the surface.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    /// Distance along the (unit) ray.
    pub t: f64,
    /// Triangle index in the mesh.
    pub triangle: u32,
}

/// The hierarchy, with its own copy of the triangles' corners.
#[derive(Debug, Clone, PartialEq)]
pub struct Bvh {
    nodes: Vec<Node>,
    order: Vec<u32>,
    corners: Vec<[[f64; 3]; 3]>,
}

fn bounds(c: &[[f64; 3]; 3]) -> ([f64; 3], [f64; 3]) {
    let mut lo = c[0];
    let mut hi = c[0];
    for p in &c[1..] {
        for k in 0..3 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    (lo, hi)
}

impl Bvh {
    /// Build the hierarchy of `mesh`'s triangles.
    pub fn new(mesh: &TriMesh) -> Self {
        let corners: Vec<[[f64; 3]; 3]> = mesh
            .triangles
            .iter()
            .map(|t| t.map(|v| mesh.vertices[v as usize]))
            .collect();
        let centroid: Vec<[f64; 3]> = corners
            .iter()
            .map(|c| std::array::from_fn(|k| (c[0][k] + c[1][k] + c[2][k]) / 3.0))
            .collect();
        let mut order: Vec<u32> = (0..corners.len() as u32).collect();
        let mut nodes = vec![Node {
            lo: [0.0; 3],
            hi: [0.0; 3],
            first: 0,
            count: 0,
        }];
        // (node, start, end) ranges of `order` still to split
        let mut todo = vec![(0usize, 0usize, order.len())];
        while let Some((node, start, end)) = todo.pop() {
            let mut lo = [f64::INFINITY; 3];
            let mut hi = [f64::NEG_INFINITY; 3];
            let mut clo = [f64::INFINITY; 3];
            let mut chi = [f64::NEG_INFINITY; 3];
            for &t in &order[start..end] {
                let (a, b) = bounds(&corners[t as usize]);
                let c = centroid[t as usize];
                for k in 0..3 {
                    lo[k] = lo[k].min(a[k]);
                    hi[k] = hi[k].max(b[k]);
                    clo[k] = clo[k].min(c[k]);
                    chi[k] = chi[k].max(c[k]);
                }
            }
            nodes[node].lo = lo;
            nodes[node].hi = hi;
            let axis = (0..3)
                .max_by(|&a, &b| (chi[a] - clo[a]).total_cmp(&(chi[b] - clo[b])))
                .unwrap_or(0);
            if end - start <= LEAF || chi[axis] - clo[axis] <= 0.0 {
                nodes[node].first = start as u32;
                nodes[node].count = (end - start) as u32;
                continue;
            }
            let mid = start + (end - start) / 2;
            order[start..end].select_nth_unstable_by(mid - start, |&a, &b| {
                centroid[a as usize][axis].total_cmp(&centroid[b as usize][axis])
            });
            let child = nodes.len();
            let empty = Node {
                lo: [0.0; 3],
                hi: [0.0; 3],
                first: 0,
                count: 0,
            };
            nodes.push(empty);
            nodes.push(empty);
            nodes[node].first = child as u32;
            todo.push((child, start, mid));
            todo.push((child + 1, mid, end));
        }
        Self {
            nodes,
            order,
            corners,
        }
    }

    /// Number of triangles.
    pub fn len(&self) -> usize {
        self.corners.len()
    }

    /// Whether there are no triangles.
    pub fn is_empty(&self) -> bool {
        self.corners.is_empty()
    }

    /// Every crossing of the ray `origin + t·dir` (`dir` a unit vector,
    /// `t > 0`) with the surface, nearest first; crossings closer than
    /// 1e-9 mm (relative) are one.
    pub fn ray_hits(&self, origin: [f64; 3], dir: [f64; 3]) -> Vec<Hit> {
        let mut hits = Vec::new();
        if self.corners.is_empty() {
            return hits;
        }
        let inv = dir.map(|d| 1.0 / d);
        let mut stack = vec![0usize];
        while let Some(n) = stack.pop() {
            let node = &self.nodes[n];
            if !slab(node.lo, node.hi, origin, inv) {
                continue;
            }
            if node.count == 0 {
                stack.push(node.first as usize);
                stack.push(node.first as usize + 1);
                continue;
            }
            let first = node.first as usize;
            for &t in &self.order[first..first + node.count as usize] {
                if let Some(d) = ray_triangle(origin, dir, &self.corners[t as usize]) {
                    hits.push(Hit { t: d, triangle: t });
                }
            }
        }
        hits.sort_by(|a, b| a.t.total_cmp(&b.t).then(a.triangle.cmp(&b.triangle)));
        hits.dedup_by(|b, a| (b.t - a.t).abs() <= 1e-9 * (1.0 + a.t.abs()));
        hits
    }

    /// Triangles whose boxes overlap the box `[lo, hi]`.
    pub fn overlapping(&self, lo: [f64; 3], hi: [f64; 3], out: &mut Vec<u32>) {
        out.clear();
        if self.corners.is_empty() {
            return;
        }
        let mut stack = vec![0usize];
        while let Some(n) = stack.pop() {
            let node = &self.nodes[n];
            if (0..3).any(|k| node.lo[k] > hi[k] || node.hi[k] < lo[k]) {
                continue;
            }
            if node.count == 0 {
                stack.push(node.first as usize);
                stack.push(node.first as usize + 1);
                continue;
            }
            let first = node.first as usize;
            for &t in &self.order[first..first + node.count as usize] {
                let (a, b) = bounds(&self.corners[t as usize]);
                if (0..3).all(|k| a[k] <= hi[k] && b[k] >= lo[k]) {
                    out.push(t);
                }
            }
        }
    }
}

/// Does the ray (from `o`, inverse direction `inv`, `t ≥ 0`) meet the box?
fn slab(lo: [f64; 3], hi: [f64; 3], o: [f64; 3], inv: [f64; 3]) -> bool {
    let mut t0 = 0.0f64;
    let mut t1 = f64::INFINITY;
    for k in 0..3 {
        let a = (lo[k] - o[k]) * inv[k];
        let b = (hi[k] - o[k]) * inv[k];
        // 0·∞ (a ray in the box's plane) gives NaN: then the axis decides nothing
        let (a, b) = if a <= b { (a, b) } else { (b, a) };
        if a.is_nan() || b.is_nan() {
            if o[k] < lo[k] || o[k] > hi[k] {
                return false;
            }
            continue;
        }
        t0 = t0.max(a);
        t1 = t1.min(b);
        // a little slack so that rays grazing a flat box are kept
        if t0 > t1 * (1.0 + 1e-12) + 1e-12 {
            return false;
        }
    }
    true
}

pub(crate) fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
pub(crate) fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
pub(crate) fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Barycentric slack of the ray–triangle test.
const EDGE_EPS: f64 = 1e-10;

/// Möller–Trumbore: distance `t > 0` at which the ray meets the triangle.
fn ray_triangle(o: [f64; 3], d: [f64; 3], c: &[[f64; 3]; 3]) -> Option<f64> {
    let e1 = sub(c[1], c[0]);
    let e2 = sub(c[2], c[0]);
    let p = cross(d, e2);
    let det = dot(e1, p);
    let scale = dot(e1, e1).max(dot(e2, e2));
    if det.abs() <= 1e-14 * scale {
        return None;
    }
    let inv = 1.0 / det;
    let s = sub(o, c[0]);
    let u = dot(s, p) * inv;
    if !(-EDGE_EPS..=1.0 + EDGE_EPS).contains(&u) {
        return None;
    }
    let q = cross(s, e1);
    let v = dot(d, q) * inv;
    if v < -EDGE_EPS || u + v > 1.0 + EDGE_EPS {
        return None;
    }
    let t = dot(e2, q) * inv;
    (t > 0.0).then_some(t)
}

/// Where the segment `a`–`b` crosses the triangle `c` strictly inside (not
/// at the segment's ends, not on the triangle's edges), if it does.
pub(crate) fn segment_crossing(a: [f64; 3], b: [f64; 3], c: &[[f64; 3]; 3]) -> Option<[f64; 3]> {
    let d = sub(b, a);
    let len = dot(d, d).sqrt();
    if len == 0.0 {
        return None;
    }
    let e1 = sub(c[1], c[0]);
    let e2 = sub(c[2], c[0]);
    let p = cross(d, e2);
    let det = dot(e1, p);
    let scale = dot(e1, e1).max(dot(e2, e2)).sqrt() * len;
    if det.abs() <= 1e-9 * scale * scale.sqrt().max(1.0) {
        return None;
    }
    let inv = 1.0 / det;
    let s = sub(a, c[0]);
    let u = dot(s, p) * inv;
    let q = cross(s, e1);
    let v = dot(d, q) * inv;
    let t = dot(e2, q) * inv;
    let eps = 1e-9;
    (u > eps && v > eps && u + v < 1.0 - eps && t > eps && t < 1.0 - eps)
        .then(|| std::array::from_fn(|k| a[k] + t * d[k]))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An octahedron of radius 2 about (1, 1, 1).
    fn octahedron() -> TriMesh {
        let c = [1.0, 1.0, 1.0];
        let mut vertices = Vec::new();
        for k in 0..3 {
            for s in [2.0, -2.0] {
                let mut p = c;
                p[k] += s;
                vertices.push(p);
            }
        }
        // +x 0, -x 1, +y 2, -y 3, +z 4, -z 5
        let triangles = vec![
            [0, 2, 4],
            [2, 1, 4],
            [1, 3, 4],
            [3, 0, 4],
            [2, 0, 5],
            [1, 2, 5],
            [3, 1, 5],
            [0, 3, 5],
        ];
        TriMesh {
            vertices,
            triangles,
        }
    }

    #[test]
    fn rays_from_inside_cross_once_even_through_edges_and_corners() {
        let b = Bvh::new(&octahedron());
        for dir in [
            [1.0, 0.0, 0.0],
            [0.0, 0.0, -1.0],
            [
                std::f64::consts::FRAC_1_SQRT_2,
                std::f64::consts::FRAC_1_SQRT_2,
                0.0,
            ],
            [0.6, 0.0, 0.8],
            [0.48, 0.6, 0.64],
        ] {
            let hits = b.ray_hits([1.0, 1.0, 1.0], dir);
            assert_eq!(hits.len(), 1, "{dir:?}: {hits:?}");
            // the face x + y + z = 2 (about the centre) along dir
            let l1: f64 = dir.iter().map(|d| d.abs()).sum();
            assert!((hits[0].t - 2.0 / l1).abs() < 1e-12);
        }
        // from outside, through the middle: in and out
        let hits = b.ray_hits([-5.0, 1.0, 1.0], [1.0, 0.0, 0.0]);
        assert_eq!(hits.len(), 2);
        assert!((hits[0].t - 4.0).abs() < 1e-12 && (hits[1].t - 8.0).abs() < 1e-12);
        // a miss
        assert!(b.ray_hits([-5.0, 5.0, 1.0], [1.0, 0.0, 0.0]).is_empty());
        let mut out = Vec::new();
        b.overlapping([2.5, 0.0, 0.0], [4.0, 2.0, 2.0], &mut out);
        out.sort_unstable();
        assert_eq!(out, vec![0, 3, 4, 7]);
    }

    #[test]
    fn segments_cross_only_strictly() {
        let tri = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
        let p = segment_crossing([0.2, 0.3, -1.0], [0.2, 0.3, 3.0], &tri).unwrap();
        assert!((p[0] - 0.2).abs() < 1e-15 && (p[1] - 0.3).abs() < 1e-15 && p[2].abs() < 1e-15);
        let none = |a, b| segment_crossing(a, b, &tri).is_none();
        assert!(none([0.2, 0.2, 0.0], [0.2, 0.2, 1.0]), "touching end");
        assert!(none([0.0, 0.0, -1.0], [0.0, 0.0, 1.0]), "through a corner");
        assert!(none([0.8, 0.8, -1.0], [0.8, 0.8, 1.0]), "outside");
    }
}
