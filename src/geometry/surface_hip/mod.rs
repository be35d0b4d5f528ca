//! Real hips from segmented cartilage surfaces (mm): one closed surface per
//! cartilage layer, split into its bone-interface and articular sheets,
//! fitted, and turned into the six geometry models of Anderson et al.
//! (2010) with the same radial-surface representation as the synthetic hip
//! ([`super::surface::Surface`]), so the same ray-chart mesher serves both.
//!
//! # Frames
//! * **Input frame**: the files' coordinates, in the study's `units`.
//!   `frame` says which way the files' axes point: `lps` (3D Slicer, DICOM
//!   patient coordinates: +x patient left, +y posterior, +z superior),
//!   `ras` (+x right, +y anterior, +z superior), or explicit unit vectors of
//!   the patient's right, anterior and superior directions in file
//!   coordinates.
//! * **Specimen frame**: the patient's right, anterior, superior (RAS) axes,
//!   origin at the femoral head centre (the sphere fit of the femoral
//!   bone–cartilage interface's vertices). A rotation, never a mirror:
//!   the mesh and its VTU stay the patient's own geometry, and
//!   [`SurfaceHip::input_point`] maps back.
//! * **Loads** are published in a right hip's pelvic frame (+x lateral,
//!   +y anterior, +z superior). For a right hip that is RAS; for a left hip
//!   lateral is the patient's left, so the load's x is mirrored
//!   ([`Side::load_to_specimen`]). Assumed: the scanner's axes are the
//!   pelvis's anatomical axes (supine patient, pelvis neither tilted nor
//!   rotated in the scanner) — [`FRAME_ASSUMPTION`].
//!
//! # Sheets
//! A closed cartilage shell (outward normals) has two sheets that meet at
//! its edge: about the head centre, the triangles whose outward normal
//! points *towards* the centre form the inner sheet, the others the outer
//! sheet. Femoral: inner = bone interface, outer = articular surface.
//! Acetabular: inner = articular surface, outer = bone interface. Each sheet
//! must be one connected piece. Every surface is then a radial surface
//! `r(u)` (first crossing along the ray from the centre).
//!
//! # Regions
//! A side's **cartilage region** is the set of directions whose ray meets
//! both of its sheets at least `min_thickness` apart (the sheets taper to
//! zero at the layer's edge; the acetabulum's region keeps its real lunate
//! shape). The fits (of the bone interface over the region, as the paper
//! fitted its mesh's interface nodes) and the thickness statistics sample
//! the region on a Fibonacci lattice (near area-uniform in direction, as
//! for the synthetic hip); the mesh covers the region.

use std::sync::Arc;

use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::fit::{FitError, fit_conchoid_from_sphere, fit_sphere};
use super::hip::{GeometryError, HipFits};
use super::sh::fibonacci_directions;
use super::surface::Surface;
use super::trimesh::check::{CheckedSurface, check_closed_surface};
use super::trimesh::read::parse_surface;
use super::trimesh::sheet::Sheet;
use super::trimesh::{Repair, SurfaceError, TriMesh};
use super::variant::{FieldStats, GeometryStats, Variant, eq1_thickness, eq2_radius};

/// What the specimen frame assumes about the scan (shown in every run).
pub const FRAME_ASSUMPTION: &str = "the scanner's axes are taken as the pelvis's anatomical axes (supine patient, pelvis neither tilted nor rotated in the scanner); loads published for a right hip are mirrored in x for a left hip";

/// Range of femoral head radii (mm) accepted as a human hip.
pub const HEAD_RADIUS_MM: (f64, f64) = (12.0, 40.0);

/// The length unit of the surface files.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum LengthUnit {
    /// Millimetres.
    Mm,
    /// Centimetres.
    Cm,
    /// Metres.
    M,
}

impl LengthUnit {
    /// Millimetres per unit.
    pub fn to_mm(self) -> f64 {
        match self {
            LengthUnit::Mm => 1.0,
            LengthUnit::Cm => 10.0,
            LengthUnit::M => 1000.0,
        }
    }
    /// The study's name of the unit.
    pub fn name(self) -> &'static str {
        match self {
            LengthUnit::Mm => "mm",
            LengthUnit::Cm => "cm",
            LengthUnit::M => "m",
        }
    }
}

/// Which way the files' axes point.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum InputFrame {
    /// +x patient left, +y posterior, +z superior (3D Slicer, DICOM).
    Lps,
    /// +x patient right, +y anterior, +z superior.
    Ras,
    /// The patient's right, anterior and superior directions as unit
    /// vectors in file coordinates (orthonormal, right-handed).
    Axes {
        /// Patient right.
        right: [f64; 3],
        /// Anterior.
        anterior: [f64; 3],
        /// Superior.
        superior: [f64; 3],
    },
}

