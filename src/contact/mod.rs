//! Frictionless contact for arthro, attached to the FE solver through
//! [`crate::fe::Contribution`].
//!
//! * [`NodeToSegment`]: deformable (or meshed rigid) slave surface against a
//!   master surface of bilinear quads — cartilage on cartilage, femoral head
//!   on acetabulum.
//! * [`RigidSphere`]: analytic rigid sphere as master (verification, DEA-like
//!   screening), its centre a model node that is either tied to a rigid body
//!   (force control) or has prescribed displacements.
//! * [`GroundingSpring`] and [`RigidSphere::close_gap_along`]: force control of a
//!   rigid body that starts out of contact (see [`force_control`]).
//!
//! # Formulation
//! Slave node s at x_s, closest master point x_m = Σ N_a(ξ,η) x_a with unit
//! normal n (from master to slave side); gap g = (x_s − x_m)·n.
//! Contact pressure (a stress) p = ⟨λ_s − ε g⟩ (λ_s = 0 for pure penalty,
//! λ_s the augmented-Lagrangian multiplier otherwise), nodal force
//! f_s = p A_s n on the slave node and −p A_s N_a n on master node a, where
//! A_s = ∫ N_s dA is the slave node's tributary area in the *reference*
//! configuration (so p is a nominal pressure; A_s is constant, which keeps
//! the tangent symmetric and exact in that respect). Reported pressures
//! are true (Cauchy) tractions |f_s| / a_s with the *current* tributary
//! area a_s (at 30% layer compression the two differ by ~1.5×); the
//! nominal value is reported too. Per-face pressures use the current
//! face area.
//!
//! Tangent: for a node carrying pressure, the full 15×15 derivative of its
//! force vector (slave node + four master corners), variations of the
//! normal and of the projection (ξ, η) included, by central differences of
//! the closed-form force (the main term ε A_s w G Gᵀ with
//! G = [n; −N_1 n; …; −N_4 n] alone is off by up to 10× on the curved
//! hip master and makes Newton stall); for nodes at zero pressure inside
//! the pattern margin the main term. The block is symmetrised (the exact
//! one is symmetric for a facet normal; with smoothed normals the
//! antisymmetric part is second order), as the solver's Cholesky
//! requires. For the analytic sphere the tangent is analytic and complete
//! (including −p A (I − nnᵀ)/d).
//!
//! # Smoothed master normals
//! On a faceted curved master (3 mm quads on an R ≈ 27 mm socket differ
//! by ~6° in normal) the facet normal jumps when a slave node crosses the
//! bisector of two faces, so the contact force is discontinuous and
//! Newton cycles. With [`ContactParameters::smooth_normals`] the normal
//! is n̄ = Σ N_a(ξ) n_a / |…| from the master's area-weighted nodal
//! normals, continuous across faces, and g = (x_s − x_m)·n̄. Forces stay
//! equal and opposite (momentum balance exact).
//!
//! # Initial overclosure
//! Two curved surfaces that touch at rest, meshed with flat faces,
//! overlap by up to ~h²/8R. [`NodeToSegment::adjust_initial_overclosure`]
//! stores each node's rest penetration as a gap offset so the model starts
//! stress-free and just in contact.
//!
//! # One pass or two
//! [`Passes::One`] (default) is the right choice when one side is rigid or
//! much stiffer/coarser: only slave nodes are kept out of the master, which
//! is unbiased when the master is the coarser or the rigid side. The hip
//! uses one pass with the acetabular cartilage as slave although both
//! layers have the same mesh size: a pass with the femoral cartilage as
//! slave would have femoral nodes sliding off the lunate's edges under
//! load (see `runner::stages::hip_fe_model`). For two deformable cartilage
//! layers of similar mesh density whose slave nodes stay over the master
//! [`Passes::TwoHalf`] runs both passes (each side is slave once) with
//! weight ½ each: this removes the penetration of master nodes into the
//! slave that one pass allows, without the over-constraint (locking) of a
//! full-weight two-pass scheme, and it makes the result independent of the
//! slave/master choice.
//!
//! # Penalty
//! Default ε = 10 E / h, E the smallest effective Young's modulus
//! 9KG/(3K+G) of the deformable blocks owning the two surfaces and h the
//! mean edge length of the slave quads: the contact spring of one node,
//! ε A_s ≈ 10 E h, is then about ten times the stiffness of the element
//! under it, which bounds the penetration to ~10% of the element's own
//! compression without ill-conditioning. With [`Augmentation`] the
//! multipliers are updated (Uzawa, λ ← ⟨λ − ε g⟩) after every converged
//! load step, and at λ = 1 until the largest penetration is below the gap
//! tolerance, so the final answer does not depend on ε. A failed step
//! takes the last update back before it is retried, and later updates are
//! damped (see the `multipliers` module).
//!
//! # Edges
//! A slave node whose closest master point lies on a *boundary* edge of
//! the master surface (it has slid beyond the master) is released (no
//! pairing); projections up to 1e-3 outside a face in (ξ, η) still count as
//! inside, so nodes lying exactly on a boundary edge do not chatter. Make
//! the master surface overhang the expected contact zone.
//!
//! # Admissibility guard
//! A slave node penetrating deeper than one element size makes `assemble`
//! return an error, which the Newton driver treats as an inadmissible
//! trial (shorter line-search step, or load-step cut-back): a free
//! indenter cannot jump through a layer in its first iterate.
//!
//! # Pattern stability
//! Slave nodes whose gap is positive but below the pattern margin still
//! emit a (zero) block, so the sparsity pattern — and the symbolic
//! factorisation — only changes when a slave node changes master face or
//! crosses the margin, not at every change of the active set.

#![warn(missing_docs)]

pub mod export;
pub mod force_control;
pub mod indentation;
mod multipliers;
pub mod search;
pub mod sphere;
pub mod surface;

use std::sync::Mutex;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::fe::{Contribution, FeError, LocalBlock, Model, StateView};
pub use force_control::GroundingSpring;

use multipliers::Multipliers;
use search::{BucketGrid, MasterHit, closest_master};
pub use sphere::RigidSphere;
pub use surface::{HexFace, Surface, Vec3, current_positions};

/// Errors of the contact module (bad surfaces or parameters).
#[derive(Debug, Clone, thiserror::Error, PartialEq)]
pub enum ContactError {
    /// Empty surface, bad face/node indices, repeated nodes.
    #[error("invalid contact surface: {0}")]
    InvalidSurface(String),
    /// Non-finite or non-positive penalty, tolerance or radius; missing modulus.
    #[error("invalid contact parameter: {0}")]
    InvalidParameter(String),
    /// Displacement arrays that do not match the model.
    #[error("state does not match the contact definition: {0}")]
    StateMismatch(String),
}

impl From<ContactError> for FeError {
    fn from(e: ContactError) -> Self {
        FeError::InvalidBoundaryCondition(e.to_string())
    }
}

/// How the penalty parameter ε (pressure per unit penetration) is chosen.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub enum Penalty {
    /// Fixed ε.
    Value(f64),
    /// ε = factor · E / h (see the module docs); `modulus` overrides E
    /// (needed when neither surface belongs to a deformable block).
    Scaled {
        /// Multiplier (default 10).
        factor: f64,
        /// Optional explicit modulus E.
        modulus: Option<f64>,
    },
}

impl Default for Penalty {
    fn default() -> Self {
        Penalty::Scaled {
            factor: 10.0,
            modulus: None,
        }
    }
}

