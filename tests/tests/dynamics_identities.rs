//! Dynamics identities on random states of every bundled model (Pinocchio-style
//! cross-checks) and the closed-form two-link arm.

use nalgebra::{DMatrix, DVector, Matrix6};
use rac_dynamics::{
    Data, TaskSpaceConfig, aba, aba_with_external_forces, body_torque_regressor, coriolis_matrix,
    crba, energy, factorize_mass_matrix_plus_diagonal, gravity, inertial_parameters,
    joint_torque_regressor, mass_matrix_inverse, model_with_parameters, nonlinear_effects, rnea,
    rnea_with_external_forces, solve_mass_matrix, task_space, world_force_in_joint_frame,
};
use rac_kinematics::{Force, Inertia, Model};
use rac_tests::{bundled_models, model_path, random_q, random_vec};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn dv(x: &[f64]) -> DVector<f64> {
    DVector::from_column_slice(x)
}

fn dm(x: DVector<f64>) -> DMatrix<f64> {
    DMatrix::from_column_slice(x.len(), 1, x.as_slice())
}

fn close(what: &str, a: &DMatrix<f64>, b: &DMatrix<f64>, tol: f64) {
    let scale = b.abs().max().max(1.0);
    let err = (a - b).abs().max();
    assert!(
        err <= tol * scale,
        "{what}: error {err:e} > {tol:e} x {scale}"
    );
}

fn states(model: &Model, seed: u64) -> Vec<(Vec<f64>, Vec<f64>, Vec<f64>)> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..10)
        .map(|_| {
            (
                random_q(model, &mut rng),
                random_vec(model.nv(), 2.0, &mut rng),
                random_vec(model.nv(), 2.0, &mut rng),
            )
        })
        .collect()
}

#[test]
fn joint_space_identities_hold_on_every_model() {
    for (name, model) in bundled_models() {
        joint_space_identities(&name, &model);
    }
}

/// A URDF of `arms` arms of `links` links each on one base (revolute joints about changing
/// axes, every third one prismatic), for models larger than the bundled ones.
fn many_links_urdf(arms: usize, links: usize) -> String {
    let mut urdf = String::from("<robot name=\"many\"><link name=\"base\"/>");
    let axes = ["1 0 0", "0 1 0", "0 0 1", "0.6 0 0.8"];
    for arm in 0..arms {
        let mut parent = "base".to_string();
        for k in 0..links {
            let name = format!("a{arm}l{k}");
            let kind = if k % 3 == 2 { "prismatic" } else { "revolute" };
            let (m, l) = (2.0 - 0.1 * k as f64, 0.1 + 0.01 * k as f64);
            urdf += &format!(
                "<link name=\"{name}\"><inertial><origin xyz=\"0.01 0.02 {half}\" rpy=\"0.1 0.2 0.3\"/><mass value=\"{m}\"/><inertia ixx=\"0.03\" ixy=\"0.001\" ixz=\"0.002\" iyy=\"0.03\" iyz=\"0.003\" izz=\"0.02\"/></inertial></link>\
                 <joint name=\"j{arm}_{k}\" type=\"{kind}\"><parent link=\"{parent}\"/><child link=\"{name}\"/><origin xyz=\"{x} 0 {l}\" rpy=\"0.3 -0.2 0.1\"/><axis xyz=\"{axis}\"/><limit lower=\"-2\" upper=\"2\" effort=\"100\" velocity=\"3\"/></joint>",
                half = l / 2.0,
                x = if k == 0 { 0.2 * arm as f64 } else { 0.0 },
                axis = axes[(k + arm) % axes.len()],
            );
            parent = name;
        }
    }
    urdf + "</robot>"
}

#[test]
fn joint_space_identities_hold_beyond_the_fixed_size_kernels() {
    // CRBA's composite pass, the LᵀDL factorisation and M⁻¹ run on fixed-size arrays up to
    // twelve joints and on general loops beyond: a 14-joint chain and a 16-joint two-arm tree
    // (whose second arm's supports are not 0..k) take the general loops.
    for (arms, links) in [(1, 14), (2, 8)] {
        let model = Model::from_urdf_str(&many_links_urdf(arms, links)).expect("model");
        assert_eq!(model.nv(), arms * links);
        joint_space_identities(&format!("{arms} arms of {links}"), &model);
    }
}

