//! The knee's stage results as the runner's reports read them; the knee
//! itself is the specimen [`crate::specimen::knee`] (re-exported here).

pub use crate::specimen::knee::*;

/// The measure payload (film, pressure field) of a knee case, FE or DEA,
/// from the run's `products`; `None` when the case has no measured knee
/// result.
pub fn knee_payload(c: &super::CaseResult, products: &super::Products) -> Option<KneePayload> {
    use crate::measure::Stage;
    if c.case.inputs.specimen.kind() != "synthetic_knee" {
        return None;
    }
    let st = c
        .stages
        .iter()
        .find(|s| s.stage == Stage::Measure && s.status.ok())?;
    KneePayload::decode(products.get(st.key.as_ref()?)?).ok()
}