/// Augmented-Lagrangian control.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct Augmentation {
    /// Largest admissible penetration at λ = 1 (length units).
    pub gap_tolerance: f64,
    /// Maximum number of multiplier updates at λ = 1.
    pub max_updates: usize,
}

/// One or two (half-weighted, symmetric) contact passes.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
pub enum Passes {
    /// Slave nodes against master faces only.
    #[default]
    One,
    /// Both sides slave once, each pass weighted ½.
    TwoHalf,
}

/// Parameters of a contact pair.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Default)]
pub struct ContactParameters {
    /// Penalty choice.
    pub penalty: Penalty,
    /// Augmented Lagrangian (None: pure penalty).
    pub augmentation: Option<Augmentation>,
    /// Passes (node-to-segment only).
    pub passes: Passes,
    /// Search radius around master quads (default: 1 master edge length).
    pub search_radius: Option<f64>,
    /// Positive gaps below which a zero tangent block is still emitted
    /// (default: ½ slave edge length; see "Pattern stability").
    pub pattern_margin: Option<f64>,
    /// Contact normal from interpolated master nodal normals instead of the
    /// facet normal (see "Smoothed master normals"); needed on faceted
    /// curved masters such as the acetabulum.
    #[serde(default)]
    pub smooth_normals: bool,
    /// Width, in the master quads' natural coordinates (2 = one element),
    /// of the band past the master's boundary edges over which a slave
    /// node's contact fades out instead of ending at the edge (see
    /// [`search::project_past_boundary`]); 0 releases the node at the edge.
    /// The fading pairing is the energy w A t²/2ε, so its force includes
    /// a sliding part and stays conservative.
    #[serde(default)]
    pub edge_taper: f64,
    /// Factorise each pairing's tangent block projected onto its positive
    /// semidefinite part (negative eigenvalues set to zero) instead of the
    /// block itself. Why: the edge band's energy w(s) A t²/2ε is not
    /// convex in (gap, sliding) for any taper w (its Hessian's determinant
    /// is A²ε²g²(w w''/2 − w'²) < 0 for a linear taper), so the exact
    /// tangent of a penetrating band node is indefinite, the factorisation
    /// falls back to LDLᵀ and the Newton direction need not descend. The
    /// projected tangent keeps the direction a descent one; the solver's
    /// Krylov correction with the exact Jacobian restores Newton's rate.
    #[serde(default)]
    pub convex_tangent: bool,
    /// Which area the penalty traction ε·g acts on ([`PenaltyArea`]); the
    /// rigid sphere only (node-to-segment pairs act on the reference area).
    #[serde(default)]
    pub penalty_area: PenaltyArea,
}

/// The area the penalty traction p = ⟨λ − ε g⟩ is applied over.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
pub enum PenaltyArea {
    /// The slave node's tributary area in the reference configuration:
    /// p is a nominal (first Piola) traction; the contact term is the
    /// gradient of an energy, so its tangent is symmetric.
    #[default]
    Reference,
    /// The current tributary area, as CalculiX and FEBio apply it: p is a
    /// true (Cauchy) traction. The force p a(x) n is not the gradient of an
    /// energy; arthro keeps a symmetric tangent by lagging a: it is taken
    /// from the last converged state and, at λ = 1, updated and
    /// re-equilibrated until it changes by less than 1e-10 relative, so the
    /// final state satisfies p = ε g per current area. Under a sphere the
    /// layer's top stretches 1.4–1.6×, so at the same ε the current-area
    /// penalty penetrates about 1.5× less than the nominal one.
    Current,
}

fn check_pos(name: &str, v: f64) -> Result<f64, ContactError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(ContactError::InvalidParameter(format!(
            "{name} must be finite and > 0 (got {v})"
        )))
    }
}

/// Resolves ε from the parameters, the modulus candidates and size h.
pub(crate) fn resolve_penalty(
    p: &Penalty,
    modulus: Option<f64>,
    h: f64,
) -> Result<f64, ContactError> {
    match *p {
        Penalty::Value(v) => check_pos("penalty", v),
        Penalty::Scaled { factor, modulus: m } => {
            let f = check_pos("penalty factor", factor)?;
            let e = m.or(modulus).ok_or_else(|| {
                ContactError::InvalidParameter(
                    "penalty scaling needs a modulus: no deformable block owns the surfaces".into(),
                )
            })?;
            let e = check_pos("penalty modulus", e)?;
            check_pos("penalty", f * e / check_pos("element size", h)?)
        }
    }
}

pub(crate) fn check_augmentation(a: &Option<Augmentation>) -> Result<(), ContactError> {
    if let Some(a) = a {
        check_pos("gap tolerance", a.gap_tolerance)?;
        if a.max_updates == 0 {
            return Err(ContactError::InvalidParameter(
                "max_updates must be ≥ 1".into(),
            ));
        }
    }
    Ok(())
}

/// Contact state of one slave node.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct SlaveNodeResult {
    /// Global node index.
    pub node: usize,
    /// Signed gap (negative = penetration); `f64::INFINITY` if unpaired.
    pub gap: f64,
    /// True (Cauchy) contact pressure |f_s| / a_s, a_s the *current*
    /// tributary area — what FEBio/CalculiX report.
    pub pressure: f64,
    /// Nominal pressure ⟨λ − ε g⟩ = |f_s| / A_s (force per reference area;
    /// the quantity the penalty law acts on).
    pub nominal_pressure: f64,
    /// Reference tributary area A_s.
    pub area: f64,
    /// Current tributary area a_s.
    pub current_area: f64,
    /// Force exerted on the slave node by the master, p A_s w n.
    pub force: [f64; 3],
    /// Paired master face (index into the master surface's quads).
    pub master_face: Option<usize>,
}

/// Contact state of one master face.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct MasterFaceResult {
    /// Face index (into the master surface's quads).
    pub face: usize,
    /// Force exerted on the face by the slave nodes paired with it.
    pub force: [f64; 3],
    /// |force| / current face area.
    pub pressure: f64,
    /// Current face area.
    pub area: f64,
}

/// Results of one contact pass.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct ContactResult {
    /// Per slave node (node order of the slave surface).
    pub slave: Vec<SlaveNodeResult>,
    /// Per master face (only faces that carry force, ascending).
    pub master: Vec<MasterFaceResult>,
    /// Total force on the slave surface, Σ f_s.
    pub total_force: [f64; 3],
    /// Σ a_s (current areas) over slave nodes with p > 0.
    pub contact_area: f64,
    /// Σ A_s (reference areas) over slave nodes with p > 0.
    pub reference_contact_area: f64,
    /// Largest nodal (Cauchy) pressure.
    pub max_pressure: f64,
    /// Largest penetration max(−g, 0).
    pub max_penetration: f64,
}

/// Which side of a contact pair (first pass) a rigid body carries.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
pub enum Side {
    /// The slave surface moves.
    Slave,
    /// The master surface moves.
    Master,
}

/// Signed ray parameter t with p + t·d on triangle (a, b, c), if any
/// (Möller–Trumbore; t may be negative).
fn ray_triangle(p: &Vec3, d: &Vec3, a: &Vec3, b: &Vec3, c: &Vec3) -> Option<f64> {
    let e1 = b - a;
    let e2 = c - a;
    let h = d.cross(&e2);
    let det = e1.dot(&h);
    if det.abs() <= 1e-14 * e1.norm() * e2.norm() {
        return None;
    }
    let s = p - a;
    let u = s.dot(&h) / det;
    let q = s.cross(&e1);
    let v = d.dot(&q) / det;
    let tol = 1e-9;
    if u < -tol || v < -tol || u + v > 1.0 + tol {
        return None;
    }
    Some(e2.dot(&q) / det)
}

