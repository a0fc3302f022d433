//! Convergence, boundedness and robustness of the estimators on synthetic data with known
//! parameters.

use nalgebra::{DMatrix, Vector3, Vector6};
use rac_dynamics::{Data, TaskSpaceModel, rnea};
use rac_estimation::{
    ExcitationMonitor, LeastSquares, LeastSquaresConfig, PaperEstimator, PaperEstimatorConfig,
    PhysicalEstimator, PhysicalEstimatorConfig, PhysicalMode, PreFilter, WrenchEstimate,
    relative_absolute_error,
};
use rac_kinematics::{Inertia, Model};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

fn config(p: usize, forgetting: f64) -> LeastSquaresConfig {
    LeastSquaresConfig {
        dt: 1e-3,
        alpha: 0.4,
        forgetting,
        gamma0: 100.0,
        rho_max: 1e4,
        reset_below: None,
        lower: vec![-100.0; p],
        upper: vec![100.0; p],
        initial: vec![0.0; p],
    }
}

/// Three parameters, two outputs, regressors of incommensurate sines (persistently exciting).
fn regressor(t: f64, g: &mut DMatrix<f64>) {
    g[(0, 0)] = (3.0 * t).sin();
    g[(1, 0)] = (5.3 * t).cos();
    g[(2, 0)] = 1.0;
    g[(0, 1)] = (1.7 * t).cos();
    g[(1, 1)] = 0.5;
    g[(2, 1)] = (7.1 * t).sin();
}

const THETA: [f64; 3] = [2.5, -1.2, 0.7];

fn outputs(g: &DMatrix<f64>) -> [f64; 2] {
    let th = nalgebra::DVector::from_column_slice(&THETA);
    let y = g.tr_mul(&th);
    [y[0], y[1]]
}

#[test]
fn converges_to_the_truth_with_persistent_excitation() {
    // The normalisation (α = 0.4) caps the adaptation rate at about 1/α per second whatever
    // Γ₀, so convergence takes seconds: with Γ₀ = 1e6, 20 s of 1 kHz samples reach 1e-5.
    let mut cfg = config(3, 0.0);
    cfg.gamma0 = 1e6;
    cfg.rho_max = 1e7;
    let mut ls = LeastSquares::new(cfg).expect("ls");
    let mut g = DMatrix::zeros(3, 2);
    for k in 0..20000 {
        regressor(k as f64 * 1e-3, &mut g);
        ls.update(&g, &outputs(&g)).expect("update");
    }
    for (e, t) in ls.estimate().iter().zip(THETA) {
        assert!((e - t).abs() < 1e-5, "estimate {e} vs {t}");
    }
}

#[test]
fn noise_gives_a_bounded_bias() {
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let noise = Normal::new(0.0, 0.05).expect("normal");
    let mut ls = LeastSquares::new(config(3, 0.05)).expect("ls");
    let mut g = DMatrix::zeros(3, 2);
    for k in 0..20000 {
        regressor(k as f64 * 1e-3, &mut g);
        let y = outputs(&g);
        ls.update(
            &g,
            &[y[0] + noise.sample(&mut rng), y[1] + noise.sample(&mut rng)],
        )
        .expect("update");
    }
    // σ = 0.05 output noise, forgetting window ~20 s of 1 kHz samples: the estimate's
    // standard deviation is about σ/√(20000/2) ≈ 5e-4; 0.01 is > 10 σ.
    for (e, t) in ls.estimate().iter().zip(THETA) {
        assert!((e - t).abs() < 0.01, "estimate {e} vs {t}");
    }
}

#[test]
fn without_excitation_everything_stays_bounded() {
    let mut cfg = config(3, 1.0);
    cfg.rho_max = 500.0;
    let mut ls = LeastSquares::new(cfg).expect("ls");
    let mut g = DMatrix::zeros(3, 2);
    g[(2, 0)] = 1.0; // only the offset is seen; the others are not excited
    let mut frozen = 0;
    for _ in 0..100_000 {
        let s = ls.update(&g, &[0.7, 0.0]).expect("update");
        frozen += usize::from(s.frozen);
        assert!(
            s.gamma_bound <= 500.0 * (1.0 + 1e-12),
            "covariance above rho_max: {}",
            s.gamma_bound
        );
    }
    assert!(frozen > 0, "forgetting never frozen");
    let eig = ls.covariance().symmetric_eigenvalues();
    assert!(eig.max() <= 500.0 && eig.min() >= 0.0);
    assert!(
        ls.estimate()
            .iter()
            .all(|x| x.is_finite() && x.abs() <= 100.0)
    );
    // While the growth is frozen the excited direction converges like 1/t (no forgetting).
    assert!(
        (ls.estimate()[2] - 0.7).abs() < 1e-4,
        "the excited parameter converges: {}",
        ls.estimate()[2]
    );
}

#[test]
fn bounds_hold_against_adversarial_data_and_nan_is_rejected() {
    let mut cfg = config(3, 0.5);
    cfg.lower = vec![-1.0, 0.0, -2.0];
    cfg.upper = vec![1.0, 0.5, 2.0];
    let mut ls = LeastSquares::new(cfg).expect("ls");
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let wild = Normal::new(0.0, 1e3).expect("normal");
    let mut g = DMatrix::zeros(3, 2);
    let mut projected = 0;
    for _ in 0..5000 {
        for v in g.iter_mut() {
            *v = wild.sample(&mut rng);
        }
        let s = ls
            .update(&g, &[wild.sample(&mut rng) * 1e3, wild.sample(&mut rng)])
            .expect("update");
        projected += s.projected;
        let th = ls.estimate();
        assert!(
            th[0].abs() <= 1.0 && (0.0..=0.5).contains(&th[1]) && th[2].abs() <= 2.0,
            "bounds violated: {th}"
        );
    }
    assert!(projected > 0);
    let before = (ls.estimate().clone(), ls.covariance());
    g[(1, 1)] = f64::NAN;
    let s = ls.update(&g, &[1.0, 2.0]).expect("update");
    assert!(s.rejected);
    let s = ls
        .update(&DMatrix::zeros(3, 2), &[f64::INFINITY, 0.0])
        .expect("update");
    assert!(s.rejected);
    assert_eq!(ls.estimate(), &before.0);
    assert_eq!(ls.covariance(), before.1);
    // Wrong sizes are errors, not panics.
    assert!(ls.update(&DMatrix::zeros(2, 2), &[0.0, 0.0]).is_err());
    assert!(ls.update(&DMatrix::zeros(3, 2), &[0.0]).is_err());
}

