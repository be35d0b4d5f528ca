//! What each block may contain: its kinds, fields, their types, units and
//! defaults. The checker reads these tables; adding a specimen kind or a
//! material law is adding a row here and a constructor in its stage.

use super::units::Dimension;
use crate::geometry::ParamRange;
use crate::geometry::hip::HipParams;
use crate::geometry::knee;

/// The type of a field.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FieldType {
    /// A number of the given dimension.
    Number(Dimension),
    /// A whole number (counts, seeds).
    Integer,
    /// A 3-vector of the given dimension.
    Vector(Dimension),
    /// Free text in quotes.
    Text,
    /// The name of a material defined in the study.
    MaterialRef,
    /// One of a fixed set of names.
    Choice(&'static [&'static str]),
    /// A bare flag (or `true`/`false`).
    Flag,
}

/// A default value for a field.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Default {
    /// No default: the field is absent unless written (the stage decides).
    None,
    /// A number in SI.
    Number(f64),
    /// A name.
    Name(&'static str),
}

/// One field of a block.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FieldSpec {
    /// The field name.
    pub name: &'static str,
    /// Its type.
    pub ty: FieldType,
    /// Must it be written?
    pub required: bool,
    /// Its default when not written.
    pub default: Default,
    /// The values it may take, if the field limits them.
    pub bounds: Option<Bounds>,
}

/// The closed interval a numeric field's value must lie in (SI units),
/// checked where the field is written and on every value a sweep gives it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounds {
    /// Smallest allowed value.
    pub min: f64,
    /// Largest allowed value.
    pub max: f64,
    /// What the field does, for the error's hint.
    pub hint: &'static str,
}

impl FieldSpec {
    /// The same field, limited to `[min, max]` (SI); `hint` says what the
    /// field does so that a user can pick a value.
    const fn within(self, min: f64, max: f64, hint: &'static str) -> FieldSpec {
        self.bounded(Bounds { min, max, hint })
    }

    /// The same field, limited to the geometry's published range `r`
    /// (given in mm, deg or plain numbers) times `scale`, its unit in SI
    /// (`MM`, `DEG` or 1).
    const fn ranged(self, r: ParamRange, scale: f64, hint: &'static str) -> FieldSpec {
        self.within(r.min * scale, r.max * scale, hint)
    }

    /// The same field, limited to `b` (a range several fields share).
    const fn bounded(self, b: Bounds) -> FieldSpec {
        FieldSpec {
            bounds: Some(b),
            ..self
        }
    }
}

const fn req(name: &'static str, ty: FieldType) -> FieldSpec {
    FieldSpec {
        name,
        ty,
        required: true,
        default: Default::None,
        bounds: None,
    }
}

const fn opt(name: &'static str, ty: FieldType) -> FieldSpec {
    FieldSpec {
        name,
        ty,
        required: false,
        default: Default::None,
        bounds: None,
    }
}

const fn def(name: &'static str, ty: FieldType, value: f64) -> FieldSpec {
    FieldSpec {
        name,
        ty,
        required: false,
        default: Default::Number(value),
        bounds: None,
    }
}

const fn choice(
    name: &'static str,
    options: &'static [&'static str],
    default: &'static str,
) -> FieldSpec {
    FieldSpec {
        name,
        ty: FieldType::Choice(options),
        required: false,
        default: Default::Name(default),
        bounds: None,
    }
}

use Dimension as D;
use FieldType::*;

/// One kind of a block (`neo_hookean` for `material`).
#[derive(Debug, Clone, Copy)]
pub struct KindSpec {
    /// The kind's name.
    pub name: &'static str,
    /// What it is, for hints.
    pub doc: &'static str,
    /// Its fields.
    pub fields: &'static [FieldSpec],
}

/// One block keyword.
#[derive(Debug, Clone, Copy)]
pub struct BlockSpec {
    /// The keyword.
    pub keyword: &'static str,
    /// Does the block have a name (`material cartilage`)?
    pub named: bool,
    /// May it appear more than once?
    pub repeated: bool,
    /// Its kinds; a block with a single kind named like the keyword takes no `= kind`.
    pub kinds: &'static [KindSpec],
}

