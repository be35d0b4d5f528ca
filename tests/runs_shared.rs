//! A lab's shared runs folder and cache: many runs of one study at once
//! lose no log and give identical result messages; files are readable by
//! colleagues (they follow the umask).
//!
//! Study: `studies/block_compression.study` (6 cases, 8 stages, about
//! 0.5 s on one core), cheap enough to start several times at once.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

fn block_study() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("studies/block_compression.study")
}

/// `arthro ARGS` in `dir` under `umask 022`, not waited for.
fn spawn(dir: &Path, args: &[&str]) -> Child {
    let mut cmd = Command::new("sh");
    cmd.arg("-c")
        .arg("umask 022 && exec \"$0\" \"$@\"")
        .arg(env!("CARGO_BIN_EXE_arthro"))
        .args(args)
        .current_dir(dir)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    cmd.spawn().unwrap()
}

fn finish(child: Child) -> (bool, String, String) {
    let out = child.wait_with_output().unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn files_below(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut todo = vec![dir.to_path_buf()];
    while let Some(d) = todo.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                todo.push(p.clone());
            }
            out.push(p);
        }
    }
    out.sort();
    out
}

/// Eight runs of one study started at once into one runs folder and one
/// cache: eight complete logs, each with the same result messages.
#[test]
fn eight_runs_at_once_keep_eight_logs() {
    let dir = tempfile::tempdir().unwrap();
    let study = block_study();
    let study = study.to_str().unwrap();
    let children: Vec<Child> = (0..8)
        .map(|_| spawn(dir.path(), &["run", "-q", "-j", "1", study]))
        .collect();
    let mut logs = Vec::new();
    for child in children {
        let (ok, out, err) = finish(child);
        assert!(ok, "{out}\n{err}");
        let log = out
            .lines()
            .find_map(|l| l.strip_prefix("run log: "))
            .expect("a run log line")
            .to_string();
        logs.push(log);
    }
    let mut unique = logs.clone();
    unique.sort();
    unique.dedup();
    assert_eq!(unique.len(), 8, "{logs:?}");
    let on_disk: Vec<PathBuf> = files_below(&dir.path().join("runs"))
        .into_iter()
        .filter(|p| p.extension().is_some_and(|e| e == "mcap"))
        .collect();
    assert_eq!(on_disk.len(), 8, "{on_disk:?}");
    let results = |log: &str| {
        let all = arthro::record::read_mcap(&dir.path().join(log)).unwrap();
        arthro::record::result_messages(&all)
            .into_iter()
            .map(|m| (m.topic.clone(), m.log_time, m.body.clone()))
            .collect::<Vec<_>>()
    };
    let first = results(&logs[0]);
    assert!(first.iter().any(|m| m.0 == "/claims"), "no claim messages");
    for log in &logs[1..] {
        assert!(results(log) == first, "{log} differs from {}", logs[0]);
    }
}

/// Under umask 022 every file a run writes to the cache and the runs
/// folder is 0644 and every folder 0755, so colleagues can read them;
/// no temporary file is left.
#[cfg(unix)]
#[test]
fn run_files_follow_the_umask() {
    use std::os::unix::fs::PermissionsExt;
    let dir = tempfile::tempdir().unwrap();
    let study = block_study();
    let (ok, out, err) = finish(spawn(
        dir.path(),
        &["run", "-q", "--only", "confined/*", study.to_str().unwrap()],
    ));
    assert!(ok, "{out}\n{err}");
    let mut files = files_below(&dir.path().join("runs"));
    files.extend(files_below(&dir.path().join(".arthro")));
    assert!(
        files
            .iter()
            .any(|p| p.extension().is_some_and(|e| e == "entry")),
        "{files:?}"
    );
    for p in files {
        let mode = std::fs::metadata(&p).unwrap().permissions().mode() & 0o777;
        let want = if p.is_dir() { 0o755 } else { 0o644 };
        assert_eq!(mode, want, "{} is {mode:o}", p.display());
        let name = p.file_name().unwrap().to_string_lossy().into_owned();
        assert!(!name.starts_with(".partial-"), "left behind: {name}");
    }
}

