//! `vine bench`: the engines against their targets and against a plain loop
//! written straight from MODEL.md, timed in the same run.

use std::time::Instant;

use anyhow::Result;
use serde::Serialize;
use vine_model::{RobotParams, Scene};
use vine_workspace::reference::reference_run;
use vine_workspace::{Method, Problem, RunOptions, WorkspaceSpec, compute};

use crate::alloc::PeakMeter;
use crate::args::{BenchArgs, BenchWhat};
use crate::output::{Table, emit, sig3};

#[derive(Serialize)]
struct BenchRow {
    case: String,
    scene: String,
    locks: u32,
    nl: u32,
    nc: u32,
    method: Method,
    samples: u64,
    runs: usize,
    median_s: f64,
    min_s: f64,
    max_s: f64,
    samples_per_s: f64,
    target_s: Option<f64>,
    meets_target: Option<bool>,
    baseline_samples_per_s: f64,
    speedup_vs_plain_loop: f64,
    peak_bytes: usize,
    cells: u64,
    pose_bins: u64,
    kept: u64,
}

#[derive(Serialize)]
struct BenchReport {
    machine_threads: usize,
    rows: Vec<BenchRow>,
    propagation_vs_enumeration_k1: Vec<Accuracy>,
}

#[derive(Serialize)]
struct Accuracy {
    scene: String,
    enumerate_pose_bins: u64,
    propagate_pose_bins: u64,
    pose_bins_ratio: f64,
    enumerate_cells: u64,
    propagate_cells: u64,
    cells_ratio: f64,
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Samples/s of the plain loop (the slow reference implementation) on the
/// first samples of the same case.
fn baseline(p: &Problem) -> f64 {
    let limit = 300_000;
    let t = Instant::now();
    let m = reference_run(p, limit);
    m.samples as f64 / t.elapsed().as_secs_f64()
}

fn bench_case(
    robot: &RobotParams,
    scene_name: &str,
    spec: WorkspaceSpec,
    runs: usize,
    target: Option<f64>,
) -> Result<BenchRow> {
    let scene = Scene::built_in(scene_name).expect("built-in");
    let p = Problem::new(robot, &scene, &spec)?;
    let opts = RunOptions { parallel: true, ..Default::default() };
    let _ = compute(&p, &opts)?; // warm-up (thread pool, page faults)
    let mut times = Vec::with_capacity(runs);
    let mut last = None;
    let mut peak = 0;
    for _ in 0..runs {
        let meter = PeakMeter::start();
        let t = Instant::now();
        let c = compute(&p, &opts)?;
        times.push(t.elapsed().as_secs_f64());
        peak = peak.max(meter.peak_bytes());
        last = Some(c);
    }
    let c = last.expect("runs >= 1");
    let m = c.outcome.metrics;
    let base = baseline(&p);
    let med = median(&mut times);
    let rate = m.samples as f64 / med;
    Ok(BenchRow {
        case: format!("{scene_name}, k = {}, nl {}, nc {}", spec.locks, spec.nl, spec.nc),
        scene: scene_name.into(),
        locks: spec.locks,
        nl: spec.nl,
        nc: spec.nc,
        method: spec.method,
        samples: m.samples,
        runs,
        median_s: med,
        min_s: times[0],
        max_s: times[times.len() - 1],
        samples_per_s: rate,
        target_s: target,
        meets_target: target.map(|t| med <= t),
        baseline_samples_per_s: base,
        speedup_vs_plain_loop: rate / base,
        peak_bytes: peak,
        cells: m.cells,
        pose_bins: m.pose_bins,
        kept: m.kept,
    })
}

pub fn run(a: BenchArgs) -> Result<()> {
    let robot = RobotParams::ucsb2021();
    let runs = a.runs.max(1);
    let BenchWhat::Workspace = a.what;
    let k0 = WorkspaceSpec { locks: 0, nl: 600, nc: 401, ..Default::default() };
    let k1 = WorkspaceSpec { locks: 1, nl: 120, nc: 81, ..Default::default() };
    let mut rows = vec![
        bench_case(&robot, "free", k0.clone(), runs, Some(0.005))?,
        bench_case(&robot, "free", k1.clone(), runs, Some(0.05))?,
        bench_case(&robot, "wall_gap", k1.clone(), runs, Some(0.10))?,
        bench_case(&robot, "overhead", k1.clone(), runs, Some(0.10))?,
    ];
    let mut acc = Vec::new();
    for scene in Scene::BUILT_IN {
        let dp1 = WorkspaceSpec { method: Method::Propagate, ..k1.clone() };
        let e = rows.iter().find(|r| r.scene == *scene && r.locks == 1).map(|r| (r.pose_bins, r.cells));
        let d = bench_case(&robot, scene, dp1, 1, None)?;
        if let Some((eb, ec)) = e {
            acc.push(Accuracy {
                scene: scene.to_string(),
                enumerate_pose_bins: eb,
                propagate_pose_bins: d.pose_bins,
                pose_bins_ratio: d.pose_bins as f64 / eb as f64,
                enumerate_cells: ec,
                propagate_cells: d.cells,
                cells_ratio: d.cells as f64 / ec as f64,
            });
        }
        for k in [2, 3] {
            let spec = WorkspaceSpec { locks: k, method: Method::Propagate, ..k1.clone() };
            rows.push(bench_case(&robot, scene, spec, 1, Some(30.0))?);
        }
    }
    let report =
        BenchReport { machine_threads: rayon::current_num_threads(), rows, propagation_vs_enumeration_k1: acc };
    emit(&a.json, &report, || {
        let mut t = Table::new(&[
            "case",
            "method",
            "median s",
            "min..max s",
            "samples/s",
            "target s",
            "met",
            "plain loop /s",
            "speedup",
            "peak MB",
        ])
        .left(&[0, 1]);
        for r in &report.rows {
            t.row(vec![
                r.case.clone(),
                format!("{:?}", r.method).to_lowercase(),
                sig3(r.median_s),
                format!("{}..{}", sig3(r.min_s), sig3(r.max_s)),
                sig3(r.samples_per_s),
                r.target_s.map_or("-".into(), sig3),
                r.meets_target.map_or("-".into(), |m| if m { "yes".into() } else { "NO".into() }),
                sig3(r.baseline_samples_per_s),
                format!("{}x", sig3(r.speedup_vs_plain_loop)),
                sig3(r.peak_bytes as f64 / 1e6),
            ]);
        }
        let mut a =
            Table::new(&["scene", "pose bins enum", "pose bins prop", "ratio", "cells enum", "cells prop", "ratio"])
                .left(&[0]);
        for x in &report.propagation_vs_enumeration_k1 {
            a.row(vec![
                x.scene.clone(),
                x.enumerate_pose_bins.to_string(),
                x.propagate_pose_bins.to_string(),
                format!("{:.4}", x.pose_bins_ratio),
                x.enumerate_cells.to_string(),
                x.propagate_cells.to_string(),
                format!("{:.4}", x.cells_ratio),
            ]);
        }
        format!(
            "workspace engines on {} threads ({} timed runs per enumeration case after a warm-up; propagation runs once)\n{}\n\
             propagation against enumeration at k = 1 (5 mm x 5 deg intermediate grid):\n{}",
            report.machine_threads,
            runs,
            t.render(),
            a.render()
        )
    })
}
