//! Checking a syntax tree into a [`Study`]: names resolved, units converted to
//! SI, defaults filled in, and every mistake reported, not just the first.

use super::model::*;
use super::schema::{self, BlockSpec, FieldSpec, FieldType, KindSpec};
use super::units::{self, Dimension, UnitError};
use crate::language::ast::{self, Document, Item, QuantityLit, Value};
use crate::language::diagnostic::{Diagnostic, Span, Spanned, did_you_mean};
use crate::measure;
use std::collections::{BTreeMap, BTreeSet};

/// Parse and check a study source in one go.
pub fn check_source(source: &str) -> Result<Study, Vec<Diagnostic>> {
    let doc = crate::language::parse(source)?;
    check(&doc)
}

/// Check a parsed study.
pub fn check(doc: &Document) -> Result<Study, Vec<Diagnostic>> {
    let mut cx = Checker::default();
    cx.run(doc)
}

#[derive(Default)]
struct Checker {
    errors: Vec<Diagnostic>,
}

/// Names of the three collections a case is made from.
const CASE_AXES: [&str; 3] = ["specimen", "variant", "load"];

impl Checker {
    fn err(&mut self, d: Diagnostic) {
        self.errors.push(d);
    }

    /// Report `name` if a `what` (claim, calibration, ...) of that name was
    /// seen before; remember it.
    fn unique_name(&mut self, seen: &mut BTreeSet<String>, name: &Spanned<String>, what: &str) {
        self.name_fits(name, what);
        if !seen.insert(name.node.clone()) {
            self.err(
                Diagnostic::new(format!("duplicate {what} name `{}`", name.node), name.span)
                    .expected(format!("each {what} needs its own name"))
                    .hint("rename one of them"),
            );
        }
    }

    fn run(&mut self, doc: &Document) -> Result<Study, Vec<Diagnostic>> {
        let mut study_block: Option<(Entity, Span)> = None;
        let mut by_keyword: BTreeMap<&str, Vec<Entity>> = BTreeMap::new();
        let mut singletons: BTreeMap<&str, Span> = BTreeMap::new();
        let mut sweeps = Vec::new();
        let mut outputs: Vec<Spanned<String>> = Vec::new();
        let mut claims = Vec::new();
        let mut calibrations = Vec::new();
        let mut candidates = Vec::new();
        // Names of blocks that failed to check, so references to them do not
        // cascade into more errors.
        let mut declared: BTreeSet<String> = BTreeSet::new();

        for item in &doc.items {
            match item {
                Item::Block(b) => {
                    let Some(spec) = schema::block(&b.keyword.node) else {
                        self.err(
                            Diagnostic::new(
                                format!("unknown block `{}`", b.keyword.node),
                                b.keyword.span,
                            )
                            .expected(format!(
                                "expected one of: {}",
                                schema::keywords().collect::<Vec<_>>().join(", ")
                            ))
                            .maybe_hint(did_you_mean(&b.keyword.node, schema::keywords())),
                        );
                        continue;
                    };
                    if !spec.repeated {
                        if singletons.contains_key(spec.keyword) {
                            self.err(
                                Diagnostic::new(
                                    format!("a study has one `{}` block", spec.keyword),
                                    b.keyword.span,
                                )
                                .expected("this is a second one")
                                .hint(format!(
                                    "merge its fields into the first `{}` block",
                                    spec.keyword
                                )),
                            );
                            continue;
                        }
                        singletons.insert(spec.keyword, b.keyword.span);
                    }
                    let Some(entity) = self.block(b, spec) else {
                        if let Some(n) = &b.name {
                            declared.insert(n.node.clone());
                        }
                        continue;
                    };

                    if spec.keyword == "study" {
                        study_block = Some((entity, b.span));
                    } else {
                        by_keyword.entry(spec.keyword).or_default().push(entity);
                    }
                }
                Item::Sweep(s) => sweeps.push(s),
                Item::Output(o) => outputs.extend(o.names.iter().cloned()),
                Item::Claim(c) => claims.push(c),
                Item::Calibrate(c) => calibrations.push(c),
                Item::Candidate(c) => candidates.push(c),
            }
        }

        // Duplicate names within a collection.
        for (kw, ents) in &by_keyword {
            let mut seen: BTreeMap<&str, Span> = BTreeMap::new();
            for e in ents {
                if let Some(_first) = seen.get(e.name.as_str()) {
                    self.err(
                        Diagnostic::new(format!("duplicate {kw} name `{}`", e.name), e.span)
                            .expected(format!("each {kw} needs its own name"))
                            .hint("rename one of them"),
                    );
                } else {
                    seen.insert(&e.name, e.span);
                }
            }
        }
        // Case names are made of specimen, variant and load names, so those must not collide.
        let mut axis_names: BTreeMap<String, &str> = BTreeMap::new();
        for kw in CASE_AXES {
            for e in by_keyword.get(kw).into_iter().flatten() {
                if let Some(other) = axis_names.get(&e.name) {
                    if *other != kw {
                        self.err(
                            Diagnostic::new(
                                format!("`{}` names both a {other} and a {kw}", e.name),
                                e.span,
                            )
                            .expected("case names must be unambiguous")
                            .hint("rename the variant, load or specimen"),
                        );
                    }
                } else {
                    axis_names.insert(e.name.clone(), kw);
                }
            }
        }

        let take = |m: &mut BTreeMap<&str, Vec<Entity>>, k: &str| m.remove(k).unwrap_or_default();
        let specimens = take(&mut by_keyword, "specimen");
        let materials = take(&mut by_keyword, "material");
        let variants = take(&mut by_keyword, "variant");
        let mut loads = take(&mut by_keyword, "load");
        let mesh = take(&mut by_keyword, "mesh")
            .pop()
            .unwrap_or_else(|| self.defaults("mesh"));
        let solver = take(&mut by_keyword, "solver")
            .pop()
            .unwrap_or_else(|| self.defaults("solver"));
        let executor = take(&mut by_keyword, "executor")
            .pop()
            .map(|e| self.executor(&e))
            .unwrap_or_default();

        let (name, meta) = match &study_block {
            Some((e, _)) => {
                let meta = Meta {
                    title: e.text("title").map(String::from),
                    reference: e.text("reference").or(e.text("doi")).map(String::from),
                    notes: e.text("notes").map(String::from),
                };
                (e.name.clone(), meta)
            }
            None => {
                self.err(
                    Diagnostic::new("missing `study` block", Span::new(0, 0))
                        .expected("a study starts with `study name { title = \"...\" }`")
                        .hint("the study's name names its run folder"),
                );
                (String::new(), Meta::default())
            }
        };
        for (kw, list) in [
            ("specimen", &specimens),
            ("variant", &variants),
            ("load", &loads),
        ] {
            if list.is_empty() && study_block_present(&name) {
                self.err(
                    Diagnostic::new(format!("the study defines no {kw}"), Span::new(0, 0))
                        .expected(format!("at least one `{kw}` block"))
                        .hint("cases are specimens x variants x loads"),
                );
            }
        }

        // Material references of specimens.
        let material_names: Vec<&str> = materials.iter().map(|m| m.name.as_str()).collect();
        for s in &specimens {
            for key in ["cartilage", "bone"] {
                let Some(m) = s.text(key) else {
                    continue;
                };
                let span = s.spans.get(key).copied().unwrap_or(s.span);
                if !material_names.contains(&m) && !declared.contains(m) {
                    self.err(
                        Diagnostic::new(format!("unknown material `{m}`"), span)
                            .expected(format!("`{key}` must name a material defined in the study"))
                            .maybe_hint(did_you_mean(m, material_names.iter().copied())),
                    );
                }
                if key == "cartilage" && materials.iter().any(|x| x.name == m && x.kind == "rigid")
                {
                    self.err(
                        Diagnostic::new(format!("the cartilage of `{}` is rigid", s.name), span)
                            .expected(format!("`{m}` is a rigid material; the cartilage layer must deform"))
                            .hint("give the cartilage a neo_hookean or elastic material (rigid bones are the `rigid_bone` variant or field)"),
                    );
                }
            }
        }
        // Variants and loads must fit every specimen they will be combined with.
        for (kw, list) in [("variant", &variants), ("load", &loads)] {
            for e in list.iter() {
                let ok = schema::applies_to(kw, &e.kind);
                for s in &specimens {
                    if !ok.contains(&s.kind.as_str()) {
                        self.err(
                            Diagnostic::new(format!("{kw} kind `{}` does not apply to specimen `{}`", e.kind, s.name), e.span)
                                .expected(format!("`{}` applies to: {}", e.kind, ok.join(", ")))
                                .hint(format!("specimen `{}` is a `{}`; cases combine every specimen with every {kw}", s.name, s.kind)),
                        );
                    }
                }
            }
        }
        // Compression loads need exactly one of displacement, strain, pressure.
        for l in loads.iter().filter(|l| l.kind == "compression") {
            // fields written, whether or not their value was accepted (a
            // refused `pressure = 0 MPa` has its own error)
            let n = ["displacement", "strain", "pressure"]
                .iter()
                .filter(|k| l.spans.contains_key(**k))
                .count();
            if n != 1 {
                self.err(
                    Diagnostic::new(
                        format!(
                            "load `{}` needs exactly one of `displacement`, `strain`, `pressure`",
                            l.name
                        ),
                        l.span,
                    )
                    .expected(format!("{n} given"))
                    .hint("for example `strain = 10 %`"),
                );
            }
        }
        // %BW loads need every specimen to have a body weight.
        if loads
            .iter()
            .any(|l| l.params.contains_key("force_bw") || l.params.contains_key("magnitude_bw"))
        {
            for s in &specimens {
                if s.number("body_weight").is_none() && !s.spans.contains_key("body_weight") {
                    self.err(
                        Diagnostic::new(
                            format!("specimen `{}` has no body weight", s.name),
                            s.span,
                        )
                        .expected("a load is given in %BW")
                        .hint("add `body_weight = 800 N` (for example) to the specimen"),
                    );
                }
            }
        }
        for l in &mut loads {
            normalise_direction(l);
        }

        let study_entities = Collections {
            specimens: &specimens,
            materials: &materials,
            variants: &variants,
            loads: &loads,
            mesh: &mesh,
            solver: &solver,
        };
        let sweeps: Vec<Sweep> = sweeps
            .into_iter()
            .filter_map(|s| self.sweep(s, &study_entities))
            .collect();
        // Two sweeps of one parameter would make duplicate cases.
        let mut swept = BTreeSet::new();
        for s in &sweeps {
            if !swept.insert(s.target.clone()) {
                self.err(
                    Diagnostic::new(format!("`{}` is swept twice", s.target), s.span)
                        .expected("one sweep per parameter")
                        .hint("merge the values into one list"),
                );
            }
        }

        // The cases the study expands to, counted without making them.
        let max_cases = study_block
            .as_ref()
            .and_then(|(e, _)| e.number("max_cases"))
            .map_or(schema::DEFAULT_MAX_CASES as u128, |m| m as u128);
        let mut cases = (specimens.len() as u128)
            .saturating_mul(variants.len() as u128)
            .saturating_mul(loads.len() as u128);
        for sw in &sweeps {
            let before = cases;
            cases = cases.saturating_mul(sw.values.len() as u128);
            if cases > max_cases && before <= max_cases {
                let mut total = cases;
                for rest in sweeps.iter().skip_while(|x| !std::ptr::eq(*x, sw)).skip(1) {
                    total = total.saturating_mul(rest.values.len() as u128);
                }
                let limit_at = study_block
                    .as_ref()
                    .and_then(|(e, _)| e.spans.get("max_cases").copied());
                self.err(
                    Diagnostic::new(
                        format!("the study expands to {} cases", thousands(total)),
                        sw.span,
                    )
                    .expected(format!(
                        "at most {} cases{}; this sweep passes the limit",
                        thousands(max_cases),
                        if limit_at.is_some() { " (`max_cases`)" } else { "" }
                    ))
                    .hint("sweep fewer values, or set `max_cases` in the `study` block if so many cases are intended"),
                );
            }
        }
        if sweeps.is_empty() && cases > max_cases {
            let at = study_block
                .as_ref()
                .map_or(Span::new(0, 0), |(e, _)| e.span);
            self.err(
                Diagnostic::new(
                    format!("the study expands to {} cases", thousands(cases)),
                    at,
                )
                .expected(format!(
                    "at most {} cases (`max_cases`)",
                    thousands(max_cases)
                ))
                .hint("raise `max_cases` in the `study` block if so many cases are intended"),
            );
        }

        let mut calibration_names = BTreeSet::new();
        let mut checked_calibrations = Vec::new();
        for c in calibrations {
            self.unique_name(&mut calibration_names, &c.name, "calibration");
            if let Some(cal) = self.calibration(c, &study_entities, &sweeps) {
                checked_calibrations.push(cal);
            }
        }

        let mut candidate_names = BTreeSet::new();
        let mut checked_candidates = Vec::new();
        for c in candidates {
            self.unique_name(&mut candidate_names, &c.name, "candidate");
            if let Some(cand) = self.candidate(c, &study_entities, &sweeps) {
                checked_candidates.push(cand);
            }
        }

        let mut output_names = Vec::new();
        for o in &outputs {
            if measure::metric(&o.node).is_none() {
                self.err(
                    Diagnostic::new(format!("unknown output `{}`", o.node), o.span)
                        .expected("expected a metric name")
                        .maybe_hint(did_you_mean(
                            &o.node,
                            measure::METRICS.iter().map(|m| m.name),
                        )),
                );
            } else if !output_names.contains(&o.node) {
                output_names.push(o.node.clone());
            }
        }

        let mut claim_names = BTreeSet::new();
        let mut checked_claims = Vec::new();
        for c in claims {
            self.unique_name(&mut claim_names, &c.name, "claim");
            if let Some(claim) = self.claim(c, &study_entities) {
                checked_claims.push(claim);
            }
        }

        if self.errors.is_empty() {
            // every entity must read into its typed value (a failure is a
            // defect of arthro: the typed model and the schema disagree)
            let mut typed = Vec::new();
            for m in &materials {
                typed.push((m.span, super::typed::MaterialLaw::build(m).err()));
            }
            for s in &specimens {
                typed.push((s.span, super::typed::Specimen::build(s, &materials).err()));
                for l in &loads {
                    typed.push((l.span, super::typed::Load::build(l, s).err()));
                }
            }
            for v in &variants {
                typed.push((v.span, super::typed::Variant::build(v).err()));
            }
            typed.push((mesh.span, super::typed::Mesh::build(&mesh).err()));
            typed.push((solver.span, super::typed::Solver::build(&solver).err()));
            for (span, e) in typed {
                if let Some(e) = e {
                    self.err(
                        Diagnostic::new(format!("internal error: {e}"), span)
                            .hint("the study checks but arthro cannot read it; please report this"),
                    );
                }
            }
        }
        if !self.errors.is_empty() {
            let mut errors = std::mem::take(&mut self.errors);
            errors.sort_by_key(|d| d.span.start);
            return Err(errors);
        }
        Ok(Study {
            name,
            meta,
            specimens,
            materials,
            variants,
            loads,
            mesh,
            solver,
            sweeps,
            outputs: output_names,
            claims: checked_claims,
            calibrations: checked_calibrations,
            candidates: checked_candidates,
            executor,
        })
    }

