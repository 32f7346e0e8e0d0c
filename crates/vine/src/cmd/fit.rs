//! `vine fit wrinkle|friction|growth|shape` and `vine data synth`.
//!
//! Each fit reads a measurement file (`vine_calib::data`), fits
//! (`vine_calib`), prints a table of estimates with standard errors and 95 %
//! intervals in people's units (or `--json`: every parameter under its
//! robot-file name as `{value, stderr, ci95}` in SI), and on request draws
//! the paper's figure and the residuals and writes a robot file with the
//! fitted values.

use std::path::Path;

use anyhow::{Context, Result, bail};
use serde::Serialize;
use serde_json::{Map, Value, json};
use vine_calib::data::{self, Kind, Table};
use vine_calib::{Estimate, friction, growth, shape, synth, wrinkle};
use vine_model::params::field;
use vine_model::{Point2, RobotParams};
use vine_plot::calib::{Line, Series, ShapePlot, XyPlot};

use crate::args::{DataCommand, FitCommand, FitCommon};
use crate::output::{Table as TextTable, emit, short};

pub fn run(c: FitCommand) -> Result<()> {
    match c {
        FitCommand::Wrinkle { common, fit_r } => fit_wrinkle(&common, fit_r),
        FitCommand::Friction { common } => fit_friction(&common),
        FitCommand::Growth { common } => fit_growth(&common),
        FitCommand::Shape { data, segments, max_segments, plan, robot, plot, json } => {
            fit_shape(&data, &segments, max_segments, plan.as_deref(), &robot, plot.as_deref(), &json)
        }
    }
}

pub fn data(c: DataCommand) -> Result<()> {
    match c {
        DataCommand::Synth { kind, seed, robot, out } => {
            let (p, _) = super::load_robot(&robot)?;
            let s = match kind.as_str() {
                "wrinkle" => synth::wrinkle(&p, seed),
                "friction" => synth::friction(&p, seed),
                "growth" => synth::growth(&p, seed),
                "shape" => synth::shape(seed),
                other => bail!("data synth: kind {other:?} is not one of wrinkle, friction, growth, shape"),
            };
            match out {
                Some(path) => {
                    crate::output::write_file(&path, s.csv().as_bytes())?;
                    crate::outln!("{}: {} synthetic {} rows (seed {seed})", path.display(), s.rows.len(), kind);
                }
                None => crate::out!("{}", s.csv()),
            }
            Ok(())
        }
    }
}

fn read(path: &Path, kind: Kind) -> Result<Table> {
    let t = data::read(path, kind)?;
    crate::output::note_input(path);
    Ok(t)
}

/// A parameter for the JSON: `{value, stderr, ci95}` in SI.
fn param(e: &Estimate) -> Value {
    json!({"value": e.value, "stderr": e.stderr, "ci95": e.ci95})
}

/// One table row: name, value, std. error and interval in `unit` (`k` is
/// the factor from SI to it).
fn row(t: &mut TextTable, name: &str, e: &Estimate, k: f64, unit: &str) {
    let u = |v: f64| if unit.is_empty() { short(v * k) } else { format!("{} {unit}", short(v * k)) };
    t.row(vec![name.into(), u(e.value), u(e.stderr), format!("{} .. {}", short(e.ci95[0] * k), u(e.ci95[1]))]);
}

fn estimates_table() -> TextTable {
    TextTable::new(&["parameter", "value", "std. error", "95 % interval"]).left(&[0])
}

fn source_line(t: &Table, what: &str) -> String {
    format!(
        "{what} fit of {} ({} rows{})",
        t.origin,
        t.rows.len(),
        if t.synthetic() { "; the file says it is synthetic" } else { "" }
    )
}

fn warnings_text(w: &[String]) -> String {
    w.iter().map(|w| format!("  warning: {w}\n")).collect()
}

/// Residuals for the JSON, each with its line in the data file.
fn residuals_json(t: &Table, rows: impl IntoIterator<Item = usize>, res: &[f64]) -> Value {
    Value::Array(rows.into_iter().zip(res).map(|(i, r)| json!({"line": t.rows[i].line, "residual": r})).collect())
}

