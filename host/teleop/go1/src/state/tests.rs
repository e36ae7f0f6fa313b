use super::*;

fn machine() -> StateMachine {
    StateMachine::new(StateConfig::default().validate().unwrap())
}

fn ev(g: Gesture) -> StateInput {
    StateInput {
        event: Some(g),
        hand: true,
    }
}

const QUIET: StateInput = StateInput {
    event: None,
    hand: true,
};

/// A machine in `mode` at t = 10 s, with no refractory pending.
fn in_mode(mode: Mode) -> StateMachine {
    let mut m = machine();
    let path: &[Gesture] = match mode {
        Mode::DogStop => &[],
        Mode::DogMove => &[Gesture::Palm],
        Mode::ArmHold => &[Gesture::Switch],
        Mode::ArmTrack => &[Gesture::Switch, Gesture::Palm],
    };
    for (i, g) in path.iter().enumerate() {
        m.process(ev(*g), i as f64 * 2.0);
    }
    assert_eq!(m.mode(), mode);
    m
}

#[test]
fn starts_in_dog_stop() {
    assert_eq!(machine().mode(), Mode::DogStop);
    let out = machine().process(QUIET, 0.0);
    assert_eq!(out.dog, DogOut::Zero);
    assert_eq!(out.arm, ArmOut::Hold);
    assert!(!out.gripper_closed);
}

#[test]
fn every_transition_of_the_table() {
    use Gesture::*;
    use Mode::*;
    // (state, gesture, next state, dog output, gripper toggled)
    let table = [
        (DogStop, Palm, DogMove, DogOut::Stream, false),
        (DogStop, Fist, DogStop, DogOut::Zero, false),
        (DogStop, Pinch, DogStop, DogOut::Zero, false),
        (DogStop, Switch, ArmHold, DogOut::Zero, false),
        (DogStop, Empty, DogStop, DogOut::Zero, false),
        (DogMove, Palm, DogMove, DogOut::Stream, false),
        (DogMove, Fist, DogStop, DogOut::Zero, false),
        (DogMove, Pinch, DogMove, DogOut::Stream, false),
        (DogMove, Switch, ArmHold, DogOut::Zero, false),
        (DogMove, Empty, DogMove, DogOut::Stream, false),
        (ArmHold, Palm, ArmTrack, DogOut::Zero, false),
        (ArmHold, Fist, ArmHold, DogOut::Zero, false),
        (ArmHold, Pinch, ArmHold, DogOut::Zero, true),
        (ArmHold, Switch, DogStop, DogOut::Zero, false),
        (ArmHold, Empty, ArmHold, DogOut::Zero, false),
        (ArmTrack, Palm, ArmTrack, DogOut::Zero, false),
        (ArmTrack, Fist, ArmHold, DogOut::Zero, false),
        (ArmTrack, Pinch, ArmTrack, DogOut::Zero, true),
        (ArmTrack, Switch, DogStop, DogOut::Zero, false),
        (ArmTrack, Empty, ArmTrack, DogOut::Zero, false),
    ];
    assert_eq!(table.len(), Mode::ALL.len() * Gesture::ALL.len());
    for (from, g, to, dog, toggled) in table {
        let mut m = in_mode(from);
        let out = m.process(ev(g), 10.0);
        assert_eq!(out.mode, to, "{from:?} + {g:?}");
        assert_eq!(out.dog, dog, "{from:?} + {g:?}");
        assert_eq!(out.gripper_changed, toggled, "{from:?} + {g:?}");
        assert_eq!(out.gripper_closed, toggled, "{from:?} + {g:?}");
        assert_eq!(out.from, (from != to).then_some(from), "{from:?} + {g:?}");
        let arm = if to == ArmTrack {
            ArmOut::Track
        } else {
            ArmOut::Hold
        };
        assert_eq!(out.arm, arm, "{from:?} + {g:?}");
    }
}

#[test]
fn no_event_keeps_every_state() {
    for mode in Mode::ALL {
        let mut m = in_mode(mode);
        assert_eq!(m.process(QUIET, 10.0).mode, mode);
    }
}

#[test]
fn switch_while_moving_sends_zero_first() {
    let mut m = in_mode(Mode::DogMove);
    assert_eq!(m.process(QUIET, 9.0).dog, DogOut::Stream);
    let out = m.process(ev(Gesture::Switch), 10.0);
    assert_eq!(out.from, Some(Mode::DogMove));
    assert_eq!(out.mode, Mode::ArmHold);
    assert_eq!(out.dog, DogOut::Zero);
    assert_eq!(out.arm, ArmOut::Hold);
    // Back to the dog: it is stopped, not moving, until a new palm.
    let out = m.process(ev(Gesture::Switch), 12.0);
    assert_eq!(out.mode, Mode::DogStop);
    assert_eq!(out.dog, DogOut::Zero);
}

