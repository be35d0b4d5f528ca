//! Hex8 mesh of the synthetic knee ([`crate::geometry::knee`]) with
//! conformally meshed holes, grafts and pins. **Units: millimetres.**
//!
//! # What is meshed
//! * Femur, per condyle: a curved slab of bone under the articular surface
//!   (from the offset surface `femoral_bone_depth` below the nominal
//!   profile up to the bone–cartilage interface) and the femoral cartilage.
//!   The deep surface is the femoral coupling (`femur_coupling` node set):
//!   the PMMA pot of the experiment sits on the shaft tens of mm above, and
//!   with E = 2.45 GPa vs. ≈ 40–90 MPa bone it is effectively rigid, so it
//!   is represented by the kinematic coupling of the cut surface instead of
//!   elements (an assumption: the bone between the slab and the pot is
//!   treated as rigid as well).
//! * Tibia, per compartment: an elliptical patch of tibial cartilage on a
//!   bone slab down to the plane `z = −tibial_bone_depth` (`tibia_fixed`).
//! * Holes: in the condyle's parameter plane `(u, v)` (lateral offset, arc
//!   length) each hole gets an O-grid disc ([`QuadMesh2::disc_ogrid`]) of
//!   the drill radius inside a ring ([`QuadMesh2::ring_between`]) to a
//!   grid-aligned square, welded ([`QuadMesh2::merge`]) into the structured
//!   grid of the condyle. Inside the disc the chart rays are parallel to the
//!   hole axis and the parameter map is an isometry of the plane ⟂ axis,
//!   so the hole wall is an exact circular cylinder; in the ring the rays
//!   blend smoothly to the condyle normals. Every 2-D node carries the same
//!   number of node levels; in a hole's patch some levels are snapped to
//!   the hole bottom, the fill bottom, the graft's cartilage–bone interface
//!   and the fill top, so the fill shares its nodes with the host wall.
//! * **Fills are bonded** to the host (shared nodes on the wall and, if
//!   seated, on the bottom). The press-fit (0.15 mm diametral oversize) and
//!   the graft–host friction of the paper (µ = 0.6 bone–bone, 0.3
//!   cartilage–bone) are **not modelled**; neither is graft subsidence by
//!   sliding.
//!
//! # Parts, sets, element data
//! Parts `femur_bone`, `femur_cartilage`, `tibia_cartilage`, `tibia_bone`,
//! then as present `graft_bone`, `graft_cartilage`, `pin` (kind
//! [`PartKind::Implant`], rigid if the pin is rigid). Node sets
//! `femur_coupling`, `tibia_fixed`; face sets `femur_contact` (exposed top
//! faces of femoral/graft cartilage and pins, outward normal towards the
//! tibia), `tibia_contact`, `tibia_contact_medial`, `tibia_contact_lateral`.
//! [`KneeMesh::element_bvtv`] holds BV/TV per element (bone parts only) so
//! that `E = 100.5·BV/TV` can be applied through
//! [`crate::fe::ElementBlock::modulus_scale`]; it lives beside the
//! [`HexMesh`] rather than in it, which left `HexMesh` unchanged.

use std::collections::HashMap;

use serde::{Deserialize, Serialize};
use thiserror::Error;

mod femur;

use crate::geometry::knee::{
    Condyle, FemurPlacement, Fill, Hole, KneeError, KneeGeometry, PinMaterial, normal2,
    place_femur, tangent2,
};
use crate::mesh::chart::{Chart, PlaneChart, Ray};
use crate::mesh::extrude::{Segment, extrude};
use crate::mesh::quad::QuadMesh2;
use crate::mesh::quality::element_volume;
use crate::mesh::{HEX_FACES, HexMesh, MeshError, Part, PartKind};
use femur::mesh_condyle;

/// Errors of the knee mesher.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum KneeMeshError {
    /// Geometry or intervention parameters are invalid.
    #[error(transparent)]
    Geometry(#[from] KneeError),
    /// Meshing failed.
    #[error(transparent)]
    Mesh(#[from] MeshError),
    /// A hole cannot be meshed as requested.
    #[error("hole {hole}: {reason}")]
    Hole {
        /// Index into the hole list.
        hole: usize,
        /// What went wrong.
        reason: String,
    },
}

/// Resolution of the knee mesh.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct KneeMeshParams {
    /// Target edge length on the articular surfaces and through the bone (mm).
    pub element_size: f64,
    /// Element layers through each cartilage layer (≥ 2, so a recessed fill
    /// top can get its own level).
    pub cartilage_layers: usize,
    /// Minimum number of element edges around a hole (multiple of 4, ≥ 16).
    pub hole_segments: usize,
}

