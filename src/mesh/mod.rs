//! Hexahedral meshing of the hip. **Units: millimetres** (node coordinates,
//! element size, thicknesses).
//!
//! Generic pipeline, reused by the knee: **parameter-domain quad mesh**
//! ([`quad::QuadMesh2`]: O-grid disc, annulus/O-grid around a hole,
//! rectangles, block welding, masks)
//! → **map to 3-D** rays through a chart ([`chart::SphereChart`] for the
//! sphere of directions about the joint centre, [`chart::PlaneChart`] for
//! flat patches) → **extrude** between stacked radial surfaces with
//! N layers per segment ([`extrude::extrude`]) → hex8.
//!
//! # Node order and faces
//! Elements use the VTK_HEXAHEDRON / Abaqus C3D8 node order: nodes 0–3 the
//! bottom face counter-clockwise seen from the top, nodes 4–7 the top face
//! (4 above 0, …), giving a positive Jacobian. "Bottom" is always the inner
//! (closer to the joint centre) side. Local faces follow Abaqus S1..S6 → 0..5
//! (0-based node lists, in Abaqus order: their right-hand-rule normal points
//! into the element):
//!
//! | face | Abaqus | nodes | here |
//! |---|---|---|---|
//! | 0 | S1 | 0 1 2 3 | inner (towards the joint centre) |
//! | 1 | S2 | 4 7 6 5 | outer |
//! | 2 | S3 | 0 4 5 1 | side |
//! | 3 | S4 | 1 5 6 2 | side |
//! | 4 | S5 | 2 6 7 3 | side |
//! | 5 | S6 | 3 7 4 0 | side |
//!
//! The femoral articular surface is face 1 of the outer femoral cartilage
//! layer, the acetabular articular surface face 0 of the inner acetabular
//! cartilage layer. Cartilage and bone of one side share their interface
//! nodes (bonded).

pub mod block;
pub mod chart;
pub mod extrude;
pub mod knee;
pub mod quad;
pub mod quality;
pub mod surface_hip;
pub mod vtu;

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::geometry::hip::HipGeometry;
use chart::{Ray, SphereChart};
use extrude::{Segment, extrude_masked};
use quad::QuadMesh2;

/// Local node lists of the six faces (Abaqus S1..S6 → 0..5). As in Abaqus,
/// the right-hand-rule normal of each list points *into* the element; the
/// outward normal is its negative.
pub const HEX_FACES: [[usize; 4]; 6] = [
    [0, 1, 2, 3],
    [4, 7, 6, 5],
    [0, 4, 5, 1],
    [1, 5, 6, 2],
    [2, 6, 7, 3],
    [3, 7, 4, 0],
];

/// Meshing errors.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum MeshError {
    /// A meshing parameter is out of range.
    #[error("invalid mesh parameter `{name}`: {reason}")]
    InvalidParameter {
        /// Parameter name.
        name: &'static str,
        /// What is required.
        reason: &'static str,
    },
    /// A 2-D cell has zero area.
    #[error("degenerate parameter-domain cell {cell}")]
    DegenerateCell {
        /// Cell index.
        cell: usize,
    },
    /// A segment to extrude has non-positive thickness.
    #[error("part {part}: non-positive thickness {thickness} mm")]
    NonPositiveThickness {
        /// Part name.
        part: String,
        /// Thickness found (mm).
        thickness: f64,
    },
    /// A surface could not be evaluated (ray misses it).
    #[error("surface {0} could not be evaluated along a mesh ray")]
    SurfaceEvaluation(&'static str),
    /// The mesh's index structure is inconsistent.
    #[error("inconsistent mesh: {0}")]
    Inconsistent(String),
    /// An element has a non-positive Jacobian at a Gauss point.
    #[error("element {element} has Jacobian {det} ≤ 0 at Gauss point {gauss_point}")]
    InvertedElement {
        /// Element index.
        element: usize,
        /// Gauss point 0..8.
        gauss_point: usize,
        /// Determinant found.
        det: f64,
    },
}

