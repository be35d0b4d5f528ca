//! The run outputs read by the clients their users open them with, not by
//! arthro's own readers:
//! - every MCAP log of a run, read with the official `mcap` Python package
//!   (indexed and streamed, CRCs checked, each message against its channel's
//!   JSON schema), its `foxglove.SceneUpdate` and `foxglove.Grid` messages
//!   validated against Foxglove's published JSON schemas (vendored in
//!   `assets/foxglove/`, MIT, see the README there) with the `jsonschema`
//!   package: `tests/clients/read_mcap.py`;
//! - every `.vtu` (and the `.pvd` listing them), read with VTK's own
//!   `vtkXMLUnstructuredGridReader` (Debian's `python3-vtk9`), any VTK error
//!   or warning failing: `tests/clients/read_vtu.py`.
//!
//! The runs are cheap: the block compression study (0.4 s), one knee DEA
//! case (about 1 s) and one hip mesh export (about 7 s, meshes only; the
//! hip runs that carry a `SceneUpdate` take minutes, so the scene goes into
//! a log written here with the same functions the CLI uses).
//!
//! `.ci/run` installs the clients. When one is missing the test fails under
//! CI=true and otherwise prints why it skipped.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

use arthro::record::{self, foxglove};
use serde_json::Value;

fn manifest() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// A Python interpreter that imports all of `modules`: `$ARTHRO_PYTHON`,
/// else `python3` on PATH, else Debian's `/usr/bin/python3` (where
/// `python3-vtk9` installs). `None` (after printing why) when there is
/// none outside CI; a panic with the install hint under CI=true.
fn python_with(modules: &[&str], install: &str) -> Option<PathBuf> {
    let mut candidates: Vec<PathBuf> = Vec::new();
    if let Some(p) = std::env::var_os("ARTHRO_PYTHON") {
        candidates.push(p.into());
    }
    candidates.push("python3".into());
    candidates.push("/usr/bin/python3".into());
    let probe = format!("import {}", modules.join(", "));
    for py in candidates {
        let ok = Command::new(&py)
            .args(["-c", &probe])
            .output()
            .map(|o| o.status.success())
            .unwrap_or(false);
        if ok {
            return Some(py);
        }
    }
    let why = format!(
        "no Python with `{}` (tried $ARTHRO_PYTHON, python3, /usr/bin/python3); install: {install}",
        modules.join("`, `")
    );
    if std::env::var("CI").map(|v| v == "true").unwrap_or(false) {
        panic!("{why} (CI=true: .ci/run installs it)");
    }
    eprintln!("skipped: {why}");
    None
}

fn arthro(dir: &Path, args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_arthro"))
        .current_dir(dir)
        .args(args)
        .output()
        .unwrap();
    let (stdout, stderr) = (
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr),
    );
    assert!(out.status.success(), "arthro {args:?}:\n{stdout}\n{stderr}");
    stdout.to_string()
}

/// The outputs of the cheap runs, made once for all tests of this file:
/// the block compression study, one knee DEA case (its log carries a
/// `foxglove.Grid`; it writes a `.pvd` of `.vtu`s) and the meshes of one
/// hip case (`export --vtu`).
fn outputs() -> &'static Path {
    static DIR: OnceLock<tempfile::TempDir> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let study = |name: &str| {
            manifest()
                .join("studies")
                .join(name)
                .to_str()
                .unwrap()
                .to_string()
        };
        arthro(
            dir.path(),
            &["run", "--quiet", &study("block_compression.study")],
        );
        arthro(
            dir.path(),
            &[
                "run",
                "--quiet",
                "--only",
                "intact/flex0*",
                &study("day2024_knee_dea.study"),
            ],
        );
        arthro(
            dir.path(),
            &[
                "export",
                "--quiet",
                "--vtu",
                "hip-meshes",
                "--only",
                "ssm/walking",
                &study("anderson2010_hip_coarse.study"),
            ],
        );
        dir
    })
    .path()
}

