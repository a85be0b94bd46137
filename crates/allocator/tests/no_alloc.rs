//! `Allocator::step` (and `reset`, `set_target_angles`, the error path) allocate no heap
//! memory, in every mode: counted by a global allocator that wraps the system one.

mod common;

use nalgebra::Vector6;
use rauv_allocator::{Allocator, DeadZoneSearch, Mode, Objective, RunContext, Settings};

#[global_allocator]
static ALLOCATOR: rauv_testkit::CountingAllocator = rauv_testkit::CountingAllocator;

/// Wrenches that exercise saturation, the slack, dead-zone pinning and convexification.
fn wrenches() -> Vec<Vector6<f64>> {
    vec![
        Vector6::new(20.0, 0.0, 3.0, 0.0, 0.0, 0.5),
        Vector6::new(-10.0, 5.0, 8.0, 0.3, 0.5, 0.2),
        Vector6::new(0.0, 20.0, 0.0, 0.0, 0.0, 0.0),
        Vector6::new(400.0, -100.0, 50.0, 10.0, -10.0, 5.0),
        Vector6::new(0.1, 0.0, 0.05, 0.0, 0.0, 0.0),
        Vector6::zeros(),
    ]
}

/// The modes that take `objective` and `search` ([`Settings::check_mode`]).
fn modes_taking(objective: Objective, search: DeadZoneSearch) -> impl Iterator<Item = Mode> {
    let settings = Settings {
        objective,
        dead_zone_search: search,
        ..Settings::default()
    };
    Mode::ALL
        .into_iter()
        .filter(move |&mode| settings.check_mode(mode).is_ok())
}

/// An allocator for `robot` in `mode` after one warm-up step on the first wrench times
/// `scale`, so that warm-up stays out of the count.
fn warm_allocator(robot: &rauv_geometry::Robot, mode: Mode, scale: f64) -> Allocator {
    searching_allocator(robot, mode, DeadZoneSearch::default(), scale)
}

/// [`warm_allocator`] with the dead-zone search `search`.
fn searching_allocator(
    robot: &rauv_geometry::Robot,
    mode: Mode,
    search: DeadZoneSearch,
    scale: f64,
) -> Allocator {
    let run = RunContext {
        mode,
        ..RunContext::default()
    };
    let settings = Settings {
        dead_zone_search: search,
        ..Settings::default()
    };
    let mut allocator = Allocator::new(robot.clone(), run, settings).unwrap();
    allocator.step(&(wrenches()[0] * scale)).unwrap();
    allocator
}

#[test]
fn steps_allocate_nothing_in_any_mode() {
    assert!(rauv_testkit::counter_works());
    let robot = common::karst();
    for mode in Mode::ALL {
        let mut allocator = warm_allocator(&robot, mode, 1.0);
        let ws = wrenches();
        let bad = Vector6::new(f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0);
        let (mid, top) = ([1.2, 1.3], [1.5, 1.5]);

        // Samples that took the supervisor's paths: a move, travel, the travel price cap.
        let mut supervised = [0usize; 3];
        let (count, ()) = rauv_testkit::allocations_during(|| {
            for k in 0..300 {
                // Held for 30 samples each, so that the supervisor's window fills and moves.
                let w = ws[(k / 30) % ws.len()] * (1.0 + 0.01 * (k as f64).sin());
                let out = allocator.step(&w).unwrap();
                std::hint::black_box(out.energy);
                for (n, flag) in supervised.iter_mut().zip([
                    out.status.target_moved,
                    out.status.travelling,
                    out.status.price_capped,
                ]) {
                    *n += usize::from(flag);
                }
                if k == 100 {
                    allocator.reset(&mid).unwrap();
                }
                if k == 200 {
                    allocator.set_target_angles(&top).unwrap();
                }
                if k % 50 == 0 {
                    assert!(allocator.step(&bad).is_err());
                }
            }
        });
        assert_eq!(count, 0, "mode {mode} allocated");
        if mode == Mode::Dynamic {
            assert!(
                supervised.iter().all(|&n| n > 0),
                "moves, travelling and capped samples: {supervised:?}"
            );
        }
    }
}

