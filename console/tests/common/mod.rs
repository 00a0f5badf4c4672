//! Helpers shared by the console's integration tests (each test file uses a subset).
#![allow(dead_code, clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use serde_json::Value;

/// The `tether` binary under test.
pub fn tether_cmd() -> Command {
    Command::new(env!("CARGO_BIN_EXE_tether"))
}

/// Runs `tether args…` to completion.
pub fn tether(args: &[&str]) -> Output {
    tether_cmd().args(args).output().unwrap()
}

/// The JSON on stdout of a successful run (the stderr in the failure message otherwise).
pub fn ok_json(out: &Output) -> Value {
    assert!(
        out.status.success(),
        "failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

/// A fresh folder in the temp dir, unique per test process and `tag`.
pub fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("tether-test-{}-{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// `tether review --json FILE`.
pub fn review(path: &Path) -> Value {
    ok_json(&tether(&["review", "--json", path.to_str().unwrap()]))
}

/// The events of a recording as (text, level, t_s).
pub fn review_events(path: &Path) -> Vec<(String, String, f64)> {
    review(path)["events"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| {
            (
                e["text"].as_str().unwrap().to_owned(),
                e["level"].as_str().unwrap().to_owned(),
                e["t_s"].as_f64().unwrap(),
            )
        })
        .collect()
}
