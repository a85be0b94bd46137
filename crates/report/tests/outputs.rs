//! A run's outputs: a case that fails does not take the others' results with it.

use std::sync::atomic::AtomicUsize;

use rauv_geometry::{Mount, Robot};
use rauv_report::write_outputs;
use rauv_sim::{run_cases, split_failures, OutputDir, Scenario, Summary};

fn shipped(name: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenarios")
        .join(name)
}

/// Regression: one case that failed threw away every other case's results.
#[test]
fn finished_cases_are_written_beside_the_failed_one() {
    let mut scenario = Scenario::load(shipped("ellipse.toml")).expect("loads");
    scenario.set_duration_s(1.0).expect("duration");
    // An angle outside the joint box, which the allocator refuses at the case's start.
    scenario.cases[1].alpha_rad = vec![f64::NAN; 2];
    let progress: Vec<AtomicUsize> = scenario.cases.iter().map(|_| AtomicUsize::new(0)).collect();
    let (finished, failed) = split_failures(&scenario, run_cases(&scenario, 2, &progress));
    assert_eq!(finished.len(), scenario.cases.len() - 1);
    assert_eq!(failed.len(), 1);
    assert_eq!(failed[0].name, scenario.cases[1].name);
    assert!(failed[0].error.contains(&scenario.cases[1].name));

    let root = std::env::temp_dir().join(format!("rauv-sim-outputs-{}", std::process::id()));
    let claim =
        OutputDir::claim(&root.join("run"), rauv_sim::output::OutputKind::Sim).expect("claims");
    write_outputs(claim.staging(), &scenario, &finished, &failed).expect("writes");
    let dir = claim.commit().expect("commits");
    let summary: Summary =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).expect("reads"))
            .expect("summary.json parses back");
    assert_eq!(summary.failed, failed);
    let names: Vec<&str> = summary.cases.iter().map(|c| c.name.as_str()).collect();
    let expected: Vec<&str> = finished.iter().map(|r| r.name.as_str()).collect();
    assert_eq!(names, expected);
    for case in &scenario.cases {
        let csv = dir.join(format!("{}.csv", case.name));
        assert_eq!(
            csv.exists(),
            case.name != failed[0].name,
            "{}",
            csv.display()
        );
    }
    std::fs::remove_dir_all(&root).expect("cleans up");
}

/// The figures mark what a reader needs to read them: the pool's leg starts by name, and
/// columns and titles use the robot's thruster names.
#[test]
fn figures_mark_legs_and_name_thrusters() {
    let mut scenario = Scenario::load(shipped("pool.toml")).expect("loads");
    scenario.set_duration_s(60.0).expect("duration");
    scenario.select_case("dynamic").expect("case");
    let robot = &scenario.robot;
    let mut mounts = robot.mounts().to_vec();
    let (stern, hinge) = (&mounts[6], mounts[6].hinge().expect("on a joint"));
    let (point, axis) = (hinge.point_m(), hinge.axis().into_inner());
    let direction = stern.direction().into_inner();
    mounts[6] = Mount::on_joint(
        "stern port",
        hinge.joint(),
        point,
        axis,
        stern.position_m(),
        direction,
    )
    .expect("a renamed thruster");
    let (joints, models) = (robot.joints().to_vec(), robot.thruster_models().to_vec());
    scenario.robot = Robot::new(robot.name(), joints, mounts, models).expect("robot");
    let progress = [AtomicUsize::new(0)];
    let (finished, failed) = split_failures(&scenario, run_cases(&scenario, 1, &progress));
    assert!(failed.is_empty(), "{failed:?}");
    let names = finished[0].trace.column_names();
    assert!(
        names.contains(&"thrust_stern_port_n".to_string()),
        "{names:?}"
    );
    assert!(names.contains(&"pwm_stern_port_us".to_string()));
    let figures = rauv_report::figures::figures(&scenario, &finished);
    let svg = |name: &str| {
        &figures
            .iter()
            .find(|f| f.file_name == name)
            .unwrap_or_else(|| panic!("{name}"))
            .svg
    };
    assert!(svg("thrust-dynamic.svg").contains("thruster stern port"));
    // The legs after the first start within 60 s (at 37.5, 49.7, 54.9 s).
    let states = svg("states.svg");
    for leg in ["B-C", "C-D"] {
        assert!(states.contains(&format!(">{leg}<")), "leg {leg} marked");
    }
}
