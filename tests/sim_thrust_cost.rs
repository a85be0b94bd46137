//! The thruster-level cost on the shipped missions (docs/results.md, "Thruster-level
//! cost"): the exact dead-zone search leaves less of the demand unmet than the three
//! candidates, and the electrical objective spends no more electrical energy than the
//! effort objective with the same exact search.

use std::path::Path;
use std::sync::atomic::AtomicUsize;

use rauv_sim::{run_case, Scenario};

/// Residual RMS and electrical energy (Wh) of the cases `base`, `base-exact` and
/// `base-electrical` of a shipped scenario.
fn variants(scenario: &str, base: &str) -> [(f64, f64); 3] {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("scenarios/{scenario}.toml"));
    let scenario = Scenario::load(path).expect("the shipped scenario loads");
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
        assert!(
            electrical_rms <= candidates_rms,
            "{label}: residual RMS electrical {electrical_rms} vs candidates {candidates_rms}"
        );
        assert!(
            electrical_wh <= exact_wh,
            "{label}: electrical {electrical_wh} Wh vs effort (exact) {exact_wh} Wh"
        );
    }
}
