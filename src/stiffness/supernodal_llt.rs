//! A left-looking supernodal LLᵀ on faer's symbolic structure that can
//! refactorise only the supernodes a change reaches.
//!
//! Supernode s of L depends on the matrix columns in s and on the
//! supernodes below it in the elimination tree, nothing else. When the
//! next printed set differs from the last in a few elements on the same
//! active-node system, only the columns those elements touch change, and
//! only their supernodes and the supernodes' ancestors need recomputing;
//! the rest of L stays. Every supernode is computed by the same sequence
//! of operations whether or not its neighbours were recomputed, so a
//! partial refactorisation gives the bits of a full one: answers never
//! depend on the calls before.
//!
//! The supernodal structure of an active-node system is the complete
//! structure's (faer's symbolic factorisation, once per problem) with the
//! inactive rows and columns struck out. That is a valid structure for the
//! smaller matrix: a fill path among the active DOFs is one in the whole
//! structure, and the row-subtree property survives the deletion. It costs
//! a scan of L's row indices instead of a symbolic factorisation, and on
//! the duck its flops equal a fresh symbolic's to within 2 % at every
//! size tried (the relaxed supernodes of a fresh one carry as many zeros).
//!
//! Dense work goes to faer (GEMM, dense Cholesky, triangular solve).

use faer::dyn_stack::{MemStack, StackReq};
use faer::linalg::cholesky::llt::factor::{
    cholesky_in_place, cholesky_in_place_scratch, LltRegularization,
};
use faer::linalg::matmul::matmul;
use faer::linalg::matmul::triangular::{matmul_with_conj, BlockStructure};
use faer::linalg::triangular_solve::solve_lower_triangular_in_place;
use faer::reborrow::{Reborrow, ReborrowMut};
use faer::sparse::linalg::cholesky::supernodal::SymbolicSupernodalCholesky;
use faer::sparse::SymbolicSparseColMat;
use faer::{Accum, Conj, MatMut, MatRef, Par};

const ROOT: u32 = u32::MAX;

/// One update of supernode s by a descendant d: rows `r0..r0 + m2` of d's
/// block, of which the first `m1` fall in s's columns.
#[derive(Clone, Copy, Debug)]
struct Update {
    d: u32,
    r0: u32,
    m1: u32,
    m2: u32,
    /// Start of this update's rows' positions in s's block, in `rel`.
    rel: u32,
    /// Those positions are consecutive: the update goes straight into s.
    contiguous: bool,
    /// Otherwise its rows split into runs of consecutive positions
    /// (`runs[run0..run0 + n_runs]`), scattered a run at a time.
    run0: u32,
    n_runs: u32,
}

/// Supernodes of L: their columns and the rows below them (each
/// supernode's "pattern"), in elimination order.
#[derive(Clone, Debug)]
pub(crate) struct SupernodalStructure {
    n: usize,
    begin: Vec<usize>,
    end: Vec<usize>,
    row_ptr: Vec<usize>,
    rows: Vec<usize>,
}

impl SupernodalStructure {
    pub(crate) fn empty() -> Self {
        SupernodalStructure {
            n: 0,
            begin: Vec::new(),
            end: Vec::new(),
            row_ptr: vec![0],
            rows: Vec::new(),
        }
    }

    pub(crate) fn from_faer(symbolic: &SymbolicSupernodalCholesky<usize>) -> Self {
        let ns = symbolic.n_supernodes();
        let mut row_ptr = vec![0];
        let mut rows = Vec::new();
        for s in 0..ns {
            rows.extend_from_slice(
                &symbolic.row_idx()[symbolic.col_ptr_for_row_idx()[s]..]
                    [..symbolic.nnz_per_super()[s]],
            );
            row_ptr.push(rows.len());
        }
        SupernodalStructure {
            n: symbolic.nrows(),
            begin: symbolic.supernode_begin()[..ns].to_vec(),
            end: symbolic.supernode_end()[..ns].to_vec(),
            row_ptr,
            rows,
        }
    }

