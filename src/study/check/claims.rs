//! Checking `claim` items: the claimed expression, its dimensions and the
//! case patterns it applies to.

use super::*;

impl Checker {
    pub(super) fn claim(&mut self, c: &ast::ClaimItem, cols: &Collections<'_>) -> Option<Claim> {
        let mut ok = true;
        let mut text = None;
        let mut source = None;
        for f in &c.fields {
            match (f.key.node.as_str(), f.value.as_ref().map(|v| &v.node)) {
                ("text", Some(Value::Str(s))) => text = Some(s.clone()),
                ("source", Some(Value::Str(s))) => source = Some(s.clone()),
                (k @ ("text" | "source"), _) => {
                    self.err(
                        Diagnostic::new(format!("`{k}` takes a string"), f.key.span)
                            .expected("expected `\"...\"`")
                            .hint("for example `source = \"Fig. 4\"`"),
                    );
                    ok = false;
                }
                (k, _) => {
                    self.err(
                        Diagnostic::new(format!("unknown claim field `{k}`"), f.key.span)
                            .expected("expected `text`, `source`, `for`, `check`, `across`, `summarize` or `expect`")
                            .maybe_hint(did_you_mean(
                                k,
                                ["text", "source", "for", "check", "across", "summarize", "expect"],
                            )),
                    );
                    ok = false;
                }
            }
        }
        // Variables: name → (collection, names).
        let mut vars: Vec<(String, &str, Vec<String>)> = Vec::new();
        for f in c.fors.iter().chain(&c.across) {
            if vars.iter().any(|v| v.0 == f.var.node) {
                self.err(
                    Diagnostic::new(
                        format!("variable `{}` is bound twice", f.var.node),
                        f.var.span,
                    )
                    .expected("one `for` per variable")
                    .hint("use another letter"),
                );
                ok = false;
                continue;
            }
            if cols.axis_of(&f.var.node).is_some() {
                self.err(
                    Diagnostic::new(
                        format!("variable `{}` hides a case name", f.var.node),
                        f.var.span,
                    )
                    .expected("a variable name that is not a specimen, variant or load")
                    .hint("use a short capital letter, e.g. `L` or `V`"),
                );
                ok = false;
                continue;
            }
            match &f.domain {
                ast::ForDomain::All(d) => {
                    let coll = match d.node.as_str() {
                        "loads" => "load",
                        "variants" => "variant",
                        "specimens" => "specimen",
                        other => {
                            self.err(
                                Diagnostic::new(format!("cannot range over `{other}`"), d.span)
                                    .expected("expected `loads`, `variants`, `specimens` or a list `[a, b]`")
                                    .maybe_hint(did_you_mean(other, ["loads", "variants", "specimens"])),
                            );
                            ok = false;
                            continue;
                        }
                    };
                    let names = cols.list(coll).iter().map(|e| e.name.clone()).collect();
                    vars.push((f.var.node.clone(), coll, names));
                }
                ast::ForDomain::Names(list) => {
                    let mut coll: Option<&str> = None;
                    let mut names = Vec::new();
                    for n in list {
                        match cols.axis_of(&n.node) {
                            Some(a) if coll.is_none_or(|c| c == a) => {
                                coll = Some(a);
                                names.push(n.node.clone());
                            }
                            Some(a) => {
                                self.err(
                                    Diagnostic::new(
                                        format!(
                                            "`{}` is a {a}, the others are {}s",
                                            n.node,
                                            coll.unwrap_or("")
                                        ),
                                        n.span,
                                    )
                                    .expected("all names of one `for` from one collection")
                                    .hint("use two `for` lines"),
                                );
                                ok = false;
                            }
                            None => {
                                self.err(
                                    Diagnostic::new(format!("unknown name `{}`", n.node), n.span)
                                        .expected("expected a specimen, variant or load name")
                                        .maybe_hint(did_you_mean(&n.node, cols.all_names())),
                                );
                                ok = false;
                            }
                        }
                    }
                    if let Some(coll) = coll {
                        vars.push((f.var.node.clone(), coll, names));
                    }
                }
            }
        }
        let mut checks = Vec::new();
        for ch in &c.checks {
            let lhs = self.expr(&ch.lhs, &vars, cols);
            let comparison = match &ch.comparison {
                ast::ComparisonLit::In(lo, hi) => {
                    let lo = self.expr(lo, &vars, cols);
                    let hi = self.expr(hi, &vars, cols);
                    match (&lhs, lo, hi) {
                        (Some((_, d)), Some((lo, dl)), Some((hi, dh))) => {
                            if dl != *d || dh != *d {
                                self.dim_mismatch(ch.span, *d, if dl != *d { dl } else { dh });
                                None
                            } else {
                                Some(Comparison::In(lo, hi))
                            }
                        }
                        _ => None,
                    }
                }
                ast::ComparisonLit::Within(tol, target) => {
                    let target = self.expr(target, &vars, cols);
                    let unit = tol.unit.as_ref().map(|u| u.node.as_str());
                    match (&lhs, target) {
                        (Some((_, d)), Some((t, dt))) => {
                            if dt != *d {
                                self.dim_mismatch(ch.span, *d, dt);
                                None
                            } else if unit == Some("%") {
                                self.quantity(tol, Dimension::NONE, None)
                                    .map(|(f, _)| Comparison::WithinRelative(f, t))
                            } else {
                                self.quantity(tol, *d, None)
                                    .map(|(f, _)| Comparison::WithinAbsolute(f, t))
                            }
                        }
                        _ => None,
                    }
                }
                ast::ComparisonLit::Relation(rel, rhs) => {
                    let rhs = self.expr(rhs, &vars, cols);
                    let r = match rel.node.as_str() {
                        "<" => Relation::Lt,
                        "<=" => Relation::Le,
                        ">" => Relation::Gt,
                        _ => Relation::Ge,
                    };
                    match (&lhs, rhs) {
                        (Some((_, d)), Some((e, de))) => {
                            if de != *d {
                                self.dim_mismatch(ch.span, *d, de);
                                None
                            } else {
                                Some(Comparison::Relation(r, e))
                            }
                        }
                        _ => None,
                    }
                }
            };
            match (lhs, comparison) {
                (Some((lhs, dim)), Some(comparison)) => checks.push(Check {
                    text: ch.text.split_whitespace().collect::<Vec<_>>().join(" "),
                    dim,
                    lhs,
                    comparison,
                }),
                _ => ok = false,
            }
        }
        let population = self.population(c, &vars, cols, &checks, &mut ok);
        if c.checks.is_empty() && c.summaries.is_empty() {
            self.err(
                Diagnostic::new(format!("claim `{}` has no check", c.name.node), c.name.span)
                    .expected("expected at least one `check ...` line")
                    .hint("for example `check peak_pressure[rigid/walking] > peak_pressure[ssm/walking]`"),
            );
            ok = false;
        }
        ok.then(|| Claim {
            name: c.name.node.clone(),
            text,
            source,
            vars: vars
                .into_iter()
                .filter(|v| population.as_ref().is_none_or(|p| p.var != v.0))
                .map(|(v, _, n)| (v, n))
                .collect(),
            checks,
            population,
        })
    }

