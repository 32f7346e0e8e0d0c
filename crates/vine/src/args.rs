//! Command-line arguments.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, Parser, Subcommand};

use crate::quantity;

/// vine: models, workspaces and plans for shape-locking vine robots.
///
/// Quantities carry their units: 16mm, 2cm, 28kPa, 15deg.
#[derive(Parser, Debug)]
#[command(name = "vine", version, about, long_about = None, propagate_version = true)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// Subcommands.
#[derive(Subcommand, Debug)]
pub enum Command {
    /// Forward kinematics: segments to tip pose, approach angle and body points.
    Fk(FkArgs),
    /// Hold check (the paper's Discussion calculator): tension needed to keep a
    /// bend and the locking pressure that holds it.
    Hold(HoldArgs),
    /// Show or check a robot (a preset name or a robot file).
    #[command(subcommand)]
    Robot(RobotCommand),
    /// Reachable positions and approach angles (docs/MODEL.md section 7 metrics).
    Workspace(WorkspaceArgs),
    /// Show or check a scene (a built-in name or a scene file).
    #[command(subcommand)]
    Scene(SceneCommand),
    /// Regenerate the paper's workspace figures and a metrics table into a
    /// folder (default out/).
    Demo(DemoArgs),
    /// Time the engines on the benchmark cases against a plain-loop baseline.
    Bench(BenchArgs),
    /// Plan the steer / grow / lock sequence that brings the tip to a pose.
    Plan(PlanArgs),
    /// Execute a plan (`vine plan --json FILE`) on a robot: handshake, limits,
    /// every step with progress, every frame to an MCAP log.
    Run(RunArgs),
    /// Serve the simulated robot (the firmware core on a simulated plant) on
    /// a pseudo-terminal: prints its path, serves until Ctrl-C.
    SimDevice(SimDeviceArgs),
    /// The device's firmware, limits in force, reels, pressures and faults.
    Status(DeviceArgs),
    /// Move one actuator by a delta: a tendon, the main reel, a locking reel
    /// or a pressure.
    Jog(JogArgs),
    /// Emergency stop (every motor off, both pressures vented); `--clear`
    /// clears a latched stop or fault. Reaches a device a running `vine run`
    /// or `vine terminal` holds through its control socket.
    Estop(EstopArgs),
    /// Give reels their position reference: here (the reel's present
    /// position is --at) or by seeking a hard stop or switch.
    Home(HomeArgs),
    /// The device's own settings: calibration, tuning, limit ceilings.
    #[command(subcommand)]
    Device(DeviceCommand),
    /// The control terminal: a touch web page, served to any tablet or
    /// laptop on the network, that drives the robot (real or simulated):
    /// live body, gauges, hold-to-jog, lock, e-stop, plan mode.
    Terminal(TerminalArgs),
    /// Telemetry logs (MCAP): summary, CSV export, replay on the simulator.
    #[command(subcommand)]
    Log(LogCommand),
    /// Calibration: fit the wrinkle, friction and growth models or a body's
    /// shape to measurements (CSV with units in the header).
    #[command(subcommand)]
    Fit(FitCommand),
    /// Sample data: `vine data synth KIND` generates measurements from the
    /// models with stated noise, labelled synthetic.
    #[command(subcommand)]
    Data(DataCommand),
}

/// What every model fit takes.
#[derive(Args, Debug)]
pub struct FitCommon {
    /// The measurements (CSV; units in the header, e.g. pressure_kPa).
    pub data: PathBuf,
    /// Robot whose other constants the fit uses and whose file
    /// `--write-robot` starts from: a preset name or a robot file.
    #[arg(long, default_value = "ucsb2021")]
    pub robot: String,
    /// Draw the data with the fitted model (the paper's figure), .svg or .png.
    #[arg(long, value_name = "FIG")]
    pub plot: Option<PathBuf>,
    /// Draw the residuals, .svg or .png.
    #[arg(long, value_name = "FIG")]
    pub residuals: Option<PathBuf>,
    /// Write the robot (`--robot`) with the fitted values to this robot file.
    #[arg(long = "write-robot", value_name = "FILE")]
    pub write_robot: Option<PathBuf>,
    /// Most memory the fit may hold; estimated from the file before its
    /// rows are read.
    #[arg(long = "max-memory", default_value = "2GiB", value_parser = quantity::bytes)]
    pub max_memory: u64,
    #[command(flatten)]
    pub json: JsonArg,
}

