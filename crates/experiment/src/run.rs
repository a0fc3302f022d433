//! From a [`RunSpec`] to a scenario, a simulated record and its typed, serialisable result.

use rac_dynamics::TaskSpaceConfig;
use rac_sim::{
    EstimatorChoice, Intruder, PlantConfig, Record, Scenario, SensorConfig, Simulation, Tracking,
    paper_intruder, perturbed,
};
use serde::{Deserialize, Serialize};

use crate::controllers::{Budget, Estimator, convergence_rate, loop_numbers};
use crate::robot::{PaperSetup, TOOL};
use crate::spec::{RunSpec, payload_inertia};
use crate::summary::{Summary, summarise};
use crate::{Error, estimators};

/// The outcome of one run: its spec, the loop numbers its controller got, and the metrics.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunResult {
    /// What was run.
    pub spec: RunSpec,
    /// The sampled-loop number ρ per task axis `[x, y, z, rx, ry, rz]` at the design pose.
    pub rho: [f64; 6],
    /// The error-convergence rate Λ_g per axis (1/s).
    pub lambda_g: [f64; 6],
    /// The metrics.
    pub summary: Summary,
}

impl PaperSetup {
    /// The comparison budget of `spec` (its controller model, period and preset).
    pub fn budget(&self, spec: &RunSpec) -> Result<Budget, Error> {
        let ctl_model = self.controller_model(spec)?;
        self.budget_on(&ctl_model, spec)
    }

    /// The budget of `spec` on its controller model `ctl_model`.
    fn budget_on(
        &self,
        ctl_model: &rac_kinematics::Model,
        spec: &RunSpec,
    ) -> Result<Budget, Error> {
        let tcp = ctl_model.frame_id(TOOL)?;
        Budget::tuned(
            ctl_model,
            tcp,
            &self.cycle.q0,
            spec.period,
            spec.preset,
            spec.tuning,
        )
    }

    /// The controller's model of `spec`: the true robot perturbed with its seed.
    pub fn controller_model(&self, spec: &RunSpec) -> Result<rac_kinematics::Model, Error> {
        Ok(perturbed(
            &self.truth,
            &spec.uncertainty.into(),
            spec.seed.wrapping_mul(7919),
        )?)
    }

    /// The simulator scenario of `spec`.
    pub fn scenario(&self, spec: &RunSpec) -> Result<Scenario, Error> {
        Ok(self.scenario_and_budget(spec)?.0)
    }

    /// The scenario of `spec` and the budget its law came from (built once).
    fn scenario_and_budget(&self, spec: &RunSpec) -> Result<(Scenario, Budget), Error> {
        spec.validate()?;
        let ctl_model = self.controller_model(spec)?;
        let tcp = ctl_model.frame_id(TOOL)?;
        let budget = self.budget_on(&ctl_model, spec)?;
        let law = budget.law(spec.controller);
        let estimator = match spec.controller.estimator() {
            Estimator::None => EstimatorChoice::None,
            Estimator::Paper => EstimatorChoice::Paper(Box::new(estimators::paper(
                &ctl_model,
                tcp,
                &self.cycle.q0,
                spec.period,
            )?)),
            Estimator::PhysicalPayload => {
                EstimatorChoice::Physical(Box::new(estimators::payload(tcp, spec.period)))
            }
            Estimator::PhysicalWrench => EstimatorChoice::Physical(Box::new(
                estimators::payload_with_wrench(tcp, spec.period),
            )),
        };
        let intruder: Option<Intruder> = match spec.collision {
            Some(c) => {
                let at = self.cycle.path.sample(c.t_hit).pose.translation;
                Some(paper_intruder(&self.truth, TOOL, &at, c.t_hit, c.overlap)?)
            }
            None => None,
        };
        let base = SensorConfig::default();
        let sensors = SensorConfig {
            torque_noise: base.torque_noise * spec.noise,
            force_noise: base.force_noise * spec.noise,
            counts_per_rev: base.counts_per_rev / spec.noise.max(1e-3),
            ..base
        };
        let mut scenario = Scenario {
            truth: self.truth.clone(),
            tip: TOOL.into(),
            controller_model: ctl_model,
            tracking: Tracking::Tool {
                path: self.cycle.path.clone(),
                law,
                state: spec.preset.state(spec.period),
            },
            task: TaskSpaceConfig::default(),
            torque_limits: spec.torque_limits,
            estimator,
            q0: self.cycle.q0.clone(),
            payload: self.payload(spec.payload),
            intruder,
            plant: PlantConfig::default(),
            sensors,
            control_period: spec.period,
            duration: spec.duration,
            seed: spec.seed,
            faults: spec.faults.clone(),
            joint_reference: None,
        };
        scenario.joint_reference = Some(self.joint_reference(&scenario)?);
        Ok((scenario, budget))
    }

