//! DISTANCE HINTS: the axis along which a pair of shapes' last exact
//! distance was certified, kept through one proof of motion.
//!
//! Conservative advancement measures the same pairs again and again (a
//! link and the bar it passes, links 2 and 4 at the elbow) at nearby
//! configurations. Along the axis that certified the last distance, the
//! gap between the pair's supports (two support points; GJK takes a
//! dozen) is a lower bound on the distance at any pose, and after a small
//! motion it is nearly as tight. It is taken where it keeps [`HINT_KEEPS`]
//! of the last exact distance and leaves the clearance asked for; else GJK
//! measures again and renews the hint. So a hint only chooses how tight a
//! budget is bought how cheaply: a contact is always GJK's answer, and
//! every answer is a bound on the distance.
//!
//! Hints live in one [`super::certifier::Certifier`], so a proof's outcome
//! is a function of the path alone (not of what a thread proved before).
//! Duck, default robot, one thread: the certifier's self pairs were 13 %
//! of the run, nearly all of it GJK's support scans.

use std::collections::HashMap;

use parry3d::math::{Pose, Vector};
use parry3d::shape::SupportMap;

use super::checked_distance::checked_distance_and_axis;
use super::separating_axes::{separation_mm, MARGIN_MM};

/// A hinted gap is taken when it is at least this share of the pair's
/// last exact distance.
pub(super) const HINT_KEEPS: f32 = 0.9;

/// What one pair's last exact distance left.
#[derive(Clone, Copy, Debug)]
struct Hint {
    /// Unit axis in the first shape's frame, towards the second.
    axis: Vector,
    /// That distance (mm), less the second shape's radius.
    exact_mm: f32,
}

/// Which pair a hint belongs to: a shape of the robot (a body, or a
/// link's hull) and what it is measured against.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub(super) enum HintKey {
    /// Body `i` (or hull: see [`HintKey::hull`]) and printed element `e`.
    Bar(u32, u32),
    /// Bodies `i` and `j` of one self pair.
    Pair(u32, u32),
}

impl HintKey {
    /// The shape key of link `link`'s hull, beyond the `bodies` bodies.
    pub(super) fn hull(bodies: usize, link: usize) -> u32 {
        (bodies + link) as u32
    }
}

/// The hints of one proof.
#[derive(Default)]
pub(super) struct DistanceHints {
    hints: HashMap<HintKey, Hint>,
    /// Answers taken from a hint, and measured by GJK.
    pub hinted: u64,
    pub measured: u64,
}

impl DistanceHints {
    /// A lower bound (mm) on the distance between `g1` (at the identity)
    /// and `g2` (at `pos12`), less `radius_mm` (a capsule's, whose axis
    /// `g2` is), at least 0: the hinted gap where it is taken (see the
    /// module note; it must exceed `floor_mm`), else GJK's checked distance.
    pub(super) fn distance_mm(
        &mut self,
        key: HintKey,
        pos12: &Pose,
        g1: &dyn SupportMap,
        g2: &dyn SupportMap,
        radius_mm: f32,
        floor_mm: f32,
    ) -> f32 {
        if let Some(h) = self.hints.get(&key) {
            let gap = separation_mm(pos12, g1, g2, h.axis) - MARGIN_MM - radius_mm;
            if gap >= HINT_KEEPS * h.exact_mm && gap > floor_mm {
                self.hinted += 1;
                return gap;
            }
        }
        self.measured += 1;
        let (d, axis) = checked_distance_and_axis(pos12, g1, g2);
        let d = (d - radius_mm).max(0.0);
        if axis == Vector::ZERO {
            self.hints.remove(&key);
        } else {
            self.hints.insert(key, Hint { axis, exact_mm: d });
        }
        d
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use parry3d::shape::{Cuboid, Segment};

    /// Hinted or measured, an answer never exceeds the distance, and a
    /// pair that closes in past the hint's share is measured again.
    #[test]
    fn hinted_answers_bound_the_distance_and_renew_when_loose() {
        let cube = Cuboid::new(Vector::new(10.0, 10.0, 10.0));
        let bar = Segment::new(Vector::new(0.0, -50.0, 0.0), Vector::new(0.0, 50.0, 0.0));
        let key = HintKey::Bar(0, 7);
        let mut hints = DistanceHints::default();
        let at = |x: f32, tilt: f32| {
            Pose::from_parts(
                Vector::new(x, 0.0, 0.0),
                parry3d::math::Rotation::from_rotation_z(tilt),
            )
        };
        // The bar's axis 20 mm from the face, radius 2: 8 mm apart.
        let d0 = hints.distance_mm(key, &at(20.0, 0.0), &cube, &bar, 2.0, 0.0);
        assert!((d0 - 8.0).abs() < 1e-2, "{d0}");
        assert_eq!((hints.hinted, hints.measured), (0, 1));
        // A small turn: the old axis still bounds the gap tightly.
        let d1 = hints.distance_mm(key, &at(20.0, 0.01), &cube, &bar, 2.0, 0.0);
        let exact1 = checked_distance_and_axis(&at(20.0, 0.01), &cube, &bar).0 - 2.0;
        assert_eq!(hints.hinted, 1);
        assert!(
            d1 <= exact1 + 1e-4 && d1 >= 0.9 * d0,
            "{d1} against {exact1}"
        );
        // Closer by far more than the hint keeps: GJK again.
        let d2 = hints.distance_mm(key, &at(13.0, 0.01), &cube, &bar, 2.0, 0.0);
        assert_eq!(hints.measured, 2);
        assert!(
            (d2 - (checked_distance_and_axis(&at(13.0, 0.01), &cube, &bar).0 - 2.0)).abs() < 1e-6
        );
        // A floor the hinted gap does not clear is measured too.
        let before = hints.measured;
        hints.distance_mm(key, &at(13.0, 0.0), &cube, &bar, 2.0, 5.0);
        assert_eq!(hints.measured, before + 1);
    }
}
