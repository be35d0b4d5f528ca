//! Blind test of the diagnosis: synthetic measurements from truth models with
//! one hidden effect each, written to files without labels, diagnosed from
//! those files only, then revealed and scored.
//!
//! # Truth generator
//! For blind case `b`, a splitmix64 stream seeded with `seed` and `b` draws
//! the hidden effect: none (null, 10 %), out of the candidate library
//! (15 %: an antero-posterior gradient of the cartilage modulus, or a
//! waviness of the tibial surface, [`crate::dea::knee::KneeDeaAdjust`]), or
//! one of the library's effects (uniformly), with a magnitude drawn from
//! a detectable range ([`truth_ranges`], inside the candidate bounds). The
//! truth model is the knee DEA at a finer grid (0.2 mm vs 0.3 mm), sampled
//! at the exact flexion (the diagnosis interpolates flexion offsets on a
//! 0.5° grid), read with 12 × 12 sub-samples per sensel (the diagnosis
//! uses 6 × 6; a full-sensel average without misregistration uses the
//! exact area average of [`crate::measure::sensor::sense`]), plus seeded sensel noise (3 % relative and 0.01 MPa
//! absolute, before saturation and threshold). Only the measurement files
//! cross to the diagnosis; the labels are written after every diagnosis.
//!
//! # Not an entirely independent truth
//! Truth and diagnosis share the DEA and the sensor-reading code: the
//! differences are resolution, flexion interpolation and noise. The test
//! therefore measures identifiability and the search, not model-form error
//! (except for the out-of-library effects).
//!
//! # FE blind test
//! [`blindtest_fe`] takes the truth from other FE models than the forward
//! model ([`FeTruth`]: a nuisance-perturbed truth study and truth studies
//! planting library physics effects on it), plants the sensor and
//! out-of-library film effects on their fields ([`synthesize_fe`]), and
//! diagnoses with the model-form rule ([`DiagnosisOptions::model_form`]).

use super::effects::{Augment, LIBRARY, SensorAdjust, effect};
use super::forward::{
    ForwardModel, Observation, film_observation, film_readings_of, finish_readings,
};
use super::measured::{Measured, MeasuredCase, MeasuredMap, MeasuredPad, read_measured};
use super::{DiagnosisError, DiagnosisOptions, diagnose};
use crate::dea::knee::{KneeDeaAdjust, KneeDeaOptions, sample_geometry, solve_knee_dea};
use crate::geometry::rng::SplitMix64;
use crate::measure::film::Film;
use crate::measure::sensor::{PressureField, SensorSpec};
use crate::runner::knee::{KneeMeasureRecipe, KneeRecipe};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

/// Settings of a blind test.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BlindOptions {
    /// Number of blind cases (each a full measurement set of the study).
    pub cases: usize,
    /// Seed of the truth generator.
    pub seed: u64,
    /// Relative sensel noise (sd).
    pub noise_relative: f64,
    /// Absolute sensel noise (sd), Pa.
    pub noise_absolute: f64,
    /// Grid spacing of the truth model, mm.
    pub truth_spacing: f64,
    /// Diagnosis settings.
    pub diagnosis: DiagnosisOptions,
}

impl Default for BlindOptions {
    /// 30 cases, seed 1, 3 % + 0.01 MPa noise, 0.2 mm truth grid.
    fn default() -> Self {
        Self {
            cases: 30,
            seed: 1,
            noise_relative: 0.03,
            noise_absolute: 0.01e6,
            truth_spacing: 0.2,
            diagnosis: DiagnosisOptions::default(),
        }
    }
}

/// The hidden effect of a blind case.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Truth {
    /// No effect (noise only).
    Null,
    /// A library effect with its parameter values (display units).
    Library {
        /// Effect name.
        effect: String,
        /// Parameter values.
        params: Vec<f64>,
    },
    /// An effect outside the library.
    OutOfLibrary {
        /// `modulus_gradient_ap` or `surface_wave`.
        effect: String,
        /// Its magnitude.
        value: f64,
    },
}

