//! The thruster-level cost on the shipped missions (docs/results.md, "Thruster-level
//! cost"): the exact dead-zone search leaves less of the demand unmet than the three
//! candidates, and the electrical objective spends no more electrical energy than the
//! effort objective with the same exact search.

use std::path::Path;
use std::sync::atomic::AtomicUsize;

use rauv_sim::{run_case, run_cases, CaseMode, Scenario};

fn shipped(name: &str) -> Scenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../../scenarios/{name}.toml"));
    Scenario::load(path).expect("the shipped scenario loads")
}

/// Residual RMS and electrical energy (Wh) of the cases `base`, `base-exact` and
/// `base-electrical` of a shipped scenario.
fn variants(scenario: &str, base: &str) -> [(f64, f64); 3] {
    let scenario = shipped(scenario);
    [
        base.to_string(),
        format!("{base}-exact"),
        format!("{base}-electrical"),
    ]
    .map(|name| {
        let case = scenario
            .cases
            .iter()
            .find(|c| c.name == name)
            .unwrap_or_else(|| panic!("case {name}"));
        let r = run_case(&scenario, case, &AtomicUsize::new(0)).expect("runs");
        // The RMS of the whole residual's norm: force and torque parts in quadrature.
        let s = &r.summary;
        let residual_rms = s.residual_force_rms_n.hypot(s.residual_torque_rms_n_m);
        (residual_rms, s.electrical_energy_wh)
    })
}

#[test]
fn exact_meets_more_and_electrical_spends_no_more() {
    for (scenario, base) in [
        ("ellipse", "fixed-70"),
        ("ellipse", "dynamic"),
        ("pool", "scheduled"),
        ("pool", "dynamic"),
    ] {
        let [(candidates_rms, _), (exact_rms, exact_wh), (electrical_rms, electrical_wh)] =
            variants(scenario, base);
        let label = format!("{scenario} {base}");
        assert!(
            exact_rms <= candidates_rms,
            "{label}: residual RMS exact {exact_rms} vs candidates {candidates_rms}"
        );
        // The dynamic electrical configuration learns by trying: a configuration priced on
        // the window's mean demand can fail to make some of the samples' small components
        // within the dead zone, and its residual counts until it is measured and left.
        let tolerance = if base == "dynamic" { 1.01 } else { 1.0 };
        assert!(
            electrical_rms <= candidates_rms * tolerance,
            "{label}: residual RMS electrical {electrical_rms} vs candidates {candidates_rms}"
        );
        assert!(
            electrical_wh <= exact_wh,
            "{label}: electrical {electrical_wh} Wh vs effort (exact) {exact_wh} Wh"
        );
    }
}

/// The electrical objective's configuration spends fewer Wh than every case with angles
/// held or scheduled, whatever their objective (issue 8's mission target).
#[test]
fn dynamic_electrical_spends_less_than_every_fixed_case() {
    for name in ["ellipse", "pool"] {
        let scenario = shipped(name);
        let progress: Vec<AtomicUsize> =
            scenario.cases.iter().map(|_| AtomicUsize::new(0)).collect();
        let results = run_cases(&scenario, 2, &progress);
        // Each case with the electrical energy it spent, in the scenario's order.
        let spent: Vec<_> = scenario
            .cases
            .iter()
            .zip(&results)
            .map(|(case, r)| (case, r.as_ref().expect("runs").summary.electrical_energy_wh))
            .collect();
        let (_, dynamic) = spent
            .iter()
            .find(|(case, _)| case.name == "dynamic-electrical")
            .expect("case");
        let mut compared = 0;
        for (case, fixed) in &spent {
            if matches!(case.mode, CaseMode::Fixed | CaseMode::Scheduled) {
                assert!(
                    dynamic < fixed,
                    "{name}: dynamic-electrical {dynamic} Wh vs {} {fixed} Wh",
                    case.name
                );
                compared += 1;
            }
        }
        assert!(compared >= 3, "{name}: {compared} fixed cases");
    }
}
