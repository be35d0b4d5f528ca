//! The typed study model: one Rust value per kind of the schema, in the
//! units the stages compute in (mm, N, MPa; angles in degrees where the
//! geometry takes degrees, in radians where the mesh does).
//!
//! The checked [`Entity`] stays the addressable form of a study: sweeps,
//! `calibrate` and `candidate` set numeric fields by path on it, and
//! [`Inputs::build`] turns the path-updated entities of a case into typed
//! values again ([`crate::study::expand`] does it for every case). This
//! module is the only reader of entity fields, and
//! [`units::solver`](super::units::solver) the one conversion from the
//! study's SI to the solver's units. A field's default lives in the schema
//! ([`super::schema`]); a field the schema leaves without a default is an
//! `Option` here, and the stage's own parameters decide (for example
//! [`crate::geometry::hip::HipParams::default`]).
//!
//! Every read names its field and dimension and is checked against the
//! schema, so a misspelt field or a unit mix-up in this module is an error,
//! not a silent default; `tests/study_fields.rs` sets every schema field and
//! checks that it reaches a stage.

use super::model::{Entity, Param};
use super::schema::{self, FieldType, KindSpec};
use super::units::{Dimension, solver};
use crate::geometry::knee::{Condyle, PinMaterial};
use crate::geometry::surface_hip::{InputFrame, LengthUnit, Side, SurfaceHipParams};
use crate::geometry::variant::Variant as HipModel;
use crate::measure::film::{Side as PadSide, TekscanModel};
use serde::{Deserialize, Serialize};

mod indentation;
pub use indentation::IndentationLayer;

/// Why an entity could not be read into its typed value (after `check`
/// this means the model and the schema disagree: a defect of arthro).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{collection} `{entity}`: {message}")]
pub struct ModelError {
    /// The block keyword.
    pub collection: String,
    /// The entity's name.
    pub entity: String,
    /// What is wrong.
    pub message: String,
}

/// The typed inputs of one case (sweep point applied): the specimen with
/// its materials resolved, the variant, the load, mesh and solver settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Inputs {
    /// The specimen.
    pub specimen: Specimen,
    /// The variant.
    pub variant: Variant,
    /// The load.
    pub load: Load,
    /// Mesh settings.
    pub mesh: Mesh,
    /// Solver settings.
    pub solver: Solver,
    /// The film of a knee study (`sensor` and `pad` blocks); `None`: the
    /// default grid.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sensor: Option<Sensor>,
}

impl Inputs {
    /// The typed inputs of a case made of these entities; `materials` are
    /// the study's (the specimen names them).
    pub fn build(
        specimen: &Entity,
        variant: &Entity,
        load: &Entity,
        materials: &[Entity],
        mesh: &Entity,
        solver: &Entity,
    ) -> Result<Inputs, ModelError> {
        let specimen_t = Specimen::build(specimen, materials)?;
        Ok(Inputs {
            load: Load::build(load, specimen)?,
            variant: Variant::build(variant)?,
            specimen: specimen_t,
            mesh: Mesh::build(mesh)?,
            solver: Solver::build(solver)?,
            sensor: None,
        })
    }
}

// ---------------------------------------------------------------- film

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

// ---------------------------------------------------------------- specimens

/// A specimen, by kind.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Specimen {
    /// `synthetic_hip`.
    SyntheticHip(Box<SyntheticHip>),
    /// `layered_block`.
    LayeredBlock(LayeredBlock),
    /// `synthetic_knee`.
    SyntheticKnee(SyntheticKnee),
    /// `surface_hip`.
    SurfaceHip(Box<SurfaceHip>),
    /// `indentation`.
    Indentation(IndentationLayer),
}

