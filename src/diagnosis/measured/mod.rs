//! Measurements as input to a diagnosis: a JSON data set or a CSV of
//! scalars, keyed by case name, with units on every number.
//!
//! # JSON
//! ```json
//! { "cases": {
//!     "intact/flex0": {
//!       "scalars": { "sensor_contact_area": { "value": 329.0, "unit": "mm^2" } },
//!       "map": { "rows": 29, "cols": 58, "pitch": { "value": 1.27, "unit": "mm" },
//!                "unit": "MPa", "values": [[0.0, 0.1, ...], ...] },
//!       "origin": { "value": [-36.8, -18.4], "unit": "mm" },
//!       "rotation": { "value": 1.5, "unit": "deg" }
//!     },
//!     "defect/flex0": { "iscan": "defect_flex0.asf", "frame": 1 },
//!     "pin/flex0": { "pads": {
//!       "medial":  { "iscan": "pin_flex0_medial.asf", "frame": 12,
//!                    "origin": { "value": [-41.0, -16.5], "unit": "mm" } },
//!       "lateral": { "iscan": "pin_flex0_lateral.asf", "frame": 12 }
//!     } }
//! } }
//! ```
//! A case's film reading is either one grid (`map` or `iscan`, for a
//! study whose film has one pad) or one entry per pad under `pads`, named
//! as the study's pads (for a film of several pads, e.g. a Tekscan 4000's
//! `medial` and `lateral`). Each reading is a `map` (values as row-major
//! rows or one flat list) or an `iscan` Tekscan I-Scan ASCII export named
//! relative to the data file, with `frame` the frame to read (required
//! when the export holds several frames and the study's `sensor` block
//! sets no `frame`).
//!
//! **Placement** (`origin`: the outer corner of sensel (0, 0), as
//! [`crate::measure::sensor::SensorSpec`]; `rotation`: of the grid's
//! column axis, with an angle unit) describes where the film lay, so it is
//! written next to the reading it places (beside `map`/`iscan`), never
//! inside `map`: a `map` holds the matrix as exported, which carries no
//! placement (an I-Scan export has none either), and an `origin` inside
//! it is refused with a hint. Without placement the study's nominal pad
//! placement is assumed; either way the diagnosis fits each pad's
//! registration.
//! Metric names are those of the language ([`crate::measure::METRICS`]);
//! the unit must have the metric's dimension.
//!
//! # CSV
//! `case,metric,value,unit` with that header line; one scalar per line.
//!
//! Every problem is reported with `file:line:col` (of the data file, or
//! of the I-Scan export for a problem inside one), what was expected and
//! a hint, and all problems of a file are collected before failing.

use crate::language::diagnostic::did_you_mean;
use crate::measure::film::Film;
use crate::measure::iscan::{IscanExport, read_iscan_export};
use crate::study::units::{Dimension, to_si, unit_dimension};
use serde_json::Value;
use std::collections::BTreeMap;
use std::fmt;
use std::path::Path;

mod check;
mod csv;
mod iscan;
mod json;

pub use csv::parse_csv;
use iscan::read_iscan_map;
pub use json::{parse_json, parse_json_at};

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
    /// The pressure map of a one-pad film, if measured (`map`/`iscan`).
    pub map: Option<MeasuredMap>,
    /// The readings of a film's pads (`pads`), in file order.
    #[serde(default)]
    pub pads: Vec<MeasuredPad>,
    /// `(line, col)` of the case key in its file, for later errors.
    #[serde(skip)]
    pub at: (usize, usize),
}

/// The reading of one pad of a film.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MeasuredPad {
    /// The pad's name (a pad of the study's film).
    pub name: String,
    /// Its map.
    pub map: MeasuredMap,
    /// Where the reading's grid is stated, for later errors: the data file
    /// and the pad key, or the I-Scan export and its `ROWS` line.
    #[serde(skip)]
    pub at: Location,
}

/// A position in a file (1-based line and column).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Location {
    /// The file.
    pub file: String,
    /// Line.
    pub line: usize,
    /// Column.
    pub col: usize,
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
    /// The frame of an I-Scan export whose entry names none.
    frame: Option<usize>,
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
    read_measured_at(path, None)
}

/// [`read_measured`], reading I-Scan exports at `frame` where the data
/// file names no frame (the study's `sensor { frame = N }`).
pub fn read_measured_at(path: &Path, frame: Option<usize>) -> Result<Measured, MeasuredErrors> {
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
        parse_json_at(&file, &src, dir, frame)
    }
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

/// Most sensels a measured map may have (a hostile file cannot make the
/// reader allocate more).
pub const MAX_MAP_SENSELS: usize = 1 << 24;
