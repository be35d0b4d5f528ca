//! Material laws, typed (moduli in MPa).

use super::*;

/// A material law in solver units (MPa), with the element formulation it needs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum MaterialLaw {
    /// Compressible (coupled) neo-Hookean.
    NeoHookean {
        /// Shear modulus, MPa.
        g: f64,
        /// Bulk modulus, MPa.
        k: f64,
    },
    /// Uncoupled neo-Hookean on mean-dilatation elements (`incompressible`:
    /// penalty bulk modulus K = 1000 G).
    NeoHookeanIncompressible {
        /// Shear modulus, MPa.
        g: f64,
        /// Penalty bulk modulus, MPa.
        k: f64,
    },
    /// Neo-Hookean whose `law` and `formulation` the study chose in a
    /// combination other than the two above.
    NeoHookeanWith {
        /// Shear modulus, MPa.
        g: f64,
        /// Bulk modulus, MPa.
        k: f64,
        /// Uncoupled (deviatoric/volumetric split) strain energy.
        uncoupled: bool,
        /// Element formulation.
        formulation: crate::fe::Formulation,
    },
    /// St Venant–Kirchhoff.
    Elastic {
        /// Young's modulus, MPa.
        e: f64,
        /// Poisson's ratio.
        nu: f64,
    },
    /// Rigid (held fixed in a block test).
    Rigid,
}

/// Penalty ratio K/G used for `incompressible` neo-Hookean materials
/// (volume error J - 1 is about p/K, reported as `max_volume_change`).
pub const INCOMPRESSIBLE_BULK_RATIO: f64 = 1000.0;

impl MaterialLaw {
    /// The law of a checked material entity.
    pub fn build(m: &Entity) -> Result<MaterialLaw, ModelError> {
        let r = Reader::new("material", m)?;
        Ok(match m.kind.as_str() {
            "neo_hookean" => indentation::neo_hookean(&r)?,
            "elastic" => MaterialLaw::Elastic {
                e: r.req(r.pressure("E")?, "E")?,
                nu: r.req(r.ratio("nu")?, "nu")?,
            },
            "rigid" => MaterialLaw::Rigid,
            other => return Err(r.error(format!("no typed model for material kind `{other}`"))),
        })
    }
}
