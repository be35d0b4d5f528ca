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
//! (`cargo test --release --test suite contact_calculix:: -- --ignored --nocapture`).

use crate::common;

use std::collections::BTreeSet;
use std::process::Command;
use std::time::Instant;

use arthro::contact::export::{ContactInpOptions, InpContactPair, write_contact_inp};
use arthro::contact::{ContactParameters, NodeToSegment, Penalty};
use arthro::fe::export::{
    IncompressibleElement, InpOptions, read_dat_contact_stress, read_dat_displacements,
    read_dat_total_force,
};
use arthro::fe::mesh::BoxMesh;
use arthro::fe::{Contribution, Formulation, Material, Model, SolverSettings, solve_with};
use arthro::runner::export::hip_ccx_deck;
use common::*;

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
    if !pairs.is_empty() {
        for (id, s) in read_dat_contact_stress(&dat).map_err(|e| e.to_string())? {
            if (1..=n).contains(&id) {
                pressure[id - 1] = s[0].max(0.0);
            }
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

/// `HIP_CCX_ELEMENT=C3D8I` writes the cartilage (mean-dilatation blocks) as
/// incompatible-mode bricks; default C3D8.
fn hip_ccx_element() -> IncompressibleElement {
    match std::env::var("HIP_CCX_ELEMENT").as_deref() {
        Ok("C3D8I") => IncompressibleElement::C3D8I,
        _ => IncompressibleElement::C3D8,
    }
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
            ..InpOptions::default()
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
/// (`HIP_CCX_STUDY` picks another study, e.g. the full-density one, and
/// `HIP_CCX_CASE` another case, e.g. `rigid/walking`) in both
/// codes, for the README's performance and agreement record (the CI check
/// is `hollow_hip_same_discretisation_matches_calculix`).
///
/// arthro: the runner's own `stages::solve_hip_fe` (augmented Lagrangian,
/// smoothed normals, seating, per-node overclosure removal, grounding
/// spring on the femur). ccx: the same mesh and model
/// (`stages::hip_fe_model`: femur = `*RIGID BODY` on the held femoral
/// nodes, REF NODE carrying the joint force as `*CLOAD`, rotation fixed on
/// the ROT NODE; the acetabular bone's held nodes fixed; acetabular
/// cartilage as slave), the femur's nodes moved by arthro's seating
/// translation (arthro applies it as a shift only its contact sees),
/// node-to-surface LINEAR penalty with K = `HIP_CCX_PENALTY_FACTOR`
/// (default 10) × arthro's ε (ccx has no augmented Lagrangian for
/// node-to-surface; a stiffer K approximates arthro's converged contact);
/// what overlaps after the seating is removed by thinning the acetabular
/// cartilage under each overlapping node (`runner::export::hip_ccx_deck`,
/// the deck `arthro export --inp` writes; before 2026-12-20 ccx's own
/// `ADJUST` = 1e-6 mm did it, which inverts elements at full density).
/// Measured: wall times; arthro's measure (each
/// acetabular face's mean nodal pressure; peak, mean and area over faces
/// above 0.1 MPa) from ccx's nodal contact stress; the nodal peak; the
/// support reaction; displacement differences (all nodes, bone, femur
/// travel). `ARTHRO_KEEP_INP=path` keeps the deck.
///
/// Cartilage: `HIP_CCX_CARTILAGE_NU=ν` (compressible, displacement hex in
/// both), `HIP_CCX_CARTILAGE_DISPLACEMENT=1` (the study's material on
/// arthro's displacement hex, i.e. ccx's C3D8 discretisation), otherwise
/// the study's (arthro's mean-dilatation hex; ccx C3D8, or C3D8I with
/// `HIP_CCX_ELEMENT=C3D8I`).
///
/// The same discrete problem: `HIP_CCX_SAME_START=1` also compares ccx
/// with arthro solved on the deck's own geometry (no seat, no offsets);
/// `HIP_CCX_FACET_NORMALS=1` adds facet normals in arthro and
/// `HIP_CCX_PURE_PENALTY=1` pure penalty at ccx's K (no multipliers), both
/// as in ccx. Measured compressible ν = 0.45 (6,810 nodes, max |u|
/// 0.241 mm): the runner's solve against ccx, max |Δu| 0.0293 mm (12.2 %),
/// 317 nodes above 2 %; the same start, 0.0189 mm (7.8 %), 292 nodes; with
/// facet normals, 0.0137 mm (5.7 %, one slave node at the rim), 2 nodes
/// (2026-12-20); with facet normals and pure penalty, **0.00036 mm
/// (0.15 %), 0 nodes**, and the runner's measure on that solve peak 3.781
/// MPa / 1688.9 mm² against ccx's 3.722 / 1688.9 (2026-12-21). The CI test
/// asserts the displacements. `HIP_CCX_CASE=rigid/walking` (Model 2),
/// 2026-12-21: ccx C3D8I 4.409 MPa / 1216.6 mm² against arthro's 4.813 /
/// 1225.5; ν = 0.45, the same problem: 9 nodes above 2 % (up to 20.7 %,
/// slave nodes near the contact's edge), peak 4.597 / 4.539 MPa, area
/// 1332.8 / 1332.9 mm².
///
/// Recorded 2026-12-18, hollow shells (ccx 2.20, 1 thread, arthro 2
/// threads): study cartilage, ccx C3D8, K = 10 ε: arthro 3.213 MPa,
/// 1563.1 mm²; ccx 5.723 MPa, 1354.6 mm² (locking). The same with arthro
/// on the displacement hex: arthro 6.081 MPa, 1288.7 mm² — ccx at 10 ε
/// −5.9 % / +5.1 %, at 100 ε (earlier run) 6.011 MPa / 1288.4 mm²
/// (−1.2 % / −0.02 %). ccx C3D8I, K = 10 ε: 3.337 MPa (+3.9 %), 1516.9 mm²
/// (−3.0 %), 66 s (K = 100 ε stops at load factor 0.92). ν = 0.45:
/// +2.6 % / −0.04 %; ν = 0.3: +3.3 % / −0.8 % (K = 100 ε stops at 0.47).
/// Backed shells (earlier record): ccx C3D8 peak 3.76 / 4.16 / 4.41 / 4.94
/// MPa at K = ε / 10 ε / 100 ε / 1000 ε against arthro's 4.77. Full
/// density backed: ccx stopped at once with "nonpositive jacobian
/// determinant in element 25957" (not investigated).
#[test]
#[ignore = "slow: hip case in arthro and CalculiX (performance record)"]
fn coarse_hip_ssm_walking_in_calculix() {
    if !ccx_available() {
        return;
    }
    let cartilage = match (
        std::env::var("HIP_CCX_CARTILAGE_NU")
            .ok()
            .and_then(|v| v.parse::<f64>().ok()),
        std::env::var_os("HIP_CCX_CARTILAGE_DISPLACEMENT"),
    ) {
        (Some(nu), _) => HipCartilage::Compressible(nu),
        (None, Some(_)) => HipCartilage::StudyOnDisplacementHex,
        (None, None) => HipCartilage::Study,
    };
    let cfg = HipCcx {
        study: std::env::var("HIP_CCX_STUDY")
            .unwrap_or_else(|_| "studies/anderson2010_hip_coarse.study".into()),
        case: std::env::var("HIP_CCX_CASE").unwrap_or_else(|_| "ssm/walking".into()),
        cartilage,
        penalty_factor: std::env::var("HIP_CCX_PENALTY_FACTOR")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(10.0),
        element: hip_ccx_element(),
        keep: std::env::var_os("ARTHRO_KEEP_INP").map(std::path::PathBuf::from),
        same_problem: std::env::var_os("HIP_CCX_SAME_START").map(|_| SameProblem {
            facet_normals: std::env::var_os("HIP_CCX_FACET_NORMALS").is_some(),
            pure_penalty: std::env::var_os("HIP_CCX_PURE_PENALTY").is_some(),
        }),
    };
    let _ = hip_against_ccx(&cfg);
}

/// Cartilage of the hip cross-check.
#[derive(Debug, Clone, Copy)]
enum HipCartilage {
    /// The study's (incompressible, mean-dilatation hex in arthro).
    Study,
    /// The study's material on arthro's plain displacement hex: the same
    /// discretisation as ccx's C3D8, volumetric locking included.
    StudyOnDisplacementHex,
    /// Compressible with Poisson ratio ν, the study's shear modulus, plain
    /// displacement hex in both codes.
    Compressible(f64),
}

/// One hip cross-check run.
struct HipCcx {
    study: String,
    /// The case, e.g. `ssm/walking`.
    case: String,
    cartilage: HipCartilage,
    penalty_factor: f64,
    element: IncompressibleElement,
    keep: Option<std::path::PathBuf>,
    /// Also compare ccx with arthro solved on the deck's own geometry.
    same_problem: Option<SameProblem>,
}

/// arthro solved again on the ccx deck's geometry (seated femur, thinned
/// cartilage; no seat, no gap offsets), so that both codes start from the
/// same discrete problem.
#[derive(Debug, Clone, Copy)]
struct SameProblem {
    /// Facet normals in arthro's contact, as in ccx (else smoothed).
    facet_normals: bool,
    /// arthro's contact as ccx's: pure penalty at ccx's K (else the
    /// runner's augmented Lagrangian at ε).
    pure_penalty: bool,
}

/// One arthro displacement field against ccx's (mm).
#[derive(Debug, Clone, Copy)]
struct DisplacementGap {
    /// Largest |u| in ccx, all nodes.
    max_u: f64,
    /// Largest |Δu|, all nodes.
    max_du: f64,
    /// Nodes whose |Δu| exceeds 2 % of `max_u`, and how many of them are
    /// slave nodes.
    above_2pc: (usize, usize),
    /// Largest |u| (ccx) and |Δu| over bone nodes not shared with cartilage.
    bone_max_u: f64,
    bone_max_du: f64,
    /// The femur's rigid travel (mean over its tied nodes).
    travel_arthro: [f64; 3],
    travel_ccx: [f64; 3],
}

/// Both codes' answers (MPa, mm², N, mm).
#[derive(Debug)]
struct HipCcxResult {
    arthro_peak: f64,
    arthro_area: f64,
    arthro_force: f64,
    ccx_peak: f64,
    ccx_area: f64,
    ccx_reaction: f64,
    /// The runner's solve against ccx.
    runner: DisplacementGap,
    /// [`SameProblem`]'s solve against ccx, when asked for.
    same_problem: Option<DisplacementGap>,
}

/// Solves the study's ssm/walking case in arthro (the runner's seating,
/// contact and measures) and in ccx (the same model, femur moved by
/// arthro's seating); prints both. `None` when either does not finish.
fn hip_against_ccx(cfg: &HipCcx) -> Option<HipCcxResult> {
    use arthro::contact::{Augmentation, Surface};
    use arthro::runner::stages;
    let case = study_case(&cfg.study, &cfg.case);
    let up = stages::hip_mesh_payload(&case).unwrap();
    let recipe = stages::hip_fe_recipe(&case).unwrap();
    let (mut model, slave, master) = stages::hip_fe_model(&up.mesh, &recipe).unwrap();
    for b in model
        .blocks
        .iter_mut()
        .filter(|b| b.name.ends_with("cartilage"))
    {
        match cfg.cartilage {
            HipCartilage::Study => {}
            HipCartilage::StudyOnDisplacementHex => b.formulation = Formulation::Displacement,
            HipCartilage::Compressible(nu) => {
                let g = match b.material {
                    Material::NeoHookeanUncoupled { shear_modulus, .. } => shear_modulus,
                    ref other => panic!("unexpected cartilage material {other:?}"),
                };
                b.material = neo_hooke(2.0 * g * (1.0 + nu), nu);
                b.formulation = Formulation::Displacement;
            }
        }
    }
    println!(
        "cartilage: {:?}; ccx element for mean-dilatation blocks: {:?}",
        cfg.cartilage, cfg.element
    );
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
    let threshold = case.inputs.solver.pressure_threshold;
    let arthro = stages::solve_hip_fe(&up.mesh, &model, &slave, &master, &recipe, &quiet)
        .and_then(|p| stages::with_measures(p, threshold));
    let t_arthro = t0.elapsed().as_secs_f64();
    let arthro = match arthro {
        Ok(p) => p,
        Err(e) => {
            println!("arthro: failed after {t_arthro:.1} s: {e}");
            return None;
        }
    };
    let a = &arthro.metrics;
    println!(
        "arthro: {t_arthro:.1} s, peak {:.3} MPa (acetabular faces), area {:.1} mm², contact force {:.2} N, {} Newton iterations, largest penetration {:.2e} mm",
        a["peak_pressure"] * 1e-6,
        a["contact_area"] * 1e6,
        a["contact_force"],
        a["newton_iterations"],
        arthro.summary["max_penetration_mm"]
            .as_f64()
            .unwrap_or(f64::NAN)
    );
    let payload: serde_json::Value = serde_json::from_slice(&arthro.payload).unwrap();
    let u_arthro: Vec<[f64; 3]> =
        serde_json::from_value(payload["displacements_mm"].clone()).unwrap();

    // the same model for ccx, with arthro's start written into it: the
    // femur's seating as a rigid move of its nodes, the strain-free removal
    // of what still overlaps as an even thinning of the slave cartilage
    // (`arthro::runner::export::hip_ccx_deck`; ccx's own ADJUST inverts
    // elements at full density)
    let deck = hip_ccx_deck(
        &model,
        &slave,
        &master,
        &recipe,
        cfg.penalty_factor,
        cfg.element,
    )
    .unwrap();
    let seat: [f64; 3] = [0, 1, 2].map(|k| arthro.summary["femur_seating_mm"][k].as_f64().unwrap());
    assert_eq!(
        deck.femur_seat, seat,
        "the deck seats the femur as the runner does"
    );
    println!(
        "deck: {} slave nodes moved onto the master (largest {:.4} mm)",
        deck.adjusted.0, deck.adjusted.1
    );
    let factor = cfg.penalty_factor;
    let seated = &deck.model;
    // arthro again, on the deck's own geometry (seated femur, thinned
    // cartilage) without its seat and offsets: the same discrete problem as
    // ccx's, up to the normals and the penalty when those are not matched
    let same_problem = cfg.same_problem.map(|sp| {
        let mut same = params;
        same.smooth_normals = !sp.facet_normals;
        if sp.pure_penalty {
            let eps = NodeToSegment::new(seated, &slave, &master, &same)
                .unwrap()
                .penalty();
            same.augmentation = None;
            same.penalty = Penalty::Value(factor * eps);
        }
        let pair = NodeToSegment::new(seated, &slave, &master, &same).unwrap();
        let spring =
            arthro::contact::GroundingSpring::automatic(seated, 0, pair.node_stiffness()).unwrap();
        let extras: [&dyn Contribution; 2] = [&pair, &spring];
        // every increment solved to the final tolerance: on this problem
        // (facet normals, pure penalty at 10 ε) the runner's looser
        // intermediate increments (1e-4) end in another converged state,
        // in which 2 nodes (one a slave node on the rim) differ from ccx by
        // 5.7 % of max |u| (0.0138 mm), where the tight path agrees with
        // ccx everywhere to 0.15 %; a non-unique equilibrium where facet
        // normals jump across an edge is the likely reason (not isolated)
        let settings = arthro::fe::SolverSettings {
            intermediate_tolerance: None,
            ..recipe.settings.clone()
        };
        let t = Instant::now();
        let sol = solve_with(seated, &settings, &extras, None).unwrap();
        let r = pair.results(seated, &sol.displacements).unwrap();
        // the runner's measure on this solve, from the nodal (current-area)
        // pressure as ccx reports it
        let mut nodal = vec![0.0; seated.nodes.len()];
        for s in &r[0].slave {
            nodal[s.node] = s.pressure;
        }
        let x = arthro::contact::current_positions(&seated.nodes, &sol.displacements);
        let faces = &up.mesh.face_sets["acetabular_articular"];
        let (mut peak, mut area) = (0.0f64, 0.0);
        for (_, p, a) in stages::face_mean_pressures(&up.mesh, faces, &nodal, &x) {
            peak = peak.max(p);
            if p > threshold {
                area += a;
            }
        }
        println!(
            "arthro on the deck's geometry ({sp:?}, ε = {:.3} MPa/mm): {:.1} s, {} Newton iterations, nodal peak {:.3} MPa; peak {peak:.3} MPa (acetabular faces), area {area:.1} mm²",
            pair.penalty(),
            t.elapsed().as_secs_f64(),
            sol.history.iterations.len(),
            r[0].max_pressure
        );
        sol.displacements
    });
    let cc = match run_ccx(
        seated,
        std::slice::from_ref(&deck.pair),
        &deck.options,
        cfg.keep.as_deref(),
    ) {
        Ok(cc) => cc,
        Err(e) => {
            println!("ccx did not finish: {e}");
            return None;
        }
    };
    let s = Surface::from_faces(seated, &slave).unwrap();
    let x = arthro::contact::current_positions(&seated.nodes, &cc.u);
    let nodal_peak = s
        .nodes
        .iter()
        .map(|&n| cc.pressure[n])
        .fold(0.0f64, f64::max);
    // arthro's measure from ccx's nodal stress, over the faces above the
    // threshold
    let thr = threshold;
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
    let reaction = (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt();
    let slave_nodes: BTreeSet<usize> = s.nodes.iter().copied().collect();
    let runner = displacement_gap(seated, &slave_nodes, &u_arthro, &cc.u, "the runner's solve");
    let same_problem =
        same_problem.map(|u| displacement_gap(seated, &slave_nodes, &u, &cc.u, "the same problem"));
    println!(
        "ccx (K = {factor} ε, femur seated by {seat:?} mm): {:.1} s, peak {peak:.3} MPa (acetabular faces; nodal {nodal_peak:.3}), mean {:.3} MPa, area {area:.1} mm², support reaction {reaction:.2} N",
        cc.seconds,
        load / area.max(1e-300),
    );
    Some(HipCcxResult {
        arthro_peak: a["peak_pressure"] * 1e-6,
        arthro_area: a["contact_area"] * 1e6,
        arthro_force: a["contact_force"],
        ccx_peak: peak,
        ccx_area: area,
        ccx_reaction: reaction,
        runner,
        same_problem,
    })
}

/// Compares arthro's displacements `ua` with ccx's `uc` on the hip model
/// and prints where they differ (`label` names arthro's solve).
fn displacement_gap(
    model: &Model,
    slave_nodes: &BTreeSet<usize>,
    ua: &[[f64; 3]],
    uc: &[[f64; 3]],
    label: &str,
) -> DisplacementGap {
    let norm = |v: &[f64; 3]| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    let du: Vec<f64> = ua
        .iter()
        .zip(uc)
        .map(|(a, c)| norm(&[a[0] - c[0], a[1] - c[1], a[2] - c[2]]))
        .collect();
    let max_u = uc.iter().map(norm).fold(0.0f64, f64::max);
    let (mut max_du, mut worst) = (0.0f64, 0);
    for (n, &d) in du.iter().enumerate() {
        if d > max_du {
            (max_du, worst) = (d, n);
        }
    }
    let off_surface_du = du
        .iter()
        .enumerate()
        .filter(|(n, _)| !slave_nodes.contains(n))
        .map(|(_, &d)| d)
        .fold(0.0f64, f64::max);
    let above: Vec<usize> = (0..du.len()).filter(|&n| du[n] > 0.02 * max_u).collect();
    let above_slave = above.iter().filter(|n| slave_nodes.contains(n)).count();
    // bone nodes not shared with cartilage: the shells' deflection
    let cartilage_nodes = common::block_nodes(model, |name| name.ends_with("cartilage"));
    let (mut bone_max_u, mut bone_max_du) = (0.0f64, 0.0f64);
    for b in model.blocks.iter().filter(|b| b.name.ends_with("bone")) {
        for &n in b.elements.iter().flatten() {
            if !cartilage_nodes.contains(&n) {
                bone_max_u = bone_max_u.max(norm(&uc[n]));
                bone_max_du = bone_max_du.max(du[n]);
            }
        }
    }
    // the femur's rigid travel: the mean over its tied nodes
    let tied = &model.rigid_bodies[0].tied_nodes;
    let mean = |u: &[[f64; 3]]| {
        let mut m = [0.0; 3];
        for &n in tied {
            for k in 0..3 {
                m[k] += u[n][k] / tied.len().max(1) as f64;
            }
        }
        m
    };
    let (travel_arthro, travel_ccx) = (mean(ua), mean(uc));
    println!(
        "{label} against ccx: max |u| {max_u:.4} mm, max |Δu| {max_du:.5} mm ({:.2} %) at node {worst} {:.3?} (slave node: {}; block {:?}; arthro {:.5?}, ccx {:.5?}); off the slave surface {off_surface_du:.5} mm; {} nodes above 2 % ({above_slave} slave nodes); bone max |u| {bone_max_u:.5} mm, max |Δu| {bone_max_du:.6} mm ({:.3} %); femur travel arthro {travel_arthro:.5?}, ccx {travel_ccx:.5?} mm",
        100.0 * max_du / max_u,
        model.nodes[worst],
        slave_nodes.contains(&worst),
        model
            .blocks
            .iter()
            .filter(|b| b.elements.iter().flatten().any(|&n| n == worst))
            .map(|b| b.name.as_str())
            .collect::<Vec<_>>(),
        ua[worst],
        uc[worst],
        above.len(),
        100.0 * bone_max_du / bone_max_u,
    );
    DisplacementGap {
        max_u,
        max_du,
        above_2pc: (above.len(), above_slave),
        bone_max_u,
        bone_max_du,
        travel_arthro,
        travel_ccx,
    }
}

/// The bundled hollow hip against CalculiX (coarse ssm/walking, the same
/// mesh, supports, rigid femur, seating and contact pair; ccx's penalty
/// K = 10 ε, arthro's augmented Lagrangian to the study's gap tolerance).
///
/// One of two tests (the other: [`hollow_hip_incompressible_matches_calculix`],
/// run in parallel with this one).
///
/// *Same discretisation*: compressible cartilage (ν = 0.45, the study's
/// G) on the plain displacement hex in both codes.
///    * *The runner's solve* (seat, gap offsets, smoothed normals,
///      augmented Lagrangian) against ccx. Tolerances: peak and area within
///      5 % (the issue's; ccx's penalty at 10 ε leaves a few per cent, see
///      the record test), support reaction = applied force within 0.1 %;
///      displacements of the bone (nodes off the cartilage) within 2 % of
///      the largest, the femur's travel within 2 %. The cartilage's own
///      nodes differ by up to 12 % of the largest |u| (0.029 mm, at the
///      rim), because the two codes solve slightly different problems:
///    * *The same problem*: arthro solved again on the deck's own geometry
///      (seated femur, thinned cartilage, no offsets) with facet normals
///      and pure penalty at ccx's K, i.e. ccx's contact exactly. Tolerance:
///      **every node's displacement within 2 % of the largest** (the
///      issue's). So the 12 % above is the start (gap offsets against a
///      thinned layer: 7.8 %), the normals and the multipliers, not the
///      solver (`docs/hip-fe-contact.md`).
///
/// Measured 2026-12-21 (ccx 2.20, 1 thread; the thinned deck): arthro
/// 3.629 MPa, 1684.2 mm²; ccx 3.722 MPa (+2.6 %), 1688.9 mm² (+0.28 %);
/// bone displacements 0.95 %, femur travel 0.39 %; the same problem: max
/// |Δu| 0.00036 mm, 0.15 % of max |u| = 0.241 mm (bone 0.13 %), 0 nodes
/// above 2 %.
#[test]
fn hollow_hip_same_discretisation_matches_calculix() {
    if !ccx_available() {
        return;
    }
    let rel = |a: f64, b: f64| (a - b).abs() / b;
    let same = hip_against_ccx(&HipCcx {
        study: "studies/anderson2010_hip_coarse.study".into(),
        case: "ssm/walking".into(),
        cartilage: HipCartilage::Compressible(0.45),
        penalty_factor: 10.0,
        element: IncompressibleElement::C3D8,
        keep: None,
        same_problem: Some(SameProblem {
            facet_normals: true,
            pure_penalty: true,
        }),
    })
    .expect("both codes solve the compressible hip");
    assert!(rel(same.ccx_peak, same.arthro_peak) < 0.05, "{same:?}");
    assert!(rel(same.ccx_area, same.arthro_area) < 0.05, "{same:?}");
    assert!(rel(same.ccx_reaction, same.arthro_force) < 1e-3, "{same:?}");
    // the same discrete problem: every node
    let sp = same.same_problem.expect("the same problem was solved");
    assert!(
        sp.max_du < 0.02 * sp.max_u,
        "{} nodes ({} on the slave surface) above 2 %: {sp:?}",
        sp.above_2pc.0,
        sp.above_2pc.1
    );
    // the shells and the femur's travel; the cartilage surface's tangential
    // displacements differ more (doc comment)
    let runner = same.runner;
    assert!(runner.bone_max_du < 0.02 * runner.bone_max_u, "{same:?}");
    let d = [0, 1, 2].map(|k| runner.travel_arthro[k] - runner.travel_ccx[k]);
    let t = runner.travel_ccx;
    assert!(
        (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
            < 0.02 * (t[0] * t[0] + t[1] * t[1] + t[2] * t[2]).sqrt(),
        "{same:?}"
    );
}

/// The bundled hollow hip against CalculiX as in
/// [`hollow_hip_same_discretisation_matches_calculix`], with
/// the study's incompressible cartilage: arthro's mean-dilatation hex
/// against ccx's incompatible-mode C3D8I (ccx has no mean-dilatation or
/// hybrid hex8; its fully integrated C3D8 locks volumetrically here, and
/// arthro's own displacement hex reproduces ccx's C3D8 answer — see
/// `docs/hip-fe-contact.md`). Peak and area within 5 %; displacements are
/// not compared (two different elements).
///
/// Measured 2026-12-20 (ccx 2.20, 1 thread): arthro 3.213 MPa, 1563.1 mm²;
/// ccx 3.343 MPa (+4.0 %), 1522.3 mm² (−2.6 %), 167 s.
#[test]
fn hollow_hip_incompressible_matches_calculix() {
    if !ccx_available() {
        return;
    }
    let rel = |a: f64, b: f64| (a - b).abs() / b;
    let study = hip_against_ccx(&HipCcx {
        study: "studies/anderson2010_hip_coarse.study".into(),
        case: "ssm/walking".into(),
        cartilage: HipCartilage::Study,
        penalty_factor: 10.0,
        element: IncompressibleElement::C3D8I,
        keep: None,
        same_problem: None,
    })
    .expect("both codes solve the bundled hip");
    assert!(rel(study.ccx_peak, study.arthro_peak) < 0.05, "{study:?}");
    assert!(rel(study.ccx_area, study.arthro_area) < 0.05, "{study:?}");
    assert!(
        rel(study.ccx_reaction, study.arthro_force) < 1e-3,
        "{study:?}"
    );
}

/// The hollow hip's bone and supports alone against CalculiX: the coarse
/// SSM model without contact, the femur held, a uniform follower pressure
/// of 1.5 MPa on the articular faces within 35° of the joint-force line
/// (acetabular, then femoral), the cartilage made compressible (the
/// study's G = 13.6 MPa with ν = 0.3, plain displacement hex in both
/// codes), so that both solve the same discrete problem: the hollow shells
/// (fully integrated hex8, St Venant–Kirchhoff), held rims, rigid tie.
/// Tolerance: displacements within 0.1 % of the largest (the codes differ
/// only in Newton's stopping point). Measured 2026-12-18: agreement to
/// 1e-7 mm on max |u| = 0.092 mm (acetabular) and 0.138 mm (femoral).
///
/// Diagnostics (no assertion): `HIP_CCX_REAL_CARTILAGE=1` keeps the
/// study's incompressible cartilage (arthro: mean dilatation; ccx: C3D8,
/// or C3D8I with `HIP_CCX_ELEMENT=C3D8I`), `HIP_CCX_CARTILAGE_DISPLACEMENT=1`
/// puts arthro's cartilage on the displacement hex. Measured: C3D8 max |u|
/// 0.049 / 0.102 mm and C3D8I 0.056 / 0.108 mm against arthro's 0.069 /
/// 0.112 mm — ccx's bricks lock on the incompressible layer.
#[test]
fn hollow_hip_bone_under_pressure_in_calculix() {
    use arthro::fe::{FacePressure, PressureKind};
    use arthro::runner::stages;
    if !ccx_available() {
        return;
    }
    let study_file = std::env::var("HIP_CCX_STUDY")
        .unwrap_or_else(|_| "studies/anderson2010_hip_coarse.study".into());
    let case = study_case(&study_file, "ssm/walking");
    let up = stages::hip_mesh_payload(&case).unwrap();
    let recipe = stages::hip_fe_recipe(&case).unwrap();
    let (base, acetabular, femoral) = stages::hip_fe_model(&up.mesh, &recipe).unwrap();
    // the compressible stand-in for the cartilage: E = 2 G (1 + ν), ν = 0.3
    let f = recipe.force;
    let fl = (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt();
    let dir = [f[0] / fl, f[1] / fl, f[2] / fl];
    for side in ["acetabular", "femoral"] {
        let mut m = base.clone();
        let keep_cartilage = std::env::var_os("HIP_CCX_REAL_CARTILAGE").is_some();
        let displacement_hex = std::env::var_os("HIP_CCX_CARTILAGE_DISPLACEMENT").is_some();
        let diagnostic = keep_cartilage || displacement_hex;
        for b in m
            .blocks
            .iter_mut()
            .filter(|b| b.name.ends_with("cartilage"))
        {
            if !keep_cartilage {
                b.material = neo_hooke(2.0 * 13.6 * 1.3, 0.3);
            }
            if !keep_cartilage || displacement_hex {
                b.formulation = Formulation::Displacement;
            }
        }
        let femur = &mut m.rigid_bodies[0];
        femur.force = [0.0; 3];
        femur.translation = [Some(0.0); 3];
        let faces = if side == "acetabular" {
            &acetabular
        } else {
            &femoral
        };
        // faces whose centroid lies within 35° of the joint-force line
        let mut area = 0.0;
        for &(b, e, face) in faces {
            let conn = m.blocks[b].elements[e];
            let fnodes = arthro::fe::element::HEX8_FACES[face];
            let mut c = [0.0; 3];
            for &k in &fnodes {
                for (cd, xd) in c.iter_mut().zip(m.nodes[conn[k]]) {
                    *cd += 0.25 * xd;
                }
            }
            let cl = (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt();
            let cosang = (c[0] * dir[0] + c[1] * dir[1] + c[2] * dir[2]) / cl;
            if cosang.abs() > 35f64.to_radians().cos() {
                let p = |i: usize| m.nodes[conn[fnodes[i]]];
                let (a, bb, cc, d) = (p(0), p(1), p(2), p(3));
                let u = [cc[0] - a[0], cc[1] - a[1], cc[2] - a[2]];
                let v = [d[0] - bb[0], d[1] - bb[1], d[2] - bb[2]];
                let n = [
                    u[1] * v[2] - u[2] * v[1],
                    u[2] * v[0] - u[0] * v[2],
                    u[0] * v[1] - u[1] * v[0],
                ];
                area += 0.5 * (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
                m.pressures.push(FacePressure {
                    block: b,
                    element: e,
                    face,
                    pressure: 1.5,
                    kind: PressureKind::Follower,
                });
            }
        }
        let settings = SolverSettings {
            initial_step: 0.25,
            ..Default::default()
        };
        let t0 = Instant::now();
        let sol = solve_with(&m, &settings, &[], None).unwrap_or_else(|e| panic!("arthro: {e}"));
        let t_a = t0.elapsed().as_secs_f64();
        let support = prescribed_nodes(&m);
        let opt = ContactInpOptions {
            step: InpOptions {
                initial_increment: 0.25,
                min_increment: 1e-6,
                max_increment: 0.25,
                mean_dilatation_element: hip_ccx_element(),
            },
            reaction_sets: vec![("SUPPORT".into(), support)],
        };
        let cc = run_ccx(&m, &[], &opt, None).unwrap_or_else(|e| panic!("{e}"));
        let mut umax = 0.0f64;
        let mut dmax = 0.0f64;
        let mut worst = 0;
        let mut amax = 0.0f64;
        for (i, (a, c)) in sol.displacements.iter().zip(&cc.u).enumerate() {
            let nc = (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt();
            let na = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
            umax = umax.max(nc);
            amax = amax.max(na);
            let d = ((a[0] - c[0]).powi(2) + (a[1] - c[1]).powi(2) + (a[2] - c[2]).powi(2)).sqrt();
            if d > dmax {
                dmax = d;
                worst = i;
            }
        }
        let fr = cc.reaction;
        println!(
            "{side}: {} faces, {area:.1} mm², {:.1} N; arthro {t_a:.1} s max|u| {amax:.5} mm; ccx {:.1} s max|u| {umax:.5} mm, support reaction {:.2} N; max|Δu| {dmax:.5} mm at node {worst} {:?} (arthro {:?}, ccx {:?})",
            m.pressures.len(),
            1.5 * area,
            cc.seconds,
            (fr[0] * fr[0] + fr[1] * fr[1] + fr[2] * fr[2]).sqrt(),
            m.nodes[worst],
            sol.displacements[worst],
            cc.u[worst]
        );
        if !diagnostic {
            assert!(
                dmax < 1e-3 * umax,
                "{side}: max |Δu| {dmax} mm of {umax} mm"
            );
            assert!(umax > 0.01, "{side}: the pressure moves the bone");
        }
    }
}
