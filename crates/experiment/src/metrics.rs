//! The paper's metrics (Eqs. 29–33; their reading in `docs/paper.md`) and the robust ones, on
//! recorded series.
//!
//! Eqs. 29–30 divide by the reference, which is zero at the start (the paper resets every
//! joint to 0): samples whose `|reference|` is below a stated floor are left out and counted.
//! Eq. 33 as printed has `Σ|τ* − τ*| = 0` in the denominator; the RAE meant is
//! `Σ|τ_est − τ*| / Σ|τ* − mean(τ*)|` (rac_estimation::relative_absolute_error).

/// Eq. 29/30 literally: `(1/(kN)) Σ_i Σ_j |r_ij − a_ij| / |r_ij| × 100 %` over the components
/// with `|r_ij| ≥ floor`; returns `(value %, samples left out)`. `stride` components per row.
pub fn relative_error(
    reference: &[f64],
    actual: &[f64],
    stride: usize,
    floor: f64,
) -> (f64, usize) {
    let (mut sum, mut used, mut left) = (0.0, 0usize, 0usize);
    for (r, a) in reference.iter().zip(actual) {
        if r.abs() < floor {
            left += 1;
            continue;
        }
        sum += (r - a).abs() / r.abs();
        used += 1;
    }
    let _ = stride;
    (
        if used > 0 {
            100.0 * sum / used as f64
        } else {
            f64::NAN
        },
        left,
    )
}

/// The signed per-row average relative error `(1/k) Σ_i (r_i − a_i)/r_i × 100 %` (the curves
/// of Figs. 2–3), components below the floor left out of each row's mean.
pub fn relative_error_series(
    reference: &[f64],
    actual: &[f64],
    stride: usize,
    floor: f64,
) -> Vec<f64> {
    reference
        .chunks(stride)
        .zip(actual.chunks(stride))
        .map(|(r, a)| {
            let (s, n) = r
                .iter()
                .zip(a)
                .filter(|(r, _)| r.abs() >= floor)
                .fold((0.0, 0usize), |(s, n), (r, a)| (s + (r - a) / r, n + 1));
            if n > 0 { 100.0 * s / n as f64 } else { 0.0 }
        })
        .collect()
}

/// Range-normalised error: mean over components of `Σ_j |r_ij − a_ij| / (N · range_i)` × 100 %,
/// components with zero range left out.
pub fn range_normalised_error(reference: &[f64], actual: &[f64], stride: usize) -> f64 {
    let rows = reference.len() / stride.max(1);
    let mut total = 0.0;
    let mut comps = 0;
    for i in 0..stride {
        let col = |v: &[f64]| (0..rows).map(|j| v[j * stride + i]).collect::<Vec<f64>>();
        let (r, a) = (col(reference), col(actual));
        let range = r.iter().copied().fold(f64::NEG_INFINITY, f64::max)
            - r.iter().copied().fold(f64::INFINITY, f64::min);
        if range > 0.0 {
            total +=
                r.iter().zip(&a).map(|(x, y)| (x - y).abs()).sum::<f64>() / (rows as f64 * range);
            comps += 1;
        }
    }
    if comps > 0 {
        100.0 * total / comps as f64
    } else {
        0.0
    }
}

/// Root mean square.
pub fn rms(x: &[f64]) -> f64 {
    if x.is_empty() {
        0.0
    } else {
        (x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64).sqrt()
    }
}

/// Maximum (NaN-free).
pub fn max(x: &[f64]) -> f64 {
    x.iter().copied().fold(0.0, f64::max)
}

/// Eq. 31: `(1/(kN)) Σ |u_ij| / u_max,i × 100 %` (torques over effort limits).
pub fn normalised_control(u: &[f64], u_max: &[f64]) -> f64 {
    let k = u_max.len();
    let n = u.len() / k.max(1);
    if n == 0 {
        return 0.0;
    }
    100.0
        * u.iter()
            .enumerate()
            .map(|(i, x)| x.abs() / u_max[i % k])
            .sum::<f64>()
        / (n * k) as f64
}

/// Per-row version of Eq. 31 (Fig. 4).
pub fn normalised_control_series(u: &[f64], u_max: &[f64]) -> Vec<f64> {
    let k = u_max.len();
    u.chunks(k)
        .map(|row| 100.0 * row.iter().zip(u_max).map(|(x, m)| x.abs() / m).sum::<f64>() / k as f64)
        .collect()
}