/// A modular robot large enough for the corrector's and the predictor's low-rank paths (in
/// the main, pinned and supervisor correctors alike): no step allocates in any mode.
#[test]
fn low_rank_steps_allocate_nothing_in_any_mode() {
    use rauv_allocator::corrector::{CorrectorPath, LOW_RANK_MIN_THRUSTERS};
    use rauv_allocator::predictor::PredictorPath;
    let n = 2 * LOW_RANK_MIN_THRUSTERS;
    // Both solvers' low-rank paths are the ones exercised.
    assert_eq!(CorrectorPath::for_size(n), CorrectorPath::LowRank);
    assert_eq!(PredictorPath::for_size(n, 4), PredictorPath::LowRank);
    let robot = rauv_geometry::ModularSpec::new(n, 4)
        .build(common::karst().thruster_model(0).clone())
        .expect("modular robot builds");
    // Karst's demands scaled to the robot's size, so that thrusters still saturate.
    let scale = n as f64 / 7.0;
    for mode in Mode::ALL {
        let mut allocator = warm_allocator(&robot, mode, scale);
        let ws = wrenches();
        let (count, ()) = rauv_testkit::allocations_during(|| {
            for k in 0..60 {
                let w = ws[(k / 10) % ws.len()] * scale * (1.0 + 0.01 * (k as f64).sin());
                std::hint::black_box(allocator.step(&w).unwrap().energy);
            }
        });
        assert_eq!(count, 0, "mode {mode} allocated on {n} thrusters");
    }
}

/// The thruster-level cost's paths allocate nothing either: the exact dead-zone search
/// (with a node cap that stops it), the electrical objective with either search.
#[test]
fn thrust_cost_paths_allocate_nothing() {
    assert!(rauv_testkit::counter_works());
    let robot = common::karst();
    let variants = [
        (DeadZoneSearch::Exact, Objective::Effort, 200),
        (DeadZoneSearch::Exact, Objective::Effort, 3),
        (DeadZoneSearch::Exact, Objective::Electrical, 200),
        (DeadZoneSearch::Candidates, Objective::Electrical, 200),
    ];
    for mode in [Mode::Fixed, Mode::Dynamic] {
        for (search, objective, max_nodes) in variants {
            let settings = Settings {
                dead_zone_search: search,
                objective,
                dead_zone_max_nodes: max_nodes,
                ..Settings::default()
            };
            let run = RunContext {
                mode,
                ..RunContext::default()
            };
            let mut allocator = Allocator::new(robot.clone(), run, settings).unwrap();
            allocator.reset(&[1.2, 1.2]).unwrap();
            allocator.step(&wrenches()[0]).unwrap(); // warm-up
            let (mut searched, mut capped) = (0, 0);
            let (count, ()) = rauv_testkit::allocations_during(|| {
                for k in 0..60 {
                    let phase = k as f64;
                    let w = Vector6::new(
                        phase.sin(),
                        0.5 * (0.7 * phase).cos(),
                        0.8 * (1.3 * phase).sin(),
                        0.05 * phase.cos(),
                        0.1 * (0.4 * phase).sin(),
                        0.05,
                    );
                    let out = allocator.step(&w).unwrap();
                    searched += usize::from(out.status.dead_zone_nodes > 0);
                    capped += usize::from(out.status.node_limit_hit);
                }
            });
            let label = format!("{mode} {search} {objective} cap {max_nodes}");
            assert_eq!(count, 0, "{label} allocated");
            if search == DeadZoneSearch::Exact {
                assert!(searched > 10, "{label}: {searched} samples searched");
            }
            if max_nodes == 3 {
                assert!(capped > 0, "{label}: the cap never stopped a search");
            }
        }
    }
}

/// The electrical objective's configuration passes allocate nothing: demands held long
/// enough for the regime to settle, a pass to price the map and the held value to be
/// measured, in every mode; on a robot without joints there is nothing to price (and
/// nothing to fail).
#[test]
fn electrical_configuration_passes_allocate_nothing() {
    let settings = Settings {
        dead_zone_search: DeadZoneSearch::Exact,
        objective: Objective::Electrical,
        ..Settings::default()
    };
    let Work { priced, .. } = held_steps_allocate_nothing(&common::karst(), &settings, 1800, 450);
    // A pass prices the whole map (100 points on karst) per regime that holds.
    assert!(priced >= 200, "{priced} configurations priced");
    let jointless = common::shipped_robot("bluerov2-heavy");
    let Work { priced, .. } = held_steps_allocate_nothing(&jointless, &settings, 1800, 450);
    assert_eq!(priced, 0, "configurations priced without joints");
}

