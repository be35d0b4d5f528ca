//! Extrusion of a parameter-domain quad mesh between stacked radial surfaces
//! (the last mesher stage): each 2-D node is mapped to a direction by a
//! [`SphereChart`], and hex8 layers are placed along that ray between
//! consecutive surfaces `r_0(u) < r_1(u) < …`, with linear spacing inside
//! each segment. Nodes on shared surfaces are shared (bonded interfaces).

use super::chart::SphereChart;
use super::quad::QuadMesh2;
use super::{HexMesh, MeshError};

/// One segment of an extrusion stack.
pub struct Segment {
    /// Number of element layers through the segment.
    pub layers: usize,
    /// Part index of the segment's elements.
    pub part: usize,
}

/// Node and element bookkeeping returned by [`extrude`].
#[derive(Debug, Clone, PartialEq)]
pub struct Extruded {
    /// `levels[k][j]`: global node of 2-D node `j` at level `k`
    /// (level 0 on surface 0, increasing outwards).
    pub levels: Vec<Vec<usize>>,
    /// Level index of each surface.
    pub surface_level: Vec<usize>,
    /// `layer_elements[k]`: global elements between levels `k` and `k + 1`.
    pub layer_elements: Vec<Vec<usize>>,
}

/// Extrude `quads` (mapped through `chart`) between `surfaces` (radii along
/// rays from the origin; `surfaces.len() == segments.len() + 1`), appending
/// nodes and elements to `mesh`. Element nodes: bottom face = the CCW quad on
/// the inner level, top face = the same quad on the outer level (positive
/// Jacobian). Errors if a segment has non-positive thickness at some node.
pub fn extrude(
    mesh: &mut HexMesh,
    quads: &QuadMesh2,
    chart: &SphereChart,
    surfaces: &[&dyn Fn([f64; 3]) -> f64],
    segments: &[Segment],
    names: &[&'static str],
) -> Result<Extruded, MeshError> {
    if surfaces.len() != segments.len() + 1
        || names.len() != segments.len()
        || segments.iter().any(|s| s.layers == 0)
    {
        return Err(MeshError::InvalidParameter {
            name: "extrude",
            reason: "need one more surface than segments, a name per segment and ≥ 1 layer each",
        });
    }
    let dirs: Vec<[f64; 3]> = quads.points.iter().map(|x| chart.direction(*x)).collect();
    let radii: Vec<Vec<f64>> = surfaces
        .iter()
        .map(|s| dirs.iter().map(|u| s(*u)).collect())
        .collect();
    for (k, seg) in names.iter().enumerate() {
        for j in 0..dirs.len() {
            let t = radii[k + 1][j] - radii[k][j];
            if !(t > 0.0) {
                return Err(MeshError::NonPositiveThickness {
                    part: seg.to_string(),
                    thickness: t,
                });
            }
        }
    }
    let mut levels = Vec::new();
    let mut surface_level = vec![0];
    for (k, seg) in segments.iter().enumerate() {
        let first = if k == 0 { 0 } else { 1 };
        for l in first..=seg.layers {
            let s = l as f64 / seg.layers as f64;
            let ids: Vec<usize> = dirs
                .iter()
                .enumerate()
                .map(|(j, u)| {
                    let r = (1.0 - s) * radii[k][j] + s * radii[k + 1][j];
                    mesh.nodes.push([r * u[0], r * u[1], r * u[2]]);
                    mesh.nodes.len() - 1
                })
                .collect();
            levels.push(ids);
        }
        surface_level.push(levels.len() - 1);
    }
    let mut layer_elements = Vec::new();
    let mut level = 0;
    for seg in segments {
        for _ in 0..seg.layers {
            let (lo, hi) = (&levels[level], &levels[level + 1]);
            let mut ids = Vec::with_capacity(quads.quads.len());
            for q in &quads.quads {
                mesh.elements.push([
                    lo[q[0]], lo[q[1]], lo[q[2]], lo[q[3]], hi[q[0]], hi[q[1]], hi[q[2]], hi[q[3]],
                ]);
                mesh.element_part.push(seg.part);
                ids.push(mesh.elements.len() - 1);
            }
            layer_elements.push(ids);
            level += 1;
        }
    }
    Ok(Extruded {
        levels,
        surface_level,
        layer_elements,
    })
}
