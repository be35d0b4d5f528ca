//! The JSON data set (format in the parent module): reading each case's
//! scalars, maps, I-Scan references and placements with every problem
//! located, and writing a data set back as JSON.

use super::*;

/// Parse a JSON data set (`dir`: where relative I-Scan paths start).
pub fn parse_json(file: &str, src: &str, dir: &Path) -> Result<Measured, MeasuredErrors> {
    parse_json_at(file, src, dir, None)
}

/// [`parse_json`] with the frame read from I-Scan exports whose entry
/// names none (`None`: such an export must hold a single frame).
pub fn parse_json_at(
    file: &str,
    src: &str,
    dir: &Path,
    frame: Option<usize>,
) -> Result<Measured, MeasuredErrors> {
    let mut cx = Ctx {
        file,
        src,
        errors: Vec::new(),
        frame,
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
        const CASE_KEYS: [&str; 7] = [
            "scalars", "map", "iscan", "frame", "origin", "rotation", "pads",
        ];
        for key in obj.keys() {
            if !CASE_KEYS.contains(&key.as_str()) {
                let hint = did_you_mean(key, CASE_KEYS);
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
        if obj.contains_key("pads") {
            for k in ["map", "iscan", "frame", "origin", "rotation"] {
                if obj.contains_key(k) {
                    cx.err(
                        find_key(src, at, k),
                        format!("case `{name}`: `{k}` beside `pads`"),
                        Some(format!(
                            "with `pads`, each pad has its own reading: move `{k}` into the pad's entry"
                        )),
                    );
                }
            }
            let p_at = find_key(src, at, "pads");
            match obj.get("pads").and_then(Value::as_object) {
                None => cx.err(
                    p_at,
                    format!("case `{name}`: `pads` must be an object of pad readings"),
                    Some(
                        "write \"pads\": {\"medial\": {\"iscan\": \"file.asf\", \"frame\": 1}, …}"
                            .into(),
                    ),
                ),
                Some(pads) => {
                    for (pad, body) in pads {
                        let pad_at = find_key(src, p_at, pad);
                        let what = format!("case `{name}`, pad `{pad}`");
                        let Some(pobj) = body.as_object() else {
                            cx.err(pad_at, format!("{what}: expected an object"), None);
                            continue;
                        };
                        const PAD_KEYS: [&str; 5] = ["map", "iscan", "frame", "origin", "rotation"];
                        for key in pobj.keys() {
                            if !PAD_KEYS.contains(&key.as_str()) {
                                cx.err(
                                    find_key(src, pad_at, key),
                                    format!("{what}: unknown key `{key}`"),
                                    did_you_mean(key, PAD_KEYS),
                                );
                            }
                        }
                        if let Some((map, loc)) = reading(&mut cx, pobj, pad_at, &what, dir) {
                            case.pads.push(MeasuredPad {
                                name: pad.clone(),
                                map,
                                at: loc,
                            });
                        }
                    }
                }
            }
        } else if let Some((map, _)) = reading(&mut cx, obj, at, &format!("case `{name}`"), dir) {
            case.map = Some(map);
        }
        out.cases.insert(name.clone(), case);
    }
    finish(out, cx.errors)
}

/// The reading of one grid in `obj` (a case or a pad entry at `at`): its
/// `map` or `iscan` with `frame`, placed by `origin`/`rotation` beside
/// it; the location its grid is stated at. `None` (errors recorded) when
/// there is none or it is wrong.
fn reading(
    cx: &mut Ctx<'_>,
    obj: &serde_json::Map<String, Value>,
    at: usize,
    what: &str,
    dir: &Path,
) -> Option<(MeasuredMap, Location)> {
    let src = cx.src;
    let mut out = if obj.contains_key("map") && obj.contains_key("iscan") {
        cx.err(
            at,
            format!("{what}: give either `map` or `iscan`, not both"),
            None,
        );
        None
    } else if let Some(m) = obj.get("map") {
        let m_at = find_key(src, at, "map");
        if obj.contains_key("frame") {
            cx.err(
                find_key(src, at, "frame"),
                format!("{what}: `frame` belongs to an `iscan` export, not a `map`"),
                Some("a map is one frame already: remove `frame`".into()),
            );
        }
        let (line, col) = line_col(src, m_at);
        let loc = Location {
            file: cx.file.to_string(),
            line,
            col,
        };
        parse_map(cx, m, m_at).map(|m| (m, loc))
    } else if let Some(p) = obj.get("iscan") {
        let i_at = find_key(src, at, "iscan");
        let f_at = find_key(src, at, "frame");
        read_iscan_map(cx, p, obj.get("frame"), i_at, f_at, what, dir)
    } else {
        if obj.contains_key("origin") || obj.contains_key("rotation") || obj.contains_key("frame") {
            cx.err(
                at,
                format!("{what}: placement or `frame` without a reading"),
                Some(
                    "add the reading they belong to: \"map\": {…} or \"iscan\": \"file.asf\""
                        .into(),
                ),
            );
        }
        None
    };
    if let Some((map, _)) = out.as_mut() {
        if let Some(o) = obj.get("origin") {
            let o_at = find_key(src, at, "origin");
            map.origin = parse_origin(cx, o, o_at);
        }
        if let Some(r) = obj.get("rotation") {
            let r_at = find_key(src, at, "rotation");
            map.rotation = cx.quantity(r, r_at, "rotation", Dimension::ANGLE);
        }
    }
    out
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
    for k in ["origin", "rotation"] {
        if obj.contains_key(k) {
            cx.err(
                find_key(cx.src, at, k),
                format!("map: `{k}` inside `map`"),
                Some(format!(
                    "placement is where the film lay, not part of the exported matrix: write `{k}` beside `map` (in the case, or the pad's entry)"
                )),
            );
        }
    }
    const MAP_KEYS: [&str; 7] = [
        "rows", "cols", "pitch", "unit", "values", "origin", "rotation",
    ];
    for k in obj.keys() {
        if !MAP_KEYS.contains(&k.as_str()) {
            cx.err(
                find_key(cx.src, at, k),
                format!("map: unknown key `{k}`"),
                did_you_mean(k, MAP_KEYS[..5].iter().copied()),
            );
        }
    }
    let count = |k: &str| obj.get(k).and_then(Value::as_u64).filter(|&n| n > 0);
    let (Some(rows), Some(cols)) = (count("rows"), count("cols")) else {
        cx.err(at, "map: `rows` and `cols` must be positive integers", None);
        return None;
    };
    let (rows, cols) = (rows as usize, cols as usize);
    if rows.checked_mul(cols).is_none_or(|n| n > MAX_MAP_SENSELS) {
        cx.err(
            at,
            format!("map: {rows} × {cols} sensels is more than {MAX_MAP_SENSELS}"),
            None,
        );
        return None;
    }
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

impl Measured {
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
                map_json(m, &mut o);
            }
            if !c.pads.is_empty() {
                let mut pads = serde_json::Map::new();
                for p in &c.pads {
                    let mut po = serde_json::Map::new();
                    map_json(&p.map, &mut po);
                    pads.insert(p.name.clone(), Value::Object(po));
                }
                o.insert("pads".into(), Value::Object(pads));
            }
            cases.insert(name.clone(), Value::Object(o));
        }
        serde_json::to_string_pretty(&serde_json::json!({ "cases": cases })).unwrap_or_default()
    }
}

/// `map` with its placement beside it, in mm, MPa and deg.
fn map_json(m: &MeasuredMap, o: &mut serde_json::Map<String, Value>) {
    let rows: Vec<Vec<f64>> = m
        .values
        .chunks(m.cols.max(1))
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
    if let Some(r) = m.rotation {
        o.insert(
            "rotation".into(),
            serde_json::json!({"value": r.to_degrees(), "unit": "deg"}),
        );
    }
}
