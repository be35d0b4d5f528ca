//! Candidate effects declared in the study language (`candidate NAME { fit
//! PATH in [LOW, HIGH] }`): the diagnosis must try them next to its
//! library, recover a planted value of a parameter the library cannot
//! represent, and say "unexplained" for the same data without them.
//!
//! Reference: the planted truth itself. The measurements are made by the
//! same knee DEA from a copy of the study whose load cell reads 560 N where
//! the study says 500 N (finer grid, 3 % relative and 0.01 MPa absolute
//! sensel noise), so the right answer is known exactly.

use arthro::dea::knee::KneeDeaOptions;
use arthro::diagnosis::blindtest::{Truth, synthesize};
use arthro::diagnosis::forward::KneeDeaForward;
use arthro::diagnosis::measured::read_measured;
use arthro::diagnosis::{
    DiagnosisOptions, candidates_of_study, diagnose, diagnose_with, knee_cases_of_study,
};
use arthro::language::diagnostic::render_all;
use arthro::study::check_source;

const STUDY: &str = r#"
study small_knee { title = "two variants of the synthetic knee" }
material cartilage = neo_hookean { G = 1.37 MPa, K = 16.67 MPa }
specimen knee = synthetic_knee { seed = 1, cartilage = cartilage, bone_k = 100.5 MPa }
variant intact = intact
variant defect = defect { condyle = medial, offset = 6.5 mm, diameter = 6.35 mm, depth = 10 mm }
load flex0  = axial { force = 500 N }
load flex10 = axial { force = 500 N, flexion = 10 deg }
load flex30 = axial { force = 500 N, flexion = 30 deg }
solver { method = fe, pressure_threshold = 0.1 MPa }
output contact_area

candidate load_cell {
    fit load.*.force in [400 N, 650 N]
    doc = "the testing machine's load cell reads off"
}
# the knee DEA does not read the bone's Poisson ratio: inert
candidate bone_poisson { fit specimen.knee.bone_nu in [0.1, 0.45] }
"#;

#[test]
fn a_declared_candidate_recovers_a_planted_load_the_library_cannot_explain() {
    let study = check_source(STUDY).expect("study checks");
    assert_eq!(study.candidates.len(), 2);
    let c = &study.candidates[0];
    assert_eq!(c.fits[0].target.to_string(), "load.*.force");
    assert_eq!(c.base, vec![500.0]);

    // the truth: every load 560 N
    let truth = study.with_values(&c.fits, &[560.0]);
    let truth_cases = knee_cases_of_study(&truth).unwrap();
    assert!(truth_cases.iter().all(|(_, r)| r.force == 560.0));
    let data = synthesize(&truth_cases, &Truth::Null, (0.03, 0.01e6, 11), 0.25).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("load_cell.json");
    std::fs::write(&f, data.to_json()).unwrap();
    let measured = read_measured(&f).unwrap();

    let opts = KneeDeaOptions::default();
    let model = KneeDeaForward::new(knee_cases_of_study(&study).unwrap(), opts, 6).unwrap();
    let candidates = candidates_of_study(&study, opts, 6);
    assert_eq!(
        candidates.len(),
        arthro::diagnosis::effects::LIBRARY.len() + 2
    );
    let d = diagnose_with(&model, &measured, &candidates, &DiagnosisOptions::default()).unwrap();
    eprintln!("{}", d.to_text());
    assert_eq!(d.winner.as_deref(), Some("load_cell"));
    let w = &d.candidates[0];
    assert!(w.declared && w.calibrated);
    assert_eq!(w.param_names, vec!["load.*.force (N)"]);
    let inert = d
        .candidates
        .iter()
        .find(|c| c.effect == "bone_poisson")
        .unwrap();
    assert!(
        inert.declared && inert.inert && !inert.calibrated,
        "{inert:?}"
    );
    assert_eq!(inert.screening_share, 0.0);
    // within 1 % of the planted 560 N
    assert!(
        (w.params[0] - 560.0).abs() < 5.6,
        "fitted {} N",
        w.params[0]
    );
    assert!(
        w.std_error[0].is_finite() && w.std_error[0] < 5.0,
        "{}",
        w.std_error[0]
    );
    assert!(w.held_out_share > 0.7, "explained {}", w.held_out_share);
    // the film force follows the planted load once the winner is added
    for case in &d.cases {
        let (_, m, base, with) = case
            .metrics
            .iter()
            .find(|m| m.0 == "sensor_force")
            .expect("sensor_force measured");
        let with = with.expect("prediction with the winner");
        assert!(
            (base - m).abs() / m > 0.05,
            "{}: base {base} vs {m}",
            case.case
        );
        assert!((with - m).abs() / m < 0.02, "{}: {with} vs {m}", case.case);
    }

    // the library alone cannot represent a wrong load: unexplained
    let d = diagnose(&model, &measured, &DiagnosisOptions::default()).unwrap();
    assert_eq!(d.winner, None, "{}", d.to_text());
}

