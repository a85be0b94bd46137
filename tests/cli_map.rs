//! End-to-end tests of `rauv map`: the files it writes and their shape, golden values at
//! the torpedo corner checked against the robot file, one-joint and jointless robots,
//! one-line errors for bad flags, and a closed stdout pipe. Coarse grids keep them quick.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use serde_json::Value;

mod common;
use common::{fails, json, rauv, TempDir};

fn root(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
}

fn read_json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).expect("reads")).expect("JSON")
}

/// The largest forward and reverse thrust of the robot file's table (kgf -> N).
fn karst_thrust_limits_n() -> (f64, f64) {
    let table = std::fs::read_to_string(root("scenarios/thrusters/t200-16v.csv")).unwrap();
    let mut lines = table.lines().filter(|l| !l.trim().is_empty());
    let header: Vec<&str> = lines.next().unwrap().split(',').map(str::trim).collect();
    let column = header.iter().position(|h| *h == "force_kgf").unwrap();
    let forces: Vec<f64> = lines
        .map(|l| l.split(',').nth(column).unwrap().trim().parse().unwrap())
        .collect();
    const KGF_N: f64 = 9.80665;
    (forces[0] * KGF_N, forces[forces.len() - 1] * KGF_N)
}

fn point<'a>(map: &'a Value, alpha_deg: &[f64]) -> &'a Value {
    map["points"]
        .as_array()
        .unwrap()
        .iter()
        .find(|p| common::numbers(&p["alpha_deg"]) == alpha_deg)
        .unwrap_or_else(|| panic!("a point at {alpha_deg:?}"))
}

#[test]
fn coarse_karst_map_files_and_golden_values() {
    let tmp = TempDir::new("map-karst");
    let out = tmp.path("map");
    let summary = json(&["map", "--step-deg", "15", "--out", &out, "--json"]);
    assert_eq!(summary["robot"], "karst");
    assert_eq!(summary["grid_points"], 16);
    assert_eq!(summary["out"], out.as_str());
    assert!(summary["elapsed_s"].as_f64().unwrap() >= 0.0);

    let dir = Path::new(&out);
    // The files a reader opens (not the hidden marker of a rauv output folder).
    let mut files: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|name| !name.starts_with('.'))
        .collect();
    files.sort();
    assert_eq!(
        files,
        [
            "effort-force.svg",
            "effort-torque.svg",
            "map.json",
            "max-force.svg",
            "max-torque.svg",
            "regions.svg"
        ]
    );
    for svg in files.iter().filter(|f| f.ends_with(".svg")) {
        let text = std::fs::read_to_string(dir.join(svg)).unwrap();
        assert!(
            text.starts_with("<svg") && text.trim_end().ends_with("</svg>"),
            "{svg}"
        );
        assert!(
            text.contains("alpha_F (deg)") && text.contains("alpha_B (deg)"),
            "{svg}"
        );
        assert_eq!(text.matches("<svg").count(), 1, "{svg}");
    }

    let map = read_json(&dir.join("map.json"));
    assert_eq!(
        common::numbers(&map["grid"][0]["values_deg"]),
        [45.0, 60.0, 75.0, 90.0]
    );
    assert_eq!(map["points"].as_array().unwrap().len(), 16);
    // The last joint varies fastest.
    assert_eq!(
        common::numbers(&map["points"][1]["alpha_deg"]),
        [45.0, 60.0]
    );

    // 45/45: every thruster along +x, so sway, heave and roll are outside the range of A.
    let torpedo = point(&map, &[45.0, 45.0]);
    for axis in ["+y", "-y", "+z", "-z"] {
        assert_eq!(torpedo["max_force_n"][axis], 0.0, "{axis}");
        assert!(torpedo["effort_unit_force_n2"][axis].is_null(), "{axis}");
    }
    for axis in ["+x", "-x"] {
        assert_eq!(torpedo["max_torque_n_m"][axis], 0.0);
        assert!(torpedo["effort_unit_torque_n2"][axis].is_null());
    }
    assert!(torpedo["class_score"]["sway_heave"].is_null());
    assert_eq!(torpedo["within_factor"], serde_json::json!(["surge"]));
    // Seven thrusters along +x could push 7 F_max, but not as pure surge (the forward
    // hinges' offsets leave a pitch and yaw torque): a bit less, and more than six.
    let (reverse, forward) = karst_thrust_limits_n();
    let surge = torpedo["max_force_n"]["+x"].as_f64().unwrap();
    assert!(surge < 7.0 * forward && surge > 6.0 * forward, "{surge}");
    let back = torpedo["max_force_n"]["-x"].as_f64().unwrap();
    assert!(back < 7.0 * -reverse && back > 6.0 * -reverse, "{back}");
    assert_eq!(
        common::numbers(&map["thrust_range_n"]),
        [reverse, forward],
        "the limits come from the robot's table"
    );
    // Surge is best in the torpedo pose; sway and heave with both branches open.
    let best = &summary["best"];
    assert_eq!(
        common::numbers(&best["max_force_n"]["+x"]["alpha_deg"]),
        [45.0, 45.0]
    );
    assert_eq!(best["max_force_n"]["+x"]["value"].as_f64(), Some(surge));
    assert_eq!(
        common::numbers(&best["effort_unit_force_n2"]["+y"]["alpha_deg"]),
        [90.0, 90.0]
    );
    assert_eq!(
        common::numbers(&summary["classes"]["surge"]["best_alpha_deg"]),
        [45.0, 45.0]
    );
    assert_eq!(summary["classes"]["surge"]["best_score"], 1.0);
    // Everything stays within the limits where attainable.
    for p in map["points"].as_array().unwrap() {
        for (key, values) in p["max_force_n"].as_object().unwrap() {
            let v = values.as_f64().unwrap();
            assert!((0.0..=7.0 * forward).contains(&v), "{key} {v}");
        }
    }
}

