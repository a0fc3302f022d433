//! The pre-filter of Eq. 20, `H_f(s) = 1 / (τ s + 1)` with `τ = 1 / (2π f_c)`, discretised
//! exactly for a zero-order-held input, and its filtered-derivative companion
//! `s H_f(s) = (1 − H_f(s)) / τ`.
//!
//! Table 1 gives "ω_f = 20 Hz": we read it as the cut-off frequency f_c (`docs/paper.md`), so
//! `τ = 1/(2π·20) ≈ 7.96 ms`.

use crate::error::{Error, positive};

/// A first-order low-pass filter on vectors of a fixed length, with its derivative.
///
/// The state follows the exact zero-order-hold discretisation
/// `y_{k+1} = a·y_k + (1 − a)·u_k`, `a = exp(−T/τ)`, so [`PreFilter::state`] is the
/// continuous filter's output sampled exactly (its step response is `1 − e^{−kT/τ}`).
/// Each update also gives the filtered signal and its derivative *at the same instant*
/// `(k + ½)T`: [`PreFilter::value`] `= (y_k + y_{k+1})/2` and [`PreFilter::derivative`]
/// `= (y_{k+1} − y_k)/T`, the slope of the filtered signal over the step. Feeding velocities
/// gives filtered velocities and accelerations without differencing noisy positions twice;
/// every signal of one regression must go through a filter with the same settings so that
/// all are delayed alike.
#[derive(Clone, Debug)]
pub struct PreFilter {
    a: f64,
    tau: f64,
    dt: f64,
    state: Vec<f64>,
    value: Vec<f64>,
    derivative: Vec<f64>,
    initialised: bool,
}

impl PreFilter {
    /// A filter for vectors of length `len`, cut-off `cutoff_hz`, sample period `dt` (s).
    pub fn new(len: usize, cutoff_hz: f64, dt: f64) -> Result<Self, Error> {
        positive("cutoff_hz", cutoff_hz)?;
        positive("dt", dt)?;
        let tau = 1.0 / (2.0 * std::f64::consts::PI * cutoff_hz);
        Ok(Self {
            a: (-dt / tau).exp(),
            tau,
            dt,
            state: vec![0.0; len],
            value: vec![0.0; len],
            derivative: vec![0.0; len],
            initialised: false,
        })
    }

    /// Time constant τ (s).
    pub fn time_constant(&self) -> f64 {
        self.tau
    }

    /// The discrete pole `a = exp(−T/τ)`.
    pub fn pole(&self) -> f64 {
        self.a
    }

    /// Vector length.
    pub fn len(&self) -> usize {
        self.state.len()
    }

    /// Whether the vectors are empty.
    pub fn is_empty(&self) -> bool {
        self.state.is_empty()
    }

    /// Sets the state to `x` (the filter at rest on the constant input `x`); `x` of another
    /// length than [`PreFilter::len`] is refused (a typed error, nothing changed).
    pub fn reset_to(&mut self, x: &[f64]) -> Result<(), Error> {
        self.check_len(x)?;
        self.state.copy_from_slice(x);
        self.initialised = true;
        Ok(())
    }

    /// Sets the state to zero (the filter at rest on zero input).
    pub fn reset(&mut self) {
        self.state.as_mut_slice().fill(0.0);
        self.initialised = true;
    }

    /// Feeds one sample (length [`PreFilter::len`]). The first sample initialises the state
    /// to itself unless [`PreFilter::reset`] was called, so a filter started on a non-zero
    /// signal has no start transient. A sample of another length is refused (a typed error,
    /// nothing changed).
    pub fn update(&mut self, u: &[f64]) -> Result<(), Error> {
        self.check_len(u)?;
        self.step(u);
        Ok(())
    }

    /// `Err` unless `u` has one entry per channel.
    fn check_len(&self, u: &[f64]) -> Result<(), Error> {
        if u.len() == self.state.len() {
            Ok(())
        } else {
            Err(Error::Dimension {
                what: "pre-filter sample",
                expected: self.state.len(),
                got: u.len(),
            })
        }
    }

    /// [`PreFilter::update`] for a sample whose length the caller has checked (the
    /// estimators' own filters); a shorter or longer one would feed only the channels both
    /// have, never index past either.
    pub(crate) fn step(&mut self, u: &[f64]) {
        if !self.initialised {
            for (s, x) in self.state.iter_mut().zip(u) {
                *s = *x;
            }
            self.initialised = true;
        }
        let channels = self
            .state
            .iter_mut()
            .zip(self.value.iter_mut().zip(self.derivative.iter_mut()));
        for ((state, (value, derivative)), x) in channels.zip(u) {
            let y0 = *state;
            let y1 = self.a * y0 + (1.0 - self.a) * x;
            *value = 0.5 * (y0 + y1);
            *derivative = (y1 - y0) / self.dt;
            *state = y1;
        }
    }

    /// The exactly sampled filter output `y_{k+1}` after the last update.
    pub fn state(&self) -> &[f64] {
        &self.state
    }

    /// The filtered signal at the last step's midpoint.
    pub fn value(&self) -> &[f64] {
        &self.value
    }

    /// The filtered signal's derivative over the last step.
    pub fn derivative(&self) -> &[f64] {
        &self.derivative
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unit_dc_gain_and_exact_step_response() {
        let dt = 1e-3;
        let mut f = PreFilter::new(1, 20.0, dt).expect("filter");
        f.reset();
        let tau = f.time_constant();
        for k in 1..200 {
            f.update(&[1.0]).expect("sample");
            let exact = 1.0 - (-(k as f64) * dt / tau).exp();
            assert!(
                (f.state()[0] - exact).abs() < 1e-14,
                "step response at k = {k}"
            );
            // The derivative is the continuous one at the step midpoint, to O(T²).
            let dmid = (-((k as f64) - 0.5) * dt / tau).exp() / tau;
            assert!(
                (f.derivative()[0] - dmid).abs() < 2e-3 * dmid,
                "derivative at k = {k}"
            );
        }
        for _ in 0..2000 {
            f.update(&[1.0]).expect("sample");
        }
        assert!((f.value()[0] - 1.0).abs() < 1e-12, "DC gain 1");
    }

    #[test]
    fn minus_three_db_at_the_cutoff() {
        let (fc, dt) = (20.0, 1e-4);
        let mut f = PreFilter::new(1, fc, dt).expect("filter");
        f.reset();
        let w = 2.0 * std::f64::consts::PI * fc;
        let (mut peak, n) = (0.0f64, 40000);
        for k in 0..n {
            let t = k as f64 * dt;
            f.update(&[(w * t).sin()]).expect("sample");
            if k > n / 2 {
                peak = peak.max(f.state()[0].abs());
            }
        }
        let db = 20.0 * peak.log10();
        // Sampling at 10 kHz a 20 Hz sine: the ZOH discretisation is within 0.01 dB.
        assert!((db + 3.0103).abs() < 0.02, "gain at f_c = {db} dB");
    }

    #[test]
    fn derivative_of_a_ramp_is_its_slope() {
        let mut f = PreFilter::new(2, 20.0, 1e-3).expect("filter");
        for k in 0..500 {
            let t = k as f64 * 1e-3;
            f.update(&[2.0 * t, -t]).expect("sample");
        }
        assert!((f.derivative()[0] - 2.0).abs() < 1e-9 && (f.derivative()[1] + 1.0).abs() < 1e-9);
    }

    #[test]
    fn bad_configuration_is_an_error() {
        assert!(PreFilter::new(1, 0.0, 1e-3).is_err());
        assert!(PreFilter::new(1, 20.0, f64::NAN).is_err());
    }
}