#[test]
fn a_dense_covariance_stays_exactly_symmetric() {
    // Dense regressors (no zero entry) take the dense rank-one downdate; with a large Γ₀ a
    // downdate that is not symmetric by construction drifts (the classic RLS instability).
    let mut cfg = config(8, 0.5);
    cfg.gamma0 = 1e6;
    cfg.rho_max = 1e7;
    let mut ls = LeastSquares::new(cfg).expect("ls");
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let u = Normal::new(0.0, 1.0).expect("normal");
    let mut g = DMatrix::zeros(8, 3);
    for _ in 0..3000 {
        for v in g.iter_mut() {
            *v = u.sample(&mut rng) + 2.0; // never exactly zero in practice
        }
        let f = [u.sample(&mut rng), u.sample(&mut rng), u.sample(&mut rng)];
        ls.update(&g, &f).expect("update");
    }
    let gamma = ls.covariance();
    assert_eq!(gamma, gamma.transpose(), "Γ must be exactly symmetric");
    assert!(
        gamma.symmetric_eigenvalues().min() > 0.0,
        "Γ stays positive definite"
    );
}

#[test]
fn the_dense_update_is_the_textbook_sequential_one() {
    // The module doc's discretisation written out with dense matrices (normalisation with the
    // a-priori Γ, forgetting unless it breaks ρ_m, one rank-one step per output): the
    // estimator's one-product form must give the same estimate and covariance.
    let mut cfg = config(8, 0.5);
    cfg.gamma0 = 50.0;
    cfg.rho_max = 80.0; // the freeze engages now and then
    let mut ls = LeastSquares::new(cfg.clone()).expect("ls");
    let (mut theta, mut gamma) = (nalgebra::DVector::zeros(8), DMatrix::identity(8, 8) * 50.0);
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let u = Normal::new(0.0, 1.0).expect("normal");
    let mut g = DMatrix::zeros(8, 3);
    let kt = cfg.forgetting * cfg.dt;
    let (grow, w) = (kt.exp(), -(-kt).exp_m1() / cfg.forgetting);
    let mut frozen = 0;
    for _ in 0..2000 {
        for v in g.iter_mut() {
            *v = u.sample(&mut rng) + 0.5;
        }
        let f = [u.sample(&mut rng), u.sample(&mut rng), u.sample(&mut rng)];
        let status = ls.update(&g, &f).expect("update");
        frozen += usize::from(status.frozen);
        let tr: f64 = (0..3)
            .map(|j| (g.column(j).transpose() * &gamma * g.column(j))[0])
            .sum();
        let c = (1.0 + cfg.alpha * tr) / w;
        let bound = (0..8)
            .map(|r| gamma.row(r).iter().map(|x| x.abs()).sum::<f64>())
            .fold(0.0, f64::max);
        if bound * grow <= cfg.rho_max {
            gamma *= grow;
        }
        for j in 0..3 {
            let gj = g.column(j).into_owned();
            let uj = &gamma * &gj;
            let sj = c + gj.dot(&uj);
            let e = f[j] - gj.dot(&theta);
            theta += &uj * (e / sj);
            gamma -= &uj * uj.transpose() / sj;
        }
    }
    assert!(frozen > 0, "the freeze was exercised");
    let d = (ls.estimate() - &theta).abs().max();
    assert!(d < 1e-9, "estimates differ by {d}");
    let d = (ls.covariance() - &gamma).abs().max();
    assert!(d < 1e-9 * gamma.abs().max(), "covariances differ by {d}");
}

#[test]
fn covariance_reset_when_information_collapses() {
    let mut cfg = config(3, 0.0);
    cfg.reset_below = Some(0.05);
    let mut ls = LeastSquares::new(cfg).expect("ls");
    let mut g = DMatrix::zeros(3, 2);
    let mut resets = 0;
    for k in 0..100_000 {
        regressor(k as f64 * 1e-3, &mut g);
        resets += usize::from(ls.update(&g, &outputs(&g)).expect("update").reset);
    }
    assert!(resets > 0, "no reset without forgetting");
    for (e, t) in ls.estimate().iter().zip(THETA) {
        assert!(
            (e - t).abs() < 1e-3,
            "resets must not lose the estimate: {e} vs {t}"
        );
    }
}

#[test]
fn invalid_configurations_are_errors() {
    let mut c = config(3, 0.0);
    c.gamma0 = 1e9;
    assert!(LeastSquares::new(c).is_err(), "gamma0 above rho_max");
    let mut c = config(3, 0.0);
    c.lower[1] = 200.0;
    assert!(LeastSquares::new(c).is_err(), "lower above upper");
    let mut c = config(3, 0.0);
    c.upper.pop();
    assert!(LeastSquares::new(c).is_err(), "wrong bound length");
}

