//! Output: readable tables by default, JSON on request.
//!
//! Everything goes through [`write_out`]: when the reader of stdout goes
//! away (`vine ... | head`), vine stops quietly instead of panicking.

use std::io::Write;

/// Write to stdout; a closed pipe ends the process quietly (exit 0).
pub fn write_out(args: std::fmt::Arguments) {
    let mut out = std::io::stdout().lock();
    if let Err(e) = out.write_fmt(args).and_then(|_| out.flush()) {
        if e.kind() == std::io::ErrorKind::BrokenPipe {
            std::process::exit(0);
        }
        eprintln!("error: cannot write to stdout: {e}");
        std::process::exit(1);
    }
}

/// `print!` through [`write_out`].
#[macro_export]
macro_rules! out {
    ($($t:tt)*) => { $crate::output::write_out(format_args!($($t)*)) };
}

/// `println!` through [`write_out`].
#[macro_export]
macro_rules! outln {
    () => { $crate::output::write_out(format_args!("\n")) };
    ($($t:tt)*) => { $crate::output::write_out(format_args!("{}\n", format_args!($($t)*))) };
}

use anyhow::{Context, Result};
use serde::Serialize;

use crate::args::JsonArg;

/// Print `value` as JSON and/or the table `table()` renders, as `--json` asks.
pub fn emit<T: Serialize>(json: &JsonArg, value: &T, table: impl FnOnce() -> String) -> Result<()> {
    match json.json.as_deref() {
        Some(p) if p.as_os_str() == "-" => {
            let text = serde_json::to_string_pretty(value)?;
            write_out(format_args!("{text}\n"));
        }
        Some(path) => {
            write_json(path, value)?;
            write_out(format_args!("{}", table()));
        }
        None => write_out(format_args!("{}", table())),
    }
    Ok(())
}

/// Write `value` as pretty JSON to `path`, creating parent directories.
pub fn write_json<T: Serialize>(path: &std::path::Path, value: &T) -> Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("{}: cannot create directory", dir.display()))?;
    }
    let text = serde_json::to_string_pretty(value)?;
    std::fs::write(path, text + "\n").with_context(|| format!("{}: cannot write", path.display()))
}

/// A plain text table with right-aligned columns.
pub struct Table {
    headers: Vec<String>,
    rows: Vec<Vec<String>>,
    left: Vec<usize>,
}

impl Table {
    /// A table with these column headers.
    pub fn new(headers: &[&str]) -> Self {
        Table { headers: headers.iter().map(|h| h.to_string()).collect(), rows: Vec::new(), left: Vec::new() }
    }

    /// Left-align these columns (text); the rest are right-aligned (numbers).
    pub fn left(mut self, columns: &[usize]) -> Self {
        self.left = columns.to_vec();
        self
    }

    /// Append a row.
    pub fn row(&mut self, cells: Vec<String>) {
        self.rows.push(cells);
    }

    /// Render with two-space indentation.
    pub fn render(&self) -> String {
        let n = self.headers.len();
        let mut width: Vec<usize> = self.headers.iter().map(|h| h.chars().count()).collect();
        for r in &self.rows {
            for (i, c) in r.iter().enumerate().take(n) {
                width[i] = width[i].max(c.chars().count());
            }
        }
        let line = |cells: &[String]| {
            let parts: Vec<String> = cells
                .iter()
                .enumerate()
                .map(|(i, c)| {
                    if self.left.contains(&i) {
                        format!("{c:<w$}", w = width[i])
                    } else {
                        format!("{c:>w$}", w = width[i])
                    }
                })
                .collect();
            format!("  {}\n", parts.join("  ").trim_end())
        };
        let mut out = line(&self.headers);
        for r in &self.rows {
            out.push_str(&line(r));
        }
        out
    }
}

/// A value with 3 significant figures (engineering presentation).
pub fn sig3(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let digits = 2 - v.abs().log10().floor() as i32;
    if digits > 0 { format!("{v:.*}", digits as usize) } else { format!("{}", v.round()) }
}

/// A short number: 3 significant figures without trailing zeros
/// ("5", "2.5", "0.0412"), scientific above a million ("6.24e8").
pub fn short(v: f64) -> String {
    if v.is_finite() && v.abs() >= 1e6 {
        let s = format!("{v:.2e}");
        return s.replace(".00e", "e").replace("0e", "e");
    }
    let s = sig3(v);
    if s.contains('.') { s.trim_end_matches('0').trim_end_matches('.').to_string() } else { s }
}

/// Fixed decimals.
pub fn fixed(v: f64, decimals: usize) -> String {
    let s = format!("{v:.decimals$}");
    // Avoid "-0.0".
    if s.trim_start_matches('-').chars().all(|c| c == '0' || c == '.') {
        s.trim_start_matches('-').to_string()
    } else {
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn significant_figures() {
        assert_eq!(sig3(8.2594), "8.26");
        assert_eq!(sig3(13.0899), "13.1");
        assert_eq!(sig3(20883.0), "20883");
        assert_eq!(sig3(0.0412), "0.0412");
        assert_eq!(fixed(-0.00001, 2), "0.00");
        assert_eq!(short(5.0), "5");
        assert_eq!(short(2.5), "2.5");
        assert_eq!(short(623_691_518.0), "6.24e8");
        assert_eq!(short(1e9), "1e9");
    }
}
