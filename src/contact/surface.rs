//! Contact surfaces: bilinear quadrilaterals taken from hexahedron faces
//! (or given directly as node quadruples), their node set, boundary edges,
//! and per-node tributary areas and normals.
//!
//! Orientation: a quad's nodes are ordered so that the right-hand rule
//! (x,ξ × x,η with the corners at (−1,−1), (1,−1), (1,1), (−1,1)) gives the
//! *outward* normal of the body it bounds. [`HEX8_FACES`] already has this
//! order for positively oriented elements, so faces given as
//! `(block, element, face)` need no care; quads given directly must follow it.

use std::collections::BTreeMap;

use nalgebra::Vector3;

use super::ContactError;
use crate::fe::Model;
use crate::fe::element::{GAUSS2, HEX8_FACES, quad4_shape};
use crate::fe::material::Material;

/// 3-vector of f64 used throughout the contact module.
pub type Vec3 = Vector3<f64>;

/// A hexahedron face `(block, element within block, face 0..6)`;
/// face `k` is the Abaqus/CalculiX label `S{k+1}`.
pub type HexFace = (usize, usize, usize);

/// A contact surface made of bilinear quads.
#[derive(Debug, Clone, PartialEq)]
pub struct Surface {
    /// Quads as global node indices (outward right-hand-rule order).
    pub quads: Vec<[usize; 4]>,
    /// Sorted, unique global node indices of the surface.
    pub nodes: Vec<usize>,
    /// Quads as indices into [`Surface::nodes`].
    pub quad_local: Vec<[usize; 4]>,
    /// Per quad and edge e (corners e → e+1): true if no other quad of
    /// the surface shares that edge (edge of the surface boundary).
    pub boundary_edge: Vec<[bool; 4]>,
    /// Element blocks the faces belong to (empty for [`Surface::from_quads`]).
    pub blocks: Vec<usize>,
}

/// Tributary areas and averaged normals of the surface nodes.
#[derive(Debug, Clone, PartialEq)]
pub struct NodalGeometry {
    /// ∫ N_a dA over the quads sharing node a (same order as `Surface::nodes`).
    pub areas: Vec<f64>,
    /// Unit normals ∫ N_a n dA / |…| (zero vector if degenerate).
    pub normals: Vec<Vec3>,
}

impl Surface {
    /// Builds a surface from hexahedron faces of `model`.
    pub fn from_faces(model: &Model, faces: &[HexFace]) -> Result<Self, ContactError> {
        let mut quads = Vec::with_capacity(faces.len());
        let mut blocks = Vec::new();
        for &(b, e, f) in faces {
            let blk = model.blocks.get(b).ok_or_else(|| {
                ContactError::InvalidSurface(format!("face ({b}, {e}, {f}): no block {b}"))
            })?;
            let conn = blk.elements.get(e).ok_or_else(|| {
                ContactError::InvalidSurface(format!("face ({b}, {e}, {f}): no element {e}"))
            })?;
            let loc = HEX8_FACES.get(f).ok_or_else(|| {
                ContactError::InvalidSurface(format!("face ({b}, {e}, {f}): face must be 0..6"))
            })?;
            quads.push([conn[loc[0]], conn[loc[1]], conn[loc[2]], conn[loc[3]]]);
            if !blocks.contains(&b) {
                blocks.push(b);
            }
        }
        blocks.sort_unstable();
        let mut s = Self::from_quads(model.nodes.len(), quads)?;
        s.blocks = blocks;
        Ok(s)
    }

    /// Builds a surface from node quadruples (outward right-hand-rule order);
    /// `n_nodes` is the number of model nodes (for index validation).
    pub fn from_quads(n_nodes: usize, quads: Vec<[usize; 4]>) -> Result<Self, ContactError> {
        if quads.is_empty() {
            return Err(ContactError::InvalidSurface("surface has no faces".into()));
        }
        let mut nodes: Vec<usize> = Vec::with_capacity(4 * quads.len());
        for (k, q) in quads.iter().enumerate() {
            for a in 0..4 {
                if q[a] >= n_nodes {
                    return Err(ContactError::InvalidSurface(format!(
                        "quad {k}: node {} out of range ({n_nodes} nodes)",
                        q[a]
                    )));
                }
                for b in a + 1..4 {
                    if q[a] == q[b] {
                        return Err(ContactError::InvalidSurface(format!(
                            "quad {k}: repeated node {}",
                            q[a]
                        )));
                    }
                }
            }
            nodes.extend_from_slice(q);
        }
        nodes.sort_unstable();
        nodes.dedup();
        let local = |g: usize| nodes.binary_search(&g).unwrap_or(0);
        let quad_local: Vec<[usize; 4]> = quads
            .iter()
            .map(|q| [local(q[0]), local(q[1]), local(q[2]), local(q[3])])
            .collect();
        let mut edge_count: BTreeMap<(usize, usize), usize> = BTreeMap::new();
        for q in &quads {
            for e in 0..4 {
                let (a, b) = (q[e], q[(e + 1) % 4]);
                *edge_count.entry((a.min(b), a.max(b))).or_insert(0) += 1;
            }
        }
        let boundary_edge = quads
            .iter()
            .map(|q| {
                let mut be = [false; 4];
                for e in 0..4 {
                    let (a, b) = (q[e], q[(e + 1) % 4]);
                    be[e] = edge_count.get(&(a.min(b), a.max(b))) == Some(&1);
                }
                be
            })
            .collect();
        Ok(Self {
            quads,
            nodes,
            quad_local,
            boundary_edge,
            blocks: Vec::new(),
        })
    }

