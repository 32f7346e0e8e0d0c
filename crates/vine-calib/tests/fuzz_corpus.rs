//! The fuzz target's check (`vine_calib::fuzzing::measurement`) over a
//! bounded corpus generated here, deterministically, so that `cargo test`
//! holds the measurement reader and the fits to their contract without a
//! fuzzer: no panic; an error's `Display` is one non-empty line; accepted
//! values and fitted estimates are finite.
//!
//! The corpus: the seed files under `fuzz/seeds/measurement_file/` (first
//! byte: the kind selector), each truncated at every line and at random
//! characters, each line deleted or duplicated, random byte flips and
//! insertions, odd values spliced into every cell, and hand-written odd
//! files. A fixed-seed xorshift drives the random parts.

use std::panic::{self, AssertUnwindSafe};
use std::path::PathBuf;

use vine_calib::fuzzing::measurement;

fn seeds() -> Vec<(u8, String)> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../fuzz/seeds/measurement_file");
    let mut out = Vec::new();
    let mut paths: Vec<PathBuf> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().path()).collect();
    paths.sort();
    for p in paths {
        let bytes = std::fs::read(&p).unwrap();
        let (sel, rest) = bytes.split_first().unwrap();
        out.push((*sel, String::from_utf8(rest.to_vec()).unwrap()));
    }
    assert!(out.len() >= 4, "seed files missing in {}", dir.display());
    out
}

const ODD: &[&str] = &[
    "",
    "NaN",
    "inf",
    "-inf",
    "1e308",
    "-1e308",
    "1e-320",
    "0",
    "-0",
    "x",
    "1,2",
    "\"3\"",
    " ",
    "1e400",
    "9999999999",
    "-14",
    "-0.0",
    "#N/A",
    "nan",
    "N/A",
    "1e999",
    "4294967296",
    "7e-320",
    "\u{feff}1",
    "\"1\n2\"",
];

