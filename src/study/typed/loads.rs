//! Loads (hip activities, knee axial loads, block compression), typed.

use super::*;

/// A load case.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Load {
    /// The hip's joint force on the femur (`walking`, `stair_ascent`,
    /// `stair_descent`, `static`), N, %BW resolved with the specimen's
    /// body weight.
    Joint {
        /// The force vector, N.
        force: [f64; 3],
    },
    /// A knee's axial load (`axial`).
    Axial {
        /// Force along −z on the femur, N.
        force: f64,
        /// Flexion angle, deg.
        flexion_deg: f64,
        /// Varus–valgus tilt of the load axis, deg.
        varus_valgus_deg: f64,
        /// Flexion-axis misalignment about the load axis, deg.
        flexion_axis_deg: f64,
    },
    /// Block compression (`compression`).
    Compression(Compression),
    /// The force on an indenter (`indentation`), N.
    Indentation {
        /// Total force (full model), N.
        force: f64,
    },
}

/// How a block is compressed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Compression {
    /// Top moved down by this much, mm.
    Displacement(f64),
    /// Nominal strain (fraction of the block's height).
    Strain(f64),
    /// Top pressure, MPa.
    Pressure(f64),
}

impl Load {
    /// The typed load of a checked load entity applied to `specimen` (whose
    /// body weight scales a %BW load).
    pub fn build(e: &Entity, specimen: &Entity) -> Result<Load, ModelError> {
        let r = Reader::new("load", e)?;
        match e.kind.as_str() {
            "walking" | "stair_ascent" | "stair_descent" | "static" => {
                let bw = || -> Result<f64, ModelError> {
                    Reader::new("specimen", specimen)?
                        .force("body_weight")?
                        .ok_or_else(|| {
                            r.error("a %BW load needs the specimen's body weight".into())
                        })
                };
                if let Some(f) = r.vector("force", Dimension::FORCE)? {
                    return Ok(Load::Joint { force: f });
                }
                // `check` writes a %BW force or magnitude as `force_bw` /
                // `magnitude_bw`, fractions of the body weight
                if let Some(Param::Vector(f, _)) = e.params.get("force_bw") {
                    let bw = bw()?;
                    return Ok(Load::Joint {
                        force: [f[0] * bw, f[1] * bw, f[2] * bw],
                    });
                }
                let magnitude = match (r.force("magnitude")?, e.params.get("magnitude_bw")) {
                    (Some(m), _) => m,
                    (None, Some(Param::Number(f, _))) => f * bw()?,
                    _ => return Err(r.error("no force".into())),
                };
                let d = r
                    .vector("direction", Dimension::NONE)?
                    .ok_or_else(|| r.error("no direction".into()))?;
                Ok(Load::Joint {
                    force: [d[0] * magnitude, d[1] * magnitude, d[2] * magnitude],
                })
            }
            "axial" => Ok(Load::Axial {
                force: r.req(r.force("force")?, "force")?,
                flexion_deg: r.req(r.angle_deg("flexion")?, "flexion")?,
                varus_valgus_deg: r.req(r.angle_deg("varus_valgus")?, "varus_valgus")?,
                flexion_axis_deg: r.req(r.angle_deg("flexion_axis")?, "flexion_axis")?,
            }),
            "indentation" => Ok(Load::Indentation {
                force: r.req(r.force("force")?, "force")?,
            }),
            "compression" => Ok(Load::Compression(
                if let Some(d) = r.length("displacement")? {
                    Compression::Displacement(d)
                } else if let Some(s) = r.ratio("strain")? {
                    Compression::Strain(s)
                } else if let Some(p) = r.pressure("pressure")? {
                    Compression::Pressure(p)
                } else {
                    return Err(r.error("gives no compression".into()));
                },
            )),
            other => Err(r.error(format!("no typed model for load kind `{other}`"))),
        }
    }
}