/// `robot` with `values` (robot-file name, SI) set, as a robot file whose
/// first lines say where the values came from; checked the way `vine robot
/// check` reads it before it is written.
fn write_robot(path: &Path, robot: &RobotParams, what: &str, data: &Path, values: &[(&str, &Estimate)]) -> Result<()> {
    let mut p = robot.clone();
    for (name, e) in values {
        let f = field(name).with_context(|| format!("internal error: no robot field {name}"))?;
        (f.set)(&mut p, e.value);
    }
    p.validate().map_err(|e| anyhow::anyhow!("the fitted values do not make a valid robot: {e}"))?;
    let (y, m, d, ..) = super::utc_now();
    let mut text = format!(
        "# Fitted by `vine fit {what}` from {} on {y:04}-{m:02}-{d:02} (UTC), starting from robot \"{}\":\n",
        data.display(),
        robot.name
    );
    for (name, e) in values {
        let f = field(name).expect("checked above");
        text.push_str(&format!(
            "#   {name} = {} (95 % interval {} .. {})\n",
            f.display(e.value),
            f.display(e.ci95[0]),
            f.display(e.ci95[1])
        ));
    }
    text.push_str(&vine_config::robot_to_toml(&p));
    let origin = path.display().to_string();
    vine_config::parse_robot(&text, &origin)
        .map_err(|e| anyhow::anyhow!("internal error: the robot file written would not read back: {e}"))?;
    crate::output::write_file(path, text.as_bytes())?;
    Ok(())
}

fn plot_xy(plot: &XyPlot, path: &Path) -> Result<()> {
    crate::output::check_output(path)?;
    vine_plot::calib::xy_plot(plot, path)?;
    Ok(())
}

/// Groups of rows by the value of column `col` (exactly equal values),
/// ascending: (value, row indices).
fn groups(t: &Table, col: usize) -> Vec<(f64, Vec<usize>)> {
    let mut out: Vec<(f64, Vec<usize>)> = Vec::new();
    for v in vine_calib::stats::distinct(t.rows.iter().map(|r| r.values[col])) {
        out.push((v, (0..t.rows.len()).filter(|&i| t.rows[i].values[col] == v).collect()));
    }
    out
}

