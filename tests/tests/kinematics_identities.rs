//! Kinematic identities on every bundled model: Jacobian = finite-differenced FK,
//! J̇ = finite-differenced J, the one-call frame Jacobian = FK then J bit for bit,
//! J̇ q̇ = J̇ · q̇, fixed-joint merging preserves mass and COM.

use nalgebra::{Matrix3, Matrix6xX, Vector3};
use rac_kinematics::{
    Data, FrameId, Model, forward_kinematics, forward_kinematics_with_velocity,
    frame_acceleration_bias, frame_jacobian, frame_jacobian_at, frame_jacobian_time_variation,
};
use rac_tests::{bundled_models, model_path, random_q, random_vec};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn shifted(q: &[f64], dir: &[f64], h: f64) -> Vec<f64> {
    q.iter().zip(dir).map(|(a, b)| a + h * b).collect()
}

fn placement(
    model: &Model,
    data: &mut Data,
    q: &[f64],
    f: FrameId,
) -> (Vector3<f64>, Matrix3<f64>) {
    forward_kinematics(model, data, q).expect("fk");
    let x = data.world_from_frame(f);
    (x.translation, x.rotation)
}

#[test]
fn jacobian_is_finite_differenced_fk_on_every_model_and_frame() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let h = 1e-6;
    for (name, model) in bundled_models() {
        let n = model.nv();
        let mut data = Data::new(&model);
        let mut j = Matrix6xX::zeros(n);
        for _ in 0..5 {
            let q = random_q(&model, &mut rng);
            for f in 0..model.frames().len() {
                let f = FrameId(f);
                forward_kinematics(&model, &mut data, &q).expect("fk");
                frame_jacobian(&model, &data, f, &mut j).expect("J");
                for k in 0..n {
                    let mut e = vec![0.0; n];
                    e[k] = 1.0;
                    let (pp, rp) = placement(&model, &mut data, &shifted(&q, &e, h), f);
                    let (pm, rm) = placement(&model, &mut data, &shifted(&q, &e, -h), f);
                    let dp = (pp - pm) / (2.0 * h);
                    // vee((R - Rᵀ)/2) is the rotation vector to O(θ³) and, unlike acos(trace), keeps
                    // full precision for the tiny angle 2h.
                    let d = rp * rm.transpose();
                    let dw = Vector3::new(
                        d[(2, 1)] - d[(1, 2)],
                        d[(0, 2)] - d[(2, 0)],
                        d[(1, 0)] - d[(0, 1)],
                    ) / (4.0 * h);
                    let col = j.column(k);
                    let err = (col.fixed_rows::<3>(0) - dp)
                        .norm()
                        .max((col.fixed_rows::<3>(3) - dw).norm());
                    // Central differences with h = 1e-6 are exact to ~1e-9 on unit-scale arms.
                    assert!(
                        err < 1e-7,
                        "{name} frame {} joint {k}: J error {err:e}",
                        model.frame(f).name
                    );
                }
            }
        }
    }
}

#[test]
fn the_one_call_frame_jacobian_is_fk_then_the_jacobian_bit_for_bit() {
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    let mut zeros_seen = 0;
    for (name, model) in bundled_models() {
        let n = model.nv();
        let (mut full, mut part) = (Data::new(&model), Data::new(&model));
        let (mut j_full, mut j_part) = (Matrix6xX::zeros(n), Matrix6xX::from_element(n, 9.0));
        for _ in 0..5 {
            let q = random_q(&model, &mut rng);
            forward_kinematics(&model, &mut full, &q).expect("fk");
            for f in 0..model.frames().len() {
                let f = FrameId(f);
                frame_jacobian(&model, &full, f, &mut j_full).expect("J");
                frame_jacobian_at(&model, &mut part, &q, f, &mut j_part).expect("J at q");
                let same = j_full
                    .iter()
                    .zip(j_part.iter())
                    .all(|(a, b)| a.to_bits() == b.to_bits());
                assert!(
                    same,
                    "{name} frame {}: {j_full} vs {j_part}",
                    model.frame(f).name
                );
                zeros_seen += usize::from(j_part.iter().all(|&x| x == 0.0));
            }
        }
    }
    // The base frames (nothing moves them) took the all-zero path at least once.
    assert!(zeros_seen > 0);
}

