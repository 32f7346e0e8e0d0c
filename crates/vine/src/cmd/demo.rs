//! `vine demo`: the paper's workspace study (Sec. V-A, Figs. 5-7) on the
//! built-in robot and scenes, figures and a metrics table into a folder.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Result;
use vine_model::{RobotParams, Scene};
use vine_plot::study::{body, heading_points, span_grid};
use vine_workspace::resolution::{AutoGrid, DEFAULT_MAX_SAMPLES, percent_text};
use vine_workspace::{Computed, Method, RunOptions, WorkspaceSpec};

use super::workspace::{CaseReport, Named, ensure_dir, reference_grid, run_case};
use crate::args::{DemoArgs, GridArg};
use crate::output::{sig3, write_json};
use crate::progress::Bar;

/// The study's specs: the reference grid of each lock count, which for
/// k <= 1 is the first grid of the automatic refinement (docs/MODEL.md section 7b)
/// and for k >= 2 the propagation's grid.
fn spec(locks: u32) -> WorkspaceSpec {
    let (nl, nc) = reference_grid(locks);
    let method = if locks <= 1 { Method::Enumerate } else { Method::Propagate };
    WorkspaceSpec { locks, nl, nc, method, ..Default::default() }
}

struct Case {
    computed: Computed,
    report: CaseReport,
}

fn run_one(robot: &RobotParams, robot_source: &str, scene: &Scene, locks: u32, auto: bool, bar: &Bar) -> Result<Case> {
    // The scene figures draw the non-locking run's representative; the
    // locking body is chosen from both maps afterwards (`locking_body`), so
    // the one-lock runs, the longest, keep no representative of their own.
    let rep = !scene.obstacles.is_empty() && locks == 0;
    let opts = RunOptions { parallel: true, representative: rep, progress: Some(bar), ..Default::default() };
    let (computed, report) = run_case(
        Named { value: robot, source: robot_source.to_string() },
        Named { value: scene, source: "built-in".into() },
        &spec(locks),
        &opts,
        (auto && locks <= 1).then(AutoGrid::default).as_ref(),
    )?;
    Ok(Case { computed, report })
}

fn both(out: &Path, stem: &str, mut f: impl FnMut(&Path) -> Result<(), vine_plot::PlotError>) -> Result<Vec<PathBuf>> {
    let mut written = Vec::new();
    for ext in ["svg", "png"] {
        let p = out.join(format!("{stem}.{ext}"));
        f(&p)?;
        written.push(p);
    }
    Ok(written)
}

