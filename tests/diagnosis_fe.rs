//! The diagnosis with a solved-field forward model and a model-form gap
//! (`src/diagnosis/forward.rs`, `src/diagnosis/discrepancy.rs`).
//!
//! References: linear interpolation reproduces a linear field exactly
//! (the field sampler); planted effects with known parameters (the
//! diagnosis). The "FE" fields here are knee DEA fields (a solved FE knee
//! takes minutes; the forward model only reads a solved tibial pressure
//! field, whichever solver made it), and the measurements come from a
//! *different* model than the forward one: a finer DEA grid (0.2 against
//! 0.3 mm) with a cartilage modulus 10 % higher and a 0.03 mm tibial
//! waviness, read by the truth's sensor (12 × 12 sub-samples), with 3 % +
//! 0.01 MPa noise. A planted film shift must be named and fitted within
//! 0.5 mm although the model-form residual never looks like noise; the
//! same data without the shift must come back unexplained. About 30 s.

use crate::common::knee::{knee_cases, small_knee_study};
use arthro::dea::knee::{KneeDeaAdjust, KneeDeaOptions, sample_geometry, solve_knee_dea};
use arthro::diagnosis::blindtest::{FeBlindOptions, Truth, synthesize_fe};
use arthro::diagnosis::effects::Augment;
use arthro::diagnosis::forward::{FeCase, FieldSampler, ForwardModel, KneeFeForward};
use arthro::diagnosis::{DiagnosisOptions, diagnose};
use arthro::measure::sensor::PressureField;
use arthro::runner::knee::KneeRecipe;

fn cases() -> Vec<(String, KneeRecipe)> {
    let mut c = knee_cases(&small_knee_study(
        "three cases of the synthetic knee",
        11.1,
        &[0, 10],
    ));
    c.truncate(3);
    c
}

/// Solved fields of `cases` by the knee DEA at `spacing` with `adjust`.
fn fields(cases: &[(String, KneeRecipe)], spacing: f64, adjust: &KneeDeaAdjust) -> Vec<FeCase> {
    let opts = KneeDeaOptions {
        spacing,
        ..KneeDeaOptions::default()
    };
    cases
        .iter()
        .map(|(n, r)| {
            let g = sample_geometry(r, r.flexion_deg, &opts).unwrap();
            let sol = solve_knee_dea(&g, r, adjust, &opts).unwrap();
            FeCase {
                name: n.clone(),
                recipe: r.clone(),
                field: sol.field,
                hole_centres: g
                    .holes
                    .iter()
                    .map(|(c, _)| [c[0] * 1e-3, c[1] * 1e-3])
                    .collect(),
            }
        })
        .collect()
}

#[test]
fn the_sampler_reproduces_a_linear_field() {
    let v = vec![[0.0, 0.0], [2.0, 0.0], [2.0, 1.0], [0.0, 1.0]];
    let p = |x: [f64; 2]| 3.0 + 2.0 * x[0] - 5.0 * x[1];
    let values = v.iter().map(|x| p(*x)).collect();
    let f = FieldSampler::new(PressureField::from_quads(v, values, &[[0, 1, 2, 3]]).unwrap());
    for (x, y) in [
        (0.3, 0.2),
        (1.7, 0.9),
        (1.0, 0.5),
        (0.01, 0.99),
        (1.99, 0.01),
    ] {
        assert!(
            (f.pressure_at(x, y) - p([x, y])).abs() < 1e-12,
            "at ({x}, {y})"
        );
    }
    assert_eq!(f.pressure_at(-0.1, 0.5), 0.0);
    assert_eq!(f.pressure_at(1.0, 1.2), 0.0);
}

