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

/// Sign changes per second of each of the `stride` components (chatter per axis). Exact
/// zeros (a term switched off) neither start nor end a sign.
pub fn sign_changes_per_axis(x: &[f64], stride: usize, duration: f64) -> Vec<f64> {
    let rows = x.len() / stride.max(1);
    (0..stride)
        .map(|i| {
            let mut last = 0.0f64;
            let mut changes = 0usize;
            for j in 0..rows {
                let v = x[j * stride + i];
                if v != 0.0 {
                    if last != 0.0 && v.signum() != last.signum() {
                        changes += 1;
                    }
                    last = v;
                }
            }
            changes as f64 / duration.max(1e-12)
        })
        .collect()
}

/// Total variation per second, summed over the `stride` components:
/// `Σ_i Σ_j |x_ij − x_i(j−1)| / duration` (for torques, N·m/s).
pub fn total_variation_per_second(x: &[f64], stride: usize, duration: f64) -> f64 {
    let rows = x.len() / stride.max(1);
    let mut tv = 0.0;
    for i in 0..stride {
        for j in 1..rows {
            tv += (x[j * stride + i] - x[(j - 1) * stride + i]).abs();
        }
    }
    tv / duration.max(1e-12)
}

/// Share of the signals' variance at frequencies above `f_cut` (Hz), `x` sampled every `dt`
/// seconds, `stride` components per row: each component's mean is removed, its power
/// spectrum taken with a real FFT, and the power above `f_cut` summed over the components
/// divided by the total power (DC excluded). 0 for constant signals.
pub fn high_frequency_ratio(x: &[f64], stride: usize, dt: f64, f_cut: f64) -> f64 {
    let rows = x.len() / stride.max(1);
    if rows < 4 || dt.is_nan() || dt <= 0.0 {
        return 0.0;
    }
    let mut planner = realfft::RealFftPlanner::<f64>::new();
    let fft = planner.plan_fft_forward(rows);
    let mut input = fft.make_input_vec();
    let mut spectrum = fft.make_output_vec();
    let (mut high, mut total) = (0.0, 0.0);
    for i in 0..stride {
        let mean = (0..rows).map(|j| x[j * stride + i]).sum::<f64>() / rows as f64;
        for (j, v) in input.iter_mut().enumerate() {
            *v = x[j * stride + i] - mean;
        }
        if fft.process(&mut input, &mut spectrum).is_err() {
            return f64::NAN;
        }
        for (k, c) in spectrum.iter().enumerate().skip(1) {
            let p = c.norm_sqr();
            total += p;
            if k as f64 / (rows as f64 * dt) > f_cut {
                high += p;
            }
        }
    }
    if total > 0.0 { high / total } else { 0.0 }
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

    fn sines(freqs: &[(f64, f64)], dt: f64, n: usize) -> Vec<f64> {
        (0..n)
            .map(|k| {
                let t = k as f64 * dt;
                freqs
                    .iter()
                    .map(|(f, a)| a * (2.0 * std::f64::consts::PI * f * t).sin())
                    .sum()
            })
            .collect()
    }

    #[test]
    fn the_high_frequency_ratio_of_known_sines() {
        let dt = 1e-3;
        // 10 Hz alone: nothing above 50 Hz.
        let low = sines(&[(10.0, 1.0)], dt, 1000);
        assert!(high_frequency_ratio(&low, 1, dt, 50.0) < 1e-20);
        // Equal amplitudes at 10 and 100 Hz: half the power above 50 Hz.
        let both = sines(&[(10.0, 1.0), (100.0, 1.0)], dt, 1000);
        assert!((high_frequency_ratio(&both, 1, dt, 50.0) - 0.5).abs() < 1e-12);
        // Amplitude 2 at 167 Hz against 1 at 5 Hz: 4/5, with an offset that must not count.
        let mut chatter = sines(&[(5.0, 1.0), (167.0, 2.0)], dt, 1000);
        chatter.iter_mut().for_each(|x| *x += 7.0);
        assert!((high_frequency_ratio(&chatter, 1, dt, 50.0) - 0.8).abs() < 1e-9);
        // Two interleaved components: the ratio pools their power.
        let mut two = Vec::new();
        for (a, b) in low.iter().zip(&sines(&[(100.0, 1.0)], dt, 1000)) {
            two.push(*a);
            two.push(*b);
        }
        assert!((high_frequency_ratio(&two, 2, dt, 50.0) - 0.5).abs() < 1e-12);
        assert_eq!(high_frequency_ratio(&[3.0; 100], 1, dt, 50.0), 0.0);
    }

    #[test]
    fn sign_changes_and_total_variation_of_a_sine() {
        // A 7 Hz sine over 1 s changes sign 14 times; its total variation is 4·A·f = 28 per
        // second for A = 1 (sampled finely).
        let dt = 1e-4;
        let x: Vec<f64> = (0..10_000)
            .map(|k| (2.0 * std::f64::consts::PI * 7.0 * (k as f64 + 0.5) * dt).sin())
            .collect();
        let s = sign_changes_per_axis(&x, 1, 1.0);
        assert!((s[0] - 13.0).abs() < 1.5, "{s:?}");
        assert!((total_variation_per_second(&x, 1, 1.0) - 28.0).abs() < 0.01);
        // Zeros (the robust term off) do not count as signs.
        assert_eq!(
            sign_changes_per_axis(&[1.0, 0.0, 1.0, 0.0, -1.0], 1, 1.0),
            vec![1.0]
        );
    }
}