#[test]
fn the_reader_and_fits_keep_their_contract_on_a_generated_corpus() {
    let mut rng = vine_model::math::xorshift_unit(0x5eed_cafe);
    let mut corpus: Vec<(u8, String)> = Vec::new();
    for (sel, text) in seeds() {
        let lines: Vec<&str> = text.lines().collect();
        // A few lines of data are enough to exercise the fits; keep the
        // corpus small.
        let short: String = lines.iter().take(12).map(|l| format!("{l}\n")).collect();
        corpus.push((sel, text.clone()));
        corpus.push((sel ^ 4, short.clone()));
        for cut in 0..short.len() {
            if short.is_char_boundary(cut) && (cut % 3 == 0 || short.as_bytes()[cut] == b'\n') {
                corpus.push((sel, short[..cut].to_string()));
            }
        }
        let sl: Vec<&str> = short.lines().collect();
        for i in 0..sl.len() {
            let mut del = sl.clone();
            del.remove(i);
            corpus.push((sel, del.join("\n")));
            let mut dup = sl.clone();
            dup.insert(i, sl[i]);
            corpus.push((sel, dup.join("\n")));
        }
        // Odd values in every cell of the data lines.
        let header_at = sl.iter().position(|l| !l.starts_with('#')).unwrap_or(0);
        for i in header_at + 1..sl.len() {
            let cells: Vec<&str> = sl[i].split(',').collect();
            for c in 0..cells.len() {
                for odd in ODD {
                    let mut row = cells.clone();
                    row[c] = odd;
                    let mut l = sl.clone();
                    let joined = row.join(",");
                    l[i] = &joined;
                    corpus.push((sel, l.join("\n")));
                }
            }
        }
        // Random byte edits.
        for _ in 0..150 {
            let mut b = short.clone().into_bytes();
            for _ in 0..1 + (rng() * 4.0) as usize {
                let at = (rng() * b.len().max(1) as f64) as usize;
                let byte = b",.-e0123456789\n#\"x _"[(rng() * 20.0) as usize];
                if rng() < 0.5 && at < b.len() {
                    b[at] = byte;
                } else {
                    b.insert(at.min(b.len()), byte);
                }
            }
            if let Ok(t) = String::from_utf8(b) {
                corpus.push((sel, t));
            }
        }
    }
    for (sel, text) in [
        (0u8, "pressure_kPa,angle_deg,tension_N\n28,1,1\n28,1,1\n28,1,1\n"),
        (4, "pressure_kPa,angle_deg,tension_N\n28,1,1\n28,2,1\n28,3,1\n"),
        (1, "pressure_kPa,curvature_per_m,force_per_length_N_per_cm\n0,0,0\n0,0,0\n10,0,0\n10,5,0\n"),
        (1, "pressure_kPa,curvature_per_m,force_per_length_N_per_cm\n0,0,1\n10,0,2\n20,0,3\n0,1e6,1\n10,1e6,2\n"),
        (2, "pressure_kPa,rate_mm_per_s\n1,0\n2,0\n3,0\n"),
        (2, "pressure_kPa,rate_mm_per_s\n1,-5\n2,-6\n3,-7\n4,-8\n"),
        (2, "pressure_kPa,rate_mm_per_s\n1,1e12\n2,0\n3,-1e12\n"),
        (3, "frame,x_mm,y_mm\n0,0,0\n0,0,0\n0,0,0\n"),
        (3, "x_mm,y_mm\n0,10\n0,20\n0,30\n0,40\n"),
        (3, "x_mm,y_mm\n1e6,1e6\n-1e6,1e6\n1e6,-1e6\n0,0\n5,5\n"),
        // A byte order mark before a comment, CRLF and lone CR line ends,
        // blank lines of spaces, a quoted cell over two lines.
        (2, "\u{feff}# synthetic\r\npressure_kPa,rate_mm_per_s\r\n20,0\r\n40,10\r\r50,30\r\n60,50\n"),
        (0, "\u{feff}pressure_kPa,angle_deg,tension_N\n  \n14,\"5\n\",3\n28,10,8\n41,15,13\n"),
        (0, "\u{feff}\u{feff}pressure_kPa,angle_deg,tension_N\n14,5,3\n"),
        // Values on each column's edges and past them.
        (0, "pressure_kPa,angle_deg,tension_N\n-0,360,0\n14,-360,0\n28,360.0000001,1\n"),
        (4, "pressure_kPa,angle_rad,tension_N\n14,6.283185307179586,1\n28,-6.3,2\n41,0,3\n"),
        (1, "pressure_kPa,curvature_per_m,force_per_length_N_per_cm\n0,0,1\n10,0,2\n20,-5,1\n30,-1e6,0\n"),
        (1, "pressure_kPa,curvature_per_m,force_per_length_N_per_cm\n0,0,1\n10,0,-2\n"),
        (2, "pressure_kPa,rate_mm_per_s\n20,-9999\n30,-1\n40,10\n50,30\n60,50\n"),
        (2, "pressure_kPa,rate_mm_per_s\n-1,0\n20,1\n"),
        // Frames: whole, increasing, a frame's markers together.
        (3, "frame,x_mm,y_mm\n1,0,10\n1,0,20\n2,0,10\n1,0,30\n"),
        (3, "frame,x_mm,y_mm\n4294967295,0,10\n4294967295,1,20\n4294967295,0,30\n"),
        (3, "frame,x_mm,y_mm\n0,0,10\n0,1,20\n0,0,30\n1e3,0,10\n1000,1,20\n1000.0,0,30\n"),
        // A lost marker as a spreadsheet writes it, and as NaN-like text.
        (3, "x_mm,y_mm\n0,10\n#N/A,#N/A\n0,30\n"),
        (3, "x_mm,y_mm\n0,10\n# a real comment, after the header\n0,20\n1,30\n"),
        (3, "frame,x_mm,y_mm\n0,0,10\n0,nan,20\n"),
        (3, "frame,x_mm,y_mm\n0,0,10\n0,-inf,20\n"),
        // Markers a loop would fit better than the body: dense and noisy.
        (3, "x_mm,y_mm\n0.9,1\n-0.8,1.1\n1,1.2\n-1,1.3\n0.7,1.4\n-0.9,1.5\n0.8,1.6\n-0.7,1.7\n"),
        // Only comments and blank lines; a header of every column twice.
        (2, "# a\n\n# b\n   \n"),
        (2, "pressure_kPa,rate_mm_per_s,pressure_psi\n1,2,3\n"),
    ] {
        corpus.push((sel, text.to_string()));
    }

    let hook = panic::take_hook();
    panic::set_hook(Box::new(|_| {}));
    let mut failures: Vec<(String, u8, String)> = Vec::new();
    for (sel, text) in &corpus {
        if let Err(e) = panic::catch_unwind(AssertUnwindSafe(|| measurement(*sel, text))) {
            let msg = e.downcast_ref::<String>().cloned().or_else(|| e.downcast_ref::<&str>().map(|s| s.to_string()));
            failures.push((msg.unwrap_or_default(), *sel, text.clone()));
        }
    }
    panic::set_hook(hook);
    failures.sort_by_key(|f| f.2.len());
    assert!(
        failures.is_empty(),
        "{} of {} inputs broke the contract; the shortest:\n{}",
        failures.len(),
        corpus.len(),
        failures.iter().take(5).map(|(m, s, t)| format!("  [{m}] selector {s}: {t:?}\n")).collect::<String>()
    );
}
