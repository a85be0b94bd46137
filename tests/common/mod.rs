//! Helpers shared by the end-to-end tests of the `rauv` binary.

#![allow(dead_code)] // each test file uses a different subset

use std::path::{Path, PathBuf};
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

/// Runs `rauv` with its stdout closed before anything is written (`| head -c 0`) and
/// returns whether it succeeded and its stderr.
pub fn with_closed_stdout(args: &[&str]) -> (bool, String) {
    use std::io::Read;
    use std::process::Stdio;
    let mut child = Command::new(env!("CARGO_BIN_EXE_rauv"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("runs rauv");
    drop(child.stdout.take());
    let mut stderr = String::new();
    child
        .stderr
        .take()
        .expect("stderr piped")
        .read_to_string(&mut stderr)
        .expect("reads stderr");
    let status = child.wait().expect("waits for rauv");
    (status.success(), stderr)
}

/// Runs `rauv` with its stdout on `/dev/full` (every write fails: a full disk) and returns
/// whether it succeeded and its stderr.
pub fn with_full_stdout(args: &[&str]) -> (bool, String) {
    let full = std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/full")
        .expect("opens /dev/full");
    let output = Command::new(env!("CARGO_BIN_EXE_rauv"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .stdout(full)
        .output()
        .expect("runs rauv");
    (
        output.status.success(),
        String::from_utf8_lossy(&output.stderr).into_owned(),
    )
}

/// A fresh directory under the target dir, removed when dropped.
pub struct TempDir(pub PathBuf);

impl TempDir {
    pub fn new(name: &str) -> Self {
        let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("creates the temp dir");
        Self(dir)
    }

    /// `name` inside the directory, as a string for a command line.
    pub fn path(&self, name: &str) -> String {
        self.0.join(name).to_string_lossy().into_owned()
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// The `summary.json` a run wrote into `dir`, parsed.
pub fn summary(dir: &Path) -> Value {
    let text = std::fs::read_to_string(dir.join("summary.json")).expect("reads summary.json");
    serde_json::from_str(&text).expect("summary.json is JSON")
}