impl Default for KneeMeshParams {
    /// Paper-like density: 1 mm (Day et al. 2024 used a 1 mm target edge), 3
    /// cartilage layers, ≥ 24 edges around a hole.
    fn default() -> Self {
        Self {
            element_size: 1.0,
            cartilage_layers: 3,
            hole_segments: 24,
        }
    }
}

impl KneeMeshParams {
    /// Coarse preset for tests: 2 mm, 2 cartilage layers, 24 edges per hole.
    pub fn coarse() -> Self {
        Self {
            element_size: 2.0,
            cartilage_layers: 2,
            hole_segments: 24,
        }
    }

    /// Check ranges: element size in [0.2, 5] mm, 2..=16 cartilage layers,
    /// hole segments a multiple of 4 in 16..=256.
    pub fn validate(&self) -> Result<(), MeshError> {
        if !(self.element_size.is_finite() && (0.2..=5.0).contains(&self.element_size)) {
            return Err(MeshError::InvalidParameter {
                name: "element_size",
                reason: "must be in [0.2, 5] mm",
            });
        }
        if !(2..=16).contains(&self.cartilage_layers) {
            return Err(MeshError::InvalidParameter {
                name: "cartilage_layers",
                reason: "must be in 2..=16",
            });
        }
        if !(16..=256).contains(&self.hole_segments) || !self.hole_segments.is_multiple_of(4) {
            return Err(MeshError::InvalidParameter {
                name: "hole_segments",
                reason: "must be a multiple of 4 in 16..=256",
            });
        }
        Ok(())
    }
}

/// Mesh bookkeeping of one hole (global frame, after placement).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HoleMesh {
    /// The hole as requested.
    pub hole: Hole,
    /// Unit hole axis, pointing out of the bone.
    pub axis: [f64; 3],
    /// Intact articular surface point on the axis (the drilling point).
    pub centre: [f64; 3],
    /// Wall node columns: for each 2-D node on the hole circle (in order
    /// around it), the global node at every level `0..=top_level`.
    pub wall_columns: Vec<Vec<usize>>,
    /// Level of the hole bottom.
    pub bottom_level: usize,
    /// Level of the fill bottom (= `bottom_level` if seated).
    pub fill_bottom_level: usize,
    /// Level of the graft's cartilage–bone interface (grafts only).
    pub graft_interface_level: Option<usize>,
    /// Level of the fill top (= `top_level` when flush).
    pub fill_top_level: usize,
    /// Level of the host articular surface.
    pub top_level: usize,
    /// Volume of the removed (void) elements of the hole (mm³).
    pub removed_volume: f64,
    /// Volume of the fill elements (mm³).
    pub fill_volume: f64,
}

/// The knee mesh with its element data.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct KneeMesh {
    /// The hex mesh (global frame, femur placed).
    pub mesh: HexMesh,
    /// BV/TV of each element (`None` for cartilage and pins).
    pub element_bvtv: Vec<Option<f64>>,
    /// Compartment (medial/lateral) of each element.
    pub element_condyle: Vec<Condyle>,
    /// The femur placement used.
    pub placement: FemurPlacement,
    /// Per-hole bookkeeping, in the order of the input holes.
    pub holes: Vec<HoleMesh>,
}

impl KneeMesh {
    /// BV/TV of the elements of part `name`, in element order (1.0 where a
    /// value is missing): ready for `ElementBlock::modulus_scale` with
    /// `E = k·BV/TV`.
    pub fn part_bvtv(&self, name: &str) -> Vec<f64> {
        let Some(p) = self.mesh.part_index(name) else {
            return Vec::new();
        };
        self.mesh
            .element_part
            .iter()
            .zip(&self.element_bvtv)
            .filter(|(q, _)| **q == p)
            .map(|(_, b)| b.unwrap_or(1.0))
            .collect()
    }

    /// BV/TV as a cell field for VTU export (0 where not bone).
    pub fn bvtv_field(&self) -> Vec<f64> {
        self.element_bvtv.iter().map(|b| b.unwrap_or(0.0)).collect()
    }
}

