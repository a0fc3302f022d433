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

use crate::error::{Error, all_finite, non_negative, positive};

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
///
/// The covariance is dense ([`LeastSquares::new`]) or block-diagonal
/// ([`LeastSquares::block_diagonal`]): with `n` blocks, block `k` holds the parameters `k, k +
/// n, k + 2n, …`, and every regressor column must stay within one block (the paper's per-axis
/// model: axis `k`'s `M_k, C_k, G_k`). `Γ` then stays block-diagonal exactly, and an update
/// costs `n` small products instead of one `p × p` one.
#[derive(Clone, Debug)]
pub struct LeastSquares {
    cfg: LeastSquaresConfig,
    theta: DVector<f64>,
    /// ϑ before the current update (restored when the update overflows).
    theta_prev: DVector<f64>,
    /// The diagonal blocks of Γ (one `p × p` block when dense).
    blocks: Vec<DMatrix<f64>>,
    /// Gershgorin's bound on λ_max(Γ) for the current Γ (kept with Γ: one row-sum pass per
    /// update instead of one per use).
    bound: f64,
    /// One regressor column's entries in its block (block-diagonal case).
    g_block: DVector<f64>,
    /// `Γ_b g_b` for the current column.
    gg: DVector<f64>,
    /// [`LeastSquares::update_per_block`]'s `Γ_k g_k` of every block (parameter layout), and
    /// its `gᵀΓg` and `gᵀϑ̂` per block.
    gg_all: Vec<f64>,
    block_ggg: Vec<f64>,
    block_pred: Vec<f64>,
    /// [`LeastSquares::recursive_step`]'s `u_j` (p × p: up to p outputs) and `1/s_j`.
    u_all: Vec<f64>,
    inv_s: Vec<f64>,
    /// The step's forgetting factor `e^{kT}` and information weight `w = (1 − e^{−kT})/k`.
    step_factors: (f64, f64),
    nz: Vec<usize>,
    /// Gershgorin's row sums of one block (scratch).
    row_sums: Vec<f64>,
    updates: u64,
}

/// `out = Γ g` using only the non-zero entries of `g` (exact: skipped terms are exact
/// zeros), and the indices where `out` is non-zero into `nz`. Regressors of the per-axis and
/// payload estimators are sparse (the payload's: 12 of 22 entries a column), so this saves
/// much of the work; a `g` without zeros takes the dense product. Returns whether the
/// downdate should take the pairwise (sparse) path: `Γg` non-zero on at most a third of the
/// rows, or `always` (small blocks, where the pairwise downdate is cheapest).
fn sparse_gamma_g(
    gamma: &DMatrix<f64>,
    g: &nalgebra::DVectorView<'_, f64>,
    out: &mut DVector<f64>,
    nz: &mut Vec<usize>,
    always: bool,
) -> bool {
    let gs = g.as_slice();
    let nnz = gs.iter().filter(|v| **v != 0.0).count();
    if !always && nnz == gs.len() {
        gamma.mul_to(g, out);
        return false;
    }
    let rows = gamma.nrows();
    let (o, m) = (out.as_mut_slice(), gamma.as_slice());
    // The payload estimator's sizes (`payload_sized!`) with `Γg` in registers; the same
    // sums in the same order as the general loop.
    let fixed = payload_sized!(rows, gamma_g_fixed(m, gs, o));
    if fixed.is_none() {
        gamma_g_general(m, gs, o);
    }
    if !always && 3 * nnz > g.len() {
        // Γg is dense unless Γ is sparse: the dense downdate, no index list.
        return false;
    }
    nz.clear();
    nz.extend(
        out.as_slice()
            .iter()
            .enumerate()
            .filter(|(_, v)| **v != 0.0)
            .map(|(i, _)| i),
    );
    always || 3 * nz.len() <= g.len()
}

/// `out = Γ g` for a square column-major `Γ` (`out.len()` rows) over the non-zero entries
/// of `g`, column after column.
fn gamma_g_general(m: &[f64], g: &[f64], out: &mut [f64]) {
    out.fill(0.0);
    for (gj, col) in g.iter().zip(m.chunks_exact(out.len().max(1))) {
        if *gj == 0.0 {
            continue;
        }
        // Column j of Γ, contiguous (column-major): a loop the compiler vectorises.
        for (oi, x) in out.iter_mut().zip(col) {
            *oi += x * gj;
        }
    }
}

