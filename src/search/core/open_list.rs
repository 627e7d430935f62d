//! The persistent open list: search nodes ⟨state, element⟩ ordered by the
//! key ⟨attempts i, remaining r, h(e)⟩ (paper §V-C, §V-D), lowest first,
//! with nodes a nogood predicts to fail after the others of their state
//! and attempt.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use super::StateId;

/// The priority of a search node. Lower is expanded first.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Key {
    /// Times this node has been expanded already (persistence).
    pub attempts: u32,
    /// Elements left to plan in the node's state, r(P).
    pub remaining: u32,
    /// The element failed before at this attempt or later with all of its
    /// blockers printed here: tried after the rest of its state.
    pub doubtful: bool,
    /// Heuristic tiebreaker h(e) (negated by REGRESSION).
    pub h: f64,
    /// Element index: a deterministic tiebreak among equal h.
    pub element: u32,
    /// Insertion number; among equal keys the newest is expanded first (depth-first).
    pub seq: u64,
}

impl Eq for Key {}

impl Ord for Key {
    fn cmp(&self, o: &Self) -> Ordering {
        self.attempts
            .cmp(&o.attempts)
            .then(self.remaining.cmp(&o.remaining))
            .then(self.doubtful.cmp(&o.doubtful))
            .then(self.h.total_cmp(&o.h))
            .then(self.element.cmp(&o.element))
            .then(o.seq.cmp(&self.seq))
    }
}

impl PartialOrd for Key {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}

/// A search node: state, next element, and its key.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SearchNode {
    pub key: Key,
    pub state: StateId,
    pub element: usize,
}

impl Ord for SearchNode {
    fn cmp(&self, o: &Self) -> Ordering {
        // BinaryHeap is a max-heap: reverse to pop the lowest key.
        o.key.cmp(&self.key)
    }
}

impl PartialOrd for SearchNode {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}

/// Min-priority queue of search nodes.
#[derive(Default, Debug, Clone)]
pub struct OpenList {
    heap: BinaryHeap<SearchNode>,
    next_seq: u64,
}

impl OpenList {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn push(
        &mut self,
        attempts: u32,
        remaining: u32,
        doubtful: bool,
        h: f64,
        state: StateId,
        element: usize,
    ) {
        let key = Key {
            attempts,
            remaining,
            doubtful,
            h,
            element: element as u32,
            seq: self.next_seq,
        };
        self.next_seq += 1;
        self.heap.push(SearchNode {
            key,
            state,
            element,
        });
    }

    pub fn pop(&mut self) -> Option<SearchNode> {
        self.heap.pop()
    }

    pub fn peek(&self) -> Option<&SearchNode> {
        self.heap.peek()
    }

    pub fn len(&self) -> usize {
        self.heap.len()
    }

    pub fn is_empty(&self) -> bool {
        self.heap.is_empty()
    }
}

impl OpenList {
    /// The `k` lowest-keyed nodes, lowest first, leaving the list as it was.
    pub fn peek_sorted(&mut self, k: usize) -> Vec<SearchNode> {
        let mut out = Vec::with_capacity(k);
        while out.len() < k {
            match self.heap.pop() {
                Some(n) => out.push(n),
                None => break,
            }
        }
        for n in &out {
            self.heap.push(*n);
        }
        out
    }
}