// ------------------------------------------------------------ vectors

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn axpy(a: f64, x: [f64; 3], y: [f64; 3]) -> [f64; 3] {
    [a * x[0] + y[0], a * x[1] + y[1], a * x[2] + y[2]]
}
fn centroid(x: &[[f64; 3]; 8]) -> [f64; 3] {
    std::array::from_fn(|k| x.iter().map(|p| 0.125 * p[k]).sum())
}
fn lift(c2: [f64; 2]) -> [f64; 3] {
    [0.0, c2[0], c2[1]]
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum CellTag {
    Far,
    Ring,
    Disc(usize),
}

struct PartIds {
    femur_bone: usize,
    femur_cartilage: usize,
    tibia_cartilage: usize,
    tibia_bone: usize,
    graft_bone: Option<usize>,
    graft_cartilage: Option<usize>,
    pin: Option<usize>,
}

fn hole_err(hole: usize, reason: impl Into<String>) -> KneeMeshError {
    KneeMeshError::Hole {
        hole,
        reason: reason.into(),
    }
}

/// Assign strictly increasing level indices in `(lo, hi)` to sorted target
/// fractions; `None` if there are not enough levels.
fn assign_levels(fracs: &[f64], lo: usize, hi: usize) -> Option<Vec<usize>> {
    if fracs.is_empty() {
        return Some(Vec::new());
    }
    if hi <= lo + fracs.len() {
        return None;
    }
    let n = hi - lo;
    let mut idx: Vec<usize> = fracs
        .iter()
        .map(|f| lo + ((f * n as f64).round().max(1.0) as usize).min(n - 1))
        .collect();
    for i in 1..idx.len() {
        idx[i] = idx[i].max(idx[i - 1] + 1);
    }
    let last = idx.len() - 1;
    idx[last] = idx[last].min(hi - 1);
    for i in (0..last).rev() {
        idx[i] = idx[i].min(idx[i + 1] - 1);
    }
    (idx[0] > lo).then_some(idx)
}

struct Built {
    elements_void: Vec<bool>,
    bvtv: Vec<Option<f64>>,
    deep_nodes: Vec<usize>,
    holes: Vec<(usize, HoleMesh)>,
}

/// Bottom nodes, top-layer elements and per-element BV/TV of a plateau.
type PlateauMesh = (Vec<usize>, Vec<usize>, Vec<Option<f64>>);

fn mesh_plateau(
    g: &KneeGeometry,
    c: Condyle,
    mp: &KneeMeshParams,
    parts: &PartIds,
    mesh: &mut HexMesh,
) -> Result<PlateauMesh, KneeMeshError> {
    let p = g.params.plateau(c);
    let h = mp.element_size;
    let (a, b) = (p.semi_ml, p.semi_ap);
    let perim = 2.0 * std::f64::consts::PI * ((a * a + b * b) / 2.0).sqrt();
    let n = ((perim / (4.0 * h)).ceil() as usize).max(2);
    let n_ring = ((0.5 * a.max(b) / h).ceil() as usize).max(1);
    let mut q = QuadMesh2::disc_ogrid(1.0, 0.5, n, n_ring)?;
    for x in &mut q.points {
        *x = [p.centre_x + a * x[0], p.centre_y + b * x[1]];
    }
    let chart = PlaneChart::new([0.0; 3], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]);
    let zb = -g.params.tibial_bone_depth;
    let bottom = |_: &Ray| zb;
    let inter = |r: &Ray| {
        let [x, y] = r.param;
        g.tibial_articular(c, x, y) - g.tibial_thickness(c, x, y)
    };
    let art = |r: &Ray| g.tibial_articular(c, r.param[0], r.param[1]);
    let n_tb = ((g.params.tibial_bone_depth / h).ceil() as usize).max(2);
    let first = mesh.elements.len();
    let ex = extrude(
        mesh,
        &q,
        &chart,
        &[&bottom, &inter, &art],
        &[
            Segment {
                layers: n_tb,
                part: parts.tibia_bone,
            },
            Segment {
                layers: mp.cartilage_layers,
                part: parts.tibia_cartilage,
            },
        ],
        &["tibia_bone", "tibia_cartilage"],
    )?;
    let mut bvtv = Vec::with_capacity(mesh.elements.len() - first);
    for e in first..mesh.elements.len() {
        if mesh.element_part[e] == parts.tibia_bone {
            let cen = centroid(&mesh.elements[e].map(|nd| mesh.nodes[nd]));
            let dep = inter(&Ray {
                param: [cen[0], cen[1]],
                origin: [0.0; 3],
                dir: [0.0, 0.0, 1.0],
            }) - cen[2];
            bvtv.push(Some(g.bvtv(dep, cen[0], cen[1])));
        } else {
            bvtv.push(None);
        }
    }
    let top = ex.layer_elements.last().cloned().unwrap_or_default();
    Ok((ex.levels[0].clone(), top, bvtv))
}

