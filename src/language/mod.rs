//! The study language: parsing source text into a syntax tree with spans.
//!
//! The grammar lives in `grammar/study.pest`. Parsing only checks the shape
//! of the text; `crate::study::check` gives it meaning.

pub mod ast;
pub mod diagnostic;

use ast::*;
use diagnostic::{Diagnostic, Span, Spanned};
use pest::Parser;
use pest::iterators::Pair;

#[derive(pest_derive::Parser)]
#[grammar = "../grammar/study.pest"]
struct StudyParser;

/// Parse a study file into its syntax tree.
///
/// A syntax error stops the parse; the returned diagnostic says where and
/// what was expected there.
pub fn parse(source: &str) -> Result<Document, Vec<Diagnostic>> {
    let mut pairs = match StudyParser::parse(Rule::file, source) {
        Ok(p) => p,
        Err(e) => return Err(recover(source, syntax_error(e, source))),
    };

    let file = pairs.next().expect("the file rule always yields one pair");
    let mut items = Vec::new();
    for pair in file.into_inner() {
        match pair.as_rule() {
            Rule::block => items.push(Item::Block(block(pair))),
            Rule::sweep => items.push(Item::Sweep(sweep(pair))),
            Rule::output => items.push(Item::Output(OutputItem {
                names: parts(pair).map(spanned_str).collect(),
            })),
            Rule::claim => items.push(Item::Claim(claim(pair))),
            Rule::calibrate => items.push(Item::Calibrate(calibrate(pair))),
            Rule::candidate => items.push(Item::Candidate(calibrate(pair))),
            Rule::EOI => {}
            r => unreachable!("unexpected top-level rule {r:?}"),
        }
    }
    Ok(Document { items })
}

/// The children of a pair without the keyword tokens.
fn parts(pair: Pair<'_, Rule>) -> impl Iterator<Item = Pair<'_, Rule>> {
    pair.into_inner().filter(|p| {
        !matches!(
            p.as_rule(),
            Rule::kw_sweep
                | Rule::kw_output
                | Rule::kw_claim
                | Rule::kw_for
                | Rule::kw_check
                | Rule::kw_in
                | Rule::kw_calibrate
                | Rule::kw_candidate
                | Rule::kw_fit
                | Rule::kw_across
                | Rule::kw_summarize
                | Rule::kw_expect
                | Rule::kw_at
                | Rule::kw_least
                | Rule::kw_of
        )
    })
}

fn spanned_str(pair: Pair<'_, Rule>) -> Spanned<String> {
    Spanned::new(pair.as_str().to_string(), pair.as_span().into())
}

fn block(pair: Pair<'_, Rule>) -> Block {
    let span: Span = pair.as_span().into();
    let text = pair.as_str();
    let mut inner = pair.into_inner().peekable();
    let keyword = spanned_str(inner.next().expect("block keyword"));
    let mut name = None;
    let mut kind = None;
    let mut fields = Vec::new();
    for p in inner {
        match p.as_rule() {
            Rule::ident => {
                // The first ident after the keyword is the name unless it
                // follows `=`, in which case it is the kind.
                let between =
                    &text[keyword.span.end - span.start..p.as_span().start() - span.start];
                if between.contains('=') {
                    kind = Some(spanned_str(p));
                } else {
                    name = Some(spanned_str(p));
                }
            }
            Rule::body => fields = p.into_inner().map(field).collect(),
            r => unreachable!("unexpected block part {r:?}"),
        }
    }
    Block {
        keyword,
        name,
        kind,
        fields,
        span,
    }
}

fn field(pair: Pair<'_, Rule>) -> Field {
    let mut inner = pair.into_inner();
    let key = spanned_str(inner.next().expect("field key"));
    let value = inner.next().map(value);
    Field { key, value }
}

fn value(pair: Pair<'_, Rule>) -> Spanned<Value> {
    let span: Span = pair.as_span().into();
    let v = match pair.as_rule() {
        Rule::quantity => Value::Quantity(quantity(pair)),
        Rule::vector => {
            let mut numbers = Vec::new();
            let mut unit = None;
            for p in pair.into_inner() {
                match p.as_rule() {
                    Rule::number => numbers.push(number(p)),
                    Rule::unit => unit = Some(spanned_str(p)),
                    r => unreachable!("unexpected vector part {r:?}"),
                }
            }
            Value::Vector(numbers, unit)
        }
        Rule::list => Value::List(pair.into_inner().map(value).collect()),
        Rule::range => Value::Range(range(pair)),
        Rule::string => {
            let inner = pair.into_inner().next().expect("string inner").as_str();
            Value::Str(unescape(inner))
        }
        Rule::boolean => Value::Bool(pair.as_str() == "true"),
        Rule::ident => Value::Ident(pair.as_str().to_string()),
        r => unreachable!("unexpected value rule {r:?}"),
    };
    Spanned::new(v, span)
}

fn unescape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    let mut chars = s.chars();
    while let Some(c) = chars.next() {
        if c == '\\' {
            match chars.next() {
                Some('n') => out.push('\n'),
                Some('t') => out.push('\t'),
                Some(other) => out.push(other),
                None => {}
            }
        } else {
            out.push(c);
        }
    }
    out
}

