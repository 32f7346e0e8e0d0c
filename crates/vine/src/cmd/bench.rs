//! `vine bench`: the engines against their targets and against a plain loop
//! written straight from docs/MODEL.md, timed in the same run.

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
    self_collision_cost: SelfCost,
    scatter_limit: Scatter,
    /// The performance targets stated as ratios to a baseline of this run.
    ratios: Vec<Ratio>,
}

/// One target stated as a ratio: a measured figure against a baseline of
/// the same run.
#[derive(Serialize)]
struct Ratio {
    what: String,
    value: f64,
    baseline: String,
    baseline_value: f64,
    unit: &'static str,
    ratio: f64,
    target_ratio: Option<f64>,
    meets_target: Option<bool>,
}

impl Ratio {
    fn new(
        what: String,
        value: f64,
        baseline: String,
        baseline_value: f64,
        unit: &'static str,
        target: Option<f64>,
    ) -> Self {
        Ratio::paired(what, value, baseline, baseline_value, unit, value / baseline_value, target)
    }

    /// A ratio measured pair by pair: `ratio` is the median over
    /// alternating runs of each pair's own ratio (so a change of the
    /// machine's speed between minutes moves both sides of a pair, not the
    /// figure), `value` and `baseline_value` the medians of each side.
    fn paired(
        what: String,
        value: f64,
        baseline: String,
        baseline_value: f64,
        unit: &'static str,
        ratio: f64,
        target: Option<f64>,
    ) -> Self {
        Ratio {
            what,
            value,
            baseline,
            baseline_value,
            unit,
            ratio,
            target_ratio: target,
            meets_target: target.map(|t| ratio <= t),
        }
    }
}

/// Two problems timed in turn, `runs` times each after a warm-up of both
/// (enumeration or propagation by their specs, on every thread): each
/// side's median time and the median of each pair's time ratio a / b. A
/// ratio of two figures timed minutes apart moves with this shared VM's
/// speed; a pair timed back to back does not.
struct Paired {
    a_s: f64,
    b_s: f64,
    ratio: f64,
    /// Samples each side kept (from the warm-up).
    a_kept: u64,
    b_kept: u64,
}

fn alternate(a: &Problem, b: &Problem, runs: usize) -> Result<Paired> {
    let opts = RunOptions { parallel: true, ..Default::default() };
    let kept = |p: &Problem| -> Result<u64> { Ok(compute(p, &opts)?.outcome.metrics.kept) };
    let (a_kept, b_kept) = (kept(a)?, kept(b)?); // the warm-up
    let (mut ta, mut tb) = (Vec::with_capacity(runs), Vec::with_capacity(runs));
    for _ in 0..runs.max(1) {
        for (p, times) in [(a, &mut ta), (b, &mut tb)] {
            let t = Instant::now();
            std::hint::black_box(compute(p, &opts)?);
            times.push(t.elapsed().as_secs_f64());
        }
    }
    let mut pairs: Vec<f64> = ta.iter().zip(&tb).map(|(x, y)| x / y).collect();
    Ok(Paired { a_s: median(&mut ta), b_s: median(&mut tb), ratio: median(&mut pairs), a_kept, b_kept })
}

/// One-lock free space at a cell of 1 mm against 5 mm (alternating runs),
/// self-collision on and off: the pose bitsets of fine cells leave the
/// cache.
fn fine_cells(robot: &RobotParams, spec: &WorkspaceSpec, runs: usize, target: Option<f64>) -> Result<Vec<Ratio>> {
    let scene = Scene::built_in("free").expect("built-in");
    let mut out = Vec::new();
    for self_collision in [true, false] {
        let coarse = WorkspaceSpec { self_collision, cell: 0.005, ..spec.clone() };
        let fine = WorkspaceSpec { cell: 0.001, ..coarse.clone() };
        let (pc, pf) = (Problem::new(robot, &scene, &coarse)?, Problem::new(robot, &scene, &fine)?);
        let samples = pc.spec.samples() as f64;
        // Rates: the ratio is the coarse rate over the fine rate, the same
        // samples, so each pair's fine time over its coarse time.
        let t = alternate(&pf, &pc, runs)?;
        let on = if self_collision { "on" } else { "off" };
        out.push(Ratio::paired(
            format!("free k = 1, h 5 mm rate / h 1 mm rate, self-collision {on}"),
            samples / t.b_s,
            format!("h 1 mm, self-collision {on}"),
            samples / t.a_s,
            "samples/s",
            t.ratio,
            target,
        ));
    }
    Ok(out)
}

/// The cost of the self-collision rule: one case with it on and off, the
/// runs interleaved in the same process.
#[derive(Serialize)]
struct SelfCost {
    case: String,
    runs: usize,
    on_median_s: f64,
    off_median_s: f64,
    ratio: f64,
    target_ratio: Option<f64>,
    meets_target: Option<bool>,
    on_kept: u64,
    off_kept: u64,
}

/// Time `spec` (free space) with self-collision on and off, alternating,
/// `runs` times each after a warm-up of both.
fn self_cost(robot: &RobotParams, spec: &WorkspaceSpec, runs: usize, target: Option<f64>) -> Result<SelfCost> {
    let scene = Scene::built_in("free").expect("built-in");
    let on = WorkspaceSpec { self_collision: true, ..spec.clone() };
    let off = WorkspaceSpec { self_collision: false, ..spec.clone() };
    let p_on = Problem::new(robot, &scene, &on)?;
    let p_off = Problem::new(robot, &scene, &off)?;
    let Paired { a_s: on_s, b_s: off_s, ratio, a_kept: on_kept, b_kept: off_kept } = alternate(&p_on, &p_off, runs)?;
    Ok(SelfCost {
        case: format!("free, k = {}, nl {}, nc {}, self-collision on / off", spec.locks, spec.nl, spec.nc),
        runs,
        on_median_s: on_s,
        off_median_s: off_s,
        ratio,
        target_ratio: target,
        meets_target: target.map(|t| ratio <= t),
        on_kept,
        off_kept,
    })
}

