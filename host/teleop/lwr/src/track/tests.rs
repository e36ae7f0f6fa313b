use super::*;
use inhand_rng::Rng;
use proptest::prelude::*;

/// Eleven markers on a hand-like grid: wrist, MCP row, tip row (px).
fn start() -> [[f64; 2]; MARKERS] {
    let mut p = [[300.0, 330.0]; MARKERS];
    for f in 0..5 {
        p[1 + f] = [250.0 + 25.0 * f as f64, 260.0];
        p[6 + f] = [245.0 + 27.0 * f as f64, 200.0];
    }
    p
}

fn blob(u: f64, v: f64) -> Blob {
    Blob {
        u,
        v,
        area: 25,
        split: false,
    }
}

fn tracker(kind: TrackerKind) -> Tracker {
    let mut t = Tracker::new(
        TrackerConfig {
            kind,
            ..TrackerConfig::default()
        }
        .validate()
        .unwrap(),
    );
    t.initialise(start());
    t
}

/// Measurements of the markers at `pos` (those in `hidden` left out) plus clutter.
fn measure(
    pos: &[[f64; 2]; MARKERS],
    hidden: &[usize],
    clutter: &[[f64; 2]],
    rng: &mut Rng,
) -> Vec<Blob> {
    let mut out: Vec<Blob> = pos
        .iter()
        .enumerate()
        .filter(|(j, _)| !hidden.contains(j))
        .map(|(_, p)| blob(p[0] + 0.5 * rng.normal_f64(), p[1] + 0.5 * rng.normal_f64()))
        .collect();
    out.extend(clutter.iter().map(|c| blob(c[0], c[1])));
    // The detector's order is the raster order, unrelated to identities.
    out.sort_by(|a, b| (a.v, a.u).partial_cmp(&(b.v, b.u)).unwrap());
    out
}

fn wrong(tracks: &[MarkerTrack; MARKERS], pos: &[[f64; 2]; MARKERS]) -> usize {
    (0..MARKERS)
        .filter(|&j| {
            let d = (tracks[j].pixel[0] - pos[j][0]).hypot(tracks[j].pixel[1] - pos[j][1]);
            d > 6.0
        })
        .count()
}

#[test]
fn clutter_and_a_crossing_distractor_leave_the_identities_alone() {
    let mut t = tracker(TrackerKind::Rbmcda);
    let mut rng = Rng::new(5);
    for k in 0..120 {
        let dx = 60.0 * (k as f64 / 120.0);
        let pos = start().map(|p| [p[0] + dx, p[1]]);
        // Five clutter blobs, two of them moving, and one crossing the MCP row.
        let clutter = [
            [50.0, 50.0],
            [600.0, 400.0],
            [100.0 + 3.0 * k as f64, 420.0],
            [500.0, 40.0 + 2.0 * k as f64],
            [620.0, 240.0],
            [200.0 + 2.5 * k as f64, 262.0],
        ];
        let tracks = t.step(&measure(&pos, &[], &clutter, &mut rng));
        assert_eq!(wrong(&tracks, &pos), 0, "frame {k}: {tracks:?}");
    }
}

#[test]
fn converging_fingertips_keep_their_identities_where_nearest_neighbour_merges_them() {
    let run = |kind| {
        let mut t = tracker(kind);
        let mut rng = Rng::new(9);
        let mut worst = 0;
        for k in 0..60 {
            let mut pos = start();
            // The index and middle tips (27 px apart) close to 3 px and part again.
            let c = 1.0 - ((k as f64 - 30.0) / 15.0).abs().min(1.0);
            pos[7][0] += 12.0 * c;
            pos[8][0] -= 12.0 * c;
            let mut blobs = measure(&pos, &[7, 8], &[], &mut rng);
            if c > 0.8 {
                // The middle tip hidden behind the index tip: one blob.
                blobs.push(blob(pos[7][0], pos[7][1]));
            } else {
                blobs.push(blob(pos[7][0], pos[7][1]));
                blobs.push(blob(pos[8][0], pos[8][1]));
            }
            let tracks = t.step(&blobs);
            if k > 45 {
                worst = worst.max(wrong(&tracks, &pos));
            }
        }
        worst
    };
    assert_eq!(run(TrackerKind::Rbmcda), 0);
    assert!(run(TrackerKind::NearestNeighbour) > 0);
}