fn number(pair: Pair<'_, Rule>) -> NumberLit {
    NumberLit {
        text: pair.as_str().to_string(),
        span: pair.as_span().into(),
    }
}

fn quantity(pair: Pair<'_, Rule>) -> QuantityLit {
    let mut inner = pair.into_inner();
    let number = number(inner.next().expect("quantity number"));
    let unit = inner.next().map(spanned_str);
    QuantityLit { number, unit }
}

fn range(pair: Pair<'_, Rule>) -> RangeLit {
    let mut inner = pair.into_inner();
    let start = quantity(inner.next().expect("range start"));
    let end = quantity(inner.next().expect("range end"));
    let division = inner.next().map(|d| {
        let rule = d.as_rule();
        let q = quantity(d.into_inner().next().expect("range division quantity"));
        match rule {
            Rule::range_step => RangeDivision::Step(q),
            _ => RangeDivision::Count(q),
        }
    });
    RangeLit {
        start,
        end,
        division,
    }
}

fn sweep(pair: Pair<'_, Rule>) -> SweepItem {
    let span: Span = pair.as_span().into();
    let mut inner = parts(pair);
    let path_pair = inner.next().expect("sweep path");
    let path_span: Span = path_pair.as_span().into();
    let path = path_pair.into_inner().map(spanned_str).collect();
    let values = value(inner.next().expect("sweep values"));
    SweepItem {
        path,
        path_span,
        values,
        span,
    }
}

fn calibrate(pair: Pair<'_, Rule>) -> CalibrateItem {
    let span: Span = pair.as_span().into();
    let mut inner = parts(pair);
    let name = spanned_str(inner.next().expect("calibrate name"));
    let mut fields = Vec::new();
    let mut fits = Vec::new();
    for p in inner {
        match p.as_rule() {
            Rule::field => fields.push(field(p)),
            Rule::calibrate_fit => {
                let fspan: Span = p.as_span().into();
                let mut it = parts(p);
                let path_pair = it.next().expect("fit path");
                let path_span: Span = path_pair.as_span().into();
                let path = path_pair.into_inner().map(spanned_str).collect();
                let low = quantity(it.next().expect("fit low"));
                let high = quantity(it.next().expect("fit high"));
                fits.push(FitLit {
                    path,
                    path_span,
                    low,
                    high,
                    span: fspan,
                });
            }
            r => unreachable!("unexpected calibrate part {r:?}"),
        }
    }
    CalibrateItem {
        name,
        fields,
        fits,
        span,
    }
}