/// `vine fit`.
#[derive(Subcommand, Debug)]
pub enum FitCommand {
    /// Wrinkle offset K (and tendon offset r with --fit-r) of
    /// T = pi r^2 P / 2 - K from pressure_kPa,angle_deg,tension_N; tests
    /// whether tension depends on the bend angle.
    Wrinkle {
        #[command(flatten)]
        common: FitCommon,
        /// Fit the tendon offset r as well (needs two or more pressures).
        #[arg(long = "fit-r")]
        fit_r: bool,
    },
    /// Friction mu and C on straight guides and the curvature derating beta
    /// from pressure_kPa,curvature_per_m,force_per_length_N_per_cm.
    Friction {
        #[command(flatten)]
        common: FitCommon,
    },
    /// Growth threshold P_g and gain G of v = G (P - P_g) from
    /// pressure_kPa,rate_mm_per_s.
    Growth {
        #[command(flatten)]
        common: FitCommon,
    },
    /// Piecewise-constant-curvature segments fitted to tracked markers
    /// (frame,x_mm,y_mm in the robot's base frame, base first); tip error
    /// and RMS distance; with --plan, the tracked shape against the plan's.
    Shape {
        /// The markers (CSV).
        data: PathBuf,
        /// Segments to fit: a count, or `auto` (1 to --max-segments, by BIC).
        #[arg(long, default_value = "auto")]
        segments: String,
        /// Most segments `--segments auto` tries.
        #[arg(long = "max-segments", default_value_t = 4)]
        max_segments: usize,
        /// Compare with this plan's final shape (`vine plan --json FILE`).
        #[arg(long)]
        plan: Option<PathBuf>,
        /// Robot of the plan (its tendon offset turns the plan's tendon
        /// displacements into arcs).
        #[arg(long, default_value = "ucsb2021")]
        robot: String,
        /// Draw the markers with the fit (and the plan), .svg or .png (the
        /// last frame).
        #[arg(long, value_name = "FIG")]
        plot: Option<PathBuf>,
        #[command(flatten)]
        json: JsonArg,
        /// Most memory the fit may hold; estimated from the file before its
        /// rows are read.
        #[arg(long = "max-memory", default_value = "2GiB", value_parser = quantity::bytes)]
        max_memory: u64,
    },
}

