//! Golden results of the bundled studies: every metric of every case,
//! compared with `golden/<study>.json` within the tolerances stored in that
//! file. Re-bless after an intended change with
//! `ARTHRO_BLESS=1 cargo test --release --test suite golden::` and review the diff
//! (`ARTHRO_BLESS_CACHE=DIR` blesses from the cache of an `arthro run` of
//! the same build instead of solving again; the check itself always
//! solves from an empty cache).
//!
//! Tolerances: the geometry and mesh stages are deterministic, so on one
//! platform they reproduce bit for bit; the relative tolerance of 1e-9 only
//! absorbs last-digit differences of `sin`/`cos`/`sqrt` between platforms'
//! maths libraries, with an absolute floor of 1e-12 (SI) for values that are
//! zero up to round-off. Counts (elements, nodes) must match exactly.
//!
//! FE contact metrics (`golden/anderson2010_hip.json`, from the coarse hip
//! study: the full one takes too long for CI) carry a per-metric relative
//! tolerance of 1e-6 (file key `solve_relative`): Newton stops at a
//! relative residual of 1e-8 and the path to it may differ in the last
//! digits between platforms; on one platform the run is bit-identical.
//! Contact area and mean pressure count faces above 0.1 MPa, so a face
//! whose pressure sits at the threshold could flip across platforms —
//! that would show as a jump of one face area (~9 mm² on the coarse mesh).

use arthro::runner::stages::StandardPipeline;
use arthro::runner::{self, RunOptions};
use serde_json::{Value, json};
use std::collections::BTreeMap;
use std::path::Path;

const DEFAULT_RELATIVE: f64 = 1e-9;
/// Absolute floor in SI units (1e-12 m = 1 pm for lengths) so values that
/// are zero up to round-off (a conchoid's b on a sphere) compare sanely.
const DEFAULT_ABSOLUTE: f64 = 1e-12;

/// Metrics of the solve stage that get the looser `solve_relative` tolerance.
const SOLVE_METRICS: &[&str] = &[
    "peak_pressure",
    "mean_pressure",
    "contact_area",
    "contact_force",
    "contact_ap",
    "applied_force",
];
const SOLVE_RELATIVE: f64 = 1e-6;

fn check_golden(study_file: &str, golden_name: Option<&str>) {
    check_golden_with(study_file, golden_name, None, SOLVE_METRICS, SOLVE_RELATIVE);
}

/// [`check_golden`] for the cases matching `only`, with its own list of
/// solve metrics (`"*"`: every metric not in the exact list) and their
/// relative tolerance (used when blessing).
fn check_golden_with(
    study_file: &str,
    golden_name: Option<&str>,
    only: Option<&str>,
    solve_metric_names: &[&str],
    solve_relative: f64,
) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let source = std::fs::read_to_string(root.join(study_file)).unwrap();
    let study = arthro::study::check_source(&source).unwrap();
    let cache = tempfile::tempdir().unwrap();
    // blessing may reuse the cache of a `run` of the same build (its keys
    // carry the code version, so only results of this code are found);
    // checking always starts from an empty cache
    let blessing = std::env::var("ARTHRO_BLESS").is_ok_and(|v| v == "1");
    let cache_dir = match std::env::var("ARTHRO_BLESS_CACHE") {
        Ok(dir) if blessing => std::path::PathBuf::from(dir),
        _ => cache.path().to_path_buf(),
    };
    let report = runner::run(
        &study,
        &StandardPipeline,
        &RunOptions {
            jobs: 2,
            only: only.map(str::to_string),
            quiet: true,
            cache_dir,
        },
    )
    .unwrap();
    let mut cases = BTreeMap::new();
    for c in &report.cases {
        cases.insert(c.case.name.clone(), json!(c.metrics()));
    }
    let warnings = warning_shapes(&report.warnings);
    let golden_path = root
        .join("golden")
        .join(format!("{}.json", golden_name.unwrap_or(&study.name)));
    if blessing {
        let doc = json!({
            "study": study_file,
            "note": "Blessed with ARTHRO_BLESS=1 cargo test --release --test suite golden::. Values in SI (m, m2, Pa, N).",
            "only": only,
            "tolerances": {"relative": DEFAULT_RELATIVE, "absolute": DEFAULT_ABSOLUTE, "solve_relative": solve_relative, "solve_metrics": solve_metric_names, "exact": ["elements", "nodes", "cartilage_elements", "newton_iterations"]},
            "warnings": warnings,
            "cases": cases,
        });
        std::fs::write(
            &golden_path,
            serde_json::to_string_pretty(&doc).unwrap() + "\n",
        )
        .unwrap();
        eprintln!("blessed {}", golden_path.display());
        return;
    }
    let golden: Value =
        serde_json::from_str(&std::fs::read_to_string(&golden_path).unwrap_or_else(|e| {
            panic!("{}: {e}; bless with ARTHRO_BLESS=1", golden_path.display())
        }))
        .unwrap();
    let rel = golden["tolerances"]["relative"]
        .as_f64()
        .unwrap_or(DEFAULT_RELATIVE);
    let abs = golden["tolerances"]["absolute"]
        .as_f64()
        .unwrap_or(DEFAULT_ABSOLUTE);
    let solve_rel = golden["tolerances"]["solve_relative"]
        .as_f64()
        .unwrap_or(rel);
    let solve_metrics: Vec<&str> = golden["tolerances"]["solve_metrics"]
        .as_array()
        .map(|a| a.iter().filter_map(Value::as_str).collect())
        .unwrap_or_default();
    let exact: Vec<&str> = golden["tolerances"]["exact"]
        .as_array()
        .map(|a| a.iter().filter_map(Value::as_str).collect())
        .unwrap_or_default();
    let want = golden["cases"].as_object().expect("golden cases");
    let mut problems = Vec::new();
    let got_names: Vec<&String> = cases.keys().collect();
    let want_names: Vec<&String> = want.keys().collect();
    assert_eq!(
        got_names, want_names,
        "case names differ from the golden file"
    );
    for (name, metrics) in want {
        let got = &cases[name];
        for (metric, w) in metrics.as_object().unwrap() {
            let w = w.as_f64().unwrap();
            let Some(g) = got.get(metric).and_then(Value::as_f64) else {
                problems.push(format!("{name}: {metric} missing"));
                continue;
            };
            let ok = if exact.contains(&metric.as_str()) {
                g == w
            } else if solve_metrics.contains(&metric.as_str()) || solve_metrics.contains(&"*") {
                (g - w).abs() <= solve_rel * w.abs() + abs
            } else {
                (g - w).abs() <= rel * w.abs() + abs
            };
            if !ok {
                problems.push(format!("{name}: {metric} = {g}, golden {w}"));
            }
        }
        for metric in got.as_object().unwrap().keys() {
            if !metrics.as_object().unwrap().contains_key(metric) {
                problems.push(format!(
                    "{name}: new metric {metric} not in the golden file"
                ));
            }
        }
    }
    // the run's warnings (a solve stopped at its update limit, ...) are
    // part of the result: a new or vanished one is a change to review
    let want_warnings: Vec<String> = golden["warnings"]
        .as_array()
        .map(|a| {
            a.iter()
                .filter_map(|w| w.as_str().map(str::to_string))
                .collect()
        })
        .unwrap_or_default();
    if warnings != want_warnings {
        problems.push(format!("warnings {warnings:?}, golden {want_warnings:?}"));
    }
    assert!(
        problems.is_empty(),
        "golden mismatches (re-bless if intended):\n{}",
        problems.join("\n")
    );
}

