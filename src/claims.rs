//! Claims: published results checked against the metrics of a run.
//!
//! A claim holds when every check holds for every binding of its variables
//! and at every sweep point. A check whose metric the run does not have (the
//! stage is not computable in this version, failed, or the case was not
//! selected) makes the claim "not yet computable" — never a guessed value.

use crate::measure::{self, Metrics};
use crate::runner::{CaseResult, Status};
use crate::study::model::{Check, Claim, ClaimExpr, Comparison, Op, PatternSegment, Relation};
use crate::study::{Study, units};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The outcome of a claim.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    /// Every check held.
    Reproduced,
    /// At least one check failed.
    NotReproduced,
    /// Some metric is missing and none failed.
    NotComputable,
}

impl Verdict {
    /// Words for tables.
    pub fn words(self) -> &'static str {
        match self {
            Verdict::Reproduced => "reproduced",
            Verdict::NotReproduced => "NOT reproduced",
            Verdict::NotComputable => "not yet computable",
        }
    }
}

/// One evaluated check under one binding.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CheckOutcome {
    /// The variable binding and sweep point, e.g. `L=walking`.
    pub binding: String,
    /// The check as written.
    pub check: String,
    /// The checked value (SI) when computable.
    pub value: Option<f64>,
    /// The value in display units, e.g. `3.59 MPa`.
    pub shown: Option<String>,
    /// What it was compared with, in words, e.g. `in [1.5, 2.5]`.
    pub against: Option<String>,
    /// Whether it held, when computable.
    pub passed: Option<bool>,
    /// Why it is not computable.
    pub reason: Option<String>,
}

/// A claim's verdict with its evidence.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClaimOutcome {
    /// Claim name.
    pub name: String,
    /// What the paper says.
    pub text: Option<String>,
    /// Where.
    pub source: Option<String>,
    /// The verdict.
    pub verdict: Verdict,
    /// Every check under every binding.
    pub checks: Vec<CheckOutcome>,
}

/// Evaluate every claim of a study over a run's case results.
pub fn evaluate(study: &Study, results: &[CaseResult]) -> Vec<ClaimOutcome> {
    let mut sweep_points: Vec<String> = Vec::new();
    for r in results {
        let l = r.case.sweep_label();
        if !sweep_points.contains(&l) {
            sweep_points.push(l);
        }
    }
    if sweep_points.is_empty() {
        sweep_points.push(String::new());
    }
    let specimen = (study.specimens.len() == 1).then(|| study.specimens[0].name.clone());
    study
        .claims
        .iter()
        .map(|c| evaluate_claim(c, results, &sweep_points, specimen.as_deref()))
        .collect()
}

fn evaluate_claim(
    c: &Claim,
    results: &[CaseResult],
    sweeps: &[String],
    specimen: Option<&str>,
) -> ClaimOutcome {
    let mut outcomes = Vec::new();
    for point in sweeps {
        for binding in bindings(&c.vars) {
            let mut words: Vec<String> = binding.iter().map(|(k, v)| format!("{k}={v}")).collect();
            if !point.is_empty() {
                words.push(point.clone());
            }
            let cx = Ctx {
                results,
                binding: &binding,
                sweep: point,
                specimen,
            };
            for check in &c.checks {
                outcomes.push(evaluate_check(check, &cx, words.join(", ")));
            }
        }
    }
    let verdict = if outcomes.iter().any(|o| o.passed == Some(false)) {
        Verdict::NotReproduced
    } else if outcomes.iter().any(|o| o.passed.is_none()) {
        Verdict::NotComputable
    } else {
        Verdict::Reproduced
    };
    ClaimOutcome {
        name: c.name.clone(),
        text: c.text.clone(),
        source: c.source.clone(),
        verdict,
        checks: outcomes,
    }
}

/// Every combination of variable values, first variable outermost.
fn bindings(vars: &[(String, Vec<String>)]) -> Vec<BTreeMap<String, String>> {
    let mut out = vec![BTreeMap::new()];
    for (name, values) in vars {
        let mut next = Vec::new();
        for b in &out {
            for v in values {
                let mut b = b.clone();
                b.insert(name.clone(), v.clone());
                next.push(b);
            }
        }
        out = next;
    }
    out
}

struct Ctx<'a> {
    results: &'a [CaseResult],
    binding: &'a BTreeMap<String, String>,
    sweep: &'a str,
    specimen: Option<&'a str>,
}

