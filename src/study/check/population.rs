//! Checking the population part of a claim: `across H in specimens`, the
//! `summarize` quantity and the `expect` line.

use super::*;

impl Checker {
    /// The claim's population, when it has an `across`; `ok` turns false on
    /// any mistake (each reported once, with its place).
    pub(super) fn population(
        &mut self,
        c: &ast::ClaimItem,
        vars: &[(String, &str, Vec<String>)],
        cols: &Collections<'_>,
        checks: &[Check],
        ok: &mut bool,
    ) -> Option<Population> {
        let mut fail = |cx: &mut Self, d: Diagnostic| {
            cx.err(d);
            *ok = false;
        };
        for extra in c.across.iter().skip(1) {
            fail(
                self,
                Diagnostic::new("a claim has one `across`", extra.var.span)
                    .expected("expected one population per claim")
                    .hint("use `for` for the other variables, or a second claim"),
            );
        }
        let Some(across) = c.across.first() else {
            for s in &c.summaries {
                fail(
                    self,
                    Diagnostic::new("`summarize` needs a population", s.span)
                        .expected("expected an `across H in specimens` line in the claim")
                        .hint("a summary is a mean and spread across specimens"),
                );
            }
            for e in &c.expects {
                fail(
                    self,
                    Diagnostic::new("`expect` needs a population", e.span)
                        .expected("expected an `across H in specimens` line in the claim")
                        .hint("a claim without `across` must hold for every binding; `expect` counts specimens"),
                );
            }
            return None;
        };
        // the variable was resolved with the `for`s; it must be specimens
        let (var, coll, members) = vars.iter().find(|v| v.0 == across.var.node)?;
        if *coll != "specimen" {
            fail(
                self,
                Diagnostic::new(
                    format!("`across` ranges over specimens, not {coll}s"),
                    across.var.span,
                )
                .expected("expected `across H in specimens` or a list of specimen names")
                .hint(format!("use `for {} in ...` for {coll}s", across.var.node)),
            );
            return None;
        }
        let n = members.len();
        for extra in c.summaries.iter().skip(1) {
            fail(
                self,
                Diagnostic::new("a claim summarizes one quantity", extra.span)
                    .expected("expected one `summarize` per claim")
                    .hint("write a second claim for the other quantity"),
            );
        }
        let summary = c.summaries.first().and_then(|s| {
            if let Some(ch) = c.checks.first() {
                fail(
                    self,
                    Diagnostic::new("a claim either checks a trend or summarizes", ch.span)
                        .expected("expected `check` lines or one `summarize`, not both")
                        .hint("put the summary in a claim of its own"),
                );
            }
            self.expr(&s.expr, vars, cols).map(|(expr, dim)| Summary {
                text: s.text.split_whitespace().collect::<Vec<_>>().join(" "),
                dim,
                expr,
            })
        });
        for extra in c.expects.iter().skip(1) {
            fail(
                self,
                Diagnostic::new("a claim has one `expect`", extra.span)
                    .expected("expected one expectation per claim")
                    .hint("write a second claim for the other expectation"),
            );
        }
        let mut expect = None;
        if let Some(e) = c.expects.first() {
            let text = e.text.split_whitespace().collect::<Vec<_>>().join(" ");
            let test = match &e.kind {
                ast::ExpectKind::AtLeast(count, of) => {
                    if !c.summaries.is_empty() {
                        fail(
                            self,
                            Diagnostic::new(
                                "`at least` counts the specimens a trend holds on",
                                e.span,
                            )
                            .expected(
                                "expected, with `summarize`, `expect mean ...` or `expect sd ...`",
                            )
                            .hint("for example `expect mean in [1.5, 2.5]`"),
                        );
                        None
                    } else {
                        self.expected_count(count, of.as_ref(), &across.var.node, n)
                    }
                }
                ast::ExpectKind::Statistic(stat, cmp) => {
                    self.expected_statistic(stat, cmp, summary.as_ref(), vars, cols)
                }
            };
            match test {
                Some(test) => expect = Some(Expectation { text, test }),
                None => *ok = false,
            }
        }
        if checks.is_empty() && summary.is_none() {
            // the claim reports its missing check elsewhere
            return None;
        }
        Some(Population {
            var: var.clone(),
            members: members.clone(),
            summary,
            expect,
        })
    }

