//! A bounding-volume tree over the element capsules whose node bounds are
//! refitted to the printed elements of one printed set.
//!
//! The static BVH holds every element, printed or not, and a query can only
//! drop an unprinted bar at its leaf. Near the nozzle most bars are not
//! printed yet: replaying the duck's transits, 93–96 % of the leaves the
//! nearest-bar search visited were unprinted, and each was visited because
//! an unprinted subtree's bounds looked near. Refitting the same topology to
//! a printed set (empty leaves, bounds merged upwards) costs one pass over
//! the nodes (a few µs for the duck), and the queries of a motion's proof
//! or check, hundreds to thousands per printed set, then visit printed bars
//! only. Refits are kept per thread for the last few printed sets.

use std::cell::RefCell;
use std::rc::Rc;
use std::sync::atomic::{AtomicU64, Ordering};

use parry3d::bounding_volume::Aabb;
use parry3d::math::Vector;

use super::oriented_box::OrientedBox;
use crate::problem::PrintedSet;

/// How much more than its computed gap (mm) an oriented box may be near a
/// node and still be kept: far above f32 round-off at metre scale.
const OBB_GAP_TOLERANCE_MM: f32 = 1e-2;

/// Refits kept per thread: a motion's check alternates between the
/// printed set and the set with the element just extruded.
const REFITS_KEPT: usize = 4;

/// The tree's topology: nodes in depth-first order, so that children come
/// after their parent and a reverse pass refits every child first.
#[derive(Clone, Debug)]
pub struct PrintedTree {
    /// Per node: a leaf's element, or an inner node's second child (its
    /// first child is the next node).
    nodes: Vec<TreeNode>,
    /// Tells trees apart in the per-thread refits.
    id: u64,
}

#[derive(Clone, Copy, Debug)]
enum TreeNode {
    Leaf(u32),
    Inner { second: u32 },
}

/// Node bounds for one printed set; an empty node is [`empty_aabb`].
struct Refit {
    tree: u64,
    printed: PrintedSet,
    bounds: Rc<[Aabb]>,
    used: u64,
}

thread_local! {
    static REFITS: RefCell<(u64, Vec<Refit>)> = const { RefCell::new((0, Vec::new())) };
}

static NEXT_TREE_ID: AtomicU64 = AtomicU64::new(1);

/// Bounds that hold nothing and meet nothing (`mins > maxs`).
pub(super) fn empty_aabb() -> Aabb {
    Aabb::new(
        Vector::splat(f32::INFINITY),
        Vector::splat(f32::NEG_INFINITY),
    )
}

fn is_empty(a: &Aabb) -> bool {
    a.mins.x > a.maxs.x
}

impl PrintedTree {
    /// A tree over the elements with bounds `leaf_bounds[e]` (empty for an
    /// element that is no obstacle), split at the median of the longest
    /// axis of the centres. Every query takes the same `leaf_bounds`.
    pub fn new(leaf_bounds: &[Aabb]) -> Self {
        let mut items: Vec<(u32, Vector)> = leaf_bounds
            .iter()
            .enumerate()
            .filter(|(_, b)| !is_empty(b))
            .map(|(e, b)| (e as u32, (b.mins + b.maxs) * 0.5))
            .collect();
        let mut nodes = Vec::with_capacity(2 * items.len());
        if !items.is_empty() {
            build(&mut items, &mut nodes);
        }
        PrintedTree {
            nodes,
            id: NEXT_TREE_ID.fetch_add(1, Ordering::Relaxed),
        }
    }

    /// The node bounds for `printed`, from this thread's refits or made now.
    fn bounds_for(&self, leaf_bounds: &[Aabb], printed: &PrintedSet) -> Rc<[Aabb]> {
        REFITS.with(|r| {
            let mut r = r.borrow_mut();
            let (clock, refits) = &mut *r;
            *clock += 1;
            if let Some(f) = refits
                .iter_mut()
                .find(|f| f.tree == self.id && f.printed == *printed)
            {
                f.used = *clock;
                return f.bounds.clone();
            }
            let bounds: Rc<[Aabb]> = self.refit(leaf_bounds, printed).into();
            let slot = Refit {
                tree: self.id,
                printed: printed.clone(),
                bounds: bounds.clone(),
                used: *clock,
            };
            if refits.len() < REFITS_KEPT {
                refits.push(slot);
            } else if let Some(oldest) = refits.iter_mut().min_by_key(|f| f.used) {
                *oldest = slot;
            }
            bounds
        })
    }

    /// Every node's bounds over the printed leaves below it.
    fn refit(&self, leaf_bounds: &[Aabb], printed: &PrintedSet) -> Vec<Aabb> {
        let mut bounds = vec![empty_aabb(); self.nodes.len()];
        for i in (0..self.nodes.len()).rev() {
            bounds[i] = match self.nodes[i] {
                TreeNode::Leaf(e) if printed.contains(e as usize) => leaf_bounds[e as usize],
                TreeNode::Leaf(_) => empty_aabb(),
                TreeNode::Inner { second } => {
                    let (a, b) = (&bounds[i + 1], &bounds[second as usize]);
                    Aabb::new(a.mins.min(b.mins), a.maxs.max(b.maxs))
                }
            };
        }
        bounds
    }

