//! Dynamics against Pinocchio 4.1.0 (`tests/reference/`): τ, M, C, g, Λ, ABA, the
//! regressor and π, task-space μ and p, to 1e-9 relative.

use nalgebra::{DMatrix, Matrix6};
use rac_dynamics::{
    Data, TaskSpaceConfig, aba, coriolis_matrix, crba, gravity, inertial_parameters,
    joint_torque_regressor, rnea, task_space,
};
use rac_kinematics::Model;
use rac_tests::{Reference, assert_close, matrix, permutation, reference_dir, to_model_order};

const TOL: f64 = 1e-9;

fn col(x: &[f64]) -> DMatrix<f64> {
    DMatrix::from_column_slice(x.len(), 1, x)
}

fn m6(m: &Matrix6<f64>) -> DMatrix<f64> {
    DMatrix::from_fn(6, 6, |r, c| m[(r, c)])
}

fn check_robot(robot: &str) {
    let dir = reference_dir();
    let r = Reference::load(&dir, robot);
    let model = Model::from_urdf_path(dir.join("urdf").join(&r.urdf_file)).expect("load");
    let names = model.joint_names();
    let perm = permutation(&names, &r.joint_names);
    let n = model.nv();
    // Reference order ← model order.
    let vec_ref = |x: &[f64]| col(&perm.iter().map(|&i| x[i]).collect::<Vec<_>>());
    let mat_ref = |m: &DMatrix<f64>| DMatrix::from_fn(n, n, |a, b| m[(perm[a], perm[b])]);
    let mut data = Data::new(&model);
    let tip = model.frame_id(&r.ee_frame).expect("tip");

    let pi = inertial_parameters(&model);
    let pi_ref: Vec<f64> = perm
        .iter()
        .flat_map(|&i| pi.rows(10 * i, 10).iter().copied().collect::<Vec<_>>())
        .collect();
    assert_close(
        &format!("{robot} pi"),
        &col(&pi_ref),
        &col(&r.dynamic_parameters),
        TOL,
    );

    let exact = TaskSpaceConfig {
        singular_threshold: 0.0,
        ..Default::default()
    };
    for (k, s) in r.samples.iter().enumerate() {
        let q = to_model_order(&perm, &s.q);
        let v = to_model_order(&perm, &s.v);
        let a = to_model_order(&perm, &s.a);
        let tag = |what: &str| format!("{robot} sample {k} {what}");
        let tau = rnea(&model, &mut data, &q, &v, &a).expect("rnea").clone();
        assert_close(&tag("tau"), &vec_ref(tau.as_slice()), &col(&s.tau), TOL);
        let g = gravity(&model, &mut data, &q).expect("g").clone();
        assert_close(&tag("g"), &vec_ref(g.as_slice()), &col(&s.g), TOL);
        let m = crba(&model, &mut data, &q).expect("crba").clone();
        assert_close(&tag("M"), &mat_ref(&m), &matrix(&s.m), TOL);
        let c = coriolis_matrix(&model, &mut data, &q, &v)
            .expect("C")
            .clone();
        assert_close(&tag("C"), &mat_ref(&c), &matrix(&s.c), TOL);
        assert_close(
            &tag("M from coriolis pass"),
            &mat_ref(data.mass_matrix()),
            &matrix(&s.m),
            TOL,
        );
        let tau_aba = to_model_order(&perm, &s.aba_tau);
        let ddq = aba(&model, &mut data, &q, &v, &tau_aba)
            .expect("aba")
            .clone();
        assert_close(&tag("aba"), &vec_ref(ddq.as_slice()), &col(&s.aba_ddq), TOL);
        let y = joint_torque_regressor(&model, &mut data, &q, &v, &a)
            .expect("Y")
            .clone();
        let y_ref = DMatrix::from_fn(n, 10 * n, |row, c| {
            let (body, p) = (c / 10, c % 10);
            y[(perm[row], 10 * perm[body] + p)]
        });
        assert_close(&tag("regressor"), &y_ref, &matrix(&s.regressor), TOL);

        let t = task_space(&model, &mut data, tip, &q, &v, &exact)
            .expect("task")
            .clone();
        if let Some(l) = &s.lambda {
            assert_close(&tag("lambda"), &m6(&t.lambda), &matrix(l), TOL);
        }
        if let (Some(mu), Some(p)) = (&s.task_mu, &s.task_p) {
            assert!(t.square && !t.damped);
            assert_close(&tag("mu"), &m6(&t.mu), &matrix(mu), TOL);
            assert_close(&tag("p"), &col(t.p.as_slice()), &col(p), TOL);
        }
    }
}

#[test]
fn ur5_dynamics_match_pinocchio() {
    check_robot("ur5_robot");
}

#[test]
fn panda_dynamics_match_pinocchio() {
    check_robot("panda");
}

#[test]
fn rv4f_dynamics_match_pinocchio() {
    check_robot("rv4f");
}

#[test]
fn ur10_dynamics_match_pinocchio() {
    check_robot("ur10_robot");
}

#[test]
fn kinova_dynamics_match_pinocchio() {
    check_robot("kinova");
}
