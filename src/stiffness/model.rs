//! What does not change between STIFF calls on subsets of one structure:
//! element matrices and loads, the free-DOF numbering, one fill-reducing
//! ordering of the *whole* structure, its matrix pattern, the supernodal
//! structure of its Cholesky factor, and for every element the positions
//! its entries scatter to in that pattern.
//!
//! A subset is solved on the rows and columns of its active DOFs only (see
//! [`super::active_system`]), in the same order restricted to them, so one
//! AMD ordering and one symbolic factorisation serve every subset.

use std::sync::Arc;

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::sparse::linalg::amd;
use faer::sparse::{SymbolicSparseColMat, SymbolicSparseColMatRef};

use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, CholeskySymbolicParams, SymbolicCholeskyRaw, SymmetricOrdering,
};
use faer::sparse::linalg::SupernodalThreshold;
use faer::Side;

use super::active_system::{ActiveSystem, FIXED};
use super::element::{global_stiffness, self_weight_load};
use super::supernodal_llt::SupernodalStructure;
use crate::problem::Problem;

/// Per-structure precomputation for [`super::StiffnessChecker`].
pub struct StiffnessModel {
    pub(crate) n_nodes: usize,
    pub(crate) element_nodes: Vec<[usize; 2]>,
    pub(crate) grounded: Vec<bool>,
    /// Per node, the (permuted) index of each of its 6 DOFs, or [`FIXED`].
    pub(crate) node_dofs: Vec<[u32; 6]>,
    pub(crate) n_free: usize,
    /// Nodes with at least one free DOF.
    pub(crate) free_nodes: usize,
    /// Element e's stiffness entries: `entry_pos[entry_ptr[e]..entry_ptr[e+1]]`
    /// index into the values of [`Self::lower`], `entry_val` holds what to add.
    pub(crate) entry_ptr: Vec<usize>,
    pub(crate) entry_pos: Vec<u32>,
    pub(crate) entry_val: Vec<f64>,
    /// Element e's load entries (free DOFs only), same layout.
    pub(crate) load_ptr: Vec<usize>,
    pub(crate) load_dof: Vec<u32>,
    pub(crate) load_val: Vec<f64>,
    /// The same entries by where they add to: value position p gets
    /// `entry_val[k]` for each `(e, k)` in `by_pos[by_pos_ptr[p]..by_pos_ptr[p+1]]`,
    /// in increasing e (and k), the order a whole assembly adds them in.
    pub(crate) by_pos_ptr: Vec<usize>,
    pub(crate) by_pos: Vec<(u32, u32)>,
    /// The loads likewise, by DOF.
    pub(crate) by_dof_ptr: Vec<usize>,
    pub(crate) by_dof: Vec<(u32, u32)>,
    /// Lower triangle of the whole structure's matrix pattern, permuted
    /// (rows sorted in each column): what assembly writes into.
    pub(crate) lower: SymbolicSparseColMat<usize>,
    /// Supernodes of the complete structure's factor; every active-node
    /// system's structure is cut out of it.
    pub(crate) structure: SupernodalStructure,
    /// The system with every node active (the complete structure).
    pub(crate) complete: Arc<ActiveSystem>,
    /// Per node with a free DOF, its block (else [`NO_BLOCK`]): the free
    /// nodes in order of height, [`PIN_BLOCK_NODES`] to a block. A subset
    /// is solved on the system of every block it touches, with the DOFs of
    /// the block's untouched nodes pinned (see [`super::StiffnessChecker`]).
    pub(crate) node_block: Vec<u32>,
    pub(crate) blocks: usize,
}

/// The block of a node without free DOFs.
pub(crate) const NO_BLOCK: u32 = u32::MAX;

/// Free nodes per block of [`StiffnessModel::node_block`]. A search adds or
/// removes elements roughly by height, so a block's nodes come and go
/// together: the system changes (and is factorised in full) when a block
/// is first touched or last left, not at every node, and in between a
/// partial refactorisation redoes only what the pinned or freed node
/// changed. STIFF calls of a search replayed (`bench stiffness`, mean per
/// call, one node a block → 16): duck REGRESSION 0.207 → 0.144 ms and
/// PROGRESSION 0.209 → 0.144 ms (233 → 15 systems built); DJMM_bridge
/// REGRESSION 3.82 → 3.66 ms, PROGRESSION 4.04 → 2.80 ms (1290 → 81).
/// 8 and 32 nodes were no faster on the duck.
pub(crate) const PIN_BLOCK_NODES: usize = 16;

impl std::fmt::Debug for StiffnessModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("StiffnessModel")
            .field("nodes", &self.n_nodes)
            .field("elements", &self.element_nodes.len())
            .field("free_dofs", &self.n_free)
            .field("factor_nnz", &self.factor_nnz())
            .finish()
    }
}

