//! Measurements as input to a diagnosis: a JSON data set or a CSV of
//! scalars, keyed by case name, with units on every number.
//!
//! # JSON
//! ```json
//! { "cases": {
//!     "intact/flex0": {
//!       "scalars": { "sensor_contact_area": { "value": 329.0, "unit": "mm^2" } },
//!       "map": { "rows": 29, "cols": 58, "pitch": { "value": 1.27, "unit": "mm" },
//!                "origin": { "value": [-36.8, -18.4], "unit": "mm" },
//!                "unit": "MPa", "values": [[0.0, 0.1, ...], ...] }
//!     },
//!     "defect/flex0": { "iscan": "defect_flex0.csv", "frame": 1 }
//! } }
//! ```
//! `map` values are row-major rows (or one flat list); `origin` (the outer
//! corner of sensel (0, 0), as [`crate::measure::sensor::SensorSpec`]) and
//! `rotation` (with an angle unit) are optional: without them the study's
//! nominal sensor placement is assumed. `iscan` names a Tekscan I-Scan ASCII
//! export relative to the data file (its frame `frame`, default the first).
//! Metric names are those of the language ([`crate::measure::METRICS`]);
//! the unit must have the metric's dimension.
//!
//! # CSV
//! `case,metric,value,unit` with that header line; one scalar per line.
//!
//! Every problem is reported with `file:line:col`, what was expected and a
//! hint, and all problems of a file are collected before failing.

use crate::language::diagnostic::did_you_mean;
use crate::measure::iscan::read_iscan;
use crate::study::units::{Dimension, to_si, unit_dimension};
use serde_json::Value;
use std::collections::BTreeMap;
use std::fmt;
use std::path::Path;

/// One problem in a measurement file.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{file}:{line}:{col}: error: {message}{}", hint.as_ref().map(|h| format!("\n  hint: {h}")).unwrap_or_default())]
pub struct MeasuredError {
    /// The file, as given.
    pub file: String,
    /// 1-based line.
    pub line: usize,
    /// 1-based column.
    pub col: usize,
    /// What is wrong and what was expected.
    pub message: String,
    /// How to fix it.
    pub hint: Option<String>,
}

/// Every problem found in a measurement file (at least one).
#[derive(Debug, Clone, PartialEq)]
pub struct MeasuredErrors(pub Vec<MeasuredError>);

impl fmt::Display for MeasuredErrors {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, e) in self.0.iter().enumerate() {
            if i > 0 {
                writeln!(f)?;
            }
            write!(f, "{e}")?;
        }
        Ok(())
    }
}

impl std::error::Error for MeasuredErrors {}

/// A measured pressure map on a sensor grid (SI).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MeasuredMap {
    /// Sensel rows.
    pub rows: usize,
    /// Sensel columns.
    pub cols: usize,
    /// Pitch, m.
    pub pitch: f64,
    /// Outer corner of sensel (0, 0), m; `None`: the nominal placement.
    pub origin: Option<[f64; 2]>,
    /// Grid rotation, rad; `None`: the nominal one.
    pub rotation: Option<f64>,
    /// Pressure, Pa, row-major.
    pub values: Vec<f64>,
}

/// The measurements of one case.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct MeasuredCase {
    /// Scalars by metric name, SI.
    pub scalars: BTreeMap<String, f64>,
    /// The pressure map, if measured.
    pub map: Option<MeasuredMap>,
    /// `(line, col)` of the case key in its file, for later errors.
    #[serde(skip)]
    pub at: (usize, usize),
}

/// A measurement data set keyed by case name.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Measured {
    /// The file it was read from.
    pub file: String,
    /// Cases by name.
    pub cases: BTreeMap<String, MeasuredCase>,
}

/// 1-based (line, col, in characters) of byte offset `at` in `src`.
fn line_col(src: &str, at: usize) -> (usize, usize) {
    let mut at = at.min(src.len());
    while !src.is_char_boundary(at) {
        at -= 1;
    }
    let before = &src[..at];
    let line = before.matches('\n').count() + 1;
    let start = before.rfind('\n').map_or(0, |i| i + 1);
    (line, before[start..].chars().count() + 1)
}

