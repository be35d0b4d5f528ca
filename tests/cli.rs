//! The command line end to end: `run` prints the table and claim verdicts
//! and writes a run log, `show` reads it back, `export --vtu` writes meshes,
//! `cache ls | gc | clear` manage the store.

use std::path::Path;
use std::process::Command;

fn arthro(dir: &Path, args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_arthro"))
        .current_dir(dir)
        .args(args)
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).to_string(),
        String::from_utf8_lossy(&out.stderr).to_string(),
    )
}

#[test]
fn run_show_export_and_cache_commands() {
    let dir = tempfile::tempdir().unwrap();
    let study = Path::new(env!("CARGO_MANIFEST_DIR")).join("studies/anderson2010_hip_coarse.study");
    let study = study.to_str().unwrap();

    // Not quiet, with stderr a pipe: progress comes as plain lines.
    let (ok, out, err) = arthro(dir.path(), &["run", "--only", "ssm/*", study]);
    assert!(ok, "{out}\n{err}");
    assert!(
        err.contains("ssm/walking solve: computed in "),
        "no plain progress line for the walking solve:\n{err}"
    );
    assert!(err.contains(" geometry (+2 cases): computed in "), "{err}");
    assert!(err.contains("Newton iteration"), "{err}");
    assert!(err.contains("(8 of 8 stages done)"), "{err}");
    assert!(out.contains("ssm/walking"), "{out}");
    assert!(out.contains("[reproduced] table2_femur_sphere"), "{out}");
    assert!(
        out.contains("[not yet computable] rigid_bone_peak"),
        "{out}"
    );
    // one geometry, one mesh, three FE contact solves and their measures
    assert!(out.contains("stages: 8 computed"), "{out}");
    let maps = out
        .lines()
        .find_map(|l| {
            l.strip_prefix("figure: ")
                .filter(|f| f.ends_with("pressure-maps.png"))
        })
        .expect("pressure map figure line")
        .to_string();
    let png = std::fs::read(dir.path().join(&maps)).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    let log = out
        .lines()
        .find_map(|l| l.strip_prefix("run log: "))
        .expect("run log line")
        .to_string();
    assert!(dir.path().join(&log).exists());
    // ParaView: one .vtu per solved case, listed by the .pvd next to the log
    let pvd = out
        .lines()
        .find_map(|l| l.strip_prefix("paraview: "))
        .and_then(|l| l.strip_suffix(" (3 cases)"))
        .expect("paraview line")
        .to_string();
    let pvd_path = dir.path().join(&pvd);
    let text = std::fs::read_to_string(&pvd_path).unwrap();
    let files: Vec<&str> = text
        .split("file=\"")
        .skip(1)
        .filter_map(|s| s.split('"').next())
        .collect();
    assert_eq!(files.len(), 3, "{text}");
    for f in files {
        let vtu = std::fs::read_to_string(pvd_path.parent().unwrap().join(f)).unwrap();
        assert!(vtu.contains("Name=\"pressure_mpa\""), "{f}");
        assert!(
            vtu.contains("Name=\"displacement_mm\" NumberOfComponents=\"3\""),
            "{f}"
        );
    }

    let (ok, out, err) = arthro(dir.path(), &["run", "-q", "--only", "ssm/*", study]);
    assert!(ok);
    assert!(out.contains("stages: 8 hit"), "{out}");
    assert!(err.is_empty(), "--quiet printed: {err}");

    // The outputs are built in parallel: one and two threads write the same
    // figures and ParaView files, byte for byte.
    let outputs = |jobs: &str| {
        let runs = format!("runs-j{jobs}");
        let (ok, out, err) = arthro(
            dir.path(),
            &[
                "run",
                "-q",
                "-j",
                jobs,
                "--runs-dir",
                &runs,
                "--only",
                "ssm/*",
                study,
            ],
        );
        assert!(ok, "{out}{err}");
        let mut files = std::collections::BTreeMap::new();
        let mut todo = vec![dir.path().join(&runs)];
        while let Some(d) = todo.pop() {
            for e in std::fs::read_dir(&d).unwrap() {
                let p = e.unwrap().path();
                if p.is_dir() {
                    todo.push(p);
                } else if p.extension().is_some_and(|x| x == "png" || x == "vtu") {
                    // the run's time stamp leads every name: drop it
                    let name = p.file_name().unwrap().to_string_lossy().into_owned();
                    let name = name.split_once('-').map_or(name.clone(), |(_, n)| n.into());
                    files.insert(name, std::fs::read(&p).unwrap());
                }
            }
        }
        files
    };
    let (one, two) = (outputs("1"), outputs("2"));
    assert!(one.len() >= 7, "{:?}", one.keys().collect::<Vec<_>>());
    assert_eq!(
        one.keys().collect::<Vec<_>>(),
        two.keys().collect::<Vec<_>>()
    );
    for (name, bytes) in &one {
        assert!(two[name] == *bytes, "{name} differs between -j 1 and -j 2");
    }

    let (ok, shown, err) = arthro(dir.path(), &["show", &log]);
    assert!(ok, "{err}");
    assert!(shown.contains("study `anderson2010_hip_coarse`"), "{shown}");
    assert!(shown.contains("femur_sphere_radius (mm)"), "{shown}");
    assert!(shown.contains("25.055"), "{shown}");

    let (ok, out, err) = arthro(
        dir.path(),
        &[
            "export",
            study,
            "--vtu",
            "vtu",
            "-q",
            "--only",
            "sphere/walking",
        ],
    );
    assert!(ok, "{out}{err}");
    let vtu = std::fs::read_to_string(dir.path().join("vtu/sphere.vtu")).unwrap();
    assert!(vtu.contains("<VTKFile type=\"UnstructuredGrid\""));

    // the hip FE case as a CalculiX deck (from the cached solve's mesh):
    // contact pair, rigid femur, arthro's own start written in (no ADJUST)
    let (ok, out, err) = arthro(
        dir.path(),
        &[
            "export",
            study,
            "--inp",
            "inp",
            "-q",
            "--only",
            "ssm/walking",
        ],
    );
    assert!(ok, "{out}{err}");
    assert!(out.contains("ssm_walking.inp"), "{out}");
    let deck = std::fs::read_to_string(dir.path().join("inp/ssm_walking.inp")).unwrap();
    for card in ["*CONTACT PAIR", "*RIGID BODY", "*HYPERELASTIC", "C3D8I"] {
        assert!(deck.contains(card), "no {card} in the deck");
    }
    assert!(
        !deck.contains("ADJUST"),
        "the deck carries its own adjustment"
    );

    let (ok, out, _) = arthro(dir.path(), &["cache", "ls"]);
    assert!(ok);
    assert!(out.contains("geometry") && out.contains("mesh"), "{out}");
    // A stray partial file nobody has touched for longer than the stale
    // time and a damaged entry are removed by gc.
    let mesh_dir = dir.path().join(".arthro/cache/mesh");
    let partial = mesh_dir.join(".partial-x.tmp");
    std::fs::write(&partial, b"half").unwrap();
    let old = std::time::SystemTime::now() - std::time::Duration::from_secs(3600);
    std::fs::File::options()
        .append(true)
        .open(&partial)
        .unwrap()
        .set_modified(old)
        .unwrap();
    let entry = std::fs::read_dir(&mesh_dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.extension().is_some_and(|e| e == "entry"))
        .unwrap();
    std::fs::write(&entry, b"garbage").unwrap();
    let (ok, out, _) = arthro(dir.path(), &["cache", "gc"]);
    assert!(ok);
    assert!(out.contains("removed 2 cache files"), "{out}");
    let (ok, _, _) = arthro(dir.path(), &["cache", "clear"]);
    assert!(ok);
    assert!(!dir.path().join(".arthro/cache").exists());
}

