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
        (
            r#"{"joint_names": ["J1","J1","J3","J4","J5","J6"], "samples": []}"#,
            "twice",
        ),
        (
            r#"{"samples": [], "samples": [{"q": [0,0,0,0,0,0]}]}"#,
            "duplicate key `samples`",
        ),
        (
            r#"{"samples": [], "joint_names": ["J1","J2","J3","J4","J5","J6"]}"#,
            "before `samples`",
        ),
        (
            r#"{"samples": [{"q": [0,0,0,0,0,0]}, {"q": [0,0.1,1,0,0.5,0], "v": [1e160,0,0,0,0,0]}]}"#,
            "sample 1",
        ),
        (
            r#"{"samples": [{"q": [0,0,0,0,0,0], "q": [1,1,1,1,1,1]}]}"#,
            "duplicate field",
        ),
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
    // A negative seed is an invalid value of --seed, not an unexpected argument.
    let (ok, text) = xtask(&["verify", "--seed", "-1", "--scenario", "models"]);
    assert!(
        !ok && text.contains("invalid value") && text.contains("--seed"),
        "{text}"
    );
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

fn tree(dir: &std::path::Path) -> Vec<(String, Vec<u8>)> {
    fn walk(base: &std::path::Path, d: &std::path::Path, out: &mut Vec<(String, Vec<u8>)>) {
        for e in std::fs::read_dir(d).expect("read dir").flatten() {
            let p = e.path();
            if p.is_dir() {
                walk(base, &p, out);
            } else {
                let rel = p.strip_prefix(base).expect("prefix").display().to_string();
                out.push((rel, std::fs::read(&p).expect("read")));
            }
        }
    }
    let mut out = Vec::new();
    walk(dir, dir, &mut out);
    out.sort();
    out
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("rac_xtask_{}_{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

#[test]
fn verify_refuses_a_foreign_output_folder_and_replaces_its_own_whole() {
    let foreign = scratch("foreign");
    std::fs::create_dir_all(&foreign).expect("mkdir");
    std::fs::write(foreign.join("thesis.tex"), "precious").expect("write");
    let (ok, text) = xtask(&[
        "verify",
        "--scenario",
        "models",
        "--out",
        foreign.to_str().expect("utf8"),
    ]);
    assert!(!ok && text.contains("not written by"), "{text}");
    assert_eq!(
        std::fs::read_to_string(foreign.join("thesis.tex")).expect("kept"),
        "precious"
    );
    let _ = std::fs::remove_dir_all(&foreign);

    let own = scratch("own");
    let o = own.to_str().expect("utf8");
    let (ok, text) = xtask(&["verify", "--scenario", "models", "--out", o]);
    assert!(ok, "{text}");
    // A stale report from an older run must not survive the next one.
    std::fs::create_dir_all(own.join("paper")).expect("mkdir");
    std::fs::write(own.join("paper/report.md"), "0 failed (stale)").expect("write");
    let (ok, text) = xtask(&["verify", "--scenario", "models", "--out", o]);
    assert!(ok, "{text}");
    assert!(!own.join("paper").exists(), "stale output removed");
    assert!(own.join("models/report.md").exists() && own.join("report.md").exists());
    assert!(!own.join("INCOMPLETE").exists());
    let _ = std::fs::remove_dir_all(&own);
}

#[test]
fn an_interrupted_verify_leaves_the_old_complete_reports_and_a_marked_partial_folder() {
    let out = scratch("interrupted");
    let o = out.to_str().expect("utf8").to_string();
    let (ok, text) = xtask(&["verify", "--scenario", "models", "--out", &o]);
    assert!(ok, "{text}");
    let before = tree(&out);
    let mut child = Command::new(env!("CARGO_BIN_EXE_xtask"))
        .args(["verify", "--scenario", "paper", "--quick", "--out", &o])
        .current_dir(root())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("spawn");
    std::thread::sleep(std::time::Duration::from_millis(1500));
    child.kill().expect("kill");
    let _ = child.wait();
    assert_eq!(tree(&out), before, "the old reports are untouched");
    let parent = out.parent().expect("parent");
    let prefix = format!(
        "{}.partial-",
        out.file_name().expect("name").to_string_lossy()
    );
    let partial: Vec<PathBuf> = std::fs::read_dir(parent)
        .expect("read")
        .flatten()
        .map(|e| e.path())
        .filter(|p| {
            p.file_name()
                .is_some_and(|n| n.to_string_lossy().starts_with(&prefix))
        })
        .collect();
    assert_eq!(partial.len(), 1, "{partial:?}");
    assert!(
        partial[0].join("INCOMPLETE").exists(),
        "the partial run says so"
    );
    let _ = std::fs::remove_dir_all(&partial[0]);
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn one_and_two_workers_write_byte_identical_reports() {
    let (a, b) = (scratch("jobs1"), scratch("jobs2"));
    for (dir, jobs) in [(&a, "1"), (&b, "2")] {
        let (ok, text) = xtask(&[
            "verify",
            "--scenario",
            "robustness",
            "--quick",
            "--jobs",
            jobs,
            "--out",
            dir.to_str().expect("utf8"),
        ]);
        assert!(ok, "{text}");
    }
    let (ta, tb) = (tree(&a), tree(&b));
    assert!(
        ta.len() >= 3,
        "{:?}",
        ta.iter().map(|x| &x.0).collect::<Vec<_>>()
    );
    assert_eq!(
        ta.iter().map(|x| &x.0).collect::<Vec<_>>(),
        tb.iter().map(|x| &x.0).collect::<Vec<_>>()
    );
    for ((name, x), (_, y)) in ta.iter().zip(&tb) {
        assert!(x == y, "{name} differs between --jobs 1 and --jobs 2");
    }
    let _ = std::fs::remove_dir_all(&a);
    let _ = std::fs::remove_dir_all(&b);
}

#[test]
fn dynamics_streams_its_samples_in_constant_memory() {
    // 1500 samples: holding every result as a JSON value took 97.6 MB peak resident memory
    // (measured with /usr/bin/time); streamed, 5.3 MB. The limit sits between, so a
    // version that buffers fails.
    let mut states = String::from("{\"samples\": [");
    for k in 0..1500 {
        if k > 0 {
            states.push(',');
        }
        let x = 0.001 * k as f64;
        states += &format!("{{\"q\": [{x},0.2,1.4,0,0.8,0], \"v\": [0.1,0,0,0,0,{x}]}}");
    }
    states += "]}";
    let f = temp("many_states.json", &states);
    let out = std::env::temp_dir().join(format!("rac_xtask_{}_many_out.json", std::process::id()));
    let mut child = Command::new(env!("CARGO_BIN_EXE_xtask"))
        .args([
            "dynamics",
            "--urdf",
            "models/rv4f.urdf",
            "--tip",
            "tcp",
            "--states",
            f.to_str().expect("utf8"),
            "--out",
            out.to_str().expect("utf8"),
        ])
        .current_dir(root())
        .spawn()
        .expect("spawn");
    let status_file = format!("/proc/{}/status", child.id());
    let mut peak_kb = 0u64;
    let status = loop {
        if let Ok(text) = std::fs::read_to_string(&status_file) {
            for line in text.lines() {
                if let Some(v) = line.strip_prefix("VmHWM:") {
                    let kb: u64 = v.trim().trim_end_matches("kB").trim().parse().unwrap_or(0);
                    peak_kb = peak_kb.max(kb);
                }
            }
        }
        if let Some(s) = child.try_wait().expect("wait") {
            break s;
        }
        std::thread::sleep(std::time::Duration::from_millis(10));
    };
    assert!(status.success());
    assert!(peak_kb > 0, "peak memory was read");
    assert!(peak_kb < 40 * 1024, "peak resident memory {peak_kb} kB");
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).expect("out")).expect("valid JSON");
    assert_eq!(doc["samples"].as_array().expect("samples").len(), 1500);
    let _ = std::fs::remove_file(&out);
    let _ = std::fs::remove_file(&f);
}