    /// This structure on the DOFs with `local_of[dof] != absent`,
    /// renumbered to those values (which keep the order): struck-out rows
    /// and columns, and supernodes left without a column, are dropped.
    pub(crate) fn restrict(&self, local_of: &[u32], absent: u32, n_local: usize) -> Self {
        let mut out = SupernodalStructure {
            n: n_local,
            begin: Vec::new(),
            end: Vec::new(),
            row_ptr: vec![0],
            rows: Vec::new(),
        };
        for s in 0..self.begin.len() {
            let mut cols = (self.begin[s]..self.end[s]).filter(|&j| local_of[j] != absent);
            let Some(first) = cols.next() else {
                continue;
            };
            let count = 1 + cols.count();
            let first = local_of[first] as usize;
            out.begin.push(first);
            out.end.push(first + count);
            out.rows.extend(
                self.rows[self.row_ptr[s]..self.row_ptr[s + 1]]
                    .iter()
                    .map(|&r| local_of[r])
                    .filter(|&l| l != absent)
                    .map(|l| l as usize),
            );
            out.row_ptr.push(out.rows.len());
        }
        out
    }

    fn pattern(&self, s: usize) -> &[usize] {
        &self.rows[self.row_ptr[s]..self.row_ptr[s + 1]]
    }

    fn ncols(&self, s: usize) -> usize {
        self.end[s] - self.begin[s]
    }
}

/// Everything about one supernodal structure that the numeric loop needs.
pub(crate) struct SupernodalPlan {
    structure: SupernodalStructure,
    /// Start of supernode s's dense block (column-major, `nrows(s)` rows) in L's values.
    val_ptr: Vec<usize>,
    /// Rows of s's block: its own columns, then its pattern.
    nrows: Vec<usize>,
    parent: Vec<u32>,
    super_of_col: Vec<u32>,
    /// Matrix column j's lower entries go to these positions of L's values.
    a_col_ptr: Vec<usize>,
    a_to_l: Vec<u32>,
    update_ptr: Vec<usize>,
    updates: Vec<Update>,
    rel: Vec<u32>,
    /// Runs of the scattered updates: (first row in the update, length).
    runs: Vec<(u32, u32)>,
    /// Largest `m1 × m2` over the non-contiguous updates.
    max_temp: usize,
    max_cols: usize,
}

impl SupernodalPlan {
    /// The plan for `structure`, the factor of the matrix with lower pattern `lower`.
    pub(crate) fn new(structure: SupernodalStructure, lower: &SymbolicSparseColMat<usize>) -> Self {
        let st = &structure;
        let ns = st.begin.len();
        let n = st.n;
        let (begin, end) = (&st.begin, &st.end);
        let pattern = |s: usize| st.pattern(s);
        let ncols = |s: usize| st.ncols(s);
        let nrows: Vec<usize> = (0..ns).map(|s| ncols(s) + pattern(s).len()).collect();
        let mut val_ptr = Vec::with_capacity(ns + 1);
        val_ptr.push(0);
        for s in 0..ns {
            val_ptr.push(val_ptr[s] + nrows[s] * ncols(s));
        }
        let mut super_of_col = vec![0u32; n];
        for s in 0..ns {
            super_of_col[begin[s]..end[s]].fill(s as u32);
        }
        let parent: Vec<u32> = (0..ns)
            .map(|s| pattern(s).first().map_or(ROOT, |&r| super_of_col[r]))
            .collect();

        // Position of each global row within the block of the supernode
        // being processed; valid only for that supernode's rows.
        let mut local = vec![u32::MAX; n];
        let set_local = |local: &mut [u32], s: usize| {
            for j in begin[s]..end[s] {
                local[j] = (j - begin[s]) as u32;
            }
            for (i, &r) in pattern(s).iter().enumerate() {
                local[r] = (ncols(s) + i) as u32;
            }
        };

        // Matrix entries → L positions.
        let (cp, ri) = (lower.col_ptr(), lower.row_idx());
        let mut a_to_l = vec![0u32; ri.len()];
        for s in 0..ns {
            set_local(&mut local, s);
            for j in begin[s]..end[s] {
                let col = j - begin[s];
                for k in cp[j]..cp[j + 1] {
                    a_to_l[k] = (val_ptr[s] + local[ri[k]] as usize + col * nrows[s]) as u32;
                }
            }
        }

        // Which descendants update which supernode, in increasing d.
        let mut by_target: Vec<Vec<(u32, u32, u32, u32)>> = vec![Vec::new(); ns];
        for d in 0..ns {
            let p = pattern(d);
            let mut i = 0;
            while i < p.len() {
                let s = super_of_col[p[i]] as usize;
                let mut j = i;
                while j < p.len() && p[j] < end[s] {
                    j += 1;
                }
                by_target[s].push((
                    d as u32,
                    (ncols(d) + i) as u32,
                    (j - i) as u32,
                    (p.len() - i) as u32,
                ));
                i = j;
            }
        }
        let mut update_ptr = vec![0usize];
        let mut updates = Vec::new();
        let mut rel = Vec::new();
        let mut runs = Vec::new();
        let mut max_temp = 0;
        for (s, list) in by_target.iter().enumerate() {
            set_local(&mut local, s);
            for &(d, r0, m1, m2) in list {
                let start = rel.len();
                let rows = &pattern(d as usize)[r0 as usize - ncols(d as usize)..];
                rel.extend(rows.iter().map(|&r| local[r]));
                let mine = &rel[start..];
                let contiguous = mine.windows(2).all(|w| w[1] == w[0] + 1);
                let run0 = runs.len();
                if !contiguous {
                    max_temp = max_temp.max(m1 as usize * m2 as usize);
                    let mut first = 0;
                    for i in 1..=mine.len() {
                        if i == mine.len() || mine[i] != mine[i - 1] + 1 {
                            runs.push((first as u32, (i - first) as u32));
                            first = i;
                        }
                    }
                }
                updates.push(Update {
                    d,
                    r0,
                    m1,
                    m2,
                    rel: start as u32,
                    contiguous,
                    run0: run0 as u32,
                    n_runs: (runs.len() - run0) as u32,
                });
            }
            update_ptr.push(updates.len());
        }
        SupernodalPlan {
            max_cols: (0..ns).map(ncols).max().unwrap_or(0),
            val_ptr,
            nrows,
            parent,
            super_of_col,
            a_col_ptr: cp.to_vec(),
            a_to_l,
            update_ptr,
            updates,
            rel,
            runs,
            max_temp,
            structure,
        }
    }

