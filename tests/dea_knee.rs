//! Knee DEA: the foundation solver against the closed-form paraboloid on a
//! Winkler foundation, and the knee model's force balance and trends.

use arthro::dea::knee::{
    KneeDeaAdjust, KneeDeaOptions, compute_knee_dea, sample_geometry, solve_foundation,
    solve_knee_dea,
};
use arthro::runner::knee::KneeRecipe;

/// Rigid paraboloid z = r²/2R on a Winkler foundation of modulus k:
/// p0 = k δ, a² = 2Rδ, F = π k R δ².
#[test]
fn paraboloid_on_winkler_foundation_matches_closed_form() {
    let (r, k, force) = (20.0, 4.0, 300.0);
    let h = 0.05;
    let n = 321;
    let (mut ks, mut ar, mut gap, mut pos) = (vec![], vec![], vec![], vec![]);
    for j in 0..n {
        for i in 0..n {
            let (x, y) = ((i as f64 - 160.0) * h, (j as f64 - 160.0) * h);
            ks.push(k);
            ar.push(h * h);
            gap.push((x * x + y * y) / (2.0 * r));
            pos.push((x * x + y * y).sqrt());
        }
    }
    let (w, p) = solve_foundation(&ks, &ar, &gap, force).unwrap();
    let delta = (force / (std::f64::consts::PI * k * r)).sqrt();
    assert!((w - delta).abs() / delta < 2e-3, "approach {w} vs {delta}");
    let p0 = p.iter().cloned().fold(0.0, f64::max);
    assert!((p0 - k * delta).abs() / (k * delta) < 2e-3, "peak {p0}");
    let a = (2.0 * r * delta).sqrt();
    let loaded = p.iter().filter(|&&v| v > 0.0).count() as f64 * h * h;
    let exact = std::f64::consts::PI * a * a;
    assert!(
        (loaded - exact).abs() / exact < 0.01,
        "area {loaded} vs {exact}"
    );
    // the pressure profile is p0 (1 − r²/a²)
    for (pi, ri) in p.iter().zip(&pos) {
        let e = (k * delta * (1.0 - ri * ri / (a * a))).max(0.0);
        assert!((pi - e).abs() < 5e-3 * k * delta);
    }
    assert!(solve_foundation(&[], &[], &[], 1.0).is_err());
    assert!(solve_foundation(&[1.0], &[1.0], &[0.0], -1.0).is_err());
}

#[test]
fn knee_dea_balances_the_load_and_follows_the_physics() {
    let recipe = KneeRecipe::default();
    let opts = KneeDeaOptions::default();
    let t = std::time::Instant::now();
    let (sol, map) = compute_knee_dea(&recipe, &opts).unwrap();
    eprintln!(
        "knee DEA in {:.2} s: {:#?}",
        t.elapsed().as_secs_f64(),
        sol.metrics
    );
    let m = &sol.metrics;
    assert!((m["contact_force"] - 500.0).abs() < 1e-9);
    assert!((m["contact_force_medial"] + m["contact_force_lateral"] - 500.0).abs() < 1e-9);
    assert!(m["contact_force_medial"] > 0.0 && m["contact_force_lateral"] > 0.0);
    assert!(
        m["sensor_contact_area"] > m["contact_area"],
        "partial sensels inflate area"
    );
    assert!(map.values.iter().any(|&v| v > 0.0));
    // stiffer cartilage: smaller area, higher peak
    let geo = sample_geometry(&recipe, recipe.flexion_deg, &opts).unwrap();
    let base = solve_knee_dea(&geo, &recipe, &KneeDeaAdjust::default(), &opts).unwrap();
    assert_eq!(base.field, sol.field, "deterministic");
    let stiff = KneeDeaAdjust {
        cartilage_modulus_scale: 2.0,
        ..KneeDeaAdjust::default()
    };
    let s = solve_knee_dea(&geo, &recipe, &stiff, &opts).unwrap();
    assert!(s.metrics["contact_area"] < base.metrics["contact_area"]);
    assert!(s.metrics["peak_pressure"] > base.metrics["peak_pressure"]);
    // varus tilt loads the medial compartment more
    let varus = KneeDeaAdjust {
        varus_valgus_deg: 1.0,
        ..KneeDeaAdjust::default()
    };
    let v = solve_knee_dea(&geo, &recipe, &varus, &opts).unwrap();
    assert!(v.metrics["contact_force_medial"] > base.metrics["contact_force_medial"]);
}