    /// The `executor` block's settings; `time` and `mem` name only stages
    /// that run as jobs.
    fn executor(&mut self, e: &Entity) -> ExecutorSettings {
        const STAGES: [&str; 3] = ["geometry", "mesh", "solve"];
        for field in ["time", "mem"] {
            let Some(spec) = e.text(field) else { continue };
            for part in spec.split(',') {
                let Some((stage, _)) = part.split_once('=') else {
                    continue;
                };
                let stage = stage.trim();
                if !STAGES.contains(&stage) {
                    let span = e.spans.get(field).copied().unwrap_or(e.span);
                    self.err(
                        Diagnostic::new(
                            format!("`{stage}` in `{field}` is not a stage that runs as a job"),
                            span,
                        )
                        .expected("`VALUE` for every stage, or `STAGE=VALUE` pairs of geometry, mesh, solve")
                        .maybe_hint(did_you_mean(stage, STAGES)),
                    );
                }
            }
        }
        ExecutorSettings {
            partition: e.text("partition").map(String::from),
            account: e.text("account").map(String::from),
            time: e.text("time").map(String::from),
            mem: e.text("mem").map(String::from),
            sbatch: e
                .text("sbatch")
                .map(|s| s.split_whitespace().map(String::from).collect())
                .unwrap_or_default(),
        }
    }

    /// An unwritten singleton block with all defaults.
    fn defaults(&mut self, keyword: &str) -> Entity {
        let spec = schema::block(keyword).expect("singleton blocks are in the schema");
        let mut params = BTreeMap::new();
        fill_defaults(&mut params, spec.kinds[0].fields);
        Entity {
            name: keyword.to_string(),
            kind: keyword.to_string(),
            params,
            span: Span::default(),
            spans: BTreeMap::new(),
        }
    }

