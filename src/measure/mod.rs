//! Measures: the named metrics a case can report, and the stage that
//! produces each. Metrics are plain numbers in SI keyed by name, so claims and
//! reports treat every stage alike.

pub mod contact;
pub mod film;
pub mod iscan;
pub mod sensor;

use crate::study::units::Dimension as D;
use crate::study::units::Dimension;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The stages of a case, in pipeline order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum Stage {
    /// Specimen + variant → surfaces, fits, thickness.
    Geometry,
    /// Surfaces → hex mesh and its quality.
    Mesh,
    /// Mesh + materials + load → displacements and contact pressure (raw
    /// fields).
    Solve,
    /// Raw fields → metrics: thresholds, regions, sensor films.
    Measure,
}

impl Stage {
    /// Lower-case name used in keys, logs and tables.
    pub fn name(self) -> &'static str {
        match self {
            Stage::Geometry => "geometry",
            Stage::Mesh => "mesh",
            Stage::Solve => "solve",
            Stage::Measure => "measure",
        }
    }

    /// Whether this version of arthro computes the stage (for some specimens:
    /// the solve stage runs for blocks, not yet for joints, which need contact).
    pub fn implemented(self) -> bool {
        true
    }
}

/// One metric a study may request or a claim may test.
#[derive(Debug, Clone, Copy)]
pub struct MetricSpec {
    /// Its name in the language.
    pub name: &'static str,
    /// Its dimension.
    pub dim: Dimension,
    /// The stage that produces it.
    pub stage: Stage,
    /// What it is.
    pub doc: &'static str,
}

const fn m(name: &'static str, dim: Dimension, stage: Stage, doc: &'static str) -> MetricSpec {
    MetricSpec {
        name,
        dim,
        stage,
        doc,
    }
}

