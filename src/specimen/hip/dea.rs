//! The synthetic hip's DEA solve (`method = dea`): rigid bones, cartilage
//! springs on the acetabular articular faces of the hip mesh
//! ([`crate::dea`]), the femoral head positioned by the FE solve's seating
//! rule. Lengths mm, moduli MPa, forces N.

use super::{HipMeshPayload, hip_of, load_force, rebuild_geometry};
use crate::measure::contact::ContactFace;
use crate::measure::{Metrics, Stage};
use crate::specimen::fail;
use crate::stage::{Product, StageError};
use crate::study::Case;
use crate::study::typed::MaterialLaw;
use serde::{Deserialize, Serialize};
use serde_json::json;
use std::collections::BTreeMap;

/// Everything the hip DEA solve needs besides the mesh and geometry (mm, N, MPa).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HipSolveRecipe {
    /// DEA settings: the constrained modulus and the force tolerance.
    pub dea: DeaSettings,
    /// Joint force applied to the femur (N), pushing the head into the acetabulum.
    pub force: [f64; 3],
}

/// DEA parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DeaSettings {
    /// Constrained modulus M = K + 4G/3 of the cartilage (MPa).
    pub modulus: f64,
    /// Force-balance tolerance, relative to the load.
    pub tolerance: f64,
}

/// The DEA solve recipe of a hip case, or why it cannot be solved.
pub fn hip_solve_recipe(case: &Case) -> Result<HipSolveRecipe, String> {
    dea_recipe(case, &hip_of(case)?.cartilage, load_force(case)?)
}

/// The DEA solve recipe of a case with this cartilage law and joint force
/// (N): the springs' constrained modulus and the study's tolerance.
pub fn dea_recipe(
    case: &Case,
    law: &MaterialLaw,
    force: [f64; 3],
) -> Result<HipSolveRecipe, String> {
    let modulus = match *law {
        MaterialLaw::NeoHookean { g, k }
        | MaterialLaw::NeoHookeanIncompressible { g, k }
        | MaterialLaw::NeoHookeanWith { g, k, .. } => crate::dea::constrained_modulus(k, g),
        MaterialLaw::Elastic { e, nu } => e * (1.0 - nu) / ((1.0 + nu) * (1.0 - 2.0 * nu)),
        MaterialLaw::Rigid => return Err("DEA needs a deformable cartilage material".into()),
    };
    Ok(HipSolveRecipe {
        dea: DeaSettings {
            modulus,
            tolerance: case.inputs.solver.tolerance.max(1e-12),
        },
        force,
    })
}

/// The femoral articular surface as a DEA indenter (rigid femur); a ray
/// that misses it (NaN radius) is no contact.
struct FemoralHead<'g> {
    surface: &'g crate::geometry::surface::Surface,
}

impl crate::dea::Indenter for FemoralHead<'_> {
    fn signed_distance(&self, x: [f64; 3], u: [f64; 3]) -> f64 {
        let d = [x[0] - u[0], x[1] - u[1], x[2] - u[2]];
        let r = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        r - self.surface.radius([d[0] / r, d[1] / r, d[2] / r])
    }
}

/// DEA springs on the acetabular articular faces of a hip mesh.
pub fn hip_facets(up: &HipMeshPayload, modulus: f64) -> Result<Vec<crate::dea::Facet>, StageError> {
    let g = rebuild_geometry(&up.geometry).map_err(|e| fail(Stage::Solve, e.message))?;
    acetabular_facets(&up.mesh, modulus, &|u| {
        let ha = g.acetabular_bone.radius(u) - g.acetabular_articular.radius(u);
        let hf = if g.femoral_cap.contains(u) {
            g.femoral_articular.radius(u) - g.femoral_bone.radius(u)
        } else {
            0.0
        };
        (ha, hf)
    })
}

