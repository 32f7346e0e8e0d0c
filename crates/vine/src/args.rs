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
    /// Robot: a preset name (ucsb2021) or a robot file.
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
    /// Robot: a preset name (ucsb2021) or a robot file.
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
