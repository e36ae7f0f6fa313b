//! The end-to-end loop on the CNN oracle: the Exp. 1-B decisions, the 40 ms budget and the
//! spec's faults the loop owns (`docs/teleop/highspeed.md` section 9).

use super::*;
use crate::oracle::{CnnOracle, OracleConfig};

fn shipped() -> Cart {
    Cart::from_json(include_str!("../../../../../weights/highspeed_tree.json")).unwrap()
}

fn run(config: PipelineConfig) -> RunReport {
    let engine = CnnEngine::Oracle(CnnOracle::new(OracleConfig::default(), config.seed));
    Pipeline::run(config, shipped(), engine).unwrap()
}

/// One 0 -> grasp and one grasp -> 0 change of the debounced label, nothing cross-class.
fn one_grasp_and_release(r: &RunReport) -> bool {
    let g = r.decisions.grasp;
    let changes: Vec<(Option<GraspLabel>, Option<GraspLabel>)> = r
        .records
        .windows(2)
        .filter(|w| w[0].decided != w[1].decided)
        .map(|w| (w[0].decided, w[1].decided))
        .collect();
    let non = Some(GraspLabel::NonGrasp);
    changes.iter().filter(|c| **c == (non, g)).count() == 1
        && changes.iter().filter(|c| **c == (g, non)).count() == 1
        && r.decisions.cross_class == 0
}

fn within(v: Option<u64>, target: u64, band: u64) -> bool {
    v.is_some_and(|v| v.abs_diff(target) <= band)
}

#[test]
fn exp_1b_decisions_fall_in_the_papers_bands() {
    for (seq, detect) in [(Sequence::Power, 82), (Sequence::Precision, 72)] {
        let r = run(PipelineConfig::paper(seq, 1));
        let d = r.decisions;
        assert!(within(d.judged, detect, 20), "{seq}: {d:?}");
        assert!(within(d.judged_release, 440, 20), "{seq}: {d:?}");
        assert!(one_grasp_and_release(&r), "{seq}: {d:?}");
        assert_eq!((r.frames, r.results), (1000, 1000));
        assert_eq!(r.records.iter().filter(|x| x.received).count(), 1000);
        // High-accuracy mode: the CNN on every 10th frame, which waits for it.
        assert_eq!(r.cnn_updates, 100);
        assert!(
            r.result.p99_ms > 1.0 && r.result.max_ms <= 31.0,
            "{:?}",
            r.result
        );
        assert_eq!(r.budget.debounce_ms, Some(10.0));
        assert_eq!(r.stats.calibrated_at, Some(0));
    }
}

/// Low-latency mode without a debounce: the paper's 1 + 3 + 36 = 40 ms from the decided
/// frame's exposure to every joint in band, about 7 frames per CNN result (R7).
#[test]
fn forty_ms_from_the_decision_and_seven_frames_per_cnn_result() {
    let c = PipelineConfig {
        mode: Mode::LowLatency,
        debounce_frames: 0,
        ..PipelineConfig::paper(Sequence::Precision, 1)
    };
    let r = run(c);
    let b = r.budget;
    assert_eq!(b.result_ms, Some(1.0));
    assert!(b.link_ms.is_some_and(|l| (2.0..=3.0).contains(&l)), "{b:?}");
    let total = b.decision_to_band_ms.unwrap();
    assert!((37.0..=43.0).contains(&total), "{b:?}");
    assert_eq!(b.total_ms, Some(total));
    assert!(
        (6.5..=7.5).contains(&r.frames_per_cnn_update),
        "{}",
        r.frames_per_cnn_update
    );
    assert_eq!(r.results, 1000);
    assert!(r.decisions.detected.is_some());
    // Every datagram crossed the socket within the 2-3 ms path plus the tick.
    assert!(r.link.count >= 990 && r.link.max_ms <= 4.0, "{:?}", r.link);
}

/// UDP loss, reordering, duplication and corruption with dropped camera frames: one result
/// per received frame, the gaps counted, newest-wins at the controller, and the decisions
/// still in the bands.
#[test]
fn network_faults_and_dropped_frames() {
    let c = PipelineConfig {
        network: NetworkSpec {
            loss: 0.05,
            reorder: 0.05,
            duplicate: 0.05,
            corrupt: 0.05,
            seed: 4,
            ..NetworkSpec::paper()
        },
        faults: LoopFaults {
            drop_every: Some(25),
            ..LoopFaults::default()
        },
        ..PipelineConfig::paper(Sequence::Power, 2)
    };
    let r = run(c);
    assert_eq!(r.stats.dropped_frames, 40);
    assert_eq!(r.results, 960);
    // The gaps before received frames (the last dropped frame has none after it).
    assert_eq!(r.tracker.dropped_frames, 39);
    assert!(within(r.decisions.judged, 82, 20), "{:?}", r.decisions);
    assert!(
        within(r.decisions.judged_release, 440, 20),
        "{:?}",
        r.decisions
    );
    assert!(one_grasp_and_release(&r), "{:?}", r.decisions);
    let (f, l) = (r.network.faults, r.receiver);
    assert!(
        f.lost > 10 && f.duplicated > 10 && f.corrupted > 10 && f.reordered > 10,
        "{f:?}"
    );
    assert!(
        l.duplicate > 0 && l.stale > 0 && l.bad_crc + l.malformed + l.bad_magic > 10,
        "{l:?}"
    );
    assert!(r.records.iter().all(|x| matches!(
        x.control.label,
        None | Some(GraspLabel::NonGrasp | GraspLabel::Power)
    )),);
}

