//! Sequential convex programming with a trust region, from several starts.

use std::sync::atomic::{AtomicUsize, Ordering};

use rauv_allocator::{ConfigError, ControlledDofs, Settings};
use rauv_geometry::Robot;

use crate::error::OracleError;
use crate::qp::{self, Bounds};
use crate::schedule::Schedule;
use crate::settings::OracleSettings;
use crate::stage::{Priced, Stages, WRENCH};

/// A step is taken when the exact decrease is at least this fraction of the predicted one.
const ACCEPT_RATIO: f64 = 0.1;
/// The trust region grows when the exact decrease is at least this fraction of the
/// predicted one and the step reached the region's edge ...
const GROW_RATIO: f64 = 0.75;
/// ... to within this fraction of its radius.
const AT_EDGE: f64 = 0.99;
/// Factor by which the region grows or shrinks, and an extrapolated step grows.
const RESIZE: f64 = 2.0;
/// Longest extrapolation of an accepted step, in multiples of it.
const MAX_EXTRAPOLATION: f64 = 64.0;

/// A search from one start: where it is and how it went.
#[derive(Clone)]
struct Search {
    current: Priced,
    /// Trust-region radius (rad).
    radius: f64,
    report: StartReport,
}

/// An initial angle trajectory for the search.
#[derive(Clone, Debug, PartialEq)]
pub struct Start {
    /// Name in reports (e.g. `constant 45/45` or a case name).
    pub label: String,
    /// Angles, `samples x joints` (rad). Projected onto the joint box and rate limits
    /// (a forward pass) before the search.
    pub alpha_rad: Vec<f64>,
}

/// How the search went from one start.
#[derive(Clone, Debug, PartialEq)]
pub struct StartReport {
    /// The start's label.
    pub label: String,
    /// Objective of the (projected) start (N^2 s).
    pub initial_objective_n2_s: f64,
    /// Objective where the search stopped (N^2 s).
    pub objective_n2_s: f64,
    /// Iterations (QPs solved).
    pub iterations: usize,
    /// Steps rejected (the exact decrease fell short of the model's).
    pub rejected: usize,
    /// QPs Clarabel did not solve (the trust region then shrinks).
    pub qp_failures: usize,
}

/// The oracle's answer.
#[derive(Clone, Debug)]
pub struct Solution {
    /// The best schedule over all starts.
    pub best: Schedule,
    /// Index into `starts` of the start that gave it.
    pub best_start: usize,
    /// One report per start, in the order searched (grid starts first, then the extra
    /// starts).
    pub starts: Vec<StartReport>,
}

/// The mission oracle for one robot and one set of allocator weights.
#[derive(Clone, Debug)]
pub struct Oracle {
    robot: Robot,
    allocator: Settings,
    /// The sample time (s).
    dt_s: f64,
    settings: OracleSettings,
    /// Most a joint moves in one sample (rad), per joint.
    rate_step: Vec<f64>,
}

impl Oracle {
    /// An oracle for `robot` at a sample time of `dt_s` seconds, priced with the weights
    /// `W_F`, `W_B` of `allocator` (so that its objective is the allocator's, sample by
    /// sample).
    pub fn new(
        robot: Robot,
        allocator: &Settings,
        dt_s: f64,
        settings: OracleSettings,
    ) -> Result<Self, OracleError> {
        allocator.validate(dt_s)?;
        settings.validate()?;
        // Its sample problem weighs every wrench row (an allocator's rows left out would
        // need the same masking here); refused rather than priced differently.
        if allocator.controlled_dofs != ControlledDofs::ALL {
            return Err(OracleError::ReducedDofs);
        }
        // Its QP and stages weigh every thrust by the one `thrust_weight`.
        let weights = allocator.thrust_weights(&robot)?;
        if let Some(i) = weights.iter().position(|&w| w != allocator.thrust_weight) {
            return Err(OracleError::Allocator(ConfigError::ThrustWeight {
                key: format!("thrust_weights_by_name.{}", robot.mounts()[i].name()),
                reason: "the oracle takes one thrust_weight for every thruster".into(),
            }));
        }
        let rate_step = robot
            .joints()
            .iter()
            .map(|j| j.rate_max_rad_s * dt_s)
            .collect();
        Ok(Self {
            robot,
            allocator: allocator.clone(),
            dt_s,
            settings,
            rate_step,
        })
    }

