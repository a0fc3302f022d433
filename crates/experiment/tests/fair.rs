//! The fair comparison on a short cycle: equal feedback asserted, the orderings the physics
//! demands asserted, results reproducible and serialisable, bad specs refused.

use rac_experiment::{
    Controller, Error, MonteCarlo, PaperSetup, Preset, RunResult, RunSpec, loop_numbers,
};

/// The first 6 s of the cycle: the pick at 2.25 s, the lift, and the collision at 4.2 s.
fn short(ctl: Controller) -> RunSpec {
    RunSpec {
        duration: 6.0,
        ..RunSpec::paper_cycle(ctl, 1e-3, 2)
    }
}

fn run_all(setup: &PaperSetup, ctls: &[Controller]) -> Vec<RunResult> {
    ctls.iter()
        .map(|c| setup.run(&short(*c)).expect("run"))
        .collect()
}

#[test]
fn every_controller_gets_the_same_loop_number_and_convergence_rate() {
    let setup = PaperSetup::rv4f().expect("setup");
    for preset in [
        Preset::Suited,
        Preset::SuitedPerAxis,
        Preset::Discrete,
        Preset::Continuous,
        Preset::Table1,
    ] {
        for period in [1e-3, 7.1e-3] {
            let spec = RunSpec {
                preset,
                ..RunSpec::paper_cycle(Controller::RaPhysical, period, 3)
            };
            let budget = setup.budget(&spec).expect("budget");
            let rho = budget.rho();
            for ctl in Controller::ALL {
                let law = budget.law(ctl);
                let r = loop_numbers(&law, &budget.lambda_diag, period);
                let lg = rac_experiment::convergence_rate(&law);
                for k in 0..6 {
                    assert!(
                        (r[k] - rho[k]).abs() <= 0.01 * rho[k],
                        "{preset:?} {period} {ctl:?} axis {k}: ρ {} vs {}",
                        r[k],
                        rho[k]
                    );
                    assert!((lg[k] - budget.robust.lambda_g[k]).abs() <= 1e-12 * lg[k]);
                }
            }
            if let (Some(d), Preset::Suited | Preset::SuitedPerAxis) = (&budget.suited, preset) {
                // The suited loop rate is the sampled loop's stability limit over the gain
                // margin of 2, and that limit is a real boundary: the robust adaptive law's
                // axis loop (k_v = (1 + r) ω, k_p = r ω²) is stable at ω, unstable just
                // past the limit.
                assert!((d.loop_rate - d.rate_limit / 2.0).abs() < 1e-9 * d.loop_rate);
                let l = rac_control::sampled::SampledLoop::new(
                    period,
                    rac_control::sampled::VelocityEstimate::Filtered { cutoff_hz: 100.0 },
                    0,
                )
                .expect("loop");
                let r = budget.robust.lambda_g[0] / d.loop_rate;
                let (kv, kp) = rac_control::sampled::SampledLoop::gains(d.loop_rate, r, true);
                assert!(
                    l.spectral_radius(kv, kp) < 0.95,
                    "{period}: stable with margin"
                );
                let (kv, kp) =
                    rac_control::sampled::SampledLoop::gains(1.01 * d.rate_limit, r, true);
                assert!(!l.is_stable(kv, kp), "{period}: unstable past the limit");
            }
        }
    }
}