    /// The printed element nearest a body (world bounds `aabb`, oriented
    /// box `obb`) by `leaf_mm`, among those nearer than `within_mm`, with
    /// its distance: depth first, nearer child first, a subtree visited
    /// only while the body's boxes may come nearer to it than the nearest
    /// found so far. `leaf_mm(e, bound)` gives element `e`'s distance when
    /// it is below `bound`, else `None`.
    pub fn nearest_printed(
        &self,
        leaf_bounds: &[Aabb],
        printed: &PrintedSet,
        aabb: &Aabb,
        obb: &OrientedBox,
        within_mm: f32,
        mut leaf_mm: impl FnMut(usize, f32) -> Option<f32>,
    ) -> Option<(usize, f32)> {
        if self.nodes.is_empty() || printed.is_empty() {
            return None;
        }
        let bounds = self.bounds_for(leaf_bounds, printed);
        let (lo, hi) = (aabb.mins, aabb.maxs);
        // The world box's gap, then the turned box's, whichever is wider
        // (the second only when the first does not already prune).
        let node_mm = |n: &Aabb, best_mm: f32| {
            if is_empty(n) {
                return f32::INFINITY;
            }
            let apart = (n.mins - hi).max(lo - n.maxs).max(Vector::ZERO);
            let world = apart.length();
            if world >= best_mm {
                return world;
            }
            let turned = obb.gap_to_box_mm(n.mins, n.maxs) - OBB_GAP_TOLERANCE_MM;
            if world > turned {
                world
            } else {
                turned
            }
        };
        let mut best = (within_mm, None);
        let mut stack = Stack::new((0u32, 0.0f32));
        let root = node_mm(&bounds[0], best.0);
        if root < best.0 {
            stack.push((0, root));
        }
        while let Some((i, lower)) = stack.pop() {
            if lower >= best.0 {
                continue;
            }
            match self.nodes[i as usize] {
                TreeNode::Leaf(e) => {
                    if let Some(d) = leaf_mm(e as usize, best.0) {
                        if d < best.0 {
                            best = (d, Some(e as usize));
                        }
                    }
                }
                TreeNode::Inner { second } => {
                    let (a, b) = (i + 1, second);
                    let (da, db) = (
                        node_mm(&bounds[a as usize], best.0),
                        node_mm(&bounds[b as usize], best.0),
                    );
                    // The nearer child is popped first.
                    let (near, far) = if da <= db {
                        ((a, da), (b, db))
                    } else {
                        ((b, db), (a, da))
                    };
                    if far.1 < best.0 {
                        stack.push(far);
                    }
                    if near.1 < best.0 {
                        stack.push(near);
                    }
                }
            }
        }
        best.1.map(|e| (e, best.0))
    }

    /// Calls `f` with every printed element whose bounds overlap both the
    /// world bounds `aabb` of a body and its oriented box `obb` (with
    /// `obb`, `None`: the world bounds only).
    pub fn for_each_printed_overlapping(
        &self,
        leaf_bounds: &[Aabb],
        printed: &PrintedSet,
        aabb: &Aabb,
        obb: Option<&OrientedBox>,
        mut f: impl FnMut(usize),
    ) {
        if self.nodes.is_empty() || printed.is_empty() {
            return;
        }
        let bounds = self.bounds_for(leaf_bounds, printed);
        let keep = |n: &Aabb| {
            !is_empty(n)
                && n.mins.cmple(aabb.maxs).all()
                && aabb.mins.cmple(n.maxs).all()
                // f32 round-off in the gap must not prune a bar that just touches.
                && obb.is_none_or(|o| o.gap_to_box_mm(n.mins, n.maxs) < OBB_GAP_TOLERANCE_MM)
        };
        let mut stack = Stack::new(0u32);
        if keep(&bounds[0]) {
            stack.push(0);
        }
        while let Some(i) = stack.pop() {
            match self.nodes[i as usize] {
                TreeNode::Leaf(e) => f(e as usize),
                TreeNode::Inner { second } => {
                    // The first child on top: leaves come in tree order.
                    if keep(&bounds[second as usize]) {
                        stack.push(second);
                    }
                    if keep(&bounds[i as usize + 1]) {
                        stack.push(i + 1);
                    }
                }
            }
        }
    }
}

/// A traversal's stack, on the thread's stack: a depth-first walk holds at
/// most one pending sibling per level, and median splits keep the depth
/// within log₂(elements) + 1.
struct Stack<T> {
    items: [T; 64],
    len: usize,
}

impl<T: Copy> Stack<T> {
    fn new(fill: T) -> Self {
        Stack {
            items: [fill; 64],
            len: 0,
        }
    }

    fn push(&mut self, x: T) {
        self.items[self.len] = x;
        self.len += 1;
    }

    fn pop(&mut self) -> Option<T> {
        self.len = self.len.checked_sub(1)?;
        Some(self.items[self.len])
    }
}

