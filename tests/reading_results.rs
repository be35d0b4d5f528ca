//! Reading results: `run` and `show` fit 100 columns (all columns with
//! `--wide`), show numbers in display units and no raw JSON; `show --json`
//! is for machines; a truncated log is read as far as it is intact;
//! `export --vtu` names every case it cannot write.
//!
//! Study: `studies/block_compression.study` (6 output columns, 137
//! characters wide in one table; about 0.5 s).

use std::path::{Path, PathBuf};
use std::process::Command;

fn arthro(dir: &Path, args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_arthro"))
        .current_dir(dir)
        .args(args)
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn study(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("studies")
        .join(name)
}

fn widest(text: &str) -> usize {
    text.lines().map(|l| l.chars().count()).max().unwrap_or(0)
}

#[test]
fn run_and_show_fit_100_columns_and_show_json_is_for_machines() {
    let dir = tempfile::tempdir().unwrap();
    let block = study("block_compression.study");
    let block = block.to_str().unwrap();
    let (ok, out, err) = arthro(dir.path(), &["run", "-q", block]);
    assert!(ok, "{out}\n{err}");
    assert!(widest(&out) <= 100, "{out}");
    for metric in [
        "reaction_force (N)",
        "apparent_stiffness (N/mm)",
        "elements",
    ] {
        assert!(out.contains(metric), "{metric}: {out}");
    }
    let log = out
        .lines()
        .find_map(|l| l.strip_prefix("run log: "))
        .unwrap()
        .to_string();
    let (ok, wide, _) = arthro(dir.path(), &["run", "-q", "--wide", block]);
    assert!(ok);
    assert!(widest(&wide) > 100, "--wide keeps one table");

    let (ok, shown, err) = arthro(dir.path(), &["show", &log]);
    assert!(ok, "{err}");
    assert!(widest(&shown) <= 100, "{shown}");
    assert!(!shown.contains('{'), "raw JSON in:\n{shown}");
    assert!(shown.contains("stages: 8 computed"), "{shown}");
    // display units: 0.04 mm of top displacement, not 4e-5 m
    assert!(
        shown.contains("top_displacement (mm)") && shown.contains("0.04"),
        "{shown}"
    );
    let (ok, shown_wide, _) = arthro(dir.path(), &["show", "--wide", &log]);
    assert!(ok);
    assert!(widest(&shown_wide) > 100);

    let (ok, json, err) = arthro(dir.path(), &["show", "--json", &log]);
    assert!(ok, "{err}");
    let doc: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert_eq!(doc["study"], "block_compression");
    assert_eq!(doc["cases"].as_array().unwrap().len(), 6);
    assert_eq!(doc["run"]["counts"]["computed"], 8);
    let top = doc["cases"][0]["metrics"]["top_displacement"]
        .as_f64()
        .unwrap();
    assert!((top - 4e-5).abs() < 1e-12, "SI metres: {top}");
    assert_eq!(doc["claims"][0]["name"], "confinement_stiffens");
    assert!(doc["truncated"].is_null());
}

/// A log cut short (a full disk, an interrupted copy) is shown as far as
/// it is intact, with a warning saying how much is lost.
#[test]
fn show_reads_a_truncated_log_as_far_as_it_is_intact() {
    let dir = tempfile::tempdir().unwrap();
    let block = study("block_compression.study");
    let (ok, out, err) = arthro(dir.path(), &["run", "-q", block.to_str().unwrap()]);
    assert!(ok, "{out}\n{err}");
    let log = out
        .lines()
        .find_map(|l| l.strip_prefix("run log: "))
        .unwrap()
        .to_string();
    let path = dir.path().join(&log);
    let bytes = std::fs::read(&path).unwrap();
    let keep = bytes.len() * 3 / 4;
    std::fs::write(&path, &bytes[..keep]).unwrap();
    let (ok, shown, err) = arthro(dir.path(), &["show", &log]);
    assert!(ok, "{shown}\n{err}");
    assert!(
        err.contains("warning: ")
            && err.contains("the log is truncated: ")
            && err.contains("is lost"),
        "{err}"
    );
    assert!(shown.contains("study `block_compression`"), "{shown}");
    assert!(shown.contains("unconfined/strain1"), "{shown}");
    let (ok, json, _) = arthro(dir.path(), &["show", "--json", &log]);
    assert!(ok);
    let doc: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert_eq!(doc["truncated"]["total_bytes"], keep as u64);
    assert!(doc["truncated"]["messages"].as_u64().unwrap() > 2);
}

/// The knee study has no meshes before its solve: `export --vtu` says so
/// for every case instead of printing nothing and leaving an empty folder.
#[test]
fn export_vtu_names_every_knee_case_it_skips() {
    let dir = tempfile::tempdir().unwrap();
    let knee = study("day2024_knee.study");
    let (ok, out, err) = arthro(
        dir.path(),
        &["export", knee.to_str().unwrap(), "--vtu", "vtu", "-q"],
    );
    assert!(ok, "{out}\n{err}");
    let skipped: Vec<&str> = err.lines().filter(|l| l.starts_with("skipped ")).collect();
    assert_eq!(skipped.len(), 12, "{err}");
    assert!(
        skipped
            .iter()
            .all(|l| l.contains("mesh inside their solve stage")),
        "{err}"
    );
    assert!(!dir.path().join("vtu").exists(), "an empty folder was made");
}
