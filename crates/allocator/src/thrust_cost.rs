//! The thruster-level cost: the exact dead zone (branch and bound) and the electrical
//! power model of the `electrical` objective.
//!
//! **Dead zone.** A thruster makes either no thrust or at least its own smallest
//! thrust on a side: `F_i in {0} u [f_small+, f_max] u [f_min, f_small-]`. With that set
//! eq. (15) is a mixed-integer QP. [`BranchAndBound`] solves it exactly: the box relaxation
//! (`f_min <= F_i <= f_max`) is a lower bound on every allocation below a node; a node
//! whose relaxed optimum has no thrust strictly inside the dead zone is an allocation the
//! thrusters make (a leaf); otherwise it branches on the thruster inside the dead zone
//! nearest its side's smallest thrust into off (`[0, 0]`), forward (`[f_small+, f_max]`)
//! and reverse (`[f_min, f_small-]`), with `f_min`, `f_max` that thruster's own limits (a
//! side a degraded thruster cannot reach is no child), depth first, the child nearest the thruster model's
//! rounding first, and prunes every node whose bound is not below the best leaf. Each node is a
//! box least-squares problem warm-started from its parent's solution and the last node's
//! active set. A branched thruster is never inside the dead zone again, so a path holds at
//! most `n` branchings and the search visits at most `(3^(n+1) - 1) / 2` nodes; the node
//! cap stops it earlier and keeps the best leaf (no thrust at all is the first one).
//!
//! **Power.** [`PowerModel`] holds, for each side of the bench table, the lower convex
//! envelope of `(|F|, P)` from the smallest thrust to the largest. At a thrust `F_k` on a
//! side, `c = P'(|F_k|) / (2 |F_k|)` (W/N^2) makes `c F^2` the quadratic in `F` whose
//! slope matches the envelope's there: the weights of one re-weighted least-squares step
//! (the majorise-minimise step for `P(|F|) = psi(F^2)` with `psi` concave, as `|F|^1.5`
//! is).
//!
//! # Memory
//! [`BranchAndBound::new`] and [`PowerModel::new`] allocate; the searches allocate nothing.

use rauv_geometry::{DeadZone, ThrusterModel};

use crate::corrector::Corrector;

/// Where a thruster may be in a node.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Branch {
    Off,
    Forward,
    Reverse,
}

/// What one search did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SearchOutcome {
    /// Box least-squares problems solved.
    pub nodes: usize,
    /// Active-set iterations over all nodes.
    pub iterations: usize,
    /// The node cap stopped the search: the result is the best allocation found.
    pub node_limit_hit: bool,
    /// Some node's solve hit its iteration cap.
    pub iteration_limit_hit: bool,
}

/// Exact dead-zone search with preallocated buffers (see the module docs).
#[derive(Clone, Debug)]
pub struct BranchAndBound {
    n: usize,
    /// Per thruster, its own `[f_small- (<= 0), f_small+ (>= 0)]` (N).
    small: Vec<[f64; 2]>,
    /// Per thruster, the child order: the rounded side first (`round-to-min`) or off first
    /// (`round-to-zero`).
    dead_zone: Vec<DeadZone>,
    lo: Vec<f64>,
    hi: Vec<f64>,
    /// Per depth: the thruster branched, its children in order, the next child, and the
    /// bounds it had before.
    branched: Vec<usize>,
    children: Vec<[Branch; 3]>,
    next_child: Vec<usize>,
    saved: Vec<[f64; 2]>,
    /// Per depth `d`, `n` thrusts: the solution of the node at depth `d - 1` (the start of
    /// its children); row 0 is the start of the root.
    points: Vec<f64>,
    zero: Vec<f64>,
}

