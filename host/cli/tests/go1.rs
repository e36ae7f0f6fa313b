//! `inhand teleop go1 run|mission|latency` at the command line: a simulated run into the three
//! simulated robots, a recording with depth, a bad recording, live UDP with garbage, the JSON
//! shapes, bad flags, runs against a simulated Go1 at an address and a simulated myCobot and
//! LIMO on serial ports started by the test, a silent Go1, the mission's Table 4
//! (`docs/teleop/go1.md` sections 1 and 8).

mod common;

use std::net::SocketAddr;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use std::path::Path;

use common::{fails, ok, s};
use inhand_teleop::clock::Time;
use inhand_teleop::transport::udp::{DatagramLimit, UdpSender};
use inhand_teleop_go1::go1::sim::{Go1Faults, Go1Params, Go1Sim, Go1SimConfig};
use serde_json::Value;

fn json(args: &[&str]) -> Value {
    serde_json::from_str(&ok(args)).expect("JSON output")
}

#[test]
fn run_in_simulation_walks_and_switches_to_the_arm() {
    let v = json(&["teleop", "go1", "run", "--json"]);
    assert!(
        v["go1"]
            .as_str()
            .unwrap()
            .starts_with("simulated on 127.0.0.1:")
    );
    assert!(v["frames"].as_u64().unwrap() >= 350);
    assert!(v["stats"]["highcmd_sent"].as_u64().unwrap() > 5000);
    assert!(v["stats"]["highstate_received"].as_u64().unwrap() > 100);
    let modes: Vec<&str> = v["transitions"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t[2].as_str().unwrap())
        .collect();
    assert!(
        modes.contains(&"DOG_MOVE") && modes.contains(&"ARM_HOLD"),
        "{modes:?}"
    );
    assert_eq!(v["transitions"][0][1], "DOG_STOP");
    assert_eq!(
        v["warnings"].as_array().unwrap().len(),
        0,
        "{}",
        v["warnings"]
    );
    // Every robot received: the Go1's packets, the arm's SEND_ANGLES and gripper through the
    // relay, the LIMO's motion frames; none refused.
    let r = &v["robots"];
    assert!(
        r["go1"]["simulated"][0]["accepted"].as_u64().unwrap() > 5000,
        "{r}"
    );
    assert_eq!(r["go1"]["simulated"][0]["bad_crc"], 0);
    let arm = &r["mycobot"];
    assert!(arm["joint_commands_sent"].as_u64().unwrap() > 30, "{arm}");
    assert!(arm["gripper_commands_sent"].as_u64().unwrap() >= 1, "{arm}");
    assert!(
        arm["simulated"]["stats"]["commands"].as_u64().unwrap() > 30,
        "{arm}"
    );
    assert_eq!(arm["simulated"]["stats"]["rejected"], 0);
    assert!(arm["last_reading"]["Ok"].is_array(), "{arm}");
    let limo = &r["limo"];
    assert!(
        limo["simulated"]["stats"]["commands"].as_u64().unwrap() > 100,
        "{limo}"
    );
    assert_eq!(limo["simulated"]["parser"]["bad_checksum"], 0);
    let pose = &limo["simulated"]["pose"];
    assert!(
        pose["x"]
            .as_f64()
            .unwrap()
            .hypot(pose["y"].as_f64().unwrap())
            > 0.1,
        "{limo}"
    );
}

/// A recording of the synthetic operator seen by the depth camera, each hand carrying the
/// depth at its keypoints (`depth_m`), as a user's depth camera would give it.
fn depth_recording(path: &Path, seconds: f64) {
    use inhand_teleop::landmarks::{NoiseConfig, SyntheticSource};
    use inhand_teleop::operator::{Operator, Profile};
    use inhand_teleop_go1::depth::DepthCamera;
    use inhand_teleop_go1::pipeline::default_script;
    let op = Operator::with_camera(
        Profile::builtin("adult_m").unwrap(),
        &default_script(2).unwrap(),
        2,
        DepthCamera::d435i().intrinsics().operator_camera().unwrap(),
    );
    // A depth camera without noise: every hand carries the true depth at its keypoints.
    let noise = NoiseConfig {
        depth_sigma_mm: Some(0.0),
        ..NoiseConfig::clean()
    }
    .validate()
    .unwrap();
    let mut src = SyntheticSource::new(op, noise, 2, Some(seconds));
    let mut out = String::new();
    while let Some(sf) = src.next_frame() {
        out.push_str(&sf.frame.to_json());
        out.push('\n');
    }
    std::fs::write(path, out).unwrap();
}

