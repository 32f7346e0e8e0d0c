//! `vine fit wrinkle|friction|growth|shape` and `vine data synth`.
//!
//! Each fit reads a measurement file (`vine_calib::data`), fits
//! (`vine_calib`), prints a table of estimates with standard errors and 95 %
//! intervals in people's units (or `--json`: every parameter under its
//! robot-file name as `{value, stderr, ci95}` in SI, with every residual and
//! its line), and on request draws the paper's figure and the residuals and
//! writes a robot file with the fitted values.
//!
//! # Memory
//!
//! Before the file is read, its size (from its metadata) must fit
//! `--max-memory` with the fixed part; before a row is parsed, the memory
//! the run will hold is estimated from the file's text (its size and its
//! data lines, counted without allocating) and refused over `--max-memory`,
//! the way the workspace engine refuses a grid: the text, [`vine_calib::fit_bytes_per_row`] for
//! the rows and the fit, and with `--json` the report's per-row lists (the
//! residuals with their lines, the distinct pressures or curvatures) with
//! their JSON text. Only `--json` builds those lists; the table, the
//! figures and the robot file need none. A figure draws at most
//! [`DRAWN`] rows (every k-th, said in its title) in at most [`SERIES`]
//! series, so it costs the same for a million rows as for twenty thousand.
//! The JSON gives the estimate and the heap measured at its peak while
//! reading and fitting (`memory.estimated_bytes`, `memory.peak_bytes`).
//!
//! # Shapes
//!
//! A frame may have at most [`vine_calib::shape::MAX_MARKERS`] markers. The
//! work of a shape file is estimated before the first fit (marker
//! evaluations, [`vine_calib::shape::evaluations`]); above about
//! [`WARN_SECONDS`] s a warning on stderr gives the estimate, and a
//! progress bar shows on a terminal while the frames are fitted.

use std::path::Path;

use anyhow::{Context, Result, bail};
use serde::Serialize;
use serde_json::{Value, json};
use vine_calib::data::{self, Kind, Table};
use vine_calib::{Estimate, friction, growth, shape, synth, wrinkle};
use vine_model::params::field;
use vine_model::units::{bytes_text, number_text};
use vine_model::{Point2, RobotParams};
use vine_plot::calib::{Line, Series, ShapePlot, XyPlot};

use crate::alloc::PeakMeter;
use crate::args::{DataCommand, FitCommand, FitCommon};
use crate::output::{Table as TextTable, emit, short};

/// Most rows a figure draws (every k-th row beyond).
pub const DRAWN: usize = 20_000;

/// Most series (groups of equal pressure or curvature) a figure draws;
/// more distinct values are drawn as this many ranges.
pub const SERIES: usize = 8;

/// A shape file estimated to take longer than this (s, on one core) is
/// announced on stderr with its estimate.
pub const WARN_SECONDS: f64 = 10.0;

/// Seconds per marker evaluation used for the announcement: the rate
/// measured on a 2021 desktop core (`vine bench fit`), rounded up.
const SECONDS_PER_MARKER_EVALUATION: f64 = 0.3e-6;

/// Bytes of pretty JSON an entry of a per-row list takes at most: a
/// residual `{"line": L, "residual": R}` nested four deep, an 8-digit line
/// (a file of 64 MiB has fewer than 10^8 lines) and a 24-character number.
const JSON_ENTRY_BYTES: u64 = 96;

/// What every fit holds whatever its size: the CSV reader's buffers, the
/// robot, the solver's fixed state, the report's fixed parts.
const FIXED_BYTES: u64 = 1 << 20;

/// Heap an entry of a per-row list takes while the report is built and
/// serialised: the entry (16 bytes) and its text, which the serialiser's
/// buffer may hold twice over as it grows.
const JSON_BYTES_PER_ENTRY: u64 = 16 + 2 * JSON_ENTRY_BYTES;