fn claim(pair: Pair<'_, Rule>) -> ClaimItem {
    let span: Span = pair.as_span().into();
    let mut inner = parts(pair);
    let name = spanned_str(inner.next().expect("claim name"));
    let mut fields = Vec::new();
    let mut fors = Vec::new();
    let mut checks = Vec::new();
    let mut across = Vec::new();
    let mut summaries = Vec::new();
    let mut expects = Vec::new();
    for p in inner {
        match p.as_rule() {
            Rule::field => fields.push(field(p)),
            Rule::claim_for => {
                let mut it = parts(p);
                let var = spanned_str(it.next().expect("for variable"));
                let dom = it.next().expect("for domain");
                let domain = match dom.as_rule() {
                    Rule::ident_list => {
                        ForDomain::Names(dom.into_inner().map(spanned_str).collect())
                    }
                    _ => ForDomain::All(spanned_str(dom)),
                };
                fors.push(ClaimFor { var, domain });
            }
            Rule::claim_check => {
                let cspan: Span = p.as_span().into();
                let text = p.as_str().trim_start_matches("check").trim().to_string();
                let mut it = parts(p);
                let lhs = expr(it.next().expect("check lhs"));
                let comparison = comparison(it.next().expect("check comparison"));
                checks.push(CheckLit {
                    lhs,
                    comparison,
                    text,
                    span: cspan,
                });
            }
            Rule::claim_across => {
                let mut it = parts(p);
                let var = spanned_str(it.next().expect("across variable"));
                let dom = it.next().expect("across domain");
                let domain = match dom.as_rule() {
                    Rule::ident_list => {
                        ForDomain::Names(dom.into_inner().map(spanned_str).collect())
                    }
                    _ => ForDomain::All(spanned_str(dom)),
                };
                across.push(ClaimFor { var, domain });
            }
            Rule::claim_summary => {
                let sspan: Span = p.as_span().into();
                let text = p
                    .as_str()
                    .trim_start_matches("summarize")
                    .trim()
                    .to_string();
                let e = expr(parts(p).next().expect("summarized expression"));
                summaries.push(SummaryLit {
                    expr: e,
                    text,
                    span: sspan,
                });
            }
            Rule::claim_expect => {
                let espan: Span = p.as_span().into();
                let text = p.as_str().trim_start_matches("expect").trim().to_string();
                let e = parts(p).next().expect("expectation");
                let kind = match e.as_rule() {
                    Rule::expect_count => {
                        let mut q = parts(e).map(quantity);
                        let count = q.next().expect("expected count");
                        ExpectKind::AtLeast(count, q.next())
                    }
                    _ => {
                        let mut it = e.into_inner();
                        let stat = spanned_str(it.next().expect("statistic"));
                        ExpectKind::Statistic(stat, comparison(it.next().expect("comparison")))
                    }
                };
                expects.push(ExpectLit {
                    kind,
                    text,
                    span: espan,
                });
            }
            r => unreachable!("unexpected claim part {r:?}"),
        }
    }
    ClaimItem {
        name,
        fields,
        fors,
        checks,
        across,
        summaries,
        expects,
        span,
    }
}

/// A check's or an expectation's comparison.
fn comparison(cmp: Pair<'_, Rule>) -> ComparisonLit {
    match cmp.as_rule() {
        Rule::cmp_in => {
            let mut c = parts(cmp);
            let lo = expr(c.next().expect("band low"));
            let hi = expr(c.next().expect("band high"));
            ComparisonLit::In(lo, hi)
        }
        Rule::cmp_within => {
            let mut c = cmp.into_inner();
            let tol = quantity(c.next().expect("tolerance"));
            let target = expr(c.next().expect("target"));
            ComparisonLit::Within(tol, target)
        }
        _ => {
            let mut c = cmp.into_inner();
            let rel = spanned_str(c.next().expect("relation"));
            let rhs = expr(c.next().expect("rhs"));
            ComparisonLit::Relation(rel, rhs)
        }
    }
}

