//! 2-D quadrilateral meshes of parameter domains (the first stage of the
//! mesher: parameter-domain quad mesh → map to 3-D surfaces → extrude).
//!
//! Generators: an O-grid ("butterfly") disc with no degenerate pole cells;
//! a structured annulus/annular sector between two star-shaped polar curves
//! (the acetabular lunate); a ring between two parametric curves (an O-grid
//! *around a hole* with any outer boundary, e.g. a square — for osteochondral
//! graft holes in the knee); structured rectangles; welding of blocks into
//! one conforming mesh ([`QuadMesh2::merge`]); and cell masks
//! ([`QuadMesh2::retain`], e.g. fossa and notch). Cells are always
//! counter-clockwise.

use crate::geometry::strictly_positive;
use std::collections::BTreeMap;
use std::f64::consts::PI;

use super::MeshError;

/// A 2-D quad mesh: points in the parameter plane and CCW cells.
#[derive(Debug, Clone, PartialEq)]
pub struct QuadMesh2 {
    /// Node coordinates in the parameter plane.
    pub points: Vec<[f64; 2]>,
    /// Cells (4 node indices, counter-clockwise).
    pub quads: Vec<[usize; 4]>,
}

/// Signed area of a quad (positive if counter-clockwise).
pub fn signed_area(p: &[[f64; 2]], q: &[usize; 4]) -> f64 {
    let mut a = 0.0;
    for i in 0..4 {
        let (u, v) = (p[q[i]], p[q[(i + 1) % 4]]);
        a += u[0] * v[1] - v[0] * u[1];
    }
    0.5 * a
}

impl QuadMesh2 {
    /// Nodes on the patch boundary (on an edge that only one cell uses),
    /// sorted.
    pub fn boundary_nodes(&self) -> Vec<usize> {
        let mut edges: BTreeMap<(usize, usize), usize> = BTreeMap::new();
        for q in &self.quads {
            for i in 0..4 {
                let (a, b) = (q[i], q[(i + 1) % 4]);
                *edges.entry((a.min(b), a.max(b))).or_default() += 1;
            }
        }
        let mut out: Vec<usize> = edges
            .into_iter()
            .filter(|(_, n)| *n == 1)
            .flat_map(|((a, b), _)| [a, b])
            .collect();
        out.sort_unstable();
        out.dedup();
        out
    }

    /// Centroid (mean of the corners) of cell `c`.
    pub fn centroid(&self, c: usize) -> [f64; 2] {
        let q = self.quads[c];
        let mut s = [0.0; 2];
        for &n in &q {
            s[0] += 0.25 * self.points[n][0];
            s[1] += 0.25 * self.points[n][1];
        }
        s
    }

    /// Make every cell counter-clockwise; errors on a degenerate cell.
    fn orient(mut self) -> Result<Self, MeshError> {
        for (i, q) in self.quads.iter_mut().enumerate() {
            let a = signed_area(&self.points, q);
            if !strictly_positive(a.abs()) {
                return Err(MeshError::DegenerateCell { cell: i });
            }
            if a < 0.0 {
                q.swap(1, 3);
            }
        }
        Ok(self)
    }

    /// Keep the cells for which `keep(cell, centroid)` is true (masks such as
    /// fossa or notch) and drop nodes no longer used (renumbered in order).
    pub fn retain<F: Fn(usize, [f64; 2]) -> bool>(&self, keep: F) -> QuadMesh2 {
        let kept: Vec<[usize; 4]> = (0..self.quads.len())
            .filter(|&c| keep(c, self.centroid(c)))
            .map(|c| self.quads[c])
            .collect();
        let mut map = vec![usize::MAX; self.points.len()];
        let mut points = Vec::new();
        for q in &kept {
            for &n in q {
                if map[n] == usize::MAX {
                    map[n] = usize::MAX - 1;
                }
            }
        }
        for (i, m) in map.iter_mut().enumerate() {
            if *m == usize::MAX - 1 {
                *m = points.len();
                points.push(self.points[i]);
            }
        }
        let quads = kept
            .iter()
            .map(|q| [map[q[0]], map[q[1]], map[q[2]], map[q[3]]])
            .collect();
        QuadMesh2 { points, quads }
    }

