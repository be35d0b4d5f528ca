//! Placing the synthetic femur at a flexion angle: the rotation about the
//! flexion axis and the translation that brings the condyles to the
//! plateaus at the placement gap ([`place_femur`]). mm, deg.

use super::*;

/// Rigid placement of the femur at a flexion angle: `x = R·X_f + t`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FemurPlacement {
    /// Flexion angle (deg).
    pub flexion_deg: f64,
    /// Rotation matrix (rows), `+φ` about `+x`.
    pub rotation: [[f64; 3]; 3],
    /// Translation (mm): `(0, 0, t_z)`.
    pub translation: [f64; 3],
    /// Minimal vertical gap reached (mm), = `placement_gap` up to the
    /// search tolerance.
    pub min_gap: f64,
    /// Femur-frame point `(condyle, u, θ)` where the minimum occurs.
    pub contact: (Condyle, f64, f64),
}

impl FemurPlacement {
    /// Map a femur-frame point to the global frame.
    pub fn apply(&self, x: [f64; 3]) -> [f64; 3] {
        let r = &self.rotation;
        std::array::from_fn(|i| {
            r[i][0] * x[0] + r[i][1] * x[1] + r[i][2] * x[2] + self.translation[i]
        })
    }

    /// Rotate a femur-frame vector to the global frame.
    pub fn rotate(&self, v: [f64; 3]) -> [f64; 3] {
        let r = &self.rotation;
        std::array::from_fn(|i| r[i][0] * v[0] + r[i][1] * v[1] + r[i][2] * v[2])
    }

    /// Flexion axis in the global frame `(point, direction)`.
    pub fn flexion_axis(&self) -> ([f64; 3], [f64; 3]) {
        (self.translation, [1.0, 0.0, 0.0])
    }
}

/// Rotation by `phi` (rad) about `+x`.
pub fn rotation_x(phi: f64) -> [[f64; 3]; 3] {
    let (s, c) = phi.sin_cos();
    [[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]]
}

/// The flexion angles (deg) the femur can be placed at, negative for
/// hyperextension.
pub const FLEXION_DEG: ParamRange = ParamRange::new(-30.0, 110.0);

/// Place the femur at `flexion_deg` by the positioning rule of the module
/// docs (rotate about the flexion axis, align the medial condyle's lowest
/// point antero-posteriorly with the bottom of the medial dish, then
/// translate along the load axis to a minimal vertical gap
/// `placement_gap` over the tibial compartments).
/// The minimum is found on a 0.25 mm × 0.25° grid of the intact femoral
/// articular surface, refined by a pattern search to 1e-9 mm.
pub fn place_femur(g: &KneeGeometry, flexion_deg: f64) -> Result<FemurPlacement, KneeError> {
    if !FLEXION_DEG.contains(flexion_deg) {
        return Err(KneeError::OutOfRange {
            name: "flexion_deg",
            value: flexion_deg,
            range: FLEXION_DEG,
        });
    }
    let rot = rotation_x(flexion_deg.to_radians());
    let mut unplaced = FemurPlacement {
        flexion_deg,
        rotation: rot,
        translation: [0.0; 3],
        min_gap: 0.0,
        contact: (Condyle::Medial, 0.0, 0.0),
    };
    let p = &g.params;
    let (t0, t1) = (
        p.profile_min_deg.to_radians(),
        p.profile_max_deg.to_radians(),
    );
    // antero-posterior alignment: the lowest point of the medial condyle's
    // centre line above the bottom of the medial dish
    let low_y = |t: f64| {
        let x = unplaced.apply(g.femoral_articular_point(Condyle::Medial, 0.0, t));
        (x[2], x[1])
    };
    let nt = ((t1 - t0).to_degrees() / 0.25).ceil() as usize;
    let mut lowest = (f64::INFINITY, 0.0, t0);
    for j in 0..=nt {
        let t = t0 + (t1 - t0) * j as f64 / nt as f64;
        let (z, y) = low_y(t);
        if z < lowest.0 {
            lowest = (z, y, t);
        }
    }
    let mut step = 0.25f64.to_radians();
    while step > 1e-10 {
        let mut moved = false;
        for dt in [step, -step] {
            let t = (lowest.2 + dt).clamp(t0, t1);
            let (z, y) = low_y(t);
            if z < lowest.0 {
                lowest = (z, y, t);
                moved = true;
            }
        }
        if !moved {
            step *= 0.5;
        }
    }
    unplaced.translation[1] = p.medial_plateau.centre_y - lowest.1;
    // vertical gap at zero translation
    let gap = |c: Condyle, u: f64, t: f64| -> Option<f64> {
        let x = unplaced.apply(g.femoral_articular_point(c, u, t));
        let k = g.plateau_at(x[0], x[1])?;
        Some(x[2] - g.tibial_articular(k, x[0], x[1]))
    };
    let mut best: Option<(f64, Condyle, f64, f64)> = None;
    for c in [Condyle::Medial, Condyle::Lateral] {
        let w = p.condyle(c).width / 2.0;
        let nu = (2.0 * w / 0.25).ceil() as usize;
        let nt = ((t1 - t0).to_degrees() / 0.25).ceil() as usize;
        for i in 0..=nu {
            let u = -w + 2.0 * w * i as f64 / nu as f64;
            for j in 0..=nt {
                let t = t0 + (t1 - t0) * j as f64 / nt as f64;
                if let Some(d) = gap(c, u, t)
                    && best.is_none_or(|b| d < b.0)
                {
                    best = Some((d, c, u, t));
                }
            }
        }
    }
    let (mut d, c, mut u, mut t) = best.ok_or(KneeError::Placement(
        "no femoral point lies above a tibial compartment",
    ))?;
    let w = p.condyle(c).width / 2.0;
    let (mut su, mut st) = (0.25, 0.25f64.to_radians());
    while su > 1e-9 {
        let mut moved = false;
        for (du, dt) in [(su, 0.0), (-su, 0.0), (0.0, st), (0.0, -st)] {
            let (nu, nt) = ((u + du).clamp(-w, w), (t + dt).clamp(t0, t1));
            if let Some(nd) = gap(c, nu, nt)
                && nd < d
            {
                (d, u, t, moved) = (nd, nu, nt, true);
            }
        }
        if !moved {
            su *= 0.5;
            st *= 0.5;
        }
    }
    let tz = p.placement_gap - d;
    Ok(FemurPlacement {
        translation: [0.0, unplaced.translation[1], tz],
        min_gap: p.placement_gap,
        contact: (c, u, t),
        ..unplaced
    })
}
