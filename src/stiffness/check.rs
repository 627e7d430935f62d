//! STIFF(G, P): assemble the printed subset, cut out the system of its
//! active nodes (cached per active node set), factorise numerically, solve,
//! and compare the largest nodal translation with the tolerance.

use std::sync::Arc;

use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::{Conj, MatMut, Par, Side};

use super::active_system::{ActiveSystem, ABSENT, FIXED};
use super::model::{StiffnessModel, NO_BLOCK};
use super::updated_factor::UpdatedFactor;
use crate::problem::validate::UnionFind;

/// Default STIFF tolerance on the max nodal translation: 1.5 mm.
pub const DEFAULT_TOLERANCE_M: f64 = 1.5e-3;

/// Why a printed subset is not stiff.
#[derive(Clone, Debug, PartialEq)]
pub enum NotStiff {
    /// Max translation exceeds the tolerance.
    Deflection,
    /// These printed elements have no path to a ground node through printed elements.
    Disconnected { elements: Vec<usize> },
    /// The stiffness matrix is singular (a mechanism, e.g. partial fixities).
    Singular,
}

/// The outcome of one STIFF call.
#[derive(Clone, Debug, PartialEq)]
pub struct StiffnessReport {
    pub stiff: bool,
    /// Largest ‖(u_x, u_y, u_z)‖ over the active nodes, metres; `None` when no solve was possible.
    pub max_translation_m: Option<f64>,
    pub max_translation_node: Option<usize>,
    /// Largest ‖(θ_x, θ_y, θ_z)‖ over the active nodes, radians.
    pub max_rotation_rad: Option<f64>,
    /// Number of printed elements checked.
    pub elements: usize,
    pub tolerance_m: f64,
    pub failure: Option<NotStiff>,
}

impl StiffnessReport {
    /// A one-line reason for a user.
    pub fn reason(&self) -> String {
        match &self.failure {
            None => "stiff".into(),
            Some(NotStiff::Deflection) => format!(
                "node {} deflects {:.3} mm > tolerance {:.3} mm",
                self.max_translation_node.unwrap_or(0),
                self.max_translation_m.unwrap_or(0.0) * 1e3,
                self.tolerance_m * 1e3
            ),
            Some(NotStiff::Disconnected { elements }) => format!(
                "{} element(s) not connected to ground (e.g. element {})",
                elements.len(),
                elements.first().copied().unwrap_or(0)
            ),
            Some(NotStiff::Singular) => "stiffness matrix is singular (mechanism)".into(),
        }
    }
}

/// Active-node systems a checker keeps by default (see
/// [`StiffnessChecker::with_system_cache`]).
pub const DEFAULT_SYSTEM_CACHE: usize = 8;

/// Counters of one checker.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct CheckerStats {
    /// STIFF calls.
    pub calls: u64,
    /// Calls that needed an active-node system not in the cache (its
    /// pattern and factor structure cut out of the complete structure's).
    pub systems_built: u64,
    /// Supernodes of L computed, and how many the factorisations had in
    /// all: their ratio is the share of L a partial refactorisation redid.
    pub supernodes_computed: u64,
    pub supernodes_total: u64,
    /// Verdicts ([`StiffnessChecker::check_verdict`]) answered by the
    /// updated factor, and those it left to the exact path.
    pub fast_verdicts: u64,
    pub fast_declined: u64,
}

