use proptest::prelude::*;

use super::sweep::{SweepSetup, angle_diff_deg, heading_sweep, spearman, tilt_sweep};
use super::*;
use crate::depth::{DepthSource, LiftedHand};

/// A lifted hand whose wrist, index and middle MCPs give the normal `n` (unit, world frame):
/// the three points lie in the plane orthogonal to `n`, d and c 12 deg apart, ~90 mm long.
fn hand_with_normal(n: [f64; 3]) -> LiftedHand {
    let n = nalgebra::Vector3::from(n).normalize();
    // Two directions in the plane.
    let helper = if n.x.abs() < 0.9 {
        nalgebra::Vector3::x()
    } else {
        nalgebra::Vector3::y()
    };
    let e1 = n.cross(&helper).normalize();
    let e2 = n.cross(&e1);
    let p0 = nalgebra::Vector3::new(0.0, 0.0, 0.4);
    let (a, b) = (6f64.to_radians(), -6f64.to_radians());
    // d x c must be along +n: d = e(a), c = e(b) with e(t) = cos t e2 + sin t e1 gives
    // d x c = sin(b - a) (e1 x e2)... choose the order so that it is +n.
    let e = |t: f64| (e2 * t.cos() + e1 * t.sin()) * 0.09;
    let (mut p5, mut p9) = (p0 + e(a), p0 + e(b));
    let bb = (p5 - p0).cross(&(p9 - p0));
    if bb.dot(&n) < 0.0 {
        std::mem::swap(&mut p5, &mut p9);
    }
    let mut world = [[0.0; 3]; 21];
    world[0] = p0.into();
    world[5] = p5.into();
    world[9] = p9.into();
    for k in [1, 13, 17] {
        world[k] = p0.into();
    }
    // Straight index and middle fingers: the tips twice as far from the wrist as the MCPs.
    world[8] = (p0 + (p5 - p0) * 2.0).into();
    world[12] = (p0 + (p9 - p0) * 2.0).into();
    LiftedHand {
        camera_m: world.map(|[x, y, z]| [-y, x, z]),
        world_m: world,
        source: [DepthSource::Measured; 21],
        palm_depth_m: 0.4,
        palm_held: false,
    }
}

/// The unit normal tilted by `tilt` from straight down toward heading `h` (world frame).
fn normal(h_deg: f64, tilt_deg: f64) -> [f64; 3] {
    let (h, t) = (h_deg.to_radians(), tilt_deg.to_radians());
    [t.sin() * h.cos(), t.sin() * h.sin(), -t.cos()]
}

fn joy(mode: TurnMode) -> Joystick {
    Joystick::new(JoystickConfig {
        mode,
        ..JoystickConfig::default()
    })
    .unwrap()
}

#[test]
fn heading_and_speed_follow_the_normal() {
    let mut j = joy(TurnMode::TranslateOnly);
    let out = j.process(Some(&hand_with_normal(normal(30.0, 27.5))), 1.0 / 30.0);
    assert_eq!(out.status, JoyStatus::Active);
    assert!((out.raw_heading_deg.unwrap() - 30.0).abs() < 1e-9);
    assert!((out.tilt_deg.unwrap() - 27.5).abs() < 1e-9);
    // (27.5 - 10) / (45 - 10) = 0.5.
    assert!((out.v_norm - 0.5).abs() < 1e-9);
    assert!((out.vx_mps - 0.2 * 30f64.to_radians().cos()).abs() < 1e-9);
    assert!((out.vy_mps - 0.2 * 30f64.to_radians().sin()).abs() < 1e-9);
    assert_eq!(out.yaw_rad_s, 0.0);
    // A step to 60 deg: the filtered tilt rises without overshoot and saturates the speed
    // within half a second (a 2 Hz one-pole: 1 - exp(-2 pi 2 0.5) = 0.998 of the step).
    let mut prev = out.v_norm;
    for _ in 0..15 {
        let o = j.process(Some(&hand_with_normal(normal(30.0, 60.0))), 1.0 / 30.0);
        assert!(o.v_norm >= prev && o.v_norm <= 1.0);
        prev = o.v_norm;
    }
    assert_eq!(prev, 1.0);
    let fresh = joy(TurnMode::TranslateOnly)
        .process(Some(&hand_with_normal(normal(30.0, 60.0))), 1.0 / 30.0);
    assert_eq!(fresh.v_norm, 1.0);
}

