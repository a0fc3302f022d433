//! Regression tests for the dynamics entry points' reliability defects: a workspace of
//! another model, an out-of-range frame id and finite inputs far beyond physics are typed
//! errors — never a panic, never `Ok` with NaN.

use rac_dynamics::{
    Data, Error, TaskSpaceConfig, aba, coriolis_matrix, joint_torque_regressor, rnea, task_space,
};
use rac_kinematics::{FrameId, Model};
fn model_path(file: &str) -> String {
    format!("{}/../../models/{file}", env!("CARGO_MANIFEST_DIR"))
}

fn rv4f() -> Model {
    Model::from_urdf_path(model_path("rv4f.urdf")).expect("rv4f")
}

#[test]
fn a_workspace_of_another_model_is_an_error() {
    let model = rv4f();
    let other = Model::from_urdf_path(model_path("planar2.urdf")).expect("planar2");
    let mut wrong = Data::new(&other);
    let z = [0.0; 6];
    let r = rnea(&model, &mut wrong, &z, &z, &z);
    assert!(
        matches!(
            r,
            Err(Error::Kinematics(
                rac_kinematics::Error::DataMismatch { .. }
            ))
        ),
        "{r:?}"
    );
    let tcp = model.frame_id("tcp").expect("tcp");
    let r = task_space(&model, &mut wrong, tcp, &z, &z, &TaskSpaceConfig::default());
    assert!(r.is_err());
}

#[test]
fn an_out_of_range_frame_is_an_error() {
    let model = rv4f();
    let mut d = Data::new(&model);
    let z = [0.0; 6];
    let r = task_space(
        &model,
        &mut d,
        FrameId(999),
        &z,
        &z,
        &TaskSpaceConfig::default(),
    );
    assert!(
        matches!(
            r,
            Err(Error::Kinematics(
                rac_kinematics::Error::FrameOutOfRange { .. }
            ))
        ),
        "{r:?}"
    );
}

#[test]
fn finite_velocities_far_beyond_physics_give_an_error_not_nan() {
    let model = rv4f();
    let mut d = Data::new(&model);
    let q = [0.1, 0.2, 1.3, -0.2, 0.7, 0.1];
    let a = [0.0; 6];
    let huge = [1e160, 1e160, 1e160, 1e160, 1e160, 1e160];
    assert!(matches!(
        rnea(&model, &mut d, &q, &huge, &a),
        Err(Error::NonFiniteResult { .. })
    ));
    assert!(matches!(
        aba(&model, &mut d, &q, &huge, &a),
        Err(Error::NonFiniteResult { .. })
    ));
    assert!(matches!(
        joint_torque_regressor(&model, &mut d, &q, &huge, &a),
        Err(Error::NonFiniteResult { .. })
    ));
    // C(q, v) is linear in v: 1e160 gives a finite (huge) matrix, which is the answer.
    let c = coriolis_matrix(&model, &mut d, &q, &huge).expect("finite");
    assert!(c.iter().all(|x| x.is_finite()));
    // The workspace is still usable afterwards.
    let tau = rnea(&model, &mut d, &q, &[0.0; 6], &a).expect("rnea");
    assert!(tau.iter().all(|x| x.is_finite()));
}
