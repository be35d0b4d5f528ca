//! The syntax tree of a study file: what was written, with spans, before any
//! name, unit or field is checked.

use super::diagnostic::{Span, Spanned};

/// A whole study file.
#[derive(Debug, Clone, PartialEq)]
pub struct Document {
    /// Items in source order.
    pub items: Vec<Item>,
}

/// One top-level item.
#[derive(Debug, Clone, PartialEq)]
pub enum Item {
    /// `keyword name = kind { fields }`.
    Block(Block),
    /// `sweep path = values`.
    Sweep(SweepItem),
    /// `output a, b, c`.
    Output(OutputItem),
    /// `claim name { ... }`.
    Claim(ClaimItem),
    /// `calibrate name { fit path in [a, b], fields }`.
    Calibrate(CalibrateItem),
    /// `candidate name { fit path in [a, b], doc = "..." }`: same shape as
    /// a calibration.
    Candidate(CalibrateItem),
}

/// A generic block; the checker gives it meaning by its keyword.
#[derive(Debug, Clone, PartialEq)]
pub struct Block {
    /// `study`, `specimen`, `material`, ...
    pub keyword: Spanned<String>,
    /// The block's own name, if written.
    pub name: Option<Spanned<String>>,
    /// The kind after `=`, if written.
    pub kind: Option<Spanned<String>>,
    /// Fields in the body, in order.
    pub fields: Vec<Field>,
    /// The whole block.
    pub span: Span,
}

/// `key = value`, or a bare `flag`.
#[derive(Debug, Clone, PartialEq)]
pub struct Field {
    /// The field name.
    pub key: Spanned<String>,
    /// Its value; `None` for a bare flag.
    pub value: Option<Spanned<Value>>,
}

/// A number as written, kept as text so units can be applied exactly.
#[derive(Debug, Clone, PartialEq)]
pub struct NumberLit {
    /// The digits as written, e.g. `13.6` or `-2e3`.
    pub text: String,
    /// Where.
    pub span: Span,
}

/// A number with an optional unit.
#[derive(Debug, Clone, PartialEq)]
pub struct QuantityLit {
    /// The number.
    pub number: NumberLit,
    /// The unit, if written.
    pub unit: Option<Spanned<String>>,
}

/// A field value.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    /// `13.6 MPa`, `4`, `238 %BW`.
    Quantity(QuantityLit),
    /// `(0.27, -0.09, -0.96)` with an optional common unit.
    Vector(Vec<NumberLit>, Option<Spanned<String>>),
    /// `[a, b, c]`.
    List(Vec<Spanned<Value>>),
    /// `start .. end step s` or `start .. end count n`.
    Range(RangeLit),
    /// `"text"`.
    Str(String),
    /// `true` / `false`.
    Bool(bool),
    /// A bare name.
    Ident(String),
}

/// A range of numbers.
#[derive(Debug, Clone, PartialEq)]
pub struct RangeLit {
    /// First value.
    pub start: QuantityLit,
    /// Last value (inclusive when the step lands on it).
    pub end: QuantityLit,
    /// How the range is divided.
    pub division: Option<RangeDivision>,
}

/// `step q` or `count n`.
#[derive(Debug, Clone, PartialEq)]
pub enum RangeDivision {
    /// Fixed increment.
    Step(QuantityLit),
    /// Number of points, ends included.
    Count(QuantityLit),
}

/// `sweep path = values`.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepItem {
    /// Dotted path segments, e.g. `material`, `cartilage`, `G`.
    pub path: Vec<Spanned<String>>,
    /// The whole path.
    pub path_span: Span,
    /// A list or a range.
    pub values: Spanned<Value>,
    /// The whole item.
    pub span: Span,
}

/// `output a, b`.
#[derive(Debug, Clone, PartialEq)]
pub struct OutputItem {
    /// Metric names.
    pub names: Vec<Spanned<String>>,
}

/// `claim name { text = ..., for X in ..., check ... }`.
#[derive(Debug, Clone, PartialEq)]
pub struct ClaimItem {
    /// The claim's name.
    pub name: Spanned<String>,
    /// `text`, `source` and other descriptive fields.
    pub fields: Vec<Field>,
    /// Quantifiers, outermost first.
    pub fors: Vec<ClaimFor>,
    /// Conditions that must all hold for every binding.
    pub checks: Vec<CheckLit>,
    /// `across H in specimens`: the population the claim is counted over.
    pub across: Vec<ClaimFor>,
    /// `summarize expr`: a quantity reported as mean and spread across the
    /// population.
    pub summaries: Vec<SummaryLit>,
    /// `expect ...`: what the population should show.
    pub expects: Vec<ExpectLit>,
    /// The whole claim.
    pub span: Span,
}