fn joint_space_identities(name: &str, model: &Model) {
    let model = model.clone();
    {
        let mut d = Data::new(&model);
        let n = model.nv();
        for (q, v, a) in states(&model, 21) {
            let tau = dv(rnea(&model, &mut d, &q, &v, &a).expect("rnea").as_slice());
            let m = crba(&model, &mut d, &q).expect("crba").clone();
            // M symmetric positive definite.
            close(&format!("{name}: M symmetric"), &m, &m.transpose(), 1e-14);
            let min_eig = m.clone().symmetric_eigen().eigenvalues.min();
            assert!(min_eig > 0.0, "{name}: M not positive definite ({min_eig})");
            let c = coriolis_matrix(&model, &mut d, &q, &v).expect("C").clone();
            let g = dv(gravity(&model, &mut d, &q).expect("g").as_slice());
            let rhs = &m * dv(&a) + &c * dv(&v) + &g;
            close(
                &format!("{name}: rnea = M a + C v + g"),
                &dm(tau.clone()),
                &dm(rhs),
                1e-12,
            );
            let zero = vec![0.0; n];
            let g0 = dv(rnea(&model, &mut d, &q, &zero, &zero)
                .expect("rnea")
                .as_slice());
            close(
                &format!("{name}: rnea(q,0,0) = g"),
                &dm(g0),
                &dm(g.clone()),
                1e-13,
            );
            let h = dv(nonlinear_effects(&model, &mut d, &q, &v)
                .expect("h")
                .as_slice());
            close(
                &format!("{name}: h = C v + g"),
                &dm(h),
                &dm(&c * dv(&v) + &g),
                1e-12,
            );
            // Columns of M = rnea with unit accelerations minus the bias.
            for k in 0..n {
                let mut e = vec![0.0; n];
                e[k] = 1.0;
                let col = dv(rnea(&model, &mut d, &q, &zero, &e)
                    .expect("rnea")
                    .as_slice())
                    - &g;
                close(
                    &format!("{name}: M column {k}"),
                    &dm(col),
                    &dm(m.column(k).into_owned()),
                    1e-12,
                );
            }
            // ABA inverts RNEA.
            let ddq = dv(aba(&model, &mut d, &q, &v, tau.as_slice())
                .expect("aba")
                .as_slice());
            close(
                &format!("{name}: aba(rnea(a)) = a"),
                &dm(ddq),
                &dm(dv(&a)),
                1e-9,
            );
            // M⁻¹ M = 1.
            let minv = mass_matrix_inverse(&model, &mut d, &q)
                .expect("minv")
                .clone();
            close(
                &format!("{name}: M^-1 M"),
                &(&minv * &m),
                &DMatrix::identity(n, n),
                1e-10,
            );
            // Y π = τ − armature·a.
            let pi = inertial_parameters(&model);
            let y = joint_torque_regressor(&model, &mut d, &q, &v, &a)
                .expect("Y")
                .clone();
            let arm = DVector::from_iterator(
                n,
                model.joints().iter().zip(&a).map(|(j, ai)| j.armature * ai),
            );
            close(
                &format!("{name}: Y pi = tau"),
                &dm(&y * pi + arm),
                &dm(tau),
                1e-12,
            );
        }
    }
}

#[test]
fn the_mass_matrix_plus_a_diagonal_solves_as_the_dense_matrix_does() {
    // The Rosenbrock plant's `M + γh D + γ²h² K`: the diagonal keeps the tree's sparsity
    // (a branching tree among the bundled models).
    for (name, model) in bundled_models() {
        let mut d = Data::new(&model);
        let n = model.nv();
        for (k, (q, v, a)) in states(&model, 5).into_iter().enumerate() {
            let m = crba(&model, &mut d, &q).expect("crba").clone();
            // The same M from placements already made (the plant's first stage's).
            rac_kinematics::forward_kinematics(&model, &mut d.kin, &q).expect("fk");
            let again = rac_dynamics::crba_from_placements(&model, &mut d).expect("crba");
            assert_eq!(&m, again, "{name}: crba_from_placements");
            // And from an ABA's world inertias at those placements (the plant's order).
            let forces = vec![rac_kinematics::Force::zero(); n];
            rac_dynamics::aba_with_external_forces_from_placements(&model, &mut d, &v, &a, &forces)
                .expect("aba");
            let after = rac_dynamics::crba_after_aba(&model, &mut d).expect("crba");
            assert_eq!(&m, after, "{name}: crba_after_aba");
            let shift: Vec<f64> = v
                .iter()
                .map(|x| x.abs() * 10.0_f64.powi(k as i32 - 2))
                .collect();
            factorize_mass_matrix_plus_diagonal(&model, &mut d, &shift).expect("factorise");
            let mut x = dv(&a);
            solve_mass_matrix(&model, &d, &mut x).expect("solve");
            let w = &m + DMatrix::from_diagonal(&dv(&shift));
            close(
                &format!("{name}: (M + diag) x = b"),
                &dm(&w * &x),
                &dm(dv(&a)),
                1e-11,
            );
        }
        // A shift of the wrong length or not finite is refused before anything is touched:
        // the last factorisation still solves.
        let mut before = DVector::from_element(n, 1.0);
        solve_mass_matrix(&model, &d, &mut before).expect("solve");
        for bad in [vec![0.0; n + 1], vec![f64::NAN; n]] {
            assert!(factorize_mass_matrix_plus_diagonal(&model, &mut d, &bad).is_err());
            let mut after = DVector::from_element(n, 1.0);
            solve_mass_matrix(&model, &d, &mut after).expect("solve");
            assert_eq!(
                before, after,
                "{name}: a refused shift changed the factorisation"
            );
        }
        // A shift that makes the matrix indefinite is an error, and nothing is left factorised.
        let q = vec![0.0; model.nq()];
        crba(&model, &mut d, &q).expect("crba");
        let negative = vec![-1e6; n];
        assert!(factorize_mass_matrix_plus_diagonal(&model, &mut d, &negative).is_err());
        assert!(solve_mass_matrix(&model, &d, &mut DVector::zeros(n)).is_err());
    }
}