/// The scatter limit: random bit writes into a bitset the size of the
/// one-lock pose set, every thread its own, as many as the case has samples
/// (the enumeration's last step, with no arithmetic at all), against the
/// one-lock free-space rate without self-collision; beside it the kernel's
/// arithmetic alone (the same tips binned, no bit written).
#[derive(Serialize)]
struct Scatter {
    bits: usize,
    bytes: usize,
    threads: usize,
    /// Alternations of the passes and the free-space run.
    runs: usize,
    writes: u64,
    median_s: f64,
    writes_per_s: f64,
    /// The same writes into the bitset of 1 mm cells.
    fine_bytes: usize,
    fine_writes_per_s: f64,
    /// Tips binned per second by the kernel without writing them: the
    /// one-lock grid's last segments from its own tips as start poses.
    arithmetic_per_s: f64,
    /// Samples/s of the one-lock free-space case without self-collision.
    free_k1_off_samples_per_s: f64,
    /// The scatter limit over that rate (the target is at most 1.5): the
    /// median of each alternation's own ratio.
    ratio: f64,
    target_ratio: Option<f64>,
    meets_target: Option<bool>,
}

/// Independent random streams per thread in the scatter pass: one
/// xorshift's chain of six dependent operations per index (not the
/// memory) bounded the writes at about 6.6e8/s on this machine; four
/// interleaved streams reach 9e8/s, and eight no more.
const SCATTER_STREAMS: usize = 4;

