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

mod sheets;
mod variants;
pub use sheets::*;
pub use variants::*;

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