#[test]
fn an_occluded_marker_coasts_then_is_lost_then_reacquired() {
    let mut t = tracker(TrackerKind::Rbmcda);
    let mut rng = Rng::new(2);
    let pos = start();
    let mut states = Vec::new();
    for _ in 0..30 {
        let tracks = t.step(&measure(&pos, &[8], &[[100.0, 100.0]], &mut rng));
        states.push(tracks[8].state);
        assert_eq!(tracks[3].state, MarkerState::Tracked);
    }
    assert_eq!(&states[..2], &[MarkerState::Coasting; 2]);
    assert_eq!(states[2], MarkerState::Occluded);
    assert!(
        states[3..].iter().all(|s| *s == MarkerState::Lost),
        "{states:?}"
    );
    let back = t.step(&measure(&pos, &[], &[[100.0, 100.0]], &mut rng));
    assert_eq!(back[8].state, MarkerState::Tracked);
    assert_eq!(wrong(&back, &pos), 0);
}

#[test]
fn nothing_before_initialisation_and_bad_configs_are_refused() {
    let mut t = Tracker::new(TrackerConfig::default().validate().unwrap());
    assert!(
        t.step(&[blob(1.0, 2.0)])
            .iter()
            .all(|m| m.state == MarkerState::Unknown)
    );
    assert!(
        TrackerConfig {
            particles: 0,
            ..TrackerConfig::default()
        }
        .validate()
        .is_err()
    );
    assert!(
        TrackerConfig {
            clutter_prior: 1.0,
            ..TrackerConfig::default()
        }
        .validate()
        .is_err()
    );
    for detection_prob in [0.0, 1.0, f64::NAN] {
        assert!(
            TrackerConfig {
                detection_prob,
                ..TrackerConfig::default()
            }
            .validate()
            .is_err()
        );
    }
    assert!(
        TrackerConfig {
            q_px2: f64::NAN,
            ..TrackerConfig::default()
        }
        .validate()
        .is_err()
    );
}

#[test]
fn the_open_hand_is_labelled_by_its_geometry_in_any_order() {
    let scene = crate::scene::Scene::new(crate::scene::SceneConfig {
        scenario: crate::scene::Scenario::Power,
        clutter: 0,
        seed: 3,
        profile: inhand_teleop::operator::Profile::builtin("adult_m").unwrap(),
    })
    .unwrap();
    let truth = scene.truth(0.5);
    let pts: Vec<[f64; 3]> = truth.markers.iter().map(|m| m.centre).collect();
    let mut rng = Rng::new(1);
    for _ in 0..5 {
        let mut perm: Vec<usize> = (0..MARKERS).collect();
        for i in (1..MARKERS).rev() {
            perm.swap(i, rng.below(i + 1));
        }
        let shuffled: Vec<[f64; 3]> = perm.iter().map(|&i| pts[i]).collect();
        let ids = label_open_hand(&shuffled).unwrap();
        for (m, &i) in ids.iter().enumerate() {
            assert_eq!(perm[i], m);
        }
    }
    assert_eq!(label_open_hand(&pts[..10]), Err(LabelError::Count(10)));
}

