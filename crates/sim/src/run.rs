//! The closed loop of one case, and the parallel run of a scenario's cases.
//!
//! Per control sample `k` (time `t = k dt`):
//! 1. the mission controller turns the measured state into a desired wrench `w_d`, with
//!    the previous sample's saturation for the PIDs' anti-windup;
//! 2. pulses of `controller_disturbances` are added to `w_d`; the allocator gives angles `alpha_cmd`, thrusts `F` and PWM (a `scheduled` case first
//!    moves the allocator's target angles);
//! 3. the plant sees the thruster through its PWM: `T_i = thrust(pwm_i)`;
//! 4. over the sample, in `plant_substeps` RK4 steps, the joints move toward `alpha_cmd`
//!    within their rate limit and the plant gets `A(alpha_reached) T + disturbance(t)`.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use nalgebra::{UnitQuaternion, Vector3, Vector6};
use rauv_allocator::{Allocator, Mode};
use rauv_plant::{disturbance_at, JointActuator, Plant, State};

use crate::error::SimError;
use crate::log::{Log, RowWriter};
use crate::mission::{AxisSaturation, Controller};
use crate::scenario::{Case, CaseMode, Mission, Scenario, Trigger};
use crate::summary::{CaseSummary, LegsCompleted, SampleStats, Totals};

/// The outcome of one case.
#[derive(Clone, Debug)]
pub struct CaseResult {
    /// The case's name.
    pub name: String,
    /// The case's mode.
    pub mode: CaseMode,
    /// One row per control sample (see [`log_columns`]).
    pub log: Log,
    /// The summary numbers.
    pub summary: CaseSummary,
    /// Wall-clock time of the run (s).
    pub wall_time_s: f64,
}

/// The log's columns of the desired wrench `w_d` (Fx, Fy, Fz in N, Tx, Ty, Tz in N m).
pub const DEMAND_COLUMNS: [&str; 6] = [
    "fx_d_n", "fy_d_n", "fz_d_n", "tx_d_n_m", "ty_d_n_m", "tz_d_n_m",
];
/// The log's columns of the unmet demand `w_d - A(alpha) F`, in the same order.
pub const RESIDUAL_COLUMNS: [&str; 6] = [
    "fx_res_n",
    "fy_res_n",
    "fz_res_n",
    "tx_res_n_m",
    "ty_res_n_m",
    "tz_res_n_m",
];

/// The thruster names of `robot` as they appear in log columns (`thrust_NAME_n`): letters,
/// digits and `_` (anything else becomes `_`), made unique by the thruster's number where
/// two names would read the same.
pub fn thruster_labels(robot: &rauv_geometry::Robot) -> Vec<String> {
    let clean: Vec<String> = robot
        .mounts
        .iter()
        .map(|m| {
            m.name
                .chars()
                .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
                .collect()
        })
        .collect();
    clean
        .iter()
        .enumerate()
        .map(|(i, c)| {
            if clean.iter().filter(|o| *o == c).count() > 1 || c.is_empty() {
                format!("{c}{}", i + 1)
            } else {
                c.clone()
            }
        })
        .collect()
}

/// Names of the log's columns for `robot` (thrust and PWM columns named after its
/// thrusters, see [`thruster_labels`]).
pub fn log_columns(robot: &rauv_geometry::Robot) -> Vec<String> {
    let thrusters = thruster_labels(robot);
    let joints = robot.joint_count();
    let mut names: Vec<String> = [
        "t_s",
        "x_m",
        "y_m",
        "z_m",
        "qw",
        "qx",
        "qy",
        "qz",
        "roll_deg",
        "pitch_deg",
        "yaw_deg",
        "u_m_s",
        "v_m_s",
        "w_m_s",
        "p_rad_s",
        "q_rad_s",
        "r_rad_s",
        "x_ref_m",
        "y_ref_m",
        "z_ref_m",
        "p_ref_rad_s",
        "q_ref_rad_s",
        "r_ref_rad_s",
        "error_m",
    ]
    .iter()
    .chain(&DEMAND_COLUMNS)
    .chain(&RESIDUAL_COLUMNS)
    .map(|s| s.to_string())
    .collect();
    names.extend(thrusters.iter().map(|t| format!("thrust_{t}_n")));
    names.extend(thrusters.iter().map(|t| format!("pwm_{t}_us")));
    for j in 1..=joints {
        names.push(format!("alpha_cmd_{j}_deg"));
    }
    for j in 1..=joints {
        names.push(format!("alpha_{j}_deg"));
    }
    names.extend(
        [
            "saturated",
            "leg",
            "power_w",
            "energy_criterion_n2_s",
            "electrical_energy_wh",
        ]
        .map(String::from),
    );
    names
}