fn scatter(robot: &RobotParams, spec: &WorkspaceSpec, runs: usize, target: Option<f64>) -> Result<Scatter> {
    use vine_workspace::kernel::{Isa, KernelPose, LANES, padded, tip_indices};
    let scene = Scene::built_in("free").expect("built-in");
    let p = Problem::new(robot, &scene, spec)?;
    // The rate the limit is compared with: the same case without
    // self-collision, timed in turn with the passes below.
    let off_spec = WorkspaceSpec { self_collision: false, ..spec.clone() };
    let p_off = Problem::new(robot, &scene, &off_spec)?;
    let opts = RunOptions { parallel: true, ..Default::default() };
    let threads = rayon::current_num_threads();
    let bits = p.pose_set().len_bits();
    let samples = u64::try_from(spec.samples()).unwrap_or(u64::MAX);
    let per_thread = samples / threads as u64;
    let once = |f: &(dyn Fn(u64) -> usize + Sync)| -> f64 {
        let t = Instant::now();
        rayon::broadcast(|c| f(c.index() as u64 + 7));
        t.elapsed().as_secs_f64()
    };
    // The same writes into the set of 1 mm cells (what the fine-cell ratio
    // compares with): uniform random writes show what leaving the cache
    // costs by itself.
    let fine_spec = WorkspaceSpec { cell: 0.001, ..spec.clone() };
    let fine = Problem::new(robot, &scene, &fine_spec)?;
    let writes_into = |p: &Problem, seed: u64| {
        let bits = p.pose_set().len_bits();
        let mut set = p.pose_set();
        let mut x: [u64; SCATTER_STREAMS] = core::array::from_fn(|i| (seed * 0x9e37_79b9 + i as u64) | 1);
        for _ in 0..per_thread / SCATTER_STREAMS as u64 {
            for x in &mut x {
                *x ^= *x << 13;
                *x ^= *x >> 7;
                *x ^= *x << 17;
                // A uniform index by multiply-shift (no division).
                set.set(((*x as u128 * bits as u128) >> 64) as usize);
            }
        }
        std::hint::black_box(set.bytes())
    };
    let coarse_pass = |seed: u64| writes_into(&p, seed);
    let fine_pass = |seed: u64| writes_into(&fine, seed);
    // Each thread writes whole rounds of its streams.
    let writes = per_thread / SCATTER_STREAMS as u64 * SCATTER_STREAMS as u64 * threads as u64;
    // The arithmetic alone: every last segment of the grid (rows padded to
    // whole vector lanes, as the engine's tables are) from the grid's own
    // tips, as many tips as the scatter pass writes.
    let (nl, nc) = (spec.nl as usize, spec.nc as usize);
    let width = padded(nl);
    let (mut px, mut py, mut th) = (vec![0.0; nc * width], vec![0.0; nc * width], vec![0.0; nc * width]);
    let mut starts = Vec::with_capacity(nl * nc);
    for m in 0..nc {
        for j in 1..=nl {
            let arc = p.grid.arc(j as u32, m as u32);
            let (e, i) = (arc.end_point(), m * width + j - 1);
            (px[i], py[i], th[i]) = (e.x, e.y, arc.bend);
            starts.push(arc.end_pose());
        }
    }
    let isa = Isa::detect();
    // Every row from each start pose in turn (its sine and cosine once, as
    // the engine takes them), whole starts up to the writes per thread.
    let starts_per_thread = per_thread.div_ceil((nl * nc) as u64);
    let arithmetic = |seed: u64| {
        let mut out = vec![0i64; width.max(LANES)];
        let mut acc = 0i64;
        for k in 0..starts_per_thread {
            let start = starts[((k + seed) % starts.len() as u64) as usize];
            let (s, c) = start.phi.sin_cos();
            let at = KernelPose { start, s, c, base: None, region: None };
            for row in (0..nc).map(|m| m * width..(m + 1) * width) {
                tip_indices(isa, &p.bins, &at, &px[row.clone()], &py[row.clone()], &th[row], &mut out);
                acc = acc.wrapping_add(std::hint::black_box(&out)[0]);
            }
        }
        acc as usize
    };
    let tips = (starts_per_thread * (nl * nc) as u64 * threads as u64) as f64;
    let free_off = || -> Result<f64> {
        let t = Instant::now();
        std::hint::black_box(compute(&p_off, &opts)?);
        Ok(t.elapsed().as_secs_f64())
    };
    // A warm-up of each, then every pass in turn, `runs` times: the limit
    // and the rate it is compared with are measured in the same minutes.
    let _ = (once(&coarse_pass), once(&fine_pass), once(&arithmetic), free_off()?);
    let (mut t_w, mut t_fine, mut t_arith, mut t_free) = (vec![], vec![], vec![], vec![]);
    for _ in 0..runs {
        t_w.push(once(&coarse_pass));
        t_free.push(free_off()?);
        t_fine.push(once(&fine_pass));
        t_arith.push(once(&arithmetic));
    }
    // Each pair's limit over its rate: (writes / t_w) / (samples / t_free).
    let mut pairs: Vec<f64> = t_w.iter().zip(&t_free).map(|(w, f)| writes as f64 * f / (samples as f64 * w)).collect();
    let ratio = median(&mut pairs);
    let med = median(&mut t_w);
    Ok(Scatter {
        bits,
        bytes: bits / 8,
        threads,
        runs,
        writes,
        median_s: med,
        writes_per_s: writes as f64 / med,
        fine_bytes: fine.pose_set().len_bits() / 8,
        fine_writes_per_s: writes as f64 / median(&mut t_fine),
        arithmetic_per_s: tips / median(&mut t_arith),
        free_k1_off_samples_per_s: samples as f64 / median(&mut t_free),
        ratio,
        target_ratio: target,
        meets_target: target.map(|t| ratio <= t),
    })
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

/// A table's "met" cell: yes, NO, or - when there is no target.
fn met_text(met: Option<bool>) -> String {
    met.map_or("-".into(), |m| if m { "yes".into() } else { "NO".into() })
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Samples/s of the plain loop (the slow reference implementation) on the
/// first samples of the same case.
fn baseline(p: &Problem, quick: bool) -> f64 {
    // The plain loop tests every obstacle at every point: fewer samples in
    // cluttered scenes keep its timing short; --quick times a tenth.
    let full = if quick { 30_000 } else { 300_000 };
    let limit = (full / (p.scene.obstacles.len() as u64 / 4).max(1)).max(1000);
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
    quick: bool,
) -> Result<BenchRow> {
    let scene = Scene::built_in(scene_name).expect("built-in");
    bench_scene(robot, &scene, spec, runs, target, quick)
}

/// [`bench_case`] on any scene.
fn bench_scene(
    robot: &RobotParams,
    scene: &Scene,
    spec: WorkspaceSpec,
    runs: usize,
    target: Option<f64>,
    quick: bool,
) -> Result<BenchRow> {
    let scene_name = scene.name.as_str();
    let p = Problem::new(robot, scene, &spec)?;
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
    let base = baseline(&p, quick);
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
    match a.what {
        BenchWhat::Workspace => workspace(a),
        BenchWhat::Plan => plan(a),
        BenchWhat::Device => device(a),
        BenchWhat::Fit => fit(a),
        BenchWhat::Terminal => terminal(a),
    }
}

/// One command through a host session: milliseconds to its ack, and to
/// the telemetry reporting it applied.
fn round_trip<L: vine_host::link::Link>(
    s: &mut vine_host::session::Session<L>,
    msg: vine_protocol::HostMsg,
) -> Result<(f64, f64)> {
    let t = Instant::now();
    s.command(msg)?;
    let ack = t.elapsed().as_secs_f64() * 1e3;
    let seq = s.last_seq();
    while s.telemetry().is_none_or(|t| t.last_applied < seq) {
        s.poll(std::time::Duration::from_millis(1))?;
        if t.elapsed() > std::time::Duration::from_secs(1) {
            anyhow::bail!("no telemetry reported command {seq} applied within 1 s");
        }
    }
    Ok((ack, t.elapsed().as_secs_f64() * 1e3))
}

#[derive(Serialize)]
struct TerminalReport {
    round_trips: usize,
    ws_ack_median_ms: f64,
    ws_ack_p99_ms: f64,
    ws_telemetry_median_ms: f64,
    ws_telemetry_p99_ms: f64,
    session_ack_median_ms: f64,
    session_ack_p99_ms: f64,
    session_telemetry_median_ms: f64,
    session_telemetry_p99_ms: f64,
}

/// Command to telemetry through `vine terminal`'s WebSocket and the
/// simulated robot in real time (the page's path), against the same
/// command through a host session on the same simulated link.
fn terminal(a: BenchArgs) -> Result<()> {
    use futures_util::{SinkExt, StreamExt};
    use std::time::Duration;
    use tokio_tungstenite::tungstenite::Message;
    let robot = RobotParams::ucsb2021();
    let n = if a.quick { 20 } else { 200 };
    let kpa = |i: usize| if i.is_multiple_of(2) { 27.0 } else { 28.0 };
    // Baseline: the host session alone over the same paced simulated link.
    let (mut s_ack, mut s_tel) = (Vec::with_capacity(n), Vec::with_capacity(n));
    {
        let link =
            vine_host::link::PacedSimLink::new(vine_sim::SimDevice::new(&robot)?, 1.0).map_err(anyhow::Error::msg)?;
        let mut s = vine_host::session::Session::new(link, None);
        s.hello()?;
        s.configure(vine_host::run::limits_of(&robot))?;
        for i in 0..n {
            // The message the terminal sends for a pressure set point.
            let msg = vine_protocol::HostMsg::SetTargets(vine_protocol::Targets {
                tendons_m: [0.0, 0.0].as_slice().try_into().unwrap_or_default(),
                main_reel_m: 0.0,
                locking_reels_m: [0.0, 0.0].as_slice().try_into().unwrap_or_default(),
                main_pressure_pa: (kpa(i) * 1e3) as f32,
                locking_pressure_pa: 0.0,
                grow: false,
            });
            let (ack, tel) = round_trip(&mut s, msg)?;
            s_ack.push(ack);
            s_tel.push(tel);
        }
    }
    let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build()?;
    let (mut w_ack, mut w_tel) = (Vec::with_capacity(n), Vec::with_capacity(n));
    rt.block_on(async {
        let t = vine_terminal::Terminal::start(vine_terminal::Options {
            robot: robot.clone(),
            scene: Scene::built_in("free").expect("built-in"),
            scene_name: "free".into(),
            device: vine_host::link::DeviceSpec::Sim,
            listen: "127.0.0.1:0".parse().expect("an address"),
            token: None,
            allow_watch: false,
            log: None,
            sim_speed: 1.0,
            force: false,
            unhomed: false,
        })
        .await?;
        let (mut ws, _) = tokio_tungstenite::connect_async(t.ws_url()).await?;
        let send = |v: serde_json::Value| Message::Text(v.to_string().into());
        ws.send(send(serde_json::json!({"type": "take_control", "id": -1}))).await?;
        for i in 0..n {
            let t0 = Instant::now();
            let id = i as f64;
            ws.send(send(serde_json::json!({"type": "set_pressure", "which": "main", "kpa": kpa(i), "id": id})))
                .await?;
            let (mut acked, mut shown) = (false, false);
            while !(acked && shown) {
                let m = tokio::time::timeout(Duration::from_secs(2), ws.next())
                    .await
                    .map_err(|_| anyhow::anyhow!("no answer to command {i} within 2 s"))?;
                let Some(Ok(Message::Text(text))) = m else { anyhow::bail!("the terminal closed the socket") };
                let v: serde_json::Value = serde_json::from_str(text.as_str())?;
                match v["type"].as_str() {
                    Some("error") if v["id"] == serde_json::json!(id) => anyhow::bail!("command {i}: {}", v["message"]),
                    Some("ack") if v["id"] == serde_json::json!(id) => {
                        acked = true;
                        w_ack.push(t0.elapsed().as_secs_f64() * 1e3);
                    }
                    Some("telemetry") if !shown && v["applied"].as_f64().is_some_and(|a| a >= id) => {
                        shown = true;
                        w_tel.push(t0.elapsed().as_secs_f64() * 1e3);
                    }
                    _ => {}
                }
            }
        }
        drop(ws);
        t.stop().await?;
        anyhow::Ok(())
    })?;
    let p = |v: &Vec<f64>, q: f64| percentile(&mut v.clone(), q);
    let report = TerminalReport {
        round_trips: n,
        ws_ack_median_ms: p(&w_ack, 0.5),
        ws_ack_p99_ms: p(&w_ack, 0.99),
        ws_telemetry_median_ms: p(&w_tel, 0.5),
        ws_telemetry_p99_ms: p(&w_tel, 0.99),
        session_ack_median_ms: p(&s_ack, 0.5),
        session_ack_p99_ms: p(&s_ack, 0.99),
        session_telemetry_median_ms: p(&s_tel, 0.5),
        session_telemetry_p99_ms: p(&s_tel, 0.99),
    };
    emit(&a.json, &report, || {
        let mut t = Table::new(&["path (simulated robot in real time)", "median ms", "p99 ms"]).left(&[0]);
        let r = &report;
        t.row(vec!["WebSocket: command to its ack".into(), sig3(r.ws_ack_median_ms), sig3(r.ws_ack_p99_ms)]);
        t.row(vec![
            "WebSocket: command to the telemetry showing it applied".into(),
            sig3(r.ws_telemetry_median_ms),
            sig3(r.ws_telemetry_p99_ms),
        ]);
        t.row(vec![
            "baseline, host session: command to its ack".into(),
            sig3(r.session_ack_median_ms),
            sig3(r.session_ack_p99_ms),
        ]);
        t.row(vec![
            "baseline, host session: command to the telemetry reporting it".into(),
            sig3(r.session_telemetry_median_ms),
            sig3(r.session_telemetry_p99_ms),
        ]);
        format!("control terminal ({n} round trips, set points alternating 27 / 28 kPa)\n{}", t.render())
    })
}

#[derive(Serialize)]
struct PlanRow {
    case: String,
    scene: String,
    obstacles: usize,
    plans_per_run: usize,
    runs: usize,
    median_us: f64,
    min_us: f64,
    max_us: f64,
    target_us: Option<f64>,
    meets_target: Option<bool>,
    locks: usize,
    tip_error_m: f64,
    baseline: &'static str,
    baseline_ms: f64,
    baseline_error_m: f64,
    speedup: f64,
}

/// Planner timings; the baseline is what one would do without the exact
/// inverse kinematics: search docs/MODEL.md's one-lock grid (n_L 120, n_c 81)
/// for the sample nearest the target.
fn plan(a: BenchArgs) -> Result<()> {
    use vine_model::Pose;
    use vine_plan::{PlanOptions, PlanRequest, clutter_scene};
    let robot = RobotParams::ucsb2021();
    let runs = if a.quick { 1 } else { a.runs.max(1) };
    let opts = PlanOptions::default();
    let cases: Vec<(Scene, (f64, f64, f64), f64)> = vec![
        (Scene::built_in("free").expect("built-in"), (0.15, 0.30, 60.0), 100.0),
        (clutter_scene(), (0.15, 0.30, 60.0), 2000.0),
        (Scene::built_in("wall_gap").expect("built-in"), (-0.35, 0.25, -90.0), 2000.0),
    ];
    let mut rows = Vec::new();
    for (scene, (x, y, phi), target_us) in cases {
        let req = PlanRequest {
            target: Pose::new(x, y, phi.to_radians()),
            tol_position: 0.002,
            tol_heading: 2f64.to_radians(),
            max_locks: 1,
        };
        let first = vine_plan::plan(&robot, &scene, &req, &opts)?;
        let per_run = if a.quick { 5 } else { 200 };
        let mut times = Vec::with_capacity(runs);
        for _ in 0..runs {
            let t = Instant::now();
            for _ in 0..per_run {
                std::hint::black_box(vine_plan::plan(&robot, &scene, std::hint::black_box(&req), &opts)?);
            }
            times.push(t.elapsed().as_secs_f64() * 1e6 / per_run as f64);
        }
        // Baseline: the nearest kept sample of the one-lock grid.
        let spec = WorkspaceSpec { locks: 1, nl: 120, nc: 81, ..Default::default() };
        let open = Scene { region: vine_model::Region::All, ..scene.clone() };
        let problem = Problem::new(&robot, &open, &spec)?;
        let bopts = RunOptions { parallel: true, representative: true, target: Some(req.target), ..Default::default() };
        let _ = compute(&problem, &bopts)?;
        let t = Instant::now();
        let near = compute(&problem, &bopts)?;
        let base_ms = t.elapsed().as_secs_f64() * 1e3;
        let base_err =
            near.outcome.representative.map_or(f64::NAN, |r| r.tip.position().distance(req.target.position()));
        let med = median(&mut times);
        rows.push(PlanRow {
            case: format!(
                "{} ({} obstacles), target {:.0} mm, {:.0} mm, {:.0} deg",
                scene.name,
                scene.obstacles.len(),
                x * 1e3,
                y * 1e3,
                phi
            ),
            scene: scene.name.clone(),
            obstacles: scene.obstacles.len(),
            plans_per_run: per_run,
            runs,
            median_us: med,
            min_us: times[0],
            max_us: times[times.len() - 1],
            target_us: (!a.quick).then_some(target_us),
            meets_target: (!a.quick).then_some(med <= target_us),
            locks: first.locks,
            tip_error_m: first.tip_error.map_or(0.0, |e| e.position_m),
            baseline: "nearest sample of the n_L 120 x n_c 81 one-lock grid",
            baseline_ms: base_ms,
            baseline_error_m: base_err,
            speedup: base_ms * 1e3 / med,
        });
    }
    let refusals = refusals(&robot, &opts, runs, a.quick)?;
    let report = PlanReport { plans: rows, refusals };
    emit(&a.json, &report, || {
        let rows = &report.plans;
        let mut t = Table::new(&[
            "case",
            "median us",
            "min..max us",
            "target us",
            "met",
            "tip error mm",
            "grid search ms",
            "its error mm",
            "speedup",
        ])
        .left(&[0]);
        for r in rows {
            t.row(vec![
                r.case.clone(),
                sig3(r.median_us),
                format!("{}..{}", sig3(r.min_us), sig3(r.max_us)),
                r.target_us.map_or("-".into(), sig3),
                met_text(r.meets_target),
                format!("{:.2e}", r.tip_error_m * 1e3),
                sig3(r.baseline_ms),
                sig3(r.baseline_error_m * 1e3),
                format!("{}x", sig3(r.speedup)),
            ]);
        }
        let mut f = Table::new(&[
            "refusal",
            "reason",
            "median ms",
            "target ms",
            "met",
            "full scoring ms",
            "speedup",
            "same nearest",
        ])
        .left(&[0, 1]);
        for r in &report.refusals {
            f.row(vec![
                r.case.clone(),
                r.reason.clone(),
                sig3(r.median_ms),
                r.target_ms.map_or("-".into(), sig3),
                met_text(r.meets_target),
                sig3(r.baseline_ms),
                format!("{}x", sig3(r.speedup)),
                met_text(Some(r.same_nearest)),
            ]);
        }
        format!(
            "one-lock plans ({} runs of {} plans each; median per plan), against searching the one-lock grid for the nearest sample\n{}\n\
             refusals (up to 2 locks; median of {} runs), against the same nearest-pose search scoring every sample:\n{}",
            runs,
            rows.first().map_or(0, |r| r.plans_per_run),
            t.render(),
            runs,
            f.render()
        )
    })
}

#[derive(Serialize)]
struct PlanReport {
    plans: Vec<PlanRow>,
    refusals: Vec<RefusalRow>,
}

#[derive(Serialize)]
struct RefusalRow {
    case: String,
    reason: String,
    median_ms: f64,
    target_ms: Option<f64>,
    meets_target: Option<bool>,
    baseline: &'static str,
    baseline_ms: f64,
    speedup: f64,
    same_nearest: bool,
}

/// Refusals of unreachable targets, each with the nearest reachable pose:
/// timed against the planner's nearest-pose search scoring every sample
/// (`PlanOptions::nearest_full_scoring`), which must find the same pose.
fn refusals(robot: &RobotParams, opts: &vine_plan::PlanOptions, runs: usize, quick: bool) -> Result<Vec<RefusalRow>> {
    use vine_model::Pose;
    use vine_plan::PlanRequest;
    let cases: [(&str, (f64, f64, f64), f64); 3] = [
        ("free", (0.70, 0.0, 0.0), 10.0),
        ("free", (-0.40, -0.30, 90.0), 100.0),
        ("overhead", (0.0, 0.40, 180.0), 100.0),
    ];
    let mut rows = Vec::new();
    for (scene_name, (x, y, phi), target_ms) in cases {
        let scene = Scene::built_in(scene_name).expect("built-in");
        let req = PlanRequest {
            target: Pose::new(x, y, phi.to_radians()),
            tol_position: 0.002,
            tol_heading: 2f64.to_radians(),
            max_locks: 2,
        };
        let full = vine_plan::PlanOptions { nearest_full_scoring: true, ..*opts };
        let time = |o: &vine_plan::PlanOptions| -> Result<(f64, vine_plan::Plan)> {
            let t = Instant::now();
            let p = vine_plan::plan(robot, &scene, &req, o)?;
            Ok((t.elapsed().as_secs_f64() * 1e3, p))
        };
        let (mut fast, mut slow) = (Vec::new(), Vec::new());
        let (mut a, mut b) = (None, None);
        for _ in 0..runs {
            let (t, p) = time(opts)?;
            fast.push(t);
            a = Some(p);
            let (t, p) = time(&full)?;
            slow.push(t);
            b = Some(p);
        }
        let (a, b) = (a.expect("one run"), b.expect("one run"));
        let failure = a.failure.as_ref().map_or("planned (not a refusal)".to_string(), |f| {
            serde_json::to_value(&f.reason)
                .ok()
                .and_then(|v| v.get("kind").and_then(|k| k.as_str()).map(str::to_string))
                .unwrap_or_default()
        });
        let nearest = |p: &vine_plan::Plan| p.failure.as_ref().and_then(|f| f.nearest.map(|n| n.pose));
        let (med, base) = (median(&mut fast), median(&mut slow));
        rows.push(RefusalRow {
            case: format!("{scene_name}, target {:.0} mm, {:.0} mm, {:.0} deg", x * 1e3, y * 1e3, phi),
            reason: failure,
            median_ms: med,
            target_ms: (!quick).then_some(target_ms),
            meets_target: (!quick).then_some(med <= target_ms),
            baseline: "the nearest-pose search scoring every sample",
            baseline_ms: base,
            speedup: base / med,
            same_nearest: nearest(&a) == nearest(&b),
        });
    }
    Ok(rows)
}

fn workspace(a: BenchArgs) -> Result<()> {
    let robot = RobotParams::ucsb2021();
    let (runs, q) = if a.quick { (1, 4) } else { (a.runs.max(1), 1) };
    // --quick: a quarter of each grid dimension and no targets.
    let target = |t: f64| (!a.quick).then_some(t);
    let k0 = WorkspaceSpec { locks: 0, nl: 600 / q, nc: 400 / q + 1, ..Default::default() };
    let k1 = WorkspaceSpec { locks: 1, nl: 120 / q, nc: 80 / q + 1, ..Default::default() };
    let mut rows = vec![
        bench_case(&robot, "free", k0.clone(), runs, target(0.005), a.quick)?,
        bench_case(&robot, "free", k1.clone(), runs, target(0.05), a.quick)?,
        bench_case(&robot, "wall_gap", k1.clone(), runs, target(0.10), a.quick)?,
        bench_case(&robot, "overhead", k1.clone(), runs, target(0.10), a.quick)?,
    ];
    // Clutter: the seeded bench scenes of 10, 160 and 1000 short segments
    // (`vine_model::scene::clutter`, seed 1); 160 has the target of three
    // times the free-space time measured above.
    let free_k1 = rows[1].median_s;
    for (n, runs) in [(10, runs), (160, runs), (1000, 1)] {
        let scene = vine_model::scene::clutter(n, 1);
        let t = (n == 160).then_some(3.0 * free_k1).and_then(&target);
        rows.push(bench_scene(&robot, &scene, k1.clone(), runs, t, a.quick)?);
    }
    let mut acc = Vec::new();
    for scene in Scene::BUILT_IN {
        let dp1 = WorkspaceSpec { method: Method::Propagate, ..k1.clone() };
        let e = rows.iter().find(|r| r.scene == *scene && r.locks == 1).map(|r| (r.pose_bins, r.cells));
        let d = bench_case(&robot, scene, dp1, 1, None, a.quick)?;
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
        // --quick checks k = 2 only (k = 3 alone took most of a minute).
        for k in if a.quick { &[2][..] } else { &[2, 3][..] } {
            let spec = WorkspaceSpec { locks: *k, method: Method::Propagate, ..k1.clone() };
            rows.push(bench_case(&robot, scene, spec, 1, target(30.0), a.quick)?);
        }
    }
    // The target: self-collision costs at most twice the time.
    // Ratios need a few alternating runs; --quick only checks they run.
    let paired = if a.quick { 1 } else { runs.max(3) };
    let self_collision_cost = self_cost(&robot, &k1, paired, target(2.0))?;
    let scatter_limit = scatter(&robot, &k1, paired, target(1.5))?;
    // The targets that are ratios to the free-space one-lock time.
    // Each scene in turn with free space (the rows above time each case
    // on its own, minutes apart from some of the others).
    let free_label = format!("free k = 1, nl {}, nc {}", k1.nl, k1.nc);
    let built_in = |name: &str| Scene::built_in(name).expect("built-in");
    let free = built_in("free");
    let p_free = Problem::new(&robot, &free, &k1)?;
    let mut ratios = Vec::new();
    for (s, t) in [(built_in("wall_gap"), 1.3), (built_in("overhead"), 1.3), (vine_model::scene::clutter(160, 1), 3.0)]
    {
        let x = alternate(&Problem::new(&robot, &s, &k1)?, &p_free, paired)?;
        let what = format!("{} k = 1 time", s.name);
        ratios.push(Ratio::paired(what, x.a_s, free_label.clone(), x.b_s, "s", x.ratio, target(t)));
    }
    // "Roughly flat": no hard limit, the figure is reported.
    let (c1000, c10) = (vine_model::scene::clutter(1000, 1), vine_model::scene::clutter(10, 1));
    let x = alternate(&Problem::new(&robot, &c1000, &k1)?, &Problem::new(&robot, &c10, &k1)?, paired.min(3))?;
    ratios.push(Ratio::paired(
        "clutter1000 k = 1 time".into(),
        x.a_s,
        "clutter10 k = 1".into(),
        x.b_s,
        "s",
        x.ratio,
        None,
    ));
    ratios.extend(fine_cells(&robot, &k1, paired, target(1.5))?);
    // Memory of six locks on the default propagation grid (the estimate
    // checked before a run allocates), against 1 GiB.
    let k6 = WorkspaceSpec { locks: 6, method: Method::Propagate, ..Default::default() };
    let m6 = Problem::new(&robot, &free, &k6)?.memory(rayon::current_num_threads()).total() as f64;
    ratios.push(Ratio::new(
        "k = 6 propagation memory bound, default grid".into(),
        m6,
        "1 GiB".into(),
        (1u64 << 30) as f64,
        "bytes",
        target(1.0),
    ));
    let report = BenchReport {
        machine_threads: rayon::current_num_threads(),
        rows,
        propagation_vs_enumeration_k1: acc,
        self_collision_cost,
        scatter_limit,
        ratios,
    };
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
                met_text(r.meets_target),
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
        let sc = &report.self_collision_cost;
        let mut c = Table::new(&["case", "on s", "off s", "ratio", "target", "met"]).left(&[0]);
        c.row(vec![
            sc.case.clone(),
            sig3(sc.on_median_s),
            sig3(sc.off_median_s),
            format!("{:.2}", sc.ratio),
            sc.target_ratio.map_or("-".into(), |t| format!("{t}x")),
            met_text(sc.meets_target),
        ]);
        let x = &report.scatter_limit;
        let mut l = Table::new(&[
            "bitset",
            "threads",
            "writes",
            "median s",
            "writes/s",
            "arithmetic alone /s",
            "free k = 1 off /s",
            "limit / rate",
            "target",
            "met",
        ]);
        l.row(vec![
            vine_model::units::bytes_text(x.bytes as u128),
            x.threads.to_string(),
            x.writes.to_string(),
            sig3(x.median_s),
            sig3(x.writes_per_s),
            sig3(x.arithmetic_per_s),
            sig3(x.free_k1_off_samples_per_s),
            format!("{:.2}", x.ratio),
            x.target_ratio.map_or("-".into(), |t| format!("{t}x")),
            met_text(x.meets_target),
        ]);
        l.row(vec![
            vine_model::units::bytes_text(x.fine_bytes as u128),
            x.threads.to_string(),
            x.writes.to_string(),
            sig3(x.writes as f64 / x.fine_writes_per_s),
            sig3(x.fine_writes_per_s),
            "-".into(),
            "-".into(),
            format!(
                "({:.2}x slower than {})",
                x.writes_per_s / x.fine_writes_per_s,
                vine_model::units::bytes_text(x.bytes as u128)
            ),
            "-".into(),
            "-".into(),
        ]);
        let mut r =
            Table::new(&["target", "value", "baseline", "baseline value", "ratio", "target", "met"]).left(&[0, 2]);
        for x in &report.ratios {
            let v = |v: f64| {
                if x.unit == "bytes" {
                    vine_model::units::bytes_text(v as u128)
                } else {
                    format!("{} {}", sig3(v), x.unit)
                }
            };
            r.row(vec![
                x.what.clone(),
                v(x.value),
                x.baseline.clone(),
                v(x.baseline_value),
                format!("{:.2}", x.ratio),
                x.target_ratio.map_or("-".into(), |t| format!("{t}x")),
                met_text(x.meets_target),
            ]);
        }
        format!(
            "workspace engines on {} threads ({} timed runs per enumeration case after a warm-up; propagation runs once)\n{}\n\
             propagation against enumeration at k = 1 (5 mm x 5 deg intermediate grid):\n{}\n\
             self-collision cost (on and off in turn, runs each: {}; medians, and the median of each pair's ratio):\n{}\n\
             scatter limit (random bit writes into a bitset the size of the one-lock pose set, one per thread, \
             as many as that case's samples, {SCATTER_STREAMS} random streams each) against the one-lock free-space rate \
             without self-collision, and the kernel's arithmetic alone (the same number of tips binned, none written); \
             the second row writes into the set of 1 mm cells; every pass and the free-space run in turn, rounds: {}; \
             medians, the ratio the median of each round's own:\n{}\n\
             targets stated as ratios to a baseline of this run (each timed in turn with its baseline, medians, the ratio the median of each pair's own):\n{}",
            report.machine_threads,
            runs,
            t.render(),
            a.render(),
            sc.runs,
            c.render(),
            x.runs,
            l.render(),
            r.render()
        )
    })
}

