//! Property tests (proptest): random mutations of a valid URDF never panic; random finite,
//! huge and non-finite inputs to the algorithms, the controller and the estimators never
//! panic and never give `Ok` with a non-finite value; a rejected estimator sample leaves the
//! state exactly as it was.

use nalgebra::Vector6;
use proptest::prelude::*;
use rac_control::{ControllerConfig, Law, ModelSource, RobustGains, TaskController, TaskReference};
use rac_dynamics::{
    Data, TaskSpaceConfig, aba, coriolis_matrix, crba, gravity, joint_torque_regressor, rnea,
    task_space,
};
use rac_estimation::{PaperEstimator, PaperEstimatorConfig, PhysicalEstimator};
use rac_kinematics::{Model, Se3};
use rac_tests::model_path;

fn rv4f_text() -> String {
    std::fs::read_to_string(model_path("rv4f.urdf")).expect("rv4f.urdf")
}

fn rv4f() -> Model {
    Model::from_urdf_path(model_path("rv4f.urdf")).expect("rv4f")
}

/// A number that is sometimes ordinary, sometimes huge, sometimes not finite.
fn wild() -> impl Strategy<Value = f64> {
    prop_oneof![
        6 => -3.0..3.0f64,
        2 => -1e6..1e6f64,
        1 => prop_oneof![Just(1e300), Just(-1e300), Just(1e160), Just(-1e155)],
        1 => prop_oneof![Just(f64::NAN), Just(f64::INFINITY), Just(f64::NEG_INFINITY)],
    ]
}

fn wild_vec() -> impl Strategy<Value = Vec<f64>> {
    prop_oneof![
        8 => prop::collection::vec(wild(), 6),
        1 => prop::collection::vec(wild(), 0..9),
    ]
}

#[derive(Debug, Clone)]
enum Edit {
    Delete(usize, usize),
    Insert(usize, String),
    Number(usize, String),
    Truncate(usize),
}

fn edit() -> impl Strategy<Value = Edit> {
    let frag = prop_oneof![
        Just("<".to_string()),
        Just(">".to_string()),
        Just("/>".to_string()),
        Just("\"".to_string()),
        Just("<link name=\"x\"/>".to_string()),
        Just("<joint name=\"j\" type=\"revolute\">".to_string()),
        Just("</robot>".to_string()),
        "[a-z0-9 .=-]{1,8}",
    ];
    let num = prop_oneof![
        Just("nan".to_string()),
        Just("inf".to_string()),
        Just("-1e308".to_string()),
        Just("0".to_string()),
        Just("-5".to_string()),
        Just("1e400".to_string()),
    ];
    prop_oneof![
        (any::<usize>(), 1..40usize).prop_map(|(a, n)| Edit::Delete(a, n)),
        (any::<usize>(), frag).prop_map(|(a, s)| Edit::Insert(a, s)),
        (any::<usize>(), num).prop_map(|(a, s)| Edit::Number(a, s)),
        any::<usize>().prop_map(Edit::Truncate),
    ]
}