/// The translation t solving the seating normal equations `A t = b`
/// (`A = Σ w n nᵀ`) in the directions the gaps constrain: eigen-directions
/// with eigenvalue ≤ 1e-6 of the largest are left alone. `None` when `A`
/// is zero (nothing paired).
pub fn least_squares_translation(
    a: &nalgebra::Matrix3<f64>,
    b: &nalgebra::Vector3<f64>,
) -> Option<nalgebra::Vector3<f64>> {
    let eig = a.symmetric_eigen();
    let lmax = eig.eigenvalues.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    if lmax == 0.0 {
        return None;
    }
    let mut t = nalgebra::Vector3::zeros();
    for i in 0..3 {
        let l = eig.eigenvalues[i];
        if l > 1e-6 * lmax {
            let v = eig.eigenvectors.column(i);
            t += v * (v.dot(b) / l);
        }
    }
    Some(t)
}

/// Gaps up to this fraction of the pattern margin (about half an edge)
/// count as touching for the tangent (round-off of the pre-contact closure).
const TOUCH: f64 = 1e-9;

/// Per-pass constant data.
#[derive(Debug, Clone)]
struct Pass {
    slave: Surface,
    master: Surface,
    areas: Vec<f64>,
    weight: f64,
}

/// Evaluated pairing of one slave node.
#[derive(Debug, Clone, Copy)]
struct Eval {
    hit: Option<MasterHit>,
}

/// Frictionless node-to-segment contact between two quad surfaces.
#[derive(Debug)]
pub struct NodeToSegment {
    passes: Vec<Pass>,
    penalty: f64,
    augmentation: Option<Augmentation>,
    search_radius: f64,
    pattern_margin: f64,
    max_penetration: f64,
    n_nodes: usize,
    multipliers: Mutex<Multipliers<Vec<Vec<f64>>>>,
    shift: Option<(Vec<bool>, [f64; 3])>,
    smooth_normals: bool,
    edge_taper: f64,
    convex_tangent: bool,
    /// Per pass and slave node: initial overclosure (≤ 0) subtracted from
    /// the gap (see [`NodeToSegment::adjust_initial_overclosure`]).
    offsets: Option<Vec<Vec<f64>>>,
}

