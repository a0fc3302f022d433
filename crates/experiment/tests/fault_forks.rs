//! The fault suite's runs forked from the healthy run: each equal, bit for bit, to the same
//! spec run from the start; a fork after a fault has acted refused.

use rac_experiment::faults::{FAULT_RUN_S, suite, suite_simulations};
use rac_experiment::{Controller, Fault, PaperSetup, RunSpec, Simulation};

fn to_end(mut sim: Simulation) -> rac_experiment::Record {
    while !sim.is_done() {
        sim.step().expect("step");
    }
    sim.finish()
}

#[test]
fn every_forked_fault_run_is_the_run_from_the_start_bit_for_bit() {
    let setup = PaperSetup::rv4f().expect("setup");
    // Both periods the suite runs; the physical estimator with its wrench estimate (the
    // most state to carry through a fork: filters, covariance, wrench, observer at 7.1 ms
    // under the discrete design the 7.1 ms runs use).
    for (period, ctl) in [
        (1e-3, Controller::RaWrench),
        (rac_sim::RV4F_CYCLE, Controller::RaWrench),
        (rac_sim::RV4F_CYCLE, Controller::PdGravity),
    ] {
        let base = RunSpec {
            duration: FAULT_RUN_S,
            ..RunSpec::paper_cycle(ctl, period, 1)
        };
        let cases = suite(period);
        let (healthy, forks) = suite_simulations(&setup, &base, &cases).expect("forks");
        // The healthy run was stepped to the last fork: past the faults at 3 s.
        assert!(healthy.time() >= 2.9, "stepped to {} s", healthy.time());
        assert_eq!(forks.len(), cases.len());
        let healthy = to_end(healthy);
        let alone = rac_sim::run(&setup.scenario(&base).expect("scenario")).expect("healthy");
        assert!(
            healthy.same_bits(&alone),
            "{ctl:?} {period}: the healthy run"
        );
        for (case, fork) in cases.iter().zip(forks) {
            if case.collision.is_none() {
                assert!(
                    fork.tick() > 0,
                    "{}: a fault-only case starts as a fork",
                    case.name
                );
            }
            let forked = to_end(fork);
            let spec = case.spec(&base);
            let alone = rac_sim::run(&setup.scenario(&spec).expect("scenario")).expect("run");
            assert!(
                forked.same_bits(&alone),
                "{ctl:?} at {period} s: {} forked differs from its run",
                case.name
            );
            // The fault changed the run (the comparison is not of two healthy runs).
            assert!(
                !forked.same_bits(&healthy),
                "{ctl:?} at {period} s: {} left no trace",
                case.name
            );
        }
    }
}

#[test]
fn a_fork_after_a_fault_acted_is_refused_and_changes_nothing() {
    let setup = PaperSetup::rv4f().expect("setup");
    let spec = RunSpec {
        duration: 1.0,
        faults: vec![Fault::MissedTick { at: 0.2 }],
        collision: None,
        ..RunSpec::paper_cycle(Controller::PdGravity, 1e-3, 1)
    };
    let mut sim = Simulation::new(&setup.scenario(&spec).expect("scenario")).expect("sim");
    while sim.time() < 0.1 {
        sim.step().expect("step");
    }
    // Before the scenario's own fault: a fork may replace it.
    let fork = sim
        .fork_with_faults(&[Fault::PayloadDrop { at: 0.5 }])
        .expect("a fork before every fault");
    assert_eq!(fork.tick(), sim.tick());
    assert_eq!(fork.scenario().faults, vec![Fault::PayloadDrop { at: 0.5 }]);
    while sim.time() < 0.3 {
        sim.step().expect("step");
    }
    let (tick, rows) = (sim.tick(), sim.record().len());
    // Its own fault acted at 0.2 s: no fork, not even one without faults.
    let err = sim.fork_with_faults(&[]).expect_err("too late");
    assert!(err.to_string().contains("acted already"), "{err}");
    // An invalid fault is refused.
    let err = sim
        .fork_with_faults(&[Fault::TorqueNan { at: 0.9, joint: 6 }])
        .expect_err("joint 6 of six");
    assert!(err.to_string().contains("joint 6"), "{err}");
    assert_eq!((sim.tick(), sim.record().len()), (tick, rows));
    assert_eq!(sim.scenario().faults, spec.faults);
    // The fork, stepped to 0.3 s too, may take a fault that starts later but not one that
    // would have acted at a tick it has simulated.
    let mut fork = fork;
    while fork.time() < 0.3 {
        fork.step().expect("step");
    }
    assert!(
        fork.fork_with_faults(&[Fault::PayloadDrop { at: 0.5 }])
            .is_ok()
    );
    let err = fork
        .fork_with_faults(&[Fault::TorqueNan { at: 0.1, joint: 0 }])
        .expect_err("too late");
    assert!(err.to_string().contains("acted already"), "{err}");
}

#[test]
fn a_fork_in_contact_continues_the_run_bit_for_bit() {
    // Forked at 4.3 s, inside the collision (parry's scratch is fresh in the fork: EPA and
    // GJK reset theirs at every query), with a torque spike at 4.5 s.
    let setup = PaperSetup::rv4f().expect("setup");
    let base = RunSpec {
        duration: 5.0,
        ..RunSpec::paper_cycle(Controller::RaPhysical, 1e-3, 1)
    };
    let spike = [Fault::TorqueSpike {
        at: 4.5,
        joint: 1,
        value: 600.0,
    }];
    let mut sim = Simulation::new(&setup.scenario(&base).expect("scenario")).expect("sim");
    while sim.time() < 4.3 {
        sim.step().expect("step");
    }
    let touching = |r: &rac_experiment::Record| {
        r.contact_force
            .iter()
            .zip(&r.t)
            .filter(|(f, t)| **f > 0.0 && **t <= 4.3)
            .count()
    };
    assert!(touching(sim.record()) > 50, "forked in contact");
    let forked = to_end(sim.fork_with_faults(&spike).expect("fork"));
    let alone = rac_sim::run(
        &setup
            .scenario(&RunSpec {
                faults: spike.to_vec(),
                ..base.clone()
            })
            .expect("scenario"),
    )
    .expect("run");
    assert!(forked.same_bits(&alone), "the fork in contact differs");
    assert!(!forked.same_bits(&to_end(sim)), "the spike left a trace");
}
