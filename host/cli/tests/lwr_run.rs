//! `inhand teleop lwr run` at the command line (`docs/teleop/lwr.md` section 10): the issue's
//! JSON shape, the diagnostic code source through the whole robot side, the plot, bad flags.

mod common;

use common::{fails, ok};
use serde_json::Value;

fn json(args: &[&str]) -> Value {
    serde_json::from_str(&ok(args)).expect("JSON output")
}

#[test]
fn the_true_code_runs_the_chain_and_selects_the_grasp() {
    let dir = tempfile::tempdir().unwrap();
    let plot = dir.path().join("run.svg");
    let v = json(&[
        "teleop",
        "lwr",
        "run",
        "--scenario",
        "tripod",
        "--truth-code",
        "--json",
        "--plot",
        plot.to_str().unwrap(),
    ]);
    assert_eq!(v["grasp"], "tripod", "{v}");
    assert_eq!(v["grasp_right"], true);
    assert_eq!(v["quadrant"], 1);
    assert_eq!(v["false_quadrant_switches"], 0);
    assert!(v["ee_rms_mm"].as_f64().unwrap() <= 5.0, "{v}");
    assert!(v["lag_ms"].as_f64().unwrap() <= 100.0, "{v}");
    // The diagnostic scores no marker error.
    assert!(v["markers"].is_null());
    assert_eq!(v["markers_source"], "true_code");
    assert!(v["hand_at_hold"]["fe_mcp_mnm"].as_array().unwrap().len() == 5);
    assert!(v["camera_pc_ms"]["p99"].as_f64().is_some());
    assert!(std::fs::read_to_string(&plot).unwrap().contains("<svg"));
}

#[test]
fn the_camera_run_prints_the_markers_shape() {
    // A short camera run (the first 40 frames): the marker summary in the shape.
    let v = json(&["teleop", "lwr", "run", "--frames", "40", "--json"]);
    let m = &v["markers"];
    for k in [
        "under_5mm",
        "mean_mm",
        "p99_mm",
        "max_mm",
        "tip_mean_mm",
        "mcp_mean_mm",
        "id_switches",
    ] {
        assert!(m[k].is_number(), "{k}: {v}");
    }
    assert!(v["grasp"].is_null(), "no grasp in 40 frames: {v}");
    let text = ok(&["teleop", "lwr", "run", "--frames", "40"]);
    assert!(
        text.contains("markers:") && text.contains("grasp:"),
        "{text}"
    );
}

#[test]
fn bad_flags_are_refused() {
    let e = fails(&["teleop", "lwr", "run", "--scenario", "fist"]);
    assert!(e.contains("--scenario"), "{e}");
    let e = fails(&["teleop", "lwr", "run", "--faults", "0.9"]);
    assert!(e.contains("--faults"), "{e}");
    let e = fails(&["teleop", "lwr", "run", "--frames", "0"]);
    assert!(e.contains("frames"), "{e}");
}
