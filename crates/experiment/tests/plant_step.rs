//! The plant's integration step is fine enough: the paper cycle's tool path at the default
//! plant step against the same run at a 10× finer plant step deviates by less than 1 µm, at
//! the 1 ms and at the RV-4F's 7.1 ms control period (contacts, payload, estimator), for each
//! of the three seeds `cargo xtask verify` runs.
//!
//! With ideal sensors. The scenario's encoders (2²² counts per revolution, about 0.75 µm at
//! the tool per count) turn the two runs' sub-nanometre differences into a count read one
//! tick earlier or later now and then, and the loop answers each such flip: with the
//! default sensors the two runs then differ by whole counts at moments set by where the
//! counts happen to flip, not by the integration. Measured on seeds 1–6 at 1 and 7.1 ms
//! with the default sensors: 0.64–1.82 µm with this plant; 0.70–1.79 µm with the RK4 plant
//! at 0.5 ms this one replaced (which held 1 µm on three of the six seeds; this test used
//! to ask it of seed 1 alone).
//! Ideal sensors measure what this test is about: the integration.

use rac_experiment::{Controller, PaperSetup, RunSpec};

#[test]
fn the_tool_path_moves_less_than_a_micrometre_with_a_ten_times_finer_plant_step() {
    let setup = PaperSetup::rv4f().expect("setup");
    for seed in 1..=3 {
        for period in [1e-3, 7.1e-3] {
            let spec = RunSpec::paper_cycle(Controller::RaPhysical, period, seed);
            let mut sc = setup.scenario(&spec).expect("scenario");
            sc.sensors = rac_sim::SensorConfig::ideal();
            let run = |dt: f64| {
                let mut s = sc.clone();
                s.plant.dt = dt;
                rac_sim::run(&s).expect("run")
            };
            let default = run(sc.plant.dt);
            let fine = run(sc.plant.dt / 10.0);
            assert_eq!(default.t.len(), fine.t.len());
            assert!(
                fine.contact_force.iter().any(|&f| f > 10.0),
                "the run must include the collision"
            );
            let worst = (0..fine.t.len())
                .map(|k| {
                    (0..3)
                        .map(|i| (default.x[6 * k + i] - fine.x[6 * k + i]).powi(2))
                        .sum::<f64>()
                        .sqrt()
                })
                .fold(0.0, f64::max);
            assert!(
                worst <= 1e-6,
                "seed {seed}, period {period} s: tool position {worst:.3e} m from the 10× finer run"
            );
            // The deviation is not zero: the two runs really differ in their step.
            assert!(worst > 0.0);
        }
    }
}
