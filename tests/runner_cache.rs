//! Honest caching: a rerun computes nothing, a change recomputes only the
//! stages that depend on it, the same length in other units is the same key,
//! corrupt entries are recomputed, failures cache nothing, and thread count
//! does not change results.

use arthro::claims;
use arthro::measure::Stage;
use arthro::record::{self, RunContext};
use arthro::runner::stages::StandardPipeline;
use arthro::runner::{
    self, Pipeline, PlannedStage, Product, RunOptions, StageError, StagePlan, Status,
};
use arthro::study::{Case, Study, check_source};
use std::path::Path;

const STUDY: &str = r#"
study cache_demo {}
material cart = neo_hookean { G = 13.6 MPa, incompressible }
material bone = elastic { E = 17 GPa, nu = 0.29 }
specimen hip = synthetic_hip { cartilage = cart, bone = bone, body_weight = 836 N }
variant ssm = subject_specific
variant sphere = sphere { thickness = 1.28 mm }
load walking = walking { magnitude = 238 %BW, direction = (-0.276, 0.096, 0.956) }
load stair_up = stair_ascent { magnitude = 251 %BW, direction = (-0.27, 0.02, 0.963) }
mesh { element_size = 3 mm, cartilage_layers = 2, bone_layers = 1 }
solver { method = dea }
"#;

fn study(src: &str) -> Study {
    check_source(src).expect("study checks")
}

fn opts(dir: &Path, jobs: usize) -> RunOptions {
    RunOptions {
        jobs,
        only: None,
        quiet: true,
        cache_dir: dir.to_path_buf(),
    }
}

/// (case, stage, status) for the stages that ran.
fn pattern(r: &runner::RunReport) -> Vec<(String, &'static str, String)> {
    r.cases
        .iter()
        .flat_map(|c| {
            c.stages
                .iter()
                .filter(|s| s.stage != Stage::Solve)
                .map(|s| {
                    let st = match &s.status {
                        Status::Hit => "hit".to_string(),
                        Status::Computed => "computed".to_string(),
                        other => format!("{other:?}"),
                    };
                    (c.case.name.clone(), s.stage.name(), st)
                })
        })
        .collect()
}

fn statuses(r: &runner::RunReport) -> Vec<String> {
    pattern(r)
        .into_iter()
        .map(|(c, s, st)| format!("{c} {s} {st}"))
        .collect()
}

#[test]
fn rerun_hits_everything_and_records_identical_results() {
    let dir = tempfile::tempdir().unwrap();
    let s = study(STUDY);
    let first = runner::run(&s, &StandardPipeline, &opts(dir.path(), 2)).unwrap();
    assert!(
        pattern(&first)
            .iter()
            .all(|p| p.2 == "computed" || p.2 == "hit")
    );
    // Geometry and mesh are shared by both loads: computed once each per
    // variant; the (DEA) solve and its measure once per case.
    let computed: std::collections::BTreeSet<_> = first
        .cases
        .iter()
        .flat_map(|c| &c.stages)
        .filter(|s| s.status == Status::Computed)
        .map(|s| s.key)
        .collect();
    assert_eq!(computed.len(), 12, "{:?}", statuses(&first));

    let second = runner::run(&s, &StandardPipeline, &opts(dir.path(), 2)).unwrap();
    assert!(
        pattern(&second).iter().all(|p| p.2 == "hit"),
        "{:?}",
        statuses(&second)
    );

    // The result messages of both run logs are identical.
    let logs = tempfile::tempdir().unwrap();
    let mut decoded = Vec::new();
    for (i, rep) in [&first, &second].into_iter().enumerate() {
        let verdicts = claims::evaluate(&s, &rep.cases);
        let cx = RunContext {
            study_file: Path::new("cache_demo.study"),
            source: STUDY,
            study_name: &s.name,
            jobs: 2,
        };
        let msgs = record::run_messages(&cx, rep, &verdicts, 1000.0 + i as f64);
        let path = logs.path().join(format!("{i}.mcap"));
        record::write_mcap(&path, &msgs).unwrap();
        let back = record::read_mcap(&path).unwrap();
        decoded.push(back);
    }
    let a = record::result_messages(&decoded[0]);
    let b = record::result_messages(&decoded[1]);
    assert!(!a.is_empty());
    assert_eq!(a, b);
    // The provenance channels do differ: the first run computed, the second hit.
    let prov = |d: &Vec<record::LoggedMessage>| {
        d.iter()
            .filter(|m| m.topic == "/run/provenance")
            .map(|m| m.body["status"].clone())
            .collect::<Vec<_>>()
    };
    assert_ne!(prov(&decoded[0]), prov(&decoded[1]));
}

