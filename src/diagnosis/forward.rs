//! Forward models for the diagnosis: case × augmentation → predicted
//! observation (sensor map + sensor scalars). The knee DEA implements it;
//! sensor effects act on the solved field without re-solving.

use super::DiagnosisError;
use crate::dea::knee::{
    KneeDeaAdjust, KneeDeaGeometry, KneeDeaOptions, KneeDeaSolution, map_metrics, sample_geometry,
    solve_knee_dea,
};
use crate::geometry::knee::Fill;
use crate::measure::Metrics;
use crate::measure::sensor::{SensorMap, SensorSpec};
use crate::runner::knee::{KneeRecipe, default_sensor};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::sync::{Arc, Mutex, OnceLock};

/// How the sensor reading is formed from the contact pressure field.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SensorAdjust {
    /// Side of the averaging square as a fraction of the pitch: 0 = the
    /// pressure at the sensel centre (the base model: the FE field read at
    /// points), 1 = the sensel-area average (partial-sensel coverage).
    pub averaging: f64,
    /// Detection threshold, Pa.
    pub threshold: f64,
    /// Saturation, Pa (`None`: none).
    pub saturation: Option<f64>,
    /// Misregistration of the film: translation of the grid, m.
    pub shift: [f64; 2],
    /// Misregistration: rotation of the grid about its centre, rad.
    pub rotation: f64,
}

impl Default for SensorAdjust {
    /// Point reading, threshold 0.1 MPa (the study's), no saturation, no
    /// misregistration.
    fn default() -> Self {
        Self {
            averaging: 0.0,
            threshold: crate::runner::knee::DEFAULT_SENSOR_THRESHOLD,
            saturation: None,
            shift: [0.0; 2],
            rotation: 0.0,
        }
    }
}

/// Everything an effect may change: the DEA model, the flexion angle and
/// the sensor view.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Augment {
    /// Model changes.
    pub model: KneeDeaAdjust,
    /// Added flexion, deg.
    pub flexion_offset_deg: f64,
    /// Sensor changes.
    pub sensor: SensorAdjust,
}

impl Augment {
    /// Whether the contact solution differs from the base one.
    pub fn changes_solution(&self) -> bool {
        self.model != KneeDeaAdjust::default() || self.flexion_offset_deg != 0.0
    }
}

/// What the sensor reports for one case.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Observation {
    /// Sensel values, Pa, row-major on the nominal grid.
    pub map: Vec<f64>,
    /// `sensor_*` scalars (SI).
    pub scalars: Metrics,
}

/// A forward model of a set of cases.
pub trait ForwardModel: Sync {
    /// Case names, in order.
    fn case_names(&self) -> &[String];
    /// The nominal sensor (grid of every map).
    fn sensor(&self) -> &SensorSpec;
    /// Predicted observation of case `i` with augmentation `a`.
    fn predict(&self, i: usize, a: &Augment) -> Result<Observation, DiagnosisError>;
    /// Whether case `i` has a graft or pin.
    fn has_fill(&self, i: usize) -> bool;
    /// Regions of the plateau for the where-analysis: `x` of the
    /// medial/lateral midline and `y` of the anterior/posterior divide (m),
    /// and hole centres with radii (m) of case `i`.
    fn landmarks(&self, i: usize) -> (f64, f64, Vec<([f64; 2], f64)>);
}

/// Flexion offsets are sampled on this grid (deg) and interpolated.
pub const FLEXION_STEP_DEG: f64 = 0.5;

/// The knee DEA as a forward model, with memoised geometry and solutions.
pub struct KneeDeaForward {
    names: Vec<String>,
    recipes: Vec<KneeRecipe>,
    opts: KneeDeaOptions,
    spec: SensorSpec,
    midline: f64,
    ap_divide: f64,
    subsamples: usize,
    geometry: Mutex<BTreeMap<(usize, i64), Arc<KneeDeaGeometry>>>,
    /// Base solutions, solved on first use.
    base: Vec<OnceLock<KneeDeaSolution>>,
}