/// Reusable workspace for STIFF calls on one structure. Not `Sync`: give
/// each thread its own checker over a shared [`StiffnessModel`].
pub struct StiffnessChecker {
    model: Arc<StiffnessModel>,
    tolerance_m: f64,
    /// Assembled values on the whole structure's lower pattern, and the load.
    values: Vec<f64>,
    rhs: Vec<f64>,
    /// The same cut down to the active system; `local_rhs` becomes the solution.
    local_values: Vec<f64>,
    local_rhs: Vec<f64>,
    l_values: Vec<f64>,
    /// The system whose factor `l_values` holds, and the matrix values it
    /// factorised: the base of a partial refactorisation.
    factored: Option<Arc<ActiveSystem>>,
    factored_values: Vec<f64>,
    dirty: Vec<bool>,
    temp: Vec<f64>,
    solve_temp: Vec<f64>,
    partial_refactor: bool,
    mem: MemBuffer,
    mem_req: StackReq,
    node_active: Vec<bool>,
    /// Nodes of the system solved on: the active ones and the rest of the
    /// blocks they touch (pinned).
    node_in_system: Vec<bool>,
    block_touched: Vec<bool>,
    uf: UnionFind,
    displacements: Vec<[f64; 6]>,
    /// Recently used systems, most recent last, keyed by the bitset of the
    /// nodes with a free DOF that they hold (active or pinned).
    systems: Vec<(Vec<u64>, Arc<ActiveSystem>)>,
    system_cache: usize,
    whole_pattern: bool,
    key: Vec<u64>,
    /// The elements `values` and `rhs` hold, when they were assembled in
    /// increasing element order (see `assemble`), and a spare of the same size.
    assembled: Option<Vec<bool>>,
    members: Vec<bool>,
    changed: Vec<usize>,
    /// The factor modified call after call, for verdicts (see
    /// [`super::updated_factor`]), and its refinement's step.
    updated: UpdatedFactor,
    correction: Vec<f64>,
    fast_verdicts: bool,
    stats: CheckerStats,
}

/// A verdict from the updated factor stands only where the refined
/// largest translation is farther from the tolerance than this many times
/// the refinement's step (an upper estimate of the unrefined solution's
/// error, itself far above the refined one's), plus [`VERDICT_MARGIN_REL`]
/// of the translation.
const VERDICT_MARGIN_STEPS: f64 = 8.0;
const VERDICT_MARGIN_REL: f64 = 1e-9;

/// Nor where the step is more than this share of the translation: the
/// step bounds the error only while the modified factor is close to the
/// matrix, and a factor that has drifted can make it small where the error
/// is not (compas_fea_beam_tree's StiffPlan, 2 threads: a step of 2 % of
/// the translation, the error 10 times the step). Such a factor is dropped
/// and taken again from the exact path. The bridge's steps are 1e-10 to
/// 1e-9 of the translation.
const VERDICT_MAX_STEP_REL: f64 = 1e-8;

/// What target `t` (a value position or a DOF) sums to over the printed
/// elements `now`: its `(element, entry)` pairs in `by[ptr[t]..ptr[t + 1]]`,
/// added from 0 in their order, increasing element (as a whole assembly).
fn printed_sum(ptr: &[usize], by: &[(u32, u32)], val: &[f64], now: &[bool], t: usize) -> f64 {
    let mut v = 0.0;
    for &(x, k) in &by[ptr[t]..ptr[t + 1]] {
        if now[x as usize] {
            v += val[k as usize];
        }
    }
    v
}

/// At most this share of the elements may differ from the last assembly for
/// `assemble` to update only their entries.
const UPDATE_SHARE: usize = 8;

impl StiffnessChecker {
    pub fn new(model: Arc<StiffnessModel>) -> Self {
        let n_nodes = model.n_nodes;
        StiffnessChecker {
            tolerance_m: DEFAULT_TOLERANCE_M,
            values: vec![0.0; model.lower.row_idx().len()],
            rhs: vec![0.0; model.n_free],
            local_values: Vec::new(),
            local_rhs: Vec::new(),
            l_values: Vec::new(),
            factored: None,
            factored_values: Vec::new(),
            dirty: Vec::new(),
            temp: Vec::new(),
            solve_temp: Vec::new(),
            partial_refactor: true,
            mem: MemBuffer::new(StackReq::EMPTY),
            mem_req: StackReq::EMPTY,
            node_active: vec![false; n_nodes],
            node_in_system: vec![false; n_nodes],
            block_touched: vec![false; model.blocks],
            uf: UnionFind::new(n_nodes + 1),
            displacements: vec![[0.0; 6]; n_nodes],
            systems: Vec::new(),
            system_cache: DEFAULT_SYSTEM_CACHE,
            whole_pattern: false,
            key: vec![0; n_nodes.div_ceil(64)],
            assembled: None,
            members: Vec::new(),
            changed: Vec::new(),
            updated: UpdatedFactor::default(),
            correction: Vec::new(),
            fast_verdicts: true,
            stats: CheckerStats::default(),
            model,
        }
    }