/// `vine data`.
#[derive(Subcommand, Debug)]
pub enum DataCommand {
    /// Generate synthetic measurements of a kind (wrinkle, friction, growth,
    /// shape) from the models, with the noise stated in the file's header.
    Synth {
        /// wrinkle, friction, growth or shape.
        kind: String,
        /// Seed of the noise (the same seed gives the same file).
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Robot whose constants are the true values.
        #[arg(long, default_value = "ucsb2021")]
        robot: String,
        /// Write to this file instead of stdout.
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

/// Where the robot is.
#[derive(Args, Debug, Clone)]
pub struct DeviceArgs {
    /// `sim` (the simulated robot, in this process) or `serial:PATH[@BAUD]`
    /// (a board's USB serial port, or the path `vine sim-device --pty`
    /// prints).
    #[arg(long, default_value = "sim")]
    pub device: String,
    /// Robot: a preset name (ucsb2021) or a robot file (its limits configure
    /// the device).
    #[arg(long, default_value = "ucsb2021")]
    pub robot: String,
}

/// `vine run`.
#[derive(Args, Debug)]
pub struct RunArgs {
    /// The plan document (`vine plan --json FILE`).
    pub plan: std::path::PathBuf,
    #[command(flatten)]
    pub device: DeviceArgs,
    /// MCAP log of every frame; default runs/<UTC time>.mcap.
    #[arg(long)]
    pub log: Option<std::path::PathBuf>,
    /// The scene the plan was made in (its base pose places the logged
    /// shapes); default the plan's own scene name.
    #[arg(long)]
    pub scene: Option<String>,
    /// Run a plan made for another robot than --robot (its steps are still
    /// checked against this robot's limits); without it such a plan is
    /// refused.
    #[arg(long)]
    pub other_robot: bool,
    /// Run from wherever the robot is: without it every reel must be within
    /// 2 mm of the plan's start (the base: every reel at 0) before the
    /// first step.
    #[arg(long)]
    pub from_here: bool,
    /// Replace an existing --log file (it stays whole until the new log
    /// replaces it when the run ends).
    #[arg(long)]
    pub force: bool,
    /// No progress lines.
    #[arg(short, long)]
    pub quiet: bool,
}

/// `vine sim-device`.
#[derive(Args, Debug)]
pub struct SimDeviceArgs {
    /// Serve on a new pseudo-terminal (the only transport).
    #[arg(long, required = true)]
    pub pty: bool,
    /// Robot the simulated plant is built for.
    #[arg(long, default_value = "ucsb2021")]
    pub robot: String,
    /// Device time per wall time (1 = real time; at most 2, so that a host's
    /// heartbeats and the resends of a waiting command (every 25 ms of the
    /// host's time) stay well inside the 100 ms watchdog in device time).
    #[arg(long, default_value_t = 1.0)]
    pub speed: f64,
    /// Keep the device's parameters in this file (its flash), loaded at
    /// start and written by `vine device config save`; without it they
    /// last as long as the process.
    #[arg(long, value_name = "FILE")]
    pub params: Option<std::path::PathBuf>,
    /// Start as a board boots: no reel has a position reference until it is
    /// homed (`vine home`). Without it the simulated robot starts homed (its
    /// plant starts at every reel's zero).
    #[arg(long)]
    pub unhomed: bool,
}

/// `vine terminal`.
#[derive(Args, Debug)]
pub struct TerminalArgs {
    #[command(flatten)]
    pub device: DeviceArgs,
    /// The scene plans are made in and drawn: a built-in name or a scene
    /// file.
    #[arg(long, default_value = "free")]
    pub scene: String,
    /// Where to listen, IP:PORT. On a loopback address the page needs no
    /// token (its load gives it a session cookie); any other (e.g.
    /// 0.0.0.0:8080, for tablets on the network) requires the token
    /// printed at start on the page. Scripts give the token everywhere.
    #[arg(long, default_value = "127.0.0.1:8080")]
    pub listen: String,
    /// The token (16 to 128 of A-Z a-z 0-9 - _); default: a fresh random
    /// one, printed.
    #[arg(long)]
    pub token: Option<String>,
    /// Clients without the token may connect and watch (never command).
    #[arg(long)]
    pub allow_watch: bool,
    /// MCAP log of every frame; default runs/<UTC time>.mcap.
    #[arg(long)]
    pub log: Option<std::path::PathBuf>,
    /// Replace an existing --log file (it stays whole until the new log
    /// replaces it when the terminal stops).
    #[arg(long)]
    pub force: bool,
    /// The simulated robot's speed, times real time (more than 0, at most
    /// 4; `--device sim` only).
    #[arg(long, default_value_t = 1.0)]
    pub sim_speed: f64,
    /// Start the simulated robot as a board boots, no reel homed (again on
    /// Reset sim), to try homing on the page; `--device sim` only (a board
    /// starts unhomed by itself).
    #[arg(long)]
    pub unhomed: bool,
}

/// `vine jog`.
#[derive(Args, Debug)]
pub struct JogArgs {
    #[command(flatten)]
    pub device: DeviceArgs,
    /// What to move: tendon-a, tendon-b, main, locking-a, locking-b,
    /// main-pressure or locking-pressure.
    pub actuator: String,
    /// By how much: a length (e.g. -2mm) for a reel, a pressure (e.g. 5kPa)
    /// for a pressure.
    #[arg(allow_hyphen_values = true)]
    pub delta: String,
}

/// `vine home`.
#[derive(Args, Debug)]
pub struct HomeArgs {
    #[command(flatten)]
    pub device: DeviceArgs,
    /// The reel: tendon-a, tendon-b, main, locking-a, locking-b, or all.
    pub reel: String,
    /// The reel's present position is --at: nothing moves (asks to confirm
    /// on a terminal; --yes otherwise).
    #[arg(long, conflicts_with = "seek")]
    pub here: bool,
    /// Drive the reel slowly toward one end (negative or positive) until it
    /// stalls against its hard stop or its switch closes; that place is --at.
    #[arg(long, value_name = "DIRECTION")]
    pub seek: Option<String>,
    /// The position of the reference (a length, e.g. 0mm).
    #[arg(long, default_value = "0mm", allow_hyphen_values = true)]
    pub at: String,
    /// Confirm --here without being asked.
    #[arg(long)]
    pub yes: bool,
}

/// `vine device`.
#[derive(Subcommand, Debug)]
pub enum DeviceCommand {
    /// Read, set and store the device's parameters.
    #[command(subcommand)]
    Config(ConfigCommand),
}

/// `vine device config`.
#[derive(Subcommand, Debug)]
pub enum ConfigCommand {
    /// Every parameter: value, unit and range (--json for a file to keep).
    Show {
        #[command(flatten)]
        device: DeviceArgs,
        #[command(flatten)]
        json: JsonArg,
    },
    /// Set one parameter in the device's memory (lost at its restart unless
    /// saved).
    Set {
        #[command(flatten)]
        device: DeviceArgs,
        /// Its name, e.g. main.kp, pressure_tracking_error.
        name: String,
        /// Its value with its unit where it has one (5kPa, 2s, 5mm/s, 0.5mm;
        /// a plain number for gains, counts, signs and choices).
        #[arg(allow_hyphen_values = true)]
        value: String,
    },
    /// Store every parameter in the device (its flash; a file for the
    /// simulated device), written and read back.
    Save {
        #[command(flatten)]
        device: DeviceArgs,
    },
}

/// `vine estop`.
#[derive(Args, Debug)]
pub struct EstopArgs {
    #[command(flatten)]
    pub device: DeviceArgs,
    /// Clear a latched emergency stop or fault instead.
    #[arg(long)]
    pub clear: bool,
}

/// `vine log`.
#[derive(Subcommand, Debug)]
pub enum LogCommand {
    /// Messages per topic, time span and whether the file is complete.
    Info {
        /// The MCAP file.
        file: std::path::PathBuf,
    },
    /// Write telemetry.csv, commands.csv and events.csv into a folder.
    Export {
        /// The MCAP file.
        file: std::path::PathBuf,
        /// The folder.
        #[arg(long)]
        csv: std::path::PathBuf,
        /// Replace CSV files of these names already in the folder (never a
        /// link, folder or device).
        #[arg(long)]
        force: bool,
    },
    /// Send the recorded commands to the simulated robot at their recorded
    /// times and report where its telemetry differs from the recorded one.
    Replay {
        /// The MCAP file.
        file: std::path::PathBuf,
        /// Only `sim`.
        #[arg(long, default_value = "sim")]
        device: String,
        /// Robot of the simulated plant.
        #[arg(long, default_value = "ucsb2021")]
        robot: String,
    },
}

/// `vine plan`.
#[derive(Args, Debug)]
pub struct PlanArgs {
    /// Robot: a preset name (ucsb2021) or a robot file (a path with a / or a .toml name).
    #[arg(long, default_value = "ucsb2021")]
    pub robot: String,
    /// Scene: free, wall_gap, overhead or a scene file (a path with a / or a .toml name).
    #[arg(long, default_value = "free")]
    pub scene: String,
    /// Target tip pose X,Y,PHI in the scene frame, PHI the approach angle
    /// (from +y, positive toward +x), e.g. -300mm,250mm,-90deg.
    #[arg(long, value_parser = quantity::target, allow_hyphen_values = true)]
    pub target: [f64; 3],
    /// Tolerance POSITION,HEADING.
    #[arg(long, default_value = "2mm,2deg", value_parser = quantity::tolerance, allow_hyphen_values = true)]
    pub tol: [f64; 2],
    /// Most lock events to use.
    #[arg(long = "max-locks", default_value_t = 2)]
    pub max_locks: u32,
    /// First-bend samples per branch of the one-lock family (2 to 65536).
    #[arg(long, default_value_t = 512, value_parser = clap::value_parser!(u32).range(2..=65536))]
    pub samples: u32,
    /// Propagation (plans with two or more locks): intermediate pose grid
    /// cell; default 5 mm, coarser for robots over 1 m (2 L_max / 400).
    #[arg(long = "dp-cell", value_parser = quantity::positive_length, allow_hyphen_values = true)]
    pub dp_cell: Option<f64>,
    /// Propagation: intermediate heading bin (must divide 180 deg).
    #[arg(long = "dp-bin", default_value = "5deg", value_parser = quantity::angle, allow_hyphen_values = true)]
    pub dp_bin: f64,
    /// Most memory the search may hold, all threads together.
    #[arg(long = "max-memory", default_value = "2GiB", value_parser = quantity::bytes)]
    pub max_memory: u64,
    /// No progress bar.
    #[arg(long, short)]
    pub quiet: bool,
    /// Draw the plan (scene, steps, final shape, target) to OUT.svg or OUT.png.
    #[arg(long, value_name = "OUT")]
    pub plot: Option<PathBuf>,
    #[command(flatten)]
    pub json: JsonArg,
}

/// `vine workspace`.
#[derive(Args, Debug)]
pub struct WorkspaceArgs {
    /// Robot: a preset name (ucsb2021) or a robot file (a path with a / or a .toml name).
    #[arg(long, default_value = "ucsb2021")]
    pub robot: String,
    /// Scene: free, wall_gap, overhead or a scene file (a path with a / or a .toml name).
    #[arg(long, default_value = "free")]
    pub scene: String,
    /// Lock events k (0 = a non-locking robot).
    #[arg(long, default_value_t = 1)]
    pub locks: u32,
    /// Length steps n_L (lengths j L_max / n_L). Without --nl and --nc an
    /// enumeration refines its grid until the cells converge (docs/MODEL.md section
    /// 7b) and reports the grid; with either, the reference grid: n_L 600,
    /// n_c 401 for no lock, n_L 120, n_c 81 otherwise.
    #[arg(long)]
    pub nl: Option<u32>,
    /// Contraction fractions n_c on [-c_max, c_max] (see --nl).
    #[arg(long)]
    pub nc: Option<u32>,
    /// Metric cell size h.
    #[arg(long, default_value = "5mm", value_parser = quantity::positive_length, allow_hyphen_values = true)]
    pub h: f64,
    /// Heading bin width delta (must divide 180 deg).
    #[arg(long, default_value = "5deg", value_parser = quantity::angle, allow_hyphen_values = true)]
    pub delta: f64,
    /// Collision sample spacing along each segment (reference rule).
    #[arg(long, default_value = "5mm", value_parser = quantity::positive_length, allow_hyphen_values = true)]
    pub spacing: f64,
    /// Collision rule: reference (docs/MODEL.md points every --spacing) or exact
    /// (the continuous body).
    #[arg(long, value_enum, default_value_t = CollisionArg::Reference)]
    pub collision: CollisionArg,
    /// Self-collision (docs/MODEL.md section 7a): drop bodies that pass through
    /// themselves; off gives the counts without the rule (vine before 2026-12-16).
    #[arg(long = "self-collision", value_enum, default_value_t = OnOff::On)]
    pub self_collision: OnOff,
    /// auto: enumerate every sample for k <= 1, propagate pose sets for k >= 2.
    #[arg(long, value_enum, default_value_t = MethodArg::Auto)]
    pub method: MethodArg,
    /// Propagation: intermediate pose grid cell; default 5 mm, coarser for
    /// robots over 1 m (2 L_max / 400).
    #[arg(long = "dp-cell", value_parser = quantity::positive_length, allow_hyphen_values = true)]
    pub dp_cell: Option<f64>,
    /// Propagation: intermediate heading bin.
    #[arg(long = "dp-bin", default_value = "5deg", value_parser = quantity::angle, allow_hyphen_values = true)]
    pub dp_bin: f64,
    /// Use one thread (identical counts; for comparison).
    #[arg(long)]
    pub serial: bool,
    /// Most memory the run may hold, all threads together (it is estimated
    /// before anything is allocated).
    #[arg(long = "max-memory", default_value = "2GiB", value_parser = quantity::bytes)]
    pub max_memory: u64,
    /// No progress bar.
    #[arg(long, short)]
    pub quiet: bool,
    /// Draw the reached cells (and the scene) to OUT.svg or OUT.png.
    #[arg(long, value_name = "OUT")]
    pub plot: Option<PathBuf>,
    /// Write the map as CSV: a name ending in cells.csv (one row per cell:
    /// x_mm, y_mm, heading_bins, heading_min_deg, heading_max_deg) or
    /// poses.csv (one row per cell and heading bin), or cells:FILE /
    /// poses:FILE. May be given more than once.
    #[arg(long, value_name = "FILE")]
    pub export: Vec<crate::cmd::Export>,
    #[command(flatten)]
    pub json: JsonArg,
}

/// Collision rules.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum CollisionArg {
    /// Points every --spacing along each segment (docs/MODEL.md section 7).
    Reference,
    /// The continuous body.
    Exact,
}

/// How the demo chooses its grids.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum GridArg {
    /// Refine until the cells converge.
    Auto,
    /// The reference grids.
    Reference,
}