    /// Bytes this plan holds (its index arrays).
    pub(crate) fn memory_bytes(&self) -> usize {
        let st = &self.structure;
        8 * (st.begin.len() + st.end.len() + st.row_ptr.len() + st.rows.len())
            + 8 * (self.val_ptr.len()
                + self.nrows.len()
                + self.a_col_ptr.len()
                + self.update_ptr.len())
            + 4 * (self.parent.len() + self.super_of_col.len() + self.a_to_l.len() + self.rel.len())
            + 8 * self.runs.len()
            + std::mem::size_of::<Update>() * self.updates.len()
    }

    /// Length of L's values.
    pub(crate) fn len_val(&self) -> usize {
        *self.val_ptr.last().unwrap_or(&0)
    }

    pub(crate) fn supernodes(&self) -> usize {
        self.structure.begin.len()
    }

    /// Workspace of [`Self::factor`], besides the temporary it allocates itself.
    pub(crate) fn scratch(&self) -> StackReq {
        cholesky_in_place_scratch::<f64>(self.max_cols, Par::Seq, Default::default())
    }

    /// Marks the supernodes whose values change when the matrix values go
    /// from `old` to `new` (same pattern): those holding a changed column,
    /// and their ancestors.
    pub(crate) fn mark_changed(&self, old: &[f64], new: &[f64], dirty: &mut [bool]) {
        dirty.fill(false);
        for j in 0..self.super_of_col.len() {
            let (lo, hi) = (self.a_col_ptr[j], self.a_col_ptr[j + 1]);
            if !same_bits(&old[lo..hi], &new[lo..hi]) {
                dirty[self.super_of_col[j] as usize] = true;
            }
        }
        // Parents come after their children.
        for s in 0..dirty.len() {
            if dirty[s] && self.parent[s] != ROOT {
                dirty[self.parent[s] as usize] = true;
            }
        }
    }