fn fit_wrinkle(a: &FitCommon, fit_r: bool) -> Result<()> {
    let (robot, _) = super::load_robot(&a.robot)?;
    let t = read(&a.data, Kind::Wrinkle)?;
    let pts = wrinkle::points(&t);
    let f = wrinkle::fit(&pts, robot.tendon_offset, fit_r).with_context(|| t.origin.clone())?;
    let mut params = Map::new();
    params.insert("wrinkle.offset".into(), param(&f.offset));
    let mut given = Map::new();
    match &f.tendon_offset {
        Some(r) => {
            params.insert("body.tendon_offset".into(), param(r));
        }
        None => {
            given.insert("body.tendon_offset".into(), json!(f.r));
        }
    }
    let report = json!({
        "kind": "wrinkle",
        "data": t.origin,
        "rows": t.rows.len(),
        "synthetic": t.synthetic(),
        "model": "T = pi r^2 P / 2 - K",
        "parameters": params,
        "given": given,
        "pressures_pa": f.pressures,
        "r_squared": f.fit.r_squared,
        "rms_residual": f.fit.rms(),
        "dof": f.fit.dof,
        "angle_test": f.angle_test,
        "residuals": residuals_json(&t, 0..t.rows.len(), &f.fit.residuals),
        "warnings": f.warnings,
    });
    if let Some(path) = &a.plot {
        let series: Vec<Series> = groups(&t, 0)
            .iter()
            .map(|(p, rows)| Series {
                label: format!("{} kPa", short(p / 1e3)),
                points: rows.iter().map(|&i| (pts[i].angle.to_degrees(), pts[i].tension)).collect(),
            })
            .collect();
        let (lo, hi) = span(pts.iter().map(|p| p.angle.to_degrees()));
        let lines = f
            .pressures
            .iter()
            .enumerate()
            .map(|(g, p)| Line {
                label: None,
                points: vec![(lo, f.tension(*p)), (hi, f.tension(*p))],
                dashed: true,
                group: g,
            })
            .collect();
        plot_xy(
            &XyPlot {
                title: format!(
                    "Tension against bend angle: model (dashed) with K = {} N, r = {} mm",
                    short(f.offset.value),
                    short(f.r * 1e3)
                ),
                x_label: "bend angle (deg)".into(),
                y_label: "tendon tension (N)".into(),
                series,
                lines,
                bands: vec![],
                zero_line: false,
            },
            path,
        )?;
    }
    if let Some(path) = &a.residuals {
        let series = groups(&t, 0)
            .iter()
            .map(|(p, rows)| Series {
                label: format!("{} kPa", short(p / 1e3)),
                points: rows.iter().map(|&i| (pts[i].angle.to_degrees(), f.fit.residuals[i])).collect(),
            })
            .collect();
        plot_xy(&residual_plot("Wrinkle fit residuals", "bend angle (deg)", "residual tension (N)", series), path)?;
    }
    if let Some(path) = &a.write_robot {
        let mut values = vec![("wrinkle.offset", &f.offset)];
        if let Some(r) = &f.tendon_offset {
            values.push(("body.tendon_offset", r));
        }
        write_robot(path, &robot, "wrinkle", &a.data, &values)?;
    }
    emit(&a.json, &report, || {
        let mut tab = estimates_table();
        row(&mut tab, "wrinkle.offset (K)", &f.offset, 1.0, "N");
        match &f.tendon_offset {
            Some(r) => row(&mut tab, "body.tendon_offset (r)", r, 1e3, "mm"),
            None => tab.row(vec![
                "body.tendon_offset (r)".into(),
                format!("{} mm", short(f.r * 1e3)),
                "given".into(),
                String::new(),
            ]),
        }
        let mut s = format!("{}\n", source_line(&t, "wrinkle"));
        s.push_str(&format!(
            "  model T = pi r^2 P / 2 - K at {} pressures ({} .. {} kPa)\n",
            f.pressures.len(),
            short(f.pressures[0] / 1e3),
            short(f.pressures[f.pressures.len() - 1] / 1e3)
        ));
        s.push_str(&indent(&tab.render()));
        s.push_str(&format!(
            "  R^2 {:.4}, RMS residual {} N, {} degrees of freedom\n",
            f.fit.r_squared,
            short(f.fit.rms()),
            f.fit.dof
        ));
        if let Some(at) = &f.angle_test {
            s.push_str(&format!(
                "  angle test: slope {} N per 10 deg (95 % {} .. {}), t = {}, p = {:.3} on {} dof: {}\n",
                short(at.slope.value * 10f64.to_radians()),
                short(at.slope.ci95[0] * 10f64.to_radians()),
                short(at.slope.ci95[1] * 10f64.to_radians()),
                at.t.map_or("unbounded (no scatter)".into(), |t| format!("{t:.2}")),
                at.p_value,
                at.dof,
                if at.independent {
                    "no dependence on the bend angle at the 5 % level (the paper's claim holds)"
                } else {
                    "tension DEPENDS on the bend angle at the 5 % level"
                }
            ));
        }
        s.push_str(&warnings_text(&f.warnings));
        s.push_str(&written(a));
        s
    })
}

