//! Proof that an element cannot be extruded among some printed ones, for
//! every tool orientation rather than for the sampled ones: SO(3) is cut
//! into cells, and a cell is closed where one witness measured at its
//! centre holds for all of it ([`ToolSolids::blocked_within`]); the others
//! are split, down to a smallest size.
//!
//! An extrusion (DESIGN.md) holds one tool orientation from node to node
//! with the TCP on the element's axis, backed off along the tool's axis at
//! both ends (approach, retreat). So whichever direction, if every
//! orientation puts the tool into the floor or a printed bar at one of
//! those poses, no extrusion exists, whatever the arm does. Applied to each
//! element of a blocking core with the rest of the core printed, this shows
//! that no plan exists at all: a plan prints some core element last among
//! them, with the others (and maybe more) standing.

use std::time::Instant;

use nalgebra::{UnitQuaternion, Vector3};
use rayon::prelude::*;

use super::{ExtrusionPlanner, ExtrusionTrajectory, Peeling};
use crate::geometry::{ToolPose, ToolSolids, PROOF_MARGIN_MM};
use crate::problem::PrintedSet;

/// TCP points along the element are this far apart at most (m).
const TCP_SPACING_M: f64 = 0.005;

/// Backed-off tool poses at each end are this far apart at most (mm).
const BACK_SPACING_MM: f64 = 2.0;

/// Cells are split no finer than this half-width (rad) per Euler angle.
const SMALLEST_HALF_WIDTH_RAD: f64 = 6.25e-5;

/// Cells examined for one element before giving up.
const MAX_CELLS: usize = 1_000_000;

/// Cells examined for all the elements of a core before giving up.
const MAX_CORE_CELLS: usize = 8_000_000;

/// Free cell centres kept from the level where the first showed.
const MAX_FREE: usize = 32;

/// Refinement steps from each free orientation whose arm collides.
const COVER_REFINE_STEPS: usize = 40;

/// What [`ExtrusionPlanner::prove_tool_blocked`] found.
#[derive(Clone, Debug, PartialEq)]
pub enum ToolBlockProof {
    /// Every tool orientation collides at some pose of the extrusion (on
    /// the axis or backed off at an end): `cells` cells of SO(3) each
    /// closed by one witness.
    Blocked { cells: usize },
    /// With this orientation, the tool alone is clear of the floor and of
    /// the printed bars at every waypoint of the extrusion: the element is
    /// not blocked by the tool (the arm may still be).
    Free(UnitQuaternion<f64>),
    /// Neither: `open` cells of the smallest size stayed unproven, or the
    /// cell budget ran out.
    Undecided { cells: usize, open: usize },
}

impl ToolBlockProof {
    /// What it found, in words.
    pub fn describe(&self) -> String {
        match self {
            ToolBlockProof::Blocked { cells } => format!(
                "blocked for every tool orientation ({cells} cells of orientations, each closed by one contact)"
            ),
            ToolBlockProof::Free(r) => {
                let z = r * Vector3::z();
                format!(
                    "has a tool orientation whose tool clears the floor and every bar at each waypoint (tool axis {:.3}, {:.3}, {:.3}), which sampling missed; not proven blocked, though no IK branch at the free orientations tried gave a collision-free extrusion (the arm, or the motion between waypoints, which the proof does not cover)",
                    z.x, z.y, z.z
                )
            }
            ToolBlockProof::Undecided { cells, open } => format!(
                "{open} cells of tool orientations stayed open at the finest size ({cells} closed)"
            ),
        }
    }
}

/// A cell of ZYZ Euler angles: centre and half-width per angle. Every
/// rotation in it is within the sum of the half-widths of the centre's
/// (each factor's change is a rotation by that angle, and the angle
/// between rotations is a bi-invariant metric).
#[derive(Clone, Copy)]
struct Cell {
    centre: [f64; 3],
    half: [f64; 3],
}

