//! Backward peeling without stiffness: which elements the robot could print
//! last among a set, repeated to a fixpoint. What remains, the blocking
//! core, is a set in which every element is blocked by the others standing.

use std::time::Instant;

use rayon::prelude::*;

use super::ExtrusionPlanner;
use crate::problem::PrintedSet;

/// The result of [`ExtrusionPlanner::peel`].
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Peeling {
    /// The elements removed in each round, in element order: round 0 can be
    /// extruded with everything else standing, round k with everything but
    /// rounds 0..k. Read backwards, the rounds are a print order that the
    /// robot's geometry allows (stiffness and connectivity ignored).
    pub rounds: Vec<Vec<usize>>,
    /// Elements none of which SAMPLEEXTRUSION can extrude with the rest of
    /// the core standing, in element order. Empty when every element peels.
    pub core: Vec<usize>,
    /// For each core element, the core elements its tool orientations ran into.
    pub core_blockers: Vec<Vec<usize>>,
}

impl Peeling {
    /// Each core element with the core elements it ran into.
    pub fn core_blockers(&self) -> Vec<(usize, Vec<usize>)> {
        self.core
            .iter()
            .copied()
            .zip(self.core_blockers.iter().cloned())
            .collect()
    }
}

impl ExtrusionPlanner {
    /// Peels elements that can be extruded (from either end) with every
    /// other unpeeled element printed, round after round, until none can.
    ///
    /// Printed elements only add obstacles, so the core shows that no plan
    /// exists: whichever core element a plan printed last among them would
    /// be extruded with all the others standing. It shows it for the tool
    /// orientations sampled at `attempt` (one per-element sequence in every
    /// round), not for all: a free cone narrower than the sampling can hide
    /// (6 of the duck's bars form a core at 1000 orientations, yet the duck
    /// plans). An element that failed is tried again only once an element
    /// it ran into has peeled: until then it would fail the same way.
    /// Parallel on the rayon pool; deterministic.
    pub fn peel(&self, attempt: u32, seed: u64) -> Peeling {
        self.peel_within(&PrintedSet::full(self.element_nodes().len()), attempt, seed)
    }

    /// [`peel`](Self::peel) of the elements of `set` alone (the others
    /// count as never printed).
    pub fn peel_within(&self, set: &PrintedSet, attempt: u32, seed: u64) -> Peeling {
        self.peel_until(set, attempt, seed, None)
            .expect("no deadline to run out of")
    }

    /// [`peel_within`](Self::peel_within) that gives up at `deadline`:
    /// `None` when it passed before the fixpoint. A peeling it returns is
    /// the very one `peel_within` returns (every round ran in full).
    pub fn peel_until(
        &self,
        set: &PrintedSet,
        attempt: u32,
        seed: u64,
        deadline: Option<Instant>,
    ) -> Option<Peeling> {
        let late = || deadline.is_some_and(|d| Instant::now() >= d);
        let m = self.element_nodes().len();
        let mut rest = set.clone();
        let mut rounds = Vec::new();
        // Per element: what it ran into when it last failed (None: untried).
        let mut blockers: Vec<Option<Vec<usize>>> = vec![None; m];
        loop {
            let to_try: Vec<usize> = rest
                .iter()
                .filter(|&e| match &blockers[e] {
                    None => true,
                    Some(b) => b.iter().any(|&x| !rest.contains(x)),
                })
                .collect();
            // An element skipped for the deadline is `None`: the round is void.
            let tried: Vec<Option<(usize, Result<(), Vec<usize>>)>> = to_try
                .par_iter()
                .map(|&e| (!late()).then(|| (e, self.extrudable_last(e, &rest, attempt, seed))))
                .collect();
            let mut free = Vec::new();
            for t in tried {
                let (e, r) = t?;
                match r {
                    Ok(()) => free.push(e),
                    Err(b) => blockers[e] = Some(b),
                }
            }
            if free.is_empty() {
                break;
            }
            for &e in &free {
                rest.remove(e);
            }
            rounds.push(free);
        }
        let core: Vec<usize> = rest.iter().collect();
        let core_blockers = core
            .iter()
            .map(|&e| {
                let mut b = blockers[e].clone().unwrap_or_default();
                b.retain(|&x| x != e);
                b.sort_unstable();
                b
            })
            .collect();
        Some(Peeling {
            rounds,
            core,
            core_blockers,
        })
    }

    /// Whether `element` can be extruded from either end with the rest of
    /// `set` standing; if not, the elements its branches ran into first.
    fn extrudable_last(
        &self,
        element: usize,
        set: &PrintedSet,
        attempt: u32,
        seed: u64,
    ) -> Result<(), Vec<usize>> {
        let seed = super::element_seed(seed, element);
        let ends = self.element_nodes()[element];
        let mut hit = Vec::new();
        let (found, _) = self.sample_extrusion_recording(
            element,
            &ends,
            &set.without(element),
            attempt,
            seed,
            &mut |x| {
                if !hit.contains(&x) {
                    hit.push(x)
                }
            },
        );
        found.map(|_| ()).map_err(|_| hit)
    }
}