/// Every file under `dir` whose name ends with `suffix`, sorted.
fn files(dir: &Path, suffix: &str) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut todo = vec![dir.to_path_buf()];
    while let Some(d) = todo.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                if p.file_name().is_some_and(|n| n != ".arthro") {
                    todo.push(p);
                }
            } else if p.to_string_lossy().ends_with(suffix) {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

/// Run a client script; its JSON summary on success, else the error line.
fn client(py: &Path, script: &str, args: &[&Path]) -> Result<Value, String> {
    let out = Command::new(py)
        .arg(manifest().join("tests/clients").join(script))
        .args(args)
        .output()
        .unwrap();
    if !out.status.success() {
        return Err(String::from_utf8_lossy(&out.stderr).to_string());
    }
    Ok(serde_json::from_slice(&out.stdout).expect("the client prints JSON"))
}

fn foxglove_schemas() -> PathBuf {
    manifest().join("assets/foxglove")
}

/// A pressure-coloured spherical cap (a small stand-in for a hip's
/// acetabular surface) as the CLI logs it: one `foxglove.SceneUpdate`.
fn scene_log(dir: &Path) -> PathBuf {
    let (rings, segs, r) = (6, 16, 0.025);
    let mut vertices = vec![[0.0, 0.0, r]];
    for i in 1..=rings {
        let th = 1.2 * i as f64 / rings as f64;
        for j in 0..segs {
            let ph = std::f64::consts::TAU * j as f64 / segs as f64;
            vertices.push([
                r * th.sin() * ph.cos(),
                r * th.sin() * ph.sin(),
                r * th.cos(),
            ]);
        }
    }
    let mut triangles = Vec::new();
    for j in 0..segs {
        triangles.push([0, 1 + j, 1 + (j + 1) % segs]);
    }
    for i in 1..rings {
        let (a, b) = (1 + (i - 1) * segs, 1 + i * segs);
        for j in 0..segs {
            let j1 = (j + 1) % segs;
            triangles.push([a + j, b + j, b + j1]);
            triangles.push([a + j, b + j1, a + j1]);
        }
    }
    let values: Vec<f64> = vertices
        .iter()
        .map(|p| (4e6 * (1.0 - (p[0] / r).powi(2) * 4.0)).max(0.0))
        .collect();
    let scene =
        foxglove::scene_update("ssm/walking", "pelvis", &vertices, &triangles, &values, 4e6);
    let path = dir.join("scene.mcap");
    record::write_mcap(&path, &[(foxglove::SCENE_TOPIC.to_string(), scene)]).unwrap();
    path
}

#[test]
fn every_mcap_log_reads_in_the_mcap_python_package_and_foxglove_messages_meet_foxglove_schemas() {
    let Some(py) = python_with(&["mcap", "jsonschema"], "pip install mcap jsonschema") else {
        return;
    };
    let dir = outputs();
    let scene_dir = tempfile::tempdir().unwrap();
    let mut logs = files(dir, ".mcap");
    assert_eq!(logs.len(), 2, "one log per run: {logs:?}");
    logs.push(scene_log(scene_dir.path()));
    let schemas = foxglove_schemas();
    let mut argv: Vec<&Path> = vec![&schemas];
    argv.extend(logs.iter().map(PathBuf::as_path));
    let summary = client(&py, "read_mcap.py", &argv).unwrap_or_else(|e| panic!("{e}"));
    let mut foxglove_seen = std::collections::BTreeMap::<String, u64>::new();
    for log in &logs {
        let got = &summary[log.to_str().unwrap()];
        // The Python reader sees exactly the messages arthro's reader sees.
        let ours = record::read_mcap(log).unwrap();
        assert_eq!(got["messages"], ours.len(), "{}", log.display());
        for m in &ours {
            assert!(
                got["topics"][&m.topic].as_u64().unwrap_or(0) > 0,
                "{}",
                m.topic
            );
        }
        for (name, n) in got["foxglove"].as_object().unwrap() {
            *foxglove_seen.entry(name.clone()).or_default() += n.as_u64().unwrap();
        }
    }
    assert_eq!(
        foxglove_seen.get(foxglove::GRID_NAME),
        Some(&1),
        "{summary}"
    );
    assert_eq!(
        foxglove_seen.get(foxglove::SCENE_UPDATE_NAME),
        Some(&1),
        "{summary}"
    );
}

/// The checks bite: a `foxglove.Grid` that its channel's (permissive)
/// schema accepts but Foxglove's published one does not (a negative column
/// count) fails, and so does a message that is not strict JSON.
#[test]
fn the_mcap_check_rejects_a_message_foxglove_would_refuse() {
    let Some(py) = python_with(&["mcap", "jsonschema"], "pip install mcap jsonschema") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let write = |name: &str, body: &[u8]| -> PathBuf {
        let path = dir.path().join(name);
        let file = std::io::BufWriter::new(std::fs::File::create(&path).unwrap());
        let mut w = mcap::Writer::new(file).unwrap();
        let schema = w
            .add_schema(foxglove::GRID_NAME, "jsonschema", br#"{"type": "object"}"#)
            .unwrap();
        let channel = w
            .add_channel(schema, foxglove::GRID_TOPIC, "json", &Default::default())
            .unwrap();
        w.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: channel,
                sequence: 0,
                log_time: 0,
                publish_time: 0,
            },
            body,
        )
        .unwrap();
        w.finish().unwrap();
        std::io::Write::flush(&mut w.into_inner()).unwrap();
        path
    };
    let mut grid = foxglove::grid("tibia", 2, 2, 1e-3, [0.0; 3], &[1.0, 2.0, 3.0, 4.0]);
    let good = write("good.mcap", grid.to_string().as_bytes());
    grid["column_count"] = (-2).into();
    let negative = write("negative.mcap", grid.to_string().as_bytes());
    let nan = write("nan.mcap", br#"{"column_count": NaN}"#);
    let schemas = foxglove_schemas();
    client(&py, "read_mcap.py", &[&schemas, &good]).unwrap();
    let err = client(&py, "read_mcap.py", &[&schemas, &negative]).unwrap_err();
    assert!(
        err.contains("fails Foxglove's foxglove.Grid at column_count"),
        "{err}"
    );
    let err = client(&py, "read_mcap.py", &[&schemas, &nan]).unwrap_err();
    assert!(err.contains("non-standard JSON constant NaN"), "{err}");
}

#[test]
fn every_vtu_reads_in_vtk() {
    let Some(py) = python_with(&["vtkmodules.vtkIOXML"], "apt-get install python3-vtk9") else {
        return;
    };
    let dir = outputs();
    let pvds = files(dir, ".pvd");
    let vtus = files(dir, ".vtu");
    assert_eq!(pvds.len(), 1, "the knee run's collection: {pvds:?}");
    assert_eq!(vtus.len(), 2, "one knee case, one hip mesh: {vtus:?}");
    let args: Vec<&Path> = pvds.iter().chain(&vtus).map(PathBuf::as_path).collect();
    let summary = client(&py, "read_vtu.py", &args).unwrap_or_else(|e| panic!("{e}"));
    let knee = &summary[pvds[0].to_str().unwrap()]["datasets"];
    assert_eq!(knee.as_array().unwrap().len(), 1, "{knee}");
    assert_eq!(knee[0]["name"], "intact/flex0");
    assert_eq!(knee[0]["cell_types"], serde_json::json!([5]), "triangles");
    assert_eq!(knee[0]["point_data"]["pressure_mpa"]["components"], 1);
    // the run's figures beside them, each as PNG and SVG
    for name in ["knee-maps", "knee-areas"] {
        for ext in ["png", "svg"] {
            let found = files(dir, &format!("-{name}.{ext}"));
            assert_eq!(found.len(), 1, "{name}.{ext}: {found:?}");
            assert!(std::fs::metadata(&found[0]).unwrap().len() > 1000);
        }
    }
    let hip = vtus
        .iter()
        .find(|p| p.to_string_lossy().contains("hip-meshes"))
        .unwrap();
    let hip = &summary[hip.to_str().unwrap()];
    assert_eq!(hip["cell_types"], serde_json::json!([12]), "hexahedra");
    assert_eq!(hip["cell_data"]["part"]["type"], "int");
    assert!(hip["cells"].as_u64().unwrap() > 1000, "{hip}");
}

/// What VTK reads back is what arthro wrote, bit for bit: coordinates,
/// connectivity, a scalar and a vector point field, the part ids.
#[test]
fn vtk_reads_back_the_values_written() {
    use arthro::mesh::vtu::{Surface, write_surface_vtu};
    let Some(py) = python_with(&["vtkmodules.vtkIOXML"], "apt-get install python3-vtk9") else {
        return;
    };
    let surface = Surface {
        points: vec![
            [0.0, 0.0, 0.0],
            [1.0 / 3.0, -0.0, 1e-300],
            [1.0, 1.0, -2.5e7],
            [std::f64::consts::PI, 1.0, 0.5],
        ],
        triangles: vec![[0, 1, 2], [0, 2, 3]],
        part: vec![3, -1],
    };
    let pressure = [0.1, 2.0 / 3.0, 5e-324, 1e300];
    let displacement: Vec<f64> = (0..12).map(|i| (i as f64).sqrt() * 1e-3).collect();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("surface.vtu");
    let mut file = std::fs::File::create(&path).unwrap();
    write_surface_vtu(
        &mut file,
        &surface,
        &[
            ("pressure_mpa", &pressure),
            ("displacement_mm", &displacement),
        ],
        &[("area_mm2", &[0.25, 0.75])],
    )
    .unwrap();
    drop(file);
    let summary = client(&py, "read_vtu.py", &[Path::new("--values"), &path])
        .unwrap_or_else(|e| panic!("{e}"));
    let got = &summary[path.to_str().unwrap()];
    let numbers = |v: &Value| -> Vec<f64> {
        v.as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect()
    };
    let flat: Vec<f64> = surface.points.iter().flatten().copied().collect();
    let same = |a: &[f64], b: &[f64]| {
        a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
    };
    assert!(same(&numbers(&got["coordinates"]), &flat), "{got}");
    assert_eq!(
        got["connectivity"],
        serde_json::json!([[0, 1, 2], [0, 2, 3]])
    );
    let pd = &got["point_data"];
    assert!(
        same(&numbers(&pd["pressure_mpa"]["values"]), &pressure),
        "{pd}"
    );
    assert_eq!(pd["displacement_mm"]["components"], 3);
    assert!(same(
        &numbers(&pd["displacement_mm"]["values"]),
        &displacement
    ));
    let cd = &got["cell_data"];
    assert!(same(&numbers(&cd["part"]["values"]), &[3.0, -1.0]), "{cd}");
    assert!(
        same(&numbers(&cd["area_mm2"]["values"]), &[0.25, 0.75]),
        "{cd}"
    );
}