/// `summarize expr`.
#[derive(Debug, Clone, PartialEq)]
pub struct SummaryLit {
    /// The summarized quantity.
    pub expr: Expr,
    /// The expression as written.
    pub text: String,
    /// The whole entry.
    pub span: Span,
}

/// `expect ...` of a population claim.
#[derive(Debug, Clone, PartialEq)]
pub struct ExpectLit {
    /// What is expected.
    pub kind: ExpectKind,
    /// The expectation as written (without `expect`).
    pub text: String,
    /// The whole entry.
    pub span: Span,
}

/// The forms of an expectation.
#[derive(Debug, Clone, PartialEq)]
pub enum ExpectKind {
    /// `at least 10 of 14` or `at least 70%`.
    AtLeast(QuantityLit, Option<QuantityLit>),
    /// `mean in [1.5, 2.5]`, `sd <= 0.3`.
    Statistic(Spanned<String>, ComparisonLit),
}

/// `calibrate name { fit path in [low, high], objective = rms, ... }`, and
/// `candidate name { fit ..., doc = "..." }` (the same shape).
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrateItem {
    /// The calibration's (or candidate's) name.
    pub name: Spanned<String>,
    /// `objective`, `measured`, `cases`, `max_evaluations` (a candidate:
    /// `doc`).
    pub fields: Vec<Field>,
    /// The fitted parameters with their bounds.
    pub fits: Vec<FitLit>,
    /// The whole item.
    pub span: Span,
}

/// `fit material.cartilage.G in [0.5 MPa, 3 MPa]`.
#[derive(Debug, Clone, PartialEq)]
pub struct FitLit {
    /// Dotted path segments.
    pub path: Vec<Spanned<String>>,
    /// The whole path.
    pub path_span: Span,
    /// Lower bound.
    pub low: QuantityLit,
    /// Upper bound.
    pub high: QuantityLit,
    /// The whole `fit` entry.
    pub span: Span,
}

/// `for V in [a, b]` or `for L in loads`.
#[derive(Debug, Clone, PartialEq)]
pub struct ClaimFor {
    /// The variable name.
    pub var: Spanned<String>,
    /// What it ranges over.
    pub domain: ForDomain,
}

/// The domain of a claim variable.
#[derive(Debug, Clone, PartialEq)]
pub enum ForDomain {
    /// Every item of a collection: `loads`, `variants`, `specimens`.
    All(Spanned<String>),
    /// Listed names.
    Names(Vec<Spanned<String>>),
}

/// `check expr comparison`.
#[derive(Debug, Clone, PartialEq)]
pub struct CheckLit {
    /// Left-hand side.
    pub lhs: Expr,
    /// How it is compared.
    pub comparison: ComparisonLit,
    /// The check as written (without `check`).
    pub text: String,
    /// The whole check.
    pub span: Span,
}

/// The comparison part of a check.
#[derive(Debug, Clone, PartialEq)]
pub enum ComparisonLit {
    /// `in [lo, hi]`.
    In(Expr, Expr),
    /// `within 30% of x` or `within 0.5 MPa of x`.
    Within(QuantityLit, Expr),
    /// `< x`, `<= x`, `> x`, `>= x`.
    Relation(Spanned<String>, Expr),
}

/// An arithmetic expression over metrics and quantities.
#[derive(Debug, Clone, PartialEq)]
pub enum Expr {
    /// A literal quantity.
    Quantity(QuantityLit),
    /// `metric[case/pattern]`.
    Metric {
        /// Metric name.
        name: Spanned<String>,
        /// Case name segments; a segment may be a claim variable.
        pattern: Vec<Spanned<String>>,
        /// The whole reference.
        span: Span,
    },
    /// `-e`.
    Neg(Box<Expr>, Span),
    /// `a op b`.
    Binary(Box<Expr>, BinOp, Box<Expr>, Span),
}

impl Expr {
    /// The source span of the expression.
    pub fn span(&self) -> Span {
        match self {
            Expr::Quantity(q) => Span::new(
                q.number.span.start,
                q.unit.as_ref().map_or(q.number.span.end, |u| u.span.end),
            ),
            Expr::Metric { span, .. } | Expr::Neg(_, span) | Expr::Binary(_, _, _, span) => *span,
        }
    }
}

/// Arithmetic operators.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BinOp {
    /// `+`
    Add,
    /// `-`
    Sub,
    /// `*`
    Mul,
    /// `/`
    Div,
}
