//! Population claims (`across H in specimens`): a trend counted over real
//! hips and a quantity's mean and spread, on a three-hip DEA population
//! (m4 left, m1 left and m2 left, whose femoral surface is refused for a
//! non-manifold edge, so its cases fail); and the checker's refusals of
//! meaningless population claims, with the exact text.
//!
//! Cost: two real hips' fits and four coarse DEA solves, a few seconds in
//! release.

use arthro::claims::{self, Verdict};
use arthro::language::diagnostic::render_all;
use arthro::report;
use arthro::runner::stages::StandardPipeline;
use arthro::runner::{RunOptions, run};
use arthro::study::check_source;
use std::path::Path;

fn specimen(name: &str, file: &str) -> String {
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("data/libhip");
    format!(
        "specimen {name} = surface_hip {{\n\
             femoral_cartilage = \"{}\"\n\
             acetabular_cartilage = \"{}\"\n\
             frame = lps, side = left, body_weight = 836 N\n\
             cartilage = cartilage, bone = cortical\n\
         }}\n",
        data.join(format!("{file}_cg_jnt_lhip_fc_wo_gap.stl"))
            .display(),
        data.join(format!("{file}_cg_jnt_lhip_ac_wo_gap.stl"))
            .display()
    )
}

const CLAIMS: &str = "
claim model1_peak {
    text = \"Model 1: peak at least the SSM's\"
    across H in specimens
    for L in loads
    check peak_pressure[model1/H/L] >= peak_pressure[ssm/H/L]
    expect at least 1 of 3
}
claim model1_everywhere {
    across H in specimens
    check contact_area[model1/H/walking] > 0 mm^2
}
claim model1_ratio {
    across H in specimens
    for L in loads
    summarize peak_pressure[model1/H/L] / peak_pressure[ssm/H/L]
    expect mean in [0.5, 2]
}
claim ssm_peak {
    across H in [m4l, m1l, m2l]
    summarize peak_pressure[ssm/H/walking]
}
";

fn study() -> String {
    format!(
        "study pop {{}}\n\
         material cartilage = neo_hookean {{ G = 13.6 MPa, incompressible }}\n\
         material cortical = elastic {{ E = 17 GPa, nu = 0.29 }}\n\
         {}{}{}\
         variant ssm = subject_specific\n\
         variant model1 = constant_thickness\n\
         load walking = walking {{ magnitude = 238 %BW, direction = (-0.276, 0.096, 0.956) }}\n\
         mesh {{ element_size = 3 mm, cartilage_layers = 2, bone_layers = 1 }}\n\
         solver {{ method = dea, pressure_threshold = 0.1 MPa }}\n{CLAIMS}",
        specimen("m4l", "m4"),
        specimen("m1l", "m1"),
        specimen("m2l", "m2"),
    )
}