/// Six per-axis outputs `F_k = 1.5 a_k − 0.3 v_k + 0.2 k` of 18 parameters in the paper's
/// layout (axis `k`: parameters `k`, `6 + k`, `12 + k`), as a `18 × 6` regressor and as the
/// per-block vector.
fn per_axis_sample(t: f64, g: &mut DMatrix<f64>, flat: &mut [f64; 18], f: &mut [f64; 6]) {
    g.fill(0.0);
    for k in 0..6 {
        let w = 1.0 + k as f64;
        let (a, v) = ((w * t).sin(), (0.7 * w * t).cos());
        g[(k, k)] = a;
        g[(6 + k, k)] = v;
        g[(12 + k, k)] = 1.0;
        flat[k] = a;
        flat[6 + k] = v;
        flat[12 + k] = 1.0;
        f[k] = 1.5 * a - 0.3 * v + 0.2 * k as f64;
    }
}

#[test]
fn block_diagonal_least_squares_is_the_dense_one_on_a_per_axis_model() {
    // With axis-separable regressors Γ stays block-diagonal, so the three ways of running
    // the update are the same algorithm: dense storage, block storage with the matrix,
    // block storage with the per-block vector (one product per block, forgetting scaled in).
    let cfg = config(18, 0.2);
    let mut dense = LeastSquares::new(cfg.clone()).expect("dense");
    let mut blocks = LeastSquares::block_diagonal(cfg.clone(), 6).expect("blocks");
    let mut per_block = LeastSquares::block_diagonal(cfg, 6).expect("per block");
    let (mut g, mut flat, mut f) = (DMatrix::zeros(18, 6), [0.0; 18], [0.0; 6]);
    for k in 0..5000 {
        per_axis_sample(k as f64 * 1e-3, &mut g, &mut flat, &mut f);
        let a = dense.update(&g, &f).expect("dense");
        let b = blocks.update(&g, &f).expect("blocks");
        let c = per_block.update_per_block(&flat, &f).expect("per block");
        assert_eq!((a.frozen, a.projected), (b.frozen, b.projected));
        assert_eq!((a.frozen, a.projected), (c.frozen, c.projected));
    }
    let scale = dense.covariance().abs().max();
    for other in [&blocks, &per_block] {
        let d = (dense.estimate() - other.estimate()).abs().max();
        assert!(d < 1e-10, "estimates differ by {d}");
        let d = (dense.covariance() - other.covariance()).abs().max();
        assert!(d < 1e-10 * scale, "covariances differ by {d}");
    }
    // The off-block entries are exact zeros in the dense run too.
    let gamma = dense.covariance();
    for r in 0..18 {
        for c in 0..18 {
            if r % 6 != c % 6 {
                assert_eq!(gamma[(r, c)], 0.0, "({r}, {c})");
            }
        }
    }
}

#[test]
fn the_excitation_monitor_reads_a_per_block_regressor_like_the_matrix() {
    let mut by_matrix = ExcitationMonitor::new(18, 1.0, 1e-3).expect("monitor");
    let mut by_block = ExcitationMonitor::new(18, 1.0, 1e-3).expect("monitor");
    let (mut g, mut flat, mut f) = (DMatrix::zeros(18, 6), [0.0; 18], [0.0; 6]);
    for k in 0..3000 {
        per_axis_sample(k as f64 * 1e-3, &mut g, &mut flat, &mut f);
        by_matrix.update(&g);
        by_block.update_per_block(&flat, 6);
        assert_eq!(by_matrix.level(), by_block.level(), "sample {k}");
    }
    assert!(by_block.level() > 0.0);
    let exact = by_block.exact_level();
    // The tracked level is an upper bound converging to λ_min (one power step a sample).
    let level = by_block.level();
    assert!(level >= exact * (1.0 - 1e-9), "{level} vs {exact}");
    // A malformed sample is ignored.
    flat[3] = f64::INFINITY;
    by_block.update_per_block(&flat, 6);
    by_block.update_per_block(&flat[..12], 6);
    assert_eq!(by_matrix.level(), by_block.level());
    // A regressor that couples two blocks, then per-block samples again: the pattern gains
    // off-block entries in both monitors, which keep the same numbers.
    let mut coupled = DMatrix::zeros(18, 6);
    coupled[(0, 0)] = 0.4;
    coupled[(1, 0)] = -0.7;
    by_matrix.update(&coupled);
    by_block.update(&coupled);
    assert_eq!(by_matrix.level(), by_block.level());
    for k in 0..50 {
        per_axis_sample(3.0 + k as f64 * 1e-3, &mut g, &mut flat, &mut f);
        by_matrix.update(&g);
        by_block.update_per_block(&flat, 6);
        assert_eq!(by_matrix.level(), by_block.level(), "coupled, sample {k}");
    }
}

