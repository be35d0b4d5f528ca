//! A triangle sheet as a radial surface `r(u)` about the origin (the joint
//! centre): the distance to its first crossing along the ray from the
//! origin in direction `u`, found with a [`Bvh`].

use super::TriMesh;
use super::bvh::Bvh;

/// A triangle sheet queried along rays from the origin (mm).
#[derive(Debug, Clone, PartialEq)]
pub struct Sheet {
    /// The triangles.
    pub mesh: TriMesh,
    bvh: Bvh,
}

impl Sheet {
    /// The sheet of `mesh`.
    pub fn new(mesh: TriMesh) -> Self {
        let bvh = Bvh::new(&mesh);
        Self { mesh, bvh }
    }

    /// Distance from the origin to the sheet's first crossing along unit
    /// `u`; NaN where the ray misses it.
    pub fn radius(&self, u: [f64; 3]) -> f64 {
        self.bvh
            .ray_hits([0.0; 3], u)
            .first()
            .map_or(f64::NAN, |h| h.t)
    }

    /// How many times the ray from the origin along `u` crosses the sheet
    /// (1 where the sheet is star-shaped about the origin).
    pub fn crossings(&self, u: [f64; 3]) -> usize {
        self.bvh.ray_hits([0.0; 3], u).len()
    }
}
