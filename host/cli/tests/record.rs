//! `--record FILE.mcap` and `--pcap FILE` of the run commands, read back by the tools their
//! users have: each command's MCAP with the `mcap` Python package (every message validated
//! against its channel's JSON Schema with Python's `jsonschema`) and with our own reader; a
//! file cut short still gives back its finished chunks; a path that cannot be written fails
//! before the run; the scenario's capture and the UDP captures of the teleop runs decode in
//! `tshark` as the code sent them.

mod common;

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;
use std::process::Command;

use common::{fails, ok, s};
use inhand_teleop::runtime::record::Recording;
use inhand_tests::tshark::{self, FLAGGED, number};
use serde_json::Value;

/// Reads an MCAP file with the `mcap` package (the non-seeking reader, so a file without its
/// summary reads up to the cut) and validates each message against its channel's schema.
const READER: &str = r#"
import base64, json, sys
import jsonschema
from mcap.reader import make_reader
out = {"topics": {}, "error": None}
validators = {}
try:
    with open(sys.argv[1], "rb") as f:
        reader = make_reader(f, validate_crcs=True) if sys.argv[2] == "whole" else None
        if reader is None:
            from mcap.reader import NonSeekingReader
            reader = NonSeekingReader(f, validate_crcs=True)
        # In file order: a cut file has no end for a log-time merge to wait for.
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            t = out["topics"].setdefault(channel.topic, {
                "count": 0, "schema": schema.name, "schema_encoding": schema.encoding,
                "message_encoding": channel.message_encoding, "ordered": True,
                "invalid": 0, "first_invalid": None, "last_ns": 0, "png": 0})
            if channel.topic not in validators:
                s = json.loads(schema.data)
                jsonschema.Draft202012Validator.check_schema(s)
                validators[channel.topic] = jsonschema.Draft202012Validator(s)
            msg = json.loads(message.data)
            errors = list(validators[channel.topic].iter_errors(msg))
            if errors:
                t["invalid"] += 1
                t["first_invalid"] = t["first_invalid"] or errors[0].message
            if schema.name == "foxglove.CompressedImage":
                if base64.b64decode(msg["data"], validate=True)[:8] == b"\x89PNG\r\n\x1a\n":
                    t["png"] += 1
            if message.log_time < t["last_ns"]:
                t["ordered"] = False
            t["last_ns"] = message.log_time
            t["count"] += 1
except Exception as e:
    out["error"] = type(e).__name__ + ": " + str(e)
print(json.dumps(out))
"#;

/// What the `mcap` package reads of `path` (`whole`: with its summary, else up to a cut).
fn py_read(path: &Path, whole: bool) -> Value {
    let out = Command::new(common::mcap_python())
        .args(["-c", READER, s(path), if whole { "whole" } else { "cut" }])
        .output()
        .expect("python runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

/// Checks a whole recording with both readers; returns the message count per topic.
fn check(path: &Path, topics: &[(&str, &str)]) -> BTreeMap<String, u64> {
    let py = py_read(path, true);
    assert!(py["error"].is_null(), "{}: {}", path.display(), py["error"]);
    let ours = Recording::open(path).unwrap();
    let got: Vec<&str> = ours.topics().collect();
    let mut want: Vec<&str> = topics.iter().map(|(t, _)| *t).collect();
    want.sort();
    assert_eq!(got, want, "{}", path.display());
    let mut counts = BTreeMap::new();
    for (topic, schema) in topics {
        let t = &py["topics"][topic];
        let n = t["count"].as_u64().unwrap_or(0);
        assert!(n > 0, "{topic}: no messages");
        assert_eq!(t["schema"], *schema, "{topic}");
        assert_eq!(t["schema_encoding"], "jsonschema", "{topic}");
        assert_eq!(t["message_encoding"], "json", "{topic}");
        assert_eq!(t["invalid"], 0, "{topic}: {}", t["first_invalid"]);
        assert_eq!(t["ordered"], true, "{topic}: log times go back");
        let mine = ours.topic(topic);
        assert_eq!(mine.len() as u64, n, "{topic}");
        assert!(mine.windows(2).all(|w| w[0].time <= w[1].time), "{topic}");
        assert!(
            mine.iter()
                .enumerate()
                .all(|(i, m)| m.sequence as usize == i),
            "{topic}"
        );
        let info = ours.channel(topic).unwrap();
        assert_eq!(info.schema.as_ref().unwrap().0, *schema);
        if *schema == "foxglove.CompressedImage" {
            assert_eq!(t["png"], t["count"], "{topic}: not every image is a PNG");
        }
        counts.insert(topic.to_string(), n);
    }
    counts
}

const JOINTS: &str = "inhand.JointState";
const DECISION: &str = "inhand.Decision";
const POINTS: &str = "inhand.Points";

#[test]
fn uhand_run_records_features_commands_servos_and_states() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("uhand.mcap");
    ok(&[
        "teleop",
        "uhand",
        "run",
        "--seconds",
        "0.4",
        "--record",
        s(&f),
    ]);
    let n = check(
        &f,
        &[
            ("/uhand/operator/measured", JOINTS),
            ("/uhand/operator/filtered", JOINTS),
            ("/uhand/joint_command", JOINTS),
            ("/uhand/joint_state", JOINTS),
            ("/uhand/decision", DECISION),
        ],
    );
    assert_eq!(n["/uhand/operator/measured"], n["/uhand/joint_command"]);
    assert!(n["/uhand/joint_state"] > n["/uhand/joint_command"]);
}

#[test]
fn go1_run_records_commands_and_decisions() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("go1.mcap");
    ok(&["teleop", "go1", "run", "--seconds", "1", "--record", s(&f)]);
    let n = check(
        &f,
        &[
            ("/go1/base_command", JOINTS),
            ("/mycobot/joint_command", JOINTS),
            ("/go1/decision", DECISION),
        ],
    );
    assert_eq!(n["/go1/base_command"], n["/mycobot/joint_command"]);
}

