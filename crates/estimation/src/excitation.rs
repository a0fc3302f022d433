//! The persistent-excitation monitor of Eq. 26: the smallest eigenvalue of the windowed
//! information matrix `W = ∫ γ γᵀ dt`.
//!
//! Eq. 26 integrates over a sliding window `[t, t + T]`. We use an exponentially weighted
//! window of time constant `T` (`W ← e^{−dt/T} W + dt·γγᵀ`), which needs no sample history
//! and weighs the past like a rectangular window of the same length on average. The smallest
//! eigenvalue is tracked by one shifted power iteration per update, warm-started from the
//! previous direction (allocation-free, O(p²)); [`ExcitationMonitor::exact_level`] computes
//! it by an eigen-decomposition when an exact figure is wanted (it allocates: not for the
//! control tick).
//!
//! Cost per update: the decay is a scalar (`W = scale · W_stored`, renormalised when the
//! scale gets small), the outer products touch only the regressor's non-zero rows (three per
//! output for the paper's per-axis model), and the power iteration and the Gershgorin bound
//! visit only the entries of `W` that were ever non-zero (54 of 324 for the paper's model:
//! six 3×3 blocks). A monitor built with [`ExcitationMonitor::block_diagonal`] knows that
//! structure from the start and keeps `W` as its diagonal blocks, each in fixed-size
//! arrays: no pattern to walk (the paper estimator's monitor).

use nalgebra::{DMatrix, DVector};

use crate::error::{Error, all_finite, positive};

/// Tracks `λ_min(∫γγᵀ)` over a window.
#[derive(Clone, Debug)]
pub struct ExcitationMonitor {
    decay: f64,
    dt: f64,
    /// `W = scale · info`.
    info: DMatrix<f64>,
    scale: f64,
    x: DVector<f64>,
    y: DVector<f64>,
    nz: Vec<usize>,
    /// Per row `a` of `info`, the columns ever written: `pattern[a·p .. a·p + row_len[a]]`
    /// (one flat buffer, capacity p a row: no allocation later, no pointer per row).
    pattern: Vec<usize>,
    row_len: Vec<usize>,
    /// `touched[b·p + a]`: entry (a, b) is in `pattern` (column-major, as `info`).
    touched: Vec<bool>,
    /// Number of entries in `pattern`.
    pattern_len: usize,
    /// Row sums of `|info|` (the dense bound's scratch).
    row_sums: DVector<f64>,
    /// `w g` for every output of a regressor (up to p outputs), the dense update's scratch.
    wg: Vec<f64>,
    /// Block-diagonal mode ([`ExcitationMonitor::block_diagonal`]): `W`'s diagonal blocks and
    /// the power iteration's vectors (`info`, `x` and `y` unused). `None`: the general
    /// monitor of [`ExcitationMonitor::new`].
    blocks: Option<Blocks>,
    level: f64,
}

/// The diagonal 3 × 3 blocks of a block-diagonal `W` (block `k`: the parameters `k, k + n,
/// k + 2n`), and the power iteration's vectors in block order.
#[derive(Clone, Debug)]
struct Blocks {
    /// Number of blocks `n`.
    n: usize,
    /// Block `k`, by columns (`data[k][c][r]`; `W = scale · data`).
    data: Vec<[[f64; 3]; 3]>,
    /// The power iteration's `x` (block `k`'s entries `x[k]`).
    x: Vec<[f64; 3]>,
    /// Its `y = W x` (scratch).
    y: Vec<[f64; 3]>,
}