impl InputFrame {
    /// Rows of the rotation from file axes to RAS.
    pub fn rotation(self) -> [[f64; 3]; 3] {
        match self {
            InputFrame::Lps => [[-1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0]],
            InputFrame::Ras => [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            InputFrame::Axes {
                right,
                anterior,
                superior,
            } => [right, anterior, superior],
        }
    }
}

/// Which hip.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Side {
    /// The patient's left hip.
    Left,
    /// The patient's right hip.
    Right,
}

impl Side {
    /// The study's name.
    pub fn name(self) -> &'static str {
        match self {
            Side::Left => "left",
            Side::Right => "right",
        }
    }
    /// A force given in a right hip's pelvic frame (+x lateral, +y
    /// anterior, +z superior) in the specimen frame (RAS): unchanged for a
    /// right hip, x mirrored for a left one (its lateral is −x).
    pub fn load_to_specimen(self, f: [f64; 3]) -> [f64; 3] {
        match self {
            Side::Right => f,
            Side::Left => [-f[0], f[1], f[2]],
        }
    }
}

/// Everything a surface hip is built from besides the files' bytes (mm).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SurfaceHipParams {
    /// The femoral cartilage file, as the study names it.
    pub femoral_cartilage: String,
    /// The acetabular cartilage file, as the study names it.
    pub acetabular_cartilage: String,
    /// The files' length unit.
    pub units: LengthUnit,
    /// The files' axes.
    pub frame: InputFrame,
    /// Which hip.
    pub side: Side,
    /// Femoral cortical shell thickness under the cartilage (mm).
    pub femoral_cortical_thickness: f64,
    /// Acetabular cortical shell thickness under the cartilage (mm).
    pub acetabular_cortical_thickness: f64,
    /// Thinnest subject-specific cartilage that is meshed (mm).
    pub min_thickness: f64,
    /// Fibonacci directions on the whole sphere for fits and statistics.
    pub fit_samples: usize,
}

impl SurfaceHipParams {
    /// Default cortical shell thickness (mm), as the synthetic hip's.
    pub const CORTICAL_THICKNESS: f64 = 1.5;
    /// Default thinnest meshed cartilage (mm).
    pub const MIN_THICKNESS: f64 = 0.3;
    /// Default number of fit directions.
    pub const FIT_SAMPLES: usize = 16_000;

    /// Parameters with the defaults for everything but the files, units,
    /// frame and side.
    pub fn new(
        femoral_cartilage: &str,
        acetabular_cartilage: &str,
        units: LengthUnit,
        frame: InputFrame,
        side: Side,
    ) -> Self {
        Self {
            femoral_cartilage: femoral_cartilage.to_string(),
            acetabular_cartilage: acetabular_cartilage.to_string(),
            units,
            frame,
            side,
            femoral_cortical_thickness: Self::CORTICAL_THICKNESS,
            acetabular_cortical_thickness: Self::CORTICAL_THICKNESS,
            min_thickness: Self::MIN_THICKNESS,
            fit_samples: Self::FIT_SAMPLES,
        }
    }
}

/// Why a surface hip could not be built.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SurfaceHipError {
    /// A file was refused.
    #[error(transparent)]
    Surface(Box<SurfaceError>),
    /// A parameter is out of range.
    #[error("invalid surface hip parameter `{name}`: {reason}")]
    Parameter {
        /// Parameter.
        name: &'static str,
        /// What is required.
        reason: String,
    },
    /// The shell does not split into two sheets about the head centre.
    #[error(
        "surface `{file}`: cannot split into a bone-interface and an articular sheet about the femoral head centre: {reason}"
    )]
    Split {
        /// File.
        file: String,
        /// Why.
        reason: String,
    },
    /// The head radius is not a human hip's in the units given.
    #[error("surface `{file}`: femoral head radius {radius} {unit} is not a hip's ({lo}–{hi} mm){hint}", lo = HEAD_RADIUS_MM.0, hi = HEAD_RADIUS_MM.1)]
    Units {
        /// File.
        file: String,
        /// Radius in the stated unit.
        radius: String,
        /// The unit stated.
        unit: &'static str,
        /// A suggestion.
        hint: String,
    },
    /// The cartilage faces the wrong way for the side.
    #[error(
        "surface `{file}`: `side = {side}`, but the femoral cartilage faces the patient's {faces} (RAS x = {x:.2}), as a {hip} hip's does: check `side` and `frame`",
        hip = if *faces == "right" { "left" } else { "right" }
    )]
    Side {
        /// File.
        file: String,
        /// Side stated.
        side: &'static str,
        /// Where the cartilage faces.
        faces: &'static str,
        /// Mediolateral component of the cartilage's mean direction.
        x: f64,
    },
    /// A fit failed.
    #[error("fit failed: {0}")]
    Fit(#[from] FitError),
    /// A variant could not be built.
    #[error(transparent)]
    Geometry(#[from] GeometryError),
}

impl From<SurfaceError> for SurfaceHipError {
    fn from(e: SurfaceError) -> Self {
        SurfaceHipError::Surface(Box::new(e))
    }
}

/// What was read from one file and how it was split (for the run's output).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SheetReport {
    /// The file.
    pub file: String,
    /// Triangles and vertices of the closed shell.
    pub triangles: usize,
    /// Vertices.
    pub vertices: usize,
    /// Repairs made, as text.
    pub repairs: Vec<String>,
    /// Triangles of the bone-interface sheet.
    pub bone_triangles: usize,
    /// Triangles of the articular sheet.
    pub articular_triangles: usize,
    /// Area of the bone-interface sheet (mm²).
    pub bone_area: f64,
    /// Area of the articular sheet (mm²).
    pub articular_area: f64,
    /// Fraction of region directions whose ray crosses a sheet more than
    /// once (the sheet is not star-shaped about the centre there; the first
    /// crossing is used).
    pub multiple_crossings: f64,
}