#[test]
fn flicker_never_toggles_twice_inside_the_refractory() {
    let mut m = in_mode(Mode::DogMove);
    assert_eq!(m.process(ev(Gesture::Switch), 10.0).mode, Mode::ArmHold);
    for k in 1..30 {
        let t = 10.0 + k as f64 / 30.0;
        assert_eq!(m.process(ev(Gesture::Switch), t).mode, Mode::ArmHold, "{t}");
    }
    assert_eq!(m.process(ev(Gesture::Switch), 11.0).mode, Mode::DogStop);

    let mut m = in_mode(Mode::ArmHold);
    assert!(m.process(ev(Gesture::Pinch), 10.0).gripper_closed);
    for k in 1..30 {
        let out = m.process(ev(Gesture::Pinch), 10.0 + k as f64 / 30.0);
        assert!(out.gripper_closed && !out.gripper_changed);
    }
    let out = m.process(ev(Gesture::Pinch), 11.5);
    assert!(!out.gripper_closed && out.gripper_changed);
}

#[test]
fn lost_hand_coasts_then_stops() {
    let mut m = in_mode(Mode::DogMove);
    let lost = StateInput {
        event: None,
        hand: false,
    };
    assert_eq!(m.process(lost, 10.0).dog, DogOut::KeepLast);
    assert_eq!(m.process(lost, 10.1).dog, DogOut::KeepLast);
    let out = m.process(lost, 10.134);
    assert_eq!(out.dog, DogOut::Zero);
    assert_eq!(out.mode, Mode::DogStop);
    // A hand back with no palm leaves it stopped.
    assert_eq!(m.process(QUIET, 10.2).dog, DogOut::Zero);

    let mut m = in_mode(Mode::ArmTrack);
    let out = m.process(lost, 10.0);
    assert_eq!((out.mode, out.arm), (Mode::ArmTrack, ArmOut::Hold));
    assert_eq!(m.process(QUIET, 10.5).arm, ArmOut::Track);
}

#[test]
fn gripper_survives_target_changes() {
    let mut m = in_mode(Mode::ArmTrack);
    assert!(m.process(ev(Gesture::Pinch), 10.0).gripper_closed);
    m.process(ev(Gesture::Switch), 11.0);
    let out = m.process(ev(Gesture::Pinch), 13.0);
    assert!(
        out.gripper_closed && !out.gripper_changed,
        "pinch ignored on the dog"
    );
}

#[test]
fn config_is_checked() {
    for bad in [f64::NAN, -0.1, 61.0, f64::INFINITY] {
        assert!(
            StateConfig {
                refractory_s: bad,
                ..StateConfig::default()
            }
            .validate()
            .is_err()
        );
        assert!(
            StateConfig {
                coast_s: bad,
                ..StateConfig::default()
            }
            .validate()
            .is_err()
        );
    }
}

#[test]
fn armed_is_arm_track_and_a_trigger_close_is_refused_elsewhere() {
    for mode in [Mode::DogStop, Mode::DogMove, Mode::ArmHold] {
        let mut m = in_mode(mode);
        assert!(!m.armed());
        assert!(!m.close_from_trigger(10.0, 2.0), "{mode:?}");
        assert!(!m.gripper_closed());
    }
    let mut m = in_mode(Mode::ArmTrack);
    assert!(m.armed());
    assert!(!m.close_from_trigger(10.0, f64::NAN));
    assert!(m.close_from_trigger(10.0, 2.0));
    assert!(m.gripper_closed());
    // Already closed: nothing to do.
    assert!(!m.close_from_trigger(10.5, 2.0));
}

#[test]
fn the_operators_pinch_after_a_trigger_close_is_theirs_and_the_next_one_releases() {
    let mut m = in_mode(Mode::ArmTrack);
    assert!(m.close_from_trigger(10.0, 2.0));
    // The operator pinches too, 1.5 s later: the gripper stays closed, no command.
    let out = m.process(ev(Gesture::Pinch), 11.5);
    assert!(out.gripper_closed && !out.gripper_changed, "{out:?}");
    // Their next pinch opens it.
    let out = m.process(ev(Gesture::Pinch), 13.0);
    assert!(!out.gripper_closed && out.gripper_changed, "{out:?}");
    // A pinch after the absorb window opens it at once.
    let mut m = in_mode(Mode::ArmTrack);
    assert!(m.close_from_trigger(10.0, 2.0));
    let out = m.process(ev(Gesture::Pinch), 12.5);
    assert!(!out.gripper_closed && out.gripper_changed, "{out:?}");
}
