//! Every field of the schema reaches a stage: for each block, kind and
//! field of `study::schema::BLOCKS`, a small study that uses the kind is
//! checked, the field is set (on the checked entity, as a sweep sets it) to
//! a value distinct from the one it had, and the stages the standard
//! pipeline plans for the study's cases must change (their keyed recipes,
//! or why a stage cannot be computed). A field that no stage reads — a
//! misspelt read, or a field the language accepts and ignores — fails
//! here. The `study` block's metadata fields reach `Study::meta` instead.
//! Cost: planning only (no stage is computed), well under a second.

use arthro::runner::stages::StandardPipeline;
use arthro::runner::{Pipeline, StagePlan};
use arthro::study::Param;
use arthro::study::model::Entity;
use arthro::study::schema::{BLOCKS, Default, FieldSpec, FieldType};
use arthro::study::units::Dimension;

/// A study whose specimen, variant and load have the given kinds: the hip
/// (hollow bone, so that the shell extent is read; a %BW load, so that the
/// body weight is read), the surface hip, the block or the knee, by the
/// kind asked for.
fn study_for(block: &str, kind: &str) -> String {
    let hip = |variant: &str, load: &str| {
        format!(
            "study s {{}}\n\
             material c = neo_hookean {{ G = 13.6 MPa, nu = 0.45 }}\n\
             material b = elastic {{ E = 17 GPa, nu = 0.29 }}\n\
             material other = elastic {{ E = 5 GPa, nu = 0.2 }}\n\
             specimen x = synthetic_hip {{ cartilage = c, bone = b, body_weight = 800 N, bone_support = hollow }}\n\
             variant v = {variant}\n\
             load l = {load} {{ magnitude = 238 %BW, direction = (0, 0, 1) }}\n"
        )
    };
    let block_study = |variant: &str| {
        format!(
            "study s {{}}\n\
             material c = neo_hookean {{ G = 1 MPa, nu = 0.3 }}\n\
             material b = elastic {{ E = 100 MPa, nu = 0.3 }}\n\
             material other = elastic {{ E = 5 GPa, nu = 0.2 }}\n\
             specimen x = layered_block {{ cartilage = c, bone = b }}\n\
             variant v = {variant}\n\
             load l = compression {{ strain = 10 % }}\n"
        )
    };
    let knee = |variant: &str| {
        format!(
            "study s {{}}\n\
             material c = neo_hookean {{ G = 1.37 MPa, K = 16.67 MPa }}\n\
             material other = neo_hookean {{ G = 2 MPa, K = 20 MPa }}\n\
             specimen x = synthetic_knee {{ cartilage = c }}\n\
             variant v = {variant}\n\
             load l = axial {{ force = 500 N }}\n"
        )
    };
    // the bundled LibHip m4 left, its LPS frame written as explicit axes so
    // that the axes are read
    let surface_hip = "study s {}\n\
         material c = neo_hookean { G = 13.6 MPa, nu = 0.45 }\n\
         material b = elastic { E = 17 GPa, nu = 0.29 }\n\
         material other = elastic { E = 5 GPa, nu = 0.2 }\n\
         specimen x = surface_hip {\n\
             femoral_cartilage = \"data/libhip/m4_cg_jnt_lhip_fc_wo_gap.stl\"\n\
             acetabular_cartilage = \"data/libhip/m4_cg_jnt_lhip_ac_wo_gap.stl\"\n\
             frame = axes, frame_right = (-1, 0, 0), frame_anterior = (0, -1, 0)\n\
             frame_superior = (0, 0, 1), side = left\n\
             cartilage = c, bone = b, body_weight = 800 N\n\
         }\n\
         variant v = constant_thickness\n\
         load l = walking { magnitude = 238 %BW, direction = (0, 0, 1) }\n"
        .to_string();
    let indentation = |variant: &str| {
        format!(
            "study s {{}}\n\
             material c = neo_hookean {{ G = 13.6 MPa, K = 675.5 MPa }}\n\
             material other = neo_hookean {{ G = 2 MPa, K = 20 MPa }}\n\
             specimen x = indentation {{ radius = 25 mm, thickness = 1.5 mm, width = 24 mm, elements = 4, layers = 2, cartilage = c }}\n\
             variant v = {variant}\n\
             load l = indentation {{ force = 2000 N }}\n\
             solver {{ penalty = 2000 MPa/mm }}\n"
        )
    };
    match (block, kind) {
        ("specimen", "indentation") | ("load", "indentation") => indentation("quarter_model"),
        ("variant", "quarter_model" | "full_model") => indentation(kind),
        // a custom film, so that every pad field is read
        ("sensor" | "pad", _) => {
            knee("intact")
                + "sensor { model = custom, threshold = 0.2 MPa, saturation = 8 MPa }\n\
                   pad p { side = medial, origin_x = -30 mm, origin_y = -10 mm, rows = 20, cols = 16, pitch = 1.27 mm }\n"
        }
        ("specimen", "layered_block") => block_study("unconfined"),
        ("specimen", "surface_hip") => surface_hip,
        ("specimen", "synthetic_knee") => knee("intact"),
        ("variant", "unconfined" | "confined") => block_study(kind),
        ("variant", "intact" | "defect" | "graft" | "pin") => knee(kind),
        ("variant", _) => hip(kind, "walking"),
        ("load", "compression") => block_study("unconfined"),
        ("load", "axial") => knee("intact"),
        ("load", _) => hip("constant_thickness", kind),
        // specimens, materials, mesh and solver on the hip
        _ => hip("constant_thickness", "walking"),
    }
}

