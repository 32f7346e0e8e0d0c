//! Measurement files: CSV with the unit of every column in its header.
//!
//! # Format
//!
//! A header names each column `QUANTITY_UNIT`, the unit written with `_per_`
//! for `/` and `per_` for `1/`: `pressure_kPa`, `pressure_psi`, `angle_deg`,
//! `tension_N`, `curvature_per_m`, `curvature_per_mm`,
//! `force_per_length_N_per_cm`, `rate_mm_per_s`, `x_mm`. Any unit of the
//! quantity's kind that vine reads elsewhere is accepted (the list is in
//! every unit error). Columns may come in any order; each kind's columns
//! are all required (a shape file's `frame` is optional), and a column vine
//! does not know is refused rather than ignored. Values are converted to SI
//! on reading.
//!
//! - A UTF-8 byte order mark at the start of the file is skipped.
//! - Lines starting with `#` (after blanks) are comments, and blank lines
//!   are skipped. The comments before the header are kept (the first
//!   [`COMMENT_LINES`], each cut at [`COMMENT_CHARS`] characters; a
//!   synthetic file says so there). After the header, a line whose first
//!   cell is a spreadsheet's error value (`#N/A`, `#NUM!`, `#DIV/0!`,
//!   `#VALUE!`, `#REF!`, `#NAME?`, `#NULL!`) is a data row, and refused as
//!   not a number, not a comment silently dropped.
//! - Cells are plain numbers; an empty, non-numeric or non-finite cell is
//!   refused with its line and column, and so is a value outside what its
//!   column allows (below). Every message is one line naming the file, the
//!   line, the column as the header writes it, the cell as written and
//!   what is allowed.
//!
//! # What each column allows
//!
//! Every value must also lie within its quantity's plausible range
//! ([`vine_model::units::Dimension::max_magnitude`]: 10 MPa, 10 kN, 1e6 1/m,
//! 10 m/s, 1 km).
//!
//! | kind | column | allowed | why |
//! |---|---|---|---|
//! | wrinkle | pressure | 0 or more | a gauge pressure (above ambient) inflating the body; T = pi r^2 P / 2 - K has no meaning for a vacuum, and a reading below zero is a sensor offset to remove |
//! | wrinkle | angle | -360 to 360 deg | the body's bend either way, at most one turn |
//! | wrinkle | tension | 0 or more | a tendon only pulls; a reading below zero is the load cell's offset |
//! | friction | pressure | 0 or more | the locking body's gauge pressure, as above |
//! | friction | curvature | either sign | the guide's curvature; g(kappa) uses \|kappa\|, so a guide bent either way derates alike |
//! | friction | force_per_length | 0 or more | a slip force is a magnitude |
//! | growth | pressure | 0 or more | the body's gauge pressure, as above |
//! | growth | rate | either sign | the law has no negative rates, but a stalled body's measured rate scatters about zero (the synthetic file's do): censoring them would bias P_g; the fit warns of rates far below zero |
//! | shape | frame | a whole number, 0 to 4294967295, increasing | frames in time order, each frame's markers on consecutive lines: a frame number met again, or lower than the one before, is refused (it would merge markers out of order) |
//! | shape | x, y | any finite value | a coordinate in the base frame; a marker the tracker lost has no position, so its row is dropped, not written as NaN |
//!
//! # Reading
//!
//! [`read_text`] reads regular files only, at most [`FILE_LIMIT`] bytes, by
//! `vine_config::files::read_text`'s rule (a directory, a device such as
//! `/dev/zero`, a FIFO or a socket is refused before it is opened; the size
//! is checked before reading and the read stops at the limit). The text is
//! held while it is parsed; the parser keeps 32 bytes per data row
//! ([`ROW_BYTES`]) and reserves them once, from [`row_bound`], so the memory
//! a fit needs can be estimated from the text before any row is made.

use std::collections::VecDeque;
use std::io::Read;
use std::path::Path;

use serde::Serialize;
use vine_model::error::{Clean, Quoted};
use vine_model::units::{Dimension, number_text, parse_quantity, plausible};

/// The largest measurement file read (64 MiB), checked before reading and
/// while reading.
pub const FILE_LIMIT: u64 = 64 << 20;

/// Comment lines kept from before the header.
pub const COMMENT_LINES: usize = 64;

/// Characters kept of each comment line.
pub const COMMENT_CHARS: usize = 1000;

/// Heap bytes a data row takes in a [`Table`].
pub const ROW_BYTES: usize = std::mem::size_of::<Row>();

/// Columns a row holds at most (every kind has two or three).
pub const MAX_COLUMNS: usize = 3;

/// The kinds of measurement file.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Kind {
    /// Tendon tension against bend angle at several body pressures.
    Wrinkle,
    /// Locking-body slip force per length against locking pressure and
    /// guide curvature.
    Friction,
    /// Growth rate against body pressure.
    Growth,
    /// Tracked marker positions along the body, base first.
    Shape,
}

