//! N_P: the nodes a bar may start from when the elements P are printed —
//! grounded, or an end of a printed element (paper §III). Kept as a count
//! of printed elements per node, so that "still in N_P without element e"
//! is a comparison too.

use super::{PrintedSet, Problem};

/// Per node: grounded, and how many printed elements end there.
#[derive(Clone, Debug)]
pub struct PrintedNodes {
    element_nodes: Vec<[usize; 2]>,
    grounded: Vec<bool>,
    degree: Vec<u32>,
    /// The elements ending at each node.
    node_elements: Vec<Vec<u32>>,
}

impl PrintedNodes {
    /// N_P for nothing printed: the ground nodes.
    pub fn new(problem: &Problem) -> Self {
        PrintedNodes {
            element_nodes: problem.elements.iter().map(|e| e.nodes).collect(),
            grounded: problem.nodes.iter().map(|n| n.is_grounded).collect(),
            degree: vec![0; problem.nodes.len()],
            node_elements: {
                let mut at = vec![Vec::new(); problem.nodes.len()];
                for (e, el) in problem.elements.iter().enumerate() {
                    for &n in &el.nodes {
                        at[n].push(e as u32);
                    }
                }
                at
            },
        }
    }

    /// Recounts for the printed set `printed`.
    pub fn set(&mut self, printed: &PrintedSet) {
        self.degree.fill(0);
        for e in printed.iter() {
            self.add(e);
        }
    }

    /// Element `e` is printed too.
    pub fn add(&mut self, e: usize) {
        for n in self.element_nodes[e] {
            self.degree[n] += 1;
        }
    }

    /// Node `n` is in N_P.
    pub fn contains(&self, n: usize) -> bool {
        self.grounded[n] || self.degree[n] > 0
    }

    /// Node `n` stays in N_P when one printed element ending at it is removed.
    pub fn contains_without_one(&self, n: usize) -> bool {
        self.grounded[n] || self.degree[n] > 1
    }

    /// Which ends of element `e` are in N_P for another printed set `set`
    /// (bit 1: its first node, bit 2: its second), without recounting.
    pub fn ends_in(&self, e: usize, set: &PrintedSet) -> u8 {
        let mut mask = 0;
        for (bit, n) in [(1, self.element_nodes[e][0]), (2, self.element_nodes[e][1])] {
            if self.in_set(n, set) {
                mask |= bit;
            }
        }
        mask
    }

    /// Node `n` is in N_P for another printed set `set` (without recounting).
    pub fn in_set(&self, n: usize, set: &PrintedSet) -> bool {
        self.grounded[n]
            || self.node_elements[n]
                .iter()
                .any(|&y| set.contains(y as usize))
    }

    /// Node `n` stays in N_P for `set` when element `e` is removed from it
    /// (without recounting).
    pub fn in_set_without(&self, n: usize, set: &PrintedSet, e: usize) -> bool {
        self.grounded[n]
            || (self.node_elements[n].iter()).any(|&y| y as usize != e && set.contains(y as usize))
    }

    /// The ends of element `e`.
    pub fn ends(&self, e: usize) -> [usize; 2] {
        self.element_nodes[e]
    }
}