/// Appends the subtree over `items` (element, centre) to `nodes` in depth-first order.
fn build(items: &mut [(u32, Vector)], nodes: &mut Vec<TreeNode>) {
    if let [(e, _)] = items {
        nodes.push(TreeNode::Leaf(*e));
        return;
    }
    let (lo, hi) = items.iter().fold(
        (
            Vector::splat(f32::INFINITY),
            Vector::splat(f32::NEG_INFINITY),
        ),
        |(lo, hi), (_, c)| (lo.min(*c), hi.max(*c)),
    );
    let extent = hi - lo;
    let axis = if extent.x >= extent.y && extent.x >= extent.z {
        0
    } else if extent.y >= extent.z {
        1
    } else {
        2
    };
    let mid = items.len() / 2;
    // Ties broken by element: the tree depends on the structure only.
    items.select_nth_unstable_by(mid, |a, b| {
        a.1[axis].total_cmp(&b.1[axis]).then(a.0.cmp(&b.0))
    });
    let here = nodes.len();
    nodes.push(TreeNode::Inner { second: 0 });
    let (first, rest) = items.split_at_mut(mid);
    build(first, nodes);
    let second = nodes.len() as u32;
    nodes[here] = TreeNode::Inner { second };
    build(rest, nodes);
}

#[cfg(test)]
mod tests {
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use super::*;

    fn random_boxes(n: usize, rng: &mut ChaCha8Rng) -> Vec<Aabb> {
        (0..n)
            .map(|_| {
                if rng.random_bool(0.05) {
                    return empty_aabb();
                }
                let c = Vector::new(
                    rng.random_range(-300.0..300.0),
                    rng.random_range(-300.0..300.0),
                    rng.random_range(0.0..400.0),
                );
                let h = Vector::new(
                    rng.random_range(0.5..30.0),
                    rng.random_range(0.5..30.0),
                    rng.random_range(0.5..30.0),
                );
                Aabb::new(c - h, c + h)
            })
            .collect()
    }

    fn gap(a: &Aabb, b: &Aabb) -> f32 {
        (a.mins - b.maxs)
            .max(b.mins - a.maxs)
            .max(Vector::ZERO)
            .length()
    }

    /// Against brute force over random boxes and printed sets: the nearest
    /// printed element (by box gap) and every printed element whose box
    /// overlaps the query's, in tree order, each exactly once; the same
    /// answers for a set met again after others (a kept refit).
    #[test]
    fn queries_see_exactly_the_printed_elements() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let boxes = random_boxes(700, &mut rng);
        let tree = PrintedTree::new(&boxes);
        let sets: Vec<PrintedSet> = (0..7)
            .map(|k| {
                let mut s = PrintedSet::empty(boxes.len());
                for e in 0..boxes.len() {
                    if rng.random_bool([0.0, 0.02, 0.3, 0.5, 0.9, 1.0, 0.6][k]) {
                        s.insert(e);
                    }
                }
                s
            })
            .collect();
        let (mut found, mut overlaps) = (0, 0);
        for round in 0..300 {
            let printed = &sets[round % sets.len()];
            let c = Vector::new(
                rng.random_range(-350.0..350.0),
                rng.random_range(-350.0..350.0),
                rng.random_range(-50.0..450.0),
            );
            let h = Vector::splat(rng.random_range(1.0..60.0));
            let query = Aabb::new(c - h, c + h);
            // The oriented box of the query's own bounds: it prunes
            // nothing the world box keeps.
            let obb =
                OrientedBox::new(&Aabb::new(-h, h), &parry3d::math::Pose::from_translation(c));
            let within = rng.random_range(5.0..200.0);
            let leaf = |e: usize, bound: f32| {
                assert!(printed.contains(e), "an unprinted leaf was visited");
                let d = gap(&boxes[e], &query);
                (d < bound).then_some(d)
            };
            let got = tree.nearest_printed(&boxes, printed, &query, &obb, within, leaf);
            let want = (0..boxes.len())
                .filter(|&e| printed.contains(e) && !is_empty(&boxes[e]))
                .map(|e| (e, gap(&boxes[e], &query)))
                .filter(|&(_, d)| d < within)
                .min_by(|a, b| a.1.total_cmp(&b.1));
            match (got, want) {
                (None, None) => {}
                (Some((_, d)), Some((_, w))) => {
                    found += 1;
                    assert_eq!(d, w, "round {round}");
                }
                other => panic!("round {round}: {other:?}"),
            }
            let mut seen = Vec::new();
            tree.for_each_printed_overlapping(&boxes, printed, &query, None, |e| seen.push(e));
            let mut want: Vec<usize> = (0..boxes.len())
                .filter(|&e| printed.contains(e))
                .filter(|&e| {
                    parry3d::bounding_volume::BoundingVolume::intersects(&boxes[e], &query)
                })
                .collect();
            overlaps += want.len();
            let mut sorted = seen.clone();
            sorted.sort_unstable();
            want.sort_unstable();
            assert_eq!(sorted, want, "round {round}");
        }
        // Not vacuous: most rounds find a nearest bar, many overlap some.
        assert!(found > 150, "{found}");
        assert!(overlaps > 300, "{overlaps}");
    }
}
