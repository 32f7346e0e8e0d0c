//! The device thread: the one owner of the host session. Commands from the
//! WebSocket clients arrive on a channel and are turned into protocol
//! messages (the device's own safety checks every one of them); every
//! telemetry frame becomes a [`View`] for the displays, during a plan run
//! too (through the session's observer).

use std::collections::VecDeque;
use std::io;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, mpsc};
use std::time::{Duration, Instant};

use tokio::sync::{broadcast, oneshot, watch};
use vine_host::link::{Link, PacedSimLink, SerialLink};
use vine_host::log::{Recorder, ShapeKind, body_points};
use vine_host::plan_file::{PlanFile, arcs, implied_segments};
use vine_host::run::{Control, EstopSource, Progress, Tolerance, limits_of, reel_positions, run_plan_with};
use vine_host::session::{HostError, Session, fault_text};
use vine_model::statics::hold_check;
use vine_model::{Pose, RobotParams, RobotState, Segment, tip_pose};
use vine_protocol::params::{DeviceParam, ParamKey};
use vine_protocol::{
    Actuator, DeviceState, Home, HomeMode, HostMsg, Jog, Layout, Limits, NackReason, Stats, Targets, Telemetry,
};

use crate::TermError;
use crate::protocol::{JogWhat, PointMm, PoseMm, Which};

/// How long one jog message moves (s): the page repeats it this often.
pub const JOG_S: f64 = 0.1;

/// A jog stream that goes quiet this long is ended by a stop.
pub const JOG_DEADMAN: Duration = Duration::from_millis(300);

/// Steering jogs move at this fraction of the device's tendon rate limit
/// (twice the planning speed): the planning speed.
const JOG_RATE: f64 = 0.5;

/// The link the terminal drives: the simulated robot in real time (or
/// faster), or a serial port.
pub enum TermLink {
    /// In this process (boxed: the simulated robot is large).
    Sim(Box<SimRobot>),
    /// A board or `vine sim-device --pty`.
    Serial(SerialLink),
}

/// The simulated robot the terminal runs in this process.
pub struct SimRobot {
    /// Its link, paced to the wall clock.
    pub link: PacedSimLink,
    /// How long it ran before its last reset: the session's clock goes on
    /// across a reset (the device's own starts again at 0), so the log's
    /// time never steps back.
    pub before: Duration,
    /// Its speed (times real time), kept across a reset.
    pub speed: f64,
    /// It starts (and restarts on a reset) as a board boots: no reel homed.
    pub unhomed: bool,
}

impl SimRobot {
    /// The simulated robot for `params` at `speed`, homed or not.
    pub fn new(params: &RobotParams, speed: f64, unhomed: bool) -> Result<Self, String> {
        let link = PacedSimLink::new(sim_device(params, unhomed)?, speed)?;
        Ok(SimRobot { link, before: Duration::ZERO, speed, unhomed })
    }

    /// Back at the base: a new robot (the plant too), homed as it started,
    /// its clock from zero; the session's clock runs on.
    fn reset(&mut self, params: &RobotParams) -> Result<Duration, String> {
        let ran = self.link.now();
        self.link = PacedSimLink::new(sim_device(params, self.unhomed)?, self.speed)?;
        self.before += ran;
        Ok(ran)
    }
}

fn sim_device(params: &RobotParams, unhomed: bool) -> Result<vine_sim::SimDevice, String> {
    let options = vine_sim::SimOptions { unhomed, ..Default::default() };
    vine_sim::SimDevice::with_options(params, vine_sim::PlantConfig::of(params), options).map_err(|e| e.to_string())
}

impl Link for TermLink {
    fn send(&mut self, bytes: &[u8]) -> io::Result<()> {
        match self {
            TermLink::Sim(s) => s.link.send(bytes),
            TermLink::Serial(l) => l.send(bytes),
        }
    }
    fn recv(&mut self, buf: &mut [u8], timeout: Duration) -> io::Result<usize> {
        match self {
            TermLink::Sim(s) => s.link.recv(buf, timeout),
            TermLink::Serial(l) => l.recv(buf, timeout),
        }
    }
    fn now(&self) -> Duration {
        match self {
            TermLink::Sim(s) => s.before + s.link.now(),
            TermLink::Serial(l) => l.now(),
        }
    }
}

/// What a client asks the device for.
#[derive(Debug)]
pub enum DevCmd {
    /// One jog step.
    Jog(JogWhat),
    /// Every reel stops, growth off.
    Stop,
    /// Emergency stop.
    EStop,
    /// Clear a latched fault.
    ClearFault,
    /// Lock the body as it stands.
    Lock,
    /// Release it.
    Unlock,
    /// A pressure set point (Pa).
    SetPressure(Which, f64),
    /// Run a plan.
    Execute(Box<PlanFile>),
    /// The simulated robot back at the base.
    ResetSim,
    /// The reel (by its index in the layout) is at its zero: its position
    /// reference from here (a person confirmed it; nothing moves).
    Home(usize),
    /// The controller went away: stop (no reply wanted).
    ControllerLost,
    /// The terminal is closing: stop the robot, finish the log, end the
    /// thread.
    Shutdown,
}

impl DevCmd {
    /// What the log's event says (a plan run is named, not dumped).
    fn label(&self, layout: Layout) -> String {
        match self {
            DevCmd::Jog(w) => format!("Jog({})", jog_name(*w)),
            DevCmd::SetPressure(w, pa) => format!("SetPressure({w:?}, {:.1} kPa)", pa / 1e3),
            DevCmd::Execute(p) => format!("Execute({} steps)", p.steps.len()),
            DevCmd::Home(i) => format!("Home({}, here as 0 mm)", layout.name(*i).unwrap_or("a reel")),
            other => format!("{other:?}"),
        }
    }

    /// How a reply's error starts (the message the page sent, in words).
    fn prefix(&self, layout: Layout) -> String {
        match self {
            DevCmd::Jog(w) => format!("jog {}", jog_name(*w)),
            DevCmd::Stop | DevCmd::ControllerLost | DevCmd::Shutdown => "stop".into(),
            DevCmd::EStop => "estop".into(),
            DevCmd::ClearFault => "clear_fault".into(),
            DevCmd::Lock => "lock".into(),
            DevCmd::Unlock => "unlock".into(),
            DevCmd::SetPressure(Which::Main, _) => "set_pressure main".into(),
            DevCmd::SetPressure(Which::Locking, _) => "set_pressure locking".into(),
            DevCmd::Execute(_) => "execute".into(),
            DevCmd::ResetSim => "reset_sim".into(),
            DevCmd::Home(i) => format!("home {}", layout.name(*i).unwrap_or("reel")),
        }
    }
}

