//! The diagnosis's fits of one candidate effect: the linearised screen of
//! its share of the gap, the inertness check, the bounded Gauss–Newton
//! calibration in unit coordinates and the standard errors of its
//! parameters.

use super::*;

pub(super) fn values_at(e: &Candidate<'_>, u: &[f64]) -> Vec<f64> {
    e.params()
        .iter()
        .zip(u)
        .map(|(p, &s)| p.from_unit(s))
        .collect()
}

/// Solve a 1×1 or 2×2 normal system `A x = b` (None if singular).
pub(super) fn solve_small(a: &[[f64; 2]; 2], b: &[f64; 2], n: usize) -> Option<[f64; 2]> {
    if n == 1 {
        return (a[0][0] > 0.0).then(|| [b[0] / a[0][0], 0.0]);
    }
    let det = a[0][0] * a[1][1] - a[0][1] * a[1][0];
    if det.abs() <= 1e-14 * (a[0][0] * a[1][1]).abs().max(1e-300) {
        return None;
    }
    Some([
        (b[0] * a[1][1] - b[1] * a[0][1]) / det,
        (a[0][0] * b[1] - a[1][0] * b[0]) / det,
    ])
}

/// Jacobian columns (unit coordinates) and normal matrix.
pub(super) fn normal(cols: &[Vec<f64>], r: &[f64]) -> ([[f64; 2]; 2], [f64; 2]) {
    let mut a = [[0.0; 2]; 2];
    let mut b = [0.0; 2];
    for (j, cj) in cols.iter().enumerate() {
        b[j] = -cj.iter().zip(r).map(|(x, y)| x * y).sum::<f64>();
        for (k, ck) in cols.iter().enumerate() {
            a[j][k] = cj.iter().zip(ck).map(|(x, y)| x * y).sum();
        }
    }
    (a, b)
}

/// Linearised explained share of one effect on the fit cases: secant
/// sensitivities from the base values with steps of ±¼, ±½ and ±¾ of the
/// (unit) range, each parameter's step chosen by the best one-parameter
/// prediction (an effect whose base value sits at a bound, or acts only
/// beyond a threshold, needs the longer steps), then a Gauss–Newton step
/// clamped to the bounds. Also says whether the effect may be inert: no
/// step changed any residual ([`inert`] decides).
pub(super) fn screen(
    p: &Problem<'_>,
    fit: &[usize],
    e: &Candidate<'_>,
    r0: &[f64],
) -> Result<(f64, bool), DiagnosisError> {
    let u0: Vec<f64> = e.params().iter().map(|q| q.to_unit(q.base)).collect();
    let base = sq(r0);
    if base <= 0.0 {
        return Ok((0.0, true));
    }
    let mut moved = false;
    let mut cols = Vec::new();
    for j in 0..e.params().len() {
        let mut best: Option<(f64, Vec<f64>)> = None;
        for step in [0.25, -0.25, 0.5, -0.5, 0.75, -0.75] {
            if !(0.0..=1.0).contains(&(u0[j] + step)) {
                continue;
            }
            let mut u = u0.clone();
            u[j] += step;
            let r = p.stacked(fit, &p.at(e, &values_at(e, &u))?)?;
            moved |= r.len() != r0.len() || r.iter().zip(r0).any(|(a, b)| a != b);
            let col: Vec<f64> = r.iter().zip(r0).map(|(a, b)| (a - b) / step).collect();
            let (a, b) = normal(std::slice::from_ref(&col), r0);
            let d = solve_small(&a, &b, 1).map_or(0.0, |d| (u0[j] + d[0]).clamp(0.0, 1.0) - u0[j]);
            let lin: Vec<f64> = r0.iter().zip(&col).map(|(x, c)| x + c * d).collect();
            let share = 1.0 - sq(&lin) / base;
            if best.as_ref().is_none_or(|b| share > b.0) {
                best = Some((share, col));
            }
        }
        if let Some((_, col)) = best {
            cols.push(col);
        }
    }
    let n = cols.len();
    if n == 0 {
        return Ok((0.0, moved));
    }
    let (a, b) = normal(&cols, r0);
    let Some(d) = solve_small(&a, &b, n) else {
        return Ok((0.0, moved));
    };
    let d: Vec<f64> = (0..n)
        .map(|j| (u0[j] + d[j]).clamp(0.0, 1.0) - u0[j])
        .collect();
    let lin: Vec<f64> = (0..r0.len())
        .map(|k| r0[k] + (0..n).map(|j| cols[j][k] * d[j]).sum::<f64>())
        .collect();
    Ok((1.0 - sq(&lin) / base, moved))
}

/// Whether candidate `e` changes no residual of the fit cases even at the
/// bounds of each parameter (the screening steps stop short of them: a
/// saturation may clip only near its lower bound).
pub(super) fn inert(
    p: &Problem<'_>,
    fit: &[usize],
    e: &Candidate<'_>,
    r0: &[f64],
) -> Result<bool, DiagnosisError> {
    let u0: Vec<f64> = e.params().iter().map(|q| q.to_unit(q.base)).collect();
    for j in 0..u0.len() {
        for end in [0.0, 1.0] {
            let mut u = u0.clone();
            u[j] = end;
            let r = p.stacked(fit, &p.at(e, &values_at(e, &u))?)?;
            if r.len() != r0.len() || r.iter().zip(r0).any(|(a, b)| a != b) {
                return Ok(false);
            }
        }
    }
    Ok(true)
}

