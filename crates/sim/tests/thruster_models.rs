//! Scenario files and the per-thruster parts of the robot and the allocator: thrust weights
//! by thruster name are read from `[allocator.thrust_weights_by_name]` and checked against
//! the robot at load, and a robot of limits only (no bench table) is refused with a clear
//! error, never a panic.

use std::path::{Path, PathBuf};

use rauv_sim::Scenario;

fn shipped(name: &str) -> (String, PathBuf) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../../scenarios/{name}.toml"));
    (std::fs::read_to_string(&path).expect("reads"), path)
}

/// `text` with `[allocator]` followed by `table`.
fn with_allocator(text: &str, table: &str) -> String {
    text.replacen("[allocator]\n", &format!("[allocator]\n{table}\n"), 1)
}

#[test]
fn thrust_weights_by_name_are_read_and_checked() {
    let (text, path) = shipped("pool");
    let weighted = with_allocator(&text, "thrust_weights_by_name = { \"3\" = 1.0 }");
    let scenario = Scenario::from_toml_str(&weighted, &path).expect("loads");
    assert_eq!(scenario.allocator.thrust_weights_by_name["3"], 1.0);
    let unknown = with_allocator(&text, "thrust_weights_by_name = { stern = 2.0 }");
    let e = Scenario::from_toml_str(&unknown, &path)
        .unwrap_err()
        .to_string();
    assert!(e.contains("thrust_weights_by_name.stern"), "{e}");
    let negative = with_allocator(&text, "thrust_weights_by_name = { \"3\" = -2.0 }");
    let e = Scenario::from_toml_str(&negative, &path)
        .unwrap_err()
        .to_string();
    assert!(e.contains("thrust_weights_by_name.3"), "{e}");
}

#[test]
fn a_robot_of_limits_only_is_refused_by_the_simulator() {
    let dir = std::env::temp_dir().join(format!("rauv-sim-limits-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (text, _) = shipped("station-keep");
    let robot = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/robots/karst.toml"),
    )
    .unwrap();
    let start = robot.find("[thruster_model]").unwrap();
    let end = start + robot[start..].find("[[joints]]").unwrap();
    let limits = format!(
        "{}[thruster_model]\nthrust_range_n = [-40.0, 40.0]\n\n{}",
        &robot[..start],
        &robot[end..]
    );
    std::fs::write(dir.join("limits.toml"), limits).unwrap();
    let scenario_path = dir.join("scenario.toml");
    let line = text.lines().find(|l| l.starts_with("robot = ")).unwrap();
    let edited = text.replacen(line, "robot = \"limits.toml\"", 1);
    let e = Scenario::from_toml_str(&edited, &scenario_path)
        .unwrap_err()
        .to_string();
    std::fs::remove_dir_all(&dir).unwrap();
    assert!(e.contains("`robot`") && e.contains("bench table"), "{e}");
    assert!(e.contains("thruster `"), "{e}");
}
