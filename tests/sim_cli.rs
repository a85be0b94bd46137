//! End-to-end tests of `rauv sim`: the files it writes, `summary.json`'s exact shape, and
//! clear errors (never a panic) for bad scenario files and options.

use std::path::{Path, PathBuf};
use std::process::Output;

use serde_json::Value;

mod common;
use common::{rauv, summary, TempDir};

fn stderr(output: &Output) -> String {
    String::from_utf8_lossy(&output.stderr).into_owned()
}

/// The shipped ellipse scenario with `edit` applied, written next to a copy of the robot
/// files so that relative paths still resolve.
fn edited_scenario(dir: &Path, edit: impl Fn(String) -> String) -> PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(root.join("scenarios/ellipse.toml")).expect("reads");
    let robot = root.join("scenarios/robots/karst.toml");
    let text = text.replace(
        "robot = \"robots/karst.toml\"",
        &format!("robot = {:?}", robot.display().to_string()),
    );
    let path = dir.join("edited.toml");
    std::fs::write(&path, edit(text)).expect("writes");
    path
}

/// `rauv sim pool` for `duration_s` into `out`, with more arguments after.
fn pool_into(duration_s: &str, out: &Path, extra: &[&str]) -> Output {
    let mut args = vec!["sim", "pool", "--duration-s", duration_s, "--out"];
    args.push(out.to_str().expect("utf-8"));
    args.extend_from_slice(extra);
    rauv(&args)
}

fn fails_clearly(output: &Output, needles: &[&str]) {
    let err = stderr(output);
    assert!(!output.status.success(), "must fail; stderr: {err}");
    assert!(!err.contains("panicked"), "no panic: {err}");
    for needle in needles {
        assert!(err.contains(needle), "stderr names `{needle}`: {err}");
    }
}

#[test]
fn writes_the_table_summary_csv_and_figures() {
    let dir = TempDir::new("sim-cli-outputs");
    let out = dir.0.to_string_lossy().into_owned();
    let output = rauv(&["sim", "ellipse", "--duration-s", "5", "--out", &out]);
    assert!(output.status.success(), "stderr: {}", stderr(&output));
    let stdout = String::from_utf8_lossy(&output.stdout);
    for case in ["fixed-70", "fixed-90", "dynamic"] {
        assert!(stdout.contains(case), "table lists {case}: {stdout}");
        let csv = std::fs::read_to_string(dir.0.join(format!("{case}.csv"))).expect("csv");
        let mut lines = csv.lines();
        let header: Vec<&str> = lines.next().expect("header").split(',').collect();
        for column in [
            "t_s",
            "x_m",
            "pwm_7_us",
            "alpha_2_deg",
            "power_w",
            "energy_criterion_n2_s",
        ] {
            assert!(header.contains(&column), "{column} in the CSV header");
        }
        // 5 s at 0.1 s: 50 samples, every row as wide as the header.
        let rows: Vec<&str> = lines.collect();
        assert_eq!(rows.len(), 50);
        assert!(rows.iter().all(|r| r.split(',').count() == header.len()));
    }
    for figure in [
        "trajectory-3d",
        "trajectory-top",
        "energy",
        "power",
        "angles",
        "pwm-dynamic",
        "thrust-dynamic",
        "wrench-dynamic",
    ] {
        let svg = std::fs::read_to_string(dir.0.join(format!("{figure}.svg"))).expect("svg");
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
        // Every title carries the scenario's description.
        assert!(svg.contains("Path following on the ellipse"), "{figure}");
    }
    let thrust = std::fs::read_to_string(dir.0.join("thrust-dynamic.svg")).expect("svg");
    assert!(thrust.contains("thruster 7") && thrust.contains("thrust (N)"));
    let wrench = std::fs::read_to_string(dir.0.join("wrench-dynamic.svg")).expect("svg");
    assert!(wrench.contains(">desired<") && wrench.contains(">achieved<"));
    let summary: Value = summary(&dir.0);
    let top: Vec<&String> = summary.as_object().expect("object").keys().collect();
    assert_eq!(top, ["cases", "failed", "run", "scenario"]);
    let mut run: Vec<&String> = summary["run"].as_object().expect("run").keys().collect();
    run.sort();
    assert_eq!(
        run,
        [
            "allocator",
            "created_utc",
            "dt_s",
            "duration_s",
            "overrides",
            "rauv_version",
            "robot",
            "robot_file",
            "scenario_file",
            "scenario_sha256"
        ]
    );
    assert_eq!(summary["run"]["duration_s"], 5.0);
    assert_eq!(summary["failed"], serde_json::json!([]));
    assert_eq!(summary["scenario"], "ellipse");
    let cases = summary["cases"].as_array().expect("cases");
    assert_eq!(cases.len(), 8);
    let mut keys: Vec<&String> = cases[0].as_object().expect("case").keys().collect();
    keys.sort();
    assert_eq!(
        keys,
        [
            "electrical_energy_wh",
            "energy_criterion_n2_s",
            "error_max_m",
            "error_rms_m",
            "final_alpha_deg",
            "joint_travel_deg",
            "name",
            "residual_force_rms_n",
            "residual_torque_rms_n_m",
            "saturated_fraction",
            "steps"
        ]
    );
    assert_eq!(cases[0]["name"], "fixed-70");
    assert_eq!(cases[0]["steps"], 50);
    // 5 s end before the scenario's 30 s settling time: no tracking error is scored.
    assert!(cases[0]["error_rms_m"].is_null(), "{}", cases[0]);
    assert_eq!(
        cases[0]["final_alpha_deg"].as_array().map(Vec::len),
        Some(2)
    );
}