/// Byte offset of the JSON key `key` (as `"key"` followed by `:`) at or
/// after `from`; `from` itself when not found.
fn find_key(src: &str, from: usize, key: &str) -> usize {
    let pat = format!("\"{key}\"");
    let mut start = from;
    while let Some(i) = src.get(start..).and_then(|s| s.find(&pat)) {
        let at = start + i;
        let rest = src[at + pat.len()..].trim_start();
        if rest.starts_with(':') {
            return at;
        }
        start = at + pat.len();
    }
    from
}

struct Ctx<'a> {
    file: &'a str,
    src: &'a str,
    errors: Vec<MeasuredError>,
}

impl Ctx<'_> {
    fn err(&mut self, at: usize, message: impl Into<String>, hint: Option<String>) {
        let (line, col) = line_col(self.src, at);
        self.errors.push(MeasuredError {
            file: self.file.to_string(),
            line,
            col,
            message: message.into(),
            hint,
        });
    }

    /// A `{ "value": v, "unit": u }` quantity of dimension `dim`, SI.
    fn quantity(&mut self, v: &Value, at: usize, what: &str, dim: Dimension) -> Option<f64> {
        let example = dim.example_units();
        let Some(obj) = v.as_object() else {
            self.err(
                at,
                format!("{what}: expected an object {{\"value\": <number>, \"unit\": \"…\"}}"),
                Some(format!(
                    "units are required; {} is in {example}",
                    dim.name()
                )),
            );
            return None;
        };
        let Some(num) = obj.get("value").and_then(Value::as_f64) else {
            self.err(at, format!("{what}: `value` must be a number"), None);
            return None;
        };
        self.with_unit(num, obj.get("unit"), at, what, dim)
    }

    fn with_unit(
        &mut self,
        num: f64,
        unit: Option<&Value>,
        at: usize,
        what: &str,
        dim: Dimension,
    ) -> Option<f64> {
        let example = dim.example_units();
        let Some(unit) = unit.and_then(Value::as_str) else {
            self.err(
                at,
                format!("{what}: missing unit"),
                Some(format!("add \"unit\": one of {example}")),
            );
            return None;
        };
        let unit_dim = unit_dimension(unit).or(if unit.is_empty() {
            Some(Dimension::NONE)
        } else {
            None
        });
        match unit_dim {
            None => {
                let hint = did_you_mean(unit, crate::study::units::unit_names())
                    .unwrap_or(format!("{} is in {example}", dim.name()));
                self.err(at, format!("{what}: unknown unit `{unit}`"), Some(hint));
                None
            }
            Some(d) if d != dim => {
                self.err(
                    at,
                    format!(
                        "{what}: unit `{unit}` is {}, expected {}",
                        d.name(),
                        dim.name()
                    ),
                    Some(format!("use one of {example}")),
                );
                None
            }
            Some(_) => {
                let unit = (!unit.is_empty()).then_some(unit);
                match to_si(&format!("{num:e}"), unit, None) {
                    Ok((v, _)) if v.is_finite() => Some(v),
                    _ => {
                        self.err(at, format!("{what}: `{num}` is not a finite number"), None);
                        None
                    }
                }
            }
        }
    }
}

fn metric_dim(name: &str) -> Option<Dimension> {
    crate::measure::metric(name).map(|m| m.dim)
}

/// Read a measurement data set: `.json` (module docs) or `.csv` scalars.
pub fn read_measured(path: &Path) -> Result<Measured, MeasuredErrors> {
    let file = path.display().to_string();
    let src = std::fs::read_to_string(path).map_err(|e| {
        MeasuredErrors(vec![MeasuredError {
            file: file.clone(),
            line: 1,
            col: 1,
            message: format!("cannot read the file: {e}"),
            hint: None,
        }])
    })?;
    let dir = path.parent().unwrap_or(Path::new("."));
    if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("csv"))
    {
        parse_csv(&file, &src)
    } else {
        parse_json(&file, &src, dir)
    }
}