#[test]
fn declared_candidates_are_checked() {
    let bad = |extra: &str| {
        let src = format!("{STUDY}\n{extra}");
        let errs = check_source(&src).expect_err("must not check");
        render_all(&errs, "t.study", &src)
    };
    // the study's value is the "no effect" point: it must lie in the bounds
    let e = bad("candidate heavy { fit load.*.force in [520 N, 650 N] }");
    assert!(e.contains("outside the bounds"), "{e}");
    assert!(e.contains("500 N"), "{e}");
    // a library name
    let e = bad("candidate sensor_shift { fit load.flex0.force in [400 N, 600 N] }");
    assert!(e.contains("library"), "{e}");
    // the DEA reads no mesh settings
    let e = bad("candidate m { fit mesh.element_size in [1 mm, 3 mm] }");
    assert!(e.contains("a candidate cannot fit `mesh`"), "{e}");
    // a `*` fit needs a value in every entity it sets (the defect gives no
    // `site_flexion`)
    let e = bad("candidate site { fit variant.*.site_flexion in [5 deg, 30 deg] }");
    assert!(e.contains("has no value in the study"), "{e}");
    // a field made inert by a sibling fitted alongside
    let e = bad(
        "material soft = neo_hookean { G = 1 MPa, nu = 0.3 }\ncandidate kn { fit material.soft.K in [1 MPa, 20 MPa]\n fit material.soft.nu in [0.1, 0.45] }",
    );
    assert!(e.contains("gives or fits `K`"), "{e}");
    // three parameters
    let e = bad(
        "candidate three { fit load.flex0.force in [400 N, 600 N]\n fit load.flex10.force in [400 N, 600 N]\n fit load.flex30.force in [400 N, 600 N] }",
    );
    assert!(e.contains("3 fits"), "{e}");
    // `nu` of a material given by K and G has no effect
    let e = bad("candidate soft { fit material.cartilage.nu in [0.1, 0.45] }");
    assert!(e.contains("no effect") && e.contains("`K`"), "{e}");
    // an unknown field, with a suggestion
    let e = bad("candidate f { fit load.*.forse in [400 N, 600 N] }");
    assert!(e.contains("not a numeric field of any load"), "{e}");
    assert!(e.contains("`force`"), "{e}");
    // a `*` fit overlaps a single one
    let e = bad(
        "candidate twice { fit load.*.force in [400 N, 600 N]\n fit load.flex0.force in [400 N, 600 N] }",
    );
    assert!(e.contains("fitted twice"), "{e}");
    // unknown field and bad doc
    let e = bad("candidate d { fit load.*.force in [400 N, 600 N]\n doc = 3\n tolerance = 0.1 }");
    assert!(
        e.contains("`doc` takes a string") && e.contains("unknown candidate field `tolerance`"),
        "{e}"
    );
    // two candidates of one name
    let e = bad("candidate load_cell { fit load.flex0.force in [400 N, 600 N] }");
    assert!(e.contains("duplicate candidate name `load_cell`"), "{e}");
    // a sweep cannot use `*`
    let e = bad("sweep load.*.force = [400 N, 500 N]");
    assert!(e.contains("a sweep names one entity"), "{e}");
}

#[test]
fn declared_parameters_show_in_display_units() {
    let src = format!(
        "{STUDY}\ncandidate stiff_bone {{ fit specimen.knee.bone_k in [50 MPa, 300 MPa] }}\n\
         candidate tilted {{ fit variant.defect.offset in [2 mm, 9 mm] }}\n"
    );
    let study = check_source(&src).unwrap();
    let cands = candidates_of_study(&study, KneeDeaOptions::default(), 6);
    let get = |n: &str| cands.iter().find(|c| c.name() == n).unwrap();
    let k = &get("stiff_bone").params()[0];
    assert_eq!(
        (k.name.as_ref(), k.unit.as_ref()),
        ("specimen.knee.bone_k", "MPa")
    );
    assert!(
        (k.lo - 50.0).abs() < 1e-9 && (k.hi - 300.0).abs() < 1e-9,
        "{k:?}"
    );
    assert!((k.base - 100.5).abs() < 1e-9 && k.log, "{k:?}");
    let o = &get("tilted").params()[0];
    assert_eq!(o.unit.as_ref(), "mm");
    assert!(
        (o.base - 6.5).abs() < 1e-9 && (o.lo - 2.0).abs() < 1e-9,
        "{o:?}"
    );
}
