//! The bundled RV-4F, embedded in the library (no file path needed), and the paper's set-up
//! on it: the true robot and the pick-and-place cycle.

use std::collections::HashMap;
use std::sync::{Arc, Mutex};

use rac_kinematics::Model;
use rac_sim::{JointReference, PaperCycle, Scenario, paper_cycle};

use crate::Error;

/// The RV-4F URDF (`models/rv4f.urdf`), embedded at build time.
pub const RV4F_URDF: &str = include_str!("../../../models/rv4f.urdf");
/// Its sidecar (`models/rv4f.rac`: reflected rotor inertias).
pub const RV4F_SIDECAR: &str = include_str!("../../../models/rv4f.rac");
/// The tool frame of every experiment.
pub const TOOL: &str = "tcp";

/// The bundled RV-4F model, exactly as `Model::from_urdf_path("models/rv4f.urdf")` loads it
/// (the sidecar applied).
pub fn rv4f() -> Result<Model, Error> {
    Ok(Model::from_urdf_str(RV4F_URDF)?.with_sidecar_str(RV4F_SIDECAR)?)
}

/// How many joint references a [`PaperSetup`] keeps (verify uses fewer than ten).
const MAX_REFERENCES: usize = 32;

/// The fixed parts of the paper experiment, built once and shared by every run.
///
/// Every run follows the cycle's path on the true robot, so its joint reference (the IK of
/// the path at the control ticks) depends only on the control period and the duration: the
/// set-up computes each one once and puts it in the scenarios it builds
/// ([`rac_sim::JointReference`]); clones share them. It keeps up to 32, then starts over.
#[derive(Clone, Debug)]
pub struct PaperSetup {
    /// The true robot (the plant), without payload.
    pub truth: Model,
    /// The pick-and-place cycle on it.
    pub cycle: PaperCycle,
    /// The joint references computed so far, by control period (its bits) and ticks.
    references: Arc<Mutex<HashMap<(u64, usize), JointReference>>>,
}

impl PaperSetup {
    /// The bundled RV-4F and its cycle.
    pub fn rv4f() -> Result<Self, Error> {
        let truth = rv4f()?;
        let cycle = paper_cycle(&truth, TOOL)?;
        Ok(Self {
            truth,
            cycle,
            references: Arc::default(),
        })
    }

    /// The joint reference of `sc` (a scenario of this set-up's): the one computed before
    /// for the same period and duration when it still belongs to `sc`
    /// ([`JointReference::belongs_to`]: `truth` or `cycle` may have been changed since),
    /// else computed now and kept. Two threads asking at once may both compute it; they
    /// get the same numbers.
    pub fn joint_reference(&self, sc: &Scenario) -> Result<JointReference, Error> {
        let key = (sc.control_period.to_bits(), sc.ticks());
        let known = self.lock_references().get(&key).cloned();
        if let Some(r) = known.filter(|r| r.belongs_to(sc).is_ok()) {
            return Ok(r);
        }
        let r = JointReference::of(sc)?;
        let mut known = self.lock_references();
        if known.len() >= MAX_REFERENCES {
            // A sweep over many periods or durations: start over rather than grow without
            // bound (each reference is 48 bytes a tick: 576 kB for the 12 s cycle at 1 ms).
            known.clear();
        }
        known.insert(key, r.clone());
        Ok(r)
    }

    /// The references' map (a panic elsewhere while it was held leaves it whole: every
    /// entry is inserted complete).
    fn lock_references(&self) -> std::sync::MutexGuard<'_, HashMap<(u64, usize), JointReference>> {
        self.references
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    /// Effort limits of the true robot (N·m), for Eq. 31.
    pub fn efforts(&self) -> Vec<f64> {
        self.truth
            .joints()
            .iter()
            .map(|j| j.limits.effort)
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Controller, RunSpec};

    #[test]
    fn the_set_up_keeps_a_bounded_number_of_joint_references() {
        let setup = PaperSetup::rv4f().expect("setup");
        let mut last = None;
        for k in 1..=MAX_REFERENCES + 3 {
            let spec = RunSpec {
                duration: 0.002 * k as f64,
                ..RunSpec::paper_cycle(Controller::PdGravity, 1e-3, 1)
            };
            let sc = setup.scenario(&spec).expect("scenario");
            let r = sc.joint_reference.expect("its reference");
            assert_eq!(r.ticks(), 2 * k);
            last = Some((sc.control_period, r));
        }
        let known = setup.lock_references();
        assert!(known.len() <= MAX_REFERENCES && !known.is_empty());
        let (period, r) = last.expect("ran");
        let kept = known
            .get(&(period.to_bits(), r.ticks()))
            .expect("the last is kept");
        assert!(std::ptr::eq(
            kept.positions().as_ptr(),
            r.positions().as_ptr()
        ));
    }
}
