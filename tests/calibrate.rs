//! The `calibrate` statement: a parameter fitted to measurements through
//! the cached runner.
//!
//! Reference: a synthetic film made by the same model at a known k
//! (150 MPa), so the fit must recover it; the bundled data file
//! `studies/data/day2024_knee_film_k150.json` must be exactly what the
//! model writes (`ARTHRO_BLESS=1` rewrites it).

use arthro::diagnosis::calibrate::{CalibrationResult, calibrate};
use arthro::diagnosis::measured::{
    Measured, MeasuredCase, MeasuredMap, MeasuredPad, read_measured,
};
use arthro::runner::{self, RunOptions, stages::StandardPipeline};
use arthro::study::{Study, check_source};
use std::path::{Path, PathBuf};

const STUDY: &str = "studies/day2024_knee_calibrate.study";
const DATA: &str = "studies/data/day2024_knee_film_k150.json";
const SCALARS: [&str; 4] = [
    "sensor_contact_area_medial",
    "sensor_contact_area_lateral",
    "sensor_force_medial",
    "sensor_force_lateral",
];

fn study(src: &str) -> Study {
    check_source(src).unwrap_or_else(|d| panic!("{d:?}"))
}

fn opts(cache: &Path) -> RunOptions {
    RunOptions {
        jobs: 2,
        only: None,
        quiet: true,
        cache_dir: cache.to_path_buf(),
    }
}

/// The study's film and sensor scalars as a measurement data set.
fn film_of(s: &Study, cache: &Path) -> Measured {
    let report = runner::run(s, &StandardPipeline, &opts(cache)).unwrap();
    let mut m = Measured {
        file: DATA.into(),
        ..Measured::default()
    };
    for r in &report.cases {
        let metrics = r.metrics();
        let p = runner::knee::knee_payload(r, &report.products).expect("a solved knee case");
        let mut case = MeasuredCase::default();
        for k in SCALARS {
            case.scalars.insert(k.into(), metrics[k]);
        }
        case.map = Some(MeasuredMap {
            rows: p.sensor_map.rows,
            cols: p.sensor_map.cols,
            pitch: p.sensor_map.pitch,
            origin: None,
            rotation: None,
            values: p.sensor_map.values.clone(),
        });
        m.cases.insert(r.case.name.clone(), case);
    }
    m
}

fn source() -> String {
    std::fs::read_to_string(STUDY).unwrap()
}

fn truth_source() -> String {
    let src = source();
    assert!(src.contains("bone_k    = 100.5 MPa"));
    src.replace("bone_k    = 100.5 MPa", "bone_k    = 150 MPa")
}

/// Run the study's first calibration against `measured` with the cache in `cache`.
fn fit(
    s: &Study,
    measured: &Measured,
    cache: &Path,
) -> Result<CalibrationResult, arthro::diagnosis::calibrate::CalibrationError> {
    calibrate(
        s,
        &s.calibrations[0],
        measured,
        &StandardPipeline,
        &opts(cache),
        &|_| {},
    )
}

/// The bundled data file is what the model at k = 150 MPa writes.
#[test]
fn bundled_film_is_the_model_at_k_150() {
    let dir = tempfile::tempdir().unwrap();
    let film = film_of(&study(&truth_source()), dir.path());
    let text = film.to_json();
    if std::env::var_os("ARTHRO_BLESS").is_some() {
        std::fs::write(DATA, format!("{text}\n")).unwrap();
    }
    let on_disk = read_measured(Path::new(DATA)).unwrap();
    let again = read_measured_text(&text);
    assert_eq!(on_disk.cases.len(), 3);
    for (name, c) in &again.cases {
        let d = &on_disk.cases[name];
        for (k, v) in &c.scalars {
            let w = d.scalars[k];
            assert!((v - w).abs() <= 1e-9 * v.abs(), "{name} {k}: {v} vs {w}");
        }
        let (a, b) = (c.map.as_ref().unwrap(), d.map.as_ref().unwrap());
        assert_eq!((a.rows, a.cols), (b.rows, b.cols));
        for (x, y) in a.values.iter().zip(&b.values) {
            assert!(
                (x - y).abs() <= 1e-9 * x.abs().max(1.0),
                "{name}: {x} vs {y}"
            );
        }
    }
}

fn read_measured_text(text: &str) -> Measured {
    let dir = tempfile::tempdir().unwrap();
    let f: PathBuf = dir.path().join("m.json");
    std::fs::write(&f, text).unwrap();
    read_measured(&f).unwrap()
}