impl Truth {
    /// Label for the confusion matrix.
    pub fn label(&self) -> String {
        match self {
            Truth::Null => "null".into(),
            Truth::Library { effect, .. } => effect.clone(),
            Truth::OutOfLibrary { effect, .. } => format!("out:{effect}"),
        }
    }
}

/// Drawn magnitude ranges `(lo, hi)` of |parameter − base| per library
/// effect and parameter (display units); the sign is drawn separately for
/// two-sided effects, scale factors are drawn as `base·f` or `base/f`.
pub fn truth_ranges(name: &str) -> &'static [(f64, f64)] {
    match name {
        "sensor_averaging" => &[(0.7, 1.0)],
        "sensor_threshold" => &[(0.25, 0.5)],
        "sensor_saturation" => &[(1.8, 2.6)],
        "sensor_shift" => &[(1.0, 2.5)],
        "sensor_rotation" => &[(4.0, 8.0)],
        "bone_modulus_scale" => &[(2.5, 4.0)],
        "cartilage_modulus_scale" => &[(1.6, 2.4)],
        "cartilage_thickness_scale" => &[(1.25, 1.45)],
        "plateau_curvature_scale" => &[(1.8, 2.6)],
        "load_misalignment" => &[(1.0, 2.5)],
        "flexion_offset" => &[(2.0, 4.0)],
        "fill_recess" => &[(0.4, 1.0)],
        _ => &[],
    }
}

fn uniform(r: &mut SplitMix64, (lo, hi): (f64, f64)) -> f64 {
    lo + (hi - lo) * r.next_f64()
}

