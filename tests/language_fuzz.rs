//! No input may panic the checker: random text, and valid studies mutated by
//! deleting, duplicating and splicing pieces, all come back as a study or as
//! diagnostics whose spans lie inside the source and render.

use arthro::language::diagnostic::render_all;
use arthro::study::check_source;
use proptest::prelude::*;

const STUDY: &str = include_str!("../studies/anderson2010_hip.study");

const TOKENS: &[&str] = &[
    "{", "}", "[", "]", "(", ")", "=", ",", "..", "step", "count", "%BW", "%", "MPa", "mm", "deg",
    "\"", "claim", "check", "for", "in", "within", "of", "sweep", "output", "material", "-",
    "1e999", "0", "-0", "é", "\n", "#", "/", "*", "<=", "ssm", "L",
];

/// The count of cases per property: `ARTHRO_FUZZ_CASES` (README,
/// "Reliability"), else `default`.
fn cases(default: u32) -> u32 {
    std::env::var("ARTHRO_FUZZ_CASES")
        .ok()
        .and_then(|s| s.trim().parse().ok())
        .unwrap_or(default)
}

fn exercise(source: &str) {
    match check_source(source) {
        Ok(study) => {
            arthro::study::expand(&study).expect("a checked study expands");
        }
        Err(diags) => {
            assert!(!diags.is_empty());
            for d in &diags {
                assert!(
                    d.span.start <= d.span.end && d.span.end <= source.len() + 1,
                    "span {:?} outside source",
                    d.span
                );
            }
            let text = render_all(&diags, "fuzz.study", source);
            assert!(text.contains("fuzz.study:"));
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(1500), .. ProptestConfig::default() })]

    #[test]
    fn random_text_never_panics(s in "\\PC{0,200}") {
        exercise(&s);
    }

    #[test]
    fn mutated_studies_never_panic(
        edits in proptest::collection::vec((0usize..STUDY.len(), 0usize..40, 0usize..TOKENS.len(), 0u8..3), 1..6)
    ) {
        let mut s = STUDY.to_string();
        for (at, len, tok, kind) in edits {
            let mut at = at.min(s.len());
            while !s.is_char_boundary(at) { at -= 1; }
            let mut end = (at + len).min(s.len());
            while !s.is_char_boundary(end) { end -= 1; }
            match kind {
                0 => s.replace_range(at..end, ""),
                1 => s.insert_str(at, TOKENS[tok]),
                _ => {
                    let piece = s[at..end].to_string();
                    s.insert_str(end, &piece);
                }
            }
        }
        exercise(&s);
    }
}
