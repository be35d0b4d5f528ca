//! Measurement files: every problem reported with file:line:col, several at
//! once, units checked against the metric's dimension.

use arthro::diagnosis::measured::{parse_csv, parse_json};
use std::path::Path;

#[test]
fn json_reads_scalars_and_maps_in_si() {
    let src = r#"{ "cases": {
  "intact/flex0": {
    "scalars": { "sensor_contact_area": { "value": 412, "unit": "mm^2" },
                 "sensor_peak_pressure": { "value": 3.5, "unit": "MPa" } },
    "map": { "rows": 2, "cols": 3, "pitch": { "value": 1.27, "unit": "mm" },
             "unit": "MPa", "values": [[0, 1, 2], [3, 4, 5]] }
  }
} }"#;
    let m = parse_json("m.json", src, Path::new(".")).unwrap();
    let c = &m.cases["intact/flex0"];
    assert!((c.scalars["sensor_contact_area"] - 412e-6).abs() < 1e-15);
    assert!((c.scalars["sensor_peak_pressure"] - 3.5e6).abs() < 1e-6);
    let map = c.map.as_ref().unwrap();
    assert_eq!((map.rows, map.cols), (2, 3));
    assert!((map.pitch - 1.27e-3).abs() < 1e-15);
    assert_eq!(map.values[5], 5e6);
}

#[test]
fn json_collects_every_error_with_line_and_column() {
    let src = r#"{ "cases": {
  "intact/flex0": {
    "scalars": { "sensor_contact_area": { "value": 412 },
                 "sensor_contact_aera": { "value": 1, "unit": "mm^2" },
                 "sensor_peak_pressure": { "value": 3.5, "unit": "mm" } },
    "map": { "rows": 2, "cols": 3, "pitch": { "value": 1.27, "unit": "mm" },
             "unit": "MPa", "values": [[0, 1, 2], [3, 4]] }
  }
} }"#;
    let e = parse_json("m.json", src, Path::new(".")).unwrap_err();
    let text = e.to_string();
    assert_eq!(e.0.len(), 4, "{text}");
    assert!(
        text.contains("m.json:3:18: error: sensor_contact_area: missing unit"),
        "{text}"
    );
    assert!(text.contains("hint: add \"unit\""), "{text}");
    assert!(
        text.contains("m.json:4:18: error: unknown metric `sensor_contact_aera`"),
        "{text}"
    );
    assert!(
        text.contains("did you mean `sensor_contact_area`?"),
        "{text}"
    );
    assert!(
        text.contains(
            "m.json:5:18: error: sensor_peak_pressure: unit `mm` is a length, expected a pressure"
        ),
        "{text}"
    );
    assert!(
        text.contains("m.json:7:29: error: map: row 1 has 2 values, expected cols = 3"),
        "{text}"
    );
}

#[test]
fn json_syntax_errors_point_at_the_place() {
    let e = parse_json(
        "bad.json",
        "{ \"cases\": {\n  \"a\": [1, }\n}",
        Path::new("."),
    )
    .unwrap_err();
    assert_eq!(e.0.len(), 1);
    assert_eq!((e.0[0].line, e.0[0].col), (2, 12), "{}", e);
}

#[test]
fn unknown_case_and_wrong_grid_are_reported_against_the_study() {
    let src = r#"{ "cases": {
  "intact/flx0": { "scalars": { "sensor_force": { "value": 480, "unit": "N" } } },
  "defect/flex0": { "map": { "rows": 2, "cols": 2, "pitch": { "value": 1.27, "unit": "mm" },
                             "unit": "kPa", "values": [1, 2, 3, 4] } }
} }"#;
    let m = parse_json("m.json", src, Path::new(".")).unwrap();
    let names = vec!["intact/flex0".to_string(), "defect/flex0".to_string()];
    let e = m
        .check_against(&names, Some((29, 58, 1.27e-3)))
        .unwrap_err();
    let text = e.to_string();
    assert_eq!(e.0.len(), 2, "{text}");
    assert!(
        text.contains("m.json:2:3: error: unknown case `intact/flx0`"),
        "{text}"
    );
    assert!(text.contains("did you mean `intact/flex0`?"), "{text}");
    assert!(text.contains("m.json:3:3: error: case `defect/flex0`: map is 2 × 2 sensels, the study's sensor is 29 × 58"), "{text}");
}

#[test]
fn csv_scalars_with_units_and_errors() {
    let ok = "case,metric,value,unit\nintact/flex0,sensor_contact_area,412,mm^2\nintact/flex0,sensor_force,0.49,kN\n";
    let m = parse_csv("s.csv", ok).unwrap();
    assert!((m.cases["intact/flex0"].scalars["sensor_force"] - 490.0).abs() < 1e-9);
    let bad = "case,metric,value,unit\nintact/flex0,sensor_contact_area,412,\nintact/flex0,peak,3,MPa\nintact/flex0,sensor_force,x,N\n";
    let e = parse_csv("s.csv", bad).unwrap_err();
    let text = e.to_string();
    assert_eq!(e.0.len(), 3, "{text}");
    assert!(
        text.contains("s.csv:2:38: error: sensor_contact_area: missing unit"),
        "{text}"
    );
    assert!(
        text.contains("s.csv:3:14: error: unknown metric `peak`"),
        "{text}"
    );
    assert!(
        text.contains("s.csv:4:27: error: `x` is not a number"),
        "{text}"
    );
    let e = parse_csv("s.csv", "name,value\n").unwrap_err();
    assert!(
        e.to_string()
            .contains("s.csv:1:1: error: expected the header"),
        "{e}"
    );
}

#[test]
fn iscan_maps_are_read_relative_to_the_data_file() {
    let dir = tempfile::tempdir().unwrap();
    let iscan =
        "ROWS 2\nCOLS 2\nROW_SPACING 1.27 mm\nCOL_SPACING 1.27 mm\nUNITS MPa\nFrame 1\n0,1\n2,3\n";
    std::fs::write(dir.path().join("f.csv"), iscan).unwrap();
    let src = r#"{ "cases": { "a": { "iscan": "f.csv", "frame": 1 } } }"#;
    let m = parse_json("m.json", src, dir.path()).unwrap();
    assert_eq!(
        m.cases["a"].map.as_ref().unwrap().values,
        vec![0.0, 1e6, 2e6, 3e6]
    );
    let src = r#"{ "cases": { "a": { "iscan": "f.csv", "frame": 7 } } }"#;
    let e = parse_json("m.json", src, dir.path()).unwrap_err();
    assert!(e.to_string().contains("no frame 7"), "{e}");
}