impl NodeToSegment {
    /// Contact of `slave` faces against `master` faces of `model`.
    pub fn new(
        model: &Model,
        slave: &[HexFace],
        master: &[HexFace],
        params: &ContactParameters,
    ) -> Result<Self, ContactError> {
        let s = Surface::from_faces(model, slave)?;
        let m = Surface::from_faces(model, master)?;
        let modulus = match (s.effective_modulus(model), m.effective_modulus(model)) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        };
        Self::from_surfaces(model, s, m, modulus, params)
    }

    /// As [`NodeToSegment::new`] with prebuilt surfaces; `modulus` is the E
    /// used by [`Penalty::Scaled`] when it gives none.
    pub fn from_surfaces(
        model: &Model,
        slave: Surface,
        master: Surface,
        modulus: Option<f64>,
        params: &ContactParameters,
    ) -> Result<Self, ContactError> {
        check_augmentation(&params.augmentation)?;
        if !(params.edge_taper.is_finite() && (0.0..=2.0).contains(&params.edge_taper)) {
            return Err(ContactError::InvalidParameter(format!(
                "edge taper must be in [0, 2] (got {})",
                params.edge_taper
            )));
        }
        let x0 = current_positions(&model.nodes, &vec![[0.0; 3]; model.nodes.len()]);
        if slave.nodes.last().is_some_and(|&n| n >= model.nodes.len())
            || master.nodes.last().is_some_and(|&n| n >= model.nodes.len())
        {
            return Err(ContactError::InvalidSurface(
                "surface node out of range".into(),
            ));
        }
        let hs = slave.mean_edge_length(&x0);
        let hm = master.mean_edge_length(&x0);
        let penalty = resolve_penalty(&params.penalty, modulus, hs)?;
        let search_radius = match params.search_radius {
            Some(r) => check_pos("search radius", r)?,
            None => check_pos("master edge length", hm)?,
        };
        let pattern_margin = match params.pattern_margin {
            Some(r) if r >= 0.0 && r.is_finite() => r,
            Some(r) => {
                return Err(ContactError::InvalidParameter(format!(
                    "pattern margin must be finite and ≥ 0 (got {r})"
                )));
            }
            None => 0.5 * hs,
        };
        let mk = |s: &Surface, m: &Surface, w: f64| Pass {
            areas: s.nodal_geometry(&x0).areas,
            slave: s.clone(),
            master: m.clone(),
            weight: w,
        };
        let passes = match params.passes {
            Passes::One => vec![mk(&slave, &master, 1.0)],
            Passes::TwoHalf => vec![mk(&slave, &master, 0.5), mk(&master, &slave, 0.5)],
        };
        let multipliers = passes
            .iter()
            .map(|p| vec![0.0; p.slave.nodes.len()])
            .collect();
        Ok(Self {
            passes,
            penalty,
            augmentation: params.augmentation,
            search_radius,
            pattern_margin,
            max_penetration: hs.max(hm),
            n_nodes: model.nodes.len(),
            multipliers: Mutex::new(Multipliers::new(multipliers)),
            shift: None,
            smooth_normals: params.smooth_normals,
            edge_taper: params.edge_taper,
            convex_tangent: params.convex_tangent,
            offsets: None,
        })
    }

    /// The penalty ε in use.
    pub fn penalty(&self) -> f64 {
        self.penalty
    }

    /// Translates the given nodes (e.g. all nodes of a rigid femur) by
    /// `shift` in every contact evaluation: the geometric pre-contact
    /// closure of [`force_control`] for meshed rigid bodies.
    pub fn set_rigid_shift(
        &mut self,
        nodes: &[usize],
        shift: [f64; 3],
    ) -> Result<(), ContactError> {
        let mut mask = vec![false; self.n_nodes];
        for &n in nodes {
            *mask.get_mut(n).ok_or_else(|| {
                ContactError::InvalidSurface(format!("shifted node {n} out of range"))
            })? = true;
        }
        if shift.iter().any(|v| !v.is_finite()) {
            return Err(ContactError::InvalidParameter("non-finite shift".into()));
        }
        self.shift = Some((mask, shift));
        Ok(())
    }

    /// Strain-free removal of initial overclosures (the "adjust" option of
    /// commercial codes): every slave node that penetrates the master in
    /// the reference configuration — e.g. by the faceting of two curved
    /// surfaces that touch, ~h²/8R — gets that penetration subtracted from
    /// its gap from now on, so it starts exactly in contact instead of
    /// preloaded. Returns the largest removed overclosure. Call after any
    /// rigid shift. Applied to a real overlap (e.g. two constant-thickness
    /// layers on independently shaped bones) it amounts to thinning the
    /// cartilage locally by the overlap.
    pub fn adjust_initial_overclosure(&mut self, model: &Model) -> Result<f64, ContactError> {
        self.offsets = None;
        let x = self
            .positions(&model.nodes, &vec![[0.0; 3]; model.nodes.len()])
            .map_err(|e| ContactError::StateMismatch(e.to_string()))?;
        let ev = self.evaluate(&x);
        let mut worst = 0.0f64;
        let off: Vec<Vec<f64>> = ev
            .iter()
            .map(|e| {
                e.iter()
                    .map(|ek| {
                        let g = ek.hit.map_or(0.0, |h| h.gap.min(0.0));
                        worst = worst.max(-g);
                        g
                    })
                    .collect()
            })
            .collect();
        self.offsets = Some(off);
        Ok(worst)
    }

    /// Seats the slave side by a rigid translation (applied as a rigid shift,
    /// see [`NodeToSegment::set_rigid_shift`]): the t that best closes the
    /// joint space in the least-squares sense, min Σ A_s (g_s + t·n_s)² over
    /// the paired slave nodes (reference configuration, tributary areas
    /// A_s, normals n_s from master to slave). For two equal spheres about
    /// offset centres it makes them concentric; for surfaces already in
    /// contact it is ≈ 0. Repeated while the pairing changes (at most 4
    /// times). Directions the gaps do not constrain (a singular 3×3 normal
    /// matrix) are left alone. Returns the total translation.
    pub fn seat(&mut self, model: &Model) -> Result<[f64; 3], ContactError> {
        let nodes = self.passes[0].slave.nodes.clone();
        let mut total = Vec3::zeros();
        for _ in 0..4 {
            let x = self
                .positions(&model.nodes, &vec![[0.0; 3]; model.nodes.len()])
                .map_err(|e| ContactError::StateMismatch(e.to_string()))?;
            let ev = self.evaluate(&x);
            let mut a = nalgebra::Matrix3::<f64>::zeros();
            let mut b = Vec3::zeros();
            for (e, &w) in ev[0].iter().zip(&self.passes[0].areas) {
                if let Some(h) = e.hit {
                    let w = w * h.weight;
                    a += w * h.normal * h.normal.transpose();
                    b -= w * h.gap * h.normal;
                }
            }
            let Some(t) = least_squares_translation(&a, &b) else {
                break;
            };
            total += t;
            let old = self.shift.as_ref().map_or([0.0; 3], |s| s.1);
            self.set_rigid_shift(&nodes, [old[0] + t[0], old[1] + t[1], old[2] + t[2]])?;
            if t.norm() <= 1e-9 * (1.0 + total.norm()) {
                break;
            }
        }
        Ok([total[0], total[1], total[2]])
    }

    /// Mean edge length of the first pass's slave quads in the reference
    /// configuration (the mesh size h of the contact surface).
    pub fn slave_edge_length(&self, model: &Model) -> f64 {
        let x = current_positions(&model.nodes, &vec![[0.0; 3]; model.nodes.len()]);
        self.passes[0].slave.mean_edge_length(&x)
    }

    /// Number of augmented-Lagrangian updates performed at λ = 1.
    pub fn final_updates(&self) -> usize {
        self.multipliers.lock().map_or(0, |g| g.updates_at_end())
    }

    /// Stiffness of one average contact node of the first pass, ε·mean(A_s)
    /// (force/length); the scale for [`GroundingSpring::automatic`].
    pub fn node_stiffness(&self) -> f64 {
        let a = &self.passes[0].areas;
        self.penalty * a.iter().sum::<f64>() / a.len().max(1) as f64
    }

    /// Pre-contact closure for a meshed rigid side (e.g. the femur): finds
    /// the translation t along `direction` of the `moving` side (its
    /// surface nodes) that brings the two surfaces into first contact, in
    /// the reference configuration, and adds t·d̂ to the rigid shift (see
    /// [`NodeToSegment::set_rigid_shift`]). Every node of each surface is
    /// cast as a ray along the relative motion onto the other surface's
    /// quads (split into two triangles, Möller–Trumbore; exact for flat
    /// quads, O(warp) otherwise — the remaining sub-element gap is closed
    /// by the load step itself), counting only faces that face the
    /// motion; hits more than ½ element behind a node are ignored (far
    /// faces behind it). Returns t (negative: the sides overlapped slightly
    /// and were backed off).
    pub fn close_gap_along(
        &mut self,
        model: &Model,
        moving: Side,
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
        let x = self
            .positions(&model.nodes, &vec![[0.0; 3]; model.nodes.len()])
            .map_err(|e| ContactError::StateMismatch(e.to_string()))?;
        let pass = &self.passes[0];
        // relative motion of the slave side with respect to the master
        let ds = if moving == Side::Slave { d } else { -d };
        let mut best: Option<f64> = None;
        for (from, onto, dir) in [
            (&pass.slave, &pass.master, ds),
            (&pass.master, &pass.slave, -ds),
        ] {
            for q in &onto.quads {
                for tri in [[q[0], q[1], q[2]], [q[0], q[2], q[3]]] {
                    let (a, b, c) = (x[tri[0]], x[tri[1]], x[tri[2]]);
                    let n = (b - a).cross(&(c - a));
                    if n.dot(&dir) >= 0.0 {
                        continue; // face does not face the incoming side
                    }
                    for &s in &from.nodes {
                        if let Some(t) = ray_triangle(&x[s], &dir, &a, &b, &c)
                            && t >= -0.5 * self.max_penetration
                            && best.is_none_or(|bb| t < bb)
                        {
                            best = Some(t);
                        }
                    }
                }
            }
        }
        let t = best.ok_or_else(|| {
            ContactError::InvalidParameter(
                "moving along the direction, the surfaces never meet".into(),
            )
        })?;
        let nodes = match moving {
            Side::Slave => pass.slave.nodes.clone(),
            Side::Master => pass.master.nodes.clone(),
        };
        let old = self.shift.as_ref().map_or([0.0; 3], |s| s.1);
        let mut mask = self
            .shift
            .take()
            .map_or_else(|| vec![false; self.n_nodes], |s| s.0);
        for &n in &nodes {
            mask[n] = true;
        }
        self.shift = Some((mask, [0, 1, 2].map(|i| old[i] + t * d[i])));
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
        let mut x = current_positions(reference, u);
        if let Some((mask, s)) = &self.shift {
            let s = Vec3::from(*s);
            for (xi, &m) in x.iter_mut().zip(mask) {
                if m {
                    *xi += s;
                }
            }
        }
        Ok(x)
    }

    /// Master nodal normals of every pass at `x` (only when smoothing).
    fn master_normals(&self, x: &[Vec3]) -> Vec<Option<Vec<Vec3>>> {
        self.passes
            .iter()
            .map(|pass| {
                self.smooth_normals
                    .then(|| pass.master.nodal_geometry(x).normals)
            })
            .collect()
    }

    fn evaluate(&self, x: &[Vec3]) -> Vec<Vec<Eval>> {
        self.evaluate_with(x, &self.master_normals(x))
    }

    /// [`NodeToSegment::evaluate`] with the master nodal normals `mn`
    /// (from [`NodeToSegment::master_normals`] at `x`) already computed.
    fn evaluate_with(&self, x: &[Vec3], mn: &[Option<Vec<Vec3>>]) -> Vec<Vec<Eval>> {
        self.passes
            .iter()
            .enumerate()
            .map(|(pi, pass)| {
                let xq = pass.master.quad_positions(x);
                let grid = BucketGrid::build(&xq, self.search_radius);
                let spheres =
                    search::bounding_spheres(&xq, &pass.master.boundary_edge, self.edge_taper);
                let normals = pass.slave.nodal_geometry(x).normals;
                let offsets = self.offsets.as_ref().map(|o| &o[pi]);
                pass.slave
                    .nodes
                    .par_iter()
                    .zip(normals.par_iter())
                    .enumerate()
                    .map(|(k, (&s, ns))| {
                        let mut hit = closest_master(
                            &pass.master,
                            &xq,
                            &grid,
                            &spheres,
                            &x[s],
                            ns,
                            self.edge_taper,
                        );
                        if let Some(h) = hit.as_mut() {
                            if let Some(nn) = &mn[pi] {
                                let ql = pass.master.quad_local[h.quad];
                                let corner = [nn[ql[0]], nn[ql[1]], nn[ql[2]], nn[ql[3]]];
                                let (n, g) = smoothed_pairing(&h.projection, &x[s], &corner);
                                h.normal = n;
                                h.gap = g;
                            }
                            if let Some(o) = offsets {
                                h.gap -= o[k];
                            }
                        }
                        Eval { hit }
                    })
                    .collect()
            })
            .collect()
    }

    /// Contact results at displacements `u` (e.g. `Solution::displacements`).
    pub fn results(&self, model: &Model, u: &[[f64; 3]]) -> Result<Vec<ContactResult>, FeError> {
        let x = self.positions(&model.nodes, u)?;
        let ev = self.evaluate(&x);
        let mult = self
            .multipliers
            .lock()
            .map_err(|_| FeError::LinearSolver("poisoned contact state".into()))?;
        let mut out = Vec::new();
        for (pi, pass) in self.passes.iter().enumerate() {
            let mut slave = Vec::with_capacity(pass.slave.nodes.len());
            let mut face_f = vec![Vec3::zeros(); pass.master.quads.len()];
            let mut hit_face = vec![false; pass.master.quads.len()];
            let mut total = Vec3::zeros();
            let (mut area, mut area0, mut pmax, mut pen) = (0.0, 0.0, 0.0f64, 0.0f64);
            let cur = pass.slave.nodal_geometry(&x).areas;
            for (k, (&s, e)) in pass.slave.nodes.iter().zip(&ev[pi]).enumerate() {
                let a = pass.areas[k];
                let (gap, p, f, face) = match e.hit {
                    Some(h) => {
                        let t = (mult[pi][k] - self.penalty * h.gap).max(0.0);
                        let p = h.weight * t;
                        let mut f = pass.weight * p * a * h.normal;
                        if h.weight < 1.0 && t > 0.0 {
                            // the band's conservative part on the slave node
                            let rb = self.band_residual(&x, s, pass, h.quad, pass.weight * a, t);
                            f -= Vec3::new(rb[0], rb[1], rb[2]);
                        }
                        face_f[h.quad] -= f;
                        hit_face[h.quad] |= p > 0.0;
                        (h.gap, p, f, Some(h.quad))
                    }
                    None => (f64::INFINITY, 0.0, Vec3::zeros(), None),
                };
                total += f;
                let pc = if cur[k] > 0.0 { p * a / cur[k] } else { 0.0 };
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
                    master_face: face,
                });
            }
            let xq = pass.master.quad_positions(&x);
            let master = (0..pass.master.quads.len())
                .filter(|&q| hit_face[q])
                .map(|q| {
                    let c = xq[q];
                    let ar = 0.5 * (c[2] - c[0]).cross(&(c[3] - c[1])).norm();
                    let f = face_f[q];
                    MasterFaceResult {
                        face: q,
                        force: [f[0], f[1], f[2]],
                        pressure: if ar > 0.0 { f.norm() / ar } else { 0.0 },
                        area: ar,
                    }
                })
                .collect();
            out.push(ContactResult {
                slave,
                master,
                total_force: [total[0], total[1], total[2]],
                contact_area: area,
                reference_contact_area: area0,
                max_pressure: pmax,
                max_penetration: pen.max(0.0),
            });
        }
        Ok(out)
    }

    /// Total force the master side exerts on the slave side (first-pass
    /// orientation), summed over the passes.
    pub fn total_force(&self, model: &Model, u: &[[f64; 3]]) -> Result<[f64; 3], FeError> {
        let mut t = [0.0; 3];
        for (k, r) in self.results(model, u)?.iter().enumerate() {
            // the second pass's slave is the first pass's master
            let sg = if k == 0 { 1.0 } else { -1.0 };
            for (ti, fi) in t.iter_mut().zip(&r.total_force) {
                *ti += sg * fi;
            }
        }
        Ok(t)
    }
}