/// Regression: a re-run into the same folder kept the old run's CSV and SVG files.
#[test]
fn a_rerun_replaces_the_folder_whole() {
    let dir = TempDir::new("sim-cli-rerun");
    let out = dir.0.join("run").to_string_lossy().into_owned();
    let full = rauv(&["sim", "pool", "--duration-s", "1", "--out", &out]);
    assert!(full.status.success(), "stderr: {}", stderr(&full));
    assert!(dir.0.join("run/scheduled.csv").exists());
    let one = rauv(&[
        "sim",
        "pool",
        "--case",
        "dynamic",
        "--duration-s",
        "1",
        "--out",
        &out,
    ]);
    assert!(one.status.success(), "stderr: {}", stderr(&one));
    let mut files: Vec<String> = std::fs::read_dir(dir.0.join("run"))
        .expect("lists")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".csv") || n.starts_with("pwm-"))
        .collect();
    files.sort();
    assert_eq!(files, ["dynamic.csv", "pwm-dynamic.svg"]);
}

/// Regression: two runs into one folder at once interleaved their files, both exiting 0.
#[test]
fn a_folder_in_use_by_another_run_is_refused() {
    let dir = TempDir::new("sim-cli-in-use");
    let target = dir.0.join("run");
    let held =
        rauv_sim::OutputDir::claim(&target, rauv_sim::output::OutputKind::Sim).expect("claims");
    fails_clearly(
        &pool_into("1", &target, &[]),
        &["another rauv run is writing to this folder"],
    );
    drop(held);
}

/// A folder rauv did not write is never replaced, and a place that cannot hold a folder is
/// found before anything is simulated.
#[test]
fn an_output_folder_that_is_not_ours_or_not_writable_is_refused() {
    let dir = TempDir::new("sim-cli-not-ours");
    let mine = dir.0.join("thesis");
    std::fs::create_dir(&mine).expect("mkdir");
    std::fs::write(mine.join("chapter1.tex"), "mine").expect("writes");
    fails_clearly(
        &pool_into("1", &mine, &[]),
        &["thesis", "not an output folder of rauv"],
    );
    assert!(mine.join("chapter1.tex").exists());
    let file = dir.0.join("plain-file");
    std::fs::write(&file, "x").expect("writes");
    let below_a_file = file.join("out");
    // A million samples per case: only a check made before simulating returns at once.
    fails_clearly(
        &pool_into("100000", &below_a_file, &[]),
        &["plain-file", "a file, not a folder"],
    );
}

#[test]
fn one_case_by_name_and_an_unknown_case_is_an_error() {
    let dir = TempDir::new("sim-cli-case");
    let out = dir.0.to_string_lossy().into_owned();
    let ok = rauv(&[
        "sim",
        "pool",
        "--case",
        "scheduled",
        "--duration-s",
        "2",
        "--out",
        &out,
    ]);
    assert!(ok.status.success(), "stderr: {}", stderr(&ok));
    assert!(dir.0.join("scheduled.csv").exists() && !dir.0.join("dynamic.csv").exists());
    let bad = rauv(&["sim", "pool", "--case", "nope", "--out", &out]);
    fails_clearly(&bad, &["nope", "scheduled", "dynamic"]);
}

#[test]
fn unknown_key_names_the_file_and_the_key() {
    let dir = TempDir::new("sim-cli-unknown-key");
    let path = edited_scenario(&dir.0, |t| {
        t.replace("plant_substeps = 10", "plant_substep = 10")
    });
    let output = rauv(&["sim", path.to_str().expect("utf-8"), "--out", "unused"]);
    fails_clearly(&output, &["edited.toml", "plant_substep"]);
}