fn fit_friction(a: &FitCommon) -> Result<()> {
    let (robot, _) = super::load_robot(&a.robot)?;
    let t = read(&a.data, Kind::Friction)?;
    let pts = friction::points(&t);
    let f = friction::fit(&pts, robot.locking_body_diameter).with_context(|| t.origin.clone())?;
    let mut params = Map::new();
    params.insert("locking.friction_mu".into(), param(&f.mu));
    params.insert("locking.friction_c".into(), param(&f.c));
    if let Some(l) = f.linear() {
        params.insert("locking.curvature_beta".into(), param(&l.beta));
    }
    let forms: Vec<Value> = f
        .curvature
        .iter()
        .map(|c| {
            json!({"form": c.form, "beta": param(&c.beta), "mu": param(&c.mu), "c": param(&c.c),
                   "aic": c.aic, "r_squared": c.fit.r_squared, "rms_residual": c.fit.rms(), "dof": c.fit.dof,
                   "residuals": residuals_json(&t, 0..t.rows.len(), &c.fit.residuals)})
        })
        .collect();
    let report = json!({
        "kind": "friction",
        "data": t.origin,
        "rows": t.rows.len(),
        "synthetic": t.synthetic(),
        "model": "f = pi d_l (mu P_l + C) g(kappa); mu and C from the straight rows, g fitted jointly on every row",
        "parameters": params,
        "given": {"locking.body_diameter": f.body_diameter},
        "curvatures_per_m": f.curvatures,
        "straight": {"rows": f.straight_rows.len(), "r_squared": f.straight.r_squared, "rms_residual": f.straight.rms(),
                     "dof": f.straight.dof, "residuals": residuals_json(&t, f.straight_rows.iter().copied(), &f.straight.residuals)},
        "curvature_forms": forms,
        "preferred_form": f.preferred,
        "warnings": f.warnings,
    });
    let curv = groups(&t, 1);
    if let Some(path) = &a.plot {
        let series: Vec<Series> = curv
            .iter()
            .map(|(k, rows)| Series {
                label: format!("kappa = {} 1/m", short(*k)),
                points: rows.iter().map(|&i| (pts[i].pressure / 1e3, pts[i].force_per_length / 100.0)).collect(),
            })
            .collect();
        let (lo, hi) = span(pts.iter().map(|p| p.pressure));
        let mut lines = vec![Line {
            label: Some(format!(
                "model, kappa = 0 (mu = {}, C = {} N/cm^2)",
                short(f.mu.value),
                short(f.c.value * 1e-4)
            )),
            points: vec![(lo / 1e3, f.straight_model(lo) / 100.0), (hi / 1e3, f.straight_model(hi) / 100.0)],
            dashed: false,
            group: 0,
        }];
        if let Some(l) = f.linear() {
            for (g, (k, _)) in curv.iter().enumerate().filter(|(_, (k, _))| *k != 0.0) {
                let y = |p: f64| {
                    core::f64::consts::PI
                        * f.body_diameter
                        * (l.mu.value * p + l.c.value)
                        * friction::Form::Linear.g(l.beta.value, *k)
                        / 100.0
                };
                lines.push(Line {
                    label: None,
                    points: vec![(lo / 1e3, y(lo)), (hi / 1e3, y(hi))],
                    dashed: true,
                    group: g,
                });
            }
        }
        plot_xy(
            &XyPlot {
                title: format!(
                    "Locking friction per curvature{}",
                    f.linear()
                        .map(|l| format!(" (dashed: beta = {} mm)", short(l.beta.value * 1e3)))
                        .unwrap_or_default()
                ),
                x_label: "locking pressure (kPa)".into(),
                y_label: "force per length (N/cm)".into(),
                series,
                lines,
                bands: vec![],
                zero_line: false,
            },
            path,
        )?;
    }
    if let Some(path) = &a.residuals {
        // The joint linear-form fit covers every row; without curved rows,
        // the straight fit.
        let (res, rows): (Vec<f64>, Vec<usize>) = match f.linear() {
            Some(l) => (l.fit.residuals.clone(), (0..pts.len()).collect()),
            None => (f.straight.residuals.clone(), f.straight_rows.clone()),
        };
        let series = curv
            .iter()
            .map(|(k, idx)| Series {
                label: format!("kappa = {} 1/m", short(*k)),
                points: rows
                    .iter()
                    .zip(&res)
                    .filter(|(i, _)| idx.contains(i))
                    .map(|(&i, r)| (pts[i].pressure / 1e3, r / 100.0))
                    .collect(),
            })
            .filter(|s: &Series| !s.points.is_empty())
            .collect();
        plot_xy(
            &residual_plot(
                "Friction fit residuals",
                "locking pressure (kPa)",
                "residual force per length (N/cm)",
                series,
            ),
            path,
        )?;
    }
    if let Some(path) = &a.write_robot {
        let mut values = vec![("locking.friction_mu", &f.mu), ("locking.friction_c", &f.c)];
        if let Some(l) = f.linear() {
            values.push(("locking.curvature_beta", &l.beta));
        }
        write_robot(path, &robot, "friction", &a.data, &values)?;
    }
    emit(&a.json, &report, || {
        let mut tab = estimates_table();
        row(&mut tab, "locking.friction_mu", &f.mu, 1.0, "");
        row(&mut tab, "locking.friction_c (C)", &f.c, 1e-4, "N/cm^2");
        if let Some(l) = f.linear() {
            row(&mut tab, "locking.curvature_beta", &l.beta, 1e3, "mm");
        }
        let mut s = format!("{}\n", source_line(&t, "friction"));
        s.push_str(&format!(
            "  straight guides: f = pi d_l (mu P_l + C), d_l = {} mm, {} rows, R^2 {:.4}, RMS residual {} N/cm\n",
            short(f.body_diameter * 1e3),
            f.straight_rows.len(),
            f.straight.r_squared,
            short(f.straight.rms() / 100.0)
        ));
        s.push_str(&indent(&tab.render()));
        for c in &f.curvature {
            s.push_str(&format!(
                "  g(kappa) {}: beta {} mm (95 % {} .. {}), AIC {:.1}, R^2 {:.4}{}\n",
                match c.form {
                    friction::Form::Linear => "= max(0, 1 - beta kappa)",
                    friction::Form::Exponential => "= exp(-beta kappa)",
                },
                short(c.beta.value * 1e3),
                short(c.beta.ci95[0] * 1e3),
                short(c.beta.ci95[1] * 1e3),
                c.aic,
                c.fit.r_squared,
                if Some(c.form) == f.preferred { "  <- preferred (lower AIC)" } else { "" }
            ));
        }
        s.push_str(&warnings_text(&f.warnings));
        s.push_str(&written(a));
        s
    })
}

