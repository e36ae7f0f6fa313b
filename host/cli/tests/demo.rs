//! `inhand demo --quick`: every run succeeds with a headline, every plot the index shows is
//! in the folder and is a picture, every recording opens with the `mcap` Python package (with
//! its summary, each channel's messages in time order), and a folder that cannot be written fails before any
//! run starts.

mod common;

use std::collections::BTreeSet;
use std::process::Command;

use common::{fails, ok, s};
use serde_json::Value;

/// Per MCAP file: messages, channels, whether each channel's log times rise, or the reader's
/// error.
const READER: &str = r#"
import json, sys
from mcap.reader import make_reader
out = {}
for path in sys.argv[1:]:
    r = {"messages": 0, "topics": [], "ordered": True, "error": None}
    try:
        with open(path, "rb") as f:
            reader = make_reader(f, validate_crcs=True)
            summary = reader.get_summary()
            r["topics"] = sorted(c.topic for c in summary.channels.values())
            last = {}
            for schema, channel, message in reader.iter_messages(log_time_order=False):
                r["messages"] += 1
                if message.log_time < last.get(channel.topic, 0):
                    r["ordered"] = False
                last[channel.topic] = message.log_time
    except Exception as e:
        r["error"] = type(e).__name__ + ": " + str(e)
    out[path] = r
print(json.dumps(out))
"#;

#[test]
fn the_quick_demo_runs_everything_and_its_index_shows_every_plot_and_recording() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo");
    let summary: Value =
        serde_json::from_str(&ok(&["demo", "--quick", "--out", s(&out), "--json"]))
            .expect("the summary is JSON");
    let on_disk: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary, on_disk, "summary.json holds what --json printed");
    let runs = summary["runs"].as_array().unwrap();
    let names: BTreeSet<&str> = runs.iter().map(|r| r["name"].as_str().unwrap()).collect();
    // The accelerator, the three in-hand experiments and the four pipelines.
    for want in [
        "simulate",
        "estimate",
        "scenario-catch",
        "scenario-handover",
        "scenario-pencil",
        "lwr-power",
        "lwr-handover-trigger",
        "highspeed-power",
        "go1",
        "go1-mission",
        "uhand",
    ] {
        assert!(names.contains(want), "{want} missing from {names:?}");
    }
    let index = std::fs::read_to_string(out.join("index.html")).unwrap();
    let mut recordings = Vec::new();
    for r in runs {
        let name = r["name"].as_str().unwrap();
        assert!(r["error"].is_null(), "{name}: {}", r["error"]);
        let h = &r["headline"];
        assert!(
            !h["ours"].as_str().unwrap().is_empty() && !h["paper"].as_str().unwrap().is_empty(),
            "{name}: {h}"
        );
        let files = &r["files"];
        let json = files["json"].as_str().unwrap();
        serde_json::from_str::<Value>(&std::fs::read_to_string(out.join(json)).unwrap())
            .unwrap_or_else(|e| panic!("{json}: {e}"));
        let log = std::fs::read_to_string(out.join(files["log"].as_str().unwrap())).unwrap();
        assert!(
            log.starts_with("$ inhand "),
            "{name}: the log starts with its command"
        );
        assert!(
            index.contains(&format!("id=\"{name}\"")),
            "{name} has a section"
        );
        for p in files["plots"].as_array().unwrap() {
            let p = p.as_str().unwrap();
            assert!(
                index.contains(&format!("<img src=\"{p}\"")),
                "{p} not shown"
            );
            let svg = std::fs::read_to_string(out.join(p)).unwrap();
            assert!(
                svg.contains("<svg") && svg.trim_end().ends_with("</svg>"),
                "{p}"
            );
        }
        if let Some(m) = files["record"].as_str() {
            assert!(index.contains(&format!("href=\"{m}\"")), "{m} not linked");
            recordings.push(out.join(m));
        }
    }
    // Every run but the accelerator's and the mission's records; every pipeline draws.
    assert_eq!(recordings.len(), runs.len() - 3, "{names:?}");
    let read = Command::new(common::mcap_python())
        .arg("-c")
        .arg(READER)
        .args(&recordings)
        .output()
        .expect("python runs");
    assert!(
        read.status.success(),
        "{}",
        String::from_utf8_lossy(&read.stderr)
    );
    let read: Value = serde_json::from_slice(&read.stdout).unwrap();
    for m in &recordings {
        let r = &read[s(m)];
        assert!(r["error"].is_null(), "{}: {}", m.display(), r["error"]);
        assert!(r["messages"].as_u64().unwrap() > 0, "{}: {r}", m.display());
        assert!(
            !r["topics"].as_array().unwrap().is_empty(),
            "{}",
            m.display()
        );
        assert_eq!(r["ordered"], true, "{}", m.display());
    }
}

#[test]
fn a_demo_folder_that_cannot_be_written_fails_before_any_run() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("a-file");
    std::fs::write(&file, b"not a folder").unwrap();
    let err = fails(&["demo", "--quick", "--out", s(&file)]);
    assert!(err.contains(s(&file)), "{err}");
    assert_eq!(std::fs::read(&file).unwrap(), b"not a folder");
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
}
