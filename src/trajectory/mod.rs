//! Running a plan on a robot: when each configuration is reached (timing
//! within joint limits, print-time estimates), KUKA KRL programs, and a
//! pass that shortens transits. Downstream of the plan: nothing here plans
//! a sequence.

pub mod krl;
pub mod shorten;
pub mod timing;

pub use krl::{check_krl_syntax, read_krl, write_krl, KrlFile, KrlMotion, KrlMove, KrlSettings};
pub use shorten::{shorten_transits, PlanMotion, ShortenReport};
pub use timing::{
    motion_paths, time_plan, JointLimits, MotionPath, PrintTime, TimedPlan, TimingSettings,
};
