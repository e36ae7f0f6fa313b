//! `inhand teleop lwr synth|track|eval` at the command line: a short synthetic recording
//! written and tracked back, the JSON shapes, a user's broken recording named in the error, a
//! bad flag (`docs/teleop/lwr.md` sections 2-5 and 8).

mod common;

use common::{fails, ok};
use serde_json::Value;

#[test]
fn synth_then_track_reads_the_recording_back_and_scores_it() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("rec");
    let o = out.to_str().unwrap();
    ok(&[
        "teleop",
        "lwr",
        "synth",
        "--scenario",
        "pinch",
        "--frames",
        "4",
        "--seed",
        "2",
        "--out",
        o,
    ]);
    for f in [
        "intrinsics.json",
        "gt_markers_60hz.csv",
        "gt_labels.csv",
        "meta.json",
        "frames/0003_rgb.png",
        "frames/0003_depth.png",
    ] {
        assert!(out.join(f).is_file(), "{f}");
    }
    let plot = dir.path().join("fig4.svg");
    let v: Value = serde_json::from_str(&ok(&[
        "teleop",
        "lwr",
        "track",
        "--frames",
        o,
        "--json",
        "--plot",
        plot.to_str().unwrap(),
    ]))
    .unwrap();
    assert_eq!(v["frames"], 4);
    assert_eq!(v["calibrated_at"], 0, "{v}");
    let m = &v["evaluation"]["markers"];
    assert!(m["visible"].as_u64().unwrap() >= 40, "{m}");
    assert!(m["under_5mm"].as_f64().unwrap() > 0.8, "{m}");
    assert_eq!(v["evaluation"]["mot"]["id_switches"], 0);
    assert!(std::fs::read_to_string(&plot).unwrap().starts_with("<svg"));
    // Without the ground truth files the recording still tracks, unscored.
    std::fs::remove_file(out.join("gt_labels.csv")).unwrap();
    let v: Value = serde_json::from_str(&ok(&[
        "teleop",
        "lwr",
        "track",
        "--frames",
        o,
        "--json",
        "--baseline",
        "nn",
    ]))
    .unwrap();
    assert!(v["evaluation"].is_null());
    assert_eq!(v["tracker"], "nearest_neighbour");
}

#[test]
fn a_broken_recording_is_named_and_bad_flags_refused() {
    let dir = tempfile::tempdir().unwrap();
    let o = dir.path().to_str().unwrap();
    std::fs::write(
        dir.path().join("intrinsics.json"),
        r#"{"width":640,"height":480,"fx":525.0,"fy":525.0,"cx":319.5,"cy":239.5}"#,
    )
    .unwrap();
    let e = fails(&["teleop", "lwr", "track", "--frames", o]);
    assert!(e.contains("intrinsics.json") && e.contains("fps"), "{e}");
    let e = fails(&["teleop", "lwr", "eval", "--scenario", "fist"]);
    assert!(e.contains("--scenario fist"), "{e}");
    let e = fails(&["teleop", "lwr", "synth", "--clutter", "11", "--out", o]);
    assert!(e.contains("clutter"), "{e}");
}

#[test]
fn eval_reports_mean_and_sd_over_repetitions() {
    let v: Value = serde_json::from_str(&ok(&[
        "teleop",
        "lwr",
        "eval",
        "--frames",
        "3",
        "--repetitions",
        "2",
        "--json",
    ]))
    .unwrap();
    assert_eq!(v["runs"].as_array().unwrap().len(), 2);
    let s = &v["summary"];
    assert!(s["mean_mm"]["mean"].as_f64().unwrap() > 0.0);
    assert!(s["under_5mm"]["sd"].as_f64().unwrap() >= 0.0);
    assert_eq!(v["tracker"], "rbmcda_map_100");
}
