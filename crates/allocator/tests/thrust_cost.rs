//! The thruster-level cost against independent references: the exact dead zone against
//! brute force over every on/off/sign pattern, and the electrical objective against the
//! exact minimum of the bench table's power (an LP per pattern, through Clarabel).

mod common;

use clarabel::algebra::CscMatrix;
use clarabel::solver::SupportedConeT;
use common::{corrector_objective, karst, shipped_robot, wrench_of, Rng};
use nalgebra::Vector6;
use rauv_allocator::corrector::Corrector;
use rauv_allocator::reference::solve_conic;
use rauv_allocator::{
    Allocation, Allocator, DeadZoneSearch, Mode, Objective, RunContext, Settings,
};
use rauv_geometry::Robot;

/// Where a thruster is in a pattern.
#[derive(Clone, Copy, PartialEq)]
enum State {
    Off,
    Forward,
    Reverse,
}

/// Pattern number `k` of `3^n` (base-3 digits).
fn pattern(mut k: usize, n: usize) -> Vec<State> {
    (0..n)
        .map(|_| {
            let s = [State::Off, State::Forward, State::Reverse][k % 3];
            k /= 3;
            s
        })
        .collect()
}

/// `[lo, hi]` of a thruster in a state.
fn state_bounds(robot: &Robot, state: State) -> [f64; 2] {
    let t = robot.thruster_model(0);
    let [reverse, forward] = t.smallest_thrust_n();
    match state {
        State::Off => [0.0, 0.0],
        State::Forward => [forward, t.max_thrust_n()],
        State::Reverse => [t.min_thrust_n(), reverse],
    }
}

/// The best of all `3^n` patterns, each a box QP solved cold: (objective, thrusts).
fn brute_force(robot: &Robot, alpha: &[f64], w: &Vector6<f64>) -> (f64, Vec<f64>) {
    let s = Settings::default();
    let n = robot.thruster_count();
    let a = robot.configuration_matrix(alpha);
    let wrench: [f64; 6] = (*w).into();
    let mut best = (f64::INFINITY, vec![0.0; n]);
    let (mut lo, mut hi) = (vec![0.0; n], vec![0.0; n]);
    for k in 0..3usize.pow(n as u32) {
        for (i, state) in pattern(k, n).into_iter().enumerate() {
            [lo[i], hi[i]] = state_bounds(robot, state);
        }
        let mut corrector = Corrector::new(n, &vec![s.thrust_weight; n], &s.wrench_weights);
        let mut f = vec![0.0; n];
        assert!(
            corrector
                .solve(a.as_slice(), &wrench, &lo, &hi, &mut f, 200)
                .converged
        );
        let value = corrector_objective(robot, alpha, &f, w);
        if value < best.0 {
            best = (value, f);
        }
    }
    best
}

fn settings(search: DeadZoneSearch, objective: Objective) -> Settings {
    Settings {
        dead_zone_search: search,
        objective,
        ..Settings::default()
    }
}

/// One fixed-angle step.
fn allocate(robot: &Robot, settings: Settings, alpha: &[f64], w: &Vector6<f64>) -> Allocation {
    let fixed = RunContext {
        mode: Mode::Fixed,
        ..RunContext::default()
    };
    let mut allocator = Allocator::new(robot.clone(), fixed, settings).unwrap();
    allocator.reset(alpha).unwrap();
    allocator.step(w).unwrap().clone()
}

/// Torque (N m) per newton of force in the random demands: about the lever arm of karst's
/// thrusters, so that torques ask about as much thrust as forces.
const TORQUE_ARM_M: f64 = 0.2;

/// A force of random direction and a magnitude uniform in `[lo, hi]` (N), with a torque of
/// random direction up to `TORQUE_ARM_M` times that magnitude.
fn random_demand(rng: &mut Rng, lo: f64, hi: f64) -> Vector6<f64> {
    let mut unit = || nalgebra::Vector3::from_fn(|_, _| rng.uniform(-1.0, 1.0)).normalize();
    let (force, torque) = (unit(), unit());
    let size = rng.uniform(lo, hi);
    let arm = TORQUE_ARM_M * rng.uniform(0.0, 1.0);
    let (f, t) = (force * size, torque * size * arm);
    Vector6::new(f[0], f[1], f[2], t[0], t[1], t[2])
}

