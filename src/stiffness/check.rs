//! STIFF(G, P): assemble the printed subset on the precomputed pattern,
//! factorise numerically, solve, and compare the largest nodal translation
//! with the tolerance.

use std::sync::Arc;

use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::{Conj, MatMut, Par};

use super::model::{StiffnessModel, FIXED};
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

/// Reusable workspace for STIFF calls on one structure. Not `Sync`: give
/// each thread its own checker over a shared [`StiffnessModel`].
pub struct StiffnessChecker {
    model: Arc<StiffnessModel>,
    tolerance_m: f64,
    values: Vec<f64>,
    l_values: Vec<f64>,
    rhs: Vec<f64>,
    mem: MemBuffer,
    node_active: Vec<bool>,
    uf: UnionFind,
    displacements: Vec<[f64; 6]>,
    calls: u64,
}

impl StiffnessChecker {
    pub fn new(model: Arc<StiffnessModel>) -> Self {
        let par = Par::Seq;
        let req = StackReq::any_of(&[
            model
                .symbolic
                .factorize_numeric_llt_scratch::<f64>(par, Default::default()),
            model.symbolic.solve_in_place_scratch::<f64>(1, par),
        ]);
        let n_nodes = model.n_nodes;
        StiffnessChecker {
            tolerance_m: DEFAULT_TOLERANCE_M,
            values: vec![0.0; model.matrix.symbolic().row_idx().len()],
            l_values: vec![0.0; model.symbolic.len_val()],
            rhs: vec![0.0; model.n_free],
            mem: MemBuffer::new(req),
            node_active: vec![false; n_nodes],
            uf: UnionFind::new(n_nodes + 1),
            displacements: vec![[0.0; 6]; n_nodes],
            calls: 0,
            model,
        }
    }

    pub fn with_tolerance(mut self, tolerance_m: f64) -> Self {
        self.tolerance_m = tolerance_m;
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
        self.calls
    }

    /// Per-node displacements (u_x, u_y, u_z, θ_x, θ_y, θ_z) of the last
    /// successful solve; zero for inactive and fixed DOFs.
    pub fn displacements(&self) -> &[[f64; 6]] {
        &self.displacements
    }

    /// STIFF(G, P) for the printed elements `printed` (indices into the
    /// problem's element list, each at most once).
    pub fn check(&mut self, printed: &[usize]) -> StiffnessReport {
        self.calls += 1;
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

        // Assemble on the full pattern.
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
        for (n, dofs) in m.node_dofs.iter().enumerate() {
            if !self.node_active[n] {
                for &d in dofs {
                    if d != FIXED {
                        self.values[m.diag_pos[d as usize] as usize] = 1.0;
                    }
                }
            }
        }

        let stack = MemStack::new(&mut self.mem);
        let a = faer::sparse::SparseColMatRef::new(m.matrix.symbolic(), &self.values);
        let llt = match m.symbolic.factorize_numeric_llt(
            &mut self.l_values,
            a,
            m.side,
            LltRegularization::default(),
            Par::Seq,
            stack,
            Default::default(),
        ) {
            Ok(llt) => llt,
            Err(_) => {
                report.stiff = false;
                report.max_translation_m = None;
                report.max_rotation_rad = None;
                report.failure = Some(NotStiff::Singular);
                return report;
            }
        };
        let n = m.n_free;
        let stack = MemStack::new(&mut self.mem);
        llt.solve_in_place_with_conj(
            Conj::No,
            MatMut::from_column_major_slice_mut(&mut self.rhs, n, 1),
            Par::Seq,
            stack,
        );

        let (mut max_t, mut max_node, mut max_r) = (0.0f64, None, 0.0f64);
        for (node, dofs) in m.node_dofs.iter().enumerate() {
            if !self.node_active[node] {
                continue;
            }
            let mut u = [0.0; 6];
            for k in 0..6 {
                if dofs[k] != FIXED {
                    u[k] = self.rhs[dofs[k] as usize];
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
}