#[test]
fn per_block_updates_of_any_block_size_are_the_matrix_update() {
    // The paper's 3-parameter blocks take a fixed-size path; other sizes the general one.
    // Both must be the update with the matrix regressor, and keep Gershgorin's bound of the
    // covariance they hold.
    for (b, n) in [(3, 6), (4, 2), (2, 3)] {
        let p = b * n;
        let cfg = config(p, 0.2);
        let mut by_matrix = LeastSquares::block_diagonal(cfg.clone(), n).expect("blocks");
        let mut by_block = LeastSquares::block_diagonal(cfg, n).expect("per block");
        let (mut g, mut flat, mut f) = (DMatrix::zeros(p, n), vec![0.0; p], vec![0.0; n]);
        for step in 0..3000 {
            let t = step as f64 * 1e-3;
            g.fill(0.0);
            for k in 0..n {
                for r in 0..b {
                    // Entry r of block k: a sine per entry, the last one a constant.
                    let v = if r + 1 == b {
                        1.0
                    } else {
                        ((1.0 + k as f64 + 0.37 * r as f64) * t).sin()
                    };
                    g[(k + r * n, k)] = v;
                    flat[k + r * n] = v;
                }
                f[k] = (0..b).map(|r| flat[k + r * n] * (0.5 + r as f64)).sum();
            }
            let a = by_matrix.update(&g, &f).expect("matrix");
            let c = by_block.update_per_block(&flat, &f).expect("per block");
            assert_eq!((a.frozen, a.projected), (c.frozen, c.projected), "b = {b}");
            let gamma = by_block.covariance();
            assert_eq!(gamma, gamma.transpose(), "b = {b}: exactly symmetric");
            let rows = gamma
                .row_iter()
                .map(|r| r.iter().map(|x| x.abs()).sum::<f64>());
            let bound = rows.fold(0.0, f64::max);
            assert!(
                (c.gamma_bound - bound).abs() <= 1e-12 * bound,
                "b = {b}: bound {} vs {bound}",
                c.gamma_bound
            );
        }
        let d = (by_matrix.estimate() - by_block.estimate()).abs().max();
        assert!(d < 1e-10, "b = {b}: estimates differ by {d}");
        let scale = by_matrix.covariance().abs().max();
        let d = (by_matrix.covariance() - by_block.covariance()).abs().max();
        assert!(d < 1e-10 * scale, "b = {b}: covariances differ by {d}");
    }
}

#[test]
fn a_block_diagonal_excitation_monitor_tracks_the_general_one() {
    assert!(
        ExcitationMonitor::block_diagonal(18, 4, 1.0, 1e-3).is_err(),
        "4 ∤ 18"
    );
    assert!(
        ExcitationMonitor::block_diagonal(18, 0, 1.0, 1e-3).is_err(),
        "no blocks"
    );
    let mut general = ExcitationMonitor::new(18, 1.0, 1e-3).expect("monitor");
    let mut blocks = ExcitationMonitor::block_diagonal(18, 6, 1.0, 1e-3).expect("monitor");
    let (mut g, mut flat, mut f) = (DMatrix::zeros(18, 6), [0.0; 18], [0.0; 6]);
    // The same power iteration, summed in another order: equal up to rounding.
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * a.abs().max(b.abs()).max(1e-300);
    for k in 0..3000 {
        per_axis_sample(k as f64 * 1e-3, &mut g, &mut flat, &mut f);
        general.update_per_block(&flat, 6);
        blocks.update_per_block(&flat, 6);
        assert!(
            close(general.level(), blocks.level()),
            "sample {k}: {} vs {}",
            general.level(),
            blocks.level()
        );
    }
    let w = general.information();
    assert!((&w - blocks.information()).abs().max() <= 1e-13 * w.abs().max());
    assert_eq!(
        blocks.information(),
        blocks.information().transpose(),
        "symmetric"
    );
    assert!(blocks.level() >= blocks.exact_level() * (1.0 - 1e-9));
    assert!(close(general.exact_level(), blocks.exact_level()));
    // A malformed sample is ignored, as by the general monitor.
    let level = blocks.level();
    flat[3] = f64::NAN;
    blocks.update_per_block(&flat, 6);
    blocks.update_per_block(&flat[..12], 6);
    assert_eq!(blocks.level(), level);
    // A regressor that couples two blocks: the monitor turns general with the same W and
    // goes on as the general one, per-block samples included.
    let mut coupled = DMatrix::zeros(18, 6);
    coupled[(0, 0)] = 0.4;
    coupled[(1, 0)] = -0.7;
    general.update(&coupled);
    blocks.update(&coupled);
    assert!(close(general.level(), blocks.level()));
    for k in 0..50 {
        per_axis_sample(3.0 + k as f64 * 1e-3, &mut g, &mut flat, &mut f);
        general.update_per_block(&flat, 6);
        blocks.update_per_block(&flat, 6);
        assert!(
            close(general.level(), blocks.level()),
            "coupled, sample {k}"
        );
    }
    let w = general.information();
    assert!(w[(0, 1)] != 0.0, "the coupling is kept");
    assert!((&w - blocks.information()).abs().max() <= 1e-13 * w.abs().max());
    // Blocks of another size than 3 run the general monitor: the same numbers exactly.
    let mut general = ExcitationMonitor::new(8, 1.0, 1e-3).expect("monitor");
    let mut blocks = ExcitationMonitor::block_diagonal(8, 2, 1.0, 1e-3).expect("monitor");
    for k in 0..500 {
        let t = k as f64 * 1e-3;
        let g: Vec<f64> = (0..8).map(|i| ((1.0 + i as f64) * t).sin() + 0.1).collect();
        general.update_per_block(&g, 2);
        blocks.update_per_block(&g, 2);
        assert_eq!(
            general.level(),
            blocks.level(),
            "4-parameter blocks, sample {k}"
        );
    }
    assert!(blocks.level() > 0.0);
}

#[test]
fn block_diagonal_least_squares_refuses_what_breaks_its_structure() {
    assert!(
        LeastSquares::block_diagonal(config(18, 0.0), 4).is_err(),
        "4 ∤ 18"
    );
    assert!(
        LeastSquares::block_diagonal(config(18, 0.0), 0).is_err(),
        "no blocks"
    );
    let mut ls = LeastSquares::block_diagonal(config(18, 0.0), 6).expect("ls");
    let (mut g, mut flat, mut f) = (DMatrix::zeros(18, 6), [0.0; 18], [0.0; 6]);
    per_axis_sample(0.3, &mut g, &mut flat, &mut f);
    ls.update(&g, &f).expect("update");
    let before = (ls.estimate().clone(), ls.covariance());
    // A column that mixes axes 0 and 1 would couple two blocks.
    let mut mixed = g.clone();
    mixed[(1, 0)] = 0.5;
    assert!(ls.update(&mixed, &f).is_err());
    assert!(
        ls.update_per_block(&flat[..17], &f).is_err(),
        "short regressor"
    );
    assert!(
        ls.update_per_block(&flat, &f[..5]).is_err(),
        "one output per block"
    );
    flat[7] = f64::NAN;
    assert!(ls.update_per_block(&flat, &f).expect("typed").rejected);
    assert_eq!(ls.estimate(), &before.0, "state unchanged");
    assert_eq!(ls.covariance(), before.1, "state unchanged");
}