impl Specimen {
    /// The typed specimen of a checked specimen entity.
    pub fn build(e: &Entity, materials: &[Entity]) -> Result<Specimen, ModelError> {
        let r = Reader::new("specimen", e)?;
        Ok(match e.kind.as_str() {
            "synthetic_hip" => Specimen::SyntheticHip(Box::new(SyntheticHip {
                seed: r.req(r.integer("seed")?, "seed")? as u64,
                body_weight: r.force("body_weight")?,
                cartilage: r.material("cartilage", materials)?,
                bone: r.material("bone", materials)?,
                femoral_articular_radius: r.length("femoral_articular_radius")?,
                femoral_thickness: r.length("femoral_thickness")?,
                acetabular_thickness: r.length("acetabular_thickness")?,
                articular_irregularity: r.length("articular_irregularity")?,
                femoral_thickness_variation: r.length("femoral_thickness_variation")?,
                acetabular_thickness_variation: r.length("acetabular_thickness_variation")?,
                incongruity: r.length("incongruity")?,
                incongruity_variation: r.ratio("incongruity_variation")?,
                dome_incongruity: r.length("dome_incongruity")?,
                local_incongruity: r.length("local_incongruity")?,
                irregularity_max_degree: r.integer("irregularity_max_degree")?.map(|l| l as usize),
                femoral_conchoid_amplitude: r.length("femoral_conchoid_amplitude")?,
                bone_support: match r.choice("bone_support")? {
                    "hollow" => BoneSupport::Hollow,
                    _ => BoneSupport::Backed,
                },
                femoral_shell_extent_rad: r.angle_rad("femoral_shell_extent")?,
                femoral_cortical_thickness: r.length("femoral_cortical_thickness")?,
                acetabular_cortical_thickness: r.length("acetabular_cortical_thickness")?,
                contact_polar_deg: r.angle_deg("contact_polar")?,
                contact_azimuth_deg: r.angle_deg("contact_azimuth")?,
                femoral_coverage_deg: r.angle_deg("femoral_coverage")?,
                acetabular_inclination_deg: r.angle_deg("acetabular_inclination")?,
                acetabular_anteversion_deg: r.angle_deg("acetabular_anteversion")?,
                rim_deg: r.angle_deg("rim")?,
                fossa_deg: r.angle_deg("fossa")?,
                notch_width_deg: r.angle_deg("notch_width")?,
            })),
            "layered_block" => {
                let si = |f| r.si(f, Dimension::LENGTH);
                let (c, b) = (si("cartilage_thickness")?, si("bone_thickness")?);
                Specimen::LayeredBlock(LayeredBlock {
                    width: r.req(r.length("width")?, "width")?,
                    depth: r.req(r.length("depth")?, "depth")?,
                    cartilage_thickness: r
                        .req(r.length("cartilage_thickness")?, "cartilage_thickness")?,
                    bone_thickness: r.req(r.length("bone_thickness")?, "bone_thickness")?,
                    height: solver::length(
                        r.req(c, "cartilage_thickness")? + r.req(b, "bone_thickness")?,
                    ),
                    cartilage: r.material("cartilage", materials)?,
                    bone: r.material("bone", materials)?,
                })
            }
            "synthetic_knee" => Specimen::SyntheticKnee(SyntheticKnee {
                seed: r.req(r.integer("seed")?, "seed")? as u64,
                cartilage: r.material("cartilage", materials)?,
                bone_k: r.req(r.pressure("bone_k")?, "bone_k")?,
                bone_nu: r.req(r.ratio("bone_nu")?, "bone_nu")?,
                rigid_bone: r.flag("rigid_bone")?,
                placement_gap: r.length("placement_gap")?,
            }),
            "surface_hip" => Specimen::SurfaceHip(Box::new(SurfaceHip::build(&r, materials)?)),
            "indentation" => Specimen::Indentation(indentation::layer(&r, materials)?),
            other => return Err(r.error(format!("no typed model for specimen kind `{other}`"))),
        })
    }

    /// The schema's kind name.
    pub fn kind(&self) -> &'static str {
        match self {
            Specimen::SyntheticHip(_) => "synthetic_hip",
            Specimen::LayeredBlock(_) => "layered_block",
            Specimen::SyntheticKnee(_) => "synthetic_knee",
            Specimen::SurfaceHip(_) => "surface_hip",
            Specimen::Indentation(_) => "indentation",
        }
    }
}