    /// Computes the supernodes marked in `dirty` (all of them for a fresh
    /// factorisation) of the Cholesky factor of the matrix with lower
    /// values `a`, into `l`. `Err(s)` when supernode s meets a non-positive
    /// pivot: the matrix is not positive definite and `l` is incomplete.
    pub(crate) fn factor(
        &self,
        a: &[f64],
        l: &mut [f64],
        dirty: &[bool],
        temp: &mut Vec<f64>,
        stack: &mut MemStack,
    ) -> Result<(), usize> {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2, checked just above.
            return unsafe { self.factor_avx2(a, l, dirty, temp, stack) };
        }
        self.factor_portable(a, l, dirty, temp, stack)
    }

    /// [`Self::factor`] compiled for AVX2: our own loops only copy and
    /// subtract element by element (the dense kernels are faer's, which
    /// picks its own), so the same bits as the portable build.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn factor_avx2(
        &self,
        a: &[f64],
        l: &mut [f64],
        dirty: &[bool],
        temp: &mut Vec<f64>,
        stack: &mut MemStack,
    ) -> Result<(), usize> {
        self.factor_portable(a, l, dirty, temp, stack)
    }

    #[inline(always)]
    fn factor_portable(
        &self,
        a: &[f64],
        l: &mut [f64],
        dirty: &[bool],
        temp: &mut Vec<f64>,
        stack: &mut MemStack,
    ) -> Result<(), usize> {
        assert_eq!(l.len(), self.len_val());
        if temp.len() < self.max_temp {
            temp.resize(self.max_temp, 0.0);
        }
        for s in 0..self.supernodes() {
            if !dirty[s] {
                continue;
            }
            let (nr, nc) = (self.nrows[s], self.structure.ncols(s));
            let (head, tail) = l.split_at_mut(self.val_ptr[s]);
            let block = &mut tail[..self.val_ptr[s + 1] - self.val_ptr[s]];
            block.fill(0.0);
            let base = self.val_ptr[s];
            for j in self.structure.begin[s]..self.structure.end[s] {
                for k in self.a_col_ptr[j]..self.a_col_ptr[j + 1] {
                    block[self.a_to_l[k] as usize - base] = a[k];
                }
            }
            let mut ls = MatMut::from_column_major_slice_mut(block, nr, nc);
            for u in &self.updates[self.update_ptr[s]..self.update_ptr[s + 1]] {
                let d = u.d as usize;
                let nd = self.structure.ncols(d);
                let ld = MatRef::from_column_major_slice(
                    &head[self.val_ptr[d]..self.val_ptr[d + 1]],
                    self.nrows[d],
                    nd,
                );
                let (r0, m1, m2) = (u.r0 as usize, u.m1 as usize, u.m2 as usize);
                let rows = ld.subrows(r0, m2);
                let (top, bottom) = rows.split_at_row(m1);
                let rel = &self.rel[u.rel as usize..][..m2];
                if u.contiguous {
                    let first = rel[0] as usize;
                    let dst = ls.rb_mut().submatrix_mut(first, first, m2, m1);
                    syrk_update(dst, Accum::Add, -1.0, top, bottom);
                } else {
                    // Into the temporary, then scattered; only its lower
                    // triangle (i ≥ k) is written and read.
                    let w = MatMut::from_column_major_slice_mut(&mut temp[..m1 * m2], m2, m1);
                    syrk_update(w, Accum::Replace, 1.0, top, bottom);
                    // A run at a time: consecutive rows go to consecutive
                    // positions (a node's DOFs stay together), so each run
                    // is one vectorised subtraction. Same operations, same bits.
                    let w = &temp[..m1 * m2];
                    let runs = &self.runs[u.run0 as usize..][..u.n_runs as usize];
                    for k in 0..m1 {
                        let col = rel[k] as usize;
                        let dst = ls
                            .rb_mut()
                            .col_mut(col)
                            .try_as_col_major_mut()
                            .unwrap()
                            .as_slice_mut();
                        let src = &w[k * m2..(k + 1) * m2];
                        for &(i0, len) in runs {
                            let end = (i0 + len) as usize;
                            if end <= k {
                                continue;
                            }
                            let i0 = (i0 as usize).max(k);
                            let at = rel[i0] as usize;
                            for (d, s) in dst[at..at + end - i0].iter_mut().zip(&src[i0..end]) {
                                *d -= *s;
                            }
                        }
                    }
                }
            }
            let (top, bottom) = ls.split_at_row_mut(nc);
            let mut top = top;
            if cholesky_in_place(
                top.rb_mut(),
                LltRegularization::default(),
                Par::Seq,
                stack,
                Default::default(),
            )
            .is_err()
            {
                return Err(s);
            }
            solve_lower_triangular_in_place(top.rb().conjugate(), bottom.transpose_mut(), Par::Seq);
        }
        Ok(())
    }

    /// Modifies the factor `l` of A into the factor of A + Σₜ σₜ wₜ wₜᵀ
    /// (a rank-r update where σₜ = +1, downdate where σₜ = −1), sweeping
    /// only the columns the vectors reach: the elimination-tree paths from
    /// their nonzero rows to the root. `w` holds the r vectors row by row
    /// (`w[row * r + t]`), nonzero only in `rows` (any order); it is
    /// consumed (left zero). Per column, per vector, the rank-one step of
    /// Gill, Golub, Murray and Saunders (1974): one pass over the column.
    ///
    /// Returns the smallest ratio of a new to an old squared pivot (how much
    /// a downdate cancelled: near 0, the new factor has lost digits), or
    /// `None` when a downdate meets a non-positive pivot (the modified
    /// matrix is not positive definite; `l` is then partly modified).
    ///
    /// Flops: about 4·r per stored entry of the columns swept, against a
    /// partial refactorisation's dense updates of every supernode on the
    /// path (the bridge, one element: 3.3 against 80 Mflop).
    pub(crate) fn modify(
        &self,
        l: &mut [f64],
        w: &mut [f64],
        sigma: &[f64],
        rows: &[usize],
        scratch: &mut ModifyScratch,
    ) -> Option<f64> {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2, checked just above.
            return unsafe { self.modify_avx2(l, w, sigma, rows, scratch) };
        }
        self.modify_portable(l, w, sigma, rows, scratch)
    }

    /// [`Self::modify`] compiled for AVX2: the same operations in the same
    /// order, so the same bits as the portable build.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn modify_avx2(
        &self,
        l: &mut [f64],
        w: &mut [f64],
        sigma: &[f64],
        rows: &[usize],
        scratch: &mut ModifyScratch,
    ) -> Option<f64> {
        self.modify_portable(l, w, sigma, rows, scratch)
    }

    #[inline(always)]
    fn modify_portable(
        &self,
        l: &mut [f64],
        w: &mut [f64],
        sigma: &[f64],
        rows: &[usize],
        scratch: &mut ModifyScratch,
    ) -> Option<f64> {
        let r = sigma.len();
        let st = &self.structure;
        let ns = self.supernodes();
        scratch.on_path.clear();
        scratch.on_path.resize(ns, false);
        for &row in rows {
            let mut s = self.super_of_col[row];
            while s != ROOT && !scratch.on_path[s as usize] {
                scratch.on_path[s as usize] = true;
                s = self.parent[s as usize];
            }
        }
        let mut least = 1.0f64;
        for s in 0..ns {
            if !scratch.on_path[s] {
                continue;
            }
            let (b, nc, nr) = (st.begin[s], st.ncols(s), self.nrows[s]);
            let pattern = st.pattern(s);
            // This supernode's rows of the vectors, vector by vector, so
            // that each step runs down a column and a vector together.
            let wl = &mut scratch.local;
            wl.clear();
            wl.resize(nr * r, 0.0);
            for t in 0..r {
                for i in 0..nc {
                    wl[t * nr + i] = w[(b + i) * r + t];
                }
                for (i, &row) in pattern.iter().enumerate() {
                    wl[t * nr + nc + i] = w[row * r + t];
                }
            }
            w[b * r..(b + nc) * r].fill(0.0);
            let block = &mut l[self.val_ptr[s]..self.val_ptr[s + 1]];
            for k in 0..nc {
                let col = &mut block[k * nr..(k + 1) * nr];
                for (t, &sg) in sigma.iter().enumerate() {
                    let wt = &mut wl[t * nr..(t + 1) * nr];
                    let wk = wt[k];
                    if wk == 0.0 {
                        continue;
                    }
                    let d = col[k];
                    let r2 = d * d + sg * wk * wk;
                    if r2.is_nan() || r2 <= 0.0 || r2.is_infinite() {
                        return None;
                    }
                    least = least.min(r2 / (d * d));
                    let rr = r2.sqrt();
                    let (c, sn) = (rr / d, wk / d);
                    col[k] = rr;
                    let (sgsn, inv_c) = (sg * sn, 1.0 / c);
                    for (li, wi) in col[k + 1..].iter_mut().zip(wt[k + 1..].iter_mut()) {
                        let v = (*li + sgsn * *wi) * inv_c;
                        *li = v;
                        *wi = c * *wi - sn * v;
                    }
                }
            }
            for t in 0..r {
                for (i, &row) in pattern.iter().enumerate() {
                    w[row * r + t] = wl[t * nr + nc + i];
                }
            }
        }
        Some(least)
    }

    /// Solves L Lᵀ x = `rhs` in place with the factor `l`; `temp` is scratch.
    pub(crate) fn solve(&self, l: &[f64], x: &mut [f64], temp: &mut Vec<f64>) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2, checked just above.
            return unsafe { self.solve_avx2(l, x, temp) };
        }
        self.solve_portable(l, x, temp)
    }

    /// [`Self::solve`] compiled for AVX2. The same operations in the same
    /// order (Rust never fuses a multiply and an add), so the same bits as
    /// the portable build; only the registers are wider.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn solve_avx2(&self, l: &[f64], x: &mut [f64], temp: &mut Vec<f64>) {
        self.solve_portable(l, x, temp)
    }

    #[inline(always)]
    fn solve_portable(&self, l: &[f64], x: &mut [f64], temp: &mut Vec<f64>) {
        let st = &self.structure;
        let ns = st.begin.len();
        // L y = b, supernode by supernode: the diagonal block, then the rows
        // below it through a dense temporary (contiguous, so it vectorises).
        for s in 0..ns {
            let (b, c, nr) = (st.begin[s], st.ncols(s), self.nrows[s]);
            let block = &l[self.val_ptr[s]..self.val_ptr[s + 1]];
            let rows = st.pattern(s);
            temp.clear();
            temp.resize(rows.len(), 0.0);
            for j in 0..c {
                let col = &block[j * nr..(j + 1) * nr];
                let xj = x[b + j] / col[j];
                x[b + j] = xj;
                for i in j + 1..c {
                    x[b + i] -= col[i] * xj;
                }
                for (t, &v) in temp.iter_mut().zip(&col[c..]) {
                    *t += v * xj;
                }
            }
            for (&r, &t) in rows.iter().zip(temp.iter()) {
                x[r] -= t;
            }
        }
        // Lᵀ x = y, in reverse.
        for s in (0..ns).rev() {
            let (b, c, nr) = (st.begin[s], st.ncols(s), self.nrows[s]);
            let block = &l[self.val_ptr[s]..self.val_ptr[s + 1]];
            let rows = st.pattern(s);
            temp.clear();
            temp.extend(rows.iter().map(|&r| x[r]));
            for j in (0..c).rev() {
                let col = &block[j * nr..(j + 1) * nr];
                // Both sums as dots: a running subtraction is one long
                // dependency chain (15 % of the bridge's solve).
                let below = dot(&col[c..], temp);
                let within = dot(&col[j + 1..c], &x[b + j + 1..b + c]);
                x[b + j] = (x[b + j] - below - within) / col[j];
            }
        }
    }
}