/// Every thrust is zero or at least the smallest on its side.
fn producible(robot: &Robot, forces: &[f64]) -> bool {
    let [reverse, forward] = robot.thruster_model(0).smallest_thrust_n();
    forces
        .iter()
        .all(|&f| f == 0.0 || f >= forward || f <= reverse)
}

/// A node cap no search on 8 thrusters reaches: `(3^9 - 1) / 2` nodes at most.
const NO_NODE_CAP: usize = 10_000;

/// Small demands at fixed angles: the exact search equals the best of all `3^n` patterns
/// to 1e-9 relative. Returns how many demands needed the search (some thrust in the dead
/// zone) so the caller can check the comparison was not vacuous.
fn exact_equals_brute_force(robot: &Robot, demands: usize, seed: u64) -> usize {
    let mut rng = Rng(seed);
    let mut searched = 0;
    let mut nodes = Vec::new();
    for _ in 0..demands {
        let alpha: Vec<f64> = robot
            .joints()
            .iter()
            .map(|j| rng.uniform(j.min_rad, j.max_rad))
            .collect();
        let w = random_demand(&mut rng, 0.2, 4.0);
        let out = allocate(
            robot,
            Settings {
                dead_zone_max_nodes: NO_NODE_CAP,
                ..settings(DeadZoneSearch::Exact, Objective::Effort)
            },
            &alpha,
            &w,
        );
        assert!(!out.status.node_limit_hit);
        nodes.push(out.status.dead_zone_nodes);
        assert!(producible(robot, &out.forces_n), "{:?}", out.forces_n);
        searched += usize::from(out.status.dead_zone_nodes > 0);
        let ours = corrector_objective(robot, &alpha, &out.forces_n, &w);
        let (best, _) = brute_force(robot, &alpha, &w);
        assert!(
            (ours - best).abs() <= 1e-9 * best,
            "exact {ours} vs brute force {best} for {w:?} at {alpha:?}"
        );
    }
    nodes.sort_unstable();
    eprintln!(
        "{}: nodes per search median {}, p90 {}, max {}",
        robot.name(),
        nodes[nodes.len() / 2],
        nodes[nodes.len() * 9 / 10],
        nodes[nodes.len() - 1]
    );
    searched
}

#[test]
fn exact_dead_zone_equals_brute_force_on_karst() {
    let searched = exact_equals_brute_force(&karst(), 12, 0x0DD_5EED);
    assert!(searched >= 6, "only {searched} of 12 demands searched");
}

#[test]
fn exact_dead_zone_equals_brute_force_on_bluerov2_heavy() {
    let robot = shipped_robot("bluerov2-heavy");
    assert_eq!(robot.thruster_count(), 8);
    let searched = exact_equals_brute_force(&robot, 3, 0xB10E);
    assert!(searched >= 2, "only {searched} of 3 demands searched");
}

#[test]
#[ignore = "200 karst and 40 bluerov2-heavy demands: about 3 s in release"]
fn exact_dead_zone_equals_brute_force_many() {
    let searched = exact_equals_brute_force(&karst(), 200, 1);
    eprintln!("karst: {searched} of 200 demands searched");
    let robot = shipped_robot("bluerov2-heavy");
    let searched = exact_equals_brute_force(&robot, 40, 2);
    eprintln!("bluerov2-heavy: {searched} of 40 demands searched");
}