#[test]
fn one_bodys_regressor_columns_are_the_full_regressors_and_come_with_rnea() {
    for (name, model) in bundled_models() {
        let n = model.nv();
        let mut d = Data::new(&model);
        let mut full = Data::new(&model);
        for (q, v, a) in states(&model, 31) {
            let y = joint_torque_regressor(&model, &mut full, &q, &v, &a)
                .expect("Y")
                .clone();
            let tau = rnea(&model, &mut full, &q, &v, &a).expect("rnea").clone();
            for b in 0..n {
                let cols =
                    body_torque_regressor(&model, &mut d, &q, &v, &a, rac_kinematics::JointId(b))
                        .expect("body columns")
                        .clone();
                assert_eq!(cols, y.columns(10 * b, 10).into_owned(), "{name}: body {b}");
                close(
                    &format!("{name}: tau"),
                    &dm(d.tau().clone()),
                    &dm(tau.clone()),
                    1e-14,
                );
            }
        }
        let bad = rac_kinematics::JointId(n);
        let (q, v, a) = &states(&model, 1)[0];
        assert!(
            body_torque_regressor(&model, &mut d, q, v, a, bad).is_err(),
            "{name}"
        );
    }
}

#[test]
fn mdot_minus_two_c_is_skew_by_finite_differences() {
    let h = 1e-6;
    for (name, model) in bundled_models() {
        let mut d = Data::new(&model);
        for (q, v, _) in states(&model, 22) {
            let qp: Vec<f64> = q.iter().zip(&v).map(|(a, b)| a + h * b).collect();
            let qm: Vec<f64> = q.iter().zip(&v).map(|(a, b)| a - h * b).collect();
            let mp = crba(&model, &mut d, &qp).expect("crba").clone();
            let mm = crba(&model, &mut d, &qm).expect("crba").clone();
            let mdot = (mp - mm) / (2.0 * h);
            let c = coriolis_matrix(&model, &mut d, &q, &v).expect("C").clone();
            let s = &mdot - &c * 2.0;
            // Central differences: O(h²) truncation plus ~1e-16/h rounding.
            close(
                &format!("{name}: Mdot - 2C skew"),
                &(&s + s.transpose()),
                &DMatrix::zeros(s.nrows(), s.ncols()),
                1e-7,
            );
            close(
                &format!("{name}: Mdot = C + Cᵀ"),
                &mdot,
                &(&c + c.transpose()),
                1e-7,
            );
        }
    }
}

#[test]
fn task_space_lambda_dot_minus_two_mu_is_skew() {
    let model = Model::from_urdf_path(model_path("rv4f.urdf")).expect("rv4f");
    let tip = model.frame_id("tcp").expect("tcp");
    let mut d = Data::new(&model);
    let cfg = TaskSpaceConfig {
        singular_threshold: 0.0,
        ..Default::default()
    };
    let h = 1e-6;
    let mut checked = 0;
    for (q, v, _) in states(&model, 23) {
        let t = task_space(&model, &mut d, tip, &q, &v, &cfg)
            .expect("task")
            .clone();
        if t.sigma_min < 0.05 {
            continue; // too close to a singularity for finite differences of J⁻¹
        }
        let qp: Vec<f64> = q.iter().zip(&v).map(|(a, b)| a + h * b).collect();
        let qm: Vec<f64> = q.iter().zip(&v).map(|(a, b)| a - h * b).collect();
        let lp = task_space(&model, &mut d, tip, &qp, &v, &cfg)
            .expect("task")
            .lambda;
        let lm = task_space(&model, &mut d, tip, &qm, &v, &cfg)
            .expect("task")
            .lambda;
        let ldot: Matrix6<f64> = (lp - lm) / (2.0 * h);
        let s = ldot - t.mu * 2.0;
        let scale = t.lambda.abs().max().max(1.0) * (1.0 + t.velocity.norm());
        let asym = (s + s.transpose()).abs().max();
        assert!(
            asym < 1e-5 * scale,
            "Λ̇ − 2μ not skew: {asym:e} (scale {scale})"
        );
        // Λ ẍ + μ ẋ + p = J⁻ᵀ τ for τ = rnea(q, v, a): consistency of the bundle.
        checked += 1;
    }
    assert!(checked >= 5, "only {checked} well-conditioned states");
}