#[test]
fn with_an_unknown_payload_the_orderings_the_physics_demands_hold() {
    let setup = PaperSetup::rv4f().expect("setup");
    let ctls = [
        Controller::PdGravity,
        Controller::RaNominal,
        Controller::RaPhysical,
        Controller::AdaptiveOnly,
        Controller::RaWrench,
    ];
    let r = run_all(&setup, &ctls);
    let rms: Vec<f64> = r.iter().map(|x| x.summary.rms_mm).collect();
    for x in &r {
        assert!(
            x.summary.diverged_s.is_none(),
            "{:?} diverged",
            x.spec.controller
        );
        assert_eq!(x.summary.ticks, 6000);
        assert_eq!(x.rho, r[0].rho, "equal feedback in the results too");
    }
    // Estimating the payload the controller is not told about beats ignoring it.
    assert!(
        rms[2] < rms[1],
        "RA physical {} vs RA nominal {} mm",
        rms[2],
        rms[1]
    );
    // The robust term at the same linear budget: inside its boundary layer it is a linear
    // gain that the budget already counts, so with the suited layer it changes the RMS by
    // less than 1 % (the two differed in the 7th digit here; `cargo xtask verify` reports
    // the claim "the robust term adds accuracy beyond adaptation" as not holding). An
    // ordering of two numbers that equal to 7 digits would test the rounding, not the law.
    assert!(
        (rms[2] - rms[3]).abs() < 0.01 * rms[3],
        "RA physical {} vs adaptation only {} mm",
        rms[2],
        rms[3]
    );
    // And the paper's law beats PD at equal feedback.
    assert!(
        rms[2] < rms[0],
        "RA physical {} vs PD {} mm",
        rms[2],
        rms[0]
    );
    // The collision is in the window and every run saw it.
    assert!(r.iter().all(|x| x.summary.contact_n > 1.0));
    // The contact deflects every controller the most (force over the budget's stiffness):
    // without the contact ticks the RMS is lower, and there the paper's law leads PD by far.
    for x in &r {
        assert!(
            x.summary.rms_free_mm < x.summary.rms_mm,
            "{:?}: {} vs {} mm",
            x.spec.controller,
            x.summary.rms_free_mm,
            x.summary.rms_mm
        );
    }
    assert!(
        r[2].summary.rms_free_mm < 0.75 * r[0].summary.rms_free_mm,
        "RA physical {} vs PD {} mm without contact",
        r[2].summary.rms_free_mm,
        r[0].summary.rms_free_mm
    );
    // The wrench estimate takes over the contact force the budget's stiffness would
    // otherwise answer by deflection: the peak in the collision window falls to a fraction.
    assert!(
        r[4].summary.peak_after_mm < 0.5 * r[2].summary.peak_after_mm,
        "RA + wrench {} vs RA physical {} mm peak after the hit",
        r[4].summary.peak_after_mm,
        r[2].summary.peak_after_mm
    );
    assert!(
        r[4].summary.rms_mm < r[2].summary.rms_mm,
        "RA + wrench {} vs RA physical {} mm",
        r[4].summary.rms_mm,
        r[2].summary.rms_mm
    );
}

#[test]
fn a_result_is_reproducible_bit_for_bit_and_round_trips_through_json() {
    let setup = PaperSetup::rv4f().expect("setup");
    let spec = RunSpec {
        duration: 1.0,
        ..short(Controller::RaPaper)
    };
    let a = setup.run(&spec).expect("a");
    let b = rac_experiment::run(&spec).expect("b (fresh set-up)");
    assert_eq!(a, b);
    // serde_json's `float_roundtrip` (workspace feature): every f64 comes back bit for bit.
    let json = serde_json::to_string(&a).expect("to json");
    let back: RunResult = serde_json::from_str(&json).expect("from json");
    assert_eq!(back, a);
    assert_eq!(back.summary.rms_mm.to_bits(), a.summary.rms_mm.to_bits());
}

#[test]
fn bad_specs_are_refused_with_the_field_named() {
    let setup = PaperSetup::rv4f().expect("setup");
    for (spec, field) in [
        (
            RunSpec {
                period: 0.0,
                ..short(Controller::PdGravity)
            },
            "period",
        ),
        (
            RunSpec {
                period: f64::NAN,
                ..short(Controller::PdGravity)
            },
            "period",
        ),
        (
            RunSpec {
                duration: -1.0,
                ..short(Controller::PdGravity)
            },
            "duration",
        ),
        (
            RunSpec {
                payload: 9.0,
                ..short(Controller::PdGravity)
            },
            "payload",
        ),
        (
            RunSpec {
                noise: f64::INFINITY,
                ..short(Controller::PdGravity)
            },
            "noise",
        ),
    ] {
        match setup.run(&spec) {
            Err(Error::Spec(msg)) => assert!(msg.contains(field), "{msg}"),
            other => panic!("{field}: expected a spec error, got {other:?}"),
        }
    }
}