/// Draw the hidden effect of blind case `b`.
pub fn draw_truth(seed: u64, b: usize) -> Truth {
    let mut r =
        SplitMix64::new(seed ^ (0xB11D_0000_u64 + b as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
    r.next_u64();
    let u = r.next_f64();
    if u < 0.10 {
        return Truth::Null;
    }
    if u < 0.25 {
        return if r.next_f64() < 0.5 {
            let s = if r.next_f64() < 0.5 { -1.0 } else { 1.0 };
            Truth::OutOfLibrary {
                effect: "modulus_gradient_ap".into(),
                value: s * uniform(&mut r, (0.5, 0.8)),
            }
        } else {
            Truth::OutOfLibrary {
                effect: "surface_wave".into(),
                value: uniform(&mut r, (0.06, 0.12)),
            }
        };
    }
    let e = &LIBRARY[(r.next_u64() % LIBRARY.len() as u64) as usize];
    let ranges = truth_ranges(e.name);
    let params = e
        .params
        .iter()
        .enumerate()
        .map(|(j, p)| {
            let range = ranges.get(j).or(ranges.first()).copied();
            let m = uniform(&mut r, range.unwrap_or((0.0, 0.0)));
            let neg = r.next_f64() < 0.5;
            match e.name {
                "sensor_averaging" | "sensor_saturation" | "fill_recess" => m,
                "sensor_threshold" | "sensor_shift" => m,
                _ if p.log => {
                    if neg {
                        1.0 / m
                    } else {
                        m
                    }
                }
                _ => {
                    if neg {
                        -m
                    } else {
                        m
                    }
                }
            }
        })
        .collect::<Vec<f64>>();
    let params = if e.name == "sensor_shift" {
        // magnitude params[0], direction drawn uniformly
        let d = params[0].abs();
        let ang = 2.0 * std::f64::consts::PI * r.next_f64();
        vec![d * ang.cos(), d * ang.sin()]
    } else {
        params
    };
    Truth::Library {
        effect: e.name.into(),
        params,
    }
}

/// The truth's augmentation.
fn truth_augment(t: &Truth) -> Augment {
    match t {
        Truth::Null => Augment::default(),
        Truth::Library { effect: e, params } => {
            effect(e).map_or(Augment::default(), |e| e.augment(params))
        }
        Truth::OutOfLibrary { effect: e, value } => Augment {
            model: KneeDeaAdjust {
                modulus_gradient_ap: if e == "modulus_gradient_ap" {
                    *value
                } else {
                    0.0
                },
                surface_wave: if e == "surface_wave" { *value } else { 0.0 },
                ..KneeDeaAdjust::default()
            },
            ..Augment::default()
        },
    }
}

/// Whether a truth's sensor reads the exact partial-sensel area average:
/// a full-sensel average without misregistration.
fn reads_exact_average(s: &SensorAdjust) -> bool {
    s.averaging >= 1.0 && s.shift == [0.0; 2] && s.rotation == 0.0
}

/// The exact partial-sensel area average of `field` on `spec`'s grid
/// ([`crate::measure::sensor::sense`]), before threshold, saturation and
/// noise.
fn exact_readings(
    spec: &SensorSpec,
    field: &PressureField,
    case: &str,
) -> Result<Vec<f64>, DiagnosisError> {
    let bare = SensorSpec {
        threshold: 0.0,
        saturation: None,
        noise: None,
        ..spec.clone()
    };
    Ok(crate::measure::sensor::sense(&bare, field)
        .map_err(|e| DiagnosisError::Model(format!("truth {case}: {e}")))?
        .values)
}

/// The truth's raw reading of every pad of `film` (nominal placement,
/// before noise, threshold and saturation): the exact partial-sensel area
/// average of `field` for a full-sensel average without misregistration,
/// else `subsamples²` points of the field `at` per sensel seen through
/// `sensor`.
fn truth_readings(
    film: &Film,
    field: &PressureField,
    at: &(dyn Fn(f64, f64) -> f64 + Sync),
    sensor: &SensorAdjust,
    subsamples: usize,
    case: &str,
) -> Result<Vec<f64>, DiagnosisError> {
    if !reads_exact_average(sensor) {
        return Ok(film_readings_of(at, film, sensor, &[], subsamples));
    }
    let mut raw = Vec::with_capacity(film.len());
    for pad in &film.pads {
        raw.extend(exact_readings(&pad.grid, field, case)?);
    }
    Ok(raw)
}

/// The noise generator of blind case `k` of a data set seeded `seed`.
fn case_rng(seed: u64, k: usize) -> SplitMix64 {
    SplitMix64::new(seed ^ (k as u64 + 1).wrapping_mul(0xA076_1D64_78BD_642F))
}

/// A synthetic case's measurement on the one grid `spec`: its scalars and
/// its map, unplaced (the study's nominal placement).
fn one_grid_case(ob: Observation, spec: &SensorSpec) -> MeasuredCase {
    MeasuredCase {
        scalars: ob.scalars,
        map: Some(MeasuredMap {
            rows: spec.rows,
            cols: spec.cols,
            pitch: spec.pitch,
            origin: None,
            rotation: None,
            values: ob.map,
        }),
        pads: Vec::new(),
        at: (1, 1),
    }
}

/// A synthetic case's measurement on `film`: its scalars and each pad's
/// map under the pad's name, unplaced (the study's nominal placement); a
/// film of one pad as one grid.
fn film_case(ob: Observation, film: &Film) -> MeasuredCase {
    if let [pad] = film.pads.as_slice() {
        return one_grid_case(ob, &pad.grid);
    }
    let pads = film
        .pads
        .iter()
        .zip(film.offsets())
        .map(|(pad, off)| {
            let g = &pad.grid;
            MeasuredPad {
                name: pad.name.clone(),
                map: MeasuredMap {
                    rows: g.rows,
                    cols: g.cols,
                    pitch: g.pitch,
                    origin: None,
                    rotation: None,
                    values: ob.map[off..off + g.rows * g.cols].to_vec(),
                },
                at: Default::default(),
            }
        })
        .collect();
    MeasuredCase {
        scalars: ob.scalars,
        map: None,
        pads,
        at: (1, 1),
    }
}

/// Synthetic measurements of `cases` under truth `t` (module docs).
pub fn synthesize(
    cases: &[(String, KneeRecipe)],
    t: &Truth,
    noise: (f64, f64, u64),
    spacing: f64,
) -> Result<Measured, DiagnosisError> {
    let a = truth_augment(t);
    let opts = KneeDeaOptions {
        spacing,
        ..KneeDeaOptions::default()
    };
    let mut out = Measured {
        file: String::new(),
        cases: BTreeMap::new(),
    };
    for (k, (name, recipe)) in cases.iter().enumerate() {
        let err =
            |e: crate::dea::knee::KneeDeaError| DiagnosisError::Model(format!("truth {name}: {e}"));
        let geo = sample_geometry(recipe, recipe.flexion_deg + a.flexion_offset_deg, &opts)
            .map_err(err)?;
        let sol = solve_knee_dea(&geo, recipe, &a.model, &opts).map_err(err)?;
        let film = KneeMeasureRecipe::of(recipe).film();
        let at = |x, y| sol.pressure_at(x, y);
        let mut raw = truth_readings(&film, &sol.field, &at, &a.sensor, 12, name)?;
        let mut rng = case_rng(noise.2, k);
        for v in raw.iter_mut() {
            let (n1, n2) = (rng.next_normal(), rng.next_normal());
            *v += *v * noise.0 * n1 + noise.1 * n2;
        }
        finish_readings(&mut raw, &a.sensor);
        let ob = film_observation(raw, &film, geo.midline * 1e-3);
        out.cases.insert(name.clone(), film_case(ob, &film));
    }
    Ok(out)
}

/// One blind case's outcome.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BlindOutcome {
    /// Measurement file.
    pub file: String,
    /// The hidden truth (revealed).
    pub truth: Truth,
    /// The diagnosis verdict (`None`: unexplained).
    pub verdict: Option<String>,
    /// Held-out gap before and after the verdict's effect.
    pub held_out_gap: (f64, f64),
    /// Wall time of the diagnosis, s.
    pub seconds: f64,
    /// The verdict's fitted parameters (display units).
    #[serde(default)]
    pub params: Option<Vec<f64>>,
    /// For a correct attribution: whether the fitted parameters are within
    /// 10 % (or 0.5 mm / 0.5°) of the planted ones ([`params_within`]).
    #[serde(default)]
    pub params_within: Option<bool>,
}

/// The scored blind test.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BlindReport {
    /// Every case.
    pub outcomes: Vec<BlindOutcome>,
    /// Top-1 accuracy over in-library cases.
    pub top1: f64,
    /// In-library cases.
    pub in_library: usize,
    /// False-attribution rate over null and out-of-library cases.
    pub false_attribution: f64,
    /// Null + out-of-library cases.
    pub negatives: usize,
    /// Mean held-out gap shrink `1 − J_after/J_before` of correct attributions.
    pub mean_shrink: f64,
    /// Confusion counts: (truth label, verdict label) → count.
    pub confusion: BTreeMap<String, BTreeMap<String, usize>>,
    /// Distinct in-library effects drawn.
    pub effects_drawn: usize,
    /// Correct attributions whose parameters are within tolerance.
    #[serde(default)]
    pub params_within: usize,
    /// Correct attributions.
    #[serde(default)]
    pub hits: usize,
}

