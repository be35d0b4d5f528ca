//! Model description: mesh, element blocks, rigid bodies, loads and
//! boundary conditions. All loads and prescribed values are the values at
//! load factor λ = 1; the solver ramps them proportionally with λ ∈ [0, 1].

use serde::{Deserialize, Serialize};

use super::FeError;
use super::element::{gauss_2x2x2, hex8_shape_derivs};
use super::material::Material;

/// Kinematic formulation of the hexahedra of a block.
///
/// `MeanDilatation` is the Q1/P0 element of Simo, Taylor & Pister (1985)
/// (also Bonet & Wood, "Nonlinear continuum mechanics for FEA", ch. 8):
/// the volumetric energy is evaluated with the element-constant dilatation
/// θ = v/V and pressure p = U'(θ). It is chosen over F-bar and over a
/// general three-field element because, for laws with an uncoupled
/// volumetric part, it is the stationary point of a potential, so the
/// consistent tangent is *symmetric* (Cholesky applies) and it is
/// locking-free for ν → 0.5. It requires an uncoupled material
/// ([`Material::NeoHookeanUncoupled`]).
///
/// `Displacement` is the standard fully integrated (2×2×2) displacement
/// element, identical to CalculiX's C3D8; it locks for ν → 0.5 and is
/// meant for compressible materials (bone, knee cartilage with ν ≈ 0.45).
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
pub enum Formulation {
    /// Standard full-integration displacement element (CalculiX C3D8).
    #[default]
    Displacement,
    /// Q1/P0 mean-dilatation element (locking-free, symmetric tangent).
    MeanDilatation,
}

/// A set of 8-node hexahedra sharing one material and formulation.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct ElementBlock {
    /// Name used in exports and diagnostics.
    pub name: String,
    /// Node indices (0-based) in C3D8 order.
    pub elements: Vec<[usize; 8]>,
    /// Constitutive law of the block.
    pub material: Material,
    /// Element formulation.
    pub formulation: Formulation,
    /// Optional per-element factor multiplying all moduli (e.g. BV/TV for
    /// bone, E = k·BV/TV); `None` means 1 for every element.
    pub modulus_scale: Option<Vec<f64>>,
}

/// Boundary condition on the rotation of a rigid body.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Default)]
pub enum RotationBc {
    /// All three rotations are unknowns.
    #[default]
    Free,
    /// Total rotation vector θ̄ (axis × angle, radians) at λ = 1; the body
    /// rotation is R = exp(λ θ̄). `[0, 0, 0]` fixes the rotation.
    Prescribed([f64; 3]),
}

/// A rigid body with a 6-dof reference node (translation u, rotation R).
/// Tied nodes follow x = X_ref + u + R (X − X_ref) (kinematic coupling).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct RigidBody {
    /// Name used in exports and diagnostics.
    pub name: String,
    /// Reference point X_ref (rotation centre) in the reference configuration.
    pub reference_point: [f64; 3],
    /// Extra nodes tied to the body (besides the nodes of `Material::Rigid` blocks).
    pub tied_nodes: Vec<usize>,
    /// Per translation component: `Some(value)` prescribes u_i = λ·value.
    pub translation: [Option<f64>; 3],
    /// Rotation boundary condition.
    pub rotation: RotationBc,
    /// Applied (dead) force at the reference point, at λ = 1.
    pub force: [f64; 3],
    /// Applied (dead, spatially fixed axis) moment about the reference point, at λ = 1.
    pub moment: [f64; 3],
}

impl RigidBody {
    /// A free rigid body at `reference_point` with no loads and no tied nodes.
    pub fn new(name: &str, reference_point: [f64; 3]) -> Self {
        Self {
            name: name.to_string(),
            reference_point,
            tied_nodes: Vec::new(),
            translation: [None; 3],
            rotation: RotationBc::Free,
            force: [0.0; 3],
            moment: [0.0; 3],
        }
    }
}

/// Prescribed nodal displacement component u_{node, component} = λ·value
/// (value 0 fixes the component).
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct PrescribedDisplacement {
    /// Node index.
    pub node: usize,
    /// Component 0, 1, 2 (x, y, z).
    pub component: usize,
    /// Value at λ = 1.
    pub value: f64,
}

/// Dead nodal force at λ = 1.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct NodalForce {
    /// Node index.
    pub node: usize,
    /// Force vector.
    pub force: [f64; 3],
}

/// How a face pressure follows the deformation.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
pub enum PressureKind {
    /// Dead load: acts on the reference face area along the reference normal.
    /// Exact tangent contribution is zero, so the system stays symmetric.
    #[default]
    Dead,
    /// Follower load: acts on the current face along the current normal
    /// (what CalculiX applies with NLGEOM). The residual is exact; only the
    /// symmetric part of its load stiffness is used, which keeps Cholesky
    /// applicable at the price of slightly slower Newton convergence.
    Follower,
}

/// Uniform pressure on an element face; positive pressure pushes *into*
/// the element (against the outward normal), like Abaqus/CalculiX `P`.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct FacePressure {
    /// Block index.
    pub block: usize,
    /// Element index within the block.
    pub element: usize,
    /// Face 0..6 (= CalculiX S1..S6), see [`super::element::HEX8_FACES`].
    pub face: usize,
    /// Pressure at λ = 1.
    pub pressure: f64,
    /// Dead or follower.
    pub kind: PressureKind,
}