/// A seeded synthetic hip (`synthetic_hip`). Lengths mm, angles deg
/// (except the shell extent, rad), forces N; `None`: the geometry's default
/// ([`crate::geometry::hip::HipParams::default`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SyntheticHip {
    /// Seed of the irregular fields.
    pub seed: u64,
    /// Body weight, N (for loads in %BW).
    pub body_weight: Option<f64>,
    /// Cartilage law.
    pub cartilage: MaterialLaw,
    /// Bone law.
    pub bone: MaterialLaw,
    /// Femoral articular radius, mm.
    pub femoral_articular_radius: Option<f64>,
    /// Mean femoral cartilage thickness, mm.
    pub femoral_thickness: Option<f64>,
    /// Mean acetabular cartilage thickness, mm.
    pub acetabular_thickness: Option<f64>,
    /// RMS roughness of both articular surfaces, mm.
    pub articular_irregularity: Option<f64>,
    /// RMS of the femoral thickness variation, mm.
    pub femoral_thickness_variation: Option<f64>,
    /// RMS of the acetabular thickness variation, mm.
    pub acetabular_thickness_variation: Option<f64>,
    /// The joint space's polar growth, mm.
    pub incongruity: Option<f64>,
    /// Relative spread of the incongruity.
    pub incongruity_variation: Option<f64>,
    /// Extra depth of the acetabular dome, mm.
    pub dome_incongruity: Option<f64>,
    /// Mean of the patchy gap, mm.
    pub local_incongruity: Option<f64>,
    /// Highest spherical-harmonic degree of the irregular fields.
    pub irregularity_max_degree: Option<usize>,
    /// RMS of the zonal femoral thickness term, mm.
    pub femoral_conchoid_amplitude: Option<f64>,
    /// How the cortical shells are held.
    pub bone_support: BoneSupport,
    /// Polar angle where a hollow femoral shell ends, rad (as the mesh
    /// takes it).
    pub femoral_shell_extent_rad: Option<f64>,
    /// Femoral cortical thickness, mm.
    pub femoral_cortical_thickness: Option<f64>,
    /// Acetabular cortical thickness, mm.
    pub acetabular_cortical_thickness: Option<f64>,
    /// Rest contact point's polar angle, deg.
    pub contact_polar_deg: Option<f64>,
    /// Rest contact point's azimuth, deg.
    pub contact_azimuth_deg: Option<f64>,
    /// Femoral cartilage cap half-angle, deg.
    pub femoral_coverage_deg: Option<f64>,
    /// Acetabular inclination, deg.
    pub acetabular_inclination_deg: Option<f64>,
    /// Acetabular anteversion, deg.
    pub acetabular_anteversion_deg: Option<f64>,
    /// Acetabular rim angle, deg.
    pub rim_deg: Option<f64>,
    /// Fossa boundary angle, deg.
    pub fossa_deg: Option<f64>,
    /// Notch width, deg.
    pub notch_width_deg: Option<f64>,
}

/// A hip from segmented cartilage surfaces (`surface_hip`): the files,
/// their units, frame and side, and the generated cortical shells (mm).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SurfaceHip {
    /// Files, units, frame, side, shell and minimum cartilage thickness
    /// (mm), as the geometry takes them.
    pub params: SurfaceHipParams,
    /// Body weight, N (for loads in %BW).
    pub body_weight: Option<f64>,
    /// Cartilage law.
    pub cartilage: MaterialLaw,
    /// Bone law.
    pub bone: MaterialLaw,
}

impl SurfaceHip {
    fn build(r: &Reader<'_>, materials: &[Entity]) -> Result<SurfaceHip, ModelError> {
        let units = match r.choice("units")? {
            "cm" => LengthUnit::Cm,
            "m" => LengthUnit::M,
            _ => LengthUnit::Mm,
        };
        let frame = match r.choice("frame")? {
            "lps" => InputFrame::Lps,
            "ras" => InputFrame::Ras,
            _ => {
                let axis = |f: &str| {
                    r.vector(f, Dimension::NONE)?
                        .ok_or_else(|| r.error(format!("`frame = axes` needs `{f}`")))
                };
                InputFrame::Axes {
                    right: axis("frame_right")?,
                    anterior: axis("frame_anterior")?,
                    superior: axis("frame_superior")?,
                }
            }
        };
        let side = match r.choice("side")? {
            "left" => Side::Left,
            _ => Side::Right,
        };
        let mut params = SurfaceHipParams::new(
            r.req(r.text("femoral_cartilage")?, "femoral_cartilage")?,
            r.req(r.text("acetabular_cartilage")?, "acetabular_cartilage")?,
            units,
            frame,
            side,
        );
        let mm = |f: &str| r.req(r.length(f)?, f);
        params.femoral_cortical_thickness = mm("femoral_cortical_thickness")?;
        params.acetabular_cortical_thickness = mm("acetabular_cortical_thickness")?;
        params.min_thickness = mm("min_thickness")?;
        Ok(SurfaceHip {
            params,
            body_weight: r.force("body_weight")?,
            cartilage: r.material("cartilage", materials)?,
            bone: r.material("bone", materials)?,
        })
    }
}

