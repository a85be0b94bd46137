//! The basin search of `dynamic` mode: the paper's local scheme run from spread starts.
//!
//! The supervisor's map prices a configuration by a bound that ignores the thrust limits
//! and where a basin's optimum lies between grid points; it sends the joints to the basin
//! it prices best, and held there the predictor finds that basin's optimum, which need not
//! be the best one (on a robot whose thrusters must tilt to make most wrenches, held
//! demands settled within 1 % of the best configuration in 28 % of the cases). Which basin
//! is best is found by running the basins: once a regime has held for `demand_window_s`, a
//! shadow allocator in `local` mode runs the window's mean demand from the centre of each
//! cell of an equal grid over the joint box (at most `search_starts` cells),
//! `search_steps_per_sample` local steps per sample, each start until its joints move less
//! than `search_settled_fraction` of their rate limit in a step or for as many steps as
//! they take to cross their range at the rate limit. A start's end is valued by eq. (15)'s objective at the
//! corrector's thrusts there (before the dead zone: the cost the predictor descends, so
//! that the predictor settles where the search ended). With every start run, the current
//! angles are valued the same way at fixed angles, and the supervisor weighs a move to
//! each end ([`crate::supervisor::Supervisor::decide_search`]). A change of regime forgets
//! the search (the regime lasts while the window's mean stays near the searched demand);
//! a search that moved nothing decides again once the regime's age has doubled, as does
//! one whose end the map has since left for a demand the joints could not make there.

use nalgebra::Vector6;
use rauv_geometry::Robot;

use crate::allocator::Allocator;
use crate::error::{AllocError, ConfigError};
use crate::faults::Faults;
use crate::settings::{Mode, RunContext, Settings};

/// The search's state (see the module docs).
#[derive(Clone, Debug)]
pub(crate) struct BasinSearch {
    /// The paper's local scheme on the same robot, settings and faults.
    shadow: Box<Allocator>,
    joints: usize,
    /// The joints' ranges (rad) and their most motion per step (rad).
    spans: Vec<[f64; 2]>,
    step_limit_rad: Vec<f64>,
    /// At most this many starts (`search_starts`).
    max_starts: usize,
    /// Start angles, the joints of each start in turn; the end each start reached, and
    /// its value (infinite before it is reached): `count` of them, in buffers sized for
    /// `max_starts`.
    starts: Vec<f64>,
    ends: Vec<f64>,
    values: Vec<f64>,
    count: usize,
    /// Most steps from one start: the samples its slowest free joint takes to cross its
    /// range.
    steps_per_start: usize,
    steps_per_sample: usize,
    settled_fraction: f64,
    /// The demand searched for (`None`: no search).
    demand: Option<Vector6<f64>>,
    /// The start running (`count` once all have run) and its steps so far.
    next: usize,
    steps: usize,
    /// The shadow's angles before its last step.
    previous: Vec<f64>,
}

/// What a sample of the search came to ([`BasinSearch::advance`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Progress {
    /// Starts are still running (or no search runs).
    Running,
    /// Every start has run; the value of the angles asked about.
    Done { here: f64 },
    /// A shadow step or the valuation failed: the search is forgotten.
    Failed,
}

impl BasinSearch {
    /// The search for `robot` (a copy of the allocator's), `None` when `search_starts` is 0
    /// or the robot has no joints.
    pub(crate) fn new(
        robot: &Robot,
        settings: &Settings,
        dt_s: f64,
    ) -> Result<Option<Self>, ConfigError> {
        let s = &settings.supervisor;
        let joints = robot.joint_count();
        if s.search_starts == 0 || joints == 0 {
            return Ok(None);
        }
        let local = RunContext::new(Mode::Local, dt_s);
        let mut shadow = Allocator::new(robot.clone(), local, settings.clone())?;
        shadow.skip_thrust_level_cost();
        let max_starts = s.search_starts;
        let mut search = Self {
            shadow: Box::new(shadow),
            joints,
            spans: robot.joints().iter().map(|j| j.span_rad()).collect(),
            step_limit_rad: robot
                .joints()
                .iter()
                .map(|j| j.rate_max_rad_s * dt_s)
                .collect(),
            max_starts,
            starts: vec![0.0; max_starts * joints],
            ends: vec![0.0; max_starts * joints],
            values: vec![f64::INFINITY; max_starts],
            count: 0,
            steps_per_start: 1,
            steps_per_sample: s.search_steps_per_sample,
            settled_fraction: s.search_settled_fraction,
            demand: None,
            next: 0,
            steps: 0,
            previous: vec![0.0; joints],
        };
        search.lay_out_starts(&vec![None; joints]);
        Ok(Some(search))
    }

