//! The typed study model: one Rust value per kind of the schema, in the
//! units the stages compute in (mm, N, MPa; angles in degrees where the
//! geometry takes degrees, in radians where the mesh does).
//!
//! The checked [`Entity`] stays the addressable form of a study: sweeps,
//! `calibrate` and `candidate` set numeric fields by path on it, and
//! [`Inputs::build`] turns the path-updated entities of a case into typed
//! values again ([`crate::study::expand`] does it for every case). This
//! module is the only reader of entity fields, and
//! [`units::solver`](super::units::solver) the one conversion from the
//! study's SI to the solver's units. A field's default lives in the schema
//! ([`super::schema`]); a field the schema leaves without a default is an
//! `Option` here, and the stage's own parameters decide (for example
//! [`crate::geometry::hip::HipParams::default`]).
//!
//! Every read names its field and dimension and is checked against the
//! schema, so a misspelt field or a unit mix-up in this module is an error,
//! not a silent default; `tests/study_fields.rs` sets every schema field and
//! checks that it reaches a stage.

mod film;
mod loads;
mod materials;
mod settings;
mod specimens;
mod variants;
pub use film::*;
pub use loads::*;
pub use materials::*;
pub use settings::*;
pub use specimens::*;
pub use variants::*;

use super::model::{Entity, Param};
use super::schema::{self, FieldType, KindSpec};
use super::units::{Dimension, solver};
use crate::geometry::knee::{Condyle, PinMaterial};
use crate::geometry::surface_hip::{InputFrame, LengthUnit, Side, SurfaceHipParams};
use crate::geometry::variant::Variant as HipModel;
use crate::measure::film::{Side as PadSide, TekscanModel};
use serde::{Deserialize, Serialize};

mod indentation;
pub use indentation::IndentationLayer;

/// Why an entity could not be read into its typed value (after `check`
/// this means the model and the schema disagree: a defect of arthro).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{collection} `{entity}`: {message}")]
pub struct ModelError {
    /// The block keyword.
    pub collection: String,
    /// The entity's name.
    pub entity: String,
    /// What is wrong.
    pub message: String,
}

/// The typed inputs of one case (sweep point applied): the specimen with
/// its materials resolved, the variant, the load, mesh and solver settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Inputs {
    /// The specimen.
    pub specimen: Specimen,
    /// The variant.
    pub variant: Variant,
    /// The load.
    pub load: Load,
    /// Mesh settings.
    pub mesh: Mesh,
    /// Solver settings.
    pub solver: Solver,
    /// The film of a knee study (`sensor` and `pad` blocks); `None`: the
    /// default grid.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sensor: Option<Sensor>,
}

impl Inputs {
    /// The typed inputs of a case made of these entities; `materials` are
    /// the study's (the specimen names them).
    pub fn build(
        specimen: &Entity,
        variant: &Entity,
        load: &Entity,
        materials: &[Entity],
        mesh: &Entity,
        solver: &Entity,
    ) -> Result<Inputs, ModelError> {
        let specimen_t = Specimen::build(specimen, materials)?;
        Ok(Inputs {
            load: Load::build(load, specimen)?,
            variant: Variant::build(variant)?,
            specimen: specimen_t,
            mesh: Mesh::build(mesh)?,
            solver: Solver::build(solver)?,
            sensor: None,
        })
    }
}

/// Reads the fields of one entity against its kind's schema: the field must
/// be the kind's, of the dimension asked for; an unwritten field takes the
/// schema's default.
struct Reader<'a> {
    collection: &'static str,
    e: &'a Entity,
    kind: &'static KindSpec,
}