impl Cell {
    fn rotation(&self) -> UnitQuaternion<f64> {
        let [a, b, c] = self.centre;
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), a)
            * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), b)
            * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), c)
    }

    fn radius_rad(&self) -> f64 {
        self.half.iter().sum()
    }

    fn split(&self) -> impl Iterator<Item = Cell> + '_ {
        (0..8).map(move |k| {
            let half = self.half.map(|h| h / 2.0);
            let centre = std::array::from_fn(|i| {
                let sign = if k >> i & 1 == 1 { 1.0 } else { -1.0 };
                self.centre[i] + sign * half[i]
            });
            Cell { centre, half }
        })
    }
}

/// The first cells: 8 × 4 × 8 over a ∈ [−π, π], b ∈ [0, π], c ∈ [−π, π].
fn first_cells() -> Vec<Cell> {
    use std::f64::consts::PI;
    let (na, nb, nc) = (8, 4, 8);
    let half = [PI / na as f64, PI / 2.0 / nb as f64, PI / nc as f64];
    let mut cells = Vec::with_capacity(na * nb * nc);
    for i in 0..na {
        for j in 0..nb {
            for k in 0..nc {
                cells.push(Cell {
                    centre: [
                        -PI + (2 * i + 1) as f64 * half[0],
                        (2 * j + 1) as f64 * half[1],
                        -PI + (2 * k + 1) as f64 * half[2],
                    ],
                    half,
                });
            }
        }
    }
    cells
}

enum CellStep {
    Closed,
    Split,
    /// At the smallest size, neither closed nor clear.
    Open,
    Free(UnitQuaternion<f64>),
}

impl ExtrusionPlanner {
    /// Whether `element` can be extruded at all among `printed`, as far as
    /// the bodies rigid with the TCP decide it: [`ToolBlockProof::Blocked`]
    /// is a proof that every orientation collides (so no extrusion exists,
    /// in either direction); [`ToolBlockProof::Free`] gives an orientation
    /// whose tool touches nothing along the axis. Deterministic; parallel
    /// on the rayon pool.
    pub fn prove_tool_blocked(&self, element: usize, printed: &PrintedSet) -> ToolBlockProof {
        self.cover(element, printed).0
    }