    /// The robot.
    pub fn robot(&self) -> &Robot {
        &self.robot
    }

    /// The constant configurations of the start grid, `samples` long each.
    pub fn grid_starts(&self, samples: usize) -> Vec<Start> {
        let points = self.settings.start_grid_points;
        let nj = self.robot.joint_count();
        let count = points.pow(u32::try_from(nj).unwrap_or(u32::MAX));
        (0..count)
            .map(|index| {
                let mut rest = index;
                let angles: Vec<f64> = self
                    .robot
                    .joints()
                    .iter()
                    .map(|j| {
                        let t = ((rest % points) as f64 + 0.5) / points as f64;
                        rest /= points;
                        let [lo, hi] = j.span_rad();
                        lo + t * (hi - lo)
                    })
                    .collect();
                let degrees: Vec<String> = angles
                    .iter()
                    .map(|a| format!("{:.1}", a.to_degrees()))
                    .collect();
                Start {
                    label: format!("constant {}", degrees.join("/")),
                    alpha_rad: angles.repeat(samples),
                }
            })
            .collect()
    }

    /// The exact objective of holding the angles `alpha_rad` (`samples x joints`, rad) with
    /// the optimal thrusts at each sample: any such schedule that keeps the joint box and
    /// rate limits is feasible for the oracle, so its objective bounds the oracle's from
    /// above. The limits are not checked here.
    pub fn evaluate(
        &self,
        demands: &[[f64; WRENCH]],
        alpha_rad: &[f64],
    ) -> Result<Schedule, OracleError> {
        check_demands(demands)?;
        self.check_start_shape("evaluated", alpha_rad, demands.len())?;
        let mut stages = self.stages();
        let priced = stages.price(demands, alpha_rad.to_vec(), None)?;
        Ok(self.schedule(demands, priced))
    }

    /// The oracle: searches from every grid start and every `extra` start to
    /// [`OracleSettings::screening_tolerance`], then refines the
    /// [`OracleSettings::refined_starts`] best of them to [`OracleSettings::tolerance`] and
    /// keeps the best.
    pub fn solve(
        &self,
        demands: &[[f64; WRENCH]],
        extra: &[Start],
    ) -> Result<Solution, OracleError> {
        check_demands(demands)?;
        for start in extra {
            self.check_start_shape(&start.label, &start.alpha_rad, demands.len())?;
        }
        let mut starts = self.grid_starts(demands.len());
        starts.extend_from_slice(extra);
        let threads = self.settings.threads;
        let screened = parallel(threads, starts.len(), |s| {
            let mut search = self.begin(demands, &starts[s])?;
            let s = &self.settings;
            self.run(
                demands,
                &mut search,
                (s.screening_tolerance, s.screening_max_iterations),
            )?;
            Ok::<_, OracleError>(search)
        });
        let mut searches = screened.into_iter().collect::<Result<Vec<_>, _>>()?;
        let mut order: Vec<usize> = (0..searches.len()).collect();
        order.sort_by(|&a, &b| {
            let total = |s: usize| searches[s].current.total;
            total(a).total_cmp(&total(b))
        });
        order.truncate(self.settings.refined_starts);
        let refined = parallel(threads, order.len(), |r| {
            let mut search = searches[order[r]].clone();
            let s = &self.settings;
            self.run(demands, &mut search, (s.tolerance, s.max_iterations))?;
            Ok::<_, OracleError>(search)
        });
        for (&s, search) in order.iter().zip(refined) {
            searches[s] = search?;
        }
        let best_start = order
            .iter()
            .copied()
            .min_by(|&a, &b| {
                let total = |s: usize| searches[s].current.total;
                total(a).total_cmp(&total(b))
            })
            .expect("at least one start");
        let reports = searches.iter().map(|s| s.report.clone()).collect();
        let best = searches.swap_remove(best_start).current;
        Ok(Solution {
            best: self.schedule(demands, best),
            best_start,
            starts: reports,
        })
    }

