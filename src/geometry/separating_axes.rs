//! SEPARATING AXES: per ordered self pair, the axis that last separated
//! the pair, kept per thread as a hint for the next query of that pair.
//!
//! Along a motion a pair's relative pose changes little, so the last axis
//! usually still separates it: two support points prove "apart" where GJK
//! takes a dozen. A hint never decides an answer on its own: [`separates`]
//! proves it each time, with a margin far above GJK's error so that GJK
//! would say "apart" too, and a wrong or stale hint (another checker, a far
//! configuration) only costs those two support points. Nor does it steer
//! GJK: a GJK started from it could answer a pair that skims contact
//! differently, and the answer would depend on the thread's history.
//!
//! A hint's gap is also a lower bound that proofs of motions take as a
//! budget ([`super::CollisionChecker`]'s stand-ins), so a hint moves where
//! a proof measures next, and a proof that grazes its clearance can end
//! differently. Evaluations therefore start with no hints
//! ([`forget_separating_axes`]): the hints a job uses are the ones it made,
//! and its outcome is a function of the job. Without that, DJMM_bridge
//! planned element 3826 with 11 or 12 approach waypoints depending on
//! which thread had evaluated what before.

use std::cell::RefCell;

use parry3d::math::{Pose, Vector};
use parry3d::shape::SupportMap;

thread_local! {
    /// Slot `i · bodies + j`: the axis in body `i`'s frame, pointing
    /// towards `j`; zero when none is known.
    static AXES: RefCell<Vec<Vector>> = const { RefCell::new(Vec::new()) };
}

/// Drops this thread's hints: every pair starts cold again. Called at the
/// start of each evaluation, so that an outcome never depends on the jobs
/// the thread evaluated before.
pub fn forget_separating_axes() {
    AXES.with(|axes| axes.borrow_mut().fill(Vector::ZERO));
}

/// Runs `f` with the kept axis of ordered pair `i`–`j` among `bodies`
/// bodies (zero when none), which `f` may replace.
pub(super) fn with_axis<R>(
    i: usize,
    j: usize,
    bodies: usize,
    f: impl FnOnce(&mut Vector) -> R,
) -> R {
    AXES.with(|axes| {
        let mut axes = axes.borrow_mut();
        if axes.len() < bodies * bodies {
            axes.resize(bodies * bodies, Vector::ZERO);
        }
        f(&mut axes[i * bodies + j])
    })
}

/// Whether `axis` (frame of `a`, pointing towards `b`) separates `a` from
/// `b` at relative pose `pos12`: `a`'s farthest point along it lies short
/// of `b`'s nearest by more than round-off (mm).
pub(super) fn separates(
    pos12: &Pose,
    a: &dyn SupportMap,
    b: &dyn SupportMap,
    axis: Vector,
) -> bool {
    separation_mm(pos12, a, b, axis) > MARGIN_MM
}

/// What a proven separation must exceed (mm): far above round-off.
pub(super) const MARGIN_MM: f32 = 1e-3;

/// The gap between `a` and `b` along `axis` (frame of `a`, pointing
/// towards `b`; not zero), in mm: `b`'s nearest point along it less `a`'s
/// farthest. Where it is positive it is a lower bound on their distance
/// (the two lie on either side of a slab that wide).
pub(super) fn separation_mm(
    pos12: &Pose,
    a: &dyn SupportMap,
    b: &dyn SupportMap,
    axis: Vector,
) -> f32 {
    let far_a = a.local_support_point(axis).dot(axis);
    let near_b = (pos12 * b.local_support_point(pos12.rotation.inverse() * -axis)).dot(axis);
    (near_b - far_a) / axis.length()
}
