//! The diagnosis on planted cases: it must find the planted effect, say
//! "unexplained" for noise only, and the blind test must score on a small
//! set of blind cases.

use crate::common::knee::{knee_cases, small_knee_study};
use arthro::dea::knee::KneeDeaOptions;
use arthro::diagnosis::blindtest::{BlindOptions, Truth, blindtest, synthesize};
use arthro::diagnosis::forward::KneeDeaForward;
use arthro::diagnosis::measured::read_measured;
use arthro::diagnosis::{DiagnosisOptions, diagnose};
use arthro::runner::knee::KneeRecipe;

fn cases() -> Vec<(String, KneeRecipe)> {
    knee_cases(&small_knee_study(
        "two variants of the synthetic knee",
        10.0,
        &[0, 10, 30],
    ))
}

fn model(c: &[(String, KneeRecipe)]) -> KneeDeaForward {
    KneeDeaForward::new(c.to_vec(), KneeDeaOptions::default(), 6).unwrap()
}

#[test]
fn finds_a_planted_cartilage_modulus_and_rejects_noise() {
    let c = cases();
    assert_eq!(c.len(), 6);
    let m = model(&c);
    let dir = tempfile::tempdir().unwrap();
    let planted = Truth::Library {
        effect: "cartilage_modulus_scale".into(),
        params: vec![2.0],
    };
    let data = synthesize(&c, &planted, (0.03, 0.01e6, 7), 0.25).unwrap();
    let f = dir.path().join("planted.json");
    std::fs::write(&f, data.to_json()).unwrap();
    let d = diagnose(
        &m,
        &read_measured(&f).unwrap(),
        &DiagnosisOptions::default(),
    )
    .unwrap();
    eprintln!("{}", d.to_text());
    assert_eq!(d.winner.as_deref(), Some("cartilage_modulus_scale"));
    let w = &d.candidates[0];
    assert!((w.params[0] - 2.0).abs() < 0.2, "fitted {}", w.params[0]);
    assert!(w.held_out_share > 0.7, "explained {}", w.held_out_share);
    assert_eq!(d.held_out_cases, vec!["intact/flex10", "graft/flex10"]);
    // noise only: unexplained
    let null = synthesize(&c, &Truth::Null, (0.03, 0.01e6, 8), 0.25).unwrap();
    let f = dir.path().join("null.json");
    std::fs::write(&f, null.to_json()).unwrap();
    let d = diagnose(
        &m,
        &read_measured(&f).unwrap(),
        &DiagnosisOptions::default(),
    )
    .unwrap();
    assert_eq!(d.winner, None, "{}", d.to_text());
}

#[test]
fn where_localises_the_sensor_area_gap_to_the_edge_ring() {
    let c = cases();
    let m = model(&c);
    let planted = Truth::Library {
        effect: "sensor_averaging".into(),
        params: vec![1.0],
    };
    let data = synthesize(&c, &planted, (0.0, 0.0, 1), 0.25).unwrap();
    let opts = DiagnosisOptions {
        only: vec![
            "sensor_averaging".into(),
            "cartilage_modulus_scale".into(),
            "sensor_threshold".into(),
        ],
        ..DiagnosisOptions::default()
    };
    let d = diagnose(&m, &data, &opts).unwrap();
    assert_eq!(
        d.winner.as_deref(),
        Some("sensor_averaging"),
        "{}",
        d.to_text()
    );
    for case in &d.cases {
        let ring = case
            .regions
            .iter()
            .find(|r| r.region == "edge_ring")
            .unwrap();
        assert!(
            ring.area_share > 0.9,
            "{}: edge ring share {}",
            case.case,
            ring.area_share
        );
        let area = case
            .metrics
            .iter()
            .find(|x| x.0 == "sensor_contact_area")
            .unwrap();
        assert!(area.1 > area.2, "sensor area above the model's");
        let after = area.3.unwrap();
        assert!(
            (after - area.1).abs() / area.1 < 0.05,
            "{}: {after} vs {}",
            case.case,
            area.1
        );
    }
}

#[test]
fn small_blind_test_scores_and_reveals_only_afterwards() {
    let c = cases();
    let m = model(&c);
    let dir = tempfile::tempdir().unwrap();
    let opts = BlindOptions {
        cases: 4,
        seed: 3,
        truth_spacing: 0.25,
        ..BlindOptions::default()
    };
    let r = blindtest(&c, &m, dir.path(), &opts, &|_| {}).unwrap();
    eprintln!("{}", r.to_text());
    assert_eq!(r.outcomes.len(), 4);
    assert!(dir.path().join("truth.json").exists());
    // the measurement files carry no labels
    let text = std::fs::read_to_string(dir.path().join("blind_000.json")).unwrap();
    assert!(!text.contains("effect") && !text.contains("truth"));
    assert!(r.in_library > 0);
    assert!(r.top1 >= 0.75, "top-1 {}", r.top1);
    assert!(r.false_attribution <= 0.5);
}

/// The DEA truth reads a film of two pads (a Tekscan 4000) pad by pad at
/// the nominal placement: the data hold one map per pad, check against
/// the forward model's film, and without noise follow the model's own
/// reading (the truth's DEA grid is finer, so not to the bit).
#[test]
fn synthesizes_a_film_of_two_pads() {
    use arthro::diagnosis::forward::ForwardModel;
    let c = knee_cases(
        &(small_knee_study("two pads", 10.0, &[0]) + "sensor { model = tekscan_4000 }\n"),
    );
    let m = model(&c);
    let film = m.film().clone();
    assert_eq!(film.pads.len(), 2);
    let data = synthesize(&c, &Truth::Null, (0.0, 0.0, 7), 0.25).unwrap();
    data.check_against_film(m.case_names(), Some(&film))
        .unwrap();
    for (i, name) in m.case_names().iter().enumerate() {
        let case = &data.cases[name];
        assert!(case.map.is_none());
        let read = case.film_values(&film).unwrap();
        let base = m.predict(i, &Default::default()).unwrap().map;
        for (pad, off) in film.pads.iter().zip(film.offsets()) {
            let n = pad.grid.rows * pad.grid.cols;
            let ccc = arthro::measure::sensor::ccc(&read[off..off + n], &base[off..off + n]);
            assert!(ccc > 0.9, "{name}, pad {}: CCC {ccc}", pad.name);
        }
    }
}
