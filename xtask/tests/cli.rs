//! The xtask commands fail clearly (non-zero exit, a message naming the problem) on bad input.

use std::path::PathBuf;
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn xtask(args: &[&str]) -> (bool, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_xtask"))
        .args(args)
        .current_dir(root())
        .output()
        .expect("run xtask");
    (
        out.status.success(),
        format!(
            "{}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        ),
    )
}

fn temp(name: &str, text: &str) -> PathBuf {
    let p = std::env::temp_dir().join(format!("rac_xtask_{}_{name}", std::process::id()));
    std::fs::write(&p, text).expect("write temp");
    p
}

#[test]
fn inspect_prints_the_model_or_the_error() {
    let (ok, text) = xtask(&["inspect", "models/rv4f.urdf"]);
    assert!(ok, "{text}");
    assert!(text.contains("J6") && text.contains("total 39.2"), "{text}");
    let bad = temp(
        "bad.urdf",
        r#"<robot name="r"><link name="a"/><link name="b"/></robot>"#,
    );
    let (ok, text) = xtask(&["inspect", bad.to_str().expect("utf8")]);
    assert!(!ok);
    assert!(text.contains("several root links"), "{text}");
}

#[test]
fn dynamics_round_trips_and_rejects_bad_files() {
    let states = temp(
        "states.json",
        r#"{"joint_names": ["J6","J5","J4","J3","J2","J1"], "samples": [{"q": [0,0.1,0.2,0.3,0.4,0.5], "v": [0,0,0,0,0,0], "a": [0,0,0,0,0,0]}]}"#,
    );
    let out = std::env::temp_dir().join(format!("rac_xtask_{}_out.json", std::process::id()));
    let (ok, text) = xtask(&[
        "dynamics",
        "--urdf",
        "models/rv4f.urdf",
        "--tip",
        "tcp",
        "--states",
        states.to_str().expect("utf8"),
        "--out",
        out.to_str().expect("utf8"),
    ]);
    assert!(ok, "{text}");
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).expect("out")).expect("json");
    // At rest τ = g; J6 (listed first) carries no gravity load about its own axis here.
    let tau = doc["samples"][0]["tau"].as_array().expect("tau");
    let g = doc["samples"][0]["g"].as_array().expect("g");
    assert_eq!(tau.len(), 6);
    for (a, b) in tau.iter().zip(g) {
        assert!((a.as_f64().expect("f64") - b.as_f64().expect("f64")).abs() < 1e-12);
    }
    for (states, needle) in [
        (r#"{"samples": [{"q": [0,0,0]}]}"#, "3 entries"),
        (
            r#"{"joint_names": ["J1","J2","J3","J4","J5","nope"], "samples": []}"#,
            "nope",
        ),
        (r#"{"rows": []}"#, "samples"),
        ("not json", "parsing"),
    ] {
        let f = temp("bad_states.json", states);
        let (ok, text) = xtask(&[
            "dynamics",
            "--urdf",
            "models/rv4f.urdf",
            "--tip",
            "tcp",
            "--states",
            f.to_str().expect("utf8"),
        ]);
        assert!(!ok, "accepted {states}");
        assert!(text.contains(needle), "`{text}` lacks `{needle}`");
    }
    let (ok, text) = xtask(&[
        "dynamics",
        "--urdf",
        "models/rv4f.urdf",
        "--tip",
        "ghost",
        "--states",
        states.to_str().expect("utf8"),
    ]);
    assert!(!ok && text.contains("ghost"), "{text}");
}

#[test]
fn verify_rejects_an_unknown_scenario() {
    let (ok, text) = xtask(&["verify", "--scenario", "nope"]);
    assert!(!ok);
    assert!(
        text.contains("unknown scenario") && text.contains("paper"),
        "{text}"
    );
    let (ok, _) = xtask(&["verify", "--seed", "not-a-number"]);
    assert!(!ok);
}

#[test]
fn a_row_of_the_paper_report_is_the_library_call_of_the_crate_example() {
    let out = std::env::temp_dir().join(format!("rac_xtask_{}_verify", std::process::id()));
    let (ok, text) = xtask(&[
        "verify",
        "--scenario",
        "paper",
        "--quick",
        "--seed",
        "1",
        "--jobs",
        "2",
        "--out",
        out.to_str().expect("utf8"),
    ]);
    assert!(ok, "{text}");
    assert!(
        text.contains("on 2 worker thread(s)"),
        "--jobs sets the pool: {text}"
    );
    assert!(
        !text.contains("not implemented"),
        "no stale notices: {text}"
    );
    let json = std::fs::read_to_string(out.join("paper/results.json")).expect("results.json");
    let rows: Vec<rac_experiment::RunResult> = serde_json::from_str(&json).expect("typed rows");
    // rac-experiment's crate example: this exact call.
    let spec =
        rac_experiment::RunSpec::paper_cycle(rac_experiment::Controller::RaPhysical, 1e-3, 1);
    let row = rows
        .iter()
        .find(|r| r.spec == spec)
        .expect("the row is in the report");
    let mine = rac_experiment::run(&spec).expect("library run");
    assert_eq!(
        *row, mine,
        "bit-identical numbers (serde_json float_roundtrip)"
    );
    assert_eq!(row.summary.rms_mm.to_bits(), mine.summary.rms_mm.to_bits());
    // The top-level report opens with the claims and their verdicts.
    let top = std::fs::read_to_string(out.join("report.md")).expect("report.md");
    let claims = top.find("## The paper's claims").expect("claims section");
    let ablation = top
        .find("## Ablations at equal feedback")
        .expect("ablation table");
    assert!(claims < ablation && top.contains("holds"), "{top}");
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn verify_refuses_zero_jobs() {
    let (ok, text) = xtask(&["verify", "--jobs", "0", "--scenario", "models"]);
    assert!(!ok);
    assert!(text.contains("jobs"), "{text}");
}