#[test]
fn unknown_key_in_a_nested_table_names_it() {
    let dir = TempDir::new("sim-cli-nested-key");
    let path = edited_scenario(&dir.0, |t| {
        t.replace("lookahead_m = 5.0", "look_ahead_m = 5.0")
    });
    let output = rauv(&["sim", path.to_str().expect("utf-8")]);
    fails_clearly(&output, &["edited.toml", "look_ahead_m"]);
}

#[test]
fn bad_values_name_the_key() {
    let dir = TempDir::new("sim-cli-bad-values");
    let cases: [(&str, &str, &str); 13] = [
        // Regression: a gain block the mission does not use was silently accepted.
        (
            "damping_feedforward_n_s2_m2 = [1.0, 1.0, 1.0]",
            "damping_feedforward_n_s2_m2 = [1.0, 1.0, 1.0]\nposition = [\
             { kp = 1.0, ki = 0.0, kd = 0.0, output_limit = 1.0 },\
             { kp = 1.0, ki = 0.0, kd = 0.0, output_limit = 1.0 },\
             { kp = 1.0, ki = 0.0, kd = 0.0, output_limit = 1.0 }]",
            "control.position`: this mission does not use these gains",
        ),
        // More samples than a run may hold in memory.
        ("duration_s = 210.0", "duration_s = 1e12", "duration_s"),
        ("dt_s = 0.1", "dt_s = -0.1", "dt_s"),
        // serde alone would read the first three masses and drop the fourth.
        (
            "mass_kg = [15.0, 15.0, 15.0]",
            "mass_kg = [15.0, 15.0, 15.0, 1.0]",
            "plant.mass_kg`: 4 values where 3",
        ),
        (
            "alpha_deg = [70.0, 70.0]",
            "alpha_deg = [30.0, 70.0]",
            "cases[0].alpha_deg",
        ),
        ("mode = \"fixed\"", "mode = \"fastest\"", "fastest"),
        (
            "objective = \"electrical\"",
            "objective = \"watts\"",
            "watts",
        ),
        (
            "[allocator]",
            "[allocator]\ndead_zone_max_nodes = 0",
            "dead_zone_max_nodes",
        ),
        (
            "speed_m_s = 2.0",
            "speed_m_s = nan",
            "mission.path_following.los",
        ),
        (
            "[allocator]",
            "[allocator]\nmode = \"pinv\"",
            "unknown field `mode`",
        ),
        (
            "[control.attitude]",
            "[control.attitude]\nquaternion = { kp_n_m = [8.0, 8.0, 8.0], kd_n_m_s = [4.0, 4.0, 4.0] }",
            "keep exactly one",
        ),
        // A supervisor setting in the allocator's table is pointed to its own.
        (
            "[allocator]",
            "[allocator]\nhorizon_s = 3.0",
            "`horizon_s` is a setting of the supervisor: `allocator.supervisor.horizon_s`",
        ),
        // Refused at load, not when the case starts: pinv has no corrector to honour it.
        (
            "name = \"fixed-70-electrical\"\nmode = \"fixed\"",
            "name = \"fixed-70-electrical\"\nmode = \"pinv\"",
            "`cases[6].objective`: case `fixed-70-electrical`: setting `objective` = \"electrical\" has no effect in mode `pinv`",
        ),
    ];
    for (from, to, key) in cases {
        let path = edited_scenario(&dir.0, |t| t.replacen(from, to, 1));
        let output = rauv(&["sim", path.to_str().expect("utf-8")]);
        fails_clearly(&output, &["edited.toml", key]);
    }
}

/// A case that fails while it runs (the plant diverges from an absurd initial speed) is
/// reported with its time and reason, the summary records it, and when no case finished
/// the message does not speak of other cases' outputs.
#[test]
fn a_case_failing_at_run_time_is_reported_and_recorded() {
    let dir = TempDir::new("sim-cli-run-failure");
    let out = dir.0.join("out");
    let output = rauv(&[
        "sim",
        "ellipse",
        "--case",
        "dynamic",
        "--duration-s",
        "1",
        "--set",
        "initial.velocity_body_m_s=[1e300,0,0]",
        "--out",
        out.to_str().expect("utf-8"),
    ]);
    fails_clearly(
        &output,
        &[
            "1 of 1 cases failed (no case finished; summary.json records the failures)",
            "case `dynamic` at t = 0.00 s",
            "not finite",
        ],
    );
    let summary = summary(&out);
    assert_eq!(summary["cases"], serde_json::json!([]));
    assert_eq!(summary["failed"].as_array().map(Vec::len), Some(1));
    assert!(!out.join("dynamic.csv").exists());
}

