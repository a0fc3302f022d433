//! Normalised least squares with forgetting, a covariance bound and projection
//! (Eqs. 22–25), discretised for a sample period `T`.
//!
//! ## The continuous law (paper)
//! `ξ = γᵀϑ̂ − F` (22), `ϑ̂˙ = −Γ γ ξ / m²` (23, 25) with `m² = 1 + α tr(γᵀΓγ)`, and
//! `Γ̇ = kΓ − ΓγγᵀΓ / m²` while `λ_max(Γ) ≤ ρ_m`, else 0 (24); the estimate is projected onto
//! `[ϑ_min, ϑ_max]` (25).
//!
//! ## Its discretisation (here)
//! With `γ` held over a step, the information `Γ⁻¹` obeys `d(Γ⁻¹)/dt = −kΓ⁻¹ + γγᵀ/m²`,
//! whose exact solution over one step is `Γ⁻¹ ← e^{−kT} Γ⁻¹ + w γγᵀ/m²`,
//! `w = (1 − e^{−kT})/k` (`= T` for `k = 0`). We apply the forgetting factor `e^{kT}` to `Γ`,
//! then add the information one output column `g` of `γ` at a time (the matrix-inversion
//! lemma, so no matrix is inverted): `Γ ← Γ − Γg gᵀΓ / (m²/w + gᵀΓg)`, and update
//! `ϑ̂ ← ϑ̂ + Γ g (F_j − gᵀϑ̂) / (m²/w)` with the updated `Γ` — the discrete form of
//! `ϑ̂˙ = −Γγξ/m²`. Then every component is clamped into its bounds (Eq. 25's projection:
//! the estimate never leaves `[ϑ_min, ϑ_max]`).
//!
//! ## The covariance bound
//! Read literally, Eq. 24 stops all covariance change once `λ_max(Γ) > ρ_m`, which would
//! freeze `Γ` above the bound for ever. We freeze only the growth: forgetting is skipped for
//! a step whenever it would take the Gershgorin bound of `λ_max(Γ)` (the largest absolute
//! row sum, ≥ λ_max) above `ρ_m`, while new information still shrinks `Γ`. So `λ_max(Γ) ≤
//! ρ_m` holds at every step once it holds at the start. Optionally, `Γ` is reset to `Γ₀`
//! when that bound falls below `reset_below` (information collapse: the estimator would
//! stop adapting).

use nalgebra::{DMatrix, DVector};

use crate::error::{Error, non_negative, positive};

/// Settings of a [`LeastSquares`] estimator.
#[derive(Clone, Debug)]
pub struct LeastSquaresConfig {
    /// Sample period `T` (s).
    pub dt: f64,
    /// Normalisation weight α of Eq. 23–24 (Table 1: 0.4).
    pub alpha: f64,
    /// Forgetting rate `k` of Eq. 24 (1/s); 0 = no forgetting.
    pub forgetting: f64,
    /// Initial covariance `Γ₀ = gamma0 · 1`.
    pub gamma0: f64,
    /// Bound ρ_m on `λ_max(Γ)`.
    pub rho_max: f64,
    /// Reset `Γ` to `Γ₀` when its `λ_max` bound falls below this (`None`: never).
    pub reset_below: Option<f64>,
    /// Lower bounds `ϑ_min` (length = number of parameters).
    pub lower: Vec<f64>,
    /// Upper bounds `ϑ_max`.
    pub upper: Vec<f64>,
    /// Initial estimate (clamped into the bounds).
    pub initial: Vec<f64>,
}

/// What one update did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct UpdateStatus {
    /// The sample was ignored, state unchanged: NaN or infinite entries, a physically
    /// implausible value (`implausible`), or an update that overflowed (`reset` too).
    pub rejected: bool,
    /// The sample was rejected as physically implausible before it touched any state.
    pub implausible: bool,
    /// The covariance growth (forgetting) was frozen by the ρ_m bound this step.
    pub frozen: bool,
    /// The covariance was reset to `Γ₀` this step.
    pub reset: bool,
    /// How many parameters the projection clamped this step.
    pub projected: usize,
    /// Norm of the a-priori prediction error `‖ξ‖`.
    pub prediction_error: f64,
    /// The Gershgorin bound of `λ_max(Γ)` after the update.
    pub gamma_bound: f64,
}

/// A least-squares estimator of `p` parameters from `m`-output regressions `F = γᵀ ϑ`,
/// with all buffers allocated at construction.
#[derive(Clone, Debug)]
pub struct LeastSquares {
    cfg: LeastSquaresConfig,
    theta: DVector<f64>,
    /// ϑ before the current update (restored when the update overflows).
    theta_prev: DVector<f64>,
    gamma: DMatrix<f64>,
    /// Gershgorin's bound on λ_max(Γ) for the current Γ (kept with Γ: one row-sum pass per
    /// update instead of one per use).
    bound: f64,
    gg: DVector<f64>,
    nz: Vec<usize>,
    updates: u64,
}