/// Parse a JSON data set (`dir`: where relative I-Scan paths start).
pub fn parse_json(file: &str, src: &str, dir: &Path) -> Result<Measured, MeasuredErrors> {
    let mut cx = Ctx {
        file,
        src,
        errors: Vec::new(),
    };
    let root: Value = match serde_json::from_str(src) {
        Ok(v) => v,
        Err(e) => {
            return Err(MeasuredErrors(vec![MeasuredError {
                file: file.to_string(),
                line: e.line().max(1),
                col: e.column().max(1),
                message: format!("invalid JSON: {e}"),
                hint: Some("the file must be one JSON object {\"cases\": {…}}".into()),
            }]));
        }
    };
    let Some(cases) = root.get("cases").and_then(Value::as_object) else {
        cx.err(
            0,
            "expected a top-level object with a `cases` object",
            Some("write {\"cases\": {\"<case name>\": {…}}}".into()),
        );
        return Err(MeasuredErrors(cx.errors));
    };
    let cases_at = find_key(src, 0, "cases");
    let mut out = Measured {
        file: file.to_string(),
        cases: BTreeMap::new(),
    };
    for (name, body) in cases {
        let at = find_key(src, cases_at, name);
        let mut case = MeasuredCase {
            at: line_col(src, at),
            ..MeasuredCase::default()
        };
        let Some(obj) = body.as_object() else {
            cx.err(at, format!("case `{name}`: expected an object"), None);
            continue;
        };
        for key in obj.keys() {
            if !["scalars", "map", "iscan", "frame", "origin", "rotation"].contains(&key.as_str()) {
                let hint = did_you_mean(
                    key,
                    ["scalars", "map", "iscan", "frame", "origin", "rotation"],
                );
                cx.err(
                    find_key(src, at, key),
                    format!("case `{name}`: unknown key `{key}`"),
                    hint,
                );
            }
        }
        if let Some(sc) = obj.get("scalars") {
            let s_at = find_key(src, at, "scalars");
            match sc.as_object() {
                None => cx.err(s_at, "`scalars` must be an object of metrics", None),
                Some(sc) => {
                    for (metric, q) in sc {
                        let m_at = find_key(src, s_at, metric);
                        let Some(dim) = metric_dim(metric) else {
                            let hint = did_you_mean(
                                metric,
                                crate::measure::METRICS.iter().map(|m| m.name),
                            );
                            cx.err(m_at, format!("unknown metric `{metric}`"), hint);
                            continue;
                        };
                        if let Some(v) = cx.quantity(q, m_at, metric, dim) {
                            case.scalars.insert(metric.clone(), v);
                        }
                    }
                }
            }
        }
        if obj.contains_key("map") && obj.contains_key("iscan") {
            cx.err(
                at,
                format!("case `{name}`: give either `map` or `iscan`, not both"),
                None,
            );
        } else if let Some(m) = obj.get("map") {
            let m_at = find_key(src, at, "map");
            case.map = parse_map(&mut cx, m, m_at);
        } else if let Some(p) = obj.get("iscan") {
            let i_at = find_key(src, at, "iscan");
            case.map = read_iscan_map(&mut cx, p, obj.get("frame"), i_at, dir);
        }
        if let Some(map) = case.map.as_mut() {
            if let Some(o) = obj.get("origin") {
                let o_at = find_key(src, at, "origin");
                map.origin = parse_origin(&mut cx, o, o_at);
            }
            if let Some(r) = obj.get("rotation") {
                let r_at = find_key(src, at, "rotation");
                map.rotation = cx.quantity(r, r_at, "rotation", Dimension::ANGLE);
            }
        }
        out.cases.insert(name.clone(), case);
    }
    finish(out, cx.errors)
}

/// The data set, or every error in file order.
fn finish(out: Measured, mut errors: Vec<MeasuredError>) -> Result<Measured, MeasuredErrors> {
    if errors.is_empty() {
        Ok(out)
    } else {
        errors.sort_by_key(|e| (e.line, e.col));
        Err(MeasuredErrors(errors))
    }
}

