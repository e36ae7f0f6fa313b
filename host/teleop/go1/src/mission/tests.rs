use super::*;

fn mission() -> Mission {
    Mission::new(OperatorModel::default(), Course::default()).unwrap()
}

#[test]
fn fifteen_seeded_trials_reach_the_paper_target() {
    let r = mission().run(15, 1).unwrap();
    for t in &r.trials {
        println!("{t:?}");
    }
    println!("{:?}", r.summary);
    assert!(r.summary.completed >= 13, "{:?}", r.summary);
    let mean = r.summary.mean_time_s.unwrap();
    assert!(mean > 20.0 && mean < 150.0, "{mean}");
    for t in &r.trials {
        assert_eq!(t.success, t.failure.is_none());
        assert!(t.time_s.is_finite() && t.time_s > 0.0);
    }
    // The recogniser decided: every trial's gestures measured, none instantaneous.
    let s = &r.summary;
    assert!(s.recognised >= 15 * 8, "{s:?}");
    let rec = s.mean_recognition_s.unwrap();
    assert!(rec > 0.3 && rec < 2.0, "{rec}");
    assert!(r.trials.iter().all(|t| t.classified_frames > 100));
}

#[test]
fn trials_are_deterministic_per_seed() {
    let m = mission();
    let a = m.trial(3, 42).unwrap();
    assert_eq!(a, m.trial(3, 42).unwrap());
    assert_ne!(a.time_s, m.trial(3, 43).unwrap().time_s);
}

#[test]
fn a_clumsy_operator_misses_grasps_and_a_slow_one_times_out() {
    let clumsy = Mission::new(
        OperatorModel {
            occluded_sigma_m: 0.05,
            ..OperatorModel::default()
        },
        Course::default(),
    )
    .unwrap()
    .run(10, 1)
    .unwrap();
    assert!(clumsy.summary.completed < 8, "{:?}", clumsy.summary);
    assert!(
        clumsy
            .trials
            .iter()
            .any(|t| t.failure.as_deref() == Some("grasp missed"))
    );
    let slow = Mission::new(
        OperatorModel {
            timeout_s: 10.0,
            ..OperatorModel::default()
        },
        Course::default(),
    )
    .unwrap()
    .run(2, 1)
    .unwrap();
    assert_eq!(slow.summary.completed, 0);
    assert!(
        slow.trials
            .iter()
            .all(|t| t.failure.as_deref() == Some("timeout"))
    );
}