#[test]
fn run_from_a_recording_with_depth_walks_and_drives_the_robots() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("depth.jsonl");
    depth_recording(&rec, 8.0);
    let v = json(&["teleop", "go1", "run", "--landmarks", s(&rec), "--json"]);
    assert!(
        v["input"].as_str().unwrap().starts_with("recording"),
        "{}",
        v["input"]
    );
    let st = &v["stats"];
    let (hands, lifted) = (
        st["hand_frames"].as_u64().unwrap(),
        st["lifted_frames"].as_u64().unwrap(),
    );
    assert!(hands > 150 && lifted as f64 > 0.9 * hands as f64, "{st}");
    assert!(
        v["transitions"]
            .as_array()
            .unwrap()
            .iter()
            .any(|t| t[2] == "DOG_MOVE"),
        "{}",
        v["transitions"]
    );
    assert!(
        v["robots"]["limo"]["simulated"]["stats"]["commands"]
            .as_u64()
            .unwrap()
            > 100
    );
    assert_eq!(v["input_stats"]["dropped"]["json"], 0);
}

#[test]
fn a_bad_recording_is_refused_naming_the_file_and_the_line() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("bad.jsonl");
    depth_recording(&rec, 0.5);
    let mut text = std::fs::read_to_string(&rec).unwrap();
    let good = text.lines().count();
    text.push_str("{\"t_ms\": 900, \"hands\": [\n");
    std::fs::write(&rec, text).unwrap();
    let err = fails(&["teleop", "go1", "run", "--landmarks", s(&rec)]);
    assert!(
        err.contains(&format!("{}:{}", rec.display(), good + 1)),
        "{err}"
    );
    let err = fails(&["teleop", "go1", "run", "--landmarks", "no-such.jsonl"]);
    assert!(err.contains("no-such.jsonl"), "{err}");
    fails(&[
        "teleop",
        "go1",
        "run",
        "--landmarks",
        s(&rec),
        "--operator",
        "adult_f",
    ]);
}

