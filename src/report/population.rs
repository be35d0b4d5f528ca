//! Population claims in words and tables: each specimen's outcome with its
//! numbers, and the per-trend table ("holds on k of N") and summary table
//! (mean ± sd across specimens) a population run prints.

use super::figures::{Mark, VerdictGrid};
use super::render;
use crate::claims::{ClaimOutcome, PopulationOutcome};
use crate::study::units;
use std::fmt::Write as _;

/// The lines of a population claim under its heading: the count against
/// the expectation, each check once, then one line per specimen with its
/// numbers (or why it has none), or the summary's statistics and values.
pub fn claim_lines(c: &ClaimOutcome, p: &PopulationOutcome) -> String {
    let mut out = String::new();
    let n = p.members.len();
    if p.summaries.is_empty() {
        let _ = writeln!(
            out,
            "    holds on {} of {n} specimens ({} fail, {} not computable); expected: {}",
            p.holds,
            p.fails,
            p.not_computable,
            p.expected.as_deref().unwrap_or("on every specimen")
        );
        let mut texts: Vec<&str> = Vec::new();
        for ch in &c.checks {
            if !texts.contains(&ch.check.as_str()) {
                texts.push(&ch.check);
            }
        }
        // a comparison that differs between bindings (`>= <the SSM's
        // value>`) is shown beside each value; a constant one once
        let varies: Vec<bool> = texts
            .iter()
            .map(|t| {
                let mut a = c
                    .checks
                    .iter()
                    .filter(|ch| ch.check == *t)
                    .filter_map(|ch| ch.against.as_ref());
                let first = a.next();
                a.any(|x| Some(x) != first)
            })
            .collect();
        for (i, t) in texts.iter().enumerate() {
            let _ = writeln!(out, "    ({}) {t}", i + 1);
        }
        let prefix = |m: &str| format!("{}={m}", p.var);
        for m in &p.members {
            let word = match m.holds {
                Some(true) => "holds",
                Some(false) => "FAILS",
                None => "n/c",
            };
            let mut parts = Vec::new();
            for (i, t) in texts.iter().enumerate() {
                let mine: Vec<String> = c
                    .checks
                    .iter()
                    .filter(|ch| ch.check == *t && first_word(&ch.binding) == prefix(&m.name))
                    .filter_map(|ch| {
                        let rest = rest_values(&ch.binding);
                        let mark = match ch.passed {
                            Some(true) => "",
                            Some(false) => " ✗",
                            None => return None,
                        };
                        let mut v = ch.shown.clone()?;
                        if varies[i]
                            && let Some(a) = &ch.against
                        {
                            v = format!("{v} ({a})");
                        }
                        Some(if rest.is_empty() {
                            format!("{v}{mark}")
                        } else {
                            format!("{rest} {v}{mark}")
                        })
                    })
                    .collect();
                if !mine.is_empty() {
                    parts.push(format!("({}) {}", i + 1, mine.join(", ")));
                }
            }
            if let Some(r) = &m.reason {
                parts.push(format!("not computable: {r}"));
            }
            let _ = writeln!(out, "    {:<6} {word:<5}  {}", m.name, parts.join("; "));
        }
    } else {
        for s in &p.summaries {
            let _ = writeln!(
                out,
                "    {}{}{}",
                if s.binding.is_empty() {
                    String::new()
                } else {
                    format!("[{}] ", s.binding)
                },
                s.shown,
                match (&s.against, s.passed) {
                    (Some(a), Some(ok)) => format!("; {a}: {}", if ok { "ok" } else { "FAIL" }),
                    _ => String::new(),
                }
            );
            let values: Vec<String> = s
                .values
                .iter()
                .map(|v| match (v.value, &v.reason) {
                    (Some(x), _) => format!("{} {}", v.name, units::format_si(x, s.dim)),
                    (None, Some(r)) => format!("{} n/c ({r})", v.name),
                    (None, None) => format!("{} n/c", v.name),
                })
                .collect();
            let _ = writeln!(out, "      {}", values.join(", "));
        }
    }
    out
}