/// A switch.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum OnOff {
    /// On.
    On,
    /// Off.
    Off,
}

/// Workspace methods.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum MethodArg {
    /// Enumerate for k <= 1, propagate for k >= 2.
    Auto,
    /// Every sample (exact counts).
    Enumerate,
    /// Pose-set propagation (inner approximation, gentle in k).
    Propagate,
}

/// `vine scene`.
#[derive(Subcommand, Debug)]
pub enum SceneCommand {
    /// Print a scene; --toml prints a complete scene file to start from.
    Show {
        /// A built-in name (free, wall_gap, overhead) or a scene file.
        scene: String,
        /// Print a scene file instead of the summary.
        #[arg(long)]
        toml: bool,
    },
    /// Validate a scene file; exits non-zero with the first problem.
    Check {
        /// A built-in name or a scene file.
        scene: String,
    },
}

/// `vine demo`.
#[derive(Args, Debug)]
pub struct DemoArgs {
    /// Output folder.
    #[arg(long, default_value = "out")]
    pub out: PathBuf,
    /// Robot: a preset name (ucsb2021) or a robot file (a path with a / or a .toml name).
    #[arg(long, default_value = "ucsb2021")]
    pub robot: String,
    /// Also propagate k = 2 and 3 locks for each scene (tens of seconds).
    #[arg(long)]
    pub more_locks: bool,
    /// auto: refine each enumeration's grid until its cells converge (model
    /// section 7b; minutes); reference: the reference grids, n_L 600,
    /// n_c 401 without locks and n_L 120, n_c 81 with (a second, striped).
    #[arg(long, value_enum, default_value_t = GridArg::Auto)]
    pub grid: GridArg,
    /// No progress bar.
    #[arg(long, short)]
    pub quiet: bool,
}

