//! The supervised dynamic configuration on the shipped missions, with the allocator's
//! default settings: energy against the fixed configurations and the paper's local scheme,
//! insensitivity to the corrector weights, and joint travel (docs/results.md, "Local and
//! global configuration").

use std::path::Path;
use std::sync::atomic::AtomicUsize;

use rauv_sim::{run_cases, CaseResult, Scenario};

fn shipped(name: &str) -> (String, std::path::PathBuf) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../../scenarios/{name}.toml"));
    (std::fs::read_to_string(&path).expect("reads"), path)
}

/// Runs a shipped scenario, its text edited by `edit`.
fn run(name: &str, edit: impl Fn(String) -> String) -> Vec<CaseResult> {
    let (text, path) = shipped(name);
    let mut scenario = Scenario::from_toml_str(&edit(text), &path).expect("loads");
    // The thruster-level cost's variants (crates/sim/tests/ellipse.rs, crates/sim/tests/pool.rs) say
    // nothing about the configuration and would only lengthen these runs.
    scenario
        .cases
        .retain(|c| c.objective.is_none() && c.dead_zone_search.is_none());
    let progress: Vec<AtomicUsize> = scenario.cases.iter().map(|_| AtomicUsize::new(0)).collect();
    run_cases(&scenario, 2, &progress)
        .into_iter()
        .collect::<Result<_, _>>()
        .expect("every case runs")
}

fn total(results: &[CaseResult], name: &str) -> (f64, f64) {
    let r = results
        .iter()
        .find(|r| r.name == name)
        .unwrap_or_else(|| panic!("case {name}"));
    (r.summary.energy_criterion_n2_s, r.summary.joint_travel_deg)
}

/// The ellipse at default weights: dynamic spends at most 95 % of fixed-70 (seen 92 %),
/// less than the local scheme, and moves its joints far less than the local scheme does.
#[test]
fn ellipse_dynamic_spends_at_most_95_percent_of_fixed_70() {
    let results = run("ellipse", |t| t);
    let (dynamic, dynamic_travel) = total(&results, "dynamic");
    let (local, local_travel) = total(&results, "local");
    let (f70, _) = total(&results, "fixed-70");
    assert!(dynamic <= 0.95 * f70, "dynamic {dynamic} vs fixed-70 {f70}");
    assert!(dynamic < local, "dynamic {dynamic} vs local {local}");
    // Seen: 151 deg against the local scheme's 1038 (most of it on the approach).
    assert!(
        dynamic_travel < 0.5 * local_travel,
        "joint travel: dynamic {dynamic_travel} deg, local {local_travel} deg"
    );
}

/// The corrector weights W_B change the dynamic case's energy by under 1 % over
/// 100..1e5 (seen 602.2, 604.3, 602.4 N^2 s), and it stays ahead of fixed-70 at each.
#[test]
fn ellipse_dynamic_beats_fixed_70_for_every_wrench_weight() {
    let mut seen = Vec::new();
    for weight in ["100.0", "1000.0", "100000.0"] {
        let results = run("ellipse", |t| {
            t.replace(
                "[allocator]\n",
                &format!("[allocator]\nwrench_weights = [{weight}, {weight}, {weight}, {weight}, {weight}, {weight}]\n"),
            )
        });
        let (dynamic, _) = total(&results, "dynamic");
        let (f70, _) = total(&results, "fixed-70");
        assert!(
            dynamic < f70,
            "W_B {weight}: dynamic {dynamic} vs fixed-70 {f70}"
        );
        seen.push(dynamic);
    }
    assert_eq!(seen.len(), 3);
    let (lo, hi) = seen.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), e| {
        (lo.min(*e), hi.max(*e))
    });
    assert!(hi <= 1.01 * lo, "dynamic energies over W_B: {seen:?}");
}