#[test]
fn lwr_run_records_markers_joints_and_phases() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("lwr.mcap");
    ok(&[
        "teleop",
        "lwr",
        "run",
        "--frames",
        "20",
        "--clutter",
        "0",
        "--record",
        s(&f),
    ]);
    let n = check(
        &f,
        &[
            ("/lwr/operator/markers", POINTS),
            ("/lwr/joint_state", JOINTS),
            ("/lwr/hand/joint_state", JOINTS),
            ("/lwr/ee", POINTS),
            ("/lwr/decision", DECISION),
        ],
    );
    assert_eq!(n["/lwr/operator/markers"], 20);
    assert_eq!(n["/lwr/joint_state"], n["/lwr/hand/joint_state"]);
}

#[test]
fn highspeed_run_records_points_joints_and_labels() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("hs.mcap");
    ok(&[
        "teleop",
        "highspeed",
        "run",
        "--frames",
        "300",
        "--cnn",
        "oracle",
        "--record",
        s(&f),
    ]);
    let n = check(
        &f,
        &[
            ("/highspeed/operator/points", POINTS),
            ("/highspeed/joint_state", JOINTS),
            ("/highspeed/joint_command", JOINTS),
            ("/highspeed/decision", DECISION),
        ],
    );
    assert_eq!(n["/highspeed/operator/points"], 300);
}

/// The MCAP chunk that byte `cut` falls inside (its offset) and the number of message records
/// of it that lie whole before the cut (MCAP framing: opcode u8, length u64 LE; a chunk holds
/// start and end time u64, uncompressed size u64, CRC u32, compression string, then its
/// records as a u64-length byte array; ours are uncompressed).
fn whole_messages_in_cut_chunk(file: &[u8], cut: usize) -> (usize, u64) {
    const CHUNK: u8 = 0x06;
    const MESSAGE: u8 = 0x05;
    let u32_at =
        |b: &[u8], at: usize| u32::from_le_bytes(b[at..at + 4].try_into().unwrap()) as usize;
    let u64_at =
        |b: &[u8], at: usize| u64::from_le_bytes(b[at..at + 8].try_into().unwrap()) as usize;
    let mut at = 8; // magic
    while at + 9 <= file.len() {
        let (op, len) = (file[at], u64_at(file, at + 1));
        let end = at + 9 + len;
        if end > cut {
            assert_eq!(
                op, CHUNK,
                "the cut at {cut} falls in a record of opcode {op:#x}"
            );
            let body = at + 9 + 8 + 8 + 8 + 4;
            let compression = u32_at(file, body);
            assert_eq!(compression, 0, "uncompressed chunks");
            let mut r = body + 4 + 8;
            let mut n = 0;
            while r + 9 <= cut {
                let (op, len) = (file[r], u64_at(file, r + 1));
                if r + 9 + len > cut {
                    break;
                }
                n += u64::from(op == MESSAGE);
                r += 9 + len;
            }
            return (at, n);
        }
        at = end;
    }
    panic!("the cut at {cut} is past the last record");
}