#[test]
fn a_change_recomputes_only_what_depends_on_it() {
    let dir = tempfile::tempdir().unwrap();
    runner::run(&study(STUDY), &StandardPipeline, &opts(dir.path(), 2)).unwrap();

    // A material parameter: only the solves (and so their measures) depend
    // on it.
    let changed = STUDY.replace("G = 13.6 MPa", "G = 10 MPa");
    let r = runner::run(&study(&changed), &StandardPipeline, &opts(dir.path(), 2)).unwrap();
    for (case, stage, st) in pattern(&r) {
        let expect = if stage == "solve" || stage == "measure" {
            "computed"
        } else {
            "hit"
        };
        assert_eq!(st, expect, "{case} {stage}");
    }

    // The sphere variant's thickness: its geometry and mesh, nothing else.
    let changed = STUDY.replace("thickness = 1.28 mm", "thickness = 1.5 mm");
    let r = runner::run(&study(&changed), &StandardPipeline, &opts(dir.path(), 2)).unwrap();
    for (case, stage, st) in pattern(&r) {
        let expect = if case.starts_with("sphere/") {
            "computed"
        } else {
            "hit"
        };
        assert_eq!(st, expect, "{case} {stage}");
    }

    // The element size: every mesh and what is downstream, no geometry.
    let changed = STUDY.replace("element_size = 3 mm", "element_size = 3.5 mm");
    let r = runner::run(&study(&changed), &StandardPipeline, &opts(dir.path(), 2)).unwrap();
    for (case, stage, st) in pattern(&r) {
        let expect = if stage == "geometry" {
            "hit"
        } else {
            "computed"
        };
        assert_eq!(st, expect, "{case} {stage}");
    }
}

#[test]
fn the_same_length_in_other_units_recomputes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    runner::run(&study(STUDY), &StandardPipeline, &opts(dir.path(), 2)).unwrap();
    let rewritten = STUDY
        .replace("element_size = 3 mm", "element_size = 0.3 cm")
        .replace("thickness = 1.28 mm", "thickness = 0.00128 m")
        .replace("body_weight = 836 N", "body_weight = 0.836 kN");
    let r = runner::run(&study(&rewritten), &StandardPipeline, &opts(dir.path(), 2)).unwrap();
    assert!(
        pattern(&r).iter().all(|p| p.2 == "hit"),
        "{:?}",
        statuses(&r)
    );
}

#[test]
fn a_corrupt_entry_is_recomputed_with_a_warning() {
    let dir = tempfile::tempdir().unwrap();
    let s = study(STUDY);
    let first = runner::run(&s, &StandardPipeline, &opts(dir.path(), 1)).unwrap();
    // Truncate one mesh entry.
    let key = first.cases[0].stages[1].key.unwrap();
    let path = dir.path().join("mesh").join(format!("{}.entry", key.hex()));
    let bytes = std::fs::read(&path).unwrap();
    std::fs::write(&path, &bytes[..bytes.len() / 2]).unwrap();
    let r = runner::run(&s, &StandardPipeline, &opts(dir.path(), 1)).unwrap();
    assert_eq!(r.cases[0].stages[1].status, Status::Recomputed);
    assert_eq!(r.warnings.len(), 1, "{:?}", r.warnings);
    assert!(
        r.warnings[0].contains("checksum") || r.warnings[0].contains("truncated"),
        "{:?}",
        r.warnings
    );
    assert_eq!(
        r.cases[0].stages[1].metrics,
        first.cases[0].stages[1].metrics
    );
    let again = runner::run(&s, &StandardPipeline, &opts(dir.path(), 1)).unwrap();
    assert_eq!(again.cases[0].stages[1].status, Status::Hit);
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let a = tempfile::tempdir().unwrap();
    let b = tempfile::tempdir().unwrap();
    let s = study(STUDY);
    let one = runner::run(&s, &StandardPipeline, &opts(a.path(), 1)).unwrap();
    let two = runner::run(&s, &StandardPipeline, &opts(b.path(), 2)).unwrap();
    for (x, y) in one.cases.iter().zip(&two.cases) {
        for (p, q) in x.stages.iter().zip(&y.stages) {
            assert_eq!(p.key, q.key);
            let bits = |m: &arthro::measure::Metrics| {
                m.iter()
                    .map(|(k, v)| (k.clone(), v.to_bits()))
                    .collect::<Vec<_>>()
            };
            assert_eq!(
                bits(&p.metrics),
                bits(&q.metrics),
                "{} {}",
                x.case.name,
                p.stage.name()
            );
        }
    }
    // Cache files are byte-identical too.
    for c in &one.cases {
        for st in c.stages.iter().filter(|s| s.key.is_some()) {
            let name = format!("{}/{}.entry", st.stage.name(), st.key.unwrap().hex());
            assert_eq!(
                std::fs::read(a.path().join(&name)).unwrap(),
                std::fs::read(b.path().join(&name)).unwrap()
            );
        }
    }
}