/// The entity a field of `block`/`kind` is set on in [`study_for`]'s study.
fn target<'s>(study: &'s mut arthro::study::Study, block: &str, kind: &str) -> &'s mut Entity {
    match block {
        "specimen" => &mut study.specimens[0],
        "variant" => &mut study.variants[0],
        "load" => &mut study.loads[0],
        "mesh" => &mut study.mesh,
        "solver" => &mut study.solver,
        "sensor" => study.sensor.as_mut().expect("the sensor block"),
        "pad" => &mut study.pads[0],
        "material" => {
            let name = if kind == "neo_hookean" { "c" } else { "b" };
            study
                .materials
                .iter_mut()
                .find(|m| m.name == name)
                .expect("the material")
        }
        other => panic!("no target for block `{other}`"),
    }
}

/// A value for `f` other than `old` (the entity's current value).
fn distinct(f: &FieldSpec, old: Option<&Param>) -> Param {
    let old_number = match old {
        Some(Param::Number(v, _)) => Some(*v),
        _ => match f.default {
            Default::Number(v) => Some(v),
            _ => None,
        },
    };
    match f.ty {
        FieldType::Number(dim) => {
            let v = match (f.bounds, old_number) {
                (Some(b), _) => b.min + 0.37 * (b.max - b.min),
                (None, Some(v)) if v != 0.0 => v * 0.87,
                (None, _) => match dim {
                    Dimension::LENGTH => 1.37e-3,
                    Dimension::FORCE => 1370.0,
                    Dimension::PRESSURE => 1.37e6,
                    _ => 0.137,
                },
            };
            assert_ne!(Some(v), old_number, "{}: pick another value", f.name);
            Param::Number(v, dim)
        }
        FieldType::Integer => {
            let v = match (f.bounds, old_number) {
                (Some(b), _) => (b.min + 0.37 * (b.max - b.min)).round(),
                (None, Some(v)) => v + 2.0,
                (None, None) => 7.0,
            };
            Param::Number(v, Dimension::NONE)
        }
        FieldType::Vector(dim) => {
            if dim == Dimension::NONE {
                Param::Vector([0.1, 0.2, 0.97], dim)
            } else {
                Param::Vector([100.0, 200.0, 3000.0], dim)
            }
        }
        FieldType::Choice(options) => {
            let current = match (old, f.default) {
                (Some(Param::Name(s)), _) => s.clone(),
                (_, Default::Name(d)) => d.to_string(),
                _ => String::new(),
            };
            let other = options
                .iter()
                .find(|o| **o != current)
                .expect("a choice has two options");
            Param::Name(other.to_string())
        }
        FieldType::Flag => Param::Flag(true),
        FieldType::MaterialRef => Param::Name("other".into()),
        FieldType::Text => Param::Text("distinct".into()),
    }
}

/// Fields that exclude others: setting one removes the alternatives the
/// base study wrote (a sweep of them is refused for the same reason).
fn alternatives(kind: &str, field: &str) -> &'static [&'static str] {
    match (kind, field) {
        ("neo_hookean", "K" | "incompressible") => &["nu"],
        ("compression", "displacement" | "pressure") => &["strain"],
        (_, "force") => &["magnitude", "magnitude_bw", "direction"],
        (_, "magnitude") => &["magnitude_bw"],
        _ => &[],
    }
}

