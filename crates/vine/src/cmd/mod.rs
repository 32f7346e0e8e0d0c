//! One module per subcommand; each turns validated arguments into library
//! calls and hands the result to `output`.

mod fk;
mod hold;
mod robot;

use anyhow::Result;

use crate::args::{Cli, Command};

/// Run the parsed command line.
pub fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Fk(a) => fk::run(a),
        Command::Hold(a) => hold::run(a),
        Command::Robot(c) => robot::run(c),
    }
}

/// Load a robot by preset name or file.
pub fn load_robot(spec: &str) -> Result<vine_model::RobotParams> {
    Ok(vine_config::load_robot(spec)?)
}