/// DEA springs on the acetabular articular faces of a hip mesh, each of
/// stiffness `modulus / h`, h the sum of the positive acetabular and
/// femoral cartilage thicknesses `thickness(u)` gives along the facet's
/// direction `u` from the joint centre (mm; facets without cartilage are
/// left out).
pub fn acetabular_facets(
    hex: &crate::mesh::HexMesh,
    modulus: f64,
    thickness: &dyn Fn([f64; 3]) -> (f64, f64),
) -> Result<Vec<crate::dea::Facet>, StageError> {
    let faces = hex
        .face_sets
        .get("acetabular_articular")
        .ok_or_else(|| fail(Stage::Solve, "mesh has no face set `acetabular_articular`"))?;
    let mut facets = Vec::with_capacity(faces.len());
    for &(e, f) in faces {
        let conn = hex.elements[e];
        let q: Vec<[f64; 3]> = crate::fe::element::HEX8_FACES[f as usize]
            .iter()
            .map(|&i| hex.nodes[conn[i]])
            .collect();
        let c = [0, 1, 2].map(|a| 0.25 * (q[0][a] + q[1][a] + q[2][a] + q[3][a]));
        let d1 = [0, 1, 2].map(|a| q[2][a] - q[0][a]);
        let d2 = [0, 1, 2].map(|a| q[3][a] - q[1][a]);
        let mut n = [
            d1[1] * d2[2] - d1[2] * d2[1],
            d1[2] * d2[0] - d1[0] * d2[2],
            d1[0] * d2[1] - d1[1] * d2[0],
        ];
        let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
        let area = 0.5 * len;
        // Orient towards the joint centre (the femoral head).
        if n[0] * c[0] + n[1] * c[1] + n[2] * c[2] > 0.0 {
            n = n.map(|x| -x);
        }
        let n = n.map(|x| x / len);
        let r = (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt();
        let u = c.map(|x| x / r);
        let (ha, hf) = thickness(u);
        // NaN (a ray off a sheet) counts as no cartilage
        let h = ha.max(0.0) + hf.max(0.0);
        if !(h > 0.0 && area > 0.0) {
            continue;
        }
        facets.push(crate::dea::Facet {
            centre: c,
            area,
            normal: n,
            stiffness: modulus / h,
        });
    }
    Ok(facets)
}

/// The femoral head of the DEA after the FE solve's positioning rule:
/// translated by the seating `shift`, with the strain-free overlap that
/// remains at each facet (keyed by the facet centre's bits) removed.
struct SeatedHead<'g> {
    head: FemoralHead<'g>,
    shift: [f64; 3],
    overlap: BTreeMap<[u64; 3], f64>,
}

impl crate::dea::Indenter for SeatedHead<'_> {
    fn signed_distance(&self, x: [f64; 3], u: [f64; 3]) -> f64 {
        let v = [0, 1, 2].map(|k| u[k] + self.shift[k]);
        let off = self
            .overlap
            .get(&x.map(f64::to_bits))
            .copied()
            .unwrap_or(0.0);
        self.head.signed_distance(x, v) + off
    }
}

