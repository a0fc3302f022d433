//! `cargo xtask inspect <URDF>`.

use std::path::Path;

use anyhow::Context;
use rac_kinematics::{JointType, Model};

fn fmt_limit(x: f64) -> String {
    if x.is_finite() {
        format!("{x:.4}")
    } else {
        "∞".into()
    }
}

/// Prints the model summary.
pub fn run(urdf: &Path) -> anyhow::Result<()> {
    let model =
        Model::from_urdf_path(urdf).with_context(|| format!("loading {}", urdf.display()))?;
    println!(
        "robot `{}`: {} moving joints, {} frames",
        model.name(),
        model.nv(),
        model.frames().len()
    );
    println!(
        "\n{:<4} {:<24} {:<11} {:<9} {:>10} {:>10} {:>9} {:>9} {:>8} {:>9}",
        "#", "joint", "type", "parent", "lower", "upper", "vel", "effort", "armat.", "body kg"
    );
    for (i, j) in model.joints().iter().enumerate() {
        let kind = match j.kind {
            JointType::Revolute => "revolute",
            JointType::Continuous => "continuous",
            JointType::Prismatic => "prismatic",
        };
        let parent = j.parent.map_or("base".to_string(), |p| format!("#{}", p.0));
        println!(
            "{:<4} {:<24} {:<11} {:<9} {:>10} {:>10} {:>9} {:>9} {:>8.4} {:>9.4}{}",
            i,
            j.name,
            kind,
            parent,
            fmt_limit(j.limits.lower),
            fmt_limit(j.limits.upper),
            fmt_limit(j.limits.velocity),
            fmt_limit(j.limits.effort),
            j.armature,
            model.body_inertia(rac_kinematics::JointId(i)).mass,
            if j.mimic.is_some() {
                "  (mimic, independent)"
            } else {
                ""
            }
        );
    }
    println!(
        "\nmoving mass {:.4} kg, base {:.4} kg, total {:.4} kg",
        model.moving_mass(),
        model.base_inertia().mass,
        model.total_mass()
    );
    println!("\nframes:");
    for f in model.frames() {
        let on = f
            .parent
            .map_or("base".to_string(), |p| model.joints()[p.0].name.clone());
        let t = f.joint_from_frame.translation;
        println!(
            "  {:<28} on {:<24} at [{:.4}, {:.4}, {:.4}]",
            f.name, on, t.x, t.y, t.z
        );
    }
    println!("\n{} collision elements", model.collisions().len());
    Ok(())
}
