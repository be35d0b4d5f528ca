//! Hex meshes of a surface hip (a real hip from segmented cartilage,
//! [`crate::geometry::surface_hip`]) with the synthetic hip's layout: the
//! same parts, layers, node sets and face sets as [`super::mesh_hip`], so
//! the same FE problem and measures apply.
//!
//! Each side is an O-grid disc in its sphere chart about the head centre
//! (pole: the mean direction of that side's cartilage region), reaching
//! just past the region's farthest direction; a cell is kept when the rays
//! of all four of its corners lie in the cartilage region (both
//! subject-specific sheets crossed at least `min_thickness` apart), and the
//! largest edge-connected set of kept cells is meshed. So the mesh follows
//! the real outline — the femoral cap with its foveal hole, the acetabular
//! lunate — to within one element, on a stair-stepped boundary, and every
//! variant is meshed on the same cells (the same topology, as in the paper).
//!
//! Bone: a cortical shell of the study's thickness under each cartilage
//! layer (cartilage cells only; the files hold no bone beyond the
//! interface), extruded from the bone–cartilage interface away from the
//! joint.

use std::collections::BTreeMap;

use super::chart::{Ray, SphereChart};
use super::extrude::{self, Segment, extrude};
use super::quad::QuadMesh2;
use super::{HexMesh, MeshError, MeshParams, Part, PartKind};
use crate::geometry::surface_hip::SurfaceHipGeometry;
use crate::geometry::variant::eq2_radius;

/// The 2-D mesh of one side: its chart and the kept cells.
pub struct SideQuads {
    /// The kept cells, nodes renumbered.
    pub quads: QuadMesh2,
    /// The chart about the head centre.
    pub chart: SphereChart,
    /// Cells of the disc that were dropped as disconnected pieces.
    pub dropped_cells: usize,
}

fn angle(a: [f64; 3], b: [f64; 3]) -> f64 {
    (a[0] * b[0] + a[1] * b[1] + a[2] * b[2])
        .clamp(-1.0, 1.0)
        .acos()
}

/// The quad mesh of one side's cartilage region (module docs).
pub fn side_quads(g: &SurfaceHipGeometry, femoral: bool, h: f64) -> Result<SideQuads, MeshError> {
    let s = &g.ssm;
    let (pole, dirs) = if femoral {
        (s.femoral_pole, &s.femoral_directions)
    } else {
        (s.acetabular_pole, &s.acetabular_directions)
    };
    let r = eq2_radius(&s.fits);
    if !(r.is_finite() && r > 0.0) {
        return Err(MeshError::SurfaceEvaluation("reference radius (fits)"));
    }
    let chart = SphereChart::new([0.0; 3], pole, [0.0, 0.0, 1.0]);
    let reach = dirs.iter().map(|&u| angle(u, pole)).fold(0.0, f64::max);
    let rho = (reach + h / r).min(std::f64::consts::PI * 0.95);
    let smax = if rho >= std::f64::consts::FRAC_PI_2 {
        1.0
    } else {
        rho.sin()
    };
    let n = ((2.0 * std::f64::consts::PI * r * smax / (4.0 * h)).ceil() as usize).max(2);
    let core = (n as f64 * h / (2.0 * r)).min(0.45 * rho);
    let n_ring = ((r * (rho - 1.2 * core) / h).ceil() as usize).max(1);
    let disc = QuadMesh2::disc_ogrid(rho, core, n, n_ring)?;
    let t_min = s.params.min_thickness;
    let inside: Vec<bool> = disc
        .points
        .iter()
        .map(|&x| {
            let u = chart.direction(x);
            let t = if femoral {
                s.femoral_thickness(u)
            } else {
                s.acetabular_thickness(u)
            };
            t >= t_min
        })
        .collect();
    let kept: Vec<bool> = disc
        .quads
        .iter()
        .map(|q| q.iter().all(|&j| inside[j]))
        .collect();
    // the largest edge-connected piece of kept cells
    let mut piece = vec![usize::MAX; disc.quads.len()];
    let mut by_edge: BTreeMap<(usize, usize), Vec<usize>> = BTreeMap::new();
    for (c, q) in disc.quads.iter().enumerate() {
        if kept[c] {
            for k in 0..4 {
                let (a, b) = (q[k], q[(k + 1) % 4]);
                by_edge.entry((a.min(b), a.max(b))).or_default().push(c);
            }
        }
    }
    let mut sizes = Vec::new();
    for start in 0..disc.quads.len() {
        if !kept[start] || piece[start] != usize::MAX {
            continue;
        }
        let id = sizes.len();
        let mut stack = vec![start];
        piece[start] = id;
        let mut size = 0;
        while let Some(c) = stack.pop() {
            size += 1;
            let q = disc.quads[c];
            for k in 0..4 {
                let (a, b) = (q[k], q[(k + 1) % 4]);
                for &d in &by_edge[&(a.min(b), a.max(b))] {
                    if piece[d] == usize::MAX {
                        piece[d] = id;
                        stack.push(d);
                    }
                }
            }
        }
        sizes.push(size);
    }
    let Some(biggest) = (0..sizes.len()).max_by_key(|&i| (sizes[i], usize::MAX - i)) else {
        return Err(MeshError::InvalidParameter {
            name: "element_size",
            reason: "too coarse: no cell lies wholly on the cartilage",
        });
    };
    let dropped_cells = sizes.iter().sum::<usize>() - sizes[biggest];
    let quads = disc.retain(|c, _| piece[c] == biggest);
    Ok(SideQuads {
        quads,
        chart,
        dropped_cells,
    })
}