/// How the hip's deformable cortical shells are held.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum BoneSupport {
    /// On their whole support: the femoral shell's inner surface tied to
    /// the femur, the acetabular shell's outer surface fixed (bone backed by
    /// stiff trabecular bone).
    Backed,
    /// Hollow shells (trabecular bone omitted, as in Anderson 2010): meshed
    /// past the cartilage ([`crate::mesh::BoneShells::Extended`]) and held
    /// only along their far edges, through the thickness (femoral at the
    /// head–neck junction, acetabular at the cup's rim), so they bend under
    /// the contact.
    Hollow,
}

/// A cartilage layer bonded on a bone layer (`layered_block`), mm.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LayeredBlock {
    /// Extent in x, mm.
    pub width: f64,
    /// Extent in y, mm.
    pub depth: f64,
    /// Cartilage thickness, mm.
    pub cartilage_thickness: f64,
    /// Bone thickness, mm.
    pub bone_thickness: f64,
    /// Total height, mm (the sum taken in SI, then converted: a strain
    /// load moves the top by strain × height).
    pub height: f64,
    /// Cartilage law.
    pub cartilage: MaterialLaw,
    /// Bone law.
    pub bone: MaterialLaw,
}

/// A seeded synthetic tibiofemoral joint (`synthetic_knee`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SyntheticKnee {
    /// Seed of the irregular fields.
    pub seed: u64,
    /// Cartilage law.
    pub cartilage: MaterialLaw,
    /// Bone modulus per unit BV/TV, MPa.
    pub bone_k: f64,
    /// Bone Poisson's ratio.
    pub bone_nu: f64,
    /// Rigid bones.
    pub rigid_bone: bool,
    /// Gap the femur is placed at above the plateau, mm (`None`: the
    /// geometry's default).
    pub placement_gap: Option<f64>,
}

// ---------------------------------------------------------------- materials

/// A material law in solver units (MPa), with the element formulation it needs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum MaterialLaw {
    /// Compressible (coupled) neo-Hookean.
    NeoHookean {
        /// Shear modulus, MPa.
        g: f64,
        /// Bulk modulus, MPa.
        k: f64,
    },
    /// Uncoupled neo-Hookean on mean-dilatation elements (`incompressible`:
    /// penalty bulk modulus K = 1000 G).
    NeoHookeanIncompressible {
        /// Shear modulus, MPa.
        g: f64,
        /// Penalty bulk modulus, MPa.
        k: f64,
    },
    /// Neo-Hookean whose `law` and `formulation` the study chose in a
    /// combination other than the two above.
    NeoHookeanWith {
        /// Shear modulus, MPa.
        g: f64,
        /// Bulk modulus, MPa.
        k: f64,
        /// Uncoupled (deviatoric/volumetric split) strain energy.
        uncoupled: bool,
        /// Element formulation.
        formulation: crate::fe::Formulation,
    },
    /// St Venant–Kirchhoff.
    Elastic {
        /// Young's modulus, MPa.
        e: f64,
        /// Poisson's ratio.
        nu: f64,
    },
    /// Rigid (held fixed in a block test).
    Rigid,
}

/// Penalty ratio K/G used for `incompressible` neo-Hookean materials
/// (volume error J - 1 is about p/K, reported as `max_volume_change`).
pub const INCOMPRESSIBLE_BULK_RATIO: f64 = 1000.0;

impl MaterialLaw {
    /// The law of a checked material entity.
    pub fn build(m: &Entity) -> Result<MaterialLaw, ModelError> {
        let r = Reader::new("material", m)?;
        Ok(match m.kind.as_str() {
            "neo_hookean" => indentation::neo_hookean(&r)?,
            "elastic" => MaterialLaw::Elastic {
                e: r.req(r.pressure("E")?, "E")?,
                nu: r.req(r.ratio("nu")?, "nu")?,
            },
            "rigid" => MaterialLaw::Rigid,
            other => return Err(r.error(format!("no typed model for material kind `{other}`"))),
        })
    }
}

