//! The law in a finely integrated continuous-time loop on the exact model (RK4, control
//! evaluated at every stage): Eq. 17's Lyapunov decrease, convergence, the boundary layer under
//! a bounded disturbance, and the safe behaviour on bad input.

use nalgebra::{DVector, Vector3, Vector6};
use rac_control::{
    ControllerConfig, FeedbackGain, Law, ModelSource, RobustGains, TaskController, TaskReference,
};
use rac_dynamics::{Data, TaskSpaceConfig, aba, gravity};
use rac_kinematics::{Data as KinData, Model, Se3, forward_kinematics, frame_jacobian};

fn rv4f() -> Model {
    Model::from_urdf_path(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../models/rv4f.urdf"
    ))
    .expect("rv4f")
}

const Q0: [f64; 6] = [0.0, 0.3, 1.5, 0.0, 0.9, 0.0];

/// Gains with `K = ω_K Λ` and a boundary layer scaled by the task inertia at `Q0`, so the
/// robust term's linear gain inside the layer is `ω_r` on every axis (an unscaled Φ would make
/// the light rotational axes stiff: thousands of 1/s).
fn gains(model: &Model, delta: [f64; 2], omega_k: f64, omega_r: f64) -> RobustGains {
    let mut d = Data::new(model);
    let tcp = model.frame_id("tcp").expect("tcp");
    let t = rac_dynamics::task_space(
        model,
        &mut d,
        tcp,
        &Q0,
        &[0.0; 6],
        &TaskSpaceConfig::default(),
    )
    .expect("task");
    let (beta, eta) = (1.2, 0.01);
    let delta = Vector6::from_fn(|k, _| delta[usize::from(k >= 3)]);
    let phi = Vector6::from_fn(|k, _| beta * (delta[k] + eta) / (omega_r * t.lambda[(k, k)]));
    RobustGains {
        lambda_g: Vector6::from_element(5.0),
        k: FeedbackGain::InertiaShaped { omega: omega_k },
        beta,
        delta,
        eta,
        phi,
    }
}

fn controller(model: &Model, law: Law) -> TaskController {
    let tcp = model.frame_id("tcp").expect("tcp");
    TaskController::new(
        model,
        tcp,
        ControllerConfig {
            law,
            task: TaskSpaceConfig::default(),
            torque_limits: false,
            state: Default::default(),
        },
    )
    .expect("controller")
}

fn tip_pose(model: &Model, q: &[f64]) -> Se3 {
    let mut kin = KinData::new(model);
    forward_kinematics(model, &mut kin, q).expect("fk");
    *kin.world_from_frame(model.frame_id("tcp").expect("tcp"))
}

/// Task-space disturbance force at the tcp as joint torques `Jᵀ d`.
fn disturbance_torque(model: &Model, q: &[f64], d: &Vector6<f64>) -> DVector<f64> {
    let mut kin = KinData::new(model);
    forward_kinematics(model, &mut kin, q).expect("fk");
    let mut j = nalgebra::Matrix6xX::zeros(6);
    frame_jacobian(model, &kin, model.frame_id("tcp").expect("tcp"), &mut j).expect("J");
    j.transpose() * d
}