proptest! {
    /// Systematic resampling gives each particle floor or ceil of n w_i copies.
    #[test]
    fn systematic_resampling_copies_in_proportion(raw in proptest::collection::vec(0.01f64..1.0, 1..50), u in 0.0f64..1.0) {
        let sum: f64 = raw.iter().sum();
        let w: Vec<f64> = raw.iter().map(|x| x / sum).collect();
        let picks = systematic(&w, u);
        prop_assert_eq!(picks.len(), w.len());
        let n = w.len() as f64;
        for (i, wi) in w.iter().enumerate() {
            let c = picks.iter().filter(|&&p| p == i).count() as f64;
            prop_assert!(c >= (n * wi).floor() - 1.0 && c <= (n * wi).ceil() + 1.0, "{} {} {}", i, c, n * wi);
        }
        prop_assert!(picks.windows(2).all(|p| p[0] <= p[1]));
    }

    /// The scalar Kalman update equals the matrix form with isotropic covariances.
    #[test]
    fn scalar_kalman_matches_the_matrix_form(p in 0.1f64..500.0, r in 0.1f64..10.0, x in -50.0f64..50.0, y in -50.0f64..50.0) {
        let mut mean = [x, -x];
        let mut var = p;
        kf_update(&mut mean, &mut var, [y, y], r);
        let pm = nalgebra::Matrix2::identity() * p;
        let k = pm * (pm + nalgebra::Matrix2::identity() * r).try_inverse().unwrap();
        let m = nalgebra::Vector2::new(x, -x) + k * (nalgebra::Vector2::new(y, y) - nalgebra::Vector2::new(x, -x));
        let pn = (nalgebra::Matrix2::identity() - k) * pm;
        prop_assert!((m[0] - mean[0]).abs() < 1e-9 && (m[1] - mean[1]).abs() < 1e-9);
        prop_assert!((pn[(0, 0)] - var).abs() < 1e-9 && pn[(0, 1)].abs() < 1e-12);
    }
}

#[test]
fn hidden_knuckles_move_with_the_palm_and_never_take_a_neighbours_measurement() {
    // Two neighbouring MCPs hidden for eight frames while the hand moves sideways: a random
    // walk's gate would cover the next knuckle (25 px away) by then.
    let mut t = tracker(TrackerKind::Rbmcda);
    let mut rng = Rng::new(9);
    for k in 0..40 {
        let dx = 1.5 * k as f64;
        let pos = start().map(|p| [p[0] + dx, p[1]]);
        let hidden: &[usize] = if (10..18).contains(&k) { &[2, 3] } else { &[] };
        let tracks = t.step(&measure(&pos, hidden, &[[600.0, 20.0]], &mut rng));
        assert_eq!(wrong(&tracks, &pos), 0, "frame {k}: {tracks:?}");
        if (10..18).contains(&k) {
            assert_eq!(tracks[2].measurement, None);
            assert_eq!(tracks[4].state, MarkerState::Tracked);
        }
    }
}

#[test]
fn an_occluded_tip_is_reacquired_along_its_own_finger_not_at_a_neighbours_tip() {
    // The index and middle tips go out of view; the index comes back half flexed (along its
    // finger's line, far from where it vanished); the middle stays hidden, and a blob between
    // two fingers' lines is taken by neither.
    let mut t = tracker(TrackerKind::Rbmcda);
    let mut rng = Rng::new(3);
    let pos = start();
    for _ in 0..10 {
        t.step(&measure(&pos, &[7, 8], &[], &mut rng));
    }
    let mut back = pos;
    back[7] = [
        pos[2][0] + 0.5 * (pos[7][0] - pos[2][0]),
        pos[2][1] + 0.5 * (pos[7][1] - pos[2][1]),
    ];
    let between = [0.5 * (back[7][0] + pos[3][0]), pos[3][1] - 45.0];
    let tracks = t.step(&measure(&back, &[8], &[between], &mut rng));
    assert_eq!(tracks[7].state, MarkerState::Tracked);
    assert!((tracks[7].pixel[0] - back[7][0]).hypot(tracks[7].pixel[1] - back[7][1]) < 3.0);
    assert_ne!(tracks[8].state, MarkerState::Tracked);
}

