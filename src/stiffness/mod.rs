//! Linear 3D frame FEA under self-weight (paper §III-A) and the STIFF(G, P)
//! check: faer's AMD and symbolic Cholesky once per structure, then a
//! supernodal LLᵀ on each subset's active nodes that refactorises only what
//! changed since the last call. Matches the reference checker conmech's
//! conventions (see DESIGN.md, "Stiffness model").

mod active_system;
mod check;
pub mod element;
mod model;
mod supernodal_llt;
mod updated_factor;

pub use check::{
    CheckerStats, NotStiff, StiffnessChecker, StiffnessReport, DEFAULT_SYSTEM_CACHE,
    DEFAULT_TOLERANCE_M,
};
pub use model::StiffnessModel;

use std::sync::Arc;

use crate::problem::Problem;

/// A checker for `problem` with the given tolerance (metres).
pub fn checker_for(problem: &Problem, tolerance_m: f64) -> StiffnessChecker {
    StiffnessChecker::new(Arc::new(StiffnessModel::new(problem))).with_tolerance(tolerance_m)
}