/// A hip from segmentation surfaces (`crate::geometry::surface_hip`).
const SURFACE_HIP_FIELDS: &[FieldSpec] = &[
    // paths relative to the directory arthro runs in
    req("femoral_cartilage", Text),
    req("acetabular_cartilage", Text),
    choice("units", &["mm", "cm", "m"], "mm"),
    // which way the files' axes point; `axes`: frame_right, frame_anterior
    // and frame_superior give the patient's directions in file coordinates
    req("frame", Choice(&["lps", "ras", "axes"])),
    opt("frame_right", Vector(D::NONE)),
    opt("frame_anterior", Vector(D::NONE)),
    opt("frame_superior", Vector(D::NONE)),
    req("side", Choice(&["left", "right"])),
    opt("body_weight", Number(D::FORCE)),
    req("cartilage", MaterialRef),
    req("bone", MaterialRef),
    def("femoral_cortical_thickness", Number(D::LENGTH), 1.5e-3),
    def("acetabular_cortical_thickness", Number(D::LENGTH), 1.5e-3),
    def("min_thickness", Number(D::LENGTH), 0.3e-3).within(
        0.01e-3,
        2e-3,
        "the thinnest real cartilage that is meshed (the layers taper to nothing at their edges)",
    ),
];

const HIP_FIELDS: &[FieldSpec] = &[
    def("seed", Integer, 4.0),
    opt("body_weight", Number(D::FORCE)),
    req("cartilage", MaterialRef),
    req("bone", MaterialRef),
    opt("femoral_articular_radius", Number(D::LENGTH)),
    opt("femoral_thickness", Number(D::LENGTH)),
    opt("acetabular_thickness", Number(D::LENGTH)),
    // the seeded fields' amplitudes (HipParams ε, τ_f, τ_a, Δ): 0 turns a
    // field off; the ranges stay well inside the 1.3 mm layers
    opt("articular_irregularity", Number(D::LENGTH)).ranged(
        HipParams::ARTICULAR_IRREGULARITY,
        MM,
        "the RMS roughness shared by both articular surfaces (0.05 mm by default); 0 makes them smooth",
    ),
    opt("femoral_thickness_variation", Number(D::LENGTH)).ranged(
        HipParams::THICKNESS_VARIATION,
        MM,
        "the RMS of the femoral cartilage's irregular thickness variation (a calibrated constant); 0 gives an even layer",
    ),
    opt("acetabular_thickness_variation", Number(D::LENGTH)).ranged(
        HipParams::THICKNESS_VARIATION,
        MM,
        "the RMS of the acetabular cartilage's thickness variation (a calibrated constant); 0 gives an even layer",
    ),
    opt("incongruity", Number(D::LENGTH)).ranged(
        HipParams::INCONGRUITY,
        MM,
        "the joint space's polar growth away from the rest contact point (0.25 mm by default); 0 makes the surfaces congruent",
    ),
    // relative spread of the incongruity over the surface (HipParams κ)
    opt("incongruity_variation", Number(D::NONE)).ranged(
        HipParams::INCONGRUITY_VARIATION,
        1.0,
        "it scales the gap's irregular part against its mean: 0 gives a smooth gap, 1 one that varies as much as its mean (floored at a fifth of it)",
    ),
    // extra depth of the acetabular dome over the rim (HipParams D): the
    // head meets the socket at its periphery first
    opt("dome_incongruity", Number(D::LENGTH)).ranged(
        HipParams::DOME_INCONGRUITY,
        MM,
        "the acetabular articular surface is deepened towards the dome by this much (zero at the rim), so the head meets the socket at its periphery first",
    ),
    // mean of a patchy gap that closes only in places (HipParams L)
    opt("local_incongruity", Number(D::LENGTH)).ranged(
        HipParams::LOCAL_INCONGRUITY,
        MM,
        "a gap of this mean, seeded and irregular, that closes only in places: patches of first contact in the loaded zone",
    ),
    // the shortest wavelength of the irregular surface and thickness fields
    // (HipParams sh_max_degree)
    opt("irregularity_max_degree", Integer).ranged(
        HipParams::SH_MAX_DEGREE,
        1.0,
        "the highest spherical-harmonic degree of the specimen's irregular fields; degree l has a wavelength of about 2 pi R / l (8, the default, is about 20 mm on the femoral head)",
    ),
    // the zonal (conchoid-like) femoral thickness term, a calibrated constant
    opt("femoral_conchoid_amplitude", Number(D::LENGTH)).ranged(
        HipParams::FEMORAL_CONCHOID_AMPLITUDE,
        MM,
        "the RMS of the femoral cartilage's zonal (conchoid-like) thickness term about the head axis, signed (a calibrated constant)",
    ),
    // FE with deformable bone. backed: the cortical shells rest on their
    // support (inner femoral and outer acetabular surface held); hollow:
    // trabecular bone omitted, as in Anderson 2010: the shells are meshed
    // past the cartilage (femoral down to `femoral_shell_extent` about the
    // head axis, acetabular across fossa and notch) and held only there
    choice("bone_support", &["backed", "hollow"], "backed"),
    // its lower end is the cartilage coverage (a rule of the checker)
    opt("femoral_shell_extent", Number(D::ANGLE)).within(
        10.0 * DEG,
        180.0 * DEG,
        "the hollow femoral shell runs from the cartilage down the head to the neck, about the head axis (140 deg in the bundled studies)",
    ),
    opt("femoral_cortical_thickness", Number(D::LENGTH)),
    opt("acetabular_cortical_thickness", Number(D::LENGTH)),
    // the angles: the geometry's own ranges (`HipParams::validate`), so that
    // a bad one is reported at its place in the study
    opt("contact_polar", Number(D::ANGLE)).ranged(
        HipParams::CONTACT_POLAR_DEG,
        DEG,
        "the rest contact point's angle from the acetabular pole (40 deg by default)",
    ),
    opt("contact_azimuth", Number(D::ANGLE)).ranged(
        HipParams::CONTACT_AZIMUTH_DEG,
        DEG,
        "the rest contact point's azimuth about the acetabular pole (0 deg by default)",
    ),
    opt("femoral_coverage", Number(D::ANGLE)).ranged(
        HipParams::FEMORAL_COVERAGE_DEG,
        DEG,
        "the femoral cartilage cap's half-angle about the head axis (115 deg by default)",
    ),
    opt("acetabular_inclination", Number(D::ANGLE)).ranged(
        HipParams::ACETABULAR_INCLINATION_DEG,
        DEG,
        "the acetabular opening axis's angle from vertical (45 deg by default)",
    ),
    opt("acetabular_anteversion", Number(D::ANGLE)).ranged(
        HipParams::ACETABULAR_ANTEVERSION_DEG,
        DEG,
        "the acetabular opening's anteversion, negative for retroversion (20 deg by default)",
    ),
    opt("rim", Number(D::ANGLE)).ranged(
        HipParams::RIM_DEG,
        DEG,
        "the acetabular cartilage rim's angle from the pole (85 deg by default)",
    ),
    opt("fossa", Number(D::ANGLE)).ranged(
        HipParams::FOSSA_DEG,
        DEG,
        "the fossa boundary's mean angle from the pole (36 deg by default)",
    ),
    opt("notch_width", Number(D::ANGLE)).ranged(
        HipParams::NOTCH_WIDTH_DEG,
        DEG,
        "the inferior acetabular notch's full azimuthal width (50 deg by default)",
    ),
];