type Calibrated = (Vec<f64>, f64, Vec<TrajectoryPoint>);

pub(super) fn calibrate(
    p: &Problem<'_>,
    fit: &[usize],
    e: &Candidate<'_>,
) -> Result<Calibrated, DiagnosisError> {
    let mut traj = Vec::new();
    let mut eval = |u: &[f64]| -> Result<f64, DiagnosisError> {
        let v = values_at(e, u);
        let j = p.objective(fit, &p.at(e, &v)?)?;
        traj.push(TrajectoryPoint {
            params: v,
            objective: j,
        });
        Ok(j)
    };
    let u0: Vec<f64> = e.params().iter().map(|q| q.to_unit(q.base)).collect();
    let mut best = (u0.clone(), eval(&u0)?);
    if e.params().len() == 1 {
        let n = 12;
        for k in 0..=n {
            let u = [k as f64 / n as f64];
            let j = eval(&u)?;
            if j < best.1 {
                best = (u.to_vec(), j);
            }
        }
        // golden section around the best scan point
        let h = 1.0 / n as f64;
        let (mut a, mut b) = ((best.0[0] - h).max(0.0), (best.0[0] + h).min(1.0));
        let g = 0.5 * (5f64.sqrt() - 1.0);
        let (mut c, mut d) = (b - g * (b - a), a + g * (b - a));
        let (mut fc, mut fd) = (eval(&[c])?, eval(&[d])?);
        for _ in 0..14 {
            if fc < fd {
                (b, d, fd) = (d, c, fc);
                c = b - g * (b - a);
                fc = eval(&[c])?;
            } else {
                (a, c, fc) = (c, d, fd);
                d = a + g * (b - a);
                fd = eval(&[d])?;
            }
        }
        for (u, j) in [(c, fc), (d, fd)] {
            if j < best.1 {
                best = (vec![u], j);
            }
        }
    } else {
        let n = 8;
        for i in 0..=n {
            for k in 0..=n {
                let u = [i as f64 / n as f64, k as f64 / n as f64];
                let j = eval(&u)?;
                if j < best.1 {
                    best = (u.to_vec(), j);
                }
            }
        }
        let mut step = 0.5 / n as f64;
        while step > 2e-3 {
            let mut moved = false;
            for (di, dk) in [(1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0)] {
                let u = [
                    (best.0[0] + di * step).clamp(0.0, 1.0),
                    (best.0[1] + dk * step).clamp(0.0, 1.0),
                ];
                let j = eval(&u)?;
                if j < best.1 {
                    best = (u.to_vec(), j);
                    moved = true;
                }
            }
            if !moved {
                step *= 0.5;
            }
        }
    }
    Ok((best.0, best.1, traj))
}

pub(super) fn std_errors(
    p: &Problem<'_>,
    fit: &[usize],
    e: &Candidate<'_>,
    u: &[f64],
) -> Result<Vec<f64>, DiagnosisError> {
    let r = p.stacked(fit, &p.at(e, &values_at(e, u))?)?;
    let h = 0.01;
    let mut cols = Vec::new();
    let mut dv = Vec::new();
    for j in 0..u.len() {
        let (mut up, mut dn) = (u.to_vec(), u.to_vec());
        up[j] = (u[j] + h).min(1.0);
        dn[j] = (u[j] - h).max(0.0);
        let (rp, rm) = (
            p.stacked(fit, &p.at(e, &values_at(e, &up))?)?,
            p.stacked(fit, &p.at(e, &values_at(e, &dn))?)?,
        );
        let du = up[j] - dn[j];
        cols.push(
            rp.iter()
                .zip(&rm)
                .map(|(a, b)| (a - b) / du)
                .collect::<Vec<_>>(),
        );
        let q = &e.params()[j];
        dv.push((q.from_unit(up[j]) - q.from_unit(dn[j])) / du);
    }
    let n = u.len();
    let (a, _) = normal(&cols, &r);
    let dof = (r.len().saturating_sub(n)).max(1) as f64;
    let s2 = sq(&r) / dof;
    let inv = if n == 1 {
        [[1.0 / a[0][0], 0.0], [0.0, 0.0]]
    } else {
        let det = a[0][0] * a[1][1] - a[0][1] * a[1][0];
        [
            [a[1][1] / det, -a[0][1] / det],
            [-a[1][0] / det, a[0][0] / det],
        ]
    };
    Ok((0..n)
        .map(|j| {
            let v = s2 * inv[j][j];
            if v.is_finite() && v >= 0.0 {
                v.sqrt() * dv[j].abs()
            } else {
                f64::INFINITY
            }
        })
        .collect())
}
