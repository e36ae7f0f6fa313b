//! `inhand teleop highspeed run` at the command line: the Exp. 1-B decisions on the CNN oracle
//! within the paper's bands, the JSON, the plots, network faults, the live mode's report, the
//! trained default and refused flags (`docs/teleop/highspeed.md` section 9).

mod common;

use common::{fails, ok, s};
use serde_json::Value;

fn json(args: &[&str]) -> Value {
    serde_json::from_str(&ok(args)).expect("JSON output")
}

fn run(extra: &[&str]) -> Value {
    let mut args = vec!["teleop", "highspeed", "run", "--cnn", "oracle", "--json"];
    args.extend_from_slice(extra);
    json(&args)
}

fn frame(v: &Value, key: &str) -> u64 {
    v["decisions"][key]
        .as_u64()
        .unwrap_or_else(|| panic!("{key}: {}", v["decisions"]))
}

#[test]
fn power_and_precision_are_judged_in_the_papers_bands() {
    for (seq, label, detect) in [("power", "power", 82u64), ("precision", "precision", 72)] {
        let v = run(&["--sequence", seq]);
        assert_eq!(
            v["mode"], "high-accuracy",
            "Exp. 1-B runs in high-accuracy mode"
        );
        assert_eq!(v["decisions"]["grasp"], label);
        assert!(
            frame(&v, "judged").abs_diff(detect) <= 20,
            "{}",
            v["decisions"]
        );
        assert!(
            frame(&v, "judged_release").abs_diff(440) <= 20,
            "{}",
            v["decisions"]
        );
        assert_eq!(v["decisions"]["cross_class"], 0);
        assert_eq!(v["results"], 1000);
        assert_eq!(v["frames"], 1000);
        let t = &v["targets"];
        for k in [
            "detected_in_band",
            "released_in_band",
            "no_cross_class",
            "one_result_per_frame",
        ] {
            assert_eq!(t[k], true, "{k}: {t}");
        }
        // The budget and the per-frame compute are there.
        assert!(v["budget"]["decision_to_band_ms"].as_f64().unwrap() > 30.0);
        assert_eq!(v["budget"]["debounce_ms"], 10.0);
        assert!(v["compute"]["p99_ms"].as_f64().unwrap() > 0.0);
        assert_eq!(v["cnn_updates"], 100);
    }
}

/// Low-latency mode without a debounce: the paper's 40 ms and about 7 frames per CNN result.
#[test]
fn forty_ms_without_debounce_in_low_latency_mode() {
    let v = run(&[
        "--sequence",
        "precision",
        "--mode",
        "low-latency",
        "--debounce",
        "0",
    ]);
    let total = v["budget"]["decision_to_band_ms"].as_f64().unwrap();
    assert!((37.0..=43.0).contains(&total), "{}", v["budget"]);
    assert_eq!(v["budget"]["result_ms"], 1.0);
    let per = v["frames_per_cnn_update"].as_f64().unwrap();
    assert!((6.5..=7.5).contains(&per), "{per}");
}

#[test]
fn text_plots_and_a_faulty_network() {
    let dir = tempfile::tempdir().unwrap();
    let plot = dir.path().join("run.svg");
    let text = ok(&[
        "teleop",
        "highspeed",
        "run",
        "--cnn",
        "oracle",
        "--sequence",
        "power",
        "--loss",
        "0.05",
        "--reorder",
        "0.05",
        "--duplicate",
        "0.05",
        "--corrupt",
        "0.05",
        "--plot",
        s(&plot),
    ]);
    assert!(text.contains("results 1000 for 1000 frames"), "{text}");
    assert!(text.contains("power: judged at frame"), "{text}");
    assert!(text.contains("decision to band"), "{text}");
    assert!(!text.contains("MISS"), "{text}");
    for name in ["run.svg", "run_fig14.svg", "run_fig15.svg"] {
        let svg = std::fs::read_to_string(dir.path().join(name)).unwrap();
        assert!(svg.starts_with("<svg") || svg.contains("<svg"), "{name}");
    }
}

/// A 0.2 s live run: the report adds up (how many frames miss their slot depends on the
/// machine and is not checked).
#[test]
fn a_short_live_run_is_well_formed() {
    let v = run(&["--live", "--seconds", "0.2"]);
    assert_eq!(v["mode"], "low-latency");
    assert_eq!(v["slots"], 200);
    let n = |k: &str| v[k].as_u64().unwrap();
    assert_eq!(n("processed") + n("skipped"), 200);
    assert_eq!(n("dropped"), n("skipped") + n("late"));
    assert!(v["render"]["p99_ms"].as_f64().unwrap() > 0.0);
}

/// `--cnn trained` (the default) runs with the shipped weights and fails naming the file
/// without them.
#[test]
fn the_trained_default_runs_or_names_the_missing_file() {
    let args = ["teleop", "highspeed", "run", "--frames", "100", "--json"];
    if common::root()
        .join("weights/highspeed_cnn.safetensors")
        .exists()
    {
        let v = json(&args);
        assert_eq!(v["cnn"], "trained");
        assert_eq!(v["results"], 100);
    } else {
        let err = fails(&args);
        assert!(err.contains("weights/highspeed_cnn.safetensors"), "{err}");
        assert!(err.contains("--cnn oracle"), "{err}");
    }
}

#[test]
fn bad_flags_are_refused() {
    let err = fails(&[
        "teleop",
        "highspeed",
        "run",
        "--cnn",
        "oracle",
        "--mode",
        "fast",
    ]);
    assert!(err.contains("unknown mode"), "{err}");
    let err = fails(&[
        "teleop",
        "highspeed",
        "run",
        "--cnn",
        "oracle",
        "--frames",
        "0",
    ]);
    assert!(err.contains("frames = 0"), "{err}");
    let err = fails(&[
        "teleop",
        "highspeed",
        "run",
        "--cnn",
        "oracle",
        "--loss",
        "2",
    ]);
    assert!(err.contains("loss"), "{err}");
    let err = fails(&[
        "teleop",
        "highspeed",
        "run",
        "--cnn",
        "oracle",
        "--live",
        "--plot",
        "x.svg",
    ]);
    assert!(err.contains("--live"), "{err}");
}