    /// Corner positions of every quad for nodal positions `x` (global index).
    pub fn quad_positions(&self, x: &[Vec3]) -> Vec<[Vec3; 4]> {
        self.quads
            .iter()
            .map(|q| [x[q[0]], x[q[1]], x[q[2]], x[q[3]]])
            .collect()
    }

    /// Tributary areas and normals at nodal positions `x` (global index),
    /// by 2×2 Gauss quadrature of N_a and N_a n over each quad (exact for
    /// flat parallelograms). Quads are visited in order (deterministic).
    pub fn nodal_geometry(&self, x: &[Vec3]) -> NodalGeometry {
        let n = self.nodes.len();
        let mut areas = vec![0.0; n];
        let mut nv = vec![Vec3::zeros(); n];
        let gp = [-GAUSS2, GAUSS2];
        for (q, ql) in self.quads.iter().zip(&self.quad_local) {
            for &xi in &gp {
                for &eta in &gp {
                    let (sh, dxi, deta) = quad4_shape(xi, eta);
                    let mut tx = Vec3::zeros();
                    let mut te = Vec3::zeros();
                    for a in 0..4 {
                        tx += dxi[a] * x[q[a]];
                        te += deta[a] * x[q[a]];
                    }
                    let c = tx.cross(&te);
                    let j = c.norm();
                    for a in 0..4 {
                        areas[ql[a]] += sh[a] * j;
                        nv[ql[a]] += sh[a] * c;
                    }
                }
            }
        }
        let normals = nv
            .into_iter()
            .map(|v| {
                let l = v.norm();
                if l > 0.0 { v / l } else { Vec3::zeros() }
            })
            .collect();
        NodalGeometry { areas, normals }
    }

    /// Mean edge length of the quads at positions `x` (a characteristic
    /// element size for penalty scaling and search radii).
    pub fn mean_edge_length(&self, x: &[Vec3]) -> f64 {
        let mut s = 0.0;
        for q in &self.quads {
            for e in 0..4 {
                s += (x[q[(e + 1) % 4]] - x[q[e]]).norm();
            }
        }
        s / (4.0 * self.quads.len() as f64)
    }

    /// Smallest effective Young's modulus E = 9KG/(3K+G) (or E for St
    /// Venant–Kirchhoff) over the deformable blocks the faces belong to,
    /// or `None` when the surface has no deformable block (rigid or quads).
    pub fn effective_modulus(&self, model: &Model) -> Option<f64> {
        self.blocks
            .iter()
            .filter_map(|&b| model.blocks.get(b))
            .filter_map(|b| match b.material {
                Material::NeoHookean {
                    bulk_modulus: k,
                    shear_modulus: g,
                }
                | Material::NeoHookeanUncoupled {
                    shear_modulus: g,
                    bulk_modulus: k,
                } => Some(9.0 * k * g / (3.0 * k + g)),
                Material::StVenantKirchhoff { youngs_modulus, .. } => Some(youngs_modulus),
                Material::Rigid { .. } => None,
            })
            .fold(None, |m: Option<f64>, e| Some(m.map_or(e, |v| v.min(e))))
    }
}

/// Current positions X + u of all model nodes.
pub fn current_positions(reference: &[[f64; 3]], displacements: &[[f64; 3]]) -> Vec<Vec3> {
    reference
        .iter()
        .zip(displacements)
        .map(|(x, u)| Vec3::new(x[0] + u[0], x[1] + u[1], x[2] + u[2]))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn areas_of_a_flat_grid_sum_to_the_total_and_normals_point_up() {
        // 2×2 unit quads in the plane z = 0, counter-clockwise from +z
        let mut x = Vec::new();
        for j in 0..3 {
            for i in 0..3 {
                x.push(Vec3::new(i as f64, j as f64, 0.0));
            }
        }
        let id = |i: usize, j: usize| i + 3 * j;
        let mut quads = Vec::new();
        for j in 0..2 {
            for i in 0..2 {
                quads.push([id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1)]);
            }
        }
        let s = Surface::from_quads(9, quads).unwrap();
        let g = s.nodal_geometry(&x);
        let total: f64 = g.areas.iter().sum();
        assert!((total - 4.0).abs() < 1e-14);
        assert!((g.areas[s.nodes.binary_search(&id(1, 1)).unwrap()] - 1.0).abs() < 1e-14);
        assert!((g.areas[s.nodes.binary_search(&id(0, 0)).unwrap()] - 0.25).abs() < 1e-14);
        for n in &g.normals {
            assert!((n - Vec3::new(0.0, 0.0, 1.0)).norm() < 1e-14);
        }
        // interior edges are not boundary edges
        let nb: usize = s.boundary_edge.iter().flatten().filter(|b| **b).count();
        assert_eq!(nb, 8);
    }

    #[test]
    fn bad_input_is_a_typed_error() {
        assert!(Surface::from_quads(3, vec![[0, 1, 2, 3]]).is_err());
        assert!(Surface::from_quads(4, vec![[0, 1, 1, 3]]).is_err());
        assert!(Surface::from_quads(4, vec![]).is_err());
        let m = Model::default();
        assert!(Surface::from_faces(&m, &[(0, 0, 0)]).is_err());
    }
}