fn fit_growth(a: &FitCommon) -> Result<()> {
    let (robot, _) = super::load_robot(&a.robot)?;
    let t = read(&a.data, Kind::Growth)?;
    let pts = growth::points(&t);
    let f = growth::fit(&pts).with_context(|| t.origin.clone())?;
    let report = json!({
        "kind": "growth",
        "data": t.origin,
        "rows": t.rows.len(),
        "synthetic": t.synthetic(),
        "model": "v = G max(0, P - P_g)",
        "parameters": {"growth.threshold_pressure": param(&f.threshold), "growth.rate": param(&f.gain)},
        "r_squared": f.fit.r_squared,
        "rms_residual": f.fit.rms(),
        "dof": f.fit.dof,
        "residuals": residuals_json(&t, 0..t.rows.len(), &f.fit.residuals),
        "warnings": f.warnings,
    });
    if let Some(path) = &a.plot {
        let (lo, hi) = span(pts.iter().map(|p| p.pressure));
        let pg = f.threshold.value.clamp(lo, hi);
        plot_xy(
            &XyPlot {
                title: format!(
                    "Growth: P_g = {} kPa (shaded: 95 % interval), G = {} mm/s/kPa",
                    short(f.threshold.value / 1e3),
                    short(f.gain.value * 1e6)
                ),
                x_label: "body pressure (kPa)".into(),
                y_label: "growth rate (mm/s)".into(),
                series: vec![Series {
                    label: "measured".into(),
                    points: pts.iter().map(|p| (p.pressure / 1e3, p.rate * 1e3)).collect(),
                }],
                lines: vec![Line {
                    label: Some("model".into()),
                    points: vec![
                        (lo / 1e3, f.rate(lo) * 1e3),
                        (pg / 1e3, f.rate(pg) * 1e3),
                        (hi / 1e3, f.rate(hi) * 1e3),
                    ],
                    dashed: true,
                    group: usize::MAX,
                }],
                bands: vec![(f.threshold.ci95[0] / 1e3, f.threshold.ci95[1] / 1e3)],
                zero_line: false,
            },
            path,
        )?;
    }
    if let Some(path) = &a.residuals {
        let series = vec![Series {
            label: "residual".into(),
            points: pts.iter().zip(&f.fit.residuals).map(|(p, r)| (p.pressure / 1e3, r * 1e3)).collect(),
        }];
        plot_xy(&residual_plot("Growth fit residuals", "body pressure (kPa)", "residual rate (mm/s)", series), path)?;
    }
    if let Some(path) = &a.write_robot {
        write_robot(
            path,
            &robot,
            "growth",
            &a.data,
            &[("growth.threshold_pressure", &f.threshold), ("growth.rate", &f.gain)],
        )?;
    }
    emit(&a.json, &report, || {
        let mut tab = estimates_table();
        row(&mut tab, "growth.threshold_pressure (P_g)", &f.threshold, 1e-3, "kPa");
        row(&mut tab, "growth.rate (G)", &f.gain, 1e6, "mm/s/kPa");
        let mut s = format!("{}\n  model v = G max(0, P - P_g)\n", source_line(&t, "growth"));
        s.push_str(&indent(&tab.render()));
        s.push_str(&format!(
            "  R^2 {:.4}, RMS residual {} mm/s, {} degrees of freedom\n",
            f.fit.r_squared,
            short(f.fit.rms() * 1e3),
            f.fit.dof
        ));
        s.push_str(&warnings_text(&f.warnings));
        s.push_str(&written(a));
        s
    })
}

/// Most segments a shape fit takes (a body of more constant-curvature
/// pieces than this is not what the model describes).
const MAX_SEGMENTS: usize = 8;