/// Mesh the knee with `holes` at `flexion_deg` (see module docs). The femur
/// is meshed in its own frame and placed by [`place_femur`].
pub fn mesh_knee(
    g: &KneeGeometry,
    holes: &[Hole],
    flexion_deg: f64,
    mp: &KneeMeshParams,
) -> Result<KneeMesh, KneeMeshError> {
    mp.validate()?;
    g.params.validate()?;
    for (i, h) in holes.iter().enumerate() {
        h.validate(g).map_err(|e| hole_err(i, e.to_string()))?;
    }
    let placement = place_femur(g, flexion_deg)?;
    let part = |name: &str, kind, rigid| Part {
        name: name.into(),
        kind,
        rigid,
    };
    let mut plist = vec![
        part("femur_bone", PartKind::Bone, false),
        part("femur_cartilage", PartKind::Cartilage, false),
        part("tibia_cartilage", PartKind::Cartilage, false),
        part("tibia_bone", PartKind::Bone, false),
    ];
    let has_graft = holes.iter().any(|h| matches!(h.fill, Fill::Graft { .. }));
    let pins: Vec<PinMaterial> = holes
        .iter()
        .filter_map(|h| match h.fill {
            Fill::Pin { material, .. } => Some(material),
            _ => None,
        })
        .collect();
    if pins.windows(2).any(|w| w[0] != w[1]) {
        return Err(hole_err(
            0,
            "all pins must have the same material (one `pin` part)",
        ));
    }
    let mut add = |name: &str, kind, rigid| {
        plist.push(part(name, kind, rigid));
        Some(plist.len() - 1)
    };
    let (graft_bone, graft_cartilage) = if has_graft {
        (
            add("graft_bone", PartKind::Bone, false),
            add("graft_cartilage", PartKind::Cartilage, false),
        )
    } else {
        (None, None)
    };
    let pin = if pins.is_empty() {
        None
    } else {
        add("pin", PartKind::Implant, pins[0] == PinMaterial::Rigid)
    };
    let parts = PartIds {
        femur_bone: 0,
        femur_cartilage: 1,
        tibia_cartilage: 2,
        tibia_bone: 3,
        graft_bone,
        graft_cartilage,
        pin,
    };
    let mut mesh = HexMesh::with_parts(plist);
    let mut void = Vec::new();
    let mut bvtv = Vec::new();
    let mut cond = Vec::new();
    let mut coupling = Vec::new();
    let mut hole_out: Vec<Option<HoleMesh>> = vec![None; holes.len()];
    for c in [Condyle::Medial, Condyle::Lateral] {
        let hs: Vec<(usize, Hole)> = holes
            .iter()
            .enumerate()
            .filter(|(_, h)| h.site.condyle == c)
            .map(|(i, h)| (i, *h))
            .collect();
        let b = mesh_condyle(g, c, &hs, mp, &parts, &mut mesh)?;
        cond.extend(std::iter::repeat_n(c, b.elements_void.len()));
        void.extend(b.elements_void);
        bvtv.extend(b.bvtv);
        coupling.extend(b.deep_nodes);
        for (i, hm) in b.holes {
            hole_out[i] = Some(hm);
        }
    }
    for p in &mut mesh.nodes {
        *p = placement.apply(*p);
    }
    let mut fixed = Vec::new();
    let mut tib_top: Vec<(usize, Condyle)> = Vec::new();
    for c in [Condyle::Medial, Condyle::Lateral] {
        let (bot, top, bv) = mesh_plateau(g, c, mp, &parts, &mut mesh)?;
        fixed.extend(bot);
        tib_top.extend(top.into_iter().map(|e| (e, c)));
        cond.extend(std::iter::repeat_n(c, bv.len()));
        void.extend(std::iter::repeat_n(false, bv.len()));
        bvtv.extend(bv);
    }

    // ---- compaction (drop void elements and unused nodes)
    let mut emap = vec![usize::MAX; mesh.elements.len()];
    let mut elements = Vec::new();
    let mut eparts = Vec::new();
    let mut ebv = Vec::new();
    let mut econd = Vec::new();
    for e in 0..mesh.elements.len() {
        if !void[e] {
            emap[e] = elements.len();
            elements.push(mesh.elements[e]);
            eparts.push(mesh.element_part[e]);
            ebv.push(bvtv[e]);
            econd.push(cond[e]);
        }
    }
    let mut nmap = vec![usize::MAX; mesh.nodes.len()];
    let mut nodes = Vec::new();
    for el in &mut elements {
        for n in el.iter_mut() {
            if nmap[*n] == usize::MAX {
                nmap[*n] = nodes.len();
                nodes.push(mesh.nodes[*n]);
            }
            *n = nmap[*n];
        }
    }
    let remap_set = |s: &[usize]| {
        let mut v: Vec<usize> = s
            .iter()
            .filter_map(|&n| (nmap[n] != usize::MAX).then_some(nmap[n]))
            .collect();
        v.sort_unstable();
        v.dedup();
        v
    };
    let coupling = remap_set(&coupling);
    let fixed = remap_set(&fixed);
    let mut holes_final = Vec::with_capacity(holes.len());
    for (i, hm) in hole_out.into_iter().enumerate() {
        let mut hm = hm.ok_or_else(|| hole_err(i, "internal: hole not meshed"))?;
        for col in &mut hm.wall_columns {
            for n in col.iter_mut() {
                if nmap[*n] == usize::MAX {
                    return Err(hole_err(i, "internal: wall node removed"));
                }
                *n = nmap[*n];
            }
        }
        hm.axis = placement.rotate(hm.axis);
        hm.centre = placement.apply(hm.centre);
        holes_final.push(hm);
    }
    mesh.nodes = nodes;
    mesh.elements = elements;
    mesh.element_part = eparts;
    mesh.node_sets.insert("femur_coupling".into(), coupling);
    mesh.node_sets.insert("tibia_fixed".into(), fixed);

    // ---- face sets
    let key = |el: &[usize; 8], f: usize| {
        let mut k = HEX_FACES[f].map(|i| el[i]);
        k.sort_unstable();
        k
    };
    let mut count: HashMap<[usize; 4], u8> = HashMap::new();
    for el in &mesh.elements {
        for f in 0..6 {
            *count.entry(key(el, f)).or_insert(0) += 1;
        }
    }
    let contact_parts: Vec<usize> = [
        Some(parts.femur_cartilage),
        parts.graft_cartilage,
        parts.pin,
    ]
    .into_iter()
    .flatten()
    .collect();
    let femur_contact: Vec<(usize, u8)> = (0..mesh.elements.len())
        .filter(|&e| {
            contact_parts.contains(&mesh.element_part[e])
                && count.get(&key(&mesh.elements[e], 1)) == Some(&1)
        })
        .map(|e| (e, 1u8))
        .collect();
    let mut tib: Vec<(usize, u8)> = Vec::new();
    let mut tib_m = Vec::new();
    let mut tib_l = Vec::new();
    for (e, c) in tib_top {
        let ne = emap[e];
        if ne == usize::MAX {
            continue;
        }
        tib.push((ne, 1u8));
        match c {
            Condyle::Medial => tib_m.push((ne, 1u8)),
            Condyle::Lateral => tib_l.push((ne, 1u8)),
        }
    }
    mesh.face_sets.insert("femur_contact".into(), femur_contact);
    mesh.face_sets.insert("tibia_contact".into(), tib);
    mesh.face_sets.insert("tibia_contact_medial".into(), tib_m);
    mesh.face_sets.insert("tibia_contact_lateral".into(), tib_l);
    mesh.validate()?;
    Ok(KneeMesh {
        mesh,
        element_bvtv: ebv,
        element_condyle: econd,
        placement,
        holes: holes_final,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn level_assignment() {
        assert_eq!(assign_levels(&[0.3, 0.31], 0, 10), Some(vec![3, 4]));
        assert_eq!(assign_levels(&[0.99], 0, 10), Some(vec![9]));
        assert_eq!(assign_levels(&[0.0], 0, 10), Some(vec![1]));
        assert_eq!(assign_levels(&[0.5, 0.6], 0, 2), None);
        assert_eq!(assign_levels(&[0.5], 7, 9), Some(vec![8]));
        assert_eq!(assign_levels(&[0.9, 0.95, 0.99], 0, 4), Some(vec![1, 2, 3]));
    }

    #[test]
    fn mesh_params_are_validated() {
        let mut p = KneeMeshParams::coarse();
        p.element_size = f64::NAN;
        assert!(p.validate().is_err());
        p = KneeMeshParams::coarse();
        p.hole_segments = 18;
        assert!(p.validate().is_err());
        p = KneeMeshParams::coarse();
        p.cartilage_layers = 1;
        assert!(p.validate().is_err());
    }
}
