//! Diagnostics: what went wrong in a study file, where, and how to fix it.
//!
//! Every diagnostic carries the byte span it is about; rendering turns the
//! span into `file:line:col`, prints the source line and a caret under the
//! span, then the expectation and a hint. The rendered text is plain (no
//! colour) so tests can compare it exactly.

use std::fmt::Write as _;
use std::ops::Range;

/// A byte range into one source file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Default)]
pub struct Span {
    /// First byte of the span.
    pub start: usize,
    /// One past the last byte of the span.
    pub end: usize,
}

impl Span {
    /// A span covering `start..end`.
    pub fn new(start: usize, end: usize) -> Self {
        Span { start, end }
    }

    /// The byte range, for slicing the source.
    pub fn range(self) -> Range<usize> {
        self.start..self.end
    }
}

impl From<pest::Span<'_>> for Span {
    fn from(s: pest::Span<'_>) -> Self {
        Span::new(s.start(), s.end())
    }
}

/// A value together with the place in the source it came from.
#[derive(Debug, Clone, PartialEq)]
pub struct Spanned<T> {
    /// The value.
    pub node: T,
    /// Where it was written.
    pub span: Span,
}

impl<T> Spanned<T> {
    /// Wrap `node` with `span`.
    pub fn new(node: T, span: Span) -> Self {
        Spanned { node, span }
    }
}

/// One problem found in a study, with enough context to fix it.
#[derive(Debug, Clone, PartialEq)]
pub struct Diagnostic {
    /// The headline, e.g. "unknown unit `MPaa`".
    pub message: String,
    /// Where in the file.
    pub span: Span,
    /// What was expected at the span (printed under the caret).
    pub expected: Option<String>,
    /// A suggestion, e.g. "did you mean `MPa`?".
    pub hint: Option<String>,
}

impl Diagnostic {
    /// A diagnostic with only a message and a span.
    pub fn new(message: impl Into<String>, span: Span) -> Self {
        Diagnostic {
            message: message.into(),
            span,
            expected: None,
            hint: None,
        }
    }

    /// Say what was expected at the span.
    pub fn expected(mut self, expected: impl Into<String>) -> Self {
        self.expected = Some(expected.into());
        self
    }

    /// Add a hint.
    pub fn hint(mut self, hint: impl Into<String>) -> Self {
        self.hint = Some(hint.into());
        self
    }

    /// Add a hint only when there is one.
    pub fn maybe_hint(mut self, hint: Option<String>) -> Self {
        if hint.is_some() {
            self.hint = hint;
        }
        self
    }

    /// Render as plain text against the file it refers to.
    pub fn render(&self, file_name: &str, source: &str) -> String {
        self.render_in(file_name, &LineIndex::new(source))
    }

    /// [`Diagnostic::render`] with the file's lines indexed once, so that
    /// rendering many diagnostics takes time linear in their number.
    fn render_in(&self, file_name: &str, lines: &LineIndex<'_>) -> String {
        let source = lines.source;
        let start = floor_char_boundary(source, self.span.start.min(source.len()));
        let line = lines.line_of(start);
        let line_start = lines.starts[line - 1];
        let line_text = source[line_start..]
            .split('\n')
            .next()
            .unwrap_or("")
            .trim_end_matches('\r');
        let col = source[line_start..start].chars().count() + 1;
        let gutter = line.to_string().len();
        let pad = " ".repeat(gutter);
        // The caret covers the span, clipped to the line it starts on.
        let line_end = line_start + line_text.len();
        let caret_end = self.span.end.min(line_end).max(start + 1);
        let caret_len = source
            .get(start..caret_end)
            .map(|s| s.chars().count())
            .unwrap_or(1)
            .max(1);
        let mut out = String::new();
        let _ = writeln!(out, "error: {}", self.message);
        let _ = writeln!(out, "{pad}--> {file_name}:{line}:{col}");
        let _ = writeln!(out, "{pad} |");
        let _ = writeln!(out, "{line} | {line_text}");
        let _ = write!(
            out,
            "{pad} | {}{}",
            " ".repeat(col - 1),
            "^".repeat(caret_len)
        );
        if let Some(expected) = &self.expected {
            let _ = write!(out, " {expected}");
        }
        out.push('\n');
        if let Some(hint) = &self.hint {
            let _ = writeln!(out, "{pad} = hint: {hint}");
        }
        out
    }
}

/// The byte offsets where the lines of a source start.
struct LineIndex<'a> {
    source: &'a str,
    starts: Vec<usize>,
}

impl<'a> LineIndex<'a> {
    fn new(source: &'a str) -> Self {
        let starts = std::iter::once(0)
            .chain(source.match_indices('\n').map(|(i, _)| i + 1))
            .collect();
        LineIndex { source, starts }
    }

    /// The 1-based line holding byte `offset`.
    fn line_of(&self, offset: usize) -> usize {
        self.starts.partition_point(|&s| s <= offset)
    }
}