    pub fn with_tolerance(mut self, tolerance_m: f64) -> Self {
        self.tolerance_m = tolerance_m;
        self
    }

    /// Keep up to `systems` active-node systems besides the complete
    /// structure's (0: build one for every call on a proper subset).
    /// Only speed depends on it, never a result.
    pub fn with_system_cache(mut self, systems: usize) -> Self {
        self.system_cache = systems;
        self.systems.truncate(systems);
        self
    }

    /// Refactorise only what changed since the last call when it used the
    /// same active-node system (default on). Only speed depends on it.
    pub fn with_partial_refactor(mut self, on: bool) -> Self {
        self.partial_refactor = on;
        self
    }

    /// Let [`Self::check_verdict`] answer from a factor modified by the
    /// changes since the last call where that is safe (default on). Only
    /// speed depends on it, never a verdict.
    pub fn with_fast_verdicts(mut self, on: bool) -> Self {
        self.fast_verdicts = on;
        self
    }

    /// Solve every subset on the complete structure's system instead, with
    /// the DOFs of untouched nodes pinned (1 on the diagonal, zero load),
    /// factorised by faer in full every call. Same answers to rounding; the
    /// baseline the benchmark compares with.
    pub fn with_whole_pattern(mut self, on: bool) -> Self {
        self.whole_pattern = on;
        self
    }

    pub fn tolerance_m(&self) -> f64 {
        self.tolerance_m
    }

    pub fn model(&self) -> &Arc<StiffnessModel> {
        &self.model
    }

    /// Number of STIFF calls made through this checker.
    pub fn calls(&self) -> u64 {
        self.stats.calls
    }

    pub fn stats(&self) -> CheckerStats {
        self.stats
    }

    /// Per-node displacements (u_x, u_y, u_z, θ_x, θ_y, θ_z) of the last
    /// successful solve; zero for inactive and fixed DOFs. After a
    /// [`Self::check_verdict`] they may be the modified factor's (right to
    /// rounding, not bit for bit): call [`Self::check`] for exact ones.
    pub fn displacements(&self) -> &[[f64; 6]] {
        &self.displacements
    }

    /// The system of the nodes marked in `node_in_system`: the complete
    /// structure's, a cached one, or a new one.
    fn active_system(&mut self) -> Arc<ActiveSystem> {
        let m = &self.model;
        self.key.fill(0);
        let mut active_free_nodes = 0usize;
        for (n, dofs) in m.node_dofs.iter().enumerate() {
            if self.node_in_system[n] && dofs.iter().any(|&d| d != FIXED) {
                self.key[n / 64] |= 1 << (n % 64);
                active_free_nodes += 1;
            }
        }
        if active_free_nodes == m.free_nodes || self.whole_pattern {
            return Arc::clone(&m.complete);
        }
        if let Some(i) = self.systems.iter().position(|(k, _)| *k == self.key) {
            let entry = self.systems.remove(i);
            let system = Arc::clone(&entry.1);
            self.systems.push(entry);
            return system;
        }
        self.stats.systems_built += 1;
        let system = Arc::new(ActiveSystem::new(
            &m.node_dofs,
            &m.lower,
            &m.structure,
            &self.node_in_system,
        ));
        if self.system_cache > 0 {
            if self.systems.len() >= self.system_cache {
                self.systems.remove(0);
            }
            self.systems.push((self.key.clone(), Arc::clone(&system)));
        }
        system
    }

    /// STIFF(G, P) for the printed elements `printed` (indices into the
    /// problem's element list, each at most once).
    pub fn check(&mut self, printed: &[usize]) -> StiffnessReport {
        self.check_with(printed, false)
    }

    /// STIFF's verdict alone: the same as [`Self::check`]'s `failure` for
    /// every set and call history, often much faster on large structures
    /// (the factor is modified instead of refactorised where the answer
    /// allows it, see [`super::updated_factor`]).
    pub fn check_verdict(&mut self, printed: &[usize]) -> Result<(), NotStiff> {
        match self.check_with(printed, true).failure {
            None => Ok(()),
            Some(f) => Err(f),
        }
    }