    /// O-grid ("butterfly") mesh of the disc of radius `radius` about the
    /// origin: an `n × n` core square of half-side `core` blended to the
    /// circle by four blocks of `n_ring` radial cells. The rim has `4n`
    /// edges. Requires `0 < core < radius/√2`, `n ≥ 1`, `n_ring ≥ 1`.
    pub fn disc_ogrid(radius: f64, core: f64, n: usize, n_ring: usize) -> Result<Self, MeshError> {
        let shape_ok = radius.is_finite() && core > 0.0 && core < radius / 2f64.sqrt();
        if !shape_ok || n == 0 || n_ring == 0 {
            return Err(MeshError::InvalidParameter {
                name: "disc_ogrid",
                reason: "need radius > 0, 0 < core < radius/√2, n ≥ 1, n_ring ≥ 1",
            });
        }
        let mut points = Vec::new();
        let mut quads = Vec::new();
        // Core grid (n+1)², index i + j (n+1).
        let core_id = |i: usize, j: usize| i + j * (n + 1);
        for j in 0..=n {
            for i in 0..=n {
                points.push([
                    core * (-1.0 + 2.0 * i as f64 / n as f64),
                    core * (-1.0 + 2.0 * j as f64 / n as f64),
                ]);
            }
        }
        for j in 0..n {
            for i in 0..n {
                quads.push([
                    core_id(i, j),
                    core_id(i + 1, j),
                    core_id(i + 1, j + 1),
                    core_id(i, j + 1),
                ]);
            }
        }
        // Perimeter of the core, CCW starting at the corner (+core, −core):
        // p in 0..4n; side 0 (x = +core, going up), 1 (y = +core, going left), …
        let per = 4 * n;
        let perim: Vec<usize> = (0..per)
            .map(|p| {
                let (side, k) = (p / n, p % n);
                match side {
                    0 => core_id(n, k),
                    1 => core_id(n - k, n),
                    2 => core_id(0, n - k),
                    _ => core_id(k, 0),
                }
            })
            .collect();
        // Ring k ≥ 1: node p at blend of perimeter point and circle point at
        // angle −π/4 + 2π p / (4n).
        let mut ring_prev = perim.clone();
        for k in 1..=n_ring {
            let s = k as f64 / n_ring as f64;
            let mut ring = Vec::with_capacity(per);
            for (p, &pid) in perim.iter().enumerate() {
                let ang = -PI / 4.0 + 2.0 * PI * p as f64 / per as f64;
                let c = [radius * ang.cos(), radius * ang.sin()];
                let b = points[pid];
                ring.push(points.len());
                points.push([(1.0 - s) * b[0] + s * c[0], (1.0 - s) * b[1] + s * c[1]]);
            }
            for p in 0..per {
                let p1 = (p + 1) % per;
                quads.push([ring_prev[p], ring[p], ring[p1], ring_prev[p1]]);
            }
            ring_prev = ring;
        }
        QuadMesh2 { points, quads }.orient()
    }