/// The counts, the per-hip numbers and the statistics agree with the
/// cases' own metrics; the refused hip stays in N as not computable with
/// its reason; the verdicts follow the expectations.
#[test]
fn a_trend_is_counted_per_hip_and_a_summary_keeps_failed_hips_in_n() {
    let s = check_source(&study()).unwrap_or_else(|d| panic!("{d:?}"));
    let dir = tempfile::tempdir().unwrap();
    let options = RunOptions {
        jobs: 2,
        only: None,
        quiet: true,
        cache_dir: dir.path().join("cache"),
    };
    let rep = run(&s, &StandardPipeline, &options).unwrap();
    let metric = |case: &str, m: &str| -> Option<f64> {
        rep.cases
            .iter()
            .find(|c| c.case.name == case)
            .and_then(|c| c.metrics().get(m).copied())
    };
    let ratio = |h: &str| {
        Some(
            metric(&format!("{h}/model1/walking"), "peak_pressure")?
                / metric(&format!("{h}/ssm/walking"), "peak_pressure")?,
        )
    };
    let (r4, r1) = (ratio("m4l").unwrap(), ratio("m1l").unwrap());
    assert!(ratio("m2l").is_none());
    let verdicts = claims::evaluate(&s, &rep.cases);
    let by = |n: &str| verdicts.iter().find(|c| c.name == n).unwrap();

    // the trend: each hip decided by its own numbers, m2l not computable
    let c = by("model1_peak");
    let p = c.population.as_ref().unwrap();
    assert_eq!(p.members.len(), 3);
    let holds = [r4 >= 1.0, r1 >= 1.0];
    assert_eq!(p.members[0].holds, Some(holds[0]));
    assert_eq!(p.members[1].holds, Some(holds[1]));
    assert_eq!(p.members[2].holds, None);
    let reason = p.members[2].reason.as_deref().unwrap();
    assert!(reason.contains("non-manifold edge"), "{reason}");
    let k = holds.iter().filter(|h| **h).count();
    assert_eq!((p.holds, p.fails, p.not_computable), (k, 2 - k, 1));
    assert_eq!(p.expected.as_deref(), Some("at least 1 of 3"));
    // at least 1 of 3: reproduced with one hip holding; with none, the
    // refused hip could still make it up
    let want = if k >= 1 {
        Verdict::Reproduced
    } else {
        Verdict::NotComputable
    };
    assert_eq!(c.verdict, want);
    let m4 = c
        .checks
        .iter()
        .find(|o| o.binding == "H=m4l, L=walking")
        .unwrap();
    assert_eq!(m4.value, metric("m4l/model1/walking", "peak_pressure"));

    // by default every hip: the refused one keeps it from being reproduced
    let c = by("model1_everywhere");
    let p = c.population.as_ref().unwrap();
    assert_eq!(p.expected.as_deref(), Some("on every specimen"));
    assert_eq!((p.holds, p.not_computable), (2, 1));
    assert_eq!(c.verdict, Verdict::NotComputable);

    // the summary: mean and sample sd of the two hips' ratios, n = 2 of 3
    let c = by("model1_ratio");
    let s0 = &c.population.as_ref().unwrap().summaries[0];
    assert_eq!(s0.binding, "L=walking");
    assert_eq!((s0.n, s0.values.len()), (2, 3));
    let mean = 0.5 * (r4 + r1);
    let sd = ((r4 - mean).powi(2) + (r1 - mean).powi(2)).sqrt();
    assert!((s0.mean.unwrap() - mean).abs() <= 1e-12 * mean, "{s0:?}");
    assert!(
        (s0.sd.unwrap() - sd).abs() <= 1e-12 * mean.max(sd),
        "{s0:?}"
    );
    assert_eq!(s0.min, Some(r4.min(r1)));
    assert_eq!(s0.max, Some(r4.max(r1)));
    assert!(
        s0.values[2]
            .reason
            .as_deref()
            .unwrap()
            .contains("non-manifold")
    );
    let ok = (0.5..=2.0).contains(&mean);
    assert_eq!(s0.passed, Some(ok));
    assert_eq!(
        c.verdict,
        if ok {
            Verdict::Reproduced
        } else {
            Verdict::NotReproduced
        }
    );
    // a summary without an expectation is reported, not judged
    let c = by("ssm_peak");
    assert_eq!(c.verdict, Verdict::Reported);
    assert!(
        c.population.as_ref().unwrap().summaries[0]
            .shown
            .contains("MPa")
    );

    // what `run` prints: the count and each hip's line, and the tables
    let text = report::claims_table(&verdicts);
    let line = format!(
        "holds on {k} of 3 specimens ({} fail, 1 not computable)",
        2 - k
    );
    assert!(text.contains(&line), "{text}");
    assert!(text.contains("m2l    n/c    not computable: "), "{text}");
    assert!(text.contains("1 reported"), "{text}");
    let tables = report::population::population_tables(&verdicts);
    assert!(tables.starts_with("population trends:\n"), "{tables}");
    assert!(tables.contains("population summaries:\n"), "{tables}");
    assert!(tables.contains("2 of 3"), "{tables}");
}