    fn check_with(&mut self, printed: &[usize], verdict_only: bool) -> StiffnessReport {
        self.stats.calls += 1;
        let m = Arc::clone(&self.model);
        let mut report = StiffnessReport {
            stiff: true,
            max_translation_m: Some(0.0),
            max_translation_node: None,
            max_rotation_rad: Some(0.0),
            elements: printed.len(),
            tolerance_m: self.tolerance_m,
            failure: None,
        };
        for d in self.displacements.iter_mut() {
            *d = [0.0; 6];
        }
        if printed.is_empty() {
            return report;
        }

        // Ground connectivity first: a floating part makes K singular.
        let ground = m.n_nodes;
        self.uf.reset();
        self.node_active.fill(false);
        for &e in printed {
            let [a, b] = m.element_nodes[e];
            self.uf.union(a, b);
            for n in [a, b] {
                self.node_active[n] = true;
                if m.grounded[n] {
                    self.uf.union(n, ground);
                }
            }
        }
        let root = self.uf.find(ground);
        let floating: Vec<usize> = printed
            .iter()
            .copied()
            .filter(|&e| self.uf.find(m.element_nodes[e][0]) != root)
            .collect();
        if !floating.is_empty() {
            report.stiff = false;
            report.max_translation_m = None;
            report.max_rotation_rad = None;
            report.failure = Some(NotStiff::Disconnected { elements: floating });
            return report;
        }

        // Assemble on the whole structure's pattern, then cut out the
        // system of the active nodes.
        self.assemble(printed);
        self.block_touched.fill(false);
        for (n, &b) in m.node_block.iter().enumerate() {
            if self.node_active[n] && b != NO_BLOCK {
                self.block_touched[b as usize] = true;
            }
        }
        for (n, &b) in m.node_block.iter().enumerate() {
            self.node_in_system[n] = self.whole_pattern
                || self.node_active[n]
                || (b != NO_BLOCK && self.block_touched[b as usize]);
        }
        let system = self.active_system();
        if system.dofs() > 0 {
            self.local_values.clear();
            self.local_values
                .extend(system.gather.iter().map(|&k| self.values[k as usize]));
            self.local_rhs.clear();
            self.local_rhs
                .extend(system.global_of.iter().map(|&g| self.rhs[g as usize]));
            // Pinned: 1 on the diagonal (each column's first entry of the
            // lower pattern); nothing printed touches their rows or loads.
            let col_ptr = system.lower.col_ptr();
            for (n, dofs) in m.node_dofs.iter().enumerate() {
                if self.node_in_system[n] && !self.node_active[n] {
                    for &d in dofs.iter().filter(|&&d| d != FIXED) {
                        let l = system.local_of[d as usize];
                        self.local_values[col_ptr[l as usize]] = 1.0;
                    }
                }
            }
            if self.mem_req.or(system.scratch) != self.mem_req {
                self.mem_req = self.mem_req.or(system.scratch);
                self.mem = MemBuffer::new(self.mem_req);
            }
            if verdict_only && self.fast_verdicts && !self.whole_pattern {
                if let Some(r) = self.fast_verdict(&system, &report) {
                    return r;
                }
            }
            let solved = if self.whole_pattern {
                self.solve_with_faer(&system)
            } else {
                self.solve_with_plan(&system)
            };
            if !solved {
                report.stiff = false;
                report.max_translation_m = None;
                report.max_rotation_rad = None;
                report.failure = Some(NotStiff::Singular);
                return report;
            }
        }
        self.report_solution(&system, report)
    }