    fn block(&mut self, b: &ast::Block, spec: &BlockSpec) -> Option<Entity> {
        let kw = spec.keyword;
        let name = match (&b.name, spec.named) {
            (Some(n), true) => n.node.clone(),
            (None, true) => {
                self.err(
                    Diagnostic::new(format!("`{kw}` needs a name"), b.keyword.span)
                        .expected(format!("expected `{kw} NAME ...`"))
                        .hint("names are used in case names and claims"),
                );
                return None;
            }
            (Some(n), false) => {
                self.err(
                    Diagnostic::new(format!("`{kw}` takes no name"), n.span)
                        .expected(format!("expected `{kw} {{ ... }}`"))
                        .hint(format!("there is one `{kw}` block per study")),
                );
                return None;
            }
            (None, false) => kw.to_string(),
        };
        let single_kind = spec.kinds.len() == 1 && spec.kinds[0].name == kw;
        let kind: &KindSpec = match (&b.kind, single_kind) {
            (None, true) => &spec.kinds[0],
            (Some(k), true) => {
                self.err(
                    Diagnostic::new(format!("`{kw}` has no kinds"), k.span)
                        .expected(format!(
                            "expected `{kw} {}{{ ... }}`",
                            if spec.named { "NAME " } else { "" }
                        ))
                        .hint("remove `= ...`"),
                );
                return None;
            }
            (None, false) => {
                let names: Vec<&str> = spec.kinds.iter().map(|k| k.name).collect();
                let at = b.name.as_ref().map_or(b.keyword.span, |n| n.span);
                self.err(
                    Diagnostic::new(format!("{kw} `{name}` needs a kind"), at)
                        .expected(format!("expected `= {}`", names.join(" | ")))
                        .hint(format!("for example `{kw} {name} = {}`", names[0])),
                );
                return None;
            }
            (Some(k), false) => match spec.kinds.iter().find(|s| s.name == k.node) {
                Some(s) => s,
                None => {
                    let names: Vec<&str> = spec.kinds.iter().map(|k| k.name).collect();
                    self.err(
                        Diagnostic::new(format!("unknown {kw} kind `{}`", k.node), k.span)
                            .expected(format!("expected one of: {}", names.join(", ")))
                            .maybe_hint(did_you_mean(&k.node, names.iter().copied())),
                    );
                    return None;
                }
            },
        };

        if let Some(n) = &b.name {
            self.name_fits(n, kw);
        }
        let mut params = BTreeMap::new();
        let mut seen: BTreeMap<&str, Span> = BTreeMap::new();
        let mut spans: BTreeMap<String, Span> = BTreeMap::new();
        let mut ok = true;
        for (i, f) in b.fields.iter().enumerate() {
            let Some(fs) = kind.fields.iter().find(|s| s.name == f.key.node) else {
                let names: Vec<&str> = kind.fields.iter().map(|s| s.name).collect();
                // `0.5 MPa MPa`: a second unit reads as a bare field
                if let Some(unit) = self.unit_after_value(b, i) {
                    self.err(
                        Diagnostic::new(
                            format!("a second unit `{}` after `{unit}`", f.key.node),
                            f.key.span,
                        )
                        .expected("one unit per value")
                        .hint(format!("remove one of the units of `{unit}`")),
                    );
                    ok = false;
                    continue;
                }
                self.err(
                    Diagnostic::new(
                        format!(
                            "unknown field `{}` in {kw} kind `{}`",
                            f.key.node, kind.name
                        ),
                        f.key.span,
                    )
                    .expected(if names.is_empty() {
                        format!("`{}` takes no fields", kind.name)
                    } else {
                        format!("expected one of: {}", names.join(", "))
                    })
                    .maybe_hint(did_you_mean(&f.key.node, names.iter().copied())),
                );
                ok = false;
                continue;
            };
            if seen.insert(fs.name, f.key.span).is_some() {
                self.err(
                    Diagnostic::new(format!("field `{}` is given twice", fs.name), f.key.span)
                        .expected("each field once")
                        .hint("remove one of them"),
                );
                ok = false;
                continue;
            }
            spans.insert(
                fs.name.to_string(),
                f.value.as_ref().map_or(f.key.span, |v| v.span),
            );
            match self.field_value(f, fs) {
                Some((key, p)) => {
                    params.insert(key, p);
                }
                None => ok = false,
            }
        }
        let block_at = b.name.as_ref().map_or(b.keyword.span, |n| n.span);
        for fs in kind.fields.iter().filter(|f| f.required) {
            if !seen.contains_key(fs.name) {
                self.err(
                    Diagnostic::new(
                        format!("missing field `{}` in {kw} `{name}`", fs.name),
                        block_at,
                    )
                    .expected(format!(
                        "`{}` is required: {}",
                        fs.name,
                        describe_type(fs.ty)
                    ))
                    .hint(format!("add `{} = ...` to the block", fs.name)),
                );
                ok = false;
            }
        }
        fill_defaults(&mut params, kind.fields);
        if ok {
            self.block_rules(kw, &name, kind.name, &params, &spans, block_at);
        }
        Some(Entity {
            name,
            kind: kind.name.to_string(),
            params,
            span: block_at,
            spans,
        })
    }

    /// Rules that tie several fields of a block together.
    fn block_rules(
        &mut self,
        kw: &str,
        name: &str,
        kind: &str,
        p: &BTreeMap<String, Param>,
        fields: &BTreeMap<String, Span>,
        at: Span,
    ) {
        if kw == "material" && kind == "neo_hookean" {
            let given: Vec<&str> = ["K", "nu", "incompressible"]
                .into_iter()
                .filter(|k| p.contains_key(*k) && !matches!(p.get(*k), Some(Param::Flag(false))))
                .collect();
            if given.len() != 1 {
                self.err(
                    Diagnostic::new(format!("material `{name}` needs exactly one of `K`, `nu`, `incompressible`"), at)
                        .expected(if given.is_empty() {
                            "none is given".to_string()
                        } else {
                            format!("given: {}", given.join(", "))
                        })
                        .hint("neo-Hookean needs a bulk response: a bulk modulus K, a Poisson ratio nu, or `incompressible`"),
                );
            }
        }
        if kw == "specimen"
            && kind == "synthetic_hip"
            && let Some(extent) = p.get("femoral_shell_extent").and_then(Param::number)
        {
            let message = format!(
                "`femoral_shell_extent` of `{name}` is {:.1} deg",
                extent.to_degrees()
            );
            let span = fields.get("femoral_shell_extent").copied().unwrap_or(at);
            self.shell_extent_allowed(extent, femoral_coverage(p), message, span);
        }
        if kw == "material"
            && let Some(nu) = p.get("nu").and_then(Param::number)
            && !(-1.0 < nu && nu < 0.5)
        {
            self.err(
                Diagnostic::new(format!("Poisson ratio of `{name}` is {nu}"), at)
                    .expected("expected -1 < nu < 0.5")
                    .hint("for an incompressible neo-Hookean material write `incompressible`"),
            );
        }
        if kw == "load" && kind != "compression" {
            let has_force = p.contains_key("force") || p.contains_key("force_bw");
            let has_mag = p.contains_key("magnitude") || p.contains_key("magnitude_bw");
            let has_dir = p.contains_key("direction");
            if has_force == (has_mag || has_dir) || (has_mag != has_dir) {
                self.err(
                    Diagnostic::new(format!("load `{name}` needs a force"), at)
                        .expected(
                            "expected `force = (x, y, z) N` or both `magnitude` and `direction`",
                        )
                        .hint(
                            "for example `magnitude = 238 %BW, direction = (0.27, -0.09, -0.96)`",
                        ),
                );
            }
            if let Some(Param::Vector(d, _)) = p.get("direction")
                && d.iter().map(|x| x * x).sum::<f64>() == 0.0
            {
                self.err(
                    Diagnostic::new(format!("load `{name}` has a zero direction"), at)
                        .expected("expected a non-zero direction vector")
                        .hint("the direction is normalised, so any length will do"),
                );
            }
            if let Some(Param::Vector(f, _)) = p.get("force").or(p.get("force_bw"))
                && f.iter().map(|x| x * x).sum::<f64>() == 0.0
            {
                self.err(
                    Diagnostic::new(
                        format!("load `{name}` has a zero force"),
                        fields.get("force").copied().unwrap_or(at),
                    )
                    .expected("expected a force of non-zero magnitude")
                    .hint("a joint under no load has no contact to compute"),
                );
            }
        }
        if kw == "load"
            && kind == "compression"
            && let Some(e) = p.get("strain").and_then(Param::number)
            && !(e > 0.0 && e < 1.0)
        {
            self.err(
                Diagnostic::new(
                    format!("`strain` is {} %", units::format_number(e * 100.0)),
                    fields.get("strain").copied().unwrap_or(at),
                )
                .expected("expected a compressive strain above 0 % and below 100 %")
                .hint("the nominal strain shortens the block by that fraction of its height: 100 % would flatten it"),
            );
        }
    }