#[test]
fn lost_tips_are_assigned_jointly_not_nearest_pair_first() {
    // Nearest pair first would give measurement 0 to tip 0 and leave tip 1 without one.
    let cands = vec![vec![(0, 1.0), (1, 2.0)], vec![(0, 1.5)]];
    assert_eq!(assign_jointly(&cands), vec![Some(1), Some(0)]);
    // With as many pairs either way, the least summed cost.
    let cands = vec![vec![(0, 1.0), (1, 4.0)], vec![(0, 2.0), (1, 3.0)]];
    assert_eq!(assign_jointly(&cands), vec![Some(0), Some(1)]);
    assert_eq!(
        assign_jointly(&[vec![], vec![(2, 1.0)]]),
        vec![None, Some(2)]
    );
}

#[test]
fn a_fingers_line_turns_and_scales_with_its_wrist_to_mcp_ray() {
    let cal = start();
    let tip_dir: [[f64; 2]; 5] =
        std::array::from_fn(|f| [cal[6 + f][0] - cal[1 + f][0], cal[6 + f][1] - cal[1 + f][1]]);
    let ray: [[f64; 2]; 5] =
        std::array::from_fn(|f| [cal[1 + f][0] - cal[0][0], cal[1 + f][1] - cal[0][1]]);
    assert_eq!(finger_dirs(&cal, &tip_dir, &ray), tip_dir);
    // The hand turned by 20 deg about the wrist and seen 1.1 times larger.
    let (c, s, k) = (20f64.to_radians().cos(), 20f64.to_radians().sin(), 1.1);
    let mut now = cal;
    for p in now.iter_mut().skip(1) {
        let d = [p[0] - cal[0][0], p[1] - cal[0][1]];
        *p = [
            cal[0][0] + k * (c * d[0] - s * d[1]),
            cal[0][1] + k * (s * d[0] + c * d[1]),
        ];
    }
    let dirs = finger_dirs(&now, &tip_dir, &ray);
    for f in 0..5 {
        let want = [now[6 + f][0] - now[1 + f][0], now[6 + f][1] - now[1 + f][1]];
        assert!(
            (dirs[f][0] - want[0]).hypot(dirs[f][1] - want[1]) < 1e-9,
            "finger {f}"
        );
    }
}

/// A curling finger's nail moving out past 1.3 image lengths of its MCP: the image reach drops
/// it, the reach from the labelling frame's 3-D lengths (the sphere of 1.2 lengths around the
/// MCP, foreshortening undone) keeps it.
#[test]
fn the_3d_reach_keeps_a_nail_the_foreshortened_image_reach_drops() {
    let run = |with_3d: bool| {
        let mut t = tracker(TrackerKind::Rbmcda);
        if with_3d {
            // MCPs at 0.9 m, tips 0.13 m from them: the reach is 525 * 0.156 / sqrt(0.9^2 -
            // 0.156^2) = 92 px against 1.3 * 60 = 78 px in the image.
            let mut pts = [[0.0, 0.0, 0.9]; MARKERS];
            for f in 0..5 {
                pts[6 + f] = [0.0, -0.13, 0.9];
            }
            t.set_reach_from_3d(&pts, 525.0);
        }
        let mut pos = start();
        let mut rng = Rng::new(3);
        let mut last = t.step(&measure(&pos, &[], &[], &mut rng));
        for k in 1..=6 {
            pos[7] = [272.0, 200.0 - 4.0 * f64::from(k)];
            last = t.step(&measure(&pos, &[], &[], &mut rng));
        }
        (last[7], pos[7])
    };
    let (image_only, _) = run(false);
    assert_ne!(image_only.state, MarkerState::Tracked);
    let (with_3d, at) = run(true);
    assert_eq!(with_3d.state, MarkerState::Tracked);
    assert!((with_3d.pixel[0] - at[0]).hypot(with_3d.pixel[1] - at[1]) < 3.0);
}
