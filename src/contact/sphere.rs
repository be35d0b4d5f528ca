//! Analytic rigid sphere as master surface.
//!
//! The sphere's centre is a model node `c` (not in any element): tie it to
//! a rigid body for force control (its force then reaches the body through
//! the solver's kinematic coupling; a sphere's contact forces all pass
//! through the centre, so applying their resultant there is exact for the
//! moment too), or prescribe its displacement for displacement control.
//! Centre position x_c = X_c + u_c + `offset` (the offset is the geometric
//! pre-contact closure of [`RigidSphere::close_gap_along`]).
//!
//! Gap g = |x_s − x_c| − R, normal n = (x_s − x_c)/|x_s − x_c|; pressure
//! p = ⟨λ − ε g⟩, force p A_s n on the slave node and −p A_s n on the
//! centre. The tangent is complete: with d = |x_s − x_c|,
//! K_ss = ε A nnᵀ − p A (I − nnᵀ)/d, blocks [[K, −K], [−K, K]] on (s, c).

use std::sync::Mutex;

use rayon::prelude::*;

use super::surface::{HexFace, Surface, Vec3, current_positions};
use super::{
    Augmentation, ContactError, ContactParameters, ContactResult, PenaltyArea, SlaveNodeResult,
    check_augmentation, resolve_penalty,
};
use crate::fe::{Contribution, FeError, LocalBlock, Model, StateView};

/// Rigid analytic sphere pressed onto a slave surface.
#[derive(Debug)]
pub struct RigidSphere {
    slave: Surface,
    areas: Vec<f64>,
    center: usize,
    radius: f64,
    penalty: f64,
    augmentation: Option<Augmentation>,
    pattern_margin: f64,
    max_penetration: f64,
    offset: [f64; 3],
    n_nodes: usize,
    multipliers: Mutex<super::Multipliers<Vec<f64>>>,
    penalty_area: PenaltyArea,
    /// Areas the traction acts on (the reference ones, or the lagged
    /// current ones of [`PenaltyArea::Current`]) and those of the last
    /// accepted equilibrium.
    applied_areas: Mutex<(Vec<f64>, Vec<f64>)>,
    area_updates: Mutex<usize>,
}

/// Relative change of every lagged current area below which
/// [`PenaltyArea::Current`] ends its updates at λ = 1.
const AREA_TOLERANCE: f64 = 1e-10;
/// Upper bound on those updates.
const MAX_AREA_UPDATES: usize = 50;

#[derive(Debug, Clone, Copy)]
struct Pair {
    gap: f64,
    normal: Vec3,
    dist: f64,
}

impl RigidSphere {
    /// Sphere of `radius` centred at model node `center_node`, in contact
    /// with the `slave` faces of `model` (one pass; `params.passes` and
    /// `search_radius` are not used).
    pub fn new(
        model: &Model,
        slave: &[HexFace],
        center_node: usize,
        radius: f64,
        params: &ContactParameters,
    ) -> Result<Self, ContactError> {
        let s = Surface::from_faces(model, slave)?;
        let e = s.effective_modulus(model);
        Self::from_surface(model, s, e, center_node, radius, params)
    }

    /// As [`RigidSphere::new`] with a prebuilt surface and an optional
    /// modulus for [`super::Penalty::Scaled`].
    pub fn from_surface(
        model: &Model,
        slave: Surface,
        modulus: Option<f64>,
        center_node: usize,
        radius: f64,
        params: &ContactParameters,
    ) -> Result<Self, ContactError> {
        check_augmentation(&params.augmentation)?;
        if center_node >= model.nodes.len() {
            return Err(ContactError::InvalidSurface(format!(
                "sphere centre node {center_node} out of range"
            )));
        }
        if slave.nodes.contains(&center_node) {
            return Err(ContactError::InvalidSurface(
                "sphere centre node is on the slave surface".into(),
            ));
        }
        if slave.nodes.last().is_some_and(|&n| n >= model.nodes.len()) {
            return Err(ContactError::InvalidSurface(
                "surface node out of range".into(),
            ));
        }
        let radius = if radius.is_finite() && radius > 0.0 {
            radius
        } else {
            return Err(ContactError::InvalidParameter(format!(
                "sphere radius must be finite and > 0 (got {radius})"
            )));
        };
        let x0 = current_positions(&model.nodes, &vec![[0.0; 3]; model.nodes.len()]);
        let h = slave.mean_edge_length(&x0);
        let penalty = resolve_penalty(&params.penalty, modulus, h)?;
        let pattern_margin = match params.pattern_margin {
            Some(r) if r >= 0.0 && r.is_finite() => r,
            Some(r) => {
                return Err(ContactError::InvalidParameter(format!(
                    "pattern margin must be finite and ≥ 0 (got {r})"
                )));
            }
            None => 0.5 * h,
        };
        let areas = slave.nodal_geometry(&x0).areas;
        let n = slave.nodes.len();
        Ok(Self {
            slave,
            center: center_node,
            radius,
            penalty,
            augmentation: params.augmentation,
            pattern_margin,
            max_penetration: h,
            offset: [0.0; 3],
            n_nodes: model.nodes.len(),
            multipliers: Mutex::new(super::Multipliers::new(vec![0.0; n])),
            penalty_area: params.penalty_area,
            applied_areas: Mutex::new((areas.clone(), areas.clone())),
            area_updates: Mutex::new(0),
            areas,
        })
    }