    /// `at least K of N` or `at least P%` as a count of specimens.
    fn expected_count(
        &mut self,
        count: &QuantityLit,
        of: Option<&QuantityLit>,
        var: &str,
        n: usize,
    ) -> Option<ExpectTest> {
        let percent = count.unit.as_ref().is_some_and(|u| u.node == "%");
        let (k, _) = self.quantity(count, Dimension::NONE, None)?;
        if percent {
            if let Some(of) = of {
                self.err(
                    Diagnostic::new("a percentage is already of all specimens", of.number.span)
                        .expected("expected `at least 70%` or `at least 10 of 14`")
                        .hint("drop the `of ...`"),
                );
                return None;
            }
            if !(0.0..=1.0).contains(&k) {
                self.err(
                    Diagnostic::new(
                        format!("`{}%` is not a share of the specimens", count.number.text),
                        count.number.span,
                    )
                    .expected("expected a percentage from 0% to 100%")
                    .hint("for example `at least 70%`"),
                );
                return None;
            }
            // the smallest count that is at least that share (1e-9: 70% of
            // 10 is 7, not 8, in floating point)
            return Some(ExpectTest::AtLeast((k * n as f64 - 1e-9).ceil() as usize));
        }
        let whole = |x: f64| x >= 0.0 && x.fract() == 0.0 && x <= 1e9;
        if !whole(k) || k as usize > n {
            self.err(
                Diagnostic::new(
                    format!(
                        "`at least {}` specimens, but `{var}` ranges over {n}",
                        count.number.text
                    ),
                    count.number.span,
                )
                .expected(format!(
                    "expected a whole number of specimens from 0 to {n}"
                ))
                .hint("count the specimens the trend should hold on, or give a percentage"),
            );
            return None;
        }
        if let Some(of) = of {
            let (m, _) = self.quantity(of, Dimension::NONE, None)?;
            if m != n as f64 {
                self.err(
                    Diagnostic::new(
                        format!(
                            "`of {}`, but `{var}` ranges over {n} specimens",
                            of.number.text
                        ),
                        of.number.span,
                    )
                    .expected(format!("expected `of {n}`"))
                    .hint("the count is of the specimens the claim goes across"),
                );
                return None;
            }
        }
        Some(ExpectTest::AtLeast(k as usize))
    }

    /// `mean in [a, b]` or `sd <= x`: constants of the summary's dimension.
    fn expected_statistic(
        &mut self,
        stat: &Spanned<String>,
        cmp: &ast::ComparisonLit,
        summary: Option<&Summary>,
        vars: &[(String, &str, Vec<String>)],
        cols: &Collections<'_>,
    ) -> Option<ExpectTest> {
        let statistic = match stat.node.as_str() {
            "mean" => Statistic::Mean,
            "sd" => Statistic::Sd,
            other => {
                self.err(
                    Diagnostic::new(format!("unknown statistic `{other}`"), stat.span)
                        .expected("expected `mean`, `sd` or `at least ...`")
                        .maybe_hint(did_you_mean(other, ["mean", "sd"])),
                );
                return None;
            }
        };
        let Some(summary) = summary else {
            self.err(
                Diagnostic::new(format!("`{}` of what?", stat.node), stat.span)
                    .expected("expected a `summarize ...` line in the claim")
                    .hint("a trend's expectation counts specimens: `expect at least 10 of 14`"),
            );
            return None;
        };
        let dim = summary.dim;
        // constants only, of the summary's dimension; one error per bound
        let constant = |cx: &mut Self, e: &ast::Expr| -> Option<ClaimExpr> {
            let (x, d) = cx.expr(e, vars, cols)?;
            if has_metric(&x) {
                cx.err(
                    Diagnostic::new("an expectation compares with numbers", e.span())
                        .expected("expected a number or quantity, e.g. `1.5` or `3 MPa`")
                        .hint("the per-specimen quantity goes in `summarize`"),
                );
                return None;
            }
            if d != dim {
                cx.dim_mismatch(e.span(), dim, d);
                return None;
            }
            Some(x)
        };
        let comparison = match cmp {
            ast::ComparisonLit::In(lo, hi) => {
                // a band in the wrong unit is one mistake: the first bound says it
                let lo = constant(self, lo)?;
                Comparison::In(lo, constant(self, hi)?)
            }
            ast::ComparisonLit::Within(tol, target) => {
                let target = constant(self, target)?;
                if tol.unit.as_ref().is_some_and(|u| u.node == "%") {
                    let (f, _) = self.quantity(tol, Dimension::NONE, None)?;
                    Comparison::WithinRelative(f, target)
                } else {
                    let (f, _) = self.quantity(tol, dim, None)?;
                    Comparison::WithinAbsolute(f, target)
                }
            }
            ast::ComparisonLit::Relation(rel, rhs) => {
                let r = match rel.node.as_str() {
                    "<" => Relation::Lt,
                    "<=" => Relation::Le,
                    ">" => Relation::Gt,
                    _ => Relation::Ge,
                };
                Comparison::Relation(r, constant(self, rhs)?)
            }
        };
        Some(ExpectTest::Statistic(statistic, comparison))
    }
}

fn has_metric(e: &ClaimExpr) -> bool {
    match e {
        ClaimExpr::Const(_) => false,
        ClaimExpr::Metric { .. } => true,
        ClaimExpr::Neg(a) => has_metric(a),
        ClaimExpr::Binary(a, _, b) => has_metric(a) || has_metric(b),
    }
}