/// Small demands (0.2-4 N) at 70/70 that the exact problem meets: how many of them each
/// search (exact, candidates) meets (residual <= 1e-4 N) with `||F||^2` within 1 % of the
/// exact optimum, and how many there were.
fn met_at_70_70(demands: usize) -> ([usize; 2], usize) {
    let robot = karst();
    let alpha = [70f64.to_radians(); 2];
    let mut rng = Rng(0x7070);
    let (mut met, mut meetable) = ([0; 2], 0);
    let effort = |f: &[f64]| f.iter().map(|f| f * f).sum::<f64>();
    for _ in 0..demands {
        let w = random_demand(&mut rng, 0.2, 4.0);
        let (_, exact) = brute_force(&robot, &alpha, &w);
        if (wrench_of(&robot, &alpha, &exact) - w).norm() > 1e-4 {
            continue;
        }
        meetable += 1;
        for (count, search) in met
            .iter_mut()
            .zip([DeadZoneSearch::Exact, DeadZoneSearch::Candidates])
        {
            let out = allocate(&robot, settings(search, Objective::Effort), &alpha, &w);
            if out.residual_norm() <= 1e-4 && effort(&out.forces_n) <= 1.01 * effort(&exact) {
                *count += 1;
            }
        }
    }
    (met, meetable)
}

#[test]
fn exact_dead_zone_meets_small_demands_at_70_70() {
    let ([exact, candidates], meetable) = met_at_70_70(40);
    assert!(meetable >= 20, "only {meetable} of 40 demands meetable");
    assert!(
        exact as f64 >= 0.95 * meetable as f64,
        "exact: {exact} of {meetable} met"
    );
    eprintln!("of {meetable} meetable demands, exact meets {exact}, candidates {candidates}");
}

// ---------------------------------------------------------------------------------------
// The electrical objective against the exact minimum of the table's power.
// ---------------------------------------------------------------------------------------

/// The lower convex envelope of one side of the table, `(|F|, P)` from the smallest thrust
/// to the largest, by gift wrapping (each next point the one of least slope).
fn envelope(robot: &Robot, sign: f64) -> Vec<(f64, f64)> {
    let smallest = robot.thruster_model(0).smallest_thrust_n()[usize::from(sign > 0.0)].abs();
    let mut points: Vec<(f64, f64)> = robot
        .thruster_model(0)
        .rows()
        .expect("karst has a table")
        .iter()
        .filter(|r| sign * r.thrust_n >= smallest)
        .map(|r| (sign * r.thrust_n, r.power_w))
        .collect();
    points.sort_by(|p, q| p.0.total_cmp(&q.0).then(p.1.total_cmp(&q.1)));
    let mut hull = vec![points[0]];
    let mut at = 0;
    while at + 1 < points.len() {
        let (t0, p0) = points[at];
        let next = (at + 1..points.len())
            .filter(|&k| points[k].0 > t0)
            .min_by(|&j, &k| {
                let slope = |k: usize| (points[k].1 - p0) / (points[k].0 - t0);
                // The farthest point among equal slopes, so the hull has no collinear points.
                slope(j).total_cmp(&slope(k)).then(k.cmp(&j))
            })
            .expect("a point beyond");
        hull.push(points[next]);
        at = next;
    }
    hull
}

/// The least summed power of `A F = w` over the pattern `states`, with each working
/// thruster's power the envelope of its side: an LP (variables `F`, then the power `t`
/// of each thruster). `None` when the pattern cannot meet `w` (or Clarabel fails).
fn pattern_lp(
    robot: &Robot,
    alpha: &[f64],
    w: &Vector6<f64>,
    states: &[State],
    envelopes: &[Vec<(f64, f64)>; 2],
) -> Option<Vec<f64>> {
    let n = states.len();
    let a = robot.configuration_matrix(alpha);
    let (mut ri, mut ci, mut vals, mut rhs) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut row = |entries: &[(usize, f64)], b: f64, rhs: &mut Vec<f64>| {
        for &(c, v) in entries {
            ri.push(rhs.len());
            ci.push(c);
            vals.push(v);
        }
        rhs.push(b);
    };
    for k in 0..6 {
        let entries: Vec<(usize, f64)> = (0..n).map(|i| (i, a[(k, i)])).collect();
        row(&entries, w[k], &mut rhs);
    }
    for (i, &state) in states.iter().enumerate() {
        if state == State::Off {
            row(&[(i, 1.0)], 0.0, &mut rhs);
            row(&[(n + i, 1.0)], 0.0, &mut rhs);
        }
    }
    let zero = rhs.len();
    for (i, &state) in states.iter().enumerate() {
        let sign = match state {
            State::Off => continue,
            State::Forward => 1.0,
            State::Reverse => -1.0,
        };
        let env = &envelopes[usize::from(sign > 0.0)];
        // smallest <= sign F <= largest
        row(&[(i, -sign)], -env[0].0, &mut rhs);
        row(&[(i, sign)], env[env.len() - 1].0, &mut rhs);
        // t >= p0 + k (sign F - t0) on every segment
        for seg in env.windows(2) {
            let k = (seg[1].1 - seg[0].1) / (seg[1].0 - seg[0].0);
            row(
                &[(i, k * sign), (n + i, -1.0)],
                k * seg[0].0 - seg[0].1,
                &mut rhs,
            );
        }
    }
    let m = rhs.len();
    let a_mat = CscMatrix::new_from_triplets(m, 2 * n, ri, ci, vals);
    let p = CscMatrix::zeros((2 * n, 2 * n));
    let q: Vec<f64> = (0..2 * n).map(|j| if j < n { 0.0 } else { 1.0 }).collect();
    let cones = [
        SupportedConeT::ZeroConeT(zero),
        SupportedConeT::NonnegativeConeT(m - zero),
    ];
    solve_conic(&p, &q, &a_mat, &rhs, &cones, &[1e-10, 1e-8], 200)
        .ok()
        .map(|x| x[..n].to_vec())
}

