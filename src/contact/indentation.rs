//! The indentation problem: a rigid sphere pressed by a force into a layer
//! bonded to a rigid base, frictionless, force control from an initial gap.
//! It is the contact benchmark CalculiX and FEBio were run on
//! (`reference/peers.md`: R = 25 mm, h = 1.5 mm, neo-Hookean G = 13.6 MPa,
//! K = 675.5 MPa, quarter model 12 × 12 mm, 2000 N, penalty 2000 MPa/mm)
//! and, with K = 1000 G, the near-incompressible regime of every hip study.
//!
//! Lengths in mm, forces in N, moduli in MPa. The quarter model has
//! symmetry planes x = 0 and y = 0 (the sphere's axis is the z axis); the
//! full model is the layer [−L, L]² with the sphere over its centre. The
//! sphere's centre is a node tied to a rigid body that carries the force
//! (x, y translations and the rotation held), starting `gap` above the
//! layer; the geometric pre-contact closure and the relaxing grounding
//! spring of [`crate::contact::force_control`] make the start well posed,
//! and the solve begins in indentation control
//! ([`crate::fe::Approach`]) until contact is established.

use serde::{Deserialize, Serialize};

mod inp;
pub use inp::{CcxIndentationDeck, CcxIndentationResult, GROUNDING_STIFFNESS};

use super::{
    Augmentation, ContactError, ContactParameters, GroundingSpring, Penalty, PenaltyArea,
    RigidSphere,
};
use crate::fe::mesh::BoxMesh;
use crate::fe::{
    Approach, Contribution, ElementBlock, Formulation, Material, Model, PrescribedDisplacement,
    RigidBody, RotationBc, SolveError, SolveHistory, SolverSettings,
};

/// A hex face: (block, element, local face).
pub type Face = (usize, usize, usize);

/// An indentation problem (mm, N, MPa).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Indentation {
    /// Sphere radius.
    pub radius: f64,
    /// Layer thickness.
    pub thickness: f64,
    /// Half the layer's width (the quarter model's side).
    pub half_width: f64,
    /// Elements of the modelled layer along x, y, z.
    pub elements: [usize; 3],
    /// Quarter model (symmetry planes x = 0, y = 0) or the full layer.
    pub quarter: bool,
    /// Layer material.
    pub material: Material,
    /// Element formulation of the layer.
    pub formulation: Formulation,
    /// Total force on the sphere (full model).
    pub force: f64,
    /// Initial gap between the sphere and the layer.
    pub gap: f64,
    /// Penalty ε (MPa/mm).
    pub penalty: f64,
    /// Area the penalty traction acts on.
    pub penalty_area: PenaltyArea,
    /// Augmented-Lagrangian gap tolerance (None: pure penalty).
    pub gap_tolerance: Option<f64>,
    /// Most multiplier updates of the augmented Lagrangian.
    pub max_augmentations: usize,
    /// Newton settings (their `approach` is replaced by the one below).
    pub settings: SolverSettings,
    /// Indentation control of the start (None: force control throughout).
    pub approach: Option<Approach>,
}

impl Indentation {
    /// The peers' benchmark at `n × n × nz` elements (quarter model, ν = 0.49,
    /// penalty 2000 MPa/mm on the reference area, pure penalty).
    pub fn peers(n: usize, nz: usize) -> Self {
        Self {
            radius: 25.0,
            thickness: 1.5,
            half_width: 12.0,
            elements: [n, n, nz],
            quarter: true,
            material: Material::NeoHookeanUncoupled {
                shear_modulus: 13.6,
                bulk_modulus: 675.5,
            },
            formulation: Formulation::MeanDilatation,
            force: 2000.0,
            gap: 0.1,
            penalty: 2000.0,
            penalty_area: PenaltyArea::Reference,
            gap_tolerance: None,
            max_augmentations: 50,
            settings: Self::newton(),
            approach: Some(Approach {
                body: 0,
                first_depth: 0.15,
                until: 1.0,
            }),
        }
    }

    /// The peers' benchmark made near-incompressible: K = 1000 G = 13,600 MPa.
    pub fn near_incompressible(n: usize, nz: usize) -> Self {
        Self {
            material: Material::NeoHookeanUncoupled {
                shear_modulus: 13.6,
                bulk_modulus: 13_600.0,
            },
            ..Self::peers(n, nz)
        }
    }

