//! What every command does with its standard output when the reader goes away or the disk
//! is full, and the caps on the sizes a user can ask for.

mod common;
use common::{fails, with_closed_stdout, with_full_stdout};

/// One quick run of each command that prints (the simulator has its own tests).
const COMMANDS: [&[&str]; 4] = [
    &["matrix", "--alpha-deg", "60,80"],
    &["allocate", "--wrench", "10,0,0,0,0,0", "--steps", "3"],
    &["bench", "--cases", "1"],
    &["bench", "--cases", "1", "--json"],
];

/// Regression: `rauv matrix ... | head -c 10` panicked with "failed printing to stdout".
#[test]
fn a_closed_stdout_is_not_an_error() {
    for args in COMMANDS {
        let (ok, stderr) = with_closed_stdout(args);
        assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
        assert!(ok, "{args:?}: {stderr}");
    }
}

/// Regression: `> /dev/full` panicked; it is an error that says what failed.
#[test]
fn a_full_disk_is_a_clear_error() {
    for args in COMMANDS {
        let (ok, stderr) = with_full_stdout(args);
        assert!(!ok, "{args:?} succeeded on a full disk");
        assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
        assert!(
            stderr.contains("writing to standard output") && stderr.contains("No space"),
            "{args:?}: {stderr}"
        );
    }
}

/// Regression: `bench --cases 18446744073709551615` aborted with "capacity overflow" and
/// `allocate --steps` ran whatever it was given.
#[test]
fn sizes_beyond_the_caps_are_refused() {
    let err = fails(&["bench", "--cases", "18446744073709551615"]);
    assert!(err.contains("--cases") && err.contains("100000"), "{err}");
    let err = fails(&["bench", "--cases", "100001"]);
    assert!(err.contains("--cases"), "{err}");
    let err = fails(&["allocate", "--wrench", "1,0,0,0,0,0", "--steps", "1000001"]);
    assert!(err.contains("--steps") && err.contains("1000000"), "{err}");
}

/// Regression: `--robot /dev/urandom` read until memory ran out; input files are capped.
#[test]
fn an_endless_input_file_is_refused() {
    let err = fails(&["matrix", "--robot", "/dev/urandom", "--alpha-deg", "60,80"]);
    assert!(
        err.contains("/dev/urandom") && err.contains("larger than"),
        "{err}"
    );
}