/// The exact minimum of the table's summed power meeting `w` with the dead zone respected,
/// bracketed: (lower bound from the envelopes, the best table power at an LP solution).
/// Patterns with fewer working thrusters than 6 cannot meet a generic demand and are
/// skipped.
fn electrical_minimum(robot: &Robot, alpha: &[f64], w: &Vector6<f64>) -> (f64, f64) {
    let n = robot.thruster_count();
    let envelopes = [envelope(robot, -1.0), envelope(robot, 1.0)];
    let (mut lower, mut upper) = (f64::INFINITY, f64::INFINITY);
    for k in 0..3usize.pow(n as u32) {
        let states = pattern(k, n);
        if states.iter().filter(|&&s| s != State::Off).count() < 6 {
            continue;
        }
        let Some(f) = pattern_lp(robot, alpha, w, &states, &envelopes) else {
            continue;
        };
        let env_power: f64 = f
            .iter()
            .map(|&f| {
                if f == 0.0 {
                    return 0.0;
                }
                let env = &envelopes[usize::from(f > 0.0)];
                let t = f.abs();
                let s = env
                    .windows(2)
                    .find(|s| t <= s[1].0)
                    .unwrap_or(&env[env.len() - 2..]);
                s[0].1 + (s[1].1 - s[0].1) * (t - s[0].0) / (s[1].0 - s[0].0)
            })
            .sum();
        // Clarabel's zero is within its tolerance of 0.
        let f: Vec<f64> = f
            .iter()
            .map(|&f| if f.abs() < 1e-9 { 0.0 } else { f })
            .collect();
        let table_power = robot.power_sum_w(&f).expect("tables");
        lower = lower.min(env_power);
        upper = upper.min(table_power);
    }
    (lower, upper)
}

