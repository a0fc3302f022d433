//! Tidy checks run inside `cargo test`: the crate layering of `docs/ARCHITECTURE.md` and a `//!` header
//! on every Rust file.

use rac_tests::repo_root;

fn manifest(krate: &str) -> std::path::PathBuf {
    if krate == "xtask" {
        repo_root().join("xtask").join("Cargo.toml")
    } else {
        repo_root().join("crates").join(krate).join("Cargo.toml")
    }
}

fn deps(krate: &str) -> Vec<String> {
    let text = std::fs::read_to_string(manifest(krate)).expect("Cargo.toml");
    let mut out = Vec::new();
    let mut in_deps = false;
    for line in text.lines() {
        let l = line.trim();
        if l.starts_with('[') {
            in_deps = l == "[dependencies]";
            continue;
        }
        if in_deps
            && let Some(name) = l.split(['.', ' ', '=']).next()
            && name.starts_with("rac-")
        {
            out.push(name.to_string());
        }
    }
    out
}

#[test]
fn dependencies_point_one_way() {
    let allowed: [(&str, &[&str]); 7] = [
        ("kinematics", &[]),
        ("dynamics", &["rac-kinematics"]),
        ("estimation", &["rac-kinematics", "rac-dynamics"]),
        ("control", &["rac-kinematics", "rac-dynamics"]),
        (
            "sim",
            &[
                "rac-kinematics",
                "rac-dynamics",
                "rac-estimation",
                "rac-control",
            ],
        ),
        (
            "experiment",
            &[
                "rac-kinematics",
                "rac-dynamics",
                "rac-estimation",
                "rac-control",
                "rac-sim",
            ],
        ),
        (
            "xtask",
            &[
                "rac-kinematics",
                "rac-dynamics",
                "rac-estimation",
                "rac-control",
                "rac-sim",
                "rac-experiment",
            ],
        ),
    ];
    // The parser must see the real dependencies, or this test would pass vacuously.
    assert_eq!(
        deps("sim").len(),
        4,
        "rac-sim's rac dependencies: {:?}",
        deps("sim")
    );
    for (krate, ok) in allowed {
        for d in deps(krate) {
            assert!(
                ok.contains(&d.as_str()),
                "rac-{krate} must not depend on {d} (docs/ARCHITECTURE.md)"
            );
        }
    }
    // Only kinematics knows urdf-rs; only sim knows parry.
    assert!(
        deps("xtask").contains(&"rac-experiment".to_string()),
        "xtask runs the experiments through rac-experiment"
    );
    for krate in [
        "dynamics",
        "estimation",
        "control",
        "sim",
        "experiment",
        "xtask",
    ] {
        let text = std::fs::read_to_string(manifest(krate)).expect("Cargo.toml");
        assert!(
            !text.contains("urdf-rs"),
            "rac-{krate} must not use urdf-rs"
        );
        if krate != "sim" {
            assert!(!text.contains("parry"), "rac-{krate} must not use parry");
        }
    }
    // Nothing below xtask prints, plots or schedules: those crates are xtask's alone.
    for krate in [
        "kinematics",
        "dynamics",
        "estimation",
        "control",
        "sim",
        "experiment",
    ] {
        let text = std::fs::read_to_string(manifest(krate)).expect("Cargo.toml");
        for lib in ["plotters", "indicatif", "rayon", "clap", "anyhow"] {
            assert!(
                !text.contains(lib),
                "rac-{krate} must not use {lib} (xtask's job)"
            );
        }
    }
}

#[test]
fn every_rust_file_starts_with_a_module_doc() {
    fn walk(dir: &std::path::Path, out: &mut Vec<std::path::PathBuf>) {
        for e in std::fs::read_dir(dir).into_iter().flatten().flatten() {
            let p = e.path();
            if p.is_dir() && !p.ends_with("target") {
                walk(&p, out);
            } else if p.extension().is_some_and(|x| x == "rs") {
                out.push(p);
            }
        }
    }
    let mut files = Vec::new();
    for d in ["crates", "xtask", "tests", "benches"] {
        walk(&repo_root().join(d), &mut files);
    }
    assert!(files.len() > 30);
    for f in files {
        let text = std::fs::read_to_string(&f).expect("read");
        assert!(
            text.starts_with("//!"),
            "{} does not start with a `//!` module doc",
            f.display()
        );
    }
}
