//! The bundled RV-4F, embedded in the library (no file path needed), and the paper's set-up
//! on it: the true robot and the pick-and-place cycle.

use rac_kinematics::Model;
use rac_sim::{PaperCycle, paper_cycle};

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

/// The fixed parts of the paper experiment, built once and shared by every run.
#[derive(Clone, Debug)]
pub struct PaperSetup {
    /// The true robot (the plant), without payload.
    pub truth: Model,
    /// The pick-and-place cycle on it.
    pub cycle: PaperCycle,
}

impl PaperSetup {
    /// The bundled RV-4F and its cycle.
    pub fn rv4f() -> Result<Self, Error> {
        let truth = rv4f()?;
        let cycle = paper_cycle(&truth, TOOL)?;
        Ok(Self { truth, cycle })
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