fn expr(pair: Pair<'_, Rule>) -> Expr {
    match pair.as_rule() {
        Rule::expr | Rule::term => {
            let mut inner = pair.into_inner();
            let mut acc = expr(inner.next().expect("operand"));
            while let Some(op) = inner.next() {
                let rhs = expr(inner.next().expect("right operand"));
                let op = match op.as_str() {
                    "+" => BinOp::Add,
                    "-" => BinOp::Sub,
                    "*" => BinOp::Mul,
                    _ => BinOp::Div,
                };
                let span = Span::new(acc.span().start, rhs.span().end);
                acc = Expr::Binary(Box::new(acc), op, Box::new(rhs), span);
            }
            acc
        }
        Rule::negated => {
            let span: Span = pair.as_span().into();
            Expr::Neg(
                Box::new(expr(pair.into_inner().next().expect("negated operand"))),
                span,
            )
        }
        Rule::quantity => Expr::Quantity(quantity(pair)),
        Rule::metric_ref => {
            let span: Span = pair.as_span().into();
            let mut inner = pair.into_inner();
            let name = spanned_str(inner.next().expect("metric name"));
            let pattern = inner
                .next()
                .expect("case pattern")
                .into_inner()
                .map(spanned_str)
                .collect();
            Expr::Metric {
                name,
                pattern,
                span,
            }
        }
        r => unreachable!("unexpected expression rule {r:?}"),
    }
}

/// After a syntax error, blank out the item it is in and parse the rest
/// again, so one run reports the syntax errors of several items.
fn recover(source: &str, first: Diagnostic) -> Vec<Diagnostic> {
    let mut errors = vec![first];
    let mut text = source.to_string();
    // An unclosed brace swallows everything after it: more errors would be noise.
    let cascades = |d: &Diagnostic| {
        d.hint
            .as_deref()
            .is_some_and(|h| h.contains("is not closed"))
    };
    while errors.len() < 10 && !errors.last().is_some_and(cascades) {
        let at = errors.last().map_or(0, |d| d.span.start).min(text.len());
        let start = item_start(&text, at);
        let end = next_item_start(&text, at).unwrap_or(text.len());
        if end <= start {
            break;
        }
        // Keep byte offsets (and so lines and columns) of everything else.
        let blank: String = text[start..end]
            .chars()
            .flat_map(|c| {
                let (ch, n) = if c == '\n' {
                    ('\n', 1)
                } else {
                    (' ', c.len_utf8())
                };
                std::iter::repeat_n(ch, n)
            })
            .collect();

        text.replace_range(start..end, &blank);
        match StudyParser::parse(Rule::file, &text) {
            Ok(_) => break,
            Err(e) => {
                let d = syntax_error(e, &text);
                if d.span.start < end || cascades(&d) {
                    break;
                }
                errors.push(d);
            }
        }
    }
    errors
}

/// Keywords that start a top-level item at the beginning of a line.
const ITEM_KEYWORDS: &[&str] = &[
    "study",
    "specimen",
    "material",
    "variant",
    "load",
    "mesh",
    "solver",
    "sweep",
    "output",
    "claim",
    "calibrate",
    "candidate",
];

fn starts_item(line: &str) -> bool {
    ITEM_KEYWORDS.iter().any(|k| {
        line.strip_prefix(k)
            .is_some_and(|rest| rest.is_empty() || rest.starts_with([' ', '\t', '{', '\r']))
    })
}

/// The start of the line that begins the item containing byte `at`.
fn item_start(text: &str, at: usize) -> usize {
    let mut start = 0;
    let mut offset = 0;
    for line in text.split_inclusive('\n') {
        if offset > at {
            break;
        }
        if starts_item(line) {
            start = offset;
        }
        offset += line.len();
    }
    start
}

/// The start of the first line after byte `at` that begins an item.
fn next_item_start(text: &str, at: usize) -> Option<usize> {
    let mut offset = 0;
    for line in text.split_inclusive('\n') {
        if offset > at && starts_item(line) {
            return Some(offset);
        }
        offset += line.len();
    }
    None
}