/// [`ExcitationMonitor::update_dense`]'s pass for any size (`sums.len()` parameters): see
/// [`dense_fixed`].
fn dense_general(
    info: &mut [f64],
    gt: &[f64],
    wg: &[f64],
    x: &[f64],
    sums: &mut [f64],
    y: &mut [f64],
) {
    sums.fill(0.0);
    y.fill(0.0);
    let p1 = sums.len().max(1);
    for (b, col) in info.chunks_exact_mut(p1).enumerate() {
        for (g, wg) in gt.chunks_exact(p1).zip(wg.chunks_exact(p1)) {
            let gb = g[b];
            if gb != 0.0 {
                for (v, ya) in col.iter_mut().zip(wg) {
                    *v += ya * gb;
                }
            }
        }
        let xb = x[b];
        for ((r, ya), v) in sums.iter_mut().zip(y.iter_mut()).zip(col.iter()) {
            *r += v.abs();
            *ya += v * xb;
        }
    }
}

/// [`ExcitationMonitor::update_dense`]'s pass for `P` parameters: `info` (`P × P`,
/// column-major) gains `wg_j g_jᵀ` for every output `j` (the `P`-long columns of `gt` and
/// `wg`), then each column's absolute values go into `sums` and its share of `W x` into `y`.
/// The same operations in the same order as the general loop, with a column, `sums` and `y`
/// in registers. `None` when a size is not `P` (nothing written).
fn dense_fixed<const P: usize>(
    info: &mut [f64],
    gt: &[f64],
    wg: &[f64],
    x: &[f64],
    sums: &mut [f64],
    y: &mut [f64],
) -> Option<()> {
    let (cols, rest) = info.as_chunks_mut::<P>();
    let (gs, g_rest) = gt.as_chunks::<P>();
    let (ws, _) = wg.as_chunks::<P>();
    let sums = <&mut [f64; P]>::try_from(sums).ok()?;
    let y = <&mut [f64; P]>::try_from(y).ok()?;
    if cols.len() != P || !rest.is_empty() || !g_rest.is_empty() || ws.len() != gs.len() {
        return None;
    }
    let x = x.get(..P)?;
    let (mut s, mut wx) = ([0.0; P], [0.0; P]);
    for (b, col) in cols.iter_mut().enumerate() {
        let mut acc = *col;
        for (g, w) in gs.iter().zip(ws) {
            let gb = g[b];
            if gb != 0.0 {
                for k in 0..P {
                    acc[k] += w[k] * gb;
                }
            }
        }
        *col = acc;
        let xb = x[b];
        for k in 0..P {
            s[k] += acc[k].abs();
            wx[k] += acc[k] * xb;
        }
    }
    *sums = s;
    *y = wx;
    Some(())
}

impl ExcitationMonitor {
    /// A monitor for `p` parameters, window time constant `window` (s), sample period `dt`.
    pub fn new(p: usize, window: f64, dt: f64) -> Result<Self, Error> {
        positive("window", window)?;
        positive("dt", dt)?;
        let x = DVector::from_element(p, 1.0 / (p.max(1) as f64).sqrt());
        Ok(Self {
            decay: (-dt / window).exp(),
            dt,
            info: DMatrix::zeros(p, p),
            scale: 1.0,
            x,
            y: DVector::zeros(p),
            nz: Vec::with_capacity(p),
            pattern: vec![0; p * p],
            row_len: vec![0; p],
            touched: vec![false; p * p],
            pattern_len: 0,
            row_sums: DVector::zeros(p),
            wg: vec![0.0; p * p],
            blocks: None,
            level: 0.0,
        })
    }