/// Searching [30, 400] MPa (the study itself says 100.5 MPa) the fit
/// recovers k = 150 MPa; a rerun solves nothing and reproduces the
/// trajectory bit for bit.
#[test]
fn calibration_recovers_the_bone_modulus_and_reruns_from_cache() {
    let dir = tempfile::tempdir().unwrap();
    let cache = dir.path().join("cache");
    let measured = film_of(&study(&truth_source()), &dir.path().join("truth"));
    let s = study(&source());
    let cal = &s.calibrations[0];
    assert_eq!(cal.fits[0].target.to_string(), "specimen.knee.bone_k");
    assert_eq!((cal.fits[0].low, cal.fits[0].high), (30e6, 400e6));

    let t = std::time::Instant::now();
    let r = fit(&s, &measured, &cache).unwrap();
    let first = t.elapsed().as_secs_f64();
    let k = r.best[0];
    let se = r.standard_error.as_ref().map(|v| v[0]);
    eprintln!(
        "k = {:.4} MPa (se {:?}), J {:.4e} -> {:.4e}, {} evaluations, {:.1} s",
        k * 1e-6,
        se,
        r.start_objective,
        r.best_objective,
        r.trajectory.len(),
        first
    );
    assert!((k - 150e6).abs() < 0.005 * 150e6, "k = {k}");
    assert!(r.best_objective < 0.01 * r.start_objective);
    assert!(r.converged);
    assert!(r.trajectory.len() <= cal.max_evaluations + 2);
    assert!(r.trajectory.iter().all(|e| e.computed > 0));
    // the comparisons show the calibrated model next to the data
    let area = r
        .comparisons
        .iter()
        .find(|c| c.case == "intact/flex0" && c.quantity == "sensor_contact_area_medial")
        .unwrap();
    assert!((area.best - area.measured).abs() < 0.01 * area.measured);
    assert!((area.start - area.measured).abs() > 0.02 * area.measured);

    let again = fit(&s, &measured, &cache).unwrap();
    assert!(again.trajectory.iter().all(|e| e.computed == 0));
    let mut same = r.clone();
    for e in &mut same.trajectory {
        e.computed = 0;
    }
    assert_eq!(again, same);
}

/// `1 − CCC` of the maps also finds k; bad data get clear errors.
#[test]
fn ccc_objective_and_bad_data() {
    let dir = tempfile::tempdir().unwrap();
    let cache = dir.path().join("cache");
    let measured = film_of(&study(&truth_source()), &dir.path().join("truth"));
    let src = source().replace("objective = rms", "objective = one_minus_ccc");
    let s = study(&src);
    let r = fit(&s, &measured, &cache).unwrap();
    eprintln!("ccc: k = {:.3} MPa", r.best[0] * 1e-6);
    assert!(
        (r.best[0] - 150e6).abs() < 0.03 * 150e6,
        "k = {}",
        r.best[0]
    );
    assert!(r.standard_error.is_none());

    // a case the study does not have
    let mut wrong = measured.clone();
    let c = wrong.cases.remove("intact/flex10").unwrap();
    wrong.cases.insert("intact/flex15".into(), c);
    let e = fit(&s, &wrong, &cache).unwrap_err().to_string();
    assert!(e.contains("unknown case `intact/flex15`"), "{e}");
    assert!(e.contains("intact/flex10"), "{e}");
    // a metric the model does not produce
    let mut wrong = measured.clone();
    wrong
        .cases
        .get_mut("intact/flex0")
        .unwrap()
        .scalars
        .insert("stiffness".into(), 1.0);
    let e = fit(&s, &wrong, &cache).unwrap_err().to_string();
    assert!(e.contains("no metric `stiffness`"), "{e}");
}

/// The language refuses malformed calibrations, all at once.
#[test]
fn calibrate_statement_errors() {
    let src = source().replace(
        "calibrate bone_k {\n    fit specimen.knee.bone_k in [30 MPa, 400 MPa]\n    objective = rms\n",
        "calibrate bone_k {\n    fit specimen.knee.bone_kk in [30 MPa, 400 MPa]\n    fit material.cartilage.G in [3 MPa, 1 MPa]\n    fit mesh.element_size in [1, 2]\n    fit material.cartilage.K in [0 MPa, 20 MPa]\n    objective = rmse\n    cases = \"intact/[\"\n    measured = \"other.json\"\n",
    );
    let errs = check_source(&src).unwrap_err();
    let text: Vec<String> = errs.iter().map(|d| format!("{d:?}")).collect();
    let all = text.join("\n");
    assert!(all.contains("bone_kk"), "{all}");
    assert!(all.contains("bone_k"), "{all}");
    assert!(all.contains("bad bounds"), "{all}");
    assert!(all.contains("missing unit"), "{all}");
    assert!(all.contains("unknown objective"), "{all}");
    assert!(
        all.contains("fit bound 0 MPa of `material.cartilage.K` must be positive"),
        "{all}"
    );
    assert!(all.contains("bad case pattern"), "{all}");
    assert!(all.contains("field `measured` given twice"), "{all}");
    assert!(errs.len() >= 7, "{all}");
}