fn set_of(ids: &[usize]) -> Vec<usize> {
    let mut v: Vec<usize> = ids
        .iter()
        .copied()
        .filter(|&n| n != extrude::ABSENT)
        .collect();
    v.sort_unstable();
    v.dedup();
    v
}

/// Mesh a surface hip model: parts `femoral_cartilage`,
/// `acetabular_cartilage`, `femoral_bone`, `acetabular_bone` (bones rigid
/// for Model 2); node sets `femoral_bone_inner`, `femoral_interface`,
/// `femoral_articular`, `acetabular_articular`, `acetabular_interface`,
/// `acetabular_bone_outer`, `femoral_bone_rim`, `acetabular_bone_rim`; face
/// sets `femoral_articular`, `acetabular_articular`, `femoral_bone_inner`,
/// `acetabular_bone_outer` — as [`super::mesh_hip`] with
/// [`super::BoneShells::UnderCartilage`].
pub fn mesh_surface_hip(g: &SurfaceHipGeometry, mp: &MeshParams) -> Result<HexMesh, MeshError> {
    mp.validate()?;
    let part = |name: &str, kind, rigid| Part {
        name: name.to_string(),
        kind,
        rigid,
    };
    let mut mesh = HexMesh::with_parts(vec![
        part("femoral_cartilage", PartKind::Cartilage, false),
        part("acetabular_cartilage", PartKind::Cartilage, false),
        part("femoral_bone", PartKind::Bone, g.bone_rigid),
        part("acetabular_bone", PartKind::Bone, g.bone_rigid),
    ]);
    let h = mp.element_size;
    let f = side_quads(g, true, h)?;
    let a = side_quads(g, false, h)?;
    let p = &g.ssm.params;
    let tcf = p.femoral_cortical_thickness;
    let fb_in = |r: &Ray| g.femoral_bone.radius(r.dir) - tcf;
    let fb = |r: &Ray| g.femoral_bone.radius(r.dir);
    let fa = |r: &Ray| g.femoral_articular.radius(r.dir);
    let fe = extrude(
        &mut mesh,
        &f.quads,
        &f.chart,
        &[&fb_in, &fb, &fa],
        &[
            Segment {
                layers: mp.bone_layers,
                part: 2,
            },
            Segment {
                layers: mp.cartilage_layers,
                part: 0,
            },
        ],
        &["femoral_bone", "femoral_cartilage"],
    )?;
    let tca = p.acetabular_cortical_thickness;
    let aa = |r: &Ray| g.acetabular_articular.radius(r.dir);
    let ab = |r: &Ray| g.acetabular_bone.radius(r.dir);
    let ab_out = |r: &Ray| g.acetabular_bone.radius(r.dir) + tca;
    let ae = extrude(
        &mut mesh,
        &a.quads,
        &a.chart,
        &[&aa, &ab, &ab_out],
        &[
            Segment {
                layers: mp.cartilage_layers,
                part: 1,
            },
            Segment {
                layers: mp.bone_layers,
                part: 3,
            },
        ],
        &["acetabular_cartilage", "acetabular_bone"],
    )?;
    if mesh.nodes.iter().any(|p| !p.iter().all(|c| c.is_finite())) {
        return Err(MeshError::SurfaceEvaluation("surface hip sheet"));
    }
    mesh.validate()?;
    let ns = &mut mesh.node_sets;
    ns.insert("femoral_bone_inner".into(), set_of(&fe.levels[0]));
    ns.insert(
        "femoral_interface".into(),
        set_of(&fe.levels[fe.surface_level[1]]),
    );
    ns.insert(
        "femoral_articular".into(),
        set_of(&fe.levels[fe.surface_level[2]]),
    );
    ns.insert("acetabular_articular".into(), set_of(&ae.levels[0]));
    ns.insert(
        "acetabular_interface".into(),
        set_of(&ae.levels[ae.surface_level[1]]),
    );
    ns.insert(
        "acetabular_bone_outer".into(),
        set_of(&ae.levels[ae.surface_level[2]]),
    );
    let rim = |ex: &extrude::Extruded, q: &QuadMesh2, levels: std::ops::RangeInclusive<usize>| {
        let edge = q.boundary_nodes();
        let v: Vec<usize> = levels
            .flat_map(|k| edge.iter().map(move |&j| (k, j)))
            .map(|(k, j)| ex.levels[k][j])
            .collect();
        set_of(&v)
    };
    ns.insert(
        "femoral_bone_rim".into(),
        rim(&fe, &f.quads, 0..=fe.surface_level[1]),
    );
    ns.insert(
        "acetabular_bone_rim".into(),
        rim(&ae, &a.quads, ae.surface_level[1]..=ae.surface_level[2]),
    );
    let fs = &mut mesh.face_sets;
    let top = |ids: &Vec<usize>| ids.iter().map(|&e| (e, 1u8)).collect::<Vec<_>>();
    let bottom = |ids: &Vec<usize>| ids.iter().map(|&e| (e, 0u8)).collect::<Vec<_>>();
    let empty = Vec::new();
    fs.insert(
        "femoral_articular".into(),
        top(fe.layer_elements.last().unwrap_or(&empty)),
    );
    fs.insert("femoral_bone_inner".into(), bottom(&fe.layer_elements[0]));
    fs.insert("acetabular_articular".into(), bottom(&ae.layer_elements[0]));
    fs.insert(
        "acetabular_bone_outer".into(),
        top(ae.layer_elements.last().unwrap_or(&empty)),
    );
    Ok(mesh)
}
