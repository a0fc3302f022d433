//! Tidy checks run inside `cargo test`: the crate layering of `docs/ARCHITECTURE.md` and a `//!` header
//! on every Rust file.

use rac_tests::repo_root;

/// The library crates (under `crates/`, below xtask and the Python front end).
const LIBRARIES: [&str; 6] = [
    "kinematics",
    "dynamics",
    "estimation",
    "control",
    "sim",
    "experiment",
];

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
    for krate in LIBRARIES {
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

#[test]
fn every_library_example_needs_only_its_own_crate() {
    // A user who depends on one crate copies its top-level example: every path it names
    // must come from that crate (its re-exports) or std, never from a crate the user may not
    // have (or may have in another version).
    for krate in LIBRARIES {
        let lib = repo_root()
            .join("crates")
            .join(krate)
            .join("src")
            .join("lib.rs");
        let text = std::fs::read_to_string(&lib).expect("lib.rs");
        let own = format!("rac_{krate}");
        let mut in_example = false;
        let mut examples = 0;
        for line in text.lines().take_while(|l| l.starts_with("//!")) {
            let body = line.trim_start_matches("//!").trim();
            if body.starts_with("```") {
                in_example = !in_example;
                examples += usize::from(in_example);
                continue;
            }
            if !in_example {
                continue;
            }
            let code = body.trim_start_matches("# ");
            for word in code.split(|c: char| !(c.is_alphanumeric() || c == '_' || c == ':')) {
                let Some((root, _)) = word.split_once("::") else {
                    continue;
                };
                assert!(
                    root.is_empty()
                        || root == own
                        || root == "std"
                        || root.starts_with(char::is_uppercase),
                    "crates/{krate}: the top-level example names `{word}`: use {own}'s re-export"
                );
            }
        }
        assert!(examples > 0, "crates/{krate} has no top-level example");
    }
}

/// Features of every package in `cargo tree`'s output (`name version [(path)] f1,f2`), host
/// and target merged.
fn features(
    args: &[&str],
) -> std::collections::BTreeMap<String, std::collections::BTreeSet<String>> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = std::process::Command::new(cargo)
        .current_dir(repo_root())
        .args(["tree", "--offline", "--prefix", "none", "-f", "{p} {f}"])
        .args(args)
        .output()
        .expect("cargo tree runs");
    assert!(
        out.status.success(),
        "cargo tree {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mut map: std::collections::BTreeMap<String, std::collections::BTreeSet<String>> =
        Default::default();
    for line in String::from_utf8_lossy(&out.stdout).lines() {
        let mut parts = line.split_whitespace();
        let (Some(name), Some(version)) = (parts.next(), parts.next()) else {
            continue;
        };
        let feats = parts
            .find(|p| !p.starts_with('(') && !p.ends_with(')'))
            .unwrap_or("");
        map.entry(format!("{name} {version}"))
            .or_default()
            .extend(feats.split(',').filter(|f| !f.is_empty()).map(String::from));
    }
    map
}

/// `cargo xtask verify`, `cargo test --workspace` and the Python package's build
/// (`maturin develop`, which builds rac-python's graph alone) must compile the shared
/// dependencies once: the graphs of xtask and of rac-python enable every feature the whole
/// workspace does (the "feature unification" lines of their Cargo.toml). A new dependency
/// that enables more features elsewhere fails here, naming what to add where.
#[test]
fn xtask_and_the_python_crate_enable_the_workspace_features_of_their_dependencies() {
    let all = features(&["--workspace", "-e", "normal,build,dev"]);
    for (package, manifest) in [
        ("xtask", "xtask/Cargo.toml"),
        ("rac-python", "crates/python/Cargo.toml"),
    ] {
        let own = features(&["-p", package, "-e", "normal,build"]);
        assert!(
            own.keys().any(|k| k.starts_with("nalgebra ")),
            "cargo tree output not parsed: {:?}",
            own.keys().take(5).collect::<Vec<_>>()
        );
        let missing: Vec<String> = own
            .iter()
            .filter_map(|(pkg, f)| {
                let more: Vec<&String> = all.get(pkg)?.difference(f).collect();
                (!more.is_empty()).then(|| format!("{pkg}: {more:?}"))
            })
            .collect();
        assert!(
            missing.is_empty(),
            "features the workspace enables but {package}'s graph does not (add them to {manifest}): {missing:?}"
        );
    }
}
