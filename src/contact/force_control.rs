//! Force control of a rigid body that starts out of contact.
//!
//! Problem: a rigid indenter (femoral head) loaded by a force through its
//! reference node has, before contact, no stiffness in its free
//! translations; with a single contacting node it still has none
//! tangentially. The tangent is singular and Newton cannot start.
//!
//! Scheme used here (two parts, no user tuning):
//! 1. **Geometric pre-contact closure** along the load direction
//!    ([`super::RigidSphere::close_gap_along`], or
//!    [`super::NodeToSegment::set_rigid_shift`] with a shift computed by the
//!    caller): the rigid surface is translated, before the solve, exactly
//!    until it touches the deformable surface. This replaces a
//!    displacement-controlled approach step (which would cost a solve of its
//!    own) by its exact outcome: a stress-free rigid translation.
//! 2. **Relaxing grounding spring** ([`GroundingSpring`]) on the body's free
//!    translational dofs, force k (u − a). Its anchor a is moved to the
//!    converged position after every load step, so within a step it only
//!    resists the step's *increment* (making the first iterations
//!    well-posed), and it carries no force at the start of the next step.
//!    When a step fails, the anchor goes back to where the last accepted
//!    state put it, so the retry starts in equilibrium.
//!    At λ = 1 the step is re-equilibrated with a relaxed anchor until the
//!    spring force is below `rel_tol`·|applied force| (default 1e-8), so the
//!    final state is the equilibrium of the unstabilised problem; the
//!    remaining spring force is reported ([`GroundingSpring::residual_force`]).
//!    Stiffness: k = 1e-3 × the contact stiffness of one average slave
//!    node (ε·Ā): soft enough that each re-equilibration removes ≥ 99.9%
//!    of the spring force once a handful of nodes are in contact, stiff
//!    enough to regularise the first iterations.
//!
//! Both parts need the model only; nothing is tuned to the problem.

use std::sync::Mutex;

use super::ContactError;
use crate::fe::{Contribution, FeError, LocalBlock, Model, StateView};

/// Relaxing grounding spring on the free translations of one rigid body.
#[derive(Debug)]
pub struct GroundingSpring {
    body: usize,
    base: usize,
    free: [bool; 3],
    stiffness: f64,
    applied: f64,
    rel_tol: f64,
    anchor: Mutex<[f64; 3]>,
    /// The anchor the last accepted converged state was computed with
    /// (restored when the next step fails).
    anchor_equilibrium: Mutex<[f64; 3]>,
    last: Mutex<[f64; 3]>,
    relaxations: Mutex<usize>,
}

/// Upper bound on re-equilibrations at λ = 1 requested by the spring.
const MAX_RELAXATIONS: usize = 30;