    /// Refuse a name too long to make file names of.
    fn name_fits(&mut self, name: &Spanned<String>, what: &str) {
        let n = name.node.chars().count();
        if n > schema::MAX_NAME_CHARS {
            let short: String = name.node.chars().take(12).collect();
            self.err(
                Diagnostic::new(
                    format!("the {what} name `{short}...` is {n} characters long"),
                    name.span,
                )
                .expected(format!("at most {} characters", schema::MAX_NAME_CHARS))
                .hint("names make the file names of runs, figures and ParaView files: shorten it"),
            );
        }
    }

    /// The value before field `i` of a block, when field `i` is a bare
    /// word that is a unit written on the same line right after it (a
    /// doubled unit, `0.5 MPa MPa`): that value's text.
    fn unit_after_value(&self, b: &ast::Block, i: usize) -> Option<String> {
        let f = &b.fields[i];
        if f.value.is_some() || !units::unit_names().any(|u| u == f.key.node) {
            return None;
        }
        let prev = b.fields.get(i.checked_sub(1)?)?;
        let v = prev.value.as_ref()?;
        let (Value::Quantity(QuantityLit { unit: Some(_), .. }) | Value::Vector(_, Some(_))) =
            &v.node
        else {
            return None;
        };
        (v.span.end <= f.key.span.start).then(|| spaced_value(&v.node))
    }

    /// Does the hollow femoral shell reach past the cartilage cap
    /// (`coverage`) and stop before the head's far pole? Reports `message`
    /// at `span` when not.
    fn shell_extent_allowed(
        &mut self,
        extent: f64,
        coverage: f64,
        message: String,
        span: Span,
    ) -> bool {
        if extent > coverage && extent < std::f64::consts::PI {
            return true;
        }
        self.err(
            Diagnostic::new(message, span)
                .expected(format!(
                    "expected an angle between the femoral cartilage coverage ({:.1} deg) and 180 deg",
                    coverage.to_degrees()
                ))
                .hint("the hollow femoral shell runs from the cartilage down the head to the neck, e.g. `femoral_shell_extent = 140 deg`"),
        );
        false
    }

    /// Is `value` allowed for the field: inside its bounds if it has any,
    /// else, for a dimensioned number (a length, force, modulus), greater
    /// than zero? Reports the error at `span` when not; `given` says where a
    /// value that is not the field's own comes from (`("sweep value",
    /// "specimen.hip.x")`).
    fn value_allowed(
        &mut self,
        fs: &FieldSpec,
        value: f64,
        span: Span,
        given: Option<(&str, &str)>,
    ) -> bool {
        let Some(b) = fs.bounds else {
            let FieldType::Number(dim) = fs.ty else {
                return true;
            };
            if dim == Dimension::NONE || value > 0.0 {
                return true;
            }
            let message = match given {
                Some((source, path)) => format!(
                    "{source} {} of `{path}` must be positive",
                    units::format_si(value, dim)
                ),
                None => format!("`{}` must be positive", fs.name),
            };
            self.err(
                Diagnostic::new(message, span)
                    .expected(format!("expected {} greater than zero", dim.name()))
                    .hint("lengths, forces and moduli are magnitudes"),
            );
            return false;
        };
        if (b.min..=b.max).contains(&value) {
            return true;
        }
        let what = match fs.ty {
            FieldType::Number(d) if d != Dimension::NONE => "a value",
            FieldType::Integer => "a whole number",
            _ => "a number",
        };
        let show = |x: f64| match fs.ty {
            FieldType::Number(d) if d != Dimension::NONE => units::format_si(x, d),
            _ => units::format_number(x),
        };
        let message = match given {
            Some((source, path)) => {
                format!("{source} {} of `{path}` is out of range", show(value))
            }
            None => format!("`{}` is {}", fs.name, show(value)),
        };
        self.err(
            Diagnostic::new(message, span)
                .expected(format!(
                    "expected {what} between {} and {}",
                    show(b.min),
                    show(b.max)
                ))
                .hint(b.hint),
        );
        false
    }

    fn field_value(&mut self, f: &ast::Field, fs: &FieldSpec) -> Option<(String, Param)> {
        let key = fs.name.to_string();
        let Some(v) = &f.value else {
            if fs.ty == FieldType::Flag {
                return Some((key, Param::Flag(true)));
            }
            self.err(
                Diagnostic::new(format!("field `{}` needs a value", fs.name), f.key.span)
                    .expected(format!(
                        "expected `{} = ...`: {}",
                        fs.name,
                        describe_type(fs.ty)
                    ))
                    .hint("only flags such as `incompressible` stand alone"),
            );
            return None;
        };
        let mismatch = |this: &mut Self| {
            this.err(
                Diagnostic::new(format!("wrong value for `{}`", fs.name), v.span)
                    .expected(format!("expected {}", describe_type(fs.ty)))
                    .hint(example(fs.ty)),
            );
            None
        };
        match (fs.ty, &v.node) {
            (FieldType::Number(dim), Value::Quantity(q)) => {
                let bw =
                    dim == Dimension::FORCE && q.unit.as_ref().is_some_and(|u| u.node == "%BW");
                let (value, _) = self.quantity(q, dim, Some(1.0))?;
                if bw && value > 0.0 {
                    return Some((format!("{key}_bw"), Param::Number(value, Dimension::NONE)));
                }

                if !self.value_allowed(fs, value, v.span, None) {
                    return None;
                }
                Some((key, Param::Number(value, dim)))
            }
            (FieldType::Integer, Value::Quantity(q)) => {
                let (value, _) = self.quantity(q, Dimension::NONE, None)?;
                if value.fract() != 0.0
                    || !(0.0..=1e9).contains(&value)
                    || (value < 1.0 && fs.name != "seed")
                {
                    self.err(
                        Diagnostic::new(format!("`{}` must be a whole number", fs.name), v.span)
                            .expected(if fs.name == "seed" {
                                "expected 0, 1, 2, ..."
                            } else {
                                "expected 1, 2, 3, ..."
                            })
                            .hint("counts and seeds have no fractional part"),
                    );
                    return None;
                }
                if !self.value_allowed(fs, value, v.span, None) {
                    return None;
                }
                Some((key, Param::Number(value, Dimension::NONE)))
            }
            (FieldType::Vector(dim), Value::Vector(nums, unit)) => {
                if nums.len() != 3 {
                    self.err(
                        Diagnostic::new(format!("`{}` needs 3 components", fs.name), v.span)
                            .expected(format!("expected (x, y, z); found {} components", nums.len()))
                            .hint("vectors are written `(x, y, z)` with one unit after the parenthesis"),
                    );
                    return None;
                }
                let bw = unit.as_ref().is_some_and(|u| u.node == "%BW");
                let mut out = [0.0; 3];
                for (i, n) in nums.iter().enumerate() {
                    let q = QuantityLit {
                        number: n.clone(),
                        unit: unit.clone(),
                    };
                    out[i] = self.quantity(&q, dim, Some(1.0))?.0;
                }
                if bw {
                    return Some((format!("{key}_bw"), Param::Vector(out, Dimension::NONE)));
                }
                Some((key, Param::Vector(out, dim)))
            }
            (FieldType::Text, Value::Str(s)) => Some((key, Param::Text(s.clone()))),
            (FieldType::MaterialRef, Value::Ident(s)) => Some((key, Param::Name(s.clone()))),
            (FieldType::Choice(options), Value::Ident(s)) => {
                if options.contains(&s.as_str()) {
                    Some((key, Param::Name(s.clone())))
                } else {
                    self.err(
                        Diagnostic::new(format!("unknown {} `{s}`", fs.name), v.span)
                            .expected(format!("expected one of: {}", options.join(", ")))
                            .maybe_hint(did_you_mean(s, options.iter().copied())),
                    );
                    None
                }
            }
            (FieldType::Flag, Value::Bool(b)) => Some((key, Param::Flag(*b))),
            _ => mismatch(self),
        }
    }

