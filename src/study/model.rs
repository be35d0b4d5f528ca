//! The checked study: every name resolved, every number in SI, every optional
//! field filled with its default, spans kept for later messages.

use super::units::Dimension;
use crate::language::diagnostic::Span;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// A checked field value.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Param {
    /// A scalar in SI with its dimension.
    Number(f64, Dimension),
    /// A 3-vector in SI with its dimension.
    Vector([f64; 3], Dimension),
    /// Free text.
    Text(String),
    /// A name: a material, a choice.
    Name(String),
    /// A bare flag or a boolean.
    Flag(bool),
}

impl Param {
    /// The number, if this is one.
    pub fn number(&self) -> Option<f64> {
        match self {
            Param::Number(v, _) => Some(*v),
            _ => None,
        }
    }
}

/// One named thing of the study (a material, a variant, a load ...), as a
/// kind plus its parameters. Stages build their typed inputs from it, so a
/// sweep can override any numeric parameter by path.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Entity {
    /// The entity's name (the block keyword for unnamed blocks like `mesh`).
    pub name: String,
    /// The kind after `=` (e.g. `neo_hookean`), or the keyword.
    pub kind: String,
    /// All parameters, defaults included, sorted by name.
    pub params: BTreeMap<String, Param>,
    /// Where the block was written.
    #[serde(skip)]
    pub span: Span,
    /// Where each written field's value is (its key for a bare flag), by
    /// field name, including fields whose value was refused; defaults
    /// have none.
    #[serde(skip)]
    pub spans: BTreeMap<String, Span>,
}

impl Entity {
    /// A numeric parameter; the checker guarantees required ones exist.
    pub fn number(&self, key: &str) -> Option<f64> {
        self.params.get(key).and_then(Param::number)
    }

    /// A vector parameter.
    pub fn vector(&self, key: &str) -> Option<[f64; 3]> {
        match self.params.get(key) {
            Some(Param::Vector(v, _)) => Some(*v),
            _ => None,
        }
    }

    /// A name or text parameter.
    pub fn text(&self, key: &str) -> Option<&str> {
        match self.params.get(key) {
            Some(Param::Name(s)) | Some(Param::Text(s)) => Some(s),
            _ => None,
        }
    }

    /// A flag parameter (absent means false).
    pub fn flag(&self, key: &str) -> bool {
        matches!(self.params.get(key), Some(Param::Flag(true)))
    }
}

/// Descriptive metadata of the study.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Meta {
    /// Title of the study or the paper it reruns.
    pub title: Option<String>,
    /// Citation or DOI.
    pub reference: Option<String>,
    /// Free notes.
    pub notes: Option<String>,
}

/// The `executor` block: how `arthro run --executor slurm` submits the
/// study's jobs. Command-line options override each field; nothing here is
/// part of a stage's key.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ExecutorSettings {
    /// Slurm partition.
    pub partition: Option<String>,
    /// Slurm account.
    pub account: Option<String>,
    /// Time limit: `VALUE` or `STAGE=VALUE,...` (stages checked).
    pub time: Option<String>,
    /// Memory per job, the same way.
    pub mem: Option<String>,
    /// Further `sbatch` arguments, split at white space.
    pub sbatch: Vec<String>,
}

/// A checked study.
#[derive(Debug, Clone, PartialEq)]
pub struct Study {
    /// The study's name (used for the run folder).
    pub name: String,
    /// Title, reference, notes.
    pub meta: Meta,
    /// Specimens, in source order.
    pub specimens: Vec<Entity>,
    /// Materials, in source order.
    pub materials: Vec<Entity>,
    /// Geometry variants, in source order.
    pub variants: Vec<Entity>,
    /// Load cases, in source order.
    pub loads: Vec<Entity>,
    /// Mesh settings.
    pub mesh: Entity,
    /// Solver settings.
    pub solver: Entity,
    /// Parameter sweeps, in source order (cases multiply).
    pub sweeps: Vec<Sweep>,
    /// Requested outputs.
    pub outputs: Vec<String>,
    /// Published claims.
    pub claims: Vec<Claim>,
    /// Parameter fits to measurements, run after the cases.
    pub calibrations: Vec<Calibration>,
    /// Effects the gap diagnosis tries besides its library, in source order.
    pub candidates: Vec<CandidateEffect>,
    /// Cluster settings (`executor` block).
    pub executor: ExecutorSettings,
    /// Gap-diagnosis settings (`diagnosis` block; all defaults when
    /// unwritten). Read by the diagnosis only, never part of a key.
    pub diagnosis: Entity,
    /// The knee film (`sensor` block), if declared.
    pub sensor: Option<Entity>,
    /// The film's pads (`pad` blocks), in source order.
    pub pads: Vec<Entity>,
}