    /// A monitor for `p` parameters whose regressors never couple two of `n_blocks` blocks
    /// (block `k`: the parameters `k, k + n_blocks, …`; every sample comes through
    /// [`ExcitationMonitor::update_per_block`] with this `n_blocks`), so `W` stays
    /// block-diagonal. With blocks of 3 parameters (the paper's per-axis model) it keeps only
    /// the blocks, each in fixed-size arrays; other block sizes run the general monitor. The
    /// level is the same algorithm's as [`ExcitationMonitor::new`]'s, summed in each block's
    /// order instead of the order the entries were first written, and with each outer
    /// product's mirror entries the same number (the same level up to rounding). A sample
    /// that does not fit the blocks (through [`ExcitationMonitor::update`], or another
    /// `n_blocks`) turns it into a general monitor holding the same `W` first: it is never
    /// refused for its structure.
    pub fn block_diagonal(p: usize, n_blocks: usize, window: f64, dt: f64) -> Result<Self, Error> {
        if n_blocks == 0 || !p.is_multiple_of(n_blocks) {
            return Err(Error::Config {
                field: "n_blocks",
                value: n_blocks as f64,
                reason: "must be at least 1 and divide the number of parameters",
            });
        }
        let mut m = Self::new(p, window, dt)?;
        if p / n_blocks == 3 {
            // `x` starts uniform, as the general monitor's.
            let x0 = 1.0 / (p as f64).sqrt();
            m.blocks = Some(Blocks {
                n: n_blocks,
                data: vec![[[0.0; 3]; 3]; n_blocks],
                x: vec![[x0; 3]; n_blocks],
                y: vec![[0.0; 3]; n_blocks],
            });
        }
        Ok(m)
    }

    /// Leaves block-diagonal mode: `W`'s blocks into `info` and the pattern, `x` into
    /// parameter order (no allocation: every buffer is there from construction).
    fn leave_block_mode(&mut self) {
        let Some(blocks) = self.blocks.take() else {
            return;
        };
        let (n, p) = (blocks.n, self.info.nrows());
        for (k, (block, xk)) in blocks.data.iter().zip(&blocks.x).enumerate() {
            for (c, column) in block.iter().enumerate() {
                let col = k + c * n;
                for (r, &v) in column.iter().enumerate() {
                    let row = k + r * n;
                    self.info[(row, col)] = v;
                    self.touched[col * p + row] = true;
                    self.pattern[row * p + self.row_len[row]] = col;
                    self.row_len[row] += 1;
                    self.pattern_len += 1;
                }
            }
            for (r, &x) in xk.iter().enumerate() {
                self.x[k + r * n] = x;
            }
        }
    }

    /// Adds one regressor (p × m) and refines the smallest-eigenvalue estimate.
    pub fn update(&mut self, gamma_t: &DMatrix<f64>) {
        if gamma_t.nrows() != self.info.nrows() || !all_finite(gamma_t.as_slice()) {
            return;
        }
        self.leave_block_mode();
        let w = self.decay_step();
        let p = gamma_t.nrows();
        if self.dense() && gamma_t.len() <= self.wg.len() {
            self.update_dense(w, gamma_t);
            return;
        }
        for j in 0..gamma_t.ncols() {
            let g = gamma_t.column(j);
            let g = g.as_slice();
            self.nz.clear();
            self.nz.extend((0..p).filter(|&i| g[i] != 0.0));
            self.accumulate(w, g);
        }
        self.refine();
    }

    /// [`ExcitationMonitor::update`] for a regressor with one output per block of `n_blocks`
    /// (output `k`: the entries `k, k + n_blocks, …` of `g`, length p), without forming the
    /// `p × n_blocks` matrix (the paper's per-axis model). Ignored when `g` has the wrong
    /// length, `n_blocks` does not divide it, or an entry is not finite.
    pub fn update_per_block(&mut self, g: &[f64], n_blocks: usize) {
        let p = self.info.nrows();
        if g.len() != p || n_blocks == 0 || !p.is_multiple_of(n_blocks) || !all_finite(g) {
            return;
        }
        if let Some(n) = self.blocks.as_ref().map(|blocks| blocks.n) {
            if n == n_blocks {
                let w = self.decay_step();
                self.update_blocks(w, g);
                return;
            }
            self.leave_block_mode();
        }
        let w = self.decay_step();
        for k in 0..n_blocks {
            self.nz.clear();
            self.nz
                .extend((k..p).step_by(n_blocks).filter(|&i| g[i] != 0.0));
            self.accumulate(w, g);
        }
        self.refine();
    }