    /// Convert a written quantity, checking its dimension.
    fn quantity(
        &mut self,
        q: &QuantityLit,
        want: Dimension,
        body_weight: Option<f64>,
    ) -> Option<(f64, Dimension)> {
        let unit = q.unit.as_ref().map(|u| u.node.as_str());
        let span = q.unit.as_ref().map_or(q.number.span, |u| u.span);
        match units::to_si(&q.number.text, unit, body_weight) {
            Ok((v, dim)) => {
                if dim != want {
                    let d = if unit.is_none() {
                        Diagnostic::new(
                            format!("missing unit: expected {}", want.name()),
                            q.number.span,
                        )
                        .expected(format!("expected a unit: {}", want.example_units()))
                        .hint(format!(
                            "write for example `{} {}`",
                            q.number.text,
                            want.display_unit().0
                        ))
                    } else {
                        Diagnostic::new(
                            format!(
                                "wrong unit: `{}` is {}, expected {}",
                                unit.unwrap_or(""),
                                dim.name(),
                                want.name()
                            ),
                            span,
                        )
                        .expected(format!("expected one of: {}", want.example_units()))
                        .hint(if want == Dimension::NONE {
                            "this is a pure number: write it without a unit".to_string()
                        } else {
                            format!("{} is measured in {}", want.name(), want.example_units())
                        })
                    };
                    self.err(d);
                    return None;
                }
                Some((v, dim))
            }
            Err(UnitError::UnknownUnit(u)) => {
                self.err(
                    Diagnostic::new(format!("unknown unit `{u}`"), span)
                        .expected(format!(
                            "expected {}: {}",
                            want.name(),
                            want.example_units()
                        ))
                        .maybe_hint(did_you_mean(&u, units::unit_names())),
                );
                None
            }
            Err(UnitError::NoBodyWeight) => {
                self.err(
                    Diagnostic::new("`%BW` is not available here", span)
                        .expected("expected a force in N or kN")
                        .hint("%BW works in a load's `force` or `magnitude`, taken of each specimen's `body_weight`"),
                );
                None
            }
            Err(e) => {
                self.err(
                    Diagnostic::new(e.to_string(), q.number.span)
                        .expected("expected a finite number")
                        .hint("numbers are written like 13.6, -2, 1e-3"),
                );
                None
            }
        }
    }

    fn sweep(&mut self, s: &ast::SweepItem, c: &Collections<'_>) -> Option<Sweep> {
        let (target, dim, integer, fs) = self.param_target(&s.path, s.path_span, c, "sweep")?;
        let values = self.sweep_values(&s.values, dim, integer)?;
        let path = target.to_string();
        let mut inside = true;
        for (x, _) in &values {
            inside &= self.value_allowed(&fs, *x, s.values.span, Some(("sweep value", &path)));
        }
        // the hollow femoral shell's extent against the cartilage coverage,
        // whichever of the two is swept
        if inside && target.collection == "specimen" {
            for e in entities_at(c, &target) {
                let p = &e.params;
                for (x, _) in &values {
                    let (extent, coverage) = match target.field.as_str() {
                        "femoral_shell_extent" => (*x, femoral_coverage(p)),
                        "femoral_coverage" => {
                            match p.get("femoral_shell_extent").and_then(Param::number) {
                                Some(extent) => (extent, *x),
                                None => continue,
                            }
                        }
                        _ => continue,
                    };
                    let value = units::format_si(*x, dim);
                    let message = if target.field == "femoral_shell_extent" {
                        format!("sweep value {value} of `{path}` is out of range")
                    } else {
                        format!(
                            "sweep value {value} of `{path}` leaves `femoral_shell_extent` of `{}` ({:.1} deg) inside the cartilage",
                            e.name,
                            extent.to_degrees()
                        )
                    };
                    inside &= self.shell_extent_allowed(extent, coverage, message, s.values.span);
                }
            }
        }
        if !inside {
            return None;
        }
        Some(Sweep {
            target,
            values,
            dim,
            span: s.span,
        })
    }

    /// A `calibrate` item: every fitted path resolved to a numeric, unswept
    /// field with bounds in its unit, and the fields `measured` (required),
    /// `objective`, `cases`, `max_evaluations` and `tolerance`.
    fn calibration(
        &mut self,
        c: &ast::CalibrateItem,
        cols: &Collections<'_>,
        sweeps: &[Sweep],
    ) -> Option<Calibration> {
        const FIELDS: [&str; 5] = [
            "measured",
            "objective",
            "cases",
            "max_evaluations",
            "tolerance",
        ];
        let mut ok = true;
        let mut measured = None;
        let mut objective = Objective::Rms;
        let mut cases = None;
        let mut max_evaluations = 40usize;
        let mut tolerance = 1e-3;
        let mut seen: BTreeSet<&str> = BTreeSet::new();
        for f in &c.fields {
            if !seen.insert(f.key.node.as_str()) {
                self.err(
                    Diagnostic::new(format!("field `{}` given twice", f.key.node), f.key.span)
                        .expected("each field once")
                        .hint("remove one of them"),
                );
                ok = false;
                continue;
            }
            let v = f.value.as_ref().map(|v| &v.node);
            match (f.key.node.as_str(), v) {
                ("measured", Some(Value::Str(s))) => measured = Some(s.clone()),
                ("cases", Some(Value::Str(s))) => {
                    if let Err(e) = globset::Glob::new(s) {
                        self.err(
                            Diagnostic::new(format!("bad case pattern `{s}`"), f.key.span)
                                .expected(format!("a glob over case names ({})", e.kind()))
                                .hint("for example `cases = \"intact/*\"`"),
                        );
                        ok = false;
                    }
                    cases = Some(s.clone());
                }
                ("objective", Some(Value::Ident(o))) if o == "rms" => objective = Objective::Rms,
                ("objective", Some(Value::Ident(o))) if o == "one_minus_ccc" => {
                    objective = Objective::OneMinusCcc
                }
                ("objective", _) => {
                    let hint = match v {
                        Some(Value::Ident(o)) => did_you_mean(o, ["rms", "one_minus_ccc"]),
                        _ => None,
                    };
                    self.err(
                        Diagnostic::new("unknown objective", f.key.span)
                            .expected("expected `rms` or `one_minus_ccc`")
                            .hint(hint.unwrap_or_else(|| {
                                "`rms`: relative errors of the measured scalars and maps; \
                                 `one_minus_ccc`: 1 − CCC of the pressure maps"
                                    .into()
                            })),
                    );
                    ok = false;
                }
                (k @ ("max_evaluations" | "tolerance"), Some(Value::Quantity(q))) => {
                    let Some((x, _)) = self.quantity(q, Dimension::NONE, None) else {
                        ok = false;
                        continue;
                    };
                    if k == "max_evaluations" {
                        if !((8.0..=10_000.0).contains(&x) && x.fract() == 0.0) {
                            self.err(
                                Diagnostic::new("bad `max_evaluations`", q.number.span)
                                    .expected("expected a whole number from 8 to 10000 (a scan of one parameter takes 8)")
                                    .hint("each evaluation solves the calibrated cases once"),
                            );
                            ok = false;
                        }
                        max_evaluations = x as usize;
                    } else {
                        if !(x > 0.0 && x < 0.5) {
                            self.err(
                                Diagnostic::new("bad `tolerance`", q.number.span)
                                    .expected("expected a fraction of the bounds in (0, 0.5)")
                                    .hint("for example `tolerance = 0.001`"),
                            );
                            ok = false;
                        }
                        tolerance = x;
                    }
                }
                (k @ ("measured" | "cases"), _) => {
                    self.err(
                        Diagnostic::new(format!("`{k}` takes a string"), f.key.span)
                            .expected("expected `\"...\"`")
                            .hint(if k == "measured" {
                                "for example `measured = \"knee_measured.json\"`"
                            } else {
                                "for example `cases = \"*/flex0\"`"
                            }),
                    );
                    ok = false;
                }
                (k @ ("max_evaluations" | "tolerance"), _) => {
                    self.err(
                        Diagnostic::new(format!("`{k}` takes a number"), f.key.span)
                            .expected("expected a number without a unit")
                            .hint(format!("for example `{k} = 30`")),
                    );
                    ok = false;
                }
                (k, _) => {
                    self.err(
                        Diagnostic::new(format!("unknown calibrate field `{k}`"), f.key.span)
                            .expected(
                                "expected `fit`, `measured`, `objective`, `cases`, \
                                 `max_evaluations` or `tolerance`",
                            )
                            .maybe_hint(did_you_mean(k, FIELDS.iter().copied().chain(["fit"]))),
                    );
                    ok = false;
                }
            }
        }
        if measured.is_none() {
            self.err(
                Diagnostic::new(
                    format!("calibration `{}` has no measurements", c.name.node),
                    c.name.span,
                )
                .expected("a `measured` field")
                .hint("add `measured = \"FILE.json\"` (a measurement file, JSON or CSV)"),
            );
            ok = false;
        }
        if c.fits.is_empty() {
            self.err(
                Diagnostic::new(
                    format!("calibration `{}` fits nothing", c.name.node),
                    c.name.span,
                )
                .expected("at least one `fit PATH in [LOW, HIGH]`")
                .hint("for example `fit specimen.knee.bone_k in [50 MPa, 300 MPa]`"),
            );
            ok = false;
        }
        let (fits, fits_ok) = self.fits(&c.fits, cols, sweeps, "calibrate");
        ok &= fits_ok;
        ok.then(|| Calibration {
            name: c.name.node.clone(),
            fits,
            objective,
            measured: measured.unwrap_or_default(),
            cases,
            max_evaluations,
            tolerance,
            span: c.span,
        })
    }

