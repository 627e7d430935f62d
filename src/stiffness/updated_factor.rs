//! A Cholesky factor kept up to date by low-rank modifications, for fast
//! STIFF verdicts.
//!
//! Consecutive STIFF calls of a search differ by an element or two. A
//! partial refactorisation (see [`super::supernodal_llt`]) recomputes every
//! supernode on the changed columns' paths to the root, each with the dense
//! updates of all its descendants: on the 6427-bar bridge about 80 Mflop
//! for one element. The matrix itself changes by a few small dense blocks,
//! ΔA = Σ λₜ uₜ uₜᵀ (at most 12 nonzero eigenvalues per element), and
//! updating the factor by those costs about 3 Mflop.
//!
//! An updated factor's bits depend on the calls before, and a verdict must
//! not. So the solution is refined once with it (x̂ = x̃ + A'⁻¹(b − A x̃),
//! A' the updated factor's matrix) and the correction measures how far off
//! x̃ was; the caller takes the verdict only where the refined largest
//! translation clears the tolerance by several times that, which no
//! rounding of the exact path can cross. Elsewhere (near the tolerance,
//! after a downdate that cancelled, a non-positive pivot, a change too
//! large) the exact path answers.

use std::sync::Arc;

use nalgebra::{DMatrix, SymmetricEigen};

use super::active_system::{lower_symmetric_times, ActiveSystem};
use super::supernodal_llt::{same_bits, ModifyScratch, SupernodalPlan};

/// A change touching more DOFs than this goes to the exact path (the
/// eigendecomposition and the sweeps grow with it; a partial
/// refactorisation does not).
pub(crate) const MAX_CHANGED_DOFS: usize = 48;

/// Rank-one modifications a factor takes before it is taken again from
/// an exact factorisation (rounding accumulates with each).
pub(crate) const MAX_VECTORS: usize = 384;

/// A downdate whose new squared pivot is below this share of the old has
/// cancelled most of the column's digits: the exact path answers.
const LEAST_PIVOT_RATIO: f64 = 1e-8;

/// Eigenvalues of ΔA below this share of its largest are rounding, not
/// stiffness (an element's rigid-body modes).
const EIGEN_CUTOFF: f64 = 1e-14;

/// A factor whose last refinement moved the largest translation by at
/// most this share may answer unrefined for [`REMEASURE_EVERY`] calls,
/// where the translation is at most half or at least 1.5 times the
/// tolerance: an error 50 million times the measured one would be needed to
/// cross it, and the modifications since must not have cancelled digits
/// the measurement did not see ([`REFINE_BELOW_PIVOT_RATIO`]). The bridge
/// measures 1e-10 to 1e-9.
pub(crate) const TRUSTED_REL: f64 = 1e-8;
pub(crate) const REMEASURE_EVERY: usize = 16;

/// Modifications whose downdates, since the last refinement, kept less
/// than this share of a squared pivot (the product over the calls of each
/// call's least ratio) have lost digits the last measurement did not see:
/// the call is refined however good the factor measured before. At 1e-4
/// for one call alone, the tests' lattice tower walk answered unrefined
/// with 8 % of the largest translation wrong (the exact path agreeing with
/// faer's to 1e-15); at 0.1 over the calls, 2.4e-10.
const REFINE_BELOW_PIVOT_RATIO: f64 = 0.1;

/// Why the updated factor gave no solution.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Declined {
    /// It holds another system, or none, or too many modifications.
    NotHeld,
    /// The change touches more than [`MAX_CHANGED_DOFS`] DOFs.
    TooLarge,
    /// A downdate cancelled or met a non-positive pivot, or the solution
    /// is not finite; the factor is dropped.
    Unstable,
}