/// Demands of 1-15 N at 70/70: the electrical objective's power against the exact minimum
/// (median gap), and never above the effort objective's. Returns the sorted gaps.
fn electrical_gaps(demands: usize, seed: u64) -> Vec<f64> {
    let robot = karst();
    let alpha = [70f64.to_radians(); 2];
    let mut rng = Rng(seed);
    let (mut gaps, mut effort_gaps) = (Vec::new(), Vec::new());
    let mut bracket: f64 = 0.0;
    for _ in 0..demands {
        let w = random_demand(&mut rng, 1.0, 15.0);
        let electrical = allocate(
            &robot,
            settings(DeadZoneSearch::Exact, Objective::Electrical),
            &alpha,
            &w,
        );
        let effort = allocate(
            &robot,
            settings(DeadZoneSearch::Exact, Objective::Effort),
            &alpha,
            &w,
        );
        if effort.residual_norm() > 1e-4 {
            continue; // not attainable with the dead zone
        }
        assert!(electrical.residual_norm() <= 1e-4, "{w:?} not met");
        let electrical_power = robot.power_sum_w(&electrical.forces_n).expect("tables");
        let effort_power = robot.power_sum_w(&effort.forces_n).expect("tables");
        // Both also pay the wrench error W_B^2 |A F - w|^2 (about 1e-8 at W_B = 1e5), which
        // the electrical objective may trade for microwatts.
        assert!(
            electrical_power <= effort_power * (1.0 + 1e-6),
            "electrical {} W > effort {} W for {w:?}",
            electrical_power,
            effort_power
        );
        let (lower, upper) = electrical_minimum(&robot, &alpha, &w);
        bracket = bracket.max(upper / lower - 1.0);
        gaps.push(electrical_power / upper - 1.0);
        effort_gaps.push(effort_power / upper - 1.0);
    }
    gaps.sort_by(f64::total_cmp);
    effort_gaps.sort_by(f64::total_cmp);
    eprintln!(
        "electrical vs exact minimum over {} demands: median {:+.3} %, worst {:+.3} %, \
         best {:+.3} % (effort objective: median {:+.3} %, worst {:+.3} %); the exact \
         minimum is bracketed to {:.3} % (envelope LP)",
        gaps.len(),
        100.0 * gaps[gaps.len() / 2],
        100.0 * gaps[gaps.len() - 1],
        100.0 * gaps[0],
        100.0 * effort_gaps[effort_gaps.len() / 2],
        100.0 * effort_gaps[effort_gaps.len() - 1],
        100.0 * bracket
    );
    gaps
}

#[test]
fn electrical_objective_is_near_the_exact_minimum() {
    let gaps = electrical_gaps(5, 0xE1EC);
    assert!(gaps.len() >= 4, "only {} demands attainable", gaps.len());
    let median = gaps[gaps.len() / 2];
    assert!(median <= 0.005, "median gap {median}");
}

#[test]
#[ignore = "100 demands, each 576 Clarabel LPs: about 3 minutes in release"]
fn electrical_objective_is_near_the_exact_minimum_many() {
    let gaps = electrical_gaps(100, 0xE1EC7);
    let median = gaps[gaps.len() / 2];
    assert!(median <= 0.005, "median gap {median}");
}

/// The electrical power (W) of the allocation of `w` at `alpha` in `fixed` mode with the
/// exact electrical objective, where it meets `w` (residual <= 1e-4 N).
fn fixed_electrical_power(robot: &Robot, alpha: &[f64], w: &Vector6<f64>) -> Option<f64> {
    let out = allocate(
        robot,
        settings(DeadZoneSearch::Exact, Objective::Electrical),
        alpha,
        w,
    );
    (out.residual_norm() <= 1e-4).then(|| robot.power_sum_w(&out.forces_n).expect("tables"))
}

/// The least of [`fixed_electrical_power`] over a grid of `step_deg` on karst's joint box.
fn grid_electrical_minimum(robot: &Robot, w: &Vector6<f64>, step_deg: f64) -> f64 {
    let [front, back] = [0, 1].map(|j| {
        let joint = &robot.joints()[j];
        let count = ((joint.max_rad - joint.min_rad).to_degrees() / step_deg).round() as usize;
        (0..=count)
            .map(|k| joint.min_rad + (joint.max_rad - joint.min_rad) * k as f64 / count as f64)
            .collect::<Vec<_>>()
    });
    front
        .iter()
        .flat_map(|&f| back.iter().map(move |&b| [f, b]))
        .filter_map(|alpha| fixed_electrical_power(robot, &alpha, w))
        .fold(f64::INFINITY, f64::min)
}

