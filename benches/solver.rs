//! Benchmark: thin cartilage-on-bone slabs of about 10k, 40k and 100k
//! hexahedra (2 bone + 2 cartilage element layers), compressed by a
//! prescribed top displacement (−0.2 mm on 2 mm cartilage), bottom fixed.
//! Cartilage: uncoupled neo-Hookean G = 1.37, K = 16.67 MPa; bone: St
//! Venant–Kirchhoff E = 500 MPa, ν = 0.3; fully integrated C3D8-equivalent
//! elements so that CalculiX solves the identical problem.
//! Reports time per phase (assembly, symbolic, numeric, solve, predictor,
//! line search), Newton iterations, and the same model through `ccx`
//! (if on PATH) with the time ratio and the displacement agreement.
//!
//! Run: `CARGO_TARGET_DIR=/work/target-fe cargo bench --bench solver`
//! Env: `ARTHRO_BENCH_SIZES=10000,40000` to choose sizes,
//! `ARTHRO_BENCH_NO_CCX=1` to skip CalculiX, `ARTHRO_BENCH_FACTOR_THREADS=2`
//! for `Par::rayon(2)` in the numeric factorisation, `ARTHRO_BENCH_ORDERING=amd`
//! for AMD instead of the default geometric nested dissection, `ARTHRO_BENCH_CCX_TIMEOUT` (s, default 1800).

use std::process::Command;
use std::time::{Duration, Instant};

use arthro::fe::export::{InpOptions, read_dat_displacements, write_inp_with};
use arthro::fe::mesh::BoxMesh;
use arthro::fe::{
    ElementBlock, Formulation, Material, Model, PrescribedDisplacement, SolverSettings, solve,
};

fn slab(n: usize) -> (Model, usize) {
    let mesh = BoxMesh::new([n, n, 4], [40.0, 40.0, 4.0]);
    let (mut bone, mut cart) = (Vec::new(), Vec::new());
    for k in 0..4 {
        for j in 0..n {
            for i in 0..n {
                let e = mesh.elements[mesh.element(i, j, k)];
                if k < 2 { bone.push(e) } else { cart.push(e) }
            }
        }
    }
    let mut m = Model {
        nodes: mesh.nodes.clone(),
        blocks: vec![
            ElementBlock {
                name: "bone".into(),
                elements: bone,
                material: Material::StVenantKirchhoff {
                    youngs_modulus: 500.0,
                    poisson_ratio: 0.3,
                },
                formulation: Formulation::Displacement,
                modulus_scale: None,
            },
            ElementBlock {
                name: "cartilage".into(),
                elements: cart,
                material: Material::NeoHookeanUncoupled {
                    shear_modulus: 1.37,
                    bulk_modulus: 16.67,
                },
                formulation: Formulation::Displacement,
                modulus_scale: None,
            },
        ],
        ..Default::default()
    };
    for a in mesh.nodes_where(2, 0.0) {
        m.fix_node(a);
    }
    for a in mesh.nodes_where(2, 4.0) {
        m.prescribed.push(PrescribedDisplacement {
            node: a,
            component: 2,
            value: -0.2,
        });
    }
    (m, 4 * n * n)
}

struct CcxResult {
    seconds: f64,
    increments: usize,
    iterations: usize,
    u: Vec<[f64; 3]>,
}