/// The Ethernet frames of a little-endian nanosecond pcap file.
fn pcap_frames(bytes: &[u8]) -> Vec<&[u8]> {
    assert_eq!(
        &bytes[..4],
        &0xa1b2_3c4du32.to_le_bytes(),
        "nanosecond magic"
    );
    assert_eq!(u32::from_le_bytes(bytes[20..24].try_into().unwrap()), 1);
    let mut at = 24;
    let mut out = Vec::new();
    while at < bytes.len() {
        let len = u32::from_le_bytes(bytes[at + 8..at + 12].try_into().unwrap()) as usize;
        out.push(&bytes[at + 16..at + 16 + len]);
        at += 16 + len;
    }
    out
}

#[test]
fn scenario_records_images_counts_process_data_and_captures_ethercat() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("catch.mcap");
    let p = dir.path().join("catch.pcap");
    ok(&[
        "scenario",
        "catch",
        "--trials",
        "1",
        "--record",
        s(&f),
        "--pcap",
        s(&p),
    ]);
    let names = [
        "/hand/camera/thumb",
        "/hand/camera/index",
        "/hand/camera/middle",
        "/hand/camera/ring",
        "/hand/camera/little",
    ];
    let mut topics: Vec<(&str, &str)> = names
        .iter()
        .map(|t| (*t, "foxglove.CompressedImage"))
        .collect();
    topics.extend([
        ("/hand/pixel_counts", "inhand.PixelCount"),
        ("/hand/ethercat", "inhand.ProcessData"),
        ("/hand/trigger", DECISION),
    ]);
    let n = check(&f, &topics);
    let images: u64 = names.iter().map(|t| n[*t]).sum();
    assert!(images <= n["/hand/pixel_counts"]);

    // Cut the file: both readers give back the same prefix of every topic.
    let bytes = std::fs::read(&f).unwrap();
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 3 / 5]).unwrap();
    let py = py_read(&cut, false);
    assert!(!py["error"].is_null(), "a cut file reads to its end");
    let (ours, error) = Recording::recover(&bytes[..bytes.len() * 3 / 5], &cut).unwrap();
    assert!(error.is_some());
    let whole = Recording::open(&f).unwrap();
    let mut kept = 0;
    let mut recovered = 0;
    for (topic, _) in &topics {
        let py_n = py["topics"][topic]["count"].as_u64().unwrap_or(0);
        let mine = ours.topic(topic);
        // Both are a prefix of the whole file's messages; ours may be longer (below).
        assert!(py_n <= mine.len() as u64, "{topic}");
        assert_eq!(mine, &whole.topic(topic)[..mine.len()], "{topic}");
        assert_eq!(py["topics"][topic]["invalid"].as_u64().unwrap_or(0), 0);
        kept += py_n;
        recovered += mine.len() as u64;
    }
    let total: u64 = n.values().sum();
    assert!(kept > 0 && kept < total, "{kept} of {total}");
    // The difference: our chunks are not compressed, and a cut inside a chunk leaves the
    // message records before it whole. Python's reader needs the whole chunk record before it
    // yields any of its messages; ours (the `mcap` crate's stream) yields each whole message
    // record of the cut chunk too (their bytes are what was written, but the chunk's CRC,
    // which covers the whole chunk, cannot be checked).
    let (cut_at, in_cut_chunk) = whole_messages_in_cut_chunk(&bytes, bytes.len() * 3 / 5);
    assert!(
        in_cut_chunk > 0,
        "the cut at {cut_at} falls inside a chunk with messages before it"
    );
    assert_eq!(
        recovered,
        kept + in_cut_chunk,
        "ours = Python's + the cut chunk's whole messages"
    );

    // The capture: tshark flags nothing and decodes every datagram's command, length and
    // working counter as our decoder reads the frames that were written.
    tshark::ensure(Path::new(env!("CARGO_TARGET_TMPDIR")))
        .unwrap_or_else(|e| panic!("tshark: {e}"));
    let cap = std::fs::read(&p).unwrap();
    let frames = pcap_frames(&cap);
    // One sent frame per process-data message, and the frames that came back.
    assert!(frames.len() as u64 >= n["/hand/ethercat"]);
    assert!(frames.len() as u64 <= 2 * n["/hand/ethercat"]);
    let mut expected = Vec::new();
    for fr in &frames {
        let mut with_fcs = fr.to_vec();
        with_fcs.extend(crc32fast::hash(fr).to_le_bytes());
        let ds = inhand_system::ethercat::frame::decode(&with_fcs).unwrap();
        expected.push(
            ds.iter()
                .map(|d| format!("{},{},{}", d.command.code(), d.data.len(), d.wkc))
                .collect::<Vec<_>>()
                .join(";"),
        );
    }
    let tshark = |args: &[&str]| tshark::run(&p, args);
    let bad = tshark(&["-Y", FLAGGED]);
    assert!(bad.trim().is_empty(), "tshark flags packets:\n{bad}");
    let fields = tshark(&[
        "-T",
        "fields",
        "-E",
        "separator=|",
        "-E",
        "occurrence=a",
        "-E",
        "aggregator=,",
        "-e",
        "ecat.cmd",
        "-e",
        "ecat.subframe.length",
        "-e",
        "ecat.cnt",
    ]);
    let decoded: Vec<String> = fields
        .lines()
        .map(|l| {
            let c: Vec<Vec<u64>> = l
                .split('|')
                .map(|x| x.split(',').filter(|v| !v.is_empty()).map(number).collect())
                .collect();
            (0..c[0].len())
                .map(|i| format!("{},{},{}", c[0][i], c[1][i], c[2][i]))
                .collect::<Vec<_>>()
                .join(";")
        })
        .collect();
    assert_eq!(decoded, expected);
}

