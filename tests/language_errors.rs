//! Broken studies give clear errors: file, line, column, a caret under the
//! span, what was expected and a hint, several at once where possible.
//! Each case mutates one valid study and compares the exact text a user sees.

use arthro::language::diagnostic::render_all;
use arthro::study::check_source;

const VALID: &str = "study demo { title = \"x\" }\nmaterial cart = neo_hookean { G = 13.6 MPa, incompressible }\nmaterial bone = elastic { E = 17 GPa, nu = 0.29 }\nspecimen hip = synthetic_hip { cartilage = cart, bone = bone, body_weight = 836 N }\nvariant ssm = subject_specific\nload walking = walking { magnitude = 238 %BW, direction = (0, 0, 1) }\n";

enum Mutation {
    Replace(&'static str, &'static str),
    Append(&'static str),
}

const CASES: &[(&str, Mutation, &str)] = &[
    (
        "unclosed_brace",
        Mutation::Replace(
            "G = 13.6 MPa, incompressible }",
            "G = 13.6 MPa, incompressible",
        ),
        "error: syntax error\n --> unclosed_brace.study:3:25\n  |\n3 | material bone = elastic { E = 17 GPa, nu = 0.29 }\n  |                         ^ expected a name\n  = hint: the `{` on line 2 is not closed: is a `}` missing before this?\n\n1 error in unclosed_brace.study\n",
    ),
    (
        "unknown_material_kind",
        Mutation::Replace("neo_hookean", "neo_hookan"),
        "error: unknown material kind `neo_hookan`\n --> unknown_material_kind.study:2:17\n  |\n2 | material cart = neo_hookan { G = 13.6 MPa, incompressible }\n  |                 ^^^^^^^^^^ expected one of: neo_hookean, elastic, rigid\n  = hint: did you mean `neo_hookean`?\n\n1 error in unknown_material_kind.study\n",
    ),
    (
        "wrong_unit",
        Mutation::Replace("E = 17 GPa", "E = 17 mm"),
        "error: wrong unit: `mm` is a length, expected a pressure\n --> wrong_unit.study:3:34\n  |\n3 | material bone = elastic { E = 17 mm, nu = 0.29 }\n  |                                  ^^ expected one of: Pa, kPa, MPa, GPa\n  = hint: a pressure is measured in Pa, kPa, MPa, GPa\n\n1 error in wrong_unit.study\n",
    ),
    (
        "missing_field",
        Mutation::Replace("G = 13.6 MPa, ", ""),
        "error: missing field `G` in material `cart`\n --> missing_field.study:2:10\n  |\n2 | material cart = neo_hookean { incompressible }\n  |          ^^^^ `G` is required: a pressure (Pa, kPa, MPa, GPa)\n  = hint: add `G = ...` to the block\n\n1 error in missing_field.study\n",
    ),
    (
        "duplicate_name",
        Mutation::Append("variant ssm = sphere\n"),
        "error: duplicate variant name `ssm`\n --> duplicate_name.study:7:9\n  |\n7 | variant ssm = sphere\n  |         ^^^ each variant needs its own name\n  = hint: rename one of them\n\n1 error in duplicate_name.study\n",
    ),
    (
        "bad_range",
        Mutation::Append("sweep material.cart.G = 20 MPa .. 10 MPa step 5 MPa\n"),
        "error: bad range\n --> bad_range.study:7:25\n  |\n7 | sweep material.cart.G = 20 MPa .. 10 MPa step 5 MPa\n  |                         ^^^^^^^^^^^^^^^^^^^^^^^^^^^ the step must lead from 20 MPa to 10 MPa\n  = hint: use a step with the sign of (end - start), and at most 10000 steps\n\n1 error in bad_range.study\n",
    ),
    (
        "unknown_material_reference",
        Mutation::Replace("cartilage = cart,", "cartilage = cartt,"),
        "error: unknown material `cartt`\n --> unknown_material_reference.study:4:44\n  |\n4 | specimen hip = synthetic_hip { cartilage = cartt, bone = bone, body_weight = 836 N }\n  |                                            ^^^^^ `cartilage` must name a material defined in the study\n  = hint: did you mean `cart`?\n\n1 error in unknown_material_reference.study\n",
    ),
    (
        "unknown_unit",
        Mutation::Replace("E = 17 GPa", "E = 17 MPaa"),
        "error: unknown unit `MPaa`\n --> unknown_unit.study:3:34\n  |\n3 | material bone = elastic { E = 17 MPaa, nu = 0.29 }\n  |                                  ^^^^ expected a pressure: Pa, kPa, MPa, GPa\n  = hint: did you mean `MPa`?\n\n1 error in unknown_unit.study\n",
    ),
    (
        "claim_dimension_mismatch",
        Mutation::Append(
            "claim c { check peak_pressure[ssm/walking] / peak_pressure[ssm/walking] in [1.5 MPa, 2.5 MPa] }\n",
        ),
        "error: dimension mismatch: a pure number compared with a pressure\n --> claim_dimension_mismatch.study:7:11\n  |\n7 | claim c { check peak_pressure[ssm/walking] / peak_pressure[ssm/walking] in [1.5 MPa, 2.5 MPa] }\n  |           ^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^ both sides of a comparison need the same dimension\n  = hint: a ratio of two metrics is a pure number; a band for it needs no unit\n\n1 error in claim_dimension_mismatch.study\n",
    ),
    (
        "vector_components",
        Mutation::Replace("direction = (0, 0, 1)", "direction = (0, 1)"),
        "error: `direction` needs 3 components\n --> vector_components.study:6:59\n  |\n6 | load walking = walking { magnitude = 238 %BW, direction = (0, 1) }\n  |                                                           ^^^^^^ expected (x, y, z); found 2 components\n  = hint: vectors are written `(x, y, z)` with one unit after the parenthesis\n\n1 error in vector_components.study\n",
    ),
    (
        "unknown_keyword",
        Mutation::Append("outptu peak_pressure\n"),
        "error: unknown block `outptu`\n --> unknown_keyword.study:7:1\n  |\n7 | outptu peak_pressure\n  | ^^^^^^ expected one of: study, specimen, material, variant, load, mesh, solver, sensor, pad, diagnosis, executor, sweep, output, claim, calibrate, candidate\n  = hint: did you mean `output`?\n\n1 error in unknown_keyword.study\n",
    ),
    (
        "claim_names",
        Mutation::Append("claim c { check peak_presure[ssm/walkin] > 1 MPa }\n"),
        "error: unknown metric `peak_presure`\n --> claim_names.study:7:17\n  |\n7 | claim c { check peak_presure[ssm/walkin] > 1 MPa }\n  |                 ^^^^^^^^^^^^ expected a metric name\n  = hint: did you mean `peak_pressure`?\n\nerror: unknown name `walkin` in case pattern\n --> claim_names.study:7:34\n  |\n7 | claim c { check peak_presure[ssm/walkin] > 1 MPa }\n  |                                  ^^^^^^ expected a specimen, variant or load name, or a claim variable\n  = hint: did you mean `walking`?\n\n2 errors in claim_names.study\n",
    ),
    (
        "missing_unit",
        Mutation::Replace("G = 13.6 MPa", "G = 13.6"),
        "error: missing unit: expected a pressure\n --> missing_unit.study:2:35\n  |\n2 | material cart = neo_hookean { G = 13.6, incompressible }\n  |                                   ^^^^ expected a unit: Pa, kPa, MPa, GPa\n  = hint: write for example `13.6 MPa`\n\n1 error in missing_unit.study\n",
    ),
    (
        "femoral_shell_extent_inside_cartilage",
        Mutation::Replace(
            "body_weight = 836 N }",
            "body_weight = 836 N, bone_support = hollow, femoral_shell_extent = 100 deg }",
        ),
        "error: `femoral_shell_extent` of `hip` is 100.0 deg\n --> femoral_shell_extent_inside_cartilage.study:4:130\n  |\n4 | specimen hip = synthetic_hip { cartilage = cart, bone = bone, body_weight = 836 N, bone_support = hollow, femoral_shell_extent = 100 deg }\n  |                                                                                                                                  ^^^^^^^ expected an angle between the femoral cartilage coverage (115.0 deg) and 180 deg\n  = hint: the hollow femoral shell runs from the cartilage down the head to the neck, e.g. `femoral_shell_extent = 140 deg`\n\n1 error in femoral_shell_extent_inside_cartilage.study\n",
    ),
    (
        "incongruity_variation_out_of_range",
        Mutation::Replace(
            "body_weight = 836 N }",
            "body_weight = 836 N, incongruity_variation = 1.5 }",
        ),
        "error: `incongruity_variation` is 1.5\n --> incongruity_variation_out_of_range.study:4:108\n  |\n4 | specimen hip = synthetic_hip { cartilage = cart, bone = bone, body_weight = 836 N, incongruity_variation = 1.5 }\n  |                                                                                                            ^^^ expected a number between 0 and 1\n  = hint: it scales the gap's irregular part against its mean: 0 gives a smooth gap, 1 one that varies as much as its mean (floored at a fifth of it)\n\n1 error in incongruity_variation_out_of_range.study\n",
    ),
    (
        "negative_incongruity",
        Mutation::Replace(
            "body_weight = 836 N }",
            "body_weight = 836 N, incongruity = -0.1 mm }",
        ),
        "error: `incongruity` is -0.1 mm\n --> negative_incongruity.study:4:98\n  |\n4 | specimen hip = synthetic_hip { cartilage = cart, bone = bone, body_weight = 836 N, incongruity = -0.1 mm }\n  |                                                                                                  ^^^^^^^ expected a value between 0 mm and 5 mm\n  = hint: the joint space's polar growth away from the rest contact point (0.25 mm by default); 0 makes the surfaces congruent\n\n1 error in negative_incongruity.study\n",
    ),
    (
        "negative_swept_length",
        Mutation::Append("sweep mesh.element_size = [-1 mm, 2 mm]\n"),
        "error: sweep value -1 mm of `mesh.element_size` must be positive\n --> negative_swept_length.study:7:27\n  |\n7 | sweep mesh.element_size = [-1 mm, 2 mm]\n  |                           ^^^^^^^^^^^^^ expected a length greater than zero\n  = hint: lengths, forces and moduli are magnitudes\n\n1 error in negative_swept_length.study\n",
    ),
    (
        "swept_shell_extent_inside_cartilage",
        Mutation::Append("sweep specimen.hip.femoral_shell_extent = [140 deg, 100 deg]\n"),
        "error: sweep value 100 deg of `specimen.hip.femoral_shell_extent` is out of range\n --> swept_shell_extent_inside_cartilage.study:7:43\n  |\n7 | sweep specimen.hip.femoral_shell_extent = [140 deg, 100 deg]\n  |                                           ^^^^^^^^^^^^^^^^^^ expected an angle between the femoral cartilage coverage (115.0 deg) and 180 deg\n  = hint: the hollow femoral shell runs from the cartilage down the head to the neck, e.g. `femoral_shell_extent = 140 deg`\n\n1 error in swept_shell_extent_inside_cartilage.study\n",
    ),
    (
        "swept_value_out_of_range",
        Mutation::Append("sweep specimen.hip.irregularity_max_degree = [8, 16, 64]\n"),
        "error: sweep value 64 of `specimen.hip.irregularity_max_degree` is out of range\n --> swept_value_out_of_range.study:7:46\n  |\n7 | sweep specimen.hip.irregularity_max_degree = [8, 16, 64]\n  |                                              ^^^^^^^^^^^ expected a whole number between 2 and 40\n  = hint: the highest spherical-harmonic degree of the specimen's irregular fields; degree l has a wavelength of about 2 pi R / l (8, the default, is about 20 mm on the femoral head)\n\n1 error in swept_value_out_of_range.study\n",
    ),
    (
        "fit_bound_out_of_range",
        Mutation::Append(
            "calibrate kappa {\n    fit specimen.hip.incongruity_variation in [0.2, 1.5]\n    objective = rms\n    measured  = \"film.json\"\n}\n",
        ),
        "error: fit bound 1.5 of `specimen.hip.incongruity_variation` is out of range\n --> fit_bound_out_of_range.study:8:5\n  |\n8 |     fit specimen.hip.incongruity_variation in [0.2, 1.5]\n  |     ^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^ expected a number between 0 and 1\n  = hint: it scales the gap's irregular part against its mean: 0 gives a smooth gap, 1 one that varies as much as its mean (floored at a fifth of it)\n\n1 error in fit_bound_out_of_range.study\n",
    ),
    (
        "bad_forward_model",
        Mutation::Append("diagnosis { forward = fem }\n"),
        "error: unknown forward `fem`\n --> bad_forward_model.study:7:23\n  |\n7 | diagnosis { forward = fem }\n  |                       ^^^ expected one of: solver, fe, dea\n  = hint: did you mean `fe`?\n\n1 error in bad_forward_model.study\n",
    ),
    (
        "fe_forward_model_of_a_dea_study",
        Mutation::Append("solver { method = dea }\ndiagnosis { forward = fe }\n"),
        "error: `forward = fe` needs an FE study\n --> fe_forward_model_of_a_dea_study.study:8:23\n  |\n8 | diagnosis { forward = fe }\n  |                       ^^ the FE forward model reads each case's solved FE field\n  = hint: write `solver { method = fe }`, or `forward = dea` for the study's DEA\n\n1 error in fe_forward_model_of_a_dea_study.study\n",
    ),
    (
        "several_errors_at_once",
        Mutation::Append(
            "load run = walking { magnitude = -238 %BW, direction = (0, 0, 1) }\nmesh { cartilage_layers = 2.5 }\nsweep mesh.element_size = [1 mm, 1 mm]\n",
        ),
        "error: `magnitude` must be positive\n --> several_errors_at_once.study:7:34\n  |\n7 | load run = walking { magnitude = -238 %BW, direction = (0, 0, 1) }\n  |                                  ^^^^^^^^ expected a force greater than zero\n  = hint: lengths, forces and moduli are magnitudes\n\nerror: `cartilage_layers` must be a whole number\n --> several_errors_at_once.study:8:27\n  |\n8 | mesh { cartilage_layers = 2.5 }\n  |                           ^^^ expected 1, 2, 3, ...\n  = hint: counts and seeds have no fractional part\n\nerror: sweep value `1mm` appears twice\n --> several_errors_at_once.study:9:27\n  |\n9 | sweep mesh.element_size = [1 mm, 1 mm]\n  |                           ^^^^^^^^^^^^ each value once\n  = hint: repeated values would make duplicate cases\n\n3 errors in several_errors_at_once.study\n",
    ),
];

#[test]
fn the_valid_study_checks() {
    let s = check_source(VALID).expect("valid");
    assert_eq!(s.name, "demo");
}

/// A field whose range starts at 0 takes 0 (it turns the effect off).
#[test]
fn a_zero_amplitude_checks() {
    let zero = VALID.replace(
        "body_weight = 836 N }",
        "body_weight = 836 N, articular_irregularity = 0 mm, incongruity = 0 mm }",
    );
    assert_ne!(zero, VALID);
    check_source(&zero).expect("zero amplitudes are valid");
}

/// Angles and signed lengths are not magnitudes: a flexion of 0 deg (the
/// default), a hole on the other side of the centre line and a flush plug
/// check.
#[test]
fn zero_and_negative_angles_and_offsets_check() {
    let src = std::fs::read_to_string("studies/day2024_knee.study").unwrap();
    let edited = src
        .replacen("force = 500 N }", "force = 500 N, flexion = 0 deg }", 1)
        .replacen("offset = 6.5 mm", "offset = -6.5 mm", 1)
        .replacen(
            "length = 10 mm, material = steel",
            "length = 10 mm, recess = 0 mm, material = steel",
            1,
        );
    assert_eq!(edited.matches("flexion = 0 deg").count(), 1);
    assert_eq!(edited.matches("offset = -6.5 mm").count(), 1);
    assert_eq!(edited.matches("recess = 0 mm").count(), 1);
    check_source(&edited).expect("a zero flexion, a negative offset and a flush pin are valid");
}

/// A signed geometry field takes its sign: the femoral conchoid term
/// (`HipParams::FEMORAL_CONCHOID_AMPLITUDE`, ±5 mm) was refused as "must be
/// positive" while it had no range in the schema.
#[test]
fn negative_conchoid_amplitude_checks() {
    let src = std::fs::read_to_string("studies/anderson2010_hip_coarse.study").unwrap();
    let edited = src.replacen(
        "bone_support = hollow\n",
        "bone_support = hollow\n    femoral_conchoid_amplitude = -0.06 mm\n",
        1,
    );
    assert_eq!(edited.matches("= -0.06 mm").count(), 1);
    check_source(&edited).expect("a negative conchoid amplitude is valid");
    let too_far = edited.replacen("= -0.06 mm", "= -6 mm", 1);
    let diags = check_source(&too_far).expect_err("-6 mm is outside ±5 mm");
    let text = render_all(&diags, "far.study", &too_far);
    assert!(text.contains("femoral_conchoid_amplitude"), "{text}");
}

#[test]
fn broken_studies_give_exact_errors() {
    let mut failures = Vec::new();
    for (name, mutation, expected) in CASES {
        let source = match mutation {
            Mutation::Replace(from, to) => {
                assert!(VALID.contains(from), "{name}: mutation does not apply");
                VALID.replacen(from, to, 1)
            }
            Mutation::Append(text) => format!("{VALID}{text}"),
        };
        let diags = check_source(&source).expect_err(name);
        let text = render_all(&diags, &format!("{name}.study"), &source);
        if text != *expected {
            failures.push(format!("--- {name}: expected\n{expected}\n--- got\n{text}"));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn check_command_exits_non_zero_and_prints_to_stderr() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.study");
    std::fs::write(&path, VALID.replacen("E = 17 GPa", "E = 17 mm", 1)).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_arthro"))
        .arg("check")
        .arg(&path)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("bad.study:3:34"), "{err}");
    let ok = dir.path().join("ok.study");
    std::fs::write(&ok, VALID).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_arthro"))
        .arg("check")
        .arg(&ok)
        .output()
        .unwrap();
    assert!(out.status.success());
}