/// Integrates the closed loop; calls `record(t, diagnostics)` after each step.
#[allow(clippy::too_many_arguments)]
fn simulate(
    model: &Model,
    ctl: &mut TaskController,
    reference: &TaskReference,
    q0: &[f64],
    dt: f64,
    duration: f64,
    d: Vector6<f64>,
    mut record: impl FnMut(f64, &rac_control::Diagnostics),
) -> Vec<f64> {
    let mut plant = Data::new(model);
    let (mut q, mut v) = (DVector::from_column_slice(q0), DVector::zeros(6));
    let mut f = |q: &DVector<f64>, v: &DVector<f64>, ctl: &mut TaskController| -> DVector<f64> {
        let tau = ctl
            .step(q.as_slice(), v.as_slice(), reference, ModelSource::Nominal)
            .expect("step")
            .clone();
        let tau = tau + disturbance_torque(model, q.as_slice(), &d);
        aba(
            model,
            &mut plant,
            q.as_slice(),
            v.as_slice(),
            tau.as_slice(),
        )
        .expect("aba")
        .clone()
    };
    let steps = (duration / dt).round() as usize;
    for k in 0..steps {
        let a1 = f(&q, &v, ctl);
        let k1 = (v.clone(), a1);
        let a2 = f(&(&q + &k1.0 * (dt / 2.0)), &(&v + &k1.1 * (dt / 2.0)), ctl);
        let k2 = (&v + &k1.1 * (dt / 2.0), a2);
        let a3 = f(&(&q + &k2.0 * (dt / 2.0)), &(&v + &k2.1 * (dt / 2.0)), ctl);
        let k3 = (&v + &k2.1 * (dt / 2.0), a3);
        let a4 = f(&(&q + &k3.0 * dt), &(&v + &k3.1 * dt), ctl);
        let k4 = (&v + &k3.1 * dt, a4);
        q += (&k1.0 + &k2.0 * 2.0 + &k3.0 * 2.0 + &k4.0) * (dt / 6.0);
        v += (&k1.1 + &k2.1 * 2.0 + &k3.1 * 2.0 + &k4.1) * (dt / 6.0);
        ctl.step(q.as_slice(), v.as_slice(), reference, ModelSource::Nominal)
            .expect("step");
        record((k + 1) as f64 * dt, ctl.diagnostics());
    }
    q.as_slice().to_vec()
}

#[test]
fn lyapunov_function_decreases_as_eq_17_says_and_the_error_vanishes() {
    let model = rv4f();
    let g = gains(&model, [5.0, 0.5], 20.0, 20.0);
    let mut ctl = controller(&model, Law::RobustAdaptive(g.clone()));
    // Start 2 cm away from the held pose (same orientation).
    let q_start = Q0;
    let mut target = tip_pose(&model, &Q0);
    target.translation += Vector3::new(0.02, -0.01, 0.005);
    let reference = TaskReference::hold(target);
    let dt = 5e-4;
    let mut hist: Vec<(f64, f64, f64)> = Vec::new(); // (t, V, predicted V̇)
    simulate(
        &model,
        &mut ctl,
        &reference,
        &q_start,
        dt,
        3.0,
        Vector6::zeros(),
        |t, d| {
            // Eq. 13 with the exact model: V̇ = −sᵀKs − sᵀF_s2, K = ωΛ so sᵀKs = 2ωV.
            let pred = -2.0 * 20.0 * d.lyapunov - d.s.dot(&d.robust_force);
            hist.push((t, d.lyapunov, pred));
        },
    );
    let v0 = hist[0].1;
    assert!(v0 > 1e-4, "the start must be off the reference (V = {v0})");
    let mut worst = 0.0f64;
    for w in hist.windows(3) {
        let vdot = (w[2].1 - w[0].1) / (2.0 * dt);
        let pred = w[1].2;
        assert!(pred <= 0.0, "V̇ bound must be non-positive");
        worst = worst.max((vdot - pred).abs() / (pred.abs() + 1e-9 * v0));
    }
    // Central differences of a 5e-4 s RK4 trajectory: V̇ matches Eq. 13 within 1 %.
    assert!(
        worst < 1e-2,
        "measured V̇ departs from −sᵀKs − sᵀF_s2 by {worst:e} (relative)"
    );
    let last = hist.last().expect("history");
    assert!(last.1 < 1e-10 * v0, "V did not vanish: {} of {v0}", last.1);
    assert!(
        ctl.diagnostics().e.norm() < 1e-5,
        "final pose error {}",
        ctl.diagnostics().e.norm()
    );
}

