//! `arthro run --executor slurm` on a real Slurm (the one-node cluster
//! `.ci/slurm-local` starts): every missing stage computed once by a job
//! array per level, the result messages identical to a local run's message
//! by message, a rerun submitting nothing; a solve task killed with
//! `kill -9` and another cancelled with `scancel` while they run leave no
//! corrupt entry, are reported with their job ids, and a rerun resubmits
//! those two solves alone (taking over the claims the killed tasks left).
//!
//! Without a responding Slurm controller the tests say so and pass; under
//! `CI=true` they fail instead (`.ci/run` starts the cluster).
//! Studies: `studies/block_compression.study` (8 stages, ~15 s, most of it
//! Slurm's scheduling) and two finely meshed blocks (solves of several
//! seconds, so that they are killed mid-run; ~25 s).

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn slurm_here() -> bool {
    if arthro::runner::slurm::available() {
        return true;
    }
    assert!(
        std::env::var("CI").map_or(true, |v| v != "true"),
        "no Slurm controller responds under CI=true: .ci/run starts one with .ci/slurm-local"
    );
    eprintln!("skipped: no Slurm controller responds (start one with .ci/slurm-local)");
    false
}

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

fn results(dir: &Path, out: &str) -> Vec<(String, serde_json::Value)> {
    let log = out
        .lines()
        .find_map(|l| l.strip_prefix("run log: "))
        .expect("a run log line");
    let all = arthro::record::read_mcap(&dir.join(log)).unwrap();
    arthro::record::result_messages(&all)
        .into_iter()
        .map(|m| (m.topic.clone(), m.body.clone()))
        .collect()
}

/// The cache's files: every entry must read back whole.
fn entries(cache: &Path) -> Vec<String> {
    use arthro::runner::cache::{Cache, FileKind, Lookup};
    let c = Cache::new(cache);
    let mut out = Vec::new();
    for f in c.list().unwrap() {
        if let FileKind::Entry(k) = f.kind {
            assert!(
                matches!(c.get(&f.stage, &k), Lookup::Hit(_)),
                "corrupt entry {}",
                f.path.display()
            );
            out.push(f.stage.clone());
        }
    }
    out.sort();
    out
}

/// Every stage once, on Slurm; the same result messages as a local run.
#[test]
fn a_slurm_run_gives_the_local_runs_results() {
    if !slurm_here() {
        return;
    }
    let study = Path::new(env!("CARGO_MANIFEST_DIR")).join("studies/block_compression.study");
    let study = study.to_str().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let (ok, out, err) = arthro(dir.path(), &["run", "--executor", "slurm", study]);
    assert!(ok, "{out}\n{err}");
    assert!(err.contains("slurm: 8 stages in 3 job arrays"), "{err}");
    assert!(out.contains("stages: 8 computed"), "{out}");
    let on_slurm = results(dir.path(), &out);
    // every stage computed once: one task log per stage
    let batches: Vec<_> = std::fs::read_dir(dir.path().join(".arthro/cache/.slurm"))
        .unwrap()
        .collect();
    assert_eq!(batches.len(), 1);
    let logs = std::fs::read_dir(batches[0].as_ref().unwrap().path())
        .unwrap()
        .filter(|f| {
            f.as_ref()
                .unwrap()
                .file_name()
                .to_string_lossy()
                .ends_with(".out")
        })
        .count();
    assert_eq!(logs, 8);

    let (ok, again, err) = arthro(dir.path(), &["run", "--executor", "slurm", study]);
    assert!(ok, "{err}");
    assert!(err.contains("slurm: 0 stages in 0 job arrays"), "{err}");
    assert!(again.contains("stages: 8 hit"), "{again}");

    let local = tempfile::tempdir().unwrap();
    let (ok, out, err) = arthro(local.path(), &["run", "-q", study]);
    assert!(ok, "{err}");
    let here = results(local.path(), &out);
    assert_eq!(on_slurm.len(), here.len());
    assert!(on_slurm.len() > 8, "{on_slurm:?}");
    for (a, b) in on_slurm.iter().zip(&here) {
        assert_eq!(
            a, b,
            "a Slurm run's result message differs from the local run's"
        );
    }
}

const TWO_SOLVES: &str = r#"
study slurm_block { title = "Two finely meshed blocks" }
material cartilage = neo_hookean { G = 1.37 MPa, K = 16.67 MPa }
material bone      = elastic     { E = 100 MPa, nu = 0.3 }
specimen block = layered_block {
    width = 4 mm, depth = 4 mm
    cartilage_thickness = 2 mm
    bone_thickness      = 2 mm
    cartilage = cartilage
    bone      = bone
}
variant unconfined = unconfined
variant confined   = confined
load strain10 = compression { strain = 10 % }
mesh { element_size = 0.25 mm, cartilage_layers = 10, bone_layers = 4 }
solver { method = fe, load_steps = 8 }
output reaction_force, newton_iterations
executor { time = "solve=30:00", sbatch = "--comment=from-the-study" }
"#;