#[test]
fn task_space_equation_of_motion_holds() {
    let model = Model::from_urdf_path(model_path("rv4f.urdf")).expect("rv4f");
    let tip = model.frame_id("tcp").expect("tcp");
    let mut d = Data::new(&model);
    let cfg = TaskSpaceConfig {
        singular_threshold: 0.0,
        ..Default::default()
    };
    for (q, v, a) in states(&model, 24) {
        let t = task_space(&model, &mut d, tip, &q, &v, &cfg)
            .expect("task")
            .clone();
        // The bundle's bias J̇ q̇ (a product of its J̇) is the kinematics' own chain walk.
        let kin_bias =
            rac_kinematics::frame_acceleration_bias(&model, &d.kin, tip, &v).expect("bias");
        let scale = kin_bias.norm().max(1.0);
        let diff = (t.bias_acceleration - kin_bias).norm();
        assert!(diff <= 1e-12 * scale, "bias {diff:e} off (scale {scale})");
        let tau = rnea(&model, &mut d, &q, &v, &a).expect("rnea").clone();
        let j = DMatrix::from_fn(6, 6, |r, c| t.jacobian[(r, c)]);
        let xdd = &j * dv(&a) + DVector::from_column_slice(t.bias_acceleration.as_slice());
        let xd = DVector::from_column_slice(t.velocity.as_slice());
        let l = DMatrix::from_fn(6, 6, |r, c| t.lambda[(r, c)]);
        let mu = DMatrix::from_fn(6, 6, |r, c| t.mu[(r, c)]);
        let f = l * xdd + mu * xd + DVector::from_column_slice(t.p.as_slice());
        let jt_f = j.transpose() * f;
        close("Jᵀ(Λẍ + μẋ + p) = τ", &dm(jt_f), &dm(tau), 1e-8);
    }
}

#[test]
fn near_singular_jacobian_never_gives_nan() {
    let model = Model::from_urdf_path(model_path("rv4f.urdf")).expect("rv4f");
    let tip = model.frame_id("tcp").expect("tcp");
    let mut d = Data::new(&model);
    for exact in [false, true] {
        let cfg = TaskSpaceConfig {
            exact_singular_values: exact,
            ..Default::default()
        };
        // q = 0: wrist singular (J4 ∥ J6) and arm stretched.
        for q5 in [0.0, 1e-9, 1e-4, 1e-2] {
            let q = [0.0, 0.0, 0.0, 0.0, q5, 0.0];
            let t = task_space(&model, &mut d, tip, &q, &[0.1; 6], &cfg).expect("task");
            assert!(
                t.damped,
                "q5 = {q5}: expected damping (σ = {})",
                t.sigma_min
            );
            assert!(
                t.lambda
                    .iter()
                    .chain(t.mu.iter())
                    .chain(t.p.iter())
                    .chain(t.j_inv.iter())
                    .all(|x| x.is_finite())
            );
        }
    }
}