    /// The scenario's payload of `mass` kg (none for 0): picked and released on the cycle.
    fn payload(&self, mass: f64) -> Option<(rac_kinematics::Inertia, f64, f64)> {
        (mass > 0.0).then(|| (payload_inertia(mass), self.cycle.pick, self.cycle.release))
    }

    /// The runs of `spec` with each of `payloads` (kg, 0 for none) in its place, as
    /// simulations that share the part of the cycle before the pick: nothing in a run
    /// depends on its payload until then (`RunSpec::payload` enters only the scenario's
    /// payload), so the first run is simulated up to the last tick before the pick and the
    /// others are forks of it there ([`Simulation::fork_with_payload`], bit for bit their
    /// runs from the start). Returns each run's spec and simulation in `payloads`' order,
    /// the first stepped as far as the fork; nothing here runs in parallel. With one payload
    /// (or a run that ends before the pick) it is the plain simulation of the spec.
    pub fn payload_simulations(
        &self,
        spec: &RunSpec,
        payloads: &[f64],
    ) -> Result<Vec<(RunSpec, Simulation)>, Error> {
        let specs: Vec<RunSpec> = payloads
            .iter()
            .map(|&payload| RunSpec {
                payload,
                ..spec.clone()
            })
            .collect();
        for s in &specs {
            s.validate()?;
        }
        let Some(first) = specs.first() else {
            return Ok(Vec::new());
        };
        let mut sim = Simulation::new(&self.scenario(first)?)?;
        let period = first.period;
        while !sim.is_done() && (sim.tick() as f64 * period) < self.cycle.pick {
            sim.step()?;
        }
        let mut out = Vec::with_capacity(specs.len());
        for s in &specs[1..] {
            out.push((s.clone(), sim.fork_with_payload(self.payload(s.payload))?));
        }
        out.insert(0, (first.clone(), sim));
        Ok(out)
    }

    /// Runs `spec` and keeps its record.
    pub fn run_with_record(&self, spec: &RunSpec) -> Result<(RunResult, Record), Error> {
        let (sc, budget) = self.scenario_and_budget(spec)?;
        let rec = rac_sim::run(&sc)?;
        Ok((self.result_with(spec, &rec, &budget), rec))
    }

    /// Runs `spec`.
    pub fn run(&self, spec: &RunSpec) -> Result<RunResult, Error> {
        Ok(self.run_with_record(spec)?.0)
    }

    /// The result of `spec` from its record.
    pub fn result(&self, spec: &RunSpec, rec: &Record) -> Result<RunResult, Error> {
        Ok(self.result_with(spec, rec, &self.budget(spec)?))
    }

    fn result_with(&self, spec: &RunSpec, rec: &Record, budget: &Budget) -> RunResult {
        let law = budget.law(spec.controller);
        RunResult {
            spec: spec.clone(),
            rho: loop_numbers(&law, &budget.lambda_diag, spec.period).into(),
            lambda_g: convergence_rate(&law).into(),
            summary: summarise(rec, &self.efforts(), spec.collision.map(|c| c.t_hit)),
        }
    }
}

/// Runs `spec` on the bundled RV-4F ([`PaperSetup::rv4f`] then [`PaperSetup::run`]).
pub fn run(spec: &RunSpec) -> Result<RunResult, Error> {
    PaperSetup::rv4f()?.run(spec)
}
