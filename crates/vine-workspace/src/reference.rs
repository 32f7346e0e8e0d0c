//! The slow, obvious implementation of the model's section 7: every sample,
//! every point (obstacles and, section 7a, every pair for self-collision), a `BTreeSet` of (cell, bin). It exists to check the fast
//! engine; use it on small grids only.

use std::collections::BTreeSet;

use vine_model::selfcollision::chain_self_collides;
use vine_model::{Arc, tip_pose};

use crate::poseset::{Metrics, dexterous_bins};
use crate::problem::Problem;

/// Metrics by plain enumeration (reference collision rule).
pub fn reference_metrics(p: &Problem) -> Metrics {
    reference_run(p, u64::MAX)
}

/// [`reference_metrics`] over at most the first `limit` samples of the
/// enumeration order (`samples` in the result says how many were done); the
/// plain loop's speed is the baseline `vine bench` compares against.
pub fn reference_run(p: &Problem, limit: u64) -> Metrics {
    let mut set = BTreeSet::new();
    let mut samples = 0u64;
    let mut kept = 0u64;
    let segments = p.spec.locks as usize + 1;
    let mut js = vec![0u32; segments];
    let mut ms = vec![0u32; segments];
    let nl = p.spec.nl;
    let nc = p.spec.nc;
    // Odometer over (j_1..j_{k+1}) with sum in 1..=nl (j >= 1 when k = 0),
    // and (m_1..m_{k+1}).
    loop {
        let total: u32 = js.iter().sum();
        let ok_lengths = total >= 1 && total <= nl;
        if ok_lengths {
            ms.iter_mut().for_each(|m| *m = 0);
            loop {
                if samples == limit {
                    break;
                }
                samples += 1;
                let arcs: Vec<Arc> = js.iter().zip(&ms).map(|(&j, &m)| p.grid.arc(j, m)).collect();
                let self_clear =
                    p.self_rule.as_ref().is_none_or(|rule| !chain_self_collides(rule, &arcs, p.spec.spacing));
                if self_clear && p.scene.chain_clear(&arcs, p.w, p.spec.spacing) {
                    let tip = p.world(tip_pose(&arcs));
                    if p.scene.region.contains(tip.position()) {
                        kept += 1;
                        set.insert((p.binner.cell(tip.x), p.binner.cell(tip.y), p.binner.bin(tip.phi)));
                    }
                }
                if !odometer(&mut ms, nc - 1) {
                    break;
                }
            }
        }
        if samples == limit || !odometer(&mut js, nl) {
            break;
        }
    }
    let mut per_cell = std::collections::BTreeMap::<(i64, i64), u32>::new();
    for &(x, y, _) in &set {
        *per_cell.entry((x, y)).or_default() += 1;
    }
    let cells = per_cell.len() as u64;
    let h = p.spec.cell;
    let d = p.spec.bin_deg;
    Metrics {
        samples,
        kept,
        cells,
        area_m2: cells as f64 * h * h,
        pose_bins: set.len() as u64,
        mean_heading_span_deg: if cells > 0 { d * set.len() as f64 / cells as f64 } else { 0.0 },
        dexterous_cells: per_cell.values().filter(|&&n| n >= dexterous_bins(d)).count() as u64,
    }
}

/// Advance digits in 0..=max; false after the last combination.
fn odometer(digits: &mut [u32], max: u32) -> bool {
    for d in digits.iter_mut() {
        if *d < max {
            *d += 1;
            return true;
        }
        *d = 0;
    }
    false
}
