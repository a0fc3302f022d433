//! Forward kinematics, frame Jacobians and J̇ against Pinocchio 4.1.0 (`tests/reference/`, written by its
//! `generate.py`).

use nalgebra::{DMatrix, Matrix6xX};
use rac_kinematics::{
    Data, Model, forward_kinematics, forward_kinematics_with_velocity, frame_acceleration_bias,
    frame_jacobian, frame_jacobian_time_variation,
};
use rac_tests::{
    Reference, assert_close, matrix, permutation, reference_dir, to_model_order, vector,
};

const TOL: f64 = 1e-9;

fn check_robot(robot: &str) {
    let dir = reference_dir();
    let r = Reference::load(&dir, robot);
    let model = Model::from_urdf_path(dir.join("urdf").join(&r.urdf_file)).expect("load");
    let names = model.joint_names();
    let perm = permutation(&names, &r.joint_names);
    let mut data = Data::new(&model);
    let tip = model.frame_id(&r.ee_frame).expect("tip");
    let n = model.nv();
    let mut j = Matrix6xX::zeros(n);
    let mut dj = Matrix6xX::zeros(n);
    // Columns of our matrices, in the reference's order.
    let reorder_cols = |m: &Matrix6xX<f64>| DMatrix::from_fn(6, n, |row, k| m[(row, perm[k])]);
    for (k, s) in r.samples.iter().enumerate() {
        let q = to_model_order(&perm, &s.q);
        let v = to_model_order(&perm, &s.v);
        forward_kinematics(&model, &mut data, &q).expect("fk");
        for (link, pl) in &s.link_placements {
            let f = model.frame_id(link).expect("link frame");
            let ours = DMatrix::from_iterator(
                4,
                4,
                data.world_from_frame(f).to_homogeneous().iter().copied(),
            );
            assert_close(
                &format!("{robot} sample {k} link {link}"),
                &ours,
                &matrix(pl),
                TOL,
            );
        }
        let tip_h = DMatrix::from_iterator(
            4,
            4,
            data.world_from_frame(tip).to_homogeneous().iter().copied(),
        );
        assert_close(
            &format!("{robot} sample {k} ee placement"),
            &tip_h,
            &matrix(&s.ee_placement),
            TOL,
        );
        frame_jacobian(&model, &data, tip, &mut j).expect("jacobian");
        assert_close(
            &format!("{robot} sample {k} J"),
            &reorder_cols(&j),
            &matrix(&s.ee_jacobian_lwa),
            TOL,
        );

        forward_kinematics_with_velocity(&model, &mut data, &q, &v).expect("fk v");
        frame_jacobian_time_variation(&model, &data, tip, &mut dj).expect("dJ");
        assert_close(
            &format!("{robot} sample {k} dJ"),
            &reorder_cols(&dj),
            &matrix(&s.ee_djdt_lwa),
            TOL,
        );
        let bias = frame_acceleration_bias(&model, &data, tip, &v).expect("bias");
        let bias = DMatrix::from_column_slice(6, 1, bias.as_slice());
        let want = DMatrix::from_column_slice(6, 1, vector(&s.ee_djdt_v_lwa).as_slice());
        assert_close(&format!("{robot} sample {k} dJ v"), &bias, &want, TOL);
    }
}

#[test]
fn ur5_matches_pinocchio() {
    check_robot("ur5_robot");
}

#[test]
fn panda_matches_pinocchio() {
    check_robot("panda");
}

#[test]
fn rv4f_matches_pinocchio() {
    check_robot("rv4f");
}

#[test]
fn ur10_matches_pinocchio() {
    check_robot("ur10_robot");
}

#[test]
fn kinova_with_continuous_joints_matches_pinocchio() {
    check_robot("kinova");
}

#[test]
fn every_reference_file_is_checked_and_the_rv4f_copy_is_the_bundled_model() {
    let dir = reference_dir();
    let mut files: Vec<String> = std::fs::read_dir(&dir)
        .expect("read tests/reference")
        .filter_map(Result::ok)
        .filter_map(|e| e.file_name().into_string().ok())
        .filter_map(|n| n.strip_suffix(".json").map(str::to_owned))
        .collect();
    files.sort();
    let mut listed: Vec<String> = rac_tests::REFERENCE_ROBOTS
        .iter()
        .map(|s| s.to_string())
        .collect();
    listed.sort();
    assert_eq!(
        files, listed,
        "a reference file no test reads, or a listed one missing"
    );
    let copy = std::fs::read(dir.join("urdf/rv4f.urdf")).expect("copy");
    let bundled = std::fs::read(rac_tests::model_path("rv4f.urdf")).expect("bundled");
    assert!(
        copy == bundled,
        "tests/reference/urdf/rv4f.urdf is stale: rerun generate.py"
    );
}
