//! `check` refuses, before any case runs, what cannot mean anything or
//! would exhaust the machine, with exactly one error per mistake: each
//! case mutates one valid study and compares the exact text a user sees.

use arthro::language::diagnostic::render_all;
use arthro::study::check_source;

const BLOCK: &str = "study blk { title = \"x\" }\nmaterial cart = neo_hookean { G = 1.37 MPa, K = 16.67 MPa }\nmaterial bone = elastic { E = 100 MPa, nu = 0.3 }\nspecimen b = layered_block { width = 4 mm, depth = 4 mm, cartilage_thickness = 2 mm, bone_thickness = 2 mm, cartilage = cart, bone = bone }\nvariant free = unconfined\nload press = compression { pressure = 0.5 MPa }\nload squeeze = compression { strain = 10 % }\n";

const HIP: &str = "study demo { title = \"x\" }\nmaterial cart = neo_hookean { G = 13.6 MPa, incompressible }\nmaterial bone = elastic { E = 17 GPa, nu = 0.29 }\nspecimen hip = synthetic_hip { cartilage = cart, bone = bone, body_weight = 836 N }\nvariant ssm = subject_specific\nload walking = walking { magnitude = 238 %BW, direction = (0, 0, 1) }\n";

const B: &str = BLOCK;
const H: &str = HIP;