#[derive(Serialize)]
struct DeviceReport {
    plan: String,
    device_time_s: f64,
    wall_s: f64,
    times_real_time: f64,
    target_times_real_time: Option<f64>,
    meets_target: Option<bool>,
    round_trips: usize,
    ack_median_ms: f64,
    ack_p99_ms: f64,
    telemetry_median_ms: f64,
    telemetry_p99_ms: f64,
}

fn percentile(v: &mut [f64], p: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * p).round() as usize]
}

/// The simulated robot executing a one-lock plan in-process (host, firmware
/// core and plant in lockstep) against the plan's device time; then command
/// round trips over a pseudo-terminal served in real time: to the device's
/// acknowledgement, and to the first telemetry frame that reports the
/// command applied.
fn device(a: BenchArgs) -> Result<()> {
    use std::sync::atomic::AtomicBool;
    use vine_host::link::{SerialLink, SimLink};
    use vine_host::session::Session;
    use vine_model::Pose;
    let robot = RobotParams::ucsb2021();
    let scene = Scene::built_in("overhead").expect("built-in");
    let req = vine_plan::PlanRequest {
        target: Pose::new(0.151, 0.272, 45f64.to_radians()),
        tol_position: 0.002,
        tol_heading: 2f64.to_radians(),
        max_locks: 1,
    };
    let p = vine_plan::plan(&robot, &scene, &req, &vine_plan::PlanOptions::default())?;
    let file = vine_host::plan_file::PlanFile::parse(&serde_json::to_string(&p)?, "bench plan")?;
    let runs = if a.quick { 1 } else { a.runs.max(1) };
    let stop = AtomicBool::new(false);
    let (mut walls, mut device_s) = (Vec::new(), 0.0);
    for _ in 0..runs {
        let mut s = Session::new(SimLink::new(vine_sim::SimDevice::new(&robot)?), None);
        let t = Instant::now();
        let r = vine_host::run::run_plan(&mut s, &file, &robot, scene.base, &Default::default(), &stop, &mut |_| {})?;
        walls.push(t.elapsed().as_secs_f64());
        device_s = r.seconds;
    }
    let wall = median(&mut walls);
    let speed = device_s / wall;
    // Round trips over a pseudo-terminal.
    let mut pty = vine_sim::pty::Pty::open()?;
    let path = pty.path().to_string();
    let serving = std::sync::Arc::new(AtomicBool::new(false));
    let flag = serving.clone();
    let r2 = robot.clone();
    let server = std::thread::spawn(move || -> std::io::Result<()> {
        let mut dev = vine_sim::SimDevice::new(&r2).map_err(std::io::Error::other)?;
        vine_sim::pty::serve(&mut pty, &mut dev, 1.0, &flag)
    });
    let mut s = Session::new(SerialLink::open(&path, vine_host::link::DEFAULT_BAUD)?, None);
    s.hello()?;
    s.configure(vine_host::run::limits_of(&robot))?;
    let n = if a.quick { 20 } else { 200 };
    let (mut ack, mut tel) = (Vec::with_capacity(n), Vec::with_capacity(n));
    for i in 0..n {
        let delta = if i % 2 == 0 { 1e-4 } else { -1e-4 };
        let msg = vine_protocol::HostMsg::Jog(vine_protocol::Jog { actuator: vine_protocol::Actuator::Main, delta });
        let (a, t) = round_trip(&mut s, msg)?;
        ack.push(a);
        tel.push(t);
    }
    serving.store(true, std::sync::atomic::Ordering::Relaxed);
    let _ = server.join();
    let target = (!a.quick).then_some(100.0);
    let report = DeviceReport {
        plan: format!("overhead, one lock, {} steps", file.steps.len()),
        device_time_s: device_s,
        wall_s: wall,
        times_real_time: speed,
        target_times_real_time: target,
        meets_target: target.map(|t| speed >= t),
        round_trips: n,
        ack_median_ms: percentile(&mut ack.clone(), 0.5),
        ack_p99_ms: percentile(&mut ack, 0.99),
        telemetry_median_ms: percentile(&mut tel.clone(), 0.5),
        telemetry_p99_ms: percentile(&mut tel, 0.99),
    };
    emit(&a.json, &report, || {
        let mut t = Table::new(&["case", "device s", "wall s", "x real time", "target", "met"]).left(&[0]);
        t.row(vec![
            format!("simulated robot in-process: {}", report.plan),
            sig3(report.device_time_s),
            sig3(report.wall_s),
            sig3(report.times_real_time),
            report.target_times_real_time.map_or("-".into(), |t| format!(">= {t}x")),
            met_text(report.meets_target),
        ]);
        let mut r = Table::new(&["round trip over a pseudo-terminal", "median ms", "p99 ms"]).left(&[0]);
        r.row(vec!["command to its acknowledgement".into(), sig3(report.ack_median_ms), sig3(report.ack_p99_ms)]);
        r.row(vec![
            "command to the telemetry reporting it applied".into(),
            sig3(report.telemetry_median_ms),
            sig3(report.telemetry_p99_ms),
        ]);
        format!("device stack ({runs} runs of the plan; {n} round trips)\n{}\n{}", t.render(), r.render())
    })
}