/// A command with who sent it and where the answer goes.
pub struct Request {
    /// The command.
    pub cmd: DevCmd,
    /// Who sent it (for the log).
    pub client: u64,
    /// The message id, reported back in telemetry as `applied` once the
    /// device has applied it.
    pub id: Option<f64>,
    /// Ok (what was done) or a one-line reason.
    pub reply: Option<oneshot::Sender<Result<String, String>>>,
}

/// Flags the server sets while the device thread is busy with a run.
#[derive(Default)]
pub struct Flags {
    /// A plan is running.
    pub running: AtomicBool,
    /// Stop the run now.
    pub abort: AtomicBool,
    /// Hold before the next step.
    pub pause: AtomicBool,
    /// Why the run was told to stop (who and how), for its `aborted` event.
    pub why: Mutex<String>,
}

impl Flags {
    /// Stop the run now, saying why ("abort from client 3").
    pub fn stop_run(&self, why: String) {
        *self.why.lock().unwrap_or_else(|e| e.into_inner()) = why;
        self.abort.store(true, Ordering::Relaxed);
    }
}

/// A plan run's progress, as drawn.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct RunView {
    /// The step (0-based).
    pub step: usize,
    /// Steps in all.
    pub of: usize,
    /// What it does.
    pub note: String,
    /// Held before the next step.
    pub paused: bool,
}

/// The robot as the displays draw it (people's units).
#[derive(Clone, Debug, serde::Serialize)]
pub struct View {
    /// When it was made (not sent).
    #[serde(skip)]
    pub at: Option<Instant>,
    /// Device time (s).
    pub t_s: f64,
    /// Device state.
    pub state: &'static str,
    /// Latched faults, or "none".
    pub faults: String,
    /// Reel positions (mm): tendons, main, locking.
    pub reels_mm: Vec<f64>,
    /// Measured main pressure (kPa).
    pub main_kpa: f64,
    /// Measured locking pressure (kPa).
    pub locking_kpa: f64,
    /// Everted length (mm).
    pub length_mm: f64,
    /// The whole body (mm, world).
    pub body: Vec<PointMm>,
    /// Its locked part.
    pub locked: Vec<PointMm>,
    /// Where locked and free parts meet.
    pub lock_points: Vec<PointMm>,
    /// How far each locking body reaches along the body (mm).
    pub locking_mm: Vec<f64>,
    /// The tip.
    pub tip: PoseMm,
    /// The last command message id the device applied.
    pub applied: Option<f64>,
    /// A plan run's progress.
    pub run: Option<RunView>,
    /// Whether the drawn body is the robot's as far as the device can
    /// tell: false while any reason in `uncertain` holds.
    pub certain: bool,
    /// Why the drawn body may not be where the robot is (one line each).
    pub uncertain: Vec<String>,
    /// Whether the locked part is held: both locking bodies reach its end,
    /// its locks hold at the measured pressures (docs/MODEL.md hold check)
    /// and the locking pressure is at least a fifth of the robot's locking
    /// pressure. False when nothing is locked.
    pub locked_held: bool,
    /// The reels without a position reference, by name (empty: every reel
    /// is homed). Their positions count from where they were at power-up.
    pub unhomed: Vec<&'static str>,
    /// The device's control loop timing and link counts (none before any
    /// telemetry).
    pub stats: Option<Stats>,
}

impl View {
    /// Before any telemetry.
    pub fn offline() -> Self {
        View {
            at: None,
            t_s: 0.0,
            state: "offline",
            faults: "none".into(),
            reels_mm: Vec::new(),
            main_kpa: 0.0,
            locking_kpa: 0.0,
            length_mm: 0.0,
            body: Vec::new(),
            locked: Vec::new(),
            lock_points: Vec::new(),
            locking_mm: Vec::new(),
            tip: PoseMm { x_mm: 0.0, y_mm: 0.0, phi_deg: 0.0 },
            applied: None,
            run: None,
            certain: false,
            uncertain: vec!["offline: no telemetry from the device yet".into()],
            locked_held: false,
            unhomed: Vec::new(),
            stats: None,
        }
    }
}

/// What the observer needs beside a telemetry frame: shared by the device
/// loop (which changes it) and the session's observer (which reads it).
struct Shared {
    locked: Vec<Segment>,
    run: Option<RunView>,
    /// (device sequence number, message id), oldest first.
    pending: VecDeque<(u32, f64)>,
    applied: Option<f64>,
    /// The locked part was held at some frame since it was locked.
    held_once: bool,
    /// Doubts that last (until unlocked or reset): the locked part lost
    /// its hold; the device restarted and its reels count from 0 again.
    lock_doubt: Option<String>,
    body_doubt: Option<String>,
    /// The device's reels (from its handshake).
    layout: Layout,
}

impl Default for Shared {
    fn default() -> Self {
        Shared {
            locked: Vec::new(),
            run: None,
            pending: VecDeque::new(),
            applied: None,
            held_once: false,
            lock_doubt: None,
            body_doubt: None,
            layout: Layout::PLANAR,
        }
    }
}

fn state_name(s: DeviceState) -> &'static str {
    match s {
        DeviceState::Idle => "idle",
        DeviceState::Running => "running",
        DeviceState::Holding => "holding",
        DeviceState::Fault => "fault",
        DeviceState::EStopped => "estopped",
        DeviceState::Homing => "homing",
    }
}

/// The reels of `t` without a position reference, by name.
fn unhomed(layout: Layout, t: &Telemetry) -> Vec<&'static str> {
    (0..t.reels.len()).filter(|&i| t.homed & (1 << i) == 0).filter_map(|i| layout.name(i)).collect()
}

/// `names` as a person reads a list: "a", "a and b", "a, b and c".
fn listed(names: &[&str]) -> String {
    match names {
        [] => String::new(),
        [one] => (*one).to_string(),
        [rest @ .., last] => format!("{} and {last}", rest.join(", ")),
    }
}

fn mm(points: Vec<(f64, f64)>) -> Vec<PointMm> {
    points.into_iter().map(|(x, y)| [x * 1e3, y * 1e3]).collect()
}

