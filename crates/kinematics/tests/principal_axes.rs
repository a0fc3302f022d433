//! `Model::principal_axes` follows the bodies: from the URDF, and through every change of
//! them (`with_body_inertias`, `with_payload`).

use std::path::Path;

use rac_kinematics::nalgebra::{Matrix3, Vector3};
use rac_kinematics::{Inertia, Model};

fn model(path: &str) -> Model {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(path);
    Model::from_urdf_path(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

#[test]
fn the_flags_are_the_bodies_off_diagonal_products_being_zero() {
    // The RV-4F's URDF gives every link a diagonal inertia (its third body merges two links
    // at an offset, which is not), the Panda's none.
    let rv4f = model("models/rv4f.urdf");
    assert_eq!(
        rv4f.principal_axes(),
        &[true, true, false, true, true, true]
    );
    let panda = model("tests/reference/urdf/panda.urdf");
    for m in [&rv4f, &panda] {
        assert_eq!(m.principal_axes().len(), m.nv());
        for (flag, body) in m.principal_axes().iter().zip(m.body_inertias()) {
            assert_eq!(*flag, body.is_principal());
        }
    }
    assert!(panda.principal_axes().iter().any(|p| !p));
}

#[test]
fn changing_a_body_changes_its_flag() {
    let rv4f = model("models/rv4f.urdf");
    let tilted = Inertia {
        mass: 2.0,
        com: Vector3::new(0.0, 0.0, 0.05),
        rot_inertia: Matrix3::new(0.01, 0.002, 0.0, 0.002, 0.01, 0.0, 0.0, 0.0, 0.005),
    };
    assert!(!tilted.is_principal());
    // A payload on the tool whose inertia is not along the last body's axes.
    let tcp = rv4f.frame_id("tcp").expect("tcp");
    let loaded = rv4f.clone().with_payload(tcp, &tilted).expect("payload");
    let last = loaded.nv() - 1;
    assert!(rv4f.principal_axes()[last] && !loaded.principal_axes()[last]);
    assert_eq!(
        loaded.principal_axes()[..last],
        rv4f.principal_axes()[..last]
    );
    // New bodies: the flags are theirs.
    let mut bodies = rv4f.body_inertias().to_vec();
    bodies[1] = tilted;
    bodies[2] = Inertia {
        rot_inertia: Matrix3::from_diagonal(&Vector3::new(0.02, 0.03, 0.01)),
        ..bodies[2]
    };
    let changed = rv4f.clone().with_body_inertias(&bodies).expect("bodies");
    assert_eq!(
        changed.principal_axes(),
        &[true, false, true, true, true, true]
    );
    let back = changed
        .with_body_inertias(rv4f.body_inertias())
        .expect("bodies");
    assert_eq!(back.principal_axes(), rv4f.principal_axes());
}