/// The statuses of a log's stages (`/run/provenance`).
fn statuses(dir: &Path, log: &str) -> Vec<String> {
    arthro::record::read_mcap(&dir.join(log))
        .unwrap()
        .iter()
        .filter(|m| m.topic == "/run/provenance")
        .map(|m| m.body["status"].as_str().unwrap().to_string())
        .collect()
}

fn log_of(out: &str) -> String {
    out.lines()
        .find_map(|l| l.strip_prefix("run log: "))
        .expect("a run log line")
        .to_string()
}

/// Four runs of one study at once on one cache compute each of its 8
/// stages once in total: a stage claimed by one run is waited for and
/// read by the others.
#[test]
fn runs_on_one_cache_compute_each_stage_once() {
    let dir = tempfile::tempdir().unwrap();
    let study = block_study();
    let children: Vec<Child> = (0..4)
        .map(|_| {
            spawn(
                dir.path(),
                &["run", "-q", "-j", "1", study.to_str().unwrap()],
            )
        })
        .collect();
    let mut computed = 0;
    let mut results = Vec::new();
    for child in children {
        let (ok, out, err) = finish(child);
        assert!(ok, "{out}\n{err}");
        let log = log_of(&out);
        let all = arthro::record::read_mcap(&dir.path().join(&log)).unwrap();
        // stage counts by status, a stage shared by cases counted once
        let timing = all.iter().find(|m| m.topic == "/run/timing").unwrap();
        let count = |k: &str| timing.body["counts"][k].as_u64().unwrap_or(0) as usize;
        assert_eq!(count("computed") + count("hit"), 8, "{}", timing.body);
        computed += count("computed");
        results.push(
            arthro::record::result_messages(&all)
                .into_iter()
                .map(|m| m.body.clone())
                .collect::<Vec<_>>(),
        );
    }
    assert_eq!(computed, 8, "the 8 stages were computed {computed} times");
    assert!(results.iter().all(|r| *r == results[0]));
}

/// A block with one fine FE solve (about a second): long enough to kill
/// the run computing it while another run waits for it.
const SLOW_BLOCK: &str = r#"
study slow_block { title = "One finely meshed block" }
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
load strain10 = compression { strain = 10 % }
mesh { element_size = 0.3 mm, cartilage_layers = 10, bone_layers = 4 }
solver { method = fe, load_steps = 2 }
output reaction_force, newton_iterations
"#;

/// Run A holds the solve's claim and is killed with SIGKILL mid-solve
/// while run B waits for it: B takes the claim over, computes the solve
/// and finishes with every stage; the cache then holds a good entry for
/// each stage (a third run hits all three).
#[test]
fn a_run_killed_mid_solve_leaves_the_other_finishing() {
    use std::io::{BufRead, BufReader};
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("slow.study"), SLOW_BLOCK).unwrap();
    let solve_dir = dir.path().join(".arthro/cache/solve");
    let mut a = spawn(dir.path(), &["run", "-q", "-j", "1", "slow.study"]);
    let a_id = format!("_{}_", a.id());
    // wait until A has claimed the solve
    let t0 = std::time::Instant::now();
    loop {
        let claimed = std::fs::read_dir(&solve_dir)
            .into_iter()
            .flatten()
            .any(|e| {
                let p = e.unwrap().path();
                p.extension().is_some_and(|x| x == "claim")
                    && std::fs::read_to_string(&p).is_ok_and(|t| t.contains(&a_id))
            });
        if claimed {
            break;
        }
        assert!(a.try_wait().unwrap().is_none(), "A ended before solving");
        assert!(t0.elapsed().as_secs() < 60, "A never claimed its solve");
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    // B, not quiet: its plain progress lines say when it waits
    let mut b = spawn(dir.path(), &["run", "-j", "1", "slow.study"]);
    let mut lines = BufReader::new(b.stderr.take().unwrap()).lines();
    let mut seen = Vec::new();
    loop {
        let line = lines
            .next()
            .unwrap_or_else(|| panic!("B never waited:\n{}", seen.join("\n")))
            .unwrap();
        let waiting = line.contains("solve: waiting for run ");
        seen.push(line);
        if waiting {
            break;
        }
    }
    assert!(
        a.try_wait().unwrap().is_none(),
        "A finished before the kill"
    );
    a.kill().unwrap(); // SIGKILL
    a.wait().unwrap();
    let rest: Vec<String> = lines.map(Result::unwrap).collect();
    let (ok, out, _) = finish(b);
    assert!(ok, "{out}\n{}\n{}", seen.join("\n"), rest.join("\n"));
    let st = statuses(dir.path(), &log_of(&out));
    assert_eq!(st, ["hit", "hit", "computed"], "{out}");
    assert!(
        rest.iter().any(|l| l.contains("solve: computed in ")),
        "{}",
        rest.join("\n")
    );
    let (ok, out, err) = finish(spawn(dir.path(), &["run", "-q", "slow.study"]));
    assert!(ok, "{err}");
    assert!(out.contains("stages: 3 hit"), "{out}");
}