impl NodeToSegment {
    /// Force vector (residual sign: slave first, then the four master
    /// corners) of one slave node paired with one master quad, with the
    /// projection and the normal recomputed from the five positions `xl`.
    #[allow(clippy::too_many_arguments)]
    fn node_force(
        &self,
        xl: &[Vec3; 5],
        corner: Option<&[Vec3; 4]>,
        boundary: &[bool; 4],
        lam: f64,
        offset: f64,
        area: f64,
        start: [f64; 2],
    ) -> [f64; 15] {
        let quad = [xl[1], xl[2], xl[3], xl[4]];
        let (pr, weight) =
            search::project_tapered_from(&quad, &xl[0], boundary, self.edge_taper, start);
        let (n, g) = match corner {
            Some(c) => smoothed_pairing(&pr, &xl[0], c),
            None if pr.inside => (pr.face_normal, (xl[0] - pr.point).dot(&pr.face_normal)),
            None => {
                let d = xl[0] - pr.point;
                let l = d.norm();
                let v = if l > 0.0 { d / l } else { pr.face_normal };
                let v = if v.dot(&pr.face_normal) >= 0.0 { v } else { -v };
                (v, d.dot(&v))
            }
        };
        let t = (lam - self.penalty * (g - offset)).max(0.0);
        let f = weight * t * area * n;
        let mut r = [0.0; 15];
        for i in 0..3 {
            r[i] = -f[i];
            for c in 0..4 {
                r[3 + 3 * c + i] = pr.shape[c] * f[i];
            }
        }
        if weight < 1.0 && t > 0.0 {
            self.add_band_force(xl, boundary, self.band_energy(area, t), &mut r);
        }
        r
    }

    /// Adds `energy`·∇w to the residual `r` of a pairing in the edge band
    /// (weight w < 1, `energy` = A t²/2ε, the pairing's penalty energy at
    /// full weight). Why: the band's force w t A n alone is not the
    /// gradient of any energy: deep in the band a node penetrating the
    /// extension (the full-density hip: 0.1 mm at s ≈ 0.98) has a normal
    /// force that changes 40× faster with sliding than with its gap, the
    /// line search's δu·R turned positive (no descent) and Newton stalled.
    /// With the term the band is the energy w(x) A t²/2ε: the force is
    /// conservative and pushes such a node out of the band.
    /// The band energy A t²/2ε of a pairing at full weight (area `area`,
    /// contact traction `t`), the factor of ∇w in [`Self::add_band_force`].
    fn band_energy(&self, area: f64, t: f64) -> f64 {
        area * t * t / (2.0 * self.penalty)
    }