pub fn run(c: FitCommand) -> Result<()> {
    match c {
        FitCommand::Wrinkle { common, fit_r } => fit_wrinkle(&common, fit_r),
        FitCommand::Friction { common } => fit_friction(&common),
        FitCommand::Growth { common } => fit_growth(&common),
        FitCommand::Shape { data, segments, max_segments, plan, robot, plot, json, max_memory } => {
            fit_shape(&data, &segments, max_segments, plan.as_deref(), &robot, plot.as_deref(), &json, max_memory)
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
                other => bail!(
                    "data synth: kind {} is not one of wrinkle, friction, growth, shape",
                    vine_model::error::Quoted(other)
                ),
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

/// What a fit of a file will hold at its peak, by part (bytes).
struct Need {
    text: u64,
    rows: u64,
    per_row: u64,
    /// Entries of the report's per-row lists (with --json).
    entries: u64,
    /// Further parts: what, bytes.
    more: Vec<(String, u64)>,
}

impl Need {
    fn fit(&self) -> u64 {
        let base = FIXED_BYTES.saturating_add(self.text).saturating_add(self.rows.saturating_mul(self.per_row));
        self.more.iter().fold(base, |a, (_, b)| a.saturating_add(*b))
    }

    fn json(&self) -> u64 {
        self.entries.saturating_mul(JSON_BYTES_PER_ENTRY)
    }

    fn total(&self) -> u64 {
        self.fit().saturating_add(self.json())
    }
}

/// Refuse a run whose estimate exceeds the limit, naming the parts.
fn check_memory(origin: &str, what: &str, need: &Need, limit: u64) -> Result<()> {
    let total = need.total();
    if total <= limit {
        return Ok(());
    }
    let b = |v: u64| bytes_text(v as u128);
    let mut parts = vec![
        format!("{} fixed", b(FIXED_BYTES)),
        format!("{} of text", b(need.text)),
        format!("{} for the rows and the fit at {} B a row", b(need.rows.saturating_mul(need.per_row)), need.per_row),
    ];
    parts.extend(need.more.iter().map(|(w, v)| format!("{} for {w}", b(*v))));
    if need.entries > 0 {
        parts.push(format!("{} for --json's per-row lists", b(need.json())));
    }
    bail!(
        "{}: {what} of up to {} rows needs about {} ({}); the memory limit is {} (--max-memory): raise it{}",
        vine_model::error::Clean(origin),
        need.rows,
        b(total),
        parts.join(", "),
        b(limit),
        if need.entries > 0 { ", or leave out --json" } else { "" }
    )
}

/// The text of a measurement file, its data rows bounded, and the memory
/// its fit needs checked against `limit` before any row is made.
struct Input {
    text: String,
    origin: String,
    rows: u64,
}

/// Read the measurement file at `path` for `what` ("a growth fit"): first
/// its size against `limit` (the text alone must fit, before a byte is
/// read), then the text by the reader's rules.
fn open(path: &Path, what: &str, limit: u64) -> Result<Input> {
    if let Ok(meta) = std::fs::metadata(path)
        && meta.is_file()
    {
        let need = Need { text: meta.len(), rows: 0, per_row: 0, entries: 0, more: Vec::new() };
        if need.total() > limit {
            bail!(
                "{}: {what} needs at least {} to hold the file ({} of text and {} fixed); the memory limit is {} (--max-memory): raise it",
                vine_model::error::Clean(&path.display().to_string()),
                bytes_text(need.total() as u128),
                bytes_text(meta.len() as u128),
                bytes_text(FIXED_BYTES as u128),
                bytes_text(limit as u128)
            );
        }
    }
    let text = data::read_text(path)?;
    crate::output::note_input(path);
    let rows = data::row_bound(&text) as u64;
    Ok(Input { origin: path.display().to_string(), rows, text })
}

impl Input {
    fn need(&self, per_row: u64, entries_per_row: u64) -> Need {
        Need {
            text: self.text.len() as u64,
            rows: self.rows,
            per_row,
            entries: self.rows * entries_per_row,
            more: Vec::new(),
        }
    }

    fn parse(self, kind: Kind) -> Result<Table> {
        Ok(data::parse(&self.text, &self.origin, kind)?)
    }
}

/// Memory as the JSON reports it.
#[derive(Serialize)]
struct MemoryReport {
    /// The estimate checked against --max-memory (bytes).
    estimated_bytes: u64,
    /// Of it, reading and fitting (bytes).
    estimated_fit_bytes: u64,
    /// The heap held at its peak while reading and fitting (bytes; the
    /// report itself not counted).
    peak_bytes: usize,
    /// The limit (bytes).
    limit_bytes: u64,
}

impl MemoryReport {
    fn new(need: &Need, meter: &PeakMeter, limit: u64) -> Self {
        MemoryReport {
            estimated_bytes: need.total(),
            estimated_fit_bytes: need.fit(),
            peak_bytes: meter.peak_bytes(),
            limit_bytes: limit,
        }
    }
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

/// A residual with its line in the data file.
#[derive(Serialize)]
struct Residual {
    line: u64,
    residual: f64,
}

/// Residuals for the JSON, each with its line in the data file.
fn residuals(t: &Table, rows: impl IntoIterator<Item = usize>, res: &[f64]) -> Vec<Residual> {
    rows.into_iter().zip(res).map(|(i, r)| Residual { line: t.rows[i].line, residual: *r }).collect()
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

/// The rows a figure draws: all, or every k-th when there are more than
/// [`DRAWN`]; and the note its title gets then.
fn drawn(n: usize) -> (Vec<usize>, String) {
    if n <= DRAWN {
        return ((0..n).collect(), String::new());
    }
    let k = n.div_ceil(DRAWN);
    ((0..n).step_by(k).collect(), format!(" (one row in {k} of {n} drawn)"))
}

/// A series of a figure: its label, a value standing for it (the value,
/// or a range's mean) and its rows.
struct Group {
    label: String,
    value: f64,
    rows: Vec<usize>,
}

/// `rows` grouped by `value` (exactly equal values), ascending; more than
/// [`SERIES`] distinct values are merged into [`SERIES`] ranges of about
/// equal rows (equal values never split), labelled "lo .. hi".
fn groups(rows: &[usize], value: impl Fn(usize) -> f64, label: impl Fn(f64) -> String) -> Vec<Group> {
    let mut sorted = rows.to_vec();
    sorted.sort_by(|&a, &b| value(a).total_cmp(&value(b)).then(a.cmp(&b)));
    // Runs of equal values.
    let mut runs: Vec<(f64, Vec<usize>)> = Vec::new();
    for i in sorted {
        match runs.last_mut() {
            Some((v, r)) if *v == value(i) => r.push(i),
            _ => runs.push((value(i), vec![i])),
        }
    }
    if runs.len() <= SERIES {
        return runs
            .into_iter()
            .map(|(v, mut r)| {
                r.sort_unstable();
                Group { label: label(v), value: v, rows: r }
            })
            .collect();
    }
    let per = rows.len().div_ceil(SERIES);
    let mut out: Vec<Group> = Vec::new();
    let mut current: Vec<(f64, Vec<usize>)> = Vec::new();
    let mut count = 0;
    let flush = |current: &mut Vec<(f64, Vec<usize>)>, out: &mut Vec<Group>| {
        let (lo, hi) = (current[0].0, current[current.len() - 1].0);
        let mut r: Vec<usize> = current.drain(..).flat_map(|(_, r)| r).collect();
        let value = r.iter().map(|&i| value(i)).sum::<f64>() / r.len() as f64;
        r.sort_unstable();
        out.push(Group { label: format!("{} .. {}", label(lo), label(hi)), value, rows: r });
    };
    for run in runs {
        count += run.1.len();
        current.push(run);
        if count >= per {
            flush(&mut current, &mut out);
            count = 0;
        }
    }
    if !current.is_empty() {
        flush(&mut current, &mut out);
    }
    out
}

fn fit_wrinkle(a: &FitCommon, fit_r: bool) -> Result<()> {
    let meter = PeakMeter::start();
    let (robot, _) = super::load_robot(&a.robot)?;
    let input = open(&a.data, "a wrinkle fit", a.max_memory)?;
    let json_wanted = a.json.json.is_some();
    // Per row: a residual; then each distinct pressure.
    let mut need = input.need(vine_calib::fit_bytes_per_row(Kind::Wrinkle), if json_wanted { 1 } else { 0 });
    check_memory(&input.origin, "a wrinkle fit", &need, a.max_memory)?;
    let t = input.parse(Kind::Wrinkle)?;
    let pts = wrinkle::points(&t);
    let f = wrinkle::fit(&pts, robot.tendon_offset, fit_r).with_context(|| t.origin.clone())?;
    if json_wanted {
        need.entries += f.pressures.len() as u64;
        check_memory(&t.origin, "a wrinkle fit", &need, a.max_memory)?;
    }
    let memory = MemoryReport::new(&need, &meter, a.max_memory);
    let report = json_wanted.then(|| {
        let mut params = serde_json::Map::new();
        params.insert("wrinkle.offset".into(), param(&f.offset));
        let mut given = serde_json::Map::new();
        match &f.tendon_offset {
            Some(r) => {
                params.insert("body.tendon_offset".into(), param(r));
            }
            None => {
                given.insert("body.tendon_offset".into(), json!(f.r));
            }
        }
        WrinkleReport {
            kind: "wrinkle",
            data: &t.origin,
            rows: t.rows.len(),
            synthetic: t.synthetic(),
            model: "T = pi r^2 P / 2 - K",
            parameters: Value::Object(params),
            given: Value::Object(given),
            pressures_pa: &f.pressures,
            r_squared: f.fit.r_squared,
            rms_residual: f.fit.rms(),
            dof: f.fit.dof,
            angle_test: f.angle_test,
            residuals: residuals(&t, 0..t.rows.len(), &f.fit.residuals),
            warnings: &f.warnings,
            memory,
        }
    });
    let (shown, note) = drawn(pts.len());
    let by_pressure = || groups(&shown, |i| pts[i].pressure, |p| format!("{} kPa", short(p / 1e3)));
    if let Some(path) = &a.plot {
        let gs = by_pressure();
        let series: Vec<Series> = gs
            .iter()
            .map(|g| Series {
                label: g.label.clone(),
                points: g.rows.iter().map(|&i| (pts[i].angle.to_degrees(), pts[i].tension)).collect(),
            })
            .collect();
        let (lo, hi) = span(shown.iter().map(|&i| pts[i].angle.to_degrees()));
        let lines = gs
            .iter()
            .enumerate()
            .map(|(g, grp)| Line {
                label: None,
                points: vec![(lo, f.tension(grp.value)), (hi, f.tension(grp.value))],
                dashed: true,
                group: g,
            })
            .collect();
        plot_xy(
            &XyPlot {
                title: format!(
                    "Tension against bend angle: model (dashed) with K = {} N, r = {} mm{note}",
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
        let series = by_pressure()
            .iter()
            .map(|g| Series {
                label: g.label.clone(),
                points: g.rows.iter().map(|&i| (pts[i].angle.to_degrees(), f.fit.residuals[i])).collect(),
            })
            .collect();
        plot_xy(
            &residual_plot(&format!("Wrinkle fit residuals{note}"), "bend angle (deg)", "residual tension (N)", series),
            path,
        )?;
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
                at.t.map_or("unbounded (no scatter)".into(), short),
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
        s.push_str(&written(a, &note));
        s
    })
}

#[derive(Serialize)]
struct WrinkleReport<'a> {
    kind: &'static str,
    data: &'a str,
    rows: usize,
    synthetic: bool,
    model: &'static str,
    parameters: Value,
    given: Value,
    pressures_pa: &'a [f64],
    r_squared: f64,
    rms_residual: f64,
    dof: usize,
    angle_test: Option<wrinkle::AngleTest>,
    residuals: Vec<Residual>,
    warnings: &'a [String],
    memory: MemoryReport,
}

#[derive(Serialize)]
struct FrictionReport<'a> {
    kind: &'static str,
    data: &'a str,
    rows: usize,
    synthetic: bool,
    model: &'static str,
    parameters: Value,
    given: Value,
    curvatures_per_m: &'a [f64],
    straight: StraightReport,
    curvature_forms: Vec<FormReport>,
    preferred_form: Option<friction::Form>,
    warnings: &'a [String],
    memory: MemoryReport,
}

#[derive(Serialize)]
struct StraightReport {
    rows: usize,
    r_squared: f64,
    rms_residual: f64,
    dof: usize,
    residuals: Vec<Residual>,
}

#[derive(Serialize)]
struct FormReport {
    form: friction::Form,
    beta: Value,
    mu: Value,
    c: Value,
    aic: f64,
    r_squared: f64,
    rms_residual: f64,
    dof: usize,
    residuals: Vec<Residual>,
}

fn fit_friction(a: &FitCommon) -> Result<()> {
    let meter = PeakMeter::start();
    let (robot, _) = super::load_robot(&a.robot)?;
    let input = open(&a.data, "a friction fit", a.max_memory)?;
    let json_wanted = a.json.json.is_some();
    // Per row: residuals of the straight fit and of both forms; then
    // each distinct curvature, and the residuals as counted.
    let mut need = input.need(vine_calib::fit_bytes_per_row(Kind::Friction), if json_wanted { 3 } else { 0 });
    check_memory(&input.origin, "a friction fit", &need, a.max_memory)?;
    let t = input.parse(Kind::Friction)?;
    let pts = friction::points(&t);
    let f = friction::fit(&pts, robot.locking_body_diameter).with_context(|| t.origin.clone())?;
    if json_wanted {
        need.entries = (f.straight_rows.len() + f.curvature.len() * t.rows.len() + f.curvatures.len()) as u64;
        check_memory(&t.origin, "a friction fit", &need, a.max_memory)?;
    }
    let memory = MemoryReport::new(&need, &meter, a.max_memory);
    let report = json_wanted.then(|| {
        let mut params = serde_json::Map::new();
        params.insert("locking.friction_mu".into(), param(&f.mu));
        params.insert("locking.friction_c".into(), param(&f.c));
        if let Some(l) = f.linear() {
            params.insert("locking.curvature_beta".into(), param(&l.beta));
        }
        FrictionReport {
            kind: "friction",
            data: &t.origin,
            rows: t.rows.len(),
            synthetic: t.synthetic(),
            model: "f = pi d_l (mu P_l + C) g(kappa); mu and C from the straight rows, g fitted jointly on every row",
            parameters: Value::Object(params),
            given: json!({"locking.body_diameter": f.body_diameter}),
            curvatures_per_m: &f.curvatures,
            straight: StraightReport {
                rows: f.straight_rows.len(),
                r_squared: f.straight.r_squared,
                rms_residual: f.straight.rms(),
                dof: f.straight.dof,
                residuals: residuals(&t, f.straight_rows.iter().copied(), &f.straight.residuals),
            },
            curvature_forms: f
                .curvature
                .iter()
                .map(|c| FormReport {
                    form: c.form,
                    beta: param(&c.beta),
                    mu: param(&c.mu),
                    c: param(&c.c),
                    aic: c.aic,
                    r_squared: c.fit.r_squared,
                    rms_residual: c.fit.rms(),
                    dof: c.fit.dof,
                    residuals: residuals(&t, 0..t.rows.len(), &c.fit.residuals),
                })
                .collect(),
            preferred_form: f.preferred,
            warnings: &f.warnings,
            memory,
        }
    });
    let (shown, note) = drawn(pts.len());
    let by_curvature = || groups(&shown, |i| pts[i].curvature, |k| format!("kappa = {} 1/m", short(k)));
    if let Some(path) = &a.plot {
        let gs = by_curvature();
        let series: Vec<Series> = gs
            .iter()
            .map(|g| Series {
                label: g.label.clone(),
                points: g.rows.iter().map(|&i| (pts[i].pressure / 1e3, pts[i].force_per_length / 100.0)).collect(),
            })
            .collect();
        let (lo, hi) = span(shown.iter().map(|&i| pts[i].pressure));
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
            for (g, grp) in gs.iter().enumerate().filter(|(_, g)| g.value != 0.0) {
                let y = |p: f64| {
                    core::f64::consts::PI
                        * f.body_diameter
                        * (l.mu.value * p + l.c.value)
                        * friction::Form::Linear.g(l.beta.value, grp.value)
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
                    "Locking friction per curvature{}{note}",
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
        // the straight fit (whose residuals are in the straight rows'
        // order).
        let residual_of = |i: usize| -> Option<f64> {
            match f.linear() {
                Some(l) => Some(l.fit.residuals[i]),
                None => f.straight_rows.binary_search(&i).ok().map(|k| f.straight.residuals[k]),
            }
        };
        let series = by_curvature()
            .iter()
            .map(|g| Series {
                label: g.label.clone(),
                points: g
                    .rows
                    .iter()
                    .filter_map(|&i| residual_of(i).map(|r| (pts[i].pressure / 1e3, r / 100.0)))
                    .collect(),
            })
            .filter(|s: &Series| !s.points.is_empty())
            .collect();
        plot_xy(
            &residual_plot(
                &format!("Friction fit residuals{note}"),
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
                "  g(kappa) {}: beta {} mm (95 % {} .. {}), AIC {}, R^2 {:.4}{}\n",
                match c.form {
                    friction::Form::Linear => "= max(0, 1 - beta kappa)",
                    friction::Form::Exponential => "= exp(-beta kappa)",
                },
                short(c.beta.value * 1e3),
                short(c.beta.ci95[0] * 1e3),
                short(c.beta.ci95[1] * 1e3),
                number_text((c.aic * 10.0).round() / 10.0),
                c.fit.r_squared,
                if Some(c.form) == f.preferred { "  <- preferred (lower AIC)" } else { "" }
            ));
        }
        s.push_str(&warnings_text(&f.warnings));
        s.push_str(&written(a, &note));
        s
    })
}

#[derive(Serialize)]
struct GrowthReport<'a> {
    kind: &'static str,
    data: &'a str,
    rows: usize,
    synthetic: bool,
    model: &'static str,
    parameters: Value,
    r_squared: f64,
    rms_residual: f64,
    dof: usize,
    residuals: Vec<Residual>,
    warnings: &'a [String],
    memory: MemoryReport,
}

fn fit_growth(a: &FitCommon) -> Result<()> {
    let meter = PeakMeter::start();
    let (robot, _) = super::load_robot(&a.robot)?;
    let input = open(&a.data, "a growth fit", a.max_memory)?;
    let json_wanted = a.json.json.is_some();
    let need = input.need(vine_calib::fit_bytes_per_row(Kind::Growth), if json_wanted { 1 } else { 0 });
    check_memory(&input.origin, "a growth fit", &need, a.max_memory)?;
    let t = input.parse(Kind::Growth)?;
    let pts = growth::points(&t);
    let f = growth::fit(&pts).with_context(|| t.origin.clone())?;
    let memory = MemoryReport::new(&need, &meter, a.max_memory);
    let report = json_wanted.then(|| GrowthReport {
        kind: "growth",
        data: &t.origin,
        rows: t.rows.len(),
        synthetic: t.synthetic(),
        model: "v = G max(0, P - P_g)",
        parameters: json!({"growth.threshold_pressure": param(&f.threshold), "growth.rate": param(&f.gain)}),
        r_squared: f.fit.r_squared,
        rms_residual: f.fit.rms(),
        dof: f.fit.dof,
        residuals: residuals(&t, 0..t.rows.len(), &f.fit.residuals),
        warnings: &f.warnings,
        memory,
    });
    let (shown, note) = drawn(pts.len());
    if let Some(path) = &a.plot {
        let (lo, hi) = span(shown.iter().map(|&i| pts[i].pressure));
        let pg = f.threshold.value.clamp(lo, hi);
        plot_xy(
            &XyPlot {
                title: format!(
                    "Growth: P_g = {} kPa (shaded: 95 % interval), G = {} mm/s/kPa{note}",
                    short(f.threshold.value / 1e3),
                    short(f.gain.value * 1e6)
                ),
                x_label: "body pressure (kPa)".into(),
                y_label: "growth rate (mm/s)".into(),
                series: vec![Series {
                    label: "measured".into(),
                    points: shown.iter().map(|&i| (pts[i].pressure / 1e3, pts[i].rate * 1e3)).collect(),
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
            points: shown.iter().map(|&i| (pts[i].pressure / 1e3, f.fit.residuals[i] * 1e3)).collect(),
        }];
        plot_xy(
            &residual_plot(
                &format!("Growth fit residuals{note}"),
                "body pressure (kPa)",
                "residual rate (mm/s)",
                series,
            ),
            path,
        )?;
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
        s.push_str(&written(a, &note));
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
        _ => bail!(
            "--segments: {} is not allowed; give a count from 1 to {} or auto",
            vine_model::error::Quoted(text),
            MAX_SEGMENTS
        ),
    }
}

/// A fitted segment for the JSON.
#[derive(Serialize)]
struct SegmentReport {
    curvature_per_m: Estimate,
    length_m: Estimate,
    bend_deg: f64,
}

/// A plan comparison for the JSON.
#[derive(Serialize)]
struct PlanReport {
    rms_mm: f64,
    max_mm: f64,
    tip_error_mm: f64,
}

#[derive(Serialize)]
struct FrameReport {
    frame: u64,
    markers: usize,
    segments: Vec<SegmentReport>,
    rms_mm: f64,
    tip_error_mm: f64,
    r_squared: f64,
    /// (count, BIC) for every count tried; the BIC is null for a count
    /// whose fit failed.
    criterion_bic: Vec<(usize, Option<f64>)>,
    plan: Option<PlanReport>,
    warnings: Vec<String>,
}

#[derive(Serialize)]
struct ShapeReport<'a> {
    kind: &'static str,
    data: &'a str,
    frames: &'a [FrameReport],
    synthetic: bool,
    memory: MemoryReport,
}

/// Heap a frame's fit and report hold beyond its markers (bytes; about a
/// kilobyte at eight segments, its warnings short).
const FRAME_BYTES: u64 = 4096;
/// The JSON text of a frame at eight segments (under 4 kB), twice over
/// for the serialiser's growing buffer.
const FRAME_JSON_BYTES: u64 = 2 * 4096;
/// A frame's fit works per marker with at most 16 parameters: the
/// Jacobian (128 bytes), residuals and their trial and prediction (24),
/// the feet (16) and the arc lengths and distances (16), and the solver's
/// copies: 512 bytes is ample.
const MARKER_WORK_BYTES: u64 = 512;

#[allow(clippy::too_many_arguments)]
fn fit_shape(
    path: &Path,
    segments: &str,
    max: usize,
    plan: Option<&Path>,
    robot: &str,
    plot: Option<&Path>,
    json_arg: &crate::args::JsonArg,
    max_memory: u64,
) -> Result<()> {
    let meter = PeakMeter::start();
    let choice = segments_of(segments, max)?;
    let input = open(path, "a shape fit", max_memory)?;
    let json_wanted = json_arg.json.is_some();
    // Before the rows: the rows and their markers.
    let mut need = input.need(vine_calib::fit_bytes_per_row(Kind::Shape), 0);
    check_memory(&input.origin, "a shape fit", &need, max_memory)?;
    let t = input.parse(Kind::Shape)?;
    // Before the frames are fitted: each frame's fit and report (and its
    // JSON), and each thread's working memory for the largest frame.
    let n_frames = 1 + t.rows.windows(2).filter(|w| w[0].values[0] != w[1].values[0]).count() as u64;
    let largest = {
        let (mut best, mut run) = (0u64, 0u64);
        for (i, r) in t.rows.iter().enumerate() {
            run = if i > 0 && t.rows[i - 1].values[0] == r.values[0] { run + 1 } else { 1 };
            best = best.max(run);
        }
        best
    };
    let threads = rayon::current_num_threads().max(1) as u64;
    let per_frame = FRAME_BYTES + if json_wanted { FRAME_JSON_BYTES } else { 0 };
    need.more.push((format!("{n_frames} frames' fits and reports"), n_frames.saturating_mul(per_frame)));
    need.more.push((
        format!("{threads} threads' work on frames of up to {largest} markers"),
        threads.saturating_mul(largest.min(shape::MAX_MARKERS as u64)).saturating_mul(MARKER_WORK_BYTES),
    ));
    check_memory(&t.origin, "a shape fit", &need, max_memory)?;
    let predicted = match plan {
        Some(p) => {
            let (params, _) = super::load_robot(robot)?;
            let file = vine_host::plan_file::PlanFile::read(p).map_err(|e| anyhow::anyhow!("{e}"))?;
            crate::output::note_input(p);
            let last = file
                .steps
                .last()
                .with_context(|| format!("{}: the plan has no steps (reachable: {})", p.display(), file.reachable))?;
            Some(vine_host::plan_file::arcs(&last.segments(), params.tendon_offset))
        }
        None => None,
    };
    // Frames in file order (the reader keeps a frame's markers together and
    // frames increasing), markers in file order.
    let mut frames: Vec<(u64, Vec<Point2>)> = Vec::new();
    for r in &t.rows {
        let f = r.values[0] as u64;
        match frames.last_mut() {
            Some((g, m)) if *g == f => m.push(Point2 { x: r.values[1], y: r.values[2] }),
            _ => frames.push((f, vec![Point2 { x: r.values[1], y: r.values[2] }])),
        }
    }
    // Bounded work: no frame over the marker limit, and the estimate said
    // before the first fit when it is long.
    if let Some((frame, m)) = frames.iter().find(|(_, m)| m.len() > shape::MAX_MARKERS) {
        let line = t.rows.iter().find(|r| r.values[0] as u64 == *frame).map_or(0, |r| r.line);
        bail!(
            "{} frame {frame} (from line {line}): {} markers; a shape fit takes at most {} markers a frame (one every 0.1 mm of a 1 m body): thin them",
            t.origin,
            m.len(),
            shape::MAX_MARKERS
        );
    }
    let work: f64 = frames.iter().map(|(_, m)| m.len() as f64 * shape::evaluations(m.len(), choice) as f64).sum();
    let seconds = work * SECONDS_PER_MARKER_EVALUATION;
    if seconds > WARN_SECONDS {
        super::warn(&format!(
            "{}: {} frames, {} markers: about {} marker evaluations, roughly {} s on one core ({} thread{} here; a progress bar shows on a terminal)",
            t.origin,
            frames.len(),
            t.rows.len(),
            number_text(work.round()),
            number_text(seconds.round()),
            threads,
            if threads == 1 { "" } else { "s" }
        ));
    }
    // Frames are independent: fitted in parallel, reported in file order
    // (the first failing frame's error, in that order, is the one shown).
    let bar = crate::progress::Bar::new(true);
    vine_workspace::Progress::start(&bar, "shape fit, frames", frames.len() as u64);
    let fits: Vec<Result<shape::ShapeFit>> = {
        use rayon::prelude::*;
        frames
            .par_iter()
            .map(|(frame, markers)| {
                let f = shape::fit_shape(markers, choice)
                    .map(|mut f| {
                        // Not reported; a frame keeps only what is.
                        f.marker_distances = Vec::new();
                        f
                    })
                    .with_context(|| format!("{} frame {frame}", t.origin));
                vine_workspace::Progress::advance(&bar, 1);
                f
            })
            .collect()
    };
    bar.finish();
    let mut reports = Vec::with_capacity(frames.len());
    let mut last_fit = None;
    let n_frames = frames.len();
    for (k, ((frame, markers), fit)) in frames.iter().zip(fits).enumerate() {
        let fit = fit?;
        let cmp = predicted.as_ref().map(|arcs| shape::compare(markers, arcs));
        reports.push(FrameReport {
            frame: *frame,
            markers: markers.len(),
            segments: fit
                .segments
                .iter()
                .zip(&fit.arcs)
                .map(|(s, a)| SegmentReport {
                    curvature_per_m: s.curvature,
                    length_m: s.length,
                    bend_deg: a.bend.to_degrees(),
                })
                .collect(),
            rms_mm: fit.rms * 1e3,
            tip_error_mm: fit.tip_error * 1e3,
            r_squared: fit.r_squared,
            criterion_bic: fit.criterion.iter().map(|&(n, b)| (n, b.is_finite().then_some(b))).collect(),
            plan: cmp.as_ref().map(|c| PlanReport {
                rms_mm: c.rms * 1e3,
                max_mm: c.max * 1e3,
                tip_error_mm: c.tip_error * 1e3,
            }),
            warnings: fit.warnings.clone(),
        });
        if k + 1 == n_frames {
            last_fit = Some((fit, cmp));
        }
    }
    let (fit, cmp) = last_fit.expect("a table has rows, so a frame");
    let (last_frame, markers) = frames.last().expect("a table has rows, so a frame");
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
                    "Markers (frame {last_frame}) and fit: RMS {} mm, tip error {} mm",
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
    let memory = MemoryReport::new(&need, &meter, max_memory);
    let report = json_wanted.then(|| ShapeReport {
        kind: "shape",
        data: &t.origin,
        frames: &reports,
        synthetic: t.synthetic(),
        memory,
    });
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
                    r.plan.as_ref().map_or("-".into(), |p| short(p.rms_mm)),
                ]);
            }
            s.push_str(&indent(&tab.render()));
            s.push_str(&format!("  last frame ({last_frame}):\n"));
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

fn written(a: &FitCommon, note: &str) -> String {
    let mut s = String::new();
    for (what, p) in [("figure", &a.plot), ("residuals", &a.residuals), ("robot file", &a.write_robot)] {
        if let Some(p) = p {
            let note = if what == "robot file" { "" } else { note };
            s.push_str(&format!("  {what}: {}{note}\n", p.display()));
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Groups of equal values, or as many ranges as series, every row in
    /// exactly one, equal values never split, ascending.
    #[test]
    fn groups_are_ranges_of_rows() {
        let few: Vec<f64> = (0..100).map(|i| [14.0, 28.0, 41.0][i % 3]).collect();
        let g = groups(&(0..100).collect::<Vec<_>>(), |i| few[i], |v| format!("{v}"));
        assert_eq!(g.iter().map(|g| g.label.as_str()).collect::<Vec<_>>(), ["14", "28", "41"]);
        assert_eq!(g[1].rows, (1..100).step_by(3).collect::<Vec<_>>());
        let many: Vec<f64> = (0..10_000).map(|i| ((i * 7919) % 1000) as f64).collect();
        let rows: Vec<usize> = (0..10_000).collect();
        let g = groups(&rows, |i| many[i], |v| format!("{v}"));
        assert_eq!(g.len(), SERIES);
        let mut all: Vec<usize> = g.iter().flat_map(|g| g.rows.clone()).collect();
        all.sort_unstable();
        assert_eq!(all, rows);
        for w in g.windows(2) {
            let hi = w[0].rows.iter().map(|&i| many[i]).fold(f64::MIN, f64::max);
            let lo = w[1].rows.iter().map(|&i| many[i]).fold(f64::MAX, f64::min);
            assert!(hi < lo, "{hi} {lo}");
        }
        assert_eq!(g[0].label, "0 .. 124");
    }

    #[test]
    fn figures_draw_a_bounded_number_of_rows() {
        assert_eq!(drawn(5).0, vec![0, 1, 2, 3, 4]);
        assert!(drawn(5).1.is_empty());
        let (rows, note) = drawn(1_000_000);
        assert!(rows.len() <= DRAWN && rows.len() > DRAWN / 2);
        assert_eq!(note, " (one row in 50 of 1000000 drawn)");
    }
}
