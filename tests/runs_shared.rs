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
