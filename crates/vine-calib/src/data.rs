//! Measurement files: CSV with the unit of every column in its header.
//!
//! A header names each column `QUANTITY_UNIT`, the unit written with `_per_`
//! for `/` and `per_` for `1/`: `pressure_kPa`, `pressure_psi`, `angle_deg`,
//! `tension_N`, `curvature_per_m`, `curvature_per_mm`,
//! `force_per_length_N_per_cm`, `rate_mm_per_s`, `x_mm`. Any unit of the
//! quantity's kind that vine reads elsewhere is accepted (the list is in
//! every unit error). Columns may come in any order; each kind's columns
//! are all required (a shape file's `frame` is optional), and a column vine
//! does not know is refused rather than ignored. Lines starting with `#` are
//! comments; those before the header are kept (a synthetic file says so
//! there). Cells are plain numbers; an empty, non-numeric or non-finite cell
//! is refused with its line and column. Values are converted to SI on
//! reading.

use std::path::Path;

use serde::Serialize;
use vine_model::units::{Dimension, parse_quantity, plausible};

/// The largest measurement file read (64 MiB), checked before reading.
pub const FILE_LIMIT: u64 = 64 << 20;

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
}

const fn col(quantity: &'static str, dimension: Dimension, header: &'static str) -> ColumnSpec {
    ColumnSpec { quantity, dimension: Some(dimension), required: true, header }
}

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
        use Dimension::*;
        match self {
            Kind::Wrinkle => {
                const C: [ColumnSpec; 3] = [
                    col("pressure", Pressure, "pressure_kPa"),
                    col("angle", Angle, "angle_deg"),
                    col("tension", Force, "tension_N"),
                ];
                &C
            }
            Kind::Friction => {
                const C: [ColumnSpec; 3] = [
                    col("pressure", Pressure, "pressure_kPa"),
                    col("curvature", Curvature, "curvature_per_m"),
                    col("force_per_length", ForcePerLength, "force_per_length_N_per_cm"),
                ];
                &C
            }
            Kind::Growth => {
                const C: [ColumnSpec; 2] =
                    [col("pressure", Pressure, "pressure_kPa"), col("rate", Speed, "rate_mm_per_s")];
                &C
            }
            Kind::Shape => {
                const C: [ColumnSpec; 3] = [
                    ColumnSpec { quantity: "frame", dimension: None, required: false, header: "frame" },
                    col("x", Length, "x_mm"),
                    col("y", Length, "y_mm"),
                ];
                &C
            }
        }
    }

    /// vine's own header line for the kind.
    pub fn header(self) -> String {
        self.columns().iter().map(|c| c.header).collect::<Vec<_>>().join(",")
    }
}

/// A data row: its line in the file and its values in SI, in the order of
/// [`Kind::columns`] (an absent optional column reads 0).
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    /// 1-based line number in the file.
    pub line: u64,
    /// Values (SI).
    pub values: Vec<f64>,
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
    /// The comment lines before the header, without the `#`.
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
    #[error("{origin}: {message}")]
    File {
        /// The file.
        origin: String,
        /// What went wrong.
        message: String,
    },
    /// A problem at a line (and a column).
    #[error("{origin} line {line}{}: {message}", column.as_ref().map(|c| format!(", column {c}")).unwrap_or_default())]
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

/// Read and parse a measurement file of `kind`, refusing one over
/// [`FILE_LIMIT`] before reading it.
pub fn read(path: &Path, kind: Kind) -> Result<Table, DataError> {
    let origin = path.display().to_string();
    let file_err = |message: String| DataError::File { origin: origin.clone(), message };
    let meta = std::fs::metadata(path).map_err(|e| file_err(format!("cannot read: {e}")))?;
    if meta.is_dir() {
        return Err(file_err("is a directory, not a CSV file".into()));
    }
    if meta.len() > FILE_LIMIT {
        return Err(file_err(format!(
            "is {} bytes; measurement files are limited to {} MiB",
            meta.len(),
            FILE_LIMIT >> 20
        )));
    }
    let bytes = std::fs::read(path).map_err(|e| file_err(format!("cannot read: {e}")))?;
    let text = String::from_utf8(bytes).map_err(|e| {
        let line = 1 + e.as_bytes()[..e.utf8_error().valid_up_to()].iter().filter(|b| **b == b'\n').count() as u64;
        DataError::At { origin: origin.clone(), line, column: None, message: "is not UTF-8 text".into() }
    })?;
    parse(&text, &origin, kind)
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

/// Where each of the kind's columns is in the file, and its factor to SI.
struct Layout {
    /// Per kind column: (file column index, factor), `None` if absent.
    cols: Vec<Option<(usize, f64)>>,
    width: usize,
}

/// The header line: where each of the kind's columns is and its factor to SI.
fn read_header(kind: Kind, header: &csv::StringRecord, origin: &str, line: u64) -> Result<Layout, DataError> {
    let specs = kind.columns();
    let at = |column: Option<String>, message: String| DataError::At { origin: origin.into(), line, column, message };
    let mut cols: Vec<Option<(usize, f64)>> = vec![None; specs.len()];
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
            return Err(at(Some(name.into()), format!("unknown column {name:?}; {}", expected())));
        };
        if cols[k].is_some() {
            return Err(at(Some(name.into()), format!("a second {} column", spec.quantity)));
        }
        let factor = match spec.dimension {
            None => 1.0,
            Some(dim) => {
                let suffix = &name[spec.quantity.len() + 1..];
                if suffix.is_empty() {
                    return Err(at(
                        Some(name.into()),
                        format!("no unit after {}_; {dim} takes one of: {}", spec.quantity, dim.accepted()),
                    ));
                }
                let unit = unit_of(suffix);
                parse_quantity(&format!("1 {unit}"), dim).map_err(|_| {
                    at(
                        Some(name.into()),
                        format!(
                            "unknown unit {suffix:?} for {dim}; it takes one of: {} (written with _per_ for /)",
                            dim.accepted()
                        ),
                    )
                })?
            }
        };
        cols[k] = Some((i, factor));
    }
    for (k, spec) in specs.iter().enumerate() {
        if spec.required && cols[k].is_none() {
            return Err(at(None, format!("the header has no {} column; {}", spec.quantity, expected())));
        }
    }
    Ok(Layout { cols, width: header.len() })
}

