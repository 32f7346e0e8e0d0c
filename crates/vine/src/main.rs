//! `vine`: the command-line front of the vine toolkit. Every subcommand is a
//! thin function over a validated configuration that calls the libraries.

mod alloc;
mod args;
mod cmd;
mod finite;
mod output;
mod progress;
mod quantity;

#[global_allocator]
static ALLOC: alloc::Counting = alloc::Counting;

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    prepare_process();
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

/// Before anything runs: make a file-size limit (`ulimit -f`) an error that
/// vine reports instead of a signal that kills it mid-write, and refuse a
/// stdout that is closed (Rust's standard library would silently drop every
/// line written to it).
fn prepare_process() {
    #[cfg(unix)]
    {
        // SAFETY: setting SIGXFSZ to "ignore" at start-up, before any other
        // thread exists, has no preconditions; writes past the limit then
        // fail with EFBIG, which the atomic writer reports and cleans up.
        unsafe { libc::signal(libc::SIGXFSZ, libc::SIG_IGN) };
        // SAFETY: F_GETFD only queries the descriptor table; fd 1 needs no
        // validity for the query (EBADF is the answer we look for).
        let closed = unsafe { libc::fcntl(1, libc::F_GETFD) } == -1;
        if closed {
            eprintln!("error: stdout is closed; vine prints its results there (redirect it to a file or /dev/null)");
            std::process::exit(1);
        }
    }
}