/// A knee hole's medio-lateral offset from the condyle centre line (signed;
/// the geometry also keeps the hole inside the condyle).
const OFFSET: Bounds = Bounds {
    min: -25e-3,
    max: 25e-3,
    hint: "the hole's medio-lateral offset from the condyle centre line, +x (0 mm by default); the hole must stay on the condyle",
};

/// The most cases a study may expand to unless its `study` block sets
/// `max_cases`: `check` refuses more, counting without making them.
pub const DEFAULT_MAX_CASES: u64 = 100_000;

/// The longest name (of a study, specimen, variant, load, claim,
/// calibration or candidate), in characters: names make file and folder
/// names (a case's ParaView file joins three of them), which most
/// filesystems limit to 255 bytes.
pub const MAX_NAME_CHARS: usize = 64;

/// One millimetre in metres (lengths are stored in SI).
const MM: f64 = 1e-3;

/// One degree in radians (angles are stored in SI).
const DEG: f64 = std::f64::consts::PI / 180.0;

/// Knee flexion: the range the femur is placed over (`place_femur`).
const FLEXION: Bounds = Bounds {
    min: knee::FLEXION_DEG.min * DEG,
    max: knee::FLEXION_DEG.max * DEG,
    hint: "the knee's flexion angle, negative for hyperextension (0 deg by default)",
};

