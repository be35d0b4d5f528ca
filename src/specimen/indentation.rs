//! The indentation benchmark (`indentation`): a rigid sphere pressed by a
//! force into a cartilage layer bonded to a rigid base, frictionless — the
//! problem CalculiX and FEBio were run on (`reference/peers.md`), solved by
//! [`crate::contact::indentation`]. One stage: the layer's box mesh is
//! built inside the solve (cheaper than caching it), and the solve
//! measures the contact (indentation, nodal and facet areas, peaks).
//!
//! The case's typed inputs map one to one onto [`Indentation`]: the
//! specimen's sphere and layer, the variant's quarter or full model, the
//! load's force, the material's law and element formulation, and the
//! `solver` block's penalty, penalty area, augmentation and gap tolerance.
//! Lengths mm, forces N, moduli MPa.

use super::{Recipe, Step, fail, fe_block, from_params, newton_settings};
use crate::contact::indentation::{Indentation, IndentationResult};
use crate::fe::Approach;
use crate::measure::{Metrics, Stage};
use crate::stage::{Product, Progress, StageError};
use crate::study::Case;
use crate::study::typed::{
    IndentationLayer, Load, MaterialLaw, Specimen as TypedSpecimen, Variant,
};
use crate::study::units::solver::{area_si, length_si, pressure_si};
use serde_json::json;

/// Source modules the solve's result depends on.
const SOLVE_CODE: &[&str] = &[
    "src/fe",
    "src/contact",
    "src/specimen/indentation",
    "src/specimen/mod",
    "Cargo.lock",
];

/// Augmented-Lagrangian multiplier updates allowed at the end of the load.
pub const MAX_AUGMENTATIONS: usize = 50;

/// First indentation increment of the displacement-controlled start, as a
/// fraction of the layer's thickness (0.15 mm on the peers' 1.5 mm layer).
pub const FIRST_DEPTH_PER_THICKNESS: f64 = 0.1;

/// The indentation benchmark as a [`super::Specimen`].
pub struct IndentationSpecimen;

impl super::Specimen for IndentationSpecimen {
    fn kind(&self) -> &'static str {
        "indentation"
    }

    fn plan(&self, case: &Case) -> Vec<Step> {
        vec![Recipe::planned(Stage::Solve, problem(case), SOLVE_CODE)]
    }

    fn compute(
        &self,
        stage: Stage,
        params: &serde_json::Value,
        _upstream: Option<&[u8]>,
        progress: &Progress<'_>,
    ) -> Result<Product, StageError> {
        match stage {
            Stage::Solve => solve(&from_params(stage, params)?, progress),
            other => Err(fail(other, "an indentation case has only a solve stage")),
        }
    }

    fn code(&self) -> &'static [(Stage, &'static [&'static str])] {
        &[(Stage::Solve, SOLVE_CODE)]
    }

    fn reads_contact_settings(&self) -> bool {
        true
    }
}

/// The typed specimen of an indentation case, or why the case is not one.
pub fn layer_of(case: &Case) -> Result<&IndentationLayer, String> {
    match &case.inputs.specimen {
        TypedSpecimen::Indentation(l) => Ok(l),
        other => Err(format!(
            "specimen kind `{}` is not an indentation",
            other.kind()
        )),
    }
}

/// The problem an indentation case solves (mm, N, MPa), or why it has none.
pub fn problem(case: &Case) -> Result<Indentation, String> {
    let l = layer_of(case)?;
    let Variant::Indentation { quarter } = case.inputs.variant else {
        return Err(format!(
            "variant `{}` is not `quarter_model` or `full_model`",
            case.variant.name
        ));
    };
    let Load::Indentation { force } = case.inputs.load else {
        return Err(format!(
            "load `{}` is not an `indentation` force",
            case.load.name
        ));
    };
    let s = &case.inputs.solver;
    let penalty = s.penalty.ok_or_else(|| {
        "an indentation case needs the contact penalty: write `penalty = ...` in `solver` \
         (the peers' benchmark: `penalty = 2000 MPa/mm`)"
            .to_string()
    })?;
    if l.cartilage == MaterialLaw::Rigid {
        return Err(
            "the indented layer must deform: give it a neo_hookean or elastic material".into(),
        );
    }
    let block = fe_block("layer", Vec::new(), &l.cartilage, 0);
    let settings = crate::fe::SolverSettings {
        projected_newton: true,
        intermediate_tolerance: Some(1e-4),
        grow_factor: 2.0,
        easy_iterations: 6,
        ..newton_settings(case)
    };
    Ok(Indentation {
        radius: l.radius,
        thickness: l.thickness,
        half_width: 0.5 * l.width,
        elements: [l.elements, l.elements, l.layers],
        quarter,
        material: block.material,
        formulation: block.formulation,
        force,
        gap: l.gap,
        penalty,
        penalty_area: s.penalty_area,
        gap_tolerance: s.augmentation.then_some(s.gap_tolerance),
        max_augmentations: MAX_AUGMENTATIONS,
        settings,
        approach: Some(Approach {
            body: 0,
            first_depth: FIRST_DEPTH_PER_THICKNESS * l.thickness,
            until: 1.0,
        }),
    })
}

/// The solve stage: the contact measures as metrics (SI), the result with
/// its Newton history as the payload.
fn solve(p: &Indentation, progress: &Progress<'_>) -> Result<Product, StageError> {
    let report = |it: &crate::fe::IterationReport| {
        progress(&format!(
            "load {:.3}, Newton iteration {}, |R| = {:.2e}",
            it.load_factor, it.iteration, it.residual_norm
        ))
    };
    let r = p.solve(Some(&report)).map_err(|e| fail(Stage::Solve, e))?;
    super::check_force_balance(r.contact_force, p.force)?;
    Ok(Product {
        summary: json!({
            "newton_iterations": r.history.iterations.len(),
            "load_steps": r.history.steps.len(),
            "equations": r.equations,
            "seconds": r.seconds,
        }),
        metrics: metrics(&r),
        payload: serde_json::to_vec(&r).map_err(|e| fail(Stage::Solve, e))?,
    })
}

/// The metrics of a solved indentation, in SI.
pub fn metrics(r: &IndentationResult) -> Metrics {
    let mut m = Metrics::new();
    m.insert("indentation".into(), length_si(r.indentation));
    m.insert("contact_force".into(), r.contact_force);
    m.insert("contact_area".into(), area_si(r.nodal_area));
    m.insert("facet_contact_area".into(), area_si(r.facet_area));
    m.insert("peak_pressure".into(), pressure_si(r.peak_pressure));
    m.insert(
        "facet_peak_pressure".into(),
        pressure_si(r.facet_peak_pressure),
    );
    m.insert("max_penetration".into(), length_si(r.max_penetration));
    m.insert(
        "newton_iterations".into(),
        r.history.iterations.len() as f64,
    );
    m
}