#[test]
fn external_forces_enter_rnea_and_aba_as_jacobian_transpose() {
    let model = Model::from_urdf_path(model_path("rv4f.urdf")).expect("rv4f");
    let tip = model.frame_id("tcp").expect("tcp");
    let mut d = Data::new(&model);
    for (q, v, a) in states(&model, 25) {
        let force = nalgebra::Vector3::new(3.0, -2.0, 5.0);
        let t = task_space(&model, &mut d, tip, &q, &v, &TaskSpaceConfig::default())
            .expect("task")
            .clone();
        let point = t.placement.translation;
        let mut fext = vec![Force::zero(); 6];
        fext[5] = world_force_in_joint_frame(&d.kin, 5, &force, &point);
        let tau0 = rnea(&model, &mut d, &q, &v, &a).expect("rnea").clone();
        let tau1 = rnea_with_external_forces(&model, &mut d, &q, &v, &a, &fext)
            .expect("rnea")
            .clone();
        let jt_f = t.jacobian.fixed_rows::<3>(0).transpose() * force;
        close(
            "τ − τ_ext = Jᵀ f",
            &dm(&tau0 - &tau1),
            &dm(DVector::from_column_slice(jt_f.as_slice())),
            1e-10,
        );
        let ddq = aba_with_external_forces(&model, &mut d, &q, &v, tau1.as_slice(), &fext)
            .expect("aba")
            .clone();
        close(
            "aba with fext inverts rnea with fext",
            &dm(ddq.clone()),
            &dm(dv(&a)),
            1e-9,
        );
        // On placements computed beforehand (the plant's path): the same accelerations,
        // bit for bit.
        rac_kinematics::forward_kinematics(&model, &mut d.kin, &q).expect("fk");
        let again = rac_dynamics::aba_with_external_forces_from_placements(
            &model,
            &mut d,
            &v,
            tau1.as_slice(),
            &fext,
        )
        .expect("aba");
        assert_eq!(again.as_slice(), ddq.as_slice());
        // And the torques (the plant's later stages), bit for bit; a wrong length is refused.
        rac_kinematics::forward_kinematics(&model, &mut d.kin, &q).expect("fk");
        let torques =
            rac_dynamics::rnea_with_external_forces_from_placements(&model, &mut d, &v, &a, &fext)
                .expect("rnea");
        assert_eq!(torques.as_slice(), tau1.as_slice());
        assert!(
            rac_dynamics::rnea_with_external_forces_from_placements(
                &model,
                &mut d,
                &v,
                &a[..5],
                &fext
            )
            .is_err()
        );
    }
}

#[test]
fn power_balance_de_dt_equals_v_tau() {
    // With τ applied and ABA's q̈, d(T+V)/dt = q̇ᵀ τ (no friction in these algorithms).
    let h = 1e-6;
    for (name, model) in bundled_models() {
        let mut d = Data::new(&model);
        for (q, v, tau) in states(&model, 26) {
            let ddq = aba(&model, &mut d, &q, &v, &tau).expect("aba").clone();
            let step = |s: f64| -> f64 {
                let qs: Vec<f64> = q
                    .iter()
                    .zip(&v)
                    .zip(ddq.iter())
                    .map(|((q, v), a)| q + s * v + 0.5 * s * s * a)
                    .collect();
                let vs: Vec<f64> = v.iter().zip(ddq.iter()).map(|(v, a)| v + s * a).collect();
                let (t, p) = energy(&model, &mut Data::new(&model), &qs, &vs).expect("energy");
                t + p
            };
            let de = (step(h) - step(-h)) / (2.0 * h);
            let power: f64 = v.iter().zip(&tau).map(|(a, b)| a * b).sum();
            assert!(
                (de - power).abs() < 1e-5 * (1.0 + power.abs()),
                "{name}: dE/dt {de} vs power {power}"
            );
        }
    }
}

#[test]
fn two_link_arm_matches_closed_form() {
    let model = Model::from_urdf_path(model_path("planar2.urdf")).expect("planar2");
    let mut d = Data::new(&model);
    let (m1, m2, l1, lc1, lc2, i1, i2, g) = (1.0, 0.7, 1.0, 0.5, 0.4, 0.1, 0.05, 9.81);
    for (q, v, _) in states(&model, 27) {
        let (c2, s2) = (q[1].cos(), q[1].sin());
        let m11 = m1 * lc1 * lc1 + i1 + m2 * (l1 * l1 + lc2 * lc2 + 2.0 * l1 * lc2 * c2) + i2;
        let m12 = m2 * (lc2 * lc2 + l1 * lc2 * c2) + i2;
        let m22 = m2 * lc2 * lc2 + i2;
        let m_ref = DMatrix::from_row_slice(2, 2, &[m11, m12, m12, m22]);
        let hh = -m2 * l1 * lc2 * s2;
        let c_ref =
            DMatrix::from_row_slice(2, 2, &[hh * v[1], hh * (v[0] + v[1]), -hh * v[0], 0.0]);
        let g1 =
            -m1 * g * lc1 * q[0].cos() - m2 * g * (l1 * q[0].cos() + lc2 * (q[0] + q[1]).cos());
        let g2 = -m2 * g * lc2 * (q[0] + q[1]).cos();
        close(
            "2-link M",
            crba(&model, &mut d, &q).expect("M"),
            &m_ref,
            1e-13,
        );
        close(
            "2-link C",
            coriolis_matrix(&model, &mut d, &q, &v).expect("C"),
            &c_ref,
            1e-13,
        );
        close(
            "2-link g",
            &dm(gravity(&model, &mut d, &q).expect("g").clone()),
            &DMatrix::from_row_slice(2, 1, &[g1, g2]),
            1e-13,
        );
    }
}