/// Largest load tilt (varus–valgus, flexion-axis misalignment) a study
/// may prescribe, deg: a test-fixture misalignment, not a different load.
pub const MAX_LOAD_TILT_DEG: f64 = 10.0;

const LOAD_TILT: Bounds = Bounds {
    min: -MAX_LOAD_TILT_DEG * DEG,
    max: MAX_LOAD_TILT_DEG * DEG,
    hint: "a misalignment of the test fixture (0 deg by default)",
};

/// Where a pad may be placed: within 200 mm of the plateau's origin.
const PAD_PLACEMENT: Bounds = Bounds {
    min: -200.0 * MM,
    max: 200.0 * MM,
    hint: "the outer corner of the pad's sensel (0, 0) in the plateau plane (x medio-lateral, y antero-posterior)",
};

/// The `sensor` block: the pressure film of a knee study.
const SENSOR_FIELDS: &[FieldSpec] = &[
    choice(
        "model",
        &[
            "grid",
            "tekscan_4000",
            "kscan_4000",
            "tekscan_5051",
            "custom",
        ],
        "grid",
    ),
    opt("threshold", Number(D::PRESSURE)).within(
        0.0,
        100e6,
        "readings at or below it are 0 (0.1 MPa by default)",
    ),
    opt("saturation", Number(D::PRESSURE)).within(
        1e3,
        1e9,
        "the film's saturation pressure: readings are clamped to it (none by default)",
    ),
    opt("frame", Integer),
];

/// A `pad` of the film: its compartment, placement and (for `custom`
/// films) its grid.
const PAD_FIELDS: &[FieldSpec] = &[
    req("side", Choice(&["medial", "lateral", "both"])),
    opt("origin_x", Number(D::LENGTH)).bounded(PAD_PLACEMENT),
    opt("origin_y", Number(D::LENGTH)).bounded(PAD_PLACEMENT),
    def("rotation", Number(D::ANGLE), 0.0).within(
        -180.0 * DEG,
        180.0 * DEG,
        "the angle of the pad's columns from the plateau's x axis",
    ),
    opt("rows", Integer),
    opt("cols", Integer),
    opt("pitch", Number(D::LENGTH)).within(0.1 * MM, 20.0 * MM, "centre-to-centre sensel spacing"),
];

/// Most sensel rows or columns of a `custom` pad.
pub const MAX_PAD_SENSELS_PER_SIDE: usize = 512;

const LOAD_FIELDS: &[FieldSpec] = &[
    opt("force", Vector(D::FORCE)),
    opt("magnitude", Number(D::FORCE)),
    opt("direction", Vector(D::NONE)),
];

const VARIANT_THICKNESS: &[FieldSpec] = &[opt("thickness", Number(D::LENGTH))];

const KNEE_FIELDS: &[FieldSpec] = &[
    def("seed", Integer, 1.0),
    req("cartilage", MaterialRef),
    def("bone_k", Number(D::PRESSURE), 100.5e6),
    def("bone_nu", Number(D::NONE), 0.3),
    opt("rigid_bone", Flag),
    opt("placement_gap", Number(D::LENGTH)).within(
        0.0,
        5e-3,
        "the gap the femur is placed at above the plateau before it is loaded (0.05 mm by default)",
    ),
];