/// What values a column allows (beyond a finite, plausible number).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Allowed {
    /// Any sign.
    Any,
    /// Zero or more.
    NonNegative,
    /// Magnitude at most this (SI).
    AtMost(f64),
    /// A frame number: a whole number from 0 to `u32::MAX`, increasing.
    Frame,
}

/// One column a kind of file has.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ColumnSpec {
    /// The quantity's name in the header (before the unit).
    pub quantity: &'static str,
    /// Its dimension; `None` for a plain count (a shape file's frame).
    pub dimension: Option<Dimension>,
    /// Whether a file of the kind must have it.
    pub required: bool,
    /// How the header names it in vine's own files.
    pub header: &'static str,
    /// The values it allows.
    pub allowed: Allowed,
    /// What the value is, for messages ("a gauge pressure").
    pub meaning: &'static str,
}

const fn col(
    quantity: &'static str,
    dimension: Dimension,
    header: &'static str,
    allowed: Allowed,
    meaning: &'static str,
) -> ColumnSpec {
    ColumnSpec { quantity, dimension: Some(dimension), required: true, header, allowed, meaning }
}

/// A full turn (rad).
const TURN: f64 = core::f64::consts::TAU;

impl Kind {
    /// Every kind, in the order the CLI lists them.
    pub const ALL: [Kind; 4] = [Kind::Wrinkle, Kind::Friction, Kind::Growth, Kind::Shape];

    /// The kind's name ("wrinkle").
    pub fn name(self) -> &'static str {
        match self {
            Kind::Wrinkle => "wrinkle",
            Kind::Friction => "friction",
            Kind::Growth => "growth",
            Kind::Shape => "shape",
        }
    }

    /// The kind's columns, in the order [`Row::values`] holds them.
    pub fn columns(self) -> &'static [ColumnSpec] {
        use Allowed::*;
        use Dimension::*;
        const GAUGE: &str = "a gauge pressure, above ambient: a reading below zero is a sensor offset to remove";
        match self {
            Kind::Wrinkle => {
                const C: [ColumnSpec; 3] = [
                    col("pressure", Pressure, "pressure_kPa", NonNegative, GAUGE),
                    col("angle", Angle, "angle_deg", AtMost(TURN), "the body's bend either way, at most one turn"),
                    col(
                        "tension",
                        Force,
                        "tension_N",
                        NonNegative,
                        "a tendon only pulls; a reading below zero is the load cell's offset",
                    ),
                ];
                &C
            }
            Kind::Friction => {
                const C: [ColumnSpec; 3] = [
                    col("pressure", Pressure, "pressure_kPa", NonNegative, GAUGE),
                    col("curvature", Curvature, "curvature_per_m", Any, "the guide's curvature"),
                    col(
                        "force_per_length",
                        ForcePerLength,
                        "force_per_length_N_per_cm",
                        NonNegative,
                        "a slip force per length is a magnitude",
                    ),
                ];
                &C
            }
            Kind::Growth => {
                const C: [ColumnSpec; 2] = [
                    col("pressure", Pressure, "pressure_kPa", NonNegative, GAUGE),
                    col("rate", Speed, "rate_mm_per_s", Any, "the measured growth rate"),
                ];
                &C
            }
            Kind::Shape => {
                const LOST: &str =
                    "a marker's coordinate in the base frame; a marker the tracker lost has no position: drop its row";
                const C: [ColumnSpec; 3] = [
                    ColumnSpec {
                        quantity: "frame",
                        dimension: None,
                        required: false,
                        header: "frame",
                        allowed: Frame,
                        meaning: "frames in time order, each frame's markers on consecutive lines",
                    },
                    col("x", Length, "x_mm", Any, LOST),
                    col("y", Length, "y_mm", Any, LOST),
                ];
                &C
            }
        }
    }

    /// vine's own header line for the kind.
    pub fn header(self) -> String {
        self.columns().iter().map(|c| c.header).collect::<Vec<_>>().join(",")
    }

    /// The fewest bytes a data line of this kind can take with `width`
    /// columns: one character a cell, a comma between, a newline.
    pub fn min_line_bytes(width: usize) -> usize {
        2 * width.max(1)
    }
}

/// A data row: its line in the file and its values in SI, in the order of
/// [`Kind::columns`] (an absent optional column, and the columns past a
/// kind's last, read 0).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Row {
    /// 1-based line number in the file.
    pub line: u64,
    /// Values (SI).
    pub values: [f64; MAX_COLUMNS],
}

