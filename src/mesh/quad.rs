//! 2-D quadrilateral meshes of parameter domains (the first stage of the
//! mesher: parameter-domain quad mesh → map to 3-D surfaces → extrude).
//!
//! Generators: an O-grid ("butterfly") disc with no degenerate pole cells,
//! and a structured annulus/annular sector between two star-shaped boundary
//! curves (an O-grid *around a hole*: the acetabular lunate now, osteochondral
//! graft holes in the knee later). Cells are always counter-clockwise.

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
            if !(a.abs() > 0.0) {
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
        if !(radius > 0.0 && radius.is_finite())
            || !(core > 0.0 && core < radius / 2f64.sqrt())
            || n == 0
            || n_ring == 0
        {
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
