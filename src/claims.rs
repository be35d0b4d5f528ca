//! Claims: published results checked against the metrics of a run.
//!
//! A claim holds when every check holds for every binding of its variables
//! and at every sweep point. A check whose metric the run does not have (the
//! stage is not computable in this version, failed, or the case was not
//! selected) makes the claim "not yet computable" — never a guessed value.
//! A population claim (`across`) is counted over specimens (section
//! "populations" below).

use crate::measure::{self, Metrics};
use crate::runner::{CaseResult, Status};
use crate::study::model::{
    Check, Claim, ClaimExpr, Comparison, ExpectTest, Op, PatternSegment, Population, Relation,
    Statistic,
};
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
    /// A population summary without an expectation: numbers, no verdict.
    Reported,
}

impl Verdict {
    /// Words for tables.
    pub fn words(self) -> &'static str {
        match self {
            Verdict::Reproduced => "reproduced",
            Verdict::NotReproduced => "NOT reproduced",
            Verdict::NotComputable => "not yet computable",
            Verdict::Reported => "reported",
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
    /// A population claim's count per specimen or summary across them.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub population: Option<PopulationOutcome>,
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
    if let Some(p) = &c.population {
        return evaluate_population(c, p, results, sweeps);
    }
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
        population: None,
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
    let result = value(&check.lhs, cx).and_then(|x| {
        compare(x, &check.comparison, check.dim, cx).map(|(against, ok)| (x, against, ok))
    });
    match result {
        Ok((x, against, ok)) => {
            out.value = Some(x);
            out.shown = Some(units::format_si(x, check.dim));
            out.against = Some(against);
            out.passed = Some(ok);
        }
        Err(reason) => out.reason = Some(reason),
    }
    out
}

/// Compare `x` (of dimension `dim`) as `comparison` says: the comparison in
/// words and whether it held.
fn compare(
    x: f64,
    comparison: &Comparison,
    dim: units::Dimension,
    cx: &Ctx<'_>,
) -> Result<(String, bool), String> {
    let eval = |e: &ClaimExpr| value(e, cx);
    let show = |x: f64| units::format_si(x, dim);
    Ok(match comparison {
        Comparison::In(lo, hi) => {
            let (lo, hi) = (eval(lo)?, eval(hi)?);
            (
                format!("in [{}, {}]", show(lo), show(hi)),
                lo <= x && x <= hi,
            )
        }
        Comparison::WithinRelative(f, t) => {
            let t = eval(t)?;
            (
                format!("within {}% of {}", units::format_number(f * 100.0), show(t)),
                (x - t).abs() <= f * t.abs(),
            )
        }
        Comparison::WithinAbsolute(tol, t) => {
            let t = eval(t)?;
            (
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
            (format!("{sym} {}", show(y)), ok)
        }
    })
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

// ---------------------------------------------------------------- populations
//
// Population claims: a published trend evaluated on each specimen of a
// population and counted ("holds on k of N"), or a quantity's mean and
// spread across the specimens.
// A specimen whose cases failed stays in N: it is counted as "not
// computable" with the first reason, never dropped. A trend's verdict
// follows its expectation (by default: every specimen): reproduced when at
// least K specimens hold, not reproduced when even the not computable ones
// could not make up K, not yet computable otherwise. A summary's
// expectation is tested on the specimens that have the quantity, and the
// outcome says how many of N those are; a summary without one is
// [`Verdict::Reported`].

/// How a population claim came out on each specimen, and in sum.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PopulationOutcome {
    /// The claim's specimen variable (`H`).
    pub var: String,
    /// Each specimen, in the order the claim lists them.
    pub members: Vec<MemberOutcome>,
    /// Specimens on which the trend holds (a trend; 0 for a summary).
    pub holds: usize,
    /// Specimens on which a check failed.
    pub fails: usize,
    /// Specimens without the numbers to decide (their cases failed, ...).
    pub not_computable: usize,
    /// The expectation in words (`at least 10 of 14`, `on every specimen`);
    /// none for a summary without one.
    pub expected: Option<String>,
    /// A summary: the quantity's statistics per binding of the other
    /// variables (one entry when there are none).
    pub summaries: Vec<SummaryOutcome>,
}

/// One specimen's outcome.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MemberOutcome {
    /// The specimen.
    pub name: String,
    /// The trend held (`Some(true)`), failed (`Some(false)`) or could not
    /// be decided (`None`; for a summary: whether every value is there).
    pub holds: Option<bool>,
    /// Why not computable: the first missing metric's reason.
    pub reason: Option<String>,
}

/// A quantity's statistics across the specimens under one binding.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SummaryOutcome {
    /// The quantity as written.
    pub quantity: String,
    /// Its dimension (for showing the values in units).
    pub dim: units::Dimension,
    /// The other variables' binding and sweep point (may be empty).
    pub binding: String,
    /// Each specimen's value.
    pub values: Vec<MemberValue>,
    /// Specimens with a value.
    pub n: usize,
    /// Mean, sample standard deviation (n − 1; none below two values),
    /// smallest and largest value (SI).
    pub mean: Option<f64>,
    /// Sample standard deviation.
    pub sd: Option<f64>,
    /// Smallest value.
    pub min: Option<f64>,
    /// Largest value.
    pub max: Option<f64>,
    /// The statistics in display units, e.g. `1.02 ± 0.05 (0.95 – 1.10)`.
    pub shown: String,
    /// The expectation's comparison in words.
    pub against: Option<String>,
    /// Whether the expectation held (none: no expectation, or no value).
    pub passed: Option<bool>,
}