enum Mutation {
    Replace(&'static str, &'static str),
    Append(&'static str),
}
use Mutation::{Append, Replace};

fn mutate(base: &str, m: &Mutation) -> String {
    match m {
        Replace(a, b) => {
            assert!(base.contains(a), "{a}");
            base.replacen(a, b, 1)
        }
        Append(s) => format!("{base}{s}"),
    }
}

/// (name, base study, mutation, the exact text `check` prints)
const CASES: &[(&str, &str, Mutation, &str)] = &[
    (
        "zero_pressure",
        B,
        Replace("pressure = 0.5 MPa", "pressure = 0 MPa"),
        "error: `pressure` must be positive\n --> zero_pressure.study:6:39\n  |\n6 | load press = compression { pressure = 0 MPa }\n  |                                       ^^^^^ expected a pressure greater than zero\n  = hint: lengths, forces and moduli are magnitudes\n\n1 error in zero_pressure.study\n",
    ),
    (
        "negative_pressure",
        B,
        Replace("pressure = 0.5 MPa", "pressure = -0.5 MPa"),
        "error: `pressure` must be positive\n --> negative_pressure.study:6:39\n  |\n6 | load press = compression { pressure = -0.5 MPa }\n  |                                       ^^^^^^^^ expected a pressure greater than zero\n  = hint: lengths, forces and moduli are magnitudes\n\n1 error in negative_pressure.study\n",
    ),
    (
        "strain_minus_100",
        B,
        Replace("strain = 10 %", "strain = -100 %"),
        "error: `strain` is -100 %\n --> strain_minus_100.study:7:39\n  |\n7 | load squeeze = compression { strain = -100 % }\n  |                                       ^^^^^^ expected a compressive strain above 0 % and below 100 %\n  = hint: the nominal strain shortens the block by that fraction of its height: 100 % would flatten it\n\n1 error in strain_minus_100.study\n",
    ),
    (
        "strain_100",
        B,
        Replace("strain = 10 %", "strain = 100 %"),
        "error: `strain` is 100 %\n --> strain_100.study:7:39\n  |\n7 | load squeeze = compression { strain = 100 % }\n  |                                       ^^^^^ expected a compressive strain above 0 % and below 100 %\n  = hint: the nominal strain shortens the block by that fraction of its height: 100 % would flatten it\n\n1 error in strain_100.study\n",
    ),
    (
        "doubled_unit",
        B,
        Replace("pressure = 0.5 MPa", "pressure = 0.5 MPa MPa"),
        "error: a second unit `MPa` after `0.5 MPa`\n --> doubled_unit.study:6:47\n  |\n6 | load press = compression { pressure = 0.5 MPa MPa }\n  |                                               ^^^ one unit per value\n  = hint: remove one of the units of `0.5 MPa`\n\n1 error in doubled_unit.study\n",
    ),
    (
        "minus_sign",
        B,
        Replace("strain = 10 %", "strain = −10 %"),
        "error: syntax error\n --> minus_sign.study:7:39\n  |\n7 | load squeeze = compression { strain = −10 % }\n  |                                       ^ expected a name or a value\n  = hint: the character `−` (U+2212, minus sign) is not part of the language: write - instead\n\n1 error in minus_sign.study\n",
    ),
    (
        "unknown_block",
        B,
        Append("calibrat fit { }\n"),
        "error: unknown block `calibrat`\n --> unknown_block.study:8:1\n  |\n8 | calibrat fit { }\n  | ^^^^^^^^ expected one of: study, specimen, material, variant, load, mesh, solver, sensor, pad, diagnosis, executor, sweep, output, claim, calibrate, candidate\n  = hint: did you mean `calibrate`?\n\n1 error in unknown_block.study\n",
    ),
    (
        "too_many_cases",
        B,
        Append(
            "sweep material.cart.G = 1 MPa .. 2 MPa count 1000\nsweep material.bone.E = 100 MPa .. 200 MPa count 1000\n",
        ),
        "error: the study expands to 2,000,000 cases\n --> too_many_cases.study:9:1\n  |\n9 | sweep material.bone.E = 100 MPa .. 200 MPa count 1000\n  | ^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^ at most 100,000 cases; this sweep passes the limit\n  = hint: sweep fewer values, or set `max_cases` in the `study` block if so many cases are intended\n\n1 error in too_many_cases.study\n",
    ),
    (
        "long_name",
        B,
        Replace(
            "study blk",
            "study bbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbb",
        ),
        "error: the study name `bbbbbbbbbbbb...` is 65 characters long\n --> long_name.study:1:7\n  |\n1 | study bbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbb { title = \"x\" }\n  |       ^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^ at most 64 characters\n  = hint: names make the file names of runs, figures and ParaView files: shorten it\n\n1 error in long_name.study\n",
    ),
    (
        "zero_body_weight",
        H,
        Replace("body_weight = 836 N", "body_weight = 0 N"),
        "error: `body_weight` must be positive\n --> zero_body_weight.study:4:77\n  |\n4 | specimen hip = synthetic_hip { cartilage = cart, bone = bone, body_weight = 0 N }\n  |                                                                             ^^^ expected a force greater than zero\n  = hint: lengths, forces and moduli are magnitudes\n\n1 error in zero_body_weight.study\n",
    ),
    (
        "negative_body_weight",
        H,
        Replace("body_weight = 836 N", "body_weight = -836 N"),
        "error: `body_weight` must be positive\n --> negative_body_weight.study:4:77\n  |\n4 | specimen hip = synthetic_hip { cartilage = cart, bone = bone, body_weight = -836 N }\n  |                                                                             ^^^^^^ expected a force greater than zero\n  = hint: lengths, forces and moduli are magnitudes\n\n1 error in negative_body_weight.study\n",
    ),
    (
        "zero_force",
        H,
        Replace(
            "walking { magnitude = 238 %BW, direction = (0, 0, 1) }",
            "static { force = (0, 0, 0) N }",
        ),
        "error: load `walking` has a zero force\n --> zero_force.study:6:33\n  |\n6 | load walking = static { force = (0, 0, 0) N }\n  |                                 ^^^^^^^^^^^ expected a force of non-zero magnitude\n  = hint: a joint under no load has no contact to compute\n\n1 error in zero_force.study\n",
    ),
    (
        "rigid_cartilage",
        H,
        Replace(
            "material cart = neo_hookean { G = 13.6 MPa, incompressible }",
            "material cart = rigid",
        ),
        "error: the cartilage of `hip` is rigid\n --> rigid_cartilage.study:4:44\n  |\n4 | specimen hip = synthetic_hip { cartilage = cart, bone = bone, body_weight = 836 N }\n  |                                            ^^^^ `cart` is a rigid material; the cartilage layer must deform\n  = hint: give the cartilage a neo_hookean or elastic material (rigid bones are the `rigid_bone` variant or field)\n\n1 error in rigid_cartilage.study\n",
    ),
    (
        "sweep_in_body_weight",
        H,
        Append("sweep load.walking.magnitude = [200 %BW, 250 %BW]\n"),
        "error: `%BW` is not available here\n --> sweep_in_body_weight.study:7:37\n  |\n7 | sweep load.walking.magnitude = [200 %BW, 250 %BW]\n  |                                     ^^^ expected a force in N or kN\n  = hint: %BW works in a load's `force` or `magnitude`, taken of each specimen's `body_weight`\n\n1 error in sweep_in_body_weight.study\n",
    ),
];

#[test]
fn each_mistake_gives_exactly_one_clear_error() {
    assert!(check_source(BLOCK).is_ok());
    assert!(check_source(HIP).is_ok());
    let mut wrong = Vec::new();
    for (name, base, m, want) in CASES {
        let src = mutate(base, m);
        let got = match check_source(&src) {
            Ok(_) => "(no error)".to_string(),
            Err(d) => render_all(&d, &format!("{name}.study"), &src),
        };
        if got != *want {
            wrong.push(format!("--- {name}: got\n{got}\n--- want\n{want}"));
        }
    }
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
}

/// A byte-order mark at the start and no-break or thin spaces between
/// tokens are read as white space.
#[test]
fn byte_order_mark_and_no_break_spaces_are_white_space() {
    for src in [
        format!("\u{FEFF}{BLOCK}"),
        BLOCK.replace("width = 4 mm", "width =\u{A0}4\u{A0}mm"),
        BLOCK.replace("depth = 4 mm", "depth\u{202F}=\u{2009}4 mm"),
    ] {
        if let Err(d) = check_source(&src) {
            panic!("{}", render_all(&d, "x.study", &src));
        }
    }
}

/// The case count is computed without making the cases, and a study may
/// raise the limit.
#[test]
fn max_cases_raises_the_limit_and_counts_without_expanding() {
    let src = mutate(
        BLOCK,
        &Replace("title = \"x\"", "title = \"x\", max_cases = 3000000"),
    ) + "sweep material.cart.G = 1 MPa .. 2 MPa count 1000\nsweep material.bone.E = 100 MPa .. 200 MPa count 1000\n";
    let study =
        check_source(&src).unwrap_or_else(|d| panic!("{}", render_all(&d, "x.study", &src)));
    assert_eq!(study.case_count(), 2_000_000);
}

/// 20,000 mistakes: the first 50 are shown in full, the rest counted.
#[test]
fn many_errors_show_the_first_fifty_and_count_the_rest() {
    let mut src = BLOCK.to_string();
    for i in 0..20_000 {
        src.push_str(&format!("bogus{i} x {{ }}\n"));
    }
    let d = check_source(&src).unwrap_err();
    assert_eq!(d.len(), 20_000);
    let text = render_all(&d, "many.study", &src);
    assert_eq!(text.matches("error: unknown block").count(), 50);
    assert!(text.contains("unknown block `bogus49`") && !text.contains("`bogus50`"));
    assert!(
        text.ends_with(
            "... and 19950 more errors (the first 50 are shown)\n20000 errors in many.study\n"
        ),
        "{}",
        &text[text.len() - 200..]
    );
}

/// `check` of a file that cannot be read ends its message with a newline.
#[test]
fn check_of_a_missing_file_ends_its_line() {
    let dir = tempfile::tempdir().unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_arthro"))
        .current_dir(dir.path())
        .args(["check", "missing.study"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(
        err.starts_with("error: cannot read missing.study: "),
        "{err}"
    );
    assert!(err.ends_with('\n'), "{err:?}");
}
