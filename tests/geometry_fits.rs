//! Sphere and conchoid fits: recovery of known shapes, noise, rigid-motion
//! invariance, and conchoid ≤ sphere error.

use arthro::geometry::fit::{FitError, conchoid_distance, fit_conchoid, fit_sphere};
use arthro::geometry::rng::SplitMix64;

type V = [f64; 3];

fn normalize(v: V) -> V {
    let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    [v[0] / l, v[1] / l, v[2] / l]
}

fn cross(a: V, b: V) -> V {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// Orthonormal frame (e1, e2, axis).
fn frame(axis: V) -> (V, V, V) {
    let n = normalize(axis);
    let t = if n[0].abs() < 0.9 {
        [1.0, 0.0, 0.0]
    } else {
        [0.0, 1.0, 0.0]
    };
    let e1 = normalize(cross(t, n));
    let e2 = cross(n, e1);
    (e1, e2, n)
}

/// Points on a cap of half-angle `cap` (rad) of the conchoid r = a + b cos θ
/// about `axis`, on rings of uniform azimuth (axisymmetric sampling).
fn conchoid_cap(
    centre: V,
    axis: V,
    a: f64,
    b: f64,
    cap: f64,
    rings: usize,
    per_ring: usize,
) -> Vec<V> {
    let (e1, e2, n) = frame(axis);
    let mut pts = Vec::new();
    for i in 0..rings {
        let th = cap * (i as f64 + 0.5) / rings as f64;
        let r = a + b * th.cos();
        for j in 0..per_ring {
            let ph = 2.0 * std::f64::consts::PI * (j as f64 + 0.3 * i as f64) / per_ring as f64;
            let (s, c) = th.sin_cos();
            let d = [
                s * ph.cos() * e1[0] + s * ph.sin() * e2[0] + c * n[0],
                s * ph.cos() * e1[1] + s * ph.sin() * e2[1] + c * n[1],
                s * ph.cos() * e1[2] + s * ph.sin() * e2[2] + c * n[2],
            ];
            pts.push([
                centre[0] + r * d[0],
                centre[1] + r * d[1],
                centre[2] + r * d[2],
            ]);
        }
    }
    pts
}

/// Rotation matrix from axis-angle (Rodrigues).
fn rotation(axis: V, angle: f64) -> [[f64; 3]; 3] {
    let k = normalize(axis);
    let (s, c) = angle.sin_cos();
    let v = 1.0 - c;
    [
        [
            c + k[0] * k[0] * v,
            k[0] * k[1] * v - k[2] * s,
            k[0] * k[2] * v + k[1] * s,
        ],
        [
            k[1] * k[0] * v + k[2] * s,
            c + k[1] * k[1] * v,
            k[1] * k[2] * v - k[0] * s,
        ],
        [
            k[2] * k[0] * v - k[1] * s,
            k[2] * k[1] * v + k[0] * s,
            c + k[2] * k[2] * v,
        ],
    ]
}

fn apply(m: &[[f64; 3]; 3], t: V, p: V) -> V {
    [
        m[0][0] * p[0] + m[0][1] * p[1] + m[0][2] * p[2] + t[0],
        m[1][0] * p[0] + m[1][1] * p[1] + m[1][2] * p[2] + t[1],
        m[2][0] * p[0] + m[2][1] * p[1] + m[2][2] * p[2] + t[2],
    ]
}

fn dist(a: V, b: V) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

fn noisy(points: &[V], sigma: f64, seed: u64) -> Vec<V> {
    let mut rng = SplitMix64::new(seed);
    points
        .iter()
        .map(|p| {
            [
                p[0] + sigma * rng.next_normal(),
                p[1] + sigma * rng.next_normal(),
                p[2] + sigma * rng.next_normal(),
            ]
        })
        .collect()
}

#[test]
fn sphere_recovered_exactly_from_a_cap() {
    let c = [3.0, -2.0, 7.5];
    let pts = conchoid_cap(c, [0.3, 0.2, 1.0], 25.055, 0.0, 1.6, 30, 40);
    let f = fit_sphere(&pts).unwrap();
    assert!(dist(f.centre, c) < 1e-6, "{:?}", f.centre);
    assert!((f.radius - 25.055).abs() < 1e-6);
    assert!(f.fit_error < 1e-6 && f.max_distance < 1e-6);
    assert_eq!(f.n_points, pts.len());
}

#[test]
fn sphere_with_noise_is_close_and_error_matches_noise() {
    let c = [0.0, 0.0, 0.0];
    let pts = conchoid_cap(c, [0.0, 0.0, 1.0], 27.623, 0.0, 1.5, 40, 60);
    let pts = noisy(&pts, 0.05, 7);
    let f = fit_sphere(&pts).unwrap();
    assert!(dist(f.centre, c) < 0.02, "{:?}", f.centre);
    assert!((f.radius - 27.623).abs() < 0.02);
    // orthogonal noise component has sd 0.05
    assert!((f.fit_error - 0.05).abs() < 0.005, "{}", f.fit_error);
}

#[test]
fn conchoid_recovered_exactly() {
    let c = [1.0, 2.0, -3.0];
    let axis = normalize([-0.7, 0.2, 0.65]);
    let (a, b) = (24.039, 7.544);
    let pts = conchoid_cap(c, axis, a, b, 1.9, 40, 48);
    let f = fit_conchoid(&pts).unwrap();
    assert!((f.a - a).abs() < 1e-6, "a = {}", f.a);
    assert!((f.b - b).abs() < 1e-6, "b = {}", f.b);
    assert!(dist(f.centre, c) < 1e-6, "{:?}", f.centre);
    assert!(f.fit_error < 1e-6);
    assert!(f.fit_error <= f.sphere.fit_error);
    assert!(f.sphere.fit_error > 0.1, "a limaçon is not a sphere");
    for p in &pts {
        assert!(conchoid_distance(*p, c, axis, a, b).abs() < 1e-9);
    }
}

#[test]
fn conchoid_with_noise() {
    let c = [0.0; 3];
    let axis = [0.0, 0.0, 1.0];
    let pts = noisy(&conchoid_cap(c, axis, 24.0, 5.0, 1.8, 40, 60), 0.02, 11);
    let f = fit_conchoid(&pts).unwrap();
    assert!((f.a - 24.0).abs() < 0.05, "a = {}", f.a);
    assert!((f.b - 5.0).abs() < 0.05, "b = {}", f.b);
    assert!((f.fit_error - 0.02).abs() < 0.003, "{}", f.fit_error);
}

#[test]
fn conchoid_of_a_sphere_has_zero_b() {
    let pts = noisy(
        &conchoid_cap([0.0; 3], [0.0, 1.0, 0.0], 27.6, 0.0, 1.5, 30, 40),
        0.01,
        3,
    );
    let f = fit_conchoid(&pts).unwrap();
    // For a sphere, b and the centre offset s are nearly interchangeable
    // (a sphere seen from c + s·n is r ≈ R − s cos θ + O(s²/R)), so with noise
    // only the combination is identified: b ≈ −s, and the surface is the sphere.
    assert!(f.b.abs() < 0.5, "b = {}", f.b);
    assert!(
        (f.b + f.offset).abs() < 0.01,
        "b = {}, s = {}",
        f.b,
        f.offset
    );
    assert!((f.a - 27.6).abs() < 0.1);
    assert!(f.fit_error <= f.sphere.fit_error);
    assert!(f.sphere.fit_error - f.fit_error < 1e-3);
}

#[test]
fn fits_invariant_under_rigid_motion() {
    let base = noisy(
        &conchoid_cap([0.5, -1.0, 2.0], [0.1, 0.3, 1.0], 25.0, 3.0, 1.7, 30, 40),
        0.1,
        5,
    );
    let rot = rotation([0.3, -0.8, 0.5], 1.234);
    let t = [100.0, -50.0, 25.0];
    let moved: Vec<V> = base.iter().map(|p| apply(&rot, t, *p)).collect();
    let s0 = fit_sphere(&base).unwrap();
    let s1 = fit_sphere(&moved).unwrap();
    assert!((s0.radius - s1.radius).abs() < 1e-9);
    assert!((s0.fit_error - s1.fit_error).abs() < 1e-9);
    assert!(dist(apply(&rot, t, s0.centre), s1.centre) < 1e-9);
    let c0 = fit_conchoid(&base).unwrap();
    let c1 = fit_conchoid(&moved).unwrap();
    assert!((c0.a - c1.a).abs() < 1e-9, "{} {}", c0.a, c1.a);
    assert!((c0.b - c1.b).abs() < 1e-9, "{} {}", c0.b, c1.b);
    assert!((c0.fit_error - c1.fit_error).abs() < 1e-9);
    assert!(dist(apply(&rot, t, c0.centre), c1.centre) < 1e-8);
    let ax = apply(&rot, [0.0; 3], c0.axis);
    assert!(dist(ax, c1.axis) < 1e-9);
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    assert!(matches!(
        fit_sphere(&[[0.0; 3]; 3]),
        Err(FitError::TooFewPoints { .. })
    ));
    let coplanar: Vec<V> = (0..20)
        .map(|i| [i as f64, (i * i % 7) as f64, 0.0])
        .collect();
    assert!(matches!(
        fit_sphere(&coplanar),
        Err(FitError::Degenerate(_))
    ));
    let mut pts = conchoid_cap([0.0; 3], [0.0, 0.0, 1.0], 20.0, 0.0, 1.0, 5, 8);
    pts[3][1] = f64::NAN;
    assert!(matches!(
        fit_sphere(&pts),
        Err(FitError::NonFinite { index: 3 })
    ));
    // full, symmetric sphere: conchoid axis undefined
    let full = conchoid_cap(
        [0.0; 3],
        [0.0, 0.0, 1.0],
        20.0,
        0.0,
        std::f64::consts::PI,
        40,
        40,
    );
    assert!(matches!(fit_conchoid(&full), Err(FitError::Degenerate(_))));
}

mod prop {
    use super::*;
    use proptest::prelude::*;

    /// Regression: sphere data (b = 0) with noise once gave a conchoid error a
    /// round-off above the sphere's (found by the property below in CI).
    #[test]
    fn conchoid_on_noisy_sphere_data_is_no_worse_than_the_sphere() {
        let pts = noisy(
            &conchoid_cap([0.0; 3], [0.2, -0.4, 1.0], 25.0, 0.0, 1.6, 12, 16),
            0.054102135212416684,
            3117,
        );
        let f = fit_conchoid(&pts).unwrap();
        assert!(
            f.fit_error <= f.sphere.fit_error,
            "{} > {}",
            f.fit_error,
            f.sphere.fit_error
        );
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        #[test]
        fn conchoid_error_never_above_sphere_error(seed in 0u64..10_000, b in -6.0f64..6.0, sigma in 0.0f64..0.5) {
            let pts = noisy(&conchoid_cap([0.0; 3], [0.2, -0.4, 1.0], 25.0, b, 1.6, 12, 16), sigma, seed);
            let f = fit_conchoid(&pts).unwrap();
            prop_assert!(f.fit_error <= f.sphere.fit_error);
        }
    }
}