/// A measurement file, read and converted.
#[derive(Clone, Debug, PartialEq)]
pub struct Table {
    /// Its kind.
    pub kind: Kind,
    /// Where it came from (for messages).
    pub origin: String,
    /// The header's column names as written, in the kind's column order
    /// (an absent optional column is `None`).
    pub headers: Vec<Option<String>>,
    /// The comment lines before the header, without the `#` (at most
    /// [`COMMENT_LINES`]).
    pub comments: Vec<String>,
    /// The data rows.
    pub rows: Vec<Row>,
}

impl Table {
    /// Whether the file says it is synthetic (a comment containing
    /// "synthetic").
    pub fn synthetic(&self) -> bool {
        self.comments.iter().any(|c| c.to_ascii_lowercase().contains("synthetic"))
    }

    /// Column `i` of every row (SI).
    pub fn column(&self, i: usize) -> Vec<f64> {
        self.rows.iter().map(|r| r.values[i]).collect()
    }
}

/// A bad measurement file. Display is one line naming the file, and the
/// line and column where there is one.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum DataError {
    /// The file could not be read.
    #[error("{}: {message}", Clean(.origin))]
    File {
        /// The file.
        origin: String,
        /// What went wrong.
        message: String,
    },
    /// A problem at a line (and a column).
    #[error("{} line {line}{}: {message}", Clean(.origin), column.as_ref().map(|c| format!(", column {}", Clean(c))).unwrap_or_default())]
    At {
        /// The file.
        origin: String,
        /// 1-based line.
        line: u64,
        /// The column's header, if one.
        column: Option<String>,
        /// What is wrong and what is allowed.
        message: String,
    },
}

/// The text of a measurement file: a regular file (not a directory,
/// device, FIFO or socket) of at most [`FILE_LIMIT`] bytes, checked before
/// and while reading, in UTF-8.
pub fn read_text(path: &Path) -> Result<String, DataError> {
    use vine_config::ConfigError;
    vine_config::files::read_text(path, FILE_LIMIT, "measurement").map_err(|e| {
        let origin = path.display().to_string();
        match e {
            ConfigError::Io { what, error, .. } => DataError::File { origin, message: format!("{what}: {error}") },
            ConfigError::NotAFile { message, .. } => DataError::File { origin, message },
            other => DataError::File { origin, message: other.to_string() },
        }
    })
}

/// Read and parse a measurement file of `kind` ([`read_text`], then
/// [`parse`]).
pub fn read(path: &Path, kind: Kind) -> Result<Table, DataError> {
    let text = read_text(path)?;
    parse(&text, &path.display().to_string(), kind)
}

/// The most data rows `text` can hold: its lines that are neither blank
/// nor comments, less the header. Counted without allocating, so that what
/// a fit needs can be estimated before the rows are made.
pub fn row_bound(text: &str) -> usize {
    let mut lines = DataLines::new(strip_bom(text));
    let mut n = 0usize;
    while lines.next_data_line().is_some() {
        n += 1;
    }
    n.saturating_sub(1)
}

/// The unit text of a header suffix: `_per_` is `/`, a leading `per_` is
/// `1/` (`N_per_cm` -> `N/cm`, `per_m` -> `1/m`).
fn unit_of(suffix: &str) -> String {
    let s = match suffix.strip_prefix("per_") {
        Some(rest) => format!("1/{rest}"),
        None => suffix.to_string(),
    };
    s.replace("_per_", "/")
}

/// Where each of the kind's columns is in the file, its factor to SI and
/// its unit as written.
struct Layout {
    /// Per kind column: (file column index, factor, unit text), `None` if
    /// absent.
    cols: Vec<Option<(usize, f64, String)>>,
    width: usize,
}

/// The header line: where each of the kind's columns is and its factor to SI.
fn read_header(kind: Kind, header: &csv::StringRecord, origin: &str, line: u64) -> Result<Layout, DataError> {
    let specs = kind.columns();
    let at = |column: Option<String>, message: String| DataError::At { origin: origin.into(), line, column, message };
    let mut cols: Vec<Option<(usize, f64, String)>> = vec![None; specs.len()];
    let expected = || {
        format!(
            "a {} file has the columns {} (units may differ: pressure_psi, curvature_per_mm, ...)",
            kind.name(),
            kind.header()
        )
    };
    for (i, name) in header.iter().enumerate() {
        let name = name.trim();
        // The longest quantity name that prefixes the header wins
        // (force_per_length before a hypothetical force).
        let found = specs
            .iter()
            .enumerate()
            .filter(|(_, s)| match s.dimension {
                None => name == s.quantity,
                Some(_) => name.strip_prefix(s.quantity).is_some_and(|r| r.starts_with('_')),
            })
            .max_by_key(|(_, s)| s.quantity.len());
        let Some((k, spec)) = found else {
            return Err(at(Some(name.into()), format!("unknown column {}; {}", Quoted(name), expected())));
        };
        if cols[k].is_some() {
            return Err(at(Some(name.into()), format!("a second {} column", spec.quantity)));
        }
        let (factor, unit) = match spec.dimension {
            None => (1.0, String::new()),
            Some(dim) => {
                let suffix = &name[spec.quantity.len() + 1..];
                if suffix.is_empty() {
                    return Err(at(
                        Some(name.into()),
                        format!("no unit after {}_; {dim} takes one of: {}", spec.quantity, dim.accepted()),
                    ));
                }
                let unit = unit_of(suffix);
                let factor = parse_quantity(&format!("1 {unit}"), dim).map_err(|_| {
                    at(
                        Some(name.into()),
                        format!(
                            "unknown unit {} for {dim}; it takes one of: {} (written with _per_ for /)",
                            Quoted(suffix),
                            dim.accepted()
                        ),
                    )
                })?;
                (factor, unit)
            }
        };
        cols[k] = Some((i, factor, unit));
    }
    for (k, spec) in specs.iter().enumerate() {
        if spec.required && cols[k].is_none() {
            return Err(at(None, format!("the header has no {} column; {}", spec.quantity, expected())));
        }
    }
    Ok(Layout { cols, width: header.len() })
}

