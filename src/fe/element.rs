//! Trilinear 8-node hexahedron (Q1) shape functions, 2×2×2 Gauss quadrature,
//! and bilinear quadrilateral faces for surface loads.
//!
//! Node numbering follows Abaqus/CalculiX C3D8: nodes 0–3 on the face
//! ζ = −1 (counter-clockwise seen from +ζ), nodes 4–7 above them on ζ = +1.

/// Natural coordinates of the 8 nodes (ξ, η, ζ) in [−1, 1]³.
pub const HEX8_NODES: [[f64; 3]; 8] = [
    [-1.0, -1.0, -1.0],
    [1.0, -1.0, -1.0],
    [1.0, 1.0, -1.0],
    [-1.0, 1.0, -1.0],
    [-1.0, -1.0, 1.0],
    [1.0, -1.0, 1.0],
    [1.0, 1.0, 1.0],
    [-1.0, 1.0, 1.0],
];

/// Local node lists of the six faces, ordered so that the right-hand rule
/// gives the *outward* normal of a positively oriented element. Face `k`
/// corresponds to the Abaqus/CalculiX face label `S{k+1}` (same node set).
pub const HEX8_FACES: [[usize; 4]; 6] = [
    [0, 3, 2, 1],
    [4, 5, 6, 7],
    [0, 1, 5, 4],
    [1, 2, 6, 5],
    [2, 3, 7, 6],
    [3, 0, 4, 7],
];

/// 1/√3, the abscissa of 2-point Gauss–Legendre quadrature (weights 1).
pub const GAUSS2: f64 = 0.577_350_269_189_625_8;

/// Shape function values at natural coordinates `xi`.
pub fn hex8_shape(xi: [f64; 3]) -> [f64; 8] {
    let mut n = [0.0; 8];
    for (a, na) in n.iter_mut().enumerate() {
        let p = HEX8_NODES[a];
        *na = 0.125 * (1.0 + p[0] * xi[0]) * (1.0 + p[1] * xi[1]) * (1.0 + p[2] * xi[2]);
    }
    n
}

/// Derivatives ∂N_a/∂ξ_i of the shape functions at `xi` (`[a][i]`).
pub fn hex8_shape_derivs(xi: [f64; 3]) -> [[f64; 3]; 8] {
    let mut d = [[0.0; 3]; 8];
    for (a, da) in d.iter_mut().enumerate() {
        let p = HEX8_NODES[a];
        let f = [1.0 + p[0] * xi[0], 1.0 + p[1] * xi[1], 1.0 + p[2] * xi[2]];
        da[0] = 0.125 * p[0] * f[1] * f[2];
        da[1] = 0.125 * f[0] * p[1] * f[2];
        da[2] = 0.125 * f[0] * f[1] * p[2];
    }
    d
}

/// The 2×2×2 Gauss points (all weights are 1).
pub fn gauss_2x2x2() -> [[f64; 3]; 8] {
    let mut g = [[0.0; 3]; 8];
    for (k, gk) in g.iter_mut().enumerate() {
        let p = HEX8_NODES[k];
        *gk = [p[0] * GAUSS2, p[1] * GAUSS2, p[2] * GAUSS2];
    }
    g
}

/// Bilinear quad shape values and derivatives at (ξ, η) for faces:
/// returns `(N[4], dN/dξ[4], dN/dη[4])` with nodes at (−1,−1),(1,−1),(1,1),(−1,1).
pub fn quad4_shape(xi: f64, eta: f64) -> ([f64; 4], [f64; 4], [f64; 4]) {
    const P: [[f64; 2]; 4] = [[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]];
    let mut n = [0.0; 4];
    let mut dxi = [0.0; 4];
    let mut deta = [0.0; 4];
    for a in 0..4 {
        n[a] = 0.25 * (1.0 + P[a][0] * xi) * (1.0 + P[a][1] * eta);
        dxi[a] = 0.25 * P[a][0] * (1.0 + P[a][1] * eta);
        deta[a] = 0.25 * (1.0 + P[a][0] * xi) * P[a][1];
    }
    (n, dxi, deta)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn partition_of_unity_and_derivative_sum() {
        let xi = [0.3, -0.2, 0.7];
        let n = hex8_shape(xi);
        assert!((n.iter().sum::<f64>() - 1.0).abs() < 1e-15);
        let d = hex8_shape_derivs(xi);
        for i in 0..3 {
            let s: f64 = d.iter().map(|r| r[i]).sum();
            assert!(s.abs() < 1e-15);
        }
        // derivatives against finite differences
        let h = 1e-6;
        for i in 0..3 {
            let mut p = xi;
            let mut m = xi;
            p[i] += h;
            m[i] -= h;
            let np = hex8_shape(p);
            let nm = hex8_shape(m);
            for a in 0..8 {
                assert!(((np[a] - nm[a]) / (2.0 * h) - d[a][i]).abs() < 1e-9);
            }
        }
    }

    #[test]
    fn kronecker_property() {
        for a in 0..8 {
            let n = hex8_shape(HEX8_NODES[a]);
            for (b, nb) in n.iter().enumerate() {
                let e = if a == b { 1.0 } else { 0.0 };
                assert!((nb - e).abs() < 1e-15);
            }
        }
    }
}