/// One specimen's value of a summarized quantity.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MemberValue {
    /// The specimen.
    pub name: String,
    /// The value (SI), when computable.
    pub value: Option<f64>,
    /// Why not.
    pub reason: Option<String>,
}

/// Evaluate a population claim.
fn evaluate_population(
    c: &Claim,
    p: &Population,
    results: &[CaseResult],
    sweeps: &[String],
) -> ClaimOutcome {
    let others = bindings(&c.vars);
    let mut checks: Vec<CheckOutcome> = Vec::new();
    let mut members = Vec::new();
    // per (sweep point, other binding): each member's value
    let mut groups: Vec<(String, Vec<MemberValue>)> = Vec::new();
    for m in &p.members {
        let mut mine: Vec<CheckOutcome> = Vec::new();
        let mut group = 0;
        for point in sweeps {
            for binding in &others {
                let mut words: Vec<String> =
                    binding.iter().map(|(k, v)| format!("{k}={v}")).collect();
                if !point.is_empty() {
                    words.push(point.clone());
                }
                let mut b = binding.clone();
                b.insert(p.var.clone(), m.clone());
                let cx = Ctx {
                    results,
                    binding: &b,
                    sweep: point,
                    specimen: None,
                };
                let shown = format!("{}={m}", p.var);
                let label = std::iter::once(shown).chain(words.iter().cloned());
                for check in &c.checks {
                    mine.push(evaluate_check(
                        check,
                        &cx,
                        label.clone().collect::<Vec<_>>().join(", "),
                    ));
                }
                if let Some(s) = &p.summary {
                    if groups.len() <= group {
                        groups.push((words.join(", "), Vec::new()));
                    }
                    let v = value(&s.expr, &cx);
                    groups[group].1.push(MemberValue {
                        name: m.clone(),
                        value: v.as_ref().ok().copied().filter(|x| x.is_finite()),
                        reason: match v {
                            Ok(x) if x.is_finite() => None,
                            Ok(x) => Some(format!("the quantity is {x}")),
                            Err(r) => Some(r),
                        },
                    });
                }
                group += 1;
            }
        }
        let reason = mine.iter().find_map(|o| o.reason.clone()).or_else(|| {
            groups
                .iter()
                .filter_map(|g| g.1.last().filter(|v| v.name == *m))
                .find_map(|v| v.reason.clone())
        });
        let holds = if p.summary.is_some() {
            reason.is_none().then_some(true)
        } else if mine.iter().any(|o| o.passed == Some(false)) {
            Some(false)
        } else if mine.iter().any(|o| o.passed.is_none()) {
            None
        } else {
            Some(true)
        };
        members.push(MemberOutcome {
            name: m.clone(),
            holds,
            reason: if holds == Some(false) { None } else { reason },
        });
        checks.extend(mine);
    }
    let n = p.members.len();
    let (verdict, outcome) = match &p.summary {
        None => {
            let holds = members.iter().filter(|m| m.holds == Some(true)).count();
            let fails = members.iter().filter(|m| m.holds == Some(false)).count();
            let not_computable = n - holds - fails;
            let (k, expected) = match &p.expect {
                Some(e) => match e.test {
                    ExpectTest::AtLeast(k) => (k, e.text.clone()),
                    // the checker allows statistics only with a summary
                    ExpectTest::Statistic(..) => (n, e.text.clone()),
                },
                None => (n, "on every specimen".to_string()),
            };
            let verdict = if holds >= k {
                Verdict::Reproduced
            } else if holds + not_computable < k {
                Verdict::NotReproduced
            } else {
                Verdict::NotComputable
            };
            (
                verdict,
                PopulationOutcome {
                    var: p.var.clone(),
                    members,
                    holds,
                    fails,
                    not_computable,
                    expected: Some(expected),
                    summaries: Vec::new(),
                },
            )
        }
        Some(s) => {
            let empty = BTreeMap::new();
            let cx = Ctx {
                results,
                binding: &empty,
                sweep: "",
                specimen: None,
            };
            let summaries: Vec<SummaryOutcome> = groups
                .into_iter()
                .map(|(binding, values)| summarize(&s.text, s.dim, binding, values, p, &cx))
                .collect();
            let verdict = if p.expect.is_none() {
                Verdict::Reported
            } else if summaries.iter().any(|s| s.passed == Some(false)) {
                Verdict::NotReproduced
            } else if summaries.iter().any(|s| s.passed.is_none()) {
                Verdict::NotComputable
            } else {
                Verdict::Reproduced
            };
            let not_computable = members.iter().filter(|m| m.holds.is_none()).count();
            (
                verdict,
                PopulationOutcome {
                    var: p.var.clone(),
                    members,
                    holds: 0,
                    fails: 0,
                    not_computable,
                    expected: p.expect.as_ref().map(|e| e.text.clone()),
                    summaries,
                },
            )
        }
    };
    ClaimOutcome {
        name: c.name.clone(),
        text: c.text.clone(),
        source: c.source.clone(),
        verdict,
        checks,
        population: Some(outcome),
    }
}