/// What the pipeline plans for every case of `study`, as text.
fn planned(study: &arthro::study::Study) -> String {
    let cases = arthro::study::expand(study).expect("the cases expand");
    let mut out = String::new();
    for c in &cases {
        for p in StandardPipeline.plan(c) {
            match p {
                StagePlan::Run(s) => out.push_str(&format!("{:?} {}\n", s.stage, s.params)),
                StagePlan::NotComputable { stage, reason } => {
                    out.push_str(&format!("{stage:?} not computable: {reason}\n"))
                }
            }
        }
    }
    out
}

#[test]
fn every_schema_field_reaches_a_stage() {
    let mut checked = 0;
    let mut unread = Vec::new();
    for b in BLOCKS
        .iter()
        .filter(|b| !["study", "executor", "diagnosis"].contains(&b.keyword))
    {
        for k in b.kinds {
            for f in k.fields {
                if (b.keyword, f.name) == ("sensor", "frame") {
                    // read by `arthro diagnose`, not a stage (below)
                    checked += 1;
                    continue;
                }
                let source = study_for(b.keyword, k.name);
                let base = arthro::study::check_source(&source)
                    .unwrap_or_else(|e| panic!("{}.{}: {e:?}\n{source}", b.keyword, k.name));
                let mut study = base.clone();
                let e = target(&mut study, b.keyword, k.name);
                assert_eq!(e.kind, k.name, "the study for {} uses the kind", k.name);
                let value = distinct(f, e.params.get(f.name));
                for a in alternatives(k.name, f.name) {
                    e.params.remove(*a);
                }
                e.params.insert(f.name.to_string(), value);
                if planned(&study) == planned(&base) {
                    unread.push(format!("{}.{}.{}", b.keyword, k.name, f.name));
                }
                checked += 1;
            }
        }
    }
    assert!(
        unread.is_empty(),
        "schema fields that no stage reads: {unread:?}"
    );
    // the schema's field rows, counted independently of the loop above
    let rows: usize = BLOCKS
        .iter()
        .filter(|b| !["study", "executor", "diagnosis"].contains(&b.keyword))
        .flat_map(|b| b.kinds)
        .map(|k| k.fields.len())
        .sum();
    assert_eq!(checked, rows);
    assert!(checked >= 90, "{checked} fields");
}

/// The `study` block's fields are the study's metadata.
#[test]
fn metadata_fields_reach_the_study() {
    let s = |fields: &str| {
        arthro::study::check_source(&format!(
            "study s {{ {fields} }}\nmaterial c = elastic {{ E = 1 MPa, nu = 0.3 }}\n\
             specimen x = layered_block {{ cartilage = c, bone = c }}\n\
             variant v = unconfined\nload l = compression {{ strain = 10 % }}\n"
        ))
        .unwrap()
        .meta
    };
    assert_eq!(s("title = \"T\"").title.as_deref(), Some("T"));
    assert_eq!(s("reference = \"R\"").reference.as_deref(), Some("R"));
    assert_eq!(s("doi = \"D\"").reference.as_deref(), Some("D"));
    assert_eq!(s("notes = \"N\"").notes.as_deref(), Some("N"));
    let study = arthro::study::schema::block("study").unwrap();
    let names: Vec<&str> = study.kinds[0].fields.iter().map(|f| f.name).collect();
    assert_eq!(names, ["title", "reference", "doi", "notes", "max_cases"]);
    // max_cases caps the expansion at check time
    let two = |limit: &str| {
        arthro::study::check_source(&format!(
            "study s {{ {limit} }}\nmaterial c = elastic {{ E = 1 MPa, nu = 0.3 }}\n\
             specimen x = layered_block {{ cartilage = c, bone = c }}\n\
             variant v = unconfined\nvariant w = confined\n\
             load l = compression {{ strain = 10 % }}\n"
        ))
    };
    assert!(two("max_cases = 2").is_ok());
    assert!(two("max_cases = 1").is_err());
}