    fn stages(&self) -> Stages<'_> {
        Stages::new(
            &self.robot,
            &self.allocator,
            self.settings.thrust_max_iterations,
        )
    }

    fn check_start_shape(
        &self,
        label: &str,
        alpha: &[f64],
        samples: usize,
    ) -> Result<(), OracleError> {
        let nj = self.robot.joint_count();
        let bad = |reason: String| OracleError::BadStart {
            label: label.to_string(),
            reason,
        };
        if alpha.len() != samples * nj {
            return Err(bad(format!(
                "{} angles for {samples} samples x {nj} joints",
                alpha.len()
            )));
        }
        if let Some(k) = alpha.iter().position(|a| !a.is_finite()) {
            return Err(bad(format!(
                "sample {}, joint {}: angle {} is not finite",
                k / nj,
                k % nj,
                alpha[k]
            )));
        }
        Ok(())
    }

    /// `alpha` moved onto the joint box, then forward through the rate limits: each sample
    /// as near its given angles as the previous sample allows.
    fn project(&self, mut alpha: Vec<f64>) -> Vec<f64> {
        let nj = self.robot.joint_count();
        for k in 0..alpha.len() / nj.max(1) {
            for (j, joint) in self.robot.joints().iter().enumerate() {
                let (mut lo, mut hi) = (joint.min_rad, joint.max_rad);
                if k > 0 {
                    let before = alpha[(k - 1) * nj + j];
                    lo = lo.max(before - self.rate_step[j]);
                    hi = hi.min(before + self.rate_step[j]);
                }
                let a = &mut alpha[k * nj + j];
                *a = a.clamp(lo, hi);
            }
        }
        alpha
    }

    /// The search's state at a start (projected and priced).
    fn begin(&self, demands: &[[f64; WRENCH]], start: &Start) -> Result<Search, OracleError> {
        let mut stages = self.stages();
        let current = stages.price(demands, self.project(start.alpha_rad.clone()), None)?;
        let objective = current.total * self.dt_s;
        Ok(Search {
            current,
            radius: self.settings.trust_region_deg.to_radians(),
            report: StartReport {
                label: start.label.clone(),
                initial_objective_n2_s: objective,
                objective_n2_s: objective,
                iterations: 0,
                rejected: 0,
                qp_failures: 0,
            },
        })
    }

    /// The trust-region SCP from `search` until the model predicts a decrease below
    /// `tolerance` times the objective's thrust part, the region shrinks below its minimum, or the
    /// search has run `max_iterations` in all.
    fn run(
        &self,
        demands: &[[f64; WRENCH]],
        search: &mut Search,
        (tolerance, max_iterations): (f64, usize),
    ) -> Result<(), OracleError> {
        let s = &self.settings;
        let mut stages = self.stages();
        let bounds = Bounds {
            robot: &self.robot,
            thrust_weight: self.allocator.thrust_weight,
            wrench_weights: self.allocator.wrench_weights,
            rate_step: &self.rate_step,
            min_curvature: s.min_curvature,
        };
        let (min_radius, max_radius) = (
            s.min_trust_region_deg.to_radians(),
            s.max_trust_region_deg.to_radians(),
        );
        let Search {
            current,
            radius,
            report,
        } = search;
        while self.robot.joint_count() > 0
            && report.iterations < max_iterations
            && *radius >= min_radius
        {
            report.iterations += 1;
            let Ok(step) = qp::solve(&bounds, demands, &current.alpha, &current.forces, *radius)
            else {
                report.qp_failures += 1;
                *radius /= RESIZE;
                continue;
            };
            let predicted = step.decrease;
            if predicted <= tolerance * current.effort {
                break;
            }
            let largest_move = step
                .alpha
                .iter()
                .zip(&current.alpha)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            let trial = stages.price(demands, self.project(step.alpha), Some(&current.forces))?;
            let ratio = (current.total - trial.total) / predicted;
            if ratio >= ACCEPT_RATIO {
                let before = std::mem::replace(current, trial);
                if ratio >= GROW_RATIO {
                    if largest_move >= AT_EDGE * *radius {
                        *radius = (*radius * RESIZE).min(max_radius);
                    }
                    let accepted = std::mem::replace(current, before.clone());
                    *current = self.extrapolate(&mut stages, demands, &before.alpha, accepted)?;
                }
            } else {
                report.rejected += 1;
                *radius /= RESIZE;
            }
        }
        report.objective_n2_s = current.total * self.dt_s;
        Ok(())
    }

    /// Longer steps along an accepted one, `before + t (step - before)` for `t` = 2, 4, ...
    /// up to [`MAX_EXTRAPOLATION`], while they lower the exact objective: where the
    /// objective is flatter than its quadratic model (a degenerate optimum, e.g. surge
    /// alone near the torpedo configuration), the model's steps shrink geometrically, and a
    /// pricing costs far less than a QP.
    fn extrapolate(
        &self,
        stages: &mut Stages,
        demands: &[[f64; WRENCH]],
        before: &[f64],
        mut current: Priced,
    ) -> Result<Priced, OracleError> {
        let step: Vec<f64> = current
            .alpha
            .iter()
            .zip(before)
            .map(|(a, b)| a - b)
            .collect();
        let mut factor = RESIZE;
        while factor <= MAX_EXTRAPOLATION {
            let longer = before
                .iter()
                .zip(&step)
                .map(|(b, d)| b + factor * d)
                .collect();
            let trial = stages.price(demands, self.project(longer), Some(&current.forces))?;
            if trial.total >= current.total {
                break;
            }
            current = trial;
            factor *= RESIZE;
        }
        Ok(current)
    }

    fn schedule(&self, demands: &[[f64; WRENCH]], priced: Priced) -> Schedule {
        Schedule::new(&self.robot, demands, self.dt_s, priced)
    }
}