    /// The `fit PATH in [LOW, HIGH]` entries of a calibration or candidate
    /// (`verb` words the errors): each a continuous, unswept, effective
    /// numeric field, once, with bounds in its unit, positive for
    /// magnitudes, inside (−1, 0.5) for a Poisson ratio. Also returns
    /// whether all were good.
    fn fits(
        &mut self,
        items: &[ast::FitLit],
        cols: &Collections<'_>,
        sweeps: &[Sweep],
        verb: &str,
    ) -> (Vec<Fit>, bool) {
        let mut ok = true;
        let mut fits: Vec<Fit> = Vec::new();
        for f in items {
            let Some((target, dim, integer, fs)) =
                self.param_target(&f.path, f.path_span, cols, verb)
            else {
                ok = false;
                continue;
            };
            if integer {
                self.err(
                    Diagnostic::new(format!("cannot {verb} `{target}`"), f.path_span)
                        .expected("a continuous parameter")
                        .hint("whole-number settings can be swept, not fitted"),
                );
                ok = false;
                continue;
            }
            let overlaps = |a: &ParamPath, b: &ParamPath| {
                a.collection == b.collection
                    && a.field == b.field
                    && (a.entity == b.entity
                        || a.entity == ParamPath::EVERY
                        || b.entity == ParamPath::EVERY)
            };
            if sweeps.iter().any(|s| overlaps(&s.target, &target)) {
                self.err(
                    Diagnostic::new(format!("`{target}` is both swept and fitted"), f.path_span)
                        .expected("a fitted parameter takes one value per evaluation")
                        .hint("remove the sweep or the fit"),
                );
                ok = false;
                continue;
            }
            if fits.iter().any(|g| overlaps(&g.target, &target)) {
                self.err(
                    Diagnostic::new(format!("`{target}` is fitted twice"), f.path_span)
                        .expected("one `fit` per parameter")
                        .hint("remove one of them"),
                );
                ok = false;
                continue;
            }
            // fields the same item fits on an entity count as given
            let fitted = |e: &Entity| -> Vec<String> {
                items
                    .iter()
                    .filter(|g| {
                        g.path.len() == 3
                            && g.path[0].node == target.collection
                            && (g.path[1].node == e.name || g.path[1].node == ParamPath::EVERY)
                    })
                    .map(|g| g.path[2].node.clone())
                    .collect()
            };
            if let Some(why) = entities_at(cols, &target)
                .into_iter()
                .find_map(|e| inert_reason(e, &target.field, &fitted(e)))
            {
                self.err(
                    Diagnostic::new(format!("`{target}` has no effect"), f.path_span)
                        .expected(format!("a field the model uses ({why})"))
                        .hint("fit the field that is in effect instead"),
                );
                ok = false;
                continue;
            }
            let (Some((low, _)), Some((high, _))) = (
                self.quantity(&f.low, dim, None),
                self.quantity(&f.high, dim, None),
            ) else {
                ok = false;
                continue;
            };
            if !(low < high && low.is_finite() && high.is_finite()) {
                self.err(
                    Diagnostic::new("bad bounds", f.span)
                        .expected("expected `[LOW, HIGH]` with LOW < HIGH")
                        .hint("swap the bounds"),
                );
                ok = false;
                continue;
            }
            let path = target.to_string();
            let given = Some(("fit bound", path.as_str()));
            if !(self.value_allowed(&fs, low, f.span, given)
                && self.value_allowed(&fs, high, f.span, given))
            {
                ok = false;
                continue;
            }
            if target.field == "nu" && !(-1.0 < low && high < 0.5) {
                self.err(
                    Diagnostic::new("Poisson ratio bounds out of range", f.span)
                        .expected("expected -1 < LOW < HIGH < 0.5")
                        .hint("for an incompressible neo-Hookean material write `incompressible`"),
                );
                ok = false;
                continue;
            }
            fits.push(Fit {
                target,
                low,
                high,
                dim,
            });
        }
        (fits, ok)
    }

    /// A `candidate` item: one or two fits (the diagnosis searches one or
    /// two parameters) of fields the diagnosis's forward model reads (not
    /// `mesh` or `solver`), each with one value in the study inside its
    /// bounds, a name that is not a library effect's, and an optional
    /// `doc`.
    fn candidate(
        &mut self,
        c: &ast::CalibrateItem,
        cols: &Collections<'_>,
        sweeps: &[Sweep],
    ) -> Option<CandidateEffect> {
        let mut ok = true;
        let name = &c.name.node;
        if crate::diagnosis::effects::effect(name).is_some() {
            self.err(
                Diagnostic::new(
                    format!("`{name}` is an effect of the diagnosis's library"),
                    c.name.span,
                )
                .expected("a candidate needs a name of its own")
                .hint(format!(
                    "rename it, e.g. `{name}_study`; the library's `{name}` is tried anyway"
                )),
            );
            ok = false;
        }
        let mut doc = String::new();
        let mut seen: BTreeSet<&str> = BTreeSet::new();
        for f in &c.fields {
            if !seen.insert(f.key.node.as_str()) {
                self.err(
                    Diagnostic::new(format!("field `{}` given twice", f.key.node), f.key.span)
                        .expected("each field once")
                        .hint("remove one of them"),
                );
                ok = false;
                continue;
            }
            match (f.key.node.as_str(), f.value.as_ref().map(|v| &v.node)) {
                ("doc", Some(Value::Str(s))) => doc = s.clone(),
                ("doc", _) => {
                    self.err(
                        Diagnostic::new("`doc` takes a string", f.key.span)
                            .expected("expected `\"...\"`")
                            .hint("for example `doc = \"the load cell reads 10 % low\"`"),
                    );
                    ok = false;
                }
                (k, _) => {
                    self.err(
                        Diagnostic::new(format!("unknown candidate field `{k}`"), f.key.span)
                            .expected("expected `fit` or `doc`")
                            .maybe_hint(did_you_mean(k, ["doc", "fit"])),
                    );
                    ok = false;
                }
            }
        }
        if c.fits.is_empty() || c.fits.len() > 2 {
            self.err(
                Diagnostic::new(
                    format!("candidate `{name}` has {} fits", c.fits.len()),
                    c.name.span,
                )
                .expected("one or two `fit PATH in [LOW, HIGH]` (the diagnosis searches one or two parameters)")
                .hint("for example `fit load.*.force in [400 N, 650 N]`"),
            );
            ok = false;
        }
        let mut usable = Vec::new();
        for f in &c.fits {
            match f.path.first() {
                Some(first) if matches!(first.node.as_str(), "mesh" | "solver") => {
                    self.err(
                        Diagnostic::new(format!("a candidate cannot fit `{}`", first.node), first.span)
                            .expected("a specimen, material, variant or load field")
                            .hint("the diagnosis's forward model (the knee DEA) reads no mesh or solver settings"),
                    );
                    ok = false;
                }
                _ => usable.push(f.clone()),
            }
        }
        let (fits, fits_ok) = self.fits(&usable, cols, sweeps, "fit");
        ok &= fits_ok;
        if !ok {
            return None;
        }
        let mut base = Vec::new();
        for (f, lit) in fits.iter().zip(&usable) {
            let addressed = entities_at(cols, &f.target);
            let values: Vec<f64> = addressed
                .iter()
                .filter_map(|e| e.number(&f.target.field))
                .collect();
            let (Some(&v), true) = (values.first(), values.len() == addressed.len()) else {
                self.err(
                    Diagnostic::new(
                        format!("`{}` has no value in the study", f.target),
                        lit.path_span,
                    )
                    .expected("a value to start from: the candidate's \"no effect\" point")
                    .hint(format!("give `{}` a value in its block", f.target.field)),
                );
                ok = false;
                continue;
            };
            if values.iter().any(|&w| w != v) {
                self.err(
                    Diagnostic::new(
                        format!("`{}` takes several values in the study", f.target),
                        lit.path_span,
                    )
                    .expected("one value to start from (a `*` fit sets them all to one value)")
                    .hint("fit each entity's field in its own candidate"),
                );
                ok = false;
                continue;
            }
            if !(f.low <= v && v <= f.high) {
                let written = lit.low.unit.as_ref().map_or("", |u| u.node.as_str());
                let (unit, factor) = display_factor(written, f.dim);
                self.err(
                    Diagnostic::new("the study's value is outside the bounds", lit.span)
                        .expected(format!(
                            "bounds around `{}` = {}{}{unit}",
                            f.target,
                            v / factor,
                            if unit.is_empty() { "" } else { " " }
                        ))
                        .hint("the study's value is the candidate's \"no effect\" point; widen the bounds to include it"),
                );
                ok = false;
                continue;
            }
            base.push(v);
        }
        ok.then(|| CandidateEffect {
            name: name.clone(),
            doc,
            fits,
            base,
            span: c.span,
        })
    }