    /// The penalty ε in use.
    pub fn penalty(&self) -> f64 {
        self.penalty
    }

    /// Stiffness of one average contact node, ε·mean(A_s) (force/length);
    /// the scale for [`super::GroundingSpring`].
    pub fn node_stiffness(&self) -> f64 {
        self.penalty * self.areas.iter().sum::<f64>() / self.areas.len().max(1) as f64
    }

    /// Constant translation added to the centre (pre-contact closure).
    pub fn offset(&self) -> [f64; 3] {
        self.offset
    }

    /// Re-equilibrations at λ = 1 that updated the lagged current areas
    /// ([`PenaltyArea::Current`]).
    pub fn area_updates(&self) -> usize {
        self.area_updates.lock().map_or(0, |g| *g)
    }

    /// Number of augmented-Lagrangian updates performed at λ = 1.
    pub fn final_updates(&self) -> usize {
        self.multipliers.lock().map_or(0, |g| g.updates_at_end())
    }

    /// Pre-contact step: translates the sphere along `direction` (in the
    /// reference configuration, i.e. before any solve) until it first
    /// touches a slave node, and adds that translation to the offset.
    /// Returns the distance moved (negative if the sphere was initially
    /// penetrating and had to back off). For each slave node the distance
    /// is the first root of |w − s d̂| = R, w = X_s − x_c (ignored when it is
    /// negative for a node outside the sphere: the sphere moves away from it).
    pub fn close_gap_along(
        &mut self,
        model: &Model,
        direction: [f64; 3],
    ) -> Result<f64, ContactError> {
        let d = Vec3::from(direction);
        let l = d.norm();
        if !(l.is_finite() && l > 0.0) {
            return Err(ContactError::InvalidParameter(
                "gap-closure direction must be a non-zero finite vector".into(),
            ));
        }
        let d = d / l;
        let c = Vec3::from(model.nodes[self.center]) + Vec3::from(self.offset);
        let mut best: Option<f64> = None;
        for &s in &self.slave.nodes {
            let w = Vec3::from(model.nodes[s]) - c;
            let wd = w.dot(&d);
            let disc = wd * wd - w.norm_squared() + self.radius * self.radius;
            let inside = w.norm() < self.radius;
            if disc >= 0.0 {
                // first root: where the sphere's leading side reaches the node;
                // for a node outside, a negative root means the sphere moves away
                let t = wd - disc.sqrt();
                if (inside || t >= 0.0) && best.is_none_or(|b| t < b) {
                    best = Some(t);
                }
            }
        }
        let t = best.ok_or_else(|| {
            ContactError::InvalidParameter(
                "the sphere moving along the direction never meets the slave surface".into(),
            )
        })?;
        for i in 0..3 {
            self.offset[i] += t * d[i];
        }
        Ok(t)
    }

    fn positions(&self, reference: &[[f64; 3]], u: &[[f64; 3]]) -> Result<Vec<Vec3>, FeError> {
        if reference.len() != self.n_nodes || u.len() != self.n_nodes {
            return Err(ContactError::StateMismatch(format!(
                "{} nodes in the state, {} in the contact definition",
                u.len(),
                self.n_nodes
            ))
            .into());
        }
        Ok(current_positions(reference, u))
    }

    /// Current centre position.
    fn centre(&self, x: &[Vec3]) -> Vec3 {
        x[self.center] + Vec3::from(self.offset)
    }