/// `f(0..count)` on at most `threads` threads (each index on one), results in index order.
fn parallel<R: Send>(threads: usize, count: usize, f: impl Fn(usize) -> R + Sync) -> Vec<R> {
    let next = AtomicUsize::new(0);
    let mut results: Vec<Option<R>> = (0..count).map(|_| None).collect();
    std::thread::scope(|scope| {
        let workers: Vec<_> = (0..threads.clamp(1, count.max(1)))
            .map(|_| {
                scope.spawn(|| {
                    let mut done = Vec::new();
                    loop {
                        let i = next.fetch_add(1, Ordering::Relaxed);
                        if i >= count {
                            return done;
                        }
                        done.push((i, f(i)));
                    }
                })
            })
            .collect();
        for worker in workers {
            for (i, r) in worker.join().expect("an oracle thread panicked") {
                results[i] = Some(r);
            }
        }
    });
    results
        .into_iter()
        .map(|r| r.expect("every index ran"))
        .collect()
}

fn check_demands(demands: &[[f64; WRENCH]]) -> Result<(), OracleError> {
    if demands.is_empty() {
        return Err(OracleError::EmptyHorizon);
    }
    for (sample, w) in demands.iter().enumerate() {
        if let Some(component) = w.iter().position(|v| !v.is_finite()) {
            return Err(OracleError::NonFiniteDemand {
                sample,
                component,
                value: w[component],
            });
        }
    }
    Ok(())
}