impl StiffnessModel {
    /// Precomputes everything for `problem` (valid problems only: nonzero lengths).
    pub fn new(problem: &Problem) -> Self {
        let n_nodes = problem.nodes.len();
        let n_el = problem.elements.len();
        // Free DOF numbering in node order first; permuted below.
        let mut natural = vec![[FIXED; 6]; n_nodes];
        let mut n_free = 0usize;
        for (i, node) in problem.nodes.iter().enumerate() {
            for d in 0..6 {
                if !(node.is_grounded && node.fixities[d]) {
                    natural[i][d] = n_free as u32;
                    n_free += 1;
                }
            }
        }
        let el_dofs = |nd: &Vec<[u32; 6]>, e: usize| -> [u32; 12] {
            let [a, b] = problem.elements[e].nodes;
            let mut out = [FIXED; 12];
            out[..6].copy_from_slice(&nd[a]);
            out[6..].copy_from_slice(&nd[b]);
            out
        };
        // Every pair (a, b), a < b, of free DOFs that some element couples.
        let coupled_pairs = |nd: &Vec<[u32; 6]>, visit: &mut dyn FnMut(usize, usize)| {
            for e in 0..n_el {
                let dofs = el_dofs(nd, e);
                for &a in &dofs {
                    for &b in &dofs {
                        if a != FIXED && b != FIXED && a < b {
                            visit(a as usize, b as usize);
                        }
                    }
                }
            }
        };

        // Upper pattern in natural numbering, for the ordering.
        let mut cols: Vec<Vec<usize>> = (0..n_free).map(|j| vec![j]).collect();
        coupled_pairs(&natural, &mut |a, b| cols[b].push(a));
        let natural_upper = csc_from_columns(n_free, &mut cols);
        // AMD on the DOF graph. (AMD on the node graph with each node's DOFs
        // kept together gave 12% more fill on duck.json: 129.7k vs 115.6k.)
        let (perm, _perm_inv) = amd_order(natural_upper.as_ref());

        // Permuted numbering: new index of natural dof k is perm_inv[k].
        let mut inv = vec![0usize; n_free];
        for (new, &old) in perm.iter().enumerate() {
            inv[old] = new;
        }
        let node_dofs: Vec<[u32; 6]> = natural
            .iter()
            .map(|d| {
                d.map(|k| {
                    if k == FIXED {
                        FIXED
                    } else {
                        inv[k as usize] as u32
                    }
                })
            })
            .collect();

        // Both triangles of the permuted pattern.
        let mut lower_cols: Vec<Vec<usize>> = (0..n_free).map(|j| vec![j]).collect();
        let mut upper_cols = lower_cols.clone();
        coupled_pairs(&node_dofs, &mut |a, b| {
            // (row, col): lower holds (b, a), upper holds (a, b).
            lower_cols[a].push(b);
            upper_cols[b].push(a);
        });
        let lower = csc_from_columns(n_free, &mut lower_cols);
        let upper = csc_from_columns(n_free, &mut upper_cols);

        let position = |r: usize, c: usize| -> u32 {
            let (r, c) = (r.max(c), r.min(c));
            let cp = lower.col_ptr();
            let rows = &lower.row_idx()[cp[c]..cp[c + 1]];
            (cp[c] + rows.binary_search(&r).expect("entry in pattern")) as u32
        };

        let mut entry_ptr = vec![0usize];
        let (mut entry_pos, mut entry_val) = (Vec::new(), Vec::new());
        let mut load_ptr = vec![0usize];
        let (mut load_dof, mut load_val) = (Vec::new(), Vec::new());
        for e in 0..n_el {
            let dofs = el_dofs(&node_dofs, e);
            let k =
                global_stiffness(problem, e).expect("valid problems have no zero-length element");
            for i in 0..12 {
                for j in i..12 {
                    if dofs[i] != FIXED && dofs[j] != FIXED {
                        entry_pos.push(position(dofs[i] as usize, dofs[j] as usize));
                        entry_val.push(k[(i, j)]);
                    }
                }
            }
            entry_ptr.push(entry_pos.len());
            let f = self_weight_load(problem, e);
            for i in 0..12 {
                if dofs[i] != FIXED {
                    load_dof.push(dofs[i]);
                    load_val.push(f[i]);
                }
            }
            load_ptr.push(load_dof.len());
        }

        let faer_symbolic = factorize_symbolic_cholesky(
            upper.as_ref(),
            Side::Upper,
            // Already in a fill-reducing order (AMD above).
            SymmetricOrdering::Identity,
            // Supernodal always: faer's automatic choice picks the simplicial
            // kernel for these frames, 2.6× slower on klein_bottle (1.45 vs 0.57 ms).
            CholeskySymbolicParams {
                supernodal_flop_ratio_threshold: SupernodalThreshold::FORCE_SUPERNODAL,
                ..Default::default()
            },
        )
        .expect("symbolic Cholesky of a valid pattern");
        let structure = match faer_symbolic.raw() {
            SymbolicCholeskyRaw::Supernodal(s) => SupernodalStructure::from_faer(s),
            // Only for a structure without free DOFs.
            SymbolicCholeskyRaw::Simplicial(_) => SupernodalStructure::empty(),
        };
        let (by_pos_ptr, by_pos) = by_target(&entry_ptr, &entry_pos, lower.row_idx().len());
        let (by_dof_ptr, by_dof) = by_target(&load_ptr, &load_dof, n_free);
        let mut by_height: Vec<usize> = (0..n_nodes)
            .filter(|&n| node_dofs[n].iter().any(|&k| k != FIXED))
            .collect();
        by_height.sort_by(|&a, &b| {
            let (za, zb) = (
                problem.nodes[a].position_m[2],
                problem.nodes[b].position_m[2],
            );
            za.total_cmp(&zb).then(a.cmp(&b))
        });
        let mut node_block = vec![NO_BLOCK; n_nodes];
        for (i, &n) in by_height.iter().enumerate() {
            node_block[n] = (i / PIN_BLOCK_NODES) as u32;
        }
        let blocks = by_height.len().div_ceil(PIN_BLOCK_NODES);
        let model = StiffnessModel {
            node_block,
            blocks,
            n_nodes,
            element_nodes: problem.elements.iter().map(|e| e.nodes).collect(),
            grounded: problem.nodes.iter().map(|n| n.is_grounded).collect(),
            free_nodes: node_dofs
                .iter()
                .filter(|d| d.iter().any(|&k| k != FIXED))
                .count(),
            node_dofs,
            n_free,
            entry_ptr,
            entry_pos,
            entry_val,
            load_ptr,
            load_dof,
            load_val,
            by_pos_ptr,
            by_pos,
            by_dof_ptr,
            by_dof,
            complete: Arc::new(ActiveSystem::complete(
                &lower,
                structure.clone(),
                faer_symbolic,
            )),
            lower,
            structure,
        };
        model
    }