#[test]
fn paper_estimator_identifies_a_per_axis_model() {
    // F_k = M_k ẍ_k + C_k ẋ_k + G_k with ẋ_k a sum of sines: each axis is a 3-parameter
    // regression through the pre-filter.
    let dt = 1e-3;
    let m = Vector6::new(3.0, 4.0, 5.0, 0.2, 0.3, 0.1);
    let c = Vector6::new(1.0, 0.5, 2.0, 0.05, 0.02, 0.01);
    let g = Vector6::new(0.0, 0.0, 40.0, 1.0, -2.0, 0.0);
    let nominal = TaskSpaceModel {
        lambda: nalgebra::Matrix6::from_diagonal(&(m * 1.5)),
        mu: nalgebra::Matrix6::zeros(),
        p: g * 0.8,
    };
    let mut cfg = PaperEstimatorConfig::around(&nominal, dt, 10.0, 50.0);
    // α = 0.1: with 18 parameters and 6 outputs, Table 1's α = 0.4 normalises the gain so
    // strongly that convergence takes minutes (7 % error in M after 20 s); this test is about
    // the estimator's structure and filtering.
    cfg.alpha = 0.1;
    cfg.forgetting = 0.0;
    cfg.gamma0 = 1e3;
    cfg.rho_max = 1e6;
    let mut est = PaperEstimator::new(&cfg).expect("estimator");
    let mut last = Default::default();
    let (mut prior, mut target) = (Vec::new(), Vec::new());
    for k in 0..20000 {
        let t = k as f64 * dt;
        let xd = Vector6::from_fn(|i, _| {
            0.3 * ((1.3 + i as f64) * t).sin() + 0.1 * ((3.7 + 0.5 * i as f64) * t).cos()
        });
        let xdd = Vector6::from_fn(|i, _| {
            0.3 * (1.3 + i as f64) * ((1.3 + i as f64) * t).cos()
                - 0.1 * (3.7 + 0.5 * i as f64) * ((3.7 + 0.5 * i as f64) * t).sin()
        });
        let f = m.component_mul(&xdd) + c.component_mul(&xd) + g;
        last = est.update(&xd, &f);
        if k >= 15000 {
            prior.extend_from_slice(est.a_priori_force().as_slice());
            target.extend_from_slice(est.filtered_force());
        }
    }
    // A constant-parameter plant without noise: the a-priori prediction (parameters up to
    // the previous sample) reaches the filtered force.
    let rae = rac_estimation::relative_absolute_error(&prior, &target).expect("rae");
    assert!(rae < 2e-3, "a-priori RAE {rae}");
    // Frozen: prediction goes on, parameters stay.
    let before = est.parameters().clone();
    est.set_adapting(false);
    est.update(&Vector6::from_element(0.2), &Vector6::from_element(5.0));
    assert_eq!(*est.parameters(), before);
    assert!(est.a_priori_force().iter().all(|x| x.is_finite()));
    est.set_adapting(true);
    let model = est.model();
    for k in 0..6 {
        // Sampled-signal filtering introduces O(T²) mismatch between filtered ẍ and ẋ.
        assert!(
            (model.lambda[(k, k)] - m[k]).abs() < 1e-3 * m[k].max(1.0),
            "M_{k}: {}",
            model.lambda[(k, k)]
        );
        assert!(
            (model.mu[(k, k)] - c[k]).abs() < 1e-2,
            "C_{k}: {}",
            model.mu[(k, k)]
        );
        assert!(
            (model.p[k] - g[k]).abs() < 1e-2 * g[k].abs().max(1.0),
            "G_{k}: {}",
            model.p[k]
        );
    }
    assert!(last.excitation > 0.0, "excitation reported");
    let mut bad = Vector6::zeros();
    bad[2] = f64::NAN;
    assert!(est.update(&bad, &Vector6::zeros()).update.rejected);
}