    /// Structured rectangle `[x0, x1] × [y0, y1]` with `nx × ny` cells.
    pub fn rectangle(
        x0: f64,
        y0: f64,
        x1: f64,
        y1: f64,
        nx: usize,
        ny: usize,
    ) -> Result<Self, MeshError> {
        if !(x1 > x0
            && y1 > y0
            && x0.is_finite()
            && x1.is_finite()
            && y0.is_finite()
            && y1.is_finite())
            || nx == 0
            || ny == 0
        {
            return Err(MeshError::InvalidParameter {
                name: "rectangle",
                reason: "need x1 > x0, y1 > y0 (finite), nx ≥ 1, ny ≥ 1",
            });
        }
        let mut points = Vec::with_capacity((nx + 1) * (ny + 1));
        for j in 0..=ny {
            for i in 0..=nx {
                points.push([
                    x0 + (x1 - x0) * i as f64 / nx as f64,
                    y0 + (y1 - y0) * j as f64 / ny as f64,
                ]);
            }
        }
        let id = |i: usize, j: usize| i + j * (nx + 1);
        let mut quads = Vec::with_capacity(nx * ny);
        for j in 0..ny {
            for i in 0..nx {
                quads.push([id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1)]);
            }
        }
        QuadMesh2 { points, quads }.orient()
    }

    /// Structured ring/strip between two parametric curves `inner(t)` and
    /// `outer(t)`, `t ∈ [0, 1]`, blended linearly with `n_r` cells across and
    /// `n_t` along. With `closed` the curves are periodic (`t = 1 ≡ t = 0`):
    /// an O-grid ring around a hole whose outer boundary can be any closed
    /// curve (e.g. a square to weld to surrounding blocks with [`QuadMesh2::merge`]).
    pub fn ring_between<F, G>(
        inner: F,
        outer: G,
        closed: bool,
        n_r: usize,
        n_t: usize,
    ) -> Result<Self, MeshError>
    where
        F: Fn(f64) -> [f64; 2],
        G: Fn(f64) -> [f64; 2],
    {
        if n_r == 0 || n_t < if closed { 3 } else { 1 } {
            return Err(MeshError::InvalidParameter {
                name: "ring_between",
                reason: "need n_r ≥ 1 and n_t ≥ 1 (≥ 3 if closed)",
            });
        }
        let n_cols = if closed { n_t } else { n_t + 1 };
        let mut points = Vec::with_capacity(n_cols * (n_r + 1));
        for j in 0..n_cols {
            let t = j as f64 / n_t as f64;
            let (a, b) = (inner(t), outer(t));
            if !(a.iter().chain(&b).all(|c| c.is_finite())) {
                return Err(MeshError::InvalidParameter {
                    name: "ring_between",
                    reason: "boundary curves must be finite",
                });
            }
            for i in 0..=n_r {
                let s = i as f64 / n_r as f64;
                points.push([(1.0 - s) * a[0] + s * b[0], (1.0 - s) * a[1] + s * b[1]]);
            }
        }
        let id = |i: usize, j: usize| i + (j % n_cols) * (n_r + 1);
        let mut quads = Vec::with_capacity(n_r * n_t);
        for j in 0..n_t {
            for i in 0..n_r {
                quads.push([id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1)]);
            }
        }
        QuadMesh2 { points, quads }.orient()
    }

    /// Union of two meshes, welding nodes closer than `tol` (so blocks that
    /// share boundary nodes become one conforming mesh). Deterministic:
    /// `self`'s nodes keep their indices; `other`'s unmatched nodes are
    /// appended in order.
    pub fn merge(&self, other: &QuadMesh2, tol: f64) -> Result<QuadMesh2, MeshError> {
        if !(tol > 0.0 && tol.is_finite()) {
            return Err(MeshError::InvalidParameter {
                name: "merge",
                reason: "tolerance must be finite and > 0",
            });
        }
        let key = |p: [f64; 2]| ((p[0] / tol).floor() as i64, (p[1] / tol).floor() as i64);
        let mut grid: std::collections::HashMap<(i64, i64), Vec<usize>> =
            std::collections::HashMap::new();
        let mut points = self.points.clone();
        for (i, p) in points.iter().enumerate() {
            grid.entry(key(*p)).or_default().push(i);
        }
        let mut map = Vec::with_capacity(other.points.len());
        for p in &other.points {
            let (kx, ky) = key(*p);
            let mut found = None;
            'search: for dx in -1..=1 {
                for dy in -1..=1 {
                    if let Some(c) = grid.get(&(kx + dx, ky + dy)) {
                        for &i in c {
                            let q = points[i];
                            if (q[0] - p[0]).hypot(q[1] - p[1]) <= tol {
                                found = Some(i);
                                break 'search;
                            }
                        }
                    }
                }
            }
            let idx = found.unwrap_or_else(|| {
                points.push(*p);
                grid.entry((kx, ky)).or_default().push(points.len() - 1);
                points.len() - 1
            });
            map.push(idx);
        }
        let mut quads = self.quads.clone();
        quads.extend(other.quads.iter().map(|q| q.map(|n| map[n])));
        for (c, q) in quads.iter().enumerate() {
            let mut s = *q;
            s.sort_unstable();
            if s.windows(2).any(|w| w[0] == w[1]) {
                return Err(MeshError::DegenerateCell { cell: c });
            }
        }
        Ok(QuadMesh2 { points, quads })
    }

    /// Structured mesh of the region between two star-shaped curves given in
    /// polar form, `inner(φ) ≤ ρ ≤ outer(φ)`, for `φ ∈ [phi0, phi1]`, with
    /// `n_r × n_phi` cells. If `phi1 − phi0` is a full turn (within 1e-12) the
    /// mesh is closed (an O-grid ring around a hole). Requires
    /// `0 ≤ inner < outer` along the range.
    pub fn annulus_sector<F, G>(
        inner: F,
        outer: G,
        phi0: f64,
        phi1: f64,
        n_r: usize,
        n_phi: usize,
    ) -> Result<Self, MeshError>
    where
        F: Fn(f64) -> f64,
        G: Fn(f64) -> f64,
    {
        let span = phi1 - phi0;
        if !(span > 0.0 && span <= 2.0 * PI + 1e-12) || n_r == 0 || n_phi == 0 {
            return Err(MeshError::InvalidParameter {
                name: "annulus_sector",
                reason: "need 0 < phi1 − phi0 ≤ 2π, n_r ≥ 1, n_phi ≥ 1",
            });
        }
        let closed = (span - 2.0 * PI).abs() < 1e-12;
        let n_cols = if closed { n_phi } else { n_phi + 1 };
        let mut points = Vec::with_capacity(n_cols * (n_r + 1));
        for j in 0..n_cols {
            let phi = phi0 + span * j as f64 / n_phi as f64;
            let (ri, ro) = (inner(phi), outer(phi));
            if !(ri >= 0.0 && ro > ri && ro.is_finite()) {
                return Err(MeshError::InvalidParameter {
                    name: "annulus_sector",
                    reason: "boundaries must satisfy 0 ≤ inner < outer",
                });
            }
            for i in 0..=n_r {
                let r = ri + (ro - ri) * i as f64 / n_r as f64;
                points.push([r * phi.cos(), r * phi.sin()]);
            }
        }
        let id = |i: usize, j: usize| i + (j % n_cols) * (n_r + 1);
        let mut quads = Vec::with_capacity(n_r * n_phi);
        for j in 0..n_phi {
            for i in 0..n_r {
                quads.push([id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1)]);
            }
        }
        QuadMesh2 { points, quads }.orient()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn area(m: &QuadMesh2) -> f64 {
        m.quads.iter().map(|q| signed_area(&m.points, q)).sum()
    }

    #[test]
    fn boundary_nodes_are_the_outer_ring_of_a_grid() {
        // 3 × 2 cells on a 4 × 3 node grid: all nodes but the 2 inner ones
        let points = (0..12).map(|k| [(k % 4) as f64, (k / 4) as f64]).collect();
        let quads = (0..2)
            .flat_map(|j| (0..3).map(move |i| (i, j)))
            .map(|(i, j)| {
                let n = j * 4 + i;
                [n, n + 1, n + 5, n + 4]
            })
            .collect();
        let m = QuadMesh2 { points, quads };
        assert_eq!(m.boundary_nodes(), vec![0, 1, 2, 3, 4, 7, 8, 9, 10, 11]);
        // a disc's boundary is its outer circle
        let d = QuadMesh2::disc_ogrid(1.0, 0.4, 8, 6).unwrap();
        let b = d.boundary_nodes();
        assert_eq!(b.len(), 32);
        for &n in &b {
            let p = d.points[n];
            assert!(((p[0] * p[0] + p[1] * p[1]).sqrt() - 1.0).abs() < 1e-9);
        }
    }

    #[test]
    fn disc_is_ccw_conforming_and_covers_the_disc() {
        let m = QuadMesh2::disc_ogrid(1.0, 0.4, 8, 6).unwrap();
        assert_eq!(m.quads.len(), 64 + 4 * 8 * 6);
        assert_eq!(m.points.len(), 81 + 32 * 6);
        assert!(m.quads.iter().all(|q| signed_area(&m.points, q) > 0.0));
        // polygon area of a 32-gon inscribed in the unit circle
        let poly = 0.5 * 32.0 * (2.0 * PI / 32.0).sin();
        assert!((area(&m) - poly).abs() < 1e-12, "{}", area(&m));
        // every interior edge shared by exactly two cells, boundary edges once
        let mut edges = std::collections::HashMap::new();
        for q in &m.quads {
            for i in 0..4 {
                let (a, b) = (q[i], q[(i + 1) % 4]);
                *edges.entry((a.min(b), a.max(b))).or_insert(0) += 1;
            }
        }
        assert!(edges.values().all(|&c| c == 1 || c == 2));
        assert_eq!(edges.values().filter(|&&c| c == 1).count(), 32);
    }

    #[test]
    fn annulus_closed_and_open() {
        let ring = QuadMesh2::annulus_sector(|_| 0.5, |_| 1.0, 0.0, 2.0 * PI, 3, 24).unwrap();
        assert_eq!(ring.points.len(), 24 * 4);
        assert_eq!(ring.quads.len(), 72);
        let exact = 0.5 * 24.0 * (2.0 * PI / 24.0).sin() * (1.0 - 0.25);
        assert!((area(&ring) - exact).abs() < 1e-12);
        let sector = QuadMesh2::annulus_sector(|_| 0.5, |_| 1.0, 0.5, 5.0, 3, 20).unwrap();
        assert_eq!(sector.points.len(), 21 * 4);
        assert!(
            sector
                .quads
                .iter()
                .all(|q| signed_area(&sector.points, q) > 0.0)
        );
        assert!(QuadMesh2::annulus_sector(|_| 1.0, |_| 0.5, 0.0, 1.0, 2, 2).is_err());
        assert!(QuadMesh2::annulus_sector(|_| 0.1, |_| 0.5, 0.0, 1.0, 0, 2).is_err());
    }

    /// Knee-style block structure: an O-grid ring from a round hole to a
    /// square, welded to a rectangular block on its right side.
    #[test]
    fn hole_in_a_square_welded_to_a_block() {
        let (r, a, k) = (3.0, 8.0, 6); // hole radius, square half-side, cells per side
        let square = |t: f64| {
            // perimeter by arc length, CCW from the corner (a, −a)
            let u = 4.0 * t.rem_euclid(1.0);
            let (side, f) = ((u.floor() as usize).min(3), u - u.floor().min(3.0));
            let f = -a + 2.0 * a * f;
            match side {
                0 => [a, f],
                1 => [-f, a],
                2 => [-a, -f],
                _ => [f, -a],
            }
        };
        let circle = |t: f64| {
            let ang = -PI / 4.0 + 2.0 * PI * t;
            [r * ang.cos(), r * ang.sin()]
        };
        let ring = QuadMesh2::ring_between(circle, square, true, 4, 4 * k).unwrap();
        assert_eq!(ring.quads.len(), 4 * 4 * k);
        let block = QuadMesh2::rectangle(a, -a, 2.0 * a, a, 5, k).unwrap();
        let m = ring.merge(&block, 1e-9).unwrap();
        // k + 1 nodes welded on the shared side
        assert_eq!(
            m.points.len(),
            ring.points.len() + block.points.len() - (k + 1)
        );
        assert!(m.quads.iter().all(|q| signed_area(&m.points, q) > 0.0));
        let mut edges = std::collections::HashMap::new();
        for q in &m.quads {
            for i in 0..4 {
                let (p, s) = (q[i], q[(i + 1) % 4]);
                *edges.entry((p.min(s), p.max(s))).or_insert(0) += 1;
            }
        }
        assert!(edges.values().all(|&c| c == 1 || c == 2), "conforming");
        // boundary: hole (4k) + square minus shared side (3k) + block (2·5 + k)
        let boundary = edges.values().filter(|&&c| c == 1).count();
        assert_eq!(boundary, 4 * k + 3 * k + k + 10);
        let exact = (2.0 * a) * (2.0 * a)
            - 0.5 * (4 * k) as f64 * (2.0 * PI / (4 * k) as f64).sin() * r * r
            + a * 2.0 * a;
        let area: f64 = m.quads.iter().map(|q| signed_area(&m.points, q)).sum();
        assert!((area - exact).abs() < 1e-9, "{area} vs {exact}");
        assert!(QuadMesh2::rectangle(0.0, 0.0, -1.0, 1.0, 2, 2).is_err());
        assert!(ring.merge(&block, 0.0).is_err());
    }

    #[test]
    fn retain_masks_cells_and_compacts_nodes() {
        let m = QuadMesh2::disc_ogrid(1.0, 0.4, 4, 2).unwrap();
        let half = m.retain(|_, c| c[0] > 0.0);
        assert!(half.quads.len() < m.quads.len() && !half.quads.is_empty());
        assert!(half.quads.iter().flatten().all(|&n| n < half.points.len()));
        let used: std::collections::BTreeSet<usize> =
            half.quads.iter().flatten().copied().collect();
        assert_eq!(used.len(), half.points.len());
        assert!(
            half.quads
                .iter()
                .all(|q| signed_area(&half.points, q) > 0.0)
        );
    }
}