    /// [`ExcitationMonitor::update`] once `W` is dense: one pass over `W`'s columns adds the
    /// outer products (every output's, in output order: the same sums as [`Self::accumulate`]),
    /// then sums the column's absolute values into the row sums and adds its share of `W x`,
    /// instead of a pass per output, one for the bound and one for the product.
    fn update_dense(&mut self, w: f64, gamma_t: &DMatrix<f64>) {
        let p = self.info.nrows();
        let gt = gamma_t.as_slice();
        let info = self.info.as_mut_slice();
        let (sums, y, x) = (
            self.row_sums.as_mut_slice(),
            self.y.as_mut_slice(),
            self.x.as_slice(),
        );
        let wg = &mut self.wg[..gt.len()];
        for (o, g) in wg.iter_mut().zip(gt) {
            *o = w * g;
        }
        // The payload estimator's sizes (`payload_sized!`) with a column, the row sums and
        // `W x` in registers.
        let fixed = payload_sized!(p, dense_fixed(info, gt, wg, x, sums, y));
        if fixed.is_some() {
            let sigma = sums.iter().fold(0.0, |m: f64, &v| m.max(v));
            self.step_from_product(sigma);
            return;
        }
        dense_general(info, gt, wg, x, sums, y);
        let sigma = sums.iter().fold(0.0, |m: f64, &v| m.max(v));
        self.step_from_product(sigma);
    }

    /// [`ExcitationMonitor::update_per_block`] in block-diagonal mode: per block, `W_k += w
    /// g_k g_kᵀ` (each product once, for both mirror entries), then its row sums and `W_k
    /// x_k` while it is in registers; then the power-iteration step.
    fn update_blocks(&mut self, w: f64, g: &[f64]) {
        let Some(blocks) = &mut self.blocks else {
            return;
        };
        let n = blocks.n;
        let mut sigma = 0.0_f64;
        for (k, ((block, xk), yk)) in blocks
            .data
            .iter_mut()
            .zip(&blocks.x)
            .zip(&mut blocks.y)
            .enumerate()
        {
            let gk = [g[k], g[k + n], g[k + 2 * n]];
            for c in 0..3 {
                for r in c..3 {
                    let v = (w * gk[r]) * gk[c];
                    block[c][r] += v;
                    if r != c {
                        block[r][c] += v;
                    }
                }
            }
            for (r, yr) in yk.iter_mut().enumerate() {
                let row = [block[0][r], block[1][r], block[2][r]];
                let bound = row[0].abs() + row[1].abs() + row[2].abs();
                *yr = row[0] * xk[0] + row[1] * xk[1] + row[2] * xk[2];
                sigma = sigma.max(bound);
            }
        }
        // y ← σx − Wx, x ← y/‖y‖, then y = W x for the Rayleigh quotient.
        let mut norm2 = 0.0;
        for (yk, xk) in blocks.y.iter_mut().zip(&blocks.x) {
            for (ya, xa) in yk.iter_mut().zip(xk) {
                *ya = sigma * xa - *ya;
                norm2 += *ya * *ya;
            }
        }
        let norm = norm2.sqrt();
        if norm > 0.0 && norm.is_finite() {
            for (xk, yk) in blocks.x.iter_mut().zip(&blocks.y) {
                *xk = yk.map(|v| v / norm);
            }
        }
        let mut quotient = 0.0;
        for (block, xk) in blocks.data.iter().zip(&blocks.x) {
            for (r, xr) in xk.iter().enumerate() {
                let wx = block[0][r] * xk[0] + block[1][r] * xk[1] + block[2][r] * xk[2];
                quotient += xr * wx;
            }
        }
        self.level = (self.scale * quotient).max(0.0);
    }