/// Kind of tissue of a part.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum PartKind {
    /// Articular cartilage.
    Cartilage,
    /// (Cortical) bone.
    Bone,
    /// Implant (e.g. a metal pin in a knee graft hole).
    Implant,
}

/// A mesh part (element block).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Part {
    /// Part name, e.g. `femoral_cartilage`.
    pub name: String,
    /// Tissue kind.
    pub kind: PartKind,
    /// Treat as a rigid body (Model 2 bones).
    pub rigid: bool,
}

/// A hexahedral mesh with parts, node sets and face sets (mm).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HexMesh {
    /// Node coordinates (mm).
    pub nodes: Vec<[f64; 3]>,
    /// Hex8 connectivity, VTK/Abaqus C3D8 order (module docs).
    pub elements: Vec<[usize; 8]>,
    /// Part index of each element.
    pub element_part: Vec<usize>,
    /// Parts.
    pub parts: Vec<Part>,
    /// Named node sets (sorted, unique node indices).
    pub node_sets: BTreeMap<String, Vec<usize>>,
    /// Named face sets: `(element, local face 0..6)`, Abaqus S1..S6 → 0..5.
    pub face_sets: BTreeMap<String, Vec<(usize, u8)>>,
}

impl HexMesh {
    /// Empty mesh with the given parts.
    pub fn with_parts(parts: Vec<Part>) -> Self {
        Self {
            nodes: Vec::new(),
            elements: Vec::new(),
            element_part: Vec::new(),
            parts,
            node_sets: BTreeMap::new(),
            face_sets: BTreeMap::new(),
        }
    }

    /// Index of the part called `name`.
    pub fn part_index(&self, name: &str) -> Option<usize> {
        self.parts.iter().position(|p| p.name == name)
    }

    /// Number of elements in each part.
    pub fn part_counts(&self) -> Vec<usize> {
        let mut c = vec![0; self.parts.len()];
        for &p in &self.element_part {
            if let Some(n) = c.get_mut(p) {
                *n += 1;
            }
        }
        c
    }

    /// Check the index structure: element nodes, part ids, node-set and
    /// face-set entries in range; elements with 8 distinct nodes; sets sorted
    /// and unique. Use after deserialising or editing a mesh.
    pub fn validate(&self) -> Result<(), MeshError> {
        let bad = |m: String| Err(MeshError::Inconsistent(m));
        if self.element_part.len() != self.elements.len() {
            return bad(format!(
                "{} part ids for {} elements",
                self.element_part.len(),
                self.elements.len()
            ));
        }
        for (e, el) in self.elements.iter().enumerate() {
            if el.iter().any(|&n| n >= self.nodes.len()) {
                return bad(format!("element {e} references a missing node"));
            }
            let mut s = *el;
            s.sort_unstable();
            if s.windows(2).any(|w| w[0] == w[1]) {
                return bad(format!("element {e} repeats a node"));
            }
            if self.element_part[e] >= self.parts.len() {
                return bad(format!(
                    "element {e} has part {} of {}",
                    self.element_part[e],
                    self.parts.len()
                ));
            }
        }
        for (name, set) in &self.node_sets {
            if set.iter().any(|&n| n >= self.nodes.len()) || set.windows(2).any(|w| w[0] >= w[1]) {
                return bad(format!("node set {name} out of range or not sorted/unique"));
            }
        }
        for (name, set) in &self.face_sets {
            if set.iter().any(|&(e, f)| e >= self.elements.len() || f >= 6) {
                return bad(format!("face set {name} out of range"));
            }
        }
        if self.nodes.iter().any(|p| !p.iter().all(|c| c.is_finite())) {
            return bad("non-finite node coordinate".into());
        }
        Ok(())
    }

    /// Number of cartilage elements.
    pub fn cartilage_elements(&self) -> usize {
        self.element_part
            .iter()
            .filter(|&&p| self.parts[p].kind == PartKind::Cartilage)
            .count()
    }
}

