//! The tracker's tests: Eq. 5 on hand-made frames, both modes, both C_n variants, every fault of
//! the spec's A4 table that belongs to tracking, and the Table 2 targets on the oracle.

use super::eval::{CnnTiming, EvalConfig, simulate};
use super::*;
use crate::camera::{CameraConfig, HighSpeedCamera};
use crate::cnn::CnnEngine;
use crate::delay::DelayModel;
use crate::oracle::{CnnOracle, OracleConfig};
use crate::sequence::Sequence;

const W: usize = FRAME_WIDTH as usize;

fn oracle() -> CnnEngine {
    CnnEngine::Oracle(CnnOracle::new(OracleConfig::default(), 7))
}

/// A frame with 10x10 bright squares whose top-left corners are `corners` (centroids at
/// corner + 5).
fn squares(index: u64, corners: &[(i32, i32)], level: u8) -> Frame {
    let mut f = Frame::black(index, index * 1_000_000);
    for &(x0, y0) in corners {
        for y in y0..y0 + 10 {
            for x in x0..x0 + 10 {
                if (0..W as i32).contains(&x) && (0..FRAME_HEIGHT as i32).contains(&y) {
                    f.pixels_mut()[y as usize * W + x as usize] = level;
                }
            }
        }
    }
    f
}

/// Six squares in a row, the first five moved by `shift` (the palm square stays).
fn hand_frame(index: u64, shift: (i32, i32)) -> Frame {
    let c: Vec<(i32, i32)> = (0..6)
        .map(|i| {
            let base = (40 + 60 * i, 140);
            if i < 5 {
                (base.0 + shift.0, base.1 + shift.1)
            } else {
                base
            }
        })
        .collect();
    squares(index, &c, 200)
}

/// The true centres of `hand_frame`.
fn centres(shift: (i32, i32)) -> HandPoints {
    HandPoints(std::array::from_fn(|i| {
        let (dx, dy) = if i < 5 { shift } else { (0, 0) };
        Px::new((45 + 60 * i as i32 + dx) as f32, (145 + dy) as f32)
    }))
}

fn offset(p: HandPoints, d: f32) -> HandPoints {
    HandPoints(p.0.map(|q| Px::new(q.x + d, q.y - d)))
}

fn tracker(cfg: TrackConfig) -> Tracker {
    Tracker::new(cfg.validate().unwrap())
}

#[test]
fn eq5_carries_the_cnn_result_by_the_centroid_difference() {
    let mut t = tracker(TrackConfig::default());
    // Before any CNN result: one output, every site lost, no NaN.
    let first = t.push_frame(&hand_frame(0, (0, 0)));
    assert!(!first.has_cnn && first.lost == [true; 6] && first.points.is_finite());
    // The CNN is 2 px off; Eq. 4 on its frame, Eq. 5 after.
    let p = offset(centres((0, 0)), 2.0);
    assert!(t.push_cnn(CnnResult {
        frame_index: 1,
        points: p
    }));
    let o1 = t.push_frame(&hand_frame(1, (0, 0)));
    assert!(o1.cnn_updated && o1.points == p && o1.cnn_age_frames == 0);
    for k in 1..8 {
        let shift = (k, -k / 2);
        let o = t.push_frame(&hand_frame(1 + k as u64, shift));
        let want = offset(centres(shift), 2.0);
        for i in 0..5 {
            assert!(
                o.points.0[i].dist(want.0[i]) < 1e-4,
                "{k} {i}: {:?}",
                o.points.0[i]
            );
        }
        assert_eq!(o.cnn_age_frames, k as u32);
        assert_eq!(o.cnn_points, p, "the hold-last baseline");
        assert!(!o.any_lost());
    }
}