/// `text` without a UTF-8 byte order mark at its start.
fn strip_bom(text: &str) -> &str {
    text.strip_prefix('\u{feff}').unwrap_or(text)
}

/// A spreadsheet's error value, which starts with `#` but is a cell.
fn spreadsheet_error(line: &str) -> bool {
    let first = line.split(',').next().unwrap_or("").trim().trim_matches('"').to_ascii_uppercase();
    ["#N/A", "#NUM!", "#DIV/0!", "#VALUE!", "#REF!", "#NAME?", "#NULL!"].contains(&first.as_str())
}

/// The data lines of a text (neither blank nor comments), as a byte
/// stream for the CSV reader, with the physical line of each: the reader
/// sees only the data lines, and a record's byte offset maps back to its
/// line through `starts` (entries for the lines handed out and not yet
/// passed, so it stays as short as the reader's buffer).
struct DataLines<'a> {
    rest: &'a str,
    /// Physical number of the next line in `rest`.
    next_line: u64,
    /// The part of the current data line not yet handed out.
    pending: &'a [u8],
    /// Whether the current data line's `\n` is still to be handed out.
    newline_pending: bool,
    /// Bytes handed out so far.
    emitted: u64,
    /// (offset in the stream, physical line) of the data lines handed out.
    starts: VecDeque<(u64, u64)>,
    /// Whether the header (the first data line) has been met.
    header_seen: bool,
    /// The comments before the header.
    comments: Vec<String>,
}

impl<'a> DataLines<'a> {
    fn new(text: &'a str) -> Self {
        DataLines {
            rest: text,
            next_line: 1,
            pending: &[],
            newline_pending: false,
            emitted: 0,
            starts: VecDeque::new(),
            header_seen: false,
            comments: Vec::new(),
        }
    }

    /// The next data line (without its line end) and its physical number;
    /// comments before the header are kept on the way. A line ends at
    /// `\n`, `\r\n` or a lone `\r`.
    fn next_data_line(&mut self) -> Option<(&'a str, u64)> {
        while !self.rest.is_empty() {
            let (line, rest) = match self.rest.find(['\n', '\r']) {
                Some(i) => {
                    let skip = if self.rest[i..].starts_with("\r\n") { 2 } else { 1 };
                    (&self.rest[..i], &self.rest[i + skip..])
                }
                None => (self.rest, ""),
            };
            self.rest = rest;
            let number = self.next_line;
            self.next_line += 1;
            let t = line.trim();
            if t.is_empty() {
                continue;
            }
            if let Some(c) = t.strip_prefix('#')
                && !(self.header_seen && spreadsheet_error(t))
            {
                if !self.header_seen && self.comments.len() < COMMENT_LINES {
                    self.comments.push(c.trim().chars().take(COMMENT_CHARS).collect());
                }
                continue;
            }
            self.header_seen = true;
            return Some((line, number));
        }
        None
    }

    /// The physical line of the data byte at stream offset `byte` (at or
    /// after every offset asked before).
    fn line_at(&mut self, byte: u64) -> u64 {
        while self.starts.len() > 1 && self.starts[1].0 <= byte {
            self.starts.pop_front();
        }
        self.starts.front().map_or(0, |s| s.1)
    }
}

impl Read for DataLines<'_> {
    /// The data lines, each ended by one `\n`.
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let mut n = 0;
        while n < buf.len() {
            if self.pending.is_empty() {
                if self.newline_pending {
                    buf[n] = b'\n';
                    n += 1;
                    self.emitted += 1;
                    self.newline_pending = false;
                    continue;
                }
                let Some((line, number)) = self.next_data_line() else { break };
                self.starts.push_back((self.emitted, number));
                self.pending = line.as_bytes();
                self.newline_pending = true;
            }
            let k = self.pending.len().min(buf.len() - n);
            buf[n..n + k].copy_from_slice(&self.pending[..k]);
            self.pending = &self.pending[k..];
            self.emitted += k as u64;
            n += k;
        }
        Ok(n)
    }
}