/// `out = Γ g` using only the non-zero entries of `g` (exact: skipped terms are exact
/// zeros), and the indices where `out` is non-zero into `nz`. Regressors of the per-axis and
/// payload estimators are sparse, so this saves most of the work.
/// Returns whether the sparse path was taken (dense regressors use the dense kernels).
fn sparse_gamma_g(
    gamma: &DMatrix<f64>,
    g: &nalgebra::DVectorView<'_, f64>,
    out: &mut DVector<f64>,
    nz: &mut Vec<usize>,
) -> bool {
    let nnz = g.iter().filter(|v| **v != 0.0).count();
    if 3 * nnz > g.len() {
        gamma.mul_to(g, out);
        return false;
    }
    out.fill(0.0);
    for (j, gj) in g.iter().enumerate() {
        if *gj != 0.0 {
            out.axpy(*gj, &gamma.column(j), 1.0);
        }
    }
    nz.clear();
    nz.extend(
        out.iter()
            .enumerate()
            .filter(|(_, v)| **v != 0.0)
            .map(|(i, _)| i),
    );
    3 * nz.len() <= g.len()
}

fn gershgorin(m: &DMatrix<f64>) -> f64 {
    (0..m.nrows())
        .map(|i| m.row(i).iter().map(|x| x.abs()).sum::<f64>())
        .fold(0.0, f64::max)
}

impl LeastSquares {
    /// Checks the configuration and allocates.
    pub fn new(cfg: LeastSquaresConfig) -> Result<Self, Error> {
        positive("dt", cfg.dt)?;
        non_negative("alpha", cfg.alpha)?;
        non_negative("forgetting", cfg.forgetting)?;
        positive("gamma0", cfg.gamma0)?;
        positive("rho_max", cfg.rho_max)?;
        if cfg.gamma0 > cfg.rho_max {
            return Err(Error::Config {
                field: "gamma0",
                value: cfg.gamma0,
                reason: "must not exceed rho_max",
            });
        }
        if let Some(r) = cfg.reset_below {
            positive("reset_below", r)?;
        }
        let p = cfg.initial.len();
        for (what, v) in [("lower", &cfg.lower), ("upper", &cfg.upper)] {
            if v.len() != p {
                return Err(Error::Dimension {
                    what,
                    expected: p,
                    got: v.len(),
                });
            }
        }
        for i in 0..p {
            let (lo, hi) = (cfg.lower[i], cfg.upper[i]);
            if lo.is_nan() || hi.is_nan() || lo > hi || !cfg.initial[i].is_finite() {
                return Err(Error::Config {
                    field: "lower/upper/initial",
                    value: i as f64,
                    reason: "need lower <= upper and a finite initial value (value = index)",
                });
            }
        }
        let theta = DVector::from_iterator(
            p,
            cfg.initial
                .iter()
                .zip(cfg.lower.iter().zip(&cfg.upper))
                .map(|(x, (lo, hi))| x.clamp(*lo, *hi)),
        );
        let gamma = DMatrix::identity(p, p) * cfg.gamma0;
        Ok(Self {
            theta_prev: theta.clone(),
            theta,
            bound: gershgorin(&gamma),
            gamma,
            gg: DVector::zeros(p),
            nz: Vec::with_capacity(p),
            cfg,
            updates: 0,
        })
    }

    /// Number of parameters.
    pub fn len(&self) -> usize {
        self.theta.len()
    }

    /// Whether there are no parameters.
    pub fn is_empty(&self) -> bool {
        self.theta.is_empty()
    }

    /// The current estimate ϑ̂.
    pub fn estimate(&self) -> &DVector<f64> {
        &self.theta
    }

    /// The covariance Γ.
    pub fn covariance(&self) -> &DMatrix<f64> {
        &self.gamma
    }

    /// The configuration.
    pub fn config(&self) -> &LeastSquaresConfig {
        &self.cfg
    }

    /// Number of accepted updates.
    pub fn updates(&self) -> u64 {
        self.updates
    }

    /// Prediction `γᵀ ϑ̂` into `out` (length m).
    pub fn predict(&self, gamma_t: &DMatrix<f64>, out: &mut DVector<f64>) {
        gamma_t.tr_mul_to(&self.theta, out);
    }