/// Per-row version of Eq. 32 (Fig. 5): `(1/p) Σ_k θ̂_k / |θ_max,k| × 100 %`.
pub fn normalised_estimates_series(est: &[f64], theta_max: &[f64]) -> Vec<f64> {
    let p = theta_max.len();
    est.chunks(p)
        .map(|row| {
            100.0
                * row
                    .iter()
                    .zip(theta_max)
                    .map(|(x, m)| x / m.abs().max(1e-12))
                    .sum::<f64>()
                / p as f64
        })
        .collect()
}

/// Time from `t_event` until the error is back inside `band` for good (within the series);
/// `Some(0)` if it never left, `None` if it never came back.
pub fn recovery_time(t: &[f64], err: &[f64], t_event: f64, band: f64) -> Option<f64> {
    let mut last_out: Option<f64> = None;
    for (ti, e) in t.iter().zip(err) {
        if *ti >= t_event && *e > band {
            last_out = Some(*ti);
        }
    }
    match last_out {
        None => Some(0.0),
        Some(tl) if t.last().is_some_and(|end| tl < *end) => Some(tl - t_event),
        Some(_) => None,
    }
}

/// Sign changes per second of each component, averaged (chattering indicator).
pub fn sign_changes_per_second(x: &[f64], stride: usize, duration: f64) -> f64 {
    let rows = x.len() / stride.max(1);
    let mut changes = 0usize;
    for i in 0..stride {
        for j in 1..rows {
            if x[j * stride + i].signum() != x[(j - 1) * stride + i].signum() {
                changes += 1;
            }
        }
    }
    changes as f64 / (stride as f64 * duration.max(1e-12))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn relative_error_by_hand_with_the_zero_reference_left_out() {
        // rows: (r, a) = (0, 0.1) left out; (2, 1.5) → 25 %; (-1, -0.5) → 50 %.
        let (v, left) = relative_error(&[0.0, 2.0, -1.0], &[0.1, 1.5, -0.5], 1, 1e-3);
        assert!((v - 37.5).abs() < 1e-12 && left == 1);
        let (v, left) = relative_error(&[0.0], &[1.0], 1, 1e-3);
        assert!(v.is_nan() && left == 1, "all left out: undefined, not zero");
        let s = relative_error_series(&[2.0, 0.0, -1.0, 4.0], &[1.5, 7.0, -0.5, 4.0], 2, 1e-3);
        assert!(
            (s[0] - 25.0).abs() < 1e-12 && (s[1] - 25.0).abs() < 1e-12,
            "{s:?}"
        );
    }

    #[test]
    fn range_rms_max_and_control() {
        // One component, reference 0..2 (range 2), |error| 0.2 each of 3 rows → 0.2/2 = 10 %.
        assert!(
            (range_normalised_error(&[0.0, 1.0, 2.0], &[0.2, 1.2, 1.8], 1) - 10.0).abs() < 1e-12
        );
        assert!((rms(&[3.0, 4.0]) - (12.5f64).sqrt()).abs() < 1e-12);
        assert_eq!(max(&[1.0, -5.0, 3.0]), 3.0);
        // |u|/u_max: (1/2, 3/4) and (0, 1/4): mean 37.5 %.
        assert!((normalised_control(&[1.0, -3.0, 0.0, 1.0], &[2.0, 4.0]) - 37.5).abs() < 1e-12);
        assert_eq!(
            normalised_control_series(&[1.0, -3.0], &[2.0, 4.0]),
            vec![62.5]
        );
        assert_eq!(
            normalised_estimates_series(&[1.0, -1.0], &[2.0, 4.0]),
            vec![12.5]
        );
    }

    #[test]
    fn recovery_and_chattering() {
        let t = [0.0, 1.0, 2.0, 3.0, 4.0];
        assert_eq!(
            recovery_time(&t, &[0.0, 2.0, 3.0, 0.5, 0.1], 1.0, 1.0),
            Some(1.0)
        );
        assert_eq!(
            recovery_time(&t, &[0.0, 0.0, 0.0, 0.0, 0.0], 1.0, 1.0),
            Some(0.0)
        );
        assert_eq!(
            recovery_time(&t, &[0.0, 2.0, 2.0, 2.0, 2.0], 1.0, 1.0),
            None
        );
        // + - + - over 4 rows in 2 s: 3 changes / 2 s.
        assert!((sign_changes_per_second(&[1.0, -1.0, 1.0, -1.0], 1, 2.0) - 1.5).abs() < 1e-12);
    }
}