#[test]
fn bounded_disturbance_keeps_s_in_the_boundary_layer_but_not_with_pd() {
    let model = rv4f();
    // In-layer robust gain ω_r = 100/s against K = 5Λ: the robust term, not K, must hold s.
    let g = gains(&model, [10.0, 1.0], 5.0, 100.0);
    let phi = g.phi;
    let d = Vector6::new(8.0, -3.0, 4.0, 0.0, 0.0, 0.0); // ‖d‖ = 9.4 ≤ Δ = 10
    let reference = TaskReference::hold(tip_pose(&model, &Q0));
    let worst_s_after = |law: Law| -> Vector6<f64> {
        let mut ctl = controller(&model, law);
        let mut worst = Vector6::zeros();
        simulate(
            &model,
            &mut ctl,
            &reference,
            &Q0,
            5e-4,
            2.0,
            d,
            |t, diag| {
                if t > 1.0 {
                    worst = worst.sup(&diag.s.abs());
                }
            },
        );
        worst
    };
    let ra = worst_s_after(Law::RobustAdaptive(g.clone()));
    assert!(
        (0..6).all(|k| ra[k] < phi[k]),
        "robust adaptive left the boundary layer: {ra} vs {phi}"
    );
    let pd = worst_s_after(Law::TaskPd {
        gains: g,
        gravity_compensation: true,
    });
    assert!(
        (0..6).any(|k| pd[k] > phi[k]),
        "PD stayed in the layer: {pd} vs {phi}"
    );
}

#[test]
fn bad_inputs_give_errors_and_a_safe_torque() {
    let model = rv4f();
    let mut ctl = controller(&model, Law::RobustAdaptive(RobustGains::paper()));
    let reference = TaskReference::hold(tip_pose(&model, &Q0));
    assert!(matches!(
        ctl.step(&Q0[..5], &[0.0; 6], &reference, ModelSource::Nominal),
        Err(rac_control::Error::Dimension { .. })
    ));
    let mut bad = Q0;
    bad[2] = f64::NAN;
    assert!(
        ctl.step(&bad, &[0.0; 6], &reference, ModelSource::Nominal)
            .is_err()
    );
    assert!(ctl.torque().iter().all(|t| *t == 0.0), "NaN q: zero torque");
    let mut v = [0.0; 6];
    v[1] = f64::INFINITY;
    assert!(ctl.step(&Q0, &v, &reference, ModelSource::Nominal).is_err());
    let g = gravity(&model, &mut Data::new(&model), &Q0)
        .expect("g")
        .clone();
    assert!((ctl.torque() - g).norm() < 1e-12, "NaN v: gravity hold");
    // q = 0: wrist and elbow singular. The law degrades (damped) but stays finite.
    let tau = ctl
        .step(&[0.0; 6], &[0.0; 6], &reference, ModelSource::Nominal)
        .expect("singular pose is not an error")
        .clone();
    assert!(ctl.diagnostics().damped && tau.iter().all(|x| x.is_finite()));
    // Invalid gains are rejected at construction.
    let mut g = RobustGains::paper();
    g.beta = 0.5;
    let tcp = model.frame_id("tcp").expect("tcp");
    assert!(
        TaskController::new(
            &model,
            tcp,
            ControllerConfig {
                law: Law::RobustAdaptive(g),
                task: TaskSpaceConfig::default(),
                torque_limits: true,
                state: Default::default(),
            }
        )
        .is_err()
    );
    let _ = Vector3::<f64>::zeros();
}

#[test]
fn torque_limits_are_applied_and_reported() {
    let model = rv4f();
    let tcp = model.frame_id("tcp").expect("tcp");
    let mut ctl = TaskController::new(
        &model,
        tcp,
        ControllerConfig {
            law: Law::RobustAdaptive(RobustGains::paper()),
            task: TaskSpaceConfig::default(),
            torque_limits: true,
            state: Default::default(),
        },
    )
    .expect("ctl");
    // A 60 cm error (s_x = 1.8·0.6 > Φ = 0.9) saturates Table 1's robust term, 1.2·(1269 + 28)
    // = 1556 N, far beyond the RV-4F's actuators.
    let mut far = tip_pose(&model, &Q0);
    far.translation.x += 0.6;
    let tau = ctl
        .step(
            &Q0,
            &[0.3; 6],
            &TaskReference::hold(far),
            ModelSource::Nominal,
        )
        .expect("step")
        .clone();
    let d = ctl.diagnostics();
    assert!(d.torque_saturated != 0 && d.robust_saturated != 0);
    for (t, j) in tau.iter().zip(model.joints()) {
        assert!(t.abs() <= j.limits.effort);
    }
}
