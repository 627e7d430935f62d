//! The linear system of one set of active nodes: the rows and columns of
//! their free DOFs, cut out of the whole structure's pattern in the
//! structure's own (AMD) order, and its symbolic Cholesky factorisation.
//!
//! Why not factorise every subset on the whole pattern? DOFs of nodes that
//! nothing printed touches would have to be pinned (1 on the diagonal), and
//! the factorisation still pays for them: half of the duck costs as much as
//! all of it. Cut out, half of the duck's elements factorise about 5× faster
//! than the whole, and the symbolic step (a fraction of one numeric
//! factorisation) is shared by every subset with the same active nodes,
//! which is most of what a search asks about: removing or adding one element
//! changes the active nodes only when that element ends at a node of its own.
//!
//! The system depends on the active node set alone, never on which sets
//! were checked before, so a verdict is the same in every executor.

use faer::dyn_stack::StackReq;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, CholeskySymbolicParams, SymbolicCholesky, SymbolicCholeskyRaw,
    SymmetricOrdering,
};
use faer::sparse::linalg::SupernodalThreshold;
use faer::sparse::SymbolicSparseColMat;
use faer::{Par, Side};

use super::model::{StiffnessModel, FIXED};

/// Marks a global DOF that is not in this system.
pub(crate) const ABSENT: u32 = u32::MAX;

/// The free DOFs of the active nodes, their matrix pattern and symbolic factor.
pub(crate) struct ActiveSystem {
    /// Global (permuted) free DOF → index in this system, or [`ABSENT`].
    pub(crate) local_of: Vec<u32>,
    /// Index in this system → global free DOF, increasing.
    pub(crate) global_of: Vec<u32>,
    /// Lower triangle of this system's pattern; its value k is the whole
    /// structure's assembled value `gather[k]`.
    pub(crate) lower: SymbolicSparseColMat<usize>,
    pub(crate) gather: Vec<u32>,
    /// `None` when the active nodes have no free DOF (everything printed sits
    /// on fully fixed supports).
    pub(crate) symbolic: Option<SymbolicCholesky<usize>>,
    /// Workspace of the numeric factorisation and the solve.
    pub(crate) scratch: StackReq,
}

impl ActiveSystem {
    /// The system of no DOF at all.
    pub(crate) fn empty() -> Self {
        ActiveSystem {
            local_of: Vec::new(),
            global_of: Vec::new(),
            lower: SymbolicSparseColMat::new_checked(0, 0, vec![0], None, Vec::new()),
            gather: Vec::new(),
            symbolic: None,
            scratch: StackReq::EMPTY,
        }
    }

    /// The system of the free DOFs of nodes with `active[node]`.
    pub(crate) fn new(model: &StiffnessModel, active: &[bool]) -> Self {
        let mut local_of = vec![ABSENT; model.n_free];
        for (node, dofs) in model.node_dofs.iter().enumerate() {
            if active[node] {
                for &d in dofs {
                    if d != FIXED {
                        local_of[d as usize] = 0;
                    }
                }
            }
        }
        // Number in global order, so the structure's ordering carries over.
        let mut global_of = Vec::new();
        for (g, l) in local_of.iter_mut().enumerate() {
            if *l != ABSENT {
                *l = global_of.len() as u32;
                global_of.push(g as u32);
            }
        }
        let n = global_of.len();
        if n == 0 {
            return ActiveSystem {
                local_of,
                ..ActiveSystem::empty()
            };
        }

        // Cut both triangles out of the structure's pattern.
        let cut = |pattern: &SymbolicSparseColMat<usize>, gather: Option<&mut Vec<u32>>| {
            let (cp, ri) = (pattern.col_ptr(), pattern.row_idx());
            let mut col_ptr = Vec::with_capacity(n + 1);
            let mut row_idx = Vec::new();
            let mut positions = Vec::new();
            col_ptr.push(0);
            for &g in &global_of {
                let g = g as usize;
                for k in cp[g]..cp[g + 1] {
                    let l = local_of[ri[k]];
                    if l != ABSENT {
                        row_idx.push(l as usize);
                        positions.push(k as u32);
                    }
                }
                col_ptr.push(row_idx.len());
            }
            if let Some(gather) = gather {
                *gather = positions;
            }
            // Rows stay sorted: the renumbering keeps the global order.
            SymbolicSparseColMat::new_checked(n, n, col_ptr, None, row_idx)
        };
        let mut gather = Vec::new();
        let lower = cut(&model.lower, Some(&mut gather));
        let upper = cut(&model.upper, None);

        let symbolic = factorize_symbolic_cholesky(
            upper.as_ref(),
            Side::Upper,
            // Already in a fill-reducing order (the structure's AMD).
            SymmetricOrdering::Identity,
            // Supernodal always: faer's automatic choice picks the simplicial
            // kernel for these frames, 2.6× slower on klein_bottle (1.45 vs 0.57 ms).
            CholeskySymbolicParams {
                supernodal_flop_ratio_threshold: SupernodalThreshold::FORCE_SUPERNODAL,
                ..Default::default()
            },
        )
        .expect("symbolic Cholesky of a valid pattern");
        debug_assert!(matches!(symbolic.raw(), SymbolicCholeskyRaw::Supernodal(_)));
        let scratch = StackReq::any_of(&[
            symbolic.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default()),
            symbolic.solve_in_place_scratch::<f64>(1, Par::Seq),
        ]);
        ActiveSystem {
            local_of,
            global_of,
            lower,
            gather,
            symbolic: Some(symbolic),
            scratch,
        }
    }

    /// Unknowns of this system.
    pub(crate) fn dofs(&self) -> usize {
        self.global_of.len()
    }

    /// Nonzeros of this system's Cholesky factor.
    pub(crate) fn factor_nnz(&self) -> usize {
        self.symbolic.as_ref().map_or(0, |s| s.len_val())
    }
}