/// The initial plant state of a scenario.
pub fn initial_state(scenario: &Scenario) -> State {
    let init = &scenario.file.initial;
    let [roll, pitch, yaw] = init.euler_deg.map(f64::to_radians);
    State {
        position_ned_m: Vector3::from(init.position_ned_m),
        attitude: UnitQuaternion::from_euler_angles(roll, pitch, yaw),
        velocity_body_m_s: Vector3::from(init.velocity_body_m_s),
        omega_body_rad_s: Vector3::from(init.omega_body_rad_s),
    }
}

/// The allocator mode that runs a case.
pub fn allocator_mode(mode: CaseMode) -> Mode {
    match mode {
        CaseMode::Fixed | CaseMode::Scheduled => Mode::Fixed,
        CaseMode::Dynamic => Mode::Dynamic,
        CaseMode::Local => Mode::Local,
        CaseMode::Pinv => Mode::Pinv,
        CaseMode::Converged => Mode::Converged,
    }
}

/// Runs one case; `progress` counts the samples done (for a progress display).
pub fn run_case(
    scenario: &Scenario,
    case: &Case,
    progress: &AtomicUsize,
) -> Result<CaseResult, SimError> {
    let started = Instant::now();
    let file = &scenario.file;
    let robot = &scenario.robot;
    let dt = file.dt_s;
    let steps = scenario.steps();
    let m = robot.thruster_count();
    let fail = |time_s: f64, message: String| SimError::Run {
        case: case.name.clone(),
        time_s,
        message,
    };
    let mut settings = scenario.allocator.clone();
    settings.mode = allocator_mode(case.mode);
    settings.objective = case.objective.unwrap_or(settings.objective);
    settings.dead_zone_search = case.dead_zone_search.unwrap_or(settings.dead_zone_search);
    let mut allocator =
        Allocator::new(robot.clone(), settings).map_err(|e| fail(0.0, e.to_string()))?;
    allocator
        .reset(&case.alpha_rad)
        .map_err(|e| fail(0.0, e.to_string()))?;
    let mut joints = JointActuator::from_joints(&robot.joints, &case.alpha_rad)
        .map_err(|e| fail(0.0, e.to_string()))?;
    let initial = initial_state(scenario);
    let mut plant =
        Plant::new(file.plant.clone(), initial).map_err(|e| fail(0.0, e.to_string()))?;
    let mut controller = Controller::new(&scenario.mission, &file.control, &initial, dt)
        .map_err(|e| fail(0.0, e.to_string()))?;

    let names = log_columns(robot);
    let mut row = vec![0.0; names.len()];
    let mut log = Log::with_capacity(names, steps);
    let mut thrust = vec![0.0; m];
    let mut saturated: AxisSaturation = [false; 6];
    let mut schedule_target: Option<usize> = None;
    let aw = &file.anti_windup;
    let substep = dt / file.plant_substeps as f64;
    let (mut energy, mut wh, mut legs_done) = (0.0, 0.0, 0);
    let mut summary = CaseSummary::builder(file.metrics.settle_s, allocator.alpha_rad());

    for k in 0..steps {
        let time_s = k as f64 * dt;
        let state = *plant.state();
        let command = controller
            .update(&state, &saturated)
            .map_err(|e| fail(time_s, e.to_string()))?;
        legs_done = command.legs_done;
        if case.mode == CaseMode::Scheduled {
            let active = case
                .schedule
                .iter()
                .rposition(|(trigger, _)| match trigger {
                    Trigger::Time(t) => time_s >= *t,
                    Trigger::Leg(leg) => command.leg >= *leg,
                });
            if active.is_some() && active != schedule_target {
                let target = &case.schedule[active.unwrap_or_default()].1;
                allocator
                    .set_target_angles(target)
                    .map_err(|e| fail(time_s, e.to_string()))?;
                schedule_target = active;
            }
        }
        let wrench_desired = command.wrench + disturbance_at(&file.controller_disturbances, time_s);
        let alloc = allocator
            .step(&wrench_desired)
            .map_err(|e| fail(time_s, e.to_string()))?;
        for (t, &pwm) in thrust.iter_mut().zip(&alloc.pwm_us) {
            *t = robot.thruster.thrust_n(pwm);
        }
        for (axis, (flag, r)) in saturated.iter_mut().zip(alloc.residual.iter()).enumerate() {
            let threshold = if axis < 3 { aw.force_n } else { aw.torque_n_m };
            *flag = r.abs() > threshold;
        }
        let force_sq: f64 = alloc.forces_n.iter().map(|f| f * f).sum();
        energy += force_sq * dt;
        let power = robot.thruster.power_sum_w(&thrust);
        wh += power * dt / 3600.0;
        let any_saturated = alloc.saturated.iter().any(|s| *s);
        summary.add(SampleStats {
            time_s,
            error_m: command.error_m,
            residual_force_n: alloc.residual.fixed_rows::<3>(0).norm(),
            residual_torque_n_m: alloc.residual.fixed_rows::<3>(3).norm(),
            saturated: any_saturated,
        });
        summary.add_angles(&alloc.alpha_rad);

        let p = state.position_ned_m;
        let q = state.attitude.quaternion();
        let euler = state.euler_zyx_rad().map(f64::to_degrees);
        let (v, w) = (state.velocity_body_m_s, state.omega_body_rad_s);
        let mut writer = RowWriter::new(&mut row);
        writer
            .put(&[time_s, p.x, p.y, p.z, q.w, q.i, q.j, q.k])
            .put(euler.as_slice())
            .put(v.as_slice())
            .put(w.as_slice())
            .put(command.reference_ned_m.as_slice())
            .put(command.omega_ref_rad_s.as_slice())
            .put(&[command.error_m])
            .put(wrench_desired.as_slice())
            .put(alloc.residual.as_slice())
            .put(&alloc.forces_n)
            .put(&alloc.pwm_us);
        for a in &alloc.alpha_rad {
            writer.put(&[a.to_degrees()]);
        }
        for a in joints.angles() {
            writer.put(&[a.to_degrees()]);
        }
        writer.put(&[
            f64::from(u8::from(any_saturated)),
            command.leg as f64,
            power,
            energy,
            wh,
        ]);
        log.push_row(&row);

        for sub in 0..file.plant_substeps {
            joints
                .follow(&alloc.alpha_rad, substep)
                .map_err(|e| fail(time_s, e.to_string()))?;
            let mut wrench = Vector6::zeros();
            for (i, &t) in thrust.iter().enumerate() {
                wrench += robot.column(i, joints.angles()).column * t;
            }
            let t_sub = time_s + sub as f64 * substep;
            let wrench = wrench + disturbance_at(&file.disturbances, t_sub);
            plant
                .step(&wrench, substep)
                .map_err(|e| fail(t_sub, e.to_string()))?;
        }
        progress.store(k + 1, Ordering::Relaxed);
    }
    let summary = summary.finish(Totals {
        name: case.name.clone(),
        energy_criterion_n2_s: energy,
        electrical_energy_wh: wh,
        final_alpha_deg: joints.angles().iter().map(|a| a.to_degrees()).collect(),
        legs: match &scenario.mission {
            Mission::Legs(legs) => Some(LegsCompleted {
                completed: legs_done,
                total: legs.legs.len(),
            }),
            _ => None,
        },
        steps,
    });
    if let Some((key, value)) = summary.non_finite() {
        return Err(fail(
            steps as f64 * dt,
            format!("the run's `{key}` is {value}: the simulation diverged"),
        ));
    }
    Ok(CaseResult {
        name: case.name.clone(),
        mode: case.mode,
        summary,
        log,
        wall_time_s: started.elapsed().as_secs_f64(),
    })
}