/// At most this many diagnostics are rendered; the rest are counted.
pub const MAX_RENDERED: usize = 50;

/// Render many diagnostics, separated by blank lines, with a count at the
/// end: the first [`MAX_RENDERED`] in full, then how many more there are.
pub fn render_all(diagnostics: &[Diagnostic], file_name: &str, source: &str) -> String {
    let lines = LineIndex::new(source);
    let mut out = String::new();
    for d in diagnostics.iter().take(MAX_RENDERED) {
        out.push_str(&d.render_in(file_name, &lines));
        out.push('\n');
    }
    let n = diagnostics.len();
    if n > MAX_RENDERED {
        let more = n - MAX_RENDERED;
        let _ = writeln!(
            out,
            "... and {more} more error{} (the first {MAX_RENDERED} are shown)",
            if more == 1 { "" } else { "s" }
        );
    }
    let _ = writeln!(
        out,
        "{n} error{} in {file_name}",
        if n == 1 { "" } else { "s" }
    );
    out
}

/// 1-based line and column (in characters) of byte `offset`.
pub fn line_col(source: &str, offset: usize) -> (usize, usize) {
    let offset = floor_char_boundary(source, offset.min(source.len()));
    let before = &source[..offset];
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map(|i| i + 1).unwrap_or(0);
    let col = source[line_start..offset].chars().count() + 1;
    (line, col)
}

fn floor_char_boundary(s: &str, mut i: usize) -> usize {
    while i > 0 && !s.is_char_boundary(i) {
        i -= 1;
    }
    i
}

/// The closest candidate to `word` by edit distance, if it is close enough to
/// be a plausible typo.
pub fn did_you_mean<'a>(
    word: &str,
    candidates: impl IntoIterator<Item = &'a str>,
) -> Option<String> {
    let mut best: Option<(usize, &str)> = None;
    for c in candidates {
        let d = edit_distance(&word.to_lowercase(), &c.to_lowercase());
        if best.is_none_or(|(bd, _)| d < bd) {
            best = Some((d, c));
        }
    }
    let (d, c) = best?;
    let limit = (word.chars().count().max(c.chars().count()) / 3).max(1);
    (d <= limit).then(|| format!("did you mean `{c}`?"))
}

/// Levenshtein distance between two strings, in characters.
pub fn edit_distance(a: &str, b: &str) -> usize {
    let a: Vec<char> = a.chars().collect();
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    let mut cur = vec![0; b.len() + 1];
    for i in 1..=a.len() {
        cur[0] = i;
        for j in 1..=b.len() {
            let cost = usize::from(a[i - 1] != b[j - 1]);
            cur[j] = (prev[j] + 1).min(cur[j - 1] + 1).min(prev[j - 1] + cost);
        }
        std::mem::swap(&mut prev, &mut cur);
    }
    prev[b.len()]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn renders_caret_under_span() {
        let src = "a = 1\nmaterial x = neo_hookan\n";
        let start = src.find("neo_hookan").unwrap();
        let d = Diagnostic::new(
            "unknown material kind `neo_hookan`",
            Span::new(start, start + 10),
        )
        .expected("expected one of: neo_hookean, elastic, rigid")
        .hint("did you mean `neo_hookean`?");
        let text = d.render("x.study", src);
        assert_eq!(
            text,
            "error: unknown material kind `neo_hookan`\n --> x.study:2:14\n  |\n2 | material x = neo_hookan\n  |              ^^^^^^^^^^ expected one of: neo_hookean, elastic, rigid\n  = hint: did you mean `neo_hookean`?\n"
        );
    }

    #[test]
    fn many_diagnostics_render_the_first_fifty_and_count_the_rest() {
        let src = "x\n".repeat(200_000);
        let diags: Vec<Diagnostic> = (0..200_000)
            .map(|i| Diagnostic::new("bad", Span::new(2 * i, 2 * i + 1)))
            .collect();
        let text = render_all(&diags, "f.study", &src);
        assert_eq!(text.matches("error: bad").count(), 50);
        assert!(text.contains("\n50 | x\n"), "the 50th is on line 50");
        assert!(text.ends_with(
            "... and 199950 more errors (the first 50 are shown)\n200000 errors in f.study\n"
        ));
    }

    #[test]
    fn line_col_counts_characters() {
        assert_eq!(line_col("ab\ncd", 4), (2, 2));
        assert_eq!(line_col("µm x", 3), (1, 3));
    }

    #[test]
    fn suggestions() {
        assert_eq!(
            did_you_mean("MPaa", ["Pa", "MPa", "GPa"]).as_deref(),
            Some("did you mean `MPa`?")
        );
        assert_eq!(did_you_mean("zzzzzz", ["MPa", "GPa"]), None);
        assert_eq!(edit_distance("kitten", "sitting"), 3);
    }
}