/// Run the blind test: write measurement files into `dir`, diagnose each
/// from its file with `model` (the base model), then reveal and score.
/// `progress` is told about each case.
pub fn blindtest(
    cases: &[(String, KneeRecipe)],
    model: &dyn ForwardModel,
    dir: &Path,
    opts: &BlindOptions,
    progress: &dyn Fn(&str),
) -> Result<BlindReport, DiagnosisError> {
    std::fs::create_dir_all(dir)
        .map_err(|e| DiagnosisError::Input(format!("cannot create {}: {e}", dir.display())))?;
    // 1. truth → files (labels stay in memory)
    let mut truths = Vec::new();
    let mut files = Vec::new();
    for b in 0..opts.cases {
        let t = draw_truth(opts.seed, b);
        let m = synthesize(
            cases,
            &t,
            (
                opts.noise_relative,
                opts.noise_absolute,
                opts.seed.wrapping_add(b as u64),
            ),
            opts.truth_spacing,
        )?;
        let f = dir.join(format!("blind_{b:03}.json"));
        std::fs::write(&f, m.to_json())
            .map_err(|e| DiagnosisError::Input(format!("cannot write {}: {e}", f.display())))?;
        truths.push(t);
        files.push(f);
    }
    // 2. diagnose from the files only
    let verdicts = diagnose_files(&files, progress, |m| diagnose(model, m, &opts.diagnosis))?;
    score(dir, truths, files, verdicts)
}

