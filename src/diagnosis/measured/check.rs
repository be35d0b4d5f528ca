//! Measurements against the study: case names, each pad's grid and
//! placement checked against the film, and a case's reading laid out in
//! the film's order.

use super::*;

impl MeasuredCase {
    /// The case's film reading as one vector in the film's order (pad by
    /// pad, row-major), Pa; `None` without a map. Call after
    /// [`Measured::check_against_film`] (a pad missing or of the wrong
    /// size gives `None`).
    pub fn film_values(&self, film: &Film) -> Option<Vec<f64>> {
        if let Some(m) = &self.map {
            return (film.pads.len() == 1 && m.values.len() == film.len())
                .then(|| m.values.clone());
        }
        if self.pads.is_empty() {
            return None;
        }
        let mut out = Vec::with_capacity(film.len());
        for p in &film.pads {
            let m = &self.pads.iter().find(|q| q.name == p.name)?.map;
            if m.values.len() != p.grid.rows * p.grid.cols {
                return None;
            }
            out.extend_from_slice(&m.values);
        }
        Some(out)
    }

    /// The measured placement of each of the film's pads, `(origin m,
    /// rotation rad)` where the data give one (a missing part is the
    /// study's nominal value).
    pub fn placements(&self, film: &Film) -> Vec<Option<([f64; 2], f64)>> {
        film.pads
            .iter()
            .map(|p| {
                let m = match &self.map {
                    Some(m) if film.pads.len() == 1 => Some(m),
                    _ => self.pads.iter().find(|q| q.name == p.name).map(|q| &q.map),
                }?;
                (m.origin.is_some() || m.rotation.is_some()).then(|| {
                    (
                        m.origin.unwrap_or(p.grid.origin),
                        m.rotation.unwrap_or(p.grid.rotation),
                    )
                })
            })
            .collect()
    }
}

impl Measured {
    /// Check the data set against the study's case names and the nominal
    /// sensor grid `(rows, cols, pitch m)` of a one-pad film (`None`: the
    /// study has no sensor, so a map cannot be compared). See
    /// [`Self::check_against_film`].
    pub fn check_against(
        &self,
        case_names: &[String],
        grid: Option<(usize, usize, f64)>,
    ) -> Result<(), MeasuredErrors> {
        let film = grid.map(|(rows, cols, pitch)| {
            Film::single(crate::measure::sensor::SensorSpec {
                rows,
                cols,
                pitch,
                ..Default::default()
            })
        });
        self.check_against_film(case_names, film.as_ref())
    }

    /// Check the data set against the study's case names and its film
    /// (`None`: the study has no sensor): unknown cases (with
    /// did-you-mean), a one-grid `map` for a film of several pads, unknown,
    /// repeated or missing pads, and pad sizes or pitches unlike the
    /// study's pad. Collects every problem.
    pub fn check_against_film(
        &self,
        case_names: &[String],
        film: Option<&Film>,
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
            let Some(film) = film else {
                if c.map.is_some() || !c.pads.is_empty() {
                    errors.push(e(
                        format!("case `{name}`: a pressure map, but the study models no sensor"),
                        Some("maps are compared on knee studies' film; give scalars here".into()),
                    ));
                }
                continue;
            };
            let pads_list = || {
                film.pads
                    .iter()
                    .map(|p| format!("`{}` ({} × {})", p.name, p.grid.rows, p.grid.cols))
                    .collect::<Vec<_>>()
                    .join(", ")
            };
            let size = |m: &MeasuredMap, g: &crate::measure::sensor::SensorSpec, who: &str| {
                if m.rows != g.rows || m.cols != g.cols {
                    Some((
                        format!(
                            "{who}: map is {} × {} sensels, the study's {} {} × {}",
                            m.rows,
                            m.cols,
                            if film.pads.len() == 1 {
                                "sensor is"
                            } else {
                                "pad is"
                            },
                            g.rows,
                            g.cols
                        ),
                        Some(if m.rows == g.cols && m.cols == g.rows {
                            "rows and columns are swapped: export the matrix as the sensor's rows × cols (no rotation in I-Scan)".to_string()
                        } else {
                            "export the full sensor matrix of the pad (rows × cols of the study's pad; check the sensor model in the study)".to_string()
                        }),
                    ))
                } else if (m.pitch - g.pitch).abs() > 1e-6 * g.pitch {
                    Some((
                        format!(
                            "{who}: map pitch {:.4} mm, the study's {} {:.4} mm",
                            m.pitch * 1e3,
                            if film.pads.len() == 1 {
                                "sensor has"
                            } else {
                                "pad has"
                            },
                            g.pitch * 1e3
                        ),
                        None,
                    ))
                } else {
                    None
                }
            };
            if let Some(m) = &c.map {
                if film.pads.len() > 1 {
                    errors.push(e(
                        format!(
                            "case `{name}`: one map, but the study's film has {} pads: {}",
                            film.pads.len(),
                            pads_list()
                        ),
                        Some(format!(
                            "give one reading per pad: \"pads\": {{\"{}\": {{\"iscan\": \"….asf\", \"frame\": N}}, …}}",
                            film.pads[0].name
                        )),
                    ));
                } else if let Some((msg, hint)) =
                    size(m, &film.pads[0].grid, &format!("case `{name}`"))
                {
                    errors.push(e(msg, hint));
                }
            }
            if c.pads.is_empty() {
                continue;
            }
            for (i, p) in c.pads.iter().enumerate() {
                let at = |message: String, hint: Option<String>| MeasuredError {
                    file: p.at.file.clone(),
                    line: p.at.line,
                    col: p.at.col,
                    message,
                    hint,
                };
                let who = format!("case `{name}`, pad `{}`", p.name);
                let Some(pad) = film.pad(&p.name) else {
                    let hint = did_you_mean(&p.name, film.pads.iter().map(|q| q.name.as_str()))
                        .or_else(|| Some(format!("the study's pads are: {}", pads_list())));
                    errors.push(at(format!("{who}: the study's film has no such pad"), hint));
                    continue;
                };
                if c.pads[..i].iter().any(|q| q.name == p.name) {
                    errors.push(at(format!("{who}: given twice"), None));
                    continue;
                }
                if let Some((msg, hint)) = size(&p.map, &pad.grid, &who) {
                    errors.push(at(msg, hint));
                }
            }
            let missing: Vec<&str> = film
                .pads
                .iter()
                .filter(|p| !c.pads.iter().any(|q| q.name == p.name))
                .map(|p| p.name.as_str())
                .collect();
            if !missing.is_empty() {
                errors.push(e(
                    format!(
                        "case `{name}`: no reading of pad{} {}",
                        if missing.len() > 1 { "s" } else { "" },
                        missing
                            .iter()
                            .map(|m| format!("`{m}`"))
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                    Some("every pad of the film is compared: add its export under `pads`".into()),
                ));
            }
        }
        if errors.is_empty() {
            Ok(())
        } else {
            errors.sort_by(|a, b| (&a.file, a.line, a.col).cmp(&(&b.file, b.line, b.col)));
            Err(MeasuredErrors(errors))
        }
    }
}