#[test]
fn run_takes_live_udp_landmarks_and_counts_garbage() {
    use inhand_teleop::landmarks::{LandmarkSource, NoiseConfig, SyntheticSource};
    use inhand_teleop::operator::{Operator, Profile};
    use inhand_teleop_go1::pipeline::default_script;
    use std::net::UdpSocket;
    use std::process::{Command, Stdio};

    let addr = UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .to_string();
    let mut child = Command::new(env!("CARGO_BIN_EXE_inhand"))
        .args([
            "teleop",
            "go1",
            "run",
            "--udp",
            &addr,
            "--seconds",
            "4",
            "--json",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let op = Operator::new(
        Profile::load("adult_m").unwrap(),
        &default_script(1).unwrap(),
        1,
    );
    let noise = NoiseConfig::clean().validate().unwrap();
    let mut source = SyntheticSource::new(op, noise, 1, None);
    let sender = UdpSocket::bind("127.0.0.1:0").unwrap();
    let start = Instant::now();
    let mut sent = 0u32;
    while child.try_wait().unwrap().is_none() {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "the run did not end"
        );
        if let Some(f) = source.poll() {
            sender.send_to(f.to_json().as_bytes(), &addr).unwrap();
            sent += 1;
        }
        if sent.is_multiple_of(10) {
            sender
                .send_to(b"{\"t_ms\": 1, \"hands\": [", &addr)
                .unwrap();
            sender.send_to(&[0xFF, 0x00, 0x13], &addr).unwrap();
        }
        std::thread::sleep(Duration::from_millis(33));
    }
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(
        v["input"].as_str().unwrap().contains(&addr),
        "{}",
        v["input"]
    );
    let input = &v["input_stats"];
    assert!(input["delivered"].as_u64().unwrap() >= 40, "{input}");
    assert!(input["dropped"]["json"].as_u64().unwrap() >= 4, "{input}");
    assert!(
        v["stats"]["hand_frames"].as_u64().unwrap() >= 40,
        "{}",
        v["stats"]
    );
    // Webcam frames without depth: the gestures act, the base and the arm get no motion, and
    // the run says so.
    assert!(
        v["warnings"]
            .as_array()
            .unwrap()
            .iter()
            .any(|w| w.as_str().unwrap().contains("depth_m")),
        "{}",
        v["warnings"]
    );
    assert!(v["robots"]["go1"]["highcmd_sent"].as_u64().unwrap() > 1000);
}

/// A simulated robot on the far end of a pseudo-terminal, ticked on the wall clock in a thread
/// until `stop`; the CLI opens the near end by path.
fn serial_robot<R: Send + 'static>(
    stop: Arc<AtomicBool>,
    mut tick: impl FnMut(Time) -> R + Send + 'static,
) -> std::thread::JoinHandle<R> {
    std::thread::spawn(move || {
        let start = Instant::now();
        loop {
            let r = tick(Time::ZERO.saturating_add(start.elapsed()));
            if stop.load(Ordering::Relaxed) || start.elapsed() > Duration::from_secs(120) {
                return r;
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    })
}

#[test]
fn run_drives_a_mycobot_and_a_limo_on_serial_ports() {
    use inhand_teleop_go1::limo::sim::{LimoBase, LimoConfig, LimoParams, LimoSim};
    use inhand_teleop_go1::mycobot::sim::{Arm, ArmConfig, ArmFaults, ArmParams, MyCobotSim};
    use serialport::{SerialPort, TTYPort};

    let (arm_end, arm_port) = TTYPort::pair().unwrap();
    let (limo_end, limo_port) = TTYPort::pair().unwrap();
    let arm_path = arm_port.name().unwrap();
    let limo_path = limo_port.name().unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let mut arm = MyCobotSim::new(
        Arm::new(
            ArmConfig::new(ArmParams::default()).unwrap(),
            ArmFaults::default(),
        ),
        arm_end,
    );
    let arm_thread = serial_robot(stop.clone(), move |now| {
        arm.tick(now).unwrap();
        (arm.arm().stats(), arm.arm().angles())
    });
    let mut limo = LimoSim::new(
        LimoBase::new(LimoConfig::new(LimoParams::default()).unwrap()),
        limo_end,
    );
    let limo_thread = serial_robot(stop.clone(), move |now| {
        limo.tick(now).unwrap();
        (limo.base().stats(), limo.base().pose())
    });
    let v = json(&[
        "teleop",
        "go1",
        "run",
        "--mycobot",
        &arm_path,
        "--limo",
        &limo_path,
        "--seconds",
        "12",
        "--json",
    ]);
    stop.store(true, Ordering::Relaxed);
    let (arm_stats, angles) = arm_thread.join().unwrap();
    let (limo_stats, pose) = limo_thread.join().unwrap();
    drop((arm_port, limo_port));
    let arm = &v["robots"]["mycobot"];
    assert!(arm["port"].as_str().unwrap().contains(&arm_path), "{arm}");
    assert!(arm["simulated"].is_null());
    assert!(arm["serial"]["handshakes"].as_u64().unwrap() >= 1, "{arm}");
    assert!(
        arm_stats.commands > 30 && arm_stats.rejected == 0,
        "{arm_stats:?}"
    );
    assert!(angles.iter().any(|a| a.abs() > 1.0), "{angles:?}");
    assert!(arm["last_reading"]["Ok"].is_array(), "{arm}");
    let limo = &v["robots"]["limo"];
    assert!(
        limo["serial"]["handshakes"].as_u64().unwrap() >= 1,
        "{limo}"
    );
    assert!(
        limo["feedback_parser"]["frames"].as_u64().unwrap() > 50,
        "{limo}"
    );
    assert!(
        limo_stats.commands > 100 && limo_stats.mode_configs >= 1,
        "{limo_stats:?}"
    );
    assert!(pose.x.hypot(pose.y) > 0.1, "{pose:?}");
    // The run ends with zero velocity: the base has stopped.
    assert!(pose.vx.hypot(pose.vy) < 0.05, "{pose:?}");
    assert_eq!(v["stats"]["halts"], 1);
}

#[test]
fn run_plots_and_prints_text() {
    let dir = tempfile::tempdir().unwrap();
    let plot = dir.path().join("run.svg");
    let out = ok(&[
        "teleop",
        "go1",
        "run",
        "--seconds",
        "3",
        "--plot",
        plot.to_str().unwrap(),
    ]);
    assert!(out.contains("go1 run:"), "{out}");
    assert!(std::fs::read_to_string(&plot).unwrap().contains("<svg"));
}

#[test]
fn bad_flags_are_refused() {
    fails(&["teleop", "go1", "run", "--seconds", "-3"]);
    fails(&["teleop", "go1", "run", "--go1", "not-an-address"]);
    fails(&["teleop", "go1", "run", "--no-such-flag"]);
    let err = fails(&["teleop", "go1", "run", "--udp", "192.0.2.1:5005"]);
    assert!(err.contains("loopback"), "{err}");
    // A missing port is retried as an unplugged one: warned about, and the run goes on.
    let v = json(&[
        "teleop",
        "go1",
        "run",
        "--mycobot",
        "/dev/no-such-port",
        "--seconds",
        "1",
        "--json",
    ]);
    assert!(
        v["robots"]["mycobot"]["serial"]["open_failures"]
            .as_u64()
            .unwrap()
            >= 1,
        "{}",
        v["robots"]["mycobot"]
    );
    assert!(
        v["warnings"]
            .as_array()
            .unwrap()
            .iter()
            .any(|w| w.as_str().unwrap().contains("myCobot")),
        "{}",
        v["warnings"]
    );
    fails(&["teleop", "go1", "mission", "--trials", "0"]);
}

#[test]
fn run_against_an_addressed_go1_started_by_the_test() {
    let state_port = {
        let s = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
        s.local_addr().unwrap().port()
    };
    let limit = DatagramLimit::new(2048).unwrap();
    let out = UdpSender::new(SocketAddr::from(([127, 0, 0, 1], state_port)), limit).unwrap();
    let mut sim = Go1Sim::bind(
        SocketAddr::from(([127, 0, 0, 1], 0)),
        Go1SimConfig::new(Go1Params::default()).unwrap(),
        Go1Faults::default(),
        out,
    )
    .unwrap();
    let addr = sim.local_addr();
    let stop = Arc::new(AtomicBool::new(false));
    let flag = stop.clone();
    let robot = std::thread::spawn(move || {
        let start = Instant::now();
        while !flag.load(Ordering::Relaxed) && start.elapsed() < Duration::from_secs(120) {
            let now = Time::ZERO.saturating_add(start.elapsed());
            sim.tick(now).unwrap();
            std::thread::sleep(Duration::from_millis(1));
        }
        sim.robot().stats()
    });
    let v = json(&[
        "teleop",
        "go1",
        "run",
        "--go1",
        &addr.to_string(),
        "--state-port",
        &state_port.to_string(),
        "--seconds",
        "3",
        "--json",
    ]);
    stop.store(true, Ordering::Relaxed);
    let stats = robot.join().unwrap();
    assert_eq!(v["go1"].as_str().unwrap(), addr.to_string());
    assert!(stats.accepted > 100, "{stats:?}");
    assert!(v["stats"]["highcmd_sent"].as_u64().unwrap() > 1000);
}

#[test]
fn a_silent_go1_is_warned_about_and_the_run_exits_0() {
    let mute = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let v = json(&[
        "teleop",
        "go1",
        "run",
        "--go1",
        &mute.local_addr().unwrap().to_string(),
        "--seconds",
        "2",
        "--json",
    ]);
    assert_eq!(v["go1_health"], "NoState");
    assert!(v["warnings"][0].as_str().unwrap().contains("no HighState"));
}

#[test]
fn mission_prints_table_4_as_json() {
    let v = json(&[
        "teleop", "go1", "mission", "--trials", "15", "--seed", "1", "--json",
    ]);
    let trials = v["trials"].as_array().unwrap();
    assert_eq!(trials.len(), 15);
    for t in trials {
        for k in ["trial", "success", "time_s", "failure"] {
            assert!(t.get(k).is_some(), "{t}");
        }
    }
    assert!(v["summary"]["completed"].as_u64().unwrap() >= 13);
    assert_eq!(v["summary"]["paper_mean_time_s"], 57.69);
}

#[test]
fn latency_reports_the_gru_share() {
    let v = json(&["teleop", "go1", "latency", "--json"]);
    assert!(v["frames"].as_u64().unwrap() > 500);
    let mean = v["mean_ms"].as_f64().unwrap();
    let gru = v["gru_mean_ms"].as_f64().unwrap();
    assert!(mean > 0.0 && gru > 0.0 && gru <= mean, "{v}");
    assert_eq!(v["paper_mean_ms"], 29.77);
}
