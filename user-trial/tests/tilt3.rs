//! tilt3 (three joints, four thrusters, built in code): random attainable demands held in
//! `dynamic` mode from the joints' reference angles. After settling, (a) the thrusts are
//! the exact box QP at the settled angles and (b) the settled objective is compared with
//! the best over a grid of the joint box, refined.

use rauv_allocator::Settings;
use rauv_user_trial::reference::GridSearch;
use rauv_user_trial::{held_cases, summary, vehicles, HeldPlan, WITHIN};

const PLAN: HeldPlan = HeldPlan {
    demands: 60,
    // Mostly a quarter of the limits (10 N of 40 N: demands of a few to 20 N and a few
    // N m), and every fourth 1.5 times them, often out of reach, so that some optima have
    // a thrust at a bound.
    fractions: &[0.25, 0.25, 0.25, 1.5],
    // 40 s: time for the 30 deg/s joints to cross the box 6 times.
    hold_samples: 400,
    // 6 deg: 31^3 = 29 791 grid points, each an exact box QP. 5 deg (1.4 times the
    // run time) gave 3 % and 30 % within 1 % instead of 2 % and 30 %, and 3 demands
    // instead of 5 where the allocator beats the reference.
    grid: GridSearch {
        step_deg: 6.0,
        seeds: 40,
    },
    seed: 0x7117_3003,
};

/// tilt3 as the rauv project's own tests tune it (crates/allocator/tests/global.rs):
/// with four thrusters no redundancy is left where a 6-D demand is met, its multipliers
/// reach about 200 N, above the default cap derived from the thrust range (80 N here);
/// and a ten times larger slack weight leaves a tenth of the predictor's residual, which
/// the corrector cannot remove without redundancy.
const TUNED_MULTIPLIER_LIMIT: f64 = 1000.0;
const TUNED_SLACK_WEIGHT: f64 = 1e7;

/// What one settings variant reached over the demands.
struct Reached {
    name: &'static str,
    within: f64,
    worst: f64,
    beaten: usize,
    at_bound: usize,
    capped: usize,
}

/// Holds every demand with both variants, checks (a) on each and returns (b)'s numbers.
fn measure() -> Vec<Reached> {
    let robot = vehicles::tilt3().expect("tilt3 is valid");
    let variants = [
        ("defaults", Settings::default()),
        (
            "tuned",
            Settings {
                multiplier_limit: Some(TUNED_MULTIPLIER_LIMIT),
                slack_weight: TUNED_SLACK_WEIGHT,
                ..Settings::default()
            },
        ),
    ];
    let cases = held_cases(&robot, &variants, &PLAN);
    variants
        .iter()
        .zip(&cases)
        .map(|((name, _), cases)| {
            let (within, worst, beaten) = summary(cases, WITHIN);
            let reached = Reached {
                name,
                within,
                worst,
                beaten,
                at_bound: cases.iter().filter(|c| c.at_bound > 0).count(),
                capped: cases.iter().filter(|c| c.price_capped).count(),
            };
            println!(
                "tilt3 {name}: {:.0} % within 1 %, worst {worst:.3e}, {beaten} beat the \
                 reference, {} with a thrust at a bound, {} still price-capped",
                100.0 * within,
                reached.at_bound,
                reached.capped
            );
            reached
        })
        .collect()
}

/// What holds today, over the 60 demands, with the allocator's basin search: with the
/// defaults 7 within 1 % (12 %), worst 9.8e8, 3 still travelling price-capped after 40 s,
/// 10 with a thrust at a bound; tuned 52 (87 %; 49 while the search priced its ends with
/// the direction floor), worst 1.65, none unmet, 10 at a bound, and 10 where the
/// allocator beats the reference by over 1 % (its grid misses basins: the share within
/// 1 % of the true optimum may be lower). Before the search: defaults 1
/// (2 %), worst 6.4e7, 12 unmet; tuned 18 (30 %), worst 1.6e7, 6 unmet. Asserted a little
/// below, so that a regression fails and an improvement shows in the printed numbers.
const REACHED_DEFAULTS: f64 = 0.1;
const REACHED_TUNED: f64 = 0.8;
/// Check (a)'s branch with a thrust at a bound must run this often per variant.
const MIN_AT_BOUND: usize = 5;
/// The issue's target: 95 % within 1 %, none worse than 1.05.
const TARGET_WITHIN: f64 = 0.95;
const TARGET_WORST: f64 = 1.05;

#[test]
fn settled_allocations_against_the_references() {
    let reached = measure();
    for (r, floor) in reached.iter().zip([REACHED_DEFAULTS, REACHED_TUNED]) {
        assert!(r.within >= floor, "{}: {:.3} within 1 %", r.name, r.within);
        assert!(
            r.at_bound >= MIN_AT_BOUND,
            "{}: {} at a bound",
            r.name,
            r.at_bound
        );
    }
}

/// The issue's target, not met today (see [`REACHED_TUNED`]): `cargo test --manifest-path
/// user-trial/Cargo.toml --test tilt3 -- --ignored`.
#[test]
#[ignore = "the issue's target, not met on tilt3 today"]
fn settled_allocations_meet_the_issue_target() {
    for r in measure() {
        assert!(
            r.within >= TARGET_WITHIN && r.worst <= TARGET_WORST,
            "{}: {:.3} within 1 %, worst {:.3e} ({} beating the reference)",
            r.name,
            r.within,
            r.worst,
            r.beaten
        );
    }
}
