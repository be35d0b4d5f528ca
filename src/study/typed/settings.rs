//! Mesh, solver and diagnosis settings, typed.

use super::*;

/// Mesh settings (`mesh`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Mesh {
    /// Target element size, mm.
    pub element_size: f64,
    /// Element layers through a cartilage layer.
    pub cartilage_layers: usize,
    /// Element layers through a bone layer.
    pub bone_layers: usize,
}

impl Mesh {
    /// The typed mesh settings of the checked `mesh` entity.
    pub fn build(e: &Entity) -> Result<Mesh, ModelError> {
        let r = Reader::new("mesh", e)?;
        Ok(Mesh {
            element_size: r.req(r.length("element_size")?, "element_size")?,
            cartilage_layers: r.req(r.integer("cartilage_layers")?, "cartilage_layers")? as usize,
            bone_layers: r.req(r.integer("bone_layers")?, "bone_layers")? as usize,
        })
    }
}

/// How a case is solved.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Method {
    /// Finite elements.
    Fe,
    /// Discrete-element analysis (rigid bones, cartilage springs).
    Dea,
}

/// Solver settings (`solver`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Solver {
    /// FE or DEA.
    pub method: Method,
    /// Relative Newton tolerance.
    pub tolerance: f64,
    /// Newton iterations per load step.
    pub max_iterations: usize,
    /// Load steps of the first increment (its size is 1 / steps).
    pub load_steps: usize,
    /// Augmented-Lagrangian gap tolerance, mm.
    pub gap_tolerance: f64,
    /// Contact threshold for areas and mean pressures, MPa.
    pub pressure_threshold: f64,
    /// Contact penalty ε, MPa/mm (`None`: the specimen's own choice).
    pub penalty: Option<f64>,
    /// The area the penalty traction acts on.
    pub penalty_area: crate::contact::PenaltyArea,
    /// Augmented Lagrangian to `gap_tolerance` (else pure penalty).
    pub augmentation: bool,
}

impl Solver {
    /// The typed solver settings of the checked `solver` entity.
    pub fn build(e: &Entity) -> Result<Solver, ModelError> {
        let r = Reader::new("solver", e)?;
        Ok(Solver {
            method: match r.choice("method")? {
                "dea" => Method::Dea,
                _ => Method::Fe,
            },
            tolerance: r.req(r.ratio("tolerance")?, "tolerance")?,
            max_iterations: r.req(r.integer("max_iterations")?, "max_iterations")? as usize,
            load_steps: r.req(r.integer("load_steps")?, "load_steps")? as usize,
            gap_tolerance: r.req(r.length("gap_tolerance")?, "gap_tolerance")?,
            pressure_threshold: r.req(r.pressure("pressure_threshold")?, "pressure_threshold")?,
            penalty: r.si("penalty", Dimension::PENALTY)?.map(solver::penalty),
            penalty_area: match r.choice("penalty_area")? {
                "current" => crate::contact::PenaltyArea::Current,
                _ => crate::contact::PenaltyArea::Reference,
            },
            augmentation: r.choice("augmentation")? == "on",
        })
    }
}

/// The forward model of a gap diagnosis (`diagnosis { forward }`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Forward {
    /// Each case's solved FE field.
    Fe,
    /// The knee elastic-foundation model (screening).
    Dea,
}

impl Forward {
    /// The forward model of the checked `diagnosis` entity; `solver` (the
    /// schema's default) is the study's solver method.
    pub fn build(e: &Entity, solver: &Solver) -> Result<Forward, ModelError> {
        let r = Reader::new("diagnosis", e)?;
        Ok(match (r.choice("forward")?, solver.method) {
            ("fe", _) | ("solver", Method::Fe) => Forward::Fe,
            _ => Forward::Dea,
        })
    }

    /// Whether the checked `diagnosis` entity leaves the choice to the
    /// study's solver method (`forward = solver`, the default).
    pub fn follows_solver(e: &Entity) -> bool {
        Reader::new("diagnosis", e)
            .and_then(|r| r.choice("forward"))
            .is_ok_and(|v| v == "solver")
    }

    /// The name the language and the command line use.
    pub fn name(self) -> &'static str {
        match self {
            Forward::Fe => "fe",
            Forward::Dea => "dea",
        }
    }
}

impl std::str::FromStr for Forward {
    type Err = String;

    /// `fe` or `dea` (the command line's `--forward`).
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "fe" => Ok(Forward::Fe),
            "dea" => Ok(Forward::Dea),
            _ => Err(format!("`{s}` is not a forward model (expected fe or dea)")),
        }
    }
}
