//! Contact cross-check against CalculiX (ccx 2.20, Debian `calculix-ccx`).
//!
//! Reference: the same mesh, materials, boundary conditions and contact
//! pair exported with `arthro::contact::export::write_contact_inp` and
//! solved by `ccx`: C3D8, NLGEOM, `*HYPERELASTIC, NEO HOOKE` (C10 = G/2,
//! D1 = 2/K, the same energy as arthro's `NeoHookeanUncoupled`),
//! `*CONTACT PAIR, TYPE=NODE TO SURFACE` with a LINEAR pressure–overclosure
//! law of slope K = arthro's penalty ε (σ∞ = 1e-6 ε h, negligible), i.e.
//! both codes solve the same frictionless penalty problem with the same
//! node-to-segment discretisation (see `src/contact/export.rs` for why).
//! Setup: quarter model (symmetry planes x = 0 and y = 0, both bodies).
//! A spherical-cap indenter (outer radius R = 10 mm, 3 mm thick, 3 element
//! layers, gnomonic 12 × 12 patch over 0 ≤ u, v ≤ 30°, h ≈ 0.42 mm;
//! neo-Hookean E = 2 MPa, ν = 0.3) whose apex touches a block (5 × 5 × 5 mm
//! quarter, graded hex mesh, 0.4 mm on the 2.8 mm under the contact;
//! neo-Hookean E = 1 MPa, ν = 0.3) at the origin: 1,432 elements, 2,007
//! nodes. Block bottom fixed, the cap's inner face displaced by
//! (0, 0, −0.25) mm (displacement control). Slave = cap outer faces,
//! master = block top faces, pure penalty ε = 10 E_min / h (arthro
//! default, 23.8 MPa/mm), one pass, frictionless.
//! Compared (definitions identical for both codes):
//! * peak contact pressure = the largest nodal pressure, force over the
//!   slave node's *current* area (arthro: `SlaveNodeResult::pressure`,
//!   |f_s| / a_s; ccx: CSTR "press", spring force / (¼ Σ current areas of
//!   the adjacent slave faces)). arthro's nominal pressure (force over the
//!   reference area) is printed too: it is ~1.4% lower here, because
//!   arthro's penalty acts on the reference area and ccx's on the current
//!   one — a difference in the regularisation, not in the solution;
//! * contact area = Σ A_s over slave nodes with p_s > 1% of that code's
//!   peak, A_s = ∫ N_s dA the reference tributary area (the same numbers
//!   for both codes), ×4 for the full model;
//! * total contact force = total reaction on the displaced nodes (ccx
//!   `*NODE PRINT, TOTALS=ONLY` RF), ×4;
//! * displacements: max over all nodes |u_arthro − u_ccx| / max |u_ccx|.
//!
//! Tolerances (the issue's): pressure and area within 5%, force within 5%,
//! displacements within 2%. Measured (ccx 2.20): peak +0.014%, area 0%
//! (17 nodes each), force +0.05%, displacements 0.015%.
//!
//! When `ccx` is missing the test fails if CI=true (CI installs it, see
//! `.ci/run`), otherwise it prints a skip notice and returns.
//!
//! A second, ignored test exports the coarse hip case (ssm/walking) with
//! the femur's rigid body carrying the joint force and times both codes
//! (`cargo test --release --test contact_calculix -- --ignored --nocapture`).

mod common;

use std::collections::BTreeSet;
use std::process::Command;
use std::time::Instant;

use arthro::contact::export::{ContactInpOptions, InpContactPair, write_contact_inp};
use arthro::contact::{ContactParameters, NodeToSegment};
use arthro::fe::export::{
    InpOptions, read_dat_contact_stress, read_dat_displacements, read_dat_total_force,
};
use arthro::fe::mesh::BoxMesh;
use arthro::fe::{Contribution, Formulation, Material, Model, SolverSettings, solve_with};
use common::*;

fn ccx_available() -> bool {
    let found = Command::new("ccx").arg("-v").output().is_ok();
    if !found {
        if std::env::var("CI").map(|v| v == "true").unwrap_or(false) {
            panic!(
                "CalculiX `ccx` not found on PATH but CI=true: install it with `apt-get install -y calculix-ccx`"
            );
        }
        eprintln!(
            "SKIP: CalculiX `ccx` not found on PATH; install calculix-ccx to run this cross-check"
        );
    }
    found
}