fn apply(text: &str, e: &Edit) -> String {
    let b = text.as_bytes();
    let at = |a: usize| {
        let mut i = a % (b.len() + 1);
        while !text.is_char_boundary(i) {
            i -= 1;
        }
        i
    };
    match e {
        Edit::Delete(a, n) => {
            let i = at(*a);
            let mut j = (i + n).min(b.len());
            while !text.is_char_boundary(j) {
                j += 1;
            }
            format!("{}{}", &text[..i], &text[j..])
        }
        Edit::Insert(a, s) => {
            let i = at(*a);
            format!("{}{s}{}", &text[..i], &text[i..])
        }
        Edit::Number(a, s) => {
            // Replace the number that starts at or after the position.
            let i = at(*a);
            let Some(off) = text[i..].find(|c: char| c.is_ascii_digit()) else {
                return text.to_string();
            };
            let start = i + off;
            let end = text[start..]
                .find(|c: char| !(c.is_ascii_digit() || c == '.' || c == 'e' || c == '-'))
                .map_or(text.len(), |k| start + k);
            format!("{}{s}{}", &text[..start], &text[end..])
        }
        Edit::Truncate(a) => text[..at(*a)].to_string(),
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn mutated_urdfs_load_or_fail_with_an_error_never_a_panic(edits in prop::collection::vec(edit(), 1..4)) {
        let mut text = rv4f_text();
        for e in &edits {
            text = apply(&text, e);
        }
        if let Ok(m) = Model::from_urdf_str(&text) {
            // A model that loads is usable: its inertias are finite.
            prop_assert!(m.body_inertias().iter().all(|b| b.mass.is_finite()));
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, ..ProptestConfig::default() })]

    #[test]
    fn dynamics_never_panic_and_never_return_ok_with_a_non_finite_value(
        q in wild_vec(), v in wild_vec(), a in wild_vec()
    ) {
        let model = rv4f();
        let mut d = Data::new(&model);
        let tcp = model.frame_id("tcp").expect("tcp");
        let fin = |x: &[f64]| x.iter().all(|y| y.is_finite());
        if let Ok(t) = rnea(&model, &mut d, &q, &v, &a) { prop_assert!(fin(t.as_slice())); }
        if let Ok(t) = aba(&model, &mut d, &q, &v, &a) { prop_assert!(fin(t.as_slice())); }
        if let Ok(m) = crba(&model, &mut d, &q) { prop_assert!(fin(m.as_slice())); }
        if let Ok(c) = coriolis_matrix(&model, &mut d, &q, &v) { prop_assert!(fin(c.as_slice())); }
        if let Ok(g) = gravity(&model, &mut d, &q) { prop_assert!(fin(g.as_slice())); }
        if let Ok(y) = joint_torque_regressor(&model, &mut d, &q, &v, &a) { prop_assert!(fin(y.as_slice())); }
        if let Ok(t) = task_space(&model, &mut d, tcp, &q, &v, &TaskSpaceConfig::default()) {
            prop_assert!(fin(t.lambda.as_slice()) && fin(t.mu.as_slice()) && fin(t.p.as_slice()));
        }
    }

    #[test]
    fn the_controller_never_panics_and_every_torque_it_leaves_is_finite(
        q in wild_vec(), v in wild_vec(), dx in prop::collection::vec(wild(), 6)
    ) {
        let model = rv4f();
        let tcp = model.frame_id("tcp").expect("tcp");
        let gains = RobustGains::suited(&model, tcp, &[0.0, 0.3, 1.5, 0.0, 0.9, 0.0], &Default::default())
            .expect("gains").0;
        let mut c = TaskController::new(&model, tcp, ControllerConfig {
            law: Law::RobustAdaptive(gains),
            task: TaskSpaceConfig::default(),
            torque_limits: true,
            state: Default::default(),
        }).expect("controller");
        let pose = Se3::new(nalgebra::Matrix3::identity(), nalgebra::Vector3::new(dx[0], dx[1], dx[2]));
        let mut reference = TaskReference::hold(pose);
        reference.twist = Vector6::from_fn(|k, _| dx[k] * 0.1);
        let r = c.step(&q, &v, &reference, ModelSource::Nominal).cloned();
        prop_assert!(c.torque().iter().all(|x| x.is_finite()), "{r:?}: {:?}", c.torque());
        if r.is_err() {
            prop_assert!(c.diagnostics().safe_output);
        }
    }

    #[test]
    fn a_rejected_estimator_sample_leaves_the_state_exactly_as_it_was(
        samples in prop::collection::vec((wild_vec(), wild_vec(), wild_vec()), 1..12)
    ) {
        let model = rv4f();
        let tcp = model.frame_id("tcp").expect("tcp");
        let mut est = PhysicalEstimator::new(&model, &rac_experiment::estimators::payload(tcp, 1e-3))
            .expect("estimator");
        let nominal = rac_dynamics::TaskSpaceModel {
            lambda: nalgebra::Matrix6::identity() * 5.0,
            mu: nalgebra::Matrix6::zeros(),
            p: Vector6::zeros(),
        };
        let mut paper = PaperEstimator::new(&PaperEstimatorConfig::around(&nominal, 1e-3, 10.0, 50.0))
            .expect("paper");
        for (q, v, tau) in &samples {
            let before = est.parameters().clone();
            let pred = est.a_priori_torque().clone();
            match est.update(q, v, tau) {
                Ok(s) if s.update.rejected => {
                    prop_assert_eq!(est.parameters(), &before);
                    prop_assert_eq!(est.a_priori_torque(), &pred);
                }
                Ok(_) | Err(_) => {}
            }
            prop_assert!(est.parameters().iter().all(|x| x.is_finite()));
            prop_assert!(est.bodies().iter().all(|b| b.mass.is_finite() && b.mass >= 0.0));
            if q.len() == 6 && v.len() == 6 {
                let xd = Vector6::from_column_slice(q);
                let f = Vector6::from_column_slice(v);
                let before = paper.parameters().clone();
                let level = paper.excitation().level();
                let s = paper.update(&xd, &f);
                if s.update.rejected {
                    prop_assert_eq!(paper.parameters(), &before);
                    prop_assert_eq!(paper.excitation().level(), level);
                }
                prop_assert!(paper.parameters().iter().all(|x| x.is_finite()));
                let level = paper.excitation().level();
                prop_assert!(level.is_finite() && level >= 0.0, "excitation {}", level);
            }
        }
    }
}

/// A per-axis regressor entry: often an exact zero (a resting axis), else ordinary.
fn per_axis_entry() -> impl Strategy<Value = f64> {
    prop_oneof![1 => Just(0.0), 3 => -3.0..3.0f64]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 128, ..ProptestConfig::default() })]

    #[test]
    fn the_block_diagonal_excitation_monitor_is_the_general_one_up_to_rounding(
        samples in prop::collection::vec(prop::collection::vec(per_axis_entry(), 18), 1..80),
        window in 0.01..2.0f64,
    ) {
        let mut general = rac_estimation::ExcitationMonitor::new(18, window, 1e-3).expect("monitor");
        let mut blocks =
            rac_estimation::ExcitationMonitor::block_diagonal(18, 6, window, 1e-3).expect("monitor");
        for g in &samples {
            general.update_per_block(g, 6);
            blocks.update_per_block(g, 6);
            // The same algorithm summed in another order: the levels differ by rounding
            // relative to W's scale (the shift of the power iteration), not to λ_min, which
            // may be zero.
            let w = general.information();
            let scale = w.abs().max() * 18.0;
            prop_assert!(
                (general.level() - blocks.level()).abs() <= 1e-12 * scale.max(f64::MIN_POSITIVE),
                "levels {} and {} (scale {})", general.level(), blocks.level(), scale
            );
            prop_assert!((&w - blocks.information()).abs().max() <= 1e-14 * scale);
            prop_assert!(blocks.level().is_finite() && blocks.level() >= 0.0);
        }
    }
}
