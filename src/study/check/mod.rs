//! Checking a syntax tree into a [`Study`]: names resolved, units converted to
//! SI, defaults filled in, and every mistake reported, not just the first.

mod calibration;
mod claims;
mod fields;
mod population;
mod sweeps;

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
        let diagnosis = take(&mut by_keyword, "diagnosis")
            .pop()
            .unwrap_or_else(|| self.defaults("diagnosis"));
        self.diagnosis(&diagnosis, &solver);
        let sensor = take(&mut by_keyword, "sensor").pop();
        let pads = take(&mut by_keyword, "pad");
        for d in super::film_check::check_film(sensor.as_ref(), &pads, &specimens, &loads, &solver)
        {
            self.err(d);
        }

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
            sensor,
            pads,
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
            diagnosis,
        })
    }

    /// The FE forward model of a diagnosis reads each case's solved FE
    /// field: a DEA study has none.
    fn diagnosis(&mut self, d: &Entity, solver: &Entity) {
        let is = |e: &Entity, field: &str, v: &str| matches!(e.params.get(field), Some(Param::Name(s)) if s == v);
        if is(d, "forward", "fe") && is(solver, "method", "dea") {
            let span = d.spans.get("forward").copied().unwrap_or(d.span);
            self.err(
                Diagnostic::new("`forward = fe` needs an FE study", span)
                    .expected("the FE forward model reads each case's solved FE field")
                    .hint("write `solver { method = fe }`, or `forward = dea` for the study's DEA"),
            );
        }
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
}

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

fn study_block_present(name: &str) -> bool {
    !name.is_empty()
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