impl GroundingSpring {
    /// Spring of `stiffness` on the free translations of rigid body `body`.
    pub fn new(model: &Model, body: usize, stiffness: f64) -> Result<Self, ContactError> {
        let rb = model.rigid_bodies.get(body).ok_or_else(|| {
            ContactError::InvalidParameter(format!("rigid body {body} does not exist"))
        })?;
        if !(stiffness.is_finite() && stiffness > 0.0) {
            return Err(ContactError::InvalidParameter(format!(
                "spring stiffness must be finite and > 0 (got {stiffness})"
            )));
        }
        let f = rb.force;
        Ok(Self {
            body,
            base: 3 * model.nodes.len() + 6 * body,
            free: [0, 1, 2].map(|i| rb.translation[i].is_none()),
            stiffness,
            applied: (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt(),
            rel_tol: 1e-8,
            anchor: Mutex::new([0.0; 3]),
            anchor_equilibrium: Mutex::new([0.0; 3]),
            last: Mutex::new([0.0; 3]),
            relaxations: Mutex::new(0),
        })
    }

    /// The automatic choice of the module docs: k = 1e-3 · `node_stiffness`
    /// (e.g. [`super::RigidSphere::node_stiffness`]).
    pub fn automatic(
        model: &Model,
        body: usize,
        node_stiffness: f64,
    ) -> Result<Self, ContactError> {
        Self::new(model, body, 1e-3 * node_stiffness)
    }

    /// Sets the relative tolerance on the residual spring force at λ = 1.
    pub fn with_tolerance(mut self, rel_tol: f64) -> Result<Self, ContactError> {
        if !(rel_tol.is_finite() && rel_tol > 0.0) {
            return Err(ContactError::InvalidParameter(format!(
                "spring tolerance must be finite and > 0 (got {rel_tol})"
            )));
        }
        self.rel_tol = rel_tol;
        Ok(self)
    }

    /// Spring stiffness k.
    pub fn stiffness(&self) -> f64 {
        self.stiffness
    }

    /// Spring force k (u − a) acting on the body at the final converged
    /// state (what is left of the stabilisation; compare with the load).
    pub fn residual_force(&self) -> [f64; 3] {
        self.last.lock().map_or([f64::NAN; 3], |g| *g)
    }

    /// Re-equilibrations performed at λ = 1 to relax the spring.
    pub fn relaxations(&self) -> usize {
        self.relaxations.lock().map_or(0, |g| *g)
    }

    fn force(&self, state: &StateView<'_>, anchor: &[f64; 3]) -> Result<[f64; 3], FeError> {
        let t = state.rigid_translations.get(self.body).ok_or_else(|| {
            FeError::from(ContactError::StateMismatch(format!(
                "rigid body {} missing from the state",
                self.body
            )))
        })?;
        let mut f = [0.0; 3];
        for i in 0..3 {
            if self.free[i] {
                f[i] = self.stiffness * (t[i] - anchor[i]);
            }
        }
        Ok(f)
    }
}

impl Contribution for GroundingSpring {
    fn assemble(
        &self,
        state: &StateView<'_>,
        want_tangent: bool,
        residual: &mut [f64],
        blocks: &mut Vec<LocalBlock>,
    ) -> Result<(), FeError> {
        let anchor = *self
            .anchor
            .lock()
            .map_err(|_| FeError::LinearSolver("poisoned spring state".into()))?;
        let f = self.force(state, &anchor)?;
        if residual.len() < self.base + 3 {
            return Err(ContactError::StateMismatch("residual too short".into()).into());
        }
        for i in 0..3 {
            residual[self.base + i] += f[i];
        }
        if want_tangent {
            let dofs: Vec<usize> = (0..3)
                .filter(|&i| self.free[i])
                .map(|i| self.base + i)
                .collect();
            let m = dofs.len();
            if m > 0 {
                let mut matrix = vec![0.0; m * m];
                for i in 0..m {
                    matrix[i * m + i] = self.stiffness;
                }
                blocks.push(LocalBlock { dofs, matrix });
            }
        }
        Ok(())
    }

    fn step_converged(&self, state: &StateView<'_>) -> Result<bool, FeError> {
        let mut anchor = self
            .anchor
            .lock()
            .map_err(|_| FeError::LinearSolver("poisoned spring state".into()))?;
        let f = self.force(state, &anchor)?;
        if let Ok(mut l) = self.last.lock() {
            *l = f;
        }
        let fnorm = (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt();
        let t = state.rigid_translations[self.body];
        let relaxed = [t[0], t[1], t[2]];
        if state.load_factor < 1.0 - 1e-12 {
            if let Ok(mut e) = self.anchor_equilibrium.lock() {
                *e = *anchor;
            }
            *anchor = relaxed;
            return Ok(false);
        }
        let mut n = self
            .relaxations
            .lock()
            .map_err(|_| FeError::LinearSolver("poisoned spring state".into()))?;
        if fnorm <= self.rel_tol * self.applied.max(f64::MIN_POSITIVE) || *n >= MAX_RELAXATIONS {
            return Ok(false);
        }
        *n += 1;
        *anchor = relaxed;
        Ok(true)
    }

    fn step_abandoned(&self) {
        if let (Ok(mut a), Ok(e)) = (self.anchor.lock(), self.anchor_equilibrium.lock()) {
            *a = *e;
        }
        if let Ok(mut n) = self.relaxations.lock() {
            *n = 0;
        }
    }
}