#[test]
fn bad_only_pattern_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let study = Path::new(env!("CARGO_MANIFEST_DIR")).join("studies/anderson2010_hip_coarse.study");
    let (ok, _, err) = arthro(
        dir.path(),
        &["run", "-q", "--only", "nothing/*", study.to_str().unwrap()],
    );
    assert!(!ok);
    assert!(err.contains("matches no case"), "{err}");
}

/// `run` on a study with a `calibrate` statement fits the parameter after
/// the cases, prints the result, writes it as JSON and on the run log's
/// `/calibration` channel; the rerun solves nothing.
#[test]
fn run_calibrates_and_logs_the_fit() {
    let dir = tempfile::tempdir().unwrap();
    let study = Path::new(env!("CARGO_MANIFEST_DIR")).join("studies/day2024_knee_calibrate.study");
    let study = study.to_str().unwrap();
    let (ok, out, err) = arthro(dir.path(), &["run", "--quiet", study]);
    assert!(ok, "{out}\n{err}");
    let line = out
        .lines()
        .find(|l| l.contains("specimen.knee.bone_k = "))
        .expect("fitted value line");
    let k: f64 = line
        .split("= ")
        .nth(1)
        .and_then(|v| v.split_whitespace().next())
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("{line}"));
    assert!((k - 150.0).abs() < 0.75, "{line}");
    assert!(out.contains("(converged)"), "{out}");
    let json = out
        .lines()
        .find_map(|l| l.strip_prefix("calibration: "))
        .expect("calibration file line");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join(json)).unwrap()).unwrap();
    assert_eq!(v["parameters"][0], "specimen.knee.bone_k");
    assert!(v["trajectory"].as_array().unwrap().len() >= 10);
    let log = out
        .lines()
        .find_map(|l| l.strip_prefix("run log: "))
        .unwrap()
        .to_string();
    let msgs = arthro::record::read_mcap(&dir.path().join(&log)).unwrap();
    let cal: Vec<_> = msgs.iter().filter(|m| m.topic == "/calibration").collect();
    assert_eq!(cal.len(), 1);
    assert_eq!(cal[0].body, v);

    let (ok, again, err) = arthro(dir.path(), &["run", "--quiet", study]);
    assert!(ok, "{again}\n{err}");
    assert!(again.contains("stages: 6 hit"), "{again}");
    assert!(again.contains("; 0 stages computed"), "{again}");
}