#[test]
fn physical_estimator_identifies_a_payload_on_the_rv4f() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/rv4f.urdf");
    let nominal = Model::from_urdf_path(root).expect("rv4f");
    let tcp = nominal.frame_id("tcp").expect("tcp");
    let payload = Inertia::new(
        2.3,
        Vector3::new(0.01, -0.02, 0.05),
        nalgebra::Matrix3::from_diagonal(&Vector3::new(0.004, 0.005, 0.003)),
    );
    let truth = nominal
        .clone()
        .with_payload(tcp, &payload)
        .expect("payload");
    let dt = 1e-3;
    let cfg = PhysicalEstimatorConfig {
        dt,
        cutoff_hz: 20.0,
        alpha: 0.4,
        forgetting: 0.0,
        gamma0: 1e4,
        rho_max: 1e5,
        excitation_window: 1.0,
        mode: PhysicalMode::Payload {
            frame: tcp,
            mass_max: 4.0,
            com_max: 0.2,
        },
        friction: false,
        velocity_filter_hz: None,
        wrench: None,
    };
    let mut est = PhysicalEstimator::new(&nominal, &cfg).expect("estimator");
    let mut d = Data::new(&truth);
    let (mut prior, mut target) = (Vec::new(), Vec::new());
    // A finite Fourier series per joint, within the RV-4F's ranges.
    let centre = [0.0, 0.3, 1.4, 0.0, 0.8, 0.0];
    let w = [0.9, 1.3, 1.1, 1.7, 1.9, 2.3];
    for k in 0..30000 {
        let t = k as f64 * dt;
        let q: Vec<f64> = (0..6)
            .map(|i| centre[i] + 0.4 * (w[i] * t).sin() + 0.2 * (2.1 * w[i] * t).cos())
            .collect();
        let v: Vec<f64> = (0..6)
            .map(|i| 0.4 * w[i] * (w[i] * t).cos() - 0.42 * w[i] * (2.1 * w[i] * t).sin())
            .collect();
        let a: Vec<f64> = (0..6)
            .map(|i| {
                -0.4 * w[i] * w[i] * (w[i] * t).sin() - 0.882 * w[i] * w[i] * (2.1 * w[i] * t).cos()
            })
            .collect();
        let tau = rnea(&truth, &mut d, &q, &v, &a).expect("rnea").clone();
        est.update(&q, &v, tau.as_slice()).expect("update");
        if k >= 25000 {
            prior.extend_from_slice(est.a_priori_torque().as_slice());
            target.extend_from_slice(est.filtered_torque());
        }
    }
    // A constant-parameter plant without noise: the a-priori prediction reaches the
    // filtered torque (what is left is the filter's O(T²) alignment).
    let rae = rac_estimation::relative_absolute_error(&prior, &target).expect("rae");
    assert!(rae < 5e-3, "a-priori RAE {rae}");
    let p = est.payload().expect("payload mode");
    // The filter's half-sample alignment leaves a small model error; 1 % in mass and 3 mm in
    // COM after 20 s are the asserted bounds.
    assert!((p.mass - 2.3).abs() < 0.023, "payload mass {}", p.mass);
    assert!(
        (p.com - payload.com).norm() < 3e-3,
        "payload COM {:?}",
        p.com
    );
}

/// The RV-4F, its tool frame, a payload estimator's settings without friction or velocity
/// filter and without a wrench estimate, and a wrench estimate at the tool.
fn wrench_fixture() -> (
    Model,
    rac_kinematics::FrameId,
    PhysicalEstimatorConfig,
    WrenchEstimate,
) {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/rv4f.urdf");
    let model = Model::from_urdf_path(root).expect("rv4f");
    let tcp = model.frame_id("tcp").expect("tcp");
    let base = PhysicalEstimatorConfig {
        dt: 1e-3,
        cutoff_hz: 20.0,
        alpha: 0.4,
        forgetting: 0.2,
        gamma0: 100.0,
        rho_max: 1e4,
        excitation_window: 1.0,
        mode: PhysicalMode::Payload {
            frame: tcp,
            mass_max: 4.0,
            com_max: 0.15,
        },
        friction: false,
        velocity_filter_hz: None,
        wrench: None,
    };
    let good = WrenchEstimate {
        frame: tcp,
        time_constant: 0.0,
        max_force: 300.0,
        max_moment: 30.0,
    };
    (model, tcp, base, good)
}

#[test]
fn the_wrench_estimate_finds_a_constant_push_and_follows_a_step() {
    let (model, tcp, base, good) = wrench_fixture();
    let dt = base.dt;
    let cfg = PhysicalEstimatorConfig {
        wrench: Some(good),
        ..base
    };
    let mut est = PhysicalEstimator::new(&model, &cfg).expect("estimator");
    let mut d = Data::new(&model);
    let mut kin = rac_kinematics::Data::new(&model);
    let mut jac = nalgebra::Matrix6xX::zeros(6);
    // The environment pushes on the tool; the drives hold against it: τ = rnea − Jᵀ F.
    let first = Vector6::new(40.0, -25.0, 60.0, 2.0, -3.0, 1.5);
    let second = Vector6::new(-80.0, 10.0, 0.0, 0.0, 4.0, -2.0);
    let centre = [0.0, 0.3, 1.4, 0.0, 0.8, 0.0];
    let w = [0.5, 0.7, 0.6, 0.9, 1.1, 1.3];
    let (mut prior, mut target) = (Vec::new(), Vec::new());
    for k in 0..4000 {
        let t = k as f64 * dt;
        let push = if t < 2.0 { first } else { second };
        let q: Vec<f64> = (0..6).map(|i| centre[i] + 0.2 * (w[i] * t).sin()).collect();
        let v: Vec<f64> = (0..6).map(|i| 0.2 * w[i] * (w[i] * t).cos()).collect();
        let a: Vec<f64> = (0..6)
            .map(|i| -0.2 * w[i] * w[i] * (w[i] * t).sin())
            .collect();
        let mut tau = rnea(&model, &mut d, &q, &v, &a).expect("rnea").clone();
        rac_kinematics::forward_kinematics(&model, &mut kin, &q).expect("fk");
        rac_kinematics::frame_jacobian(&model, &kin, tcp, &mut jac).expect("jacobian");
        tau -= jac.transpose() * push;
        est.update(&q, &v, tau.as_slice()).expect("update");
        let w_hat = *est.wrench().expect("wrench mode");
        let err = (w_hat + push).norm() / push.norm();
        // Settled before the step, and 0.2 s after it (the 20 Hz pre-filter's time
        // constant is 8 ms): the estimate is the wrench the drives supply, −F.
        if (1.5..2.0).contains(&t) || t >= 2.2 {
            assert!(
                err < 0.01,
                "t = {t}: relative error {err}, estimate {w_hat:?}"
            );
        }
        if t >= 3.0 {
            prior.extend_from_slice(est.a_priori_torque().as_slice());
            target.extend_from_slice(est.filtered_torque());
        }
    }
    // With the push read as a wrench, the a-priori torque prediction is exact but for
    // the filter's alignment, and nothing of it was learnt as payload.
    let rae = relative_absolute_error(&prior, &target).expect("rae");
    assert!(rae < 5e-3, "a-priori RAE {rae}");
    let p = est.payload().expect("payload mode");
    assert!(p.mass < 0.05, "a push read as payload: {} kg", p.mass);
}