#[test]
fn the_heading_never_jumps_at_the_wrap() {
    let mut j = joy(TurnMode::TranslateOnly);
    let mut prev = None;
    // 350 -> 10 deg and back, 1 deg per frame.
    let path: Vec<f64> = (0..=20)
        .map(|k| 350.0 + k as f64)
        .chain((0..=20).rev().map(|k| 350.0 + k as f64))
        .collect();
    for h in path {
        let out = j.process(
            Some(&hand_with_normal(normal(wrap_deg(h), 30.0))),
            1.0 / 30.0,
        );
        let got = out.heading_deg.unwrap();
        assert!((0.0..360.0).contains(&got));
        if let Some(p) = prev {
            assert!(angle_diff_deg(got, p).abs() < 2.0, "{p} -> {got}");
        }
        prev = Some(got);
    }
}

#[test]
fn flat_edge_on_degenerate_away_and_missing_hands_stop_and_hold_the_heading() {
    let mut j = joy(TurnMode::TranslateOnly);
    let first = j.process(Some(&hand_with_normal(normal(100.0, 30.0))), 1.0 / 30.0);
    let h = first.heading_deg.unwrap();
    let zero = |o: &JoystickOutput| {
        o.v_norm == 0.0 && o.vx_mps == 0.0 && o.vy_mps == 0.0 && o.yaw_rad_s == 0.0
    };

    let flat = j.process(Some(&hand_with_normal(normal(250.0, 5.0))), 1.0 / 30.0);
    assert_eq!(flat.status, JoyStatus::DeadZone);
    assert!(zero(&flat) && flat.heading_deg == Some(h));

    let edge = j.process(Some(&hand_with_normal(normal(250.0, 80.0))), 1.0 / 30.0);
    assert_eq!(edge.status, JoyStatus::EdgeOn);
    assert!(zero(&edge) && edge.heading_deg == Some(h));

    let away = j.process(Some(&hand_with_normal([0.2, 0.1, 0.9])), 1.0 / 30.0);
    assert_eq!(away.status, JoyStatus::PalmAway);
    assert!(zero(&away));

    // A fist-like collapse: the three points on one line, and all on one point.
    let mut line = hand_with_normal(normal(0.0, 30.0));
    line.world_m[9] = [
        2.0 * line.world_m[5][0] - line.world_m[0][0],
        2.0 * line.world_m[5][1] - line.world_m[0][1],
        2.0 * line.world_m[5][2] - line.world_m[0][2],
    ];
    let out = j.process(Some(&line), 1.0 / 30.0);
    assert_eq!(out.status, JoyStatus::Degenerate);
    assert!(zero(&out) && out.heading_deg == Some(h));
    let mut point = line;
    point.world_m[5] = point.world_m[0];
    point.world_m[9] = point.world_m[0];
    assert_eq!(
        j.process(Some(&point), 1.0 / 30.0).status,
        JoyStatus::Degenerate
    );
    let mut nan = line;
    nan.world_m[5] = [f64::NAN; 3];
    let out = j.process(Some(&nan), f64::NAN);
    assert_eq!(out.status, JoyStatus::Degenerate);
    assert!(zero(&out));

    // The index finger curled back over its MCP: its depth there is the finger's.
    let mut curled = hand_with_normal(normal(0.0, 30.0));
    curled.world_m[8] = curled.world_m[5];
    let out = j.process(Some(&curled), 1.0 / 30.0);
    assert_eq!(out.status, JoyStatus::Curled);
    assert!(zero(&out) && out.heading_deg == Some(h));
    // A tip outside the image is not held against the hand.
    curled.source[8] = DepthSource::OutsideImage;
    assert_eq!(
        j.process(Some(&curled), 1.0 / 30.0).status,
        JoyStatus::Active
    );

    let mut outside = hand_with_normal(normal(0.0, 30.0));
    outside.source[5] = DepthSource::OutsideImage;
    assert_eq!(
        j.process(Some(&outside), 1.0 / 30.0).status,
        JoyStatus::MissingKeypoints
    );
}