/// The UDP datagrams of a teleop run's capture as tshark decodes them, every payload decoded
/// as plain data (our protocols have no Wireshark dissector; without this its heuristics
/// claim an 80- or 36-byte payload as some other protocol and call it malformed): checks
/// that tshark flags nothing, that every packet is 127.0.0.1 to 127.0.0.1 and that ports and
/// `data.len` are those written; returns (source port, destination port) -> payload lengths.
fn udp_flows(p: &Path) -> BTreeMap<(u16, u16), Vec<usize>> {
    tshark::ensure(Path::new(env!("CARGO_TARGET_TMPDIR")))
        .unwrap_or_else(|e| panic!("tshark: {e}"));
    let cap = std::fs::read(p).unwrap();
    let frames = pcap_frames(&cap);
    assert!(!frames.is_empty(), "{}: empty", p.display());
    let port = |f: &[u8], at: usize| u16::from_be_bytes([f[at], f[at + 1]]);
    let mut written = Vec::new();
    let mut ports = BTreeSet::new();
    for f in &frames {
        // Ethernet II, IPv4 without options, UDP.
        assert_eq!(&f[12..14], &[0x08, 0x00], "IPv4");
        let (src, dst) = (port(f, 34), port(f, 36));
        ports.extend([src, dst]);
        written.push(format!("127.0.0.1|127.0.0.1|{src}|{dst}|{}", f.len() - 42));
    }
    let decode_as: Vec<String> = ports
        .iter()
        .map(|q| format!("udp.port=={q},data"))
        .collect();
    let mut args: Vec<&str> = Vec::new();
    for d in &decode_as {
        args.extend(["-d", d]);
    }
    let tshark = |extra: &[&str]| tshark::run(p, &[&args[..], extra].concat());
    let bad = tshark(&["-Y", FLAGGED]);
    assert!(bad.trim().is_empty(), "tshark flags packets:\n{bad}");
    let fields = tshark(&[
        "-T",
        "fields",
        "-E",
        "separator=|",
        "-e",
        "ip.src",
        "-e",
        "ip.dst",
        "-e",
        "udp.srcport",
        "-e",
        "udp.dstport",
        "-e",
        "data.len",
    ]);
    let decoded: Vec<String> = fields.lines().map(str::to_string).collect();
    assert_eq!(decoded, written);
    let mut flows: BTreeMap<(u16, u16), Vec<usize>> = BTreeMap::new();
    for f in &frames {
        flows
            .entry((port(f, 34), port(f, 36)))
            .or_default()
            .push(f.len() - 42);
    }
    flows
}

/// Each flow carries one datagram length; returns length -> datagrams.
fn by_length(flows: &BTreeMap<(u16, u16), Vec<usize>>) -> BTreeMap<usize, usize> {
    let mut out = BTreeMap::new();
    for (ports, lens) in flows {
        assert!(lens.iter().all(|l| *l == lens[0]), "{ports:?}: {lens:?}");
        assert!(
            out.insert(lens[0], lens.len()).is_none(),
            "two flows of {}",
            lens[0]
        );
    }
    out
}

