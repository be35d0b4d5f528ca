//! The specimen kinds, typed: synthetic and surface hips, the layered
//! block, the synthetic knee.

use super::*;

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
    pub(super) fn build(r: &Reader<'_>, materials: &[Entity]) -> Result<SurfaceHip, ModelError> {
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
