//! Geometry variants (the hip models, knee interventions), typed.

use super::*;

/// A geometry variant, by the specimen family it applies to.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Variant {
    /// One of the hip's six models.
    Hip {
        /// Which model.
        model: HipModel,
        /// Constant cartilage thickness override, mm (Models 1, 4, 5).
        thickness: Option<f64>,
    },
    /// Block compression.
    Block {
        /// Lateral faces held in their normal direction.
        confined: bool,
    },
    /// A knee, intact (`None`) or with a drilled hole.
    Knee(Option<KneeHole>),
    /// The indentation layer, a quarter (symmetry planes x = 0, y = 0) or
    /// all of it.
    Indentation {
        /// Quarter model.
        quarter: bool,
    },
}

/// A drilled hole in a knee's femoral condyle, mm and deg.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct KneeHole {
    /// The condyle.
    pub condyle: Condyle,
    /// Medio-lateral offset from the condyle centre line, mm.
    pub offset: f64,
    /// Flexion at which the hole is drilled along the load axis, deg
    /// (`None`: the load's flexion).
    pub site_flexion_deg: Option<f64>,
    /// Drill diameter, mm.
    pub diameter: f64,
    /// Drill depth, mm.
    pub depth: f64,
    /// What fills it.
    pub fill: KneeFill,
}

/// What fills a knee hole.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum KneeFill {
    /// Nothing (`defect`).
    Empty,
    /// An osteochondral graft (`graft`).
    Graft {
        /// Length, mm.
        length: f64,
        /// Recess below flush, mm (`None`: seated on the hole bottom).
        recess: Option<f64>,
        /// BV/TV of the graft bone.
        bvtv: f64,
    },
    /// A metal pin (`pin`).
    Pin {
        /// Length, mm.
        length: f64,
        /// Recess below flush, mm (`None`: seated on the hole bottom).
        recess: Option<f64>,
        /// Steel or rigid.
        material: PinMaterial,
    },
}

impl Variant {
    /// The typed variant of a checked variant entity.
    pub fn build(e: &Entity) -> Result<Variant, ModelError> {
        let r = Reader::new("variant", e)?;
        let hip = |model| -> Result<Variant, ModelError> {
            let thickness = if r.kind.fields.iter().any(|f| f.name == "thickness") {
                r.length("thickness")?
            } else {
                None
            };
            Ok(Variant::Hip { model, thickness })
        };
        let hole = |fill| -> Result<Variant, ModelError> {
            Ok(Variant::Knee(Some(KneeHole {
                condyle: match r.choice("condyle")? {
                    "lateral" => Condyle::Lateral,
                    _ => Condyle::Medial,
                },
                offset: r.req(r.length("offset")?, "offset")?,
                site_flexion_deg: r.angle_deg("site_flexion")?,
                diameter: r.req(r.length("diameter")?, "diameter")?,
                depth: r.req(r.length("depth")?, "depth")?,
                fill,
            })))
        };
        match e.kind.as_str() {
            "subject_specific" => hip(HipModel::SubjectSpecific),
            "constant_thickness" => hip(HipModel::ConstantThickness),
            "rigid_bone" => hip(HipModel::RigidBone),
            "smoothed_cartilage" => hip(HipModel::SmoothedCartilage),
            "sphere" => hip(HipModel::Sphere),
            "conchoid" => hip(HipModel::Conchoid),
            "unconfined" => Ok(Variant::Block { confined: false }),
            "confined" => Ok(Variant::Block { confined: true }),
            "quarter_model" => Ok(Variant::Indentation { quarter: true }),
            "full_model" => Ok(Variant::Indentation { quarter: false }),
            "intact" => Ok(Variant::Knee(None)),
            "defect" => hole(KneeFill::Empty),
            "graft" => hole(KneeFill::Graft {
                length: r.req(r.length("length")?, "length")?,
                recess: r.length("recess")?,
                bvtv: r.req(r.ratio("bvtv")?, "bvtv")?,
            }),
            "pin" => hole(KneeFill::Pin {
                length: r.req(r.length("length")?, "length")?,
                recess: r.length("recess")?,
                material: match r.choice("material")? {
                    "rigid" => PinMaterial::Rigid,
                    _ => PinMaterial::Steel,
                },
            }),
            other => Err(r.error(format!("no typed model for variant kind `{other}`"))),
        }
    }
}