    /// Admissibility guard used by `assemble`: a slave node deeper than
    /// one slave element size inside the sphere means the trial state has
    /// overshot (e.g. a free indenter jumping through the layer in its first
    /// iterate); the error makes Newton shorten the line search or cut the
    /// load step back instead of losing the contact.
    fn check_admissible(&self, x: &[Vec3]) -> Result<(), FeError> {
        let c = self.centre(x);
        for &s in &self.slave.nodes {
            let d = (x[s] - c).norm();
            if d < self.radius - self.max_penetration {
                return Err(FeError::InvalidBoundaryCondition(format!(
                    "contact: node {s} penetrates the rigid sphere by {:.3e} (> {:.3e})",
                    self.radius - d,
                    self.max_penetration
                )));
            }
        }
        Ok(())
    }

    fn pairs(&self, x: &[Vec3]) -> Vec<Option<Pair>> {
        let c = self.centre(x);
        let normals = self.slave.nodal_geometry(x).normals;
        self.slave
            .nodes
            .par_iter()
            .zip(normals.par_iter())
            .map(|(&s, ns)| {
                let w = x[s] - c;
                let dist = w.norm();
                if dist <= 1e-12 * self.radius {
                    return None;
                }
                let n = w / dist;
                if n.dot(ns) >= -0.1 {
                    return None;
                }
                Some(Pair {
                    gap: dist - self.radius,
                    normal: n,
                    dist,
                })
            })
            .collect()
    }

    /// Contact results at displacements `u`; `master` is empty (analytic
    /// master) and `total_force` is the force on the slave surface.
    pub fn results(&self, model: &Model, u: &[[f64; 3]]) -> Result<ContactResult, FeError> {
        let x = self.positions(&model.nodes, u)?;
        let pairs = self.pairs(&x);
        let mult = self
            .multipliers
            .lock()
            .map_err(|_| FeError::LinearSolver("poisoned contact state".into()))?;
        let mut slave = Vec::with_capacity(pairs.len());
        let mut total = Vec3::zeros();
        let (mut area, mut area0, mut pmax, mut pen) = (0.0, 0.0, 0.0f64, 0.0f64);
        let cur = self.slave.nodal_geometry(&x).areas;
        let applied = self
            .applied_areas
            .lock()
            .map_err(|_| FeError::LinearSolver("poisoned contact state".into()))?
            .0
            .clone();
        for (k, (&s, pr)) in self.slave.nodes.iter().zip(&pairs).enumerate() {
            let a = self.areas[k];
            let (gap, p, f) = match pr {
                Some(pr) => {
                    let p = (mult[k] - self.penalty * pr.gap).max(0.0);
                    (pr.gap, p, p * applied[k] * pr.normal)
                }
                None => (f64::INFINITY, 0.0, Vec3::zeros()),
            };
            total += f;
            let pc = if cur[k] > 0.0 {
                p * applied[k] / cur[k]
            } else {
                0.0
            };
            // nominal: force over the reference area
            let p = p * applied[k] / a;
            if p > 0.0 {
                area += cur[k];
                area0 += a;
            }
            pmax = pmax.max(pc);
            pen = pen.max(-gap);
            slave.push(SlaveNodeResult {
                node: s,
                gap,
                pressure: pc,
                nominal_pressure: p,
                area: a,
                current_area: cur[k],
                force: [f[0], f[1], f[2]],
                master_face: None,
            });
        }
        Ok(ContactResult {
            slave,
            master: Vec::new(),
            total_force: [total[0], total[1], total[2]],
            contact_area: area,
            reference_contact_area: area0,
            max_pressure: pmax,
            max_penetration: pen.max(0.0),
        })
    }

    /// Centre position X_c + u_c + offset for displacements `u`.
    pub fn centre_position(&self, model: &Model, u: &[[f64; 3]]) -> Result<[f64; 3], FeError> {
        let x = self.positions(&model.nodes, u)?;
        let c = self.centre(&x);
        Ok([c[0], c[1], c[2]])
    }
}