    /// The starts over the joints not stuck (`stuck` per joint): `k` per free joint with
    /// `k^free` at most `max_starts`, each at the centre of its cell (a stuck joint at its
    /// angle, which the shadow pins anyway). Allocates nothing.
    fn lay_out_starts(&mut self, stuck: &[Option<f64>]) {
        let free = stuck.iter().filter(|s| s.is_none()).count();
        let per_joint = crate::supervisor::points_per_joint(self.max_starts, free);
        self.count = per_joint.pow(free as u32);
        let nj = self.joints;
        for cell in 0..self.count {
            let mut rest = cell;
            for (j, (&[lo, hi], at)) in self.spans.iter().zip(stuck).enumerate() {
                self.starts[cell * nj + j] = at.unwrap_or_else(|| {
                    let centre = (rest % per_joint) as f64 + 0.5;
                    rest /= per_joint;
                    lo + (hi - lo) * centre / per_joint as f64
                });
            }
        }
        self.steps_per_start = (self.spans.iter().zip(&self.step_limit_rad).zip(stuck))
            .filter(|(_, s)| s.is_none())
            .map(|((&[lo, hi], limit), _)| ((hi - lo) / limit).ceil() as usize)
            .max()
            .unwrap_or(1)
            .max(1);
    }

    /// Starts a search for `demand`, unless one runs or has run since the last
    /// [`BasinSearch::abort`].
    pub(crate) fn begin(&mut self, demand: Vector6<f64>) {
        if self.demand.is_none() {
            self.demand = Some(demand);
            self.next = 0;
            self.steps = 0;
            self.values.fill(f64::INFINITY);
        }
    }

    /// Forgets the search, running or run.
    pub(crate) fn abort(&mut self) {
        self.demand = None;
    }

    /// The faults changed: the shadow takes them, the starts leave out the stuck joints,
    /// and the search is forgotten.
    pub(crate) fn refit(&mut self, faults: &Faults) {
        self.shadow.take_faults(faults);
        self.lay_out_starts(&faults.stuck);
        self.abort();
    }

    /// Each start's end and its value at the searched demand (infinite if not reached).
    pub(crate) fn ends(&self) -> impl Iterator<Item = (&[f64], f64)> {
        let nj = self.joints;
        (self.ends.chunks_exact(nj).zip(self.values.iter().copied())).take(self.count)
    }

    /// Runs this sample's share of the search: at most `search_steps_per_sample` local
    /// steps, the last of them, once every start has run, the valuation of the angles
    /// `here` at the searched demand (at fixed angles). Returns what it came to and the
    /// steps taken. A failed step forgets the search (it only advises).
    pub(crate) fn advance(&mut self, here: &[f64]) -> (Progress, usize) {
        let Some(demand) = self.demand else {
            return (Progress::Running, 0);
        };
        for taken in 1..=self.steps_per_sample {
            let done = self.next == self.count;
            let outcome = if done {
                self.shadow.value_at(here, &demand).map(Some)
            } else {
                self.step(&demand).map(|()| None)
            };
            match outcome {
                Ok(Some(here)) => return (Progress::Done { here }, taken),
                Ok(None) => {}
                Err(_) => {
                    self.abort();
                    return (Progress::Failed, taken);
                }
            }
        }
        (Progress::Running, self.steps_per_sample)
    }

