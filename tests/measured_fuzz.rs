//! No measurement file may panic the reader: random text, and valid JSON
//! and CSV data sets mutated by deleting, duplicating and splicing pieces,
//! all come back as measurements with finite SI values or as errors whose
//! line and column lie inside the file.
//!
//! Cases per property: 1500 (about a second in all);
//! `ARTHRO_FUZZ_CASES=N` sets another count (README, "Reliability").

use arthro::diagnosis::measured::{Measured, MeasuredErrors, parse_csv, parse_json};
use proptest::prelude::*;

const JSON: &str = r#"{ "cases": {
  "intact/flex0": {
    "scalars": { "sensor_contact_area": { "value": 412, "unit": "mm^2" },
                 "sensor_peak_pressure": { "value": 3.5, "unit": "MPa" } },
    "map": { "rows": 2, "cols": 3, "pitch": { "value": 1.27, "unit": "mm" },
             "unit": "MPa", "values": [[0, 1, 2], [3, 4, 5]] }
  },
  "defect/flex30": {
    "scalars": { "sensor_force": { "value": 0.49, "unit": "kN" } }
  }
} }"#;

const CSV: &str = "case,metric,value,unit\nintact/flex0,sensor_contact_area,412,mm^2\nintact/flex0,sensor_force,0.49,kN\ndefect/flex30,sensor_peak_pressure,3.5,MPa\n";

const TOKENS: &[&str] = &[
    "{",
    "}",
    "[",
    "]",
    ":",
    ",",
    "\"",
    "\\",
    "\n",
    "value",
    "unit",
    "cases",
    "map",
    "rows",
    "cols",
    "pitch",
    "values",
    "scalars",
    "MPa",
    "mm",
    "mm^2",
    "kN",
    "%",
    "-",
    "1e999",
    "0",
    "-0",
    "NaN",
    "1e-320",
    "18446744073709551616",
    "é",
    "\u{FEFF}",
    "null",
    "true",
    "case",
    "metric",
];

/// The count of cases per property: `ARTHRO_FUZZ_CASES`, else `default`.
fn cases(default: u32) -> u32 {
    std::env::var("ARTHRO_FUZZ_CASES")
        .ok()
        .and_then(|s| s.trim().parse().ok())
        .unwrap_or(default)
}

fn check(src: &str, got: Result<Measured, MeasuredErrors>) {
    match got {
        Ok(m) => {
            for c in m.cases.values() {
                assert!(c.scalars.values().all(|v| v.is_finite()), "{src}");
                if let Some(map) = &c.map {
                    assert!(map.values.iter().all(|v| v.is_finite()), "{src}");
                    assert_eq!(map.values.len(), map.rows * map.cols);
                    assert!(map.pitch.is_finite() && map.pitch > 0.0, "{src}");
                }
            }
        }
        Err(e) => {
            assert!(!e.0.is_empty());
            let lines = src.split('\n').count();
            for x in &e.0 {
                assert!(
                    x.line >= 1 && x.line <= lines + 1,
                    "line {} of {lines}",
                    x.line
                );
                assert!(x.col >= 1);
            }
            assert!(e.to_string().contains(": error: "));
        }
    }
}

fn mutate(base: &str, edits: &[(usize, usize, usize, u8)]) -> String {
    let mut s = base.to_string();
    for &(at, len, tok, kind) in edits {
        let mut at = at.min(s.len());
        while !s.is_char_boundary(at) {
            at -= 1;
        }
        let mut end = (at + len).min(s.len());
        while !s.is_char_boundary(end) {
            end -= 1;
        }
        match kind {
            0 => s.replace_range(at..end, ""),
            1 => s.insert_str(at, TOKENS[tok]),
            _ => {
                let piece = s[at..end].to_string();
                s.insert_str(end, &piece);
            }
        }
    }
    s
}

fn edits(len: usize) -> impl Strategy<Value = Vec<(usize, usize, usize, u8)>> {
    proptest::collection::vec((0..len, 0usize..40, 0..TOKENS.len(), 0u8..3), 1..6)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(1500), .. ProptestConfig::default() })]

    #[test]
    fn random_text_never_panics_the_readers(s in "\\PC{0,200}") {
        let dir = std::env::temp_dir();
        check(&s, parse_json("fuzz.json", &s, &dir));
        check(&s, parse_csv("fuzz.csv", &s));
    }

    #[test]
    fn mutated_json_data_sets_never_panic(e in edits(JSON.len())) {
        let s = mutate(JSON, &e);
        check(&s, parse_json("fuzz.json", &s, &std::env::temp_dir()));
    }

    #[test]
    fn mutated_csv_data_sets_never_panic(e in edits(CSV.len())) {
        let s = mutate(CSV, &e);
        check(&s, parse_csv("fuzz.csv", &s));
    }
}

#[test]
fn the_unmutated_data_sets_read() {
    assert_eq!(
        parse_json("m.json", JSON, &std::env::temp_dir())
            .unwrap()
            .cases
            .len(),
        2
    );
    assert_eq!(parse_csv("m.csv", CSV).unwrap().cases.len(), 2);
}
