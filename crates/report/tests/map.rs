//! Writing a configuration map's outputs: all or nothing, never over other data.

use std::path::PathBuf;

use rauv_geometry::Robot;
use rauv_report::write_map;
use rauv_sim::config_map::{compute, ConfigMap, Grid, DEFAULT_REGION_FACTOR, MAX_GRID_POINTS};
use rauv_sim::OutputDir;

/// The one-point map of the jointless robot: quick to make.
fn jointless_map() -> ConfigMap {
    let path = format!(
        "{}/../../scenarios/robots/bluerov2-heavy.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let robot = Robot::from_file(path).expect("robot loads");
    let grid = Grid::new(&robot, 1.0, MAX_GRID_POINTS).expect("grid");
    compute(
        &robot,
        grid,
        DEFAULT_REGION_FACTOR,
        rauv_sim::config_map::ControlledDofs::ALL,
        1,
    )
    .expect("map")
}

/// A fresh directory under the system's temp dir, removed when dropped.
struct TempDir(PathBuf);

impl TempDir {
    fn new(name: &str) -> Self {
        let dir = std::env::temp_dir().join(format!("rauv-map-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("creates the temp dir");
        Self(dir)
    }

    fn names(&self, sub: &str) -> Vec<String> {
        let mut names: Vec<String> = std::fs::read_dir(self.0.join(sub))
            .expect("reads")
            .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        names
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

#[test]
fn writes_and_replaces_a_previous_map_whole() {
    let map = jointless_map();
    let tmp = TempDir::new("write");
    let out = tmp.0.join("map");
    write_map(
        OutputDir::claim(&out, rauv_sim::output::OutputKind::Map).expect("claims"),
        &map,
    )
    .expect("writes");
    assert_eq!(
        tmp.names("map"),
        [".rauv-output", "map.json"],
        "no joints: no figures"
    );
    std::fs::write(out.join("old.svg"), "<svg/>").expect("writes");
    write_map(
        OutputDir::claim(&out, rauv_sim::output::OutputKind::Map).expect("claims"),
        &map,
    )
    .expect("replaces a map");
    assert!(
        !out.join("old.svg").exists(),
        "the whole folder is replaced"
    );
    assert_eq!(
        tmp.names(""),
        [".map.lock", "map"],
        "no staging or old folder left"
    );
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("map.json")).unwrap()).unwrap();
    assert_eq!(json["robot"], "bluerov2-heavy");
    assert_eq!(json["points"].as_array().map(Vec::len), Some(1));
    assert_eq!(
        json["points"][0]["within_factor"].as_array().map(Vec::len),
        Some(3)
    );
}

#[test]
fn a_folder_of_other_data_is_refused_before_anything_is_written() {
    let tmp = TempDir::new("refuse");
    let out = tmp.0.join("mine");
    std::fs::create_dir(&out).expect("mkdir");
    std::fs::write(out.join("notes.txt"), "keep me").expect("writes");
    let e = OutputDir::claim(&out, rauv_sim::output::OutputKind::Map)
        .unwrap_err()
        .to_string();
    assert!(e.contains("not an output folder of rauv"), "{e}");
    assert_eq!(
        tmp.names("mine"),
        ["notes.txt"],
        "nothing written, nothing removed"
    );
}
