//! Geometry stage: best-fit spheres/conchoids, a synthetic subject-specific
//! hip, the six model variants of Anderson et al. (2010), and anatomical
//! regions.
//!
//! **Units: millimetres** for every length (radii, thicknesses, coordinates),
//! degrees only where a field name says `_deg`.

pub mod fit;
pub mod hip;
pub mod region;
pub mod rng;
pub mod sh;
pub mod surface;
pub mod variant;