type Verdict = (Option<String>, (f64, f64), f64, Option<Vec<f64>>);

/// Diagnose each blind case from its measurement file only, with
/// `diagnose`: the verdict, the held-out gap before and after it, the
/// time and the fitted parameters.
fn diagnose_files(
    files: &[std::path::PathBuf],
    progress: &dyn Fn(&str),
    diagnose: impl Fn(&Measured) -> Result<super::Diagnosis, DiagnosisError>,
) -> Result<Vec<Verdict>, DiagnosisError> {
    let mut verdicts = Vec::new();
    for f in files {
        let m = read_measured(f)?;
        let d = diagnose(&m)?;
        let after = d.winner.as_ref().map_or(d.base_objective.1, |_| {
            d.base_objective.1 * (1.0 - d.candidates[0].held_out_share).max(0.0).sqrt()
        });
        progress(&format!(
            "{}: {} ({:.1} s)",
            f.display(),
            d.winner.as_deref().unwrap_or("unexplained"),
            d.seconds
        ));
        let params = d.winner.as_ref().map(|_| d.candidates[0].params.clone());
        verdicts.push((
            d.winner.clone(),
            (d.base_objective.1, after),
            d.seconds,
            params,
        ));
    }
    Ok(verdicts)
}

/// Reveal the truth (written to `dir/truth.json` only now) and score the
/// verdicts.
fn score(
    dir: &Path,
    truths: Vec<Truth>,
    files: Vec<std::path::PathBuf>,
    verdicts: Vec<Verdict>,
) -> Result<BlindReport, DiagnosisError> {
    let truth_file = dir.join("truth.json");
    std::fs::write(
        &truth_file,
        serde_json::to_string_pretty(&truths).unwrap_or_default(),
    )
    .map_err(|e| DiagnosisError::Input(format!("cannot write {}: {e}", truth_file.display())))?;
    let mut outcomes = Vec::new();
    let mut confusion: BTreeMap<String, BTreeMap<String, usize>> = BTreeMap::new();
    let (mut hits, mut lib, mut neg, mut false_attr) = (0usize, 0usize, 0usize, 0usize);
    let mut shrinks = Vec::new();
    let mut within = 0usize;
    let mut drawn = std::collections::BTreeSet::new();
    for ((t, f), (v, gap, secs, params)) in truths.into_iter().zip(files).zip(verdicts) {
        let mut params_ok = None;
        *confusion
            .entry(t.label())
            .or_default()
            .entry(v.clone().unwrap_or_else(|| "unexplained".into()))
            .or_default() += 1;
        match &t {
            Truth::Library { effect, .. } => {
                lib += 1;
                drawn.insert(effect.clone());
                if v.as_deref() == Some(effect) {
                    hits += 1;
                    if let (Truth::Library { params: want, .. }, Some(got)) = (&t, &params) {
                        let ok = params_within(effect, want, got);
                        within += usize::from(ok);
                        params_ok = Some(ok);
                    }
                    shrinks.push(if gap.0 > 0.0 {
                        1.0 - gap.1 / gap.0
                    } else {
                        0.0
                    });
                }
            }
            _ => {
                neg += 1;
                if v.is_some() {
                    false_attr += 1;
                }
            }
        }
        outcomes.push(BlindOutcome {
            file: f.display().to_string(),
            truth: t,
            verdict: v,
            held_out_gap: gap,
            seconds: secs,
            params,
            params_within: params_ok,
        });
    }
    let ratio = |a: usize, b: usize| if b > 0 { a as f64 / b as f64 } else { 0.0 };
    Ok(BlindReport {
        outcomes,
        top1: ratio(hits, lib),
        in_library: lib,
        false_attribution: ratio(false_attr, neg),
        negatives: neg,
        mean_shrink: if shrinks.is_empty() {
            0.0
        } else {
            shrinks.iter().sum::<f64>() / shrinks.len() as f64
        },
        confusion,
        effects_drawn: drawn.len(),
        params_within: within,
        hits,
    })
}

