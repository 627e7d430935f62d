//! The linear system of one set of nodes: the rows and columns of their
//! free DOFs, cut out of the whole structure's pattern in the structure's
//! own (AMD) order, and its factor's supernodal structure, cut out of the
//! complete structure's (see [`super::supernodal_llt`]).
//!
//! Why not factorise every subset on the whole pattern? DOFs of nodes that
//! nothing printed touches would have to be pinned (1 on the diagonal), and
//! the factorisation still pays for them: half of the duck costs as much as
//! all of it. Cut out, half of the duck's elements factorise about 5× faster
//! than the whole. Building a system is cheap (no symbolic factorisation)
//! and checkers cache them.
//!
//! A checker solves a subset on the system of the height blocks its active
//! nodes fall in (`StiffnessModel::node_block`), the block's other nodes
//! pinned: a system per block boundary crossed rather than per node, so
//! most calls of a search refactorise only what changed since the last.
//! The system depends on the active node set alone, never on which sets
//! were checked before, so a verdict is the same in every executor.

use faer::dyn_stack::StackReq;
use faer::sparse::linalg::cholesky::SymbolicCholesky;
use faer::sparse::SymbolicSparseColMat;
use faer::Par;

use super::supernodal_llt::{SupernodalPlan, SupernodalStructure};

/// `out` = A x for the symmetric A whose lower triangle has pattern `lower`
/// and values `values` (both halves of each off-diagonal entry).
pub(crate) fn lower_symmetric_times(
    lower: &SymbolicSparseColMat<usize>,
    values: &[f64],
    x: &[f64],
    out: &mut [f64],
) {
    let (cp, ri) = (lower.col_ptr(), lower.row_idx());
    out.fill(0.0);
    for j in 0..lower.ncols() {
        let mut below = 0.0;
        for k in cp[j]..cp[j + 1] {
            let i = ri[k];
            out[i] += values[k] * x[j];
            if i != j {
                below += values[k] * x[i];
            }
        }
        out[j] += below;
    }
}

/// Marks a DOF of a node that is fixed by its support (not an unknown).
pub const FIXED: u32 = u32::MAX;

/// Marks a global DOF that is not in this system.
pub(crate) const ABSENT: u32 = u32::MAX;

/// The free DOFs of the active nodes, their matrix pattern and factor structure.
pub(crate) struct ActiveSystem {
    /// Global (permuted) free DOF → index in this system, or [`ABSENT`].
    pub(crate) local_of: Vec<u32>,
    /// Index in this system → global free DOF, increasing.
    pub(crate) global_of: Vec<u32>,
    /// Lower triangle of this system's pattern; its value k is the whole
    /// structure's assembled value `gather[k]`.
    pub(crate) lower: SymbolicSparseColMat<usize>,
    pub(crate) gather: Vec<u32>,
    /// The numeric factorisation's plan; `None` when the active nodes have
    /// no free DOF (everything printed sits on fully fixed supports).
    pub(crate) plan: Option<SupernodalPlan>,
    /// faer's symbolic factorisation, kept for the complete structure only
    /// (the benchmark's baseline factorises with it).
    pub(crate) faer_symbolic: Option<SymbolicCholesky<usize>>,
    /// Workspace of the numeric factorisations.
    pub(crate) scratch: StackReq,
}

impl ActiveSystem {
    /// The complete structure's system: every free DOF, in order, with the
    /// structure of faer's symbolic factorisation of the whole pattern.
    pub(crate) fn complete(
        lower: &SymbolicSparseColMat<usize>,
        structure: SupernodalStructure,
        faer_symbolic: SymbolicCholesky<usize>,
    ) -> Self {
        let n = lower.ncols();
        let plan = (n > 0).then(|| SupernodalPlan::new(structure, lower));
        ActiveSystem {
            local_of: (0..n as u32).collect(),
            global_of: (0..n as u32).collect(),
            lower: lower.clone(),
            gather: (0..lower.row_idx().len() as u32).collect(),
            scratch: StackReq::any_of(&[
                plan.as_ref().map_or(StackReq::EMPTY, |p| p.scratch()),
                faer_symbolic.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default()),
                faer_symbolic.solve_in_place_scratch::<f64>(1, Par::Seq),
            ]),
            plan,
            faer_symbolic: Some(faer_symbolic),
        }
    }

    /// The system of the free DOFs of nodes with `active[node]`, cut out of
    /// the whole structure's pattern `whole` (its lower triangle) and
    /// factor structure; `node_dofs[n]` are node n's global DOFs or [`FIXED`].
    pub(crate) fn new(
        node_dofs: &[[u32; 6]],
        whole: &SymbolicSparseColMat<usize>,
        structure: &SupernodalStructure,
        active: &[bool],
    ) -> Self {
        let n_free = whole.ncols();
        let mut local_of = vec![ABSENT; n_free];
        for (node, dofs) in node_dofs.iter().enumerate() {
            if active[node] {
                for &d in dofs {
                    if d != FIXED {
                        local_of[d as usize] = 0;
                    }
                }
            }
        }
        // Number in global order, so the structure's ordering carries over.
        let mut global_of = Vec::with_capacity(n_free);
        for (g, l) in local_of.iter_mut().enumerate() {
            if *l != ABSENT {
                *l = global_of.len() as u32;
                global_of.push(g as u32);
            }
        }
        let n = global_of.len();

        // Cut the lower triangle out of the structure's pattern.
        let (cp, ri) = (whole.col_ptr(), whole.row_idx());
        let mut col_ptr = Vec::with_capacity(n + 1);
        let mut row_idx = Vec::with_capacity(ri.len());
        let mut gather = Vec::with_capacity(ri.len());
        col_ptr.push(0);
        for &g in &global_of {
            let g = g as usize;
            let (lo, hi) = (cp[g], cp[g + 1]);
            for (k, &r) in (lo..hi).zip(&ri[lo..hi]) {
                let l = local_of[r];
                if l != ABSENT {
                    row_idx.push(l as usize);
                    gather.push(k as u32);
                }
            }
            col_ptr.push(row_idx.len());
        }
        // Rows stay sorted: the renumbering keeps the global order.
        let lower = SymbolicSparseColMat::new_checked(n, n, col_ptr, None, row_idx);
        let plan =
            (n > 0).then(|| SupernodalPlan::new(structure.restrict(&local_of, ABSENT, n), &lower));
        ActiveSystem {
            scratch: plan.as_ref().map_or(StackReq::EMPTY, |p| p.scratch()),
            local_of,
            global_of,
            lower,
            gather,
            plan,
            faer_symbolic: None,
        }
    }

    /// Bytes this system holds, the factor's values not included.
    pub(crate) fn memory_bytes(&self) -> usize {
        4 * (self.local_of.len() + self.global_of.len() + self.gather.len())
            + 8 * (self.lower.col_ptr().len() + self.lower.row_idx().len())
            + self.plan.as_ref().map_or(0, |p| p.memory_bytes())
    }

    /// Unknowns of this system.
    pub(crate) fn dofs(&self) -> usize {
        self.global_of.len()
    }

    /// Nonzeros of this system's Cholesky factor (as stored: supernodal
    /// blocks, explicit zeros included).
    pub(crate) fn factor_nnz(&self) -> usize {
        self.plan.as_ref().map_or(0, |p| p.len_val())
    }
}
