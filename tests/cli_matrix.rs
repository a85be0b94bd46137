//! End-to-end tests of `rauv matrix`: JSON shape and golden values, a jointless robot, and
//! one-line errors (never a panic) for bad files and bad angles.

use std::path::{Path, PathBuf};

use serde_json::Value;

mod common;
use common::{fails, json};

fn root(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
}

/// Rows of numbers of a JSON array of arrays.
fn matrix(v: &Value) -> Vec<Vec<f64>> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|row| {
            row.as_array()
                .expect("array row")
                .iter()
                .map(|x| x.as_f64().expect("number"))
                .collect()
        })
        .collect()
}

#[test]
fn karst_at_60_80_golden_values() {
    let v = json(&["matrix", "--alpha-deg", "60,80"]);
    let keys: Vec<&str> = v.as_object().unwrap().keys().map(String::as_str).collect();
    assert_eq!(keys.len(), 6, "{keys:?}");
    assert_eq!(
        v["rows"],
        serde_json::json!(["fx_n", "fy_n", "fz_n", "tx_n_m", "ty_n_m", "tz_n_m"])
    );
    assert_eq!(
        v["thrusters"],
        serde_json::json!(["1", "2", "3", "4", "5", "6", "7"])
    );
    assert_eq!(
        matrix(&Value::Array(vec![v["alpha_deg"].clone()])),
        [vec![60.0, 80.0]]
    );
    let a = matrix(&v["a"]);
    assert_eq!(a.len(), 6);
    assert!(a.iter().all(|row| row.len() == 7));
    let positions = matrix(&v["positions_m"]);
    let directions = matrix(&v["directions"]);
    assert_eq!(positions.len(), 7);
    assert_eq!(directions.len(), 7);
    assert!(positions.iter().chain(&directions).all(|p| p.len() == 3));
    // A few entries of robot-geometry.md's golden A(60, 80) and r(60, 80).
    let golden = [
        (0, 0, 0.9659258263),
        (1, 0, 0.2241438680),
        (2, 1, -0.2588190451),
        (3, 3, 0.0286788218),
        (4, 1, 0.2578899265),
        (4, 4, -0.0306515747),
        (5, 0, 0.2474873734),
        (5, 6, 0.0409576022),
    ];
    for (row, col, g) in golden {
        assert!(
            (a[row][col] - g).abs() < 1e-9,
            "A[{row}][{col}] = {}",
            a[row][col]
        );
    }
    assert!((positions[3][0] + 0.3347296355).abs() < 1e-9);
    assert!((positions[6][2] + 0.1969615506).abs() < 1e-9);
    // The first three rows of A are the directions.
    for (i, d) in directions.iter().enumerate() {
        for k in 0..3 {
            assert_eq!(a[k][i], d[k]);
        }
    }
}

#[test]
fn jointless_robot_with_or_without_empty_angles() {
    let robot = root("scenarios/robots/bluerov2-heavy.toml");
    let robot = robot.to_str().unwrap();
    for args in [
        vec!["matrix", "--robot", robot, "--alpha-deg", ""],
        vec!["matrix", "--robot", robot],
    ] {
        let v = json(&args);
        assert_eq!(v["alpha_deg"], Value::Array(vec![]));
        let a = matrix(&v["a"]);
        assert_eq!(a.len(), 6);
        assert!(a.iter().all(|row| row.len() == 8));
        // Vertical thruster at (0.120, 0.218, 0) pushing along -z: roll -y, pitch x.
        let c = std::f64::consts::FRAC_1_SQRT_2;
        assert!((a[0][0] - c).abs() < 1e-12 && (a[1][0] + c).abs() < 1e-12);
        assert!((a[2][4] + 1.0).abs() < 1e-12);
        assert!((a[3][4] + 0.218).abs() < 1e-12 && (a[4][4] - 0.120).abs() < 1e-12);
    }
    let e = fails(&["matrix", "--robot", robot, "--alpha-deg", "60"]);
    assert!(e.contains("expected 0"), "{e}");
}

#[test]
fn missing_angles_for_a_jointed_robot() {
    let e = fails(&["matrix"]);
    assert!(
        e.contains("--alpha-deg is required") && e.contains("alpha_F"),
        "{e}"
    );
}

fn temp_file(name: &str, text: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("rauv-cli-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn bad_robot_files() {
    let missing = std::env::temp_dir().join("rauv-cli-test-no-such-robot.toml");
    let e = fails(&[
        "matrix",
        "--robot",
        missing.to_str().unwrap(),
        "--alpha-deg",
        "60,80",
    ]);
    assert!(e.contains("no-such-robot.toml"), "{e}");

    let malformed = temp_file("malformed.toml", "name = \"x\nthrusters = [");
    let e = fails(&[
        "matrix",
        "--robot",
        malformed.to_str().unwrap(),
        "--alpha-deg",
        "60,80",
    ]);
    assert!(e.contains("malformed.toml") && e.contains("line 1"), "{e}");

    let karst = std::fs::read_to_string(root("scenarios/robots/karst.toml")).unwrap();
    // Keep the table path valid from the temp dir.
    let table = root("scenarios/thrusters/t200-16v.csv");
    let karst = karst.replace(
        "\"../thrusters/t200-16v.csv\"",
        &format!("{:?}", table.to_str().unwrap()),
    );
    let unknown = temp_file(
        "unknown-key.toml",
        &karst.replacen("name = \"karst\"", "name = \"karst\"\ncolour = \"red\"", 1),
    );
    let e = fails(&[
        "matrix",
        "--robot",
        unknown.to_str().unwrap(),
        "--alpha-deg",
        "60,80",
    ]);
    assert!(
        e.contains("unknown-key.toml") && e.contains("colour"),
        "{e}"
    );
    // The same file without the unknown key works, so the error above is the key's.
    let good = temp_file("good.toml", &karst);
    json(&[
        "matrix",
        "--robot",
        good.to_str().unwrap(),
        "--alpha-deg",
        "60,80",
    ]);
    std::fs::remove_dir_all(good.parent().unwrap()).unwrap();
}

#[test]
fn bad_angles() {
    let cases = [
        ("30,80", "alpha_F"),
        ("60,91", "alpha_B"),
        ("NaN,80", "NaN"),
        ("60,inf", "inf"),
        ("60", "expected 2"),
        ("60,70,80", "expected 2"),
        ("60,abc", "abc"),
        ("", "expected 2"),
        ("-60,80", "alpha_F"),
    ];
    for (alpha, word) in cases {
        let e = fails(&["matrix", "--alpha-deg", alpha]);
        assert!(
            e.contains("--alpha-deg") && e.contains(word),
            "{alpha}: {e}"
        );
    }
}