/// Runs every case of the scenario, at most `threads` at a time (each case on one thread).
/// `progress[c]` counts the samples done by case `c`; results come in case order.
///
/// # Panics
/// If `progress` does not hold one counter per case, or a simulation thread panics.
pub fn run_cases(
    scenario: &Scenario,
    threads: usize,
    progress: &[AtomicUsize],
) -> Vec<Result<CaseResult, SimError>> {
    assert_eq!(progress.len(), scenario.cases.len(), "one counter per case");
    let indices: Vec<usize> = (0..scenario.cases.len()).collect();
    parallel_map(&indices, threads, |&c| {
        run_case(scenario, &scenario.cases[c], &progress[c])
    })
}

/// `f` of every task, at most `threads` tasks at a time (one per thread, taken in order as
/// threads free up); results in task order.
///
/// # Panics
/// If a thread panics.
pub fn parallel_map<T: Sync, R: Send>(
    tasks: &[T],
    threads: usize,
    f: impl Fn(&T) -> R + Sync,
) -> Vec<R> {
    let next = AtomicUsize::new(0);
    let mut results: Vec<Option<R>> = (0..tasks.len()).map(|_| None).collect();
    std::thread::scope(|scope| {
        let workers: Vec<_> = (0..threads.clamp(1, tasks.len().max(1)))
            .map(|_| {
                scope.spawn(|| {
                    let mut done = Vec::new();
                    loop {
                        let k = next.fetch_add(1, Ordering::Relaxed);
                        let Some(task) = tasks.get(k) else {
                            return done;
                        };
                        done.push((k, f(task)));
                    }
                })
            })
            .collect();
        for worker in workers {
            for (k, result) in worker.join().expect("a simulation thread panicked") {
                results[k] = Some(result);
            }
        }
    });
    results
        .into_iter()
        .map(|r| r.expect("every task ran"))
        .collect()
}