#[test]
fn parameters_round_trip_and_payload() {
    let model = Model::from_urdf_path(model_path("rv4f.urdf")).expect("rv4f");
    let pi = inertial_parameters(&model);
    let back = model_with_parameters(&model, pi.as_slice()).expect("same");
    close(
        "π round trip",
        &dm(inertial_parameters(&back)),
        &dm(pi.clone()),
        1e-14,
    );
    let mut bad = pi.clone();
    bad[10 * 2] = -1.0; // negative mass on body 2
    let e = model_with_parameters(&model, bad.as_slice()).expect_err("negative mass");
    assert!(e.to_string().contains("J3"), "{e}");
    // A 2 kg payload at the tcp adds 2 kg and its regressor contribution is linear.
    let tcp = model.frame_id("tcp").expect("tcp");
    let loaded = model
        .clone()
        .with_payload(tcp, &Inertia::point_mass(2.0, nalgebra::Vector3::zeros()))
        .expect("payload");
    assert!((loaded.moving_mass() - model.moving_mass() - 2.0).abs() < 1e-12);
    let mut d = Data::new(&model);
    let (q, v, a) = states(&model, 28).remove(0);
    let y = joint_torque_regressor(&model, &mut d, &q, &v, &a)
        .expect("Y")
        .clone();
    let tau = rnea(&loaded, &mut Data::new(&loaded), &q, &v, &a)
        .expect("rnea")
        .clone();
    let arm = DVector::from_iterator(
        6,
        model.joints().iter().zip(&a).map(|(j, ai)| j.armature * ai),
    );
    close(
        "Y π_loaded = τ_loaded",
        &dm(&y * inertial_parameters(&loaded) + arm),
        &dm(tau),
        1e-12,
    );
}

#[test]
fn rv4f_has_its_sidecar_armature() {
    let model = Model::from_urdf_path(model_path("rv4f.urdf")).expect("rv4f");
    let arm: Vec<f64> = model.joints().iter().map(|j| j.armature).collect();
    assert_eq!(arm, [0.24, 0.24, 0.127, 0.04, 0.03, 0.011]);
}

#[test]
fn bad_inputs_give_typed_errors() {
    use rac_dynamics::Error;
    use rac_kinematics::Error as K;
    let model = Model::from_urdf_path(model_path("rv4f.urdf")).expect("rv4f");
    let mut d = Data::new(&model);
    let z = [0.0; 6];
    assert!(matches!(
        rnea(&model, &mut d, &[0.0; 5], &z, &z),
        Err(Error::Kinematics(K::DimensionMismatch { what: "q", .. }))
    ));
    assert!(matches!(
        aba(&model, &mut d, &z, &z, &[0.0; 7]),
        Err(Error::Kinematics(K::DimensionMismatch { what: "tau", .. }))
    ));
    let mut nan = z;
    nan[3] = f64::NAN;
    assert!(matches!(
        crba(&model, &mut d, &nan),
        Err(Error::Kinematics(K::NonFiniteInput { index: 3, .. }))
    ));
    assert!(matches!(
        coriolis_matrix(&model, &mut d, &z, &nan),
        Err(Error::Kinematics(K::NonFiniteInput { what: "v", .. }))
    ));
    let base = model.frame_id("base_link").expect("base");
    assert!(matches!(
        task_space(&model, &mut d, base, &z, &z, &TaskSpaceConfig::default()),
        Err(Error::FrameOnBase(_))
    ));
    let bad_f = vec![
        Force::new(
            nalgebra::Vector3::new(f64::INFINITY, 0.0, 0.0),
            nalgebra::Vector3::zeros()
        );
        6
    ];
    assert!(rnea_with_external_forces(&model, &mut d, &z, &z, &z, &bad_f).is_err());
    assert!(aba_with_external_forces(&model, &mut d, &z, &z, &z, &bad_f[..2]).is_err());
}

/// Whether `a` and `b` agree to `tol` of their scale (entrywise, relative to `b`'s largest
/// entry).
fn close_to_scale(a: &[f64], b: &[f64], tol: f64) -> bool {
    let scale = b.iter().fold(1e-300_f64, |m, x| m.max(x.abs()));
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() <= tol * scale)
}

/// Every bundled model and the Panda (a branching tree, nine joints).
fn models_and_panda() -> Vec<(String, Model)> {
    let mut models = bundled_models();
    let panda = rac_tests::repo_root().join("tests/reference/urdf/panda.urdf");
    models.push((
        "panda".into(),
        Model::from_urdf_path(&panda).expect("panda"),
    ));
    models
}

