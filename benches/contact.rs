//! Contact benchmark suite: the peers' sphere-on-layer problem
//! (`reference/peers.md`), the same problem near-incompressible
//! (K = 1000 G = 13,600 MPa), the hip's SSM walking case (coarse, and at the
//! paper's density on request) and one knee case, each solved through
//! arthro's library API. The indentation problems are the cases of
//! `studies/bench_indentation.study` (penalty per current area, as the
//! peers), or one setting changed from one of them (named below).
//!
//! CalculiX in the same run: for the public benchmark (`peers_20`,
//! `peers_40`) the child process also writes the case's CalculiX deck (the
//! one `arthro export --inp` writes) and runs `ccx` on it with as many
//! threads as arthro has, and the table gives ccx's time, its answer and
//! the time ratio ccx / arthro. `ARTHRO_BENCH_CCX=0` skips ccx; a missing
//! `ccx` is reported and skipped.
//!
//! For each problem: Newton iterations, load increments tried, factorisations
//! (and tangents re-assembled projected), time per phase (assembly, symbolic
//! and numeric factorisation, triangular solves with the Krylov
//! corrections, line search, predictor), peak resident memory, and the
//! answer (indentation, contact area, peak pressure, contact force). Every
//! problem runs in a child process of this binary, so its peak memory is
//! its own.
//!
//! Run: `cargo bench --bench contact` (about 10 minutes on 2 cores).
//! Env: `ARTHRO_BENCH=name,name` picks problems (default: all but
//! `hip_full`), `ARTHRO_BENCH_JSON=path` where the results go (default
//! `target/bench/contact.json`), `RAYON_NUM_THREADS=1` for one core.

use std::process::Command;
use std::time::Instant;

use arthro::contact::indentation::Indentation;
use arthro::contact::{GroundingSpring, NodeToSegment, PenaltyArea};
use arthro::fe::{Contribution, SolveHistory, solve_with};
use serde_json::{Value, json};

/// (name, what it is).
const PROBLEMS: &[(&str, &str)] = &[
    ("peers_20", "peers' benchmark 20x20x4, nu = 0.49"),
    ("peers_40", "peers' benchmark 40x40x6, nu = 0.49"),
    (
        "peers_40_reference",
        "peers' benchmark 40x40x6, penalty per reference area (arthro's nominal pressure)",
    ),
    ("ni_20", "near-incompressible 20x20x4, K/G = 1000"),
    (
        "ni_20_plain",
        "the same, plain force control with default Newton settings",
    ),
    ("ni_40", "near-incompressible 40x40x6, K/G = 1000"),
    ("ni_40x12", "near-incompressible 40x40x12, K/G = 1000"),
    ("hip_coarse", "hip SSM walking, coarse (3 mm)"),
    ("hip_full", "hip SSM walking, paper density (1.05 mm)"),
    ("knee", "knee intact 0 deg, rigid bones"),
];

fn phases(h: &SolveHistory) -> Value {
    let sum = |f: fn(&arthro::fe::IterationReport) -> f64| h.iterations.iter().map(f).sum::<f64>();
    json!({
        "newton_iterations": h.iterations.len(),
        "increments": h.steps.len(),
        "failed_increments": h.steps.iter().filter(|s| !s.converged).count(),
        "factorisations": h.numeric_factorizations,
        "projected_tangents": h.projected_tangents,
        "factor_entries": h.factor_entries,
        "t_assembly": sum(|r| r.t_assembly),
        "t_factorisation": sum(|r| r.t_numeric) + h.t_symbolic,
        "t_solve": sum(|r| r.t_solve),
        "t_line_search": h.t_line_search,
        "t_predictor": h.t_predictor,
    })
}

