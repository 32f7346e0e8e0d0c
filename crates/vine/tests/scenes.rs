//! The reference scenes' counts, as a user gets them from `vine workspace`:
//! the wall_gap scene with its long wall (and self-collision on, the
//! default), and the counts from before both changes, reproduced exactly
//! by the short wall given as a scene file and `--self-collision off`.

use std::process::Command;

fn counts(args: &[&str]) -> [u64; 5] {
    let o =
        Command::new(env!("CARGO_BIN_EXE_vine")).args(["workspace", "--json"]).args(args).output().expect("vine runs");
    assert!(o.status.success(), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    ["samples", "kept", "cells", "pose_bins", "dexterous_cells"].map(|k| v[k].as_u64().unwrap())
}

const SHORT_WALL: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/wall_gap_short_wall.toml");

#[test]
fn short_wall_without_self_collision_reproduces_the_earlier_counts() {
    let off = ["--self-collision", "off", "--scene", SHORT_WALL];
    let nolock = counts(&[&off[..], &["--locks", "0", "--nl", "600", "--nc", "401"]].concat());
    assert_eq!(nolock, [240_600, 3345, 687, 798, 0]);
    let lock = counts(&[&off[..], &["--locks", "1", "--nl", "60", "--nc", "41"]].concat());
    assert_eq!(lock, [3_177_090, 49_152, 4888, 24_211, 52]);
}

#[test]
fn wall_gap_is_reached_through_the_opening() {
    let nolock = counts(&["--scene", "wall_gap", "--locks", "0", "--nl", "600", "--nc", "401"]);
    let lock = counts(&["--scene", "wall_gap", "--locks", "1", "--nl", "60", "--nc", "41"]);
    let short = counts(&["--scene", SHORT_WALL, "--locks", "1", "--nl", "60", "--nc", "41"]);
    // No-lock bodies never reach round the wall's ends: the same as before.
    assert_eq!(nolock, [240_600, 3345, 687, 798, 0]);
    assert_eq!(lock, [3_177_090, 45_531, 3609, 20_916, 52]);
    // The long wall only removes reach (the bodies that went around the
    // short wall's lower end), it never adds any.
    assert!(lock[2] < short[2] && lock[3] < short[3], "{lock:?} vs {short:?}");
}