#[test]
fn the_table_names_the_best_points() {
    let tmp = TempDir::new("map-table");
    let output = rauv(&["map", "--step-deg", "45", "--out", &tmp.path("m")]);
    assert!(output.status.success());
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(stdout.starts_with("karst: 4 grid points"), "{stdout}");
    for needle in ["force +x", "torque -z", "sway_heave", "outputs in"] {
        assert!(stdout.contains(needle), "{needle}: {stdout}");
    }
}

#[test]
fn one_joint_and_jointless_robots() {
    let tmp = TempDir::new("map-joints");
    // karst with the backward branch fixed in its torpedo pose: one joint.
    let karst = std::fs::read_to_string(root("scenarios/robots/karst.toml")).unwrap();
    let table = root("scenarios/thrusters/t200-16v.csv");
    let start = karst.find("[[joints]]\nname = \"alpha_B\"").unwrap();
    let end = start + karst[start..].find("[[thrusters]]").unwrap();
    // The backward thrusters lose their joint and its hinge (a fixed thruster has none).
    let fixed_backward: Vec<String> = format!("{}{}", &karst[..start], &karst[end..])
        .split("[[thrusters]]")
        .map(|block| {
            if block.contains("joint = \"alpha_B\"") {
                block
                    .lines()
                    .filter(|l| !(l.starts_with("joint") || l.starts_with("hinge_")))
                    .map(|l| format!("{l}\n"))
                    .collect()
            } else {
                block.to_string()
            }
        })
        .collect();
    let one = fixed_backward.join("[[thrusters]]").replace(
        "\"../thrusters/t200-16v.csv\"",
        &format!("{:?}", table.to_str().unwrap()),
    );
    let robot = tmp.0.join("one.toml");
    std::fs::write(&robot, one).unwrap();
    let out = tmp.path("one");
    let summary = json(&[
        "map",
        "--robot",
        robot.to_str().unwrap(),
        "--step-deg",
        "15",
        "--out",
        &out,
        "--json",
    ]);
    assert_eq!(summary["grid_points"], 4);
    for file in ["map.json", "max-wrench.svg", "effort.svg", "regions.svg"] {
        assert!(Path::new(&out).join(file).is_file(), "{file}");
    }

    let out = tmp.path("none");
    let bluerov = root("scenarios/robots/bluerov2-heavy.toml");
    let summary = json(&[
        "map",
        "--robot",
        bluerov.to_str().unwrap(),
        "--out",
        &out,
        "--json",
    ]);
    assert_eq!(summary["grid_points"], 1);
    assert_eq!(summary["joints"], serde_json::json!([]));
    let files: Vec<_> = std::fs::read_dir(&out)
        .unwrap()
        .filter(|e| {
            !e.as_ref()
                .unwrap()
                .file_name()
                .to_string_lossy()
                .starts_with('.')
        })
        .collect();
    assert_eq!(files.len(), 1, "JSON only");
    let map = read_json(&Path::new(&out).join("map.json"));
    assert_eq!(map["points"][0]["alpha_deg"], serde_json::json!([]));
}