    /// [`Self::prove_tool_blocked`], and with [`ToolBlockProof::Free`] every
    /// free cell centre of the level where the first showed (at most
    /// [`MAX_FREE`], in cell order).
    fn cover(
        &self,
        element: usize,
        printed: &PrintedSet,
    ) -> (ToolBlockProof, Vec<UnitQuaternion<f64>>) {
        let solids = self.checker.tool_solids();
        let [a, b] = self.element_nodes[element];
        let (pa, pb) = (self.positions[a], self.positions[b]);
        let n = ((pb - pa).norm() / TCP_SPACING_M).ceil().max(1.0) as usize;
        let tcps_m: Vec<Vector3<f64>> = (0..=n)
            .map(|k| pa + (pb - pa) * (k as f64 / n as f64))
            .collect();
        // The tool poses every extrusion holds, in either direction: along
        // the axis, and backed off along the tool's axis at both ends (the
        // approach at one, the retreat at the other).
        let retraction_mm = self.settings.retraction_m * 1e3;
        let backs = (retraction_mm / BACK_SPACING_MM).ceil().max(1.0) as usize;
        let mut poses: Vec<ToolPose> = tcps_m
            .iter()
            .map(|p| ToolPose {
                tcp_mm: p * 1e3,
                back_mm: 0.0,
            })
            .collect();
        for end in [pa, pb] {
            for k in 1..=backs {
                poses.push(ToolPose {
                    tcp_mm: end * 1e3,
                    back_mm: retraction_mm * k as f64 / backs as f64,
                });
            }
        }
        let elements = self.checker.elements();
        let printed = printed.without(element);
        let bars: Vec<[Vector3<f64>; 2]> = self
            .checker
            .bars_within_tool_reach(pa, pb, 0.0, &printed)
            .into_iter()
            .filter_map(|x| elements.capsules[x].as_ref())
            .map(|c| [c.segment.a, c.segment.b].map(|v| Vector3::new(v.x, v.y, v.z).cast()))
            .collect();
        let bar_radius_mm = elements.settings.diameter_m * 1e3 / 2.0;
        // Level by level, each level's cells in parallel: the outcome and
        // the budget's cut do not depend on the thread count.
        let mut cells = first_cells();
        let (mut closed, mut open, mut seen) = (0, 0, 0);
        while !cells.is_empty() {
            seen += cells.len();
            if seen > MAX_CELLS {
                let proof = ToolBlockProof::Undecided {
                    cells: closed,
                    open: open + cells.len(),
                };
                return (proof, Vec::new());
            }
            let steps: Vec<CellStep> = cells
                .par_iter()
                .map(|cell| {
                    self.close_cell(
                        cell,
                        &solids,
                        [a, b],
                        &poses,
                        &bars,
                        bar_radius_mm,
                        &printed,
                    )
                })
                .collect();
            let mut next = Vec::new();
            let mut free = Vec::new();
            for (cell, step) in cells.iter().zip(steps) {
                match step {
                    CellStep::Closed => closed += 1,
                    CellStep::Split => next.extend(cell.split()),
                    CellStep::Open => open += 1,
                    CellStep::Free(r) if free.len() < MAX_FREE => free.push(r),
                    CellStep::Free(_) => {}
                }
            }
            if let Some(first) = free.first() {
                return (ToolBlockProof::Free(*first), free);
            }
            cells = next;
        }
        let proof = if open == 0 {
            ToolBlockProof::Blocked { cells: closed }
        } else {
            ToolBlockProof::Undecided {
                cells: closed,
                open,
            }
        };
        (proof, Vec::new())
    }

    /// An extrusion of `element` among `printed` found through the cover:
    /// each free orientation it shows is tried, from the end its
    /// hemisphere allows (the nozzle trails the print direction) if that
    /// end is among `starts`, on every IK branch, checked exactly as a
    /// draw is; where the arm collides, a short refinement walk from it.
    /// Seconds for a crowded bar: for diagnosis (peeling a blocking core),
    /// not a search step.
    pub fn extrusion_through_cover(
        &self,
        element: usize,
        starts: &[usize],
        printed: &PrintedSet,
        seed: u64,
    ) -> Option<ExtrusionTrajectory> {
        let (_, free) = self.cover(element, printed);
        self.extrusion_at_free(element, starts, printed, &free, seed)
    }

    /// [`Self::extrusion_through_cover`] with the free orientations given.
    fn extrusion_at_free(
        &self,
        element: usize,
        starts: &[usize],
        printed: &PrintedSet,
        free: &[UnitQuaternion<f64>],
        seed: u64,
    ) -> Option<ExtrusionTrajectory> {
        let printed = &printed.without(element);
        let [a, b] = self.element_nodes[element];
        let robot = self.checker.robot();
        let mut solutions = Vec::new();
        for (k, r) in free.iter().enumerate() {
            let z = r * Vector3::z();
            let (from, to) = if z.dot(&(self.positions[b] - self.positions[a])) <= 0.0 {
                (a, b)
            } else {
                (b, a)
            };
            if !starts.contains(&from) {
                continue;
            }
            let poses = self.waypoints(self.positions[from], self.positions[to], r);
            robot
                .ik()
                .solve(&poses.all[0], &robot.limits, &mut solutions);
            for q0 in &solutions {
                if let Some(t) = self.extrusion_along(element, from, r, q0, printed) {
                    return Some(t);
                }
                let walk_seed = seed ^ (k as u64).wrapping_mul(0x2545_f491_4f6c_dd1d);
                if let Some(t) =
                    self.refine_from(element, from, r, q0, COVER_REFINE_STEPS, printed, walk_seed)
                {
                    return Some(t);
                }
            }
        }
        None
    }