/// Turn a pest error into a diagnostic that names what was expected in words.
fn syntax_error(e: pest::error::Error<Rule>, source: &str) -> Diagnostic {
    use pest::error::{ErrorVariant, InputLocation};
    let (start, end) = match e.location {
        InputLocation::Pos(p) => (p, p + 1),
        InputLocation::Span((s, t)) => (s, t.max(s + 1)),
    };
    let expected = match &e.variant {
        ErrorVariant::ParsingError { positives, .. } => {
            let mut words: Vec<&str> = positives.iter().map(|r| describe(*r)).collect();
            words.sort_unstable();
            words.dedup();
            match words.len() {
                0 => "expected something else here".to_string(),
                1 => format!("expected {}", words[0]),
                _ => {
                    let last = words.pop().unwrap_or_default();
                    format!("expected {} or {}", words.join(", "), last)
                }
            }
        }
        ErrorVariant::CustomError { message } => message.clone(),
    };
    let mut d = Diagnostic::new("syntax error", Span::new(start, end)).expected(expected.clone());
    if let Some(c) = source.get(start..).and_then(|r| r.chars().next())
        && !c.is_ascii()
    {
        d.hint = Some(foreign_character(c));
        return d;
    }
    if let Some(line) = unclosed_brace_line(source, start) {
        d.hint = Some(format!(
            "the `{{` on line {line} is not closed: is a `}}` missing before this?"
        ));
        return d;
    }
    d.hint = Some(if expected.contains("`}`") {
        "every `{` needs a matching `}`; fields are `name = value`, separated by commas or new lines".into()
    } else if expected.contains("a value") {
        "a value is a number with a unit (`13.6 MPa`), a vector `(x, y, z)`, a list `[a, b]`, a range `a .. b step s`, a string or a name".into()
    } else {
        "items are blocks such as `material name = kind { ... }`, or `sweep`, `output`, `claim`, `calibrate` and `candidate`"
            .into()
    });
    d
}

/// A hint naming a character outside the language (by code point, and
/// by name for those that copied text brings along) and what to write.
fn foreign_character(c: char) -> String {
    let (name, instead) = match c {
        '\u{2212}' => ("minus sign", Some("-")),
        '\u{2013}' | '\u{2014}' => ("dash", Some("-")),
        '\u{201C}' | '\u{201D}' | '\u{201E}' => ("curly double quote", Some("\"")),
        '\u{2018}' | '\u{2019}' => ("curly single quote", None),
        '\u{200B}' => ("zero-width space", Some("nothing (delete it)")),
        '\u{00D7}' => ("multiplication sign", Some("*")),
        '\u{2026}' => ("ellipsis", Some("..")),
        _ => ("", None),
    };
    let code = format!("U+{:04X}", c as u32);
    let what = if name.is_empty() {
        format!("the character `{c}` ({code})")
    } else {
        format!("the character `{c}` ({code}, {name})")
    };
    match instead {
        Some(w) => format!("{what} is not part of the language: write {w} instead"),
        None => format!(
            "{what} is not part of the language: outside strings and comments a study is plain ASCII"
        ),
    }
}

/// The line of the last `{` still open at byte `pos` (outside strings and comments).
fn unclosed_brace_line(source: &str, pos: usize) -> Option<usize> {
    let mut open: Vec<usize> = Vec::new();
    let mut in_string = false;
    let mut in_comment = false;
    let bytes = source.as_bytes();
    let mut i = 0;
    while i < pos.min(bytes.len()) {
        let c = bytes[i];
        if in_comment {
            in_comment = c != b'\n';
        } else if in_string {
            if c == b'\\' {
                i += 1;
            } else if c == b'"' {
                in_string = false;
            }
        } else {
            match c {
                b'"' => in_string = true,
                b'#' => in_comment = true,
                b'/' if bytes.get(i + 1) == Some(&b'/') => in_comment = true,
                b'{' => open.push(i),
                b'}' => {
                    open.pop();
                }
                _ => {}
            }
        }
        i += 1;
    }
    let at = *open.last()?;
    // Only blame the brace when the error is on a later line.
    let line = source[..at].matches('\n').count() + 1;
    let err_line = source[..pos.min(source.len())].matches('\n').count() + 1;
    (err_line > line).then_some(line)
}

