//! Measuring is a stage of its own: the solve stores its
//! raw contact field, and the thresholds, areas and films are a separate
//! cached stage keyed by its own parameters. Changing `pressure_threshold`
//! recomputes only the measure stages; geometry, mesh and solve are read
//! from the cache. Checked by running the coarse hip and the knee with the
//! DEA solver (seconds), and for the FE solves by planning (the solve's key
//! does not change, the measure's does).

use arthro::runner::stages::StandardPipeline;
use arthro::runner::{self, Pipeline, RunOptions, StagePlan};
use arthro::stage::Stage;

const HIP: &str = r#"
study t {}
material cartilage = neo_hookean { G = 13.6 MPa, nu = 0.45 }
material cortical  = elastic { E = 17 GPa, nu = 0.29 }
specimen hip = synthetic_hip { cartilage = cartilage, bone = cortical, body_weight = 836 N }
variant ssm = subject_specific
load walking = walking { magnitude = 238 %BW, direction = (-0.276, 0.096, 0.956) }
mesh { element_size = 3 mm, cartilage_layers = 2 }
solver { method = METHOD, pressure_threshold = THRESHOLD }
"#;

const KNEE: &str = r#"
study t {}
material cartilage = neo_hookean { G = 1.37 MPa, K = 16.67 MPa }
specimen knee = synthetic_knee { cartilage = cartilage }
variant defect = defect { offset = 6.5 mm }
load flex0 = axial { force = 500 N }
solver { method = METHOD, pressure_threshold = THRESHOLD }
"#;

fn study(template: &str, method: &str, threshold: &str) -> arthro::study::Study {
    let src = template
        .replace("METHOD", method)
        .replace("THRESHOLD", threshold);
    arthro::study::check_source(&src).unwrap()
}

fn run(s: &arthro::study::Study, cache: &std::path::Path) -> runner::RunReport {
    runner::run(
        s,
        &StandardPipeline,
        &RunOptions {
            jobs: 2,
            only: None,
            quiet: true,
            cache_dir: cache.to_path_buf(),
        },
    )
    .unwrap()
}

/// Status words by stage of the run's one case.
fn statuses(r: &runner::RunReport) -> Vec<(Stage, String)> {
    r.cases[0]
        .stages
        .iter()
        .map(|s| (s.stage, format!("{:?}", s.status)))
        .collect()
}

fn threshold_change_recomputes_only_the_measure(template: &str, solve_stages: usize) {
    let cache = tempfile::tempdir().unwrap();
    let first = run(&study(template, "dea", "0.1 MPa"), cache.path());
    assert_eq!(
        first.counts().get("computed"),
        Some(&(solve_stages + 1)),
        "{:?}",
        statuses(&first)
    );
    let second = run(&study(template, "dea", "1 MPa"), cache.path());
    let st = statuses(&second);
    assert_eq!(second.counts().get("hit"), Some(&solve_stages), "{st:?}");
    assert_eq!(second.counts().get("computed"), Some(&1), "{st:?}");
    assert_eq!(
        st.last().unwrap(),
        &(Stage::Measure, "Computed".to_string())
    );
    // the measure did change: fewer faces above 1 MPa, the same peak
    let (a, b) = (first.cases[0].metrics(), second.cases[0].metrics());
    assert!(b["contact_area"] < a["contact_area"], "{a:?}\n{b:?}");
    assert!(b["contact_area"] > 0.0);
    assert_eq!(a["peak_pressure"], b["peak_pressure"]);
    assert_eq!(a["contact_force"], b["contact_force"]);
    // and the same threshold again is all cache hits
    let third = run(&study(template, "dea", "1 MPa"), cache.path());
    assert_eq!(
        third.counts().get("computed"),
        None,
        "{:?}",
        statuses(&third)
    );
    assert_eq!(third.cases[0].metrics(), b);
}

#[test]
fn hip_threshold_change_recomputes_only_the_measure() {
    threshold_change_recomputes_only_the_measure(HIP, 3);
}

#[test]
fn knee_threshold_change_recomputes_only_the_measure() {
    threshold_change_recomputes_only_the_measure(KNEE, 1);
}

/// The planned stages whose parameters differ between two studies.
fn changed_stages(a: &arthro::study::Study, b: &arthro::study::Study) -> Vec<Stage> {
    let plan = |s: &arthro::study::Study| {
        let case = &arthro::study::expand(s).unwrap()[0];
        StandardPipeline
            .plan(case)
            .into_iter()
            .map(|p| match p {
                StagePlan::Run(r) => (r.stage, r.params.to_string()),
                StagePlan::NotComputable { stage, reason } => (stage, reason),
            })
            .collect::<Vec<_>>()
    };
    plan(a)
        .into_iter()
        .zip(plan(b))
        .filter(|(x, y)| x != y)
        .map(|(x, _)| x.0)
        .collect()
}

/// The FE solves (tens of seconds to hours) are keyed without the
/// threshold: only the measure stage's recipe changes.
#[test]
fn fe_solves_are_keyed_without_the_threshold() {
    for template in [HIP, KNEE] {
        let changed = changed_stages(
            &study(template, "fe", "0.1 MPa"),
            &study(template, "fe", "0.5 MPa"),
        );
        assert_eq!(changed, [Stage::Measure]);
    }
}
