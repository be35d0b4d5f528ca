//! Benchmark: diagnosing the nine-case Day 2024 knee study (intact, defect
//! and graft at 0°, 10° and 30°) with ten candidate effects, against the
//! issue's budget of 20 minutes on 2 cores.
//!
//! The measurements are synthetic (the blind test's truth generator: the
//! knee DEA at a 0.2 mm grid with the sensor's partial-sensel averaging
//! planted, a = 0.95, plus 3 % + 0.01 MPa sensel noise). The diagnosis
//! runs on the knee DEA forward model (`diagnosis::forward`), screens all
//! ten candidates by linearised sensitivities and calibrates the leaders.
//! Prints the wall time of the truth generation and of the diagnosis, the
//! winner and the ratio to the budget.
//!
//! Run: `cargo bench --bench diagnosis`

use arthro::dea::knee::KneeDeaOptions;
use arthro::diagnosis::blindtest::{Truth, synthesize};
use arthro::diagnosis::effects::LIBRARY;
use arthro::diagnosis::forward::KneeDeaForward;
use arthro::diagnosis::{DiagnosisOptions, diagnose};
use std::time::Instant;

const BUDGET_S: f64 = 20.0 * 60.0;

fn main() {
    let root = env!("CARGO_MANIFEST_DIR");
    let src = std::fs::read_to_string(format!("{root}/studies/day2024_knee.study")).unwrap();
    // the nine cases of the paper: no pin variant
    let src: String = src
        .lines()
        .filter(|l| !l.starts_with("variant pin"))
        .collect::<Vec<_>>()
        .join("\n");
    let src = src.replace("for V in [pin]", "for V in [graft]");
    let study = arthro::study::check_source(&src).unwrap_or_else(|d| panic!("{d:?}"));
    let cases: Vec<_> = arthro::study::expand(&study)
        .unwrap()
        .iter()
        .map(|c| {
            (
                c.name.clone(),
                arthro::runner::knee::knee_recipe(c).unwrap(),
            )
        })
        .collect();
    assert_eq!(cases.len(), 9);

    let t = Instant::now();
    let truth = Truth::Library {
        effect: "sensor_averaging".into(),
        params: vec![0.95],
    };
    let measured = synthesize(&cases, &truth, (0.03, 0.01e6, 1), 0.2).unwrap();
    let synth = t.elapsed().as_secs_f64();

    let t = Instant::now();
    let model = KneeDeaForward::new(cases, KneeDeaOptions::default(), 6).unwrap();
    let only: Vec<String> = LIBRARY
        .iter()
        .take(10)
        .map(|e| e.name.to_string())
        .collect();
    let opts = DiagnosisOptions {
        only: only.clone(),
        ..Default::default()
    };
    let d = diagnose(&model, &measured, &opts).unwrap();
    let wall = t.elapsed().as_secs_f64();
    println!("candidates ({}): {}", only.len(), only.join(", "));
    println!("truth generation: {synth:.1} s");
    println!(
        "diagnosis of 9 cases x {} candidates: {wall:.1} s wall ({:.4} of the 20-minute budget); winner {:?}",
        only.len(),
        wall / BUDGET_S,
        d.winner
    );
}
