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
}

impl PrintedNodes {
    /// N_P for nothing printed: the ground nodes.
    pub fn new(problem: &Problem) -> Self {
        PrintedNodes {
            element_nodes: problem.elements.iter().map(|e| e.nodes).collect(),
            grounded: problem.nodes.iter().map(|n| n.is_grounded).collect(),
            degree: vec![0; problem.nodes.len()],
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

    /// The ends of element `e`.
    pub fn ends(&self, e: usize) -> [usize; 2] {
        self.element_nodes[e]
    }
}