fn describe(rule: Rule) -> &'static str {
    match rule {
        Rule::block
        | Rule::item
        | Rule::sweep
        | Rule::output
        | Rule::claim
        | Rule::calibrate
        | Rule::candidate => "an item (block, sweep, output, claim, calibrate or candidate)",
        Rule::calibrate_fit => "`fit PATH in [LOW, HIGH]` or a field",
        Rule::ident | Rule::path => "a name",
        Rule::every => "`*`",
        Rule::body => "`{`",
        Rule::field => "a field or `}`",
        Rule::quantity
        | Rule::number
        | Rule::vector
        | Rule::list
        | Rule::range
        | Rule::string
        | Rule::boolean => "a value",
        Rule::unit => "a unit",
        Rule::claim_for | Rule::claim_check => "`for`, `check` or a field",
        Rule::claim_across | Rule::claim_summary | Rule::claim_expect => {
            "`across`, `summarize`, `expect`, `for`, `check` or a field"
        }
        Rule::expect_count | Rule::expect_stat => {
            "an expectation (`at least 10 of 14`, `at least 70%`, `mean in [a, b]`)"
        }
        Rule::expr | Rule::term | Rule::metric_ref | Rule::negated => "an expression",
        Rule::cmp_in | Rule::cmp_within | Rule::cmp_op | Rule::relation => {
            "a comparison (`in [a, b]`, `within x of y`, `<`, `>`)"
        }
        Rule::add_op | Rule::mul_op => "an operator",
        Rule::ident_list => "a list of names",
        Rule::case_pattern => "a case pattern such as `ssm/walking`",
        Rule::range_step | Rule::range_count => "`step` or `count`",
        Rule::EOI => "end of file",
        _ => "something else",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_blocks_with_names_kinds_and_fields() {
        let doc = parse(
            "material cartilage = neo_hookean { G = 13.6 MPa, incompressible }\nmesh { layers = 4 }",
        )
        .unwrap();
        let Item::Block(b) = &doc.items[0] else {
            panic!()
        };
        assert_eq!(b.keyword.node, "material");
        assert_eq!(b.name.as_ref().unwrap().node, "cartilage");
        assert_eq!(b.kind.as_ref().unwrap().node, "neo_hookean");
        assert_eq!(b.fields.len(), 2);
        let Some(Spanned {
            node: Value::Quantity(q),
            ..
        }) = &b.fields[0].value
        else {
            panic!()
        };
        assert_eq!(q.number.text, "13.6");
        assert_eq!(q.unit.as_ref().unwrap().node, "MPa");
        assert!(b.fields[1].value.is_none());
        let Item::Block(m) = &doc.items[1] else {
            panic!()
        };
        assert!(m.name.is_none() && m.kind.is_none());
    }

    #[test]
    fn kind_without_name() {
        let doc = parse("variant = sphere").unwrap();
        let Item::Block(b) = &doc.items[0] else {
            panic!()
        };
        assert!(b.name.is_none());
        assert_eq!(b.kind.as_ref().unwrap().node, "sphere");
    }

    #[test]
    fn parses_vectors_ranges_lists() {
        let doc = parse(
            "load w = walking { force = (67.7, -23.6, -235.8) %BW }\nsweep material.c.G = 10 MPa .. 20 MPa step 5 MPa\nsweep x.y = [1 mm, 2 mm]",
        )
        .unwrap();
        let Item::Block(b) = &doc.items[0] else {
            panic!()
        };
        let Some(Spanned {
            node: Value::Vector(v, Some(u)),
            ..
        }) = &b.fields[0].value
        else {
            panic!()
        };
        assert_eq!(v.len(), 3);
        assert_eq!(u.node, "%BW");
        let Item::Sweep(s) = &doc.items[1] else {
            panic!()
        };
        assert_eq!(s.path.len(), 3);
        assert!(matches!(s.values.node, Value::Range(_)));
    }

    #[test]
    fn parses_claims() {
        let doc = parse(
            "claim c {\n text = \"x\"\n for L in loads\n for V in [a, b]\n check peak[V/L] / peak[ssm/L] in [1.5, 2.5]\n check area[a/b] within 30% of 3.59 MPa\n check -x[a] + 2 * y[b] >= 0 MPa\n}",
        )
        .unwrap();
        let Item::Claim(c) = &doc.items[0] else {
            panic!()
        };
        assert_eq!(c.fors.len(), 2);
        assert_eq!(c.checks.len(), 3);
        assert!(matches!(c.checks[0].lhs, Expr::Binary(_, BinOp::Div, _, _)));
        assert!(matches!(c.checks[1].comparison, ComparisonLit::Within(..)));
    }

    #[test]
    fn parses_population_claims() {
        let doc = parse(
            "claim c {\n across H in specimens\n for L in loads\n check p[m1/H/L] >= p[ssm/H/L]\n expect at least 10 of 14\n}\nclaim d {\n across H in [a, b]\n summarize p[m1/H/w] / p[ssm/H/w]\n expect mean in [1.5, 2.5]\n}\nclaim e {\n across H in specimens\n check p[m1/H/w] > 1 MPa\n expect at least 70%\n}",
        )
        .unwrap();
        let claims: Vec<&ClaimItem> = doc
            .items
            .iter()
            .filter_map(|i| match i {
                Item::Claim(c) => Some(c),
                _ => None,
            })
            .collect();
        let (c, d, e) = (claims[0], claims[1], claims[2]);
        assert_eq!((c.across.len(), c.fors.len(), c.checks.len()), (1, 1, 1));
        assert_eq!(c.across[0].var.node, "H");
        let ExpectKind::AtLeast(k, Some(n)) = &c.expects[0].kind else {
            panic!("{:?}", c.expects)
        };
        assert_eq!(
            (k.number.text.as_str(), n.number.text.as_str()),
            ("10", "14")
        );
        assert_eq!(c.expects[0].text, "at least 10 of 14");
        assert_eq!(d.summaries[0].text, "p[m1/H/w] / p[ssm/H/w]");
        let ExpectKind::Statistic(stat, ComparisonLit::In(..)) = &d.expects[0].kind else {
            panic!("{:?}", d.expects)
        };
        assert_eq!(stat.node, "mean");
        let ExpectKind::AtLeast(p, None) = &e.expects[0].kind else {
            panic!("{:?}", e.expects)
        };
        assert_eq!(p.unit.as_ref().map(|u| u.node.as_str()), Some("%"));
        // `across`, `expect` and `summarize` are keywords only in a claim
        assert!(parse("specimen across = block { expect = 1 }").is_ok());
    }

    #[test]
    fn number_then_keyword_is_not_a_unit() {
        let doc = parse("claim c { check a[b] / 2 in [1, 2] }").unwrap();
        assert_eq!(doc.items.len(), 1);
    }

    #[test]
    fn syntax_error_points_at_the_problem() {
        let err = parse("material c = neo_hookean { G = }").unwrap_err();
        assert_eq!(err.len(), 1);
        assert_eq!(err[0].span.start, 31);
        assert!(
            err[0].expected.as_deref().unwrap().contains("a value"),
            "{:?}",
            err[0]
        );
    }
}

#[cfg(test)]
mod recovery_tests {
    use super::*;

    #[test]
    fn several_syntax_errors_in_one_run() {
        let src = "study s {}\nmaterial a = elastic { E = }\nvariant v = sphere\nload l = walking { force = (1, 2, 3 }\nmesh { element_size = 1 mm }\n";
        let errs = parse(src).unwrap_err();
        assert_eq!(errs.len(), 2, "{errs:?}");
        assert_eq!(diagnostic::line_col(src, errs[0].span.start).0, 2);
        assert_eq!(diagnostic::line_col(src, errs[1].span.start).0, 4);
    }
}
