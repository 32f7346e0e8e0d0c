//! `vine`: the command-line front of the vine toolkit. Every subcommand is a
//! thin function over a validated configuration that calls the libraries.

mod alloc;
mod args;
mod cmd;
mod output;
mod progress;
mod quantity;

#[global_allocator]
static ALLOC: alloc::Counting = alloc::Counting;

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    let cli = match args::Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => return args::report_clap_error(e),
    };
    match cmd::run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // One line: the chain of causes joined, outermost first.
            let msg: Vec<String> = e.chain().map(|c| c.to_string()).collect();
            eprintln!("error: {}", msg.join(": "));
            if e.downcast_ref::<cmd::Unreachable>().is_some() {
                ExitCode::from(cmd::UNREACHABLE)
            } else {
                ExitCode::from(1)
            }
        }
    }
}