impl Study {
    /// How many cases the study expands to (specimens × variants × loads
    /// × every sweep's values), counted without making them; saturates
    /// at `u128::MAX`.
    pub fn case_count(&self) -> u128 {
        let mut n = (self.specimens.len() as u128)
            .saturating_mul(self.variants.len() as u128)
            .saturating_mul(self.loads.len() as u128);
        for s in &self.sweeps {
            n = n.saturating_mul(s.values.len() as u128);
        }
        n
    }

    /// A copy with the parameters at `targets` set to `values` (SI). An
    /// entity `*` sets the field on every entity of the collection whose
    /// kind has it as a number of the target's dimension. Calibrations and candidates are dropped: the copy is
    /// one evaluation, not a study to calibrate again.
    pub fn with_values(&self, targets: &[Fit], values: &[f64]) -> Study {
        let mut s = self.clone();
        s.calibrations.clear();
        s.candidates.clear();
        for (f, &v) in targets.iter().zip(values) {
            let t = &f.target;
            // `*`: only entities whose kind has this field as a number of
            // this dimension (a vector `force` of another load kind is not it)
            let has_field = |e: &Entity| {
                super::schema::number_field(&t.collection, &e.kind, &t.field) == Some(f.dim)
            };
            let entities: Vec<&mut Entity> = match t.collection.as_str() {
                "mesh" => vec![&mut s.mesh],
                "solver" => vec![&mut s.solver],
                coll => {
                    let list = match coll {
                        "specimen" => &mut s.specimens,
                        "material" => &mut s.materials,
                        "variant" => &mut s.variants,
                        "load" => &mut s.loads,
                        _ => continue,
                    };
                    list.iter_mut()
                        .filter(|e| {
                            if t.entity == ParamPath::EVERY {
                                has_field(e)
                            } else {
                                e.name == t.entity
                            }
                        })
                        .collect()
                }
            };
            for e in entities {
                e.params.insert(t.field.clone(), Param::Number(v, f.dim));
            }
        }
        s
    }
}

/// An effect the gap diagnosis may add to the model, declared in the study
/// (`candidate NAME { fit PATH in [LOW, HIGH] ... }`): up to two parameters
/// moved within bounds. Their values in the study are the "no effect"
/// point the diagnosis starts from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CandidateEffect {
    /// The candidate's name (distinct from the library's effects).
    pub name: String,
    /// What it models, in words (`doc = "..."`).
    pub doc: String,
    /// Its parameters with bounds.
    pub fits: Vec<Fit>,
    /// The parameters' values in the study, SI (inside the bounds).
    pub base: Vec<f64>,
    /// Where it was written.
    #[serde(skip)]
    pub span: Span,
}

/// A calibration: parameters of the study fitted to measured data by
/// minimising an objective within bounds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Calibration {
    /// The calibration's name.
    pub name: String,
    /// The fitted parameters.
    pub fits: Vec<Fit>,
    /// What is minimised.
    pub objective: Objective,
    /// The measurement file (JSON or CSV), as written (relative to the study file).
    pub measured: String,
    /// Only cases whose name matches this glob take part (all measured cases by default).
    pub cases: Option<String>,
    /// Evaluation budget of the search (each evaluation solves the cases,
    /// through the cache); the standard error adds two per parameter.
    pub max_evaluations: usize,
    /// Stop when the bracket of every parameter is narrower than this
    /// fraction of its bounds (log-width for positive bounds).
    pub tolerance: f64,
    /// Where the calibration was written.
    #[serde(skip)]
    pub span: Span,
}

/// One fitted parameter with its bounds (SI).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Fit {
    /// Where the parameter lives.
    pub target: ParamPath,
    /// Lower bound, SI.
    pub low: f64,
    /// Upper bound, SI.
    pub high: f64,
    /// The parameter's dimension.
    pub dim: Dimension,
}

/// The objective a calibration minimises.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Objective {
    /// The diagnosis's gap J: per case, the squared relative errors of the
    /// non-zero measured scalars (scaled by 1/√M for M of them) plus the
    /// squared sensel residuals over the measured mean pressure of the
    /// active sensels (scaled by 1/√N for N of them); J is the root of the
    /// mean over cases.
    Rms,
    /// `1 − CCC` of model and measured pressure maps, averaged over cases.
    OneMinusCcc,
}

impl Objective {
    /// The name used in study files.
    pub fn name(self) -> &'static str {
        match self {
            Objective::Rms => "rms",
            Objective::OneMinusCcc => "one_minus_ccc",
        }
    }
}

/// A sweep of one numeric parameter.
#[derive(Debug, Clone, PartialEq)]
pub struct Sweep {
    /// Where the parameter lives.
    pub target: ParamPath,
    /// The values (SI) with the labels used in case names (`13.6MPa`).
    pub values: Vec<(f64, String)>,
    /// The swept parameter's dimension.
    pub dim: Dimension,
    /// Where the sweep was written.
    pub span: Span,
}