/// `diagnose` writes its answer on the `/diagnosis` channel of a log (on
/// the DEA forward model: the study's FE cases take minutes each).
#[test]
fn diagnose_writes_a_diagnosis_log() {
    let dir = tempfile::tempdir().unwrap();
    let study = Path::new(env!("CARGO_MANIFEST_DIR")).join("studies/day2024_knee.study");
    let study = study.to_str().unwrap();
    let (ok, out, err) = arthro(
        dir.path(),
        &[
            "synthesize",
            study,
            "--effect",
            "sensor_averaging",
            "--params",
            "0.95",
            "--out",
            "m.json",
        ],
    );
    assert!(ok, "{out}\n{err}");
    let (ok, out, err) = arthro(
        dir.path(),
        &[
            "diagnose",
            study,
            "--measured",
            "m.json",
            "--only",
            "sensor_averaging,bone_modulus_scale",
            "--forward",
            "dea",
        ],
    );
    assert!(ok, "{out}\n{err}");
    let log = out
        .lines()
        .find_map(|l| l.strip_prefix("diagnosis log: "))
        .expect("diagnosis log line")
        .to_string();
    assert!(log.ends_with("-diagnosis.mcap"), "{log}");
    let msgs = arthro::record::read_mcap(&dir.path().join(&log)).unwrap();
    let d = msgs
        .iter()
        .find(|m| m.topic == "/diagnosis")
        .expect("a /diagnosis message");
    assert_eq!(d.body["winner"], "sensor_averaging");
    assert_eq!(d.body["study"], "day2024_knee");
    assert_eq!(d.body["candidates"].as_array().unwrap().len(), 2);
}

/// An export needs meshes, not solves: on an empty cache `export` meshes
/// the hip cases and writes their decks without solving any case (no
/// `solve` entries in the cache), and says why the knee cases (meshed
/// inside their solve) have nothing to export.
#[test]
fn export_meshes_without_solving() {
    let dir = tempfile::tempdir().unwrap();
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let hip = root.join("studies/anderson2010_hip_coarse.study");
    let (ok, out, err) = arthro(
        dir.path(),
        &[
            "export",
            hip.to_str().unwrap(),
            "--inp",
            "inp",
            "--vtu",
            "vtu",
            "-q",
            "--only",
            "*/walking",
        ],
    );
    assert!(ok, "{out}{err}");
    for case in ["ssm", "model1", "rigid", "smoothed", "sphere", "conchoid"] {
        assert!(
            dir.path().join(format!("inp/{case}_walking.inp")).is_file(),
            "{out}{err}"
        );
        assert!(dir.path().join(format!("vtu/{case}.vtu")).is_file());
    }
    let cache = dir.path().join(".arthro/cache");
    assert!(cache.join("mesh").is_dir());
    assert!(!cache.join("solve").exists(), "an export solved a case");

    let knee = root.join("studies/day2024_knee.study");
    let (ok, out, err) = arthro(
        dir.path(),
        &["export", knee.to_str().unwrap(), "--inp", "knee", "-q"],
    );
    assert!(ok, "{out}{err}");
    assert!(
        err.contains("skipped intact/") && err.contains("mesh inside their solve stage"),
        "{err}"
    );
    assert!(
        !cache.join("solve").exists(),
        "an export solved a knee case"
    );
}

/// `arthro check` prints the forward model a diagnosis of a knee study
/// uses and where it comes from; a bad `--forward` is refused by name.
#[test]
fn check_prints_the_diagnosis_forward_model() {
    let dir = tempfile::tempdir().unwrap();
    let knee = "study s {}\n\
         material c = neo_hookean { G = 1.37 MPa, K = 16.67 MPa }\n\
         specimen x = synthetic_knee { cartilage = c }\n\
         variant v = intact\n\
         load l = axial { force = 500 N }\n";
    std::fs::write(dir.path().join("a.study"), knee).unwrap();
    std::fs::write(
        dir.path().join("b.study"),
        format!("{knee}diagnosis {{ forward = dea }}\n"),
    )
    .unwrap();
    let (ok, out, err) = arthro(dir.path(), &["check", "a.study", "b.study"]);
    assert!(ok, "{out}\n{err}");
    let lines: Vec<&str> = out
        .lines()
        .filter_map(|l| l.trim().strip_prefix("diagnosis: "))
        .collect();
    assert_eq!(
        lines,
        [
            "forward model fe (the study's solver method; `diagnosis { forward = fe | dea }` or `--forward` choose)",
            "forward model dea (diagnosis { forward = dea })",
        ],
        "{out}"
    );
    let (ok, _, err) = arthro(
        dir.path(),
        &[
            "diagnose",
            "b.study",
            "--measured",
            "m.json",
            "--forward",
            "fem",
        ],
    );
    assert!(!ok);
    assert!(
        err.contains("`fem` is not a forward model (expected fe or dea)"),
        "{err}"
    );
}