fn parse_origin(cx: &mut Ctx<'_>, v: &Value, at: usize) -> Option<[f64; 2]> {
    let arr = v.get("value").and_then(Value::as_array);
    let xy: Option<Vec<f64>> = arr.map(|a| a.iter().filter_map(Value::as_f64).collect());
    match xy {
        Some(xy) if xy.len() == 2 => {
            let x = cx.with_unit(xy[0], v.get("unit"), at, "origin", Dimension::LENGTH)?;
            let y = cx.with_unit(xy[1], v.get("unit"), at, "origin", Dimension::LENGTH)?;
            Some([x, y])
        }
        _ => {
            cx.err(
                at,
                "origin: expected {\"value\": [x, y], \"unit\": \"mm\"}",
                None,
            );
            None
        }
    }
}

fn parse_map(cx: &mut Ctx<'_>, v: &Value, at: usize) -> Option<MeasuredMap> {
    let obj = v.as_object().or_else(|| {
        cx.err(at, "`map` must be an object", None);
        None
    })?;
    let count = |k: &str| obj.get(k).and_then(Value::as_u64).filter(|&n| n > 0);
    let (Some(rows), Some(cols)) = (count("rows"), count("cols")) else {
        cx.err(at, "map: `rows` and `cols` must be positive integers", None);
        return None;
    };
    let (rows, cols) = (rows as usize, cols as usize);
    let pitch = match obj.get("pitch") {
        Some(p) => cx.quantity(
            p,
            find_key(cx.src, at, "pitch"),
            "map pitch",
            Dimension::LENGTH,
        ),
        None => {
            cx.err(
                at,
                "map: missing `pitch`",
                Some("add \"pitch\": {\"value\": 1.27, \"unit\": \"mm\"}".into()),
            );
            None
        }
    };
    let scale = match obj.get("unit").and_then(Value::as_str) {
        None => {
            cx.err(
                at,
                "map: missing pressure `unit` of the values",
                Some("add \"unit\": \"MPa\" (or Pa, kPa)".into()),
            );
            None
        }
        Some(_) => cx.with_unit(1.0, obj.get("unit"), at, "map values", Dimension::PRESSURE),
    };
    let v_at = find_key(cx.src, at, "values");
    let flat: Option<Vec<f64>> = match obj.get("values") {
        Some(Value::Array(a)) if a.iter().all(Value::is_array) => {
            if a.len() != rows {
                cx.err(
                    v_at,
                    format!("map: {} rows of values, expected rows = {rows}", a.len()),
                    None,
                );
                return None;
            }
            let mut out = Vec::with_capacity(rows * cols);
            for (r, row) in a.iter().enumerate() {
                let row = row.as_array().map(Vec::as_slice).unwrap_or_default();
                if row.len() != cols {
                    cx.err(
                        v_at,
                        format!(
                            "map: row {r} has {} values, expected cols = {cols}",
                            row.len()
                        ),
                        None,
                    );
                    return None;
                }
                out.extend(row.iter().map(|x| x.as_f64().unwrap_or(f64::NAN)));
            }
            Some(out)
        }
        Some(Value::Array(a)) => {
            if a.len() != rows * cols {
                cx.err(
                    v_at,
                    format!(
                        "map: {} values, expected rows × cols = {}",
                        a.len(),
                        rows * cols
                    ),
                    None,
                );
                return None;
            }
            Some(a.iter().map(|x| x.as_f64().unwrap_or(f64::NAN)).collect())
        }
        _ => {
            cx.err(
                at,
                "map: `values` must be a list of rows (or a flat list)",
                None,
            );
            None
        }
    };
    let flat = flat?;
    if let Some(i) = flat.iter().position(|x| !x.is_finite() || *x < 0.0) {
        cx.err(
            v_at,
            format!(
                "map: value {i} (row {}, col {}) is not a finite number ≥ 0",
                i / cols,
                i % cols
            ),
            None,
        );
        return None;
    }
    let (pitch, scale) = (pitch?, scale?);
    if pitch <= 0.0 {
        cx.err(at, "map: pitch must be > 0", None);
        return None;
    }
    Some(MeasuredMap {
        rows,
        cols,
        pitch,
        origin: None,
        rotation: None,
        values: flat.iter().map(|x| x * scale).collect(),
    })
}