#[test]
fn bad_flags_are_one_line_errors() {
    let tmp = TempDir::new("map-errors");
    let out = tmp.path("m");
    let cases: [(&[&str], &[&str]); 9] = [
        (&["--step-deg", "0"], &["--step-deg", "0"]),
        (&["--step-deg", "-1"], &["--step-deg", "-1"]),
        (&["--step-deg", "NaN"], &["--step-deg", "NaN"]),
        (&["--step-deg", "inf"], &["--step-deg", "inf"]),
        (&["--step-deg", "abc"], &["--step-deg", "abc"]),
        (
            &["--step-deg", "0.001"],
            &["--step-deg", "2025090001", "100000"],
        ),
        (&["--step-deg", "1e-300"], &["--step-deg", "limit"]),
        (&["--region-factor", "0.5"], &["--region-factor", "0.5"]),
        (&["--region-factor", "NaN"], &["--region-factor", "NaN"]),
    ];
    for (flags, needles) in cases {
        let mut args = vec!["map", "--out", &out];
        args.extend_from_slice(flags);
        let e = fails(&args);
        for needle in needles {
            assert!(e.contains(needle), "{flags:?}: `{needle}` in {e}");
        }
    }
    assert!(!Path::new(&out).exists(), "a refused run writes nothing");
    // An --out that holds other data is refused before any work, and kept.
    std::fs::write(tmp.0.join("keep.txt"), "data").unwrap();
    let e = fails(&["map", "--step-deg", "45", "--out", tmp.0.to_str().unwrap()]);
    assert!(
        e.contains("--out") && e.contains("not an output folder of rauv"),
        "{e}"
    );
    assert!(tmp.0.join("keep.txt").is_file());
}

#[test]
fn a_closed_stdout_is_not_an_error() {
    let tmp = TempDir::new("map-pipe");
    for json_flag in [false, true] {
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_rauv"));
        cmd.args(["map", "--step-deg", "45", "--out", &tmp.path("m")])
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        if json_flag {
            cmd.arg("--json");
        }
        let mut child = cmd.spawn().expect("runs rauv");
        // `| head -c 0`: the reader is gone before the map is printed.
        drop(child.stdout.take());
        let mut stderr = String::new();
        child
            .stderr
            .take()
            .unwrap()
            .read_to_string(&mut stderr)
            .unwrap();
        let status = child.wait().unwrap();
        assert!(!stderr.contains("panicked"), "{stderr}");
        assert!(status.success(), "{stderr}");
    }
    // And through a real `head -c 10`.
    let exe = env!("CARGO_BIN_EXE_rauv");
    let script = format!(
        "{exe:?} map --step-deg 45 --out {:?} | head -c 10",
        tmp.path("h")
    );
    let output = Command::new("sh")
        .args(["-c", &script])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    assert_eq!(output.stdout, b"karst: 4 g");
    assert!(!String::from_utf8_lossy(&output.stderr).contains("panicked"));
}

/// `--controlled-dofs` on the supply vessel, whose thrusters below the origin make no pure
/// force in six degrees of freedom: in surge, sway and yaw, both azimuths forward push
/// twice the T200's largest thrust each way (a hand check), heave, roll and pitch read
/// unattainable, and the sway-heave class is scored on sway alone. Without the option the
/// same vessel has no pure surge at all.
#[test]
fn a_surface_vessel_is_mapped_in_its_own_degrees_of_freedom() {
    let tmp = TempDir::new("map-vessel");
    let vessel = root("scenarios/robots/supply-vessel.toml");
    let vessel = vessel.to_str().unwrap();
    let map_of = |extra: &[&str], out: &str| {
        let args = [
            &[
                "map",
                "--robot",
                vessel,
                "--step-deg",
                "30",
                "--out",
                out,
                "--json",
            ][..],
            extra,
        ];
        json(&args.concat());
        read_json(&Path::new(out).join("map.json"))
    };
    let out = tmp.path("three");
    let map = map_of(&["--controlled-dofs", "surge,sway,yaw"], &out);
    let summary = read_json(&Path::new(&out).join("map.json"));
    assert_eq!(
        summary["controlled_dofs"],
        serde_json::json!(["surge", "sway", "yaw"])
    );
    let (reverse, forward) = karst_thrust_limits_n();
    let forwards = point(&map, &[0.0, 0.0]);
    let max = &forwards["max_force_n"];
    assert!(
        (max["+x"].as_f64().unwrap() - 2.0 * forward).abs() < 1e-6,
        "{max}"
    );
    assert!(
        (max["-x"].as_f64().unwrap() + 2.0 * reverse).abs() < 1e-6,
        "{max}"
    );
    for axis in ["+z", "-z"] {
        assert!(forwards["effort_unit_force_n2"][axis].is_null(), "{axis}");
    }
    assert!(forwards["class_score"]["surge"].is_number());
    assert!(map["points"]
        .as_array()
        .unwrap()
        .iter()
        .any(|p| p["class_score"]["sway_heave"].is_number()));
    let six = map_of(&[], &tmp.path("six"));
    assert_eq!(point(&six, &[0.0, 0.0])["max_force_n"]["+x"], 0.0);
}
