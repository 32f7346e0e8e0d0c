//! `vine workspace`: one workspace computation, its metrics, JSON and plot.

use std::path::Path;
use std::time::Instant;

use anyhow::Result;
use serde::Serialize;
use vine_model::{RobotParams, Scene};
use vine_workspace::resolution::{AutoGrid, Resolution, converge};
use vine_workspace::{CollisionMode, Computed, Method, Metrics, Problem, RunOptions, WorkspaceSpec, compute};

use crate::alloc::PeakMeter;
use crate::args::{CollisionArg, MethodArg, OnOff, WorkspaceArgs};
use crate::output::{emit, short};
use crate::progress::Bar;

/// The tip of a representative sample.
#[derive(Serialize, Clone)]
pub struct RepOut {
    /// (length step, fraction index) per segment, base first.
    pub steps: Vec<(u32, u32)>,
    /// Tip x (m, world).
    pub x_m: f64,
    /// Tip y (m, world).
    pub y_m: f64,
    /// Tip approach angle (deg).
    pub phi_deg: f64,
    /// Depth inside the region (m).
    pub depth_m: f64,
}

/// The JSON of one run (the fields first).
#[derive(Serialize, Clone)]
pub struct CaseReport {
    /// "nolock" for k = 0, else "lock1", "lock2", ...
    pub mode: String,
    /// Scene name.
    pub scene: String,
    /// Robot name.
    pub robot: String,
    /// Where the robot came from: "built-in" or "file PATH".
    pub robot_source: String,
    /// Where the scene came from.
    pub scene_source: String,
    /// Lock events.
    pub locks: u32,
    /// n_L.
    pub nl: u32,
    /// n_c.
    pub nc: u32,
    /// docs/MODEL.md section 7's metrics, at top level in the JSON. For
    /// propagation `samples` counts the segment candidates it evaluated.
    #[serde(flatten)]
    pub metrics: Metrics,
    /// Wall time of the computation (s).
    pub elapsed_s: f64,
    /// samples / elapsed_s.
    pub samples_per_s: f64,
    /// Heap the engine held at its peak (bytes).
    pub peak_bytes: usize,
    /// enumerate or propagate.
    pub method: Method,
    /// reference or exact.
    pub collision: CollisionMode,
    /// Whether bodies passing through themselves were dropped (model
    /// section 7a).
    pub self_collision: bool,
    /// Cell size (m).
    pub h_m: f64,
    /// Heading bin (deg).
    pub delta_deg: f64,
    /// Collision sample spacing (m).
    pub spacing_m: f64,
    /// Samples of docs/MODEL.md's full grid for this spec.
    pub grid_samples: f64,
    /// Threads used.
    pub threads: usize,
    /// Propagation: states per layer.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub layer_sizes: Vec<usize>,
    /// Propagation: intermediate grid cell (m) and bin (deg).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dp_grid: Option<(f64, f64)>,
    /// A kept sample deep in the region.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub representative: Option<RepOut>,
    /// The automatic resolution's grids (docs/MODEL.md section 7b), when the grid
    /// was chosen by refinement; `nl`, `nc` and the metrics are its last.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub resolution: Option<Resolution>,
}

/// A robot or scene with where it came from.
pub struct Named<'a, T> {
    /// The value.
    pub value: &'a T,
    /// "built-in" or "file PATH".
    pub source: String,
}