/// The complete finite-element model.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, Default)]
pub struct Model {
    /// Reference nodal coordinates.
    pub nodes: Vec<[f64; 3]>,
    /// Element blocks.
    pub blocks: Vec<ElementBlock>,
    /// Rigid bodies.
    pub rigid_bodies: Vec<RigidBody>,
    /// Prescribed (fixed when 0) nodal displacement components.
    pub prescribed: Vec<PrescribedDisplacement>,
    /// Nodal forces.
    pub nodal_forces: Vec<NodalForce>,
    /// Face pressures.
    pub pressures: Vec<FacePressure>,
}

impl Model {
    /// Total number of elements over all blocks.
    pub fn element_count(&self) -> usize {
        self.blocks.iter().map(|b| b.elements.len()).sum()
    }

    /// Adds `fixed` constraints (value 0) to every component of `node`.
    pub fn fix_node(&mut self, node: usize) {
        for component in 0..3 {
            self.prescribed.push(PrescribedDisplacement {
                node,
                component,
                value: 0.0,
            });
        }
    }

    /// Checks indices, parameters and reference element orientation.
    /// Every error is a typed [`FeError`]; nothing here panics.
    pub fn validate(&self) -> Result<(), FeError> {
        let n = self.nodes.len();
        if self.nodes.iter().any(|p| p.iter().any(|c| !c.is_finite())) {
            return Err(FeError::InvalidMesh("non-finite nodal coordinate".into()));
        }
        let gauss = gauss_2x2x2();
        let mut eid = 0usize;
        for (bi, b) in self.blocks.iter().enumerate() {
            b.material.validate()?;
            if let Material::Rigid { body } = b.material
                && body >= self.rigid_bodies.len()
            {
                return Err(FeError::InvalidBoundaryCondition(format!(
                    "block {bi} refers to rigid body {body} which does not exist"
                )));
            }
            if b.formulation == Formulation::MeanDilatation
                && !b.material.is_uncoupled()
                && !matches!(b.material, Material::Rigid { .. })
            {
                return Err(FeError::InvalidMaterial(format!(
                    "block {bi}: mean-dilatation needs a material with uncoupled volumetric part"
                )));
            }
            if let Some(s) = &b.modulus_scale {
                if s.len() != b.elements.len() {
                    return Err(FeError::InvalidMaterial(format!(
                        "block {bi}: modulus_scale has {} entries for {} elements",
                        s.len(),
                        b.elements.len()
                    )));
                }
                if let Some(i) = s.iter().position(|v| !(v.is_finite() && *v > 0.0)) {
                    return Err(FeError::InvalidMaterial(format!(
                        "block {bi}: modulus_scale[{i}] must be finite and > 0"
                    )));
                }
            }
            for (ei, conn) in b.elements.iter().enumerate() {
                if let Some(&bad) = conn.iter().find(|&&a| a >= n) {
                    return Err(FeError::InvalidMesh(format!(
                        "block {bi} element {ei}: node {bad} out of range ({n} nodes)"
                    )));
                }
                for a in 0..8 {
                    for c in a + 1..8 {
                        if conn[a] == conn[c] {
                            return Err(FeError::InvalidMesh(format!(
                                "block {bi} element {ei}: repeated node {}",
                                conn[a]
                            )));
                        }
                    }
                }
                for g in gauss.iter() {
                    let d = hex8_shape_derivs(*g);
                    let mut j = nalgebra::Matrix3::<f64>::zeros();
                    for a in 0..8 {
                        let x = self.nodes[conn[a]];
                        for i in 0..3 {
                            for k in 0..3 {
                                j[(i, k)] += x[i] * d[a][k];
                            }
                        }
                    }
                    let det = j.determinant();
                    if det.is_nan() || det <= 0.0 {
                        return Err(FeError::InvertedElement {
                            element: eid,
                            jacobian: det,
                        });
                    }
                }
                eid += 1;
            }
        }
        for (ri, r) in self.rigid_bodies.iter().enumerate() {
            if let Some(&bad) = r.tied_nodes.iter().find(|&&a| a >= n) {
                return Err(FeError::InvalidBoundaryCondition(format!(
                    "rigid body {ri}: tied node {bad} out of range"
                )));
            }
            let finite = r.reference_point.iter().all(|v| v.is_finite())
                && r.force.iter().all(|v| v.is_finite())
                && r.moment.iter().all(|v| v.is_finite())
                && r.translation.iter().flatten().all(|v| v.is_finite())
                && match r.rotation {
                    RotationBc::Free => true,
                    RotationBc::Prescribed(t) => t.iter().all(|v| v.is_finite()),
                };
            if !finite {
                return Err(FeError::InvalidBoundaryCondition(format!(
                    "rigid body {ri}: non-finite value"
                )));
            }
        }
        for p in &self.prescribed {
            if p.node >= n || p.component > 2 || !p.value.is_finite() {
                return Err(FeError::InvalidBoundaryCondition(format!(
                    "invalid prescribed displacement {p:?}"
                )));
            }
        }
        for f in &self.nodal_forces {
            if f.node >= n || f.force.iter().any(|v| !v.is_finite()) {
                return Err(FeError::InvalidBoundaryCondition(format!(
                    "invalid nodal force {f:?}"
                )));
            }
        }
        for p in &self.pressures {
            let ok = p.block < self.blocks.len()
                && p.element < self.blocks[p.block].elements.len()
                && p.face < 6
                && p.pressure.is_finite();
            if !ok {
                return Err(FeError::InvalidBoundaryCondition(format!(
                    "invalid face pressure {p:?}"
                )));
            }
        }
        Ok(())
    }
}
