//! The coordinator side of the coordinator/worker engine: it owns the
//! persistent open list by driving the library's sans-IO search core. The
//! iceoryx2 transport comes with the distributed-engine issue; until then
//! the coordinator drives the search with the inline executor.

use filament::search::{plan_stiffness, SequenceError, SequenceReport, SequenceRequest};
use filament::Problem;

/// Runs a stiffness-only planning request to the end in this process.
pub fn coordinate_inline(
    problem: &Problem,
    request: &SequenceRequest,
) -> Result<SequenceReport, SequenceError> {
    plan_stiffness(problem, request)
}