/// Where a knee hole is and how big (the fill fields follow per kind).
const HOLE_FIELDS: &[FieldSpec] = &[
    choice("condyle", &["medial", "lateral"], "medial"),
    def("offset", Number(D::LENGTH), 0.0).bounded(OFFSET),
    opt("site_flexion", Number(D::ANGLE)).bounded(FLEXION),
    def("diameter", Number(D::LENGTH), 6.35e-3),
    def("depth", Number(D::LENGTH), 10e-3),
];

const GRAFT_FIELDS: &[FieldSpec] = &[
    choice("condyle", &["medial", "lateral"], "medial"),
    def("offset", Number(D::LENGTH), 0.0).bounded(OFFSET),
    opt("site_flexion", Number(D::ANGLE)).bounded(FLEXION),
    def("diameter", Number(D::LENGTH), 6.35e-3),
    def("depth", Number(D::LENGTH), 10e-3),
    def("length", Number(D::LENGTH), 10e-3),
    // default: seated on the hole bottom, recess = depth − length
    opt("recess", Number(D::LENGTH)).within(
        0.0,
        50e-3,
        "how far below flush the plug's top sits (0 = flush; default: seated on the hole bottom, depth − length)",
    ),
    def("bvtv", Number(D::NONE), 0.646),
];

const PIN_FIELDS: &[FieldSpec] = &[
    choice("condyle", &["medial", "lateral"], "medial"),
    def("offset", Number(D::LENGTH), 0.0).bounded(OFFSET),
    opt("site_flexion", Number(D::ANGLE)).bounded(FLEXION),
    def("diameter", Number(D::LENGTH), 6.35e-3),
    def("depth", Number(D::LENGTH), 10e-3),
    def("length", Number(D::LENGTH), 10e-3),
    // default: seated on the hole bottom, recess = depth − length
    opt("recess", Number(D::LENGTH)).within(
        0.0,
        50e-3,
        "how far below flush the plug's top sits (0 = flush; default: seated on the hole bottom, depth − length)",
    ),
    choice("material", &["steel", "rigid"], "steel"),
];

/// Largest element count along a side of an indentation layer.
pub const MAX_INDENTATION_ELEMENTS: f64 = 400.0;

/// Largest element count through an indentation layer's thickness.
pub const MAX_INDENTATION_LAYERS: f64 = 64.0;

/// A rigid sphere pressed into a layer bonded to a rigid base
/// (`crate::contact::indentation`): the contact benchmark of the peers.
const INDENTATION_FIELDS: &[FieldSpec] = &[
    req("radius", Number(D::LENGTH)),
    req("thickness", Number(D::LENGTH)),
    // the full layer's side; the quarter model meshes half of it each way
    req("width", Number(D::LENGTH)),
    req("elements", Integer).within(
        1.0,
        MAX_INDENTATION_ELEMENTS,
        "elements along each side of the meshed part of the layer (the quarter of a `quarter_model`)",
    ),
    req("layers", Integer).within(
        1.0,
        MAX_INDENTATION_LAYERS,
        "elements through the layer's thickness",
    ),
    def("gap", Number(D::LENGTH), 0.1e-3).within(
        0.0,
        10e-3,
        "the sphere's start above the layer (closed geometrically before the solve; 0.1 mm by default)",
    ),
    req("cartilage", MaterialRef),
];