impl Contribution for RigidSphere {
    fn assemble(
        &self,
        state: &StateView<'_>,
        want_tangent: bool,
        residual: &mut [f64],
        blocks: &mut Vec<LocalBlock>,
    ) -> Result<(), FeError> {
        let x = self.positions(state.reference, state.displacements)?;
        self.check_admissible(&x)?;
        let pairs = self.pairs(&x);
        let mult = self
            .multipliers
            .lock()
            .map_err(|_| FeError::LinearSolver("poisoned contact state".into()))?;
        let applied = self
            .applied_areas
            .lock()
            .map_err(|_| FeError::LinearSolver("poisoned contact state".into()))?;
        let c = self.center;
        for (k, (&s, pr)) in self.slave.nodes.iter().zip(&pairs).enumerate() {
            let Some(pr) = pr else { continue };
            let p = mult[k] - self.penalty * pr.gap;
            if p <= 0.0 && pr.gap > self.pattern_margin {
                continue;
            }
            // closed (g ≤ 0) counts as active for the tangent, so a node
            // exactly touching (after gap closure) already carries stiffness
            let active = p > 0.0 || pr.gap <= 0.0;
            let a = applied.0[k];
            let n = pr.normal;
            if p > 0.0 {
                let f = p * a * n;
                for i in 0..3 {
                    residual[3 * s + i] -= f[i];
                    residual[3 * c + i] += f[i];
                }
            }
            if want_tangent {
                let mut kss = [[0.0; 3]; 3];
                let p = p.max(0.0);
                if active {
                    for i in 0..3 {
                        for j in 0..3 {
                            let nn = n[i] * n[j];
                            let id = if i == j { 1.0 } else { 0.0 };
                            kss[i][j] = self.penalty * a * nn - p * a * (id - nn) / pr.dist;
                        }
                    }
                }
                let dofs = vec![3 * s, 3 * s + 1, 3 * s + 2, 3 * c, 3 * c + 1, 3 * c + 2];
                let mut matrix = vec![0.0; 36];
                for i in 0..6 {
                    for j in 0..6 {
                        let sg = if (i < 3) == (j < 3) { 1.0 } else { -1.0 };
                        matrix[i * 6 + j] = sg * kss[i % 3][j % 3];
                    }
                }
                blocks.push(LocalBlock { dofs, matrix });
            }
        }
        Ok(())
    }

    fn step_converged(&self, state: &StateView<'_>) -> Result<bool, FeError> {
        let x = self.positions(state.reference, state.displacements)?;
        let areas_again = self.update_areas(&x, state.load_factor)?;
        let Some(aug) = self.augmentation else {
            return Ok(areas_again);
        };
        let pairs = self.pairs(&x);
        let mut mult = self
            .multipliers
            .lock()
            .map_err(|_| FeError::LinearSolver("poisoned contact state".into()))?;
        let mut pen = 0.0f64;
        let next: Vec<f64> = pairs
            .iter()
            .zip(mult.iter())
            .map(|(pr, &l)| match pr {
                Some(pr) => {
                    let lam = (l - self.penalty * pr.gap).max(0.0);
                    if lam > 0.0 {
                        pen = pen.max(-pr.gap);
                    }
                    lam
                }
                None => 0.0,
            })
            .collect();
        Ok(mult.accept(&aug, state.load_factor, pen, next) || areas_again)
    }

    fn step_abandoned(&self) {
        if let Ok(mut m) = self.multipliers.lock() {
            m.step_abandoned();
        }
        if let Ok(mut a) = self.applied_areas.lock() {
            a.0 = a.1.clone();
        }
        if let Ok(mut n) = self.area_updates.lock() {
            *n = 0;
        }
    }
}

impl RigidSphere {
    /// [`PenaltyArea::Current`]: after a converged step at positions `x`
    /// take the current tributary areas as the applied ones; at λ = 1 ask
    /// for a re-equilibration while any of them changed by more than
    /// [`AREA_TOLERANCE`] relative.
    fn update_areas(&self, x: &[Vec3], load_factor: f64) -> Result<bool, FeError> {
        if self.penalty_area == PenaltyArea::Reference {
            return Ok(false);
        }
        let cur = self.slave.nodal_geometry(x).areas;
        let mut applied = self
            .applied_areas
            .lock()
            .map_err(|_| FeError::LinearSolver("poisoned contact state".into()))?;
        let change = applied
            .0
            .iter()
            .zip(&cur)
            .map(|(a, c)| (c - a).abs() / a.abs().max(f64::MIN_POSITIVE))
            .fold(0.0f64, f64::max);
        let mut n = self
            .area_updates
            .lock()
            .map_err(|_| FeError::LinearSolver("poisoned contact state".into()))?;
        applied.1 = applied.0.clone();
        if load_factor < 1.0 - 1e-12 {
            applied.0 = cur;
            return Ok(false);
        }
        if change <= AREA_TOLERANCE || *n >= MAX_AREA_UPDATES {
            return Ok(false);
        }
        *n += 1;
        applied.0 = cur;
        Ok(true)
    }
}
