//! The measurement reader's and the fits' contract, as a check shared by
//! the fuzz target (`fuzz/fuzz_targets/measurement_file.rs`) and the
//! generated-corpus test (`tests/fuzz_corpus.rs`). Not part of the API.
//!
//! On any input: reading never panics; an error's `Display` is exactly one
//! non-empty line without control characters; an accepted file has finite
//! values only, each within what its column allows (gauge pressures,
//! tensions and slip forces of 0 or more, angles within a turn, frame
//! numbers whole and increasing), row lines increasing and within the
//! text's lines, and no more rows than [`crate::data::row_bound`] counted;
//! and a fit of an accepted file never panics, fails with a one-line error,
//! or gives finite estimates.

use crate::data::{Allowed, Kind, parse, row_bound};
use crate::{friction, growth, shape, wrinkle};

/// The origin the checker passes to the reader.
pub const ORIGIN: &str = "fuzz.csv";

fn one_line(what: &str, msg: &str) {
    assert!(!msg.is_empty(), "{what}: empty error");
    assert!(!msg.chars().any(|c| c.is_control()), "{what}: a control character in the error: {msg:?}");
}

fn finite(what: &str, v: f64) {
    assert!(v.is_finite(), "{what}: non-finite value {v}");
}

/// Read `text` as the kind `selector % 4` picks, then fit it.
pub fn measurement(selector: u8, text: &str) {
    let kind = Kind::ALL[selector as usize % Kind::ALL.len()];
    let table = match parse(text, ORIGIN, kind) {
        Ok(t) => t,
        Err(e) => return one_line("reader", &e.to_string()),
    };
    let lines = text.split(['\n', '\r']).count() as u64;
    assert!(table.rows.len() <= row_bound(text), "reader: more rows than row_bound counted");
    let mut previous: Option<&crate::data::Row> = None;
    for r in &table.rows {
        for (v, spec) in r.values.iter().zip(kind.columns()) {
            finite("reader", *v);
            let ok = match spec.allowed {
                Allowed::NonNegative => *v >= 0.0,
                Allowed::AtMost(max) => v.abs() <= max * (1.0 + 1e-12),
                Allowed::Frame => *v >= 0.0 && v.fract() == 0.0 && *v <= u32::MAX as f64,
                Allowed::Any => true,
            };
            assert!(ok, "reader: {} {v} accepted at line {}", spec.quantity, r.line);
        }
        assert!(r.line >= 1 && r.line <= lines, "reader: row line {} outside the text's {lines} lines", r.line);
        if let Some(p) = previous {
            assert!(r.line > p.line, "reader: row lines not increasing ({} after {})", r.line, p.line);
            if kind == Kind::Shape {
                assert!(r.values[0] >= p.values[0], "reader: frame {} after frame {}", r.values[0], p.values[0]);
            }
        }
        previous = Some(r);
    }
    // Fits are for small files here: a fuzzer's inputs are small, and the
    // corpus test keeps them so.
    match kind {
        Kind::Wrinkle => match wrinkle::fit(&wrinkle::points(&table), 0.016, selector & 4 != 0) {
            Ok(f) => {
                finite("wrinkle K", f.offset.value);
                finite("wrinkle K stderr", f.offset.stderr);
            }
            Err(e) => one_line("wrinkle fit", &e.to_string()),
        },
        Kind::Friction => match friction::fit(&friction::points(&table), 0.011) {
            Ok(f) => {
                finite("friction mu", f.mu.value);
                finite("friction C", f.c.value);
                for c in &f.curvature {
                    finite("friction beta", c.beta.value);
                }
            }
            Err(e) => one_line("friction fit", &e.to_string()),
        },
        Kind::Growth => match growth::fit(&growth::points(&table)) {
            Ok(f) => {
                finite("growth P_g", f.threshold.value);
                finite("growth G", f.gain.value);
            }
            Err(e) => one_line("growth fit", &e.to_string()),
        },
        Kind::Shape => {
            let markers: Vec<vine_model::Point2> =
                table.rows.iter().map(|r| vine_model::Point2 { x: r.values[1], y: r.values[2] }).collect();
            match shape::fit_shape(&markers, shape::Segments::Auto { max: 3 }) {
                Ok(f) => {
                    finite("shape rms", f.rms);
                    for a in &f.arcs {
                        finite("shape bend", a.bend);
                        finite("shape length", a.length);
                    }
                }
                Err(e) => one_line("shape fit", &e.to_string()),
            }
        }
    }
}