    /// Resolve a parameter path (`material.NAME.FIELD`, `mesh.FIELD`, ...)
    /// to a numeric field of the study: its address, dimension and whether
    /// it is an integer. `verb` words the error ("cannot sweep `x`").
    fn param_target(
        &mut self,
        path: &[Spanned<String>],
        path_span: Span,
        c: &Collections<'_>,
        verb: &str,
    ) -> Option<(ParamPath, Dimension, bool, FieldSpec)> {
        let segs: Vec<&str> = path.iter().map(|p| p.node.as_str()).collect();
        let bad_path = |this: &mut Self, msg: String, span: Span, hint: Option<String>| {
            this.err(
                Diagnostic::new(msg, span)
                    .expected("expected `material.NAME.FIELD`, `load.NAME.FIELD`, `mesh.FIELD` ...")
                    .maybe_hint(hint),
            );
            None
        };
        let collections = ["specimen", "material", "variant", "load", "mesh", "solver"];
        let Some(coll) = collections.iter().find(|k| **k == segs[0]) else {
            return bad_path(
                self,
                format!("cannot {verb} `{}`", segs[0]),
                path[0].span,
                did_you_mean(segs[0], collections),
            );
        };
        let singleton = matches!(*coll, "mesh" | "solver");
        let (entity, field_seg) = match (singleton, segs.len()) {
            (true, 2) => (if *coll == "mesh" { c.mesh } else { c.solver }, &path[1]),
            (false, 3) if segs[1] == ParamPath::EVERY => {
                if verb == "sweep" {
                    return bad_path(
                        self,
                        "a sweep names one entity".into(),
                        path[1].span,
                        Some(format!("write `{coll}.NAME.{}`", segs[2])),
                    );
                }
                let list = c.list(coll);
                // the first entity whose kind has the field (for its type)
                let has = |e: &&Entity| schema::number_field(coll, &e.kind, segs[2]).is_some();
                match list.iter().find(has).or(list.first()) {
                    Some(e) => (e, &path[2]),
                    None => {
                        return bad_path(
                            self,
                            format!("the study has no {coll}"),
                            path[1].span,
                            None,
                        );
                    }
                }
            }
            (false, 3) => {
                let list = c.list(coll);
                match list.iter().find(|e| e.name == segs[1]) {
                    Some(e) => (e, &path[2]),
                    None => {
                        return bad_path(
                            self,
                            format!("unknown {coll} `{}`", segs[1]),
                            path[1].span,
                            did_you_mean(segs[1], list.iter().map(|e| e.name.as_str())),
                        );
                    }
                }
            }
            _ => {
                return bad_path(
                    self,
                    format!("`{}` is not a parameter path", segs.join(".")),
                    path_span,
                    Some(if singleton {
                        format!("write `{coll}.FIELD`")
                    } else {
                        format!("write `{coll}.NAME.FIELD`")
                    }),
                );
            }
        };
        let spec = schema::block(coll).expect("collection in schema");
        let kind = spec
            .kinds
            .iter()
            .find(|k| k.name == entity.kind)
            .expect("entity kind in schema");
        let numeric: Vec<&FieldSpec> = kind
            .fields
            .iter()
            .filter(|f| matches!(f.ty, FieldType::Number(_) | FieldType::Integer))
            .collect();
        let every = segs.get(1) == Some(&ParamPath::EVERY) && !singleton;
        let Some(fs) = numeric.iter().find(|f| f.name == field_seg.node) else {
            return bad_path(
                self,
                if every {
                    format!("`{}` is not a numeric field of any {coll}", field_seg.node)
                } else {
                    format!(
                        "`{}` is not a numeric field of {coll} `{}`",
                        field_seg.node, entity.name
                    )
                },
                field_seg.span,
                did_you_mean(&field_seg.node, numeric.iter().map(|f| f.name)),
            );
        };
        let dim = match fs.ty {
            FieldType::Number(d) => d,
            _ => Dimension::NONE,
        };
        let integer = fs.ty == FieldType::Integer;
        Some((
            ParamPath {
                collection: coll.to_string(),
                entity: if every {
                    ParamPath::EVERY.to_string()
                } else {
                    entity.name.clone()
                },
                field: fs.name.to_string(),
            },
            dim,
            integer,
            **fs,
        ))
    }

    fn sweep_values(
        &mut self,
        v: &Spanned<Value>,
        dim: Dimension,
        integer: bool,
    ) -> Option<Vec<(f64, String)>> {
        let label = |q: &QuantityLit| {
            format!(
                "{}{}",
                q.number.text,
                q.unit.as_ref().map_or("", |u| u.node.as_str())
            )
        };
        let mut out = Vec::new();
        match &v.node {
            Value::List(items) => {
                if items.is_empty() {
                    self.err(
                        Diagnostic::new("empty sweep", v.span)
                            .expected("expected at least one value")
                            .hint("a sweep of no values makes no cases"),
                    );
                    return None;
                }
                for it in items {
                    let Value::Quantity(q) = &it.node else {
                        self.err(
                            Diagnostic::new("sweep values must be numbers", it.span)
                                .expected(format!("expected {}", dim.name()))
                                .hint("write for example `[10 MPa, 13.6 MPa]`"),
                        );
                        return None;
                    };
                    let (x, _) = self.quantity(q, dim, None)?;
                    out.push((x, label(q)));
                }
            }
            Value::Range(r) => {
                let (a, _) = self.quantity(&r.start, dim, None)?;
                let (b, _) = self.quantity(&r.end, dim, None)?;
                let n = match &r.division {
                    Some(ast::RangeDivision::Step(q)) => {
                        let (step, _) = self.quantity(q, dim, None)?;
                        let steps = (b - a) / step;
                        if !(step != 0.0 && steps.is_finite() && (0.0..=10_000.0).contains(&steps))
                        {
                            self.err(
                                Diagnostic::new("bad range", v.span)
                                    .expected(format!("the step must lead from {} to {}", spaced(&r.start), spaced(&r.end)))
                                    .hint("use a step with the sign of (end - start), and at most 10000 steps"),
                            );
                            return None;
                        }
                        // A step that does not land on the end stops before it.
                        (steps + 1e-9).floor() as usize + 1
                    }
                    Some(ast::RangeDivision::Count(q)) => {
                        let (n, _) = self.quantity(q, Dimension::NONE, None)?;
                        if n.fract() != 0.0 || !(2.0..=10_000.0).contains(&n) {
                            self.err(
                                Diagnostic::new("bad range", v.span)
                                    .expected("`count` must be a whole number from 2 to 10000")
                                    .hint("count includes both ends"),
                            );
                            return None;
                        }
                        n as usize
                    }
                    None => {
                        self.err(
                            Diagnostic::new("bad range", v.span)
                                .expected("expected `step S` or `count N` after the range")
                                .hint("for example `10 MPa .. 20 MPa step 5 MPa`"),
                        );
                        return None;
                    }
                };
                let unit = r.start.unit.as_ref().map_or("", |u| u.node.as_str());
                let (shown_unit, factor) = display_factor(unit, dim);
                for i in 0..n {
                    let t = if n == 1 {
                        0.0
                    } else {
                        i as f64 / (n - 1) as f64
                    };
                    let x = match &r.division {
                        Some(ast::RangeDivision::Step(q)) => {
                            a + i as f64 * self.quantity(q, dim, None).map_or(0.0, |s| s.0)
                        }
                        _ => a + t * (b - a),
                    };
                    out.push((
                        x,
                        format!("{}{shown_unit}", units::format_number(x / factor)),
                    ));
                }
            }
            _ => {
                self.err(
                    Diagnostic::new("a sweep takes a list or a range", v.span)
                        .expected("expected `[a, b, c]` or `a .. b step s`")
                        .hint("for example `sweep material.cartilage.G = [10 MPa, 13.6 MPa]`"),
                );
                return None;
            }
        }
        if integer && out.iter().any(|(x, _)| x.fract() != 0.0 || *x < 0.0) {
            self.err(
                Diagnostic::new("this parameter takes whole numbers", v.span)
                    .expected("expected whole numbers")
                    .hint("counts and seeds have no fractional part"),
            );
            return None;
        }
        let mut seen = BTreeSet::new();
        for (x, l) in &out {
            if !seen.insert(x.to_bits()) {
                self.err(
                    Diagnostic::new(format!("sweep value `{l}` appears twice"), v.span)
                        .expected("each value once")
                        .hint("repeated values would make duplicate cases"),
                );
                return None;
            }
        }
        Some(out)
    }