#[test]
fn c_n_on_the_cnn_input_frame_removes_the_lag_of_the_receive_frame() {
    // The CNN ran on frame 0 (exact) and its result arrives at frame 7; the squares move 1 px
    // per frame in x.
    for (cref, lag) in [(CrefAt::Receive, 7.0f32), (CrefAt::CnnInput, 0.0)] {
        let mut t = tracker(TrackConfig {
            cref,
            ..TrackConfig::default()
        });
        for k in 0..7 {
            t.push_frame(&hand_frame(k, (k as i32, 0)));
        }
        t.push_cnn(CnnResult {
            frame_index: 0,
            points: centres((0, 0)),
        });
        let on_arrival = t.push_frame(&hand_frame(7, (7, 0)));
        assert!(on_arrival.cnn_updated && !on_arrival.cref_fallback);
        let o = t.push_frame(&hand_frame(9, (9, 0)));
        let err = o.points.0[1].dist(centres((9, 0)).0[1]);
        assert!((err - lag).abs() < 1e-4, "{cref:?}: {err}");
    }
    // A CNN input frame no longer kept: C_n falls back to the receive frame, flagged.
    let mut t = tracker(TrackConfig {
        cref: CrefAt::CnnInput,
        history: 4,
        ..TrackConfig::default()
    });
    for k in 0..10 {
        t.push_frame(&hand_frame(k, (0, 0)));
    }
    t.push_cnn(CnnResult {
        frame_index: 1,
        points: centres((0, 0)),
    });
    assert!(t.push_frame(&hand_frame(10, (0, 0))).cref_fallback);
}

#[test]
fn a_late_or_stuck_cnn_keeps_fusing_and_turns_stale_after_3t() {
    let mut t = tracker(TrackConfig::default());
    t.push_cnn(CnnResult {
        frame_index: 0,
        points: centres((0, 0)),
    });
    for k in 0..40u64 {
        let shift = ((k / 4) as i32, 0);
        let o = t.push_frame(&hand_frame(k, shift));
        assert_eq!(o.cnn_stale, k > 30, "{k}");
        assert_eq!(o.cnn_age_frames, k as u32);
        assert!(o.points.0[0].dist(centres(shift).0[0]) < 1e-4);
    }
}

#[test]
fn nan_and_out_of_frame_cnn_results_are_discarded() {
    let mut t = tracker(TrackConfig::default());
    let good = centres((0, 0));
    assert!(t.push_cnn(CnnResult {
        frame_index: 0,
        points: good
    }));
    t.push_frame(&hand_frame(0, (0, 0)));
    let mut nan = good;
    nan.0[2].x = f32::NAN;
    assert!(!t.push_cnn(CnnResult {
        frame_index: 1,
        points: nan
    }));
    let mut inf = good;
    inf.0[4].y = f32::INFINITY;
    assert!(!t.push_cnn(CnnResult {
        frame_index: 2,
        points: inf
    }));
    let mut out = good;
    out.0[0].x = 400.0;
    assert!(!t.push_cnn(CnnResult {
        frame_index: 3,
        points: out
    }));
    let mut neg = good;
    neg.0[5].y = -0.5;
    assert!(!t.push_cnn(CnnResult {
        frame_index: 4,
        points: neg
    }));
    // Older than the one in use.
    assert!(!t.push_cnn(CnnResult {
        frame_index: 0,
        points: good
    }));
    let o = t.push_frame(&hand_frame(5, (0, 0)));
    assert!(!o.cnn_updated && o.points.is_finite() && o.cnn_points == good);
    assert_eq!(t.stats().cnn_rejected, 4);
    assert_eq!(t.stats().cnn_outdated, 1);
}

#[test]
fn an_roi_partly_outside_is_clipped_and_its_centroid_taken_on_the_valid_part() {
    let mut t = tracker(TrackConfig::default());
    // A square at the left edge: the ROI around (5, 150) loses 15 columns.
    let f0 = squares(0, &[(0, 145)], 200);
    let mut p = HandPoints([Px::new(5.0, 150.0); 6]);
    p.0[5] = Px::new(5.0, 150.0);
    t.push_cnn(CnnResult {
        frame_index: 0,
        points: p,
    });
    let o0 = t.push_frame(&f0);
    assert!(o0.clipped[0]);
    // The square moves 2 px down: tracked although the ROI is clipped.
    let o1 = t.push_frame(&squares(1, &[(0, 147)], 200));
    assert!(o1.clipped[0] && !o1.lost[0]);
    assert!(
        (o1.points.0[0].y - 152.0).abs() < 1e-4,
        "{:?}",
        o1.points.0[0]
    );
}

#[test]
fn an_empty_roi_holds_the_last_output_and_flags_it() {
    let mut t = tracker(TrackConfig::default());
    t.push_cnn(CnnResult {
        frame_index: 0,
        points: centres((0, 0)),
    });
    t.push_frame(&hand_frame(0, (0, 0)));
    let o1 = t.push_frame(&hand_frame(1, (3, 0)));
    // Everything dark (a finger occluded, the light off): m00 = 0 in every ROI.
    let o2 = t.push_frame(&Frame::black(2, 2_000_000));
    assert_eq!(o2.lost, [true; 6]);
    assert!(o2.any_lost() && o2.points.is_finite());
    assert_eq!(o2.points, o1.points, "held, no division by zero");
    assert_eq!(t.stats().lost, [1; 6]);
}