fn read_iscan_map(
    cx: &mut Ctx<'_>,
    p: &Value,
    frame: Option<&Value>,
    at: usize,
    dir: &Path,
) -> Option<MeasuredMap> {
    let Some(rel) = p.as_str() else {
        cx.err(
            at,
            "`iscan` must be a path (string) to an I-Scan ASCII export",
            None,
        );
        return None;
    };
    let path = dir.join(rel);
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) => {
            cx.err(
                at,
                format!("cannot read I-Scan file {}: {e}", path.display()),
                None,
            );
            return None;
        }
    };
    let frames = match read_iscan(&text) {
        Ok(f) => f,
        Err(e) => {
            cx.err(at, format!("I-Scan file {}: {e}", path.display()), None);
            return None;
        }
    };
    let want = frame.and_then(Value::as_u64).map(|n| n as usize);
    let f = match want {
        None => frames.first(),
        Some(n) => frames.iter().find(|f| f.frame == n),
    };
    let Some(f) = f else {
        cx.err(
            at,
            format!(
                "I-Scan file {}: no frame {}",
                path.display(),
                want.unwrap_or(0)
            ),
            Some(format!(
                "frames present: {}",
                frames
                    .iter()
                    .map(|f| f.frame.to_string())
                    .collect::<Vec<_>>()
                    .join(", ")
            )),
        );
        return None;
    };
    if (f.row_spacing - f.col_spacing).abs() > 1e-9 * f.row_spacing {
        cx.err(
            at,
            "I-Scan file: row and column spacings differ (square sensels expected)",
            None,
        );
        return None;
    }
    Some(MeasuredMap {
        rows: f.rows,
        cols: f.cols,
        pitch: f.row_spacing,
        origin: None,
        rotation: None,
        values: f.values.clone(),
    })
}

/// Parse a CSV of scalars: header `case,metric,value,unit`.
pub fn parse_csv(file: &str, src: &str) -> Result<Measured, MeasuredErrors> {
    let mut cx = Ctx {
        file,
        src,
        errors: Vec::new(),
    };
    let mut out = Measured {
        file: file.to_string(),
        cases: BTreeMap::new(),
    };
    let mut offset = 0;
    let mut header = true;
    for line in src.split_inclusive('\n') {
        let start = offset;
        offset += line.len();
        let text = line.trim_end_matches(['\n', '\r']);
        if text.trim().is_empty() || text.trim_start().starts_with('#') {
            continue;
        }
        let mut fields = Vec::new();
        let mut pos = start;
        for f in text.split(',') {
            fields.push((f.trim(), pos));
            pos += f.len() + 1;
        }
        if header {
            header = false;
            let names: Vec<&str> = fields.iter().map(|f| f.0).collect();
            if names != ["case", "metric", "value", "unit"] {
                cx.err(
                    start,
                    format!("expected the header `case,metric,value,unit`, found `{text}`"),
                    Some("the first line names the four columns".into()),
                );
                return Err(MeasuredErrors(cx.errors));
            }
            continue;
        }
        if fields.len() != 4 {
            cx.err(
                start,
                format!(
                    "expected 4 comma-separated fields (case,metric,value,unit), found {}",
                    fields.len()
                ),
                None,
            );
            continue;
        }
        let (case, metric, value, unit) = (fields[0], fields[1], fields[2], fields[3]);
        let Some(dim) = metric_dim(metric.0) else {
            let hint = did_you_mean(metric.0, crate::measure::METRICS.iter().map(|m| m.name));
            cx.err(metric.1, format!("unknown metric `{}`", metric.0), hint);
            continue;
        };
        let Ok(num) = value.0.parse::<f64>() else {
            cx.err(value.1, format!("`{}` is not a number", value.0), None);
            continue;
        };
        let u = (!unit.0.is_empty()).then(|| Value::String(unit.0.to_string()));
        let Some(v) = cx.with_unit(num, u.as_ref(), unit.1, metric.0, dim) else {
            continue;
        };
        let entry = out
            .cases
            .entry(case.0.to_string())
            .or_insert_with(|| MeasuredCase {
                at: line_col(src, case.1),
                ..MeasuredCase::default()
            });
        if entry.scalars.insert(metric.0.to_string(), v).is_some() {
            cx.err(
                metric.1,
                format!("`{}` of case `{}` is given twice", metric.0, case.0),
                None,
            );
        }
    }
    finish(out, cx.errors)
}