impl BranchAndBound {
    /// Buffers for thrusters of the models `models` (one per thruster, each with its own
    /// dead zone).
    pub fn new(models: &[ThrusterModel]) -> Self {
        let n = models.len();
        Self {
            n,
            small: models
                .iter()
                .map(ThrusterModel::smallest_thrust_n)
                .collect(),
            dead_zone: models.iter().map(ThrusterModel::dead_zone).collect(),
            lo: vec![0.0; n],
            hi: vec![0.0; n],
            branched: vec![0; n + 1],
            children: vec![[Branch::Off; 3]; n + 1],
            next_child: vec![0; n + 1],
            saved: vec![[0.0; 2]; n + 1],
            points: vec![0.0; (n + 2) * n],
            zero: vec![0.0; n],
        }
    }

    /// `[lo, hi]` of a branch of thruster `i` whose box is `[lo, hi]` (each containing 0);
    /// `None` when that side of the box holds no thrust outside the thruster's dead zone (a
    /// degraded thruster).
    fn bounds(&self, i: usize, branch: Branch, [lo, hi]: [f64; 2]) -> Option<[f64; 2]> {
        let [reverse, forward] = self.small[i];
        match branch {
            Branch::Off => Some([0.0, 0.0]),
            Branch::Forward => (hi >= forward).then_some([forward, hi]),
            Branch::Reverse => (lo <= reverse).then_some([lo, reverse]),
        }
    }

    /// The bounds of the first child of depth `d`, from its `next_child` on, whose side of
    /// the box is not empty (moving `next_child` to it); `None` when none is left.
    fn next_bounds(&mut self, d: usize) -> Option<[f64; 2]> {
        while let Some(&branch) = self.children[d].get(self.next_child[d]) {
            if let Some(bounds) = self.bounds(self.branched[d], branch, self.saved[d]) {
                return Some(bounds);
            }
            self.next_child[d] += 1;
        }
        None
    }

    /// The exact minimiser of the corrector's objective (its current thrust weights) for
    /// the `6 x n` matrix `a` and demand `w`, within `lo0 <= F <= hi0` (each containing
    /// 0; a thruster pinned at 0 stays off) and with every thrust outside the dead zone,
    /// into `out`; `start` is the root's warm start. Allocates nothing.
    #[allow(clippy::too_many_arguments)]
    pub fn solve(
        &mut self,
        corrector: &mut Corrector,
        a: &[f64],
        w: &[f64; 6],
        bounds: [&[f64]; 2],
        start: &[f64],
        max_iterations: usize,
        max_nodes: usize,
        out: &mut [f64],
    ) -> SearchOutcome {
        let n = self.n;
        let [lo0, hi0] = bounds;
        self.lo.copy_from_slice(lo0);
        self.hi.copy_from_slice(hi0);
        self.points[..n].copy_from_slice(start);
        let mut outcome = SearchOutcome::default();
        let mut best_value = f64::INFINITY;
        let mut depth = 0;
        'search: loop {
            if outcome.nodes == max_nodes {
                outcome.node_limit_hit = true;
                break;
            }
            outcome.nodes += 1;
            let (parent, node) = self.points.split_at_mut((depth + 1) * n);
            let x = &mut node[..n];
            x.copy_from_slice(&parent[depth * n..]);
            let solved = corrector.solve(a, w, &self.lo, &self.hi, x, max_iterations);
            outcome.iterations += solved.iterations;
            outcome.iteration_limit_hit |= !solved.converged;
            let value = corrector.objective(x);
            if outcome.nodes == 1 {
                // No thrust at all is the first allocation the thrusters can make.
                best_value = corrector.objective(&self.zero);
                out.fill(0.0);
            }
            if value < best_value {
                // Branch on the thrust inside the dead zone nearest its side's smallest thrust
                // (on bluerov2-heavy's small demands: 15 % fewer nodes at the 90th
                // percentile than branching on the one nearest zero).
                let small = &self.small;
                let inside = |i: usize| x[i] != 0.0 && small[i][0] < x[i] && x[i] < small[i][1];
                let nearest_edge = (0..n)
                    .filter(|&i| inside(i))
                    .map(|i| (i, x[i] / small[i][usize::from(x[i] > 0.0)]))
                    .max_by(|p, q| p.1.total_cmp(&q.1));
                match nearest_edge {
                    None => {
                        best_value = value;
                        out.copy_from_slice(x);
                    }
                    Some((i, _)) => {
                        let rounded = if x[i] > 0.0 {
                            Branch::Forward
                        } else {
                            Branch::Reverse
                        };
                        let other = if x[i] > 0.0 {
                            Branch::Reverse
                        } else {
                            Branch::Forward
                        };
                        self.children[depth] = match self.dead_zone[i] {
                            DeadZone::RoundToMin => [rounded, Branch::Off, other],
                            DeadZone::RoundToZero => [Branch::Off, rounded, other],
                        };
                        self.branched[depth] = i;
                        self.next_child[depth] = 0;
                        self.saved[depth] = [self.lo[i], self.hi[i]];
                        // Off is among the children: one is always left.
                        if let Some(bounds) = self.next_bounds(depth) {
                            [self.lo[i], self.hi[i]] = bounds;
                            depth += 1;
                            continue;
                        }
                    }
                }
            }
            // Backtrack to the next untried child.
            loop {
                if depth == 0 {
                    break 'search;
                }
                let d = depth - 1;
                let i = self.branched[d];
                self.next_child[d] += 1;
                if let Some(bounds) = self.next_bounds(d) {
                    [self.lo[i], self.hi[i]] = bounds;
                    break;
                }
                [self.lo[i], self.hi[i]] = self.saved[d];
                depth -= 1;
            }
        }
        outcome
    }
}

