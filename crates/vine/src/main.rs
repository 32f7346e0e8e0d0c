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

/// Whether stdout (fd 1) was closed when the process started. The standard
/// library's start-up reopens a closed fd 0-2 on /dev/null before `main`,
/// so `main` cannot ask; [`PROBE_STDOUT`] runs earlier and records it.
#[cfg(target_os = "linux")]
static STDOUT_CLOSED_AT_START: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Runs before the standard library's start-up (an `.init_array`
/// constructor; glibc and musl run them before `main` and the runtime's
/// own initialisation, which happens in `main`).
#[cfg(target_os = "linux")]
#[used]
// SAFETY: `.init_array` holds pointers to functions the loader calls once,
// before `main`, on the main thread; this entry is such a function (it
// takes no arguments, which the ABI allows, and only queries fd 1 and stores
// to an atomic, with no allocation and no use of the not yet initialised
// runtime).
#[unsafe(link_section = ".init_array")]
static PROBE_STDOUT: extern "C" fn() = {
    extern "C" fn probe() {
        // SAFETY: F_GETFD only queries the descriptor table; EBADF (-1) is
        // the answer looked for.
        if unsafe { libc::fcntl(1, libc::F_GETFD) } == -1 {
            STDOUT_CLOSED_AT_START.store(true, std::sync::atomic::Ordering::Relaxed);
        }
    }
    probe
};

/// Before anything runs: make a file-size limit (`ulimit -f`) an error that
/// vine reports instead of a signal that kills it mid-write, and refuse a
/// stdout that is closed (the standard library would have reopened it on
/// /dev/null and every line written to it would vanish).
fn prepare_process() {
    #[cfg(unix)]
    {
        // SAFETY: setting SIGXFSZ to "ignore" at start-up, before any other
        // thread exists, has no preconditions; writes past the limit then
        // fail with EFBIG, which the atomic writer reports and cleans up.
        unsafe { libc::signal(libc::SIGXFSZ, libc::SIG_IGN) };
        #[cfg(target_os = "linux")]
        let closed = STDOUT_CLOSED_AT_START.load(std::sync::atomic::Ordering::Relaxed);
        // SAFETY: F_GETFD only queries the descriptor table; fd 1 needs no
        // validity for the query (EBADF is the answer we look for).
        #[cfg(not(target_os = "linux"))]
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