    pub(super) fn dim_mismatch(&mut self, span: Span, want: Dimension, got: Dimension) {
        self.err(
            Diagnostic::new(
                format!(
                    "dimension mismatch: {} compared with {}",
                    want.name(),
                    got.name()
                ),
                span,
            )
            .expected("both sides of a comparison need the same dimension")
            .hint("a ratio of two metrics is a pure number; a band for it needs no unit"),
        );
    }

    pub(super) fn expr(
        &mut self,
        e: &ast::Expr,
        vars: &[(String, &str, Vec<String>)],
        cols: &Collections<'_>,
    ) -> Option<(ClaimExpr, Dimension)> {
        match e {
            ast::Expr::Quantity(q) => {
                let unit = q.unit.as_ref().map(|u| u.node.as_str());
                let dim = unit.map_or(Some(Dimension::NONE), units::unit_dimension);
                match dim {
                    Some(d) => self
                        .quantity(q, d, None)
                        .map(|(v, d)| (ClaimExpr::Const(v), d)),
                    None => {
                        // Let `quantity` report the unknown unit.
                        self.quantity(q, Dimension::NONE, None);
                        None
                    }
                }
            }
            ast::Expr::Metric {
                name,
                pattern,
                span,
            } => {
                let spec = measure::metric(&name.node);
                if spec.is_none() {
                    self.err(
                        Diagnostic::new(format!("unknown metric `{}`", name.node), name.span)
                            .expected("expected a metric name")
                            .maybe_hint(did_you_mean(
                                &name.node,
                                measure::METRICS.iter().map(|m| m.name),
                            )),
                    );
                }
                let mut covered: BTreeSet<&str> = BTreeSet::new();
                let mut segs = Vec::new();
                for seg in pattern {
                    if let Some((_, coll, _)) = vars.iter().find(|v| v.0 == seg.node) {
                        if !covered.insert(coll) {
                            self.pattern_twice(seg, coll);
                            return None;
                        }
                        segs.push(PatternSegment::Var(seg.node.clone()));
                    } else if let Some(coll) = cols.axis_of(&seg.node) {
                        if !covered.insert(coll) {
                            self.pattern_twice(seg, coll);
                            return None;
                        }
                        segs.push(PatternSegment::Name(seg.node.clone()));
                    } else {
                        let candidates = cols.all_names().chain(vars.iter().map(|v| v.0.as_str()));
                        self.err(
                            Diagnostic::new(
                                format!("unknown name `{}` in case pattern", seg.node),
                                seg.span,
                            )
                            .expected(
                                "expected a specimen, variant or load name, or a claim variable",
                            )
                            .maybe_hint(did_you_mean(&seg.node, candidates)),
                        );
                        return None;
                    }
                }
                for coll in CASE_AXES {
                    let needed = coll != "specimen" || cols.specimens.len() > 1;
                    if needed && !covered.contains(coll) {
                        self.err(
                            Diagnostic::new(
                                format!("case pattern does not say which {coll}"),
                                *span,
                            )
                            .expected(format!("expected a {coll} name or a variable over {coll}s"))
                            .hint("a pattern names one case, e.g. `ssm/walking`"),
                        );
                        return None;
                    }
                }
                let spec = spec?;
                Some((
                    ClaimExpr::Metric {
                        metric: spec.name.to_string(),
                        pattern: segs,
                    },
                    spec.dim,
                ))
            }
            ast::Expr::Neg(inner, _) => self
                .expr(inner, vars, cols)
                .map(|(e, d)| (ClaimExpr::Neg(Box::new(e)), d)),
            ast::Expr::Binary(a, op, b, span) => {
                let a = self.expr(a, vars, cols);
                let b = self.expr(b, vars, cols);
                let ((a, da), (b, db)) = (a?, b?);
                let (op, dim) = match op {
                    ast::BinOp::Add | ast::BinOp::Sub => {
                        if da != db {
                            self.err(
                                Diagnostic::new(
                                    format!("cannot add {} and {}", da.name(), db.name()),
                                    *span,
                                )
                                .expected("terms of a sum need the same dimension")
                                .hint("check the units of both sides"),
                            );
                            return None;
                        }
                        (
                            if *op == ast::BinOp::Add {
                                Op::Add
                            } else {
                                Op::Sub
                            },
                            da,
                        )
                    }
                    ast::BinOp::Mul => (Op::Mul, da.times(db)),
                    ast::BinOp::Div => (Op::Div, da.per(db)),
                };
                Some((ClaimExpr::Binary(Box::new(a), op, Box::new(b)), dim))
            }
        }
    }

    pub(super) fn pattern_twice(&mut self, seg: &Spanned<String>, coll: &str) {
        self.err(
            Diagnostic::new(format!("case pattern names two {coll}s"), seg.span)
                .expected(format!("one {coll} per pattern"))
                .hint("a pattern names one case, e.g. `ssm/walking`"),
        );
    }
}
