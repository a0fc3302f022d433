//! Runs with and without the payload forked at the pick: each equal, bit for bit, to the
//! same spec run from the start; a fork once a pick was reached refused.

use rac_experiment::{Controller, PAYLOAD_KG, PaperSetup, RunSpec, Simulation, payload_inertia};

fn to_end(mut sim: Simulation) -> rac_experiment::Record {
    while !sim.is_done() {
        sim.step().expect("step");
    }
    sim.finish()
}

#[test]
fn runs_forked_at_the_pick_are_their_runs_from_the_start_bit_for_bit() {
    let setup = PaperSetup::rv4f().expect("setup");
    // Both periods; the paper estimator (task-space estimates), the physical one with its
    // wrench estimate (filters, covariance, wrench, the 7.1 ms observer), and PD. A second
    // past the pick, and through the collision for one.
    let pick = setup.cycle.pick;
    for (period, ctl, duration) in [
        (1e-3, Controller::RaPaper, pick + 1.0),
        (1e-3, Controller::RaWrench, 4.6),
        (rac_sim::RV4F_CYCLE, Controller::RaWrench, pick + 1.0),
        (rac_sim::RV4F_CYCLE, Controller::PdGravity, pick + 1.0),
    ] {
        let spec = RunSpec {
            duration,
            ..RunSpec::paper_cycle(ctl, period, 2)
        };
        // With the payload first and without it forked, and the other way round.
        for payloads in [[PAYLOAD_KG, 0.0], [0.0, 1.0]] {
            let sims = setup.payload_simulations(&spec, &payloads).expect("forks");
            assert_eq!(sims.len(), 2);
            let fork_tick = sims[1].1.tick();
            assert!(
                fork_tick > 0 && (fork_tick as f64) * period >= pick - period,
                "{ctl:?} {period}: forked at tick {fork_tick}, the pick at {pick} s"
            );
            let mut records = Vec::new();
            for (i, (s, sim)) in sims.into_iter().enumerate() {
                assert_eq!(s.payload, payloads[i]);
                let forked = to_end(sim);
                let alone = rac_sim::run(&setup.scenario(&s).expect("scenario")).expect("run");
                assert!(
                    forked.same_bits(&alone),
                    "{ctl:?} at {period} s, payload {} kg: the fork differs from its run",
                    s.payload
                );
                records.push(forked);
            }
            // The payload changed the run (the comparison is not of two equal runs).
            assert!(
                !records[0].same_bits(&records[1]),
                "{ctl:?} at {period} s: the payload left no trace"
            );
        }
    }
}

#[test]
fn a_fork_once_a_pick_was_reached_is_refused_and_changes_nothing() {
    let setup = PaperSetup::rv4f().expect("setup");
    let pick = setup.cycle.pick;
    let spec = RunSpec {
        duration: pick + 0.5,
        collision: None,
        ..RunSpec::paper_cycle(Controller::PdGravity, 1e-3, 1)
    };
    let loaded = |at: f64| Some((payload_inertia(PAYLOAD_KG), at, at + 5.0));
    let mut sim = Simulation::new(&setup.scenario(&spec).expect("scenario")).expect("sim");
    while sim.time() < pick - 0.1 {
        sim.step().expect("step");
    }
    // Before either pick: allowed, either way.
    assert!(sim.fork_with_payload(None).is_ok());
    assert!(sim.fork_with_payload(loaded(pick)).is_ok());
    // A new payload picked earlier than now, a NaN pick: refused.
    let before = sim.record().clone();
    let tick = sim.tick();
    for bad in [loaded(pick - 0.2), loaded(f64::NAN)] {
        let Err(err) = sim.fork_with_payload(bad) else {
            panic!("a fork past the new payload's pick must be refused")
        };
        assert!(err.to_string().contains("new payload"), "{err}");
    }
    // The run's own pick reached: refused whatever the new payload.
    while sim.time() < pick + 0.1 {
        sim.step().expect("step");
    }
    let Err(err) = sim.fork_with_payload(None) else {
        panic!("a fork past the run's pick must be refused")
    };
    assert!(err.to_string().contains("the run's payload"), "{err}");
    assert!(sim.tick() > tick && sim.record().len() > before.len());
    // Refusals changed nothing: the run goes on as its run from the start.
    let alone = rac_sim::run(&setup.scenario(&spec).expect("scenario")).expect("run");
    assert!(to_end(sim).same_bits(&alone));
}