impl Measured {
    /// Check the data set against the study's case names and the nominal
    /// sensor grid `(rows, cols, pitch m)` (`None`: the study has no
    /// sensor, so a map cannot be compared): unknown cases (with
    /// did-you-mean), wrong grid sizes or pitch. Collects every problem.
    pub fn check_against(
        &self,
        case_names: &[String],
        grid: Option<(usize, usize, f64)>,
    ) -> Result<(), MeasuredErrors> {
        let mut errors = Vec::new();
        for (name, c) in &self.cases {
            let e = |message: String, hint: Option<String>| MeasuredError {
                file: self.file.clone(),
                line: c.at.0,
                col: c.at.1,
                message,
                hint,
            };
            if !case_names.contains(name) {
                let hint = did_you_mean(name, case_names.iter().map(String::as_str))
                    .or_else(|| Some(format!("the study's cases are: {}", case_names.join(", "))));
                errors.push(e(format!("unknown case `{name}`"), hint));
                continue;
            }
            let Some(grid) = grid else {
                if c.map.is_some() {
                    errors.push(e(
                        format!("case `{name}`: a pressure map, but the study models no sensor"),
                        Some("maps are compared on knee studies' film; give scalars here".into()),
                    ));
                }
                continue;
            };
            if let Some(m) = &c.map
                && (m.rows != grid.0 || m.cols != grid.1)
            {
                errors.push(e(
                    format!(
                        "case `{name}`: map is {} × {} sensels, the study's sensor is {} × {}",
                        m.rows, m.cols, grid.0, grid.1
                    ),
                    Some("export the full sensor matrix (rows × cols of the sensor)".into()),
                ));
            } else if let Some(m) = &c.map
                && (m.pitch - grid.2).abs() > 1e-6 * grid.2
            {
                errors.push(e(
                    format!(
                        "case `{name}`: map pitch {:.4} mm, the study's sensor has {:.4} mm",
                        m.pitch * 1e3,
                        grid.2 * 1e3
                    ),
                    None,
                ));
            }
        }
        if errors.is_empty() {
            Ok(())
        } else {
            errors.sort_by_key(|e| (e.line, e.col));
            Err(MeasuredErrors(errors))
        }
    }

    /// The data set as JSON text in the module's format (SI converted to
    /// mm², N, MPa, mm), e.g. for the blind test's measurement files.
    pub fn to_json(&self) -> String {
        let mut cases = serde_json::Map::new();
        for (name, c) in &self.cases {
            let mut o = serde_json::Map::new();
            let mut sc = serde_json::Map::new();
            for (k, v) in &c.scalars {
                let dim = metric_dim(k).unwrap_or(Dimension::NONE);
                let (unit, f) = match dim {
                    d if d == Dimension::AREA => ("mm^2", 1e6),
                    d if d == Dimension::PRESSURE => ("MPa", 1e-6),
                    d if d == Dimension::FORCE => ("N", 1.0),
                    d if d == Dimension::LENGTH => ("mm", 1e3),
                    _ => ("", 1.0),
                };
                sc.insert(k.clone(), serde_json::json!({"value": v * f, "unit": unit}));
            }
            o.insert("scalars".into(), Value::Object(sc));
            if let Some(m) = &c.map {
                let rows: Vec<Vec<f64>> = m
                    .values
                    .chunks(m.cols)
                    .map(|r| r.iter().map(|v| v * 1e-6).collect())
                    .collect();
                o.insert(
                    "map".into(),
                    serde_json::json!({
                        "rows": m.rows, "cols": m.cols,
                        "pitch": {"value": m.pitch * 1e3, "unit": "mm"},
                        "unit": "MPa", "values": rows,
                    }),
                );
                if let Some(org) = m.origin {
                    o.insert(
                        "origin".into(),
                        serde_json::json!({"value": [org[0] * 1e3, org[1] * 1e3], "unit": "mm"}),
                    );
                }
            }
            cases.insert(name.clone(), Value::Object(o));
        }
        serde_json::to_string_pretty(&serde_json::json!({ "cases": cases })).unwrap_or_default()
    }
}