/// The view of one telemetry frame.
fn view_of(params: &RobotParams, base: Pose, t: &Telemetry, shared: &mut Shared) -> View {
    while let Some(&(seq, id)) = shared.pending.front() {
        if seq > t.last_applied {
            break;
        }
        shared.applied = Some(id);
        shared.pending.pop_front();
    }
    let reels = reel_positions(t);
    let r = params.tendon_offset;
    let segs = implied_segments(&reels, &shared.locked);
    let all = arcs(&segs, r);
    let locked_arcs = arcs(&shared.locked, r);
    let length: f64 = segs.iter().map(|s| s.length).sum();
    let lock_points = if shared.locked.iter().any(|s| s.length > 0.0) {
        let p = base.compose(tip_pose(&locked_arcs));
        vec![[p.x * 1e3, p.y * 1e3]]
    } else {
        Vec::new()
    };
    let tip = base.compose(tip_pose(&all));
    let locked_held = holds(params, &shared.locked, t);
    if locked_held {
        shared.held_once = true;
    } else if shared.held_once && shared.lock_doubt.is_none() {
        shared.lock_doubt = Some(format!(
            "the lock lost its hold at {:.1} s (main {:.1}, locking {:.1} kPa) and may have slipped; \
             Unlock redraws the body from the reels",
            t.time_us as f64 * 1e-6,
            t.main_pressure_pa as f64 / 1e3,
            t.locking_pressure_pa as f64 / 1e3
        ));
    }
    let mut uncertain = Vec::new();
    let unhomed = unhomed(shared.layout, t);
    match t.state {
        DeviceState::EStopped => uncertain
            .push("e-stopped: every motor off and both pressures vented; the body may sag or spring back".to_string()),
        DeviceState::Fault => uncertain.push(format!(
            "fault ({}): the device stopped; the body may not be where its reels say",
            fault_text(t.faults)
        )),
        DeviceState::Homing => uncertain.push(
            "homing: the device is seeking a reel's stop; that reel's position means nothing until the stop is found"
                .to_string(),
        ),
        _ => {}
    }
    if !unhomed.is_empty() {
        uncertain.push(format!(
            "not homed: {}: their positions count from where they were at power-up, so the body is drawn from \
             positions that may not be the robot's and their travel limits are not checked; home each at its zero",
            unhomed.join(", ")
        ));
    }
    if !shared.locked.is_empty() && !locked_held && !shared.held_once {
        uncertain.push(format!(
            "locking: the locked part is not held yet (locking {:.1} kPa)",
            t.locking_pressure_pa as f64 / 1e3
        ));
    }
    uncertain.extend(shared.lock_doubt.iter().cloned());
    uncertain.extend(shared.body_doubt.iter().cloned());
    View {
        at: Some(Instant::now()),
        t_s: t.time_us as f64 * 1e-6,
        state: state_name(t.state),
        faults: if t.faults == 0 { "none".into() } else { fault_text(t.faults) },
        reels_mm: reels.iter().map(|x| x * 1e3).collect(),
        main_kpa: t.main_pressure_pa as f64 / 1e3,
        locking_kpa: t.locking_pressure_pa as f64 / 1e3,
        length_mm: length * 1e3,
        body: mm(body_points(base, &all)),
        locked: if locked_arcs.iter().any(|a| a.length > 0.0) {
            mm(body_points(base, &locked_arcs))
        } else {
            Vec::new()
        },
        lock_points,
        // A locking body advances half its payout, like the main body.
        locking_mm: reels.iter().skip(3).map(|x| (x / 2.0 * 1e3).min(length * 1e3).max(0.0)).collect(),
        tip: PoseMm::of(tip),
        applied: shared.applied,
        run: shared.run.clone(),
        certain: uncertain.is_empty(),
        uncertain,
        locked_held,
        unhomed,
        stats: Some(t.stats),
    }
}

/// Whether `locked` (non-empty) holds at the frame's measured pressures:
/// both locking bodies out to its end, every lock's friction at least its
/// tension (the hold check the plan runs use), and the locking pressure at
/// least a fifth of the robot's locking pressure (a straight lock needs no
/// friction, yet a vented lock holds nothing).
fn holds(params: &RobotParams, locked: &[Segment], t: &Telemetry) -> bool {
    let locked: Vec<Segment> = locked.iter().copied().filter(|s| s.length > 0.0).collect();
    if locked.is_empty() || (t.locking_pressure_pa as f64) < 0.2 * params.max_locking_pressure {
        return false;
    }
    // Both locking bodies reach the end of the locked part (each advances
    // half its reel's payout), within 2 mm.
    let length: f64 = locked.iter().map(|s| s.length).sum();
    let reels = reel_positions(t);
    if reels.iter().skip(3).take(2).any(|x| x / 2.0 < length - 0.002) || reels.len() < 5 {
        return false;
    }
    match RobotState::from_segments(locked, Segment::default(), params) {
        Ok(state) => hold_check(params, &state, t.main_pressure_pa as f64, t.locking_pressure_pa as f64).holds(),
        Err(_) => false,
    }
}

/// Start of the device thread: open, handshake, configure, and the targets
/// a robot waits with (the main body at its hold pressure).
pub struct Device {
    session: Session<TermLink>,
    params: RobotParams,
    base: Pose,
    limits: Limits,
    shared: Arc<Mutex<Shared>>,
    flags: Arc<Flags>,
    events: broadcast::Sender<String>,
    /// Set points the terminal last chose (Pa).
    main_pa: f64,
    locking_pa: f64,
    growing: bool,
    /// Where the terminal last sent the locking reels (m; lock and unlock
    /// set it), so a later command that holds the other reels where they
    /// are does not stop the locking bodies half way out. `None`: held
    /// where they are.
    locking_goal: Option<[f64; 2]>,
    /// When the last jog came (wall time: the page repeats jogs in wall
    /// time, whatever the simulated robot's speed).
    last_jog: Option<Instant>,
    last_shape: Duration,
    /// The device's reels (from its handshake).
    layout: Layout,
    /// The largest jog of a reel without a position reference (m, the
    /// device's parameter): also the most one press moves such a reel.
    unhomed_jog_max: f64,
    /// How far the present press (jogs until a stop) moved each reel (m).
    press: [f64; 5],
    /// `vine estop` from this computer (the control socket of a serial
    /// port the terminal holds).
    estop_source: Option<Box<dyn EstopSource + Send>>,
}

