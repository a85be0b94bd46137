//! The `reference` module without the `reference` feature: Clarabel is not linked, and the
//! one entry point the predictor's reference path names says so.

use crate::lsq::LsqProblem;

/// Always an error: the Clarabel reference needs the `reference` feature. (Called only
/// through the `internals` API: unused without it.)
#[cfg_attr(not(feature = "internals"), allow(dead_code))]
pub(crate) fn solve_with_clarabel(_: &LsqProblem) -> Result<Vec<f64>, String> {
    Err("rauv-allocator was built without its `reference` feature (Clarabel)".into())
}