    /// The verdict from the updated factor, when it is safe (see
    /// [`VERDICT_MARGIN_STEPS`]); `None` leaves `local_rhs` the load.
    fn fast_verdict(
        &mut self,
        system: &Arc<ActiveSystem>,
        base: &StiffnessReport,
    ) -> Option<StiffnessReport> {
        if !self.updated.holds(system) {
            match &self.factored {
                Some(f) if Arc::ptr_eq(f, system) => {
                    self.updated
                        .adopt(system, &self.l_values, &self.factored_values)
                }
                _ => return None,
            }
        }
        if self
            .updated
            .solve(system, &self.local_values, &mut self.local_rhs)
            .is_err()
        {
            // The exact path answers next and its factor is then the
            // nearer one to start from.
            self.updated.drop_factor();
            self.stats.fast_declined += 1;
            return None;
        }
        let tol = self.tolerance_m;
        let far = |r: &StiffnessReport| {
            matches!(r.failure, None | Some(NotStiff::Deflection))
                && r.max_translation_m
                    .is_some_and(|t| t <= 0.5 * tol || t >= 1.5 * tol)
        };
        if self.updated.trusted() {
            let report = self.report_solution(system, base.clone());
            if far(&report) {
                self.stats.fast_verdicts += 1;
                return Some(report);
            }
        }
        if self
            .updated
            .refine(
                system,
                &self.local_values,
                &mut self.local_rhs,
                &mut self.correction,
            )
            .is_err()
        {
            self.stats.fast_declined += 1;
            return None;
        }
        let m = Arc::clone(&self.model);
        let mut step = 0.0f64;
        for (node, dofs) in m.node_dofs.iter().enumerate() {
            if !self.node_active[node] {
                continue;
            }
            let mut t2 = 0.0;
            for &d in dofs.iter().take(3).filter(|&&d| d != FIXED) {
                let c = self.correction[system.local_of[d as usize] as usize];
                t2 += c * c;
            }
            step = step.max(t2.sqrt());
        }
        let report = self.report_solution(system, base.clone());
        if let (Some(t), None | Some(NotStiff::Deflection)) =
            (report.max_translation_m, &report.failure)
        {
            self.updated
                .measured(if t > 0.0 { step / t } else { f64::INFINITY });
            if step > VERDICT_MAX_STEP_REL * t {
                self.updated.restore_rhs(&mut self.local_rhs);
                self.updated.drop_factor();
                self.stats.fast_declined += 1;
                return None;
            }
            let margin = VERDICT_MARGIN_STEPS * step + VERDICT_MARGIN_REL * t.max(tol);
            if (t - tol).abs() > margin {
                self.stats.fast_verdicts += 1;
                return Some(report);
            }
        }
        self.updated.restore_rhs(&mut self.local_rhs);
        self.stats.fast_declined += 1;
        None
    }

    /// The report of the solution in `local_rhs` on `system`: displacements,
    /// the largest translation and rotation, the verdict.
    fn report_solution(
        &mut self,
        system: &ActiveSystem,
        mut report: StiffnessReport,
    ) -> StiffnessReport {
        let m = Arc::clone(&self.model);
        let (mut max_t, mut max_node, mut max_r) = (0.0f64, None, 0.0f64);
        for (node, dofs) in m.node_dofs.iter().enumerate() {
            if !self.node_active[node] {
                continue;
            }
            let mut u = [0.0; 6];
            for k in 0..6 {
                if dofs[k] != FIXED {
                    let l = system.local_of[dofs[k] as usize];
                    debug_assert!(l != ABSENT, "active node's DOF in its system");
                    u[k] = self.local_rhs[l as usize];
                }
            }
            self.displacements[node] = u;
            let t = (u[0] * u[0] + u[1] * u[1] + u[2] * u[2]).sqrt();
            let r = (u[3] * u[3] + u[4] * u[4] + u[5] * u[5]).sqrt();
            if !t.is_finite() || !r.is_finite() {
                report.stiff = false;
                report.max_translation_m = None;
                report.max_rotation_rad = None;
                report.failure = Some(NotStiff::Singular);
                return report;
            }
            if t > max_t || max_node.is_none() {
                max_t = t;
                max_node = Some(node);
            }
            max_r = max_r.max(r);
        }
        report.max_translation_m = Some(max_t);
        report.max_translation_node = max_node;
        report.max_rotation_rad = Some(max_r);
        if max_t > self.tolerance_m {
            report.stiff = false;
            report.failure = Some(NotStiff::Deflection);
        }
        report
    }