    /// One cell: closed by a witness at its centre; else its centre's tool
    /// is clear, or it is split, or at the smallest size left open.
    #[allow(clippy::too_many_arguments)]
    fn close_cell(
        &self,
        cell: &Cell,
        solids: &ToolSolids,
        ends: [usize; 2],
        poses: &[ToolPose],
        bars: &[[Vector3<f64>; 2]],
        bar_radius_mm: f64,
        printed: &PrintedSet,
    ) -> CellStep {
        let rotation = cell.rotation();
        if solids.blocked_within(&rotation, poses, bars, bar_radius_mm, cell.radius_rad()) {
            return CellStep::Closed;
        }
        // Not closed: is the centre itself clear? (Free regions are mostly
        // far wider than the smallest cells: found at the level they show.)
        // The measured poses first (a contact is mostly among them), then
        // every waypoint an extrusion holds (either direction: the same
        // poses).
        let checker = &self.checker;
        let margin = PROOF_MARGIN_MM;
        let touch = |poses: &[nalgebra::Isometry3<f64>]| {
            poses
                .iter()
                .any(|t| checker.tool_in_floor_within(t, margin))
                || checker
                    .tool_contact_along_within(poses, printed, printed, poses.len(), margin)
                    .is_some()
        };
        let measured: Vec<nalgebra::Isometry3<f64>> = poses
            .iter()
            .map(|p| {
                let tcp = (p.tcp_mm - rotation * Vector3::z() * p.back_mm) * 1e-3;
                nalgebra::Isometry3::from_parts(tcp.into(), rotation)
            })
            .collect();
        let [a, b] = ends;
        let touches = touch(&measured)
            || touch(
                &self
                    .waypoints(self.positions[a], self.positions[b], &rotation)
                    .all,
            );
        if !touches {
            CellStep::Free(rotation)
        } else if cell.half[0] > SMALLEST_HALF_WIDTH_RAD {
            CellStep::Split
        } else {
            CellStep::Open
        }
    }
}

/// What [`ExtrusionPlanner::settle_core`] found for a blocking core.
#[derive(Clone, Debug, PartialEq)]
pub enum CoreProof {
    /// Every core element is blocked for every tool orientation with the
    /// others standing: no plan exists. `cells` closed in all.
    Proven { cells: usize },
    /// The first element (in core order) for which it could not be shown,
    /// and what its proof found.
    Unproven {
        element: usize,
        outcome: ToolBlockProof,
    },
}

impl ExtrusionPlanner {
    /// A blocking core as sampled, settled. Whichever element a plan prints
    /// last among a core is extruded with the others standing, so if each
    /// is blocked for every tool orientation among the rest
    /// ([`Self::prove_tool_blocked`]), no order works. Each core element is proven
    /// blocked among the rest, or, where the proof shows a free tool
    /// orientation that sampling missed, extruded there if the arm allows
    /// ([`Self::extrusion_through_cover`]); such an element peels, and
    /// peeling goes on among the rest (at `attempt`). Returns the peeling
    /// extended by what peeled so, and the proof of what is left (`None`
    /// when nothing is). The proof is [`CoreProof::Proven`] only if every
    /// element left is blocked for every orientation. Where some are not
    /// shown blocked (a free orientation the arm did not get through, or
    /// cells left open), the others are peeled among themselves and what
    /// remains is proven so: then the peeling's core is that smaller core,
    /// and the elements set aside are in neither its core nor its rounds.
    pub fn settle_core(
        &self,
        peeling: Peeling,
        attempt: u32,
        seed: u64,
    ) -> (Peeling, Option<CoreProof>) {
        self.settle_core_until(peeling, attempt, seed, None)
            .expect("no deadline to run out of")
    }