impl BlindReport {
    /// The report as text.
    pub fn to_text(&self) -> String {
        let mut s = String::new();
        for o in &self.outcomes {
            let truth = match &o.truth {
                Truth::Null => "null".to_string(),
                Truth::Library { effect, params } => format!("{effect} {params:.3?}"),
                Truth::OutOfLibrary { effect, value } => {
                    format!("out-of-library {effect} {value:.3}")
                }
            };
            let fitted = o
                .params
                .as_ref()
                .map_or(String::new(), |p| format!(" {p:.3?}"));
            let _ = writeln!(
                s,
                "{}: truth {truth}; verdict {}{fitted}{}; held-out gap {:.4} -> {:.4}; {:.1} s",
                o.file,
                o.verdict.as_deref().unwrap_or("unexplained"),
                match o.params_within {
                    Some(true) => " (parameters within tolerance)",
                    Some(false) => " (parameters off)",
                    None => "",
                },
                o.held_out_gap.0,
                o.held_out_gap.1,
                o.seconds
            );
        }
        let _ = writeln!(s, "\nconfusion (truth -> verdict: count)");
        for (t, row) in &self.confusion {
            let cells: Vec<String> = row.iter().map(|(v, n)| format!("{v}: {n}")).collect();
            let _ = writeln!(s, "  {t:<28} {}", cells.join(", "));
        }
        let _ = writeln!(
            s,
            "\n{} blind cases, {} in-library over {} distinct effects, {} null/out-of-library",
            self.outcomes.len(),
            self.in_library,
            self.effects_drawn,
            self.negatives
        );
        let _ = writeln!(s, "top-1 accuracy (in-library): {:.1}%", 100.0 * self.top1);
        let _ = writeln!(
            s,
            "false attributions (null + out-of-library): {:.1}%",
            100.0 * self.false_attribution
        );
        let _ = writeln!(
            s,
            "mean held-out gap shrink of correct attributions: {:.1}%",
            100.0 * self.mean_shrink
        );
        let _ = writeln!(
            s,
            "fitted parameters within 10% (or 0.5 mm / 0.5 deg): {} of {} correct attributions",
            self.params_within, self.hits
        );
        s
    }
}

/// The FE truth of a blind test: the solved fields of a truth study (the
/// forward model's cases, solved by another FE model: other mesh, other
/// cartilage law and bone modulus, unknown to the diagnosis), and of truth
/// studies that plant a library effect on top of it.
pub struct FeTruth {
    /// Case names (the forward model's, in its order).
    pub names: Vec<String>,
    /// The nominal truth's field of each case.
    pub nominal: Vec<PressureField>,
    /// Planted physics effects: library name, parameter values (display
    /// units) and the field of each case.
    pub planted: Vec<(String, Vec<f64>, Vec<PressureField>)>,
}

/// Settings of an FE blind test.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FeBlindOptions {
    /// Number of blind cases (each a full measurement set of the cases).
    pub cases: usize,
    /// Seed of the truth generator.
    pub seed: u64,
    /// Relative sensel noise (sd).
    pub noise_relative: f64,
    /// Absolute sensel noise (sd), Pa.
    pub noise_absolute: f64,
    /// Sub-samples per sensel side of the truth's sensor (the diagnosis
    /// uses 6).
    pub subsamples: usize,
    /// Diagnosis settings.
    pub diagnosis: DiagnosisOptions,
}

impl Default for FeBlindOptions {
    /// 48 cases, seed 1, 3 % + 0.01 MPa noise, 12 × 12 sub-samples, the
    /// model-form diagnosis ([`DiagnosisOptions::model_form`]).
    fn default() -> Self {
        Self {
            cases: 48,
            seed: 1,
            noise_relative: 0.03,
            noise_absolute: 0.01e6,
            subsamples: 12,
            diagnosis: DiagnosisOptions::model_form(),
        }
    }
}

/// The sensor effects of the library an FE blind test plants on the truth
/// fields (no re-solve).
pub const SENSOR_EFFECTS: &[&str] = &[
    "sensor_averaging",
    "sensor_threshold",
    "sensor_saturation",
    "sensor_shift",
    "sensor_rotation",
];

