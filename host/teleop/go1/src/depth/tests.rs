use inhand_teleop::landmarks::format::{Hand, Handedness};
use inhand_teleop::operator::{HandTruth, JointAngles, Operator, Profile, Script, palm_tilt};
use proptest::prelude::*;

use super::lift::{PALM_FACE_KEYPOINTS, PALM_KEYPOINTS, window_median};
use super::*;

fn operator(tilt_deg: f64, azimuth_deg: f64) -> Operator {
    let intr = Intrinsics::d435i_640x480();
    let script = Script::from_toml("name = \"o\"\n[[step]]\npose = \"open\"\n", "o").unwrap();
    Operator::with_camera(
        Profile::builtin("adult_m").unwrap(),
        &script,
        3,
        intr.operator_camera().unwrap(),
    )
    .with_attitude(palm_tilt(azimuth_deg.to_radians(), tilt_deg.to_radians()))
}

/// MediaPipe's normalised landmarks of a truth, without noise.
fn landmarks(t: &HandTruth) -> [[f64; 3]; 21] {
    let z0 = t.keypoints[0][2];
    std::array::from_fn(|k| {
        [
            t.pixels[k][0] / 640.0,
            t.pixels[k][1] / 480.0,
            (t.keypoints[k][2] - z0) * 615.0 / (z0 * 640.0),
        ]
    })
}

fn centres(lm: &[[f64; 3]; 21]) -> [[f64; 2]; 21] {
    std::array::from_fn(|k| [lm[k][0] * 640.0, lm[k][1] * 480.0])
}

fn ideal() -> DepthCamera {
    DepthCamera::new(Intrinsics::d435i_640x480(), DepthNoise::ideal()).unwrap()
}

/// The open hand, its landmarks and its depth windows.
fn frame(cam: &DepthCamera, seed: u64) -> (HandTruth, [[f64; 3]; 21], DepthImage) {
    let op = operator(20.0, 40.0);
    let t = op.truth_of(0.0, &JointAngles::default());
    let lm = landmarks(&t);
    let scene = cam.scene(&t, op.profile().scale(), seed);
    let img = cam.render_windows(&scene, &centres(&lm), 2);
    (t, lm, img)
}

fn lifter() -> Lifter {
    Lifter::new(LiftConfig::default(), Intrinsics::d435i_640x480()).unwrap()
}

/// Sets the window of keypoint `k` to `mm`.
fn paint(img: &mut DepthImage, lm: &[[f64; 3]; 21], k: usize, mm: u16) {
    let (u, v) = (
        (lm[k][0] * 640.0).floor() as u32,
        (lm[k][1] * 480.0).floor() as u32,
    );
    for y in v - 2..=v + 2 {
        for x in u - 2..=u + 2 {
            img.set(x, y, mm);
        }
    }
}

fn finite(h: &LiftedHand) -> bool {
    h.camera_m
        .iter()
        .chain(&h.world_m)
        .flatten()
        .all(|v| v.is_finite())
        && h.palm_depth_m.is_finite()
}

#[test]
fn intrinsics_are_checked_and_match_the_operator_camera() {
    let d = Intrinsics::d435i_640x480();
    assert_eq!(d.pinhole(), [615.0, 615.0, 320.0, 240.0]);
    let cam = d.operator_camera().unwrap();
    assert_eq!(cam.focal_px(), 615.0);
    assert!(!cam.mirror());
    assert!(
        Intrinsics::new(640, 480, 600.0, 610.0, 320.0, 240.0)
            .unwrap()
            .operator_camera()
            .is_err()
    );
    assert!(matches!(
        Intrinsics::new(640, 480, f64::NAN, 615.0, 320.0, 240.0),
        Err(DepthError::Invalid { field: "fx", .. })
    ));
    assert!(Intrinsics::new(640, 480, 615.0, 615.0, 700.0, 240.0).is_err());
    // Back-projection inverts projection (Eqs. 2-4).
    let p = [0.03, -0.02, 0.41];
    let [u, v] = d.project(p);
    let q = d.back_project(u, v, p[2]);
    for a in 0..3 {
        assert!((p[a] - q[a]).abs() < 1e-15);
    }
    assert!(matches!(
        DepthImage::from_mm(4, 4, vec![0; 15]),
        Err(DepthError::ImageSize {
            expected: 16,
            got: 15,
            ..
        })
    ));
}