pub fn run(a: DemoArgs) -> Result<()> {
    let t0 = Instant::now();
    let (robot, robot_source) = super::load_robot(&a.robot)?;
    let robot_source = robot_source.describe();
    ensure_dir(&a.out)?;
    let bar = Bar::new(!a.quiet);
    let locks: Vec<u32> = if a.more_locks { vec![0, 1, 2, 3] } else { vec![0, 1] };
    let mut cases: Vec<(String, Vec<Case>)> = Vec::new();
    for name in Scene::BUILT_IN {
        let scene = Scene::built_in(name).expect("built-in scene");
        let runs = locks
            .iter()
            .map(|&k| run_one(&robot, &robot_source, &scene, k, a.grid == GridArg::Auto, &bar))
            .collect::<Result<Vec<_>>>()?;
        cases.push((name.to_string(), runs));
    }
    bar.finish();
    let compute_s = t0.elapsed().as_secs_f64();

    let mut written = Vec::new();
    let h = 0.005;
    let d = 5.0;
    let free = &cases[0].1;
    let free_grid0 = span_grid(&free[0].computed.outcome.poses, h, d);
    written.extend(both(&a.out, "fig5a_positions_nolock", |p| {
        vine_plot::positions(p, &format!("Fig. 5(a): positions reached without locking ({})", robot.name), &free_grid0)
    })?);
    let free_grid1 = span_grid(&free[1].computed.outcome.poses, h, d);
    written.extend(both(&a.out, "fig5b_heading_span_lock1", |p| {
        vine_plot::heading_span(p, "Fig. 5(b): heading span per cell with one lock", &free_grid1)
    })?);
    let p0 = heading_points(&free[0].computed.outcome.poses, h, d);
    let p1 = heading_points(&free[1].computed.outcome.poses, h, d);
    written.extend(both(&a.out, "fig5c_headings", |p| {
        vine_plot::headings(p, "Fig. 5(c): headings reached over position", &p0, &p1, 20_000)
    })?);
    for (fig, (name, runs)) in [("fig6", &cases[1]), ("fig7", &cases[2])] {
        let scene = Scene::built_in(name).expect("built-in scene");
        let g0 = span_grid(&runs[0].computed.outcome.poses, h, d);
        let g1 = span_grid(&runs[1].computed.outcome.poses, h, d);
        let w = robot.half_width();
        let mut bodies = Vec::new();
        if let Some(r) = &runs[0].computed.outcome.representative {
            bodies.push(body("non-locking body", &r.arcs, scene.base, 0.002, w));
        }
        if let Some(r) = locking_body(&robot, &scene, &runs[0].computed, &runs[1].computed, h, d)? {
            bodies.push(body("locking body (one lock)", &r.arcs, scene.base, 0.002, w));
        }
        let title = match name.as_str() {
            "wall_gap" => "Fig. 6: through a gap in a wall (tips counted at x < -150 mm)",
            _ => "Fig. 7: behind an overhead obstacle (tips counted at y > 250 mm)",
        };
        written.extend(both(&a.out, &format!("{fig}_{name}"), |p| {
            vine_plot::scene_workspace(p, title, &scene, &g0, &g1, &bodies)
        })?);
    }

    let reports: Vec<&CaseReport> = cases.iter().flat_map(|(_, r)| r.iter().map(|c| &c.report)).collect();
    let md = markdown(&robot, &reports, &cases);
    let md_path = a.out.join("metrics.md");
    crate::output::write_file(&md_path, md.as_bytes())?;
    let json_path = a.out.join("metrics.json");
    write_json(&json_path, &reports)?;
    written.push(md_path);
    written.push(json_path);
    crate::out!("{md}");
    crate::outln!();
    for w in &written {
        crate::outln!("wrote {}", w.display());
    }
    crate::outln!(
        "done in {} s ({} s computing, {} s drawing)",
        sig3(t0.elapsed().as_secs_f64()),
        sig3(compute_s),
        sig3(t0.elapsed().as_secs_f64() - compute_s)
    );
    Ok(())
}

fn markdown(robot: &RobotParams, reports: &[&CaseReport], cases: &[(String, Vec<Case>)]) -> String {
    let mut s = format!(
        "# Workspace metrics (docs/MODEL.md section 7)\n\nRobot `{}` ({}); cells 5 mm, heading bins 5 deg, reference collision rule \
         (points every 5 mm at >= {} mm from obstacles), self-collision on. Propagation rows (k >= 2) are an inner approximation.\n\n\
         {}\n\n\
         | scene | mode | n_L | n_c | grid | method | samples | kept | cells | area (m^2) | pose bins | mean heading span (deg) | dexterous cells | time (s) | peak (MB) |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
        robot.name,
        reports.first().map_or("built-in".to_string(), |r| r.robot_source.clone()),
        sig3(robot.half_width() * 1e3),
        if reports.iter().any(|r| r.resolution.is_some()) {
            format!(
                "Grids: for k <= 1 vine chose each grid by refinement (docs/MODEL.md section 7b): from the reference grid it \
                 doubled n_c - 1, and n_L while its length step was over half a cell, until the cells changed by under \
                 0.5 % from one grid to the next, or until the next grid would pass {:.0e} samples in all (then the row says NOT converged). The `grid` column gives the \
                 last change; `vine workspace --nl N --nc M` reproduces any row exactly.",
                DEFAULT_MAX_SAMPLES as f64
            )
        } else {
            "Grids: the reference grids (`vine demo --grid reference`), fixed; they undercount, see docs/MODEL.md section 7b."
                .to_string()
        }
    );
    for r in reports {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            r.scene,
            r.mode,
            r.nl,
            r.nc,
            grid_text(r),
            match r.method {
                Method::Enumerate => "enumerate",
                Method::Propagate => "propagate",
            },
            r.metrics.samples,
            r.metrics.kept,
            r.metrics.cells,
            sig3(r.metrics.area_m2),
            r.metrics.pose_bins,
            sig3(r.metrics.mean_heading_span_deg),
            r.metrics.dexterous_cells,
            sig3(r.elapsed_s),
            sig3(r.peak_bytes as f64 / 1e6)
        );
    }
    s.push_str("\nWhat locking adds (one lock against none):\n\n");
    for (name, runs) in cases {
        let (a, b) = (&runs[0].report, &runs[1].report);
        let _ = writeln!(
            s,
            "- `{name}`: {} cells against {} ({}x), {} pose bins against {} ({}x), mean heading span {} deg against {} deg.",
            b.metrics.cells,
            a.metrics.cells,
            sig3(b.metrics.cells as f64 / a.metrics.cells.max(1) as f64),
            b.metrics.pose_bins,
            a.metrics.pose_bins,
            sig3(b.metrics.pose_bins as f64 / a.metrics.pose_bins.max(1) as f64),
            sig3(b.metrics.mean_heading_span_deg),
            sig3(a.metrics.mean_heading_span_deg)
        );
    }
    s
}

