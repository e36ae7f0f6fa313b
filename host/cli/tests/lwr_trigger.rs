//! `inhand teleop lwr run --grasp-trigger handover` at the command line
//! (`docs/teleop/trigger.md` section 5): one short trial on the event-level accelerator (the
//! diagnostic true code keeps it short), the JSON shape, a recording with the trigger's channels,
//! the plot of both grasp times, and the refusals.

mod common;

use common::{fails, ok};
use serde_json::Value;

#[test]
fn one_handover_trial_the_trigger_grasps_first() {
    let dir = tempfile::tempdir().unwrap();
    let mcap = dir.path().join("run.mcap");
    let mcap = mcap.to_str().unwrap();
    let svg = dir.path().join("times.svg");
    let v: Value = serde_json::from_str(&ok(&[
        "teleop",
        "lwr",
        "run",
        "--scenario",
        "power",
        "--grasp-trigger",
        "handover",
        "--accelerator",
        "estimate",
        "--trials",
        "1",
        "--frames",
        "510",
        "--truth-code",
        "--clutter",
        "0",
        "--json",
        "--record",
        mcap,
        "--plot",
        svg.to_str().unwrap(),
    ]))
    .unwrap();
    let plot = std::fs::read_to_string(&svg).unwrap();
    assert!(plot.contains("in-hand trigger") && plot.contains("operator gesture path"));
    let c = &v["comparison"];
    assert_eq!(c["trials"].as_array().unwrap().len(), 1, "{v}");
    assert_eq!(c["trigger_first"], 1, "{c}");
    assert_eq!(c["grasped"], 1, "{c}");
    let t = &c["trials"][0];
    let (event, trigger, operator) = (
        t["event_ms"].as_f64().unwrap(),
        t["trigger_ms"].as_f64().unwrap(),
        t["operator_ms"].as_f64().unwrap(),
    );
    assert!(event < trigger && trigger + 200.0 < operator, "{t}");
    let reasons: Vec<&str> = v["trials"][0]["decisions"]
        .as_array()
        .unwrap()
        .iter()
        .map(|d| d["reason"].as_str().unwrap())
        .collect();
    assert!(reasons.contains(&"trigger_fired"), "{reasons:?}");
    let bytes = std::fs::read(mcap).unwrap();
    assert!(bytes.starts_with(b"\x89MCAP0\r\n"));
    for topic in ["/hand/arbiter", "/hand/pixel_counts", "/hand/ethercat"] {
        assert!(
            bytes.windows(topic.len()).any(|w| w == topic.as_bytes()),
            "{topic}"
        );
    }
}

#[test]
fn the_lwr_trigger_is_the_handover() {
    let e = fails(&[
        "teleop",
        "lwr",
        "run",
        "--grasp-trigger",
        "catch",
        "--trials",
        "1",
    ]);
    assert!(e.contains("its trigger is `handover`"), "{e}");
    let e = fails(&["teleop", "lwr", "run", "--trials", "2"]);
    assert!(e.contains("--grasp-trigger"), "{e}");
    let dir = tempfile::tempdir().unwrap();
    let pcap = dir.path().join("run.pcap");
    let e = fails(&[
        "teleop",
        "lwr",
        "run",
        "--grasp-trigger",
        "handover",
        "--pcap",
        pcap.to_str().unwrap(),
    ]);
    assert!(
        e.contains("--pcap") && e.contains("not with --grasp-trigger"),
        "{e}"
    );
    assert!(!pcap.exists());
}
