//! Element quality of hex8 meshes: Jacobian determinant at the 2×2×2 Gauss
//! points (must be > 0), scaled Jacobian (Verdict definition: minimum over
//! the 8 corners of the determinant of the three unit edge vectors; 1 for a
//! cube) and aspect ratio (longest / shortest of the 12 edges).

use crate::geometry::strictly_positive;
use serde::{Deserialize, Serialize};

use super::{HexMesh, MeshError};

/// Quality summary of a hex mesh.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MeshQuality {
    /// Number of nodes.
    pub n_nodes: usize,
    /// Number of elements.
    pub n_elements: usize,
    /// Elements per part (same order as `HexMesh::parts`).
    pub elements_per_part: Vec<usize>,
    /// Smallest Gauss-point Jacobian determinant (mm³ per unit natural volume).
    pub min_jacobian: f64,
    /// Elements with a Gauss-point Jacobian ≤ 0.
    pub n_inverted: usize,
    /// Smallest scaled Jacobian.
    pub min_scaled_jacobian: f64,
    /// Mean scaled Jacobian.
    pub mean_scaled_jacobian: f64,
    /// Largest edge aspect ratio.
    pub max_aspect_ratio: f64,
    /// Mean edge aspect ratio.
    pub mean_aspect_ratio: f64,
}

const SIGNS: [[f64; 3]; 8] = [
    [-1.0, -1.0, -1.0],
    [1.0, -1.0, -1.0],
    [1.0, 1.0, -1.0],
    [-1.0, 1.0, -1.0],
    [-1.0, -1.0, 1.0],
    [1.0, -1.0, 1.0],
    [1.0, 1.0, 1.0],
    [-1.0, 1.0, 1.0],
];

const EDGES: [[usize; 2]; 12] = [
    [0, 1],
    [1, 2],
    [2, 3],
    [3, 0],
    [4, 5],
    [5, 6],
    [6, 7],
    [7, 4],
    [0, 4],
    [1, 5],
    [2, 6],
    [3, 7],
];

/// Corner neighbours (ξ, η, ζ edges in right-handed order), as in Verdict.
const CORNER: [[usize; 3]; 8] = [
    [1, 3, 4],
    [2, 0, 5],
    [3, 1, 6],
    [0, 2, 7],
    [7, 5, 0],
    [4, 6, 1],
    [5, 7, 2],
    [6, 4, 3],
];