#[test]
fn names_a_film_shift_through_a_model_form_gap_and_refuses_the_gap_alone() {
    let c = cases();
    let model = KneeFeForward::new(
        fields(&c, 0.3, &KneeDeaAdjust::default()),
        KneeDeaOptions::default(),
        6,
    )
    .unwrap();
    let nuisance = KneeDeaAdjust {
        cartilage_modulus_scale: 1.1,
        surface_wave: 0.03,
        ..KneeDeaAdjust::default()
    };
    let truth: Vec<PressureField> = fields(&c, 0.2, &nuisance)
        .into_iter()
        .map(|f| f.field)
        .collect();
    let bo = FeBlindOptions::default();
    let opts = DiagnosisOptions {
        only: [
            "sensor_shift",
            "sensor_rotation",
            "sensor_threshold",
            "cartilage_modulus_scale",
        ]
        .map(String::from)
        .to_vec(),
        ..DiagnosisOptions::model_form()
    };
    let planted = Truth::Library {
        effect: "sensor_shift".into(),
        params: vec![1.2, -0.6],
    };
    let m = synthesize_fe(&model, &truth, &planted, &bo, 3).unwrap();
    let d = diagnose(&model, &m, &opts).unwrap();
    assert_eq!(d.folds, 3);
    assert_eq!(d.winner.as_deref(), Some("sensor_shift"), "{}", d.to_text());
    let w = &d.candidates[0];
    let off = ((w.params[0] - 1.2).powi(2) + (w.params[1] + 0.6).powi(2)).sqrt();
    assert!(off < 0.5, "fitted {:?}", w.params);
    let (_, null) = d.null.as_ref().unwrap();
    assert!(d.held_out_improvement.unwrap() > null.threshold);
    let disc = d.discrepancy.as_ref().unwrap();
    assert!(disc.rms > 0.0 && disc.relative > 0.0);

    let m0 = synthesize_fe(&model, &truth, &Truth::Null, &bo, 3).unwrap();
    let d0 = diagnose(&model, &m0, &opts).unwrap();
    assert_eq!(d0.winner, None, "{}", d0.to_text());
    // the model-form residual is not noise: the old whiteness gate could
    // never have named anything here
    assert!(d0.discrepancy.unwrap().neighbour_correlation > 0.3);
}

/// A film of two pads (a Tekscan 4000, 26 × 22 sensels each): the FE
/// truth reads every pad at its nominal placement. Without noise or an
/// effect, each pad's map is the forward model's own reading of the same
/// field; dead rows fall on each pad; a diagnosis takes the two-pad data.
#[test]
fn the_fe_truth_reads_a_film_of_two_pads() {
    let study = small_knee_study("two pads", 11.1, &[0]) + "sensor { model = tekscan_4000 }\n";
    let c = knee_cases(&study);
    let solved = fields(&c, 0.3, &KneeDeaAdjust::default());
    let truth: Vec<PressureField> = solved.iter().map(|f| f.field.clone()).collect();
    let model = KneeFeForward::new(solved, KneeDeaOptions::default(), 6).unwrap();
    let film = model.film().clone();
    let pad_names: Vec<&str> = film.pads.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(pad_names.len(), 2);
    let quiet = FeBlindOptions {
        noise_relative: 0.0,
        noise_absolute: 0.0,
        ..FeBlindOptions::default()
    };
    let m = synthesize_fe(&model, &truth, &Truth::Null, &quiet, 3).unwrap();
    m.check_against_film(model.case_names(), Some(&film))
        .unwrap();
    let dead = Truth::OutOfLibrary {
        effect: "dead_rows".into(),
        value: 0.0,
    };
    let md = synthesize_fe(&model, &truth, &dead, &quiet, 3).unwrap();
    for (i, name) in model.case_names().iter().enumerate() {
        let case = &m.cases[name];
        assert!(case.map.is_none());
        let names: Vec<&str> = case.pads.iter().map(|p| p.name.as_str()).collect();
        assert_eq!(names, pad_names);
        let read = case.film_values(&film).unwrap();
        let base = model.predict(i, &Augment::default()).unwrap().map;
        assert_eq!(read.len(), 2 * 26 * 22);
        let off = read
            .iter()
            .zip(&base)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(off < 1e-6, "{name}: the truth's film differs by {off} Pa");
        for p in &case.pads {
            let loaded = |c: &arthro::diagnosis::measured::MeasuredCase| {
                let q = c.pads.iter().find(|q| q.name == p.name).unwrap();
                q.map.values.iter().filter(|v| **v > 0.0).count()
            };
            assert!(loaded(case) > 0, "{name}: pad {} reads nothing", p.name);
            assert!(
                loaded(&md.cases[name]) < loaded(case),
                "{name}: no dead rows on pad {}",
                p.name
            );
        }
    }
    let noisy = synthesize_fe(&model, &truth, &Truth::Null, &FeBlindOptions::default(), 3).unwrap();
    let opts = DiagnosisOptions {
        only: vec!["sensor_shift".into()],
        ..DiagnosisOptions::default()
    };
    let d = diagnose(&model, &noisy, &opts).unwrap();
    assert_eq!(d.cases.len(), 2);
    assert!(d.cases.iter().all(|c| c.residual_map.len() == film.len()));
}
