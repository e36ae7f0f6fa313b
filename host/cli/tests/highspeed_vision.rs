//! `inhand teleop highspeed synth|track|train` at the command line (`docs/teleop/highspeed.md`
//! sections 2-4 and 7): frames and their truth, the dataset, Table 2 on the oracle, the missing
//! trained weights, bad flags.

mod common;

use common::{fails, ok};
use serde_json::Value;

#[test]
fn synth_writes_pgm_frames_and_their_ground_truth() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("frames");
    let ds = dir.path().join("ds.safetensors");
    let text = ok(&[
        "teleop",
        "highspeed",
        "synth",
        "--sequence",
        "power",
        "--frames",
        "3",
        "--out",
        out.to_str().unwrap(),
        "--dataset",
        ds.to_str().unwrap(),
        "--sources",
        "4",
        "--copies",
        "2",
    ]);
    assert!(text.contains("3 frames of power"), "{text}");
    assert!(text.contains("dataset: 8 images"), "{text}");
    let pgm = std::fs::read(out.join("frame_00002.pgm")).unwrap();
    assert!(pgm.starts_with(b"P5\n400 300\n255\n"));
    assert_eq!(pgm.len(), 15 + 400 * 300);
    let gt = std::fs::read_to_string(out.join("gt.csv")).unwrap();
    let lines: Vec<&str> = gt.lines().collect();
    assert_eq!(lines.len(), 4);
    assert!(lines[0].starts_with("frame,t_ns,thumb_x,thumb_y,"));
    assert_eq!(lines[1].split(',').count(), 2 + 12 + 5);
    assert!(lines[2].starts_with("1,1500000,"));
    assert!(ds.exists());
}

#[test]
fn track_on_the_oracle_reproduces_table_2() {
    let dir = tempfile::tempdir().unwrap();
    let plot = dir.path().join("fig9.svg");
    let v: Value = serde_json::from_str(&ok(&[
        "teleop",
        "highspeed",
        "track",
        "--cnn",
        "oracle",
        "--json",
        "--plot",
        plot.to_str().unwrap(),
    ]))
    .unwrap();
    let t = &v["table2"];
    assert_eq!(t["outputs"], 1000);
    let ratio = t["ratio"].as_f64().unwrap();
    assert!((1.05..=1.6).contains(&ratio), "{ratio}");
    assert!(t["fingers_below_hold"].as_u64().unwrap() >= 4);
    assert_eq!(v["targets"]["ratio_in_band"], true);
    assert_eq!(v["mode"], "low-latency");
    assert_eq!(t["rows"].as_array().unwrap().len(), 6);
    let per = t["frames_per_cnn_update"].as_f64().unwrap();
    assert!((6.5..=7.5).contains(&per), "{per}");
    assert!(std::fs::read_to_string(&plot).unwrap().contains("<svg"));
}

#[test]
fn track_in_high_accuracy_mode_prints_the_table() {
    let text = ok(&[
        "teleop",
        "highspeed",
        "track",
        "--cnn",
        "oracle",
        "--mode",
        "high-accuracy",
        "--cref",
        "cnn-input",
    ]);
    assert!(
        text.contains("high-accuracy mode, C_n on the cnn-input frame"),
        "{text}"
    );
    assert!(text.contains("average"), "{text}");
    assert!(text.contains("outputs 1000 for 1000 frames: ok"), "{text}");
}

/// `--cnn trained` (the default) runs with shipped weights and fails naming the file without.
#[test]
fn the_trained_cnn_runs_or_names_the_missing_file() {
    let args = ["teleop", "highspeed", "track", "--cnn", "trained", "--json"];
    if common::root()
        .join("weights/highspeed_cnn.safetensors")
        .exists()
    {
        let v: Value = serde_json::from_str(&ok(&args)).unwrap();
        assert_eq!(v["cnn"], "trained");
        assert_eq!(v["table2"]["outputs"], 1000);
    } else {
        let err = fails(&args);
        assert!(err.contains("weights/highspeed_cnn.safetensors"), "{err}");
        assert!(err.contains("--cnn oracle"), "{err}");
    }
}

#[test]
fn bad_flags_are_refused() {
    let err = fails(&["teleop", "highspeed", "track", "--mode", "fast"]);
    assert!(err.contains("unknown mode"), "{err}");
    let err = fails(&["teleop", "highspeed", "synth"]);
    assert!(err.contains("nothing to write"), "{err}");
    let err = fails(&[
        "teleop",
        "highspeed",
        "synth",
        "--sequence",
        "fist",
        "--out",
        "/tmp/x",
    ]);
    assert!(err.contains("unknown sequence"), "{err}");
}
