//! Collision bodies of the structure's elements and the static BVH over them.

use parry3d::bounding_volume::Aabb;
use parry3d::math::Pose;
use parry3d::partitioning::{Bvh, BvhBuildStrategy};
use parry3d::shape::Capsule;

use super::convert;
use super::oriented_box::OrientedBox;
use super::printed_tree::{empty_aabb, PrintedTree};
use crate::problem::Problem;

/// Element body shape (DESIGN.md, "Robot and geometry").
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ElementBodySettings {
    /// Diameter of the capsule around each element's axis, in metres.
    /// Default 1/16 inch (1.5875 mm), the reference's nominal bar width.
    pub diameter_m: f64,
    /// Length removed at both ends, in metres, so the nozzle may touch a node
    /// where other bars meet. Default 1 cm.
    pub shrink_m: f64,
}

impl Default for ElementBodySettings {
    fn default() -> Self {
        ElementBodySettings {
            diameter_m: 0.0254 / 16.0,
            shrink_m: 0.01,
        }
    }
}

/// One capsule per element (world frame), built once per problem, and a BVH
/// over their AABBs.
#[derive(Clone)]
pub struct ElementBodies {
    /// `None` for an element shorter than twice the shrink: nothing of it is
    /// an obstacle.
    pub capsules: Vec<Option<Capsule>>,
    /// The same capsules in parry3d's canonical form (centred, along local y)
    /// with their poses, for the GJK queries against hulls and boxes.
    pub canonical: Vec<Option<(Pose, Capsule)>>,
    /// Per element: its capsule's bounds ([`capsule_aabb`]), kept because
    /// every bar test starts with them; empty (`mins > maxs`) without a capsule.
    pub bounds: Vec<Aabb>,
    /// BVH leaf index → element index.
    leaf_element: Vec<usize>,
    bvh: Bvh,
    /// The same bars for queries among one printed set.
    printed_tree: PrintedTree,
    pub settings: ElementBodySettings,
}

impl ElementBodies {
    pub fn new(problem: &Problem, settings: ElementBodySettings) -> Self {
        let radius = settings.diameter_m / 2.0;
        let mut capsules = Vec::with_capacity(problem.elements.len());
        let mut leaf_element = Vec::new();
        for e in 0..problem.elements.len() {
            let (a, b) = problem.element_points(e);
            let len = crate::problem::dist(a, b);
            if len <= 2.0 * settings.shrink_m {
                capsules.push(None);
                continue;
            }
            let t = settings.shrink_m / len;
            let lerp = |s: f64| {
                [
                    a[0] + (b[0] - a[0]) * s,
                    a[1] + (b[1] - a[1]) * s,
                    a[2] + (b[2] - a[2]) * s,
                ]
            };
            let c = Capsule::new(
                convert::vector(lerp(t)),
                convert::vector(lerp(1.0 - t)),
                convert::length(radius),
            );
            leaf_element.push(e);
            capsules.push(Some(c));
        }
        let bounds: Vec<Aabb> = capsules
            .iter()
            .map(|c| c.as_ref().map_or_else(empty_aabb, capsule_aabb))
            .collect();
        let leaves: Vec<Aabb> = leaf_element.iter().map(|&e| bounds[e]).collect();
        let bvh = Bvh::from_leaves(BvhBuildStrategy::Binned, &leaves);
        let printed_tree = PrintedTree::new(&bounds);
        let canonical = capsules
            .iter()
            .map(|c| {
                c.as_ref().map(|c| {
                    (
                        c.canonical_transform(),
                        Capsule::new_y(c.half_height(), c.radius),
                    )
                })
            })
            .collect();
        ElementBodies {
            capsules,
            canonical,
            bounds,
            leaf_element,
            bvh,
            printed_tree,
            settings,
        }
    }

    /// The printed element nearest a body (world bounds `aabb`, oriented
    /// box `obb`) by `leaf_mm`, among those nearer than `within_mm`, with
    /// its distance (see [`PrintedTree::nearest_printed`]): unprinted
    /// subtrees are pruned, not only unprinted leaves.
    pub fn nearest_printed_to_body(
        &self,
        printed: &crate::problem::PrintedSet,
        aabb: &Aabb,
        obb: &OrientedBox,
        within_mm: f32,
        leaf_mm: impl FnMut(usize, f32) -> Option<f32>,
    ) -> Option<(usize, f32)> {
        self.printed_tree
            .nearest_printed(&self.bounds, printed, aabb, obb, within_mm, leaf_mm)
    }

    /// Calls `f` with every printed element whose AABB overlaps the world
    /// bounds `aabb` of a body and, given, its oriented box `obb`.
    pub fn for_each_printed_overlapping(
        &self,
        printed: &crate::problem::PrintedSet,
        aabb: &Aabb,
        obb: Option<&OrientedBox>,
        f: impl FnMut(usize),
    ) {
        self.printed_tree
            .for_each_printed_overlapping(&self.bounds, printed, aabb, obb, f)
    }

    /// Calls `f` with every element (with a body) whose AABB overlaps `aabb`, until `f` returns true.
    pub fn any_overlapping(&self, aabb: &Aabb, mut f: impl FnMut(usize) -> bool) -> bool {
        if self.leaf_element.is_empty() {
            return false;
        }
        for leaf in self.bvh.intersect_aabb(aabb) {
            if f(self.leaf_element[leaf as usize]) {
                return true;
            }
        }
        false
    }
}

/// Axis-aligned bounds of a world-frame capsule.
pub fn capsule_aabb(c: &Capsule) -> Aabb {
    let r = parry3d::math::Vector::splat(c.radius);
    Aabb::new(
        c.segment.a.min(c.segment.b) - r,
        c.segment.a.max(c.segment.b) + r,
    )
}