/// Through the depth camera: a fist or a flexed index finger hides the MCPs under the fingers
/// (their depth reads 25-55 mm nearer than the palm), which would tilt the normal by tens of
/// degrees; the joystick stops instead. The open hand steers.
#[test]
fn a_fist_seen_by_the_depth_camera_stops_rather_than_steering_on_its_fingers() {
    use crate::depth::{DepthCamera, DepthInput, LiftConfig, Lifter};
    use inhand_teleop::operator::{Operator, Profile, Script, palm_tilt};
    let cam = DepthCamera::d435i();
    let intr = *cam.intrinsics();
    for (pose, want) in [
        ("open", JoyStatus::Active),
        ("fist", JoyStatus::Curled),
        ("index_flex", JoyStatus::Curled),
    ] {
        let script =
            Script::from_toml(&format!("name = \"p\"\n[[step]]\npose = \"{pose}\"\n"), "p")
                .unwrap();
        let op = Operator::with_camera(
            Profile::builtin("adult_m").unwrap(),
            &script,
            7,
            intr.operator_camera().unwrap(),
        )
        .with_attitude(palm_tilt(1.0, 20f64.to_radians()));
        let t = op.sample(0.5);
        let z0 = t.keypoints[0][2];
        let lm: [[f64; 3]; 21] = std::array::from_fn(|k| {
            [
                t.pixels[k][0] / 640.0,
                t.pixels[k][1] / 480.0,
                (t.keypoints[k][2] - z0) * 615.0 / (z0 * 640.0),
            ]
        });
        let centres: [[f64; 2]; 21] = std::array::from_fn(|k| t.pixels[k]);
        let img = cam.render_windows(&cam.scene(&t, op.profile().scale(), 2), &centres, 2);
        let hand = Lifter::new(LiftConfig::default(), intr)
            .unwrap()
            .lift(&lm, DepthInput::Image(&img))
            .unwrap();
        let out = joy(TurnMode::TranslateOnly).process(Some(&hand), 1.0 / 30.0);
        assert_eq!(out.status, want, "{pose}");
        if want == JoyStatus::Active {
            assert!((out.tilt_deg.unwrap() - 20.0).abs() < 3.0, "{out:?}");
        } else {
            assert_eq!(out.v_norm, 0.0);
        }
    }
}

#[test]
fn a_lost_hand_keeps_the_last_velocity_for_the_hold_then_stops() {
    let mut j = joy(TurnMode::TranslateOnly);
    let go = j.process(Some(&hand_with_normal(normal(45.0, 40.0))), 1.0 / 30.0);
    assert!(go.v_norm > 0.5);
    let dt = 1.0 / 30.0;
    let mut held = 0;
    for _ in 0..10 {
        let o = j.process(None, dt);
        assert_eq!(o.status, JoyStatus::NoHand);
        if o.vx_mps != 0.0 {
            assert_eq!((o.vx_mps, o.vy_mps), (go.vx_mps, go.vy_mps));
            held += 1;
        } else {
            assert_eq!(o.v_norm, 0.0);
        }
    }
    // 0.1 s at 30 fps: three frames held.
    assert_eq!(held, 3);
}