/// Every block the language knows.
pub const BLOCKS: &[BlockSpec] = &[
    BlockSpec {
        keyword: "study",
        named: true,
        repeated: false,
        kinds: &[KindSpec {
            name: "study",
            doc: "the study's name and metadata",
            fields: &[
                opt("title", Text),
                opt("reference", Text),
                opt("doi", Text),
                opt("notes", Text),
                def("max_cases", Integer, DEFAULT_MAX_CASES as f64),
            ],
        }],
    },
    BlockSpec {
        keyword: "specimen",
        named: true,
        repeated: true,
        kinds: &[
            KindSpec {
                name: "synthetic_hip",
                doc: "a seeded synthetic hip: femoral head and acetabulum with cartilage",
                fields: HIP_FIELDS,
            },
            KindSpec {
                name: "layered_block",
                doc: "a cartilage layer bonded on a bone layer, for compression tests",
                fields: &[
                    def("width", Number(D::LENGTH), 10e-3),
                    def("depth", Number(D::LENGTH), 10e-3),
                    def("cartilage_thickness", Number(D::LENGTH), 2e-3),
                    def("bone_thickness", Number(D::LENGTH), 2e-3),
                    req("cartilage", MaterialRef),
                    req("bone", MaterialRef),
                ],
            },
            KindSpec {
                name: "synthetic_knee",
                doc: "a seeded synthetic tibiofemoral joint with cartilage; bone E = bone_k x BV/TV",
                fields: KNEE_FIELDS,
            },
            KindSpec {
                name: "surface_hip",
                doc: "a real hip from segmented cartilage: one closed surface per layer (STL, VTK or OBJ)",
                fields: SURFACE_HIP_FIELDS,
            },
            KindSpec {
                name: "indentation",
                doc: "a rigid sphere pressed into a cartilage layer bonded to a rigid base, frictionless",
                fields: INDENTATION_FIELDS,
            },
        ],
    },
    BlockSpec {
        keyword: "material",
        named: true,
        repeated: true,
        kinds: &[
            KindSpec {
                name: "neo_hookean",
                doc: "neo-Hookean hyperelastic: G with K or nu, or `incompressible`",
                fields: &[
                    req("G", Number(D::PRESSURE)),
                    opt("K", Number(D::PRESSURE)),
                    opt("nu", Number(D::NONE)),
                    opt("incompressible", Flag),
                    // unwritten: uncoupled on mean-dilatation hexes for
                    // `incompressible`, else coupled on displacement hexes
                    opt("law", Choice(&["uncoupled", "coupled"])),
                    opt("formulation", Choice(&["mean_dilatation", "displacement"])),
                ],
            },
            KindSpec {
                name: "elastic",
                doc: "isotropic elastic (St Venant-Kirchhoff in large deformation): E and nu",
                fields: &[req("E", Number(D::PRESSURE)), req("nu", Number(D::NONE))],
            },
            KindSpec {
                name: "rigid",
                doc: "a rigid body",
                fields: &[],
            },
        ],
    },
    BlockSpec {
        keyword: "variant",
        named: true,
        repeated: true,
        kinds: &[
            KindSpec {
                name: "subject_specific",
                doc: "the specimen as it is (SSM)",
                fields: &[],
            },
            KindSpec {
                name: "constant_thickness",
                doc: "subject-specific bone, constant cartilage thickness t = (Ra - Rf)/2 (Model 1)",
                fields: VARIANT_THICKNESS,
            },
            KindSpec {
                name: "rigid_bone",
                doc: "subject-specific geometry, rigid bones (Model 2)",
                fields: &[],
            },
            KindSpec {
                name: "smoothed_cartilage",
                doc: "subject-specific bone, articular surfaces at R = (Ra + Rf)/2 (Model 3)",
                fields: &[],
            },
            KindSpec {
                name: "sphere",
                doc: "best-fit sphere bone, constant thickness (Model 4)",
                fields: VARIANT_THICKNESS,
            },
            KindSpec {
                name: "conchoid",
                doc: "best-fit rotational conchoid bone, constant thickness (Model 5)",
                fields: VARIANT_THICKNESS,
            },
            KindSpec {
                name: "unconfined",
                doc: "block compression with free lateral faces",
                fields: &[],
            },
            KindSpec {
                name: "confined",
                doc: "block compression with lateral faces held in their normal direction",
                fields: &[],
            },
            KindSpec {
                name: "quarter_model",
                doc: "indentation: one quarter of the layer, symmetry planes x = 0 and y = 0",
                fields: &[],
            },
            KindSpec {
                name: "full_model",
                doc: "indentation: the whole layer",
                fields: &[],
            },
            KindSpec {
                name: "intact",
                doc: "knee as it is",
                fields: &[],
            },
            KindSpec {
                name: "defect",
                doc: "knee with an empty drilled hole (osteochondral defect)",
                fields: HOLE_FIELDS,
            },
            KindSpec {
                name: "graft",
                doc: "knee with an osteochondral graft in a drilled hole",
                fields: GRAFT_FIELDS,
            },
            KindSpec {
                name: "pin",
                doc: "knee with a metal pin in a drilled hole",
                fields: PIN_FIELDS,
            },
        ],
    },
    BlockSpec {
        keyword: "load",
        named: true,
        repeated: true,
        kinds: &[
            KindSpec {
                name: "walking",
                doc: "level walking at peak hip force",
                fields: LOAD_FIELDS,
            },
            KindSpec {
                name: "stair_ascent",
                doc: "stair climbing at peak hip force",
                fields: LOAD_FIELDS,
            },
            KindSpec {
                name: "stair_descent",
                doc: "descending stairs at peak hip force",
                fields: LOAD_FIELDS,
            },
            KindSpec {
                name: "static",
                doc: "a static load of given force",
                fields: LOAD_FIELDS,
            },
            KindSpec {
                name: "axial",
                doc: "knee: axial force on the femur at a flexion angle",
                fields: &[
                    req("force", Number(D::FORCE)),
                    def("flexion", Number(D::ANGLE), 0.0).bounded(FLEXION),
                    // the load axis tilted in the frontal plane (positive
                    // loads the medial side more) and the flexion axis
                    // turned about the load axis
                    def("varus_valgus", Number(D::ANGLE), 0.0).bounded(LOAD_TILT),
                    def("flexion_axis", Number(D::ANGLE), 0.0).bounded(LOAD_TILT),
                ],
            },
            KindSpec {
                name: "indentation",
                doc: "indentation: the force on the rigid sphere (force control)",
                fields: &[req("force", Number(D::FORCE))],
            },
            KindSpec {
                name: "compression",
                doc: "block compression: a top displacement, a nominal strain or a top pressure",
                fields: &[
                    opt("displacement", Number(D::LENGTH)),
                    opt("strain", Number(D::NONE)),
                    opt("pressure", Number(D::PRESSURE)),
                ],
            },
        ],
    },
    BlockSpec {
        keyword: "mesh",
        named: false,
        repeated: false,
        kinds: &[KindSpec {
            name: "mesh",
            doc: "meshing settings",
            fields: &[
                def("element_size", Number(D::LENGTH), 1.5e-3),
                def("cartilage_layers", Integer, 3.0),
                def("bone_layers", Integer, 1.0),
            ],
        }],
    },
    BlockSpec {
        keyword: "solver",
        named: false,
        repeated: false,
        kinds: &[KindSpec {
            name: "solver",
            doc: "solver settings",
            fields: &[
                choice("method", &["fe", "dea"], "fe"),
                def("tolerance", Number(D::NONE), 1e-8),
                def("max_iterations", Integer, 25.0),
                def("load_steps", Integer, 1.0),
                def("gap_tolerance", Number(D::LENGTH), 1e-6),
                def("pressure_threshold", Number(D::PRESSURE), 0.1e6),
                // contact settings, read by `indentation` specimens (the hip
                // and knee choose their own: 10 E/h, augmented)
                opt("penalty", Number(D::PENALTY)),
                choice("penalty_area", &["reference", "current"], "reference"),
                choice("augmentation", &["on", "off"], "on"),
            ],
        }],
    },
    BlockSpec {
        keyword: "sensor",
        named: false,
        repeated: false,
        kinds: &[KindSpec {
            name: "sensor",
            doc: "knee: the pressure film (a Tekscan model with its pads placed by `pad` blocks, a custom film, or the default grid)",
            fields: SENSOR_FIELDS,
        }],
    },
    BlockSpec {
        keyword: "pad",
        named: true,
        repeated: true,
        kinds: &[KindSpec {
            name: "pad",
            doc: "knee: one pad of the film, its compartment and placement",
            fields: PAD_FIELDS,
        }],
    },
    BlockSpec {
        keyword: "diagnosis",
        named: false,
        repeated: false,
        kinds: &[KindSpec {
            name: "diagnosis",
            doc: "knee: the gap diagnosis (`arthro diagnose`, `blindtest`; `--forward` overrides): `forward` = fe (each case's solved FE field), dea (the elastic-foundation model) or solver (the study's solver method); never part of a key",
            fields: &[choice("forward", &["solver", "fe", "dea"], "solver")],
        }],
    },
    BlockSpec {
        keyword: "executor",
        named: false,
        repeated: false,
        kinds: &[KindSpec {
            name: "executor",
            doc: "Slurm settings for `arthro run --executor slurm` (command-line options override them; never part of a key)",
            fields: &[
                opt("partition", Text),
                opt("account", Text),
                opt("time", Text),
                opt("mem", Text),
                opt("sbatch", Text),
            ],
        }],
    },
];