/// Whether `a` and `b` hold the same bits (not `==`: −0 and 0 differ,
/// and "unchanged" must mean the same input).
pub(crate) fn same_bits(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
}

/// Workspace of [`SupernodalPlan::modify`].
#[derive(Debug, Default)]
pub(crate) struct ModifyScratch {
    on_path: Vec<bool>,
    local: Vec<f64>,
}

/// Σ aᵢ bᵢ in eight lanes, so that it vectorises (two AVX2 registers, or
/// four SSE2 ones: the same sums either way).
#[inline(always)]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut lanes = [0.0; 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for k in 0..8 {
            lanes[k] += x[k] * y[k];
        }
    }
    let mut sum = ((lanes[0] + lanes[4]) + (lanes[1] + lanes[5]))
        + ((lanes[2] + lanes[6]) + (lanes[3] + lanes[7]));
    for (x, y) in ra.iter().zip(rb) {
        sum += x * y;
    }
    sum
}

/// dst = beta·dst + alpha·[top; bottom]·topᵀ, where dst is an (m2 × m1)
/// block whose first m1 rows are square: only their lower triangle is written.
fn syrk_update(
    dst: MatMut<'_, f64>,
    beta: Accum,
    alpha: f64,
    top: MatRef<'_, f64>,
    bottom: MatRef<'_, f64>,
) {
    let (dst_top, dst_bottom) = dst.split_at_row_mut(top.nrows());
    matmul_with_conj(
        dst_top,
        BlockStructure::TriangularLower,
        beta,
        top,
        BlockStructure::Rectangular,
        Conj::No,
        top.transpose(),
        BlockStructure::Rectangular,
        Conj::No,
        alpha,
        Par::Seq,
    );
    matmul(dst_bottom, beta, bottom, top.transpose(), alpha, Par::Seq);
}