fn run_ccx(model: &Model, timeout: Duration) -> Result<CcxResult, String> {
    let dir = tempfile::tempdir().map_err(|e| e.to_string())?;
    let mut f = std::fs::File::create(dir.path().join("job.inp")).map_err(|e| e.to_string())?;
    let opt = InpOptions {
        initial_increment: 1.0,
        min_increment: 1e-5,
        max_increment: 1.0,
        ..InpOptions::default()
    };
    write_inp_with(model, &opt, &mut f).map_err(|e| e.to_string())?;
    drop(f);
    let t = Instant::now();
    let mut child = Command::new("ccx")
        .arg("-i")
        .arg("job")
        .current_dir(dir.path())
        .env("OMP_NUM_THREADS", "2")
        .env("CCX_NPROC_EQUATION_SOLVER", "2")
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .map_err(|e| e.to_string())?;
    loop {
        if let Some(st) = child.try_wait().map_err(|e| e.to_string())? {
            if !st.success() {
                return Err(format!("ccx exit {st}"));
            }
            break;
        }
        if t.elapsed() > timeout {
            let _ = child.kill();
            let _ = child.wait();
            return Err(format!("ccx timed out after {} s", timeout.as_secs()));
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    let seconds = t.elapsed().as_secs_f64();
    let dat = std::fs::read_to_string(dir.path().join("job.dat")).map_err(|e| e.to_string())?;
    let sta = std::fs::read_to_string(dir.path().join("job.sta")).unwrap_or_default();
    let (mut increments, mut iterations) = (0, 0);
    for line in sta.lines() {
        let f: Vec<&str> = line.split_whitespace().collect();
        if f.len() >= 5 && f[0].parse::<usize>().is_ok() && f[1].parse::<usize>().is_ok() {
            increments += 1;
            iterations += f[3].parse::<usize>().unwrap_or(0);
        }
    }
    let mut u = vec![[f64::NAN; 3]; model.nodes.len()];
    for (id, v) in read_dat_displacements(&dat).map_err(|e| e.to_string())? {
        if id >= 1 && id <= u.len() {
            u[id - 1] = v;
        }
    }
    Ok(CcxResult {
        seconds,
        increments,
        iterations,
        u,
    })
}

fn main() {
    let sizes: Vec<usize> = std::env::var("ARTHRO_BENCH_SIZES")
        .unwrap_or_else(|_| "10000,40000,100000".into())
        .split(',')
        .filter_map(|s| s.trim().parse().ok())
        .collect();
    let no_ccx = std::env::var("ARTHRO_BENCH_NO_CCX").is_ok()
        || Command::new("ccx").arg("-v").output().is_err();
    let timeout = Duration::from_secs(
        std::env::var("ARTHRO_BENCH_CCX_TIMEOUT")
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(1800),
    );
    let factor_threads: usize = std::env::var("ARTHRO_BENCH_FACTOR_THREADS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1);
    let ordering = if std::env::var("ARTHRO_BENCH_ORDERING").is_ok_and(|v| v == "amd") {
        arthro::fe::Ordering::Amd
    } else {
        arthro::fe::Ordering::NestedDissection
    };
    println!(
        "factor_threads = {factor_threads}, ordering = {ordering:?}, rayon threads = {}",
        rayon::current_num_threads()
    );
    println!(
        "| elements | dofs | newton its | steps | assembly s | pattern s | symbolic s | numeric s | solve s | predictor s (incl. first pattern+symbolic) | line search s | arthro total s | ccx s | ccx incs/its | ccx/arthro | max|du|/max|u| |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for target in sizes {
        let n = ((target as f64 / 4.0).sqrt().round() as usize).max(2);
        let (model, ne) = slab(n);
        let t = Instant::now();
        let settings = SolverSettings {
            factor_threads,
            ordering,
            ..Default::default()
        };
        let sol = match solve(&model, &settings, None) {
            Ok(s) => s,
            Err(e) => {
                println!("| {ne} | arthro failed: {e} |");
                continue;
            }
        };
        let total = t.elapsed().as_secs_f64();
        let h = &sol.history;
        let sum =
            |f: fn(&arthro::fe::IterationReport) -> f64| h.iterations.iter().map(f).sum::<f64>();
        let dofs = 3 * model.nodes.len() - model.prescribed.len();
        let (ccx_s, ccx_it, ratio, agree) = if no_ccx {
            (
                "-".to_string(),
                "-".to_string(),
                "-".to_string(),
                "-".to_string(),
            )
        } else {
            match run_ccx(&model, timeout) {
                Ok(c) => {
                    let (mut um, mut dm) = (0.0f64, 0.0f64);
                    for (a, b) in sol.displacements.iter().zip(&c.u) {
                        um = um.max((b[0] * b[0] + b[1] * b[1] + b[2] * b[2]).sqrt());
                        dm = dm.max(
                            ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2))
                                .sqrt(),
                        );
                    }
                    (
                        format!("{:.2}", c.seconds),
                        format!("{}/{}", c.increments, c.iterations),
                        format!("{:.2}", c.seconds / total),
                        format!("{:.1e}", dm / um),
                    )
                }
                Err(e) => (e, "-".into(), "-".into(), "-".into()),
            }
        };
        println!(
            "| {ne} | {dofs} | {} | {} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {total:.2} | {ccx_s} | {ccx_it} | {ratio} | {agree} |",
            h.iterations.len(),
            h.steps.len(),
            sum(|r| r.t_assembly),
            h.t_pattern,
            h.t_symbolic,
            sum(|r| r.t_numeric),
            sum(|r| r.t_solve),
            h.t_predictor,
            h.t_line_search,
        );
    }
}