/// What an emergency stop from outside the terminal says (the page shows
/// it as a message; a run it ends, as its reason).
const OUTSIDE_ESTOP: &str = "emergency stop from `vine estop` on this computer: every motor off, both pressures \
                             vented; press Clear fault once it is safe";

/// The JSON of a run event.
fn event(fields: serde_json::Value) -> String {
    let mut v = serde_json::json!({"type": "run"});
    if let (Some(o), Some(f)) = (v.as_object_mut(), fields.as_object()) {
        o.extend(f.clone());
    }
    v.to_string()
}

impl Device {
    /// Open `link`, shake hands, configure the robot's limits, and hold the
    /// main body at its hold pressure. `log` records every frame (MCAP).
    pub fn open(
        link: TermLink,
        params: RobotParams,
        base: Pose,
        log: Option<Recorder>,
        flags: Arc<Flags>,
        events: broadcast::Sender<String>,
        view: watch::Sender<Arc<View>>,
    ) -> Result<Self, HostError> {
        let mut session = Session::new(link, log);
        let shared = Arc::new(Mutex::new(Shared::default()));
        let (p, b, sh) = (params.clone(), base, shared.clone());
        session.set_observer(Some(Box::new(move |t: &Telemetry| {
            let v = match sh.lock() {
                Ok(mut s) => view_of(&p, b, t, &mut s),
                Err(_) => return,
            };
            view.send_replace(Arc::new(v));
        })));
        let limits = limits_of(&params);
        let mut d = Device {
            session,
            main_pa: params.hold_pressure,
            locking_pa: 0.0,
            params,
            base,
            limits,
            shared,
            flags,
            events,
            growing: false,
            locking_goal: None,
            last_jog: None,
            last_shape: Duration::ZERO,
            layout: Layout::PLANAR,
            unhomed_jog_max: 0.0,
            press: [0.0; 5],
            estop_source: None,
        };
        if let Err(e) = d.start() {
            // Shaken hands and then refused: the session still ends
            // cleanly, so the next host finds the device unlatched.
            let _ = d.session.goodbye();
            let Device { session, .. } = d;
            let _ = session.finish();
            return Err(e);
        }
        Ok(d)
    }

    /// Take emergency stops from `source` too (`vine estop` through the
    /// control socket of the port this terminal holds).
    pub fn with_estop(mut self, source: Box<dyn EstopSource + Send>) -> Self {
        self.estop_source = Some(source);
        self
    }

    /// The device's reels.
    pub fn layout(&self) -> Layout {
        self.layout
    }

    /// The largest jog of an unhomed reel (m): the most one press moves it.
    pub fn unhomed_jog_max(&self) -> f64 {
        self.unhomed_jog_max
    }

    /// Handshake, limits, hold pressure (once every reel is homed: until
    /// then the device takes no targets, and holds as it is).
    fn start(&mut self) -> Result<(), HostError> {
        let hello = self.session.hello()?;
        self.layout = Layout { tendons: hello.limits.tendons, locking: hello.limits.locking_bodies };
        self.lock_shared().layout = self.layout;
        self.session.configure(self.limits)?;
        // An f32 in metres: to the micrometre, as it was set.
        let max = self.session.get_param(ParamKey::Device(DeviceParam::UnhomedJogMax).id())?;
        self.unhomed_jog_max = (f64::from(max) * 1e6).round() / 1e6;
        self.session.poll(Duration::from_millis(30))?;
        self.main_pa = self.params.hold_pressure;
        self.locking_pa = 0.0;
        self.growing = false;
        self.locking_goal = None;
        self.press = [0.0; 5];
        let unhomed = self.unhomed_now();
        if !unhomed.is_empty() {
            self.log_event(&format!(
                "terminal: not homed: {}; the device holds as it is until every reel is homed",
                unhomed.join(", ")
            ));
            return Ok(());
        }
        // What is locked stays as it was (nothing moved it); whether it is
        // held is the telemetry's to say.
        let t = self.targets(None);
        match self.session.command(HostMsg::SetTargets(t)) {
            // Telemetry older than a reset of the reels' references.
            Err(HostError::Refused { reason: NackReason::Unhomed, .. }) => Ok(()),
            r => r,
        }
    }

