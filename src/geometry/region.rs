//! Anatomical regions of the acetabular articular surface, for contact
//! measures (e.g. the paper's finding that contact moves posteriorly from
//! stair descent to walking).
//!
//! Positions are expressed in the acetabular chart of
//! [`AnatomicalFrame`](super::hip::AnatomicalFrame): polar angle `ψ` from the
//! acetabular pole (dome/fossa centre) and azimuth `φ` about the pole, from
//! superior (0°) towards anterior (90°), inferior (180°, the notch) and
//! posterior (270°). This is the acetabular clock face of a right hip seen
//! from lateral: 12 o'clock superior, 3 anterior, 6 inferior, 9 posterior.

use serde::{Deserialize, Serialize};

use super::hip::{HipGeometry, dot};

/// Quadrant of the acetabulum (split by the superior–inferior and
/// anterior–posterior planes through the acetabular axis).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Quadrant {
    /// Anterior and superior (clock 12–3).
    AnteroSuperior,
    /// Anterior and inferior (clock 3–6).
    AnteroInferior,
    /// Posterior and inferior (clock 6–9).
    PosteroInferior,
    /// Posterior and superior (clock 9–12).
    PosteroSuperior,
}

/// Region of a point on (or near) the acetabular articular surface.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AcetabularRegion {
    /// Polar angle from the acetabular pole (deg).
    pub polar_deg: f64,
    /// Azimuth about the pole from superior towards anterior, `[0, 360)` (deg).
    pub azimuth_deg: f64,
    /// Clock-face position, `[0, 12)` hours with 0 ≡ 12 o'clock (superior),
    /// 3 anterior, 6 inferior, 9 posterior.
    pub clock_hours: f64,
    /// Anterior half of the acetabulum (azimuth in (0°, 180°)).
    pub anterior: bool,
    /// Superior half (azimuth within 90° of superior).
    pub superior: bool,
    /// Quadrant.
    pub quadrant: Quadrant,
    /// Anatomical anterior coordinate `(p − joint centre)·ŷ` (mm): a
    /// continuous anterior(+)/posterior(−) measure in the global frame.
    pub anterior_mm: f64,
    /// Whether the direction lies on the lunate cartilage.
    pub on_cartilage: bool,
}

/// Region of point `p` (mm, global frame) of the acetabular surface of `g`.
/// Returns `None` for the joint centre itself (no direction).
pub fn acetabular_region(g: &HipGeometry, p: [f64; 3]) -> Option<AcetabularRegion> {
    let c = g.frame.joint_centre;
    let d = [p[0] - c[0], p[1] - c[1], p[2] - c[2]];
    let l = dot(d, d).sqrt();
    if !(l > 0.0 && l.is_finite()) {
        return None;
    }
    let u = [d[0] / l, d[1] / l, d[2] / l];
    let (psi, phi) = g.frame.acetabular_polar(u);
    let az = phi.to_degrees().rem_euclid(360.0);
    let anterior = az > 0.0 && az < 180.0;
    let superior = !(90.0..=270.0).contains(&az);
    let quadrant = match (anterior, superior) {
        (true, true) => Quadrant::AnteroSuperior,
        (true, false) => Quadrant::AnteroInferior,
        (false, false) => Quadrant::PosteroInferior,
        (false, true) => Quadrant::PosteroSuperior,
    };
    Some(AcetabularRegion {
        polar_deg: psi.to_degrees(),
        azimuth_deg: az,
        clock_hours: (az / 30.0).rem_euclid(12.0),
        anterior,
        superior,
        quadrant,
        anterior_mm: d[1],
        on_cartilage: g.lunate.contains(psi, phi),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::hip::{HipParams, synthesize};

    #[test]
    fn cardinal_directions() {
        let g = synthesize(&HipParams {
            fit_samples: 2000,
            ..HipParams::default()
        })
        .unwrap();
        let at = |psi_deg: f64, phi_deg: f64| {
            let u = g
                .frame
                .acetabular_direction(psi_deg.to_radians(), phi_deg.to_radians());
            acetabular_region(&g, [27.0 * u[0], 27.0 * u[1], 27.0 * u[2]]).unwrap()
        };
        let sup = at(60.0, 0.0);
        assert!(sup.superior && (sup.clock_hours.min(12.0 - sup.clock_hours)) < 1e-9);
        assert!(sup.on_cartilage);
        let ant = at(60.0, 90.0);
        assert!(ant.anterior && (ant.clock_hours - 3.0).abs() < 1e-9 && ant.anterior_mm > 0.0);
        assert_eq!(at(60.0, 45.0).quadrant, Quadrant::AnteroSuperior);
        assert_eq!(at(60.0, 300.0).quadrant, Quadrant::PosteroSuperior);
        let post = at(60.0, 270.0);
        assert!(!post.anterior && (post.clock_hours - 9.0).abs() < 1e-9 && post.anterior_mm < 0.0);
        let notch = at(70.0, 180.0);
        assert!(!notch.superior && !notch.on_cartilage);
        assert_eq!(at(60.0, 200.0).quadrant, Quadrant::PosteroInferior);
        assert_eq!(at(60.0, 120.0).quadrant, Quadrant::AnteroInferior);
        assert!((at(60.0, 120.0).polar_deg - 60.0).abs() < 1e-9);
        assert!(acetabular_region(&g, [0.0; 3]).is_none());
    }
}