fn first_word(binding: &str) -> &str {
    binding.split(", ").next().unwrap_or("")
}

/// The other variables' values of a binding (`H=m1l, L=walking` →
/// `walking`).
fn rest_values(binding: &str) -> String {
    binding
        .split(", ")
        .skip(1)
        .map(|w| w.split_once('=').map_or(w, |(_, v)| v))
        .collect::<Vec<_>>()
        .join("/")
}

/// The per-trend table of a run's population claims (one row per trend:
/// on how many specimens it holds, fails, cannot be decided, against the
/// expectation) and the summaries (one row per binding); empty without
/// population claims.
pub fn population_tables(claims: &[ClaimOutcome]) -> String {
    let mut trends = vec![
        ["trend", "holds", "fails", "n/c", "N", "expected", "verdict"]
            .map(String::from)
            .to_vec(),
    ];
    let mut sums = vec![
        [
            "quantity", "binding", "mean", "sd", "min", "max", "n", "expected",
        ]
        .map(String::from)
        .to_vec(),
    ];
    for c in claims {
        let Some(p) = &c.population else { continue };
        if p.summaries.is_empty() {
            trends.push(vec![
                c.name.clone(),
                p.holds.to_string(),
                p.fails.to_string(),
                p.not_computable.to_string(),
                p.members.len().to_string(),
                p.expected.clone().unwrap_or_default(),
                c.verdict.words().to_string(),
            ]);
        }
        for s in &p.summaries {
            let f = |x: Option<f64>| x.map_or("—".to_string(), |x| units::format_si(x, s.dim));
            sums.push(vec![
                c.name.clone(),
                s.binding.clone(),
                f(s.mean),
                f(s.sd),
                f(s.min),
                f(s.max),
                format!("{} of {}", s.n, s.values.len()),
                match (&s.against, s.passed) {
                    (Some(a), Some(ok)) => format!("{a}: {}", if ok { "ok" } else { "FAIL" }),
                    _ => p.expected.clone().unwrap_or_default(),
                },
            ]);
        }
    }
    let mut out = String::new();
    if trends.len() > 1 {
        out.push_str("population trends:\n");
        out.push_str(&render(&trends));
    }
    if sums.len() > 1 {
        out.push_str("population summaries:\n");
        out.push_str(&render(&sums));
    }
    out
}