/// `vine bench`.
#[derive(Args, Debug)]
pub struct BenchArgs {
    /// What to time.
    #[arg(value_enum, default_value_t = BenchWhat::Workspace)]
    pub what: BenchWhat,
    /// Timed runs per case (the median is reported).
    #[arg(long, default_value_t = 7)]
    pub runs: usize,
    /// Small grids and one run: checks that every case but the k = 3
    /// propagation runs (the tests use it), with short plain-loop
    /// baselines; its figures are not comparable with the targets, which it
    /// omits.
    #[arg(long)]
    pub quick: bool,
    #[command(flatten)]
    pub json: JsonArg,
}

/// Benchmark groups.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum BenchWhat {
    /// The four workspace cases of the issue, plus k = 2, 3 propagation.
    Workspace,
    /// One-lock plans in free space and among ten obstacle segments.
    Plan,
    /// The device stack: the simulated robot's speed against real time, and
    /// the command round trip over a pseudo-terminal.
    Device,
    /// The calibration fits on the synthetic example data, against reading
    /// the same file.
    Fit,
    /// The control terminal: a command to the telemetry showing it applied,
    /// through the WebSocket and the simulated robot in real time, against
    /// the same command through the host session alone.
    Terminal,
}

/// Where JSON goes: `--json` alone prints it instead of the table; `--json
/// FILE` writes it to FILE as well as printing the table.
#[derive(Args, Debug, Clone)]
pub struct JsonArg {
    /// Machine-readable output: to stdout (`--json`) or to a file (`--json OUT`).
    #[arg(long, value_name = "OUT", num_args = 0..=1, default_missing_value = "-")]
    pub json: Option<PathBuf>,
}