/// A study without a sensor (the compression block) still has its
/// measured case names checked, and a pressure map is refused: the study
/// has nothing to compare it with.
#[test]
fn measurements_of_a_study_without_a_sensor_are_checked() {
    let src = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("studies/block_compression.study"),
    )
    .unwrap()
        + "\ncalibrate soft { fit material.cartilage.G in [0.5 MPa, 3 MPa]\n measured = \"m.json\" }\n";
    let s = study(&src);
    let dir = tempfile::tempdir().unwrap();
    let m = read_measured_text(
        r#"{"cases": {
            "confined/strain01": {"scalars": {"reaction_force": {"value": 5, "unit": "N"}}},
            "confined/press": {"map": {"rows": 1, "cols": 2, "pitch": {"value": 1, "unit": "mm"}, "unit": "MPa", "values": [[0.1, 0.2]]}}
        }}"#,
    );
    let e = fit(&s, &m, &dir.path().join("cache"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("unknown case `confined/strain01`"), "{e}");
    assert!(e.contains("confined/strain1"), "{e}");
    assert!(e.contains("models no sensor"), "{e}");
}

/// The study with a Tekscan 4000 film (two 26 × 22 pads, one per
/// compartment) instead of the one grid, calibrated on one case.
fn two_pads(src: String) -> String {
    assert!(src.contains("\ncalibrate bone_k {\n"));
    src.replace(
        "\ncalibrate bone_k {\n",
        "\nsensor { model = tekscan_4000 }\n\ncalibrate bone_k {\n    cases = \"intact/flex0\"\n",
    )
}

/// A film of several pads is measured pad by pad (each pad's map under
/// its name): the fit reads the film in pad order and recovers k = 150
/// MPa as it does from one grid; a case missing a pad is refused.
#[test]
fn calibration_reads_a_film_of_two_pads() {
    let dir = tempfile::tempdir().unwrap();
    let cache = dir.path().join("cache");
    let truth = study(&two_pads(truth_source()));
    let only = RunOptions {
        only: Some("intact/flex0".into()),
        ..opts(&dir.path().join("truth"))
    };
    let report = runner::run(&truth, &StandardPipeline, &only).unwrap();
    let mut measured = Measured {
        file: "pads.json".into(),
        ..Measured::default()
    };
    for r in &report.cases {
        let p = runner::knee::knee_payload(r, &report.products).expect("a solved knee case");
        assert_eq!(p.pads.len(), 2);
        let mut case = MeasuredCase::default();
        for k in SCALARS {
            case.scalars.insert(k.into(), r.metrics()[k]);
        }
        for pad in &p.pads {
            assert_eq!((pad.map.rows, pad.map.cols), (26, 22));
            case.pads.push(MeasuredPad {
                name: pad.pad.name.clone(),
                map: MeasuredMap {
                    rows: pad.map.rows,
                    cols: pad.map.cols,
                    pitch: pad.map.pitch,
                    origin: None,
                    rotation: None,
                    values: pad.map.values.clone(),
                },
                at: Default::default(),
            });
        }
        measured.cases.insert(r.case.name.clone(), case);
    }
    let s = study(&two_pads(source()));
    let r = fit(&s, &measured, &cache).unwrap();
    eprintln!(
        "two pads: k = {:.4} MPa, J {:.4e} -> {:.4e}, {} evaluations",
        r.best[0] * 1e-6,
        r.start_objective,
        r.best_objective,
        r.trajectory.len()
    );
    assert!(
        (r.best[0] - 150e6).abs() < 0.005 * 150e6,
        "k = {}",
        r.best[0]
    );
    assert!(r.best_objective < 0.01 * r.start_objective);
    let ccc = r
        .comparisons
        .iter()
        .find(|c| c.case == "intact/flex0" && c.quantity == "map_ccc")
        .unwrap();
    assert!(ccc.best > 0.99, "{ccc:?}");

    let mut one_pad = measured.clone();
    one_pad.cases.get_mut("intact/flex0").unwrap().pads.pop();
    let e = fit(&s, &one_pad, &cache).unwrap_err().to_string();
    assert!(e.contains("no reading of pad"), "{e}");
}