/// The model's last frame on a body.
fn last_body_frame(model: &Model) -> rac_kinematics::FrameId {
    model
        .frames()
        .iter()
        .rposition(|f| f.parent.is_some())
        .map(rac_kinematics::FrameId)
        .expect("a frame on a body")
}

#[test]
fn task_space_pair_equals_the_two_bundles() {
    let panda = rac_tests::repo_root().join("tests/reference/urdf/panda.urdf");
    let cfg = TaskSpaceConfig::default();
    for (name, model) in models_and_panda() {
        let tip = last_body_frame(&model);
        // An estimate: the last body heavier, its centre of mass moved, its inertia scaled
        // (a payload estimate: one body's share added to the nominal M, C, g, equal to the
        // separate sweep to rounding); the same with the first body changed too (the
        // separate sweep: bit for bit); and no change (the nominal ones: bit for bit).
        let mut bodies = model.body_inertias().to_vec();
        let last = bodies.len() - 1;
        bodies[last].mass = bodies[last].mass * 1.5 + 0.3;
        bodies[last].com += nalgebra::Vector3::new(0.01, -0.02, 0.03);
        bodies[last].rot_inertia *= 1.7;
        let mut two = bodies.clone();
        two[0].mass *= 1.1;
        let none = model.body_inertias().to_vec();
        let (mut nominal, mut estimated) = (Data::new(&model), Data::new(&model));
        let (mut alone, mut alone_est) = (Data::new(&model), Data::new(&model));
        for (bodies, exact) in [(&bodies, false), (&two, true), (&none, true)] {
            for (q, v, _) in states(&model, 31) {
                rac_dynamics::task_space_pair(
                    &model,
                    bodies,
                    &mut nominal,
                    &mut estimated,
                    tip,
                    &q,
                    &v,
                    &cfg,
                )
                .expect("pair");
                let a = task_space(&model, &mut alone, tip, &q, &v, &cfg).expect("nominal");
                let b = rac_dynamics::task_space_with_inertias(
                    &model,
                    bodies,
                    &mut alone_est,
                    tip,
                    &q,
                    &v,
                    &cfg,
                )
                .expect("estimated");
                for (what, pair, single) in [
                    ("nominal", nominal.task_space(), a),
                    ("estimated", estimated.task_space(), b),
                ] {
                    let (pm, sm) = (pair.model(), single.model());
                    if exact || what == "nominal" {
                        assert_eq!(pm, sm, "{name} {what}: Λ, μ, p");
                    } else {
                        // One body's share: rounding only (1e-12 of each term's scale).
                        assert!(
                            close_to_scale(pm.lambda.as_slice(), sm.lambda.as_slice(), 1e-12),
                            "{name}: Λ̂"
                        );
                        assert!(
                            close_to_scale(pm.mu.as_slice(), sm.mu.as_slice(), 1e-12),
                            "{name}: μ̂"
                        );
                        assert!(
                            close_to_scale(pm.p.as_slice(), sm.p.as_slice(), 1e-12),
                            "{name}: p̂"
                        );
                    }
                    assert_eq!(pair.jacobian, single.jacobian, "{name} {what}: J");
                    assert_eq!(pair.j_inv, single.j_inv, "{name} {what}: J⁻¹");
                    assert_eq!(pair.placement, single.placement, "{name} {what}: pose");
                    assert_eq!(pair.velocity, single.velocity, "{name} {what}: twist");
                    assert_eq!(pair.damping, single.damping, "{name} {what}: damping");
                }
                if bodies != &none {
                    assert_ne!(
                        estimated.task_space().lambda,
                        nominal.task_space().lambda,
                        "{name}: the estimate must change Λ"
                    );
                }
                let (em, ec, eg) = (
                    estimated.mass_matrix(),
                    estimated.coriolis(),
                    estimated.gravity(),
                );
                let (am, ac, ag) = (
                    alone_est.mass_matrix(),
                    alone_est.coriolis(),
                    alone_est.gravity(),
                );
                if exact {
                    assert_eq!(em, am, "{name}: M̂");
                    assert_eq!(ec, ac, "{name}: Ĉ");
                    assert_eq!(eg, ag, "{name}: ĝ");
                } else {
                    assert!(
                        close_to_scale(em.as_slice(), am.as_slice(), 1e-12),
                        "{name}: M̂"
                    );
                    assert!(
                        close_to_scale(ec.as_slice(), ac.as_slice(), 1e-12),
                        "{name}: Ĉ"
                    );
                    assert!(
                        close_to_scale(eg.as_slice(), ag.as_slice(), 1e-12),
                        "{name}: ĝ"
                    );
                }
            }
        }
        // Refusals before anything runs: the nominal bundle is left as it was.
        let before = nominal.task_space().clone();
        let (q, v, _) = &states(&model, 32)[0];
        let short = &bodies[..last];
        let err = rac_dynamics::task_space_pair(
            &model,
            short,
            &mut nominal,
            &mut estimated,
            tip,
            q,
            v,
            &cfg,
        );
        assert!(err.is_err(), "{name}: a missing body must be refused");
        // A workspace of a model with another number of joints.
        let other_path = if model.nv() == 6 {
            panda.clone()
        } else {
            model_path("rv4f.urdf")
        };
        let other = Model::from_urdf_path(&other_path).expect("other model");
        assert_ne!(other.nv(), model.nv());
        let mut foreign = Data::new(&other);
        let err = rac_dynamics::task_space_pair(
            &model,
            &bodies,
            &mut nominal,
            &mut foreign,
            tip,
            q,
            v,
            &cfg,
        );
        assert!(
            err.is_err(),
            "{name}: another model's workspace must be refused"
        );
        let after = nominal.task_space();
        assert_eq!(
            after.model(),
            before.model(),
            "{name}: refused, nominal changed"
        );
        assert_eq!(
            after.jacobian, before.jacobian,
            "{name}: refused, J changed"
        );
    }
}