/// Parse measurement-file text of `kind`; `origin` names it in errors.
pub fn parse(text: &str, origin: &str, kind: Kind) -> Result<Table, DataError> {
    let capacity = row_bound(text);
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .trim(csv::Trim::All)
        .from_reader(DataLines::new(strip_bom(text)));
    let mut layout: Option<Layout> = None;
    let mut headers: Vec<Option<String>> = Vec::new();
    let mut rows: Vec<Row> = Vec::new();
    let mut record = csv::StringRecord::new();
    // The frame of the rows so far and the line it started on.
    let mut frame: Option<(u32, u64)> = None;
    loop {
        let more = reader.read_record(&mut record).map_err(|e| {
            let line = e.position().map_or(0, |p| reader.get_mut().line_at(p.byte()));
            DataError::At { origin: origin.into(), line, column: None, message: format!("not CSV: {e}") }
        })?;
        if !more {
            break;
        }
        let line = reader.get_mut().line_at(record.position().map_or(0, |p| p.byte()));
        let Some(lay) = layout.as_ref() else {
            let l = read_header(kind, &record, origin, line)?;
            headers = l.cols.iter().map(|c| c.as_ref().map(|(i, ..)| record[*i].trim().to_string())).collect();
            layout = Some(l);
            rows.reserve_exact(capacity);
            continue;
        };
        if record.len() != lay.width {
            return Err(DataError::At {
                origin: origin.into(),
                line,
                column: None,
                message: format!("has {} fields but the header has {}", record.len(), lay.width),
            });
        }
        let mut values = [0.0; MAX_COLUMNS];
        for (k, c) in lay.cols.iter().enumerate() {
            let spec = &kind.columns()[k];
            let Some((i, factor, unit)) = c else { continue };
            let at = |message: String| DataError::At {
                origin: origin.into(),
                line,
                column: Some(headers[k].clone().unwrap_or_default()),
                message,
            };
            values[k] = cell(record[*i].trim(), spec, *factor, unit).map_err(at)?;
        }
        if kind == Kind::Shape && lay.cols[0].is_some() {
            let f = values[0] as u32;
            match frame {
                Some((prev, _)) if f == prev => {}
                Some((prev, from)) if f < prev => {
                    return Err(DataError::At {
                        origin: origin.into(),
                        line,
                        column: headers[0].clone(),
                        message: format!(
                            "frame {f} after frame {prev} (from line {from}); frames are numbered in increasing order, each frame's markers on consecutive lines"
                        ),
                    });
                }
                _ => frame = Some((f, line)),
            }
        }
        rows.push(Row { line, values });
    }
    if layout.is_none() {
        return Err(DataError::File {
            origin: origin.into(),
            message: format!("is empty; a {} file starts with the header {}", kind.name(), kind.header()),
        });
    }
    if rows.is_empty() {
        return Err(DataError::File { origin: origin.into(), message: "has a header but no data rows".into() });
    }
    let comments = std::mem::take(&mut reader.get_mut().comments);
    Ok(Table { kind, origin: origin.into(), headers, comments, rows })
}

/// `v` to six significant figures (a bound in a message: 1450.38 psi, not
/// 1450.377377302 psi).
fn six_figures(v: f64) -> f64 {
    if v == 0.0 || !v.is_finite() {
        return v;
    }
    let k = 5 - v.abs().log10().floor() as i32;
    let scale = 10f64.powi(k.clamp(-300, 300));
    (v * scale).round() / scale
}