    /// The reels without a position reference now, by name.
    fn unhomed_now(&self) -> Vec<&'static str> {
        self.session.telemetry().map(|t| unhomed(self.layout, t)).unwrap_or_default()
    }

    /// Whether reel `i` has a position reference (as far as the last
    /// telemetry tells; before any, it is taken as not).
    fn homed(&self, i: usize) -> bool {
        self.session.telemetry().is_some_and(|t| t.homed & (1 << i) != 0)
    }

    /// Nothing is locked, and no doubt about a lock remains.
    fn forget_lock(&self) {
        let mut s = self.lock_shared();
        s.locked.clear();
        s.held_once = false;
        s.lock_doubt = None;
    }

    fn lock_shared(&self) -> std::sync::MutexGuard<'_, Shared> {
        // A panic while holding it cannot leave it inconsistent (plain data).
        self.shared.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// The reels as measured (m): tendons A, B, main, locking A, B.
    fn positions(&self) -> [f64; 5] {
        let mut p = [0.0; 5];
        if let Some(t) = self.session.telemetry() {
            for (o, r) in p.iter_mut().zip(reel_positions(t)) {
                *o = r;
            }
        }
        p
    }

    /// Targets holding the reels where they are (or at `reels`), at the
    /// terminal's pressures.
    fn targets(&self, reels: Option<[f64; 5]>) -> Targets {
        let r = reels.unwrap_or_else(|| self.positions());
        let mut tendons = heapless::Vec::new();
        let mut locking = heapless::Vec::new();
        // Two tendons and two locking bodies fit the protocol's capacity.
        let _ = tendons.push(r[0].min(0.0) as f32);
        let _ = tendons.push(r[1].min(0.0) as f32);
        let main = r[2].max(0.0);
        let goal = match (reels, self.locking_goal) {
            (None, Some(g)) => g,
            _ => [r[3], r[4]],
        };
        let _ = locking.push(goal[0].clamp(0.0, main) as f32);
        let _ = locking.push(goal[1].clamp(0.0, main) as f32);
        Targets {
            tendons_m: tendons,
            main_reel_m: main as f32,
            locking_reels_m: locking,
            main_pressure_pa: self.main_pa as f32,
            locking_pressure_pa: self.locking_pa as f32,
            grow: self.growing,
        }
    }

    /// Send `msg` and wait for the device's answer; an applied command's
    /// id is reported back in telemetry once the device has applied it.
    fn send(&mut self, msg: HostMsg, id: Option<f64>) -> Result<(), HostError> {
        let r = self.session.command(msg);
        if r.is_ok()
            && let Some(id) = id
        {
            let seq = self.session.last_seq();
            let mut s = self.lock_shared();
            s.pending.push_back((seq, id));
            while s.pending.len() > 64 {
                s.pending.pop_front();
            }
        }
        r
    }

    /// [`Device::send`], a refusal in the terminal's words.
    fn command(&mut self, msg: HostMsg, id: Option<f64>) -> Result<(), String> {
        self.send(msg, id).map_err(|e| self.said(&e))
    }

    /// What a refusal means here, and what to press about it (the
    /// session's own words name the command line's tools, which cannot
    /// reach a device this terminal holds).
    fn said(&self, e: &HostError) -> String {
        match e {
            HostError::Refused { reason: NackReason::Unhomed, .. } => {
                let names = self.unhomed_now();
                let (who, them) = match names.as_slice() {
                    [] => ("a reel is".to_string(), "it"),
                    [one] => (format!("{one} is"), "it"),
                    many => (format!("{} are", listed(many)), "each"),
                };
                format!(
                    "the device refused it: {who} not homed (until every reel is, it takes no targets, and moves \
                     an unhomed reel by jogs of at most {} mm); home {them} first (Home here, once at its zero)",
                    vine_model::units::number_text(self.unhomed_jog_max * 1e3)
                )
            }
            HostError::Refused { reason: NackReason::Busy, .. } => "the device refused it: it is busy (homing a \
                 reel, or moving where that is not allowed); press Stop, wait until it holds, and try again"
                .to_string(),
            HostError::Refused { reason: NackReason::Faulted, .. } => format!(
                "the device refused it: a fault is latched ({}); press Clear fault once it is safe",
                fault_text(self.session.faults())
            ),
            HostError::Refused { reason: NackReason::Unsafe, .. } => "the device refused it as unsafe: outside the \
                 limits in force (a reel's travel, the side-arc limit or a pressure cap); nothing moved"
                .to_string(),
            HostError::EStopped => {
                "the device is emergency-stopped: nothing moves until Clear fault (press it once it is safe)".into()
            }
            HostError::EStopRequested => OUTSIDE_ESTOP.to_string(),
            other => other.to_string(),
        }
    }

    fn log_event(&mut self, text: &str) {
        let at = self.session.log_time();
        if let Some(rec) = self.session.recorder() {
            // A log write failing is reported by the next command's log.
            let _ = rec.event(at, text);
        }
    }

    /// Growth off: the main pressure back to the hold pressure.
    fn end_growth(&mut self) -> Result<(), String> {
        if !self.growing {
            return Ok(());
        }
        self.growing = false;
        self.main_pa = self.main_pa.min(self.params.hold_pressure);
        let t = self.targets(None);
        self.command(HostMsg::SetTargets(t), None)
    }

    fn stop(&mut self, id: Option<f64>) -> Result<String, String> {
        self.last_jog = None;
        // A new press starts from here.
        self.press = [0.0; 5];
        self.command(HostMsg::Stop, id)?;
        self.end_growth()?;
        Ok("stopped".into())
    }

    fn jog(&mut self, what: JogWhat, id: Option<f64>) -> Result<String, String> {
        let l = self.limits;
        let p = self.positions();
        let (actuator, delta) = match what {
            JogWhat::Grow => {
                if !self.growing {
                    self.growing = true;
                    self.main_pa = self.params.grow_pressure;
                    let t = self.targets(None);
                    if let Err(e) = self.command(HostMsg::SetTargets(t), None) {
                        self.growing = false;
                        self.main_pa = self.params.hold_pressure;
                        return Err(e);
                    }
                }
                // The payout keeps pace with eversion at the grow pressure
                // (the device's main rate limit is that rate).
                (Actuator::Main, l.main_rate_max_m_s as f64 * JOG_S)
            }
            JogWhat::Retract => {
                self.end_growth()?;
                let room = p[2] - p[3].max(p[4]).max(0.0);
                if room <= 1e-4 {
                    return Err("the main reel is at its locking bodies (or at 0 mm): nothing to take in".into());
                }
                (Actuator::Main, -(JOG_RATE * l.main_rate_max_m_s as f64 * JOG_S).min(room))
            }
            JogWhat::Left | JogWhat::Right => {
                // Left bends toward -x: pull tendon A, or first give tendon
                // B back (docs/MODEL.md: dB < 0 bends toward +x).
                let (pull, give) = if what == JogWhat::Left { (0u8, 1u8) } else { (1, 0) };
                let step = JOG_RATE * l.tendon_rate_max_m_s as f64 * JOG_S;
                if p[give as usize] < -1e-5 {
                    (Actuator::Tendon(give), step.min(-p[give as usize]))
                } else {
                    (Actuator::Tendon(pull), -step)
                }
            }
        };
        // A reel without a position reference moves at most the device's
        // unhomed jog in one press (the device bounds each jog; a held
        // button would add them up without end).
        let reel = match actuator {
            Actuator::Tendon(i) => Some(usize::from(i)),
            Actuator::Main => Some(self.layout.main()),
            Actuator::Locking(i) => Some(self.layout.main() + 1 + usize::from(i)),
            Actuator::MainPressure | Actuator::LockingPressure => None,
        };
        let mut delta = delta;
        if let Some(i) = reel.filter(|&i| i < self.press.len() && !self.homed(i)) {
            let left = self.unhomed_jog_max - self.press[i];
            if left < 1e-4 {
                return Err(format!(
                    "{} is not homed, so one press moves it at most {} mm (its travel limits are unknown until it \
                     is homed); let go and press again to go on, or home it",
                    self.layout.name(i).unwrap_or("the reel"),
                    vine_model::units::number_text(self.unhomed_jog_max * 1e3)
                ));
            }
            delta = delta.signum() * delta.abs().min(left);
        }
        self.last_jog = Some(Instant::now());
        self.command(HostMsg::Jog(Jog { actuator, delta: delta as f32 }), id)?;
        if let Some(i) = reel.filter(|&i| i < self.press.len()) {
            self.press[i] += delta.abs();
        }
        Ok(format!("jog {}", jog_name(what)))
    }

    fn lock(&mut self, id: Option<f64>) -> Result<String, String> {
        let p = self.positions();
        let segs: Vec<Segment> =
            implied_segments(&p, &self.lock_shared().locked).into_iter().filter(|s| s.length > 1e-6).collect();
        if segs.is_empty() {
            return Err("lock: nothing is everted yet; grow first".into());
        }
        self.end_growth()?;
        self.locking_pa = self.params.max_locking_pressure;
        let mut reels = p;
        reels[3] = p[2];
        reels[4] = p[2];
        let t = self.targets(Some(reels));
        self.command(HostMsg::SetTargets(t), id)?;
        self.locking_goal = Some([reels[3], reels[4]]);
        let n = segs.len();
        {
            // A doubt about a part locked before stays: that part is in
            // the new lock as it was drawn.
            let mut s = self.lock_shared();
            s.locked = segs;
            s.held_once = false;
        }
        Ok(format!("locked ({n} segment(s))"))
    }

    fn unlock(&mut self, id: Option<f64>) -> Result<String, String> {
        self.locking_pa = 0.0;
        let mut reels = self.positions();
        reels[3] = 0.0;
        reels[4] = 0.0;
        let t = self.targets(Some(reels));
        self.command(HostMsg::SetTargets(t), id)?;
        self.locking_goal = Some([0.0, 0.0]);
        self.forget_lock();
        Ok("unlocked".into())
    }

    fn set_pressure(&mut self, which: Which, pa: f64, id: Option<f64>) -> Result<String, String> {
        let l = self.limits;
        let (name, cap, what) = match which {
            Which::Main => (
                "main",
                if self.growing { l.main_pressure_max_pa } else { l.growth_threshold_pa },
                "the growth threshold; only growing goes above it",
            ),
            Which::Locking => ("locking", l.locking_pressure_max_pa, "the locking cap"),
        };
        let cap = cap as f64;
        if !(0.0..=cap).contains(&pa) {
            return Err(format!(
                "set_pressure {name} = {:.1} kPa: expected 0 to {:.1} kPa ({what})",
                pa / 1e3,
                cap / 1e3
            ));
        }
        let old = (self.main_pa, self.locking_pa);
        match which {
            Which::Main => self.main_pa = pa,
            Which::Locking => self.locking_pa = pa,
        }
        let t = self.targets(None);
        self.command(HostMsg::SetTargets(t), id).inspect_err(|_| (self.main_pa, self.locking_pa) = old)?;
        Ok("pressure set".into())
    }

    fn estop(&mut self, id: Option<f64>) -> Result<String, String> {
        self.last_jog = None;
        self.growing = false;
        match self.send(HostMsg::EStop, id) {
            // Already e-stopped: it stays so.
            Ok(()) | Err(HostError::EStopped) => {}
            Err(e) => return Err(self.said(&e)),
        }
        // Both pressures are vented. What was locked is still drawn where
        // it was (nothing moved it); the telemetry tells that it is no
        // longer held, and the body is drawn as uncertain.
        self.main_pa = 0.0;
        self.locking_pa = 0.0;
        Ok("emergency stop: every motor off, both pressures vented; clear the fault to go on".into())
    }

    fn clear_fault(&mut self, id: Option<f64>) -> Result<String, String> {
        self.command(HostMsg::ClearFault, id)?;
        self.start().map_err(|e| self.said(&e))?;
        let unhomed = self.unhomed_now();
        if unhomed.is_empty() {
            Ok("cleared: the device holds the body at the hold pressure".into())
        } else {
            Ok(format!("cleared: the device holds as it is; not homed: {}", unhomed.join(", ")))
        }
    }

    fn reset_sim(&mut self) -> Result<String, String> {
        let ran = match self.session.link_mut() {
            TermLink::Sim(sim) => sim.reset(&self.params)?,
            TermLink::Serial(_) => return Err("the device is a serial port, not the simulated robot".into()),
        };
        self.session.device_restarted();
        self.forget_lock();
        self.lock_shared().body_doubt = None;
        self.log_event(&format!(
            "terminal: the simulated robot was reset after {:.3} s of its time; its clock starts again at 0 s, \
             the log's runs on",
            ran.as_secs_f64()
        ));
        self.start().map_err(|e| self.said(&e))?;
        let unhomed = self.unhomed_now();
        if unhomed.is_empty() {
            Ok("the simulated robot is back at the base".into())
        } else {
            Ok(format!("the simulated robot is back at the base, not homed ({}), as it started", unhomed.join(", ")))
        }
    }

    /// Reel `i` is at its zero (a person said so): its reference from here.
    /// Nothing moves; the device takes it only at rest (idle or holding).
    fn home(&mut self, i: usize, id: Option<f64>) -> Result<String, String> {
        let name = self.layout.name(i).ok_or_else(|| format!("the device has no reel {i}"))?;
        let reel = u8::try_from(i).map_err(|_| format!("the device has no reel {i}"))?;
        match self.session.telemetry().map(|t| t.state) {
            Some(DeviceState::EStopped) => {
                return Err("the device is emergency-stopped: press Clear fault first".into());
            }
            Some(DeviceState::Fault) => {
                return Err(format!(
                    "a fault is latched ({}): press Clear fault first",
                    fault_text(self.session.faults())
                ));
            }
            _ => {}
        }
        // "Here" is where the reels stand still: a press that just ended
        // is let settle first (the device takes a reference only at rest).
        let running = |d: &Self| d.session.telemetry().is_some_and(|t| t.state == DeviceState::Running);
        if running(self) {
            self.stop(None)?;
            let until = self.session.now() + Duration::from_secs(1);
            while running(self) && self.session.now() < until {
                self.session.poll(Duration::from_millis(10)).map_err(|e| self.said(&e))?;
            }
        }
        self.command(HostMsg::Home(Home { reel, mode: HomeMode::Here { position_m: 0.0 } }), id)?;
        self.press[i] = 0.0;
        self.log_event(&format!("terminal: {name} homed here as 0 mm (its zero, confirmed on the page)"));
        Ok(format!("{name} homed here: its position is now 0 mm and its travel limits count from there"))
    }

    fn execute(&mut self, plan: &PlanFile) -> Result<String, String> {
        let p = self.positions();
        let unhomed = self.unhomed_now();
        if !unhomed.is_empty() {
            return Err(format!(
                "{} {} not homed: a plan needs every reel's position reference; home {} first (Home here, once at \
                 its zero)",
                listed(&unhomed),
                if unhomed.len() == 1 { "is" } else { "are" },
                if unhomed.len() == 1 { "it" } else { "each" }
            ));
        }
        // Every plan starts at the base: nothing everted, nothing locked,
        // the tendons slack (as `vine run` checks, within its tolerance).
        let tol = Tolerance::default().start_m;
        if let Some((i, x)) = p.iter().copied().enumerate().find(|(_, x)| x.abs() > tol) {
            let name = self.layout.name(i).unwrap_or("a");
            let how = if i == self.layout.main() {
                "retract to 0 mm first"
            } else if i < self.layout.main() {
                "steer back to 0 mm first"
            } else {
                "unlock first"
            };
            return Err(format!(
                "a plan starts at the base and the {name} reel is at {:.1} mm (within {} mm of 0 needed); {how}{}",
                x * 1e3,
                vine_model::units::number_text(tol * 1e3),
                if matches!(self.session.link(), TermLink::Sim(..)) { " (or reset the simulated robot)" } else { "" }
            ));
        }
        let f = self.flags.clone();
        f.abort.store(false, Ordering::Relaxed);
        f.why.lock().unwrap_or_else(|e| e.into_inner()).clear();
        f.pause.store(false, Ordering::Relaxed);
        f.running.store(true, Ordering::Relaxed);
        self.last_jog = None;
        self.log_event("terminal: plan run starts");
        let (shared, events, n) = (self.shared.clone(), self.events.clone(), plan.steps.len());
        let steps = plan.steps.clone();
        let set_run = |f: &dyn Fn(&mut Shared)| {
            let mut s = shared.lock().unwrap_or_else(|e| e.into_inner());
            f(&mut s);
        };
        self.forget_lock();
        set_run(&|s| s.run = Some(RunView { step: 0, of: n, note: String::new(), paused: false }));
        let mut progress = |p: &Progress| match p {
            Progress::Step { index, of, note } => {
                set_run(&|s| s.run = Some(RunView { step: *index, of: *of, note: note.clone(), paused: false }));
                let _ = events.send(event(serde_json::json!({"event": "step", "step": index, "of": of, "note": note})));
            }
            Progress::Reached { index, tip_error_m, heading_error_rad, .. } => {
                if let Some(st) = steps.get(*index)
                    && st.action == "lock"
                {
                    let segs = st.segments();
                    set_run(&|s| {
                        s.locked = segs.clone();
                        s.held_once = false;
                    });
                }
                let _ = events.send(event(serde_json::json!({
                    "event": "reached", "step": index, "of": n,
                    "tip_error_mm": tip_error_m * 1e3, "heading_error_deg": heading_error_rad.to_degrees()
                })));
            }
            Progress::Paused { .. } => {
                set_run(&|s| {
                    if let Some(r) = &mut s.run {
                        r.paused = true;
                    }
                });
                let _ = events.send(event(serde_json::json!({"event": "paused"})));
            }
            Progress::Resumed { .. } => {
                set_run(&|s| {
                    if let Some(r) = &mut s.run {
                        r.paused = false;
                    }
                });
                let _ = events.send(event(serde_json::json!({"event": "resumed"})));
            }
        };
        let ctl = Control {
            stop: &f.abort,
            pause: Some(&f.pause),
            estop: self.estop_source.as_deref().map(|s| s as &dyn EstopSource),
        };
        let r =
            run_plan_with(&mut self.session, plan, &self.params, self.base, &Tolerance::default(), &ctl, &mut progress);
        f.running.store(false, Ordering::Relaxed);
        set_run(&|s| s.run = None);
        // What the device holds now: the last step's targets.
        self.growing = false;
        self.locking_goal = None;
        self.main_pa = plan.pressures.hold_kpa * 1e3;
        self.locking_pa = if self.lock_shared().locked.is_empty() { 0.0 } else { plan.pressures.locking_kpa * 1e3 };
        match r {
            Ok(rep) => {
                let msg = format!(
                    "done: {} steps in {:.1} s; the body the telemetry implies ends {:.2} mm from the plan's tip",
                    rep.steps,
                    rep.seconds,
                    rep.max_tip_error_m * 1e3
                );
                self.log_event(&format!("terminal: {msg}"));
                let _ = self.events.send(event(serde_json::json!({
                    "event": "done", "tip_error_mm": rep.max_tip_error_m * 1e3, "seconds": rep.seconds,
                    "final_tip": PoseMm::of(rep.final_tip), "planned_tip": PoseMm::of(rep.planned_tip)
                })));
                Ok(msg)
            }
            Err(HostError::Interrupted) => {
                let why = std::mem::take(&mut *self.flags.why.lock().unwrap_or_else(|e| e.into_inner()));
                let msg = if why.is_empty() {
                    "aborted: the robot was told to stop".to_string()
                } else {
                    format!("aborted: {why}; the robot was told to stop")
                };
                self.log_event(&format!("terminal: {msg}"));
                let _ = self.events.send(event(serde_json::json!({"event": "aborted", "message": msg})));
                Err(msg)
            }
            Err(e) => {
                if matches!(e, HostError::EStopRequested | HostError::EStopped) {
                    // Both pressures vented.
                    self.main_pa = 0.0;
                    self.locking_pa = 0.0;
                }
                let msg = self.said(&e);
                self.log_event(&format!("terminal: run failed: {msg}"));
                let _ = self.events.send(event(serde_json::json!({"event": "failed", "message": msg})));
                Err(msg)
            }
        }
    }

    fn handle(&mut self, req: Request) {
        let Request { cmd, client, id, reply } = req;
        self.log_event(&format!("client {client}: {}", cmd.label(self.layout)));
        let prefix = cmd.prefix(self.layout);
        let r = match cmd {
            DevCmd::Jog(w) => self.jog(w, id),
            DevCmd::Stop => self.stop(id),
            DevCmd::EStop => self.estop(id),
            DevCmd::ClearFault => self.clear_fault(id),
            DevCmd::Lock => self.lock(id),
            DevCmd::Unlock => self.unlock(id),
            DevCmd::SetPressure(w, pa) => self.set_pressure(w, pa, id),
            DevCmd::Execute(plan) => self.execute(&plan),
            DevCmd::ResetSim => self.reset_sim(),
            DevCmd::Home(i) => self.home(i, id),
            DevCmd::ControllerLost | DevCmd::Shutdown => self.stop(None),
        };
        // Every refusal says what it refuses.
        let r = r.map_err(|e| if e.starts_with(&prefix) { e } else { format!("{prefix}: {e}") });
        if let Some(tx) = reply {
            let _ = tx.send(r);
        }
    }

    /// An emergency stop asked from outside (`vine estop`): sent, answered,
    /// logged, and told to every page.
    fn outside_estop(&mut self) {
        let r = self.estop(None);
        if let Some(s) = &self.estop_source {
            s.answered(r.is_ok());
        }
        let text = match &r {
            Ok(_) => OUTSIDE_ESTOP.to_string(),
            Err(e) => format!("`vine estop` on this computer asked for an emergency stop, and it failed: {e}"),
        };
        self.log_event(&format!("terminal: {text}"));
        let _ = self.events.send(serde_json::json!({"type": "error", "id": null, "message": text}).to_string());
    }

    /// The end of the thread: the robot told to stop, the session ended
    /// with a goodbye (the device disarms its watchdog and holds safely, so
    /// the next host finds it unlatched), the log finished.
    fn close(mut self) -> Result<(), TermError> {
        // `vine estop` goes to the port itself from now on.
        self.estop_source = None;
        let _ = self.stop(None);
        let bye = self.session.goodbye();
        let _ = self.session.poll(Duration::from_millis(20));
        match &bye {
            Ok(()) => self.log_event("terminal: closed; the session ended with a goodbye (the device holds safely)"),
            Err(e) => self.log_event(&format!(
                "terminal: closed; the device did not take the session's end ({e}): its watchdog will latch"
            )),
        }
        let Device { session, .. } = self;
        session.finish()?;
        bye.map_err(TermError::Goodbye)
    }

    /// Serve requests until every sender is gone: poll the device (its
    /// telemetry feeds the views), end a quiet jog stream, draw the
    /// measured body into the log ten times a second.
    /// On `Shutdown`, or when every sender is gone (the server stopped),
    /// the robot is told to stop, the session ends with a goodbye and the
    /// log is finished; `vine estop` through the control socket is sent at
    /// once, in a plan run too.
    pub fn serve(mut self, rx: mpsc::Receiver<Request>) -> Result<(), TermError> {
        loop {
            loop {
                match rx.try_recv() {
                    Ok(Request { cmd: DevCmd::Shutdown, .. }) | Err(mpsc::TryRecvError::Disconnected) => {
                        return self.close();
                    }
                    Ok(req) => self.handle(req),
                    Err(mpsc::TryRecvError::Empty) => break,
                }
            }
            if self.estop_source.as_ref().is_some_and(|s| s.requested()) {
                self.outside_estop();
            }
            if let Err(e) = self.session.poll(Duration::from_millis(2)) {
                if let HostError::Reset { .. } = e {
                    let _ = self.events.send(event(serde_json::json!({"event": "failed", "message": e.to_string()})));
                    self.lock_shared().body_doubt = Some(
                        "the device restarted: its reels count from where they stood then, so the drawn body \
                         may not be the robot's"
                            .to_string(),
                    );
                    let _ = self.start();
                } else {
                    std::thread::sleep(Duration::from_millis(50));
                }
            }
            let now = self.session.now();
            if self.last_jog.is_some_and(|t| t.elapsed() > JOG_DEADMAN) {
                let _ = self.stop(None);
            }
            if now >= self.last_shape + Duration::from_millis(100) {
                self.last_shape = now;
                let segs = implied_segments(&self.positions(), &self.lock_shared().locked);
                let (at, base, r, w) =
                    (self.session.log_time(), self.base, self.params.tendon_offset, self.params.body_diameter);
                if let Some(rec) = self.session.recorder() {
                    let _ = rec.shape(at, ShapeKind::Measured, base, &arcs(&segs, r), w);
                }
            }
        }
    }
}