/// Every fault state allocates nothing, nor do the calls that set it: a failed, a
/// degraded and a repaired thruster, a stuck and a freed joint, measured angles; in every
/// mode, with both dead-zone searches (the exact one branches within a degraded box), on
/// karst and on a robot large enough for the low-rank paths (candidates only: the exact
/// search of 64 thrusters is not a real-time path).
#[test]
fn fault_states_allocate_nothing() {
    use rauv_allocator::corrector::LOW_RANK_MIN_THRUSTERS;
    use rauv_allocator::Health;
    assert!(rauv_testkit::counter_works());
    let n = 2 * LOW_RANK_MIN_THRUSTERS;
    let modular = rauv_geometry::ModularSpec::new(n, 4)
        .build(common::karst().thruster_model(0).clone())
        .expect("modular robot builds");
    let degraded = Health::Degraded { max_fraction: 0.3 };
    let variants = [
        (common::karst(), 1.0, DeadZoneSearch::Candidates),
        (common::karst(), 1.0, DeadZoneSearch::Exact),
        (modular, n as f64 / 7.0, DeadZoneSearch::Candidates),
    ];
    for (robot, scale, search) in variants {
        for mode in modes_taking(Objective::Effort, search) {
            let settings = Settings {
                dead_zone_search: search,
                ..Settings::default()
            };
            let run = RunContext {
                mode,
                ..RunContext::default()
            };
            let mut allocator = Allocator::new(robot.clone(), run, settings).unwrap();
            allocator.step(&(wrenches()[0] * scale)).unwrap(); // warm-up
            let ws = wrenches();
            let mut out_samples = 0;
            let (count, ()) = rauv_testkit::allocations_during(|| {
                for k in 0..240 {
                    match k {
                        20 => allocator.set_thruster_health(1, Health::Failed).unwrap(),
                        60 => allocator.set_thruster_health(4, degraded).unwrap(),
                        100 => allocator.set_joint_stuck(1, 1.1).unwrap(),
                        160 => allocator.free_joint(1).unwrap(),
                        200 => allocator.set_thruster_health(1, Health::Healthy).unwrap(),
                        _ => {}
                    }
                    let w = ws[(k / 20) % ws.len()] * scale * (1.0 + 0.01 * (k as f64).sin());
                    let out = if (120..180).contains(&k) {
                        let measured = [0.9 + 0.002 * k as f64, 1.0, 1.0, 1.0];
                        let measured = &measured[..robot.joint_count()];
                        allocator.step_measured(&w, measured).unwrap()
                    } else {
                        allocator.step(&w).unwrap()
                    };
                    out_samples += usize::from(out.status.thrusters_out > 0);
                    std::hint::black_box(out.energy);
                }
            });
            let label = format!(
                "{} thrusters, mode {mode}, {search} search",
                robot.thruster_count()
            );
            assert_eq!(count, 0, "{label} allocated");
            assert_eq!(out_samples, 180, "{label}: samples with a thruster out");
        }
    }
}

/// With fewer degrees of freedom (the supply vessel allocating surge, sway and yaw), in
/// every mode: the rows left out cost no allocation either.
#[test]
fn reduced_dofs_allocate_nothing() {
    let robot = common::shipped_robot("supply-vessel");
    let settings = Settings {
        controlled_dofs: rauv_allocator::ControlledDofs::new(&[
            rauv_allocator::Dof::Surge,
            rauv_allocator::Dof::Sway,
            rauv_allocator::Dof::Yaw,
        ])
        .unwrap(),
        ..Settings::default()
    };
    let Work { moves, .. } = held_steps_allocate_nothing(&robot, &settings, 300, 30);
    assert!(moves > 0, "the supervisor moved the target");
}