// ---------------------------------------------------------------- variants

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

// ---------------------------------------------------------------- loads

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

// ---------------------------------------------------------------- settings

/// Mesh settings (`mesh`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Mesh {
    /// Target element size, mm.
    pub element_size: f64,
    /// Element layers through a cartilage layer.
    pub cartilage_layers: usize,
    /// Element layers through a bone layer.
    pub bone_layers: usize,
}

impl Mesh {
    /// The typed mesh settings of the checked `mesh` entity.
    pub fn build(e: &Entity) -> Result<Mesh, ModelError> {
        let r = Reader::new("mesh", e)?;
        Ok(Mesh {
            element_size: r.req(r.length("element_size")?, "element_size")?,
            cartilage_layers: r.req(r.integer("cartilage_layers")?, "cartilage_layers")? as usize,
            bone_layers: r.req(r.integer("bone_layers")?, "bone_layers")? as usize,
        })
    }
}

/// How a case is solved.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Method {
    /// Finite elements.
    Fe,
    /// Discrete-element analysis (rigid bones, cartilage springs).
    Dea,
}

/// Solver settings (`solver`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Solver {
    /// FE or DEA.
    pub method: Method,
    /// Relative Newton tolerance.
    pub tolerance: f64,
    /// Newton iterations per load step.
    pub max_iterations: usize,
    /// Load steps of the first increment (its size is 1 / steps).
    pub load_steps: usize,
    /// Augmented-Lagrangian gap tolerance, mm.
    pub gap_tolerance: f64,
    /// Contact threshold for areas and mean pressures, MPa.
    pub pressure_threshold: f64,
    /// Contact penalty ε, MPa/mm (`None`: the specimen's own choice).
    pub penalty: Option<f64>,
    /// The area the penalty traction acts on.
    pub penalty_area: crate::contact::PenaltyArea,
    /// Augmented Lagrangian to `gap_tolerance` (else pure penalty).
    pub augmentation: bool,
}

impl Solver {
    /// The typed solver settings of the checked `solver` entity.
    pub fn build(e: &Entity) -> Result<Solver, ModelError> {
        let r = Reader::new("solver", e)?;
        Ok(Solver {
            method: match r.choice("method")? {
                "dea" => Method::Dea,
                _ => Method::Fe,
            },
            tolerance: r.req(r.ratio("tolerance")?, "tolerance")?,
            max_iterations: r.req(r.integer("max_iterations")?, "max_iterations")? as usize,
            load_steps: r.req(r.integer("load_steps")?, "load_steps")? as usize,
            gap_tolerance: r.req(r.length("gap_tolerance")?, "gap_tolerance")?,
            pressure_threshold: r.req(r.pressure("pressure_threshold")?, "pressure_threshold")?,
            penalty: r.si("penalty", Dimension::PENALTY)?.map(solver::penalty),
            penalty_area: match r.choice("penalty_area")? {
                "current" => crate::contact::PenaltyArea::Current,
                _ => crate::contact::PenaltyArea::Reference,
            },
            augmentation: r.choice("augmentation")? == "on",
        })
    }
}

/// The forward model of a gap diagnosis (`diagnosis { forward }`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Forward {
    /// Each case's solved FE field.
    Fe,
    /// The knee elastic-foundation model (screening).
    Dea,
}

impl Forward {
    /// The forward model of the checked `diagnosis` entity; `solver` (the
    /// schema's default) is the study's solver method.
    pub fn build(e: &Entity, solver: &Solver) -> Result<Forward, ModelError> {
        let r = Reader::new("diagnosis", e)?;
        Ok(match (r.choice("forward")?, solver.method) {
            ("fe", _) | ("solver", Method::Fe) => Forward::Fe,
            _ => Forward::Dea,
        })
    }

    /// Whether the checked `diagnosis` entity leaves the choice to the
    /// study's solver method (`forward = solver`, the default).
    pub fn follows_solver(e: &Entity) -> bool {
        Reader::new("diagnosis", e)
            .and_then(|r| r.choice("forward"))
            .is_ok_and(|v| v == "solver")
    }

    /// The name the language and the command line use.
    pub fn name(self) -> &'static str {
        match self {
            Forward::Fe => "fe",
            Forward::Dea => "dea",
        }
    }
}