    /// Number of unknowns of the full structure's system.
    pub fn free_dofs(&self) -> usize {
        self.n_free
    }

    /// Bytes the complete structure's system holds (a cached active-node
    /// system of a subset holds at most as much), the factor's values not
    /// included.
    pub fn system_bytes(&self) -> usize {
        self.complete.memory_bytes()
    }

    /// Nonzeros of the Cholesky factor of the complete structure.
    pub fn factor_nnz(&self) -> usize {
        self.complete.factor_nnz()
    }

    pub fn element_count(&self) -> usize {
        self.element_nodes.len()
    }

    /// The height block of `node` (see [`super::active_system`]), `None`
    /// for a node without free DOFs.
    pub fn node_block(&self, node: usize) -> Option<usize> {
        self.node_block
            .get(node)
            .filter(|&&b| b != NO_BLOCK)
            .map(|&b| b as usize)
    }

    /// Number of height blocks.
    pub fn blocks(&self) -> usize {
        self.blocks
    }
}

/// Sorted, deduplicated CSC pattern from per-column row lists.
fn csc_from_columns(n: usize, cols: &mut [Vec<usize>]) -> SymbolicSparseColMat<usize> {
    let mut col_ptr = Vec::with_capacity(n + 1);
    let mut row_idx = Vec::new();
    col_ptr.push(0);
    for c in cols.iter_mut() {
        c.sort_unstable();
        c.dedup();
        row_idx.extend_from_slice(c);
        col_ptr.push(row_idx.len());
    }
    SymbolicSparseColMat::new_checked(n, n, col_ptr, None, row_idx)
}

/// Approximate minimum degree ordering: (perm, perm_inv), perm[new] = old.
fn amd_order(a: SymbolicSparseColMatRef<'_, usize>) -> (Vec<usize>, Vec<usize>) {
    let n = a.nrows();
    let mut perm = vec![0usize; n];
    let mut perm_inv = vec![0usize; n];
    let mut mem = MemBuffer::new(amd::order_scratch::<usize>(n, a.compute_nnz()));
    amd::order(
        &mut perm,
        &mut perm_inv,
        a,
        amd::Control::default(),
        MemStack::new(&mut mem),
    )
    .expect("AMD ordering");
    (perm, perm_inv)
}

/// Per-element entries (`ptr`, `target`) regrouped by target (a value
/// position or a DOF among `n`): for each target, its `(element, entry)`
/// pairs in increasing element and entry order.
fn by_target(ptr: &[usize], target: &[u32], n: usize) -> (Vec<usize>, Vec<(u32, u32)>) {
    let mut start = vec![0usize; n + 1];
    for &t in target {
        start[t as usize + 1] += 1;
    }
    for i in 0..n {
        start[i + 1] += start[i];
    }
    let mut next = start.clone();
    let mut out = vec![(0u32, 0u32); target.len()];
    for e in 0..ptr.len() - 1 {
        for k in ptr[e]..ptr[e + 1] {
            let t = target[k] as usize;
            out[next[t]] = (e as u32, k as u32);
            next[t] += 1;
        }
    }
    (start, out)
}
