//! The README's example compiles and runs (from the repository root).

#[test]
fn readme_example_runs() -> Result<(), Box<dyn std::error::Error>> {
    std::env::set_current_dir(rac_tests::repo_root())?;
    use rac_dynamics::{Data, TaskSpaceConfig, rnea, task_space};
    use rac_kinematics::Model;

    let model = Model::from_urdf_path("models/rv4f.urdf")?;
    let mut data = Data::new(&model);
    let tcp = model.frame_id("tcp")?;
    let (q, v, a) = ([0.1, -0.3, 1.4, 0.2, 0.9, 0.0], [0.0; 6], [0.0; 6]);
    let tau = rnea(&model, &mut data, &q, &v, &a)?.clone();
    let task = task_space(&model, &mut data, tcp, &q, &v, &TaskSpaceConfig::default())?;
    assert!(!task.damped && task.lambda.iter().all(|x| x.is_finite()));
    assert!(tau.iter().all(|t| t.is_finite()));
    // The README must keep showing the two quick-start commands.
    let readme = std::fs::read_to_string("README.md")?;
    assert!(readme.contains("cargo xtask verify") && readme.contains("cargo test --workspace"));
    Ok(())
}