/// `vine fk`.
#[derive(Args, Debug)]
pub struct FkArgs {
    /// Robot: a preset name (ucsb2021) or a robot file (a path with a / or a .toml name).
    #[arg(long, default_value = "ucsb2021")]
    pub robot: String,
    /// A segment from the base outward as material length and tendon
    /// displacements L,dA,dB (dA on the -x side, dB on +x, both <= 0),
    /// e.g. 200mm,0mm,-20mm. Repeat for more segments.
    #[arg(long = "segment", value_name = "L,dA,dB", value_parser = quantity::segment, allow_hyphen_values = true)]
    pub segments: Vec<[f64; 3]>,
    /// A segment as bend and neutral length BEND,LENGTH (e.g. 90deg,300mm);
    /// the inner tendon is shortened. Repeat for more; not with --segment.
    #[arg(long = "arc", value_name = "BEND,LENGTH", value_parser = quantity::arc, allow_hyphen_values = true, conflicts_with = "segments")]
    pub arcs: Vec<[f64; 2]>,
    /// A TOML file of segments: [[segment]] with length, tendon_a, tendon_b.
    #[arg(long, value_name = "FILE", conflicts_with_all = ["segments", "arcs"])]
    pub file: Option<PathBuf>,
    /// Spacing of the listed body points.
    #[arg(long, default_value = "10mm", value_parser = quantity::positive_length, allow_hyphen_values = true)]
    pub step: f64,
    #[command(flatten)]
    pub json: JsonArg,
}

