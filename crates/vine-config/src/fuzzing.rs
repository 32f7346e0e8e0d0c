//! The readers' contract, as checks shared by the fuzz targets (`fuzz/` at
//! the workspace root) and the generated-corpus test
//! (`tests/fuzz_corpus.rs`). Not part of the API.
//!
//! On any input every reader must: not panic; on error, have a `Display`
//! that is exactly one non-empty line; on success, give finite numbers only
//! (region box bounds may be infinite, never NaN). Each checker runs one
//! reader on `text` and `assert!`s that contract: a panic is what a fuzzer
//! reports. Panic messages start `reader: class:` so the corpus test can
//! group them.

use core::fmt::{Debug, Display};

use vine_model::params::FIELDS;
use vine_model::units::{Dimension, parse_quantity};
use vine_model::{Obstacle, Point2, Region};

/// The origin (file name) the checkers pass to the readers.
pub const ORIGIN: &str = "fuzz.toml";

/// The tendon offset `r` the segment checker passes (ucsb2021's, 16 mm).
pub const SEGMENT_R: f64 = 0.016;

/// Every [`Dimension`], in the order [`quantity`]'s selector byte picks them.
pub const DIMENSIONS: [Dimension; 10] = [
    Dimension::Length,
    Dimension::Angle,
    Dimension::Pressure,
    Dimension::Force,
    Dimension::Curvature,
    Dimension::ForcePerLength,
    Dimension::Time,
    Dimension::Speed,
    Dimension::GrowthRate,
    Dimension::Dimensionless,
];

/// The error contract: `Display` is one non-empty line. The panic message
/// names the error's variants (`[Unit/UnknownUnit]`) so that failures group
/// by where the message is made.
fn check_error<E: Display + Debug>(reader: &str, err: &E) {
    let msg = err.to_string();
    let kind = variants(&format!("{err:?}"));
    assert!(!msg.is_empty(), "{reader}: empty error [{kind}]: the error's Display is empty");
    assert!(!msg.contains('\n'), "{reader}: multi-line error [{kind}]: the error's Display has a newline: {msg:?}");
}

/// The enum variants named in a `Debug` string, outermost first
/// (`Unit { .., source: UnknownUnit { .. } }` gives `Unit/UnknownUnit`);
/// quoted text is skipped.
fn variants(debug: &str) -> String {
    let mut out: Vec<&str> = Vec::new();
    let bytes = debug.as_bytes();
    let (mut i, mut start) = (0, None);
    while i < bytes.len() {
        let b = bytes[i];
        if b == b'"' {
            // Skip a quoted string, with its escapes.
            i += 1;
            while i < bytes.len() && bytes[i] != b'"' {
                i += if bytes[i] == b'\\' { 2 } else { 1 };
            }
            start = None;
        } else if b.is_ascii_alphanumeric() || b == b'_' {
            start = start.or(Some(i));
        } else if let Some(s) = start.take() {
            let word = &debug[s..i];
            let opens = debug[i..].trim_start().starts_with(['{', '(']);
            if opens && word.starts_with(|c: char| c.is_ascii_uppercase()) {
                out.push(word);
            }
        }
        i += 1;
    }
    out.join("/")
}

fn check_finite(reader: &str, what: &str, v: f64) {
    assert!(v.is_finite(), "{reader}: non-finite value: {what} = {v} was accepted");
}

fn check_point(reader: &str, what: &str, p: Point2) {
    check_finite(reader, &format!("{what}.x"), p.x);
    check_finite(reader, &format!("{what}.y"), p.y);
}

/// `parse_robot` on `text`: every field in `FIELDS` that is set is finite.
pub fn robot_file(text: &str) {
    match crate::parse_robot(text, ORIGIN) {
        Ok(params) => {
            for f in FIELDS {
                if let Some(v) = (f.get)(&params) {
                    check_finite("robot_file", f.name, v);
                }
            }
        }
        Err(e) => check_error("robot_file", &e),
    }
}

/// `parse_scene` on `text`: base pose, obstacle coordinates and region
/// polygon vertices are finite; region box bounds are not NaN (they may be
/// infinite: a missing bound is unbounded).
pub fn scene_file(text: &str) {
    const R: &str = "scene_file";
    match crate::parse_scene(text, ORIGIN) {
        Ok(scene) => {
            check_finite(R, "base.x", scene.base.x);
            check_finite(R, "base.y", scene.base.y);
            check_finite(R, "base.phi", scene.base.phi);
            for (i, o) in scene.obstacles.iter().enumerate() {
                match o {
                    Obstacle::Segment { a, b } => {
                        check_point(R, &format!("obstacle[{i}].a"), *a);
                        check_point(R, &format!("obstacle[{i}].b"), *b);
                    }
                    Obstacle::Rectangle { min, max } => {
                        check_point(R, &format!("obstacle[{i}].min"), *min);
                        check_point(R, &format!("obstacle[{i}].max"), *max);
                    }
                    Obstacle::Polygon { vertices } => {
                        for (j, p) in vertices.iter().enumerate() {
                            check_point(R, &format!("obstacle[{i}].vertices[{j}]"), *p);
                        }
                    }
                }
            }
            match &scene.region {
                Region::All => {}
                Region::Box { x_min, x_max, y_min, y_max } => {
                    for (k, v) in [("x_min", x_min), ("x_max", x_max), ("y_min", y_min), ("y_max", y_max)] {
                        assert!(!v.is_nan(), "{R}: non-finite value: region.{k} = NaN was accepted");
                    }
                }
                Region::Polygon { vertices } => {
                    for (j, p) in vertices.iter().enumerate() {
                        check_point(R, &format!("region.vertices[{j}]"), *p);
                    }
                }
            }
        }
        Err(e) => check_error(R, &e),
    }
}

/// `parse_segments` on `text` (with `r` = [`SEGMENT_R`]): every length and
/// tendon displacement is finite.
pub fn segment_file(text: &str) {
    const R: &str = "segment_file";
    match crate::parse_segments(text, ORIGIN, SEGMENT_R) {
        Ok(segments) => {
            for (i, s) in segments.iter().enumerate() {
                check_finite(R, &format!("segment[{i}].length"), s.length);
                check_finite(R, &format!("segment[{i}].tendons.a"), s.tendons.a);
                check_finite(R, &format!("segment[{i}].tendons.b"), s.tendons.b);
            }
        }
        Err(e) => check_error(R, &e),
    }
}

/// `parse_quantity` on `text` without its first character, in the
/// dimension that character selects: `(byte - b'0') % 10` into
/// [`DIMENSIONS`], so `"016 mm"` is "16 mm" as a length and `"115 deg"` is
/// "15 deg" as an angle. Empty text checks "" as a length.
pub fn quantity(text: &str) {
    let Some(first) = text.chars().next() else {
        return quantity_in("", Dimension::Length);
    };
    let selector = text.as_bytes()[0].wrapping_sub(b'0') as usize % DIMENSIONS.len();
    quantity_in(&text[first.len_utf8()..], DIMENSIONS[selector]);
}

/// `parse_quantity(text, dim)`: an accepted value is finite.
pub fn quantity_in(text: &str, dim: Dimension) {
    match parse_quantity(text, dim) {
        Ok(v) => check_finite("quantity", &format!("{dim:?} value"), v),
        Err(e) => check_error("quantity", &e),
    }
}
