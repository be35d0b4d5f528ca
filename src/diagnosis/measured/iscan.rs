//! A Tekscan I-Scan ASCII export as a measured map: the frame chosen, the
//! export's units and grid checked, problems located in the export.

use super::*;

#[allow(clippy::too_many_arguments)]
pub(super) fn read_iscan_map(
    cx: &mut Ctx<'_>,
    p: &Value,
    frame: Option<&Value>,
    at: usize,
    f_at: usize,
    what: &str,
    dir: &Path,
) -> Option<(MeasuredMap, Location)> {
    let Some(rel) = p.as_str() else {
        cx.err(
            at,
            format!("{what}: `iscan` must be a path (string) to an I-Scan ASCII export"),
            None,
        );
        return None;
    };
    let want = match frame {
        None => cx.frame,
        Some(v) => match v.as_u64() {
            Some(n) => Some(n as usize),
            None => {
                cx.err(
                    f_at,
                    format!("{what}: `frame` must be a frame number (a whole number ≥ 0), got {v}"),
                    None,
                );
                return None;
            }
        },
    };
    let path = dir.join(rel);
    let shown = path.display().to_string();
    let text = match std::fs::read(&path) {
        // I-Scan writes Windows-1252 text: non-UTF-8 bytes only occur in
        // comments, so they are read lossily.
        Ok(b) => String::from_utf8_lossy(&b).into_owned(),
        Err(e) => {
            cx.err(
                at,
                format!("{what}: cannot read I-Scan file {shown}: {e}"),
                Some("`iscan` paths are relative to the data file".into()),
            );
            return None;
        }
    };
    let in_file = |line: usize, col: usize, message: String, hint: Option<String>| MeasuredError {
        file: shown.clone(),
        line,
        col,
        message,
        hint,
    };
    let export: IscanExport = match read_iscan_export(&text) {
        Ok(f) => f,
        Err(e) => {
            let (line, col) = e.position().unwrap_or((1, 1));
            let hint = match &e {
                crate::measure::sensor::SensorError::UnknownUnits { units, .. }
                    if is_raw_or_force(units) =>
                {
                    Some(format!(
                        "`{units}` is not a pressure: export the calibrated pressure from I-Scan (UNITS MPa, kPa or PSI)"
                    ))
                }
                crate::measure::sensor::SensorError::UnknownUnits { .. } => Some(
                    "pressure units: Pa, kPa, MPa, PSI, bar, kg/cm^2; spacings: mm, cm, m, inches"
                        .into(),
                ),
                crate::measure::sensor::SensorError::MissingHeader { key, .. } => Some(format!(
                    "an I-Scan ASCII export starts with header lines such as `{key} …` before the first `Frame` line"
                )),
                _ => None,
            };
            use crate::measure::sensor::SensorError as S;
            let message = match &e {
                S::Parse { message, .. } => message.clone(),
                S::UnknownUnits { units, .. } => format!("unknown units `{units}`"),
                S::MissingHeader { key, .. } => {
                    format!("missing header `{key}` before the first frame")
                }
                S::ColumnCount {
                    expected, found, ..
                } => format!("expected {expected} comma-separated values (COLS), found {found}"),
                other => other.to_string(),
            };
            cx.errors.push(in_file(
                line,
                col,
                format!("{message} (the `iscan` of {what})"),
                hint,
            ));
            return None;
        }
    };
    let present = || {
        let f = &export.frames;
        match (f.first(), f.last()) {
            (Some(a), Some(b)) if f.len() > 2 => {
                format!("{} frames, {} … {}", f.len(), a.frame, b.frame)
            }
            _ => f
                .iter()
                .map(|f| f.frame.to_string())
                .collect::<Vec<_>>()
                .join(", "),
        }
    };
    if export.frames.is_empty() {
        cx.errors.push(in_file(
            export.header.units_line.max(1),
            1,
            format!("the export has no frames (the `iscan` of {what})"),
            Some("export at least one `Frame N` block".into()),
        ));
        return None;
    }
    let k = match want {
        Some(n) => export.frames.iter().position(|f| f.frame == n),
        None if export.frames.len() == 1 => Some(0),
        None => {
            let (line, col) = line_col(cx.src, at);
            cx.errors.push(MeasuredError {
                file: cx.file.to_string(),
                line,
                col,
                message: format!(
                    "{what}: {shown} holds several frames ({}); which one is the measurement?",
                    present()
                ),
                hint: Some(
                    "add \"frame\": N beside \"iscan\" (the loaded frame of the movie), or `frame = N` to the study's `sensor` block".into(),
                ),
            });
            return None;
        }
    };
    let Some(k) = k else {
        let (line, col) = line_col(cx.src, f_at);
        cx.errors.push(MeasuredError {
            file: cx.file.to_string(),
            line,
            col,
            message: format!("{what}: {shown} has no frame {}", want.unwrap_or(0)),
            hint: Some(format!("frames present: {}", present())),
        });
        return None;
    };
    let f = &export.frames[k];
    let grid_line = export.header.rows_line.max(1);
    if export.header.mirrored {
        cx.errors.push(in_file(
            grid_line,
            1,
            format!("the export is mirrored (MIRROR_ROW/MIRROR_COL set) (the `iscan` of {what})"),
            Some("export with mirroring off, so row 0 / column 0 are the sensor's own".into()),
        ));
        return None;
    }
    if (f.row_spacing - f.col_spacing).abs() > 1e-9 * f.row_spacing {
        cx.errors.push(in_file(
            grid_line,
            1,
            format!(
                "ROW_SPACING {:.4} mm and COL_SPACING {:.4} mm differ (the `iscan` of {what})",
                f.row_spacing * 1e3,
                f.col_spacing * 1e3
            ),
            Some("the sensor model has square sensels: check the export's spacings".into()),
        ));
        return None;
    }
    if f.values.iter().any(|v| *v < 0.0) {
        let i = f.values.iter().position(|v| *v < 0.0).unwrap_or(0);
        cx.errors.push(in_file(
            export.frame_lines[k] + 1 + i / f.cols,
            1,
            format!(
                "frame {}: sensel (row {}, col {}) is negative (the `iscan` of {what})",
                f.frame,
                i / f.cols,
                i % f.cols
            ),
            Some("calibrated pressures are ≥ 0: check the calibration".into()),
        ));
        return None;
    }
    Some((
        MeasuredMap {
            rows: f.rows,
            cols: f.cols,
            pitch: f.row_spacing,
            origin: None,
            rotation: None,
            values: f.values.clone(),
        },
        Location {
            file: shown.clone(),
            line: grid_line,
            col: 1,
        },
    ))
}

/// Units an export may carry that are not a pressure (raw counts, force).
fn is_raw_or_force(units: &str) -> bool {
    matches!(
        units.trim().to_ascii_lowercase().as_str(),
        "raw" | "n" | "newton" | "newtons" | "lbf" | "lb" | "lbs" | "kgf" | "kg"
    )
}