/// Run one case and describe it; warnings about values that defeat a check
/// go to stderr first. With `auto`, `spec`'s grid is the first of a
/// converging refinement (docs/MODEL.md section 7b) and the report is of the last.
pub fn run_case(
    robot: Named<RobotParams>,
    scene: Named<Scene>,
    spec: &WorkspaceSpec,
    opts: &RunOptions,
    auto: Option<&AutoGrid>,
) -> Result<(Computed, CaseReport)> {
    let problem = Problem::new(robot.value, scene.value, spec)?;
    for w in problem.warnings() {
        super::warn(&w);
    }
    let (robot_source, scene_source) = (robot.source, scene.source);
    let (robot, scene) = (robot.value, scene.value);
    let meter = PeakMeter::start();
    let t = Instant::now();
    let (c, spec, resolution, all_samples) = match auto {
        Some(rule) => {
            drop(problem);
            let (c, used, res) = converge(robot, scene, spec, opts, rule)?;
            let all: u64 = res.steps.iter().map(|s| s.samples).sum();
            (c, used, Some(res), all)
        }
        None => {
            let c = compute(&problem, opts)?;
            let n = c.outcome.metrics.samples;
            (c, spec.clone(), None, n)
        }
    };
    let spec = &spec;
    let elapsed = t.elapsed().as_secs_f64();
    let peak = meter.peak_bytes();
    let m = c.outcome.metrics;
    let report = CaseReport {
        mode: if spec.locks == 0 { "nolock".into() } else { format!("lock{}", spec.locks) },
        scene: scene.name.clone(),
        robot: robot.name.clone(),
        robot_source,
        scene_source,
        locks: spec.locks,
        nl: spec.nl,
        nc: spec.nc,
        metrics: m,
        elapsed_s: elapsed,
        samples_per_s: all_samples as f64 / elapsed,
        peak_bytes: peak,
        method: spec.method,
        collision: spec.collision,
        self_collision: spec.self_collision,
        h_m: spec.cell,
        delta_deg: spec.bin_deg,
        spacing_m: spec.spacing,
        grid_samples: c.grid_samples as f64,
        threads: opts.threads(),
        layer_sizes: c.layer_sizes.clone(),
        dp_grid: (spec.method == Method::Propagate).then_some((spec.dp_cell_for(robot.max_length), spec.dp_bin_deg)),
        representative: c.outcome.representative.as_ref().map(|r| RepOut {
            steps: r.steps.clone(),
            x_m: r.tip.x,
            y_m: r.tip.y,
            phi_deg: r.tip.phi.to_degrees(),
            depth_m: r.depth,
        }),
        resolution,
    };
    Ok((c, report))
}

/// The reference grid of a lock count (n_L, n_c): the non-locking robot is
/// a 2D family and sampled finely; with locks the benchmark grid. Also the
/// first grid of an automatic refinement.
pub fn reference_grid(locks: u32) -> (u32, u32) {
    if locks == 0 { (600, 401) } else { (120, 81) }
}

/// The spec of the command line.
fn spec_of(a: &WorkspaceArgs) -> WorkspaceSpec {
    let method = match a.method {
        MethodArg::Enumerate => Method::Enumerate,
        MethodArg::Propagate => Method::Propagate,
        MethodArg::Auto if a.locks <= 1 => Method::Enumerate,
        MethodArg::Auto => Method::Propagate,
    };
    let (nl, nc) = reference_grid(a.locks);
    WorkspaceSpec {
        locks: a.locks,
        nl: a.nl.unwrap_or(nl),
        nc: a.nc.unwrap_or(nc),
        cell: a.h,
        bin_deg: a.delta.to_degrees(),
        spacing: a.spacing,
        collision: match a.collision {
            CollisionArg::Reference => CollisionMode::Reference,
            CollisionArg::Exact => CollisionMode::Exact,
        },
        method,
        dp_cell: a.dp_cell,
        dp_bin_deg: a.dp_bin.to_degrees(),
        self_collision: a.self_collision == OnOff::On,
    }
}

/// A readable summary of one case.
pub fn table(r: &CaseReport) -> String {
    let mut s = format!(
        "workspace of robot {} ({}) in scene {} ({}): {} ({} lock{}), n_L = {}, n_c = {}, {}, {} collision, self-collision {}\n",
        r.robot,
        r.robot_source,
        r.scene,
        r.scene_source,
        r.mode,
        r.locks,
        if r.locks == 1 { "" } else { "s" },
        r.nl,
        r.nc,
        match r.method {
            Method::Enumerate => "every sample".to_string(),
            Method::Propagate => format!(
                "pose-set propagation on {} mm x {} deg",
                short(r.dp_grid.map_or(0.0, |g| g.0 * 1e3)),
                short(r.dp_grid.map_or(0.0, |g| g.1))
            ),
        },
        match r.collision {
            CollisionMode::Reference => format!("reference ({} mm points)", short(r.spacing_m * 1e3)),
            CollisionMode::Exact => "exact".to_string(),
        },
        if r.self_collision { "on" } else { "off" }
    );
    let mut line = |k: &str, v: String| s.push_str(&format!("  {k:<28} {v}\n"));
    if let Some(res) = &r.resolution {
        line("grid", res.summary());
    }
    line("samples", format!("{}", r.metrics.samples));
    line("kept", format!("{}", r.metrics.kept));
    line(&format!("cells ({} mm)", short(r.h_m * 1e3)), format!("{}", r.metrics.cells));
    line("area", format!("{} m^2", short(r.metrics.area_m2)));
    line(&format!("pose bins ({} deg)", short(r.delta_deg)), format!("{}", r.metrics.pose_bins));
    line("mean heading span", format!("{} deg", short(r.metrics.mean_heading_span_deg)));
    line("dexterous cells (>= 90 deg)", format!("{}", r.metrics.dexterous_cells));
    line("time", format!("{} s ({} samples/s, {} threads)", short(r.elapsed_s), short(r.samples_per_s), r.threads));
    line("peak memory", format!("{} MB", short(r.peak_bytes as f64 / 1e6)));
    if !r.layer_sizes.is_empty() {
        line("states per layer", format!("{:?}", r.layer_sizes));
    }
    if let Some(rep) = &r.representative {
        line(
            "deepest tip",
            format!(
                "x = {} mm, y = {} mm, phi = {} deg",
                short(rep.x_m * 1e3),
                short(rep.y_m * 1e3),
                short(rep.phi_deg)
            ),
        );
    }
    s
}