const TWO: &str = "study demo { title = \"x\" }
material cart = neo_hookean { G = 13.6 MPa, incompressible }
material bone = elastic { E = 17 GPa, nu = 0.29 }
specimen a = synthetic_hip { cartilage = cart, bone = bone, body_weight = 836 N }
specimen b = synthetic_hip { cartilage = cart, bone = bone, body_weight = 700 N }
variant ssm = subject_specific
variant m1 = constant_thickness
load walking = walking { magnitude = 238 %BW, direction = (0, 0, 1) }
";

/// (name, claim, the exact text `check` prints)
const REFUSALS: &[(&str, &str, &str)] = &[
    (
        "across_loads",
        "claim c {\n    across L in loads\n    check peak_pressure[m1/a/L] > peak_pressure[ssm/a/L]\n}\n",
        "error: `across` ranges over specimens, not loads\n  --> across_loads.study:10:12\n   |\n10 |     across L in loads\n   |            ^ expected `across H in specimens` or a list of specimen names\n   = hint: use `for L in ...` for loads\n\n1 error in across_loads.study\n",
    ),
    (
        "too_many",
        "claim c {\n    across H in specimens\n    check peak_pressure[m1/H/walking] > peak_pressure[ssm/H/walking]\n    expect at least 3 of 2\n}\n",
        "error: `at least 3` specimens, but `H` ranges over 2\n  --> too_many.study:12:21\n   |\n12 |     expect at least 3 of 2\n   |                     ^ expected a whole number of specimens from 0 to 2\n   = hint: count the specimens the trend should hold on, or give a percentage\n\n1 error in too_many.study\n",
    ),
    (
        "wrong_of",
        "claim c {\n    across H in specimens\n    check peak_pressure[m1/H/walking] > peak_pressure[ssm/H/walking]\n    expect at least 1 of 14\n}\n",
        "error: `of 14`, but `H` ranges over 2 specimens\n  --> wrong_of.study:12:26\n   |\n12 |     expect at least 1 of 14\n   |                          ^^ expected `of 2`\n   = hint: the count is of the specimens the claim goes across\n\n1 error in wrong_of.study\n",
    ),
    (
        "percent_over",
        "claim c {\n    across H in specimens\n    check peak_pressure[m1/H/walking] > peak_pressure[ssm/H/walking]\n    expect at least 120%\n}\n",
        "error: `120%` is not a share of the specimens\n  --> percent_over.study:12:21\n   |\n12 |     expect at least 120%\n   |                     ^^^ expected a percentage from 0% to 100%\n   = hint: for example `at least 70%`\n\n1 error in percent_over.study\n",
    ),
    (
        "summary_without_across",
        "claim c {\n    summarize peak_pressure[ssm/a/walking]\n}\n",
        "error: `summarize` needs a population\n  --> summary_without_across.study:10:5\n   |\n10 |     summarize peak_pressure[ssm/a/walking]\n   |     ^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^ expected an `across H in specimens` line in the claim\n   = hint: a summary is a mean and spread across specimens\n\n1 error in summary_without_across.study\n",
    ),
    (
        "statistic_of_a_trend",
        "claim c {\n    across H in specimens\n    check peak_pressure[m1/H/walking] > peak_pressure[ssm/H/walking]\n    expect mean > 1\n}\n",
        "error: `mean` of what?\n  --> statistic_of_a_trend.study:12:12\n   |\n12 |     expect mean > 1\n   |            ^^^^ expected a `summarize ...` line in the claim\n   = hint: a trend's expectation counts specimens: `expect at least 10 of 14`\n\n1 error in statistic_of_a_trend.study\n",
    ),
    (
        "count_of_a_summary",
        "claim c {\n    across H in specimens\n    summarize peak_pressure[ssm/H/walking]\n    expect at least 1 of 2\n}\n",
        "error: `at least` counts the specimens a trend holds on\n  --> count_of_a_summary.study:12:5\n   |\n12 |     expect at least 1 of 2\n   |     ^^^^^^^^^^^^^^^^^^^^^^ expected, with `summarize`, `expect mean ...` or `expect sd ...`\n   = hint: for example `expect mean in [1.5, 2.5]`\n\n1 error in count_of_a_summary.study\n",
    ),
    (
        "unknown_statistic",
        "claim c {\n    across H in specimens\n    summarize peak_pressure[ssm/H/walking]\n    expect median > 1 MPa\n}\n",
        "error: unknown statistic `median`\n  --> unknown_statistic.study:12:12\n   |\n12 |     expect median > 1 MPa\n   |            ^^^^^^ expected `mean`, `sd` or `at least ...`\n   = hint: did you mean `mean`?\n\n1 error in unknown_statistic.study\n",
    ),
    (
        "statistic_units",
        "claim c {\n    across H in specimens\n    summarize peak_pressure[m1/H/walking] / peak_pressure[ssm/H/walking]\n    expect mean in [1 MPa, 2 MPa]\n}\n",
        "error: dimension mismatch: a pure number compared with a pressure\n  --> statistic_units.study:12:21\n   |\n12 |     expect mean in [1 MPa, 2 MPa]\n   |                     ^^^^^ both sides of a comparison need the same dimension\n   = hint: a ratio of two metrics is a pure number; a band for it needs no unit\n\n1 error in statistic_units.study\n",
    ),
    (
        "check_and_summary",
        "claim c {\n    across H in specimens\n    check peak_pressure[m1/H/walking] > peak_pressure[ssm/H/walking]\n    summarize peak_pressure[ssm/H/walking]\n}\n",
        "error: a claim either checks a trend or summarizes\n  --> check_and_summary.study:11:5\n   |\n11 |     check peak_pressure[m1/H/walking] > peak_pressure[ssm/H/walking]\n   |     ^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^ expected `check` lines or one `summarize`, not both\n   = hint: put the summary in a claim of its own\n\n1 error in check_and_summary.study\n",
    ),
    (
        "pattern_without_the_hip",
        "claim c {\n    across H in specimens\n    check peak_pressure[m1/walking] > 1 MPa\n}\n",
        "error: case pattern does not say which specimen\n  --> pattern_without_the_hip.study:11:11\n   |\n11 |     check peak_pressure[m1/walking] > 1 MPa\n   |           ^^^^^^^^^^^^^^^^^^^^^^^^^ expected a specimen name or a variable over specimens\n   = hint: a pattern names one case, e.g. `ssm/walking`\n\n1 error in pattern_without_the_hip.study\n",
    ),
];