/// The factor of one system's matrix `values`, modified call after call.
#[derive(Default)]
pub(crate) struct UpdatedFactor {
    system: Option<Arc<ActiveSystem>>,
    l: Vec<f64>,
    values: Vec<f64>,
    vectors: usize,
    /// The modification's vectors, row by row (kept zero between calls).
    w: Vec<f64>,
    /// Local DOFs the change touches, and each one's place among them.
    dofs: Vec<usize>,
    place: Vec<u32>,
    delta: Vec<(u32, u32, f64)>,
    scratch: ModifyScratch,
    b: Vec<f64>,
    temp: Vec<f64>,
    /// The last refinement's relative step, and calls answered since
    /// without refinement.
    measured_rel: f64,
    unrefined: usize,
    /// The product of the modifications' least pivot ratios since the
    /// last refinement.
    least_since_measured: f64,
    /// Positions of the values the last modification changed.
    changed_at: Vec<usize>,
}

const NOWHERE: u32 = u32::MAX;

impl UpdatedFactor {
    /// Whether it holds a factor of `system` that may take more modifications.
    pub(crate) fn holds(&self, system: &Arc<ActiveSystem>) -> bool {
        self.vectors <= MAX_VECTORS && self.system.as_ref().is_some_and(|s| Arc::ptr_eq(s, system))
    }

    /// Starts from the exact factor `l` of `system`'s matrix `values`.
    pub(crate) fn adopt(&mut self, system: &Arc<ActiveSystem>, l: &[f64], values: &[f64]) {
        self.system = Some(Arc::clone(system));
        self.l.clear();
        self.l.extend_from_slice(l);
        self.values.clear();
        self.values.extend_from_slice(values);
        self.vectors = 0;
        self.measured_rel = f64::INFINITY;
    }

    pub(crate) fn drop_factor(&mut self) {
        self.system = None;
    }

    /// Modifies the factor to the matrix `values` of `system` (which it
    /// must hold), then solves A x = b with it: `x` holds b on entry and x̃
    /// on success. On `Err`, `x` holds b again.
    pub(crate) fn solve(
        &mut self,
        system: &ActiveSystem,
        values: &[f64],
        x: &mut [f64],
    ) -> Result<(), Declined> {
        let plan = system.plan.as_ref().ok_or(Declined::NotHeld)?;
        self.modify_to(system, plan, values)?;
        self.b.clear();
        self.b.extend_from_slice(x);
        plan.solve(&self.l, x, &mut self.temp);
        if x.iter().any(|v| !v.is_finite()) {
            x.copy_from_slice(&self.b);
            self.drop_factor();
            return Err(Declined::Unstable);
        }
        Ok(())
    }

    /// One step of iterative refinement of the x̃ that [`Self::solve`] left
    /// in `x`: the step A'⁻¹(b − A x̃) into `correction` (its size bounds
    /// x̃'s error: the factor's matrix A' is close to A) and x̂ = x̃ + step
    /// into `x`. On `Err`, `x` holds b again.
    pub(crate) fn refine(
        &mut self,
        system: &ActiveSystem,
        values: &[f64],
        x: &mut [f64],
        correction: &mut Vec<f64>,
    ) -> Result<(), Declined> {
        let plan = system.plan.as_ref().ok_or(Declined::NotHeld)?;
        // r = b − A x̃.
        correction.resize(x.len(), 0.0);
        lower_symmetric_times(&system.lower, values, x, correction);
        for (r, &b) in correction.iter_mut().zip(&self.b) {
            *r = b - *r;
        }
        plan.solve(&self.l, correction, &mut self.temp);
        let mut finite = true;
        for (xi, &di) in x.iter_mut().zip(correction.iter()) {
            *xi += di;
            finite &= xi.is_finite();
        }
        if !finite {
            x.copy_from_slice(&self.b);
            self.drop_factor();
            return Err(Declined::Unstable);
        }
        Ok(())
    }

    /// Records a refinement's relative step (its largest translation over
    /// the largest translation): the factor's measured accuracy.
    pub(crate) fn measured(&mut self, relative_step: f64) {
        self.measured_rel = relative_step;
        self.unrefined = 0;
        self.least_since_measured = 1.0;
    }

