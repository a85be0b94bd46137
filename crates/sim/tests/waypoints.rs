//! LOS path following along straight legs (a `waypoints` path) end to end: the robot joins
//! the first leg, turns the corners and ends near the last point.

use std::path::Path;
use std::sync::atomic::AtomicUsize;

use rauv_sim::{run_case, Scenario};

#[test]
fn los_follows_straight_legs_and_reaches_the_last_point() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/ellipse.toml");
    let text = std::fs::read_to_string(&path).expect("reads");
    // A 40 m x 20 m box at 3 m depth, flown at 1 m/s from a start 5 m off the first leg.
    let mission = r#"[mission.path_following]
path = { waypoints = { points_ned_m = [[0.0, 0.0, 3.0], [40.0, 0.0, 3.0], [40.0, 20.0, 3.0], [0.0, 20.0, 3.0]] } }

"#;
    // The quaternion PD attitude controller: the ellipse's integral action on the Euler
    // errors would wind up at the 90 deg corners (it is there for the ellipse's steady turn).
    let euler = text
        .find("[control.attitude]\neuler_pid = [")
        .expect("euler gains");
    let euler_end = euler + text[euler..].find("]\n\n").expect("end") + 3;
    let text = format!(
        "{}[control.attitude.quaternion]\nkp_n_m = [8.0, 8.0, 8.0]\nkd_n_m_s = [4.0, 4.0, 4.0]\n\n{}",
        &text[..euler],
        &text[euler_end..]
    );
    let start = text.find("[mission.path_following]").expect("mission");
    let end = text.find("[mission.path_following.los]").expect("los");
    let text = format!("{}{}{}", &text[..start], mission, &text[end..])
        .replace("speed_m_s = 2.0", "speed_m_s = 1.0")
        .replace(
            "position_ned_m = [64.0, 3.0, 0.0]",
            "position_ned_m = [0.0, -5.0, 3.0]",
        )
        .replace(
            "euler_deg = [0.0, 0.0, 135.0]",
            "euler_deg = [0.0, 0.0, 0.0]",
        )
        .replace(
            "velocity_body_m_s = [1.5, 0.0, 0.0]",
            "velocity_body_m_s = [1.0, 0.0, 0.0]",
        )
        .replace("duration_s = 210.0", "duration_s = 110.0");
    let scenario = Scenario::from_toml_str(&text, &path).expect("loads");
    let case = scenario
        .cases
        .iter()
        .find(|c| c.name == "fixed-90")
        .expect("case");
    let r = run_case(&scenario, case, &AtomicUsize::new(0)).expect("runs");
    let t = r.trace.series(|s| s.t_s);
    let err = r.trace.series(|s| s.error_m);
    // Away from the corners the error stays small once joined. LOS cuts a corner and
    // rejoins the next leg with an overshoot that decays over a few lookahead distances
    // (5 m), so 10 m around each corner are left out.
    let (x, y) = (
        r.trace.series(|s| s.position_ned_m.x),
        r.trace.series(|s| s.position_ned_m.y),
    );
    let corners = [(40.0, 0.0), (40.0, 20.0)];
    for k in 0..r.trace.len() {
        let near_corner = corners
            .iter()
            .any(|(cx, cy)| (x[k] - cx).abs() < 10.0 && (y[k] - cy).abs() < 10.0);
        if t[k] > 20.0 && !near_corner {
            assert!(err[k] < 0.3, "t = {} s: error {} m", t[k], err[k]);
        }
    }
    let last = r.trace.len() - 1;
    assert!(
        x[last] < 10.0 && (y[last] - 20.0).abs() < 1.0,
        "ends on the last leg"
    );
}