/// The problem of case `name` of the bundled benchmark study.
fn bench_case(name: &str) -> Indentation {
    let root = env!("CARGO_MANIFEST_DIR");
    let src = std::fs::read_to_string(format!("{root}/studies/bench_indentation.study")).unwrap();
    let study = arthro::study::check_source(&src).expect("the study checks");
    let case = arthro::study::expand(&study)
        .expect("the study expands")
        .into_iter()
        .find(|c| c.name == name)
        .unwrap_or_else(|| panic!("no case {name}"));
    arthro::specimen::indentation::problem(&case).expect("an indentation case")
}

/// Problems solved by CalculiX too (the public benchmark).
const CCX_PROBLEMS: &[&str] = &["peers_20", "peers_40"];

fn indentation(name: &str) -> Value {
    let p = match name {
        "peers_20" => bench_case("peers20/quarter/push"),
        "peers_40" => bench_case("peers40/quarter/push"),
        "peers_40_reference" => Indentation {
            penalty_area: PenaltyArea::Reference,
            ..bench_case("peers40/quarter/push")
        },
        "ni_20" => bench_case("ni20/quarter/push"),
        "ni_20_plain" => Indentation {
            settings: arthro::fe::SolverSettings::default(),
            approach: None,
            ..bench_case("ni20/quarter/push")
        },
        "ni_40" => bench_case("ni40/quarter/push"),
        "ni_40x12" => {
            let mut p = bench_case("ni40/quarter/push");
            p.elements[2] = 12;
            p
        }
        _ => unreachable!(),
    };
    let r = p.solve(None).expect("indentation solve");
    let mut v = phases(&r.history);
    v["seconds"] = json!(r.seconds);
    v["equations"] = json!(r.equations);
    v["answer"] = json!({
        "indentation_mm": r.indentation,
        "contact_force_n": r.contact_force,
        "nodal_area_mm2": r.nodal_area,
        "facet_area_mm2": r.facet_area,
        "peak_pressure_mpa": r.peak_pressure,
        "facet_peak_pressure_mpa": r.facet_peak_pressure,
    });
    let ccx_wanted = std::env::var("ARTHRO_BENCH_CCX").map_or(true, |v| v != "0");
    if ccx_wanted && CCX_PROBLEMS.contains(&name) {
        match calculix(&p) {
            Ok(c) => {
                v["ccx_ratio"] = json!(c["seconds"].as_f64().unwrap_or(f64::NAN) / r.seconds);
                v["ccx"] = c;
            }
            Err(e) => eprintln!("{name}: ccx not run: {e}"),
        }
    }
    v
}

/// CalculiX on the problem's deck, with as many threads as arthro's pool:
/// wall time, increments and answer.
fn calculix(p: &Indentation) -> Result<Value, String> {
    let threads = std::env::var("RAYON_NUM_THREADS")
        .ok()
        .and_then(|t| t.parse::<usize>().ok())
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let dir = std::env::temp_dir().join(format!("arthro-bench-ccx-{}", std::process::id()));
    std::fs::create_dir_all(&dir).map_err(|e| e.to_string())?;
    let mut deck = Vec::new();
    let read = p.write_ccx_deck(&mut deck).map_err(|e| e.to_string())?;
    std::fs::write(dir.join("job.inp"), &deck).map_err(|e| e.to_string())?;
    let t0 = Instant::now();
    let out = Command::new("ccx")
        .args(["-i", "job"])
        .current_dir(&dir)
        .env("OMP_NUM_THREADS", threads.to_string())
        .env("CCX_NPROC_EQUATION_SOLVER", threads.to_string())
        .output()
        .map_err(|e| format!("ccx: {e}"))?;
    let seconds = t0.elapsed().as_secs_f64();
    let log = String::from_utf8_lossy(&out.stdout).to_string();
    let dat = std::fs::read_to_string(dir.join("job.dat")).unwrap_or_default();
    let _ = std::fs::remove_dir_all(&dir);
    if !out.status.success() || !log.contains("Job finished") {
        return Err(format!("ccx failed: {}", log.lines().last().unwrap_or("")));
    }
    let r = read.read(&dat).map_err(|e| e.to_string())?;
    let count = |what: &str, and: &str| {
        log.lines()
            .filter(|l| l.trim_start().starts_with(what) && l.contains(and))
            .count()
    };
    Ok(json!({
        "seconds": seconds,
        "threads": threads,
        "increment_attempts": count("increment ", "attempt"),
        "iterations": count("iteration ", ""),
        "indentation_mm": r.indentation,
        "peak_pressure_mpa": r.peak_pressure,
    }))
}