#[test]
fn the_monte_carlo_sampler_is_seeded_and_pairs_controllers_on_each_draw() {
    let mc = MonteCarlo::default();
    let ctls = [Controller::RaPhysical, Controller::PdGravity];
    let a = mc.sample(10, 4, &ctls);
    assert_eq!(a, mc.sample(10, 4, &ctls));
    assert_ne!(a, mc.sample(10, 5, &ctls));
    assert_eq!(a.len(), 20);
    for pair in a.chunks(2) {
        assert_eq!(pair[0], pair[1].with_controller(Controller::RaPhysical));
        assert!((0.0..=4.0).contains(&pair[0].payload));
        pair[0].validate().expect("every draw is a valid spec");
    }
}

#[test]
fn the_embedded_rv4f_is_the_bundled_file() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/rv4f.urdf");
    let from_file = rac_experiment::Model::from_urdf_path(path).expect("file");
    let embedded = rac_experiment::rv4f().expect("embedded");
    assert_eq!(from_file.joint_names(), embedded.joint_names());
    for (a, b) in from_file.joints().iter().zip(embedded.joints()) {
        assert_eq!(
            a.armature, b.armature,
            "the sidecar is applied to the embedded model"
        );
        assert!(a.armature > 0.0);
    }
}

#[test]
fn the_coupled_boundary_layer_keeps_every_in_layer_mode_at_the_robust_rate() {
    let setup = PaperSetup::rv4f().expect("setup");
    let spec = RunSpec::paper_cycle(Controller::RaPhysical, 1e-3, 1);
    let coupled = setup.budget(&spec).expect("coupled");
    let per_axis = setup
        .budget(&RunSpec {
            preset: Preset::SuitedPerAxis,
            ..spec
        })
        .expect("per axis");
    let (p, c) = (per_axis.suited.expect("p"), coupled.suited.expect("c"));
    let omega_r = p.loop_rate / 2.0;
    // The RV-4F flange couples x with ry: the per-axis layer puts a mode far past ω_r ...
    assert!(p.robust_rate > 10.0 * omega_r, "{}", p.robust_rate);
    assert!(
        p.coupling[0] > 5.0 && p.coupling[4] > 5.0,
        "{:?}",
        p.coupling
    );
    // ... the coupled one exactly at it.
    assert!(
        (c.robust_rate - omega_r).abs() < 1e-9 * omega_r,
        "{}",
        c.robust_rate
    );
}

#[test]
fn the_recorded_orientation_does_not_flip_where_the_tool_pitch_crosses_pi() {
    // The cycle's start pose puts the tool pitch 0.5° past π, so the principal log's axis
    // flips as soon as the tool's orientation error crosses it — at 7.1 ms PD's reaches a
    // few degrees. The record's rotation vectors are continuous along the reference, so they stay
    // as close as the orientation error says and Eq. 30's series has no jump.
    let setup = PaperSetup::rv4f().expect("setup");
    let spec = RunSpec::paper_cycle(Controller::PdGravity, 7.1e-3, 1);
    let (result, rec) = setup.run_with_record(&spec).expect("run");
    assert!(
        result.summary.max_deg > 1.0,
        "the test needs orientation errors well past the 0.5° to the cut"
    );
    let angle = |r: &[f64]| (r[3] * r[3] + r[4] * r[4] + r[5] * r[5]).sqrt();
    let first = angle(&rec.x_ref[0..6]);
    assert!(
        (first - std::f64::consts::PI).abs() < 0.05,
        "near π: {first}"
    );
    for k in 0..rec.len() {
        let (r, x) = (&rec.x_ref[6 * k..6 * k + 6], &rec.x[6 * k..6 * k + 6]);
        let d = ((r[3] - x[3]).powi(2) + (r[4] - x[4]).powi(2) + (r[5] - x[5]).powi(2)).sqrt();
        let err = rec.rot_err_deg[k].to_radians();
        assert!(
            d <= 2.0 * err + 1e-3,
            "row {k}: rotation vectors {d} rad apart for a {err} rad error"
        );
    }
    let series = rac_experiment::metrics::relative_error_series(
        &rec.x_ref,
        &rec.x,
        6,
        rac_experiment::FLOOR,
    );
    let jump = series
        .windows(2)
        .map(|w| (w[1] - w[0]).abs())
        .fold(0.0, f64::max);
    assert!(jump < 20.0, "Eq. 30 series jumps by {jump} % between ticks");
}