/// The subject-specific surface hip: four sheets in the specimen frame,
/// cartilage regions and fits.
#[derive(Debug, Clone, PartialEq)]
pub struct SurfaceHip {
    /// What it was built from.
    pub params: SurfaceHipParams,
    /// Femoral bone–cartilage interface.
    pub femoral_bone: Arc<Sheet>,
    /// Femoral articular surface.
    pub femoral_articular: Arc<Sheet>,
    /// Acetabular articular surface.
    pub acetabular_articular: Arc<Sheet>,
    /// Acetabular bone–cartilage interface.
    pub acetabular_bone: Arc<Sheet>,
    /// The specimen origin (head centre) in RAS-rotated input coordinates
    /// (mm).
    pub head_centre: [f64; 3],
    /// Unit mean direction of the femoral cartilage region (chart pole).
    pub femoral_pole: [f64; 3],
    /// Unit mean direction of the acetabular cartilage region (chart pole).
    pub acetabular_pole: [f64; 3],
    /// Fibonacci directions on the femoral cartilage region.
    pub femoral_directions: Vec<[f64; 3]>,
    /// Fibonacci directions on the acetabular cartilage region.
    pub acetabular_directions: Vec<[f64; 3]>,
    /// Sphere and conchoid fits of the two bone–cartilage interfaces.
    pub fits: HipFits,
    /// Per file: what was read, repaired and split.
    pub reports: [SheetReport; 2],
}

