//! The WebSocket message reader's fuzz contract (`protocol::fuzz_check`)
//! over a generated corpus, so CI checks it without a fuzzer: every message
//! of the API, each cut at every byte and with bytes flipped, swapped
//! fields, extreme numbers, and client text (control characters, quotes,
//! backticks, length) where errors quote it.

use vine_terminal::protocol::fuzz_check;

const SEEDS: &[&str] = &[
    r#"{"type":"heartbeat","t":1234.5}"#,
    r#"{"type":"take_control","id":1}"#,
    r#"{"type":"answer_request","allow":true}"#,
    r#"{"type":"jog","what":"grow","id":7}"#,
    r#"{"type":"set_pressure","which":"locking","kpa":20}"#,
    r#"{"type":"plan","x_mm":151,"y_mm":272,"phi_deg":45,"max_locks":1}"#,
    r#"{"type":"execute"}"#,
    r#"{"type":"reset_sim"}"#,
    r#"{"type":"home","reel":"main","at_zero":true,"id":9}"#,
];

#[test]
fn the_message_reader_never_panics_and_answers_in_one_line() {
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut next = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state
    };
    let mut n = 0;
    for seed in SEEDS {
        for cut in 0..=seed.len() {
            if let Some(s) = seed.get(..cut) {
                fuzz_check(s);
                n += 1;
            }
        }
        for _ in 0..300 {
            let mut b = seed.as_bytes().to_vec();
            for _ in 0..1 + next() % 3 {
                let i = (next() as usize) % b.len();
                b[i] = (next() % 128) as u8;
            }
            if let Ok(s) = String::from_utf8(b) {
                fuzz_check(&s);
                n += 1;
            }
        }
    }
    for extreme in ["1e308", "-1e308", "1e999", "-0", "NaN", "\"7\"", "null", "[1]", "{}", "18446744073709551616"] {
        for t in [
            format!(r#"{{"type":"set_pressure","which":"main","kpa":{extreme}}}"#),
            format!(r#"{{"type":"plan","x_mm":{extreme},"y_mm":0,"phi_deg":0}}"#),
            format!(r#"{{"type":"plan","x_mm":0,"y_mm":0,"phi_deg":0,"max_locks":{extreme}}}"#),
            format!(r#"{{"type":"heartbeat","t":{extreme}}}"#),
            format!(r#"{{"type":"jog","what":"grow","id":{extreme}}}"#),
            format!(r#"{{"type":"home","reel":"main","at_zero":{extreme}}}"#),
        ] {
            fuzz_check(&t);
            n += 1;
        }
    }
    // Client text that errors quote: control characters, quotes, backticks
    // and length, as a type, a variant, a field name and a string value.
    let long = "y".repeat(5000);
    for text in ["a\\nb", "\\u001b[31m\\u0007", "`", "\\\"`\\\"", "\\\\", long.as_str(), &"`\\n".repeat(3000)] {
        for t in [
            format!(r#"{{"type":"{text}"}}"#),
            format!(r#"{{"type":"jog","what":"{text}"}}"#),
            format!(r#"{{"type":"jog","what":"grow","{text}":1}}"#),
            format!(r#"{{"type":"heartbeat","t":"{text}"}}"#),
            format!(r#"{{"type":"set_pressure","which":"main","kpa":"{text}"}}"#),
            format!(r#"{{"type":"home","reel":"{text}","at_zero":true}}"#),
        ] {
            fuzz_check(&t);
            n += 1;
        }
    }
    fuzz_check(&"[".repeat(20_000));
    fuzz_check(&format!("{}{}", "{\"a\":".repeat(5000), "}".repeat(5000)));
    assert!(n > 2000, "{n} inputs");
}