fn jog_name(w: JogWhat) -> &'static str {
    match w {
        JogWhat::Grow => "grow",
        JogWhat::Retract => "retract",
        JogWhat::Left => "left",
        JogWhat::Right => "right",
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vine_protocol::Reel;

    fn telemetry(state: DeviceState, homed: u16) -> Telemetry {
        let mut reels = heapless::Vec::new();
        for _ in 0..5 {
            let _ = reels.push(Reel { position_m: 0.0, rate_m_s: 0.0 });
        }
        Telemetry {
            time_us: 1_000_000,
            reels,
            main_pressure_pa: 0.0,
            locking_pressure_pa: 0.0,
            state,
            faults: 0,
            last_applied: 0,
            homed,
            stats: Stats { step_max_us: 850, step_mean_us: 120, late_steps: 3, bad_frames: 2, dropped_frames: 1 },
        }
    }

    #[test]
    fn a_homing_device_and_its_unhomed_reels_are_drawn_as_uncertain() {
        let p = RobotParams::ucsb2021();
        let mut shared = Shared::default();
        // The main reel seeks its stop: its reference is gone meanwhile.
        let v = view_of(&p, Pose::BASE, &telemetry(DeviceState::Homing, 0b11011), &mut shared);
        assert_eq!(v.state, "homing");
        assert_eq!(v.unhomed, ["main"]);
        assert!(!v.certain);
        assert!(v.uncertain.iter().any(|r| r.starts_with("homing: the device is seeking a reel's stop")), "{:?}", v);
        assert!(v.uncertain.iter().any(|r| r.starts_with("not homed: main: their positions count")), "{:?}", v);
        assert_eq!(
            v.stats.map(|s| (s.step_max_us, s.late_steps, s.bad_frames, s.dropped_frames)),
            Some((850, 3, 2, 1))
        );
        // Every reel homed and at rest: certain.
        let v = view_of(&p, Pose::BASE, &telemetry(DeviceState::Holding, 0b11111), &mut shared);
        assert!(v.unhomed.is_empty() && v.certain, "{v:?}");
    }

    #[test]
    fn a_list_reads_as_a_person_writes_it() {
        assert_eq!(listed(&[]), "");
        assert_eq!(listed(&["main"]), "main");
        assert_eq!(listed(&["tendon-a", "main"]), "tendon-a and main");
        assert_eq!(listed(&["tendon-a", "tendon-b", "main"]), "tendon-a, tendon-b and main");
    }
}