#[test]
fn the_bundle_without_coriolis_is_the_full_bundle_less_its_velocity_products() {
    // The damped inverse too: a threshold above every state's margin.
    let damped = TaskSpaceConfig {
        singular_threshold: 10.0,
        ..Default::default()
    };
    for (name, model) in models_and_panda() {
        let tip = last_body_frame(&model);
        let (mut full, mut lean) = (Data::new(&model), Data::new(&model));
        for cfg in [TaskSpaceConfig::default(), damped] {
            for (q, v, _) in states(&model, 41) {
                // The lean bundle first into a workspace that holds a full one of another
                // state: nothing of that one may survive.
                task_space(&model, &mut lean, tip, &v, &q, &cfg).expect("full, other state");
                let a = task_space(&model, &mut full, tip, &q, &v, &cfg).expect("full");
                let b =
                    rac_dynamics::task_space_without_coriolis(&model, &mut lean, tip, &q, &v, &cfg)
                        .expect("without coriolis");
                assert!(a.coriolis && !b.coriolis, "{name}: the flag");
                assert_eq!(a.placement, b.placement, "{name}: pose");
                assert_eq!(a.velocity, b.velocity, "{name}: twist");
                assert_eq!(a.jacobian, b.jacobian, "{name}: J");
                assert_eq!(a.lambda, b.lambda, "{name}: Λ");
                assert_eq!(a.p, b.p, "{name}: p");
                assert_eq!(a.j_inv, b.j_inv, "{name}: J⁻¹");
                assert_eq!(a.sigma_min, b.sigma_min, "{name}: σ");
                assert_eq!(
                    (a.damped, a.damping),
                    (b.damped, b.damping),
                    "{name}: damping"
                );
                assert!(
                    b.mu.iter().all(|x| *x == 0.0)
                        && b.jacobian_dot.iter().all(|x| *x == 0.0)
                        && b.bias_acceleration.iter().all(|x| *x == 0.0),
                    "{name}: the terms not computed are zero"
                );
                if model.nv() == 6 && a.velocity.norm() > 0.0 {
                    assert!(a.mu.iter().any(|x| *x != 0.0), "{name}: μ computed");
                }
                assert_eq!(full.mass_matrix(), lean.mass_matrix(), "{name}: M");
                assert_eq!(full.gravity(), lean.gravity(), "{name}: g");
                assert!(lean.coriolis().iter().all(|x| *x == 0.0), "{name}: C zero");
            }
        }
        // Bad input is refused as by the full bundle, the workspace left as it was.
        let before = lean.task_space().clone();
        let (q, v, _) = &states(&model, 42)[0];
        let mut bad = q.clone();
        bad[0] = f64::NAN;
        let cfg = TaskSpaceConfig::default();
        assert!(
            rac_dynamics::task_space_without_coriolis(&model, &mut lean, tip, &bad, v, &cfg)
                .is_err(),
            "{name}: NaN q"
        );
        assert!(
            rac_dynamics::task_space_without_coriolis(&model, &mut lean, tip, q, &v[1..], &cfg)
                .is_err(),
            "{name}: short v"
        );
        let after = lean.task_space();
        assert_eq!(after.lambda, before.lambda, "{name}: refused, Λ changed");
        assert_eq!(
            after.jacobian, before.jacobian,
            "{name}: refused, J changed"
        );
    }
}