/// One cell of a column as SI, or what is wrong with it and what the
/// column allows.
fn cell(text: &str, spec: &ColumnSpec, factor: f64, unit: &str) -> Result<f64, String> {
    let with_unit = |si: f64| {
        let v = six_figures(si / factor);
        if unit.is_empty() { number_text(v) } else { format!("{} {unit}", number_text(v)) }
    };
    // The range allowed (SI): the column's rule within the quantity's
    // plausible magnitude.
    let plausible_max = spec.dimension.map_or(u32::MAX as f64, |d| d.max_magnitude().0);
    let (lo, hi) = match spec.allowed {
        Allowed::NonNegative | Allowed::Frame => (0.0, plausible_max),
        Allowed::AtMost(max) => (-max.min(plausible_max), max.min(plausible_max)),
        Allowed::Any => (-plausible_max, plausible_max),
    };
    let allowed = || match spec.allowed {
        Allowed::Frame => format!("a whole number from 0 to {} ({})", u32::MAX, spec.meaning),
        _ => format!("{} to {} ({})", with_unit(lo), with_unit(hi), spec.meaning),
    };
    if text.is_empty() {
        return Err(format!("the cell is empty; allowed: {}", allowed()));
    }
    let Ok(v) = text.parse::<f64>() else {
        return Err(format!("{} is not a number; allowed: {}", Quoted(text), allowed()));
    };
    if !v.is_finite() {
        return Err(format!("{} is not finite; allowed: {}", Quoted(text), allowed()));
    }
    let Some(dim) = spec.dimension else {
        // A frame number.
        if v < 0.0 || v.fract() != 0.0 || v > u32::MAX as f64 {
            return Err(format!("{} is not a frame number; allowed: {}", Quoted(text), allowed()));
        }
        return Ok(v);
    };
    let Ok(si) = plausible(v * factor, dim) else {
        return Err(format!("{} is outside the plausible range of {dim}; allowed: {}", Quoted(text), allowed()));
    };
    if si < lo * (1.0 + 1e-12) || si > hi * (1.0 + 1e-12) {
        let what = if si < 0.0 && lo == 0.0 { "is below zero" } else { "is not allowed" };
        return Err(format!("{} {what}; allowed: {}", Quoted(text), allowed()));
    }
    Ok(si)
}

