//! The convexification of the predictor's QP: the Schur complement `S` of its thrust
//! block, its smallest eigenpair, and the shift of `H_aa` that makes `S >= eps I` (see
//! "Convexification" in [`crate::predictor`]).

use super::kernels::smallest_eigenpair;

/// The convexified `S`'s smallest eigenvalue is at least this fraction of its largest
/// diagonal entry: a condition number of at most 1e10, at which its Cholesky factorisation
/// keeps about six digits (the rounding of the factorisation is about 1e-16 of the
/// largest entry). It never binds in the shipped missions (their CSVs are the same with
/// and without it), only on robots of much larger thrusts or arms.
const SHIFT_RELATIVE_FLOOR: f64 = 1e-10;

/// `S` and what the convexification found in it.
#[derive(Clone, Debug)]
pub(super) struct Curvature {
    joints: usize,
    /// The Schur complement, column-major J x J: exact as a path leaves it, then with the
    /// shift on its diagonal.
    pub schur: Vec<f64>,
    /// Scratch for the eigenvalue solve, J x J, and its eigenvectors.
    eig: Vec<f64>,
    eigvec: Vec<f64>,
    /// Smallest eigenvalue of the exact `S`, and its unit eigenvector (the negative-
    /// curvature direction).
    pub smallest: f64,
    pub direction: Vec<f64>,
    /// The shift added to `H_aa`'s diagonal (0 when the Hessian is exact), and whether
    /// there was one.
    pub shift: f64,
    pub convexified: bool,
}

impl Curvature {
    pub fn new(joints: usize) -> Self {
        Self {
            joints,
            schur: vec![0.0; joints * joints],
            eig: vec![0.0; joints * joints],
            eigvec: vec![0.0; joints * joints],
            smallest: 0.0,
            direction: vec![0.0; joints],
            shift: 0.0,
            convexified: false,
        }
    }

    /// From the exact `S` in `schur`: its smallest eigenpair, whether to convexify and the
    /// shift, added to `schur`'s diagonal.
    pub fn convexify(&mut self, min_eigenvalue: f64) {
        let nj = self.joints;
        self.eig.copy_from_slice(&self.schur);
        let smallest = smallest_eigenpair(&mut self.eig, &mut self.eigvec, nj);
        self.smallest = smallest;
        let lowest = (0..nj)
            .min_by(|&x, &y| self.eig[x * nj + x].total_cmp(&self.eig[y * nj + y]))
            .unwrap_or(0);
        for j in 0..nj {
            self.direction[j] = self.eigvec[lowest * nj + j];
        }
        // At least a fraction of the largest diagonal entry too: `min_eigenvalue` is in the
        // units of the Hessian, and on a robot of kilonewtons (entries of 1e13 N^2/rad^2) a
        // shift to 1e-3 leaves a matrix whose Cholesky factorisation fails in rounding.
        let largest = (0..nj)
            .map(|j| self.schur[j * nj + j].abs())
            .fold(0.0, f64::max);
        let floor = min_eigenvalue.max(SHIFT_RELATIVE_FLOOR * largest);
        self.shift = 0.0;
        self.convexified = smallest < floor;
        if self.convexified {
            self.shift = floor - smallest;
            for j in 0..nj {
                self.schur[j * nj + j] += self.shift;
            }
        }
    }
}