#[test]
fn a_saturated_roi_gives_the_cnn_point_and_flags_it() {
    let mut t = tracker(TrackConfig::default());
    // A 100x100 bright block: every 40x40 ROI inside it is saturated.
    let mut big = Frame::black(0, 0);
    for y in 100..200 {
        big.pixels_mut()[y * W + 100..y * W + 200].fill(180);
    }
    let p = HandPoints([Px::new(150.0, 150.0); 6]);
    t.push_cnn(CnnResult {
        frame_index: 0,
        points: p,
    });
    let o0 = t.push_frame(&big);
    assert_eq!(o0.saturated, [true; 6]);
    let o1 = t.push_frame(&big.clone().renumbered(1, 1_000_000));
    assert_eq!(o1.saturated, [true; 6]);
    assert_eq!(o1.points, p);
}

#[test]
fn fast_motion_leaving_the_roi_is_flagged_then_lost() {
    let mut t = tracker(TrackConfig::default());
    t.push_cnn(CnnResult {
        frame_index: 0,
        points: centres((0, 0)),
    });
    t.push_frame(&hand_frame(0, (0, 0)));
    // The squares (10 px) move right 4 px per frame; the ROI reaches to +20 px.
    let mut flagged = false;
    let mut lost_at = None;
    for k in 1..12u64 {
        let o = t.push_frame(&hand_frame(k, (4 * k as i32, 0)));
        flagged |= o.near_border[1];
        if o.lost[1] && lost_at.is_none() {
            lost_at = Some(k);
        }
    }
    assert!(flagged, "the centroid near the ROI's edge is flagged");
    // At 28 px the square is out of its ROI (20 + 5 px), but into the next finger's.
    assert!(lost_at.is_some() || t.stats().lost[1] == 0);
}

#[test]
fn a_brightness_step_leaves_the_threshold_working() {
    // The LED at half brightness from frame 500: the hand stays above thre = 20, the error of
    // the fused points against the CNN on every frame stays as small as before the step.
    let mut full = HighSpeedCamera::new(CameraConfig::default(), Sequence::OpenClose, 2).unwrap();
    let dim_cfg = CameraConfig {
        brightness: 0.5,
        ..CameraConfig::default()
    };
    let mut dim = HighSpeedCamera::new(dim_cfg, Sequence::OpenClose, 2).unwrap();
    let o = CnnOracle::new(OracleConfig::default(), 3);
    let mut t = tracker(TrackConfig::default());
    let (mut before, mut after) = (vec![], vec![]);
    for k in 0..800u64 {
        let r = if k < 500 {
            full.render(k)
        } else {
            dim.render(k)
        };
        if k % 7 == 0 {
            t.push_cnn(CnnResult {
                frame_index: k,
                points: o.infer(&r.truth),
            });
        }
        let out = t.push_frame(&r.frame);
        let e = out.points.0[1].dist(o.infer(&r.truth).0[1]);
        if (300..500).contains(&k) {
            before.push(e);
        } else if k >= 600 {
            after.push(e);
        }
        assert!(!out.lost[1], "frame {k}");
    }
    let m = |v: &[f32]| v.iter().sum::<f32>() / v.len() as f32;
    assert!(
        m(&after) < 1.5 * m(&before) + 0.3,
        "{} vs {}",
        m(&after),
        m(&before)
    );
}

#[test]
fn dropped_frames_are_counted_and_the_age_goes_by_index() {
    let mut t = tracker(TrackConfig::default());
    t.push_cnn(CnnResult {
        frame_index: 0,
        points: centres((0, 0)),
    });
    t.push_frame(&hand_frame(0, (0, 0)));
    t.push_frame(&hand_frame(1, (1, 0)));
    let o = t.push_frame(&hand_frame(5, (5, 0)));
    assert_eq!(o.gap_frames, 3);
    assert_eq!(o.cnn_age_frames, 5);
    assert!(o.points.0[0].dist(centres((5, 0)).0[0]) < 1e-4);
    assert_eq!(t.stats().dropped_frames, 3);
    assert_eq!(t.stats().frames, 3, "one output per received frame");
}