fn rotate(r: &[[f64; 3]; 3], p: [f64; 3]) -> [f64; 3] {
    std::array::from_fn(|i| r[i][0] * p[0] + r[i][1] * p[1] + r[i][2] * p[2])
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn norm(a: [f64; 3]) -> f64 {
    dot(a, a).sqrt()
}

fn param(name: &'static str, reason: impl Into<String>) -> SurfaceHipError {
    SurfaceHipError::Parameter {
        name,
        reason: reason.into(),
    }
}

impl SurfaceHipParams {
    /// Check the parameters.
    pub fn validate(&self) -> Result<(), SurfaceHipError> {
        let r = self.frame.rotation();
        for i in 0..3 {
            for j in 0..3 {
                let want = if i == j { 1.0 } else { 0.0 };
                if !(dot(r[i], r[j]) - want).abs().is_finite()
                    || (dot(r[i], r[j]) - want).abs() > 1e-6
                {
                    return Err(param(
                        "frame",
                        "the right, anterior and superior axes must be orthogonal unit vectors",
                    ));
                }
            }
        }
        let c = super::hip::cross(r[0], r[1]);
        if dot(c, r[2]) < 0.0 {
            return Err(param(
                "frame",
                "right × anterior must be superior (a mirrored frame; give `side` instead)",
            ));
        }
        for (name, v) in [
            (
                "femoral_cortical_thickness",
                self.femoral_cortical_thickness,
            ),
            (
                "acetabular_cortical_thickness",
                self.acetabular_cortical_thickness,
            ),
            ("min_thickness", self.min_thickness),
        ] {
            if !(v.is_finite() && v > 0.0 && v <= 10.0) {
                return Err(param(name, format!("{v} mm must be in (0, 10] mm")));
            }
        }
        if !(500..=10_000_000).contains(&self.fit_samples) {
            return Err(param("fit_samples", "must be in [500, 10^7]"));
        }
        Ok(())
    }
}

/// Triangles whose unit normal is within this cosine of tangential to the
/// ray from the centre are wall, in neither sheet (a layer's side wall,
/// where a cut-off layer has one, lies along the rays and is never crossed).
pub const WALL_COS: f64 = 0.1;

/// A shell's two sheets about the origin: (inner, outer) triangle lists.
fn split(mesh: &TriMesh) -> (Vec<usize>, Vec<usize>) {
    let mut inner = Vec::new();
    let mut outer = Vec::new();
    for (t, tri) in mesh.triangles.iter().enumerate() {
        let p = tri.map(|v| mesh.vertices[v as usize]);
        let n = super::hip::cross(
            [p[1][0] - p[0][0], p[1][1] - p[0][1], p[1][2] - p[0][2]],
            [p[2][0] - p[0][0], p[2][1] - p[0][1], p[2][2] - p[0][2]],
        );
        let c: [f64; 3] = std::array::from_fn(|k| (p[0][k] + p[1][k] + p[2][k]) / 3.0);
        let s = dot(n, c) / (norm(n) * norm(c));
        if s < -WALL_COS {
            inner.push(t)
        } else if s > WALL_COS {
            outer.push(t)
        }
    }
    (inner, outer)
}

/// The sub-mesh of `tris` (vertices renumbered in order of use).
fn submesh(mesh: &TriMesh, tris: &[usize]) -> TriMesh {
    let mut map = vec![u32::MAX; mesh.vertices.len()];
    let mut out = TriMesh::default();
    for &t in tris {
        let tri = mesh.triangles[t].map(|v| {
            if map[v as usize] == u32::MAX {
                map[v as usize] = out.vertices.len() as u32;
                out.vertices.push(mesh.vertices[v as usize]);
            }
            map[v as usize]
        });
        out.triangles.push(tri);
    }
    out
}

/// Edge-connected pieces of a triangle mesh, largest first (triangle counts).
fn pieces(mesh: &TriMesh) -> Vec<usize> {
    let n = mesh.triangles.len();
    let mut parent: Vec<usize> = (0..n).collect();
    fn root(p: &mut [usize], mut i: usize) -> usize {
        while p[i] != i {
            p[i] = p[p[i]];
            i = p[i];
        }
        i
    }
    let mut by_edge: std::collections::HashMap<(u32, u32), usize> = Default::default();
    for (t, tri) in mesh.triangles.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (tri[k], tri[(k + 1) % 3]);
            let e = (a.min(b), a.max(b));
            if let Some(&s) = by_edge.get(&e) {
                let (ra, rb) = (root(&mut parent, s), root(&mut parent, t));
                if ra != rb {
                    parent[ra.max(rb)] = ra.min(rb);
                }
            } else {
                by_edge.insert(e, t);
            }
        }
    }
    let mut count: std::collections::BTreeMap<usize, usize> = Default::default();
    for t in 0..n {
        *count.entry(root(&mut parent, t)).or_default() += 1;
    }
    let mut sizes: Vec<usize> = count.into_values().collect();
    sizes.sort_unstable_by(|a, b| b.cmp(a));
    sizes
}

fn area(mesh: &TriMesh) -> f64 {
    super::trimesh::check::area_volume(mesh).0
}

/// Read, check and place one shell: its checked surface in RAS mm.
fn read_shell(
    file: &str,
    bytes: &[u8],
    p: &SurfaceHipParams,
) -> Result<(CheckedSurface, TriMesh), SurfaceHipError> {
    let raw = parse_surface(file, bytes)?;
    let checked = check_closed_surface(&raw)?;
    let r = p.frame.rotation();
    let s = p.units.to_mm();
    let mesh = TriMesh {
        vertices: checked
            .mesh
            .vertices
            .iter()
            .map(|&v| rotate(&r, v.map(|c| c * s)))
            .collect(),
        triangles: checked.mesh.triangles.clone(),
    };
    Ok((checked, mesh))
}

fn translate(mesh: &mut TriMesh, c: [f64; 3]) {
    for v in &mut mesh.vertices {
        for k in 0..3 {
            v[k] -= c[k];
        }
    }
}