#[test]
fn highspeed_run_captures_its_80_byte_datagrams() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("hs.pcap");
    ok(&[
        "teleop",
        "highspeed",
        "run",
        "--frames",
        "300",
        "--cnn",
        "oracle",
        "--pcap",
        s(&p),
    ]);
    let flows = udp_flows(&p);
    let n = by_length(&flows);
    assert_eq!(
        n.keys().copied().collect::<Vec<_>>(),
        [inhand_teleop_highspeed::link::DATAGRAM_LEN]
    );
    // One datagram per processed frame at most (the CNN hand-over starts it).
    assert!((200..=300).contains(&n[&80]), "{n:?}");
}

#[test]
fn lwr_run_captures_t2cmd_and_fri_datagrams() {
    use inhand_teleop_lwr::fri::{CMD_LEN, MSR_LEN};
    use inhand_teleop_lwr::t2cmd::T2CMD_LEN;
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("lwr.pcap");
    ok(&[
        "teleop",
        "lwr",
        "run",
        "--frames",
        "20",
        "--clutter",
        "0",
        "--pcap",
        s(&p),
    ]);
    let n = by_length(&udp_flows(&p));
    assert_eq!(
        n.keys().copied().collect::<Vec<_>>(),
        [T2CMD_LEN, CMD_LEN, MSR_LEN]
    );
    // One T2CMD per camera frame; the FRI answers every measurement but the last few.
    assert_eq!(n[&T2CMD_LEN], 20);
    assert!(n[&MSR_LEN] > 100 && n[&CMD_LEN] + 2 >= n[&MSR_LEN], "{n:?}");
}

#[test]
fn go1_run_captures_highcmd_highstate_and_the_arm_relay() {
    use inhand_teleop::transport::envelope::OVERHEAD;
    use inhand_teleop_go1::go1::highcmd::HIGH_CMD_LEN;
    use inhand_teleop_go1::go1::highstate::HIGH_STATE_LEN;
    use inhand_teleop_go1::mycobot::relay::ARM_PAYLOAD_LEN;
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("go1.pcap");
    let out: Value = serde_json::from_str(&ok(&[
        "teleop",
        "go1",
        "run",
        "--seconds",
        "8",
        "--json",
        "--pcap",
        s(&p),
    ]))
    .unwrap();
    let n = by_length(&udp_flows(&p));
    let envelope = OVERHEAD + ARM_PAYLOAD_LEN;
    assert_eq!(
        n.keys().copied().collect::<BTreeSet<_>>(),
        BTreeSet::from([HIGH_CMD_LEN, HIGH_STATE_LEN, envelope])
    );
    // Loopback loses nothing: every HighCmd captured reached the simulated Go1, every
    // HighState captured is one it sent, every envelope is one arm command.
    let go1 = &out["robots"]["go1"]["simulated"][0];
    assert_eq!(n[&HIGH_CMD_LEN] as u64, go1["received"].as_u64().unwrap());
    assert_eq!(
        n[&HIGH_STATE_LEN] as u64,
        go1["states_sent"].as_u64().unwrap()
    );
    let arm = &out["robots"]["mycobot"];
    assert_eq!(
        n[&envelope] as u64,
        arm["joint_commands_sent"].as_u64().unwrap()
            + arm["gripper_commands_sent"].as_u64().unwrap()
    );
    assert!(n[&envelope] > 0 && n[&HIGH_CMD_LEN] > 1000, "{n:?}");
}

#[test]
fn a_recording_path_that_cannot_be_written_fails_before_the_run() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("no/such/dir/run.mcap");
    for args in [
        vec![
            "teleop",
            "highspeed",
            "run",
            "--frames",
            "300",
            "--cnn",
            "oracle",
        ],
        vec!["teleop", "lwr", "run", "--frames", "5"],
        vec!["scenario", "catch", "--trials", "1"],
    ] {
        let mut a = args.clone();
        a.extend(["--record", s(&bad)]);
        let err = fails(&a);
        assert!(
            err.contains("--record") && err.contains("no/such/dir/run.mcap"),
            "{err}"
        );
    }
    let err = fails(&[
        "scenario",
        "catch",
        "--trials",
        "1",
        "--pcap",
        s(dir.path()),
    ]);
    assert!(err.contains("--pcap"), "{err}");
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
    // A run without UDP refuses a capture rather than writing an empty one.
    let cap = dir.path().join("uhand.pcap");
    let err = fails(&[
        "teleop",
        "uhand",
        "run",
        "--seconds",
        "0.2",
        "--pcap",
        s(&cap),
    ]);
    assert!(
        err.contains("--pcap") && err.contains("no UDP datagram"),
        "{err}"
    );
    assert!(!cap.exists());
}
