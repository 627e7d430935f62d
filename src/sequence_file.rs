//! The sequence file (`filament-sequence/1`) and the sequence checker,
//! which re-verifies a sequence with nothing but the problem and the
//! stiffness checker (no search code).

use serde::{Deserialize, Serialize};

use crate::problem::Problem;
pub use crate::problem::{sha256_hex, ProblemRef};
use crate::problem::{DirectedElement, PrintedNodes};
use crate::stiffness::StiffnessChecker;

pub const SEQUENCE_FORMAT: &str = "filament-sequence/1";

/// One step of a sequence: extrude `element` from node `from` to node `to`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct SequenceEntry {
    pub element: usize,
    pub from: usize,
    pub to: usize,
}

impl From<DirectedElement> for SequenceEntry {
    fn from(d: DirectedElement) -> Self {
        SequenceEntry {
            element: d.element,
            from: d.from,
            to: d.to,
        }
    }
}

/// What is wrong with one step of a sequence.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Violation {
    /// The element index is not in the problem.
    UnknownElement { index: usize, element: usize },
    /// `from`/`to` are not the element's two end nodes.
    WrongEnds {
        index: usize,
        element: usize,
        from: usize,
        to: usize,
    },
    /// The element was already printed at an earlier index.
    Repeated {
        index: usize,
        element: usize,
        first: usize,
    },
    /// The start node is neither grounded nor printed before.
    StartNotPrinted {
        index: usize,
        element: usize,
        from: usize,
    },
    /// The structure after this step is not connected to ground.
    Disconnected { index: usize, element: usize },
    /// The structure after this step deflects more than the tolerance.
    NotStiff {
        index: usize,
        element: usize,
        max_translation_m: f64,
        node: usize,
    },
    /// Elements never printed.
    Missing { elements: Vec<usize> },
}

impl std::fmt::Display for Violation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Violation::UnknownElement { index, element } => write!(f, "step {index}: element {element} does not exist"),
            Violation::WrongEnds { index, element, from, to } => {
                write!(f, "step {index}: element {element} does not join nodes {from} → {to}")
            }
            Violation::Repeated { index, element, first } => {
                write!(f, "step {index}: element {element} was already printed at step {first}")
            }
            Violation::StartNotPrinted { index, element, from } => {
                write!(f, "step {index}: element {element} starts at node {from}, which is neither grounded nor printed")
            }
            Violation::Disconnected { index, element } => {
                write!(f, "step {index}: after element {element} the structure is not connected to ground")
            }
            Violation::NotStiff { index, element, max_translation_m, node } => write!(
                f,
                "step {index}: after element {element} node {node} deflects {:.4} mm (over tolerance)",
                max_translation_m * 1e3
            ),
            Violation::Missing { elements } => write!(f, "{} element(s) never printed (e.g. {})", elements.len(), elements[0]),
        }
    }
}

/// Re-verifies every prefix of `sequence`: each element once, start node
/// printed or grounded, connected, stiff; and that every element is printed.
pub fn check_sequence(
    problem: &Problem,
    checker: &mut StiffnessChecker,
    sequence: &[SequenceEntry],
) -> Vec<Violation> {
    let m = problem.elements.len();
    let mut out = Vec::new();
    let mut first_at = vec![None; m];
    let mut printed_nodes = PrintedNodes::new(problem);
    let mut printed: Vec<usize> = Vec::with_capacity(m);
    for (i, s) in sequence.iter().enumerate() {
        if s.element >= m {
            out.push(Violation::UnknownElement {
                index: i,
                element: s.element,
            });
            continue;
        }
        let [a, b] = problem.elements[s.element].nodes;
        if !((s.from == a && s.to == b) || (s.from == b && s.to == a)) {
            out.push(Violation::WrongEnds {
                index: i,
                element: s.element,
                from: s.from,
                to: s.to,
            });
            continue;
        }
        if let Some(first) = first_at[s.element] {
            out.push(Violation::Repeated {
                index: i,
                element: s.element,
                first,
            });
            continue;
        }
        first_at[s.element] = Some(i);
        if !printed_nodes.contains(s.from) {
            out.push(Violation::StartNotPrinted {
                index: i,
                element: s.element,
                from: s.from,
            });
        }
        printed_nodes.add(s.element);
        printed.push(s.element);
        let r = checker.check(&printed);
        match r.failure {
            None => {}
            Some(crate::stiffness::NotStiff::Disconnected { .. }) => {
                out.push(Violation::Disconnected {
                    index: i,
                    element: s.element,
                })
            }
            Some(_) => out.push(Violation::NotStiff {
                index: i,
                element: s.element,
                max_translation_m: r.max_translation_m.unwrap_or(f64::INFINITY),
                node: r.max_translation_node.unwrap_or(0),
            }),
        }
    }
    let missing: Vec<usize> = (0..m).filter(|&e| first_at[e].is_none()).collect();
    if !missing.is_empty() {
        out.push(Violation::Missing { elements: missing });
    }
    out
}
