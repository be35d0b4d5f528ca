//! The solve stage through the runner, checked against a closed form.
//!
//! Reference: confined compression of two bonded layers is a homogeneous
//! uniaxial strain in each layer, F = diag(1, 1, s). With FEBio's coupled
//! neo-Hookean cartilage, W = G/2 (I1 - 3) - G ln J + λ/2 (ln J)², λ = K - 2G/3,
//! the axial Cauchy stress is σ = (G (s² - 1) + λ ln s) / s; with St
//! Venant-Kirchhoff bone, σ = s (λ_b + 2μ_b)(s² - 1)/2. Equilibrium makes σ
//! equal in both layers and h_c s_c + h_b s_b = H - d fixes the stretches;
//! the reaction is σ times the (unchanged) cross-section. The FE solution of a
//! homogeneous field is exact up to the Newton tolerance, so the tolerance is
//! 1e-6 relative.

use arthro::runner::stages::StandardPipeline;
use arthro::runner::{self, RunOptions, Status};

fn cartilage_stress(s: f64, g: f64, k: f64) -> f64 {
    let lambda = k - 2.0 * g / 3.0;
    (g * (s * s - 1.0) + lambda * s.ln()) / s
}

fn bone_stress(s: f64, e: f64, nu: f64) -> f64 {
    let lambda = e * nu / ((1.0 + nu) * (1.0 - 2.0 * nu));
    let mu = e / (2.0 * (1.0 + nu));
    s * (lambda + 2.0 * mu) * (s * s - 1.0) / 2.0
}

/// Stretch with a given stress by bisection on (0.2, 1].
fn stretch_for(stress: f64, f: impl Fn(f64) -> f64) -> f64 {
    let (mut lo, mut hi) = (0.2, 1.0);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if f(mid) < stress { lo = mid } else { hi = mid }
    }
    0.5 * (lo + hi)
}

/// Compressive force (N) for top displacement d (mm) of the block.
fn confined_force(d: f64) -> f64 {
    let (hc, hb, area) = (2.0, 2.0, 16.0);
    let (g, k, e, nu) = (1.37, 16.67, 100.0, 0.3);
    // Find the (negative) stress whose stretches add up to H - d.
    let total = |sigma: f64| {
        hc * stretch_for(sigma, |s| cartilage_stress(s, g, k))
            + hb * stretch_for(sigma, |s| bone_stress(s, e, nu))
    };
    let (mut lo, mut hi) = (-50.0, 0.0);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if total(mid) < hc + hb - d {
            lo = mid
        } else {
            hi = mid
        }
    }
    -0.5 * (lo + hi) * area
}

#[test]
fn confined_block_matches_the_closed_form() {
    let src = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/studies/block_compression.study"
    ))
    .unwrap();
    let study = arthro::study::check_source(&src).unwrap();
    let cache = tempfile::tempdir().unwrap();
    let report = runner::run(
        &study,
        &StandardPipeline,
        &RunOptions {
            jobs: 2,
            only: Some("confined/*".into()),
            quiet: true,
            cache_dir: cache.path().into(),
        },
    )
    .unwrap();
    for c in &report.cases {
        let solve = c
            .stages
            .iter()
            .find(|s| s.stage == arthro::measure::Stage::Solve)
            .unwrap();
        assert_eq!(solve.status, Status::Computed, "{}", c.case.name);
        let m = c.metrics();
        let d_mm = m["top_displacement"] * 1e3;
        let f = m["reaction_force"];
        let expected = confined_force(d_mm);
        let rel = (f - expected).abs() / expected;
        eprintln!(
            "{}: d = {d_mm:.6} mm, F = {f:.6} N, closed form {expected:.6} N, rel {rel:.2e}",
            c.case.name
        );
        assert!(rel < 1e-6, "{}: {f} vs {expected}", c.case.name);
    }
}
