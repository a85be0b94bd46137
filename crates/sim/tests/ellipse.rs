//! The paper's path-following mission (section 4.2) end to end: every case follows the
//! ellipse after the approach, and the energy-like criterion orders the configurations as
//! the paper's Figure 9 does (see docs/results.md for what our robot does and does not
//! reproduce).

use std::path::Path;
use std::sync::atomic::AtomicUsize;

use rauv_sim::{run_cases, CaseResult, Scenario};

fn run(scenario: &Scenario) -> Vec<CaseResult> {
    let progress: Vec<AtomicUsize> = scenario.cases.iter().map(|_| AtomicUsize::new(0)).collect();
    run_cases(scenario, 2, &progress)
        .into_iter()
        .collect::<Result<_, _>>()
        .expect("every case runs")
}

fn ellipse() -> Scenario {
    Scenario::load(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/ellipse.toml"))
        .expect("the shipped scenario loads")
}

fn case<'a>(results: &'a [CaseResult], name: &str) -> &'a CaseResult {
    results
        .iter()
        .find(|r| r.name == name)
        .unwrap_or_else(|| panic!("case {name}"))
}

/// Energy criterion accumulated from `from_s` to the end (N^2 s).
fn energy_after(result: &CaseResult, from_s: f64) -> f64 {
    let samples = result.trace.samples();
    let k = samples
        .iter()
        .position(|s| s.t_s >= from_s)
        .expect("the run is longer");
    samples[samples.len() - 1].energy_criterion_n2_s - samples[k].energy_criterion_n2_s
}

/// Cross- and vertical-track bound after the approach (30 s): 2% of the 5 m lookahead, i.e.
/// on the path by any practical measure. What is left then is the tail of the approach
/// transient (0.05 m at 30 s, decaying with the attitude PIDs' 10 s integral time).
const TRACK_BOUND_M: f64 = 0.1;

/// Steady-state bound (after 100 s). Turning at r = U/R = 0.033 rad/s, a PD attitude loop
/// would lag the LOS heading by psi_e = kd r / kp = 0.033 rad, held by LOS with a cross-track
/// offset Delta tan(psi_e) = 0.167 m; the integral action removes that lag, so the steady
/// error must be far below it.
const STEADY_BOUND_M: f64 = 0.01;

#[test]
fn every_case_follows_the_path_after_the_approach() {
    let scenario = ellipse();
    let settle_s = scenario.metrics.settle_s;
    for r in run(&scenario) {
        let samples = r.trace.samples();
        let worst_after = |from_s: f64| {
            samples
                .iter()
                .filter(|s| s.t_s >= from_s)
                .map(|s| s.error_m)
                .fold(0.0, f64::max)
        };
        let worst = worst_after(settle_s);
        assert!(
            worst < TRACK_BOUND_M,
            "{}: cross/vertical-track error {worst} m after {settle_s} s",
            r.name
        );
        let steady = worst_after(100.0);
        assert!(
            steady < STEADY_BOUND_M,
            "{}: steady error {steady} m",
            r.name
        );
        // The summary reports the same statistic.
        assert!((r.summary.error_max_m.expect("scored") - worst).abs() < 1e-12);
        // And the robot really went round: the path starts at (60, 0) heading east, so the
        // west side (y < -50 m) comes after about three quarters of the lap.
        let west = samples.iter().map(|s| s.position_ned_m.y);
        assert!(west.fold(f64::INFINITY, f64::min) < -50.0, "{}", r.name);
    }
}

/// Figure 9's ordering of the totals: dynamic < fixed-70 < fixed-90 (7.5 % below fixed-70
/// with the supervisor; the paper's scheme alone, `local`, spends more than fixed-70 at the
/// default weights: docs/results.md).
#[test]
fn over_the_run_dynamic_costs_least_then_fixed_70_then_fixed_90() {
    let results = run(&ellipse());
    let total = |name| case(&results, name).summary.energy_criterion_n2_s;
    let (dynamic, f70, f90) = (total("dynamic"), total("fixed-70"), total("fixed-90"));
    assert!(
        dynamic < f70 && f70 < f90,
        "energy criterion: dynamic {dynamic}, fixed-70 {f70}, fixed-90 {f90}"
    );
}

/// Figure 9's ordering of the slopes: once on the path, the dynamic configuration spends
/// less per second than 70/70, which spends less than 90/90.
#[test]
fn on_the_path_dynamic_spends_least_then_fixed_70_then_fixed_90() {
    let scenario = ellipse();
    let settle_s = scenario.metrics.settle_s;
    let results = run(&scenario);
    let rate = |name| energy_after(case(&results, name), settle_s);
    let (dynamic, f70, f90) = (rate("dynamic"), rate("fixed-70"), rate("fixed-90"));
    assert!(
        dynamic < f70 && f70 < f90,
        "energy after {settle_s} s: dynamic {dynamic}, fixed-70 {f70}, fixed-90 {f90}"
    );
}

/// The dynamic scheme started at 70/70 does better than holding 70/70.
#[test]
fn dynamic_from_70_beats_fixed_70() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/ellipse.toml");
    let text = std::fs::read_to_string(&path).expect("reads")
        + "\n[[cases]]\nname = \"dynamic-from-70\"\nmode = \"dynamic\"\nalpha_deg = [70.0, 70.0]\n";
    let scenario = Scenario::from_toml_str(&text, &path).expect("loads");
    let results = run(&scenario);
    let (d70, f70) = (
        case(&results, "dynamic-from-70"),
        case(&results, "fixed-70"),
    );
    assert!(
        d70.summary.energy_criterion_n2_s < f70.summary.energy_criterion_n2_s,
        "dynamic from 70/70 {} vs fixed-70 {}",
        d70.summary.energy_criterion_n2_s,
        f70.summary.energy_criterion_n2_s
    );
}