#[test]
fn windows_are_the_full_image_at_those_pixels() {
    let cam = DepthCamera::d435i();
    let op = operator(30.0, 200.0);
    let t = op.truth_of(0.0, &JointAngles::default());
    let lm = landmarks(&t);
    let scene = cam.scene(&t, op.profile().scale(), 99);
    let full = cam.render_full(&scene);
    let win = cam.render_windows(&scene, &centres(&lm), 2);
    let mut same = 0;
    for v in 0..480 {
        for u in 0..640 {
            let w = win.mm(u, v);
            if w != 0 {
                assert_eq!(w, full.mm(u, v), "({u}, {v})");
                same += 1;
            }
        }
    }
    assert!(same > 21 * 25 / 2, "{same}");
    // The full image shows the hand in front of the 2.5 m ceiling (about 26 mm of noise
    // there), holes, and flying pixels between them at the outline.
    let px = full.pixels();
    let ceiling = px.iter().filter(|&&d| (2400..=2600).contains(&d)).count();
    let hand = px.iter().filter(|&&d| (300..=600).contains(&d)).count();
    let flying = px.iter().filter(|&&d| (700..=2300).contains(&d)).count();
    let holes = px.iter().filter(|&&d| d == 0).count();
    assert!(ceiling > 200_000 && hand > 20_000, "{ceiling} {hand}");
    assert!(flying > 100 && flying < hand / 10, "{flying}");
    assert!(holes > 3_000, "{holes}");
}

#[test]
fn an_ideal_camera_lifts_the_surface_over_each_keypoint() {
    let (t, lm, img) = frame(&ideal(), 1);
    let h = lifter().lift(&lm, DepthInput::Image(&img)).unwrap();
    assert!(!h.palm_held);
    for k in 0..21 {
        assert_eq!(h.source[k], DepthSource::Measured, "keypoint {k}");
        // The skin facing the camera: in front of the keypoint by at most the palm's
        // half-thickness through a 20-deg tilt (13 mm / cos 20) plus the millimetre steps.
        let dz = t.keypoints[k][2] - h.camera_m[k][2];
        assert!((0.0..0.0165).contains(&dz), "keypoint {k}: {dz}");
        // Eq. 5: the world frame is the camera frame turned by -90 deg about z.
        let [x, y, z] = h.camera_m[k];
        assert_eq!(h.world_m[k], [y, -x, z]);
    }
    let c = h.palm_centre().unwrap();
    assert!(c.iter().all(|v| v.is_finite()));
}

#[test]
fn holes_and_ceiling_pixels_fall_back_to_neighbours_and_never_give_a_nan() {
    let (_, lm, clean) = frame(&ideal(), 2);
    let mut l = lifter();
    let reference = l.lift(&lm, DepthInput::Image(&clean)).unwrap();

    // A hole at the index tip, the ceiling at the middle tip, a flying pixel (0.9 m: inside
    // the hand's range, outside the gate) at the ring tip.
    let mut img = clean.clone();
    paint(&mut img, &lm, 8, 0);
    paint(&mut img, &lm, 12, 2500);
    paint(&mut img, &lm, 16, 900);
    let h = l.lift(&lm, DepthInput::Image(&img)).unwrap();
    for k in [8, 12, 16] {
        assert_eq!(h.source[k], DepthSource::Neighbour, "keypoint {k}");
        // The neighbour (the DIP) plus MediaPipe's relative depth: within a couple of cm.
        assert!(
            (h.camera_m[k][2] - reference.camera_m[k][2]).abs() < 0.02,
            "{k}"
        );
    }
    assert!(l.stats().gated >= 1);
    assert!(finite(&h));

    // A whole finger gone: its keypoints take the palm depth plus the relative depth.
    let mut img = clean.clone();
    for k in 5..=8 {
        paint(&mut img, &lm, k, 0);
    }
    let h = l.lift(&lm, DepthInput::Image(&img)).unwrap();
    assert_eq!(h.source[7], DepthSource::Palm);
    assert!(finite(&h));

    // No palm depth at all: the last palm depth is held and unmeasured keypoints keep their
    // last depth.
    let mut img = DepthImage::empty(640, 480);
    let (u, v) = (
        (lm[8][0] * 640.0).floor() as u32,
        (lm[8][1] * 480.0).floor() as u32,
    );
    for y in v - 2..=v + 2 {
        for x in u - 2..=u + 2 {
            img.set(x, y, clean.mm(x, y));
        }
    }
    let h = l.lift(&lm, DepthInput::Image(&img)).unwrap();
    assert!(h.palm_held);
    assert_eq!(h.source[0], DepthSource::Last);
    assert_eq!(h.source[8], DepthSource::Measured);
    assert_eq!(h.source[7], DepthSource::Neighbour);
    assert!(finite(&h));

    // A fresh lifter has no last palm depth: no hand rather than a guess.
    let mut fresh = lifter();
    assert!(
        fresh
            .lift(&lm, DepthInput::Image(&DepthImage::empty(640, 480)))
            .is_none()
    );
    assert_eq!(fresh.stats().no_palm, 1);
    // After the hold time the held palm depth is gone too.
    for _ in 0..15 {
        l.lift(&lm, DepthInput::Image(&DepthImage::empty(640, 480)));
    }
    assert!(
        l.lift(&lm, DepthInput::Image(&DepthImage::empty(640, 480)))
            .is_none()
    );
}

