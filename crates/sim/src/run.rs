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
//!
//! A fault of the scenario (`[[faults]]`) takes effect at the first sample at or after its
//! time, in the plant and, detected at once, in the allocator: a failed thruster makes no
//! thrust whatever its PWM (a degraded one at most its scaled limits); a stuck joint stays
//! where it is, and the allocator is told that angle.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use nalgebra::Vector6;
use rauv_allocator::{Allocator, Mode, RunContext};
use rauv_plant::{disturbance_at, JointActuator, Plant};

use crate::error::SimError;
use crate::mission::{AxisSaturation, Controller};
use crate::scenario::{Case, CaseMode, FaultEvent, Mission, Scenario, Trigger};
use crate::summary::{fault_windows, CaseSummary, LegsCompleted, SampleStats, Totals};
use crate::trace::{Sample, Trace};

/// The outcome of one case.
#[derive(Clone, Debug)]
pub struct CaseResult {
    /// The case's name.
    pub name: String,
    /// The case's mode.
    pub mode: CaseMode,
    /// One sample per control sample.
    pub trace: Trace,
    /// The summary numbers.
    pub summary: CaseSummary,
    /// Wall-clock time of the run (s).
    pub wall_time_s: f64,
}

/// The thruster names of `robot` as they appear in CSV columns (`thrust_NAME_n`): letters,
/// digits and `_` (anything else becomes `_`), made unique by the thruster's number where
/// two names would read the same.
pub fn thruster_labels(robot: &rauv_geometry::Robot) -> Vec<String> {
    let clean: Vec<String> = robot
        .mounts()
        .iter()
        .map(|m| {
            m.name()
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
    let robot = &scenario.robot;
    let dt = scenario.timing.dt_s;
    let steps = scenario.steps();
    let m = robot.thruster_count();
    let fail = |time_s: f64, message: String| SimError::Run {
        case: case.name.clone(),
        time_s,
        message,
    };
    let settings = case.settings(&scenario.allocator);
    let run = RunContext::new(allocator_mode(case.mode), dt);
    let mut allocator =
        Allocator::new(robot.clone(), run, settings).map_err(|e| fail(0.0, e.to_string()))?;
    allocator
        .reset(&case.alpha_rad)
        .map_err(|e| fail(0.0, e.to_string()))?;
    let mut joints = JointActuator::from_joints(robot.joints(), &case.alpha_rad)
        .map_err(|e| fail(0.0, e.to_string()))?;
    let initial = scenario.initial;
    let mut plant =
        Plant::new(scenario.plant.clone(), initial).map_err(|e| fail(0.0, e.to_string()))?;
    let mut controller = Controller::new(&scenario.mission, &scenario.control, &initial, dt)
        .map_err(|e| fail(0.0, e.to_string()))?;

    let mut trace = Trace::with_capacity(thruster_labels(robot), robot.joint_count(), steps);
    let mut thrust = vec![0.0; m];
    let mut pwm_us = vec![0.0; m];
    let mut saturated: AxisSaturation = [false; 6];
    let mut schedule_target: Option<usize> = None;
    let aw = &scenario.anti_windup;
    let substep = dt / scenario.timing.plant_substeps as f64;
    let (mut energy, mut wh, mut legs_done) = (0.0, 0.0, 0);
    let mut summary = CaseSummary::builder(scenario.metrics.settle_s, allocator.alpha_rad());
    // The plant's thrust limits per thruster (a fault changes them) and the faults applied.
    let models = robot.thruster_models();
    let mut thrust_box: Vec<[f64; 2]> = models
        .iter()
        .map(|t| [t.min_thrust_n(), t.max_thrust_n()])
        .collect();
    let mut faults_done = 0;

    for k in 0..steps {
        let time_s = k as f64 * dt;
        for fault in scenario.faults[faults_done..]
            .iter()
            .take_while(|f| f.time_s <= time_s)
        {
            match fault.event {
                FaultEvent::Thruster { index, health } => {
                    thrust_box[index] = health.thrust_box_n(robot.thruster_model(index));
                    allocator.set_thruster_health(index, health)
                }
                FaultEvent::JointStuck { index } => {
                    joints.stick(index);
                    allocator.set_joint_stuck(index, joints.angles()[index])
                }
            }
            .map_err(|e| fail(time_s, format!("{}: {e}", fault.label)))?;
            faults_done += 1;
        }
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
        let wrench_desired =
            command.wrench + disturbance_at(&scenario.controller_disturbances, time_s);
        let alloc = allocator
            .step(&wrench_desired)
            .map_err(|e| fail(time_s, e.to_string()))?;
        // The scenario refuses a thruster without a table (no PWM); were there one, it would
        // make its commanded thrust exactly, and log a NaN PWM.
        for i in 0..m {
            let pwm = alloc.pwm_us[i];
            pwm_us[i] = pwm.unwrap_or(f64::NAN);
            let made = pwm.and_then(|pwm| models[i].thrust_n(pwm));
            let [lo, hi] = thrust_box[i];
            thrust[i] = made.unwrap_or(alloc.forces_n[i]).clamp(lo, hi);
        }
        for (axis, (flag, r)) in saturated.iter_mut().zip(alloc.residual.iter()).enumerate() {
            let threshold = if axis < 3 { aw.force_n } else { aw.torque_n_m };
            *flag = r.abs() > threshold;
        }
        let force_sq: f64 = alloc.forces_n.iter().map(|f| f * f).sum();
        energy += force_sq * dt;
        // (Every thruster has a table: the scenario checks it.)
        let power = robot.power_sum_w(&thrust).unwrap_or(0.0);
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

        let sample = Sample {
            t_s: time_s,
            position_ned_m: state.position_ned_m,
            attitude: state.attitude,
            euler_deg: state.euler_zyx_rad().map(f64::to_degrees).into(),
            velocity_body_m_s: state.velocity_body_m_s,
            omega_body_rad_s: state.omega_body_rad_s,
            reference_ned_m: command.reference_ned_m,
            omega_ref_rad_s: command.omega_ref_rad_s,
            error_m: command.error_m,
            wrench_desired,
            residual: alloc.residual,
            saturated: any_saturated,
            leg: command.leg,
            power_w: power,
            energy_criterion_n2_s: energy,
            electrical_energy_wh: wh,
        };
        trace.push(
            sample,
            &alloc.forces_n,
            &pwm_us,
            &alloc.alpha_rad,
            joints.angles(),
        );

        for sub in 0..scenario.timing.plant_substeps {
            joints
                .follow(&alloc.alpha_rad, substep)
                .map_err(|e| fail(time_s, e.to_string()))?;
            let mut wrench = Vector6::zeros();
            for (i, &t) in thrust.iter().enumerate() {
                wrench += robot.column(i, joints.angles()).column * t;
            }
            let t_sub = time_s + sub as f64 * substep;
            let wrench = wrench + disturbance_at(&scenario.disturbances, t_sub);
            plant
                .step(&wrench, substep)
                .map_err(|e| fail(t_sub, e.to_string()))?;
        }
        progress.store(k + 1, Ordering::Relaxed);
    }
    let mut summary = summary.finish(Totals {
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
    let labels: Vec<(f64, String)> = scenario
        .faults
        .iter()
        .map(|f| (f.time_s, f.label.clone()))
        .collect();
    summary.faults = fault_windows(trace.samples(), &labels);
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
        trace,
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
            for (k, result) in worker.join().expect("a worker thread panicked") {
                results[k] = Some(result);
            }
        }
    });
    results
        .into_iter()
        .map(|r| r.expect("every task ran"))
        .collect()
}
