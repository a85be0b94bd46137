//! `scenarios/faults.toml` end to end: thruster 2 fails at 60 s and alpha_B sticks at
//! 80 s on the ellipse; every case runs to the end with no thrust on the failed thruster
//! and the stuck joint still, and the summary reports each fault's window. Bad `[[faults]]`
//! entries are errors naming the key.

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicUsize;

use rauv_sim::{run_case, Scenario, SimError};

fn path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/faults.toml")
}

#[test]
fn every_case_survives_the_faults() {
    let scenario = Scenario::load(path()).expect("the shipped scenario loads");
    let failed = scenario.robot.thruster_index("2").unwrap();
    let stuck = scenario.robot.joint_index("alpha_B").unwrap();
    assert_eq!(scenario.faults.len(), 2);
    assert!(scenario.cases.iter().any(|c| c.name == "dynamic"));
    for case in &scenario.cases {
        let r = run_case(&scenario, case, &AtomicUsize::new(0)).expect("runs to the end");
        assert_eq!(r.trace.len(), scenario.steps(), "{}", case.name);
        let (mut after_failure, mut after_sticking) = (0, 0);
        let stuck_at = r
            .trace
            .samples()
            .iter()
            .position(|s| s.t_s >= 80.0)
            .map(|k| r.trace.alpha_rad(k)[stuck])
            .unwrap();
        for (k, s) in r.trace.samples().iter().enumerate() {
            if s.t_s >= 60.0 {
                assert_eq!(
                    r.trace.thrust_n(k)[failed],
                    0.0,
                    "{} at {} s",
                    case.name,
                    s.t_s
                );
                after_failure += 1;
            }
            if s.t_s >= 80.0 {
                assert_eq!(r.trace.alpha_rad(k)[stuck], stuck_at);
                assert_eq!(r.trace.alpha_cmd_rad(k)[stuck], stuck_at);
                after_sticking += 1;
            }
        }
        assert_eq!(after_failure, scenario.steps() - 600);
        assert_eq!(after_sticking, scenario.steps() - 800);
        let windows = &r.summary.faults;
        let labels: Vec<&str> = windows.iter().map(|w| w.fault.as_str()).collect();
        assert_eq!(labels, ["thruster 2 failed", "joint alpha_B stuck"]);
        assert_eq!(
            windows
                .iter()
                .map(|w| (w.time_s, w.until_s))
                .collect::<Vec<_>>(),
            [(60.0, 80.0), (80.0, 209.9)]
        );
        // The windows' energies add up to the run's after 60 s (cumulative in the trace).
        let samples = r.trace.samples();
        let at_60 = samples[599].energy_criterion_n2_s;
        let spent: f64 = windows.iter().map(|w| w.energy_criterion_n2_s).sum();
        let total = r.summary.energy_criterion_n2_s;
        assert!(
            (spent - (total - at_60)).abs() <= 1e-9 * total,
            "{spent} vs {total} - {at_60}"
        );
        for w in windows {
            assert!(w.error_rms_m.is_finite() && w.error_max_m >= w.error_rms_m);
            assert!(w.unmet_force_max_n >= w.unmet_force_rms_n);
        }
        // The faults are flown through: the tracking error stays small.
        assert!(
            windows.iter().all(|w| w.error_max_m < 0.5),
            "{}: {windows:?}",
            case.name
        );
    }
}

/// The shipped scenario with its faults replaced by one `[[faults]]` entry, parsed.
fn with_fault(entry: &str) -> Result<Scenario, SimError> {
    let text = std::fs::read_to_string(path()).unwrap();
    let (start, end) = (
        text.find("[[faults]]").unwrap(),
        text.find("[[cases]]").unwrap(),
    );
    let edited = format!("{}[[faults]]\n{entry}\n\n{}", &text[..start], &text[end..]);
    Scenario::from_toml_str(&edited, &path())
}

#[test]
fn bad_faults_are_errors_naming_the_key() {
    for (entry, needle) in [
        (
            "time_s = 5.0\nkind = \"thruster-failed\"\nthruster = \"9\"",
            "faults[0].thruster",
        ),
        (
            "time_s = 5.0\nkind = \"thruster-failed\"\nthruster = \"9\"",
            "no thruster `9`",
        ),
        (
            "time_s = 5.0\nkind = \"joint-stuck\"\njoint = \"alpha_C\"",
            "faults[0].joint",
        ),
        (
            "time_s = 500.0\nkind = \"joint-stuck\"\njoint = \"alpha_B\"",
            "faults[0].time_s",
        ),
        (
            "time_s = -1.0\nkind = \"joint-stuck\"\njoint = \"alpha_B\"",
            "faults[0].time_s",
        ),
        (
            "time_s = 5.0\nkind = \"thruster-degraded\"\nthruster = \"2\"\nmax_fraction = 1.5",
            "faults[0].max_fraction",
        ),
        (
            "time_s = 5.0\nkind = \"thruster-broken\"\nthruster = \"2\"",
            "thruster-broken",
        ),
        (
            "time_s = 5.0\nkind = \"joint-stuck\"\njoint = \"alpha_B\"\nangle_deg = 3.0",
            "angle_deg",
        ),
        ("time_s = 5.0\nkind = \"thruster-failed\"", "thruster"),
    ] {
        let message = with_fault(entry).expect_err(entry).to_string();
        assert!(
            message.contains(needle),
            "{entry}: `{message}` lacks `{needle}`"
        );
        assert!(message.contains("faults.toml"), "{message}");
    }
    let mut shipped = Scenario::load(path()).unwrap();
    let short = shipped.set_duration_s(70.0).unwrap_err().to_string();
    assert!(short.contains("joint alpha_B stuck"), "{short}");
    let degraded = with_fault(
        "time_s = 5.0\nkind = \"thruster-degraded\"\nthruster = \"2\"\nmax_fraction = 0.5",
    )
    .expect("a degraded thruster loads");
    assert_eq!(degraded.faults[0].label, "thruster 2 degraded to 0.5");
}

/// A degraded thruster is flown within its scaled limits: from the fault on, its commanded
/// thrust stays within `max_fraction` of the model's limits, in every case.
#[test]
fn a_degraded_thruster_stays_within_its_scaled_limits() {
    let mut scenario = with_fault(
        "time_s = 5.0\nkind = \"thruster-degraded\"\nthruster = \"7\"\nmax_fraction = 0.05",
    )
    .expect("loads");
    scenario.set_duration_s(40.0).unwrap();
    let i = scenario.robot.thruster_index("7").unwrap();
    let model = scenario.robot.thruster_model(0);
    let (lo, hi) = (0.05 * model.min_thrust_n(), 0.05 * model.max_thrust_n());
    let mut limited = 0;
    for case in &scenario.cases {
        let r = run_case(&scenario, case, &AtomicUsize::new(0)).expect("runs to the end");
        for (k, s) in r.trace.samples().iter().enumerate() {
            let f = r.trace.thrust_n(k)[i];
            if s.t_s >= 5.0 {
                assert!(lo <= f && f <= hi, "{} at {} s: {f} N", case.name, s.t_s);
            } else {
                limited += usize::from(f < lo || f > hi);
            }
        }
    }
    // Before the fault the thruster did use more than the degraded range.
    assert!(limited > 0);
}