/// The shipped ellipse with its commented-out disturbance windows (the paper's section 4.2:
/// 2 N and 0.2 N m per axis from 23.4 to 27.6 s, a 40 N and 4 N m pulse for one sample at
/// 46.8 s) turned on.
fn with_disturbance_windows(text: String) -> String {
    let keys = [
        "# [[controller_disturbances]]",
        "# start_s",
        "# end_s",
        "# wrench_body",
    ];
    let mut windows = 0;
    let edited: Vec<&str> = text
        .lines()
        .map(|line| {
            if keys.iter().any(|k| line.starts_with(k)) {
                windows += usize::from(line == keys[0]);
                &line[2..]
            } else {
                line
            }
        })
        .collect();
    assert_eq!(windows, 2, "the ellipse scenario's two disturbance windows");
    edited.join("\n")
}

/// With the paper's disturbance windows the dynamic case spends no more than the better
/// fixed case (seen 1520.1 N^2 s against fixed-90's 1585.8 and fixed-70's 1625.0), while
/// the windows cost every case (each spends more than without them).
#[test]
fn ellipse_dynamic_is_no_worse_than_the_better_fixed_case_with_disturbances() {
    let calm = run("ellipse", |t| t);
    let disturbed = run("ellipse", with_disturbance_windows);
    for case in ["fixed-70", "fixed-90", "dynamic"] {
        let (with, without) = (total(&disturbed, case).0, total(&calm, case).0);
        assert!(
            with > without,
            "{case}: {with} with the windows, {without} without"
        );
    }
    let (dynamic, _) = total(&disturbed, "dynamic");
    let better_fixed = total(&disturbed, "fixed-70")
        .0
        .min(total(&disturbed, "fixed-90").0);
    assert!(
        dynamic <= better_fixed,
        "dynamic {dynamic} vs the better fixed case {better_fixed}"
    );
}

/// Regression: with a low corrector weight the corrector leaves about `|lambda| / (2 W_B^2)`
/// of the demand on purpose; read as an unmet demand, it turned the supervisor's filter of
/// the predictor's steps off and the joints chattered (1222 deg on the ellipse at W_B = 30;
/// then 161, settled by 26 s). Now 319: at W_B = 30 a residual is cheap, and the basin
/// search takes each long stretch of the lap to 45/45, the map out again where the path's
/// heave needs it (580 instead of 608 N^2 s). With the predictor refining about the
/// search's end instead of holding there, the joints dithered by 0.2 deg every 0.4 s (436).
#[test]
fn ellipse_joints_settle_with_a_low_wrench_weight() {
    let results = run("ellipse", |t| {
        t.replace(
            "[allocator]\n",
            "[allocator]\nwrench_weights = [30.0, 30.0, 30.0, 30.0, 30.0, 30.0]\n",
        )
    });
    let (_, travel) = total(&results, "dynamic");
    assert!(travel <= 400.0, "joint travel {travel} deg at W_B = 30");
}

/// The pool: no more than 250 N^2 s (seen 186) and 400 deg of joint travel (seen 167;
/// the local scheme travels 812 deg).
#[test]
fn pool_dynamic_is_cheap_and_its_joints_do_not_chatter() {
    let results = run("pool", |t| t);
    let (dynamic, travel) = total(&results, "dynamic");
    let (_, local_travel) = total(&results, "local");
    assert!(dynamic <= 250.0, "pool dynamic {dynamic} N^2 s");
    assert!(travel <= 400.0, "pool dynamic joint travel {travel} deg");
    assert!(
        travel < local_travel,
        "dynamic {travel} vs local {local_travel}"
    );
}

/// Station keeping: the joints go once from 45/45 to 90/90 (90 deg of travel, bound 120)
/// and the dynamic case spends less than the local scheme. It does not reach fixed-90's
/// energy (docs/results.md says why).
#[test]
fn station_keeping_dynamic_travels_once_and_beats_local() {
    let results = run("station-keep", |t| t);
    let (dynamic, travel) = total(&results, "dynamic");
    let (local, _) = total(&results, "local");
    assert!(travel <= 120.0, "station keeping joint travel {travel} deg");
    assert!(dynamic < local, "dynamic {dynamic} vs local {local}");
}
