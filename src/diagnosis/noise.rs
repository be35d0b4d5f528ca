//! Noise floor and spatial correlation of sensor maps and residuals: how
//! much of a gap measurement noise accounts for, and whether a residual
//! looks like noise.

use super::*;

/// Neighbour correlation of a residual map `d` (row-major `rows × cols`):
/// `Σ d_k d_k' / Σ d_k²` over horizontally and vertically adjacent pairs
/// `(k, k')` of sensels active in the measured or predicted map — about 0
/// for white noise, large for a systematic miss (a shifted edge, a wrong
/// load share).
pub fn residual_correlation(d: &[f64], active: &[bool], rows: usize, cols: usize) -> (f64, f64) {
    let (mut num, mut den) = (0.0, 0.0);
    for r in 0..rows {
        for c in 0..cols {
            let k = r * cols + c;
            if !active[k] {
                continue;
            }
            den += d[k] * d[k];
            if c + 1 < cols && active[k + 1] {
                num += d[k] * d[k + 1];
            }
            if r + 1 < rows && active[k + cols] {
                num += d[k] * d[k + cols];
            }
        }
    }
    (num, den)
}

/// [`residual_correlation`] of a film's map, pad by pad: neighbours are
/// taken within each pad (pads do not touch).
pub(crate) fn film_residual_correlation(
    d: &[f64],
    active: &[bool],
    film: &crate::measure::film::Film,
) -> (f64, f64) {
    let (mut num, mut den) = (0.0, 0.0);
    for (pad, off) in film.pads.iter().zip(film.offsets()) {
        let n = pad.grid.rows * pad.grid.cols;
        let (nn, dd) = residual_correlation(
            &d[off..off + n],
            &active[off..off + n],
            pad.grid.rows,
            pad.grid.cols,
        );
        num += nn;
        den += dd;
    }
    (num, den)
}

pub(super) fn held_correlation(
    p: &Problem<'_>,
    held: &[usize],
    a: &Setting,
) -> Result<f64, DiagnosisError> {
    let film = p.model.film();
    let obs: Vec<Observation> = held
        .par_iter()
        .map(|&i| a.predict(p.model, i))
        .collect::<Result<_, _>>()?;
    let (mut num, mut den) = (0.0, 0.0);
    for (&i, o) in held.iter().zip(&obs) {
        let Some(m) = p.targets[i].as_ref().and_then(|t| t.map.as_ref()) else {
            continue;
        };
        let d: Vec<f64> = o.map.iter().zip(m).map(|(x, y)| x - y).collect();
        let act: Vec<bool> = o
            .map
            .iter()
            .zip(m)
            .map(|(x, y)| *x > 0.0 || *y > 0.0)
            .collect();
        let (nn, dd) = film_residual_correlation(&d, &act, film);
        num += nn;
        den += dd;
    }
    // each sensel has up to two forward pairs: normalise to a correlation
    Ok(if den > 0.0 { num / (2.0 * den) } else { 0.0 })
}

/// Estimate the measurement-noise part of a case's squared gap from the
/// measured map alone: on sensels whose four neighbours are also active,
/// the discrete Laplacian `4m − Σ neighbours` of white noise of variance
/// σ² has variance 20σ², and the contact pressure itself is smooth on the
/// sensel scale; so `σ² ≈ mean(L²)/20` and the map part of `J²` due to
/// noise is `σ²/p̄²`. Smooth-signal curvature inflates the estimate a
/// little (conservative: it makes "consistent with noise" easier).
pub fn noise_floor(map: &[f64], rows: usize, cols: usize, p_ref: f64) -> f64 {
    let (sum, n) = laplacian_sum(map, rows, cols);
    if n == 0 || p_ref <= 0.0 {
        0.0
    } else {
        sum / n as f64 / 20.0 / (p_ref * p_ref)
    }
}

/// [`noise_floor`] of a film reading: the Laplacians of every pad's
/// interior sensels together.
pub fn film_noise_floor(map: &[f64], film: &crate::measure::film::Film, p_ref: f64) -> f64 {
    let (mut sum, mut n) = (0.0, 0usize);
    for (pad, off) in film.pads.iter().zip(film.offsets()) {
        let k = pad.grid.rows * pad.grid.cols;
        let Some(part) = map.get(off..off + k) else {
            continue;
        };
        let (s, m) = laplacian_sum(part, pad.grid.rows, pad.grid.cols);
        sum += s;
        n += m;
    }
    if n == 0 || p_ref <= 0.0 {
        0.0
    } else {
        sum / n as f64 / 20.0 / (p_ref * p_ref)
    }
}

/// Σ L² and the count of interior active sensels with active neighbours.
fn laplacian_sum(map: &[f64], rows: usize, cols: usize) -> (f64, usize) {
    let mut sum = 0.0;
    let mut n = 0usize;
    for r in 1..rows.saturating_sub(1) {
        for c in 1..cols.saturating_sub(1) {
            let k = r * cols + c;
            let nb = [k - 1, k + 1, k - cols, k + cols];
            if map[k] > 0.0 && nb.iter().all(|&q| map[q] > 0.0) {
                let l = 4.0 * map[k] - nb.iter().map(|&q| map[q]).sum::<f64>();
                sum += l * l;
                n += 1;
            }
        }
    }
    (sum, n)
}