/// How the acetabular lunate is meshed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum AcetabularLayout {
    /// Structured annular sector whose edges follow the fossa boundary and
    /// the notch exactly (smooth boundaries; default).
    Conforming,
    /// O-grid disc up to the rim with the fossa and notch cells removed by a
    /// mask on the cell centroids (stair-stepped boundaries).
    MaskedDisc,
}

/// Meshing resolution.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MeshParams {
    /// Target edge length on the articular surfaces (mm).
    pub element_size: f64,
    /// Element layers through each cartilage layer.
    pub cartilage_layers: usize,
    /// Element layers through each cortical bone shell.
    pub bone_layers: usize,
    /// Acetabular lunate layout.
    pub acetabular_layout: AcetabularLayout,
    /// How far the cortical shells are meshed.
    #[serde(default)]
    pub bone_shells: BoneShells,
}

/// How far the hip's cortical shells are meshed.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub enum BoneShells {
    /// Under the cartilage only: each shell is its cartilage patch extruded
    /// (enough where the shell is backed over its whole surface).
    #[default]
    UnderCartilage,
    /// Past the cartilage, as hollow bone needs (Anderson 2010 meshed the
    /// whole pelvis and proximal femur as shells): the femoral shell down
    /// the head to polar angle `femoral_extent` (rad) about the head axis,
    /// the head–neck junction; the acetabular shell across the fossa and
    /// the notch, to the rim. The rest of each bone is taken as rigid.
    Extended {
        /// Polar angle about the head axis where the femoral shell ends (rad).
        femoral_extent: f64,
    },
}

impl Default for MeshParams {
    /// The paper-density preset, [`MeshParams::paper`].
    fn default() -> Self {
        Self::paper()
    }
}

impl MeshParams {
    /// Coarse preset for tests: 2.5 mm, 2 cartilage layers, 1 bone layer
    /// (≈ 2.7k cartilage hexes, ≈ 4k in total).
    pub fn coarse() -> Self {
        Self {
            element_size: 2.5,
            cartilage_layers: 2,
            bone_layers: 1,
            acetabular_layout: AcetabularLayout::Conforming,
            bone_shells: BoneShells::UnderCartilage,
        }
    }

    /// Paper-like density (Anderson et al. 2010: ~37,000 cartilage hexes):
    /// 1.05 mm, 4 cartilage layers, 1 bone layer.
    pub fn paper() -> Self {
        Self {
            element_size: 1.05,
            cartilage_layers: 4,
            bone_layers: 1,
            acetabular_layout: AcetabularLayout::Conforming,
            bone_shells: BoneShells::UnderCartilage,
        }
    }

    /// Check the parameters (element size > 0 and ≥ 0.05 mm, layers 1..=64).
    pub fn validate(&self) -> Result<(), MeshError> {
        if !(self.element_size.is_finite() && self.element_size >= 0.05) {
            return Err(MeshError::InvalidParameter {
                name: "element_size",
                reason: "must be finite and ≥ 0.05 mm",
            });
        }
        if !(1..=64).contains(&self.cartilage_layers) {
            return Err(MeshError::InvalidParameter {
                name: "cartilage_layers",
                reason: "must be in 1..=64",
            });
        }
        if !(1..=64).contains(&self.bone_layers) {
            return Err(MeshError::InvalidParameter {
                name: "bone_layers",
                reason: "must be in 1..=64",
            });
        }
        Ok(())
    }
}

/// Radius (mm) used to turn the target element size into chart divisions:
/// Eq. 2 `R = (Ra + Rf)/2` of the subject-specific fits, which all variants
/// share, so every variant gets the same mesh topology and element count (as
/// in the paper).
pub fn reference_radius(g: &HipGeometry) -> Result<f64, MeshError> {
    let r = crate::geometry::variant::eq2_radius(&g.fits);
    if r.is_finite() && r > 0.0 {
        Ok(r)
    } else {
        Err(MeshError::SurfaceEvaluation("reference radius (fits)"))
    }
}