impl KneeDeaForward {
    /// Build from named recipes (all of the same specimen: one sensor).
    /// Samples and solves every base case (in parallel), so a case that
    /// cannot be solved is an error here.
    pub fn new(
        cases: Vec<(String, KneeRecipe)>,
        opts: KneeDeaOptions,
        subsamples: usize,
    ) -> Result<Self, DiagnosisError> {
        let me = Self::lazy(cases, opts, subsamples)?;
        (0..me.recipes.len())
            .into_par_iter()
            .try_for_each(|i| me.base_solution(i).map(|_| ()))?;
        Ok(me)
    }

    /// As [`Self::new`], but each case is sampled and solved only when a
    /// prediction first needs it (a diagnosis candidate's model, of which
    /// only the fit cases may be asked for).
    pub fn lazy(
        cases: Vec<(String, KneeRecipe)>,
        opts: KneeDeaOptions,
        subsamples: usize,
    ) -> Result<Self, DiagnosisError> {
        let first = cases
            .first()
            .ok_or_else(|| DiagnosisError::Input("no knee cases".into()))?;
        let spec = first
            .1
            .measure
            .sensor
            .clone()
            .unwrap_or_else(|| default_sensor(&first.1.knee));
        let p = &first.1.knee;
        let (m, l) = (&p.medial_plateau, &p.lateral_plateau);
        let midline = 0.5 * ((m.centre_x + m.semi_ml) + (l.centre_x - l.semi_ml)) * 1e-3;
        let ap_divide = 0.5 * (m.centre_y + l.centre_y) * 1e-3;
        let (names, recipes): (Vec<_>, Vec<_>) = cases.into_iter().unzip();
        let n = recipes.len();
        Ok(Self {
            names,
            recipes,
            opts,
            spec,
            midline,
            ap_divide,
            subsamples: subsamples.max(1),
            geometry: Mutex::new(BTreeMap::new()),
            base: (0..n).map(|_| OnceLock::new()).collect(),
        })
    }

    /// The base solution of case `i`, solved once.
    fn base_solution(&self, i: usize) -> Result<&KneeDeaSolution, DiagnosisError> {
        if let Some(b) = self.base[i].get() {
            return Ok(b);
        }
        let g = self.geometry_at(i, 0)?;
        let sol = solve_knee_dea(&g, &self.recipes[i], &Default::default(), &self.opts)
            .map_err(|e| DiagnosisError::Model(format!("{}: {e}", self.names[i])))?;
        // a racing thread may have set it first: the same deterministic value
        Ok(self.base[i].get_or_init(|| sol))
    }