#[derive(Serialize)]
struct FitRow {
    fit: String,
    rows: usize,
    repeats: usize,
    median_us: f64,
    read_median_us: f64,
    fit_over_read: f64,
}

/// The calibration fits on `vine data synth KIND --seed 1` (the shipped
/// examples), each timed as the median of `runs` batches; the baseline is
/// parsing the same CSV text, the part every fit must do anyway.
fn fit(a: BenchArgs) -> Result<()> {
    use vine_calib::data::{Kind, parse};
    use vine_calib::{friction, growth, shape, synth, wrinkle};
    let robot = RobotParams::ucsb2021();
    let runs = if a.quick { 1 } else { a.runs.max(1) };
    let repeats = if a.quick { 2 } else { 50 };
    let cases: Vec<(&str, Kind, String)> = vec![
        ("wrinkle: K (r given)", Kind::Wrinkle, synth::wrinkle(&robot, 1).csv()),
        ("wrinkle: K and r (--fit-r)", Kind::Wrinkle, synth::wrinkle(&robot, 1).csv()),
        ("friction: mu, C; beta in two forms", Kind::Friction, synth::friction(&robot, 1).csv()),
        ("growth: P_g and G", Kind::Growth, synth::growth(&robot, 1).csv()),
        ("shape: 1 to 4 segments by BIC", Kind::Shape, synth::shape(1).csv()),
    ];
    let mut rows = Vec::new();
    for (i, (name, kind, text)) in cases.iter().enumerate() {
        let table = parse(text, "bench.csv", *kind)?;
        let once = |t: &vine_calib::data::Table| -> Result<()> {
            match i {
                0 | 1 => drop(wrinkle::fit(&wrinkle::points(t), robot.tendon_offset, i == 1)?),
                2 => drop(friction::fit(&friction::points(t), robot.locking_body_diameter)?),
                3 => drop(growth::fit(&growth::points(t))?),
                _ => {
                    let m: Vec<vine_model::Point2> =
                        t.rows.iter().map(|r| vine_model::Point2 { x: r.values[1], y: r.values[2] }).collect();
                    drop(shape::fit_shape(&m, shape::Segments::Auto { max: 4 })?)
                }
            }
            Ok(())
        };
        let (mut fits, mut reads) = (Vec::new(), Vec::new());
        for _ in 0..runs {
            let t = Instant::now();
            for _ in 0..repeats {
                std::hint::black_box(parse(std::hint::black_box(text), "bench.csv", *kind)?);
            }
            reads.push(t.elapsed().as_secs_f64() * 1e6 / repeats as f64);
            let t = Instant::now();
            for _ in 0..repeats {
                once(std::hint::black_box(&table))?;
            }
            fits.push(t.elapsed().as_secs_f64() * 1e6 / repeats as f64);
        }
        let (f, r) = (median(&mut fits), median(&mut reads));
        rows.push(FitRow {
            fit: name.to_string(),
            rows: table.rows.len(),
            repeats,
            median_us: f,
            read_median_us: r,
            fit_over_read: f / r,
        });
    }
    emit(&a.json, &rows, || {
        let mut t =
            Table::new(&["fit (synthetic example, seed 1)", "rows", "fit us", "read us", "fit / read"]).left(&[0]);
        for r in &rows {
            t.row(vec![
                r.fit.clone(),
                r.rows.to_string(),
                sig3(r.median_us),
                sig3(r.read_median_us),
                sig3(r.fit_over_read),
            ]);
        }
        format!(
            "calibration fits (median of {runs} batches of {repeats}; baseline: reading the same CSV text)\n{}",
            t.render()
        )
    })
}