#[test]
fn jacobian_time_variation_is_finite_differenced_jacobian() {
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    let h = 1e-6;
    for (name, model) in bundled_models() {
        let n = model.nv();
        let mut data = Data::new(&model);
        let (mut dj, mut jp, mut jm) = (
            Matrix6xX::zeros(n),
            Matrix6xX::zeros(n),
            Matrix6xX::zeros(n),
        );
        for _ in 0..5 {
            let q = random_q(&model, &mut rng);
            let v = random_vec(n, 2.0, &mut rng);
            for f in 0..model.frames().len() {
                let f = FrameId(f);
                forward_kinematics_with_velocity(&model, &mut data, &q, &v).expect("fk");
                frame_jacobian_time_variation(&model, &data, f, &mut dj).expect("dJ");
                let bias = frame_acceleration_bias(&model, &data, f, &v).expect("bias");
                let djv = &dj * nalgebra::DVector::from_column_slice(&v);
                assert!(
                    (bias - djv).norm() < 1e-12 * (1.0 + bias.norm()),
                    "{name}: J̇q̇ != J̇·q̇"
                );
                forward_kinematics(&model, &mut data, &shifted(&q, &v, h)).expect("fk");
                frame_jacobian(&model, &data, f, &mut jp).expect("J");
                forward_kinematics(&model, &mut data, &shifted(&q, &v, -h)).expect("fk");
                frame_jacobian(&model, &data, f, &mut jm).expect("J");
                let fd = (&jp - &jm) / (2.0 * h);
                let err = (&dj - fd).abs().max();
                assert!(
                    err < 1e-6,
                    "{name} frame {}: J̇ error {err:e}",
                    model.frame(f).name
                );
            }
        }
    }
}

#[test]
fn merging_fixed_joints_preserves_mass_and_com() {
    let mut rng = ChaCha8Rng::seed_from_u64(13);
    for file in ["rv4f.urdf", "test_tree.urdf", "planar2.urdf"] {
        let path = model_path(file);
        let robot = urdf_rs::read_file(&path).expect("urdf");
        let model = Model::from_urdf_path(&path).expect("model");
        let urdf_mass: f64 = robot.links.iter().map(|l| l.inertial.mass.value).sum();
        assert!(
            (model.total_mass() - urdf_mass).abs() < 1e-12,
            "{file}: total mass"
        );
        let mut data = Data::new(&model);
        let q = random_q(&model, &mut rng);
        forward_kinematics(&model, &mut data, &q).expect("fk");
        // World COM from the links one by one...
        let mut first = Vector3::zeros();
        for l in &robot.links {
            let f = model.frame_id(&l.name).expect("frame");
            let c = Vector3::from(l.inertial.origin.xyz.0);
            first += data.world_from_frame(f).transform_point(&c) * l.inertial.mass.value;
        }
        // ...and from the merged bodies.
        let mut second = model.base_inertia().com * model.base_inertia().mass;
        for (i, b) in model.body_inertias().iter().enumerate() {
            second += data.world_from_joint(i).transform_point(&b.com) * b.mass;
        }
        assert!(
            (first - second).norm() < 1e-12,
            "{file}: COM moved by merging"
        );
    }
}

#[test]
fn joint_order_is_depth_first_in_file_order() {
    let model = Model::from_urdf_path(model_path("test_tree.urdf")).expect("model");
    assert_eq!(
        model.joint_names(),
        ["ja1", "ja2", "ja3", "jb1", "jb2", "jb3"]
    );
    let parents: Vec<Option<usize>> = model
        .joints()
        .iter()
        .map(|j| j.parent.map(|p| p.0))
        .collect();
    assert_eq!(parents, [None, Some(0), Some(1), Some(0), Some(3), Some(3)]);
    let rv = Model::from_urdf_path(model_path("rv4f.urdf")).expect("rv4f");
    assert_eq!(rv.joint_names(), ["J1", "J2", "J3", "J4", "J5", "J6"]);
}