    fn geometry_at(&self, i: usize, step: i64) -> Result<Arc<KneeDeaGeometry>, DiagnosisError> {
        if let Some(g) = self.lock().get(&(i, step)) {
            return Ok(g.clone());
        }
        let r = &self.recipes[i];
        let g = sample_geometry(
            r,
            r.flexion_deg + step as f64 * FLEXION_STEP_DEG,
            &self.opts,
        )
        .map_err(|e| DiagnosisError::Model(format!("{}: {e}", self.names[i])))?;
        let g = Arc::new(g);
        self.lock().insert((i, step), g.clone());
        Ok(g)
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, BTreeMap<(usize, i64), Arc<KneeDeaGeometry>>> {
        self.geometry.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn solution(
        &self,
        i: usize,
        step: i64,
        a: &Augment,
    ) -> Result<std::borrow::Cow<'_, KneeDeaSolution>, DiagnosisError> {
        if step == 0 && a.model == Default::default() {
            return self.base_solution(i).map(std::borrow::Cow::Borrowed);
        }
        let g = self.geometry_at(i, step)?;
        solve_knee_dea(&g, &self.recipes[i], &a.model, &self.opts)
            .map(std::borrow::Cow::Owned)
            .map_err(|e| DiagnosisError::Model(format!("{}: {e}", self.names[i])))
    }

    /// The recipes.
    pub fn recipes(&self) -> &[KneeRecipe] {
        &self.recipes
    }
}

/// Raw sensel averages (before saturation and threshold) of `sol` on the
/// nominal grid `spec` seen through the misregistration of `s`.
pub fn raw_readings(
    sol: &KneeDeaSolution,
    spec: &SensorSpec,
    s: &SensorAdjust,
    subsamples: usize,
) -> Vec<f64> {
    let (rows, cols) = (spec.rows, spec.cols);
    let centre = spec.sensel_centre(0, 0);
    let far = spec.sensel_centre(rows - 1, cols - 1);
    let mid = [0.5 * (centre[0] + far[0]), 0.5 * (centre[1] + far[1])];
    let rot = spec.rotation + s.rotation;
    let (sn, cs) = s.rotation.sin_cos();
    let (u, v) = ([rot.cos(), rot.sin()], [-rot.sin(), rot.cos()]);
    let n = if s.averaging > 0.0 { subsamples } else { 1 };
    let side = s.averaging * spec.pitch;
    let mut out = Vec::with_capacity(rows * cols);
    for r in 0..rows {
        for c in 0..cols {
            let x = spec.sensel_centre(r, c);
            // true position of this sensel: rotate about the grid centre, shift
            let d = [x[0] - mid[0], x[1] - mid[1]];
            let t = [
                mid[0] + cs * d[0] - sn * d[1] + s.shift[0],
                mid[1] + sn * d[0] + cs * d[1] + s.shift[1],
            ];
            let mut sum = 0.0;
            for a in 0..n {
                let fa = ((a as f64 + 0.5) / n as f64 - 0.5) * side;
                for b in 0..n {
                    let fb = ((b as f64 + 0.5) / n as f64 - 0.5) * side;
                    sum +=
                        sol.pressure_at(t[0] + fa * u[0] + fb * v[0], t[1] + fa * u[1] + fb * v[1]);
                }
            }
            out.push(sum / (n * n) as f64);
        }
    }
    out
}

/// Saturation and threshold applied to raw readings.
pub fn finish_readings(raw: &mut [f64], s: &SensorAdjust) {
    let sat = s.saturation.unwrap_or(f64::INFINITY);
    for v in raw.iter_mut() {
        *v = v.clamp(0.0, sat);
        if *v <= s.threshold {
            *v = 0.0;
        }
    }
}

/// Sensor scalars of a map on the nominal grid.
pub fn observation(map: Vec<f64>, spec: &SensorSpec, midline: f64) -> Observation {
    let sm = SensorMap {
        rows: spec.rows,
        cols: spec.cols,
        pitch: spec.pitch,
        origin: spec.origin,
        rotation: spec.rotation,
        coverage: vec![0.0; map.len()],
        values: map,
    };
    let scalars = map_metrics(&sm, midline);
    Observation {
        map: sm.values,
        scalars,
    }
}

impl ForwardModel for KneeDeaForward {
    fn case_names(&self) -> &[String] {
        &self.names
    }

    fn sensor(&self) -> &SensorSpec {
        &self.spec
    }

    fn predict(&self, i: usize, a: &Augment) -> Result<Observation, DiagnosisError> {
        if i >= self.names.len() {
            return Err(DiagnosisError::Input(format!("no case {i}")));
        }
        let q = a.flexion_offset_deg / FLEXION_STEP_DEG;
        if !q.is_finite() {
            return Err(DiagnosisError::Input(
                "flexion offset must be finite".into(),
            ));
        }
        let lo = q.floor();
        let t = q - lo;
        let lo = lo as i64;
        let mut raw = raw_readings(
            &*self.solution(i, lo, a)?,
            &self.spec,
            &a.sensor,
            self.subsamples,
        );
        if t > 1e-12 {
            let hi = raw_readings(
                &*self.solution(i, lo + 1, a)?,
                &self.spec,
                &a.sensor,
                self.subsamples,
            );
            for (r, h) in raw.iter_mut().zip(&hi) {
                *r = (1.0 - t) * *r + t * h;
            }
        }
        finish_readings(&mut raw, &a.sensor);
        Ok(observation(raw, &self.spec, self.midline))
    }

    fn has_fill(&self, i: usize) -> bool {
        self.recipes
            .get(i)
            .is_some_and(|r| r.holes.iter().any(|h| !matches!(h.fill, Fill::Empty)))
    }

    fn landmarks(&self, i: usize) -> (f64, f64, Vec<([f64; 2], f64)>) {
        let holes = self
            .lock()
            .get(&(i, 0))
            .map(|g| {
                g.holes
                    .iter()
                    .map(|(c, r)| ([c[0] * 1e-3, c[1] * 1e-3], r * 1e-3))
                    .collect()
            })
            .unwrap_or_default();
        (self.midline, self.ap_divide, holes)
    }
}