    /// Newton settings of the indentation solve: projected Newton where the
    /// tangent is indefinite, intermediate increments to 1e-4, growth ×2
    /// after an increment of at most 6 iterations.
    pub fn newton() -> SolverSettings {
        SolverSettings {
            projected_newton: true,
            intermediate_tolerance: Some(1e-4),
            grow_factor: 2.0,
            easy_iterations: 6,
            ..SolverSettings::default()
        }
    }

    /// Number of symmetric copies the model stands for (4 or 1).
    pub fn copies(&self) -> f64 {
        if self.quarter { 4.0 } else { 1.0 }
    }

    /// The FE model: the layer (block 0), its top faces (the slave
    /// surface) and the sphere's centre node, tied to rigid body 0.
    pub fn model(&self) -> Result<(Model, Vec<Face>, usize), ContactError> {
        let [nx, ny, nz] = self.elements;
        let bad = |what: &str| Err(ContactError::InvalidParameter(what.to_string()));
        if nx == 0 || ny == 0 || nz == 0 {
            return bad("indentation: every element count must be at least 1");
        }
        let positive = [
            self.radius,
            self.thickness,
            self.half_width,
            self.force,
            self.penalty,
        ];
        let gap_ok = self.gap.is_finite() && self.gap >= 0.0;
        if positive.iter().any(|v| !(v.is_finite() && *v > 0.0)) || !gap_ok {
            return bad(
                "indentation: radius, thickness, width, force and penalty must be > 0, the gap >= 0",
            );
        }
        let (x0, w) = if self.quarter {
            (0.0, self.half_width)
        } else {
            (-self.half_width, 2.0 * self.half_width)
        };
        let mesh = BoxMesh::with_map([nx, ny, nz], |i, j, k| {
            [
                x0 + w * i as f64 / nx as f64,
                x0 + w * j as f64 / ny as f64,
                self.thickness * k as f64 / nz as f64,
            ]
        });
        let mut m = Model {
            nodes: mesh.nodes.clone(),
            blocks: vec![ElementBlock {
                name: "layer".into(),
                elements: mesh.elements.clone(),
                material: self.material.clone(),
                formulation: self.formulation,
                modulus_scale: None,
            }],
            ..Model::default()
        };
        for b in mesh.nodes_where(2, 0.0) {
            m.fix_node(b);
        }
        if self.quarter {
            for (axis, c) in [(0, 0), (1, 1)] {
                for node in mesh.nodes_where(axis, 0.0) {
                    m.prescribed.push(PrescribedDisplacement {
                        node,
                        component: c,
                        value: 0.0,
                    });
                }
            }
        }
        let faces: Vec<Face> = (0..ny)
            .flat_map(|j| (0..nx).map(move |i| (i, j)))
            .map(|(i, j)| (0, mesh.element(i, j, nz - 1), 1))
            .collect();
        let centre = m.nodes.len();
        let c = [0.0, 0.0, self.thickness + self.radius + self.gap];
        m.nodes.push(c);
        let mut rb = RigidBody::new("sphere", c);
        rb.tied_nodes = vec![centre];
        rb.translation = [Some(0.0), Some(0.0), None];
        rb.rotation = RotationBc::Prescribed([0.0; 3]);
        rb.force = [0.0, 0.0, -self.force / self.copies()];
        m.rigid_bodies.push(rb);
        Ok((m, faces, centre))
    }

    /// Contact parameters of the pair.
    pub fn contact(&self) -> ContactParameters {
        ContactParameters {
            penalty: Penalty::Value(self.penalty),
            augmentation: self.gap_tolerance.map(|t| Augmentation {
                gap_tolerance: t,
                max_updates: self.max_augmentations,
            }),
            penalty_area: self.penalty_area,
            ..ContactParameters::default()
        }
    }

