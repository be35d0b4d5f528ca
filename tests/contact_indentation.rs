//! The sphere-on-layer benchmark of `reference/peers.md` (R = 25 mm on a
//! 1.5 mm neo-Hookean layer, quarter model, 2000 N, penalty 2000 MPa/mm
//! per current area as the peers apply it), as the bundled study
//! `studies/bench_indentation.study` sets it up, at the peers' 20 × 20 × 4
//! mesh:
//! - the indentation matches the peers' (CalculiX C3D8R 0.4554 mm, FEBio
//!   0.4525 mm) within 1 %: the two peers differ by 0.6 % from each other,
//!   and arthro's mean-dilatation hex8 is a third element formulation
//!   (measured: 0.4562 mm); the Gauss-point contact area within 3 % of
//!   theirs (85.3 against 83.4 mm²), the peak facet pressure within 6 % of
//!   FEBio's (46.5 against 48.9 MPa);
//! - CalculiX on the deck `arthro export --inp` writes for the same case
//!   (the sphere a meshed rigid cap, C3D8R, the same penalty per current
//!   area) gives the same indentation within 1 % and the same nodal peak
//!   pressure within 3 % (measured, ccx 2.20: 0.4573 mm against 0.4562 mm,
//!   +0.24 %; 47.40 against 47.57 MPa, −0.4 %). Why 1 % and 3 %: the
//!   problem is the same to the element (C3D8R's one-point integration
//!   with hourglass control against the mean-dilatation hex: the peers'
//!   two codes differ by 0.6 % on this mesh) and to the faceted master
//!   (sag h²/8R = 0.0005 mm at the cap's 0.3 mm facets, 0.1 % of the
//!   indentation); a nodal peak is a one-node value on the steep edge of
//!   the profile, where the elements' stress recovery differs;
//! - near-incompressible (K = 1000 G), the indentation-controlled start with
//!   projected Newton and loose intermediate increments reaches the same
//!   equilibrium as plain force control (to 1e-6 relative, the Newton
//!   tolerance's order) in at most 40 Newton iterations, where plain force
//!   control needs over 150.

use crate::common;

use arthro::contact::indentation::{Indentation, IndentationResult};
use arthro::fe::SolverSettings;
use std::process::Command;

/// The problem of case `name` of the bundled benchmark study.
fn bench_case(name: &str) -> Indentation {
    let case = common::study_case("studies/bench_indentation.study", name);
    arthro::specimen::indentation::problem(&case).expect("an indentation case")
}

#[test]
fn peers_benchmark_matches_calculix_and_febio() {
    let r = bench_case("peers20/quarter/push").solve(None).unwrap();
    for (peer, d) in [("CalculiX", 0.4554), ("FEBio", 0.4525)] {
        let rel = (r.indentation - d).abs() / d;
        assert!(
            rel < 0.01,
            "indentation {:.5} mm vs {peer} {d} mm ({:.2} %)",
            r.indentation,
            100.0 * rel
        );
    }
    // the sphere carries the load
    assert!(
        (r.contact_force - 2000.0).abs() < 1e-6 * 2000.0,
        "{}",
        r.contact_force
    );
    // contact area (peers 83.41–83.46 mm²) from the faces' Gauss points in
    // contact, as the peers count it: within 3 % (a Gauss point stands for
    // a quarter face, 0.09 mm², against the patch's 0.3 mm edge band);
    // arthro's own nodal measure counts a half element ring more
    assert!(
        (r.facet_area - 83.4).abs() < 0.03 * 83.4,
        "facet area {} mm² vs 83.4",
        r.facet_area
    );
    assert!(r.nodal_area > r.facet_area);
    // peak face-average pressure against FEBio's facet average (48.9 MPa):
    // within 6 % (a mean of nodal pressures against one of Gauss-point
    // pressures; CalculiX's single integration point reads 50.8)
    assert!(
        (r.facet_peak_pressure - 48.9).abs() < 0.06 * 48.9,
        "facet peak {} MPa vs 48.9",
        r.facet_peak_pressure
    );
}

#[test]
fn exported_deck_solved_by_calculix_matches_arthro() {
    if !common::ccx_available() {
        return;
    }
    let p = bench_case("peers20/quarter/push");
    let dir = tempfile::tempdir().unwrap();
    let mut deck = Vec::new();
    let read = p.write_ccx_deck(&mut deck).unwrap();
    std::fs::write(dir.path().join("job.inp"), &deck).unwrap();
    let out = Command::new("ccx")
        .args(["-i", "job"])
        .current_dir(dir.path())
        .env("OMP_NUM_THREADS", "1")
        .env("CCX_NPROC_EQUATION_SOLVER", "1")
        .output()
        .expect("run ccx");
    let log = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success() && !log.contains("*ERROR") && log.contains("Job finished"),
        "ccx failed:\n{}",
        log.lines().rev().take(30).collect::<Vec<_>>().join("\n")
    );
    let dat = std::fs::read_to_string(dir.path().join("job.dat")).unwrap();
    // the last table is the end of the step (time 1)
    let last_time = dat
        .lines()
        .rev()
        .find(|l| l.contains("displacements (vx,vy,vz)"))
        .and_then(|l| l.split_whitespace().last()?.parse::<f64>().ok());
    assert_eq!(last_time, Some(1.0), "ccx did not reach the full load");
    let ccx = read.read(&dat).unwrap();
    let r = p.solve(None).unwrap();
    let rel = (ccx.indentation - r.indentation) / r.indentation;
    println!(
        "indentation: arthro {:.5} mm, ccx {:.5} mm ({:+.2} %); nodal peak: arthro {:.3} MPa, ccx {:.3} MPa",
        r.indentation,
        ccx.indentation,
        100.0 * rel,
        r.peak_pressure,
        ccx.peak_pressure
    );
    assert!(rel.abs() < 0.01, "indentation {rel:+e}");
    let rel = (ccx.peak_pressure - r.peak_pressure) / r.peak_pressure;
    assert!(rel.abs() < 0.03, "nodal peak {rel:+e}");
}

#[test]
fn near_incompressible_fast_path_reaches_the_plain_equilibrium() {
    let study = bench_case("ni20/quarter/push");
    let fast = study.solve(None).unwrap();
    let plain = Indentation {
        settings: SolverSettings::default(),
        approach: None,
        ..study
    }
    .solve(None)
    .unwrap();
    let its = |r: &IndentationResult| r.history.iterations.len();
    assert!(its(&fast) <= 40, "fast path: {} iterations", its(&fast));
    assert!(its(&plain) > 150, "plain path: {} iterations", its(&plain));
    let rel = (fast.indentation - plain.indentation).abs() / plain.indentation;
    assert!(
        rel < 1e-6,
        "indentation {} vs {} ({rel:e})",
        fast.indentation,
        plain.indentation
    );
    let rel = (fast.peak_pressure - plain.peak_pressure).abs() / plain.peak_pressure;
    assert!(
        rel < 1e-5,
        "peak {} vs {}",
        fast.peak_pressure,
        plain.peak_pressure
    );
}