/// The address of a parameter: `material.cartilage.G` or `mesh.element_size`.
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct ParamPath {
    /// The block keyword: `material`, `specimen`, `variant`, `load`, `mesh`, `solver`.
    pub collection: String,
    /// The entity's name (the keyword again for `mesh` and `solver`).
    pub entity: String,
    /// The field.
    pub field: String,
}

impl ParamPath {
    /// The entity name that means "every entity of the collection" in a fit.
    pub const EVERY: &'static str = "*";
}

impl std::fmt::Display for ParamPath {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.collection == self.entity {
            write!(f, "{}.{}", self.collection, self.field)
        } else {
            write!(f, "{}.{}.{}", self.collection, self.entity, self.field)
        }
    }
}

/// A published result as an executable check.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Claim {
    /// The claim's name.
    pub name: String,
    /// What the paper says, in words.
    pub text: Option<String>,
    /// Where the paper says it.
    pub source: Option<String>,
    /// Variables and the names they range over, outermost first.
    pub vars: Vec<(String, Vec<String>)>,
    /// Conditions that must hold for every binding.
    pub checks: Vec<Check>,
    /// A population claim (`across`): counted over specimens.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub population: Option<Population>,
}

/// How a claim is counted over a population of specimens (`across H in
/// specimens`): the trend (every check under every other binding) per
/// specimen, "holds on k of N", or a quantity's mean and spread.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Population {
    /// The variable naming the specimen (`H`).
    pub var: String,
    /// The specimens, in the order written (N of "k of N").
    pub members: Vec<String>,
    /// `summarize`: the quantity whose mean and spread are reported.
    pub summary: Option<Summary>,
    /// `expect`: what the population should show; none means the trend
    /// holds on every specimen (a trend) or nothing is expected (a summary).
    pub expect: Option<Expectation>,
}

/// A quantity summarized across a population.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// The expression as written.
    pub text: String,
    /// Its dimension.
    pub dim: Dimension,
    /// The quantity, per specimen.
    pub expr: ClaimExpr,
}

/// What a population claim expects.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Expectation {
    /// As written, e.g. `at least 10 of 14`.
    pub text: String,
    /// The test.
    pub test: ExpectTest,
}

/// The test of an [`Expectation`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum ExpectTest {
    /// The trend holds on at least this many specimens.
    AtLeast(usize),
    /// A statistic of the summarized quantity compares as given (constants
    /// in SI).
    Statistic(Statistic, Comparison),
}

/// A statistic across a population.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Statistic {
    /// The mean.
    Mean,
    /// The sample standard deviation (n − 1).
    Sd,
}

impl Statistic {
    /// The word in the language.
    pub fn word(self) -> &'static str {
        match self {
            Statistic::Mean => "mean",
            Statistic::Sd => "sd",
        }
    }
}

/// One condition of a claim.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Check {
    /// The check as written, for reports.
    pub text: String,
    /// The dimension of the checked quantity (for showing numbers in units).
    pub dim: super::units::Dimension,
    /// The checked quantity.
    pub lhs: ClaimExpr,
    /// How it is compared.
    pub comparison: Comparison,
}

/// How a check compares.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Comparison {
    /// Inside a closed band.
    In(ClaimExpr, ClaimExpr),
    /// Within a relative tolerance (fraction) of a target.
    WithinRelative(f64, ClaimExpr),
    /// Within an absolute tolerance (SI) of a target.
    WithinAbsolute(f64, ClaimExpr),
    /// `<`, `<=`, `>`, `>=`.
    Relation(Relation, ClaimExpr),
}

/// An order relation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Relation {
    /// `<`
    Lt,
    /// `<=`
    Le,
    /// `>`
    Gt,
    /// `>=`
    Ge,
}

/// A typed claim expression.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum ClaimExpr {
    /// A constant in SI.
    Const(f64),
    /// A metric of the case picked by the pattern.
    Metric {
        /// Metric name.
        metric: String,
        /// Pattern segments: literal entity names or claim variables.
        pattern: Vec<PatternSegment>,
    },
    /// Negation.
    Neg(Box<ClaimExpr>),
    /// Arithmetic.
    Binary(Box<ClaimExpr>, Op, Box<ClaimExpr>),
}

/// Arithmetic in claims.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Op {
    /// `+`
    Add,
    /// `-`
    Sub,
    /// `*`
    Mul,
    /// `/`
    Div,
}

/// One segment of a case pattern.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub enum PatternSegment {
    /// A fixed name of a specimen, variant or load.
    Name(String),
    /// A claim variable, bound by `for`.
    Var(String),
}