    /// Solves the problem; `progress` sees every Newton iteration.
    pub fn solve(
        &self,
        progress: crate::fe::newton::Progress<'_>,
    ) -> Result<IndentationResult, IndentationError> {
        let (m, faces, centre) = self.model()?;
        let mut sphere = RigidSphere::new(&m, &faces, centre, self.radius, &self.contact())?;
        let closed = sphere.close_gap_along(&m, m.rigid_bodies[0].force)?;
        let spring = GroundingSpring::automatic(&m, 0, sphere.node_stiffness())?;
        let settings = SolverSettings {
            approach: self.approach,
            ..self.settings.clone()
        };
        let extras: [&dyn Contribution; 2] = [&sphere, &spring];
        let t0 = std::time::Instant::now();
        let sol = crate::fe::solve_with(&m, &settings, &extras, progress)?;
        let seconds = t0.elapsed().as_secs_f64();
        let res = sphere.results(&m, &sol.displacements)?;
        let c = sphere.centre_position(&m, &sol.displacements)?;
        let k = self.copies();
        let x = super::current_positions(&m.nodes, &sol.displacements);
        let nodal: std::collections::HashMap<usize, (f64, f64)> = res
            .slave
            .iter()
            .map(|s| (s.node, (s.pressure, s.gap)))
            .collect();
        // facet measures: a face's 2×2 Gauss points where the bilinearly
        // interpolated gap is closed (g ≤ 0) count their share of its
        // current area, as integration-point contact does; the face
        // pressure is the mean of its nodes'
        let (mut facet_area, mut facet_peak) = (0.0, 0.0f64);
        for &(_, e, f) in &faces {
            let conn = m.blocks[0].elements[e];
            let ids = crate::fe::element::HEX8_FACES[f].map(|i| conn[i]);
            let pg: Vec<(f64, f64)> = ids.iter().map(|n| nodal[n]).collect();
            facet_peak = facet_peak.max(pg.iter().map(|v| v.0).sum::<f64>() / 4.0);
            for &(xi, eta) in &GAUSS_2X2 {
                let (n, dxi, deta) = crate::fe::element::quad4_shape(xi, eta);
                // an unpaired node (infinite gap) keeps its corner open
                let g: f64 = (0..4)
                    .map(|a| n[a] * pg[a].1.min(1e3 * self.thickness))
                    .sum();
                if g <= 0.0 {
                    let (mut t1, mut t2) = (nalgebra::Vector3::zeros(), nalgebra::Vector3::zeros());
                    for a in 0..4 {
                        t1 += dxi[a] * x[ids[a]];
                        t2 += deta[a] * x[ids[a]];
                    }
                    facet_area += t1.cross(&t2).norm();
                }
            }
        }
        Ok(IndentationResult {
            indentation: self.thickness + self.radius + self.gap - closed - c[2],
            contact_force: -k * res.total_force[2],
            nodal_area: k * res.contact_area,
            nodal_reference_area: k * res.reference_contact_area,
            facet_area: k * facet_area,
            peak_pressure: res.max_pressure,
            facet_peak_pressure: facet_peak,
            max_penetration: res.max_penetration,
            seconds,
            equations: 3 * m.nodes.len(),
            history: sol.history,
        })
    }
}

/// 2×2 Gauss points on [−1, 1]².
const GAUSS_2X2: [(f64, f64); 4] = {
    const G: f64 = 0.577_350_269_189_625_8;
    [(-G, -G), (G, -G), (G, G), (-G, G)]
};

/// What an indentation solve gives (full-model values, mm, N, MPa).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IndentationResult {
    /// Sphere travel from first contact.
    pub indentation: f64,
    /// Contact force on the layer.
    pub contact_force: f64,
    /// Current tributary area of the slave nodes with p > 0.
    pub nodal_area: f64,
    /// The same nodes' reference tributary area.
    pub nodal_reference_area: f64,
    /// Current area of the slave faces' Gauss points where the interpolated
    /// gap is closed (integration-point contact, the peers' facet-based
    /// area).
    pub facet_area: f64,
    /// Largest nodal Cauchy pressure (force over current tributary area).
    pub peak_pressure: f64,
    /// Largest face-average pressure (mean of a face's nodal pressures).
    pub facet_peak_pressure: f64,
    /// Largest penetration.
    pub max_penetration: f64,
    /// Wall time of the Newton solve.
    pub seconds: f64,
    /// Nodal degrees of freedom (3 per node, constrained ones included).
    pub equations: usize,
    /// Newton history.
    pub history: SolveHistory,
}

/// Why an indentation solve failed.
#[derive(Debug, thiserror::Error)]
pub enum IndentationError {
    /// Bad problem or contact definition.
    #[error(transparent)]
    Contact(#[from] ContactError),
    /// The solve failed.
    #[error(transparent)]
    Solve(#[from] SolveError),
    /// A result could not be evaluated.
    #[error(transparent)]
    Fe(#[from] crate::fe::FeError),
}
