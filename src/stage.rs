//! What a stage is to the runner and to the specimens that implement it:
//! its name ([`Stage`]), its result ([`Product`]), its failure
//! ([`StageError`]) and its progress sink ([`Progress`]). Below both, so
//! that a specimen or a solver's stage function needs nothing of the runner.

use crate::measure::Metrics;
pub use crate::measure::Stage;

/// What a stage computed.
#[derive(Debug, Clone, PartialEq)]
pub struct Product {
    /// Small summary for the record.
    pub summary: serde_json::Value,
    /// Metrics (SI).
    pub metrics: Metrics,
    /// The full output, serialised, for downstream stages.
    pub payload: Vec<u8>,
}

/// A stage that failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{stage} failed: {message}")]
pub struct StageError {
    /// Stage name.
    pub stage: String,
    /// What went wrong.
    pub message: String,
}

impl StageError {
    /// A failure of `stage` with a message.
    pub fn new(stage: Stage, message: impl std::fmt::Display) -> StageError {
        StageError {
            stage: stage.name().to_string(),
            message: message.to_string(),
        }
    }
}

/// A sink for progress lines of a running stage.
pub type Progress<'a> = dyn Fn(&str) + Sync + 'a;