/// The spec of a block keyword.
pub fn block(keyword: &str) -> Option<&'static BlockSpec> {
    BLOCKS.iter().find(|b| b.keyword == keyword)
}

/// The dimension of `field` of an entity of `kind` in `collection` when it
/// is a number (a fit or sweep can set it), `None` when the kind has no
/// such field or it is not a number (a vector `force`, a name).
pub fn number_field(collection: &str, kind: &str, field: &str) -> Option<Dimension> {
    block(collection)?
        .kinds
        .iter()
        .find(|k| k.name == kind)?
        .fields
        .iter()
        .find(|f| f.name == field)
        .and_then(|f| match f.ty {
            FieldType::Number(d) => Some(d),
            _ => None,
        })
}

/// Every keyword that may start an item, for "did you mean".
pub fn keywords() -> impl Iterator<Item = &'static str> {
    BLOCKS
        .iter()
        .map(|b| b.keyword)
        .chain(["sweep", "output", "claim", "calibrate", "candidate"])
}

/// The specimen kinds a variant or load kind applies to.
pub fn applies_to(keyword: &str, kind: &str) -> &'static [&'static str] {
    match (keyword, kind) {
        ("variant", "unconfined" | "confined") | ("load", "compression") => &["layered_block"],
        ("variant", "intact" | "defect" | "graft" | "pin") | ("load", "axial") => {
            &["synthetic_knee"]
        }
        ("variant", "quarter_model" | "full_model") | ("load", "indentation") => &["indentation"],
        ("variant", _) | ("load", _) => &["synthetic_hip", "surface_hip"],
        _ => &[],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An angle may be zero or negative (a flexion of 0 deg, a retroverted
    /// socket), so the checker's "greater than zero" rule for dimensioned
    /// numbers must never judge one: every angle field carries its range.
    #[test]
    fn every_angle_field_has_a_range() {
        let mut angles = 0;
        for b in BLOCKS {
            for k in b.kinds {
                for f in k.fields {
                    if f.ty == FieldType::Number(Dimension::ANGLE) {
                        angles += 1;
                        let r = f
                            .bounds
                            .unwrap_or_else(|| panic!("{} has no range", f.name));
                        assert!(r.min < r.max, "{}", f.name);
                        if let Default::Number(d) = f.default {
                            assert!((r.min..=r.max).contains(&d), "{} default", f.name);
                        }
                    }
                }
            }
        }
        assert!(angles >= 12, "{angles} angle fields");
    }

    /// Writing a field's default must check: a dimensioned default of 0
    /// or below needs a range that contains it (else "must be positive").
    #[test]
    fn every_default_can_be_written() {
        for b in BLOCKS {
            for k in b.kinds {
                for f in k.fields {
                    if let (FieldType::Number(dim), Default::Number(d)) = (f.ty, f.default)
                        && dim != Dimension::NONE
                        && d <= 0.0
                    {
                        let r = f
                            .bounds
                            .unwrap_or_else(|| panic!("{} has no range", f.name));
                        assert!((r.min..=r.max).contains(&d), "{}", f.name);
                    }
                }
            }
        }
    }
}
