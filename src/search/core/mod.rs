//! The search core (paper §V–VII), sans-IO: the open list with keys
//! ⟨i, r, h⟩ and persistence ([`open_list`]), the greedy search with
//! deferred evaluation for PROGRESSION and REGRESSION ([`sequence`]), the
//! same search with transits for the robot ([`transits`]), and the jobs and
//! outcomes it trades with executors ([`job`]).

pub mod job;
pub mod open_list;
pub mod portfolio;
pub mod sequence;
pub mod stats;
pub mod transits;

pub use job::{
    Blocker, Direction, Extrusion, Failure, Job, Joints, Outcome, Task, TaskOutcome, TransitJob,
};
pub use portfolio::{Allowance, Member, PlateauCheck, PortfolioSearch, PortfolioStats};
pub use sequence::{SearchConfig, SearchStatus, SequenceSearch, StateId};
pub use stats::SearchStats;
pub use transits::{PlanSearch, TransitMode, TransitPhaseStats};

/// What an executor needs of a search: tasks out, outcomes in, and a
/// guess at what comes next (for speculation). No IO.
pub trait SearchCore {
    /// The task the search needs now; the same one until it is completed.
    fn next_task(&mut self) -> Option<Task>;
    /// The outcome of the task last returned by `next_task`.
    fn complete_task(&mut self, outcome: TaskOutcome);
    /// Tasks likely needed after the current one, most likely first.
    fn predict_tasks(
        &mut self,
        known: &dyn Fn(&Task) -> Option<TaskOutcome>,
        limit: usize,
    ) -> Vec<Task>;
    fn status(&self) -> SearchStatus;
    /// Tasks consumed so far.
    fn evaluated(&self) -> u64;
}
