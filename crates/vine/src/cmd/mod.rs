//! One module per subcommand; each turns validated arguments into library
//! calls and hands the result to `output`.

mod bench;
mod demo;
mod device;
mod export;
mod fit;
pub use export::Export;
mod fk;
mod hold;
mod home;
mod log;
mod params;
mod plan;
mod robot;
mod scene;
mod terminal;
mod workspace;

use anyhow::Result;

pub use plan::{UNREACHABLE, Unreachable};

use crate::args::{Cli, Command};

/// Run the parsed command line.
pub fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Fk(a) => fk::run(a),
        Command::Hold(a) => hold::run(a),
        Command::Robot(c) => robot::run(c),
        Command::Workspace(a) => workspace::run(a),
        Command::Scene(c) => scene::run(c),
        Command::Demo(a) => demo::run(a),
        Command::Bench(a) => bench::run(a),
        Command::Plan(a) => plan::run(a),
        Command::Run(a) => device::run(a),
        Command::SimDevice(a) => device::sim_device(a),
        Command::Status(a) => device::status(a),
        Command::Jog(a) => device::jog(a),
        Command::Estop(a) => device::estop(a),
        Command::Home(a) => home::run(a),
        Command::Device(crate::args::DeviceCommand::Config(c)) => params::run(c),
        Command::Terminal(a) => terminal::run(a),
        Command::Log(c) => log::run(c),
        Command::Fit(c) => fit::run(c),
        Command::Data(c) => fit::data(c),
    }
}

/// Load a robot by preset name or file (the file is remembered as an input,
/// so no output may overwrite it).
pub fn load_robot(spec: &str) -> Result<(vine_model::RobotParams, vine_config::Source)> {
    let (robot, source) = vine_config::load_robot(spec)?;
    if let Some(p) = source.path() {
        crate::output::note_input(p);
    }
    Ok((robot, source))
}

/// Load a scene by built-in name or file (remembered as an input).
pub fn load_scene(spec: &str) -> Result<(vine_model::Scene, vine_config::Source)> {
    let (scene, source) = vine_config::load_scene(spec)?;
    if let Some(p) = source.path() {
        crate::output::note_input(p);
    }
    Ok((scene, source))
}

/// Print a warning on stderr (one line, said once).
pub fn warn(message: &str) {
    eprintln!("warning: {message}");
}

/// The UTC date and time now: (year, month, day, hour, minute, second).
pub fn utc_now() -> (i64, i64, i64, u64, u64, u64) {
    let secs = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_secs());
    let (days, rem) = (secs / 86_400, secs % 86_400);
    // Civil date from days since 1970-01-01 (Howard Hinnant's algorithm).
    let z = days as i64 + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    (y, m, d, rem / 3600, rem % 3600 / 60, rem % 60)
}