    /// K and the load of `printed` into `values` and `rhs`. A sorted set
    /// close to the last one assembled updates only the entries of the
    /// elements that differ, each summed anew over its printed elements in
    /// increasing order: the very additions, in the very order, of a whole
    /// assembly, so the same bits whatever was checked before.
    fn assemble(&mut self, printed: &[usize]) {
        let m = Arc::clone(&self.model);
        let n_el = m.element_nodes.len();
        let sorted = printed.windows(2).all(|w| w[0] < w[1]);
        let mut now = std::mem::take(&mut self.members);
        now.clear();
        now.resize(n_el, false);
        for &e in printed {
            now[e] = true;
        }
        self.changed.clear();
        if let (true, Some(before)) = (sorted, &self.assembled) {
            self.changed.extend(
                (0..n_el)
                    .filter(|&e| now[e] != before[e])
                    .take(n_el / UPDATE_SHARE + 1),
            );
        }
        if sorted && self.assembled.is_some() && self.changed.len() <= n_el / UPDATE_SHARE {
            for &e in &self.changed {
                for &p in &m.entry_pos[m.entry_ptr[e]..m.entry_ptr[e + 1]] {
                    let p = p as usize;
                    self.values[p] = printed_sum(&m.by_pos_ptr, &m.by_pos, &m.entry_val, &now, p);
                }
                for &d in &m.load_dof[m.load_ptr[e]..m.load_ptr[e + 1]] {
                    let d = d as usize;
                    self.rhs[d] = printed_sum(&m.by_dof_ptr, &m.by_dof, &m.load_val, &now, d);
                }
            }
        } else {
            self.values.fill(0.0);
            self.rhs.fill(0.0);
            for &e in printed {
                let (lo, hi) = (m.entry_ptr[e], m.entry_ptr[e + 1]);
                for (&p, &v) in m.entry_pos[lo..hi].iter().zip(&m.entry_val[lo..hi]) {
                    self.values[p as usize] += v;
                }
                let (lo, hi) = (m.load_ptr[e], m.load_ptr[e + 1]);
                for (&d, &v) in m.load_dof[lo..hi].iter().zip(&m.load_val[lo..hi]) {
                    self.rhs[d as usize] += v;
                }
            }
        }
        // Only a sorted assembly is one that updates can continue.
        self.members = self.assembled.take().unwrap_or_default();
        self.assembled = sorted.then_some(now);
    }

    /// Factorises (partially when the last call used the same system) and
    /// solves into `local_rhs`; false when the matrix is not positive definite.
    fn solve_with_plan(&mut self, system: &Arc<ActiveSystem>) -> bool {
        let Some(plan) = &system.plan else {
            return false;
        };
        let reuse = self.partial_refactor
            && self
                .factored
                .as_ref()
                .is_some_and(|f| Arc::ptr_eq(f, system));
        self.dirty.resize(plan.supernodes(), true);
        if reuse {
            plan.mark_changed(&self.factored_values, &self.local_values, &mut self.dirty);
        } else {
            self.dirty.fill(true);
            self.l_values.resize(plan.len_val(), 0.0);
        }
        self.stats.supernodes_total += plan.supernodes() as u64;
        self.stats.supernodes_computed += self.dirty.iter().filter(|&&d| d).count() as u64;
        self.factored = None;
        let stack = MemStack::new(&mut self.mem);
        if plan
            .factor(
                &self.local_values,
                &mut self.l_values,
                &self.dirty,
                &mut self.temp,
                stack,
            )
            .is_err()
        {
            return false;
        }
        self.factored = Some(Arc::clone(system));
        std::mem::swap(&mut self.factored_values, &mut self.local_values);
        plan.solve(&self.l_values, &mut self.local_rhs, &mut self.solve_temp);
        true
    }

    /// faer's own numeric factorisation in full, then its solve.
    fn solve_with_faer(&mut self, system: &ActiveSystem) -> bool {
        let Some(symbolic) = &system.faer_symbolic else {
            return false;
        };
        self.factored = None;
        self.l_values.resize(symbolic.len_val(), 0.0);
        let a = faer::sparse::SparseColMatRef::new(system.lower.as_ref(), &self.local_values);
        let Ok(llt) = symbolic.factorize_numeric_llt(
            &mut self.l_values,
            a,
            Side::Lower,
            LltRegularization::default(),
            Par::Seq,
            MemStack::new(&mut self.mem),
            Default::default(),
        ) else {
            return false;
        };
        let n = system.dofs();
        llt.solve_in_place_with_conj(
            Conj::No,
            MatMut::from_column_major_slice_mut(&mut self.local_rhs, n, 1),
            Par::Seq,
            MemStack::new(&mut self.mem),
        );
        true
    }
}