#[test]
fn keypoints_outside_the_image_are_marked_and_stop_the_palm_centre() {
    let (_, lm, img) = frame(&ideal(), 3);
    let mut l = lifter();
    let mut out = lm;
    out[12][0] = 1.3;
    out[20][1] = -0.2;
    out[4] = [f64::NAN, f64::INFINITY, f64::NAN];
    let h = l.lift(&out, DepthInput::Image(&img)).unwrap();
    for k in [4, 12, 20] {
        assert_eq!(h.source[k], DepthSource::OutsideImage);
        assert!(!h.valid(k));
    }
    assert!(finite(&h));
    assert!(h.palm_centre().is_some());
    out[0][0] = -0.01;
    let h = l.lift(&out, DepthInput::Image(&img)).unwrap();
    assert!(!h.valid(0) && h.palm_centre().is_none());
    assert!(finite(&h));
}

#[test]
fn frames_with_depth_at_the_keypoints_take_the_same_path() {
    let (t, lm, img) = frame(&ideal(), 4);
    let mut from_image = lifter();
    let a = from_image.lift(&lm, DepthInput::Image(&img)).unwrap();
    let mut depth: [f64; 21] = std::array::from_fn(|k| a.camera_m[k][2]);
    let hand = Hand::new(Handedness::Right, 0.9, None, lm, t.keypoints, Some(depth)).unwrap();
    let mut from_frame = lifter();
    let b = from_frame.lift_hand(&hand, None).unwrap();
    for k in 0..21 {
        assert_eq!(b.source[k], DepthSource::Measured);
        for i in 0..3 {
            assert!((a.camera_m[k][i] - b.camera_m[k][i]).abs() < 1e-12);
        }
    }
    // Bad readings in the frame: zero, the ceiling, out of the gate.
    depth[8] = 0.0;
    depth[12] = 2.5;
    depth[16] = a.palm_depth_m + 0.3;
    let c = from_frame
        .lift(&lm, DepthInput::PerKeypoint(&depth))
        .unwrap();
    for k in [8, 12, 16] {
        assert_eq!(c.source[k], DepthSource::Neighbour, "{k}");
    }
    // A hand without depth and no image: nothing to lift.
    let bare = Hand::new(Handedness::Right, 0.9, None, lm, t.keypoints, None).unwrap();
    assert!(from_frame.lift_hand(&bare, None).is_none());
    assert!(from_frame.lift_hand(&bare, Some(&img)).is_some());
}

#[test]
fn bad_lift_configs_are_refused() {
    let intr = Intrinsics::d435i_640x480();
    let bad = |f: fn(&mut LiftConfig)| {
        let mut c = LiftConfig::default();
        f(&mut c);
        Lifter::new(c, intr).unwrap_err()
    };
    assert!(matches!(
        bad(|c| c.window = 4),
        DepthError::Invalid {
            field: "window",
            ..
        }
    ));
    assert!(matches!(
        bad(|c| c.window = 17),
        DepthError::Invalid {
            field: "window",
            ..
        }
    ));
    assert!(matches!(
        bad(|c| c.min_valid = 26),
        DepthError::Invalid {
            field: "min_valid",
            ..
        }
    ));
    assert!(matches!(
        bad(|c| c.gate_m = 0.0),
        DepthError::Invalid {
            field: "gate_m",
            ..
        }
    ));
    assert!(matches!(
        bad(|c| c.hand_range_m = [0.5, 0.5]),
        DepthError::Invalid { .. }
    ));
    assert!(matches!(
        bad(|c| c.palm_plane_tol_m = f64::NAN),
        DepthError::Invalid {
            field: "palm_plane_tol_m",
            ..
        }
    ));
    assert!(matches!(
        bad(|c| c.palm_relative_tol_m = 0.0),
        DepthError::Invalid {
            field: "palm_relative_tol_m",
            ..
        }
    ));
}

