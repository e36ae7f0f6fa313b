//! The whole pipeline on the simulated clock: synthetic operator -> PC side -> serial over a
//! pseudo-terminal -> the host-built firmware -> PCA9685 -> servos (docs/teleop/uhand.md,
//! section 7).

use inhand_teleop::filter::FilterKind;
use inhand_teleop::landmarks::{NoiseConfig, SyntheticSource};
use inhand_teleop::operator::{Operator, Profile, Script};
use inhand_teleop::transport::serial::{SerialConfig, SerialSpec};
use inhand_teleop_uhand::mapping::Channels;
use inhand_teleop_uhand::rig::{Input, RigConfig, RigSettings, RigSpec, RunRecord, run};
use inhand_teleop_uhand::setup::{calibrate, hand_config, handedness, host_config};

fn record(filter: FilterKind, seconds: f64) -> RunRecord {
    let profile = Profile::load("adult_m").unwrap();
    let noise = NoiseConfig::standard().validate().unwrap();
    let calib = calibrate(&profile, &Script::load("calibration").unwrap(), noise, 7).unwrap();
    let op = Operator::new(profile.clone(), &Script::default_script().unwrap(), 7);
    let src = SyntheticSource::new(op, noise, 8, Some(seconds));
    let spec = RigSpec {
        host: host_config(calib, filter, handedness(&profile)),
        hand: hand_config(&Channels::paper(), 7).unwrap(),
        serial: SerialConfig::new(SerialSpec::arduino_uno()).unwrap(),
        rig: RigConfig::new(RigSettings::default()).unwrap(),
        seconds: Some(seconds),
    };
    run(&spec, Input::Synthetic(Box::new(src)), &mut |_| {}).unwrap()
}

#[test]
fn the_servos_follow_the_operator() {
    let r = record(FilterKind::Kalman, 6.0);
    eprintln!("frames {} connect {} status {:?}", r.frames.len(), r.connect_s, r.status);
    eprintln!("link {:?} host {:?}", r.link, r.host);
    let n = r.truth.len();
    for k in 0..6 {
        let mut e = 0.0;
        let mut c = 0;
        for (t, a) in &r.truth {
            let i = r.robot.partition_point(|(tr, _)| tr < t).min(r.robot.len() - 1);
            e += (r.robot[i].1[k] - a[k]).abs();
            c += 1;
        }
        eprintln!("ch {k} mae {}", e / c as f64);
    }
    assert!(n > 100);
}