/// The `executor` block's fields are the study's Slurm settings (they
/// reach no stage: how a stage is scheduled never changes its result);
/// `time` and `mem` name only stages that run as jobs.
#[test]
fn executor_fields_reach_the_study() {
    let s = |fields: &str| {
        arthro::study::check_source(&format!(
            "study s {{ }}\nmaterial c = elastic {{ E = 1 MPa, nu = 0.3 }}\n\
             specimen x = layered_block {{ cartilage = c, bone = c }}\n\
             variant v = unconfined\nload l = compression {{ strain = 10 % }}\n\
             executor {{ {fields} }}\n"
        ))
    };
    let e = s(
        "partition = \"compute\", account = \"lab42\", time = \"1:00:00,solve=4:00:00\", \
               mem = \"solve=8G\", sbatch = \"--qos=normal  --exclusive\"",
    )
    .unwrap()
    .executor;
    assert_eq!(e.partition.as_deref(), Some("compute"));
    assert_eq!(e.account.as_deref(), Some("lab42"));
    assert_eq!(e.time.as_deref(), Some("1:00:00,solve=4:00:00"));
    assert_eq!(e.mem.as_deref(), Some("solve=8G"));
    assert_eq!(e.sbatch, ["--qos=normal", "--exclusive"]);
    let executor = arthro::study::schema::block("executor").unwrap();
    let names: Vec<&str> = executor.kinds[0].fields.iter().map(|f| f.name).collect();
    assert_eq!(names, ["partition", "account", "time", "mem", "sbatch"]);
    let errors = s("time = \"solves=1:00:00\", mem = \"measure=1G\"").unwrap_err();
    let texts: Vec<&str> = errors.iter().map(|d| d.message.as_str()).collect();
    assert_eq!(
        texts,
        [
            "`solves` in `time` is not a stage that runs as a job",
            "`measure` in `mem` is not a stage that runs as a job"
        ]
    );
    assert_eq!(errors[0].hint.as_deref(), Some("did you mean `solve`?"));
}

/// The `sensor` block's `frame` is the I-Scan frame `arthro diagnose`
/// reads where a data file names none (no stage reads it).
#[test]
fn sensor_frame_reaches_the_film() {
    let src = "study s {}\n\
         material c = neo_hookean { G = 1.37 MPa, K = 16.67 MPa }\n\
         specimen x = synthetic_knee { cartilage = c }\n\
         variant v = intact\n\
         load l = axial { force = 500 N }\n\
         sensor { model = tekscan_4000, frame = 12 }\n";
    let s = arthro::study::check_source(src).unwrap();
    let film = arthro::study::typed::Sensor::build(s.sensor.as_ref().unwrap(), &s.pads).unwrap();
    assert_eq!(film.frame, Some(12));
}

/// The `diagnosis` block's `forward` is the forward model `arthro
/// diagnose` and `blindtest` use (no stage reads it, so it enters no key):
/// by default the study's solver method, `fe` or `dea` when written, the
/// command line's `--forward` over both.
#[test]
fn diagnosis_forward_reaches_the_diagnosis() {
    use arthro::diagnosis::forward_of_study;
    use arthro::study::typed::Forward;
    let study = |solver: &str, diagnosis: &str| {
        arthro::study::check_source(&format!(
            "study s {{}}\n\
             material c = neo_hookean {{ G = 1.37 MPa, K = 16.67 MPa }}\n\
             specimen x = synthetic_knee {{ cartilage = c }}\n\
             variant v = intact\n\
             load l = axial {{ force = 500 N }}\n\
             solver {{ method = {solver} }}\n{diagnosis}"
        ))
        .unwrap()
    };
    let forward = |s: &arthro::study::Study, flag| forward_of_study(s, flag).unwrap();
    assert_eq!(forward(&study("fe", ""), None), Forward::Fe);
    assert_eq!(forward(&study("dea", ""), None), Forward::Dea);
    let fe_dea = study("fe", "diagnosis { forward = dea }\n");
    assert_eq!(forward(&fe_dea, None), Forward::Dea);
    assert_eq!(forward(&fe_dea, Some(Forward::Fe)), Forward::Fe);
    assert_eq!(
        forward(&study("dea", "diagnosis { forward = solver }\n"), None),
        Forward::Dea
    );
    assert_eq!(
        forward(&study("dea", "diagnosis { forward = dea }\n"), None),
        Forward::Dea
    );
    assert_eq!(
        forward(
            &study("fe", "diagnosis { forward = fe }\n"),
            Some(Forward::Dea)
        ),
        Forward::Dea
    );
    // the choice changes no stage: every case's plan (and so its keys) is
    // that of the study without the block
    assert_eq!(planned(&fe_dea), planned(&study("fe", "")));
    let names: Vec<&str> = arthro::study::schema::block("diagnosis").unwrap().kinds[0]
        .fields
        .iter()
        .map(|f| f.name)
        .collect();
    assert_eq!(names, ["forward"]);
    assert_eq!("dea".parse::<Forward>(), Ok(Forward::Dea));
    assert_eq!(
        "fem".parse::<Forward>(),
        Err("`fem` is not a forward model (expected fe or dea)".to_string())
    );
}
