//! `inhand teleop highspeed tree|step|latency` at the command line: the JSON shapes, the CSV
//! another tree library can be fitted on, the plots, refused flags (`docs/teleop/highspeed.md`
//! sections 5-7).

mod common;

use common::{fails, ok, s};
use serde_json::Value;

fn json(args: &[&str]) -> Value {
    serde_json::from_str(&ok(args)).expect("JSON output")
}

#[test]
fn tree_curve_json_csv_and_files() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("f.csv");
    let tree = dir.path().join("t.json");
    let v = json(&[
        "teleop",
        "highspeed",
        "tree",
        "--json",
        "--features-out",
        s(&csv),
        "--tree-out",
        s(&tree),
    ]);
    let depths = v["depths"].as_array().unwrap();
    assert_eq!(depths.len(), 10);
    let acc = |d: usize| depths[d - 1]["loo_accuracy"].as_f64().unwrap();
    assert_eq!(depths[2]["depth"].as_u64(), Some(3));
    assert!(acc(1) <= 115.0 / 164.0);
    assert!((0.85..=1.0).contains(&acc(3)));
    assert_eq!(v["chosen_depth"].as_u64(), Some(3));
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next().unwrap(),
        "r_index,r_middle,r_ring,r_pinky,r_thumb,theta_index,theta_middle,theta_ring,theta_pinky,theta_thumb,label"
    );
    let rows: Vec<&str> = lines.collect();
    assert_eq!(rows.len(), 164);
    let count = |l: &str| {
        rows.iter()
            .filter(|r| r.ends_with(&format!(",{l}")))
            .count()
    };
    assert_eq!((count("0"), count("1"), count("2")), (52, 49, 63));
    // The default seed's tree is the shipped one.
    let shipped = common::root().join("weights/highspeed_tree.json");
    assert_eq!(
        std::fs::read_to_string(&tree).unwrap(),
        std::fs::read_to_string(shipped).unwrap()
    );
    assert!(
        std::fs::read_to_string(dir.path().join("t.dot"))
            .unwrap()
            .starts_with("digraph")
    );
    let out = ok(&["teleop", "highspeed", "tree"]);
    assert!(
        out.contains("<- chosen") && out.contains("paper: depth 3"),
        "{out}"
    );
}

#[test]
fn step_reproduces_table3_and_plots_fig14() {
    let v = json(&["teleop", "highspeed", "step", "--json"]);
    let joints = v["joints"].as_array().unwrap();
    assert_eq!(joints.len(), 10);
    for j in joints {
        if let Some(paper) = j["paper_t10_ms"].as_f64() {
            let ours = j["t10_ms"].as_f64().unwrap();
            assert!((ours - paper).abs() <= 2.0, "{j}");
        }
    }
    let dir = tempfile::tempdir().unwrap();
    let plot = dir.path().join("fig14.svg");
    let v = json(&[
        "teleop",
        "highspeed",
        "step",
        "--joint",
        "left_thumb_tip",
        "--json",
        "--plot",
        s(&plot),
    ]);
    assert_eq!(v["joints"][0]["joint"], "left_thumb_tip");
    assert_eq!(v["joints"][0]["paper_t10_ms"].as_f64(), Some(36.0));
    assert!(std::fs::read_to_string(&plot).unwrap().contains("<svg"));
    let out = ok(&["teleop", "highspeed", "step", "--joint", "middle_root"]);
    assert!(out.contains("middle_root") && out.contains("25"), "{out}");
    let err = fails(&["teleop", "highspeed", "step", "--joint", "pinky"]);
    assert!(
        err.contains("unknown joint") && err.contains("left_thumb_tip"),
        "{err}"
    );
    let err = fails(&[
        "teleop",
        "highspeed",
        "step",
        "--joint",
        "left_thumb_rotation",
        "--amplitude",
        "1.5",
    ]);
    assert!(err.contains("outside"), "{err}");
}

#[test]
fn latency_is_forty_ms_and_beats_the_human() {
    let dir = tempfile::tempdir().unwrap();
    let plot = dir.path().join("fig15.svg");
    let v = json(&[
        "teleop",
        "highspeed",
        "latency",
        "--json",
        "--plot",
        s(&plot),
    ]);
    let plain = &v["no_debounce"];
    let total = plain["total_ms"].as_f64().unwrap();
    assert!((37.0..=43.0).contains(&total), "{plain}");
    assert_eq!(plain["result_ms"].as_f64(), Some(1.0));
    assert_eq!(plain["before_human"], true);
    let deb = &v["debounced"];
    assert_eq!(deb["debounce_frames"].as_u64(), Some(10));
    assert!(
        (deb["total_ms"].as_f64().unwrap() - total - 10.0).abs() <= 1.0,
        "{deb}"
    );
    assert_eq!(deb["before_human"], true);
    assert_eq!(deb["cross_class_decided_frames"].as_u64(), Some(0));
    assert_eq!(v["paper"]["total_ms"].as_f64(), Some(40.0));
    assert!(std::fs::read_to_string(&plot).unwrap().contains("<svg"));
    let out = ok(&[
        "teleop",
        "highspeed",
        "latency",
        "--grasp",
        "precision",
        "--debounce",
        "5",
    ]);
    assert!(
        out.contains("debounce 5 frames") && out.contains("total"),
        "{out}"
    );
    let err = fails(&["teleop", "highspeed", "latency", "--grasp", "fist"]);
    assert!(err.contains("power or precision"), "{err}");
}