/// `cache gc` removes what dead runs left (a claim, partial files, a log
/// name still reserved and that run's outputs) and keeps the files of
/// live runs and of finished ones.
#[test]
fn gc_removes_what_dead_runs_left_and_keeps_live_files() {
    use arthro::shared_fs::Owner;
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path();
    let mut child = Command::new("true").spawn().unwrap();
    let dead = Owner {
        pid: child.id(),
        nonce: "dead".into(),
        ..Owner::me().clone()
    };
    child.wait().unwrap();
    let live = Owner::me();
    let key = "ab".repeat(32);
    let solve = root.join(".arthro/cache/solve");
    let mesh = root.join(".arthro/cache/mesh");
    let runs = root.join("runs/study");
    for d in [&solve, &mesh, &runs] {
        std::fs::create_dir_all(d).unwrap();
    }
    let write = |p: PathBuf, text: String| {
        std::fs::write(&p, text).unwrap();
        p
    };
    let gone = vec![
        write(
            solve.join(format!("{key}.claim")),
            format!("owner {}\n", dead.id()),
        ),
        write(
            solve.join(format!(".partial-{}-0.entry", dead.id())),
            "half".into(),
        ),
        write(
            runs.join(format!(".partial-{}-3.png", dead.id())),
            "half".into(),
        ),
        write(
            runs.join("20261221T101010Z.mcap"),
            format!(
                "arthro run in progress, not an MCAP log yet\nowner {}\n",
                dead.id()
            ),
        ),
        write(runs.join("20261221T101010Z-peak.png"), "png".into()),
        runs.join("20261221T101010Z-pressure"),
    ];
    std::fs::create_dir(runs.join("20261221T101010Z-pressure")).unwrap();
    write(runs.join("20261221T101010Z-pressure/0-a.vtu"), "vtu".into());
    let kept = vec![
        write(
            mesh.join(format!("{key}.claim")),
            format!("owner {}\n", live.id()),
        ),
        write(
            mesh.join(format!(".partial-{}-1.entry", live.id())),
            "half".into(),
        ),
        write(
            runs.join("20261221T101010Z-2.mcap"),
            format!(
                "arthro run in progress, not an MCAP log yet\nowner {}\n",
                live.id()
            ),
        ),
        write(runs.join("20261221T101010Z-2-peak.png"), "png".into()),
        write(runs.join("20261221T090000Z.mcap"), "a finished log".into()),
        write(runs.join("20261221T090000Z-peak.png"), "png".into()),
    ];
    let (ok, out, err) = finish(spawn(root, &["cache", "gc"]));
    assert!(ok, "{out}\n{err}");
    assert!(
        out.contains("gc: removed 2 cache files, 4 files of unfinished runs"),
        "{out}"
    );
    assert!(out.contains("claim of a run that died"), "{out}");
    for p in gone {
        assert!(!p.exists(), "{} was kept:\n{out}", p.display());
    }
    for p in kept {
        assert!(p.exists(), "{} was removed:\n{out}", p.display());
    }
}
