//! Contact measures of a solve's raw contact field: the peak pressure, and
//! the area, mean pressure and pressure-weighted antero-posterior centre
//! of the faces above a threshold (the paper's "elements above 0.1 MPa
//! count as in contact"). Inputs in solver units (MPa, mm², mm), metrics SI.

use super::Metrics;
use crate::study::units::solver::{area_si, length_si, pressure_si};
use serde::{Deserialize, Serialize};

/// One face (or DEA facet) of a contact surface as a solve leaves it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ContactFace {
    /// Contact pressure on the face, MPa.
    pub pressure: f64,
    /// Its area, mm².
    pub area: f64,
    /// The antero-posterior (y) coordinate of its centre, mm.
    pub y: f64,
}

/// `peak_pressure` (all faces), and `contact_area`, `mean_pressure`
/// (contact force over contact area) and `contact_ap` (pressure-weighted
/// mean y) of the faces whose pressure exceeds `threshold` (MPa).
pub fn surface_metrics(faces: &[ContactFace], threshold: f64) -> Metrics {
    let (mut area, mut load, mut peak, mut ap, mut w) = (0.0, 0.0, 0.0f64, 0.0, 0.0);
    for f in faces {
        peak = peak.max(f.pressure);
        if f.pressure > threshold {
            area += f.area;
            load += f.pressure * f.area;
            ap += f.pressure * f.area * f.y;
            w += f.pressure * f.area;
        }
    }
    let mut m = Metrics::new();
    m.insert("peak_pressure".into(), pressure_si(peak));
    m.insert(
        "mean_pressure".into(),
        if area > 0.0 {
            pressure_si(load / area)
        } else {
            0.0
        },
    );
    m.insert("contact_area".into(), area_si(area));
    m.insert(
        "contact_ap".into(),
        if w > 0.0 { length_si(ap / w) } else { 0.0 },
    );
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two faces above the threshold and one below: the area and force of
    /// the two, the peak of all three.
    #[test]
    fn faces_above_the_threshold_count() {
        let faces = [
            ContactFace {
                pressure: 2.0,
                area: 3.0,
                y: 1.0,
            },
            ContactFace {
                pressure: 1.0,
                area: 1.0,
                y: -3.0,
            },
            ContactFace {
                pressure: 0.05,
                area: 10.0,
                y: 7.0,
            },
        ];
        let m = surface_metrics(&faces, 0.1);
        assert_eq!(m["peak_pressure"], 2.0e6);
        assert_eq!(m["contact_area"], 4.0e-6);
        assert_eq!(m["mean_pressure"], 7.0 / 4.0 * 1e6);
        assert_eq!(m["contact_ap"], (6.0 - 3.0) / 7.0 / 1e3);
        let none = surface_metrics(&faces, 5.0);
        assert_eq!(none["contact_area"], 0.0);
        assert_eq!(none["mean_pressure"], 0.0);
        assert_eq!(none["peak_pressure"], 2.0e6);
    }
}