impl<'a> Reader<'a> {
    fn new(collection: &'static str, e: &'a Entity) -> Result<Reader<'a>, ModelError> {
        let kind = schema::block(collection)
            .and_then(|b| b.kinds.iter().find(|k| k.name == e.kind))
            .ok_or_else(|| ModelError {
                collection: collection.into(),
                entity: e.name.clone(),
                message: format!("unknown kind `{}`", e.kind),
            })?;
        Ok(Reader {
            collection,
            e,
            kind,
        })
    }

    fn error(&self, message: String) -> ModelError {
        ModelError {
            collection: self.collection.into(),
            entity: self.e.name.clone(),
            message,
        }
    }

    /// The field's schema entry (a field the kind does not have is an error).
    fn spec(&self, field: &str) -> Result<&'static schema::FieldSpec, ModelError> {
        self.kind
            .fields
            .iter()
            .find(|f| f.name == field)
            .ok_or_else(|| self.error(format!("kind `{}` has no field `{field}`", self.kind.name)))
    }

    /// A value that must be there (written or defaulted).
    fn req<T>(&self, v: Option<T>, field: &str) -> Result<T, ModelError> {
        v.ok_or_else(|| self.error(format!("`{field}` is missing")))
    }

    /// A number in SI, written or the schema's default, of dimension `dim`
    /// (`Integer` fields are pure numbers).
    fn si(&self, field: &str, dim: Dimension) -> Result<Option<f64>, ModelError> {
        let spec = self.spec(field)?;
        let ok = match spec.ty {
            FieldType::Number(d) => d == dim,
            FieldType::Integer => dim == Dimension::NONE,
            _ => false,
        };
        if !ok {
            return Err(self.error(format!(
                "`{field}` is read as {} but the schema says {:?}",
                dim.name(),
                spec.ty
            )));
        }
        match self.e.params.get(field) {
            Some(Param::Number(v, _)) => Ok(Some(*v)),
            Some(other) => Err(self.error(format!("`{field}` holds {other:?}, not a number"))),
            None => Ok(match spec.default {
                schema::Default::Number(v) => Some(v),
                _ => None,
            }),
        }
    }

    /// A length in mm.
    fn length(&self, field: &str) -> Result<Option<f64>, ModelError> {
        Ok(self.si(field, Dimension::LENGTH)?.map(solver::length))
    }

    /// A pressure or modulus in MPa.
    fn pressure(&self, field: &str) -> Result<Option<f64>, ModelError> {
        Ok(self.si(field, Dimension::PRESSURE)?.map(solver::pressure))
    }

    /// A force in N.
    fn force(&self, field: &str) -> Result<Option<f64>, ModelError> {
        self.si(field, Dimension::FORCE)
    }

    /// An angle in degrees.
    fn angle_deg(&self, field: &str) -> Result<Option<f64>, ModelError> {
        Ok(self.si(field, Dimension::ANGLE)?.map(solver::degrees))
    }

    /// An angle in radians.
    fn angle_rad(&self, field: &str) -> Result<Option<f64>, ModelError> {
        self.si(field, Dimension::ANGLE)
    }

    /// A pure number.
    fn ratio(&self, field: &str) -> Result<Option<f64>, ModelError> {
        match self.spec(field)?.ty {
            FieldType::Number(_) => self.si(field, Dimension::NONE),
            ty => Err(self.error(format!("`{field}` is {ty:?}, not a number"))),
        }
    }

    /// A whole number.
    fn integer(&self, field: &str) -> Result<Option<f64>, ModelError> {
        match self.spec(field)?.ty {
            FieldType::Integer => self.si(field, Dimension::NONE),
            ty => Err(self.error(format!("`{field}` is {ty:?}, not a whole number"))),
        }
    }

    /// A 3-vector of dimension `dim` (a direction is a pure vector).
    fn vector(&self, field: &str, dim: Dimension) -> Result<Option<[f64; 3]>, ModelError> {
        let spec = self.spec(field)?;
        if spec.ty != FieldType::Vector(dim) {
            return Err(self.error(format!(
                "`{field}` is {:?}, not a vector of {}",
                spec.ty,
                dim.name()
            )));
        }
        match self.e.params.get(field) {
            Some(Param::Vector(v, _)) => Ok(Some(*v)),
            Some(other) => Err(self.error(format!("`{field}` holds {other:?}, not a vector"))),
            None => Ok(None),
        }
    }

    /// One of a fixed set of names, written or the schema's default.
    fn choice(&self, field: &str) -> Result<&'a str, ModelError> {
        let spec = self.spec(field)?;
        let FieldType::Choice(options) = spec.ty else {
            return Err(self.error(format!("`{field}` is {:?}, not a choice", spec.ty)));
        };
        let v = match self.e.params.get(field) {
            Some(Param::Name(s)) | Some(Param::Text(s)) => s.as_str(),
            Some(other) => return Err(self.error(format!("`{field}` holds {other:?}, not a name"))),
            None => match spec.default {
                schema::Default::Name(d) => d,
                _ => return Err(self.error(format!("`{field}` is missing"))),
            },
        };
        if !options.contains(&v) {
            return Err(self.error(format!("`{field}` = `{v}` is none of {options:?}")));
        }
        Ok(v)
    }

    /// A text (a file path), written or absent.
    fn text(&self, field: &str) -> Result<Option<&'a str>, ModelError> {
        let spec = self.spec(field)?;
        if spec.ty != FieldType::Text {
            return Err(self.error(format!("`{field}` is {:?}, not a text", spec.ty)));
        }
        match self.e.params.get(field) {
            Some(Param::Text(s)) | Some(Param::Name(s)) => Ok(Some(s.as_str())),
            None => Ok(None),
            Some(other) => Err(self.error(format!("`{field}` holds {other:?}, not a text"))),
        }
    }

    /// A flag (unwritten: false).
    fn flag(&self, field: &str) -> Result<bool, ModelError> {
        let spec = self.spec(field)?;
        if spec.ty != FieldType::Flag {
            return Err(self.error(format!("`{field}` is {:?}, not a flag", spec.ty)));
        }
        match self.e.params.get(field) {
            Some(Param::Flag(b)) => Ok(*b),
            None => Ok(false),
            Some(other) => Err(self.error(format!("`{field}` holds {other:?}, not a flag"))),
        }
    }

    /// The law of the material a field names.
    fn material(&self, field: &str, materials: &[Entity]) -> Result<MaterialLaw, ModelError> {
        let spec = self.spec(field)?;
        if spec.ty != FieldType::MaterialRef {
            return Err(self.error(format!("`{field}` is {:?}, not a material", spec.ty)));
        }
        let name = match self.e.params.get(field) {
            Some(Param::Name(s)) | Some(Param::Text(s)) => s,
            _ => return Err(self.error(format!("`{field}` names no material"))),
        };
        let m = materials
            .iter()
            .find(|m| &m.name == name)
            .ok_or_else(|| self.error(format!("material `{name}` is not defined")))?;
        MaterialLaw::build(m)
    }
}

/// The study's metadata fields that no stage reads (they describe the
/// study): `tests/study_fields.rs` checks they reach [`super::model::Meta`].
pub const METADATA_BLOCK: &str = "study";

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_misspelt_or_mistyped_read_is_an_error() {
        let study = crate::study::check_source(
            "study s {}\nmaterial c = elastic { E = 1 MPa, nu = 0.3 }\n\
             specimen b = layered_block { cartilage = c, bone = c }\n\
             variant u = unconfined\nload l = compression { strain = 10 % }\n",
        )
        .unwrap();
        let r = Reader::new("specimen", &study.specimens[0]).unwrap();
        assert!(r.length("widht").is_err());
        assert!(r.pressure("width").is_err());
        assert_eq!(r.length("width").unwrap(), Some(10.0));
    }
}