fn hip(study: &str) -> Value {
    let root = env!("CARGO_MANIFEST_DIR");
    let src = std::fs::read_to_string(format!("{root}/{study}")).unwrap();
    let study = arthro::study::check_source(&src).expect("the study checks");
    let case = arthro::study::expand(&study)
        .expect("the study expands")
        .into_iter()
        .find(|c| c.name == "ssm/walking")
        .expect("ssm/walking");
    let up = arthro::specimen::hip::hip_mesh_payload(&case).unwrap();
    let recipe = arthro::specimen::hip::hip_fe_recipe(&case).unwrap();
    let (model, slave, master) = arthro::specimen::hip::hip_fe_model(&up.mesh, &recipe).unwrap();
    // the runner's solve (`solve_hip_fe`): the same pair, seating, overlap
    // removal and spring, through the library so the history is at hand
    let params = arthro::specimen::hip::hip_contact_parameters(&recipe);
    let mut pair = NodeToSegment::new(&model, &slave, &master, &params).unwrap();
    pair.seat(&model).unwrap();
    pair.adjust_initial_overclosure(&model).unwrap();
    let spring = GroundingSpring::automatic(&model, 0, pair.node_stiffness()).unwrap();
    let extras: [&dyn Contribution; 2] = [&pair, &spring];
    let t0 = Instant::now();
    let sol = solve_with(&model, &recipe.settings, &extras, None).expect("hip solve");
    let seconds = t0.elapsed().as_secs_f64();
    let res = pair.results(&model, &sol.displacements).unwrap();
    let first = &res[0];
    let mut v = phases(&sol.history);
    v["seconds"] = json!(seconds);
    v["equations"] = json!(3 * model.nodes.len());
    let f = first.total_force;
    v["answer"] = json!({
        "peak_nodal_pressure_mpa": first.max_pressure,
        "nodal_area_mm2": first.contact_area,
        "contact_force_n": (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt(),
    });
    v
}

fn knee() -> Value {
    let r = arthro::specimen::knee::KneeRecipe {
        bone: arthro::specimen::knee::KneeBone::Rigid,
        ..Default::default()
    };
    let t0 = Instant::now();
    let p = arthro::specimen::knee::compute_knee(&r, &|_: &str| {}).expect("knee solve");
    let seconds = t0.elapsed().as_secs_f64();
    let m = &p.metrics;
    json!({
        "seconds": seconds,
        "newton_iterations": m["newton_iterations"],
        "answer": {
            "peak_pressure_mpa": m["peak_pressure"] * 1e-6,
            "contact_area_mm2": m["contact_area"] * 1e6,
            "contact_force_n": m["contact_force"],
        },
    })
}

fn peak_rss_mb() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1)?.parse::<f64>().ok())
        })
        .map_or(f64::NAN, |kb| kb / 1024.0)
}

