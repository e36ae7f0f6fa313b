//! `inhand teleop lwr hand|reach` at the command line (`docs/teleop/lwr.md` sections 7 and
//! 8): the JSON shapes, the grasps against the database, Table 1's qualitative claim, the
//! scripted reach within its tracking band with and without a faulty camera link, and the
//! plots.

mod common;

use common::{fails, ok};
use serde_json::Value;

fn json(args: &[&str]) -> Value {
    serde_json::from_str(&ok(args)).expect("JSON output")
}

#[test]
fn power_grasp_touches_the_cylinder_and_thumb_and_index_press_hardest() {
    let v = json(&["teleop", "lwr", "hand", "--grasp", "power", "--json"]);
    assert_eq!(v["grasp"], "power");
    assert!(v["free_rms_deg"].as_f64().unwrap() < 2.0, "{v}");
    assert!(v["contacts"].as_array().unwrap().len() >= 4, "{v}");
    assert_eq!(v["joints"].as_array().unwrap().len(), 15);
    assert_eq!(v["thumb_and_index_mcp_largest"], true);
    let paper = &v["table1_paper_mnm"][1];
    assert_eq!(paper[0].as_f64().unwrap(), 256.3);
    for j in v["joints"].as_array().unwrap() {
        // A contact stops a joint short of its target, never past it.
        let (t, o) = (
            j["target_deg"].as_f64().unwrap(),
            j["on_object_deg"].as_f64().unwrap(),
        );
        assert!(o <= t + 1e-9, "{j}");
    }
}

#[test]
fn pinch_and_tripod_use_their_fingers() {
    for (g, n) in [("pinch", 2), ("tripod", 3)] {
        let v = json(&["teleop", "lwr", "hand", "--grasp", g, "--json"]);
        assert_eq!(v["contacts"].as_array().unwrap().len(), n, "{v}");
    }
    let err = fails(&["teleop", "lwr", "hand", "--grasp", "hook"]);
    assert!(err.contains("hook"), "{err}");
    let err = fails(&["teleop", "lwr", "hand", "--grasp", "power", "--close-s=-1"]);
    assert!(err.contains("--close-s"), "{err}");
}

#[test]
fn hand_text_and_plot() {
    let dir = tempfile::tempdir().unwrap();
    let plot = dir.path().join("fig3.svg");
    let out = ok(&[
        "teleop",
        "lwr",
        "hand",
        "--grasp",
        "tripod",
        "--plot",
        plot.to_str().unwrap(),
    ]);
    assert!(out.contains("Table 1"), "{out}");
    assert!(std::fs::read_to_string(&plot).unwrap().contains("<svg"));
}

#[test]
fn the_scripted_reach_tracks_within_5_mm_after_a_lag_under_100_ms() {
    let dir = tempfile::tempdir().unwrap();
    let plot = dir.path().join("fig56.png");
    let v = json(&[
        "teleop",
        "lwr",
        "reach",
        "--json",
        "--plot",
        plot.to_str().unwrap(),
    ]);
    assert_eq!(v["grasp"], "power");
    assert!(v["ee_rms_mm"].as_f64().unwrap() <= 5.0, "{v}");
    assert!(v["lag_ms"].as_f64().unwrap() <= 100.0, "{v}");
    assert_eq!(v["ik_refused"], 0);
    assert_eq!(v["fri_velocity_faults"], 0);
    assert!(std::fs::metadata(&plot).unwrap().len() > 1000);
}

#[test]
fn a_faulty_camera_link_is_survived() {
    let v = json(&[
        "teleop", "lwr", "reach", "--grasp", "pinch", "--faults", "0.1", "--seed", "3", "--json",
    ]);
    assert_eq!(v["grasp"], "pinch");
    assert!(v["t2_stale"].as_u64().unwrap() > 0, "{v}");
    assert!(v["t2_duplicate"].as_u64().unwrap() > 0, "{v}");
    assert!(v["ee_rms_mm"].as_f64().unwrap() <= 10.0, "{v}");
    let err = fails(&["teleop", "lwr", "reach", "--faults", "0.9"]);
    assert!(err.contains("--faults"), "{err}");
}