/// A robot whose thrusters have limits only, each its own range and dead zone (karst's
/// geometry): no step allocates in any mode, with either dead-zone search.
#[test]
fn limits_only_thrusters_allocate_nothing() {
    use rauv_geometry::{DeadZone, Robot, ThrusterModel};
    assert!(rauv_testkit::counter_works());
    let karst = common::karst();
    let models = (0..karst.thruster_count())
        .map(|i| {
            let rounding = [DeadZone::RoundToMin, DeadZone::RoundToZero][i % 2];
            let (min, max) = (-30.0 - i as f64, 35.0 + 2.0 * i as f64);
            ThrusterModel::limits_with_dead_zone(min, max, [-0.5, 0.4], rounding).unwrap()
        })
        .collect();
    let (joints, mounts) = (karst.joints().to_vec(), karst.mounts().to_vec());
    let robot = Robot::new("karst-limits", joints, mounts, models).unwrap();
    for search in [DeadZoneSearch::Candidates, DeadZoneSearch::Exact] {
        for mode in modes_taking(Objective::Effort, search) {
            let mut allocator = searching_allocator(&robot, mode, search, 1.0);
            let ws = wrenches();
            let (count, ()) = rauv_testkit::allocations_during(|| {
                for k in 0..60 {
                    let w = ws[(k / 10) % ws.len()] * (1.0 + 0.01 * (k as f64).sin());
                    let out = allocator.step(&w).unwrap();
                    std::hint::black_box(out.pwm_us[0]);
                }
            });
            assert_eq!(count, 0, "mode {mode}, {search} allocated");
        }
    }
}

/// The basin search allocates nothing: demands held long enough for searches to run and
/// decide (and, on karst, whose seven thrusters are redundant, to hold at a search's end),
/// on karst and on the three-joint tilt3 (27 starts each).
#[test]
fn basin_searches_allocate_nothing() {
    let settings = Settings::default();
    for robot in [common::karst(), common::tilt3()] {
        let work = held_steps_allocate_nothing(&robot, &settings, 1800, 450);
        // Four regimes held for 45 s, each searched from 25 or 27 starts.
        let Work {
            search_steps,
            search_moves,
            held_at_search_end,
            ..
        } = work;
        assert!(search_steps >= 400, "{search_steps} local steps searched");
        assert!(search_moves >= 1, "{}: no search moved", robot.name());
        if robot.thruster_count() > 6 {
            assert!(
                held_at_search_end >= 1,
                "karst never held at a search's end"
            );
        }
    }
}

/// Uneven thrust weights (the predictor's change of variables in use), in every mode.
#[test]
fn uneven_thrust_weights_allocate_nothing() {
    let robot = common::karst();
    let settings = Settings {
        thrust_weights_by_name: [("1", 3.0), ("4", 0.5)]
            .iter()
            .map(|&(n, w)| (n.to_string(), w))
            .collect(),
        ..Settings::default()
    };
    held_steps_allocate_nothing(&robot, &settings, 120, 20);
}

/// What the supervisor did over [`held_steps_allocate_nothing`]'s steps, in every mode.
#[derive(Default)]
struct Work {
    /// Samples in which it moved its target.
    moves: usize,
    /// Configurations its electrical passes priced.
    priced: usize,
    /// Local steps of its basin search.
    search_steps: usize,
    /// Samples in which a basin search moved the target, and samples after such a move in
    /// the same held demand with the joints held there.
    search_moves: usize,
    held_at_search_end: usize,
}

/// In every mode, after one warm-up step: `steps` steps holding each of [`wrenches`] for
/// `hold` samples allocate nothing.
fn held_steps_allocate_nothing(
    robot: &rauv_geometry::Robot,
    settings: &Settings,
    steps: usize,
    hold: usize,
) -> Work {
    let mut work = Work::default();
    for mode in modes_taking(settings.objective, settings.dead_zone_search) {
        let run = RunContext {
            mode,
            ..RunContext::default()
        };
        let mut allocator = Allocator::new(robot.clone(), run, settings.clone()).unwrap();
        allocator.step(&wrenches()[0]).unwrap();
        let ws = wrenches();
        let mut searched_in = None;
        let (count, ()) = rauv_testkit::allocations_during(|| {
            for k in 0..steps {
                let out = allocator.step(&ws[(k / hold) % ws.len()]).unwrap();
                let status = &out.status;
                work.moves += usize::from(status.target_moved);
                work.priced += status.configurations_priced;
                work.search_steps += status.search_steps;
                if status.target_moved && status.search_steps > 0 {
                    work.search_moves += 1;
                    searched_in = Some(k / hold);
                } else if searched_in == Some(k / hold) && status.joints_held {
                    work.held_at_search_end += 1;
                }
            }
        });
        assert_eq!(count, 0, "mode {mode} allocated");
    }
    work
}