    /// The power-iteration step from `y = W x` (already formed) and the shift `σ ≥ λ_max`:
    /// `x ← (σx − Wx)/‖·‖`, then the Rayleigh quotient of the new `x` as the level.
    fn step_from_product(&mut self, sigma: f64) {
        // y ← σx − Wx
        self.y.axpy(sigma, &self.x, -1.0);
        let norm = self.y.norm();
        if norm > 0.0 && norm.is_finite() {
            self.x.as_mut_slice().copy_from_slice(self.y.as_slice());
            self.x /= norm;
        }
        self.sparse_product();
        self.level = (self.scale * self.x.dot(&self.y)).max(0.0);
    }

    /// The window's decay (a scalar: `W = scale · info`); returns the weight `dt / scale` of
    /// this sample's outer products in `info`.
    fn decay_step(&mut self) -> f64 {
        self.scale *= self.decay;
        if self.scale < 1e-100 {
            self.info *= self.scale;
            if let Some(blocks) = &mut self.blocks {
                for v in blocks.data.iter_mut().flatten().flatten() {
                    *v *= self.scale;
                }
            }
            self.scale = 1.0;
        }
        self.dt / self.scale
    }

    /// `info += w g gᵀ` over the indices in `self.nz` (the output's non-zero entries of `g`).
    fn accumulate(&mut self, w: f64, g: &[f64]) {
        let p = self.info.nrows();
        let dense = self.dense();
        let info = self.info.as_mut_slice();
        // Column by column (the storage's order): W[:, b] += (w g) g_b over the non-zeros
        // (`y` is free until the power iteration: it holds w g).
        if dense {
            // The dense kernels read every entry: no pattern to keep (and dense stays dense).
            // Whole columns: `y` is `w g` on this output's non-zeros and zero elsewhere (a
            // per-block `g` also holds the other blocks' entries), so the rest of each column
            // gains an exact zero.
            self.y.as_mut_slice().fill(0.0);
            for &a in &self.nz {
                self.y[a] = w * g[a];
            }
            let y = self.y.as_slice();
            for &b in &self.nz {
                let gb = g[b];
                for (x, ya) in info[b * p..(b + 1) * p].iter_mut().zip(y) {
                    *x += ya * gb;
                }
            }
            return;
        }
        for &a in &self.nz {
            self.y[a] = w * g[a];
        }
        for &b in &self.nz {
            let gb = g[b];
            let col = &mut info[b * p..(b + 1) * p];
            let seen = &mut self.touched[b * p..(b + 1) * p];
            for &a in &self.nz {
                col[a] += self.y[a] * gb;
                if !seen[a] {
                    seen[a] = true;
                    self.pattern[a * p + self.row_len[a]] = b;
                    self.row_len[a] += 1;
                    self.pattern_len += 1;
                }
            }
        }
    }

    /// Whether `W` is dense enough that the dense kernels beat walking the pattern (over
    /// half its entries were ever written: the payload estimator's 364 of 484).
    fn dense(&self) -> bool {
        2 * self.pattern_len > self.info.len()
    }

    /// One shifted power-iteration step and the new level.
    fn refine(&mut self) {
        // Power iteration on σ·1 − W (σ ≥ λ_max by Gershgorin) converges to W's smallest
        // eigenvector. Entries outside the pattern are exact zeros.
        let sigma = if self.dense() {
            // Row sums accumulated down the columns (the storage order).
            let p = self.info.nrows();
            self.row_sums.as_mut_slice().fill(0.0);
            for col in self.info.as_slice().chunks_exact(p.max(1)) {
                for (r, x) in self.row_sums.as_mut_slice().iter_mut().zip(col) {
                    *r += x.abs();
                }
            }
            self.sparse_product();
            self.row_sums
                .as_slice()
                .iter()
                .fold(0.0, |m: f64, &x| m.max(x))
        } else {
            // One walk of the pattern for both each row's absolute sum and its share of
            // `W x`, each summed in the pattern's order from −0 as `Iterator::sum` does
            // (the numbers of a walk for each).
            let (p, info, x) = (self.info.nrows(), self.info.as_slice(), self.x.as_slice());
            let mut sigma = 0.0;
            for a in 0..p {
                let (mut bound, mut wx) = (-0.0, -0.0);
                for &b in &self.pattern[a * p..a * p + self.row_len[a]] {
                    let v = info[a + b * p];
                    bound += v.abs();
                    wx += v * x[b];
                }
                self.y[a] = wx;
                sigma = f64::max(sigma, bound);
            }
            sigma
        };
        self.step_from_product(sigma);
    }