/// Quad mesh of the femoral cartilage cap (O-grid disc in the femoral chart).
pub fn femoral_quads(g: &HipGeometry, h: f64) -> Result<(QuadMesh2, SphereChart), MeshError> {
    let chart = SphereChart::new(g.frame.joint_centre, g.femoral_cap.axis, [0.0, 0.0, 1.0]);
    let rho = g.femoral_cap.half_angle;
    let r = reference_radius(g)?;
    let smax = if rho >= std::f64::consts::FRAC_PI_2 {
        1.0
    } else {
        rho.sin()
    };
    let n = ((2.0 * std::f64::consts::PI * r * smax / (4.0 * h)).ceil() as usize).max(2);
    let core = (n as f64 * h / (2.0 * r)).min(0.45 * rho);
    let n_ring = ((r * (rho - 1.2 * core) / h).ceil() as usize).max(1);
    Ok((QuadMesh2::disc_ogrid(rho, core, n, n_ring)?, chart))
}

/// The acetabular chart: rays from the joint centre, pole at the
/// acetabular pole.
fn acetabular_chart(g: &HipGeometry) -> SphereChart {
    let f = &g.frame;
    SphereChart {
        centre: f.joint_centre,
        pole: f.acetabular_pole,
        e1: f.acetabular_e1,
        e2: f.acetabular_e2,
    }
}

/// Quad mesh of the acetabular lunate in the acetabular chart: an annular
/// sector around the fossa, open at the notch (`Conforming`), or an O-grid
/// disc to the rim with fossa and notch cells masked out (`MaskedDisc`).
pub fn acetabular_quads(
    g: &HipGeometry,
    h: f64,
    layout: AcetabularLayout,
) -> Result<(QuadMesh2, SphereChart), MeshError> {
    let chart = acetabular_chart(g);
    let l = g.lunate;
    let r = reference_radius(g)?;
    if layout == AcetabularLayout::MaskedDisc {
        let rho = l.rim;
        let smax = if rho >= std::f64::consts::FRAC_PI_2 {
            1.0
        } else {
            rho.sin()
        };
        let n = ((2.0 * std::f64::consts::PI * r * smax / (4.0 * h)).ceil() as usize).max(2);
        let core = (n as f64 * h / (2.0 * r)).min(0.45 * rho);
        let n_ring = ((r * (rho - 1.2 * core) / h).ceil() as usize).max(1);
        let disc = QuadMesh2::disc_ogrid(rho, core, n, n_ring)?;
        let masked = disc.retain(|_, c| {
            let psi = (c[0] * c[0] + c[1] * c[1]).sqrt();
            let phi = c[1].atan2(c[0]).rem_euclid(2.0 * std::f64::consts::PI);
            l.contains(psi, phi)
        });
        if masked.quads.is_empty() {
            return Err(MeshError::InvalidParameter {
                name: "element_size",
                reason: "too coarse: no acetabular cell centroid lies on the lunate",
            });
        }
        return Ok((masked, chart));
    }
    let (phi0, phi1) = l.azimuth_range();
    let smax = if l.rim >= std::f64::consts::FRAC_PI_2 {
        1.0
    } else {
        l.rim.sin()
    };
    let n_phi = ((r * smax * (phi1 - phi0) / h).ceil() as usize).max(2);
    let width = (0..64)
        .map(|i| {
            let phi = phi0 + (phi1 - phi0) * i as f64 / 63.0;
            l.outer(phi) - l.inner(phi)
        })
        .fold(0.0, f64::max);
    let n_r = ((r * width / h).ceil() as usize).max(1);
    let q = QuadMesh2::annulus_sector(|p| l.inner(p), |p| l.outer(p), phi0, phi1, n_r, n_phi)?;
    Ok((q, chart))
}

