use super::*;
use inhand_teleop::landmarks::synthetic::NoiseConfig;

fn config(go1: Go1Target) -> PipelineConfig {
    PipelineConfig {
        go1,
        ..PipelineConfig::simulated(
            Profile::builtin("adult_m").unwrap(),
            default_script(3).unwrap(),
            3,
        )
    }
}

#[test]
fn the_default_script_walks_switches_tracks_and_comes_back() {
    let mut p = Pipeline::new(config(Go1Target::Simulated)).unwrap();
    let recs = p.run().unwrap();
    let st = p.stats();
    println!("{st:?}");
    let modes: Vec<Mode> = recs.iter().map(|r| r.mode).collect();
    assert!(modes.contains(&Mode::DogMove), "never walked");
    assert!(modes.contains(&Mode::ArmTrack), "never tracked");
    let first_arm = modes.iter().position(|m| !m.is_dog()).unwrap();
    // Zero velocity from the switch on: never a velocity in an arm state.
    for r in &recs[first_arm..] {
        if !r.mode.is_dog() {
            assert_eq!(r.cmd, [0.0; 3], "{r:?}");
        }
    }
    assert!(recs.iter().any(|r| r.cmd[0].hypot(r.cmd[1]) > 0.05));
    assert!(
        st.highcmd_sent > 1000 && st.highstate_received > 100,
        "{st:?}"
    );
    assert_eq!(st.unresponsive_stops, 0);
    assert!(
        recs.iter()
            .all(|r| r.cmd.iter().chain(&r.joints).all(|x| x.is_finite()))
    );
    assert_eq!(p.go1_health(), Go1Health::Following);
    // The arm got SEND_ANGLES through the relay and a gripper command for the pinch; the
    // LIMO got the base's motion frames and moved.
    let arm = p.mycobot_report();
    let sim = arm.simulated.unwrap();
    assert!(arm.joint_commands_sent > 30, "{arm:?}");
    assert!(arm.gripper_commands_sent >= 1, "{arm:?}");
    assert!(arm.relay_stats.forwarded > 10, "{arm:?}");
    assert!(
        sim.stats.commands > 10 && sim.stats.rejected == 0,
        "{sim:?}"
    );
    assert!(matches!(arm.last_reading, Some(Ok(_))), "{arm:?}");
    let limo = p.limo_report();
    let base = limo.simulated.unwrap();
    assert!(base.stats.commands > 100, "{limo:?}");
    assert_eq!(base.parser.bad_checksum, 0);
    assert!(base.pose.x.hypot(base.pose.y) > 0.1, "{limo:?}");
}

#[test]
fn recorded_frames_with_depth_take_the_lifting_path() {
    // The synthetic operator's frames, each hand given the true depth at its keypoints.
    let op = Operator::with_camera(
        Profile::builtin("adult_m").unwrap(),
        &default_script(3).unwrap(),
        3,
        DepthCamera::d435i().intrinsics().operator_camera().unwrap(),
    );
    // A depth camera without noise: every hand carries the true depth at its keypoints.
    let noise = NoiseConfig {
        depth_sigma_mm: Some(0.0),
        ..NoiseConfig::clean()
    }
    .validate()
    .unwrap();
    let mut src = SyntheticSource::new(op, noise, 3, Some(6.0));
    let mut frames = Vec::new();
    while let Some(sf) = src.next_frame() {
        frames.push(sf.frame);
    }
    let n = frames.len();
    let mut p = Pipeline::new(PipelineConfig {
        input: InputConfig::Recorded {
            name: "test".into(),
            frames,
        },
        ..config(Go1Target::Simulated)
    })
    .unwrap();
    let recs = p.run().unwrap();
    assert_eq!(recs.len(), n);
    let st = p.stats();
    assert!(
        st.lifted_frames as f64 > 0.9 * st.hand_frames as f64,
        "{st:?}"
    );
    assert!(recs.iter().any(|r| r.mode == Mode::DogMove), "never walked");
    assert!(recs.iter().any(|r| r.cmd[0].hypot(r.cmd[1]) > 0.05));
}

#[test]
fn a_silent_robot_is_warned_about_and_the_run_goes_on() {
    // A bound socket that never answers.
    let mute = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let mut p = Pipeline::new(PipelineConfig {
        seconds: Some(3.0),
        ..config(Go1Target::Address {
            robot: mute.local_addr().unwrap(),
            state_port: 0,
        })
    })
    .unwrap();
    let recs = p.run().unwrap();
    assert!(recs.len() >= 85);
    assert_eq!(p.stats().no_state_warnings, 1);
    assert_eq!(p.go1_health(), Go1Health::NoState);
    assert!(p.stats().highcmd_sent > 1000);
}

#[test]
fn bad_seconds_are_refused() {
    for s in [0.0, -1.0, f64::NAN, 4000.0] {
        assert!(matches!(
            Pipeline::new(PipelineConfig {
                seconds: Some(s),
                ..config(Go1Target::Simulated)
            }),
            Err(PipelineError::Seconds(_))
        ));
    }
}

#[test]
fn a_go1_that_ignores_commands_is_stopped_until_the_next_palm() {
    let mut p = Pipeline::new(config(Go1Target::Simulated)).unwrap();
    assert!(p.set_go1_faults(Go1Faults {
        ignore_commands: true,
        mute: false,
    }));
    let recs = p.run().unwrap();
    assert!(p.stats().unresponsive_stops >= 1, "{:?}", p.stats());
    // A frame that starts stopped by the detector and stays so sends zero.
    let held: Vec<_> = recs
        .windows(2)
        .filter(|w| w[0].go1_stopped && w[1].go1_stopped)
        .collect();
    assert!(held.len() > 10, "{}", held.len());
    for w in held {
        assert_eq!(w[1].cmd, [0.0; 3], "{:?}", w[1]);
    }
}