    /// One update with regressor `gamma_t` (p × m: one column per output) and measured
    /// outputs `f` (length m). Returns what happened; never panics on data values.
    pub fn update(&mut self, gamma_t: &DMatrix<f64>, f: &[f64]) -> Result<UpdateStatus, Error> {
        let p = self.len();
        if gamma_t.nrows() != p {
            return Err(Error::Dimension {
                what: "regressor rows",
                expected: p,
                got: gamma_t.nrows(),
            });
        }
        if gamma_t.ncols() != f.len() {
            return Err(Error::Dimension {
                what: "outputs",
                expected: gamma_t.ncols(),
                got: f.len(),
            });
        }
        let mut status = UpdateStatus::default();
        if !gamma_t.iter().chain(f.iter()).all(|x| x.is_finite()) {
            status.rejected = true;
            status.gamma_bound = self.bound;
            return Ok(status);
        }
        self.theta_prev.copy_from(&self.theta);
        let cfg = &self.cfg;
        // Normalisation with the a-priori covariance.
        let mut tr = 0.0;
        let mut err2 = 0.0;
        for j in 0..gamma_t.ncols() {
            let g = gamma_t.column(j);
            sparse_gamma_g(&self.gamma, &g.as_view(), &mut self.gg, &mut self.nz);
            tr += g.dot(&self.gg);
            let e = g.dot(&self.theta) - f[j];
            err2 += e * e;
        }
        status.prediction_error = err2.sqrt();
        if !(tr.is_finite() && err2.is_finite()) {
            // The sample's numbers square past f64: nothing it says can be used.
            status.rejected = true;
            status.gamma_bound = self.bound;
            tracing::warn!("least-squares sample overflows: rejected");
            return Ok(status);
        }
        let m2 = 1.0 + cfg.alpha * tr.max(0.0);
        let kt = cfg.forgetting * cfg.dt;
        let (grow, w) = if kt > 0.0 {
            (kt.exp(), -(-kt).exp_m1() / cfg.forgetting)
        } else {
            (1.0, cfg.dt)
        };
        // Forgetting, unless it would break the ρ_m bound (Eq. 24's freeze).
        if grow > 1.0 {
            if self.bound * grow <= cfg.rho_max {
                self.gamma *= grow;
            } else {
                status.frozen = true;
            }
        }
        let c = m2 / w;
        let mut dense_update = false;
        for j in 0..gamma_t.ncols() {
            let g = gamma_t.column(j);
            let sparse = sparse_gamma_g(&self.gamma, &g.as_view(), &mut self.gg, &mut self.nz);
            let s = c + g.dot(&self.gg);
            let e = f[j] - g.dot(&self.theta);
            // Γ ← Γ − Γg gᵀΓ / s, then ϑ ← ϑ + Γ_new g e / c (= Γ_old g e / s); the rank-one
            // term is non-zero only on the rows and columns where Γg is.
            self.theta.axpy(e / s, &self.gg, 1.0);
            if sparse {
                // Each entry pair computed once and written to both halves: Γ stays exactly
                // symmetric.
                for (ia, &a) in self.nz.iter().enumerate() {
                    let ga = self.gg[a] / s;
                    for &b in &self.nz[ia..] {
                        let v = self.gamma[(a, b)] - ga * self.gg[b];
                        self.gamma[(a, b)] = v;
                        self.gamma[(b, a)] = v;
                    }
                }
            } else {
                self.gamma.ger(-1.0 / s, &self.gg, &self.gg, 1.0);
                dense_update = true;
            }
        }
        // Dense rank-one downdates drift from symmetry in floating point (the classic RLS
        // instability with a large Γ₀): restore it after them. (The sparse path and the
        // scalar forgetting keep Γ exactly symmetric.)
        if dense_update {
            for r in 0..p {
                for c in 0..r {
                    let m = 0.5 * (self.gamma[(r, c)] + self.gamma[(c, r)]);
                    self.gamma[(r, c)] = m;
                    self.gamma[(c, r)] = m;
                }
            }
        }
        let bound = gershgorin(&self.gamma);
        // Overflow (a finite but huge sample, e.g. 1e155 squared): ϑ goes back to where it
        // was, Γ to Γ₀, and the sample counts as rejected — never a NaN estimate.
        if !bound.is_finite() || !self.theta.iter().all(|x| x.is_finite()) {
            self.theta.copy_from(&self.theta_prev);
            self.gamma.fill(0.0);
            self.gamma.fill_diagonal(cfg.gamma0);
            self.bound = cfg.gamma0;
            status.rejected = true;
            status.reset = true;
            status.gamma_bound = cfg.gamma0;
            tracing::warn!("least-squares update overflowed: estimate kept, covariance reset");
            return Ok(status);
        }
        self.bound = bound;
        if cfg.reset_below.is_some_and(|r| bound < r) {
            self.gamma.fill(0.0);
            self.gamma.fill_diagonal(cfg.gamma0);
            // Gershgorin of γ₀·1 is γ₀.
            self.bound = cfg.gamma0;
            status.reset = true;
        }
        for i in 0..p {
            let (lo, hi) = (cfg.lower[i], cfg.upper[i]);
            let x = self.theta[i];
            // `!(lo ≤ x ≤ hi)` also catches NaN, which `clamp` would keep.
            if !(lo..=hi).contains(&x) {
                self.theta[i] = if x.is_nan() {
                    self.theta_prev[i].clamp(lo, hi)
                } else {
                    x.clamp(lo, hi)
                };
                status.projected += 1;
            }
        }
        status.gamma_bound = self.bound;
        self.updates += 1;
        Ok(status)
    }
}
