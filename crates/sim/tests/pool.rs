//! The pool mission (section 5) end to end: the scheduled case flies the four legs at the
//! paper's angles.

use std::path::Path;
use std::sync::atomic::AtomicUsize;

use rauv_sim::{run_case, Mission, Scenario};

#[test]
fn scheduled_case_completes_the_four_legs_at_the_scheduled_angles() {
    let scenario =
        Scenario::load(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/pool.toml"))
            .expect("the shipped scenario loads");
    let Mission::Legs(legs) = &scenario.mission else {
        panic!("a legs mission");
    };
    let case = scenario
        .cases
        .iter()
        .find(|c| c.name == "scheduled")
        .expect("scheduled case");
    let r = run_case(&scenario, case, &AtomicUsize::new(0)).expect("runs");
    assert_eq!(r.summary.legs.map(|l| (l.completed, l.total)), Some((4, 4)));
    assert_eq!(legs.legs.len(), 4);
    // It ends at D.
    let last = r.trace.len() - 1;
    let end = legs.legs[3].to_ned_m;
    let reached = r.trace.samples()[last].position_ned_m;
    for (v, e) in reached.iter().zip(end) {
        assert!((v - e).abs() < legs.acceptance_m, "{reached} vs {end:?}");
    }
    // Each leg was flown at its configuration once the joints got there: on the leg's
    // samples after the joint travel time (40 deg at 30 deg/s < 2 s), the angles are the
    // scheduled ones.
    let leg = r.trace.series(|s| s.leg as f64);
    let t = r.trace.series(|s| s.t_s);
    let a1 = r.trace.alpha_deg(0);
    let a2 = r.trace.alpha_deg(1);
    let expected = [[45.0, 45.0], [85.0, 45.0], [85.0, 85.0], [85.0, 85.0]];
    for (index, want) in expected.iter().enumerate() {
        let start = t[leg
            .iter()
            .position(|&l| l == index as f64)
            .expect("leg flown")];
        for k in 0..r.trace.len() {
            if leg[k] == index as f64 && t[k] > start + 2.0 {
                assert!(
                    (a1[k] - want[0]).abs() < 1e-6 && (a2[k] - want[1]).abs() < 1e-6,
                    "leg {index} at {} s: {}/{}",
                    t[k],
                    a1[k],
                    a2[k]
                );
            }
        }
    }
}

/// A schedule by time: the joints start toward each target when its time comes and travel
/// at their rate limit (30 deg/s on the karst robot).
#[test]
fn a_time_schedule_moves_the_joints_at_their_rate_limit() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/station-keep.toml");
    let text = std::fs::read_to_string(&path).expect("reads");
    let start = text.find("[[cases]]").expect("cases");
    let text = format!(
        "{}{}",
        &text[..start],
        r#"[[cases]]
name = "timed"
mode = "scheduled"
alpha_deg = [45.0, 45.0]
schedule = [
    { from = { time_s = 1.0 }, alpha_deg = [90.0, 60.0] },
    { from = { time_s = 4.0 }, alpha_deg = [60.0, 90.0] },
]
"#
    );
    let mut scenario = Scenario::from_toml_str(&text, &path).expect("loads");
    scenario.set_duration_s(8.0).expect("duration");
    let r = run_case(&scenario, &scenario.cases[0], &AtomicUsize::new(0)).expect("runs");
    let t = r.trace.series(|s| s.t_s);
    let a1 = r.trace.alpha_deg(0);
    let a2 = r.trace.alpha_deg(1);
    let at = |time: f64| {
        t.iter()
            .position(|&x| (x - time).abs() < 1e-9)
            .expect("sample")
    };
    // The log holds the angles reached at the start of each sample.
    assert_eq!((a1[at(1.0)], a2[at(1.0)]), (45.0, 45.0));
    // 0.5 s after the first target: 15 deg travelled on both joints (15 deg left on B).
    assert!((a1[at(1.5)] - 60.0).abs() < 1e-6 && (a2[at(1.5)] - 60.0).abs() < 1e-6);
    assert!((a1[at(3.0)] - 90.0).abs() < 1e-6 && (a2[at(3.0)] - 60.0).abs() < 1e-6);
    // Then toward the second one: 1 s later, both have moved 30 deg.
    assert!((a1[at(5.0)] - 60.0).abs() < 1e-6 && (a2[at(5.0)] - 90.0).abs() < 1e-6);
}

/// The paper's Remark 4 at its root: at 45/45 heave is uncontrollable (rank A = 3), so a
/// robot held there cannot dive however much heave the controller asks for, while one held
/// at 85/85 dives.
#[test]
fn heave_is_uncontrollable_at_45_45() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/pool.toml");
    let text = std::fs::read_to_string(&path).expect("reads");
    let legs = text.find("[[mission.legs.legs]]").expect("legs");
    let control = text.find("[control]").expect("control");
    let cases = text.find("[[cases]]").expect("cases");
    let text = format!(
        "{}{}{}{}",
        &text[..legs],
        "[[mission.legs.legs]]\nname = \"dive\"\nto_ned_m = [0.0, 0.0, 2.5]\nyaw_deg = 0.0\n\n",
        &text[control..cases],
        "[[cases]]\nname = \"fixed-45\"\nmode = \"fixed\"\nalpha_deg = [45.0, 45.0]\n\n\
         [[cases]]\nname = \"fixed-85\"\nmode = \"fixed\"\nalpha_deg = [85.0, 85.0]\n",
    );
    let mut scenario = Scenario::from_toml_str(&text, &path).expect("loads");
    scenario.set_duration_s(30.0).expect("duration");
    let depth_at_end = |name: &str| {
        let case = scenario
            .cases
            .iter()
            .find(|c| c.name == name)
            .expect("case");
        let r = run_case(&scenario, case, &AtomicUsize::new(0)).expect("runs");
        let z = r.trace.series(|s| s.position_ned_m.z);
        let heave_residual = r.trace.series(|s| s.residual[2]);
        (z[z.len() - 1], heave_residual[10])
    };
    let (z45, residual45) = depth_at_end("fixed-45");
    assert!(
        (z45 - 0.5).abs() < 1e-3,
        "held at 45/45 the robot stays at 0.5 m: {z45}"
    );
    assert!(
        residual45 > 1.0,
        "the heave demand stays unallocated: {residual45} N"
    );
    let (z85, _) = depth_at_end("fixed-85");
    assert!(
        (z85 - 2.5).abs() < 0.1,
        "held at 85/85 it dives to 2.5 m: {z85}"
    );
}
