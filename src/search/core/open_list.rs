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

/// The successors of one state that are not in the heap yet: only the
/// head is. Their keys share the state's attempts (0), remaining and
/// insertion number.
#[derive(Debug, Clone)]
struct Batch {
    state: StateId,
    remaining: u32,
    seq: u64,
    members: Members,
    /// The head: an index into `List`; for `Bits`, a position in the open
    /// list's element order (below its length) or, past it, in `doubtful`.
    next: usize,
}

/// A batch's members, in the smaller of two forms.
#[derive(Debug, Clone)]
enum Members {
    /// Sorted by key, each its element with its `doubtful` flag in the top
    /// bit: 4 bytes a member (few successors, as in PROGRESSION).
    List(Vec<u32>),
    /// The members that are not doubtful as one bit per element, visited
    /// in [`OpenList`]'s fixed element order by (h, element), then the
    /// doubtful ones, sorted: n / 8 bytes (REGRESSION, whose successors
    /// are most of the printed elements).
    Bits { bits: Vec<u64>, doubtful: Vec<u32> },
}

const DOUBTFUL_BIT: u32 = 1 << 31;

/// Min-priority queue of search nodes.
///
/// A state's successors go in as one batch whose head alone sits in the
/// heap: REGRESSION pushes every printed element of every state it
/// expands, and with one heap node each the list held 20 M nodes (1 GB)
/// by the end of DJMM_bridge while the search took a few thousand of
/// them; as batches of bits, 5 MB. The nodes pop in the same order as
/// with one heap node each: a batch's members are sorted by their keys,
/// they differ in their elements (so insertion numbers never decide
/// between them), and the batch's one insertion number orders them
/// against every other node as each member's own did.
#[derive(Default, Debug, Clone)]
pub struct OpenList {
    /// Nodes, each with the batch it heads (`None`: pushed on its own).
    heap: BinaryHeap<(SearchNode, Option<u32>)>,
    batches: Vec<Batch>,
    /// Batches emptied, to be reused.
    free: Vec<u32>,
    /// h(e) of the batches' members (see [`Self::with_priority`]).
    priority: Vec<f64>,
    /// Every element, by (h, element): the order of a `Bits` batch.
    order: Vec<u32>,
    len: usize,
    next_seq: u64,
}

impl OpenList {
    pub fn new() -> Self {
        Self::default()
    }

    /// h(e) as the batches of successors take it.
    pub fn priority(&self, e: usize) -> f64 {
        self.priority[e]
    }

    /// An open list whose batches of successors take h(e) = `priority[e]`.
    pub fn with_priority(priority: Vec<f64>) -> Self {
        let mut order: Vec<u32> = (0..priority.len() as u32).collect();
        order.sort_unstable_by(|&a, &b| {
            priority[a as usize]
                .total_cmp(&priority[b as usize])
                .then(a.cmp(&b))
        });
        OpenList {
            priority,
            order,
            ..Self::default()
        }
    }

    /// Every element by (h, element), lowest first: the order in which the
    /// nodes of one state at one attempt pop (without nogoods).
    pub fn element_order(&self) -> &[u32] {
        &self.order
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
        self.len += 1;
        self.heap.push((
            SearchNode {
                key,
                state,
                element,
            },
            None,
        ));
    }

    /// Pushes the first-attempt nodes ⟨`state`, e⟩ for each `(e,
    /// doubtful)` of `successors` (distinct elements), with h(e) from
    /// [`Self::with_priority`]: the same nodes, popped in the same order,
    /// as one [`Self::push`] each.
    pub fn push_successors(
        &mut self,
        remaining: u32,
        state: StateId,
        successors: &[(usize, bool)],
    ) {
        if successors.is_empty() {
            return;
        }
        let p = &self.priority;
        let n = p.len();
        let by_key = |a: &u32, b: &u32| {
            let key = |m: u32| {
                let e = m & !DOUBTFUL_BIT;
                ((m & DOUBTFUL_BIT) != 0, p[e as usize], e)
            };
            let (x, y) = (key(*a), key(*b));
            x.0.cmp(&y.0).then(x.1.total_cmp(&y.1)).then(x.2.cmp(&y.2))
        };
        let members = if 32 * successors.len() > n {
            let mut bits = vec![0u64; n.div_ceil(64)];
            let mut doubtful = Vec::new();
            for &(e, d) in successors {
                if d {
                    doubtful.push(e as u32);
                } else {
                    bits[e / 64] |= 1 << (e % 64);
                }
            }
            doubtful.sort_unstable_by(by_key);
            Members::Bits { bits, doubtful }
        } else {
            let mut list: Vec<u32> = successors
                .iter()
                .map(|&(e, d)| {
                    debug_assert!((e as u32) < DOUBTFUL_BIT, "element index fits");
                    e as u32 | if d { DOUBTFUL_BIT } else { 0 }
                })
                .collect();
            list.sort_unstable_by(by_key);
            Members::List(list)
        };
        let batch = Batch {
            state,
            remaining,
            seq: self.next_seq,
            members,
            next: 0,
        };
        self.next_seq += successors.len() as u64;
        self.len += successors.len();
        let b = match self.free.pop() {
            Some(b) => {
                self.batches[b as usize] = batch;
                b
            }
            None => {
                self.batches.push(batch);
                (self.batches.len() - 1) as u32
            }
        };
        self.push_head(b);
    }

    /// The heap entry of batch `b`'s member at or after its `next`, or
    /// the batch freed when none is left.
    fn push_head(&mut self, b: u32) {
        let batch = &mut self.batches[b as usize];
        let head = match &batch.members {
            Members::List(list) => list
                .get(batch.next)
                .map(|&m| (m & !DOUBTFUL_BIT, m & DOUBTFUL_BIT != 0)),
            Members::Bits { bits, doubtful } => {
                let n = self.order.len();
                while batch.next < n {
                    let e = self.order[batch.next] as usize;
                    if bits[e / 64] & (1 << (e % 64)) != 0 {
                        break;
                    }
                    batch.next += 1;
                }
                match batch.next.checked_sub(n) {
                    None => Some((self.order[batch.next], false)),
                    Some(j) => doubtful.get(j).map(|&e| (e, true)),
                }
            }
        };
        let Some((element, doubtful)) = head else {
            batch.members = Members::List(Vec::new());
            self.free.push(b);
            return;
        };
        let element = element as usize;
        let node = SearchNode {
            key: Key {
                attempts: 0,
                remaining: batch.remaining,
                doubtful,
                h: self.priority[element],
                element: element as u32,
                seq: batch.seq,
            },
            state: batch.state,
            element,
        };
        self.heap.push((node, Some(b)));
    }

    pub fn pop(&mut self) -> Option<SearchNode> {
        let (node, batch) = self.heap.pop()?;
        self.len -= 1;
        if let Some(b) = batch {
            self.batches[b as usize].next += 1;
            self.push_head(b);
        }
        Some(node)
    }

    pub fn peek(&self) -> Option<&SearchNode> {
        self.heap.peek().map(|(node, _)| node)
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

impl OpenList {
    /// The `k` lowest-keyed nodes, lowest first, leaving the list as it
    /// was (the same nodes in the same order; those taken from batches go
    /// back as nodes of their own, with their keys).
    pub fn peek_sorted(&mut self, k: usize) -> Vec<SearchNode> {
        let mut out = Vec::with_capacity(k);
        while out.len() < k {
            match self.pop() {
                Some(n) => out.push(n),
                None => break,
            }
        }
        for n in &out {
            self.len += 1;
            self.heap.push((*n, None));
        }
        out
    }
}
