//! The CSV of scalars: `case,metric,value,unit`, one scalar per line.

use super::*;

/// Parse a CSV of scalars: header `case,metric,value,unit`.
pub fn parse_csv(file: &str, src: &str) -> Result<Measured, MeasuredErrors> {
    let mut cx = Ctx {
        file,
        src,
        errors: Vec::new(),
        frame: None,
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
