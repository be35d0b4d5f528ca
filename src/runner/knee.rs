//! The knee's stage results as the runner's reports read them; the knee
//! itself is the specimen [`crate::specimen::knee`] (re-exported here).

pub use crate::specimen::knee::*;

/// The solve payload (film, pressure field) of a knee case, FE or DEA,
/// from the run's `products`; `None` when the case has no solved knee
/// result.
pub fn knee_payload(c: &super::CaseResult, products: &super::Products) -> Option<KneePayload> {
    use crate::measure::Stage;
    let st = c
        .stages
        .iter()
        .find(|s| s.stage == Stage::Solve && s.status.ok())?;
    if st.params.get("knee").is_none() && st.params.get("knee_dea").is_none() {
        return None;
    }
    KneePayload::decode(products.get(st.key.as_ref()?)?).ok()
}
