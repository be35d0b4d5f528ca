//! The candidate-effect library: each effect is a declared augmentation of
//! the base forward model with bounded parameters.

use super::DiagnosisError;
pub use super::forward::{Augment, SensorAdjust};
use super::forward::{ForwardModel, KneeDeaForward, Observation};
use crate::dea::knee::KneeDeaOptions;
use crate::study::{CandidateEffect, Study};
use serde::{Deserialize, Serialize};
use std::borrow::Cow;

/// One bounded parameter of an effect (in its display unit).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Param {
    /// Name, e.g. `dx`.
    pub name: Cow<'static, str>,
    /// Display unit (`mm`, `deg`, `MPa`, or empty for factors).
    pub unit: Cow<'static, str>,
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
        name: Cow::Borrowed(name),
        unit: Cow::Borrowed(unit),
        lo,
        hi,
        base,
        log: false,
    }
}

const fn scale(name: &'static str, lo: f64, hi: f64) -> Param {
    Param {
        name: Cow::Borrowed(name),
        unit: Cow::Borrowed(""),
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
        params: SHIFT,
        apply: |v, a| a.sensor.shift = [v[0] * 1e-3, v[1] * 1e-3],
        needs_fill: false,
    },
    Effect {
        name: "sensor_rotation",
        doc: "film misregistration: rotation of the sensor grid about its centre",
        params: ROTATION,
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

/// The registration of each pad of a film of several pads (a Tekscan
/// 4000's medial and lateral pads lie independently): translation and
/// rotation of pad 1 and pad 2 (the film's first and second pads, in the
/// study's order) about their own centres, on top of the nominal (or
/// measured) placement. Candidates only for films of two or more pads
/// ([`pad_effects`]); on one pad they would be `sensor_shift` and
/// `sensor_rotation` again.
pub const PAD_LIBRARY: &[Effect] = &[
    pad_shift::<0>(
        "sensor_pad1_shift",
        "misregistration of the film's first pad: its translation",
    ),
    pad_rotation::<0>(
        "sensor_pad1_rotation",
        "misregistration of the film's first pad: its rotation about its centre",
    ),
    pad_shift::<1>(
        "sensor_pad2_shift",
        "misregistration of the film's second pad: its translation",
    ),
    pad_rotation::<1>(
        "sensor_pad2_rotation",
        "misregistration of the film's second pad: its rotation about its centre",
    ),
];

/// The parameters of a film's or a pad's translation.
const SHIFT: &[Param] = &[p("dx", "mm", -3.0, 3.0, 0.0), p("dy", "mm", -3.0, 3.0, 0.0)];

/// The parameter of a film's or a pad's rotation.
const ROTATION: &[Param] = &[p("rotation", "deg", -10.0, 10.0, 0.0)];

/// The translation of pad `PAD` (parameters [`SHIFT`]).
const fn pad_shift<const PAD: usize>(name: &'static str, doc: &'static str) -> Effect {
    Effect {
        name,
        doc,
        params: SHIFT,
        apply: |v, a| a.sensor.pads[PAD].shift = [v[0] * 1e-3, v[1] * 1e-3],
        needs_fill: false,
    }
}

/// The rotation of pad `PAD` about its centre (parameter [`ROTATION`]).
const fn pad_rotation<const PAD: usize>(name: &'static str, doc: &'static str) -> Effect {
    Effect {
        name,
        doc,
        params: ROTATION,
        apply: |v, a| a.sensor.pads[PAD].rotation = v[0].to_radians(),
        needs_fill: false,
    }
}

/// The per-pad registration candidates of a film of `pads` pads (none
/// for one pad).
pub fn pad_effects(pads: usize) -> Vec<Candidate<'static>> {
    if pads < 2 {
        return Vec::new();
    }
    PAD_LIBRARY
        .iter()
        .take(2 * pads.min(2))
        .map(Candidate::Library)
        .collect()
}

/// The effect of a name (the library's or a pad registration's).
pub fn effect(name: &str) -> Option<&'static Effect> {
    LIBRARY.iter().chain(PAD_LIBRARY).find(|e| e.name == name)
}