/// Parse measurement-file text of `kind`; `origin` names it in errors.
pub fn parse(text: &str, origin: &str, kind: Kind) -> Result<Table, DataError> {
    let mut comments = Vec::new();
    for l in text.lines() {
        match l.trim_start().strip_prefix('#') {
            Some(c) => comments.push(c.trim().to_string()),
            None if l.trim().is_empty() => continue,
            None => break,
        }
    }
    // The reader sees only the data lines (comments and blank lines are
    // dropped here, since its own line count skips blank lines); `lines`
    // maps its line numbers back to the file's.
    let mut kept = String::with_capacity(text.len());
    let mut lines: Vec<u64> = Vec::new();
    for (i, l) in text.lines().enumerate() {
        if l.trim().is_empty() || l.trim_start().starts_with('#') {
            continue;
        }
        kept.push_str(l);
        kept.push('\n');
        lines.push(i as u64 + 1);
    }
    let physical = |p: Option<&csv::Position>| {
        p.and_then(|p| lines.get(p.line().saturating_sub(1) as usize)).copied().unwrap_or(0)
    };
    let mut reader =
        csv::ReaderBuilder::new().has_headers(false).flexible(true).trim(csv::Trim::All).from_reader(kept.as_bytes());
    let mut layout: Option<Layout> = None;
    let mut headers = Vec::new();
    let mut rows = Vec::new();
    let mut record = csv::StringRecord::new();
    loop {
        let more = reader.read_record(&mut record).map_err(|e| {
            let line = physical(e.position());
            DataError::At { origin: origin.into(), line, column: None, message: format!("not CSV: {e}") }
        })?;
        if !more {
            break;
        }
        let line = physical(record.position());
        let Some(lay) = layout.as_ref() else {
            let l = read_header(kind, &record, origin, line)?;
            headers = l.cols.iter().map(|c| c.map(|(i, _)| record[i].trim().to_string())).collect();
            layout = Some(l);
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
        let mut values = Vec::with_capacity(lay.cols.len());
        for (k, c) in lay.cols.iter().enumerate() {
            let spec = &kind.columns()[k];
            let Some((i, factor)) = *c else {
                values.push(0.0);
                continue;
            };
            let cell = record[i].trim();
            let at = |message: String| DataError::At {
                origin: origin.into(),
                line,
                column: Some(headers[k].clone().unwrap_or_default()),
                message,
            };
            if cell.is_empty() {
                return Err(at("the cell is empty; a number is required".into()));
            }
            let v: f64 = cell.parse().map_err(|_| at(format!("{cell:?} is not a number")))?;
            if !v.is_finite() {
                return Err(at(format!("{cell:?} is not finite; a finite number is required")));
            }
            let v = match spec.dimension {
                None => {
                    if v < 0.0 || v.fract() != 0.0 || v > u32::MAX as f64 {
                        return Err(at(format!("{cell:?} is not a frame number (a whole number from 0)")));
                    }
                    v
                }
                Some(dim) => plausible(v * factor, dim).map_err(|_| {
                    at(format!(
                        "{cell:?} is outside the plausible range of {dim} (magnitude at most {})",
                        dim.max_magnitude().1
                    ))
                })?,
            };
            values.push(v);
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
    Ok(Table { kind, origin: origin.into(), headers, comments, rows })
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
        assert_eq!(t.rows.len(), 2);
        assert_eq!(t.rows[0].values, vec![28_000.0, 10f64.to_radians(), 5.0]);
        assert_eq!(t.rows[0].line, 5);
        assert_eq!(t.rows[1].line, 7);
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
