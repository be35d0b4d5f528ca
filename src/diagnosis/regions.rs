//! Where the model misses: a case's area gap and squared-residual shares
//! by region of the film.

use super::*;

/// Where-analysis of one case: the area gap and squared-residual shares by
/// compartment (`medial`/`lateral`, split at `midline`), `anterior`/
/// `posterior` (split at `ap`), `core`/`edge_ring` of the contact (edge =
/// sensels active in the measured or predicted map with a neighbour (8-
/// connected) active in neither, i.e. the outermost ring of the contact),
/// and `hole_k` (sensel centres within the hole radius + one pitch).
pub fn where_analysis(
    film: &crate::measure::film::Film,
    measured: &[f64],
    predicted: &[f64],
    (midline, ap, holes): (f64, f64, Vec<([f64; 2], f64)>),
) -> Vec<RegionGap> {
    let n = film.len().min(measured.len()).min(predicted.len());
    let on = |k: usize| measured[k] > 0.0 || predicted[k] > 0.0;
    let mut regions: Vec<(String, Vec<bool>)> = Vec::new();
    let mut edge = vec![false; n];
    let mut core = vec![false; n];
    // the pad of every sensel, and each pad's sensel pitch
    let mut pad_of = vec![0usize; n];
    for (p, (pad, off)) in film.pads.iter().zip(film.offsets()).enumerate() {
        let (rows, cols) = (pad.grid.rows, pad.grid.cols);
        for r in 0..rows {
            for c in 0..cols {
                let k = off + r * cols + c;
                if k >= n {
                    continue;
                }
                pad_of[k] = p;
                if !on(k) {
                    continue;
                }
                let mut boundary = false;
                for dr in -1i64..=1 {
                    for dc in -1i64..=1 {
                        let (rr, cc) = (r as i64 + dr, c as i64 + dc);
                        let outside = rr < 0 || cc < 0 || rr >= rows as i64 || cc >= cols as i64;
                        if outside || !on(off + rr as usize * cols + cc as usize) {
                            boundary = true;
                        }
                    }
                }
                edge[k] = boundary;
                core[k] = !boundary;
            }
        }
    }
    let pitch = |k: usize| film.pads[pad_of[k]].grid.pitch;
    let centres: Vec<[f64; 2]> = film.centres().into_iter().take(n).collect();
    regions.push((
        "medial".into(),
        centres.iter().map(|x| x[0] < midline).collect(),
    ));
    regions.push((
        "lateral".into(),
        centres.iter().map(|x| x[0] >= midline).collect(),
    ));
    regions.push((
        "anterior".into(),
        centres.iter().map(|x| x[1] >= ap).collect(),
    ));
    regions.push((
        "posterior".into(),
        centres.iter().map(|x| x[1] < ap).collect(),
    ));
    regions.push(("core".into(), core));
    regions.push(("edge_ring".into(), edge));
    for (h, (hc, rad)) in holes.iter().enumerate() {
        regions.push((
            format!("hole_{}", h + 1),
            centres
                .iter()
                .enumerate()
                .map(|(k, x)| {
                    let rr = rad + pitch(k);
                    (x[0] - hc[0]).powi(2) + (x[1] - hc[1]).powi(2) <= rr * rr
                })
                .collect(),
        ));
    }
    let gap = |k: usize| (measured[k] > 0.0) as i64 - (predicted[k] > 0.0) as i64;
    let d2 = |k: usize| (measured[k] - predicted[k]).powi(2);
    // area gaps pad by pad (sensel counts × that pad's sensel area)
    let area_gap = |keep: &dyn Fn(usize) -> bool| -> (i64, f64) {
        let mut total = 0i64;
        let mut area = 0.0;
        for (p, pad) in film.pads.iter().enumerate() {
            let g: i64 = (0..n).filter(|&k| pad_of[k] == p && keep(k)).map(gap).sum();
            total += g;
            area += g as f64 * pad.grid.pitch * pad.grid.pitch;
        }
        (total, area)
    };
    let (total_gap, _) = area_gap(&|_| true);
    let total_d2: f64 = (0..n).map(d2).sum();
    regions
        .into_iter()
        .map(|(name, mask)| {
            let (g, area) = area_gap(&|k| mask[k]);
            let s: f64 = (0..n).filter(|&k| mask[k]).map(d2).sum();
            RegionGap {
                region: name,
                area_gap: area,
                area_share: if total_gap != 0 {
                    g as f64 / total_gap as f64
                } else {
                    0.0
                },
                residual_share: if total_d2 > 0.0 { s / total_d2 } else { 0.0 },
            }
        })
        .collect()
}
