//! Geometry stage: best-fit spheres/conchoids, a synthetic subject-specific
//! hip, the six model variants of Anderson et al. (2010), and anatomical
//! regions.
//!
//! **Units: millimetres** for every length (radii, thicknesses, coordinates),
//! degrees only where a field name says `_deg`.
//!
//! Pipeline (geometry → mesh):
//!
//! ```
//! use arthro::geometry::hip::{HipParams, synthesize};
//! use arthro::geometry::variant::{Variant, apply_variant, geometry_stats};
//! use arthro::mesh::{MeshParams, mesh_hip, quality::check_quality, vtu::write_vtu};
//!
//! let ssm = synthesize(&HipParams::default())?; // subject-specific hip + Table 2 fits
//! assert!((ssm.fits.femur_sphere.radius - 25.055).abs() < 0.25);
//! let model4 = apply_variant(&ssm, Variant::Sphere, None)?; // t from Eq. 1
//! let stats = geometry_stats(&model4);
//! assert!((stats.femoral.mean - 1.284).abs() < 0.02);
//! let mesh = mesh_hip(&model4, &MeshParams::coarse())?;
//! let q = check_quality(&mesh)?; // errors on any Jacobian ≤ 0
//! assert_eq!(q.n_elements, mesh.elements.len());
//! let mut vtu = Vec::new();
//! write_vtu(&mut vtu, &mesh, &[], &[])?;
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use serde::{Deserialize, Serialize};

pub mod fit;
pub mod hip;
pub mod knee;
pub mod region;
pub mod rng;
pub mod sh;
pub mod ssm;
pub mod surface;
pub mod surface_hip;
pub mod trimesh;
pub mod variant;

/// A closed range of one geometry parameter, in that parameter's own units
/// (mm, deg, or none): the one statement of the range, read by the
/// geometry's validation and by the study checker's field ranges.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParamRange {
    /// Smallest admissible value.
    pub min: f64,
    /// Largest admissible value.
    pub max: f64,
}

impl ParamRange {
    /// The range `[min, max]`.
    pub const fn new(min: f64, max: f64) -> Self {
        Self { min, max }
    }

    /// Whether `v` is finite and inside the range (bounds included).
    pub fn contains(self, v: f64) -> bool {
        v.is_finite() && v >= self.min && v <= self.max
    }
}

/// `x > 0` and not NaN (a NaN-safe positivity test used in validation).
pub(crate) fn strictly_positive(x: f64) -> bool {
    x > 0.0
}

/// The six hip models of Anderson et al. (2010).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Variant {
    /// Subject-specific model (SSM).
    SubjectSpecific,
    /// Model 1: subject-specific bone, constant cartilage thickness (Eq. 1).
    ConstantThickness,
    /// Model 2: SSM geometry, rigid bones.
    RigidBone,
    /// Model 3: subject-specific bone, articular surfaces at R (Eq. 2).
    SmoothedCartilage,
    /// Model 4: best-fit sphere bone, constant thickness.
    Sphere,
    /// Model 5: best-fit conchoid bone, constant thickness.
    Conchoid,
}

impl Variant {
    /// All six variants in paper order.
    pub const ALL: [Variant; 6] = [
        Variant::SubjectSpecific,
        Variant::ConstantThickness,
        Variant::RigidBone,
        Variant::SmoothedCartilage,
        Variant::Sphere,
        Variant::Conchoid,
    ];

    /// Short identifier (`ssm`, `model1` … `model5`).
    pub fn id(self) -> &'static str {
        match self {
            Variant::SubjectSpecific => "ssm",
            Variant::ConstantThickness => "model1",
            Variant::RigidBone => "model2",
            Variant::SmoothedCartilage => "model3",
            Variant::Sphere => "model4",
            Variant::Conchoid => "model5",
        }
    }
}
