//! The supply vessel (two azimuths and a bow tunnel thruster below the origin, surge,
//! sway and yaw allocated with `controlled_dofs`): random attainable demands held in
//! `dynamic` mode from both azimuths pointing forward. After settling, (a) the thrusts are the exact box QP at the settled
//! angles and (b) the settled objective is compared with the best over a grid of the two
//! azimuth angles, refined.

use rauv_user_trial::reference::GridSearch;
use rauv_user_trial::{held_cases, summary, vehicles, HeldPlan, WITHIN};

const PLAN: HeldPlan = HeldPlan {
    demands: 100,
    // Mostly half of each thruster's limit, and every fourth 1.5 times it, often out of
    // reach, so that some optima have a thrust at a bound.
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
/// Issue 9's target for the supply vessel: at least 95 % of held demands within reach
/// settle within 1 % of the best configuration (seen: 75 of 75, worst 1.0097; 73, worst
/// 1.043, while the basin search priced its ends with the direction floor; before the
/// search 72 of 75, the worst, 7.15, a demand whose best configuration lies across the
/// singular curve from the start). Before the supervisor's
/// direction floor priced torques at the robot's arm, 13 %.
const TARGET_WITHIN: f64 = 0.95;
/// The large demands, 1.5 times the limits (seen: 21 of 25 within 1 %; 20 with the
/// search's floor pricing, 19 before the basin search).
const REACHED_LARGE: f64 = 0.7;
/// Check (a)'s branch with a thrust at a bound must run this often (seen: 6; 10 before the
/// basin search, which settles more of the large demands where no thrust is at a bound).
const MIN_AT_BOUND: usize = 5;

/// The held cases split into those within reach and the large ones, with the count of
/// demands that had a thrust at a bound.
fn measured() -> (f64, f64, f64, usize) {
    let robot = vehicles::supply_vessel().expect("the vessel is valid");
    let cases = held_cases(&robot, &[("3 DOF", vehicles::three_dof())], &PLAN).remove(0);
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
    (fraction, worst, large_fraction, at_bound)
}

#[test]
fn settled_allocations_against_the_references() {
    let (fraction, worst, large_fraction, at_bound) = measured();
    assert!(
        fraction >= TARGET_WITHIN,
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