/// `vine hold`.
#[derive(Args, Debug)]
pub struct HoldArgs {
    /// Robot: a preset name (ucsb2021) or a robot file (a path with a / or a .toml name).
    #[arg(long, default_value = "ucsb2021")]
    pub robot: String,
    /// Main body pressure, e.g. 28kPa.
    #[arg(long, value_parser = quantity::pressure, allow_hyphen_values = true)]
    pub pressure: f64,
    /// Bend angle held by the span, e.g. 15deg.
    #[arg(long, value_parser = quantity::angle, allow_hyphen_values = true)]
    pub bend: f64,
    /// Length of locking body spanning the bend, e.g. 2cm.
    #[arg(long, value_parser = quantity::positive_length, allow_hyphen_values = true)]
    pub span: f64,
    /// Locking body pressure, e.g. 25kPa: adds available friction and margin.
    #[arg(long = "locking-pressure", value_parser = quantity::pressure, allow_hyphen_values = true)]
    pub locking_pressure: Option<f64>,
    #[command(flatten)]
    pub json: JsonArg,
}

/// `vine robot`.
#[derive(Subcommand, Debug)]
pub enum RobotCommand {
    /// Print every parameter of a robot with its unit and meaning.
    Show {
        /// A preset name (ucsb2021) or a robot file.
        robot: String,
        /// Print a complete robot file instead (a starting point for your own).
        #[arg(long, conflicts_with = "json")]
        toml: bool,
        #[command(flatten)]
        json: JsonArg,
    },
    /// Validate a robot file; exits non-zero with the first problem.
    Check {
        /// A preset name or a robot file.
        robot: String,
    },
}

/// Print a clap error as one line (help and version print in full).
pub fn report_clap_error(e: clap::Error) -> ExitCode {
    use clap::error::ErrorKind;
    match e.kind() {
        ErrorKind::DisplayHelp | ErrorKind::DisplayVersion | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand => {
            let _ = e.print();
            if e.kind() == ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand {
                ExitCode::from(2)
            } else {
                ExitCode::SUCCESS
            }
        }
        _ => {
            let text = e.render().to_string();
            let first: Vec<&str> = text.lines().take_while(|l| !l.trim().is_empty()).map(str::trim).collect();
            eprintln!("{} (see --help)", first.join(" "));
            ExitCode::from(2)
        }
    }
}