/// Quad mesh of the femoral cortical shell extended past the cartilage cap
/// to polar angle `extent` (rad): the cap's O-grid disc welded to a ring
/// out to `extent`. Returns the mesh, its chart and which cells carry
/// cartilage (the disc's).
pub fn femoral_shell_quads(
    g: &HipGeometry,
    h: f64,
    extent: f64,
) -> Result<(QuadMesh2, SphereChart, Vec<bool>), MeshError> {
    use std::f64::consts::PI;
    let (disc, chart) = femoral_quads(g, h)?;
    let rho = g.femoral_cap.half_angle;
    if !(extent > rho && extent < PI) {
        return Err(MeshError::InvalidParameter {
            name: "femoral shell extent",
            reason: "must lie between the cartilage cap's half-angle and 180°",
        });
    }
    let r = reference_radius(g)?;
    // the disc's rim has 4n nodes at −π/4 + 2πp/(4n): the ring matches them
    let n_rim = disc.boundary_nodes().len();
    let n_ext = ((r * (extent - rho) / h).ceil() as usize).max(1);
    let phi0 = -PI / 4.0;
    let ring = QuadMesh2::annulus_sector(|_| rho, |_| extent, phi0, phi0 + 2.0 * PI, n_ext, n_rim)?;
    let cartilage = disc.quads.len();
    let merged = disc.merge(&ring, 1e-9 * rho)?;
    let cells = (0..merged.quads.len()).map(|c| c < cartilage).collect();
    Ok((merged, chart, cells))
}

/// Quad mesh of the acetabular cortical shell over the whole cup to the
/// rim (lunate, fossa and notch): an O-grid disc inside the fossa, a ring
/// out to the fossa boundary and a ring from it to the rim whose cells in
/// the lunate's azimuth range carry the cartilage. The last ring's node
/// columns fall on the notch edges, so the cartilage keeps the lunate's
/// smooth boundaries (as [`AcetabularLayout::Conforming`]).
pub fn acetabular_shell_quads(
    g: &HipGeometry,
    h: f64,
) -> Result<(QuadMesh2, SphereChart, Vec<bool>), MeshError> {
    use std::f64::consts::PI;
    let chart = acetabular_chart(g);
    let l = g.lunate;
    let r = reference_radius(g)?;
    let (phi0, phi1) = l.azimuth_range();
    let inner_min = l.fossa - l.fossa_eccentricity.abs();
    let inner_max = l.fossa + l.fossa_eccentricity.abs();
    let psi_c = 0.6 * inner_min;
    // azimuthal divisions: the lunate's spacing at the rim, a multiple of 4
    let turns = (2.0 * PI * r * l.rim.sin().min(1.0) / h).ceil() as usize;
    let n_total = turns.div_ceil(4).max(2) * 4;
    let n = n_total / 4;
    let core = (n as f64 * h / (2.0 * r)).min(0.45 * psi_c);
    let n_ring = ((r * (psi_c - 1.2 * core) / h).ceil() as usize).max(1);
    let disc = QuadMesh2::disc_ogrid(psi_c, core, n, n_ring)?;
    let span = phi1 - phi0;
    // a notch narrower than half a column still gets one (else the ring's
    // closing cell would bridge it as cartilage)
    let open = span < 2.0 * PI - 1e-12;
    let n_l = ((n_total as f64 * span / (2.0 * PI)).round() as usize)
        .clamp(2, n_total - usize::from(open));
    let n_notch = n_total - n_l;
    // azimuth of column t·n_total: uniform over the lunate, then the notch
    let phi_at = |t: f64| {
        let j = t * n_total as f64;
        if n_notch == 0 || j <= n_l as f64 {
            phi0 + span * j / n_l as f64
        } else {
            phi1 + (2.0 * PI - span) * (j - n_l as f64) / n_notch as f64
        }
    };
    let polar = |psi: f64, phi: f64| [psi * phi.cos(), psi * phi.sin()];
    let fossa = |t: f64| {
        let phi = phi_at(t);
        polar(l.inner(phi), phi)
    };
    // pair column 0 (at φ0) with the disc's rim node nearest φ0
    let step = 2.0 * PI / n_total as f64;
    let shift = ((phi0 + PI / 4.0) / step).round();
    let circle = |t: f64| polar(psi_c, -PI / 4.0 + step * (t * n_total as f64 + shift));
    let n_mid = ((r * (inner_max - psi_c) / h).ceil() as usize).max(1);
    let mid = QuadMesh2::ring_between(circle, fossa, true, n_mid, n_total)?;
    let width = (0..64)
        .map(|i| {
            let phi = phi0 + span * i as f64 / 63.0;
            l.outer(phi) - l.inner(phi)
        })
        .fold(0.0, f64::max);
    let n_r = ((r * width / h).ceil() as usize).max(1);
    let rim = |t: f64| polar(l.outer(phi_at(t)), phi_at(t));
    let outer = QuadMesh2::ring_between(fossa, rim, true, n_r, n_total)?;
    let tol = 1e-9 * l.rim;
    let inside = disc.merge(&mid, tol)?;
    let offset = inside.quads.len();
    let merged = inside.merge(&outer, tol)?;
    // ring_between numbers cells column by column: column j < n_l is lunate
    let cells = (0..merged.quads.len())
        .map(|c| c >= offset && (c - offset) / n_r < n_l)
        .collect();
    Ok((merged, chart, cells))
}