/// Out-of-library sensor effects of the FE blind test: film creep (every
/// reading × g), a non-linear calibration curve (`p·(p/2 MPa)^(γ−1)`), and
/// dead sensel rows (two adjacent rows through the contact read 0).
pub const OUT_OF_LIBRARY_FE: &[&str] = &["creep", "calibration_curve", "dead_rows"];

/// Blind case `b`'s truth: the kinds cycle through the sensor effects,
/// the `planted` physics effects, null and the out-of-library effects (so
/// every kind is drawn about equally often); magnitudes are seeded draws.
pub fn draw_fe_truth(seed: u64, b: usize, planted: &[(String, Vec<f64>)]) -> Truth {
    let kinds = SENSOR_EFFECTS.len() + planted.len() + 1 + OUT_OF_LIBRARY_FE.len();
    let k = b % kinds;
    let mut r =
        SplitMix64::new(seed ^ (0xFE_B1D0_u64 + b as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
    r.next_u64();
    if k < SENSOR_EFFECTS.len() {
        let name = SENSOR_EFFECTS[k];
        let range = truth_ranges(name)[0];
        let m = uniform(&mut r, range);
        let params = match name {
            "sensor_shift" => {
                let ang = 2.0 * std::f64::consts::PI * r.next_f64();
                vec![m * ang.cos(), m * ang.sin()]
            }
            "sensor_rotation" => vec![if r.next_f64() < 0.5 { -m } else { m }],
            _ => vec![m],
        };
        return Truth::Library {
            effect: name.into(),
            params,
        };
    }
    let k = k - SENSOR_EFFECTS.len();
    if k < planted.len() {
        return Truth::Library {
            effect: planted[k].0.clone(),
            params: planted[k].1.clone(),
        };
    }
    let k = k - planted.len();
    if k == 0 {
        return Truth::Null;
    }
    let effect = OUT_OF_LIBRARY_FE[k - 1];
    let value = match effect {
        "creep" => uniform(&mut r, (1.08, 1.2)),
        "calibration_curve" => {
            if r.next_f64() < 0.5 {
                uniform(&mut r, (0.75, 0.87))
            } else {
                uniform(&mut r, (1.15, 1.3))
            }
        }
        _ => r.next_u64() as f64 % 1000.0,
    };
    Truth::OutOfLibrary {
        effect: effect.into(),
        value,
    }
}

/// The measurement of a blind case from truth `fields` (one per case of
/// `model`) on every pad of the model's film at its nominal placement:
/// the truth's sensor reading (`subsamples²` points per sensel;
/// the exact partial-sensel area average of [`crate::measure::sensor::sense`]
/// for a full-sensel average without misregistration), seeded noise, the
/// out-of-library distortion, saturation and threshold.
pub fn synthesize_fe(
    model: &dyn ForwardModel,
    fields: &[PressureField],
    t: &Truth,
    opts: &FeBlindOptions,
    noise_seed: u64,
) -> Result<Measured, DiagnosisError> {
    use super::forward::FieldSampler;
    let mut sensor = match t {
        Truth::Library { effect: e, params } if SENSOR_EFFECTS.contains(&e.as_str()) => {
            effect(e)
                .map_or(Augment::default(), |e| e.augment(params))
                .sensor
        }
        _ => Augment::default().sensor,
    };
    // the truth's base sensor reads points, as the diagnosis's base model
    if !matches!(t, Truth::Library { effect, .. } if effect == "sensor_averaging") {
        sensor.averaging = 0.0;
    }
    // the truth's film: the study's pads at their nominal placement
    let film = model.film();
    let mut out = Measured {
        file: String::new(),
        cases: BTreeMap::new(),
    };
    for (i, (name, field)) in model.case_names().iter().zip(fields).enumerate() {
        let f = FieldSampler::new(field.clone());
        let at = |x, y| f.pressure_at(x, y);
        let mut raw = truth_readings(film, field, &at, &sensor, opts.subsamples, name)?;
        let mut rng = case_rng(noise_seed, i);
        for v in raw.iter_mut() {
            let (n1, n2) = (rng.next_normal(), rng.next_normal());
            if *v > 0.0 {
                *v += *v * opts.noise_relative * n1 + opts.noise_absolute * n2;
            }
        }
        if let Truth::OutOfLibrary { effect, value } = t {
            match effect.as_str() {
                "creep" => raw.iter_mut().for_each(|v| *v *= value),
                "calibration_curve" => raw.iter_mut().for_each(|v| {
                    if *v > 0.0 {
                        *v *= (*v / 2e6).powf(value - 1.0);
                    }
                }),
                // two adjacent loaded rows of every pad read nothing
                "dead_rows" => {
                    for (pad, off) in film.pads.iter().zip(film.offsets()) {
                        let spec = &pad.grid;
                        let raw = &mut raw[off..off + spec.rows * spec.cols];
                        let rows: Vec<usize> = (0..spec.rows)
                            .filter(|&r| (0..spec.cols).any(|c| raw[r * spec.cols + c] > 0.2e6))
                            .collect();
                        if !rows.is_empty() {
                            let r0 = rows[(*value as usize) % rows.len()];
                            for r in [r0, (r0 + 1).min(spec.rows - 1)] {
                                for c in 0..spec.cols {
                                    raw[r * spec.cols + c] = 0.0;
                                }
                            }
                        }
                    }
                }
                _ => {}
            }
        }
        finish_readings(&mut raw, &sensor);
        let ob = film_observation(raw, film, model.landmarks(i).0);
        out.cases.insert(name.clone(), film_case(ob, film));
    }
    Ok(out)
}

/// Whether fitted parameters `got` match the planted `want` of `effect`:
/// within 10 %, or 0.5 mm / 0.5° for shifts, rotations and recesses.
pub fn params_within(effect: &str, want: &[f64], got: &[f64]) -> bool {
    match effect {
        "sensor_shift" => {
            let d = ((want[0] - got[0]).powi(2) + (want[1] - got[1]).powi(2)).sqrt();
            d <= 0.5
        }
        "sensor_rotation" | "fill_recess" | "load_misalignment" | "flexion_offset" => {
            (want[0] - got[0]).abs() <= 0.5
        }
        _ => want
            .iter()
            .zip(got)
            .all(|(w, g)| (w - g).abs() <= 0.1 * w.abs()),
    }
}

/// Run the FE blind test: write each blind case's measurements (from
/// `truth`, never from `model`) into `dir`, diagnose each from its file
/// with `model`, then reveal and score. The nuisance nulls are computed
/// once for the model and shared by every diagnosis.
pub fn blindtest_fe(
    model: &dyn ForwardModel,
    truth: &FeTruth,
    dir: &Path,
    opts: &FeBlindOptions,
    progress: &dyn Fn(&str),
) -> Result<BlindReport, DiagnosisError> {
    if truth.names.as_slice() != model.case_names() {
        return Err(DiagnosisError::Input(
            "the truth's cases are not the forward model's".into(),
        ));
    }
    std::fs::create_dir_all(dir)
        .map_err(|e| DiagnosisError::Input(format!("cannot create {}: {e}", dir.display())))?;
    let planted: Vec<(String, Vec<f64>)> = truth
        .planted
        .iter()
        .map(|(n, p, _)| (n.clone(), p.clone()))
        .collect();
    let mut truths = Vec::new();
    let mut files = Vec::new();
    for b in 0..opts.cases {
        let t = draw_fe_truth(opts.seed, b, &planted);
        let fields = match &t {
            Truth::Library { effect, params } => truth
                .planted
                .iter()
                .find(|(n, p, _)| n == effect && p == params)
                .map_or(&truth.nominal, |x| &x.2),
            _ => &truth.nominal,
        };
        let m = synthesize_fe(model, fields, &t, opts, opts.seed.wrapping_add(b as u64))?;
        let f = dir.join(format!("blind_{b:03}.json"));
        std::fs::write(&f, m.to_json())
            .map_err(|e| DiagnosisError::Input(format!("cannot write {}: {e}", f.display())))?;
        truths.push(t);
        files.push(f);
    }
    let nulls = super::NullCache::new();
    let lib = super::effects::library();
    let verdicts = diagnose_files(&files, progress, |m| {
        super::diagnose_cached(model, m, &lib, &opts.diagnosis, &nulls)
    })?;
    score(dir, truths, files, verdicts)
}