/// Every metric arthro knows.
pub const METRICS: &[MetricSpec] = &[
    m(
        "femur_sphere_radius",
        D::LENGTH,
        Stage::Geometry,
        "best-fit sphere radius of the femoral bone-cartilage interface",
    ),
    m(
        "femur_sphere_error",
        D::LENGTH,
        Stage::Geometry,
        "RMS distance of femoral interface nodes to that sphere (Eq. 4)",
    ),
    m(
        "acetabulum_sphere_radius",
        D::LENGTH,
        Stage::Geometry,
        "best-fit sphere radius of the acetabular bone-cartilage interface",
    ),
    m(
        "acetabulum_sphere_error",
        D::LENGTH,
        Stage::Geometry,
        "RMS distance of acetabular interface nodes to that sphere",
    ),
    m(
        "femur_conchoid_a",
        D::LENGTH,
        Stage::Geometry,
        "conchoid r = a + b cos(theta): a, femur",
    ),
    m(
        "femur_conchoid_b",
        D::LENGTH,
        Stage::Geometry,
        "conchoid b, femur",
    ),
    m(
        "femur_conchoid_error",
        D::LENGTH,
        Stage::Geometry,
        "RMS distance to the best-fit conchoid, femur",
    ),
    m(
        "acetabulum_conchoid_a",
        D::LENGTH,
        Stage::Geometry,
        "conchoid a, acetabulum",
    ),
    m(
        "acetabulum_conchoid_b",
        D::LENGTH,
        Stage::Geometry,
        "conchoid b, acetabulum",
    ),
    m(
        "acetabulum_conchoid_error",
        D::LENGTH,
        Stage::Geometry,
        "RMS distance to the best-fit conchoid, acetabulum",
    ),
    m(
        "femoral_thickness_mean",
        D::LENGTH,
        Stage::Geometry,
        "mean femoral cartilage thickness",
    ),
    m(
        "femoral_thickness_min",
        D::LENGTH,
        Stage::Geometry,
        "minimum femoral cartilage thickness",
    ),
    m(
        "femoral_thickness_max",
        D::LENGTH,
        Stage::Geometry,
        "maximum femoral cartilage thickness",
    ),
    m(
        "acetabular_thickness_mean",
        D::LENGTH,
        Stage::Geometry,
        "mean acetabular cartilage thickness",
    ),
    m(
        "acetabular_thickness_min",
        D::LENGTH,
        Stage::Geometry,
        "minimum acetabular cartilage thickness",
    ),
    m(
        "acetabular_thickness_max",
        D::LENGTH,
        Stage::Geometry,
        "maximum acetabular cartilage thickness",
    ),
    m(
        "elements",
        D::NONE,
        Stage::Mesh,
        "hex elements in the model",
    ),
    m("nodes", D::NONE, Stage::Mesh, "nodes in the model"),
    m(
        "cartilage_elements",
        D::NONE,
        Stage::Mesh,
        "hex elements in cartilage layers",
    ),
    m(
        "min_scaled_jacobian",
        D::NONE,
        Stage::Mesh,
        "smallest scaled Jacobian over all elements (1 = perfect)",
    ),
    m(
        "max_aspect_ratio",
        D::NONE,
        Stage::Mesh,
        "largest element aspect ratio",
    ),
    m(
        "peak_pressure",
        D::PRESSURE,
        Stage::Measure,
        "largest contact pressure on the acetabular cartilage",
    ),
    m(
        "mean_pressure",
        D::PRESSURE,
        Stage::Measure,
        "mean contact pressure over elements above the threshold",
    ),
    m(
        "contact_area",
        D::AREA,
        Stage::Measure,
        "area of elements whose pressure exceeds the threshold",
    ),
    m(
        "contact_force",
        D::FORCE,
        Stage::Solve,
        "total contact force (to balance the applied load)",
    ),
    m(
        "contact_ap",
        D::LENGTH,
        Stage::Measure,
        "anterior (+) / posterior (-) position of the pressure-weighted contact centroid",
    ),
    m(
        "indentation",
        D::LENGTH,
        Stage::Solve,
        "indentation: travel of the rigid sphere from first contact",
    ),
    m(
        "facet_contact_area",
        D::AREA,
        Stage::Solve,
        "indentation: current area of the top faces' Gauss points in contact (the peers' facet-based area)",
    ),
    m(
        "facet_peak_pressure",
        D::PRESSURE,
        Stage::Solve,
        "indentation: largest face-average contact pressure (mean of a face's nodal pressures)",
    ),
    m(
        "max_penetration",
        D::LENGTH,
        Stage::Solve,
        "indentation: largest penetration of a layer node into the sphere",
    ),
    m(
        "applied_force",
        D::FORCE,
        Stage::Solve,
        "magnitude of the applied joint force",
    ),
    m(
        "reaction_force",
        D::FORCE,
        Stage::Solve,
        "compressive force on the loaded face of a block",
    ),
    m(
        "top_displacement",
        D::LENGTH,
        Stage::Solve,
        "downward displacement of the loaded face of a block",
    ),
    m(
        "apparent_stiffness",
        D::STIFFNESS,
        Stage::Solve,
        "reaction force over top displacement",
    ),
    m(
        "max_volume_change",
        D::NONE,
        Stage::Solve,
        "largest |J - 1| over the cartilage elements",
    ),
    m(
        "newton_iterations",
        D::NONE,
        Stage::Solve,
        "Newton iterations of the solve, all load steps",
    ),
    m(
        "contact_area_medial",
        D::AREA,
        Stage::Measure,
        "knee: tibial contact area above the threshold, medial compartment",
    ),
    m(
        "contact_area_lateral",
        D::AREA,
        Stage::Measure,
        "knee: tibial contact area above the threshold, lateral compartment",
    ),
    m(
        "contact_force_medial",
        D::FORCE,
        Stage::Solve,
        "knee: axial contact force on the medial tibial compartment",
    ),
    m(
        "contact_force_lateral",
        D::FORCE,
        Stage::Solve,
        "knee: axial contact force on the lateral tibial compartment",
    ),
    m(
        "sensor_contact_area",
        D::AREA,
        Stage::Measure,
        "knee: simulated pressure-film contact area (active sensels x pitch^2)",
    ),
    m(
        "sensor_contact_area_medial",
        D::AREA,
        Stage::Measure,
        "knee: simulated pressure-film contact area, medial compartment",
    ),
    m(
        "sensor_contact_area_lateral",
        D::AREA,
        Stage::Measure,
        "knee: simulated pressure-film contact area, lateral compartment",
    ),
    m(
        "sensor_peak_pressure",
        D::PRESSURE,
        Stage::Measure,
        "knee: largest simulated sensel reading",
    ),
    m(
        "sensor_mean_pressure",
        D::PRESSURE,
        Stage::Measure,
        "knee: mean simulated sensel reading over active sensels",
    ),
    m(
        "sensor_ccc_vs_intact",
        D::NONE,
        Stage::Solve,
        "knee: Lin's concordance of the film map with the intact case's (same load)",
    ),
    m(
        "hole_force_change",
        D::NONE,
        Stage::Solve,
        "knee: relative change of the film force within one hole diameter of the hole, vs intact",
    ),
    m(
        "defect_spot_sensels",
        D::NONE,
        Stage::Solve,
        "knee: equivalent diameter (sensels) of the spot near the hole reading < ½ of intact",
    ),
    m(
        "sensor_force",
        D::FORCE,
        Stage::Measure,
        "knee: force read by the simulated film (sum of readings x pitch^2)",
    ),
    m(
        "sensor_force_medial",
        D::FORCE,
        Stage::Measure,
        "knee: force read by the simulated film, medial compartment",
    ),
    m(
        "sensor_force_lateral",
        D::FORCE,
        Stage::Measure,
        "knee: force read by the simulated film, lateral compartment",
    ),
];