/// The lower convex envelope of one side of the bench table's power curve.
#[derive(Clone, Debug)]
struct Envelope {
    /// `(|F| (N), P (W))`, increasing `|F|`, from the smallest thrust to the largest.
    points: Vec<(f64, f64)>,
}

impl Envelope {
    /// The lower convex hull of `points` (sorted by increasing `|F|`).
    fn new(points: impl Iterator<Item = (f64, f64)>) -> Self {
        let mut hull: Vec<(f64, f64)> = Vec::new();
        for p in points {
            while let [.., a, b] = hull[..] {
                // Drop b when it lies on or above the chord from a to p.
                let cross = (b.0 - a.0) * (p.1 - a.1) - (b.1 - a.1) * (p.0 - a.0);
                if cross <= 0.0 {
                    hull.pop();
                } else {
                    break;
                }
            }
            hull.push(p);
        }
        Self { points: hull }
    }

    /// The envelope's slope (W/N) at the thrust magnitude `t`: of the segment starting at
    /// or before `t` (the first one below the smallest thrust, the last one beyond the
    /// table).
    fn slope(&self, t: f64) -> f64 {
        let segments = self.points.len() - 1;
        let k = self
            .points
            .partition_point(|p| p.0 <= t)
            .clamp(1, segments.max(1));
        match self.points.get(k) {
            Some(&(t1, p1)) => {
                let (t0, p0) = self.points[k - 1];
                (p1 - p0) / (t1 - t0)
            }
            // A side with one row: no slope information, a flat curve.
            None => 0.0,
        }
    }

    /// The envelope's value (W) at the thrust magnitude `t`, within its range (clamped).
    #[cfg(test)]
    fn value(&self, t: f64) -> f64 {
        let k = self
            .points
            .partition_point(|p| p.0 < t)
            .clamp(1, self.points.len() - 1);
        let ((t0, p0), (t1, p1)) = (self.points[k - 1], self.points[k]);
        let t = t.clamp(self.points[0].0, self.points[self.points.len() - 1].0);
        p0 + (p1 - p0) * (t - t0) / (t1 - t0)
    }
}