/// A pipeline whose second stage fails for one variant.
struct Failing;

impl Pipeline for Failing {
    fn plan(&self, case: &Case) -> Vec<StagePlan> {
        let p = |stage| {
            StagePlan::Run(PlannedStage {
                stage,
                params: serde_json::json!({"variant": case.variant.name}),
                salt: "test".into(),
                files: Vec::new(),
            })
        };
        vec![p(Stage::Geometry), p(Stage::Mesh)]
    }

    fn compute(
        &self,
        stage: &PlannedStage,
        _upstream: Option<&[u8]>,
        _progress: &runner::Progress<'_>,
    ) -> Result<Product, StageError> {
        if stage.stage == Stage::Mesh && stage.params["variant"] == "sphere" {
            return Err(StageError {
                stage: "mesh".into(),
                message: "boom".into(),
            });
        }
        Ok(Product {
            summary: serde_json::Value::Null,
            metrics: Default::default(),
            payload: b"x".to_vec(),
        })
    }
}

#[test]
fn a_failed_stage_caches_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let s = study(STUDY);
    let r = runner::run(&s, &Failing, &opts(dir.path(), 2)).unwrap();
    let sphere = r
        .cases
        .iter()
        .find(|c| c.case.name == "sphere/walking")
        .unwrap();
    assert_eq!(sphere.stages[1].status, Status::Failed("boom".into()));
    let key = sphere.stages[1].key.unwrap();
    assert!(
        !dir.path()
            .join("mesh")
            .join(format!("{}.entry", key.hex()))
            .exists()
    );
    // Only the three successful entries (2 geometries, 1 mesh) and no partial files.
    let files: Vec<_> = walk(dir.path());
    assert_eq!(files.len(), 3, "{files:?}");
    assert!(files.iter().all(|f| f.ends_with(".entry")));
    // Running again retries the failed stage.
    let again = runner::run(&s, &Failing, &opts(dir.path(), 2)).unwrap();
    let sphere = again
        .cases
        .iter()
        .find(|c| c.case.name == "sphere/walking")
        .unwrap();
    assert_eq!(sphere.stages[1].status, Status::Failed("boom".into()));
}

fn walk(dir: &Path) -> Vec<String> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            out.extend(walk(&p));
        } else {
            out.push(p.to_string_lossy().to_string());
        }
    }
    out
}

#[test]
fn only_selects_cases_by_glob() {
    let s = study(STUDY);
    let sel = runner::select_cases(&s, Some("sphere/*")).unwrap();
    assert_eq!(
        sel.iter().map(|c| c.name.as_str()).collect::<Vec<_>>(),
        ["sphere/walking", "sphere/stair_up"]
    );
    let err = runner::select_cases(&s, Some("nope/*")).unwrap_err();
    assert!(err.to_string().contains("matches no case"), "{err}");
}

#[test]
fn a_material_change_recomputes_the_solve_only() {
    let src = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/studies/block_compression.study"
    ))
    .unwrap();
    let dir = tempfile::tempdir().unwrap();
    let first = runner::run(&study(&src), &StandardPipeline, &opts(dir.path(), 2)).unwrap();
    assert!(
        first
            .cases
            .iter()
            .all(|c| c.stages.iter().all(|s| s.status.ok()))
    );
    let changed = src.replace("G = 1.37 MPa", "G = 1.5 MPa");
    let r = runner::run(&study(&changed), &StandardPipeline, &opts(dir.path(), 2)).unwrap();
    for c in &r.cases {
        for s in &c.stages {
            let expect = if s.stage == Stage::Solve {
                Status::Computed
            } else {
                Status::Hit
            };
            assert_eq!(s.status, expect, "{} {}", c.case.name, s.stage.name());
        }
    }
    // The same modulus in GPa is the same key: nothing recomputed.
    let same = changed.replace("G = 1.5 MPa", "G = 0.0015 GPa");
    let r = runner::run(&study(&same), &StandardPipeline, &opts(dir.path(), 2)).unwrap();
    assert!(
        r.cases
            .iter()
            .all(|c| c.stages.iter().all(|s| s.status == Status::Hit))
    );
}