pub fn run(a: WorkspaceArgs) -> Result<()> {
    let (robot, robot_source) = super::load_robot(&a.robot)?;
    let (scene, scene_source) = super::load_scene(&a.scene)?;
    let spec = spec_of(&a);
    if let Some(p) = &a.plot {
        check_plot_path(p)?;
    }
    if let Some(p) = a.json.json.as_deref().filter(|p| p.as_os_str() != "-") {
        crate::output::check_output(p)?;
    }
    super::export::check(&a.export)?;
    let bar = Bar::new(!a.quiet);
    let opts = RunOptions {
        parallel: !a.serial,
        representative: a.plot.is_some(),
        progress: Some(&bar),
        target: None,
        witnesses: 1,
        memory_limit: Some(a.max_memory),
        nearest_only: false,
    };
    // No grid given: an enumeration converges (docs/MODEL.md section 7b); a
    // propagation has its own pose grid and keeps the reference one.
    let auto = (a.nl.is_none() && a.nc.is_none() && spec.method == Method::Enumerate).then(AutoGrid::default);
    let (c, report) = run_case(
        Named { value: &robot, source: robot_source.describe() },
        Named { value: &scene, source: scene_source.describe() },
        &spec,
        &opts,
        auto.as_ref(),
    )?;
    bar.finish();
    if let Some(path) = &a.plot {
        plot_case(path, &robot, &scene, &c, &report)?;
    }
    super::export::write(&a.export, &c.outcome.poses, report.h_m, report.delta_deg)?;
    emit(&a.json, &report, || table(&report))
}

/// Refuse a plot path of an unknown format, or one that is an input,
/// before computing.
pub fn check_plot_path(p: &Path) -> Result<()> {
    match p.extension().and_then(|e| e.to_str()) {
        Some("svg") | Some("png") => crate::output::check_output(p),
        _ => anyhow::bail!("--plot {}: the file name must end in .svg or .png", p.display()),
    }
}

fn plot_case(path: &Path, robot: &RobotParams, scene: &Scene, c: &Computed, r: &CaseReport) -> Result<()> {
    use vine_plot::study::{body, span_grid};
    let grid = span_grid(&c.outcome.poses, r.h_m, r.delta_deg);
    let title = format!("{} in {} (n_L {}, n_c {})", r.mode, r.scene, r.nl, r.nc);
    if scene.obstacles.is_empty() && scene.region == vine_model::Region::All {
        if r.locks == 0 {
            vine_plot::positions(path, &title, &grid)?;
        } else {
            vine_plot::heading_span(path, &title, &grid)?;
        }
    } else {
        let empty = vine_plot::CellGrid::default();
        let label = if r.locks == 0 { "non-locking body" } else { "locking body" };
        let bodies: Vec<vine_plot::Body> = c
            .outcome
            .representative
            .iter()
            .map(|rep| body(label, &rep.arcs, scene.base, 0.002, robot.half_width()))
            .collect();
        let (nolock, lock) = if r.locks == 0 { (&grid, &empty) } else { (&empty, &grid) };
        vine_plot::scene_workspace(path, &title, scene, nolock, lock, &bodies)?;
    }
    eprintln!("wrote {}", path.display());
    Ok(())
}

/// Make sure a folder exists.
pub fn ensure_dir(p: &Path) -> Result<()> {
    std::fs::create_dir_all(p).map_err(|e| anyhow::anyhow!("{}: cannot create directory: {e}", p.display()))
}