/// Seat the DEA femoral head as the FE solve seats the femur
/// ([`crate::contact::NodeToSegment::seat`] then
/// `adjust_initial_overclosure`): the translation t minimising
/// Σ A (g + n·t)² over the facets opposite femoral cartilage (Gauss–Newton,
/// repeated while it moves, at most 4 times; unconstrained directions left
/// alone), then the overlap still left at each facet is removed strain-free.
/// Returns the seated head, t and the largest removed overlap (mm).
fn seat_femoral_head<'g>(
    head: FemoralHead<'g>,
    facets: &[crate::dea::Facet],
    femoral_cartilage: &dyn Fn([f64; 3]) -> bool,
) -> (SeatedHead<'g>, [f64; 3], f64) {
    use crate::dea::Indenter;
    let opposite: Vec<bool> = facets
        .iter()
        .map(|f| {
            let r =
                (f.centre[0] * f.centre[0] + f.centre[1] * f.centre[1] + f.centre[2] * f.centre[2])
                    .sqrt();
            r > 0.0 && femoral_cartilage(f.centre.map(|x| x / r))
        })
        .collect();
    let mut t = nalgebra::Vector3::<f64>::zeros();
    for _ in 0..4 {
        let mut a = nalgebra::Matrix3::<f64>::zeros();
        let mut b = nalgebra::Vector3::<f64>::zeros();
        for (f, _) in facets.iter().zip(&opposite).filter(|(_, o)| **o) {
            let n = nalgebra::Vector3::from(f.normal);
            let gap = head.signed_distance(f.centre, [t[0], t[1], t[2]]);
            a += f.area * n * n.transpose();
            b -= f.area * gap * n;
        }
        let Some(dt) = crate::contact::least_squares_translation(&a, &b) else {
            break;
        };
        t += dt;
        if dt.norm() <= 1e-9 * (1.0 + t.norm()) {
            break;
        }
    }
    let shift = [t[0], t[1], t[2]];
    let mut overlap = BTreeMap::new();
    let mut worst = 0.0f64;
    for f in facets {
        let gap = head.signed_distance(f.centre, shift);
        if gap < 0.0 {
            worst = worst.max(-gap);
            overlap.insert(f.centre.map(f64::to_bits), -gap);
        }
    }
    (
        SeatedHead {
            head,
            shift,
            overlap,
        },
        shift,
        worst,
    )
}

/// The DEA solve of a hip case: rigid bones, cartilage springs; the
/// femoral head positioned by the FE solve's seating rule.
pub fn compute_hip_dea(up: &HipMeshPayload, r: &HipSolveRecipe) -> Result<Product, StageError> {
    let facets = hip_facets(up, r.dea.modulus)?;
    let g = rebuild_geometry(&up.geometry).map_err(|e| fail(Stage::Solve, e.message))?;
    solve_dea(
        &facets,
        &g.femoral_articular,
        &|u| g.femoral_cap.contains(u),
        r,
    )
}

/// The DEA solve of a hip on its acetabular `facets`, the rigid femoral
/// head's articular surface `femoral_articular` positioned by the FE
/// solve's seating rule over the facets whose direction has femoral
/// cartilage (`femoral_cartilage`).
pub fn solve_dea(
    facets: &[crate::dea::Facet],
    femoral_articular: &crate::geometry::surface::Surface,
    femoral_cartilage: &dyn Fn([f64; 3]) -> bool,
    r: &HipSolveRecipe,
) -> Result<Product, StageError> {
    let head = FemoralHead {
        surface: femoral_articular,
    };
    let (seated, seat, overlap) = seat_femoral_head(head, facets, femoral_cartilage);
    let sol = crate::dea::solve(facets, &seated, r.force, r.dea.tolerance)
        .map_err(|e| fail(Stage::Solve, e))?;
    // the raw contact field the measure stage reads, per facet
    let contact_faces: Vec<ContactFace> = facets
        .iter()
        .zip(&sol.pressure)
        .map(|(f, &pressure)| ContactFace {
            pressure,
            area: f.area,
            y: f.centre[1],
        })
        .collect();
    let force = sol.contact_force;
    let mut m = Metrics::new();
    m.insert(
        "contact_force".into(),
        (force[0] * force[0] + force[1] * force[1] + force[2] * force[2]).sqrt(),
    );
    let f = r.force;
    m.insert(
        "applied_force".into(),
        (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt(),
    );
    Ok(Product {
        summary: json!({
            "method": "dea",
            "constrained_modulus_mpa": r.dea.modulus,
            "facets": facets.len(),
            "femur_translation_mm": sol.translation,
            "seat_mm": seat,
            "initial_overlap_removed_mm": overlap,
            "newton_iterations": sol.iterations,
            "force_residual_n": sol.residual,
        }),
        metrics: m,
        payload: {
            let mut v = serde_json::to_value(&sol).map_err(|e| fail(Stage::Solve, e))?;
            if let Some(o) = v.as_object_mut() {
                o.insert("contact_faces".into(), json!(contact_faces));
            }
            serde_json::to_vec(&v).map_err(|e| fail(Stage::Solve, e))?
        },
    })
}