#[cfg(test)]
mod tests {
    use super::super::model::StiffnessModel;
    use crate::problem::generate::lattice_tower;
    use faer::dyn_stack::{MemBuffer, MemStack};
    use faer::sparse::SymbolicSparseColMat;

    /// Uniform values in [−0.5, 0.5) from `seed` (an LCG: no dependency).
    fn uniform(mut seed: u64) -> impl FnMut() -> f64 {
        move || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        }
    }

    /// Values on `lower` that make the matrix positive definite: 40 on the
    /// diagonal, `rand()` elsewhere (diagonally dominant).
    fn dominant_values(
        lower: &SymbolicSparseColMat<usize>,
        rand: &mut impl FnMut() -> f64,
    ) -> Vec<f64> {
        let (cp, ri) = (lower.col_ptr(), lower.row_idx());
        let mut a = vec![0.0; ri.len()];
        for j in 0..lower.ncols() {
            for k in cp[j]..cp[j + 1] {
                a[k] = if ri[k] == j { 40.0 } else { rand() };
            }
        }
        a
    }

    /// The factor of the matrix with lower values `a`, computed in full.
    fn full_factor(plan: &super::SupernodalPlan, a: &[f64]) -> Vec<f64> {
        let mut l = vec![0.0; plan.len_val()];
        let mut mem = MemBuffer::new(plan.scratch());
        let dirty = vec![true; plan.supernodes()];
        plan.factor(a, &mut l, &dirty, &mut Vec::new(), MemStack::new(&mut mem))
            .unwrap();
        l
    }

    fn bits(v: &[f64]) -> Vec<u64> {
        v.iter().map(|x| x.to_bits()).collect()
    }

    /// On a frame's pattern with values that make it positive definite
    /// (diagonally dominant): the solve answers A x = b, and the AVX2 build
    /// gives the portable build's bits (plans must not depend on the CPU).
    #[test]
    fn solve_answers_the_system_with_the_same_bits_on_every_cpu() {
        let model = StiffnessModel::new(&lattice_tower(5, 60.0, 40.0));
        let lower = &model.lower;
        let plan = model.complete.plan.as_ref().unwrap();
        let n = lower.ncols();
        let mut rand = uniform(11);
        let a = dominant_values(lower, &mut rand);
        let b: Vec<f64> = (0..n).map(|_| rand()).collect();
        let l = full_factor(plan, &a);
        let (mut x, mut y) = (b.clone(), b.clone());
        plan.solve(&l, &mut x, &mut Vec::new());
        plan.solve_portable(&l, &mut y, &mut Vec::new());
        assert_eq!(bits(&x), bits(&y));
        let mut ax = vec![0.0; n];
        super::super::active_system::lower_symmetric_times(lower, &a, &x, &mut ax);
        let residual = ax
            .iter()
            .zip(&b)
            .map(|(p, q)| (p - q).abs())
            .fold(0.0, f64::max);
        assert!(residual < 1e-12, "residual {residual}");
    }

    /// `modify` turns the factor of A into the factor of A + Σ σ w wᵀ: it
    /// solves as the modified matrix's fresh factor does (to rounding), for
    /// updates, downdates and a mix, from rows in several subtrees; and it
    /// leaves the vectors' workspace zero.
    #[test]
    fn modify_gives_the_factor_of_the_modified_matrix() {
        let model = StiffnessModel::new(&lattice_tower(5, 60.0, 40.0));
        let lower = &model.lower;
        let plan = model.complete.plan.as_ref().unwrap();
        let n = lower.ncols();
        let (cp, ri) = (lower.col_ptr(), lower.row_idx());
        let mut rand = uniform(5);
        let mut a = dominant_values(lower, &mut rand);
        let mut l = full_factor(plan, &a);
        let mut scratch = super::ModifyScratch::default();
        // Rows of one node, of another far from it, and of a third: each
        // vector is dense on those rows (inside A's pattern: one node's DOFs
        // are all coupled, and w wᵀ must not leave the pattern).
        let free = |node: usize| -> Vec<usize> {
            model.node_dofs[node]
                .iter()
                .filter(|&&d| d != super::super::active_system::FIXED)
                .map(|&d| d as usize)
                .collect()
        };
        let last = model.n_nodes - 1;
        let nodes = [free(last), free(last / 2), free(last - 3)];
        for (round, sigma) in [vec![1.0, 1.0], vec![-1.0, -1.0], vec![1.0, -1.0, 1.0]]
            .iter()
            .enumerate()
        {
            let rows = &nodes[round];
            let r = sigma.len();
            let mut w = vec![0.0; n * r];
            let mut vs = vec![vec![0.0; n]; r];
            for (t, v) in vs.iter_mut().enumerate() {
                for &row in rows {
                    v[row] = 2.0 * rand();
                    w[row * r + t] = v[row];
                }
            }
            for j in 0..n {
                for k in cp[j]..cp[j + 1] {
                    for (t, v) in vs.iter().enumerate() {
                        a[k] += sigma[t] * v[ri[k]] * v[j];
                    }
                }
            }
            let least = plan
                .modify(&mut l, &mut w, sigma, rows, &mut scratch)
                .unwrap();
            assert!(least > 0.0 && least <= 1.0 + 1e-12, "{least}");
            assert!(
                w.iter().all(|&x| x == 0.0),
                "round {round}: workspace left dirty"
            );
            let want = full_factor(plan, &a);
            // The factors solve alike (the upper triangles of the diagonal
            // blocks are never read, and differ).
            let b: Vec<f64> = (0..n).map(|_| rand()).collect();
            let (mut x, mut y) = (b.clone(), b.clone());
            plan.solve(&l, &mut x, &mut Vec::new());
            plan.solve(&want, &mut y, &mut Vec::new());
            let err = x
                .iter()
                .zip(&y)
                .map(|(p, q)| (p - q).abs())
                .fold(0.0, f64::max);
            let scale = y.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            assert!(
                err < 1e-12 * scale,
                "round {round}: solutions differ by {err} of {scale}"
            );
        }
    }

    /// factor's AVX2 build gives the portable build's bits, on a pattern
    /// with scattered updates of several runs each (the path it speeds up).
    #[test]
    fn factor_gives_the_same_bits_on_every_cpu() {
        let model = StiffnessModel::new(&lattice_tower(6, 60.0, 40.0));
        let lower = &model.lower;
        let plan = model.complete.plan.as_ref().unwrap();
        assert!(
            plan.updates.iter().any(|u| !u.contiguous && u.n_runs > 1),
            "the tower has scattered multi-run updates"
        );
        let a = dominant_values(lower, &mut uniform(7));
        let portable = {
            let mut l = vec![0.0; plan.len_val()];
            let mut mem = MemBuffer::new(plan.scratch());
            let dirty = vec![true; plan.supernodes()];
            plan.factor_portable(&a, &mut l, &dirty, &mut Vec::new(), MemStack::new(&mut mem))
                .unwrap();
            l
        };
        assert_eq!(bits(&full_factor(plan, &a)), bits(&portable));
    }

    /// modify's AVX2 build gives the portable build's bits.
    #[test]
    fn modify_gives_the_same_bits_on_every_cpu() {
        let model = StiffnessModel::new(&lattice_tower(6, 60.0, 40.0));
        let lower = &model.lower;
        let plan = model.complete.plan.as_ref().unwrap();
        let n = lower.ncols();
        let mut rand = uniform(3);
        let a = dominant_values(lower, &mut rand);
        let l = full_factor(plan, &a);
        let rows = [n / 7, n / 3, n / 3 + 1];
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            let sigma = [1.0, -1.0];
            let mut w = vec![0.0; n * 2];
            for &r in &rows {
                w[r * 2] = 0.5 * rand();
                w[r * 2 + 1] = 0.1 * rand();
            }
            let (mut l1, mut l2) = (l.clone(), l.clone());
            let (mut w1, mut w2) = (w.clone(), w);
            let mut scratch = super::ModifyScratch::default();
            let q1 = plan.modify_portable(&mut l1, &mut w1, &sigma, &rows, &mut scratch);
            // SAFETY: the CPU has AVX2, checked just above.
            let q2 = unsafe { plan.modify_avx2(&mut l2, &mut w2, &sigma, &rows, &mut scratch) };
            assert!(q1.is_some());
            assert_eq!(q1.map(f64::to_bits), q2.map(f64::to_bits));
            assert_eq!(bits(&l1), bits(&l2));
            assert_ne!(l1, l, "the modification changed the factor");
        }
    }
}