fn run_one(name: &str) {
    let mut v = match name {
        "hip_coarse" => hip("studies/anderson2010_hip_coarse.study"),
        "hip_full" => hip("studies/anderson2010_hip.study"),
        "knee" => knee(),
        _ => indentation(name),
    };
    v["peak_memory_mb"] = json!(peak_rss_mb());
    println!("{}", serde_json::to_string(&v).unwrap());
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if let Some(i) = args.iter().position(|a| a == "--one") {
        run_one(&args[i + 1]);
        return;
    }
    let wanted: Vec<String> = match std::env::var("ARTHRO_BENCH") {
        Ok(s) => s.split(',').map(str::to_string).collect(),
        Err(_) => PROBLEMS
            .iter()
            .map(|p| p.0.to_string())
            .filter(|n| n != "hip_full")
            .collect(),
    };
    let exe = std::env::current_exe().unwrap();
    let mut rows = Vec::new();
    println!(
        "{:<18} {:>7} {:>5} {:>5} {:>5} {:>7} {:>6} {:>6} {:>6} {:>6} {:>6} {:>7} {:>6}  answer",
        "problem",
        "eqs",
        "its",
        "incr",
        "fact",
        "time s",
        "asm",
        "factor",
        "solve",
        "ls",
        "MB",
        "ccx s",
        "ratio"
    );
    for name in &wanted {
        let Some((_, what)) = PROBLEMS.iter().find(|p| p.0 == name) else {
            eprintln!("unknown problem `{name}`");
            continue;
        };
        let out = Command::new(&exe)
            .args(["--one", name])
            .output()
            .expect("run the problem");
        let line = String::from_utf8_lossy(&out.stdout);
        let Some(v) = line
            .lines()
            .rev()
            .find_map(|l| serde_json::from_str::<Value>(l).ok())
        else {
            eprintln!("{name}: failed\n{}", String::from_utf8_lossy(&out.stderr));
            continue;
        };
        let f = |k: &str| v[k].as_f64().unwrap_or(f64::NAN);
        println!(
            "{:<18} {:>7} {:>5} {:>5} {:>5} {:>7.1} {:>6.1} {:>6.1} {:>6.1} {:>6.1} {:>6.0} {:>7} {:>6}  {}{}",
            name,
            v["equations"]
                .as_u64()
                .map_or("-".into(), |n| n.to_string()),
            f("newton_iterations"),
            v["increments"]
                .as_u64()
                .map_or("-".into(), |n| n.to_string()),
            v["factorisations"]
                .as_u64()
                .map_or("-".into(), |n| n.to_string()),
            f("seconds"),
            f("t_assembly"),
            f("t_factorisation"),
            f("t_solve"),
            f("t_line_search"),
            f("peak_memory_mb"),
            v["ccx"]["seconds"]
                .as_f64()
                .map_or("-".into(), |t| format!("{t:.1}")),
            v["ccx_ratio"]
                .as_f64()
                .map_or("-".into(), |t| format!("{t:.1}")),
            v["answer"],
            if v["ccx"].is_object() {
                format!(
                    " ccx: δ {:.4} mm, peak {:.2} MPa, {} iterations in {} increment attempts",
                    v["ccx"]["indentation_mm"].as_f64().unwrap_or(f64::NAN),
                    v["ccx"]["peak_pressure_mpa"].as_f64().unwrap_or(f64::NAN),
                    v["ccx"]["iterations"],
                    v["ccx"]["increment_attempts"]
                )
            } else {
                String::new()
            }
        );
        let mut row = v.clone();
        row["problem"] = json!(name);
        row["description"] = json!(what);
        rows.push(row);
    }
    let path = std::env::var("ARTHRO_BENCH_JSON")
        .unwrap_or_else(|_| format!("{}/target/bench/contact.json", env!("CARGO_MANIFEST_DIR")));
    if let Some(dir) = std::path::Path::new(&path).parent() {
        std::fs::create_dir_all(dir).unwrap();
    }
    let doc = json!({
        "threads": std::env::var("RAYON_NUM_THREADS").unwrap_or_else(|_| "default".into()),
        "machine": std::fs::read_to_string("/proc/cpuinfo").ok().and_then(|s| s.lines().find(|l| l.starts_with("model name")).map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())),
        "cores": std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1),
        "problems": rows,
    });
    std::fs::write(&path, serde_json::to_string_pretty(&doc).unwrap() + "\n").unwrap();
    println!("written {path}");
}
