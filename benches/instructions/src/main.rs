//! Runs one operation `N` times, for counting its instructions with callgrind, which do not
//! drift with the machine as its timings do (docs/perf.md). Instructions per call are the
//! difference of two runs divided by the difference of their `N`:
//!
//! ```text
//! cd benches/instructions && cargo build --release
//! valgrind --tool=callgrind ./target/release/rac-instructions ../../models/rv4f.urdf 1 plant
//! valgrind --tool=callgrind ./target/release/rac-instructions ../../models/rv4f.urdf 20001 plant
//! ```
//!
//! (`plant`: the 20 000 further steps' share of the second count), or `none` against an
//! operation for the kernels (`aba` against `fk`, since `aba` places the joints first).
//! Operations: `none`, `fk` (FK with every frame), `fkv` (FK and velocities), `jp` (the
//! joints' placements only), `aba` (FK, then ABA on those placements), `crba`, `rnea` (RNEA on
//! the placements left in the workspace), `plant` (one Rosenbrock–W plant step of the
//! configured 1 ms with no external force, from the same moving state every time). The
//! states of the kernels change with the iteration, as in the benches. It prints a sum of
//! results, so that nothing is optimised away.
//!
//! Outside the workspace (its `exclude`), so that the workspace's tests do not build it; it
//! builds the crates from this checkout with the repository's `.cargo/config.toml`.
//!
//! `cycle:CONTROLLER` (`pd`, `ra_paper`, `ra_physical`, `ra_wrench`): `N` runs of the paper's
//! 12 s cycle at 1 ms with that controller, seed 1, as `cargo xtask verify` runs it (the
//! URDF argument is not read: the bundled RV-4F). A whole closed loop runs the controllers'
//! Coriolis sweep, whose VEX-encoded code holds a register-to-register `vmovq` (`c5 79 d6`)
//! valgrind 3.19 does not decode; build for counting it with `RUSTFLAGS="-C
//! target-cpu=x86-64-v2"` (and a `CARGO_TARGET_DIR` of its own, so that the repository's
//! build is left as it is). Plain x86-64-v2 has no FMA: every `mul_add` there is a call into
//! a software `fma`, so FMA-heavy code (the estimators' least squares) counts several times
//! its share of a v3 build's. `-C target-feature=+avx,+fma` on top of v2 counts `pd` and
//! `ra_paper` with the v3 build's arithmetic (742 M instructions a `ra_paper` cycle against
//! v2's 865 M, 2026-12-24), but the physical estimator's one-body sweep has the same `vmovq`
//! there. The instructions of one cycle are the difference of `N` = 2 and `N` = 1.

use rac_dynamics::nalgebra::DVector;
use rac_dynamics::{
    Data, Force, Model, aba_with_external_forces_from_placements, crba,
    rnea_with_external_forces_from_placements,
};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let [_, urdf, n, op] = args.as_slice() else {
        return Err("usage: rac-instructions URDF N OPERATION".into());
    };
    let n: usize = n.parse()?;
    let mut sum = 0.0;
    if let Some(ctl) = op.strip_prefix("cycle:") {
        use rac_experiment::{Controller, PaperSetup, RunSpec};
        let ctl = match ctl {
            "pd" => Controller::PdGravity,
            "ra_paper" => Controller::RaPaper,
            "ra_physical" => Controller::RaPhysical,
            "ra_wrench" => Controller::RaWrench,
            other => return Err(format!("unknown controller `{other}`").into()),
        };
        let setup = PaperSetup::rv4f()?;
        let scenario = setup.scenario(&RunSpec::paper_cycle(ctl, 1e-3, 1))?;
        for _ in 0..n {
            let record = rac_sim::run(&scenario)?;
            sum += record.x.last().copied().unwrap_or(0.0);
        }
        println!("{sum}");
        return Ok(());
    }
    let model = Model::from_urdf_path(urdf)?;
    let mut data = Data::new(&model);
    let nq = model.nq();
    let forces = vec![Force::zero(); nq];
    let zero = vec![0.0; nq];
    let state = |k: usize| -> (Vec<f64>, Vec<f64>) {
        let q = (0..nq).map(|i| 0.1 * ((k + i) % 7) as f64 - 0.3).collect();
        let v = (0..nq).map(|i| 0.05 * ((k + 2 * i) % 5) as f64).collect();
        (q, v)
    };
    if op == "plant" {
        let (q, v) = state(0);
        let cfg = rac_sim::PlantConfig::default();
        let mut plant = rac_sim::Plant::new(&model, &model, &q, cfg)?;
        plant.v.as_mut_slice().copy_from_slice(&v);
        let (q0, v0) = (plant.q.clone(), plant.v.clone());
        let tau = DVector::zeros(nq);
        for _ in 0..n {
            plant.q.copy_from(&q0);
            plant.v.copy_from(&v0);
            plant.step(&tau, &mut |_, _, _, _| false)?;
        }
        sum += plant.q[0];
    } else {
        for k in 0..n {
            let (q, v) = state(k);
            let kin = &mut data.kin;
            match op.as_str() {
                "none" => {}
                "fk" => rac_kinematics::forward_kinematics_unchecked(&model, kin, &q),
                "fkv" => {
                    rac_kinematics::forward_kinematics_unchecked(&model, kin, &q);
                    rac_kinematics::velocities_unchecked(&model, kin, &v);
                }
                "jp" => rac_kinematics::joint_placements_unchecked(&model, kin, &q),
                "aba" => {
                    rac_kinematics::forward_kinematics_unchecked(&model, kin, &q);
                    sum += aba_with_external_forces_from_placements(
                        &model, &mut data, &v, &v, &forces,
                    )?[0];
                }
                "crba" => sum += crba(&model, &mut data, &q)?[(0, 0)],
                "rnea" => {
                    sum += rnea_with_external_forces_from_placements(
                        &model, &mut data, &v, &zero, &forces,
                    )?[0];
                }
                other => return Err(format!("unknown operation `{other}`").into()),
            }
            sum += data.kin.world_from_joint(0).translation.x;
        }
    }
    println!("{sum}");
    Ok(())
}