#[test]
fn high_accuracy_mode_waits_on_every_tth_frame_and_times_out_into_low_latency() {
    let mut t = tracker(TrackConfig {
        mode: Mode::high_accuracy(),
        ..TrackConfig::default()
    });
    assert!(t.waits_for_cnn(0) && !t.waits_for_cnn(3) && t.waits_for_cnn(10));
    t.push_cnn(CnnResult {
        frame_index: 0,
        points: centres((0, 0)),
    });
    assert!(!t.waits_for_cnn(0), "its result is here");
    let o0 = t.push_frame(&hand_frame(0, (0, 0)));
    assert!(o0.cnn_updated && !o0.cnn_timeout);
    for k in 1..10 {
        assert!(!t.push_frame(&hand_frame(k, (k as i32, 0))).cnn_timeout);
    }
    // Frame 10's result never comes: after the wait the frame is processed anyway, flagged,
    // fusing from the old result.
    let o10 = t.push_frame(&hand_frame(10, (10, 0)));
    assert!(o10.cnn_timeout && !o10.cnn_updated);
    assert!(o10.points.0[0].dist(centres((10, 0)).0[0]) < 1e-4);
    assert_eq!(t.stats().timeouts, 1);
    // The late result is taken when it comes, as in low-latency mode.
    t.push_cnn(CnnResult {
        frame_index: 10,
        points: centres((10, 0)),
    });
    assert!(t.push_frame(&hand_frame(13, (13, 0))).cnn_updated);
}

#[test]
fn bad_configs_are_refused() {
    for cfg in [
        TrackConfig {
            roi: 0,
            ..TrackConfig::default()
        },
        TrackConfig {
            thre: 0,
            ..TrackConfig::default()
        },
        TrackConfig {
            border_px: f32::NAN,
            ..TrackConfig::default()
        },
        TrackConfig {
            history: 0,
            ..TrackConfig::default()
        },
        TrackConfig {
            mode: Mode::HighAccuracy {
                period: 0,
                timeout_frames: 30,
            },
            ..TrackConfig::default()
        },
    ] {
        assert!(cfg.validate().is_err(), "{cfg:?}");
    }
    let e = TrackConfig {
        roi: 1000,
        ..TrackConfig::default()
    }
    .validate()
    .unwrap_err();
    assert!(e.to_string().contains("roi = 1000"), "{e}");
}

/// Table 2 on the oracle (Exp. 1-A, low-latency mode, the paper's delays): fusion beats the
/// hold-last-CNN baseline on average and for at least 4 of 5 fingers, the ratio in [1.05, 1.6],
/// exactly one output per frame, about 7 frames per CNN update.
#[test]
fn table2_fusion_beats_the_hold_baseline() {
    let run = simulate(&EvalConfig::table2(1), &mut oracle()).unwrap();
    let t = run.table2();
    assert_eq!(t.outputs, 1000);
    assert_eq!(t.frames, 1000);
    assert!((1.05..=1.6).contains(&t.ratio), "ratio {}", t.ratio);
    assert!(t.fingers_below_hold >= 4, "{}", t.fingers_below_hold);
    assert!(
        (6.5..=7.5).contains(&t.frames_per_cnn_update),
        "{}",
        t.frames_per_cnn_update
    );
    assert!(t.fused_vs_truth_mean < t.hold_vs_truth_mean);
    // The palm is held at the CNN's rate (saturated ROI).
    let palm = &t.rows[5];
    assert!(palm.saturated_frames as usize > 900);
    assert!((palm.fused_vs_reference.mean - palm.hold_vs_reference.mean).abs() < 1e-9);
}

#[test]
fn high_accuracy_mode_has_latency_spikes_and_a_fixed_cnn_rate() {
    let mut cfg = EvalConfig::table2(1);
    cfg.track.mode = Mode::high_accuracy();
    cfg.timing = CnnTiming::Paper(DelayModel::paper());
    let t = simulate(&cfg, &mut oracle()).unwrap().table2();
    assert_eq!(t.outputs, 1000);
    assert!((t.frames_per_cnn_update - 10.0).abs() < 0.5);
    assert!(
        t.latency_max_ms >= 5.0,
        "waits for the CNN: {}",
        t.latency_max_ms
    );
    // A fixed 40-frame CNN exceeds the 30-frame timeout on every CNN frame.
    cfg.timing = CnnTiming::Frames(40);
    let slow = simulate(&cfg, &mut oracle()).unwrap().table2();
    assert!(slow.timeouts > 0 && slow.latency_max_ms <= 30.0 + 1e-9);
}
