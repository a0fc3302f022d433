//! The plant's integration step is fine enough: the paper cycle's tool path at the default
//! plant step against the same run at a 10× finer step deviates by less than 1 µm, at the
//! 1 ms and at the RV-4F's 7.1 ms control period (contacts, payload, sensors, estimator).

use rac_experiment::{Controller, PaperSetup, RunSpec};

#[test]
fn the_tool_path_moves_less_than_a_micrometre_with_a_ten_times_finer_plant_step() {
    let setup = PaperSetup::rv4f().expect("setup");
    for (period, ideal) in [(1e-3, false), (7.1e-3, false), (1e-3, true), (7.1e-3, true)] {
        let spec = RunSpec::paper_cycle(Controller::RaPhysical, period, 1);
        let mut sc = setup.scenario(&spec).expect("scenario");
        if ideal {
            sc.sensors = rac_sim::SensorConfig::ideal();
        }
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
            "period {period} s (ideal sensors: {ideal}): tool position {worst:.3e} m from the 10× finer run"
        );
        // The deviation is not zero: the two runs really differ in their step.
        assert!(worst > 0.0);
    }
}