fn set_of(levels: &[usize]) -> Vec<usize> {
    let mut v = levels.to_vec();
    v.sort_unstable();
    v.dedup();
    v
}

/// Mesh a hip geometry: parts `femoral_cartilage`, `acetabular_cartilage`,
/// `femoral_bone`, `acetabular_bone` (bones are a cortical shell under the
/// cartilage, flagged rigid for Model 2). Node sets `femoral_bone_inner`,
/// `femoral_interface`, `femoral_articular`, `acetabular_articular`,
/// `acetabular_interface`, `acetabular_bone_outer`; face sets
/// `femoral_articular`, `acetabular_articular`, `femoral_bone_inner`,
/// `acetabular_bone_outer`. Node sets `femoral_bone_rim` and
/// `acetabular_bone_rim`: every bone node on the patch boundary, through
/// the shell's thickness (where a hollow shell is held).
pub fn mesh_hip(g: &HipGeometry, mp: &MeshParams) -> Result<HexMesh, MeshError> {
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
    // each side: its 2-D mesh, chart and (extended shells) the cartilage cells
    let ((fq, fc, f_cart), (aq, ac, a_cart)) = match mp.bone_shells {
        BoneShells::UnderCartilage => {
            let (fq, fc) = femoral_quads(g, h)?;
            let (aq, ac) = acetabular_quads(g, h, mp.acetabular_layout)?;
            ((fq, fc, None), (aq, ac, None))
        }
        BoneShells::Extended { femoral_extent } => {
            let (fq, fc, fm) = femoral_shell_quads(g, h, femoral_extent)?;
            let (aq, ac, am) = acetabular_shell_quads(g, h)?;
            ((fq, fc, Some(fm)), (aq, ac, Some(am)))
        }
    };
    // Femur: cortical inner → bone interface → articular.
    let tcf = g.femoral_cortical_thickness;
    let fb_in = |r: &Ray| g.femoral_bone.radius(r.dir) - tcf;
    let fb = |r: &Ray| g.femoral_bone.radius(r.dir);
    let fa = |r: &Ray| g.femoral_articular.radius(r.dir);
    let fe = extrude_masked(
        &mut mesh,
        &fq,
        &fc,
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
        &[None, f_cart.clone()],
    )?;
    // Acetabulum: articular → bone interface → cortical outer.
    let tca = g.acetabular_cortical_thickness;
    let aa = |r: &Ray| g.acetabular_articular.radius(r.dir);
    let ab = |r: &Ray| g.acetabular_bone.radius(r.dir);
    let ab_out = |r: &Ray| g.acetabular_bone.radius(r.dir) + tca;
    let ae = extrude_masked(
        &mut mesh,
        &aq,
        &ac,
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
        &[a_cart.clone(), None],
    )?;
    if mesh.nodes.iter().any(|p| !p.iter().all(|c| c.is_finite())) {
        return Err(MeshError::SurfaceEvaluation("hip surface"));
    }
    mesh.validate()?;
    // the 2-D nodes of the cartilage cells (all, without a mask)
    let cartilage_nodes = |q: &QuadMesh2, cells: &Option<Vec<bool>>| -> Vec<bool> {
        let mut on = vec![cells.is_none(); q.points.len()];
        if let Some(m) = cells {
            for (c, quad) in q.quads.iter().enumerate() {
                if m[c] {
                    for &j in quad {
                        on[j] = true;
                    }
                }
            }
        }
        on
    };
    let (f_on, a_on) = (cartilage_nodes(&fq, &f_cart), cartilage_nodes(&aq, &a_cart));
    let level = |ids: &[usize], on: Option<&[bool]>| -> Vec<usize> {
        let v: Vec<usize> = ids
            .iter()
            .enumerate()
            .filter(|&(j, &n)| n != extrude::ABSENT && on.is_none_or(|o| o[j]))
            .map(|(_, &n)| n)
            .collect();
        set_of(&v)
    };
    let ns = &mut mesh.node_sets;
    ns.insert("femoral_bone_inner".into(), level(&fe.levels[0], None));
    ns.insert(
        "femoral_interface".into(),
        level(&fe.levels[fe.surface_level[1]], Some(&f_on)),
    );
    ns.insert(
        "femoral_articular".into(),
        level(&fe.levels[fe.surface_level[2]], None),
    );
    ns.insert("acetabular_articular".into(), level(&ae.levels[0], None));
    ns.insert(
        "acetabular_interface".into(),
        level(&ae.levels[ae.surface_level[1]], Some(&a_on)),
    );
    ns.insert(
        "acetabular_bone_outer".into(),
        level(&ae.levels[ae.surface_level[2]], None),
    );
    // the rim of a shell: its boundary nodes on every level of the bone
    let rim = |ex: &extrude::Extruded, q: &QuadMesh2, levels: std::ops::RangeInclusive<usize>| {
        let edge = q.boundary_nodes();
        let mut v: Vec<usize> = levels
            .flat_map(|k| edge.iter().map(move |&j| (k, j)))
            .map(|(k, j)| ex.levels[k][j])
            .filter(|&n| n != extrude::ABSENT)
            .collect();
        v.sort_unstable();
        v.dedup();
        v
    };
    ns.insert(
        "femoral_bone_rim".into(),
        rim(&fe, &fq, 0..=fe.surface_level[1]),
    );
    ns.insert(
        "acetabular_bone_rim".into(),
        rim(&ae, &aq, ae.surface_level[1]..=ae.surface_level[2]),
    );
    let fs = &mut mesh.face_sets;
    let top = |ids: &Vec<usize>| ids.iter().map(|&e| (e, 1u8)).collect::<Vec<_>>();
    let bottom = |ids: &Vec<usize>| ids.iter().map(|&e| (e, 0u8)).collect::<Vec<_>>();
    fs.insert(
        "femoral_articular".into(),
        top(fe.layer_elements.last().unwrap_or(&Vec::new())),
    );
    fs.insert("femoral_bone_inner".into(), bottom(&fe.layer_elements[0]));
    fs.insert("acetabular_articular".into(), bottom(&ae.layer_elements[0]));
    fs.insert(
        "acetabular_bone_outer".into(),
        top(ae.layer_elements.last().unwrap_or(&Vec::new())),
    );
    Ok(mesh)
}