#[test]
fn a_wrench_estimate_with_a_bad_setting_or_frame_is_refused() {
    let (model, _, base, good) = wrench_fixture();
    for (bad, what) in [
        (
            WrenchEstimate {
                time_constant: -1.0,
                ..good
            },
            "time_constant",
        ),
        (
            WrenchEstimate {
                max_force: f64::NAN,
                ..good
            },
            "max_force",
        ),
        (
            WrenchEstimate {
                max_moment: -0.5,
                ..good
            },
            "max_moment",
        ),
    ] {
        let cfg = PhysicalEstimatorConfig {
            wrench: Some(bad),
            ..base.clone()
        };
        let err = PhysicalEstimator::new(&model, &cfg).expect_err("refused");
        assert!(err.to_string().contains(what), "{err}");
    }
    let cfg = PhysicalEstimatorConfig {
        wrench: Some(WrenchEstimate {
            frame: rac_kinematics::FrameId(10_000),
            ..good
        }),
        ..base
    };
    assert!(PhysicalEstimator::new(&model, &cfg).is_err());
}

#[test]
fn relative_absolute_error_by_hand() {
    // measured mean 2: Σ|τ − mean| = 1 + 0 + 1 = 2; Σ|est − τ| = 0.5 + 0 + 0.5 = 1.
    assert_eq!(
        relative_absolute_error(&[1.5, 2.0, 2.5], &[1.0, 2.0, 3.0]),
        Some(0.5)
    );
    assert_eq!(
        relative_absolute_error(&[1.0, 2.0], &[3.0, 3.0]),
        None,
        "constant measurement"
    );
    assert_eq!(relative_absolute_error(&[1.0], &[1.0, 2.0]), None);
}

#[test]
fn prefilter_is_the_same_for_all_signals() {
    let mut a = PreFilter::new(3, 20.0, 1e-3).expect("f");
    let mut b = PreFilter::new(3, 20.0, 1e-3).expect("f");
    for k in 0..100 {
        let x = [k as f64, -(k as f64), 0.5];
        a.update(&x).expect("sample");
        b.update(&x).expect("sample");
    }
    assert_eq!(a.value(), b.value());
    // A sample or a reset of another length: a typed error, the filter as it was.
    let (value, derivative) = (a.value().to_vec(), a.derivative().to_vec());
    assert!(a.update(&[1.0, 2.0]).is_err());
    assert!(a.update(&[1.0, 2.0, 3.0, 4.0]).is_err());
    assert!(a.reset_to(&[0.0; 2]).is_err());
    assert_eq!((a.value(), a.derivative()), (&value[..], &derivative[..]));
    a.update(&[100.0, -100.0, 0.5]).expect("sample");
    b.update(&[100.0, -100.0, 0.5]).expect("sample");
    assert_eq!(
        a.value(),
        b.value(),
        "the refused calls left the state unchanged"
    );
}

