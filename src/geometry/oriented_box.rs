//! ORIENTED BOX: a body's local bounding box placed at its pose, and a
//! lower bound on its distance to an axis-aligned box (millimetres).
//!
//! A long link turned off the world axes has a world AABB far larger than
//! itself: near the structure that box overlaps hundreds of bars the link
//! is nowhere near. Separating along the box's own three axes as well as
//! the world's prunes those bars (and whole BVH subtrees) before any
//! distance is computed.

use parry3d::bounding_volume::Aabb;
use parry3d::math::{Pose, Vector};

/// A box in the world frame: centre, unit axes and half extents (mm).
#[derive(Clone, Copy, Debug)]
pub struct OrientedBox {
    centre: Vector,
    axes: [Vector; 3],
    /// The axes' components made positive: the reach of an AABB's half
    /// extents along an axis is their dot product with it.
    abs_axes: [Vector; 3],
    half_mm: Vector,
    /// Half extents of the box along the world axes (its world AABB's).
    world_half_mm: Vector,
}

impl OrientedBox {
    /// The box `local` (body frame) placed at `pose`.
    pub fn new(local: &Aabb, pose: &Pose) -> Self {
        let centre = pose * local.center();
        let axes = [
            pose.rotation * Vector::X,
            pose.rotation * Vector::Y,
            pose.rotation * Vector::Z,
        ];
        let abs_axes = axes.map(|u| u.abs());
        let half_mm = local.half_extents();
        let world_half_mm =
            abs_axes[0] * half_mm.x + abs_axes[1] * half_mm.y + abs_axes[2] * half_mm.z;
        OrientedBox {
            centre,
            axes,
            abs_axes,
            half_mm,
            world_half_mm,
        }
    }

    /// A lower bound on the distance (mm) between the box and `aabb`: the
    /// widest gap between their projections on the world axes and on the
    /// box's own (projection onto a unit axis never lengthens a distance);
    /// ≤ 0 when no such axis separates them.
    pub fn gap_to_aabb_mm(&self, aabb: &Aabb) -> f32 {
        self.gap_to_box_mm(aabb.mins, aabb.maxs)
    }

    /// [`Self::gap_to_aabb_mm`] for the box from `mins` to `maxs`.
    #[inline]
    pub fn gap_to_box_mm(&self, mins: Vector, maxs: Vector) -> f32 {
        let c = (mins + maxs) * 0.5;
        let h = (maxs - mins) * 0.5;
        let d = c - self.centre;
        // Plain comparisons: `f32::max`'s NaN handling costs here.
        let wider = |a: f32, b: f32| if a > b { a } else { b };
        let world = d.abs() - self.world_half_mm - h;
        let mut gap = wider(wider(world.x, world.y), world.z);
        for k in 0..3 {
            let along = d.dot(self.axes[k]).abs() - self.half_mm[k] - h.dot(self.abs_axes[k]);
            gap = wider(gap, along);
        }
        gap
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use parry3d::bounding_volume::BoundingVolume;
    use parry3d::math::Rotation;
    use parry3d::query::distance;
    use parry3d::shape::Cuboid;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// The gap never exceeds the true distance between the two boxes, and
    /// it separates a long turned box from an AABB that its world AABB
    /// overlaps.
    #[test]
    fn gap_is_a_lower_bound_and_beats_the_world_box() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut beaten = 0;
        for _ in 0..2000 {
            let half = Vector::new(
                rng.random_range(1.0..200.0),
                rng.random_range(1.0..40.0),
                rng.random_range(1.0..40.0),
            );
            let local = Aabb::new(-half + Vector::splat(5.0), half + Vector::splat(5.0));
            let axis = Vector::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            )
            .normalize_or(Vector::Z);
            let pose = Pose::from_parts(
                Vector::new(
                    rng.random_range(-100.0..100.0),
                    rng.random_range(-100.0..100.0),
                    rng.random_range(-100.0..100.0),
                ),
                Rotation::from_axis_angle(axis, rng.random_range(0.0..6.28)),
            );
            let lo = pose.translation
                + Vector::new(
                    rng.random_range(-250.0..250.0),
                    rng.random_range(-250.0..250.0),
                    rng.random_range(-250.0..250.0),
                );
            let other = Aabb::new(lo, lo + Vector::new(rng.random_range(0.5..80.0), 20.0, 3.0));
            let obb = OrientedBox::new(&local, &pose);
            let gap = obb.gap_to_aabb_mm(&other);
            let exact = distance(
                &(pose * Pose::from_translation(local.center())),
                &Cuboid::new(local.half_extents()),
                &Pose::from_translation(other.center()),
                &Cuboid::new(other.half_extents()),
            )
            .unwrap()
            .distance;
            assert!(gap <= exact + 1e-2, "gap {gap} > distance {exact}");
            if gap > 0.0 && local.transform_by(&pose).intersects(&other) {
                beaten += 1;
            }
        }
        assert!(
            beaten > 25,
            "the box's own axes separated only {beaten} overlapping world boxes"
        );
    }
}
