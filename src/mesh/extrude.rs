//! Extrusion of a parameter-domain quad mesh between stacked surfaces (the
//! last mesher stage): each 2-D node is mapped to a ray by a [`Chart`], and
//! hex8 layers are placed along that ray between consecutive surfaces given
//! as distances along the ray `s_0(ray) < s_1(ray) < …`, with linear spacing
//! inside each segment. Nodes on shared surfaces are shared (bonded
//! interfaces).

use super::chart::{Chart, Ray};
use super::quad::QuadMesh2;
use super::{HexMesh, MeshError};
use crate::geometry::strictly_positive;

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
    /// (level 0 on surface 0, increasing outwards), or [`ABSENT`].
    pub levels: Vec<Vec<usize>>,
    /// Level index of each surface.
    pub surface_level: Vec<usize>,
    /// `layer_elements[k]`: global elements between levels `k` and `k + 1`.
    pub layer_elements: Vec<Vec<usize>>,
}

/// Marker in [`Extruded::levels`] for a 2-D node that has no node on that
/// level (no active cell of [`extrude_masked`] touches it there).
pub const ABSENT: usize = usize::MAX;

/// Extrude `quads` (mapped through `chart`) between `surfaces` (distances
/// along the rays; `surfaces.len() == segments.len() + 1`), appending
/// nodes and elements to `mesh`. Element nodes: bottom face = the CCW quad on
/// the inner level, top face = the same quad on the outer level (positive
/// Jacobian). Errors if a segment has non-positive thickness at some node.
pub fn extrude(
    mesh: &mut HexMesh,
    quads: &QuadMesh2,
    chart: &dyn Chart,
    surfaces: &[&dyn Fn(&Ray) -> f64],
    segments: &[Segment],
    names: &[&'static str],
) -> Result<Extruded, MeshError> {
    let all = vec![None; segments.len()];
    extrude_masked(mesh, quads, chart, surfaces, segments, names, &all)
}

/// [`extrude`] where segment `k` fills only the cells `c` with
/// `active[k][c]` (`None`: every cell), e.g. a bone shell that extends past
/// its cartilage. Nodes are made only where an active cell needs them
/// (others are [`ABSENT`] in `levels`), and thickness is checked only there.
pub fn extrude_masked(
    mesh: &mut HexMesh,
    quads: &QuadMesh2,
    chart: &dyn Chart,
    surfaces: &[&dyn Fn(&Ray) -> f64],
    segments: &[Segment],
    names: &[&'static str],
    active: &[Option<Vec<bool>>],
) -> Result<Extruded, MeshError> {
    if surfaces.len() != segments.len() + 1
        || names.len() != segments.len()
        || active.len() != segments.len()
        || segments.iter().any(|s| s.layers == 0)
        || active
            .iter()
            .flatten()
            .any(|a| a.len() != quads.quads.len())
    {
        return Err(MeshError::InvalidParameter {
            name: "extrude",
            reason: "need one more surface than segments, a name and a cell mask (or none) per segment and ≥ 1 layer each",
        });
    }
    let on = |k: usize, c: usize| active[k].as_ref().is_none_or(|a| a[c]);
    // used[k][j]: 2-D node j carries nodes of segment k
    let used: Vec<Vec<bool>> = (0..segments.len())
        .map(|k| {
            let mut u = vec![false; quads.points.len()];
            for (c, q) in quads.quads.iter().enumerate() {
                if on(k, c) {
                    for &j in q {
                        u[j] = true;
                    }
                }
            }
            u
        })
        .collect();
    let rays: Vec<Ray> = quads.points.iter().map(|x| chart.ray(*x)).collect();
    let radii: Vec<Vec<f64>> = surfaces
        .iter()
        .map(|s| rays.iter().map(s).collect())
        .collect();
    for (k, seg) in names.iter().enumerate() {
        for (j, (lo, hi)) in radii[k].iter().zip(&radii[k + 1]).enumerate() {
            let t = hi - lo;
            if used[k][j] && !strictly_positive(t) {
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
            // a shared surface level also serves the next segment
            let needed =
                |j: usize| used[k][j] || (l == seg.layers && used.get(k + 1).is_some_and(|u| u[j]));
            let ids: Vec<usize> = rays
                .iter()
                .enumerate()
                .map(|(j, ray)| {
                    if !needed(j) {
                        return ABSENT;
                    }
                    let r = (1.0 - s) * radii[k][j] + s * radii[k + 1][j];
                    mesh.nodes.push(ray.at(r));
                    mesh.nodes.len() - 1
                })
                .collect();
            levels.push(ids);
        }
        surface_level.push(levels.len() - 1);
    }
    let mut layer_elements = Vec::new();
    let mut level = 0;
    for (k, seg) in segments.iter().enumerate() {
        for _ in 0..seg.layers {
            let (lo, hi) = (&levels[level], &levels[level + 1]);
            let mut ids = Vec::with_capacity(quads.quads.len());
            for (c, q) in quads.quads.iter().enumerate() {
                if !on(k, c) {
                    continue;
                }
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::chart::PlaneChart;
    use crate::mesh::quality::{check_quality, element_volume};
    use crate::mesh::{Part, PartKind};
    use std::f64::consts::PI;

    /// Knee-style use: an O-grid ring around a round hole on a plane,
    /// extruded through two layers of different thickness.
    #[test]
    fn ring_around_a_hole_on_a_plane() {
        let (ri, ro, n_phi) = (5.0, 12.0, 48);
        let q = QuadMesh2::annulus_sector(|_| ri, |_| ro, 0.0, 2.0 * PI, 6, n_phi).unwrap();
        let chart = PlaneChart::new([0.0, 0.0, 10.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]);
        let mut mesh = HexMesh::with_parts(vec![
            Part {
                name: "bone".into(),
                kind: PartKind::Bone,
                rigid: false,
            },
            Part {
                name: "cartilage".into(),
                kind: PartKind::Cartilage,
                rigid: false,
            },
        ]);
        let s0 = |_: &Ray| 0.0;
        let s1 = |_: &Ray| 3.0;
        let s2 = |r: &Ray| 3.0 + 2.0 + 0.01 * r.param[0];
        let e = extrude(
            &mut mesh,
            &q,
            &chart,
            &[&s0, &s1, &s2],
            &[
                Segment { layers: 2, part: 0 },
                Segment { layers: 4, part: 1 },
            ],
            &["bone", "cartilage"],
        )
        .unwrap();
        assert_eq!(mesh.elements.len(), 6 * n_phi * 6);
        assert_eq!(e.levels.len(), 7);
        assert_eq!(e.surface_level, vec![0, 2, 6]);
        assert_eq!(mesh.nodes.len(), 7 * 7 * n_phi);
        check_quality(&mesh).unwrap();
        // volume of the bone layer: polygonal annulus × 3 mm
        let poly = 0.5 * n_phi as f64 * (2.0 * PI / n_phi as f64).sin() * (ro * ro - ri * ri);
        let vol: f64 = e.layer_elements[..2]
            .iter()
            .flatten()
            .map(|&el| element_volume(&mesh.elements[el].map(|n| mesh.nodes[n])))
            .sum();
        assert!(
            (vol - 3.0 * poly).abs() < 1e-9 * vol,
            "{vol} vs {}",
            3.0 * poly
        );
        // the layers are bonded: the interface level is shared
        let top_bone = &mesh.elements[e.layer_elements[1][0]];
        let bottom_cart = &mesh.elements[e.layer_elements[2][0]];
        assert_eq!(top_bone[4..], bottom_cart[..4]);
    }

    /// A bone layer on every cell with cartilage on half of them: nodes only
    /// where an active cell needs them, the cartilage's bottom level shared
    /// with the bone's top, and the thickness checked only where cartilage is.
    #[test]
    fn masked_segment_fills_only_its_cells() {
        // 4 × 1 strip of cells, cartilage on the first two
        let q = QuadMesh2::annulus_sector(|_| 1.0, |_| 2.0, 0.0, 1.0, 1, 4).unwrap();
        let chart = PlaneChart::new([0.0; 3], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]);
        let part = |name: &str| Part {
            name: name.into(),
            kind: PartKind::Bone,
            rigid: false,
        };
        let mut mesh = HexMesh::with_parts(vec![part("bone"), part("cartilage")]);
        let stack = || {
            [
                Segment { layers: 1, part: 0 },
                Segment { layers: 2, part: 1 },
            ]
        };
        let s0 = |_: &Ray| 0.0;
        let s1 = |_: &Ray| 1.0;
        // cartilage thickness negative where y > 1.5 (only the far corner
        // of the last cell): no error, no cartilage node is there
        let s2 = |r: &Ray| 1.0 + (1.5 - r.param[1]);
        let cells: Vec<bool> = (0..4).map(|c| c < 2).collect();
        assert_eq!(cells.iter().filter(|&&c| c).count(), 2);
        let e = extrude_masked(
            &mut mesh,
            &q,
            &chart,
            &[&s0, &s1, &s2],
            &stack(),
            &["bone", "cartilage"],
            &[None, Some(cells.clone())],
        )
        .unwrap();
        // bone: 10 nodes × 2 levels; cartilage: 6 nodes × 2 more levels
        assert_eq!(mesh.nodes.len(), 2 * 10 + 2 * 6);
        assert_eq!(mesh.elements.len(), 4 + 2 * 2);
        assert_eq!(
            e.layer_elements.iter().map(Vec::len).collect::<Vec<_>>(),
            [4, 2, 2]
        );
        let absent = e.levels[3].iter().filter(|&&n| n == ABSENT).count();
        assert_eq!(absent, 4);
        assert!(
            e.levels[1].iter().all(|&n| n != ABSENT),
            "bone top is whole"
        );
        let mut used = vec![false; mesh.nodes.len()];
        for el in &mesh.elements {
            for &n in el {
                used[n] = true;
            }
        }
        assert!(used.iter().all(|&u| u));
        check_quality(&mesh).unwrap();
        // the same stack unmasked fails on the cartilage's negative thickness
        let mut other = HexMesh::with_parts(vec![part("bone"), part("cartilage")]);
        let err = extrude(
            &mut other,
            &q,
            &chart,
            &[&s0, &s1, &s2],
            &stack(),
            &["bone", "cartilage"],
        )
        .unwrap_err();
        assert!(
            matches!(err, MeshError::NonPositiveThickness { .. }),
            "{err}"
        );
        // a mask of the wrong length is refused
        let bad = extrude_masked(
            &mut other,
            &q,
            &chart,
            &[&s0, &s1, &s2],
            &stack(),
            &["bone", "cartilage"],
            &[None, Some(vec![true; 3])],
        );
        assert!(bad.is_err());
    }

    #[test]
    fn extrusion_errors() {
        let q = QuadMesh2::annulus_sector(|_| 1.0, |_| 2.0, 0.0, 1.0, 2, 2).unwrap();
        let chart = PlaneChart::new([0.0; 3], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]);
        let mut mesh = HexMesh::with_parts(vec![]);
        let a = |_: &Ray| 1.0;
        let b = |r: &Ray| 1.0 + r.param[0] - 1.2; // negative near the inner edge
        let err = extrude(
            &mut mesh,
            &q,
            &chart,
            &[&a, &b],
            &[Segment { layers: 1, part: 0 }],
            &["x"],
        );
        assert!(matches!(err, Err(MeshError::NonPositiveThickness { .. })));
        let err = extrude(
            &mut mesh,
            &q,
            &chart,
            &[&a],
            &[Segment { layers: 1, part: 0 }],
            &["x"],
        );
        assert!(matches!(err, Err(MeshError::InvalidParameter { .. })));
    }
}
