//! Helpers shared by the end-to-end tests of the `rauv` binary.

#![allow(dead_code)] // each test file uses a different subset

use std::process::{Command, Output};

use serde_json::Value;

/// Runs the built `rauv` binary from the workspace root.
pub fn rauv(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rauv"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("runs rauv")
}

/// Runs `rauv` and parses its stdout as JSON, failing the test if the command failed.
pub fn json(args: &[&str]) -> Value {
    let output = rauv(args);
    assert!(
        output.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    serde_json::from_slice(&output.stdout).expect("stdout is JSON")
}

/// Runs a command that must fail the way a user should see it: a non-zero exit, nothing on
/// stdout, one line on stderr and no panic. Returns that line.
pub fn fails(args: &[&str]) -> String {
    let output = rauv(args);
    let stderr = String::from_utf8_lossy(&output.stderr).into_owned();
    assert!(!output.status.success(), "{args:?} succeeded");
    assert!(!stderr.contains("panicked"), "{args:?} panicked: {stderr}");
    assert!(output.stdout.is_empty(), "{args:?} printed to stdout");
    assert_eq!(stderr.trim_end().lines().count(), 1, "{args:?}: {stderr}");
    stderr
}

/// The numbers of a JSON array.
pub fn numbers(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}