/// The two sheets of a shell about the origin as (inner, outer), each one
/// connected piece.
fn sheets(file: &str, mesh: &TriMesh) -> Result<(TriMesh, TriMesh), SurfaceHipError> {
    let (inner, outer) = split(mesh);
    let (inner, outer) = (submesh(mesh, &inner), submesh(mesh, &outer));
    for (name, s) in [("inner", &inner), ("outer", &outer)] {
        let p = pieces(s);
        if p.len() != 1 {
            return Err(SurfaceHipError::Split {
                file: file.to_string(),
                reason: format!(
                    "its {name} sheet (triangles facing {} the centre) has {} pieces ({} triangles); the centre may lie outside the head, or the layer folds over",
                    if name == "inner" {
                        "towards"
                    } else {
                        "away from"
                    },
                    p.len(),
                    p.iter()
                        .map(|n| n.to_string())
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            });
        }
    }
    Ok((inner, outer))
}

/// The normalised mean of unit directions.
fn mean_direction(dirs: &[[f64; 3]]) -> [f64; 3] {
    let s: [f64; 3] = std::array::from_fn(|k| dirs.iter().map(|u| u[k]).sum::<f64>());
    let l = norm(s);
    if l > 0.0 {
        s.map(|c| c / l)
    } else {
        [0.0, 0.0, 1.0]
    }
}

impl SurfaceHip {
    /// Build the subject-specific hip from the two files' bytes (module
    /// docs) and fit its interfaces.
    pub fn build(
        p: &SurfaceHipParams,
        femoral: &[u8],
        acetabular: &[u8],
    ) -> Result<SurfaceHip, SurfaceHipError> {
        Self::build_inner(p, femoral, acetabular, None)
    }

    /// [`SurfaceHip::build`] with fits computed earlier for the same files
    /// and parameters (the fits are the slow part; the mesh stage reuses
    /// the geometry stage's).
    pub fn build_with_fits(
        p: &SurfaceHipParams,
        femoral: &[u8],
        acetabular: &[u8],
        fits: HipFits,
    ) -> Result<SurfaceHip, SurfaceHipError> {
        Self::build_inner(p, femoral, acetabular, Some(fits))
    }

    fn build_inner(
        p: &SurfaceHipParams,
        femoral: &[u8],
        acetabular: &[u8],
        fits: Option<HipFits>,
    ) -> Result<SurfaceHip, SurfaceHipError> {
        p.validate()?;
        let (fc_checked, mut fc) = read_shell(&p.femoral_cartilage, femoral, p)?;
        let (ac_checked, mut ac) = read_shell(&p.acetabular_cartilage, acetabular, p)?;
        // the head centre: sphere fit of the whole femoral shell, then of
        // its inner (bone-interface) sheet about that centre, twice
        let mut centre = fit_sphere(&fc.vertices)?.centre;
        let mut radius = 0.0;
        for _ in 0..3 {
            let mut about = fc.clone();
            translate(&mut about, centre);
            let (inner, _) = split(&about);
            let inner = submesh(&fc, &inner);
            if inner.vertices.len() < 4 {
                break;
            }
            let s = fit_sphere(&inner.vertices)?;
            centre = s.centre;
            radius = s.radius;
        }
        let (lo, hi) = HEAD_RADIUS_MM;
        if !(lo..=hi).contains(&radius) {
            let stated = radius / p.units.to_mm();
            let hint = [LengthUnit::Mm, LengthUnit::Cm, LengthUnit::M]
                .into_iter()
                .find(|u| (lo..=hi).contains(&(stated * u.to_mm())))
                .map(|u| {
                    format!(
                        "; with `units = {}` it would be {:.1} mm",
                        u.name(),
                        stated * u.to_mm()
                    )
                })
                .unwrap_or_default();
            return Err(SurfaceHipError::Units {
                file: p.femoral_cartilage.clone(),
                radius: format!("{stated:.4}"),
                unit: p.units.name(),
                hint,
            });
        }
        translate(&mut fc, centre);
        translate(&mut ac, centre);
        let (fb, fa) = sheets(&p.femoral_cartilage, &fc)?;
        let (aa, ab) = sheets(&p.acetabular_cartilage, &ac)?;
        let (fb, fa, aa, ab) = (
            Arc::new(Sheet::new(fb)),
            Arc::new(Sheet::new(fa)),
            Arc::new(Sheet::new(aa)),
            Arc::new(Sheet::new(ab)),
        );
        let all = fibonacci_directions(p.fit_samples);
        // the cartilage region: both sheets crossed, at least min_thickness
        // apart (NaN where a ray misses fails the test)
        let region = |inner: &Sheet, outer: &Sheet| -> Vec<[f64; 3]> {
            all.iter()
                .copied()
                .filter(|&u| outer.radius(u) - inner.radius(u) >= p.min_thickness)
                .collect()
        };
        let femoral_directions = region(&fb, &fa);
        let acetabular_directions = region(&aa, &ab);
        for (file, d) in [
            (&p.femoral_cartilage, &femoral_directions),
            (&p.acetabular_cartilage, &acetabular_directions),
        ] {
            if d.len() < 50 {
                return Err(SurfaceHipError::Split {
                    file: file.clone(),
                    reason: format!(
                        "only {} of {} directions from the head centre cross both sheets at least min_thickness apart",
                        d.len(),
                        p.fit_samples
                    ),
                });
            }
        }
        let femoral_pole = mean_direction(&femoral_directions);
        let acetabular_pole = mean_direction(&acetabular_directions);
        // the femoral cartilage faces medially: the patient's left (−x in
        // RAS) for a right hip, the right (+x) for a left one
        let medial_x = femoral_pole[0];
        let faces_left = medial_x < 0.0;
        if (p.side == Side::Right) != faces_left || medial_x.abs() < 0.05 {
            return Err(SurfaceHipError::Side {
                file: p.femoral_cartilage.clone(),
                side: p.side.name(),
                faces: if faces_left { "left" } else { "right" },
                x: medial_x,
            });
        }
        // the interface's vertices without less than min_thickness of
        // cartilage along their ray (`sign`: +1 where the articular sheet is
        // outside; a ray past the articular sheet's edge measures nothing)
        let points = |bone: &Sheet, art: &Sheet, sign: f64| -> Vec<[f64; 3]> {
            bone.mesh
                .vertices
                .iter()
                .copied()
                .filter(|&v| {
                    let r = norm(v);
                    let t = sign * (art.radius(v.map(|c| c / r)) - r);
                    t.is_nan() || t >= p.min_thickness
                })
                .collect()
        };
        let fits = match fits {
            Some(f) => f,
            None => {
                let fp = points(&fb, &fa, 1.0);
                let ap = points(&ab, &aa, -1.0);
                let femur_sphere = fit_sphere(&fp)?;
                let acetabulum_sphere = fit_sphere(&ap)?;
                HipFits {
                    femur_sphere,
                    femur_conchoid: fit_conchoid_from_sphere(&fp, &femur_sphere)?,
                    acetabulum_sphere,
                    acetabulum_conchoid: fit_conchoid_from_sphere(&ap, &acetabulum_sphere)?,
                }
            }
        };
        let multiple = |a: &Sheet, b: &Sheet, dirs: &[[f64; 3]]| {
            let n = dirs
                .iter()
                .filter(|&&u| a.crossings(u) > 1 || b.crossings(u) > 1)
                .count();
            n as f64 / dirs.len().max(1) as f64
        };
        let report = |c: &CheckedSurface, bone: &Sheet, art: &Sheet, m: f64| SheetReport {
            file: c.file.clone(),
            triangles: c.mesh.triangles.len(),
            vertices: c.mesh.vertices.len(),
            repairs: c.repairs.iter().map(Repair::to_string).collect(),
            bone_triangles: bone.mesh.triangles.len(),
            articular_triangles: art.mesh.triangles.len(),
            bone_area: area(&bone.mesh),
            articular_area: area(&art.mesh),
            multiple_crossings: m,
        };
        let reports = [
            report(
                &fc_checked,
                &fb,
                &fa,
                multiple(&fb, &fa, &femoral_directions),
            ),
            report(
                &ac_checked,
                &ab,
                &aa,
                multiple(&ab, &aa, &acetabular_directions),
            ),
        ];
        Ok(SurfaceHip {
            params: p.clone(),
            femoral_bone: fb,
            femoral_articular: fa,
            acetabular_articular: aa,
            acetabular_bone: ab,
            head_centre: centre,
            femoral_pole,
            acetabular_pole,
            femoral_directions,
            acetabular_directions,
            fits,
            reports,
        })
    }

    /// A specimen-frame point (mm) in the files' own coordinates and units.
    pub fn input_point(&self, x: [f64; 3]) -> [f64; 3] {
        let r = self.params.frame.rotation();
        let y: [f64; 3] = std::array::from_fn(|k| x[k] + self.head_centre[k]);
        // the transpose undoes the rotation
        let back: [f64; 3] =
            std::array::from_fn(|k| r[0][k] * y[0] + r[1][k] * y[1] + r[2][k] * y[2]);
        back.map(|c| c / self.params.units.to_mm())
    }

    /// Subject-specific cartilage thickness of the femur along `u` (mm).
    pub fn femoral_thickness(&self, u: [f64; 3]) -> f64 {
        self.femoral_articular.radius(u) - self.femoral_bone.radius(u)
    }

    /// Subject-specific cartilage thickness of the acetabulum along `u` (mm).
    pub fn acetabular_thickness(&self, u: [f64; 3]) -> f64 {
        self.acetabular_bone.radius(u) - self.acetabular_articular.radius(u)
    }
}

/// One of the six models built on a surface hip: four radial surfaces and
/// subject-specific cartilage regions they are meshed on.
#[derive(Debug, Clone, PartialEq)]
pub struct SurfaceHipGeometry {
    /// The subject-specific hip it was built from.
    pub ssm: Arc<SurfaceHip>,
    /// Which model.
    pub variant: Variant,
    /// Femoral bone–cartilage interface.
    pub femoral_bone: Surface,
    /// Femoral articular surface.
    pub femoral_articular: Surface,
    /// Acetabular articular surface.
    pub acetabular_articular: Surface,
    /// Acetabular bone–cartilage interface.
    pub acetabular_bone: Surface,
    /// Bones rigid (Model 2).
    pub bone_rigid: bool,
    /// Constant cartilage thickness of Models 1, 4, 5 (mm).
    pub constant_thickness: Option<f64>,
    /// Where Model 3's Eq. 2 sphere was held `min_thickness` off a bone,
    /// in words (empty for the other models and where it never was).
    pub floored: Vec<String>,
}

/// Build `variant` on the subject-specific surface hip by the paper's
/// equations, as [`super::variant::apply_variant`] does for the synthetic
/// hip: Model 1 offsets the real bone interfaces by Eq. 1's `t` along the
/// rays; Model 3 puts both articular surfaces on the Eq. 2 sphere about the
/// midpoint of the fitted centres, kept `min_thickness` off each real bone
/// where the bone rises to it (reported in `floored`; docs/surface-hip.md);
/// Models 4 and 5 replace the bones by the best-fit spheres and conchoids,
/// articular surfaces `t` from them.
pub fn surface_variant(
    ssm: &Arc<SurfaceHip>,
    variant: Variant,
    thickness: Option<f64>,
) -> Result<SurfaceHipGeometry, SurfaceHipError> {
    let f = &ssm.fits;
    let t = match thickness {
        Some(t) if !(t.is_finite() && t > 0.0) => {
            return Err(GeometryError::InvalidParameter {
                name: "thickness",
                value: t,
                reason: "constant cartilage thickness must be finite and > 0",
            }
            .into());
        }
        Some(t) => t,
        None => eq1_thickness(f),
    };
    if !super::strictly_positive(t) {
        return Err(GeometryError::NonPositiveThickness {
            layer: "Eq. 1 constant",
            min: t,
        }
        .into());
    }
    let sheet = |s: &Arc<Sheet>| Surface::Sheet(s.clone());
    let mut g = SurfaceHipGeometry {
        ssm: ssm.clone(),
        variant,
        femoral_bone: sheet(&ssm.femoral_bone),
        femoral_articular: sheet(&ssm.femoral_articular),
        acetabular_articular: sheet(&ssm.acetabular_articular),
        acetabular_bone: sheet(&ssm.acetabular_bone),
        bone_rigid: false,
        constant_thickness: None,
        floored: Vec::new(),
    };
    match variant {
        Variant::SubjectSpecific => {}
        Variant::RigidBone => g.bone_rigid = true,
        Variant::ConstantThickness => {
            g.femoral_articular = Surface::RadialOffset {
                base: Box::new(g.femoral_bone.clone()),
                offset: t,
            };
            g.acetabular_articular = Surface::RadialOffset {
                base: Box::new(g.acetabular_bone.clone()),
                offset: -t,
            };
            g.constant_thickness = Some(t);
        }
        Variant::SmoothedCartilage => {
            let (cf, ca) = (f.femur_sphere.centre, f.acetabulum_sphere.centre);
            let s = Surface::Sphere {
                centre: std::array::from_fn(|k| 0.5 * (cf[k] + ca[k])),
                radius: eq2_radius(f),
            };
            let t = ssm.params.min_thickness;
            // a real bone is not a sphere: where it rises to within
            // min_thickness of the Eq. 2 sphere, the articular surface keeps
            // min_thickness of cartilage on it (reported, with how much and
            // whether the acetabular cartilage is opposite)
            g.floored = floor_report(ssm, &s, &g.femoral_bone, &g.acetabular_bone, t);
            g.femoral_articular = Surface::Clamped {
                surface: Box::new(s.clone()),
                limit: Box::new(Surface::RadialOffset {
                    base: Box::new(g.femoral_bone.clone()),
                    offset: t,
                }),
                above: true,
            };
            g.acetabular_articular = Surface::Clamped {
                surface: Box::new(s),
                limit: Box::new(Surface::RadialOffset {
                    base: Box::new(g.acetabular_bone.clone()),
                    offset: -t,
                }),
                above: false,
            };
        }
        Variant::Sphere => {
            let (fs, as_) = (&f.femur_sphere, &f.acetabulum_sphere);
            g.femoral_bone = Surface::Sphere {
                centre: fs.centre,
                radius: fs.radius,
            };
            g.femoral_articular = Surface::Sphere {
                centre: fs.centre,
                radius: fs.radius + t,
            };
            g.acetabular_bone = Surface::Sphere {
                centre: as_.centre,
                radius: as_.radius,
            };
            g.acetabular_articular = Surface::Sphere {
                centre: as_.centre,
                radius: as_.radius - t,
            };
            g.constant_thickness = Some(t);
        }
        Variant::Conchoid => {
            let con = |c: &super::fit::ConchoidFit, da: f64| Surface::Conchoid {
                centre: c.centre,
                axis: c.axis,
                a: c.a + da,
                b: c.b,
            };
            let (fc, ac) = (&f.femur_conchoid, &f.acetabulum_conchoid);
            if ac.a - t <= ac.b.abs() {
                return Err(GeometryError::NonPositiveThickness {
                    layer: "acetabular conchoid",
                    min: ac.a - t - ac.b.abs(),
                }
                .into());
            }
            g.femoral_bone = con(fc, 0.0);
            g.femoral_articular = con(fc, t);
            g.acetabular_bone = con(ac, 0.0);
            g.acetabular_articular = con(ac, -t);
            g.constant_thickness = Some(t);
        }
    }
    // the paper's models must keep positive cartilage where it is meshed,
    // and the acetabular articular surface outside the femoral bone
    let mesh_f = &ssm.femoral_directions;
    let mesh_a = &ssm.acetabular_directions;
    let min_over = |dirs: &[[f64; 3]], f: &dyn Fn([f64; 3]) -> f64| {
        dirs.iter().map(|&u| f(u)).fold(f64::INFINITY, f64::min)
    };
    let tf = min_over(mesh_f, &|u| {
        g.femoral_articular.radius(u) - g.femoral_bone.radius(u)
    });
    let ta = min_over(mesh_a, &|u| {
        g.acetabular_bone.radius(u) - g.acetabular_articular.radius(u)
    });
    let cross = min_over(mesh_a, &|u| {
        g.acetabular_articular.radius(u) - g.femoral_bone.radius(u)
    });
    for (layer, min) in [
        ("femoral", tf),
        ("acetabular", ta),
        (
            "joint (acetabular articular surface inside femoral bone)",
            cross,
        ),
    ] {
        if !super::strictly_positive(min) {
            return Err(GeometryError::NonPositiveThickness { layer, min }.into());
        }
    }
    Ok(g)
}

/// Where Model 3's sphere `s` comes within `t` of the femoral bone (over
/// the femoral cartilage region) or of the acetabular bone (over the
/// acetabular region): the share of directions, the largest lift, and for
/// the femur how many of them face acetabular cartilage.
fn floor_report(
    ssm: &SurfaceHip,
    s: &Surface,
    femoral_bone: &Surface,
    acetabular_bone: &Surface,
    t: f64,
) -> Vec<String> {
    let mut out = Vec::new();
    let lifts = |dirs: &[[f64; 3]], lift: &dyn Fn([f64; 3]) -> f64| -> Vec<([f64; 3], f64)> {
        dirs.iter()
            .map(|&u| (u, lift(u)))
            .filter(|(_, l)| *l > 0.0)
            .collect()
    };
    let fem = lifts(&ssm.femoral_directions, &|u| {
        femoral_bone.radius(u) + t - s.radius(u)
    });
    if !fem.is_empty() {
        let opposite = fem
            .iter()
            .filter(|(u, _)| ssm.acetabular_articular.radius(*u).is_finite())
            .count();
        let most = fem.iter().map(|x| x.1).fold(0.0, f64::max);
        out.push(format!(
            "Model 3: the femoral bone rises to within {t} mm of the Eq. 2 sphere on {} of {} femoral directions ({opposite} of them facing acetabular cartilage); the articular surface keeps {t} mm of cartilage there (lifted by up to {most:.3} mm)",
            fem.len(),
            ssm.femoral_directions.len()
        ));
    }
    let ace = lifts(&ssm.acetabular_directions, &|u| {
        s.radius(u) - (acetabular_bone.radius(u) - t)
    });
    if !ace.is_empty() {
        let most = ace.iter().map(|x| x.1).fold(0.0, f64::max);
        out.push(format!(
            "Model 3: the acetabular bone comes to within {t} mm of the Eq. 2 sphere on {} of {} acetabular directions; the articular surface keeps {t} mm of cartilage there (lowered by up to {most:.3} mm)",
            ace.len(),
            ssm.acetabular_directions.len()
        ));
    }
    out
}

/// The sample directions of the femoral (`femoral`) or acetabular
/// cartilage region.
pub fn meshed_directions(g: &SurfaceHipGeometry, femoral: bool) -> Vec<[f64; 3]> {
    if femoral {
        g.ssm.femoral_directions.clone()
    } else {
        g.ssm.acetabular_directions.clone()
    }
}

/// Thickness and gap statistics of a model over the cartilage regions (as
/// [`super::variant::geometry_stats`] for the synthetic hip).
pub fn surface_stats(g: &SurfaceHipGeometry) -> GeometryStats {
    let s = &g.ssm;
    let tf: Vec<f64> = s
        .femoral_directions
        .iter()
        .map(|&u| g.femoral_articular.radius(u) - g.femoral_bone.radius(u))
        .collect();
    let ta: Vec<f64> = s
        .acetabular_directions
        .iter()
        .map(|&u| g.acetabular_bone.radius(u) - g.acetabular_articular.radius(u))
        .collect();
    let gap: Vec<f64> = s
        .acetabular_directions
        .iter()
        .map(|&u| g.acetabular_articular.radius(u) - g.femoral_articular.radius(u))
        .filter(|x| x.is_finite())
        .collect();
    GeometryStats {
        variant: g.variant,
        femoral: FieldStats::of(&tf),
        acetabular: FieldStats::of(&ta),
        gap: FieldStats::of(&gap),
        constant_thickness: g.constant_thickness,
        fits: s.fits,
    }
}