/// `out = Γ g` for a `P × P` column-major `Γ` over the non-zero entries of `g`, summed in
/// registers column after column (where a sum in `out` would be stored and reloaded for
/// every column). `None` when the sizes are not `P`.
fn gamma_g_fixed<const P: usize>(m: &[f64], g: &[f64], out: &mut [f64]) -> Option<()> {
    let (cols, rest) = m.as_chunks::<P>();
    let out = <&mut [f64; P]>::try_from(out).ok()?;
    if cols.len() != P || !rest.is_empty() || g.len() != P {
        return None;
    }
    let mut acc = [0.0; P];
    for (gj, col) in g.iter().zip(cols) {
        if *gj == 0.0 {
            continue;
        }
        for k in 0..P {
            acc[k] += col[k] * gj;
        }
    }
    *out = acc;
    Some(())
}

/// `Σ aᵢ bᵢ` in four lanes: entry `i` into lane `i mod 4` by fused multiply-adds, then
/// `(l₀ + l₁) + (l₂ + l₃)`: four chains of a quarter of the length where one sum in order is
/// a chain of every entry (the payload estimator's 22, some 90 cycles of latency each).
#[inline(always)]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let (ca, ra) = a.as_chunks::<4>();
    let (cb, rb) = b.as_chunks::<4>();
    let mut acc = [0.0; 4];
    for (x, y) in ca.iter().zip(cb) {
        for l in 0..4 {
            acc[l] = x[l].mul_add(y[l], acc[l]);
        }
    }
    for (l, (x, y)) in ra.iter().zip(rb).enumerate() {
        acc[l] = x.mul_add(*y, acc[l]);
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3])
}

/// Blocks of at most this size always take the pairwise (sparse) downdate.
const SMALL_BLOCK: usize = 4;

/// Gershgorin's bound of a symmetric matrix: its largest absolute row sum. The rows are
/// summed elementwise down the columns (`sums`, at least `nrows` long: vectorised, where one
/// sum per column would be a serial chain of additions); by symmetry each row sum is the same
/// numbers in the same order as its column's.
fn gershgorin(m: &DMatrix<f64>, sums: &mut [f64]) -> f64 {
    if m.nrows() <= SMALL_BLOCK {
        // Small blocks (the paper's 3 × 3): a sum per column is quicker than the scratch.
        return column_sums_bound(m.as_slice(), m.nrows());
    }
    let sums = &mut sums[..m.nrows()];
    sums.fill(0.0);
    for col in m.as_slice().chunks_exact(m.nrows().max(1)) {
        add_abs(sums, col);
    }
    sums.iter().fold(0.0, |b: f64, &x| b.max(x))
}

/// Gershgorin's bound of a small symmetric matrix (column-major, `rows` rows) as the largest
/// column sum of absolute values (by symmetry, the row sums).
fn column_sums_bound(m: &[f64], rows: usize) -> f64 {
    m.chunks_exact(rows.max(1))
        .map(|col| col.iter().map(|x| x.abs()).sum::<f64>())
        .fold(0.0, f64::max)
}

/// `sums += |col|` elementwise.
#[inline]
fn add_abs(sums: &mut [f64], col: &[f64]) {
    for (s, x) in sums.iter_mut().zip(col) {
        *s += x.abs();
    }
}

/// Gershgorin's bound of a block-diagonal matrix: the largest of its blocks'.
fn blocks_bound(blocks: &[DMatrix<f64>], sums: &mut [f64]) -> f64 {
    blocks
        .iter()
        .map(|b| gershgorin(b, sums))
        .fold(0.0, f64::max)
}

/// Which block regressor column `g` lies in: `Ok(None)` for an all-zero column, `Err(())`
/// when its non-zero entries fall in two blocks.
fn block_of(g: &[f64], n_blocks: usize) -> Result<Option<usize>, ()> {
    if n_blocks == 1 {
        return Ok(Some(0));
    }
    let mut found = None;
    for (i, x) in g.iter().enumerate() {
        if *x != 0.0 {
            let b = i % n_blocks;
            match found {
                None => found = Some(b),
                Some(f) if f != b => return Err(()),
                _ => {}
            }
        }
    }
    Ok(found)
}

