//! The sphere-on-layer benchmark of `reference/peers.md` (R = 25 mm on a
//! 1.5 mm neo-Hookean layer, quarter model, 2000 N, penalty 2000 MPa/mm)
//! through [`arthro::contact::indentation`], at the peers' 20 × 20 × 4
//! mesh:
//! - with the penalty acting per current area, as CalculiX and FEBio apply
//!   it, the indentation matches theirs (CalculiX C3D8R 0.4554 mm, FEBio
//!   0.4525 mm) within 1 %: the two peers differ by 0.6 % from each other,
//!   and arthro's mean-dilatation hex8 is a third element formulation
//!   (measured: 0.4562 mm); the Gauss-point contact area within 3 % of
//!   theirs (85.3 against 83.4 mm²), the peak facet pressure within 6 % of
//!   FEBio's (46.5 against 48.9 MPa);
//! - near-incompressible (K = 1000 G), the indentation-controlled start with
//!   projected Newton and loose intermediate increments reaches the same
//!   equilibrium as plain force control (to 1e-6 relative, the Newton
//!   tolerance's order) in at most 40 Newton iterations, where plain force
//!   control needs over 150.

use arthro::contact::PenaltyArea;
use arthro::contact::indentation::Indentation;
use arthro::fe::SolverSettings;

#[test]
fn peers_benchmark_with_current_area_penalty_matches_calculix_and_febio() {
    let p = Indentation {
        penalty_area: PenaltyArea::Current,
        ..Indentation::peers(20, 4)
    };
    let r = p.solve(None).unwrap();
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
fn near_incompressible_fast_path_reaches_the_plain_equilibrium() {
    let fast = Indentation::near_incompressible(20, 4).solve(None).unwrap();
    let plain = Indentation {
        settings: SolverSettings::default(),
        approach: None,
        ..Indentation::near_incompressible(20, 4)
    }
    .solve(None)
    .unwrap();
    let its = |r: &arthro::contact::indentation::IndentationResult| r.history.iterations.len();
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