/// Mean, spread and range of one binding's values, and the expectation.
fn summarize(
    quantity: &str,
    dim: units::Dimension,
    binding: String,
    values: Vec<MemberValue>,
    p: &Population,
    cx: &Ctx<'_>,
) -> SummaryOutcome {
    let xs: Vec<f64> = values.iter().filter_map(|v| v.value).collect();
    let n = xs.len();
    let mean = (n > 0).then(|| xs.iter().sum::<f64>() / n as f64);
    let sd = mean
        .filter(|_| n > 1)
        .map(|m| (xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt());
    let min = xs.iter().copied().reduce(f64::min);
    let max = xs.iter().copied().reduce(f64::max);
    let show = |x: f64| units::format_si(x, dim);
    let shown = match (mean, sd, min, max) {
        (Some(m), Some(s), Some(lo), Some(hi)) => format!(
            "{} ± {} ({} – {}), n = {n} of {}",
            show(m),
            show(s),
            show(lo),
            show(hi),
            values.len()
        ),
        (Some(m), ..) => format!("{}, n = 1 of {}", show(m), values.len()),
        _ => format!("no value, n = 0 of {}", values.len()),
    };
    let (mut against, mut passed) = (None, None);
    if let Some(ExpectTest::Statistic(stat, cmp)) = p.expect.as_ref().map(|e| &e.test) {
        let x = match stat {
            Statistic::Mean => mean,
            Statistic::Sd => sd,
        };
        if let Some(x) = x
            && let Ok((words, ok)) = compare(x, cmp, dim, cx)
        {
            against = Some(format!("{} {words}", stat.word()));
            passed = Some(ok);
        }
    }
    SummaryOutcome {
        quantity: quantity.to_string(),
        dim,
        binding,
        values,
        n,
        mean,
        sd,
        min,
        max,
        shown,
        against,
        passed,
    }
}