/// The downdate of [`LeastSquares::recursive_step`] on a `p × p` column-major `Γ`: every
/// column scaled by the forgetting factor `applied`, then each entry `Γ_ab − Σ_j w_ja w_jb`
/// over the rows `w_j` of `w` (`p` long each) in order, one fused multiply-add a term; the
/// absolute row sums into `sums` (`p` long). Returns Gershgorin's bound, the largest sum.
fn downdate_general(gamma: &mut [f64], w: &[f64], p: usize, applied: f64, sums: &mut [f64]) -> f64 {
    sums.fill(0.0);
    for (b, col) in gamma.chunks_exact_mut(p.max(1)).enumerate() {
        // Whole columns: an entry above the diagonal goes through its mirror's operations
        // with the factors of each product swapped, and a fused multiply-add rounds the
        // exact product, so both halves get the same numbers (Γ stays exactly symmetric)
        // from contiguous rows, where copying the mirror would read row b across columns.
        if applied != 1.0 {
            for x in col.iter_mut() {
                *x *= applied;
            }
        }
        // Eight rows, then four, held across the outputs (the same operations per entry,
        // in output order): two chains of four overlap their latencies.
        let (c8, rest) = col.as_chunks_mut::<8>();
        for (r, xs) in c8.iter_mut().enumerate() {
            let mut acc = *xs;
            for wj in w.chunks_exact(p) {
                let wb = wj[b];
                let wa = &wj[8 * r..8 * r + 8];
                for k in 0..8 {
                    acc[k] = (-wa[k]).mul_add(wb, acc[k]);
                }
            }
            *xs = acc;
        }
        let r4 = 8 * c8.len();
        let (c4, cr) = rest.as_chunks_mut::<4>();
        for (r, xs) in c4.iter_mut().enumerate() {
            let mut acc = *xs;
            let at = r4 + 4 * r;
            for wj in w.chunks_exact(p) {
                let wb = wj[b];
                let wa = &wj[at..at + 4];
                for k in 0..4 {
                    acc[k] = (-wa[k]).mul_add(wb, acc[k]);
                }
            }
            *xs = acc;
        }
        let r0 = r4 + 4 * c4.len();
        for (i, x) in cr.iter_mut().enumerate() {
            for wj in w.chunks_exact(p) {
                *x = (-wj[r0 + i]).mul_add(wj[b], *x);
            }
        }
        add_abs(sums, col);
    }
    sums.iter().fold(0.0, |b: f64, &x| b.max(x))
}

/// [`downdate_general`] for `P` parameters: a whole column is held in registers across the
/// outputs (`P` independent chains of multiply-adds instead of a few, and no store between
/// outputs), with the same operations on every entry in the same order. `None` when the
/// buffers are not `P × P`, `P`-long rows and `P` sums.
fn downdate_fixed<const P: usize>(
    gamma: &mut [f64],
    w: &[f64],
    applied: f64,
    sums: &mut [f64],
) -> Option<f64> {
    let (cols, rest) = gamma.as_chunks_mut::<P>();
    let (rows, w_rest) = w.as_chunks::<P>();
    let sums = <&mut [f64; P]>::try_from(sums).ok()?;
    if cols.len() != P || !rest.is_empty() || !w_rest.is_empty() {
        return None;
    }
    let mut s = [0.0; P];
    for (b, col) in cols.iter_mut().enumerate() {
        let mut acc = *col;
        if applied != 1.0 {
            for x in acc.iter_mut() {
                *x *= applied;
            }
        }
        for wj in rows {
            let wb = wj[b];
            for k in 0..P {
                acc[k] = (-wj[k]).mul_add(wb, acc[k]);
            }
        }
        *col = acc;
        for k in 0..P {
            s[k] += acc[k].abs();
        }
    }
    *sums = s;
    Some(s.iter().fold(0.0, |b: f64, &x| b.max(x)))
}

impl LeastSquares {
    /// Checks the configuration and allocates (dense covariance).
    pub fn new(cfg: LeastSquaresConfig) -> Result<Self, Error> {
        Self::block_diagonal(cfg, 1)
    }