/// Re-weighting of the electrical objective (see the module docs).
#[derive(Clone, Debug)]
pub struct PowerModel {
    /// `[reverse, forward]`, in thrust magnitude.
    sides: [Envelope; 2],
    /// `[|f_small-|, f_small+]` (N).
    smallest: [f64; 2],
}

impl PowerModel {
    /// The envelopes of `thruster`'s bench table; `None` for a model without a table.
    pub fn new(thruster: &ThrusterModel) -> Option<Self> {
        let [reverse, forward] = thruster.smallest_thrust_n();
        let rows = thruster.rows()?;
        let side = |sign: f64, smallest: f64| {
            let mut points: Vec<(f64, f64)> = rows
                .iter()
                .filter(|r| sign * r.thrust_n >= smallest.abs())
                .map(|r| (r.thrust_n.abs(), r.power_w))
                .collect();
            // Sorted by thrust, the lowest power first at equal thrusts, which is kept.
            points.sort_by(|p, q| p.0.total_cmp(&q.0).then(p.1.total_cmp(&q.1)));
            points.dedup_by(|later, earlier| later.0 == earlier.0);
            Envelope::new(points.into_iter())
        };
        Some(Self {
            sides: [side(-1.0, reverse), side(1.0, forward)],
            smallest: [-reverse, forward],
        })
    }

    /// `c` (W/N^2) of `c F^2` at the thrust `f` (N): the envelope's slope over `2 |F|`, at
    /// least at the smallest thrust of its side; at `f = 0` the smaller of the two sides'.
    pub fn weight(&self, f: f64) -> f64 {
        let at = |side: usize| {
            let t = f.abs().max(self.smallest[side]);
            self.sides[side].slope(t) / (2.0 * t)
        };
        if f > 0.0 {
            at(1)
        } else if f < 0.0 {
            at(0)
        } else {
            at(0).min(at(1))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn karst_thruster() -> ThrusterModel {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../scenarios/robots/karst.toml"
        );
        rauv_geometry::Robot::from_file(path)
            .expect("karst robot loads")
            .thruster_model(0)
            .clone()
    }

    /// The envelope is convex, below every table point of its side, and touches the ends.
    #[test]
    fn envelope_is_a_convex_lower_bound() {
        let thruster = karst_thruster();
        let model = PowerModel::new(&thruster).expect("karst has a table");
        let [reverse, forward] = thruster.smallest_thrust_n();
        let mut checked = 0;
        for (side, smallest) in [(0, -reverse), (1, forward)] {
            let env = &model.sides[side];
            let slopes: Vec<f64> = env
                .points
                .windows(2)
                .map(|w| (w[1].1 - w[0].1) / (w[1].0 - w[0].0))
                .collect();
            assert!(slopes.windows(2).all(|s| s[0] < s[1]), "not convex");
            assert_eq!(env.points[0].0, smallest);
            for row in thruster.rows().expect("karst has a table") {
                let t = row.thrust_n * if side == 0 { -1.0 } else { 1.0 };
                if t >= smallest {
                    assert!(env.value(t) <= row.power_w + 1e-9, "above {t} N");
                    checked += 1;
                }
            }
        }
        assert!(checked > 100, "{checked} rows checked");
    }

    /// The weights are positive, finite, and `2 c F` equals the envelope's slope.
    #[test]
    fn weights_match_the_envelope_slope() {
        let thruster = karst_thruster();
        let model = PowerModel::new(&thruster).expect("karst has a table");
        for f in [-30.0, -4.0, -0.5, 0.0, 0.39, 0.5, 1.0, 4.0, 30.0, 60.0] {
            let c = model.weight(f);
            assert!(c.is_finite() && c >= 0.0, "weight {c} at {f} N");
            if f.abs() >= 1.0 {
                let side = usize::from(f > 0.0);
                let slope = model.sides[side].slope(f.abs());
                assert!((2.0 * c * f.abs() - slope).abs() <= 1e-12 * slope);
            }
        }
    }
}
