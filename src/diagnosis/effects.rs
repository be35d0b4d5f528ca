//! The candidate-effect library: each effect is a declared augmentation of
//! the base forward model with bounded parameters.

use crate::dea::knee::KneeDeaAdjust;
use serde::{Deserialize, Serialize};

/// How the sensor reading is formed from the contact pressure field.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SensorAdjust {
    /// Side of the averaging square as a fraction of the pitch: 0 = the
    /// pressure at the sensel centre (the base model: the FE field read at
    /// points), 1 = the sensel-area average (partial-sensel coverage).
    pub averaging: f64,
    /// Detection threshold, Pa.
    pub threshold: f64,
    /// Saturation, Pa (`None`: none).
    pub saturation: Option<f64>,
    /// Misregistration of the film: translation of the grid, m.
    pub shift: [f64; 2],
    /// Misregistration: rotation of the grid about its centre, rad.
    pub rotation: f64,
}

impl Default for SensorAdjust {
    /// Point reading, threshold 0.1 MPa (the study's), no saturation, no
    /// misregistration.
    fn default() -> Self {
        Self {
            averaging: 0.0,
            threshold: crate::runner::knee::DEFAULT_SENSOR_THRESHOLD,
            saturation: None,
            shift: [0.0; 2],
            rotation: 0.0,
        }
    }
}

/// Everything an effect may change: the DEA model, the flexion angle and
/// the sensor view.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Augment {
    /// Model changes.
    pub model: KneeDeaAdjust,
    /// Added flexion, deg.
    pub flexion_offset_deg: f64,
    /// Sensor changes.
    pub sensor: SensorAdjust,
}

impl Augment {
    /// Whether the contact solution differs from the base one.
    pub fn changes_solution(&self) -> bool {
        self.model != KneeDeaAdjust::default() || self.flexion_offset_deg != 0.0
    }
}

/// One bounded parameter of an effect (in its display unit).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Param {
    /// Name, e.g. `dx`.
    pub name: &'static str,
    /// Display unit (`mm`, `deg`, `MPa`, or empty for factors).
    pub unit: &'static str,
    /// Lower bound.
    pub lo: f64,
    /// Upper bound.
    pub hi: f64,
    /// Value of the base model (no effect).
    pub base: f64,
    /// Search in log space (scale factors).
    pub log: bool,
}

/// A candidate effect.
#[derive(Debug, Clone, Copy)]
pub struct Effect {
    /// Stable name.
    pub name: &'static str,
    /// What it models.
    pub doc: &'static str,
    /// Its parameters (one or two).
    pub params: &'static [Param],
    /// Applies parameter values (display units) to an augmentation.
    pub apply: fn(&[f64], &mut Augment),
    /// Only meaningful when some case has a graft or pin.
    pub needs_fill: bool,
}

const fn p(name: &'static str, unit: &'static str, lo: f64, hi: f64, base: f64) -> Param {
    Param {
        name,
        unit,
        lo,
        hi,
        base,
        log: false,
    }
}

const fn scale(name: &'static str, lo: f64, hi: f64) -> Param {
    Param {
        name,
        unit: "",
        lo,
        hi,
        base: 1.0,
        log: true,
    }
}

/// Saturation above this (MPa) means "no saturation".
pub const NO_SATURATION_MPA: f64 = 10.0;

