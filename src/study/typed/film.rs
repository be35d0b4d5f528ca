//! The film of a study: the sensor model and its pads, typed.

use super::*;

/// Which film a knee study declares (`sensor { model = … }`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum SensorModel {
    /// The default grid over both compartments (`grid`).
    Grid,
    /// A Tekscan sensor: its pads' grids are the model's.
    Tekscan(TekscanModel),
    /// Pads of any grid (`custom`): each `pad` gives rows, cols, pitch.
    Custom,
}

/// The film of a knee study: the `sensor` block and its `pad` blocks (SI:
/// m, Pa, rad).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Sensor {
    /// The film model.
    pub model: SensorModel,
    /// Detection threshold, Pa (`None`: the default 0.1 MPa).
    pub threshold: Option<f64>,
    /// Saturation, Pa (`None`: none).
    pub saturation: Option<f64>,
    /// The I-Scan frame read where a data file names none.
    pub frame: Option<usize>,
    /// The pads in study order (empty: the model's pads at their default
    /// places).
    pub pads: Vec<PadDecl>,
}

/// One `pad` block.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PadDecl {
    /// Its name.
    pub name: String,
    /// The compartment it covers.
    pub side: PadSide,
    /// Outer corner of sensel (0, 0), m (`None`: centred on its
    /// compartment).
    pub origin: Option<[f64; 2]>,
    /// Rotation of its columns from the plateau's x axis, rad.
    pub rotation: f64,
    /// `(rows, cols, pitch m)` of a `custom` pad.
    pub grid: Option<(usize, usize, f64)>,
}

impl Sensor {
    /// The typed film of the checked `sensor` entity and `pad` entities.
    pub fn build(sensor: &Entity, pads: &[Entity]) -> Result<Sensor, ModelError> {
        let r = Reader::new("sensor", sensor)?;
        let model = match r.choice("model")? {
            "grid" => SensorModel::Grid,
            "custom" => SensorModel::Custom,
            name => SensorModel::Tekscan(
                TekscanModel::parse(name)
                    .ok_or_else(|| r.error(format!("unknown sensor model `{name}`")))?,
            ),
        };
        let frame = r.integer("frame")?.map(|f| f as usize);
        let pads = pads
            .iter()
            .map(|e| {
                let p = Reader::new("pad", e)?;
                let side = match p.choice("side")? {
                    "medial" => PadSide::Medial,
                    "lateral" => PadSide::Lateral,
                    _ => PadSide::Both,
                };
                let origin = match (
                    p.si("origin_x", Dimension::LENGTH)?,
                    p.si("origin_y", Dimension::LENGTH)?,
                ) {
                    (Some(x), Some(y)) => Some([x, y]),
                    (None, None) => None,
                    _ => return Err(p.error("`origin_x` and `origin_y` go together".into())),
                };
                let grid = match (
                    p.integer("rows")?,
                    p.integer("cols")?,
                    p.si("pitch", Dimension::LENGTH)?,
                ) {
                    (Some(rows), Some(cols), Some(pitch)) => {
                        Some((rows as usize, cols as usize, pitch))
                    }
                    (None, None, None) => None,
                    _ => return Err(p.error("`rows`, `cols` and `pitch` go together".into())),
                };
                Ok(PadDecl {
                    name: e.name.clone(),
                    side,
                    origin,
                    rotation: p.req(p.angle_rad("rotation")?, "rotation")?,
                    grid,
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Sensor {
            model,
            threshold: r.si("threshold", Dimension::PRESSURE)?,
            saturation: r.si("saturation", Dimension::PRESSURE)?,
            frame,
            pads,
        })
    }
}