#[test]
fn turn_modes_apply_the_paper_rules_in_their_sectors() {
    let dt = 1.0 / 30.0;
    // (-, +, -): theta1 = 135 deg, turns right (clockwise, negative yaw).
    let right = hand_with_normal(normal(135.0, 40.0));
    let left = hand_with_normal(normal(225.0, 40.0));
    let ahead = hand_with_normal(normal(45.0, 40.0));
    let shallow = hand_with_normal(normal(135.0, 25.0));

    let t = joy(TurnMode::TranslateOnly).process(Some(&right), dt);
    assert_eq!(t.yaw_rad_s, 0.0);
    assert!(t.vx_mps < 0.0 && t.vy_mps > 0.0);

    let p = joy(TurnMode::PaperLiteral).process(Some(&right), dt);
    assert!(p.yaw_rad_s < 0.0 && p.vx_mps == 0.0 && p.vy_mps == 0.0);
    assert!((p.yaw_rad_s + p.v_norm * 0.78).abs() < 1e-12);
    let p = joy(TurnMode::PaperLiteral).process(Some(&left), dt);
    assert!(p.yaw_rad_s > 0.0);
    let p = joy(TurnMode::PaperLiteral).process(Some(&ahead), dt);
    assert!(p.yaw_rad_s == 0.0 && p.vx_mps > 0.0);
    let p = joy(TurnMode::PaperLiteral).process(Some(&shallow), dt);
    assert!(p.yaw_rad_s < 0.0);

    let y = joy(TurnMode::YawByThreshold).process(Some(&right), dt);
    assert!(y.yaw_rad_s < 0.0);
    let y = joy(TurnMode::YawByThreshold).process(Some(&shallow), dt);
    assert!(y.yaw_rad_s == 0.0 && y.vx_mps < 0.0);

    for name in TurnMode::NAMES {
        assert_eq!(name.parse::<TurnMode>().unwrap().name(), name);
    }
    assert!("sideways".parse::<TurnMode>().is_err());
    assert_eq!(TurnMode::default(), TurnMode::TranslateOnly);
}

#[test]
fn bad_configs_are_refused_naming_the_field() {
    let bad = |f: fn(&mut JoystickConfig)| {
        let mut c = JoystickConfig::default();
        f(&mut c);
        Joystick::new(c).unwrap_err()
    };
    assert!(matches!(
        bad(|c| c.dead_zone_deg = 50.0),
        JoystickError::Invalid {
            field: "dead_zone_deg",
            ..
        }
    ));
    assert!(matches!(
        bad(|c| c.edge_on_deg = 95.0),
        JoystickError::Invalid {
            field: "edge_on_deg",
            ..
        }
    ));
    assert!(matches!(
        bad(|c| c.cutoff_hz = 0.0),
        JoystickError::Invalid {
            field: "cutoff_hz",
            ..
        }
    ));
    assert!(matches!(
        bad(|c| c.v_max_mps = f64::NAN),
        JoystickError::Invalid {
            field: "v_max_mps",
            ..
        }
    ));
    assert!(matches!(
        bad(|c| c.turn_tilt_deg = 5.0),
        JoystickError::Invalid {
            field: "turn_tilt_deg",
            ..
        }
    ));
}

#[test]
fn spearman_of_known_orders() {
    assert!((spearman(&[1.0, 2.0, 3.0, 4.0], &[10.0, 20.0, 30.0, 40.0]) - 1.0).abs() < 1e-12);
    assert!((spearman(&[1.0, 2.0, 3.0], &[3.0, 2.0, 1.0]) + 1.0).abs() < 1e-12);
    assert_eq!(spearman(&[1.0, 2.0, 3.0], &[5.0, 5.0, 5.0]), 0.0);
}