    fn claim(&mut self, c: &ast::ClaimItem, cols: &Collections<'_>) -> Option<Claim> {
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
                            .expected("expected `text`, `source`, `for` or `check`")
                            .maybe_hint(did_you_mean(k, ["text", "source", "for", "check"])),
                    );
                    ok = false;
                }
            }
        }
        // Variables: name → (collection, names).
        let mut vars: Vec<(String, &str, Vec<String>)> = Vec::new();
        for f in &c.fors {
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
        if c.checks.is_empty() {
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
            vars: vars.into_iter().map(|(v, _, n)| (v, n)).collect(),
            checks,
        })
    }

    fn dim_mismatch(&mut self, span: Span, want: Dimension, got: Dimension) {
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

    fn expr(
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

    fn pattern_twice(&mut self, seg: &Spanned<String>, coll: &str) {
        self.err(
            Diagnostic::new(format!("case pattern names two {coll}s"), seg.span)
                .expected(format!("one {coll} per pattern"))
                .hint("a pattern names one case, e.g. `ssm/walking`"),
        );
    }
}

/// A quantity as written, with a space before its unit.
/// `6000000` as `6,000,000`.
fn thousands(n: u128) -> String {
    let digits = n.to_string();
    let mut out = String::new();
    for (i, c) in digits.chars().enumerate() {
        if i > 0 && (digits.len() - i).is_multiple_of(3) {
            out.push(',');
        }
        out.push(c);
    }
    out
}

/// A written quantity or vector as text (`0.5 MPa`, `(0, 0, 1) N`).
fn spaced_value(v: &Value) -> String {
    match v {
        Value::Quantity(q) => spaced(q),
        Value::Vector(nums, unit) => format!(
            "({}){}",
            nums.iter()
                .map(|n| n.text.as_str())
                .collect::<Vec<_>>()
                .join(", "),
            unit.as_ref()
                .map_or(String::new(), |u| format!(" {}", u.node))
        ),
        _ => String::new(),
    }
}

fn spaced(q: &QuantityLit) -> String {
    match &q.unit {
        Some(u) => format!("{} {}", q.number.text, u.node),
        None => q.number.text.clone(),
    }
}

/// The entities a (checked) parameter path addresses.
fn entities_at<'a>(c: &Collections<'a>, t: &ParamPath) -> Vec<&'a Entity> {
    let list: &'a [Entity] = match t.collection.as_str() {
        "specimen" => c.specimens,
        "material" => c.materials,
        "variant" => c.variants,
        "load" => c.loads,
        "mesh" => std::slice::from_ref(c.mesh),
        _ => std::slice::from_ref(c.solver),
    };
    list.iter()
        .filter(|e| {
            if t.entity == ParamPath::EVERY {
                schema::number_field(&t.collection, &e.kind, &t.field).is_some()
            } else {
                e.name == t.entity
            }
        })
        .collect()
}

/// Why setting `field` of `e` would change nothing (a sibling field,
/// written or `fitted` alongside, overrides it), if it would not.
fn inert_reason(e: &Entity, field: &str, fitted: &[String]) -> Option<String> {
    let given = |k: &str| e.params.contains_key(k) || fitted.iter().any(|f| f == k);
    let flag = |k: &str| matches!(e.params.get(k), Some(Param::Flag(true)));
    match (e.kind.as_str(), field) {
        ("neo_hookean", "nu" | "K") if flag("incompressible") => {
            Some(format!("material `{}` is `incompressible`", e.name))
        }
        ("neo_hookean", "nu") if given("K") => Some(format!(
            "material `{}` gives or fits `K`, which sets the bulk modulus",
            e.name
        )),
        ("synthetic_knee", "bone_k" | "bone_nu") if flag("rigid_bone") => {
            Some(format!("specimen `{}` has `rigid_bone`", e.name))
        }
        _ => None,
    }
}

fn study_block_present(name: &str) -> bool {
    !name.is_empty()
}

/// A hip specimen's femoral cartilage coverage (rad), written or default.
fn femoral_coverage(p: &BTreeMap<String, Param>) -> f64 {
    p.get("femoral_coverage").and_then(Param::number).unwrap_or(
        crate::geometry::hip::HipParams::default()
            .femoral_coverage_deg
            .to_radians(),
    )
}

fn fill_defaults(params: &mut BTreeMap<String, Param>, fields: &[FieldSpec]) {
    for f in fields {
        if params.contains_key(f.name) || params.contains_key(&format!("{}_bw", f.name)) {
            continue;
        }
        match (f.default, f.ty) {
            (schema::Default::Number(v), FieldType::Number(d)) => {
                params.insert(f.name.to_string(), Param::Number(v, d));
            }
            (schema::Default::Number(v), FieldType::Integer) => {
                params.insert(f.name.to_string(), Param::Number(v, Dimension::NONE));
            }
            (schema::Default::Name(n), _) => {
                params.insert(f.name.to_string(), Param::Name(n.to_string()));
            }
            _ => {}
        }
    }
}

/// Directions are stored as unit vectors so `(0, 0, -1)` and `(0, 0, -2)` key alike.
fn normalise_direction(load: &mut Entity) {
    if let Some(Param::Vector(d, dim)) = load.params.get_mut("direction") {
        let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        if n > 0.0 {
            for x in d.iter_mut() {
                *x /= n;
            }
        }
        *dim = Dimension::NONE;
    }
}

fn display_factor(unit: &str, dim: Dimension) -> (String, f64) {
    match units::to_si("1", Some(unit), Some(1.0)) {
        Ok((f, d)) if d == dim && !unit.is_empty() => (unit.to_string(), f),
        _ => (String::new(), 1.0),
    }
}

fn describe_type(t: FieldType) -> String {
    match t {
        FieldType::Number(d) => format!("{} ({})", d.name(), d.example_units()),
        FieldType::Integer => "a whole number".into(),
        FieldType::Vector(d) if d == Dimension::NONE => "a vector (x, y, z)".into(),
        FieldType::Vector(d) => format!("a vector of {} ({})", d.name(), d.example_units()),
        FieldType::Text => "a string in quotes".into(),
        FieldType::MaterialRef => "the name of a material".into(),
        FieldType::Choice(o) => format!("one of: {}", o.join(", ")),
        FieldType::Flag => "a flag (true or false)".into(),
    }
}

fn example(t: FieldType) -> String {
    match t {
        FieldType::Number(d) => format!(
            "write a number and a unit, e.g. `1.5 {}`",
            d.example_units().split(',').next().unwrap_or("")
        ),
        FieldType::Integer => "write a whole number, e.g. `4`".into(),
        FieldType::Vector(_) => "write `(x, y, z)` followed by a unit".into(),
        FieldType::Text => "write `\"text\"`".into(),
        FieldType::MaterialRef => "write the material's name without quotes".into(),
        FieldType::Choice(o) => format!("write one of: {}", o.join(", ")),
        FieldType::Flag => "write the flag alone, or `= true`".into(),
    }
}

/// The named collections of a study, for resolving names.
struct Collections<'a> {
    specimens: &'a [Entity],
    materials: &'a [Entity],
    variants: &'a [Entity],
    loads: &'a [Entity],
    mesh: &'a Entity,
    solver: &'a Entity,
}

impl Collections<'_> {
    fn list(&self, coll: &str) -> &[Entity] {
        match coll {
            "specimen" => self.specimens,
            "material" => self.materials,
            "variant" => self.variants,
            "load" => self.loads,
            "mesh" => std::slice::from_ref(self.mesh),
            _ => std::slice::from_ref(self.solver),
        }
    }

    /// Which case axis a name belongs to.
    fn axis_of(&self, name: &str) -> Option<&'static str> {
        CASE_AXES
            .into_iter()
            .find(|c| self.list(c).iter().any(|e| e.name == name))
    }

    fn all_names(&self) -> impl Iterator<Item = &str> {
        self.specimens
            .iter()
            .chain(self.variants)
            .chain(self.loads)
            .map(|e| e.name.as_str())
    }
}
