//! Faults a run can inject: sensor glitches and dropouts, torque-sensor spikes and NaN,
//! control-tick jitter and a missed tick, a payload that falls off. Each is a plain value in
//! the [`crate::Scenario`]; the [`crate::Simulation`] applies them at their ticks, seeded.

use serde::{Deserialize, Serialize};

/// One fault. Times are simulated seconds; a fault "at" `t` hits the control tick whose
/// sample time is the first at or after `t`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum Fault {
    /// For `ticks` ticks from `at`, joint `joint`'s encoder reads `counts` counts off (the
    /// velocity estimate differentiates the jump).
    EncoderGlitch {
        /// Start (s).
        at: f64,
        /// Duration in ticks.
        ticks: usize,
        /// The joint.
        joint: usize,
        /// Wrong counts added to the reading.
        counts: f64,
    },
    /// For `ticks` ticks from `at`, no new sample reaches the controller: the sensors hold
    /// their last reading.
    Dropout {
        /// Start (s).
        at: f64,
        /// Duration in ticks.
        ticks: usize,
    },
    /// At `at`, joint `joint`'s torque sensor reads `value` (N·m) for one tick.
    TorqueSpike {
        /// When (s).
        at: f64,
        /// The joint.
        joint: usize,
        /// The reading.
        value: f64,
    },
    /// At `at`, joint `joint`'s torque sensor reads NaN for one tick.
    TorqueNan {
        /// When (s).
        at: f64,
        /// The joint.
        joint: usize,
    },
    /// From `from` to `to`, each tick's torque takes effect late by a uniformly drawn
    /// fraction of a period in `[0, 2·fraction]` (so ±`fraction` around a mean delay of
    /// `fraction`): the control tick's timing jitter. The simulator splits the period at the
    /// drawn delay (the previous torque held before it, each part in plant steps of at most
    /// the configured one), so the delay is exact.
    Jitter {
        /// Start (s).
        from: f64,
        /// End (s).
        to: f64,
        /// Half the jitter range, as a fraction of the period (e.g. 0.2).
        fraction: f64,
    },
    /// The controller misses the tick at `at`: it computes nothing (nor does the
    /// estimator), and the previous torque is held for another period.
    MissedTick {
        /// When (s).
        at: f64,
    },
    /// The payload falls off the gripper at `at`.
    PayloadDrop {
        /// When (s).
        at: f64,
    },
}

impl Fault {
    /// A short name for reports.
    pub fn name(&self) -> &'static str {
        match self {
            Fault::EncoderGlitch { .. } => "encoder glitch",
            Fault::Dropout { .. } => "sensor dropout",
            Fault::TorqueSpike { .. } => "torque-sensor spike",
            Fault::TorqueNan { .. } => "torque-sensor NaN",
            Fault::Jitter { .. } => "tick jitter",
            Fault::MissedTick { .. } => "missed tick",
            Fault::PayloadDrop { .. } => "payload drop",
        }
    }

    /// When it starts (s).
    pub fn start(&self) -> f64 {
        match *self {
            Fault::EncoderGlitch { at, .. }
            | Fault::Dropout { at, .. }
            | Fault::TorqueSpike { at, .. }
            | Fault::TorqueNan { at, .. }
            | Fault::MissedTick { at }
            | Fault::PayloadDrop { at } => at,
            Fault::Jitter { from, .. } => from,
        }
    }

    /// Whether the control tick `tick` (sample time `tick · period`) is at or after the
    /// fault's start by the simulator's rule: a fault "at" `t` from the tick whose sample
    /// time is the first at or after `t` (half a period's tolerance for the rounding of `t`),
    /// a jitter from the ticks whose sample time is at or after `from`. The simulator applies
    /// no fault at a tick this is `false` for, and a fault once reached stays reached: the
    /// ticks before the first it is `true` for are those of the run without the fault
    /// ([`crate::Simulation::fork_with_faults`]).
    #[inline]
    pub fn reached(&self, tick: usize, period: f64) -> bool {
        let t = tick as f64 * period;
        match *self {
            Fault::Jitter { from, .. } => t >= from,
            _ => reached_at(tick, period, self.start()),
        }
    }

    /// When it ends (s), for a control period `period`.
    pub fn end(&self, period: f64) -> f64 {
        match *self {
            Fault::EncoderGlitch { at, ticks, .. } | Fault::Dropout { at, ticks } => {
                at + ticks as f64 * period
            }
            Fault::TorqueSpike { at, .. }
            | Fault::TorqueNan { at, .. }
            | Fault::MissedTick { at } => at + period,
            Fault::Jitter { to, .. } => to,
            Fault::PayloadDrop { at } => at,
        }
    }

    /// Checks the fields (finite times, joints within `nv`, a jitter fraction in [0, 0.5]).
    pub fn validate(&self, nv: usize) -> Result<(), crate::Error> {
        let bad = |why: String| {
            Err(crate::Error::Config(format!(
                "fault {}: {why}",
                self.name()
            )))
        };
        let (s, e) = (self.start(), self.end(1.0));
        if !(s.is_finite() && e.is_finite() && s >= 0.0 && e >= s) {
            return bad(format!("times {s} .. {e} s"));
        }
        match *self {
            Fault::EncoderGlitch { joint, counts, .. } if joint >= nv || !counts.is_finite() => {
                bad(format!("joint {joint} (of {nv}), counts {counts}"))
            }
            Fault::TorqueSpike { joint, value, .. } if joint >= nv || !value.is_finite() => {
                bad(format!("joint {joint} (of {nv}), value {value}"))
            }
            Fault::TorqueNan { joint, .. } if joint >= nv => {
                bad(format!("joint {joint} (of {nv})"))
            }
            Fault::Jitter { fraction, .. } if !(0.0..=0.5).contains(&fraction) => {
                bad(format!("fraction {fraction} (in [0, 0.5])"))
            }
            _ => Ok(()),
        }
    }
}

/// Whether tick `tick` of period `period` is at or after a fault "at" `a` (the first tick
/// whose sample time is at or after `a`, with half a period's tolerance for rounding).
#[inline]
pub(crate) fn reached_at(tick: usize, period: f64, a: f64) -> bool {
    tick as f64 * period >= a - 0.5 * period
}
