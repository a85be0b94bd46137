//! The paper's station-keeping mission (section 4.3) end to end: hold [0, 0, 1] m while
//! turning at [1, 1, 1] rad/s, with fixed 90/90 and dynamic angles from 45/45.

use std::path::Path;
use std::sync::atomic::AtomicUsize;

use rauv_sim::{run_cases, CaseResult, Scenario};

/// After this time (s) the dive and the spin-up are over (the states figure shows both
/// cases inside 0.05 m of the depth from ~20 s).
const SETTLED_S: f64 = 20.0;

fn results() -> (Scenario, Vec<CaseResult>) {
    let scenario =
        Scenario::load(Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/station-keep.toml"))
            .expect("the shipped scenario loads");
    let progress: Vec<AtomicUsize> = scenario.cases.iter().map(|_| AtomicUsize::new(0)).collect();
    let results = run_cases(&scenario, 2, &progress)
        .into_iter()
        .collect::<Result<_, _>>()
        .expect("every case runs");
    (scenario, results)
}

fn after<'a>(r: &'a CaseResult, column: &str) -> impl Iterator<Item = f64> + 'a {
    let t = r.log.column("t_s").expect("time");
    let v = r.log.column(column).expect("column");
    t.iter()
        .zip(v)
        .filter(|(t, _)| **t >= SETTLED_S)
        .map(|(_, v)| *v)
}

fn case<'a>(results: &'a [CaseResult], name: &str) -> &'a CaseResult {
    results.iter().find(|r| r.name == name).expect("case")
}

#[test]
fn depth_is_held_within_a_decimetre_and_rates_are_tracked() {
    let (scenario, results) = results();
    let rauv_sim::Mission::StationKeeping(sk) = &scenario.mission else {
        panic!("a station-keeping scenario");
    };
    for r in &results {
        let depth_error = after(r, "z_m")
            .map(|z| (z - sk.position_ned_m[2]).abs())
            .fold(0.0, f64::max);
        assert!(depth_error < 0.1, "{}: depth error {depth_error} m", r.name);
        for (k, axis) in ["p", "q", "r"].iter().enumerate() {
            let rate_error = after(r, &format!("{axis}_rad_s"))
                .map(|w| (w - sk.omega_body_rad_s[k]).abs())
                .fold(0.0, f64::max);
            assert!(
                rate_error < 0.05,
                "{}: {axis} error {rate_error} rad/s",
                r.name
            );
        }
    }
}

#[test]
fn dynamic_angles_go_from_45_to_near_90() {
    let (_, results) = results();
    let dynamic = case(&results, "dynamic");
    for j in 1..=2 {
        let alpha = dynamic
            .log
            .column(&format!("alpha_{j}_deg"))
            .expect("angle");
        assert!((alpha[0] - 45.0).abs() < 1e-9, "starts at 45 deg");
        let settled: Vec<f64> = after(dynamic, &format!("alpha_{j}_deg")).collect();
        let lowest = settled.iter().copied().fold(f64::INFINITY, f64::min);
        assert!(
            lowest > 88.0,
            "joint {j} settles near 90 deg, lowest {lowest}"
        );
    }
}

#[test]
fn fixed_90_is_no_worse_in_energy() {
    let (_, results) = results();
    let (fixed, dynamic) = (case(&results, "fixed-90"), case(&results, "dynamic"));
    assert!(
        fixed.summary.energy_criterion_n2_s <= dynamic.summary.energy_criterion_n2_s,
        "fixed-90 {} vs dynamic {}",
        fixed.summary.energy_criterion_n2_s,
        dynamic.summary.energy_criterion_n2_s
    );
}

/// The simulator is not tied to the karst robot: the same mission on a jointless
/// eight-thruster vectored ROV (scenarios/robots/bluerov2-heavy.toml) holds the depth too.
#[test]
fn a_jointless_robot_flies_the_same_mission() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/station-keep.toml");
    let text = std::fs::read_to_string(&path)
        .expect("reads")
        .replace("robots/karst.toml", "robots/bluerov2-heavy.toml");
    let start = text.find("[[cases]]").expect("cases");
    let text = format!(
        "{}[[cases]]\nname = \"fixed\"\nmode = \"fixed\"\nalpha_deg = []\n",
        &text[..start]
    );
    let scenario = Scenario::from_toml_str(&text, &path).expect("loads");
    let r = rauv_sim::run_case(&scenario, &scenario.cases[0], &AtomicUsize::new(0)).expect("runs");
    assert_eq!(r.summary.final_alpha_deg, Vec::<f64>::new());
    // Eight thrusters logged, by the robot file's names.
    let labels = rauv_sim::thruster_labels(&scenario.robot);
    assert_eq!(labels.len(), 8);
    for label in &labels {
        assert!(
            r.log.column(&format!("pwm_{label}_us")).is_some(),
            "{label}"
        );
    }
    assert!(r.log.column("pwm_front_starboard_us").is_some());
    let depth_error = after(&r, "z_m")
        .map(|z| (z - 1.0).abs())
        .fold(0.0, f64::max);
    assert!(depth_error < 0.1, "depth error {depth_error} m");
}