/// A run's warnings with their numbers replaced by `#` (the numbers are
/// checked, within tolerance, as metrics; a warning's digits may differ in
/// the last place on another platform).
fn warning_shapes(warnings: &[String]) -> Vec<String> {
    warnings
        .iter()
        .map(|w| {
            w.split(' ')
                .map(|t| {
                    let core = t.trim_end_matches([',', ';', ':', '.']);
                    if !core.is_empty() && core.parse::<f64>().is_ok() && core.contains(['e', '.'])
                    {
                        t.replacen(core, "#", 1)
                    } else {
                        t.to_string()
                    }
                })
                .collect::<Vec<_>>()
                .join(" ")
        })
        .collect()
}

/// All 18 cases of the hip comparison, FE contact solved (coarse mesh).
#[test]
fn anderson2010_hip_golden() {
    check_golden(
        "studies/anderson2010_hip_coarse.study",
        Some("anderson2010_hip"),
    );
}

/// The knee comparison at 0° flexion (intact, defect, graft 1.1 mm below
/// flush, flush pin: 4 of the study's 12 cases, the whole study takes too
/// long for CI), FE contact and film solved. Every metric is a solve
/// metric: relative tolerance 1e-4 — Newton stops at a relative residual
/// of 1e-6, so digits beyond that depend on the iteration path (platform
/// maths libraries); any model change moves them by far more. Film areas
/// count sensels, so a sensel whose reading sits at the 0.1 MPa threshold
/// could flip on another platform (one sensel = 1.61 mm², ~0.4 % of the
/// film area) — that would show here as a mismatch to inspect.
#[test]
fn day2024_knee_golden() {
    check_golden_with(
        "studies/day2024_knee.study",
        None,
        Some("*/flex0"),
        &["*"],
        1e-4,
    );
}

#[test]
fn anderson2010_hip_dea_golden() {
    check_golden("studies/anderson2010_hip_dea.study", None);
}

#[test]
fn block_compression_golden() {
    check_golden("studies/block_compression.study", None);
}

/// The real hip (LibHip m4 left, `surface_hip`): all 18 cases, DEA solved
/// on the coarse mesh — its fits, thickness, mesh statistics and contact
/// metrics. The FE solve of the real hip is `tests/surface_hip.rs`'s one
/// case (all 18 take minutes). About 25 s on a shared 2-core machine.
#[test]
fn anderson2010_hip_real_dea_golden() {
    check_golden("studies/anderson2010_hip_real_dea.study", None);
}