/// What the segment option means.
fn segments_of(text: &str, max: usize) -> Result<shape::Segments> {
    if !(1..=MAX_SEGMENTS).contains(&max) {
        bail!("--max-segments: {max} is not allowed; give 1 to {}", MAX_SEGMENTS);
    }
    if text == "auto" {
        return Ok(shape::Segments::Auto { max });
    }
    match text.parse::<usize>() {
        Ok(n) if (1..=MAX_SEGMENTS).contains(&n) => Ok(shape::Segments::Count(n)),
        _ => bail!("--segments: {text:?} is not allowed; give a count from 1 to {} or auto", MAX_SEGMENTS),
    }
}

#[derive(Serialize)]
struct FrameReport {
    frame: u64,
    markers: usize,
    segments: Vec<Value>,
    rms_mm: f64,
    tip_error_mm: f64,
    r_squared: f64,
    criterion_bic: Vec<(usize, f64)>,
    plan: Option<Value>,
    warnings: Vec<String>,
}

fn fit_shape(
    path: &Path,
    segments: &str,
    max: usize,
    plan: Option<&Path>,
    robot: &str,
    plot: Option<&Path>,
    json_arg: &crate::args::JsonArg,
) -> Result<()> {
    let choice = segments_of(segments, max)?;
    let t = read(path, Kind::Shape)?;
    let predicted = match plan {
        Some(p) => {
            let (params, _) = super::load_robot(robot)?;
            let file = vine_host::plan_file::PlanFile::read(p)?;
            crate::output::note_input(p);
            let last = file
                .steps
                .last()
                .with_context(|| format!("{}: the plan has no steps (reachable: {})", p.display(), file.reachable))?;
            Some(vine_host::plan_file::arcs(&last.segments(), params.tendon_offset))
        }
        None => None,
    };
    // Frames in the order they first appear, markers in file order.
    let mut frames: Vec<(u64, Vec<Point2>)> = Vec::new();
    let mut at: std::collections::HashMap<u64, usize> = std::collections::HashMap::new();
    for r in &t.rows {
        let f = r.values[0] as u64;
        let i = *at.entry(f).or_insert_with(|| {
            frames.push((f, Vec::new()));
            frames.len() - 1
        });
        frames[i].1.push(Point2 { x: r.values[1], y: r.values[2] });
    }
    // Frames are independent: fitted in parallel, reported in file order
    // (the first failing frame's error, in that order, is the one shown).
    let fits: Vec<Result<shape::ShapeFit>> = {
        use rayon::prelude::*;
        frames
            .par_iter()
            .map(|(frame, markers)| {
                shape::fit_shape(markers, choice).with_context(|| format!("{} frame {frame}", t.origin))
            })
            .collect()
    };
    let mut reports = Vec::new();
    let mut last_fit = None;
    for ((frame, markers), fit) in frames.iter().zip(fits) {
        let fit = fit?;
        let cmp = predicted.as_ref().map(|arcs| shape::compare(markers, arcs));
        reports.push(FrameReport {
            frame: *frame,
            markers: markers.len(),
            segments: fit
                .segments
                .iter()
                .zip(&fit.arcs)
                .map(|(s, a)| json!({"curvature_per_m": param(&s.curvature), "length_m": param(&s.length), "bend_deg": a.bend.to_degrees()}))
                .collect(),
            rms_mm: fit.rms * 1e3,
            tip_error_mm: fit.tip_error * 1e3,
            r_squared: fit.r_squared,
            criterion_bic: fit.criterion.clone(),
            plan: cmp.as_ref().map(|c| json!({"rms_mm": c.rms * 1e3, "max_mm": c.max * 1e3, "tip_error_mm": c.tip_error * 1e3})),
            warnings: fit.warnings.clone(),
        });
        last_fit = Some((markers.clone(), fit, cmp));
    }
    let (markers, fit, cmp) = last_fit.expect("a table has rows, so a frame");
    if let Some(out) = plot {
        let polyline = |arcs: &[vine_model::Arc]| -> Vec<(f64, f64)> {
            vine_host::log::body_points(vine_model::Pose::BASE, arcs)
                .into_iter()
                .map(|(x, y)| (x * 1e3, y * 1e3))
                .collect()
        };
        let mut curves = vec![(format!("fit ({} segments)", fit.arcs.len()), polyline(&fit.arcs))];
        if let Some(arcs) = &predicted {
            curves.push(("plan".into(), polyline(arcs)));
        }
        let joints =
            vine_model::kinematics::joint_poses(&fit.arcs).iter().skip(1).map(|p| (p.x * 1e3, p.y * 1e3)).collect();
        crate::output::check_output(out)?;
        vine_plot::calib::shape_plot(
            &ShapePlot {
                title: format!(
                    "Markers (frame {}) and fit: RMS {} mm, tip error {} mm",
                    frames.last().map_or(0, |f| f.0),
                    short(fit.rms * 1e3),
                    short(fit.tip_error * 1e3)
                ),
                markers: markers.iter().map(|m| (m.x * 1e3, m.y * 1e3)).collect(),
                curves,
                joints,
            },
            out,
        )?;
    }
    let report = json!({"kind": "shape", "data": t.origin, "frames": reports, "synthetic": t.synthetic()});
    emit(json_arg, &report, || {
        let mut s = format!(
            "shape fit of {} ({} markers in {} frame{}{})\n",
            t.origin,
            t.rows.len(),
            frames.len(),
            if frames.len() == 1 { "" } else { "s" },
            if t.synthetic() { "; the file says it is synthetic" } else { "" }
        );
        if frames.len() > 1 {
            let mut tab =
                TextTable::new(&["frame", "markers", "segments", "RMS (mm)", "tip error (mm)", "plan RMS (mm)"]);
            for r in &reports {
                tab.row(vec![
                    r.frame.to_string(),
                    r.markers.to_string(),
                    r.segments.len().to_string(),
                    short(r.rms_mm),
                    short(r.tip_error_mm),
                    r.plan.as_ref().map_or("-".into(), |p| short(p["rms_mm"].as_f64().unwrap_or(0.0))),
                ]);
            }
            s.push_str(&indent(&tab.render()));
            s.push_str(&format!("  last frame ({}):\n", frames.last().map_or(0, |f| f.0)));
        }
        let mut tab = TextTable::new(&[
            "segment",
            "curvature (1/m)",
            "95 % interval",
            "length (mm)",
            "95 % interval",
            "bend (deg)",
        ]);
        for (i, (seg, arc)) in fit.segments.iter().zip(&fit.arcs).enumerate() {
            tab.row(vec![
                (i + 1).to_string(),
                short(seg.curvature.value),
                format!("{} .. {}", short(seg.curvature.ci95[0]), short(seg.curvature.ci95[1])),
                short(seg.length.value * 1e3),
                format!("{} .. {}", short(seg.length.ci95[0] * 1e3), short(seg.length.ci95[1] * 1e3)),
                short(arc.bend.to_degrees()),
            ]);
        }
        s.push_str(&indent(&tab.render()));
        s.push_str(&format!(
            "  {} segments{}: RMS distance {} mm, tip error {} mm\n",
            fit.arcs.len(),
            if fit.criterion.len() > 1 { " (chosen by BIC)" } else { "" },
            short(fit.rms * 1e3),
            short(fit.tip_error * 1e3)
        ));
        if let Some(c) = &cmp {
            s.push_str(&format!(
                "  against the plan: RMS distance {} mm, largest {} mm, tip error {} mm\n",
                short(c.rms * 1e3),
                short(c.max * 1e3),
                short(c.tip_error * 1e3)
            ));
        }
        s.push_str(&warnings_text(&fit.warnings));
        if let Some(out) = plot {
            s.push_str(&format!("  figure: {}\n", out.display()));
        }
        s
    })
}

fn residual_plot(title: &str, x: &str, y: &str, series: Vec<Series>) -> XyPlot {
    XyPlot {
        title: title.into(),
        x_label: x.into(),
        y_label: y.into(),
        series,
        lines: vec![],
        bands: vec![],
        zero_line: true,
    }
}

fn span(v: impl Iterator<Item = f64>) -> (f64, f64) {
    v.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| (a.min(x), b.max(x)))
}

fn indent(text: &str) -> String {
    text.lines().map(|l| format!("  {l}\n")).collect()
}

fn written(a: &FitCommon) -> String {
    let mut s = String::new();
    for (what, p) in [("figure", &a.plot), ("residuals", &a.residuals), ("robot file", &a.write_robot)] {
        if let Some(p) = p {
            s.push_str(&format!("  {what}: {}\n", p.display()));
        }
    }
    s
}