/// The `grid` column: how the grid was chosen.
fn grid_text(r: &CaseReport) -> String {
    match &r.resolution {
        Some(res) => {
            let change = percent_text(res.last().cells_change);
            if res.converged { format!("converged, cells {change}") } else { format!("NOT converged, cells {change}") }
        }
        None => "fixed".to_string(),
    }
}

/// The representative locking body of a scene figure: what locking adds.
/// Of the cells the locking robot reaches and the non-locking robot does
/// not, take the one farthest from every cell the non-locking robot reaches
/// (ties, and scenes the non-locking robot does not reach: the deepest in
/// the region of interest; then the first in the pose set's order) and the
/// middle of its heading bins; the body drawn is the one-lock sample of the
/// reference grid whose tip is nearest that pose (distance plus 1 mm per
/// degree). In the wall gap this is a body that passes the opening and
/// turns along the wall; behind the overhead obstacle, one that reaches
/// behind it. `None` when locking adds no cell.
fn locking_body(
    robot: &RobotParams,
    scene: &Scene,
    nolock: &Computed,
    lock: &Computed,
    h: f64,
    bin_deg: f64,
) -> Result<Option<vine_workspace::Representative>> {
    let (np, lp) = (&nolock.outcome.poses, &lock.outcome.poses);
    let mut reached: Vec<(i64, i64)> = np.iter().map(|(x, y, _)| (x, y)).collect();
    reached.dedup();
    let far = |ix: i64, iy: i64| reached.iter().map(|&(x, y)| (x - ix).pow(2) + (y - iy).pow(2)).min().unwrap_or(0);
    let mut best: Option<((i64, f64), (i64, i64))> = None;
    let mut last = None;
    for (ix, iy, _) in lp.iter() {
        if last == Some((ix, iy)) || np.bins_in_cell(ix, iy) > 0 {
            continue;
        }
        last = Some((ix, iy));
        let centre = vine_model::Point2::new((ix as f64 + 0.5) * h, (iy as f64 + 0.5) * h);
        let key = (far(ix, iy), scene.region.depth(centre));
        if best.is_none_or(|(k, _)| key.0 > k.0 || (key.0 == k.0 && key.1 > k.1)) {
            best = Some((key, (ix, iy)));
        }
    }
    let Some((_, (ix, iy))) = best else { return Ok(None) };
    let bins: Vec<i64> = lp.iter().filter(|&(x, y, _)| (x, y) == (ix, iy)).map(|(_, _, b)| b).collect();
    let b = bins[bins.len() / 2];
    let target = vine_model::Pose::new(
        (ix as f64 + 0.5) * h,
        (iy as f64 + 0.5) * h,
        (-180.0 + (b as f64 + 0.5) * bin_deg).to_radians(),
    );
    let (nl, nc) = reference_grid(1);
    let spec = WorkspaceSpec { locks: 1, nl, nc, ..Default::default() };
    let problem = vine_workspace::Problem::new(robot, scene, &spec)?;
    let opts = RunOptions { parallel: true, representative: true, target: Some(target), ..Default::default() };
    Ok(vine_workspace::run(&problem, &opts)?.representative)
}