    /// [`settle_core`](Self::settle_core) that gives up at `deadline`
    /// (checked between core elements and in the peeling): `None` when it
    /// passed first. What it returns is what `settle_core` returns.
    pub fn settle_core_until(
        &self,
        peeling: Peeling,
        attempt: u32,
        seed: u64,
        deadline: Option<Instant>,
    ) -> Option<(Peeling, Option<CoreProof>)> {
        let late = || deadline.is_some_and(|d| Instant::now() >= d);
        let mut peeling = peeling;
        loop {
            if peeling.core.is_empty() {
                return Some((peeling, None));
            }
            let mut standing = PrintedSet::empty(self.element_nodes.len());
            for &e in &peeling.core {
                standing.insert(e);
            }
            let (mut total, mut unproven, mut peeled) = (0, None, None);
            // Every element not shown blocked, unless the cells ran out.
            let mut not_shown = Some(Vec::new());
            for &e in &peeling.core {
                if late() {
                    return None;
                }
                // A bound on the whole check (bunny_full_tri's 31 bars: 0.6 M).
                if total >= MAX_CORE_CELLS {
                    let undecided = ToolBlockProof::Undecided { cells: 0, open: 1 };
                    unproven.get_or_insert((e, undecided));
                    not_shown = None;
                    break;
                }
                let others = standing.without(e);
                match self.cover(e, &others) {
                    (ToolBlockProof::Blocked { cells }, _) => total += cells,
                    (outcome @ ToolBlockProof::Undecided { cells, .. }, _) => {
                        total += cells;
                        unproven.get_or_insert((e, outcome));
                        if let Some(v) = not_shown.as_mut() {
                            v.push(e);
                        }
                    }
                    (ToolBlockProof::Free(r), free) => {
                        let ends = self.element_nodes[e];
                        let seed = super::element_seed(seed, e);
                        if self
                            .extrusion_at_free(e, &ends, &others, &free, seed)
                            .is_some()
                        {
                            peeled = Some(e);
                            break;
                        }
                        unproven.get_or_insert((e, ToolBlockProof::Free(r)));
                        if let Some(v) = not_shown.as_mut() {
                            v.push(e);
                        }
                    }
                }
            }
            let Some(e) = peeled else {
                let Some((element, outcome)) = unproven else {
                    return Some((peeling, Some(CoreProof::Proven { cells: total })));
                };
                // The elements shown blocked may be a core by themselves:
                // whichever of them a plan prints last is extruded with the
                // rest of them standing, whatever the others do. They are
                // peeled among themselves, and what is left is proven so.
                let set_aside = not_shown.unwrap_or_default();
                if !set_aside.is_empty() && set_aside.len() < peeling.core.len() {
                    let mut rest = standing.clone();
                    for &x in &set_aside {
                        rest.remove(x);
                    }
                    let sub = self.peel_until(&rest, attempt, seed, deadline)?;
                    if !sub.core.is_empty() {
                        let sub = Peeling {
                            rounds: Vec::new(),
                            ..sub
                        };
                        let (settled, proof) =
                            self.settle_core_until(sub, attempt, seed, deadline)?;
                        if let Some(CoreProof::Proven { cells }) = proof {
                            // The rounds stay those peeled among everything:
                            // what peeled among the smaller set is not.
                            peeling.core = settled.core;
                            peeling.core_blockers = settled.core_blockers;
                            let cells = total + cells;
                            return Some((peeling, Some(CoreProof::Proven { cells })));
                        }
                    }
                }
                let proof = CoreProof::Unproven { element, outcome };
                return Some((peeling, Some(proof)));
            };
            let rest = self.peel_until(&standing.without(e), attempt, seed, deadline)?;
            peeling.rounds.push(vec![e]);
            peeling.rounds.extend(rest.rounds);
            peeling.core = rest.core;
            peeling.core_blockers = rest.core_blockers;
        }
    }
}
