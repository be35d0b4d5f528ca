//! DEA against the elastic-foundation (Winkler) closed form.
//!
//! Reference: a rigid paraboloid of radius R pressed by a force P on a thin
//! layer of thickness h and constrained modulus M on a rigid base, with the
//! layer modelled as independent springs, p = M δ / h and δ(r) = δ0 − r²/(2R):
//! contact radius a⁴ = 4PRh/(πM), pressure p(r) = M (a² − r²)/(2Rh)
//! (`shared/reference/published.md`, compressible thin-layer limit; derived
//! again in the test comment below). This is exactly the DEA model, so the
//! only error is the facet discretisation: with 0.05 mm facets and
//! a ≈ 3.55 mm the contact edge is resolved to ~1.5% of a; tolerances: peak
//! pressure 1%, contact area 3%, force balance 1e-9 relative.
//!
//! Derivation: P = ∫₀ᵃ (M/h)(δ0 − r²/2R) 2πr dr with a² = 2Rδ0 gives
//! P = πMa⁴/(4Rh).

use arthro::dea::{self, Facet, Indenter};

/// A paraboloid z = z0 + r²/(2R) above the layer; vertical signed distance.
struct Paraboloid {
    z0: f64,
    radius: f64,
}

impl Indenter for Paraboloid {
    fn signed_distance(&self, x: [f64; 3], u: [f64; 3]) -> f64 {
        let (dx, dy) = (x[0] - u[0], x[1] - u[1]);
        (self.z0 + u[2] + (dx * dx + dy * dy) / (2.0 * self.radius)) - x[2]
    }
}

fn layer(spacing: f64, half: f64, m: f64, h: f64) -> Vec<Facet> {
    let n = (2.0 * half / spacing).round() as usize;
    let mut out = Vec::with_capacity(n * n);
    for i in 0..n {
        for j in 0..n {
            out.push(Facet {
                centre: [
                    -half + (i as f64 + 0.5) * spacing,
                    -half + (j as f64 + 0.5) * spacing,
                    0.0,
                ],
                area: spacing * spacing,
                normal: [0.0, 0.0, 1.0],
                stiffness: m / h,
            });
        }
    }
    out
}

#[test]
fn rigid_paraboloid_on_springs_matches_the_elastic_foundation_solution() {
    let (r, h, m, p) = (25.0, 1.0, 10.0, 50.0);
    let a_exact = (4.0 * p * r * h / (std::f64::consts::PI * m)).powf(0.25);
    let p0_exact = m * a_exact * a_exact / (2.0 * r * h);
    let mut errors = Vec::new();
    for spacing in [0.2, 0.1, 0.05] {
        let facets = layer(spacing, 5.0, m, h);
        let ind = Paraboloid { z0: 0.3, radius: r };
        let s = dea::solve(&facets, &ind, [0.0, 0.0, -p], 1e-12).unwrap();
        let area: f64 = facets
            .iter()
            .zip(&s.pressure)
            .filter(|(_, q)| **q > 0.0)
            .map(|(f, _)| f.area)
            .sum();
        let a = (area / std::f64::consts::PI).sqrt();
        let peak = s.pressure.iter().cloned().fold(0.0, f64::max);
        assert!(
            (s.contact_force[2] - p).abs() <= 1e-9 * p,
            "force balance {:?}",
            s.contact_force
        );
        // The pressure field is the closed form sampled at the facets.
        let d0 = -(ind.z0 + s.translation[2]);
        let worst = facets
            .iter()
            .zip(&s.pressure)
            .map(|(f, q)| {
                let rr = f.centre[0].powi(2) + f.centre[1].powi(2);
                (q - (m / h * (d0 - rr / (2.0 * r))).max(0.0)).abs()
            })
            .fold(0.0, f64::max);
        assert!(worst < 1e-9, "pressure field deviates by {worst}");
        eprintln!(
            "spacing {spacing}: a = {a:.4} (exact {a_exact:.4}), peak = {peak:.4} (exact {p0_exact:.4}), {} iterations",
            s.iterations
        );
        errors.push((
            (a - a_exact).abs() / a_exact,
            (peak - p0_exact).abs() / p0_exact,
        ));
    }
    let (ea, ep) = errors[2];
    assert!(ea < 0.03, "contact radius error {ea}");
    assert!(ep < 0.01, "peak pressure error {ep}");
    // Refinement reduces the error.
    assert!(
        errors[2].0 <= errors[0].0 + 1e-12 && errors[2].1 <= errors[0].1 + 1e-12,
        "{errors:?}"
    );
}

#[test]
fn an_off_axis_load_moves_the_indenter_sideways_until_balanced() {
    // A sphere in a spherical socket of springs: the load direction decides
    // where contact centres (the hip's "contact moves with the load").
    let (rs, m, h) = (25.0, 10.0, 2.0);
    let mut facets = Vec::new();
    let n = 60;
    for i in 0..n {
        for j in 0..n {
            let th = 1.2 * (i as f64 + 0.5) / n as f64; // polar angle from -z, up to ~69°
            let ph = 2.0 * std::f64::consts::PI * (j as f64 + 0.5) / n as f64;
            let d = [th.sin() * ph.cos(), th.sin() * ph.sin(), -th.cos()];
            let rr = rs + 0.05;
            let area =
                rr * rr * th.sin() * (1.2 / n as f64) * (2.0 * std::f64::consts::PI / n as f64);
            facets.push(Facet {
                centre: [rr * d[0], rr * d[1], rr * d[2]],
                area,
                normal: [-d[0], -d[1], -d[2]],
                stiffness: m / h,
            });
        }
    }
    let ball = dea::SphereIndenter {
        centre: [0.0; 3],
        radius: rs,
    };
    let load = [0.3, 0.0, -1.0];
    let scale = 1000.0 / (1.0f64 + 0.09).sqrt();
    let force = [load[0] * scale, 0.0, load[2] * scale];
    let s = dea::solve(&facets, &ball, force, 1e-10).unwrap();
    for (c, f) in s.contact_force.iter().zip(force) {
        assert!((c + f).abs() < 1e-6, "{:?}", s.contact_force);
    }

    // Pressure-weighted centroid leans towards +x.
    let (mut wx, mut w) = (0.0, 0.0);
    for (f, p) in facets.iter().zip(&s.pressure) {
        wx += p * f.area * f.centre[0];
        w += p * f.area;
    }
    assert!(wx / w > 3.0, "centroid x = {}", wx / w);
}