    /// `y = info · x` over the pattern.
    fn sparse_product(&mut self) {
        if self.dense() {
            self.info.mul_to(&self.x, &mut self.y);
            return;
        }
        let (p, info) = (self.info.nrows(), self.info.as_slice());
        for a in 0..p {
            let x = self.x.as_slice();
            self.y[a] = self.row(a).iter().map(|&b| info[a + b * p] * x[b]).sum();
        }
    }

    /// The columns of row `a` in the pattern.
    fn row(&self, a: usize) -> &[usize] {
        let p = self.info.nrows();
        &self.pattern[a * p..a * p + self.row_len[a]]
    }

    /// The tracked `λ_min(W)` (an upper bound converging to it).
    pub fn level(&self) -> f64 {
        self.level
    }

    /// `λ_min(W)` by a full eigen-decomposition (allocates).
    pub fn exact_level(&self) -> f64 {
        if self.info.is_empty() {
            return 0.0;
        }
        self.information().symmetric_eigenvalues().min()
    }

    /// The windowed information matrix `W` (allocates: a scaled copy of the stored one).
    pub fn information(&self) -> DMatrix<f64> {
        let Some(blocks) = &self.blocks else {
            return &self.info * self.scale;
        };
        let n = blocks.n;
        let mut w = DMatrix::zeros(self.info.nrows(), self.info.ncols());
        for (k, block) in blocks.data.iter().enumerate() {
            for (c, column) in block.iter().enumerate() {
                for (r, &v) in column.iter().enumerate() {
                    w[(k + r * n, k + c * n)] = v * self.scale;
                }
            }
        }
        w
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The fixed-size pass gives the general loop's numbers bit for bit.
    fn fixed_matches_general<const P: usize>() {
        // Deterministic, irregular values; every third regressor entry an exact zero.
        let val = |k: usize| ((k as f64 * 0.618_034).fract() - 0.5) * (1.0 + (k % 7) as f64);
        let m = 6;
        let info: Vec<f64> = (0..P * P).map(|k| val(k + 11)).collect();
        let gt: Vec<f64> = (0..m * P)
            .map(|k| if k % 3 == 2 { 0.0 } else { val(k + 3) })
            .collect();
        let wg: Vec<f64> = gt.iter().map(|g| 1.3e-3 * g).collect();
        let x: Vec<f64> = (0..P).map(|k| val(k + 5)).collect();
        let (mut ia, mut ib) = (info.clone(), info);
        let (mut sa, mut sb, mut ya, mut yb) =
            (vec![0.0; P], vec![0.0; P], vec![0.0; P], vec![0.0; P]);
        dense_fixed::<P>(&mut ia, &gt, &wg, &x, &mut sa, &mut ya).expect("sizes");
        dense_general(&mut ib, &gt, &wg, &x, &mut sb, &mut yb);
        let same = |a: &[f64], b: &[f64]| a.iter().zip(b).all(|(u, v)| u.to_bits() == v.to_bits());
        assert!(
            same(&ia, &ib) && same(&sa, &sb) && same(&ya, &yb),
            "P = {P}"
        );
        // A wrong size is refused before anything is written.
        let mut short = vec![1.0; (P - 1) * (P - 1)];
        assert!(dense_fixed::<P>(&mut short, &gt, &wg, &x, &mut sa, &mut ya).is_none());
        assert!(short.iter().all(|v| *v == 1.0));
    }

    #[test]
    fn fixed_size_pass_matches_the_general_one() {
        fixed_matches_general::<10>();
        fixed_matches_general::<22>();
        fixed_matches_general::<24>();
    }
}