fn det3(a: [f64; 3], b: [f64; 3], c: [f64; 3]) -> f64 {
    a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
        + a[2] * (b[0] * c[1] - b[1] * c[0])
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// Jacobian determinant of a trilinear hex at natural coordinates `xi`.
pub fn hex_jacobian(x: &[[f64; 3]; 8], xi: [f64; 3]) -> f64 {
    let mut j = [[0.0; 3]; 3]; // j[d][k] = ∂x_k/∂ξ_d
    for (n, s) in SIGNS.iter().enumerate() {
        let f = [1.0 + s[0] * xi[0], 1.0 + s[1] * xi[1], 1.0 + s[2] * xi[2]];
        let dn = [
            0.125 * s[0] * f[1] * f[2],
            0.125 * s[1] * f[0] * f[2],
            0.125 * s[2] * f[0] * f[1],
        ];
        for d in 0..3 {
            for k in 0..3 {
                j[d][k] += dn[d] * x[n][k];
            }
        }
    }
    det3(j[0], j[1], j[2])
}

/// Volume of a trilinear hex (2×2×2 Gauss quadrature of det J, exact for
/// trilinear geometry), mm³.
pub fn element_volume(x: &[[f64; 3]; 8]) -> f64 {
    let g = 1.0 / 3f64.sqrt();
    SIGNS
        .iter()
        .map(|s| hex_jacobian(x, [g * s[0], g * s[1], g * s[2]]))
        .sum()
}

/// Gauss-point Jacobians (2×2×2), scaled Jacobian and aspect ratio of one hex.
pub fn element_quality(x: &[[f64; 3]; 8]) -> ([f64; 8], f64, f64) {
    let g = 1.0 / 3f64.sqrt();
    let mut jac = [0.0; 8];
    for (i, s) in SIGNS.iter().enumerate() {
        jac[i] = hex_jacobian(x, [g * s[0], g * s[1], g * s[2]]);
    }
    let mut sj = f64::INFINITY;
    for (c, nb) in CORNER.iter().enumerate() {
        let e: Vec<[f64; 3]> = nb.iter().map(|&n| sub(x[n], x[c])).collect();
        let l: Vec<f64> = e
            .iter()
            .map(|v| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt())
            .collect();
        let d = if l.iter().all(|&v| v > 0.0) {
            det3(e[0], e[1], e[2]) / (l[0] * l[1] * l[2])
        } else {
            0.0
        };
        sj = sj.min(d);
    }
    let lens: Vec<f64> = EDGES
        .iter()
        .map(|e| {
            let v = sub(x[e[1]], x[e[0]]);
            (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
        })
        .collect();
    let lmax = lens.iter().copied().fold(0.0, f64::max);
    let lmin = lens.iter().copied().fold(f64::INFINITY, f64::min);
    let ar = if lmin > 0.0 {
        lmax / lmin
    } else {
        f64::INFINITY
    };
    (jac, sj, ar)
}

/// Quality summary of `mesh` (never fails; see [`check_quality`]).
pub fn mesh_quality(mesh: &HexMesh) -> MeshQuality {
    let mut q = MeshQuality {
        n_nodes: mesh.nodes.len(),
        n_elements: mesh.elements.len(),
        elements_per_part: mesh.part_counts(),
        min_jacobian: f64::INFINITY,
        n_inverted: 0,
        min_scaled_jacobian: f64::INFINITY,
        mean_scaled_jacobian: 0.0,
        max_aspect_ratio: 0.0,
        mean_aspect_ratio: 0.0,
    };
    for el in &mesh.elements {
        let x: [[f64; 3]; 8] = std::array::from_fn(|i| mesh.nodes[el[i]]);
        let (jac, sj, ar) = element_quality(&x);
        let jmin = jac.iter().copied().fold(f64::INFINITY, f64::min);
        if !strictly_positive(jmin) {
            q.n_inverted += 1;
        }
        q.min_jacobian = q.min_jacobian.min(jmin);
        q.min_scaled_jacobian = q.min_scaled_jacobian.min(sj);
        q.max_aspect_ratio = q.max_aspect_ratio.max(ar);
        q.mean_scaled_jacobian += sj;
        q.mean_aspect_ratio += ar;
    }
    let n = mesh.elements.len().max(1) as f64;
    q.mean_scaled_jacobian /= n;
    q.mean_aspect_ratio /= n;
    q
}

/// Quality summary, or an error naming the first element with a Gauss-point
/// Jacobian ≤ 0.
pub fn check_quality(mesh: &HexMesh) -> Result<MeshQuality, MeshError> {
    for (e, el) in mesh.elements.iter().enumerate() {
        let x: [[f64; 3]; 8] = std::array::from_fn(|i| mesh.nodes[el[i]]);
        let g = 1.0 / 3f64.sqrt();
        for (i, s) in SIGNS.iter().enumerate() {
            let det = hex_jacobian(&x, [g * s[0], g * s[1], g * s[2]]);
            if !strictly_positive(det) {
                return Err(MeshError::InvertedElement {
                    element: e,
                    gauss_point: i,
                    det,
                });
            }
        }
    }
    Ok(mesh_quality(mesh))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cube(a: f64, b: f64, c: f64) -> [[f64; 3]; 8] {
        std::array::from_fn(|i| {
            let s = SIGNS[i];
            [
                0.5 * a * (s[0] + 1.0),
                0.5 * b * (s[1] + 1.0),
                0.5 * c * (s[2] + 1.0),
            ]
        })
    }

    #[test]
    fn unit_cube_and_box() {
        let (jac, sj, ar) = element_quality(&cube(2.0, 2.0, 2.0));
        assert!(jac.iter().all(|&j| (j - 1.0).abs() < 1e-14));
        assert!((sj - 1.0).abs() < 1e-14 && (ar - 1.0).abs() < 1e-14);
        assert!((element_volume(&cube(4.0, 2.0, 1.0)) - 8.0).abs() < 1e-13);
        let (jac, sj, ar) = element_quality(&cube(4.0, 2.0, 1.0));
        assert!(jac.iter().all(|&j| (j - 1.0).abs() < 1e-14)); // 4·2·1 / 8
        assert!((sj - 1.0).abs() < 1e-14 && (ar - 4.0).abs() < 1e-14);
    }

    #[test]
    fn inverted_element_is_detected() {
        let mut x = cube(1.0, 1.0, 1.0);
        x.swap(0, 4);
        x.swap(1, 5);
        x.swap(2, 6);
        x.swap(3, 7);
        let (jac, sj, _) = element_quality(&x);
        assert!(jac.iter().all(|&j| j < 0.0) && sj < 0.0);
        let mesh = HexMesh {
            nodes: x.to_vec(),
            elements: vec![[0, 1, 2, 3, 4, 5, 6, 7]],
            element_part: vec![0],
            parts: vec![],
            node_sets: Default::default(),
            face_sets: Default::default(),
        };
        assert!(matches!(
            check_quality(&mesh),
            Err(MeshError::InvertedElement { element: 0, .. })
        ));
        assert_eq!(mesh_quality(&mesh).n_inverted, 1);
    }
}