    /// Like [`LeastSquares::new`], with a block-diagonal covariance of `n_blocks` blocks
    /// (block `k`: the parameters `k, k + n_blocks, …`); `n_blocks` must divide the number of
    /// parameters. Every regressor column must then have its non-zero entries in one block;
    /// [`LeastSquares::update`] refuses one that does not (an error, nothing changed).
    pub fn block_diagonal(cfg: LeastSquaresConfig, n_blocks: usize) -> Result<Self, Error> {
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
        if n_blocks == 0 || !p.is_multiple_of(n_blocks) {
            return Err(Error::Config {
                field: "n_blocks",
                value: n_blocks as f64,
                reason: "must be at least 1 and divide the number of parameters",
            });
        }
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
        let kt = cfg.forgetting * cfg.dt;
        let step_factors = if kt > 0.0 {
            (kt.exp(), -(-kt).exp_m1() / cfg.forgetting)
        } else {
            (1.0, cfg.dt)
        };
        let b = p / n_blocks;
        let blocks = vec![DMatrix::identity(b, b) * cfg.gamma0; n_blocks];
        Ok(Self {
            theta_prev: theta.clone(),
            theta,
            bound: blocks_bound(&blocks, &mut vec![0.0; b]),
            row_sums: vec![0.0; b],
            blocks,
            g_block: DVector::zeros(b),
            gg: DVector::zeros(b),
            gg_all: vec![0.0; p],
            block_ggg: vec![0.0; n_blocks],
            block_pred: vec![0.0; n_blocks],
            step_factors,
            u_all: if n_blocks == 1 {
                vec![0.0; p * p]
            } else {
                Vec::new()
            },
            inv_s: vec![0.0; if n_blocks == 1 { p } else { 0 }],
            nz: Vec::with_capacity(b),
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

    /// The covariance Γ as a `p × p` matrix (allocates: assembled from the blocks).
    pub fn covariance(&self) -> DMatrix<f64> {
        let n = self.blocks.len();
        let p = self.len();
        DMatrix::from_fn(p, p, |r, c| {
            if r % n == c % n {
                self.blocks[r % n][(r / n, c / n)]
            } else {
                0.0
            }
        })
    }

    /// Number of diagonal blocks of Γ (1: dense).
    pub fn n_blocks(&self) -> usize {
        self.blocks.len()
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

    /// `Γ_b g_b` of column `j` of `gamma_t` into `self.gg` (block `b` given); returns whether
    /// the sparse path was taken, `gᵀϑ̂` and `gᵀΓg`.
    fn column_product(&mut self, gamma_t: &DMatrix<f64>, j: usize, b: usize) -> (bool, f64, f64) {
        let n = self.blocks.len();
        let g = gamma_t.column(j);
        if n == 1 {
            let sparse = sparse_gamma_g(
                &self.blocks[0],
                &g.as_view(),
                &mut self.gg,
                &mut self.nz,
                self.theta.len() <= SMALL_BLOCK,
            );
            return (sparse, g.dot(&self.theta), g.dot(&self.gg));
        }
        let mut pred = 0.0;
        for (r, x) in self.g_block.as_mut_slice().iter_mut().enumerate() {
            *x = g[b + r * n];
            pred += *x * self.theta[b + r * n];
        }
        let small = self.g_block.len() <= SMALL_BLOCK;
        let sparse = sparse_gamma_g(
            &self.blocks[b],
            &self.g_block.as_view(),
            &mut self.gg,
            &mut self.nz,
            small,
        );
        (sparse, pred, self.g_block.dot(&self.gg))
    }

    /// One update with regressor `gamma_t` (p × m: one column per output) and measured
    /// outputs `f` (length m). Returns what happened; never panics on data values. A
    /// block-diagonal estimator refuses (an error, nothing changed) a column whose non-zero
    /// entries fall in two blocks.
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
        let n = self.blocks.len();
        for j in 0..gamma_t.ncols() {
            if block_of(gamma_t.column(j).as_slice(), n).is_err() {
                return Err(Error::Config {
                    field: "regressor column",
                    value: j as f64,
                    reason: "spans two covariance blocks (value = column)",
                });
            }
        }
        if let Some(rejected) = self.reject_non_finite(gamma_t.as_slice(), f) {
            return Ok(rejected);
        }
        let mut status = UpdateStatus::default();
        self.theta_prev
            .as_mut_slice()
            .copy_from_slice(self.theta.as_slice());
        // Normalisation with the a-priori covariance.
        let mut tr = 0.0;
        let mut err2 = 0.0;
        // A dense covariance whose products Γg are all dense (the payload and full
        // estimators) takes the step from these first products (`recursive_step`).
        let m = gamma_t.ncols();
        let mut recursive = n == 1 && p > SMALL_BLOCK && m <= p;
        for j in 0..m {
            let e = match block_of(gamma_t.column(j).as_slice(), n) {
                Ok(Some(b)) => {
                    let (sparse, pred, ggg) = self.column_product(gamma_t, j, b);
                    if recursive {
                        recursive = !sparse;
                        self.u_all[j * p..(j + 1) * p].copy_from_slice(self.gg.as_slice());
                    }
                    tr += ggg;
                    pred - f[j]
                }
                _ => -f[j],
            };
            err2 += e * e;
        }
        // The recursive step scales Γ by the forgetting in its downdate pass (it reads only
        // the first products until then), the other paths at once.
        let Some((c, applied)) = self.forget(tr, err2, &mut status, !recursive) else {
            return Ok(status);
        };
        if recursive {
            let bound = self.recursive_step(gamma_t, f, c, applied);
            return Ok(self.finish(status, Some(bound)));
        }
        for j in 0..gamma_t.ncols() {
            let Ok(Some(b)) = block_of(gamma_t.column(j).as_slice(), n) else {
                continue; // an all-zero column carries no information
            };
            let (sparse, pred, ggg) = self.column_product(gamma_t, j, b);
            let s = c + ggg;
            let e = f[j] - pred;
            // Γ ← Γ − Γg gᵀΓ / s, then ϑ ← ϑ + Γ_new g e / c (= Γ_old g e / s); the rank-one
            // term is non-zero only on the rows and columns where Γg is.
            for (r, x) in self.gg.as_slice().iter().enumerate() {
                self.theta[b + r * n] += (e / s) * x;
            }
            let gamma = &mut self.blocks[b];
            if sparse {
                // Each entry pair computed once and written to both halves: Γ stays exactly
                // symmetric.
                for (ia, &a) in self.nz.iter().enumerate() {
                    let ga = self.gg[a] / s;
                    for &bb in &self.nz[ia..] {
                        let v = gamma[(a, bb)] - ga * self.gg[bb];
                        gamma[(a, bb)] = v;
                        gamma[(bb, a)] = v;
                    }
                }
            } else {
                // Every entry as `Γ_ab − (g_a g_b) / s`: the product `g_a g_b` is the same
                // number for (a, b) and (b, a), so Γ stays exactly symmetric (a rank-one
                // update written `Γ_ab − (g_a / s) g_b` drifts from symmetry, the classic RLS
                // instability with a large Γ₀), with no pass to restore it.
                let inv_s = 1.0 / s;
                let gg = self.gg.as_slice();
                let rows = gamma.nrows();
                for (col, &gb) in gamma.as_mut_slice().chunks_exact_mut(rows).zip(gg) {
                    for (x, &ga) in col.iter_mut().zip(gg) {
                        *x -= (ga * gb) * inv_s;
                    }
                }
            }
        }
        Ok(self.finish(status, None))
    }

    /// The information steps of [`LeastSquares::update`] for a dense `Γ` from the first
    /// products `U₀ = Γ G` (in `u_all`, one column per output; the forgetting scaled Γ by
    /// `applied` since). The sequential rank-one steps `Γ_{j+1} = Γ_j − u_j u_jᵀ / s_j`,
    /// `u_j = Γ_j g_j`, need no further product with Γ: `u_j = applied·U₀_j − Σ_{k<j} u_k
    /// (u_kᵀ g_j) / s_k`. Γ is then downdated once by all of them, every entry as
    /// `Γ_ab − Σ_j w_ja w_jb` (`w_j = u_j / √s_j`) in the same order for (a, b) and (b, a):
    /// exactly symmetric, so only the lower triangle is computed and the upper one copied.
    /// The same pass first scales Γ by the forgetting factor `applied` (not yet applied to Γ
    /// itself) and sums the absolute values of the rows: returns Gershgorin's bound of the new
    /// Γ, as [`gershgorin`] computes it.
    fn recursive_step(&mut self, gamma_t: &DMatrix<f64>, f: &[f64], c: f64, applied: f64) -> f64 {
        let p = self.len();
        let m = gamma_t.ncols();
        for (j, fj) in f.iter().enumerate() {
            let g = &gamma_t.as_slice()[j * p..(j + 1) * p];
            let (done, rest) = self.u_all.split_at_mut(j * p);
            let uj = &mut rest[..p];
            for x in uj.iter_mut() {
                *x *= applied;
            }
            for (k, uk) in done.chunks_exact(p).enumerate() {
                let coef = dot(uk, g) * self.inv_s[k];
                for (x, y) in uj.iter_mut().zip(uk) {
                    *x -= coef * y;
                }
            }
            let s = c + dot(g, uj);
            let e = fj - dot(g, self.theta.as_slice());
            for (t, x) in self.theta.as_mut_slice().iter_mut().zip(uj.iter()) {
                *t += (e / s) * x;
            }
            self.inv_s[j] = 1.0 / s;
        }
        // u_j u_jᵀ / s_j = w_j w_jᵀ with w_j = u_j / √s_j (s_j ≥ c > 0), and a fused
        // multiply-add of w_ja w_jb rounds the exact product, the same for (a, b) and (b, a).
        for (j, uj) in self.u_all[..m * p].chunks_exact_mut(p).enumerate() {
            let r = self.inv_s[j].sqrt();
            for x in uj.iter_mut() {
                *x *= r;
            }
        }
        let gamma = self.blocks[0].as_mut_slice();
        let sums = &mut self.row_sums[..p];
        let w = &self.u_all[..m * p];
        // The payload estimator's sizes (`payload_sized!`) on fixed-size columns held in
        // registers; any other size (the full estimator's 10·n) the general loop. The same
        // operations on every entry in the same order.
        let fixed = payload_sized!(p, downdate_fixed(gamma, w, applied, sums));
        fixed.unwrap_or_else(|| downdate_general(gamma, w, p, applied, sums))
    }

    /// One update of a block-diagonal estimator with one output per block: output `k`'s
    /// regressor is the entries `k, k + n, k + 2n, …` of `g` (length p; `n` blocks), its
    /// measurement `f[k]` (length n). The same update as [`LeastSquares::update`] with the
    /// `p × n` regressor whose column `k` holds those entries, without forming it (the
    /// paper's per-axis model), up to rounding: one product `Γ_k g_k` per block serves
    /// both the normalisation and the step.
    pub fn update_per_block(&mut self, g: &[f64], f: &[f64]) -> Result<UpdateStatus, Error> {
        let (p, n) = (self.len(), self.blocks.len());
        if g.len() != p {
            return Err(Error::Dimension {
                what: "regressor",
                expected: p,
                got: g.len(),
            });
        }
        if f.len() != n {
            return Err(Error::Dimension {
                what: "outputs",
                expected: n,
                got: f.len(),
            });
        }
        if let Some(rejected) = self.reject_non_finite(g, f) {
            return Ok(rejected);
        }
        let status = UpdateStatus::default();
        self.theta_prev
            .as_mut_slice()
            .copy_from_slice(self.theta.as_slice());
        if self.gg.len() == 3 {
            // The paper's per-axis blocks, in registers.
            return Ok(self.update_per_block3(g, f, status));
        }
        let mut status = status;
        // Each output sees only its own block, which neither the other outputs' steps nor
        // anything but the scalar forgetting change before its own step: one product
        // `Γ_k g_k` per block serves the normalisation and (scaled by the forgetting) the
        // step.
        let mut tr = 0.0;
        let mut err2 = 0.0;
        for (k, fk) in f.iter().enumerate() {
            let (ggg, pred) = self.block_product(g, k);
            self.block_ggg[k] = ggg;
            self.block_pred[k] = pred;
            tr += ggg;
            let e = pred - fk;
            err2 += e * e;
        }
        let Some((c, grow)) = self.forget(tr, err2, &mut status, true) else {
            return Ok(status);
        };
        let b = p / n;
        for (k, fk) in f.iter().enumerate() {
            let s = c + grow * self.block_ggg[k];
            let e = fk - self.block_pred[k];
            for r in 0..b {
                let i = k + r * n;
                self.gg_all[i] *= grow;
                self.theta[i] += (e / s) * self.gg_all[i];
            }
            // Pairwise, as the sparse path: Γ_k stays exactly symmetric.
            let gamma = self.blocks[k].as_mut_slice();
            for a in 0..b {
                let ga = self.gg_all[k + a * n] / s;
                for c in a..b {
                    let v = gamma[a + c * b] - ga * self.gg_all[k + c * n];
                    gamma[a + c * b] = v;
                    gamma[c + a * b] = v;
                }
            }
        }
        Ok(self.finish(status, None))
    }

    /// [`LeastSquares::update_per_block`] for blocks of 3 parameters (the paper's per-axis
    /// model), each block's numbers in fixed-size arrays: the same operations on every entry,
    /// in the same order, as the general path (so the same numbers bit for bit: the general
    /// path skips the exact zeros of `g`, whose products with a finite `Γ` add nothing), with
    /// the forgetting applied to each block just before its step and Gershgorin's bound of the
    /// new block summed while it is in registers (as [`gershgorin`] sums it) instead of in
    /// passes of their own.
    fn update_per_block3(
        &mut self,
        g: &[f64],
        f: &[f64],
        mut status: UpdateStatus,
    ) -> UpdateStatus {
        let n = self.blocks.len();
        let (mut tr, mut err2) = (0.0, 0.0);
        let theta = self.theta.as_slice();
        // Γ_k g_k in block order: block k's at `gg_all[3k ..]`.
        for (k, ((fk, gg), (ggg, pred))) in f
            .iter()
            .zip(self.gg_all.chunks_exact_mut(3))
            .zip(self.block_ggg.iter_mut().zip(&mut self.block_pred))
            .enumerate()
        {
            let Ok(gamma) = <&[f64; 9]>::try_from(&self.blocks[k].as_slice()[..9]) else {
                continue; // a 3 × 3 block: cannot happen
            };
            let gk = [g[k], g[k + n], g[k + 2 * n]];
            let tk = [theta[k], theta[k + n], theta[k + 2 * n]];
            let mut prod = [0.0; 3];
            let mut p = 0.0;
            for c in 0..3 {
                p += gk[c] * tk[c];
                for (r, x) in prod.iter_mut().enumerate() {
                    *x += gamma[r + 3 * c] * gk[c];
                }
            }
            let q: f64 = (0..3).map(|c| gk[c] * prod[c]).sum();
            gg.copy_from_slice(&prod);
            (*ggg, *pred) = (q, p);
            tr += q;
            let e = p - fk;
            err2 += e * e;
        }
        let Some((c, grow)) = self.forget(tr, err2, &mut status, false) else {
            return status;
        };
        let mut bound = 0.0;
        let theta = self.theta.as_mut_slice();
        for (k, ((fk, gg), (ggg, pred))) in f
            .iter()
            .zip(self.gg_all.chunks_exact(3))
            .zip(self.block_ggg.iter().zip(&self.block_pred))
            .enumerate()
        {
            let s = c + grow * ggg;
            let e = fk - pred;
            let gg = [gg[0] * grow, gg[1] * grow, gg[2] * grow];
            for (r, x) in gg.iter().enumerate() {
                theta[k + r * n] += (e / s) * x;
            }
            let Ok(gamma) = <&mut [f64; 9]>::try_from(&mut self.blocks[k].as_mut_slice()[..9])
            else {
                continue; // a 3 × 3 block: cannot happen
            };
            // Γ is scaled by the forgetting (×1 when frozen: exact), then downdated pairwise
            // as the general path does: Γ_k stays exactly symmetric.
            for v in gamma.iter_mut() {
                *v *= grow;
            }
            for a in 0..3 {
                let ga = gg[a] / s;
                for c in a..3 {
                    let v = gamma[a + 3 * c] - ga * gg[c];
                    gamma[a + 3 * c] = v;
                    gamma[c + 3 * a] = v;
                }
            }
            bound = f64::max(bound, column_sums_bound(gamma, 3));
        }
        self.finish(status, Some(bound))
    }

    /// `Γ_k g_k` into `self.gg_all` (at the block's parameter indices) for block `k` of a
    /// per-block regressor `g`; returns `gᵀΓg` and `gᵀϑ̂` over the block.
    fn block_product(&mut self, g: &[f64], k: usize) -> (f64, f64) {
        let (n, b) = (self.blocks.len(), self.gg.len());
        let gamma = self.blocks[k].as_slice();
        let mut pred = 0.0;
        for r in 0..b {
            self.gg_all[k + r * n] = 0.0;
        }
        for c in 0..b {
            let gc = g[k + c * n];
            pred += gc * self.theta[k + c * n];
            if gc != 0.0 {
                for r in 0..b {
                    self.gg_all[k + r * n] += gamma[r + c * b] * gc;
                }
            }
        }
        let ggg = (0..b).map(|c| g[k + c * n] * self.gg_all[k + c * n]).sum();
        (ggg, pred)
    }

    /// The normalisation `m²` from `tr = Σ gᵀΓg` and the forgetting of Eq. 24 (frozen when
    /// it would break the ρ_m bound). Returns `c = m²/w` for the information step and the
    /// factor Γ was scaled by (with `scale` false: the factor the caller must still apply),
    /// or `None` when the sample overflows (rejected in `status`, nothing changed).
    fn forget(
        &mut self,
        tr: f64,
        err2: f64,
        status: &mut UpdateStatus,
        scale: bool,
    ) -> Option<(f64, f64)> {
        status.prediction_error = err2.sqrt();
        if !(tr.is_finite() && err2.is_finite()) {
            // The sample's numbers square past f64: nothing it says can be used.
            status.rejected = true;
            status.gamma_bound = self.bound;
            tracing::warn!("least-squares sample overflows: rejected");
            return None;
        }
        let cfg = &self.cfg;
        let m2 = 1.0 + cfg.alpha * tr.max(0.0);
        let (grow, w) = self.step_factors;
        // Forgetting, unless it would break the ρ_m bound (Eq. 24's freeze).
        let mut applied = 1.0;
        if grow > 1.0 {
            if self.bound * grow <= cfg.rho_max {
                if scale {
                    for block in &mut self.blocks {
                        *block *= grow;
                    }
                }
                applied = grow;
            } else {
                status.frozen = true;
            }
        }
        Some((m2 / w, applied))
    }

    /// After the information steps: the new bound (`bound`, when the step computed it
    /// already), the overflow fallback, the reset and the projection (Eq. 25).
    fn finish(&mut self, mut status: UpdateStatus, bound: Option<f64>) -> UpdateStatus {
        let bound = bound.unwrap_or_else(|| blocks_bound(&self.blocks, &mut self.row_sums));
        let cfg = &self.cfg;
        // Overflow (a finite but huge sample, e.g. 1e155 squared): ϑ goes back to where it
        // was, Γ to Γ₀, and the sample counts as rejected — never a NaN estimate.
        if !bound.is_finite() || !all_finite(self.theta.as_slice()) {
            self.theta
                .as_mut_slice()
                .copy_from_slice(self.theta_prev.as_slice());
            self.reset_covariance();
            status.rejected = true;
            status.reset = true;
            status.gamma_bound = self.bound;
            tracing::warn!("least-squares update overflowed: estimate kept, covariance reset");
            return status;
        }
        self.bound = bound;
        if cfg.reset_below.is_some_and(|r| bound < r) {
            self.reset_covariance();
            status.reset = true;
        }
        let cfg = &self.cfg;
        let bounds = cfg.lower.iter().zip(&cfg.upper);
        let estimates = self.theta.as_mut_slice().iter_mut();
        for ((x, prev), (&lo, &hi)) in estimates.zip(self.theta_prev.as_slice()).zip(bounds) {
            // `!(lo ≤ x ≤ hi)` also catches NaN, which `clamp` would keep.
            if !(lo..=hi).contains(x) {
                *x = if x.is_nan() {
                    prev.clamp(lo, hi)
                } else {
                    x.clamp(lo, hi)
                };
                status.projected += 1;
            }
        }
        status.gamma_bound = self.bound;
        self.updates += 1;
        status
    }

    /// The status of a sample with a NaN or infinite entry in `a` or `b`: rejected, nothing
    /// changed (`None` when every entry is finite).
    fn reject_non_finite(&self, a: &[f64], b: &[f64]) -> Option<UpdateStatus> {
        (!(all_finite(a) && all_finite(b))).then(|| UpdateStatus {
            rejected: true,
            gamma_bound: self.bound,
            ..Default::default()
        })
    }

    /// `Γ ← Γ₀` (Gershgorin of γ₀·1 is γ₀).
    fn reset_covariance(&mut self) {
        for gamma in &mut self.blocks {
            gamma.as_mut_slice().fill(0.0);
            gamma.fill_diagonal(self.cfg.gamma0);
        }
        self.bound = self.cfg.gamma0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// A symmetric `p × p` matrix, `m` rows of `p` and a regressor column with zeros.
    fn inputs(p: usize, m: usize, seed: u64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut gamma = vec![0.0; p * p];
        for a in 0..p {
            for b in a..p {
                let v: f64 = rng.random_range(-1.0..1.0);
                gamma[a + b * p] = v;
                gamma[b + a * p] = v;
            }
        }
        let w = (0..m * p).map(|_| rng.random_range(-1.0..1.0)).collect();
        let g = (0..p)
            .map(|i| {
                if i % 3 == 1 {
                    0.0
                } else {
                    rng.random_range(-1.0..1.0)
                }
            })
            .collect();
        (gamma, w, g)
    }

    /// The fixed-size kernels give the general loops' numbers bit for bit.
    fn fixed_matches_general<const P: usize>() {
        for (seed, applied) in [(1, 1.0), (2, 1.000_25)] {
            let m = 6;
            let (gamma, w, g) = inputs(P, m, seed + P as u64);
            let (mut a, mut b) = (gamma.clone(), gamma.clone());
            let (mut sa, mut sb) = (vec![0.0; P], vec![0.0; P]);
            let bound = downdate_fixed::<P>(&mut a, &w, applied, &mut sa).expect("sizes");
            let general = downdate_general(&mut b, &w, P, applied, &mut sb);
            assert_eq!(bound.to_bits(), general.to_bits(), "bound, P = {P}");
            assert!(
                a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()),
                "Γ, P = {P}"
            );
            assert!(
                sa.iter().zip(&sb).all(|(x, y)| x.to_bits() == y.to_bits()),
                "sums"
            );
            let (mut oa, mut ob) = (vec![0.0; P], vec![0.0; P]);
            gamma_g_fixed::<P>(&gamma, &g, &mut oa).expect("sizes");
            gamma_g_general(&gamma, &g, &mut ob);
            assert!(
                oa.iter().zip(&ob).all(|(x, y)| x.to_bits() == y.to_bits()),
                "Γg, P = {P}"
            );
        }
        // Wrong sizes are refused, nothing written.
        let (mut gamma, w, _) = inputs(P + 1, 2, 3);
        let before = gamma.clone();
        assert!(downdate_fixed::<P>(&mut gamma, &w, 1.0, &mut [0.0; P]).is_none());
        assert_eq!(gamma, before);
    }

    #[test]
    fn fixed_size_kernels_match_the_general_ones() {
        fixed_matches_general::<10>();
        fixed_matches_general::<16>();
        fixed_matches_general::<22>();
        fixed_matches_general::<24>();
    }
}
