//! The result types of a diagnosis: per candidate, per case and region,
//! and the whole diagnosis.

use super::*;

/// One evaluation of an objective during a calibration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrajectoryPoint {
    /// Parameter values (display units).
    pub params: Vec<f64>,
    /// Objective `J` on the fit cases.
    pub objective: f64,
}

/// The result for one candidate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CandidateResult {
    /// Effect name.
    pub effect: String,
    /// Declared by the study (not the library).
    #[serde(default)]
    pub declared: bool,
    /// Moving its parameters changes no prediction (screened out).
    #[serde(default)]
    pub inert: bool,
    /// Why a study's candidate could not be evaluated (its model failed
    /// at some parameter values), if it could not.
    #[serde(default)]
    pub failure: Option<String>,
    /// Parameter names with units.
    pub param_names: Vec<String>,
    /// Linearised explained share on the fit cases (screening).
    pub screening_share: f64,
    /// Whether it was calibrated (a leader).
    pub calibrated: bool,
    /// Fitted parameter values (display units).
    pub params: Vec<f64>,
    /// Gauss–Newton standard errors (display units).
    pub std_error: Vec<f64>,
    /// Explained share on the fit cases.
    pub fit_share: f64,
    /// Explained share on the held-out cases.
    pub held_out_share: f64,
    /// The objective's trajectory during calibration.
    pub trajectory: Vec<TrajectoryPoint>,
}

/// Gap of one case and region (module docs of [`where_analysis`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RegionGap {
    /// Region name (`medial`, `edge_ring`, `hole_1`, …).
    pub region: String,
    /// Measured − predicted active area in the region, m².
    pub area_gap: f64,
    /// Share of the case's total area gap (signed).
    pub area_share: f64,
    /// Share of the case's squared map residual.
    pub residual_share: f64,
}

/// Metric gaps of one case.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CaseGap {
    /// Case name.
    pub case: String,
    /// Held out (not used to fit).
    pub held_out: bool,
    /// Per metric: (name, measured, base prediction, prediction with the winner) SI.
    pub metrics: Vec<(String, f64, f64, Option<f64>)>,
    /// Per region.
    pub regions: Vec<RegionGap>,
    /// Case objective before and after the winner.
    pub objective: (f64, Option<f64>),
    /// Residual map (measured − base), Pa.
    #[serde(skip)]
    pub residual_map: Vec<f64>,
}

/// A full diagnosis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Diagnosis {
    /// Fit case names.
    pub fit_cases: Vec<String>,
    /// Held-out case names.
    pub held_out_cases: Vec<String>,
    /// Gap before any effect: fit and held-out objective.
    pub base_objective: (f64, f64),
    /// Candidates, ranked (calibrated first, by held-out share).
    pub candidates: Vec<CandidateResult>,
    /// The winner, or `None`: unexplained.
    pub winner: Option<String>,
    /// Threshold used for "unexplained".
    pub unexplained_below: f64,
    /// Residual-correlation limit used for "unexplained".
    pub max_residual_correlation: f64,
    /// Neighbour correlation of the held-out map residuals before and after
    /// the best candidate.
    pub residual_correlation: (f64, f64),
    /// Estimated noise floor `J_noise` of the held-out cases.
    pub held_out_noise: f64,
    /// Winner's held-out gap after the fit, `J*`.
    pub held_out_after: Option<f64>,
    /// Where and how far, per case.
    pub cases: Vec<CaseGap>,
    /// Cross-validation folds (0: one fixed split).
    #[serde(default)]
    pub folds: usize,
    /// The best candidate's held-out improvement `J₀² − J*²`.
    #[serde(default)]
    pub held_out_improvement: Option<f64>,
    /// The nuisance null of the candidate the verdict rests on (the winner,
    /// or the best candidate when unexplained), with its name.
    #[serde(default)]
    pub null: Option<(String, NullStat)>,
    /// Size and shape of the residual left by the winner (or the base
    /// model when unexplained) on every measured case.
    #[serde(default)]
    pub discrepancy: Option<Discrepancy>,
    /// Wall time, s (not part of any comparison).
    pub seconds: f64,
}
