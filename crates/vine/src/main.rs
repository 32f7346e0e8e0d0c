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
            eprintln!("error: {}", one_line(e.chain().map(|c| c.to_string())));
            if e.downcast_ref::<cmd::Unreachable>().is_some() {
                ExitCode::from(cmd::UNREACHABLE)
            } else {
                ExitCode::from(1)
            }
        }
    }
}

/// The chain of causes as one line, outermost first, each cause said once:
/// a cause whose text its outer message already holds (a library error
/// that prints its source and also returns it from `source()`) is left
/// out, and line breaks become spaces.
fn one_line(chain: impl Iterator<Item = String>) -> String {
    let mut line = String::new();
    for cause in chain {
        let cause = cause.split_whitespace().collect::<Vec<_>>().join(" ");
        if cause.is_empty() || line.contains(&cause) {
            continue;
        }
        if !line.is_empty() {
            line.push_str(": ");
        }
        line.push_str(&cause);
    }
    line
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

#[cfg(test)]
mod tests {
    use super::one_line;

    #[test]
    fn a_cause_is_said_once() {
        let chain = |v: &[&str]| one_line(v.iter().map(|s| s.to_string()));
        assert_eq!(
            chain(&["plan p.json: Is a directory (os error 21)", "Is a directory (os error 21)"]),
            "plan p.json: Is a directory (os error 21)"
        );
        assert_eq!(chain(&["out of memory", "out of memory"]), "out of memory");
        assert_eq!(chain(&["reading x", "No such file"]), "reading x: No such file");
        assert_eq!(chain(&["a\nb", "c"]), "a b: c");
    }
}
