//! The `plan_file` fuzz target's check (`vine_host::fuzzing::plan_file`)
//! over a corpus generated here, deterministically, so that `cargo test`
//! holds the plan reader to its contract without a fuzzer: real plans of
//! the planner (free space, one and two locks, the overhead scene), every
//! number in them replaced by extreme values, every string by control
//! characters and long text, every key removed, the text truncated at
//! every byte of a short plan, single bit flips, and random bytes. The seed
//! files under `fuzz/seeds/plan_file/` are written by the ignored
//! `write_seeds` test.

use std::panic::{self, AssertUnwindSafe};

use serde_json::Value;
use vine_host::fuzzing::plan_file;
use vine_model::{Pose, RobotParams, Scene};

fn plan(scene: &str, x: f64, y: f64, phi_deg: f64, locks: u32) -> String {
    let req = vine_plan::PlanRequest {
        target: Pose::new(x, y, phi_deg.to_radians()),
        tol_position: 0.002,
        tol_heading: 2f64.to_radians(),
        max_locks: locks,
    };
    let scene = Scene::built_in(scene).unwrap();
    let p = vine_plan::plan(&RobotParams::ucsb2021(), &scene, &req, &vine_plan::PlanOptions::default()).unwrap();
    assert!(p.reachable);
    serde_json::to_string(&p).unwrap()
}

fn plans() -> Vec<String> {
    vec![plan("free", 0.0, 0.3, 0.0, 0), plan("free", 0.1, 0.35, 60.0, 1), plan("overhead", 0.151, 0.272, 45.0, 1)]
}

/// Every path to a leaf of `v`.
fn leaves(v: &Value, at: &mut Vec<String>, out: &mut Vec<Vec<String>>) {
    match v {
        Value::Object(m) => {
            for (k, x) in m {
                at.push(k.clone());
                leaves(x, at, out);
                at.pop();
            }
        }
        Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                at.push(i.to_string());
                leaves(x, at, out);
                at.pop();
            }
        }
        _ => out.push(at.clone()),
    }
}

fn get_mut<'a>(v: &'a mut Value, path: &[String]) -> &'a mut Value {
    path.iter().fold(v, |v, k| match v {
        Value::Object(m) => m.get_mut(k).unwrap(),
        Value::Array(a) => &mut a[k.parse::<usize>().unwrap()],
        _ => unreachable!(),
    })
}

fn corpus() -> Vec<Vec<u8>> {
    let mut out: Vec<Vec<u8>> = Vec::new();
    let numbers: [Value; 8] = [
        (-1e308).into(),
        1e308.into(),
        (-0.0).into(),
        0.into(),
        (-10.0).into(),
        u64::MAX.into(),
        i64::MIN.into(),
        Value::Null,
    ];
    let strings: [Value; 5] =
        ["explode".into(), "".into(), "a\u{1b}[31m\u{7}\n".into(), "x".repeat(5000).into(), Value::Bool(true)];
    for text in plans() {
        let v: Value = serde_json::from_str(&text).unwrap();
        out.push(text.clone().into_bytes());
        let mut paths = Vec::new();
        leaves(&v, &mut Vec::new(), &mut paths);
        for path in &paths {
            let leaf = get_mut(&mut v.clone(), path).clone();
            let swaps: &[Value] = if leaf.is_number() { &numbers } else { &strings };
            for s in swaps {
                let mut w = v.clone();
                *get_mut(&mut w, path) = s.clone();
                out.push(w.to_string().into_bytes());
            }
        }
        // Every key removed, one at a time (top level and a step's).
        if let Value::Object(m) = &v {
            for k in m.keys() {
                let mut w = v.clone();
                w.as_object_mut().unwrap().remove(k);
                out.push(w.to_string().into_bytes());
            }
        }
        if let Some(step) = v["steps"][0].as_object() {
            for k in step.keys() {
                let mut w = v.clone();
                w["steps"][0].as_object_mut().unwrap().remove(k);
                out.push(w.to_string().into_bytes());
            }
        }
    }
    // Truncations and bit flips of the shortest plan.
    let short = plans().into_iter().min_by_key(|p| p.len()).unwrap().into_bytes();
    for n in 0..short.len() {
        out.push(short[..n].to_vec());
    }
    for i in (0..short.len()).step_by(7) {
        for bit in [0, 3, 7] {
            let mut b = short.clone();
            b[i] ^= 1 << bit;
            out.push(b);
        }
    }
    // Random bytes (xorshift, fixed seed).
    let mut s = 0x9e37_79b9_7f4a_7c15u64;
    for len in [0usize, 1, 2, 17, 300, 4096] {
        let bytes = (0..len)
            .map(|_| {
                s ^= s << 13;
                s ^= s >> 7;
                s ^= s << 17;
                s as u8
            })
            .collect();
        out.push(bytes);
    }
    out
}

#[test]
fn generated_corpus_holds_the_contract() {
    let corpus = corpus();
    assert!(corpus.len() > 2000, "{} inputs", corpus.len());
    let hook = panic::take_hook();
    panic::set_hook(Box::new(|_| {}));
    let mut failures = Vec::new();
    for input in &corpus {
        if let Err(e) = panic::catch_unwind(AssertUnwindSafe(|| plan_file(input))) {
            let msg = e.downcast_ref::<String>().cloned().or_else(|| e.downcast_ref::<&str>().map(|s| s.to_string()));
            failures
                .push((msg.unwrap_or_default(), String::from_utf8_lossy(input).chars().take(300).collect::<String>()));
        }
    }
    panic::set_hook(hook);
    assert!(
        failures.is_empty(),
        "{} of {} inputs broke the contract, first: {:?}",
        failures.len(),
        corpus.len(),
        failures[0]
    );
}

#[test]
#[ignore = "writes the seed files; run after a change of the plan document"]
fn write_seeds() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz/seeds/plan_file");
    std::fs::create_dir_all(&dir).unwrap();
    for (name, text) in ["free_no_lock", "free_one_lock", "overhead_one_lock"].iter().zip(plans()) {
        std::fs::write(dir.join(format!("{name}.json")), text).unwrap();
    }
}