    /// The band's conservative residual part (slave node `s`, then the four
    /// corners of master quad `quad` of `pass`) at positions `x`.
    fn band_residual(
        &self,
        x: &[Vec3],
        s: usize,
        pass: &Pass,
        quad: usize,
        area: f64,
        t: f64,
    ) -> [f64; 15] {
        let q = pass.master.quads[quad];
        let mut rb = [0.0; 15];
        self.add_band_force(
            &[x[s], x[q[0]], x[q[1]], x[q[2]], x[q[3]]],
            &pass.master.boundary_edge[quad],
            self.band_energy(area, t),
            &mut rb,
        );
        rb
    }

    fn add_band_force(&self, xl: &[Vec3; 5], boundary: &[bool; 4], energy: f64, r: &mut [f64; 15]) {
        let h = 1e-5 * self.search_radius.max(1e-12);
        let mut x = *xl;
        let weight = |x: &[Vec3; 5]| {
            search::band_weight(&[x[1], x[2], x[3], x[4]], &x[0], boundary, self.edge_taper)
        };
        for (k, rk) in r.iter_mut().enumerate() {
            let (nd, cc) = (k / 3, k % 3);
            let x0 = x[nd][cc];
            x[nd][cc] = x0 + h;
            let wp = weight(&x);
            x[nd][cc] = x0 - h;
            let wm = weight(&x);
            x[nd][cc] = x0;
            if let (Some(wp), Some(wm)) = (wp, wm) {
                *rk += energy * (wp - wm) / (2.0 * h);
            }
        }
    }

    /// Full linearisation of [`NodeToSegment::node_force`] — the variations
    /// of the normal and of the projection included, which the main term
    /// εA GGᵀ omits — by central differences (step 1e-7 of the search
    /// radius; the force is smooth while the node stays on its face).
    /// Master nodal normals are held fixed (their change with the
    /// neighbouring faces is second order).
    #[allow(clippy::too_many_arguments)]
    fn node_tangent(
        &self,
        mut xl: [Vec3; 5],
        corner: Option<&[Vec3; 4]>,
        boundary: &[bool; 4],
        lam: f64,
        offset: f64,
        area: f64,
        start: [f64; 2],
    ) -> [[f64; 15]; 15] {
        let h = 1e-7 * self.search_radius.max(1e-12);
        let mut jac = [[0.0f64; 15]; 15];
        for col in 0..15 {
            let (nd, cc) = (col / 3, col % 3);
            let x0 = xl[nd][cc];
            xl[nd][cc] = x0 + h;
            let rp = self.node_force(&xl, corner, boundary, lam, offset, area, start);
            xl[nd][cc] = x0 - h;
            let rm = self.node_force(&xl, corner, boundary, lam, offset, area, start);
            xl[nd][cc] = x0;
            for (row, jr) in jac.iter_mut().enumerate() {
                jr[col] = (rp[row] - rm[row]) / (2.0 * h);
            }
        }
        jac
    }
}

/// Replaces the symmetric `m`×`m` row-major `matrix` by its positive
/// semidefinite part Σ max(μ_i, 0) v_i v_iᵀ (see
/// [`ContactParameters::convex_tangent`]).
fn project_psd(matrix: &mut [f64], m: usize) {
    let k = nalgebra::DMatrix::from_row_slice(m, m, matrix);
    let eig = k.symmetric_eigen();
    if eig.eigenvalues.iter().all(|&v| v >= 0.0) {
        return;
    }
    let mu = eig.eigenvalues.map(|v| v.max(0.0));
    let p =
        &eig.eigenvectors * nalgebra::DMatrix::from_diagonal(&mu) * eig.eigenvectors.transpose();
    for r in 0..m {
        for c in 0..m {
            matrix[r * m + c] = 0.5 * (p[(r, c)] + p[(c, r)]);
        }
    }
}

/// Normal and gap of a slave point `p` projected at `pr` on a master quad
/// whose corner nodal normals are `corner`: n̄ = Σ N_a(ξ) n_a / |…|,
/// g = (p − x_m)·n̄ (see "Smoothed master normals").
fn smoothed_pairing(pr: &search::QuadProjection, p: &Vec3, corner: &[Vec3; 4]) -> (Vec3, f64) {
    let mut n = Vec3::zeros();
    for (s, c) in pr.shape.iter().zip(corner) {
        n += *s * c;
    }
    let l = n.norm();
    let mut n = if l > 1e-12 { n / l } else { pr.face_normal };
    if n.dot(&pr.face_normal) < 0.0 {
        n = -n;
    }
    (n, (p - pr.point).dot(&n))
}

impl Contribution for NodeToSegment {
    fn assemble(
        &self,
        state: &StateView<'_>,
        want_tangent: bool,
        residual: &mut [f64],
        blocks: &mut Vec<LocalBlock>,
    ) -> Result<(), FeError> {
        let x = self.positions(state.reference, state.displacements)?;
        let mn = self.master_normals(&x);
        let ev = self.evaluate_with(&x, &mn);
        let mult = self
            .multipliers
            .lock()
            .map_err(|_| FeError::LinearSolver("poisoned contact state".into()))?;
        for (pi, pass) in self.passes.iter().enumerate() {
            let mq = &pass.master.quads;
            for (k, (&s, e)) in pass.slave.nodes.iter().zip(&ev[pi]).enumerate() {
                let Some(h) = e.hit else { continue };
                if -h.gap > self.max_penetration {
                    // admissibility guard (see RigidSphere): make Newton
                    // shorten the step instead of accepting an overshoot
                    return Err(FeError::InvalidBoundaryCondition(format!(
                        "contact: node {s} penetrates the master by {:.3e} (> {:.3e})",
                        -h.gap, self.max_penetration
                    )));
                }
                let trial = mult[pi][k] - self.penalty * h.gap;
                if trial <= 0.0 && h.gap > self.pattern_margin {
                    continue;
                }
                // touching within round-off counts as closed: a node the
                // pre-contact closure left at g = +1e-18 must stiffen the
                // predictor as one at g = 0 does
                let active = trial > 0.0 || h.gap <= TOUCH * self.pattern_margin;
                let a = pass.areas[k] * pass.weight;
                let aw = a * h.weight;
                let q = mq[h.quad];
                let sh = h.projection.shape;
                if trial > 0.0 {
                    let f = trial * aw * h.normal;
                    for i in 0..3 {
                        residual[3 * s + i] -= f[i];
                        for c in 0..4 {
                            residual[3 * q[c] + i] += sh[c] * f[i];
                        }
                    }
                    if h.weight < 1.0 {
                        let rb = self.band_residual(&x, s, pass, h.quad, a, trial);
                        for i in 0..3 {
                            residual[3 * s + i] += rb[i];
                            for c in 0..4 {
                                residual[3 * q[c] + i] += rb[3 + 3 * c + i];
                            }
                        }
                    }
                }
                if want_tangent {
                    let mut dofs = Vec::with_capacity(15);
                    let mut gv = Vec::with_capacity(15);
                    for i in 0..3 {
                        dofs.push(3 * s + i);
                        gv.push(h.normal[i]);
                    }
                    for c in 0..4 {
                        for i in 0..3 {
                            dofs.push(3 * q[c] + i);
                            gv.push(-sh[c] * h.normal[i]);
                        }
                    }
                    let m = dofs.len();
                    let mut matrix = vec![0.0; m * m];
                    if trial > 0.0 {
                        let corner = mn[pi].as_ref().map(|nn| {
                            let ql = pass.master.quad_local[h.quad];
                            [nn[ql[0]], nn[ql[1]], nn[ql[2]], nn[ql[3]]]
                        });
                        let off = self.offsets.as_ref().map_or(0.0, |o| o[pi][k]);
                        let jac = self.node_tangent(
                            [x[s], x[q[0]], x[q[1]], x[q[2]], x[q[3]]],
                            corner.as_ref(),
                            &pass.master.boundary_edge[h.quad],
                            mult[pi][k],
                            off,
                            a,
                            h.projection.xi,
                        );
                        for r in 0..m {
                            for c in 0..m {
                                matrix[r * m + c] = 0.5 * (jac[r][c] + jac[c][r]);
                            }
                        }
                        if self.convex_tangent {
                            project_psd(&mut matrix, m);
                        }
                    } else {
                        let kk = if active { self.penalty * aw } else { 0.0 };
                        for r in 0..m {
                            for c in 0..m {
                                matrix[r * m + c] = kk * gv[r] * gv[c];
                            }
                        }
                    }
                    blocks.push(LocalBlock { dofs, matrix });
                }
            }
        }
        Ok(())
    }