/// A palm tilted 55-60 deg toward 200 deg: the window of the index MCP sees the thumb, 20-50 mm
/// in front of the palm's skin (all of the window at 60 deg, most of it at 55 deg). The palm
/// face check refuses it and puts the index MCP on the plane of the wrist and the other MCPs.
#[test]
fn a_palm_window_on_another_surface_is_refused_by_the_palm_plane() {
    let cam = ideal();
    for tilt in [55.0, 60.0] {
        let op = operator(tilt, 200.0);
        let t = op.truth_of(0.0, &JointAngles::default());
        let lm = landmarks(&t);
        let img = cam.render_windows(&cam.scene(&t, op.profile().scale(), 1), &centres(&lm), 2);
        let (u, v) = (
            (lm[5][0] * 640.0).floor() as u32,
            (lm[5][1] * 480.0).floor() as u32,
        );
        let raw = window_median(&img, u, v, 2, 3, [0.2, 1.0]).unwrap();
        let mut l = lifter();
        let h = l.lift(&lm, DepthInput::Image(&img)).unwrap();
        assert_eq!(h.source[5], DepthSource::PalmPlane, "tilt {tilt}");
        assert_eq!(l.stats().off_plane, 1);
        // The other palm face keypoints read the skin 20-30 mm in front of the keypoint; so
        // does the index MCP now, where its window read the thumb.
        let front = |z: f64| t.keypoints[5][2] - z;
        assert!(front(raw) > 0.04, "tilt {tilt}: raw {raw}");
        assert!(
            (0.015..0.032).contains(&front(h.camera_m[5][2])),
            "tilt {tilt}: {h:?}"
        );
        for k in PALM_FACE_KEYPOINTS.into_iter().filter(|&k| k != 5) {
            assert_eq!(
                h.source[k],
                DepthSource::Measured,
                "tilt {tilt}, keypoint {k}"
            );
        }
    }
    // The 20-deg frame of the other tests has every palm window on the palm: nothing refused.
    let (_, lm, img) = frame(&cam, 1);
    let mut l = lifter();
    l.lift(&lm, DepthInput::Image(&img)).unwrap();
    assert_eq!(l.stats().off_plane, 0);
}

/// With three or four palm face depths the plane cannot tell which is off; MediaPipe's relative
/// depths can.
#[test]
fn with_few_palm_depths_the_relative_depths_find_the_wrong_one() {
    // Z = 0.45 + 0.1 z (scale 0.1 m per unit); keypoint 5 reads 25 mm in front.
    let pts = [
        (0, 0.45, 0.0),
        (5, 0.45 + 0.1 * 0.05 - 0.025, 0.05),
        (9, 0.45 + 0.1 * 0.2, 0.2),
    ];
    let (k, pred) = palm_relative_outlier(&pts, 0.1, 0.012).unwrap();
    assert_eq!(k, 5);
    assert!((pred - 0.455).abs() < 1e-12, "{pred}");
    assert_eq!(palm_relative_outlier(&pts[..2], 0.1, 0.012), None);
    let consistent = [(0, 0.45, 0.0), (5, 0.457, 0.05), (9, 0.47, 0.2)];
    assert_eq!(palm_relative_outlier(&consistent, 0.1, 0.012), None);
    // Collinear image positions give no plane.
    assert_eq!(
        plane_depth(
            &[[0.0, 0.0, 0.4], [0.1, 0.0, 0.5], [0.2, 0.0, 0.6]],
            [0.0, 0.1]
        ),
        None
    );
}

/// The window median by sorting every valid value: the plain reference.
fn median_reference(
    img: &DepthImage,
    u: u32,
    v: u32,
    half: u32,
    min_valid: u32,
    range: [f64; 2],
) -> Option<f64> {
    let mut vals = Vec::new();
    for y in v.saturating_sub(half)..=(v + half).min(img.height() - 1) {
        for x in u.saturating_sub(half)..=(u + half).min(img.width() - 1) {
            let d = img.mm(x, y);
            let m = f64::from(d) / 1000.0;
            if d != 0 && m >= range[0] && m <= range[1] {
                vals.push(f64::from(d));
            }
        }
    }
    if vals.is_empty() || vals.len() < min_valid as usize {
        return None;
    }
    vals.sort_by(f64::total_cmp);
    let n = vals.len();
    Some(
        if n % 2 == 1 {
            vals[n / 2]
        } else {
            (vals[n / 2 - 1] + vals[n / 2]) / 2.0
        } / 1000.0,
    )
}