proptest! {
    /// Eqs. 7-8 by atan2 against the closed forms: theta1 is the azimuth of the normal, the
    /// tilt its angle from straight down, whatever the heading and tilt; no NaN.
    #[test]
    fn angles_match_the_closed_forms(h in 0.0f64..360.0, t in 0.5f64..89.5) {
        let (t1, t2) = angles_deg(normal(h, t));
        prop_assert!(angle_diff_deg(t1, h).abs() < 1e-9);
        prop_assert!((90.0 - t2.abs() - t).abs() < 1e-9);
        prop_assert!((0.0..360.0).contains(&t1));
    }

    /// Whatever the points, the output is finite and the velocity bounded.
    #[test]
    fn never_a_nan_or_an_unbounded_command(
        pts in proptest::collection::vec(prop_oneof![-1.0f64..1.0, Just(f64::NAN), Just(f64::INFINITY), Just(0.0)], 9),
        dt in prop_oneof![0.0f64..0.2, Just(f64::NAN), Just(-1.0)],
        mode in 0usize..3,
    ) {
        let mut j = joy([TurnMode::TranslateOnly, TurnMode::PaperLiteral, TurnMode::YawByThreshold][mode]);
        let mut hand = hand_with_normal(normal(10.0, 30.0));
        for (i, k) in [0usize, 5, 9].iter().enumerate() {
            hand.world_m[*k] = [pts[3 * i], pts[3 * i + 1], pts[3 * i + 2]];
        }
        for o in [j.process(Some(&hand), dt), j.process(None, dt)] {
            for v in [o.v_norm, o.vx_mps, o.vy_mps, o.yaw_rad_s] {
                prop_assert!(v.is_finite());
            }
            prop_assert!((0.0..=1.0).contains(&o.v_norm));
            prop_assert!(o.vx_mps.hypot(o.vy_mps) <= 0.4 + 1e-12 && o.yaw_rad_s.abs() <= 0.78 + 1e-12);
            prop_assert!(o.heading_deg.is_none_or(|h| (0.0..360.0).contains(&h)));
        }
    }
}

/// Fig. 9a through the whole chain (synthetic MediaPipe noise, D435i depth with holes and
/// flying pixels, the lifting, the joystick): RMS heading error <= 5 deg at 30 deg tilt,
/// every 10-deg bin reached. The azimuth steps 2 deg every 6 frames (10 deg/s).
#[test]
fn heading_sweep_at_30_deg_tilt_meets_the_target() {
    let s = heading_sweep(&SweepSetup::standard(7).unwrap(), 30.0, 2.0, 6).unwrap();
    // 180 steps of 6 frames, less the camera frames the stream's gaps lose.
    assert!(s.samples.len() > 1000, "{}", s.samples.len());
    assert!(
        s.active_frames > s.samples.len() * 9 / 10,
        "{} of {}",
        s.active_frames,
        s.samples.len()
    );
    assert!(s.rms_error_deg <= 5.0, "RMS {}", s.rms_error_deg);
    assert_eq!(s.bins_reached, 36, "missing {:?}", s.missing_bins);
}

/// Fig. 9b: the speed rises monotonically with the tilt, 0 in the dead zone, 1 at full tilt.
#[test]
fn tilt_sweep_speed_is_monotone_in_tilt() {
    let s = tilt_sweep(&SweepSetup::standard(11).unwrap(), 60.0, 60.0, 5.0, 8).unwrap();
    assert!(s.monotone, "{:?}", s.steps);
    assert!(s.spearman >= 0.98, "{}", s.spearman);
    assert!(s.max_std_v <= 0.05, "{}", s.max_std_v);
    // Noise-free, the means rise strictly through the working range.
    let working: Vec<f64> = s
        .steps
        .iter()
        .filter(|t| (15.0..=45.0).contains(&t.tilt_deg))
        .map(|t| t.mean_v)
        .collect();
    assert!(working.windows(2).all(|w| w[1] > w[0]), "{working:?}");
    assert_eq!(s.steps[0].mean_v, 0.0);
    let full = s.steps.iter().find(|t| t.tilt_deg == 50.0).unwrap();
    assert!(full.mean_v > 0.95, "{full:?}");
}

/// Fig. 9b at the azimuths where the index MCP's window sees the thumb or the hand's edge at
/// 55-60 deg of tilt (150, 200, 240 deg): with the palm face check the speed stays monotone
/// and reaches 1 there.
#[test]
fn tilt_sweep_is_monotone_where_the_index_mcp_window_sees_another_surface() {
    for az in [150.0, 200.0, 240.0] {
        let s = tilt_sweep(&SweepSetup::standard(7).unwrap(), az, 60.0, 5.0, 8).unwrap();
        assert!(s.monotone, "azimuth {az}: {:?}", s.steps);
        assert!(s.spearman >= 0.98, "azimuth {az}: {}", s.spearman);
        for t in s.steps.iter().filter(|t| t.tilt_deg >= 50.0) {
            assert!(t.mean_v > 0.95, "azimuth {az}: {t:?}");
        }
    }
}