/// Held cruise-like demands from 45/45 in `dynamic` mode with the electrical objective:
/// the power where the configuration settles against the least fixed-angle electrical
/// allocation over a 5 deg grid of the joint box (the supervisor's map) and a 1 deg one.
/// Returns the ratios to the 5 deg and 1 deg minima.
fn held_electrical_ratios(demands: usize, seed: u64) -> Vec<[f64; 2]> {
    let robot = karst();
    let dynamic = RunContext {
        mode: Mode::Dynamic,
        ..RunContext::default()
    };
    let mut rng = Rng(seed);
    let mut ratios = Vec::new();
    for _ in 0..demands {
        // A surge of 1-8 N plus a force and torque of random direction up to 1 N.
        let surge = rng.uniform(1.0, 8.0);
        let w = Vector6::new(surge, 0.0, 0.0, 0.0, 0.0, 0.0) + random_demand(&mut rng, 0.1, 1.0);
        let settings = settings(DeadZoneSearch::Exact, Objective::Electrical);
        let mut allocator = Allocator::new(robot.clone(), dynamic, settings).unwrap();
        allocator.reset(&[45f64.to_radians(); 2]).unwrap();
        let mut out = allocator.step(&w).unwrap().clone();
        for _ in 0..800 {
            out = allocator.step(&w).unwrap().clone();
        }
        let coarse = grid_electrical_minimum(&robot, &w, 5.0);
        if !coarse.is_finite() {
            continue; // no grid point meets it
        }
        assert!(out.residual_norm() <= 1e-4, "{w:?} left unmet");
        let power = robot.power_sum_w(&out.forces_n).expect("tables");
        let fine = grid_electrical_minimum(&robot, &w, 1.0);
        eprintln!(
            "{:?}: {power:.3} W at {:.1}/{:.1} deg; grid minimum 5 deg {coarse:.3} W, \
             1 deg {fine:.3} W",
            w.as_slice(),
            out.alpha_rad[0].to_degrees(),
            out.alpha_rad[1].to_degrees()
        );
        ratios.push([power / coarse, power / fine]);
    }
    ratios
}

#[test]
fn held_electrical_configuration_finds_the_least_power() {
    let ratios = held_electrical_ratios(8, 0xC0F1);
    assert!(
        ratios.len() >= 6,
        "only {} demands attainable",
        ratios.len()
    );
    let worst = ratios.iter().map(|r| r[0]).fold(0.0, f64::max);
    let worst_fine = ratios.iter().map(|r| r[1]).fold(0.0, f64::max);
    eprintln!("worst: {worst:.4} of the 5 deg grid's minimum, {worst_fine:.4} of the 1 deg");
    // The supervisor settles on its map's points: the 5 deg grid is what it can reach.
    assert!(worst <= 1.01, "worst {worst} of the 5 deg grid's minimum");
}

/// Regression: where the predictor had held the joints off the map's points (a vessel's
/// azimuths drifted to -0.8 deg, leaving 0.06 N of sway unmet), the value measured there
/// replaced the price of the nearest point, 0/0, the best configuration, and the
/// electrical supervisor went to -35/0 at 7.6 W. A measurement now belongs to a point only
/// where the joints stand on it: the vessel reaches 0/0 and the least power.
#[test]
fn electrical_measurements_stay_with_their_point() {
    use rauv_allocator::{ControlledDofs, Dof};
    let vessel = shipped_robot("supply-vessel");
    let mut settings = settings(DeadZoneSearch::Exact, Objective::Electrical);
    settings.controlled_dofs = ControlledDofs::new(&[Dof::Surge, Dof::Sway, Dof::Yaw])
        .expect("three distinct degrees of freedom");
    // A grid with 0 deg on both axes (37 x 37 points over +-90 deg).
    settings.supervisor.max_map_points = 1369;
    let w = Vector6::new(4.0, 0.0, 0.0, 0.0, 0.0, 0.05);
    let dynamic = RunContext {
        mode: Mode::Dynamic,
        ..RunContext::default()
    };
    let mut allocator = Allocator::new(vessel.clone(), dynamic, settings.clone()).unwrap();
    let mut out = allocator.step(&w).unwrap().clone();
    for _ in 0..1500 {
        out = allocator.step(&w).unwrap().clone();
    }
    let power = vessel.power_sum_w(&out.forces_n).expect("tables");
    let fixed = allocate(&vessel, settings, &[0.0, 0.0], &w);
    let best = vessel.power_sum_w(&fixed.forces_n).expect("tables");
    assert!(fixed.residual_norm() <= 1e-4, "0/0 meets the demand");
    assert!(
        out.residual_norm() <= 1e-4,
        "left {} unmet",
        out.residual_norm()
    );
    assert!(
        power <= best * (1.0 + 1e-9),
        "{power} W against {best} W at 0/0"
    );
}