proptest! {
    /// The plane fitted in `1 / Z = a u' + b v' + c` is the 3D plane: points of a random plane
    /// in front of the camera give back its depth on any ray, and of five points laid out as a
    /// palm's wrist and MCP row, an MCP moved off the plane is found and put back.
    #[test]
    fn the_palm_plane_is_the_3d_plane(
        nx in -0.8f64..0.8, ny in -0.8f64..0.8, d in 0.3f64..0.6,
        uv in proptest::collection::vec((-0.3f64..0.3, -0.3f64..0.3), 5),
        at in (-0.3f64..0.3, -0.3f64..0.3),
        bad in 1usize..5, off in prop_oneof![-0.05f64..-0.015, 0.015f64..0.05],
    ) {
        // The plane n . P = d with n = (nx, ny, 1): the depth on the ray (u', v', 1).
        let depth = |u: f64, v: f64| d / (nx * u + ny * v + 1.0);
        let pts: Vec<[f64; 3]> = uv.iter().map(|&(u, v)| [u, v, depth(u, v)]).collect();
        // Well spread: the smallest spread of the image positions above the fit's limit.
        let n = pts.len() as f64;
        let (mu, mv) = (pts.iter().map(|p| p[0]).sum::<f64>() / n, pts.iter().map(|p| p[1]).sum::<f64>() / n);
        let (mut suu, mut suv, mut svv) = (0.0, 0.0, 0.0);
        for p in &pts {
            suu += (p[0] - mu) * (p[0] - mu);
            suv += (p[0] - mu) * (p[1] - mv);
            svv += (p[1] - mv) * (p[1] - mv);
        }
        let tr = suu + svv;
        let lmin = (tr - (tr * tr - 4.0 * (suu * svv - suv * suv)).max(0.0).sqrt()) / 2.0;
        prop_assume!(lmin / n >= 4e-3);
        let z = plane_depth(&pts, [at.0, at.1]).unwrap();
        prop_assert!((z - depth(at.0, at.1)).abs() < 1e-9, "{} {}", z, depth(at.0, at.1));
        let palm = [[0.0, 0.15], [-0.06, -0.05], [-0.02, -0.06], [0.02, -0.06], [0.06, -0.05]];
        let mut moved: Vec<(usize, [f64; 3])> = palm
            .iter()
            .zip(&uv)
            .enumerate()
            .map(|(k, (p, j))| {
                let (u, v) = (p[0] + j.0 / 30.0, p[1] + j.1 / 30.0);
                (k, [u, v, depth(u, v)])
            })
            .collect();
        let truth = moved[bad].1[2];
        moved[bad].1[2] += off;
        let (k, pred) = palm_plane_outlier(&moved, 0.008).unwrap();
        prop_assert_eq!(k, bad);
        prop_assert!((pred - truth).abs() < 1e-9);
    }

    /// The selecting median equals the sorting one on random patches with holes and ceiling.
    #[test]
    fn window_median_matches_the_sorting_reference(
        vals in proptest::collection::vec(prop_oneof![Just(0u16), 300u16..700, 2400u16..2600], 16 * 16),
        u in 0u32..16, v in 0u32..16, half in 0u32..8, min_valid in 1u32..10,
    ) {
        let img = DepthImage::from_mm(16, 16, vals).unwrap();
        let range = [0.2, 1.0];
        let fast = window_median(&img, u, v, half, min_valid, range);
        let slow = median_reference(&img, u, v, half, min_valid, range);
        prop_assert_eq!(fast, slow);
    }

    /// Whatever the landmarks (inside, outside, not finite) and the depths, nothing
    /// non-finite comes out, and the palm keypoints' sources are consistent.
    #[test]
    fn never_a_nan_out(
        noise in proptest::collection::vec(prop_oneof![-0.05f64..0.05, Just(f64::NAN), Just(2.0), Just(-1.0)], 63),
        depth in proptest::collection::vec(prop_oneof![Just(0.0), 0.25f64..0.7, Just(2.5), Just(f64::NAN)], 21),
        per_keypoint in any::<bool>(),
    ) {
        let (_, lm, img) = frame(&DepthCamera::d435i(), 5);
        let mut l = lifter();
        let mut bad = lm;
        for k in 0..21 {
            for a in 0..3 {
                bad[k][a] += noise[3 * k + a];
            }
        }
        let d: [f64; 21] = std::array::from_fn(|k| depth[k]);
        for _ in 0..3 {
            let out = if per_keypoint {
                l.lift(&bad, DepthInput::PerKeypoint(&d))
            } else {
                l.lift(&bad, DepthInput::Image(&img))
            };
            if let Some(h) = out {
                prop_assert!(finite(&h));
                for k in PALM_KEYPOINTS {
                    if h.source[k] == DepthSource::Measured {
                        prop_assert!((h.camera_m[k][2] - h.palm_depth_m).abs() <= 0.1 + 1e-12);
                    }
                }
            }
        }
    }
}