/// The pid of the running `arthro slurm-task` of line `index` of the solve
/// task file under `cache`.
fn task_pid(cache: &str, index: usize) -> Option<u32> {
    for p in std::fs::read_dir("/proc").ok()?.filter_map(Result::ok) {
        let Ok(pid) = p.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        let Ok(cmd) = std::fs::read(p.path().join("cmdline")) else {
            continue;
        };
        let args: Vec<String> = cmd
            .split(|b| *b == 0)
            .map(|a| String::from_utf8_lossy(a).into_owned())
            .collect();
        let has = |i: usize, s: &str| args.get(i).is_some_and(|a| a == s);
        if has(1, "slurm-task")
            && args
                .iter()
                .any(|a| a.starts_with(cache) && a.ends_with("solve.tasks"))
            && args
                .iter()
                .position(|a| a == "--index")
                .is_some_and(|i| has(i + 1, &index.to_string()))
        {
            return Some(pid);
        }
    }
    None
}

/// While both solve tasks run, one is killed with `kill -9` and the other
/// cancelled with `scancel`: the run reports both failed with their job
/// ids and states, the cache holds the geometry and mesh whole and no
/// solve, and a rerun submits the two solves alone and completes.
#[test]
fn killed_and_cancelled_solves_are_resubmitted_alone() {
    if !slurm_here() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("b.study"), TWO_SOLVES).unwrap();
    let cache = dir.path().join(".arthro/cache");
    let cache_s = cache.to_string_lossy().into_owned();
    let child = Command::new(env!("CARGO_BIN_EXE_arthro"))
        .current_dir(dir.path())
        .args(["run", "--executor", "slurm", "b.study"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // both solve tasks running (each solve takes seconds)
    let t0 = Instant::now();
    let (killed, cancelled) = loop {
        if let (Some(a), Some(b)) = (task_pid(&cache_s, 0), task_pid(&cache_s, 1)) {
            break (a, b);
        }
        assert!(
            t0.elapsed() < Duration::from_secs(90),
            "the two solve tasks did not start"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    // the cancelled task's job id, from its environment
    let env = std::fs::read(format!("/proc/{cancelled}/environ")).unwrap();
    let var = |name: &str| {
        env.split(|b| *b == 0)
            .map(|v| String::from_utf8_lossy(v).into_owned())
            .find_map(|v| v.strip_prefix(&format!("{name}=")).map(String::from))
            .unwrap()
    };
    let job = format!(
        "{}_{}",
        var("SLURM_ARRAY_JOB_ID"),
        var("SLURM_ARRAY_TASK_ID")
    );
    // the study's executor block reached sbatch
    let shown = Command::new("scontrol")
        .args(["-o", "show", "job", &job])
        .output()
        .unwrap();
    let shown = String::from_utf8_lossy(&shown.stdout).into_owned();
    assert!(shown.contains(" TimeLimit=00:30:00 "), "{shown}");
    assert!(shown.contains(" Comment=from-the-study "), "{shown}");
    assert!(
        Command::new("kill")
            .args(["-9", &killed.to_string()])
            .status()
            .unwrap()
            .success()
    );
    assert!(
        Command::new("scancel")
            .arg(&job)
            .status()
            .unwrap()
            .success()
    );
    let out = child.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(!out.status.success(), "{stdout}\n{stderr}");
    assert!(
        stdout.contains("stages: 2 computed, 2 failed"),
        "{stdout}\n{stderr}"
    );
    assert!(
        stderr.contains(&format!("solve failed: Slurm job {job} CANCELLED")),
        "{stderr}"
    );
    assert!(
        stderr.contains("solve failed: Slurm job ") && stderr.contains(" FAILED (log "),
        "{stderr}"
    );
    // no corrupt entry, no solve stored; the killed tasks' claims are left
    assert_eq!(entries(&cache), ["geometry", "mesh"]);

    let (ok, rerun, err) = arthro(dir.path(), &["run", "--executor", "slurm", "b.study"]);
    assert!(ok, "{rerun}\n{err}");
    assert!(err.contains("slurm: 2 stages in 1 job arrays"), "{err}");
    assert!(rerun.contains("stages: 2 computed, 2 hit"), "{rerun}");
    assert_eq!(entries(&cache), ["geometry", "mesh", "solve", "solve"]);
}

/// Slurm options are refused without `--executor slurm`, and a per-stage
/// setting naming no stage is refused before anything is submitted (no
/// Slurm needed).
#[test]
fn slurm_options_are_checked_before_submitting() {
    let study = Path::new(env!("CARGO_MANIFEST_DIR")).join("studies/block_compression.study");
    let study = study.to_str().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let (ok, _, err) = arthro(dir.path(), &["run", "--partition", "compute", study]);
    assert!(!ok);
    assert_eq!(
        err.trim(),
        "error: --partition is a Slurm option; add --executor slurm"
    );
    let (ok, _, err) = arthro(
        dir.path(),
        &["run", "--executor", "slurm", "--mem", "4G,slove=8G", study],
    );
    assert!(!ok);
    assert_eq!(
        err.trim(),
        "error: bad --mem `4G,slove=8G`: `slove` is not a stage (geometry, mesh, solve); give `VALUE` or `STAGE=VALUE,...`"
    );
    assert!(!dir.path().join(".arthro/cache/.slurm").exists());
}