#[test]
fn a_tiny_mass_with_a_first_moment_does_not_become_a_huge_inertia() {
    // m = 1e-5 kg with h = 0.01 kg·m would put the COM 1 km away.
    let p = [1e-5, 0.01, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    let i = rac_estimation::physical_inertia(&p, 0.15);
    assert!(i.com.norm() <= 0.15 * 3f64.sqrt() + 1e-12);
    assert!(i.rot_inertia_at_origin().norm() < 1e-5, "{:?}", i);
    let zero = rac_estimation::physical_inertia(
        &[1e-9, 1.0, 1.0, 1.0, 1.0, 0.0, 1.0, 0.0, 0.0, 1.0],
        0.15,
    );
    assert_eq!(zero.mass, 0.0);
}

/// A physical inertia comes back as it went in, and one that
/// breaks the triangle inequality or has a negative moment is projected onto the physical
/// ones: what the eigen-decomposition gives.
#[test]
fn the_projection_keeps_physical_inertias_and_repairs_the_others() {
    // m = 2 kg, COM (0.01, −0.02, 0.05), a full rotational inertia about the COM.
    let (m, c) = (2.0, nalgebra::Vector3::new(0.01, -0.02, 0.05));
    let ic = nalgebra::Matrix3::new(
        0.02, 0.001, -0.002, 0.001, 0.015, 0.0005, -0.002, 0.0005, 0.012,
    );
    let p = Inertia::new(m, c, ic).to_parameters();
    let kept = rac_estimation::physical_inertia(&p, 0.15);
    assert_eq!(kept.mass, m);
    assert!((kept.com - c).norm() < 1e-15);
    assert!(
        (kept.rot_inertia - ic).norm() < 1e-15,
        "{:?}",
        kept.rot_inertia
    );
    // On the boundary (a thin rod: 0.01 = 0.01 + 0, its second moment singular) it is kept
    // too, through the eigen-decomposition.
    let rod = nalgebra::Matrix3::from_diagonal(&nalgebra::Vector3::new(0.01, 0.01, 0.0));
    let kept = rac_estimation::physical_inertia(&Inertia::new(m, c, rod).to_parameters(), 0.15);
    assert!(
        (kept.rot_inertia - rod).norm() < 1e-15,
        "{:?}",
        kept.rot_inertia
    );
    // Triangle inequality broken (0.03 > 0.01 + 0.01), then a negative moment: projected.
    for diag in [[0.03, 0.01, 0.01], [0.02, -0.005, 0.012]] {
        let ic = nalgebra::Matrix3::from_diagonal(&nalgebra::Vector3::from(diag));
        let p = Inertia::new(m, c, ic).to_parameters();
        let r = rac_estimation::physical_inertia(&p, 0.15).rot_inertia;
        let d = r.symmetric_eigenvalues();
        for k in 0..3 {
            assert!(d[k] >= -1e-15, "{diag:?}: eigenvalues {d:?}");
            assert!(
                d[k] <= d[(k + 1) % 3] + d[(k + 2) % 3] + 1e-15,
                "{diag:?}: {d:?}"
            );
        }
        assert!((r - ic).norm() > 1e-4, "{diag:?} must have been changed");
    }
}

/// The estimators of the RV-4F for the poisoning tests.
fn rv4f_estimators() -> (Model, PhysicalEstimator, PaperEstimator) {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/rv4f.urdf");
    let model = Model::from_urdf_path(root).expect("rv4f");
    let cfg = PhysicalEstimatorConfig {
        dt: 1e-3,
        cutoff_hz: 20.0,
        alpha: 0.0,
        forgetting: 0.0,
        gamma0: 100.0,
        rho_max: 1e6,
        excitation_window: 1.0,
        mode: PhysicalMode::Full { spread: 1.0 },
        friction: true,
        velocity_filter_hz: Some(100.0),
        wrench: None,
    };
    let full = PhysicalEstimator::new(&model, &cfg).expect("full");
    let nominal = TaskSpaceModel {
        lambda: nalgebra::Matrix6::identity() * 5.0,
        mu: nalgebra::Matrix6::zeros(),
        p: Vector6::zeros(),
    };
    let paper = PaperEstimator::new(&PaperEstimatorConfig::around(&nominal, 1e-3, 10.0, 50.0))
        .expect("paper");
    (model, full, paper)
}

#[test]
fn one_huge_finite_sample_does_not_poison_the_physical_estimator() {
    let (model, mut est, _) = rv4f_estimators();
    let q = [0.1, 0.2, 1.3, -0.2, 0.7, 0.1];
    let tau = [1.0, 20.0, 5.0, 0.1, 0.5, 0.01];
    for k in 0..200 {
        let v = [0.1 * (k as f64 * 0.01).sin(), 0.2, 0.1, 0.0, 0.3, -0.1];
        est.update(&q, &v, &tau).expect("good sample");
    }
    let before = est.parameters().clone();
    let mass: f64 = est.bodies().iter().map(|b| b.mass).sum();
    for huge in [1e100, 1e155, 1e300] {
        let s = est
            .update(&q, &[huge, 0.0, 0.0, 0.0, 0.0, 0.0], &tau)
            .expect("typed status, not an error");
        assert!(s.update.rejected && s.update.implausible, "{huge}: {s:?}");
        assert_eq!(
            *est.parameters(),
            before,
            "{huge}: a rejected sample changes nothing"
        );
    }
    // A torque-sensor spike beyond what the drive can apply (2× J2's 244 N·m) is a fault.
    let s = est
        .update(
            &q,
            &[0.1, 0.2, 0.1, 0.0, 0.3, -0.1],
            &[1.0, 488.0, 5.0, 0.1, 0.5, 0.01],
        )
        .expect("status");
    assert!(s.update.implausible);
    assert_eq!(*est.parameters(), before);
    // Good samples afterwards are taken again (the filters were not poisoned).
    let s = est
        .update(&q, &[0.1, 0.2, 0.1, 0.0, 0.3, -0.1], &tau)
        .expect("good");
    assert!(!s.update.rejected);
    assert!(est.parameters().iter().all(|x| x.is_finite()));
    let after: f64 = est.bodies().iter().map(|b| b.mass).sum();
    assert!(
        (after - mass).abs() < 0.5 * mass,
        "total mass {after} vs {mass}"
    );
    let nominal: f64 = model.body_inertias().iter().map(|b| b.mass).sum();
    assert!(
        after > 0.5 * nominal,
        "bodies keep their mass: {after} of {nominal}"
    );
}

#[test]
fn one_huge_finite_sample_does_not_poison_the_paper_estimator() {
    let (_, _, mut est) = rv4f_estimators();
    for k in 0..200 {
        let x = Vector6::from_element((k as f64 * 0.01).sin());
        est.update(&x, &(x * 3.0));
    }
    let before = est.parameters().clone();
    for huge in [1e100, 1e155, 1e300] {
        let s = est.update(&Vector6::from_element(huge), &Vector6::from_element(1.0));
        assert!(s.update.rejected && s.update.implausible, "{huge}");
        assert_eq!(*est.parameters(), before);
    }
    let s = est.update(&Vector6::from_element(0.1), &Vector6::from_element(0.3));
    assert!(!s.update.rejected && est.parameters().iter().all(|x| x.is_finite()));
}

#[test]
fn least_squares_overflow_rolls_back_instead_of_returning_nan() {
    // Below the estimators' plausibility checks: a regression whose numbers square past
    // f64 — the estimate stays, Γ resets, the status says so.
    let mut ls = LeastSquares::new(config(3, 0.0)).expect("ls");
    let mut g = DMatrix::zeros(3, 2);
    for k in 0..100 {
        regressor(k as f64 * 1e-3, &mut g);
        ls.update(&g, &outputs(&g)).expect("good");
    }
    let before = ls.estimate().clone();
    g.fill(1e160);
    let gamma = ls.covariance();
    let s = ls.update(&g, &[1e160, 1e160]).expect("typed status");
    assert!(s.rejected, "{s:?}");
    assert_eq!(*ls.estimate(), before);
    assert_eq!(ls.covariance(), gamma, "state unchanged");
    // Just below the squaring limit the update runs; whatever it makes is finite.
    g.fill(1e150);
    let s = ls.update(&g, &[1e150, 1e150]).expect("typed status");
    assert!(ls.estimate().iter().all(|x| x.is_finite()), "{s:?}");
    assert!(ls.covariance().iter().all(|x| x.is_finite()));
}