/// A pinv case refused for a search it inherits from `[allocator]` is sent to that key.
#[test]
fn an_inherited_setting_pinv_cannot_honour_names_the_allocators_key() {
    let dir = TempDir::new("sim-cli-pinv-inherited");
    let path = edited_scenario(&dir.0, |t| {
        t.replacen(
            "[allocator]",
            "[allocator]\ndead_zone_search = \"exact\"",
            1,
        )
        .replacen(
            "name = \"fixed-70\"\nmode = \"fixed\"",
            "name = \"fixed-70\"\nmode = \"pinv\"",
            1,
        )
    });
    let output = rauv(&["sim", path.to_str().expect("utf-8")]);
    fails_clearly(
        &output,
        &[
            "edited.toml",
            "`allocator.dead_zone_search`: case `fixed-70`: setting `dead_zone_search`",
        ],
    );
}

#[test]
fn missing_robot_file_names_both_files_and_the_key() {
    let dir = TempDir::new("sim-cli-missing-robot");
    let path = edited_scenario(&dir.0, |t| {
        let start = t.find("robot = ").expect("robot key");
        let end = start + t[start..].find('\n').expect("line end");
        format!("{}robot = \"no-such-robot.toml\"{}", &t[..start], &t[end..])
    });
    let output = rauv(&["sim", path.to_str().expect("utf-8")]);
    fails_clearly(&output, &["edited.toml", "robot", "no-such-robot.toml"]);
}

#[test]
fn unknown_scenario_name_lists_the_shipped_ones() {
    let output = rauv(&["sim", "no-such-scenario"]);
    fails_clearly(
        &output,
        &["no-such-scenario", "ellipse", "pool", "station-keep"],
    );
}

#[test]
fn missing_scenario_file_is_an_error() {
    let output = rauv(&["sim", "no-such-scenario.toml"]);
    fails_clearly(&output, &["no-such-scenario.toml", "No such file"]);
}

/// Regression: the SVG tick labeller panicked ("Formatting argument out of range") on a
/// pool run started at 1e15 m.
#[test]
fn huge_coordinates_plot_without_a_panic() {
    let dir = TempDir::new("sim-cli-huge");
    let out = dir.0.join("run");
    for x in ["1e15", "1e308"] {
        let set = format!("initial.position_ned_m=[{x}, 0.0, 0.5]");
        let output = pool_into("1", &out, &["--set", &set]);
        assert!(output.status.success(), "{x}: {}", stderr(&output));
        let svg = std::fs::read_to_string(out.join("trajectory-top.svg")).expect("svg");
        assert!(svg.trim_end().ends_with("</svg>"));
    }
}

/// An installed binary has no source tree: run from an empty folder, `rauv sim pool` uses
/// the embedded scenario, written into the cache folder.
#[test]
fn shipped_scenarios_run_without_the_source_tree() {
    let dir = TempDir::new("sim-cli-installed");
    let (cwd, cache) = (dir.0.join("cwd"), dir.0.join("cache"));
    std::fs::create_dir_all(&cwd).expect("mkdir");
    let run = |args: &[&str]| {
        std::process::Command::new(env!("CARGO_BIN_EXE_rauv"))
            .args(args)
            .current_dir(&cwd)
            .env("XDG_CACHE_HOME", &cache)
            .env_remove("RAUV_SCENARIOS")
            .output()
            .expect("runs rauv")
    };
    let output = run(&["sim", "pool", "--duration-s", "1"]);
    assert!(output.status.success(), "{}", stderr(&output));
    // The folder is named as the README shows it, relative to where rauv ran.
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(stdout.ends_with("outputs in out/pool\n"), "{stdout}");
    let summary: Value = summary(&cwd.join("out/pool"));
    let file = summary["run"]["scenario_file"].as_str().expect("path");
    assert!(file.starts_with(cache.to_str().unwrap()), "{file}");
    let matrix = run(&["matrix", "--alpha-deg", "60,80"]);
    assert!(matrix.status.success(), "{}", stderr(&matrix));
}

/// Regression: a legs mission that never finished a leg exited 0 and said nothing about
/// legs; the table and summary.json now say how many of how many each case completed.
#[test]
fn unfinished_legs_are_reported() {
    let dir = TempDir::new("sim-cli-legs");
    let out = dir.0.join("run");
    let output = pool_into("1", &out, &["--case", "dynamic"]);
    assert!(output.status.success(), "{}", stderr(&output));
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(
        stdout.contains("legs completed: dynamic 0/4 (unfinished)"),
        "{stdout}"
    );
    let summary: Value = summary(&out);
    assert_eq!(
        summary["cases"][0]["legs"],
        serde_json::json!({"completed": 0, "total": 4})
    );
}