/// Write a table of `kind` in vine's own units (the kind's header), with
/// `comments` as `#` lines first. `rows` hold SI values in the kind's
/// column order.
pub fn write(kind: Kind, comments: &[String], rows: &[Vec<f64>]) -> String {
    let mut out = String::new();
    for c in comments {
        out.push_str(&format!("# {c}\n"));
    }
    out.push_str(&kind.header());
    out.push('\n');
    let factors: Vec<f64> = kind
        .columns()
        .iter()
        .map(|c| match c.dimension {
            None => 1.0,
            Some(dim) => parse_quantity(&format!("1 {}", unit_of(&c.header[c.quantity.len() + 1..])), dim)
                .expect("vine's own headers use known units"),
        })
        .collect();
    for r in rows {
        let cells: Vec<String> = r
            .iter()
            .zip(&factors)
            .zip(kind.columns())
            .map(|((v, f), c)| if c.dimension.is_none() { format!("{v}") } else { format!("{:.6}", v / f) })
            .collect();
        out.push_str(&cells.join(","));
        out.push('\n');
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn units_in_headers_convert_to_si() {
        let t = parse("pressure_psi,curvature_per_mm,force_per_length_N_per_cm\n1,0.01,2\n", "f.csv", Kind::Friction)
            .unwrap();
        let v = &t.rows[0].values;
        assert!((v[0] - 6894.757293168361).abs() < 1e-9);
        assert!((v[1] - 10.0).abs() < 1e-12);
        assert!((v[2] - 200.0).abs() < 1e-12);
    }

    #[test]
    fn columns_in_any_order_and_comments() {
        let t = parse(
            "# synthetic: test\n# more\ntension_N,pressure_kPa,angle_deg\n# mid comment\n5,28,10\n\n6,14,20\n",
            "w.csv",
            Kind::Wrinkle,
        )
        .unwrap();
        assert!(t.synthetic());
        assert_eq!(t.comments, ["synthetic: test", "more"]);
        assert_eq!(t.rows.len(), 2);
        assert_eq!(t.rows[0].values, [28_000.0, 10f64.to_radians(), 5.0]);
        assert_eq!(t.rows[0].line, 5);
        assert_eq!(t.rows[1].line, 7);
    }

    /// Line numbers are the file's, past blank lines, comments, CRLF line
    /// ends and a quoted cell that spans two lines, and far past the CSV
    /// reader's buffer.
    #[test]
    fn line_numbers_are_the_files() {
        let mut text = String::from("# c\n\npressure_kPa,rate_mm_per_s\r\n");
        let mut want = Vec::new();
        for i in 0..3000 {
            want.push(text.matches(['\n', '\r']).count() as u64 - text.matches("\r\n").count() as u64 + 1);
            text.push_str(&match i % 4 {
                0 => format!("{i},1\r\n"),
                1 => format!("  {i} , 2\n"),
                2 => format!("\"{i}\",3\n\n# note\n"),
                _ if i % 8 == 3 => format!("{i},4\r   \r"),
                _ => format!("{i},4\n   \n"),
            });
        }
        let t = parse(&text, "g.csv", Kind::Growth).unwrap();
        let got: Vec<u64> = t.rows.iter().map(|r| r.line).collect();
        assert_eq!(got, want);
        assert_eq!(row_bound(&text), 3000);
        // A quoted cell over two lines is one row, at its first line.
        let t = parse("pressure_kPa,rate_mm_per_s\n1,\"2\n\"\n3,4\n", "g.csv", Kind::Growth).unwrap();
        assert_eq!(t.rows.iter().map(|r| r.line).collect::<Vec<_>>(), [2, 4]);
        let e = err("pressure_kPa,rate_mm_per_s\n1,2\n1,\"x\ny\"\n3,4\n", Kind::Growth);
        assert!(e.contains("line 3, column rate_mm_per_s") && e.contains("is not a number"), "{e}");
    }

    fn err(text: &str, kind: Kind) -> String {
        let e = parse(text, "d.csv", kind).unwrap_err().to_string();
        assert_eq!(e.lines().count(), 1, "{e}");
        e
    }

    #[test]
    fn bad_files_name_the_line_and_column() {
        let e = err("pressure_kPa,angle_deg\n1,2\n", Kind::Wrinkle);
        assert!(e.contains("line 1") && e.contains("no tension column"), "{e}");
        let e = err("pressure_kPa,angle_deg,tension_lb\n", Kind::Wrinkle);
        assert!(e.contains("column tension_lb") && e.contains("unknown unit \"lb\"") && e.contains("N, mN"), "{e}");
        let e = err("pressure_kPa,angle_deg,tension_N\n1,2,3\n4,x,6\n", Kind::Wrinkle);
        assert!(e.contains("line 3, column angle_deg") && e.contains("\"x\" is not a number"), "{e}");
        let e = err("pressure_kPa,angle_deg,tension_N\n1,2,NaN\n", Kind::Wrinkle);
        assert!(e.contains("line 2, column tension_N") && e.contains("not finite"), "{e}");
        let e = err("pressure_kPa,angle_deg,tension_N\n1,,3\n", Kind::Wrinkle);
        assert!(e.contains("line 2, column angle_deg") && e.contains("empty"), "{e}");
        let e = err("", Kind::Growth);
        assert!(e.contains("is empty") && e.contains("pressure_kPa,rate_mm_per_s"), "{e}");
        let e = err("pressure_kPa,rate_mm_per_s\n", Kind::Growth);
        assert!(e.contains("no data rows"), "{e}");
        let e = err("pressure_kPa,rate_mm_per_s\n1,2,3\n", Kind::Growth);
        assert!(e.contains("line 2") && e.contains("3 fields"), "{e}");
        let e = err("pressure_kPa,rate_mm_per_s,temp_C\n", Kind::Growth);
        assert!(e.contains("unknown column \"temp_C\""), "{e}");
        let e = err("pressure,rate_mm_per_s\n", Kind::Growth);
        assert!(e.contains("unknown column \"pressure\""), "{e}");
        let e = err("frame,x_mm,y_mm\n1.5,0,0\n", Kind::Shape);
        assert!(e.contains("column frame") && e.contains("whole number"), "{e}");
        let e = err("pressure_kPa,rate_mm_per_s\n1e300,2\n", Kind::Growth);
        assert!(e.contains("plausible"), "{e}");
    }

    /// A byte order mark before a leading comment (as spreadsheets write)
    /// is skipped; one before the header too.
    #[test]
    fn a_byte_order_mark_is_skipped() {
        for text in
            ["\u{feff}# synthetic\npressure_kPa,rate_mm_per_s\n40,10\n", "\u{feff}pressure_kPa,rate_mm_per_s\n40,10\n"]
        {
            let t = parse(text, "g.csv", Kind::Growth).unwrap();
            assert_eq!(t.rows.len(), 1);
            assert_eq!(t.rows[0].line, if text.contains('#') { 3 } else { 2 });
            assert_eq!(t.headers[0].as_deref(), Some("pressure_kPa"));
        }
        assert!(
            parse("\u{feff}# synthetic\npressure_kPa,rate_mm_per_s\n40,10\n", "g", Kind::Growth).unwrap().synthetic()
        );
    }

    /// Every column's rule, at its edges, with the line, the column, the
    /// cell as written and what is allowed.
    #[test]
    fn each_column_allows_what_its_quantity_can_be() {
        let w = "pressure_kPa,angle_deg,tension_N\n";
        let e = err(&format!("{w}14,5,3\n-14,5,3\n"), Kind::Wrinkle);
        assert!(e.contains("line 3, column pressure_kPa: \"-14\" is below zero; allowed: 0 kPa to 10000 kPa"), "{e}");
        assert!(e.contains("gauge pressure"), "{e}");
        let e = err(&format!("{w}14,5,-0.5\n"), Kind::Wrinkle);
        assert!(e.contains("column tension_N: \"-0.5\" is below zero; allowed: 0 N to 10000 N"), "{e}");
        let e = err(&format!("{w}14,361,3\n"), Kind::Wrinkle);
        assert!(e.contains("column angle_deg: \"361\" is not allowed; allowed: -360 deg to 360 deg"), "{e}");
        let e = err("pressure_kPa,angle_rad,tension_N\n14,-7,3\n", Kind::Wrinkle);
        assert!(e.contains("allowed: -6.28319 rad to 6.28319 rad"), "{e}");
        // The edges are allowed, and -0.
        let t = parse(&format!("{w}0,360,0\n-0,-360,-0\n"), "w", Kind::Wrinkle).unwrap();
        assert_eq!(t.rows.len(), 2);
        let f = "pressure_kPa,curvature_per_m,force_per_length_N_per_cm\n";
        let e = err(&format!("{f}-1,0,2\n"), Kind::Friction);
        assert!(e.contains("column pressure_kPa") && e.contains("below zero"), "{e}");
        let e = err(&format!("{f}1,0,-2\n"), Kind::Friction);
        assert!(
            e.contains("column force_per_length_N_per_cm: \"-2\" is below zero; allowed: 0 N/cm to 10000 N/cm"),
            "{e}"
        );
        assert_eq!(parse(&format!("{f}1,-5,2\n"), "f", Kind::Friction).unwrap().rows[0].values[1], -5.0);
        let e = err("pressure_psi,rate_mm_per_s\n-2,1\n", Kind::Growth);
        assert!(e.contains("allowed: 0 psi to 1450.38 psi"), "{e}");
        assert_eq!(
            parse("pressure_kPa,rate_mm_per_s\n20,-1.5\n", "g", Kind::Growth).unwrap().rows[0].values[1],
            -1.5e-3
        );
        // Shape: NaN-like text, a lost marker's spreadsheet error value,
        // frames out of order or met again.
        for bad in ["nan", "NaN", "-inf", "Infinity", "1e999", "NA", "N/A", "null", "-", "#N/A"] {
            let e = err(&format!("frame,x_mm,y_mm\n0,1,2\n0,{bad},3\n"), Kind::Shape);
            assert!(e.contains("line 3, column x_mm") && e.contains("drop its row"), "{bad}: {e}");
        }
        let e = err("x_mm,y_mm\n1,2\n#N/A,#N/A\n", Kind::Shape);
        assert!(e.contains("line 3, column x_mm: \"#N/A\" is not a number"), "{e}");
        let e = err("frame,x_mm,y_mm\n3,1,2\n3,1,3\n4,1,2\n3,1,4\n", Kind::Shape);
        assert!(e.contains("line 5, column frame: frame 3 after frame 4 (from line 4)"), "{e}");
        let e = err("frame,x_mm,y_mm\n-1,1,2\n", Kind::Shape);
        assert!(e.contains("not a frame number; allowed: a whole number from 0 to 4294967295"), "{e}");
        let e = err("frame,x_mm,y_mm\n1e10,1,2\n", Kind::Shape);
        assert!(e.contains("not a frame number"), "{e}");
        let t = parse("frame,x_mm,y_mm\n0,1,2\n0,-1,3\n7,1,2\n4294967295,1,1\n", "s", Kind::Shape).unwrap();
        assert_eq!(t.rows.len(), 4);
    }

    /// User text in messages is escaped and cut short.
    #[test]
    fn messages_escape_and_cut_user_text() {
        let long = "9".repeat(400);
        let e = err(&format!("pressure_kPa,rate_mm_per_s\n1,{long}x\n"), Kind::Growth);
        assert!(e.len() < 400, "{e}");
        let e = err("pressure_kPa,rate_mm_per_s\n1,\"\u{1b}[31m\"\n", Kind::Growth);
        assert!(!e.contains('\u{1b}') && e.contains("\\u{1b}"), "{e}");
        let e = parse("p\u{7},rate_mm_per_s\n", "a\u{1b}b.csv", Kind::Growth).unwrap_err().to_string();
        assert!(!e.contains('\u{1b}') && !e.contains('\u{7}'), "{e}");
    }

    #[test]
    fn only_the_first_comments_are_kept() {
        let mut text: String = (0..1000).map(|i| format!("# {i} {}\n", "x".repeat(2000))).collect();
        text.push_str("pressure_kPa,rate_mm_per_s\n1,2\n");
        let t = parse(&text, "g", Kind::Growth).unwrap();
        assert_eq!(t.comments.len(), COMMENT_LINES);
        assert!(t.comments.iter().all(|c| c.chars().count() == COMMENT_CHARS));
        assert_eq!(t.rows[0].line, 1002);
    }

    #[test]
    fn writes_what_it_reads() {
        let rows = vec![vec![28_000.0, 0.2, 5.5], vec![14_000.0, 0.1, 1.25]];
        let text = write(Kind::Wrinkle, &["synthetic".into()], &rows);
        let t = parse(&text, "w.csv", Kind::Wrinkle).unwrap();
        for (a, b) in t.rows.iter().zip(&rows) {
            for (x, y) in a.values.iter().zip(b) {
                assert!((x - y).abs() < 1e-6 * y.abs().max(1.0), "{x} {y}");
            }
        }
    }
}