/// NaN CNN results are discarded (the previous P kept) and the LED halved from frame 150
/// changes nothing the tree sees: the fixed threshold still separates the hand.
#[test]
fn nan_cnn_results_and_a_brightness_step() {
    let c = PipelineConfig {
        faults: LoopFaults {
            cnn_nan_every: Some(4),
            dim_from: Some(150),
            ..LoopFaults::default()
        },
        ..PipelineConfig::paper(Sequence::Precision, 3)
    };
    let r = run(c);
    assert_eq!(r.stats.cnn_nan_injected, 25);
    assert_eq!(r.tracker.cnn_rejected, 25);
    assert_eq!(r.cnn_updates, 75);
    assert!(r.records.iter().all(|x| x.points.is_finite()));
    assert!(within(r.decisions.judged, 72, 20), "{:?}", r.decisions);
    assert!(
        within(r.decisions.judged_release, 440, 20),
        "{:?}",
        r.decisions
    );
    assert!(one_grasp_and_release(&r), "{:?}", r.decisions);
    // No fingertip lost after the step.
    assert!(
        r.records[150..]
            .iter()
            .all(|x| !x.flags.contains(Flags::FINGER_LOST))
    );
}

/// A CNN stuck from frame 100: low-latency mode keeps fusing from the last result and flags
/// it stale after 3T = 30 frames; high-accuracy mode waits the 3T timeout once (the latency
/// spike), then runs as low-latency without waiting.
#[test]
fn a_stuck_cnn_turns_stale_or_times_out_once() {
    for mode in [Mode::LowLatency, Mode::high_accuracy()] {
        let c = PipelineConfig {
            mode,
            frames: 300,
            faults: LoopFaults {
                cnn_stuck_from: Some(100),
                ..LoopFaults::default()
            },
            ..PipelineConfig::paper(Sequence::Power, 5)
        };
        let r = run(c);
        assert_eq!(r.results, 300);
        let last = r.records.iter().rposition(|x| x.cnn_updated).unwrap();
        // A result already on its way when the CNN hung may still come (25 ms at most).
        assert!(last < 125, "{mode:?} {last}");
        let stale = |x: &FrameRecord| x.flags.contains(Flags::CNN_STALE);
        // Stale once the result in use is more than 30 frames older than the frame (its age
        // counts from the frame the CNN ran on, a few frames before it came).
        let first = r.records.iter().position(stale).unwrap();
        assert!(
            first > last && first <= last + 31,
            "{mode:?} {first} {last}"
        );
        assert!(r.records[first..].iter().all(stale), "{mode:?}");
        assert!(r.records.iter().all(|x| x.points.is_finite()));
        if matches!(mode, Mode::HighAccuracy { .. }) {
            // One 30 ms wait at the first CNN frame without an answer (the frames behind it
            // leave late as the backlog clears), then no more waiting.
            let waited = r.records.iter().filter(|x| x.result_ms >= 31.0).count();
            assert_eq!(waited, 1, "one 3T wait");
            let late: Vec<u64> = r
                .records
                .iter()
                .filter(|x| x.result_ms > 1.0 && x.frame >= 100)
                .map(|x| x.frame)
                .collect();
            assert!(late.iter().all(|&f| f <= 131), "{late:?}");
            assert!(r.tracker.timeouts >= 19, "{:?}", r.tracker);
        }
    }
}

#[test]
fn bad_settings_are_refused() {
    let engine = || CnnEngine::Oracle(CnnOracle::new(OracleConfig::default(), 1));
    let c = PipelineConfig {
        frames: 0,
        ..PipelineConfig::paper(Sequence::Power, 1)
    };
    assert!(matches!(
        Pipeline::new(c, shipped(), engine()),
        Err(PipelineError::Frames(0))
    ));
    let c = PipelineConfig {
        faults: LoopFaults {
            drop_every: Some(1),
            ..LoopFaults::default()
        },
        ..PipelineConfig::paper(Sequence::Power, 1)
    };
    let e = Pipeline::new(c, shipped(), engine()).err().unwrap();
    assert!(e.to_string().contains("drop_every"), "{e}");
    let c = PipelineConfig::paper(Sequence::Power, 1);
    assert!(matches!(
        Pipeline::run_live(c, shipped(), engine(), f64::NAN),
        Err(PipelineError::Seconds(_))
    ));
}

/// A short live run at real 1 kHz: the report is well formed (the counts add up). How many
/// frames miss their slot depends on the machine, so it is not checked here.
#[test]
fn a_live_run_reports_its_slots() {
    let c = PipelineConfig {
        mode: Mode::LowLatency,
        ..PipelineConfig::paper(Sequence::Power, 1)
    };
    let engine = CnnEngine::Oracle(CnnOracle::new(OracleConfig::default(), 1));
    let r = Pipeline::run_live(c, shipped(), engine, 0.2).unwrap();
    assert_eq!(r.slots, 200);
    assert_eq!(r.processed + r.skipped, 200);
    assert_eq!(r.dropped, r.skipped + r.late);
    assert_eq!(r.render.count as u64, r.processed);
    assert!(r.elapsed_s >= 0.2, "{r:?}");
}