/// The verdict grid of a run's population trends (one row per trend, one
/// mark per specimen; the specimens of the first trend as columns), or
/// none without trends.
pub fn verdict_grid(study: &str, claims: &[ClaimOutcome]) -> Option<VerdictGrid> {
    let trends: Vec<(&ClaimOutcome, &PopulationOutcome)> = claims
        .iter()
        .filter_map(|c| c.population.as_ref().map(|p| (c, p)))
        .filter(|(_, p)| p.summaries.is_empty())
        .collect();
    let cols: Vec<String> = trends
        .first()?
        .1
        .members
        .iter()
        .map(|m| m.name.clone())
        .collect();
    let mut grid = VerdictGrid {
        title: format!("{study}: on how many specimens each trend holds"),
        rows: Vec::new(),
        cols: cols.clone(),
        marks: Vec::new(),
        notes: Vec::new(),
    };
    for (c, p) in trends {
        let row = cols
            .iter()
            .map(|name| match p.members.iter().find(|m| &m.name == name) {
                Some(m) => match m.holds {
                    Some(true) => Mark::Holds,
                    Some(false) => Mark::Fails,
                    None => Mark::NotComputable,
                },
                None => Mark::NotComputable,
            })
            .collect();
        grid.rows.push(c.name.clone());
        grid.marks.push(row);
        grid.notes
            .push(format!("{} of {}", p.holds, p.members.len()));
    }
    Some(grid)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::claims::{MemberOutcome, MemberValue, SummaryOutcome, Verdict};
    use crate::report::figures::{Format, encode_verdicts};
    use crate::study::units::Dimension;

    fn member(name: &str, holds: Option<bool>) -> MemberOutcome {
        MemberOutcome {
            name: name.into(),
            holds,
            reason: holds.is_none().then(|| "the geometry stage failed".into()),
        }
    }

    fn trend() -> ClaimOutcome {
        ClaimOutcome {
            name: "model1".into(),
            text: None,
            source: None,
            verdict: Verdict::NotReproduced,
            checks: Vec::new(),
            population: Some(PopulationOutcome {
                var: "H".into(),
                members: vec![
                    member("a", Some(true)),
                    member("b", Some(false)),
                    member("c", None),
                ],
                holds: 1,
                fails: 1,
                not_computable: 1,
                expected: Some("at least 2 of 3".into()),
                summaries: Vec::new(),
            }),
        }
    }

    fn summary() -> ClaimOutcome {
        let v = |n: &str, x: Option<f64>| MemberValue {
            name: n.into(),
            value: x,
            reason: x.is_none().then(|| "failed".into()),
        };
        ClaimOutcome {
            name: "ratio".into(),
            text: None,
            source: None,
            verdict: Verdict::Reported,
            checks: Vec::new(),
            population: Some(PopulationOutcome {
                var: "H".into(),
                members: vec![member("a", Some(true)), member("c", None)],
                holds: 0,
                fails: 0,
                not_computable: 1,
                expected: None,
                summaries: vec![SummaryOutcome {
                    quantity: "x".into(),
                    dim: Dimension::NONE,
                    binding: "L=walking".into(),
                    values: vec![v("a", Some(1.25)), v("c", None)],
                    n: 1,
                    mean: Some(1.25),
                    sd: None,
                    min: Some(1.25),
                    max: Some(1.25),
                    shown: "1.25, n = 1 of 2".into(),
                    against: None,
                    passed: None,
                }],
            }),
        }
    }

    #[test]
    fn tables_count_every_specimen_and_keep_missing_ones() {
        let t = population_tables(&[trend(), summary()]);
        let want = "population trends:\n\
                    trend   holds  fails  n/c  N         expected         verdict\n\
                    -------------------------------------------------------------\n\
                    model1      1      1    1  3  at least 2 of 3  NOT reproduced\n\
                    population summaries:\n\
                    quantity    binding  mean  sd   min   max       n  expected\n\
                    -----------------------------------------------------------\n\
                    ratio     L=walking  1.25   —  1.25  1.25  1 of 2\n";
        assert_eq!(t, want);
        assert_eq!(population_tables(&[]), "");
        let text = claim_lines(&trend(), trend().population.as_ref().unwrap());
        assert!(
            text.contains(
                "holds on 1 of 3 specimens (1 fail, 1 not computable); expected: at least 2 of 3"
            ),
            "{text}"
        );
        assert!(
            text.contains("c      n/c    not computable: the geometry stage failed"),
            "{text}"
        );
    }

    #[test]
    fn the_verdict_grid_has_a_mark_per_specimen_and_trend() {
        let g = verdict_grid("pop", &[trend(), summary()]).unwrap();
        assert_eq!(g.rows, ["model1"]);
        assert_eq!(g.cols, ["a", "b", "c"]);
        assert_eq!(g.marks, [[Mark::Holds, Mark::Fails, Mark::NotComputable]]);
        assert_eq!(g.notes, ["1 of 3"]);
        assert!(verdict_grid("pop", &[summary()]).is_none());
        let png = encode_verdicts(&g, Format::Png).unwrap();
        assert_eq!(&png[1..4], b"PNG");
        assert_eq!(png, encode_verdicts(&g, Format::Png).unwrap());
        let svg = String::from_utf8(encode_verdicts(&g, Format::Svg).unwrap()).unwrap();
        assert!(svg.contains("model1") && svg.contains("1 of 3"), "{svg}");
        let mut bad = g.clone();
        bad.marks[0].pop();
        assert!(encode_verdicts(&bad, Format::Png).is_err());
    }
}
