//! Typed values of the indentation benchmark — the `indentation` specimen,
//! its `quarter_model` / `full_model` variants and `indentation` load — and
//! the neo-Hookean law with its `law` and `formulation` choices (every
//! specimen reads those). A child of [`super`], so it reads entities with
//! the same schema-checked [`Reader`].

use super::{INCOMPRESSIBLE_BULK_RATIO, MaterialLaw, ModelError, Reader};
use crate::fe::Formulation;
use crate::study::model::Entity;
use serde::{Deserialize, Serialize};

/// A rigid sphere on a cartilage layer bonded to a rigid base
/// (`indentation`), mm.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IndentationLayer {
    /// Sphere radius, mm.
    pub radius: f64,
    /// Layer thickness, mm.
    pub thickness: f64,
    /// Side of the full layer, mm (the sphere is over its centre).
    pub width: f64,
    /// Elements along each side of the meshed part.
    pub elements: usize,
    /// Elements through the thickness.
    pub layers: usize,
    /// Start of the sphere above the layer, mm.
    pub gap: f64,
    /// The layer's law.
    pub cartilage: MaterialLaw,
}

/// The typed `indentation` specimen.
pub(super) fn layer(r: &Reader<'_>, materials: &[Entity]) -> Result<IndentationLayer, ModelError> {
    let mm = |f: &str| r.req(r.length(f)?, f);
    let count = |f: &str| -> Result<usize, ModelError> { Ok(r.req(r.integer(f)?, f)? as usize) };
    Ok(IndentationLayer {
        radius: mm("radius")?,
        thickness: mm("thickness")?,
        width: mm("width")?,
        elements: count("elements")?,
        layers: count("layers")?,
        gap: mm("gap")?,
        cartilage: r.material("cartilage", materials)?,
    })
}

/// The law of a checked `neo_hookean` material: G with K, ν or
/// `incompressible` (K = [`INCOMPRESSIBLE_BULK_RATIO`] G), and the strain
/// energy's `law` (coupled or uncoupled volumetric part) and the element
/// `formulation`. Unwritten, both follow `incompressible`: uncoupled on
/// mean-dilatation hexes for it, coupled on displacement hexes otherwise.
pub(super) fn neo_hookean(r: &Reader<'_>) -> Result<MaterialLaw, ModelError> {
    let g = r.req(r.pressure("G")?, "G")?;
    let incompressible = r.flag("incompressible")?;
    let k = if incompressible {
        INCOMPRESSIBLE_BULK_RATIO * g
    } else if let Some(k) = r.pressure("K")? {
        k
    } else {
        let nu = r.req(r.ratio("nu")?, "K, nu or incompressible")?;
        2.0 * g * (1.0 + nu) / (3.0 * (1.0 - 2.0 * nu))
    };
    let uncoupled = match r.written_choice("law")? {
        Some(law) => law == "uncoupled",
        None => incompressible,
    };
    let formulation = match r.written_choice("formulation")? {
        Some("mean_dilatation") => Formulation::MeanDilatation,
        Some(_) => Formulation::Displacement,
        None if incompressible => Formulation::MeanDilatation,
        None => Formulation::Displacement,
    };
    Ok(match (uncoupled, formulation) {
        (false, Formulation::Displacement) => MaterialLaw::NeoHookean { g, k },
        (true, Formulation::MeanDilatation) => MaterialLaw::NeoHookeanIncompressible { g, k },
        (uncoupled, formulation) => MaterialLaw::NeoHookeanWith {
            g,
            k,
            uncoupled,
            formulation,
        },
    })
}

impl<'a> Reader<'a> {
    /// One of a fixed set of names when written (`None`: not written and
    /// no default in the schema).
    fn written_choice(&self, field: &str) -> Result<Option<&'a str>, ModelError> {
        if self.e.params.contains_key(field) {
            return self.choice(field).map(Some);
        }
        match self.spec(field)?.default {
            super::schema::Default::None => Ok(None),
            _ => self.choice(field).map(Some),
        }
    }
}