impl Effect {
    /// The augmentation at parameter values `v` (display units).
    pub fn augment(&self, v: &[f64]) -> Augment {
        let mut a = Augment::default();
        (self.apply)(v, &mut a);
        a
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

/// What a candidate is at some parameter values: an augmentation of the
/// base forward model, or a forward model of its own (a declared
/// candidate's modified study).
pub enum Setting {
    /// The base model with this augmentation.
    Augment(Augment),
    /// Another model of the same cases (no augmentation).
    Model(Box<dyn ForwardModel + Send>),
}

impl Setting {
    /// Predicted observation of case `i` (`base`: the diagnosis's model).
    pub fn predict(
        &self,
        base: &dyn ForwardModel,
        i: usize,
    ) -> Result<Observation, DiagnosisError> {
        match self {
            Setting::Augment(a) => base.predict(i, a),
            Setting::Model(m) => m.predict(i, &Augment::default()),
        }
    }
}

/// A candidate effect of a diagnosis: one of the library's, or one the
/// study declares (`candidate NAME { fit ... }`).
pub enum Candidate<'a> {
    /// A library effect (an [`Augment`] of the base model).
    Library(&'static Effect),
    /// A study's candidate: the study re-modelled with its parameters set.
    Declared(Declared<'a>),
}

/// A study's declared candidate, ready to evaluate with the knee DEA.
pub struct Declared<'a> {
    effect: &'a CandidateEffect,
    study: &'a Study,
    params: Vec<Param>,
    /// SI × factor = display value.
    factors: Vec<f64>,
    opts: KneeDeaOptions,
    subsamples: usize,
}

impl<'a> Declared<'a> {
    /// Candidate `effect` of `study`, modelled by the knee DEA with `opts`
    /// and `subsamples` (the base model's settings). Parameters show in
    /// their dimension's display unit (MPa, mm, deg, N); both bounds
    /// positive: searched in log space.
    pub fn new(
        effect: &'a CandidateEffect,
        study: &'a Study,
        opts: KneeDeaOptions,
        subsamples: usize,
    ) -> Self {
        let mut params = Vec::new();
        let mut factors = Vec::new();
        for (f, &b) in effect.fits.iter().zip(&effect.base) {
            let (unit, factor) = f.dim.display_unit();
            params.push(Param {
                name: Cow::Owned(f.target.to_string()),
                unit: Cow::Borrowed(unit),
                lo: f.low * factor,
                hi: f.high * factor,
                base: b * factor,
                log: f.low > 0.0,
            });
            factors.push(factor);
        }
        Self {
            effect,
            study,
            params,
            factors,
            opts,
            subsamples,
        }
    }
}

impl Candidate<'_> {
    /// Its name.
    pub fn name(&self) -> &str {
        match self {
            Candidate::Library(e) => e.name,
            Candidate::Declared(d) => &d.effect.name,
        }
    }

    /// Its parameters (display units).
    pub fn params(&self) -> &[Param] {
        match self {
            Candidate::Library(e) => e.params,
            Candidate::Declared(d) => &d.params,
        }
    }

    /// Only meaningful when some case has a graft or pin.
    pub fn needs_fill(&self) -> bool {
        matches!(self, Candidate::Library(e) if e.needs_fill)
    }

    /// Declared by the study (not the library).
    pub fn is_declared(&self) -> bool {
        matches!(self, Candidate::Declared(_))
    }

    /// The model at parameter values `v` (display units). A declared
    /// candidate's model must have the base model's cases (`names`).
    pub fn setting(&self, v: &[f64], names: &[String]) -> Result<Setting, DiagnosisError> {
        match self {
            Candidate::Library(e) => Ok(Setting::Augment(e.augment(v))),
            Candidate::Declared(d) => {
                let x: Vec<f64> = v.iter().zip(&d.factors).map(|(v, f)| v / f).collect();
                let s = d.study.with_values(&d.effect.fits, &x);
                let cases = super::knee_cases_of_study(&s)?;
                if cases.len() != names.len() || cases.iter().zip(names).any(|(c, n)| c.0 != *n) {
                    return Err(DiagnosisError::Input(format!(
                        "candidate `{}` changes the study's cases",
                        d.effect.name
                    )));
                }
                Ok(Setting::Model(Box::new(KneeDeaForward::lazy(
                    cases,
                    d.opts,
                    d.subsamples,
                )?)))
            }
        }
    }

    /// Base parameter values (no effect).
    pub fn base(&self) -> Vec<f64> {
        self.params().iter().map(|p| p.base).collect()
    }
}

/// The library's effects as candidates.
pub fn library() -> Vec<Candidate<'static>> {
    LIBRARY.iter().map(Candidate::Library).collect()
}