/// ccx results mapped to 0-based model nodes.
struct CcxOut {
    u: Vec<[f64; 3]>,
    pressure: Vec<f64>,
    reaction: [f64; 3],
    seconds: f64,
    log_tail: String,
}

/// Runs ccx on the deck; `Err` carries the log tail when it fails.
fn run_ccx(
    model: &Model,
    pairs: &[InpContactPair],
    opt: &ContactInpOptions,
    keep: Option<&std::path::Path>,
) -> Result<CcxOut, String> {
    let dir = tempfile::tempdir().expect("temp dir");
    let inp = dir.path().join("job.inp");
    let mut f = std::io::BufWriter::new(std::fs::File::create(&inp).expect("create inp"));
    write_contact_inp(model, pairs, opt, &mut f).expect("export");
    drop(f);
    if let Some(k) = keep {
        std::fs::copy(&inp, k).expect("keep inp");
    }
    let threads = std::env::var("CCX_THREADS").unwrap_or_else(|_| "1".into());
    let t = Instant::now();
    let out = Command::new("ccx")
        .arg("-i")
        .arg("job")
        .current_dir(dir.path())
        .env("OMP_NUM_THREADS", &threads)
        .env("CCX_NPROC_EQUATION_SOLVER", &threads)
        .output()
        .expect("run ccx");
    let seconds = t.elapsed().as_secs_f64();
    let log = String::from_utf8_lossy(&out.stdout);
    let log_tail = log
        .lines()
        .rev()
        .take(40)
        .collect::<Vec<_>>()
        .into_iter()
        .rev()
        .collect::<Vec<_>>()
        .join("\n");
    let dat = std::fs::read_to_string(dir.path().join("job.dat")).unwrap_or_default();
    if !out.status.success() || dat.is_empty() || log.contains("*ERROR") {
        let sta = std::fs::read_to_string(dir.path().join("job.sta")).unwrap_or_default();
        let reached = sta
            .lines()
            .rev()
            .find(|l| !l.contains('U') && l.split_whitespace().count() == 7)
            .and_then(|l| l.split_whitespace().nth(4))
            .unwrap_or("0");
        return Err(format!(
            "ccx failed ({}, {seconds:.1} s, last converged load factor {reached}):\n{log_tail}\n{}",
            out.status,
            String::from_utf8_lossy(&out.stderr)
        ));
    }
    let n = model.nodes.len();
    let mut u = vec![[f64::NAN; 3]; n];
    for (id, v) in read_dat_displacements(&dat).map_err(|e| e.to_string())? {
        if (1..=n).contains(&id) {
            u[id - 1] = v;
        }
    }
    let mut pressure = vec![0.0; n];
    for (id, s) in read_dat_contact_stress(&dat).map_err(|e| e.to_string())? {
        if (1..=n).contains(&id) {
            pressure[id - 1] = s[0].max(0.0);
        }
    }
    let reaction = match opt.reaction_sets.first() {
        Some((name, _)) => read_dat_total_force(&dat, name).map_err(|e| e.to_string())?,
        None => [0.0; 3],
    };
    Ok(CcxOut {
        u,
        pressure,
        reaction,
        seconds,
        log_tail,
    })
}

/// Peak pressure and area Σ A_s over nodes with p > 1% of the peak.
fn peak_and_area(p: &[f64], area: &[f64]) -> (f64, f64, usize) {
    let peak = p.iter().cloned().fold(0.0f64, f64::max);
    let mut a = 0.0;
    let mut n = 0;
    for (pi, ai) in p.iter().zip(area) {
        if *pi > 0.01 * peak {
            a += ai;
            n += 1;
        }
    }
    (peak, a, n)
}

fn neo_hooke(e: f64, nu: f64) -> Material {
    Material::NeoHookeanUncoupled {
        shear_modulus: e / (2.0 * (1.0 + nu)),
        bulk_modulus: e / (3.0 * (1.0 - 2.0 * nu)),
    }
}

