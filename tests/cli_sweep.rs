//! `rauv sim --set` and `rauv sweep`: overrides take effect, are recorded and are checked
//! like the keys they replace.

mod common;
use common::{fails, rauv, summary, TempDir};

#[test]
fn overrides_take_effect_and_are_recorded() {
    let dir = TempDir::new("cli-set");
    let out = dir.0.join("run");
    let output = rauv(&[
        "sim",
        "pool",
        "--case",
        "dynamic",
        "--out",
        out.to_str().unwrap(),
        "--set",
        "duration_s=1.5",
        "--set",
        "allocator.wrench_weights=[1000,1000,1000,1000,1000,1000]",
    ]);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let s = summary(&out);
    assert_eq!(s["cases"][0]["steps"], 15);
    assert_eq!(s["run"]["duration_s"], 1.5);
    assert_eq!(
        s["run"]["allocator"]["wrench_weights"],
        serde_json::json!([1000.0, 1000.0, 1000.0, 1000.0, 1000.0, 1000.0])
    );
    assert_eq!(
        s["run"]["overrides"],
        serde_json::json!([
            "duration_s=1.5",
            "allocator.wrench_weights=[1000,1000,1000,1000,1000,1000]"
        ])
    );
}

#[test]
fn bad_overrides_name_the_key() {
    for (set, needle) in [
        ("cases[9].name=x", "cases[9].name"),
        ("allocator.wrench_weight=[1,1,1,1,1,1]", "wrench_weight"),
        ("duration_s=-1", "duration_s"),
        ("allocator.wrench_weights=[1,1]", "allocator.wrench_weights"),
    ] {
        let err = fails(&["sim", "pool", "--set", set]);
        assert!(err.contains(needle), "{set}: {err}");
    }
    // Caught by the option parser, whose usage hint takes a second line.
    let output = rauv(&["sim", "pool", "--set", "noequals"]);
    let err = String::from_utf8_lossy(&output.stderr);
    assert!(
        !output.status.success() && err.contains("expected KEY=VALUE"),
        "{err}"
    );
}

#[test]
fn a_sweep_runs_the_product_and_writes_one_csv() {
    let dir = TempDir::new("cli-sweep");
    let out = dir.0.join("sweep");
    let output = rauv(&[
        "sweep",
        "pool",
        "--duration-s",
        "1",
        "--case",
        "dynamic",
        "--out",
        out.to_str().unwrap(),
        "--set",
        "allocator.wrench_weights=[100,100,100,100,100,100],[1e5,1e5,1e5,1e5,1e5,1e5]",
        "--set",
        "cases[1].alpha_deg=[45,45],[70,70],[90,90]",
    ]);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let csv = std::fs::read_to_string(out.join("sweep.csv")).expect("sweep.csv");
    let lines: Vec<&str> = csv.lines().collect();
    assert!(lines[0].starts_with("allocator.wrench_weights,cases[1].alpha_deg,case,"));
    assert_eq!(lines.len(), 1 + 2 * 3, "{csv}");
    assert!(lines[1].starts_with("\"[100,100,100,100,100,100]\",\"[45,45]\",dynamic,"));
    assert!(lines[6].starts_with("\"[1e5,1e5,1e5,1e5,1e5,1e5]\",\"[90,90]\",dynamic,"));
    let energy = |line: &str| -> f64 {
        // The energy is the first field after the case, past the two quoted point values.
        line.split("dynamic,")
            .nth(1)
            .unwrap()
            .split(',')
            .next()
            .unwrap()
            .parse()
            .unwrap()
    };
    // The start angles differ point by point: so do the results.
    assert_ne!(energy(lines[1]), energy(lines[3]));
}

#[test]
fn a_bad_sweep_point_is_found_before_anything_runs() {
    let err = fails(&["sweep", "pool", "--set", "duration_s=1,-1"]);
    assert!(
        err.contains("duration_s=-1") && err.contains("duration_s"),
        "{err}"
    );
}

#[test]
fn one_at_a_time_varies_each_key_alone_on_top_of_the_base() {
    let dir = TempDir::new("cli-sweep-oat");
    let out = dir.0.join("sweep");
    let output = rauv(&[
        "sweep",
        "pool",
        "--case",
        "dynamic",
        "--one-at-a-time",
        "--base",
        "duration_s=0.5",
        "--set",
        "allocator.supervisor.hysteresis=0,0.05",
        "--set",
        "cases[1].alpha_deg=[70,70]",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(stdout.starts_with("setting "), "{stdout}");
    let csv = std::fs::read_to_string(out.join("sweep.csv")).expect("sweep.csv");
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines.len(), 1 + 4, "{csv}");
    assert!(lines[1].starts_with("default,default,dynamic,"), "{csv}");
    assert!(lines[3].starts_with("0.05,default,dynamic,"), "{csv}");
    assert!(
        lines[4].starts_with("default,\"[70,70]\",dynamic,"),
        "{csv}"
    );
    // The base override holds at every point: 0.5 s at 0.1 s is 5 samples.
    assert!(lines[1..].iter().all(|l| l.ends_with(",5,")), "{csv}");
}

/// Regression: a key swept twice ran every point at the later values but labelled the rows
/// with the earlier ones.
#[test]
fn a_key_swept_twice_is_refused() {
    let err = fails(&[
        "sweep",
        "pool",
        "--set",
        "dt_s=0.1,0.3",
        "--set",
        "dt_s=0.2",
    ]);
    assert!(err.contains("`dt_s` is swept twice"), "{err}");
}