    /// Whether the factor's accuracy was measured lately and found good
    /// enough that a verdict far from the tolerance needs no refinement
    /// (see [`TRUSTED_REL`]); counts the call as one more unrefined.
    pub(crate) fn trusted(&mut self) -> bool {
        let ok = self.measured_rel <= TRUSTED_REL
            && self.unrefined < REMEASURE_EVERY
            && self.least_since_measured >= REFINE_BELOW_PIVOT_RATIO;
        if ok {
            self.unrefined += 1;
        }
        ok
    }

    /// Puts b back into `x` after a declined verdict.
    pub(crate) fn restore_rhs(&self, x: &mut [f64]) {
        x.copy_from_slice(&self.b);
    }

    /// ΔA from the values factorised to `values`, as ± rank-one terms, into the factor.
    fn modify_to(
        &mut self,
        system: &ActiveSystem,
        plan: &SupernodalPlan,
        values: &[f64],
    ) -> Result<(), Declined> {
        let n = system.dofs();
        self.place.resize(n, NOWHERE);
        self.dofs.clear();
        self.delta.clear();
        let (cp, ri) = (system.lower.col_ptr(), system.lower.row_idx());
        let mut too_large = false;
        self.changed_at.clear();
        'cols: for j in 0..n {
            let (lo, hi) = (cp[j], cp[j + 1]);
            // Most columns are the same bits: one comparison of the column.
            if same_bits(&values[lo..hi], &self.values[lo..hi]) {
                continue;
            }
            for k in lo..hi {
                if values[k].to_bits() == self.values[k].to_bits() {
                    continue;
                }
                self.changed_at.push(k);
                for d in [ri[k], j] {
                    if self.place[d] == NOWHERE {
                        if self.dofs.len() == MAX_CHANGED_DOFS {
                            too_large = true;
                            break 'cols;
                        }
                        self.place[d] = self.dofs.len() as u32;
                        self.dofs.push(d);
                    }
                }
                self.delta
                    .push((ri[k] as u32, j as u32, values[k] - self.values[k]));
            }
        }
        if too_large {
            for &d in &self.dofs {
                self.place[d] = NOWHERE;
            }
            return Err(Declined::TooLarge);
        }
        let m = self.dofs.len();
        if m == 0 {
            return Ok(());
        }
        let mut dense = DMatrix::<f64>::zeros(m, m);
        for &(i, j, v) in &self.delta {
            let (pi, pj) = (
                self.place[i as usize] as usize,
                self.place[j as usize] as usize,
            );
            dense[(pi, pj)] = v;
            dense[(pj, pi)] = v;
        }
        for &d in &self.dofs {
            self.place[d] = NOWHERE;
        }
        let eigen = SymmetricEigen::new(dense);
        let largest = eigen
            .eigenvalues
            .iter()
            .fold(0.0f64, |a, &v| a.max(v.abs()));
        // Updates before downdates: every matrix in between is then at
        // least the final one, positive definite when it is.
        let mut terms: Vec<usize> = (0..m)
            .filter(|&t| eigen.eigenvalues[t].abs() > EIGEN_CUTOFF * largest)
            .collect();
        terms.sort_by_key(|&t| eigen.eigenvalues[t] < 0.0);
        let r = terms.len();
        let sigma: Vec<f64> = terms
            .iter()
            .map(|&t| eigen.eigenvalues[t].signum())
            .collect();
        if self.w.len() < n * r {
            self.w.resize(n * r, 0.0);
        }
        for (c, &t) in terms.iter().enumerate() {
            let scale = eigen.eigenvalues[t].abs().sqrt();
            for (p, &d) in self.dofs.iter().enumerate() {
                self.w[d * r + c] = scale * eigen.eigenvectors[(p, t)];
            }
        }
        let least = plan.modify(
            &mut self.l,
            &mut self.w,
            &sigma,
            &self.dofs,
            &mut self.scratch,
        );
        self.least_since_measured *= least.unwrap_or(0.0);
        if least.is_none_or(|q| q < LEAST_PIVOT_RATIO) {
            self.w.fill(0.0);
            self.drop_factor();
            return Err(Declined::Unstable);
        }
        for &k in &self.changed_at {
            self.values[k] = values[k];
        }
        self.vectors += r;
        Ok(())
    }
}