#[test]
fn spherical_cap_on_block_matches_calculix() {
    if !ccx_available() {
        return;
    }
    let (r, t, n, layers, alpha, delta) = (10.0, 3.0, 12usize, 3usize, 30f64.to_radians(), 0.25);
    let (w, fine, h0) = (5.0, 2.8, 0.4);
    // block (master), block 0
    let cxy = graded(h0, fine, w, 1.4);
    let cz: Vec<f64> = graded(h0, fine, w, 1.4).iter().rev().map(|z| -z).collect();
    let base = tensor_mesh(&cxy, &cxy, &cz);
    let mut m = Model::default();
    let ob = add_block(
        &mut m,
        &base,
        "block",
        neo_hooke(1.0, 0.3),
        Formulation::Displacement,
    );
    // cap (slave), block 1: k = 0 is the outer (contact) surface, radius
    // decreasing with k, so that (i, j, k) stays right-handed
    let cap = BoxMesh::with_map([n, n, layers], |i, j, k| {
        let u = i as f64 / n as f64 * alpha;
        let v = j as f64 / n as f64 * alpha;
        let d = [u.tan(), v.tan(), -1.0];
        let l = (d[0] * d[0] + d[1] * d[1] + 1.0).sqrt();
        let rk = r - t * k as f64 / layers as f64;
        [rk * d[0] / l, rk * d[1] / l, r + rk * d[2] / l]
    });
    let oc = add_block(
        &mut m,
        &cap,
        "cap",
        neo_hooke(2.0, 0.3),
        Formulation::Displacement,
    );
    let mut done = BTreeSet::new();
    let mut bc = |m: &mut Model, node: usize, c: usize, v: f64| {
        if done.insert((node, c)) {
            prescribe(m, node, c, v);
        }
    };
    for node in nodes_at(&base, ob, 2, -w) {
        for c in 0..3 {
            bc(&mut m, node, c, 0.0);
        }
    }
    let top: Vec<usize> = (0..=n)
        .flat_map(|j| (0..=n).map(move |i| (i, j)))
        .map(|(i, j)| oc + cap.node(i, j, layers))
        .collect();
    for &node in &top {
        bc(&mut m, node, 0, 0.0);
        bc(&mut m, node, 1, 0.0);
        bc(&mut m, node, 2, -delta);
    }
    for (mesh, off) in [(&base, ob), (&cap, oc)] {
        for node in nodes_at(mesh, off, 0, 0.0) {
            bc(&mut m, node, 0, 0.0);
        }
        for node in nodes_at(mesh, off, 1, 0.0) {
            bc(&mut m, node, 1, 0.0);
        }
    }
    let slave = bottom_faces(&cap, 1, 0);
    let master = top_faces(&base, 0, 0);
    let contact =
        NodeToSegment::new(&m, &slave, &master, &ContactParameters::default()).expect("contact");
    println!(
        "model: {} nodes, {} elements, penalty ε = {:.4} MPa/mm, slave h = {:.3} mm",
        m.nodes.len(),
        m.element_count(),
        contact.penalty(),
        contact.slave_edge_length(&m)
    );

    // arthro
    let settings = SolverSettings {
        initial_step: 0.25,
        ..Default::default()
    };
    let extras: [&dyn Contribution; 1] = [&contact];
    let t0 = Instant::now();
    let sol = solve_with(&m, &settings, &extras, None).unwrap_or_else(|e| panic!("arthro: {e}"));
    let t_arthro = t0.elapsed().as_secs_f64();
    let res = contact.results(&m, &sol.displacements).expect("results");
    let res = &res[0];
    let area: Vec<f64> = res.slave.iter().map(|s| s.area).collect();
    let p_a: Vec<f64> = res.slave.iter().map(|s| s.pressure).collect();
    let p_nominal: Vec<f64> = res.slave.iter().map(|s| s.nominal_pressure).collect();
    let f_a = 4.0 * top.iter().map(|&n| sol.reactions[n][2]).sum::<f64>().abs();
    let f_c = 4.0 * res.total_force[2].abs();

    // ccx
    let pair = InpContactPair::from_contact(&m, &contact, &slave, &master);
    let opt = ContactInpOptions {
        step: InpOptions {
            initial_increment: 0.1,
            min_increment: 1e-5,
            max_increment: 0.25,
        },
        reaction_sets: vec![("PUSHED".into(), top.clone())],
    };
    let keep = std::env::var_os("ARTHRO_KEEP_INP").map(std::path::PathBuf::from);
    let cc = run_ccx(&m, &[pair], &opt, keep.as_deref()).unwrap_or_else(|e| panic!("{e}"));
    let p_c: Vec<f64> = res.slave.iter().map(|s| cc.pressure[s.node]).collect();
    let f_x = 4.0 * cc.reaction[2].abs();

    let (pk_a, ar_a, na) = peak_and_area(&p_a, &area);
    let (pk_c, ar_c, nc) = peak_and_area(&p_c, &area);
    let (pk_n, _, _) = peak_and_area(&p_nominal, &area);
    let (ar_a, ar_c) = (4.0 * ar_a, 4.0 * ar_c);
    let mut umax = 0.0f64;
    let mut dmax = 0.0f64;
    for (a, c) in sol.displacements.iter().zip(&cc.u) {
        assert!(c[0].is_finite(), "ccx output misses nodes");
        umax = umax.max((c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt());
        dmax = dmax
            .max(((a[0] - c[0]).powi(2) + (a[1] - c[1]).powi(2) + (a[2] - c[2]).powi(2)).sqrt());
    }
    let pmax_diff = p_a
        .iter()
        .zip(&p_c)
        .map(|(a, c)| (a - c).abs())
        .fold(0.0f64, f64::max);
    let rel = |a: f64, c: f64| a / c - 1.0;
    println!(
        "arthro: {t_arthro:.2} s, {} Newton iterations in {} steps; ccx: {:.2} s",
        sol.history.iterations.len(),
        sol.history.steps.len(),
        cc.seconds
    );
    println!(
        "peak pressure: arthro {pk_a:.5} MPa, ccx {pk_c:.5} MPa ({:+.3}%); max nodal |Δp| = {pmax_diff:.2e} MPa ({:.3}% of peak)",
        100.0 * rel(pk_a, pk_c),
        100.0 * pmax_diff / pk_c
    );
    println!(
        "  (arthro nominal pressure, force / reference area: peak {pk_n:.5} MPa, {:+.3}% vs ccx)",
        100.0 * rel(pk_n, pk_c)
    );
    println!(
        "contact area (p > 1% peak): arthro {ar_a:.4} mm² ({na} nodes), ccx {ar_c:.4} mm² ({nc} nodes) ({:+.3}%)",
        100.0 * rel(ar_a, ar_c)
    );
    println!(
        "contact force: arthro reaction {f_a:.6} N (contact {f_c:.6} N), ccx reaction {f_x:.6} N ({:+.3}%)",
        100.0 * rel(f_a, f_x)
    );
    println!(
        "displacements: max|u_ccx| = {umax:.5} mm, max|Δu| = {dmax:.3e} mm ({:.3}%)",
        100.0 * dmax / umax
    );
    assert!(
        pk_c > 0.0 && nc > 3,
        "ccx found no contact:\n{}",
        cc.log_tail
    );
    assert!(rel(pk_a, pk_c).abs() <= 0.05, "peak pressure differs > 5%");
    assert!(rel(ar_a, ar_c).abs() <= 0.05, "contact area differs > 5%");
    assert!(rel(f_a, f_x).abs() <= 0.05, "contact force differs > 5%");
    assert!(
        (f_c - f_a).abs() <= 1e-3 * f_a.abs(),
        "arthro contact force vs reaction"
    );
    assert!(dmax <= 0.02 * umax, "displacements differ > 2%");
}

/// Hip case `ssm/walking` of `studies/anderson2010_hip_coarse.study`
/// (`HIP_CCX_STUDY` picks another study, e.g. the full-density one) in both
/// codes, for the README's performance comparison (not a CI check).
///
/// Reference: none (timing and agreement record). arthro: the runner's own
/// `stages::compute_hip_fe` (augmented Lagrangian, smoothed normals,
/// seating, per-node overclosure removal, grounding spring on the femur).
/// ccx: the same mesh and model (`stages::hip_fe_model`: femur =
/// `*RIGID BODY` on the femoral bone's inner nodes, REF NODE carrying the
/// joint force as `*CLOAD`, rotation fixed on the ROT NODE; acetabular bone
/// outer nodes fixed; acetabular cartilage as slave), the femur's nodes
/// moved by arthro's seating translation (arthro applies it as a shift
/// only its contact sees), node-to-surface LINEAR penalty with K =
/// `HIP_CCX_PENALTY_FACTOR` (default 10) × arthro's ε (ccx has no
/// augmented Lagrangian for node-to-surface; a stiffer K approximates
/// arthro's converged contact), `ADJUST` = 1e-6 mm (penetrating slave
/// nodes moved onto the master, as arthro's overclosure removal). Coupled
/// neo-Hookean cartilage is written as ccx's uncoupled NEO HOOKE (see
/// `fe::export`). Measured: wall time; arthro's measure (each acetabular
/// face's mean nodal pressure; peak, mean and area over faces above
/// 0.1 MPa) from ccx's nodal contact stress; the nodal peak; the total
/// reaction on the acetabular support. `ARTHRO_KEEP_INP=path` keeps the
/// deck.
///
/// Recorded 2026-12-18 (ccx 2.20, 1 thread; arthro 2 threads; coarse:
/// 5,100 nodes, 3,564 C3D8, 11,478 equations): arthro 5.2–5.3 s (25
/// Newton iterations), peak 4.773 MPa, area 1231.3 mm², contact force
/// 1989.68 N. ccx converges with K = ε, 10 ε and 100 ε in 13.8 / 12.7 /
/// 12.4 s, support reaction 1989.68 N each; peak 3.76 / 4.16 / 4.41 MPa
/// (nodal 3.86 / 4.71 / 5.28), area 1221 / 1163 / 1172 mm²: the peak
/// approaches arthro's as K grows but is still 8 % lower at 100 ε (not
/// explained yet: element formulation — ccx's fully integrated C3D8
/// against arthro's mean dilatation — and facet against smoothed normals
/// are the candidates). Without the seating (before 2026-12-18) ccx
/// started from a 0.4 mm joint space with a free femur and diverged in
/// its first increment; with the femoral cartilage as slave it had
/// cycled at load factor 0.68 (K = ε) or 0.14 (K = 10 ε). Full density
/// (`HIP_CCX_STUDY=studies/anderson2010_hip.study`): arthro 242.8 s (30
/// Newton iterations, peak 4.643 MPa, area 1212.2 mm²); ccx (K = 10 ε)
/// stops at once with "nonpositive jacobian determinant in element
/// 25957" (4.4 s), not investigated yet.
#[test]
#[ignore = "slow: hip case in arthro and CalculiX (performance record)"]
fn coarse_hip_ssm_walking_in_calculix() {
    use arthro::contact::{Augmentation, Surface};
    use arthro::runner::stages;
    if !ccx_available() {
        return;
    }
    let study_file = std::env::var("HIP_CCX_STUDY")
        .unwrap_or_else(|_| "studies/anderson2010_hip_coarse.study".into());
    let src =
        std::fs::read_to_string(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(study_file))
            .unwrap();
    let study = arthro::study::check_source(&src).unwrap();
    let case = arthro::study::expand(&study)
        .into_iter()
        .find(|c| c.name == "ssm/walking")
        .unwrap();
    let up = stages::hip_mesh_payload(&case).unwrap();
    let recipe = stages::hip_fe_recipe(&case).unwrap();
    let (model, slave, master) = stages::hip_fe_model(&up.mesh, &recipe).unwrap();
    let params = ContactParameters {
        augmentation: Some(Augmentation {
            gap_tolerance: recipe.hip_fe.gap_tolerance.max(1e-6),
            max_updates: 50,
        }),
        smooth_normals: true,
        ..ContactParameters::default()
    };
    let pair = NodeToSegment::new(&model, &slave, &master, &params).unwrap();
    println!(
        "hip model: {} nodes, {} elements, {} slave / {} master faces, ε = {:.3} MPa/mm, h = {:.2} mm, force {:?} N",
        model.nodes.len(),
        model.element_count(),
        slave.len(),
        master.len(),
        pair.penalty(),
        pair.slave_edge_length(&model),
        recipe.force
    );

    // arthro, exactly as the runner does it
    let quiet = |_: &str| {};
    let t0 = Instant::now();
    let arthro = stages::compute_hip_fe(&up, &recipe, &quiet);
    let t_arthro = t0.elapsed().as_secs_f64();
    match &arthro {
        Ok(p) => println!(
            "arthro: {t_arthro:.1} s, peak {:.3} MPa (acetabular faces), area {:.1} mm², contact force {:.2} N, {} Newton iterations",
            p.metrics["peak_pressure"] * 1e-6,
            p.metrics["contact_area"] * 1e6,
            p.metrics["contact_force"],
            p.metrics["newton_iterations"]
        ),
        Err(e) => println!("arthro: failed after {t_arthro:.1} s: {e}"),
    }

    // ccx
    let factor: f64 = std::env::var("HIP_CCX_PENALTY_FACTOR")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(10.0);
    // arthro seats the femur by a rigid shift that only its contact sees;
    // ccx gets it as a rigid move of the femur's nodes (strain-free), and
    // its ADJUST then moves what still overlaps onto the master, as
    // arthro's per-node overclosure removal does.
    let seat: [f64; 3] = match &arthro {
        Ok(p) => [0, 1, 2].map(|k| p.summary["femur_seating_mm"][k].as_f64().unwrap()),
        Err(_) => return,
    };
    let mut seated = model.clone();
    let mut femoral = BTreeSet::new();
    for b in seated
        .blocks
        .iter()
        .filter(|b| b.name.starts_with("femoral"))
    {
        femoral.extend(b.elements.iter().flatten().copied());
    }
    let moved = |x: &mut [f64; 3]| {
        for (xk, sk) in x.iter_mut().zip(&seat) {
            *xk += sk;
        }
    };
    for &n in &femoral {
        moved(&mut seated.nodes[n]);
    }
    moved(&mut seated.rigid_bodies[0].reference_point);
    let mut ip = InpContactPair::from_contact(&seated, &pair, &slave, &master);
    ip.penalty *= factor;
    ip.tension *= factor;
    ip.adjust = Some(1e-6);
    let support: Vec<usize> = seated
        .prescribed
        .iter()
        .map(|p| p.node)
        .collect::<BTreeSet<_>>()
        .into_iter()
        .collect();
    let opt = ContactInpOptions {
        step: InpOptions {
            initial_increment: 0.05,
            min_increment: 1e-6,
            max_increment: 0.25,
        },
        reaction_sets: vec![("SUPPORT".into(), support)],
    };
    let keep = std::env::var_os("ARTHRO_KEEP_INP").map(std::path::PathBuf::from);
    match run_ccx(&seated, &[ip], &opt, keep.as_deref()) {
        Ok(cc) => {
            let s = Surface::from_faces(&seated, &slave).unwrap();
            let x = arthro::contact::current_positions(&seated.nodes, &cc.u);
            let nodal_peak = s
                .nodes
                .iter()
                .map(|&n| cc.pressure[n])
                .fold(0.0f64, f64::max);
            // arthro's measure from ccx's nodal stress, over the faces above
            // the threshold
            let thr = recipe.hip_fe.threshold;
            let (mut peak, mut area, mut load) = (0.0f64, 0.0, 0.0);
            let faces = &up.mesh.face_sets["acetabular_articular"];
            for (_, p, a) in stages::face_mean_pressures(&up.mesh, faces, &cc.pressure, &x) {
                peak = peak.max(p);
                if p > thr {
                    area += a;
                    load += p * a;
                }
            }
            let f = cc.reaction;
            println!(
                "ccx (K = {factor} ε, femur seated by {seat:?} mm): {:.1} s, peak {peak:.3} MPa (acetabular faces; nodal {nodal_peak:.3}), mean {:.3} MPa, area {area:.1} mm², support reaction {:.2} N",
                cc.seconds,
                load / area.max(1e-300),
                (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt()
            );
        }
        Err(e) => println!("ccx did not finish: {e}"),
    }
}
