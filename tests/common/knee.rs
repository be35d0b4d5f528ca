//! The small synthetic-knee study of the diagnosis tests: an intact knee
//! and a medial graft under 500 N at a few flexion angles, with the
//! knee recipes of its cases.

use arthro::runner::knee::{KneeRecipe, knee_recipe};

/// The study: `title`, an intact and a medial-graft variant (graft
/// `depth_mm` deep), and one 500 N axial load `flex{A}` per angle `A` of
/// `flexions_deg` (0 written as no flexion).
pub fn small_knee_study(title: &str, depth_mm: f64, flexions_deg: &[u32]) -> String {
    let mut s = format!(
        r#"
study small_knee {{ title = "{title}" }}
material cartilage = neo_hookean {{ G = 1.37 MPa, K = 16.67 MPa }}
specimen knee = synthetic_knee {{ seed = 1, cartilage = cartilage, bone_k = 100.5 MPa }}
variant intact = intact
variant graft  = graft {{ condyle = medial, offset = 6.5 mm, depth = {depth_mm} mm, length = 10 mm, bvtv = 0.646 }}
"#
    );
    for a in flexions_deg {
        if *a == 0 {
            s.push_str("load flex0  = axial { force = 500 N }\n");
        } else {
            s.push_str(&format!(
                "load flex{a} = axial {{ force = 500 N, flexion = {a} deg }}\n"
            ));
        }
    }
    s.push_str("solver { method = fe, pressure_threshold = 0.1 MPa }\noutput contact_area\n");
    s
}

/// The named knee recipes of every case of the study `source`.
pub fn knee_cases(source: &str) -> Vec<(String, KneeRecipe)> {
    let s = arthro::study::check_source(source).expect("study checks");
    arthro::study::expand(&s)
        .unwrap()
        .iter()
        .map(|c| (c.name.clone(), knee_recipe(c).unwrap()))
        .collect()
}