    fn step_converged(&self, state: &StateView<'_>) -> Result<bool, FeError> {
        let Some(aug) = self.augmentation else {
            return Ok(false);
        };
        let x = self.positions(state.reference, state.displacements)?;
        let ev = self.evaluate(&x);
        let mut mult = self
            .multipliers
            .lock()
            .map_err(|_| FeError::LinearSolver("poisoned contact state".into()))?;
        let mut pen = 0.0f64;
        let mut next: Vec<Vec<f64>> = (**mult).clone();
        for (pi, e) in ev.iter().enumerate() {
            for (k, ek) in e.iter().enumerate() {
                // a node fading out past the master's edge counts by its
                // weight: its penetration is resisted only by that share
                let (gap, lam) = match ek.hit {
                    Some(h) => (
                        h.weight * h.gap,
                        (mult[pi][k] - self.penalty * h.gap).max(0.0),
                    ),
                    None => (f64::INFINITY, 0.0),
                };
                if lam > 0.0 {
                    pen = pen.max(-gap);
                }
                next[pi][k] = lam;
            }
        }
        Ok(mult.accept(&aug, state.load_factor, pen, next))
    }

    fn step_abandoned(&self) {
        if let Ok(mut m) = self.multipliers.lock() {
            m.step_abandoned();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fe::mesh::BoxMesh;
    use crate::fe::{ElementBlock, Formulation, Material};
    use nalgebra::{Matrix3, Vector3};

    /// Two unit cubes (2×2×1 below, 1×1×1 above, shifted and slightly
    /// overlapping) — the residual of the contact term must match central
    /// differences of its own residual along the main-term tangent for
    /// flat master faces (where the omitted terms vanish).
    fn two_blocks() -> (Model, Vec<HexFace>, Vec<HexFace>) {
        let lower = BoxMesh::new([2, 2, 1], [2.0, 2.0, 1.0]);
        let upper = BoxMesh::with_map([1, 1, 1], |i, j, k| {
            [0.3 + 0.9 * i as f64, 0.4 + 0.8 * j as f64, 0.98 + k as f64]
        });
        let mut m = Model::default();
        m.nodes.extend_from_slice(&lower.nodes);
        let off = m.nodes.len();
        m.nodes.extend_from_slice(&upper.nodes);
        let mat = Material::NeoHookean {
            bulk_modulus: 1.0,
            shear_modulus: 0.5,
        };
        m.blocks.push(ElementBlock {
            name: "l".into(),
            elements: lower.elements.clone(),
            material: mat.clone(),
            formulation: Formulation::Displacement,
            modulus_scale: None,
        });
        m.blocks.push(ElementBlock {
            name: "u".into(),
            elements: upper.elements.iter().map(|e| e.map(|n| n + off)).collect(),
            material: mat,
            formulation: Formulation::Displacement,
            modulus_scale: None,
        });
        let master = (0..4).map(|e| (0, e, 1)).collect();
        let slave = vec![(1, 0, 0)];
        (m, slave, master)
    }

    #[test]
    fn residual_and_tangent_are_consistent() {
        let (m, s, ma) = two_blocks();
        let c = NodeToSegment::new(&m, &s, &ma, &ContactParameters::default()).unwrap();
        let n = m.nodes.len();
        let mut u = vec![[0.0; 3]; n];
        // flat master (lower block moved uniformly), slaves penetrating by
        // different amounts
        for (i, ui) in u.iter_mut().enumerate() {
            ui[2] = if i < 18 {
                0.001
            } else {
                -0.002 * (i as f64 * 0.37).sin().abs()
            };
        }
        let bt: Vec<Vector3<f64>> = Vec::new();
        let br: Vec<Matrix3<f64>> = Vec::new();
        let eval = |u: &[[f64; 3]], tangent: bool| {
            let view = StateView {
                reference: &m.nodes,
                displacements: u,
                load_factor: 1.0,
                rigid_translations: &bt,
                rigid_rotations: &br,
            };
            let mut r = vec![0.0; 3 * n];
            let mut b = Vec::new();
            c.assemble(&view, tangent, &mut r, &mut b).unwrap();
            (r, b)
        };
        let (r0, blocks) = eval(&u, true);
        // slave force must push the slave up (+z) and the master down
        let off = 18;
        let up: f64 = (off..n).map(|i| r0[3 * i + 2]).sum();
        assert!(
            up < 0.0,
            "slave residual z must be negative (force up): {up}"
        );
        let total: f64 = (0..n).map(|i| r0[3 * i + 2]).sum();
        assert!(total.abs() < 1e-12 * up.abs());
        // tangent · v vs finite differences
        // normal (z) perturbations: the linearised main term is exact for a
        // flat master; tangential ones excite the omitted (ξ, n) terms
        let v: Vec<f64> = (0..3 * n)
            .map(|i| {
                if i % 3 == 2 && i >= 3 * 18 {
                    1e-3 * ((i as f64) * 1.3).cos()
                } else if i % 3 == 2 {
                    1e-3
                } else {
                    0.0
                }
            })
            .collect();
        let mut kv = vec![0.0; 3 * n];
        for b in &blocks {
            let mm = b.dofs.len();
            for i in 0..mm {
                for j in 0..mm {
                    kv[b.dofs[i]] += b.matrix[i * mm + j] * v[b.dofs[j]];
                }
            }
        }
        let h = 1e-4;
        let shift = |s: f64| -> Vec<[f64; 3]> {
            u.iter()
                .enumerate()
                .map(|(i, ui)| [0, 1, 2].map(|c| ui[c] + s * v[3 * i + c]))
                .collect()
        };
        let (rp, _) = eval(&shift(h), false);
        let (rm, _) = eval(&shift(-h), false);
        let kmax = kv.iter().fold(0.0f64, |a, b| a.max(b.abs()));
        assert!(kmax > 0.0);
        for i in 0..3 * n {
            let fd = (rp[i] - rm[i]) / (2.0 * h);
            assert!(
                (fd - kv[i]).abs() < 1e-6 * kmax,
                "dof {i}: fd {fd} vs K·v {}",
                kv[i]
            );
        }
    }

    /// Total z residual on the slave (upper) block of [`two_blocks`] with
    /// the upper block moved by `dx` along x and pressed 0.02 into the
    /// lower one (its reference overlap).
    fn slave_force_z(c: &NodeToSegment, m: &Model, dx: f64) -> f64 {
        slave_force_xz(c, m, dx, 0.0)[1]
    }

    /// Total (x, z) residual on the slave (upper) block of [`two_blocks`]
    /// moved by (`dx`, 0, `dz`).
    fn slave_force_xz(c: &NodeToSegment, m: &Model, dx: f64, dz: f64) -> [f64; 2] {
        let n = m.nodes.len();
        let u: Vec<[f64; 3]> = (0..n)
            .map(|i| if i < 18 { [0.0; 3] } else { [dx, 0.0, dz] })
            .collect();
        let bt: Vec<Vector3<f64>> = Vec::new();
        let br: Vec<Matrix3<f64>> = Vec::new();
        let view = StateView {
            reference: &m.nodes,
            displacements: &u,
            load_factor: 1.0,
            rigid_translations: &bt,
            rigid_rotations: &br,
        };
        let mut r = vec![0.0; 3 * n];
        c.assemble(&view, false, &mut r, &mut Vec::new()).unwrap();
        [0, 2].map(|d| (18..n).map(|i| r[3 * i + d]).sum())
    }

    #[test]
    fn an_indefinite_tangent_block_is_projected_onto_its_psd_part() {
        // reference: [[1, 2], [2, 1]] has eigenpairs 3, (1, 1)/√2 and
        // −1, (1, −1)/√2; its PSD part is 3 v vᵀ = 1.5 [[1, 1], [1, 1]]
        let mut k = [1.0, 2.0, 2.0, 1.0];
        project_psd(&mut k, 2);
        for v in k {
            assert!((v - 1.5).abs() < 1e-12, "{k:?}");
        }
        // a positive semidefinite block is left exactly as it is
        let mut p = [2.0, -1.0, -1.0, 2.0];
        project_psd(&mut p, 2);
        assert_eq!(p, [2.0, -1.0, -1.0, 2.0]);
    }

    #[test]
    fn the_band_force_stays_bounded_at_the_far_end_of_the_band() {
        // reference: the band energy w A t²/2ε with w = 1 − 3s² + 2s³ has
        // ∇w → 0 at the band's far end (s = 1, dx = 1.05 here), so the
        // sliding force must fall to zero there; a difference quotient of
        // w taken across the end (a node within its step 1e-5 of the
        // search radius of it) once saw w jump 0 → 1
        let (m, s, ma) = two_blocks();
        let p = ContactParameters {
            edge_taper: 0.5,
            ..ContactParameters::default()
        };
        let c = NodeToSegment::new(&m, &s, &ma, &p).unwrap();
        let inside: f64 = (0..50)
            .map(|i| slave_force_xz(&c, &m, 0.8 + 0.005 * i as f64, 0.0)[0].abs())
            .fold(0.0, f64::max);
        assert!(inside > 0.0);
        for d in [1e-6, 2e-7, 1e-8] {
            let f = slave_force_xz(&c, &m, 1.05 - d, 0.0)[0];
            assert!(
                f.abs() <= inside,
                "x force {f} at {d} before the band's end (band max {inside})"
            );
        }
        assert_eq!(slave_force_xz(&c, &m, 1.06, 0.0)[0], 0.0);
    }

    #[test]
    fn the_edge_band_force_is_conservative() {
        // reference: a force field is the gradient of an energy iff its work
        // round every closed path is zero. The loop runs the slave's right
        // nodes through the band (dx 0.85 → 1.0, the band is dx 0.8 → 1.05)
        // at two penetrations; the band's normal force w t A n alone does
        // work of the order of the loop's |F|·|dl| here.
        let (m, s, ma) = two_blocks();
        let p = ContactParameters {
            edge_taper: 0.5,
            ..ContactParameters::default()
        };
        let c = NodeToSegment::new(&m, &s, &ma, &p).unwrap();
        let corners = [(0.85, 0.0), (1.0, 0.0), (1.0, -0.01), (0.85, -0.01)];
        let (mut work, mut scale) = (0.0, 0.0);
        let steps = 400;
        for k in 0..4 {
            let (a, b) = (corners[k], corners[(k + 1) % 4]);
            let (ddx, ddz) = ((b.0 - a.0) / steps as f64, (b.1 - a.1) / steps as f64);
            for i in 0..steps {
                let t = (i as f64 + 0.5) / steps as f64;
                let f = slave_force_xz(&c, &m, a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1));
                work += f[0] * ddx + f[1] * ddz;
                scale += (f[0] * ddx).abs() + (f[1] * ddz).abs();
            }
        }
        assert!(scale > 0.0);
        assert!(work.abs() < 1e-4 * scale, "loop work {work:e} of {scale:e}");
        // the energy falls with w, so the band pushes a penetrating node
        // outward: a force along +x, a negative x residual
        let fx_band = slave_force_xz(&c, &m, 0.925, 0.0)[0];
        let fx_inside = slave_force_xz(&c, &m, 0.5, 0.0)[0];
        assert!(
            fx_inside.abs() < 1e-12,
            "flat master inside: no sliding force"
        );
        assert!(
            fx_band < 0.0,
            "band: residual x {fx_band} must push the slave out (+x)"
        );
    }

    #[test]
    fn a_node_sliding_past_the_master_edge_fades_out_with_the_taper() {
        // the slave face spans x in [0.3, 1.2]; the master ends at x = 2
        // (a boundary edge), so the slave's right nodes cross it at
        // dx = 0.8; a taper of 0.5 in ξ is 0.25 in x on these unit quads
        let (m, s, ma) = two_blocks();
        let with = |taper: f64| {
            let p = ContactParameters {
                edge_taper: taper,
                ..ContactParameters::default()
            };
            NodeToSegment::new(&m, &s, &ma, &p).unwrap()
        };
        let (tapered, abrupt) = (with(0.5), with(0.0));
        let f0 = slave_force_z(&abrupt, &m, 0.5).abs();
        assert!(f0 > 0.0);
        let largest_jump = |c: &NodeToSegment| {
            let mut prev = slave_force_z(c, &m, 0.7);
            let mut jump = 0.0f64;
            for i in 1..=500 {
                let f = slave_force_z(c, &m, 0.7 + i as f64 * 1e-3);
                jump = jump.max((f - prev).abs());
                prev = f;
            }
            jump
        };
        let (jt, ja) = (largest_jump(&tapered), largest_jump(&abrupt));
        // released at the edge, two of four nodes drop their force at once
        assert!(ja > 0.4 * f0, "abrupt release: jump {ja} of {f0}");
        // with the taper no step of 1e-3 changes the force by more than
        // the smoothstep's slope allows (1.5 / 0.25 per unit x, half the
        // force on the crossing nodes): ≈ 3e-3 · f0
        assert!(jt < 5e-3 * f0, "tapered: jump {jt} of {f0}");
        // inside the master and beyond the band the two agree exactly
        for dx in [0.5, 0.79, 1.06, 1.2] {
            let (a, b) = (
                slave_force_z(&tapered, &m, dx),
                slave_force_z(&abrupt, &m, dx),
            );
            assert!((a - b).abs() <= 1e-12 * f0, "dx {dx}: {a} vs {b}");
        }
        // halfway across the band the crossing nodes carry half their force
        let mid = slave_force_z(&tapered, &m, 0.925);
        let (inside, beyond) = (
            slave_force_z(&tapered, &m, 0.79),
            slave_force_z(&tapered, &m, 1.06),
        );
        let share = (mid - beyond) / (inside - beyond);
        assert!((share - 0.5).abs() < 0.02, "share at mid-band {share}");
    }
}