    /// One local step from the running start (its first from the start itself).
    fn step(&mut self, demand: &Vector6<f64>) -> Result<(), AllocError> {
        let (k, nj) = (self.next, self.joints);
        if self.steps == 0 {
            self.shadow.reset(&self.starts[k * nj..(k + 1) * nj])?;
        }
        self.previous.copy_from_slice(self.shadow.alpha_rad());
        self.shadow.step(demand)?;
        self.steps += 1;
        // The first step from a start moves nothing (no thrust, no multipliers yet).
        let settled = self.steps > 1
            && (self.previous.iter().zip(self.shadow.alpha_rad()))
                .zip(&self.step_limit_rad)
                .all(|((a, b), limit)| (a - b).abs() < self.settled_fraction * limit);
        if settled || self.steps == self.steps_per_start {
            self.values[k] = self.shadow.objective_value();
            self.ends[k * nj..(k + 1) * nj].copy_from_slice(self.shadow.alpha_rad());
            self.next += 1;
            self.steps = 0;
        }
        Ok(())
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A robot of `scenarios/robots/` by name (the supervisor's tests load them too).
    pub(crate) fn shipped(name: &str) -> Robot {
        let path = format!(
            "{}/../../scenarios/robots/{name}.toml",
            env!("CARGO_MANIFEST_DIR")
        );
        Robot::from_file(path).expect("a shipped robot")
    }

    /// The starts are the centres of `k^joints` equal cells of the joint box, and a start
    /// runs at most as many steps as its slowest joint takes to cross its range.
    #[test]
    fn starts_are_cell_centres() {
        let settings = Settings::default();
        let karst = BasinSearch::new(&shipped("karst"), &settings, 0.1)
            .unwrap()
            .expect("karst has joints");
        let centres: Vec<f64> = [49.5, 58.5, 67.5, 76.5, 85.5]
            .iter()
            .map(|d: &f64| d.to_radians())
            .collect();
        assert_eq!(karst.count, 25);
        for (k, start) in karst.starts.chunks_exact(2).take(25).enumerate() {
            assert!(
                (start[0] - centres[k % 5]).abs() < 1e-12,
                "start {k}: {start:?}"
            );
            assert!(
                (start[1] - centres[k / 5]).abs() < 1e-12,
                "start {k}: {start:?}"
            );
        }
        // 45 deg at 3 deg per sample.
        assert_eq!(karst.steps_per_start, 15);
        let tilt3 = BasinSearch::new(&shipped("tilt3"), &settings, 0.1)
            .unwrap()
            .expect("tilt3 has joints");
        assert_eq!(tilt3.count, 27);
        let angles: Vec<f64> = tilt3.starts.iter().map(|a| a.to_degrees()).collect();
        assert!(angles
            .iter()
            .all(|a| [-60.0, 0.0, 60.0].iter().any(|c| (a - c).abs() < 1e-9)));
        let off = Settings {
            supervisor: crate::settings::SupervisorSettings {
                search_starts: 0,
                ..Default::default()
            },
            ..Settings::default()
        };
        assert!(BasinSearch::new(&shipped("karst"), &off, 0.1)
            .unwrap()
            .is_none());
        assert!(BasinSearch::new(&shipped("bluerov2-heavy"), &settings, 0.1)
            .unwrap()
            .is_none());
    }

    /// With a joint stuck the starts cover the free joints only (one joint of karst: 27
    /// starts on it, none repeated), the stuck one at its angle.
    #[test]
    fn a_stuck_joint_is_no_axis_of_the_starts() {
        let robot = shipped("karst");
        let mut search = BasinSearch::new(&robot, &Settings::default(), 0.1)
            .unwrap()
            .unwrap();
        let mut faults = Faults::new(&robot, crate::settings::ControlledDofs::ALL);
        let stuck = 63f64.to_radians();
        faults.set_stuck(1, Some(stuck));
        search.refit(&faults);
        assert_eq!(search.count, 27);
        let starts: Vec<&[f64]> = search.starts.chunks_exact(2).take(27).collect();
        assert!(starts.iter().all(|s| s[1] == stuck), "{starts:?}");
        for pair in starts.windows(2) {
            assert!(pair[1][0] > pair[0][0], "{starts:?}");
        }
        // 45 deg at 3 deg per sample, for the free joint.
        assert_eq!(search.steps_per_start, 15);
        faults.set_stuck(1, None);
        search.refit(&faults);
        assert_eq!(search.count, 25);
    }

    /// A search ends within its bound (every start's steps at the budget per sample, plus
    /// the valuation), each end inside the joint box and valued, and it values the angles
    /// it is asked about as a fixed-angle allocation there does; `abort` forgets it.
    #[test]
    fn a_search_ends_within_its_bound() {
        let robot = shipped("karst");
        let settings = Settings::default();
        let mut search = BasinSearch::new(&robot, &settings, 0.1).unwrap().unwrap();
        let demand = Vector6::new(-4.45, -1.87, -0.76, -0.30, -0.40, 0.15);
        let here = [60f64.to_radians(), 80f64.to_radians()];
        let bound = (25 * 15 + 1usize).div_ceil(settings.supervisor.search_steps_per_sample);
        search.begin(demand);
        let mut found = None;
        let mut samples = 0;
        while found.is_none() && samples <= bound {
            let (progress, steps) = search.advance(&here);
            assert!(steps <= settings.supervisor.search_steps_per_sample);
            match progress {
                Progress::Running => {}
                Progress::Done { here } => found = Some(here),
                Progress::Failed => panic!("a shadow step failed"),
            }
            samples += 1;
        }
        let here_value = found.expect("the search ended within its bound");
        for (end, value) in search.ends() {
            assert!(value.is_finite(), "{end:?}");
            for (a, joint) in end.iter().zip(robot.joints()) {
                assert!((joint.min_rad..=joint.max_rad).contains(a), "{end:?}");
            }
        }
        let run = RunContext::new(Mode::Fixed, 0.1);
        let mut fixed = Allocator::new(robot, run, settings).unwrap();
        fixed.reset(&here).unwrap();
        fixed.skip_thrust_level_cost();
        fixed.step(&demand).unwrap();
        assert!((here_value - fixed.objective_value()).abs() <= 1e-9 * here_value);
        // Asked again, it values the angles again without searching.
        let again = Progress::Done { here: here_value };
        assert_eq!(search.advance(&here), (again, 1));
        search.abort();
        assert_eq!(search.advance(&here), (Progress::Running, 0));
    }
}