impl std::str::FromStr for Forward {
    type Err = String;

    /// `fe` or `dea` (the command line's `--forward`).
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "fe" => Ok(Forward::Fe),
            "dea" => Ok(Forward::Dea),
            _ => Err(format!("`{s}` is not a forward model (expected fe or dea)")),
        }
    }
}

// ---------------------------------------------------------------- reading

/// Reads the fields of one entity against its kind's schema: the field must
/// be the kind's, of the dimension asked for; an unwritten field takes the
/// schema's default.
struct Reader<'a> {
    collection: &'static str,
    e: &'a Entity,
    kind: &'static KindSpec,
}

impl<'a> Reader<'a> {
    fn new(collection: &'static str, e: &'a Entity) -> Result<Reader<'a>, ModelError> {
        let kind = schema::block(collection)
            .and_then(|b| b.kinds.iter().find(|k| k.name == e.kind))
            .ok_or_else(|| ModelError {
                collection: collection.into(),
                entity: e.name.clone(),
                message: format!("unknown kind `{}`", e.kind),
            })?;
        Ok(Reader {
            collection,
            e,
            kind,
        })
    }

    fn error(&self, message: String) -> ModelError {
        ModelError {
            collection: self.collection.into(),
            entity: self.e.name.clone(),
            message,
        }
    }

    /// The field's schema entry (a field the kind does not have is an error).
    fn spec(&self, field: &str) -> Result<&'static schema::FieldSpec, ModelError> {
        self.kind
            .fields
            .iter()
            .find(|f| f.name == field)
            .ok_or_else(|| self.error(format!("kind `{}` has no field `{field}`", self.kind.name)))
    }

    /// A value that must be there (written or defaulted).
    fn req<T>(&self, v: Option<T>, field: &str) -> Result<T, ModelError> {
        v.ok_or_else(|| self.error(format!("`{field}` is missing")))
    }

    /// A number in SI, written or the schema's default, of dimension `dim`
    /// (`Integer` fields are pure numbers).
    fn si(&self, field: &str, dim: Dimension) -> Result<Option<f64>, ModelError> {
        let spec = self.spec(field)?;
        let ok = match spec.ty {
            FieldType::Number(d) => d == dim,
            FieldType::Integer => dim == Dimension::NONE,
            _ => false,
        };
        if !ok {
            return Err(self.error(format!(
                "`{field}` is read as {} but the schema says {:?}",
                dim.name(),
                spec.ty
            )));
        }
        match self.e.params.get(field) {
            Some(Param::Number(v, _)) => Ok(Some(*v)),
            Some(other) => Err(self.error(format!("`{field}` holds {other:?}, not a number"))),
            None => Ok(match spec.default {
                schema::Default::Number(v) => Some(v),
                _ => None,
            }),
        }
    }

    /// A length in mm.
    fn length(&self, field: &str) -> Result<Option<f64>, ModelError> {
        Ok(self.si(field, Dimension::LENGTH)?.map(solver::length))
    }

    /// A pressure or modulus in MPa.
    fn pressure(&self, field: &str) -> Result<Option<f64>, ModelError> {
        Ok(self.si(field, Dimension::PRESSURE)?.map(solver::pressure))
    }

    /// A force in N.
    fn force(&self, field: &str) -> Result<Option<f64>, ModelError> {
        self.si(field, Dimension::FORCE)
    }

    /// An angle in degrees.
    fn angle_deg(&self, field: &str) -> Result<Option<f64>, ModelError> {
        Ok(self.si(field, Dimension::ANGLE)?.map(solver::degrees))
    }

    /// An angle in radians.
    fn angle_rad(&self, field: &str) -> Result<Option<f64>, ModelError> {
        self.si(field, Dimension::ANGLE)
    }

    /// A pure number.
    fn ratio(&self, field: &str) -> Result<Option<f64>, ModelError> {
        match self.spec(field)?.ty {
            FieldType::Number(_) => self.si(field, Dimension::NONE),
            ty => Err(self.error(format!("`{field}` is {ty:?}, not a number"))),
        }
    }

    /// A whole number.
    fn integer(&self, field: &str) -> Result<Option<f64>, ModelError> {
        match self.spec(field)?.ty {
            FieldType::Integer => self.si(field, Dimension::NONE),
            ty => Err(self.error(format!("`{field}` is {ty:?}, not a whole number"))),
        }
    }

    /// A 3-vector of dimension `dim` (a direction is a pure vector).
    fn vector(&self, field: &str, dim: Dimension) -> Result<Option<[f64; 3]>, ModelError> {
        let spec = self.spec(field)?;
        if spec.ty != FieldType::Vector(dim) {
            return Err(self.error(format!(
                "`{field}` is {:?}, not a vector of {}",
                spec.ty,
                dim.name()
            )));
        }
        match self.e.params.get(field) {
            Some(Param::Vector(v, _)) => Ok(Some(*v)),
            Some(other) => Err(self.error(format!("`{field}` holds {other:?}, not a vector"))),
            None => Ok(None),
        }
    }

    /// One of a fixed set of names, written or the schema's default.
    fn choice(&self, field: &str) -> Result<&'a str, ModelError> {
        let spec = self.spec(field)?;
        let FieldType::Choice(options) = spec.ty else {
            return Err(self.error(format!("`{field}` is {:?}, not a choice", spec.ty)));
        };
        let v = match self.e.params.get(field) {
            Some(Param::Name(s)) | Some(Param::Text(s)) => s.as_str(),
            Some(other) => return Err(self.error(format!("`{field}` holds {other:?}, not a name"))),
            None => match spec.default {
                schema::Default::Name(d) => d,
                _ => return Err(self.error(format!("`{field}` is missing"))),
            },
        };
        if !options.contains(&v) {
            return Err(self.error(format!("`{field}` = `{v}` is none of {options:?}")));
        }
        Ok(v)
    }

    /// A text (a file path), written or absent.
    fn text(&self, field: &str) -> Result<Option<&'a str>, ModelError> {
        let spec = self.spec(field)?;
        if spec.ty != FieldType::Text {
            return Err(self.error(format!("`{field}` is {:?}, not a text", spec.ty)));
        }
        match self.e.params.get(field) {
            Some(Param::Text(s)) | Some(Param::Name(s)) => Ok(Some(s.as_str())),
            None => Ok(None),
            Some(other) => Err(self.error(format!("`{field}` holds {other:?}, not a text"))),
        }
    }

    /// A flag (unwritten: false).
    fn flag(&self, field: &str) -> Result<bool, ModelError> {
        let spec = self.spec(field)?;
        if spec.ty != FieldType::Flag {
            return Err(self.error(format!("`{field}` is {:?}, not a flag", spec.ty)));
        }
        match self.e.params.get(field) {
            Some(Param::Flag(b)) => Ok(*b),
            None => Ok(false),
            Some(other) => Err(self.error(format!("`{field}` holds {other:?}, not a flag"))),
        }
    }

    /// The law of the material a field names.
    fn material(&self, field: &str, materials: &[Entity]) -> Result<MaterialLaw, ModelError> {
        let spec = self.spec(field)?;
        if spec.ty != FieldType::MaterialRef {
            return Err(self.error(format!("`{field}` is {:?}, not a material", spec.ty)));
        }
        let name = match self.e.params.get(field) {
            Some(Param::Name(s)) | Some(Param::Text(s)) => s,
            _ => return Err(self.error(format!("`{field}` names no material"))),
        };
        let m = materials
            .iter()
            .find(|m| &m.name == name)
            .ok_or_else(|| self.error(format!("material `{name}` is not defined")))?;
        MaterialLaw::build(m)
    }
}

/// The study's metadata fields that no stage reads (they describe the
/// study): `tests/study_fields.rs` checks they reach [`super::model::Meta`].
pub const METADATA_BLOCK: &str = "study";

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_misspelt_or_mistyped_read_is_an_error() {
        let study = crate::study::check_source(
            "study s {}\nmaterial c = elastic { E = 1 MPa, nu = 0.3 }\n\
             specimen b = layered_block { cartilage = c, bone = c }\n\
             variant u = unconfined\nload l = compression { strain = 10 % }\n",
        )
        .unwrap();
        let r = Reader::new("specimen", &study.specimens[0]).unwrap();
        assert!(r.length("widht").is_err());
        assert!(r.pressure("width").is_err());
        assert_eq!(r.length("width").unwrap(), Some(10.0));
    }
}