fn evaluate_check(check: &Check, cx: &Ctx<'_>, binding: String) -> CheckOutcome {
    let mut out = CheckOutcome {
        binding,
        check: check.text.clone(),
        value: None,
        shown: None,
        against: None,
        passed: None,
        reason: None,
    };
    let eval = |e: &ClaimExpr| value(e, cx);
    let show = |x: f64| units::format_si(x, check.dim);
    let result = (|| -> Result<(f64, String, bool), String> {
        let x = eval(&check.lhs)?;
        Ok(match &check.comparison {
            Comparison::In(lo, hi) => {
                let (lo, hi) = (eval(lo)?, eval(hi)?);
                (
                    x,
                    format!("in [{}, {}]", show(lo), show(hi)),
                    lo <= x && x <= hi,
                )
            }
            Comparison::WithinRelative(f, t) => {
                let t = eval(t)?;
                (
                    x,
                    format!("within {}% of {}", units::format_number(f * 100.0), show(t)),
                    (x - t).abs() <= f * t.abs(),
                )
            }
            Comparison::WithinAbsolute(tol, t) => {
                let t = eval(t)?;
                (
                    x,
                    format!("within {} of {}", show(*tol), show(t)),
                    (x - t).abs() <= *tol,
                )
            }
            Comparison::Relation(r, rhs) => {
                let y = eval(rhs)?;
                let (sym, ok) = match r {
                    Relation::Lt => ("<", x < y),
                    Relation::Le => ("<=", x <= y),
                    Relation::Gt => (">", x > y),
                    Relation::Ge => (">=", x >= y),
                };
                (x, format!("{sym} {}", show(y)), ok)
            }
        })
    })();
    match result {
        Ok((x, against, ok)) => {
            out.value = Some(x);
            out.shown = Some(show(x));
            out.against = Some(against);
            out.passed = Some(ok);
        }
        Err(reason) => out.reason = Some(reason),
    }
    out
}

fn value(e: &ClaimExpr, cx: &Ctx<'_>) -> Result<f64, String> {
    Ok(match e {
        ClaimExpr::Const(v) => *v,
        ClaimExpr::Neg(a) => -value(a, cx)?,
        ClaimExpr::Binary(a, op, b) => {
            let (a, b) = (value(a, cx)?, value(b, cx)?);
            match op {
                Op::Add => a + b,
                Op::Sub => a - b,
                Op::Mul => a * b,
                Op::Div => a / b,
            }
        }
        ClaimExpr::Metric { metric, pattern } => {
            let names: Vec<&str> = pattern
                .iter()
                .map(|s| match s {
                    PatternSegment::Name(n) => n.as_str(),
                    PatternSegment::Var(v) => cx.binding.get(v).map_or("", String::as_str),
                })
                .collect();
            let case = cx.results.iter().find(|r| {
                let c = &r.case;
                r.case.sweep_label() == cx.sweep
                    && names.contains(&c.variant.name.as_str())
                    && names.contains(&c.load.name.as_str())
                    && (cx.specimen.is_some() || names.contains(&c.specimen.name.as_str()))
            });
            let Some(case) = case else {
                return Err(format!("case {} is not in this run", names.join("/")));
            };
            metric_of(case, metric)?
        }
    })
}

fn metric_of(case: &CaseResult, metric: &str) -> Result<f64, String> {
    let m: Metrics = case.metrics();
    if let Some(v) = m.get(metric) {
        return Ok(*v);
    }
    let stage = measure::metric(metric).map(|s| s.stage);
    let mut status = stage.and_then(|s| case.stage_status(s));
    // a stage skipped (or absent) because one upstream failed: name that one
    let mut stage = stage;
    if matches!(status, Some(Status::Skipped) | None)
        && let Some(first) = case
            .stages
            .iter()
            .find(|s| matches!(s.status, Status::Failed(_) | Status::NotComputable(_)))
    {
        stage = Some(first.stage);
        status = Some(&first.status);
    }
    Err(match (stage, status) {
        (Some(s), Some(Status::NotComputable(r))) => {
            format!("{metric} needs the {} stage: {r}", s.name())
        }
        (Some(s), Some(Status::Failed(r))) => format!(
            "{metric} of {}: the {} stage failed: {r}",
            case.case.name,
            s.name()
        ),
        (Some(s), Some(Status::Skipped)) => format!(
            "{metric} of {}: the {} stage was skipped",
            case.case.name,
            s.name()
        ),
        (Some(s), None) if !s.implemented() => {
            format!(
                "{metric} needs the {} stage, which this version does not compute",
                s.name()
            )
        }
        _ => format!("{metric} of {} was not produced", case.case.name),
    })
}