/// Each mistake gives exactly one error, at its place, with the
/// expectation and a hint; the valid forms pass.
#[test]
fn meaningless_population_claims_are_refused_with_their_place() {
    let mut wrong = Vec::new();
    for (name, claim, want) in REFUSALS {
        let src = format!("{TWO}{claim}");
        let file = format!("{name}.study");
        let got = match check_source(&src) {
            Ok(_) => "accepted\n".to_string(),
            Err(d) => render_all(&d, &file, &src),
        };
        if got != *want {
            wrong.push(format!("--- {name}:\n{got}"));
        }
    }
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
    for ok in [
        "claim c {\n across H in [a, b]\n for V in [m1]\n check peak_pressure[V/H/walking] > 1 MPa\n expect at least 50%\n}\n",
        "claim c {\n across H in specimens\n summarize peak_pressure[m1/H/walking]\n expect sd <= 0.5 MPa\n}\n",
        "claim c {\n across H in specimens\n summarize peak_pressure[m1/H/walking] / peak_pressure[ssm/H/walking]\n expect mean within 20% of 1.1\n}\n",
    ] {
        let src = format!("{TWO}{ok}");
        let s =
            check_source(&src).unwrap_or_else(|d| panic!("{}", render_all(&d, "ok.study", &src)));
        let p = s.claims[0].population.as_ref().unwrap();
        assert_eq!((p.var.as_str(), p.members.len()), ("H", 2));
        assert!(s.claims[0].vars.iter().all(|v| v.0 != "H"));
    }
}