/// Metrics only the knee solve reports.
const KNEE_ONLY: &[&str] = &[
    "contact_area_medial",
    "contact_area_lateral",
    "contact_force_medial",
    "contact_force_lateral",
    "sensor_contact_area",
    "sensor_contact_area_medial",
    "sensor_contact_area_lateral",
    "sensor_peak_pressure",
    "sensor_mean_pressure",
    "sensor_force",
    "sensor_force_medial",
    "sensor_force_lateral",
    "sensor_ccc_vs_intact",
    "hole_force_change",
    "defect_spot_sensels",
];

/// The spec of a metric by name.
pub fn metric(name: &str) -> Option<&'static MetricSpec> {
    METRICS.iter().find(|m| m.name == name)
}

/// Why this version cannot produce `metric` for a specimen of `kind`, or
/// `None` when it can. (`dea`: the study solves with the DEA screening
/// model, which reports no Newton iterations.)
pub fn unavailable(metric: &str, specimen_kind: &str, dea: bool) -> Option<&'static str> {
    const CONTACT: &[&str] = &[
        "peak_pressure",
        "mean_pressure",
        "contact_area",
        "contact_force",
        "contact_ap",
    ];
    const BLOCK: &[&str] = &[
        "reaction_force",
        "top_displacement",
        "apparent_stiffness",
        "max_volume_change",
    ];
    const INDENTATION: &[&str] = &[
        "indentation",
        "facet_contact_area",
        "facet_peak_pressure",
        "max_penetration",
    ];
    let spec = metric_spec_stage(metric)?;
    if specimen_kind != "indentation" && INDENTATION.contains(&metric) {
        return Some("is an indentation metric");
    }
    if specimen_kind != "synthetic_knee" && KNEE_ONLY.contains(&metric) {
        return Some("is a knee metric");
    }
    match specimen_kind {
        "synthetic_knee" if spec == Stage::Geometry => Some("is a hip geometry metric"),
        "synthetic_knee" if spec == Stage::Mesh => {
            Some("is not reported: the knee solve meshes in one go")
        }
        "synthetic_knee" if BLOCK.contains(&metric) => Some("is a block-compression metric"),
        "synthetic_knee" if metric == "contact_ap" => Some("is a hip metric"),
        "synthetic_hip" | "surface_hip" if dea && metric == "newton_iterations" => {
            Some("is not reported by the DEA solver")
        }
        "synthetic_hip" | "surface_hip" if BLOCK.contains(&metric) => {
            Some("is a block-compression metric")
        }
        "indentation" if matches!(spec, Stage::Geometry | Stage::Mesh) => {
            Some("is not reported: the indentation solve meshes its layer itself")
        }
        "indentation" if BLOCK.contains(&metric) => Some("is a block-compression metric"),
        "indentation" if matches!(metric, "mean_pressure" | "contact_ap" | "applied_force") => {
            Some("is not reported by the indentation solve")
        }
        "layered_block" if spec == Stage::Geometry => Some("is a hip geometry metric"),
        "layered_block" if CONTACT.contains(&metric) => {
            Some("is a contact metric; a block has no contact")
        }
        _ => None,
    }
}

fn metric_spec_stage(name: &str) -> Option<Stage> {
    metric(name).map(|m| m.stage)
}

/// Metric values of one case, in SI, sorted by name.
pub type Metrics = BTreeMap<String, f64>;