#[test]
fn tuning_stays_below_the_budget_and_is_refused_where_it_cannot_apply() {
    let setup = PaperSetup::rv4f().expect("setup");
    let base = RunSpec::paper_cycle(Controller::PdGravity, 1e-3, 1);
    let full = setup
        .budget(&base)
        .expect("budget")
        .suited
        .expect("derived");
    let half = RunSpec {
        tuning: Some(rac_experiment::Tuning {
            loop_scale: 0.5,
            convergence_ratio: 0.25,
        }),
        ..base.clone()
    };
    let tuned = PaperSetup::rv4f()
        .and_then(|s| {
            let m = s.controller_model(&half)?;
            let tcp = m.frame_id(rac_experiment::TOOL)?;
            rac_experiment::Budget::tuned(&m, tcp, &s.cycle.q0, 1e-3, half.preset, half.tuning)
        })
        .expect("tuned budget");
    let d = tuned.suited.expect("derived");
    // Half the loop rate of the budget at its own (smaller) ratio's limit, and the ratio asked.
    assert!((d.loop_rate - 0.5 * d.rate_limit / 2.0).abs() < 1e-9 * d.loop_rate);
    assert!((tuned.robust.lambda_g[0] / d.loop_rate - 0.25).abs() < 1e-12);
    assert!(d.loop_rate < full.loop_rate);
    let r = setup.run(&half).expect("a tuned run");
    assert!(r.summary.rms_mm.is_finite());
    for (tuning, preset) in [
        ((1.5, 0.5), rac_experiment::Preset::Suited),
        ((0.5, 0.0), rac_experiment::Preset::Suited),
        ((0.5, 0.5), rac_experiment::Preset::Table1),
    ] {
        let spec = RunSpec {
            preset,
            tuning: Some(rac_experiment::Tuning {
                loop_scale: tuning.0,
                convergence_ratio: tuning.1,
            }),
            ..base.clone()
        };
        assert!(spec.validate().is_err(), "{tuning:?} {preset:?}");
        assert!(setup.run(&spec).is_err());
    }
}

/// The set-up's runs share one joint reference per period and duration (the IK of the
/// cycle's path is solved once), and a run with it records what a run that solves the IK
/// itself records.
#[test]
fn runs_of_one_period_and_duration_share_one_joint_reference() {
    let setup = PaperSetup::rv4f().expect("setup");
    let spec = |ctl, seed| RunSpec {
        duration: 0.5,
        ..RunSpec::paper_cycle(ctl, 1e-3, seed)
    };
    let a = setup.scenario(&spec(Controller::RaPaper, 1)).expect("a");
    let b = setup.scenario(&spec(Controller::PdGravity, 2)).expect("b");
    let (ra, rb) = (
        a.joint_reference.as_ref().expect("a's reference"),
        b.joint_reference.as_ref().expect("b's reference"),
    );
    assert!(std::ptr::eq(
        ra.positions().as_ptr(),
        rb.positions().as_ptr()
    ));
    let other = setup
        .scenario(&RunSpec {
            period: 2e-3,
            ..spec(Controller::RaPaper, 1)
        })
        .expect("other period");
    let ro = other.joint_reference.as_ref().expect("its reference");
    assert_eq!(ro.ticks(), 250);
    assert!(!std::ptr::eq(
        ra.positions().as_ptr(),
        ro.positions().as_ptr()
    ));
    let shared = rac_sim::run(&a).expect("shared");
    let solved = rac_sim::run(&rac_sim::Scenario {
        joint_reference: None,
        ..a.clone()
    })
    .expect("solved");
    assert_eq!(shared.to_csv(), solved.to_csv());
}
