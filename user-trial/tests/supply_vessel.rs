//! The supply vessel (two azimuths and a bow tunnel thruster, 3 DOF on the 6-DOF
//! allocator): random attainable demands held in `dynamic` mode from both azimuths
//! pointing forward. After settling, (a) the thrusts are the exact box QP at the settled
//! angles and (b) the settled objective is compared with the best over a grid of the two
//! azimuth angles, refined.

use rauv_allocator::Settings;
use rauv_user_trial::reference::GridSearch;
use rauv_user_trial::{held_cases, summary, vehicles, HeldPlan, WITHIN};

const PLAN: HeldPlan = HeldPlan {
    demands: 100,
    // Mostly half the limits (100 kN of 200 kN), and every fourth 1.5 times them, often
    // out of reach, so that some optima have a thrust at a bound.
    fractions: &[0.5, 0.5, 0.5, 1.5],
    // 60 s: time for the 12 deg/s azimuths to cross their box 4 times.
    hold_samples: 600,
    // 37^2 = 1369 grid points.
    grid: GridSearch {
        step_deg: 5.0,
        seeds: 10,
    },
    seed: 0x5eed_0001,
};
/// The target, met by the demands within reach (seen: all 75 within 1 %, worst
/// 1.0077, none beating the reference).
const TARGET_WITHIN: f64 = 0.95;
const TARGET_WORST: f64 = 1.05;
/// The large demands, what holds today (seen: 17 of 25 within 1 %; 2 of the others are
/// attainable at the best angles and left with tens of kN unmet, worst ratio 2.9e8).
const REACHED_LARGE: f64 = 0.6;
/// Check (a)'s branch with a thrust at a bound must run this often (seen: 10).
const MIN_AT_BOUND: usize = 8;

#[test]
fn settled_allocations_against_the_references() {
    let robot = vehicles::supply_vessel().expect("the vessel is valid");
    let cases = held_cases(&robot, &[("defaults", Settings::default())], &PLAN).remove(0);
    let (large, within_reach): (Vec<_>, Vec<_>) = cases
        .iter()
        .enumerate()
        .partition(|(k, _)| PLAN.fractions[k % PLAN.fractions.len()] > 1.0);
    let strip = |v: Vec<(usize, _)>| v.into_iter().map(|(_, c)| c).cloned().collect::<Vec<_>>();
    let (large, within_reach) = (strip(large), strip(within_reach));
    let at_bound = cases.iter().filter(|c| c.at_bound > 0).count();
    let capped = cases.iter().filter(|c| c.price_capped).count();
    let (fraction, worst, beaten) = summary(&within_reach, WITHIN);
    let (large_fraction, large_worst, large_beaten) = summary(&large, WITHIN);
    println!(
        "vessel, within reach: {:.0} % of {} within 1 %, worst {worst:.4}, {beaten} beat the \
         reference; large: {:.0} % of {} within 1 %, worst {large_worst:.3e}, {large_beaten} \
         beat it; {at_bound} with a thrust at a bound, {capped} price-capped",
        100.0 * fraction,
        within_reach.len(),
        100.0 * large_fraction,
        large.len()
    );
    assert!(
        fraction >= TARGET_WITHIN && worst <= TARGET_WORST,
        "within reach: {fraction:.3} within 1 %, worst {worst:.4}"
    );
    assert!(
        large_fraction >= REACHED_LARGE,
        "large: {large_fraction:.3} within 1 %"
    );
    assert!(
        at_bound >= MIN_AT_BOUND,
        "{at_bound} demands with a thrust at a bound"
    );
}