/// The library (12 effects).
pub const LIBRARY: &[Effect] = &[
    Effect {
        name: "sensor_averaging",
        doc: "partial-sensel coverage and spatial averaging: each sensel reports the mean over a square of side a·pitch (a = 1: the sensel area)",
        params: &[p("a", "", 0.0, 1.0, 0.0)],
        apply: |v, a| a.sensor.averaging = v[0],
        needs_fill: false,
    },
    Effect {
        name: "sensor_threshold",
        doc: "sensor detection threshold (readings at or below it are 0)",
        params: &[p("threshold", "MPa", 0.05, 1.0, 0.1)],
        apply: |v, a| a.sensor.threshold = v[0] * 1e6,
        needs_fill: false,
    },
    Effect {
        name: "sensor_saturation",
        doc: "sensor saturation pressure (readings clamped)",
        params: &[p(
            "saturation",
            "MPa",
            1.0,
            NO_SATURATION_MPA,
            NO_SATURATION_MPA,
        )],
        apply: |v, a| {
            a.sensor.saturation = (v[0] < NO_SATURATION_MPA).then_some(v[0] * 1e6);
        },
        needs_fill: false,
    },
    Effect {
        name: "sensor_shift",
        doc: "film misregistration: translation of the sensor grid",
        params: &[p("dx", "mm", -3.0, 3.0, 0.0), p("dy", "mm", -3.0, 3.0, 0.0)],
        apply: |v, a| a.sensor.shift = [v[0] * 1e-3, v[1] * 1e-3],
        needs_fill: false,
    },
    Effect {
        name: "sensor_rotation",
        doc: "film misregistration: rotation of the sensor grid about its centre",
        params: &[p("rotation", "deg", -10.0, 10.0, 0.0)],
        apply: |v, a| a.sensor.rotation = v[0].to_radians(),
        needs_fill: false,
    },
    Effect {
        name: "bone_modulus_scale",
        doc: "bone compliance: factor on k of E = k·BV/TV",
        params: &[scale("factor", 0.2, 5.0)],
        apply: |v, a| a.model.bone_modulus_scale = v[0],
        needs_fill: false,
    },
    Effect {
        name: "cartilage_modulus_scale",
        doc: "factor on the cartilage constrained modulus",
        params: &[scale("factor", 0.3, 3.0)],
        apply: |v, a| a.model.cartilage_modulus_scale = v[0],
        needs_fill: false,
    },
    Effect {
        name: "cartilage_thickness_scale",
        doc: "cartilage geometry: factor on both cartilage thicknesses, bones fixed",
        params: &[scale("factor", 0.6, 1.6)],
        apply: |v, a| a.model.cartilage_thickness_scale = v[0],
        needs_fill: false,
    },
    Effect {
        name: "plateau_curvature_scale",
        doc: "cartilage geometry: factor on the tibial plateau curvature (conformity)",
        params: &[scale("factor", 0.3, 3.0)],
        apply: |v, a| a.model.plateau_curvature_scale = v[0],
        needs_fill: false,
    },
    Effect {
        name: "load_misalignment",
        doc: "load-direction misalignment: varus–valgus tilt of the femur",
        params: &[p("tilt", "deg", -4.0, 4.0, 0.0)],
        apply: |v, a| a.model.varus_valgus_deg = v[0],
        needs_fill: false,
    },
    Effect {
        name: "flexion_offset",
        doc: "flexion angle offset of the test fixture",
        params: &[p("offset", "deg", -5.0, 5.0, 0.0)],
        apply: |v, a| a.flexion_offset_deg = v[0],
        needs_fill: false,
    },
    Effect {
        name: "fill_recess",
        doc: "graft or pin recess offset (positive: deeper below flush)",
        params: &[p("recess", "mm", -1.0, 2.0, 0.0)],
        apply: |v, a| a.model.recess_offset = v[0],
        needs_fill: true,
    },
];

/// The effect of a name.
pub fn effect(name: &str) -> Option<&'static Effect> {
    LIBRARY.iter().find(|e| e.name == name)
}

impl Effect {
    /// The augmentation at parameter values `v` (display units).
    pub fn augment(&self, v: &[f64]) -> Augment {
        let mut a = Augment::default();
        (self.apply)(v, &mut a);
        a
    }

    /// Base parameter values.
    pub fn base(&self) -> Vec<f64> {
        self.params.iter().map(|p| p.base).collect()
    }
}

impl Param {
    /// Map a value to the search coordinate in [0, 1].
    pub fn to_unit(&self, v: f64) -> f64 {
        if self.log {
            (v.ln() - self.lo.ln()) / (self.hi.ln() - self.lo.ln())
        } else {
            (v - self.lo) / (self.hi - self.lo)
        }
    }

    /// Map a search coordinate in [0, 1] (clamped) to a value.
    pub fn from_unit(&self, s: f64) -> f64 {
        let s = s.clamp(0.0, 1.0);
        if self.log {
            (self.lo.ln() + s * (self.hi.ln() - self.lo.ln())).exp()
        } else {
            self.lo + s * (self.hi - self.lo)
        }
    }
}
