//! Scenario tests on the shipped trained weights (`weights/ruler`, `weights/drill`,
//! `weights/pencil`): small trial counts, bounded time.

use super::catch::{self, CatchConfig, CatchOutcome};
use super::handover::{self, HandoverConfig};
use super::pencil::PencilConfig;
use super::*;
use inhand_system::mcu::flash::{FlashObject, STM32H753_FLASH_BYTES};

fn setup(object: &str) -> Setup {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let objects = ["ruler", "drill", "pencil"]
        .iter()
        .map(|o| {
            let path = root.join(format!("weights/{o}/{o}.inhand"));
            FlashObject::from_package(&quant::package::Package::load(&path).unwrap())
        })
        .collect();
    let flash = FlashImage::build(objects, STM32H753_FLASH_BYTES).unwrap();
    Setup::new(flash, object).unwrap()
}

#[test]
fn catch_trials_run_end_to_end_and_the_breakdown_adds_up() {
    let s = setup("ruler");
    let (r, logs) = run_trials(&CatchConfig::default(), &s, 3, 5, &|| ()).unwrap();
    assert_eq!(r.trials.len(), 3);
    for (t, log) in r.trials.iter().zip(&logs) {
        check_trigger_evidence(log, 150).unwrap();
        // Every inference on the accelerator took the design's 273,188 cycles (clean link).
        assert!(
            log.results
                .iter()
                .all(|x| x.cycles == 273_188 && x.positive.is_some())
        );
        assert!(log.trigger.is_some(), "trial {}: {:?}", t.trial, t.outcome);
        if let (Some(resp), Some(b)) = (t.response_ms, t.breakdown) {
            assert!((b.total() - resp).abs() < 0.05, "{b:?} vs {resp}");
            // The EtherCAT legs are within one cycle plus the wire time.
            assert!(b.ethercat_to_pc > 0.0 && b.ethercat_to_pc <= 1.03);
            assert!(b.ethercat_to_hand > 0.0 && b.ethercat_to_hand <= 1.03);
            assert!(resp > 60.0 && resp < 300.0, "{resp}");
        }
        assert_ne!(t.outcome, CatchOutcome::ClosedEarly);
    }
    assert!(r.summary.caught >= 1);
    // 118-byte frames: 138 bytes on the wire, 11.04 us.
    assert_eq!(r.summary.system.frame_bytes, 118);
    assert!(r.summary.system.inference.over_budget == 0);
    // Same seed, same result.
    let (again, _) = run_trials(&CatchConfig::default(), &s, 1, 5, &|| ()).unwrap();
    assert_eq!(again.trials[0].response_ms, r.trials[0].response_ms);
}

#[test]
fn fault_injection_gives_no_wrong_trigger() {
    let mut s = setup("ruler");
    s.faults = Faults {
        link_errors: 0.01,
        frame_drops: 0.05,
        ethercat_loss: 0.01,
        ..Default::default()
    };
    let (r, logs) = run_trials(&CatchConfig::default(), &s, 6, 11, &|| ()).unwrap();
    let sys = &r.summary.system;
    // Every fault class actually happened, was detected and counted.
    assert!(sys.camera.dropped > 0, "{sys:?}");
    assert!(
        sys.link.corrupted > 0 && sys.link.corrupted == sys.link.retransmissions + sys.link.aborts
    );
    assert!(sys.ethercat.lost > 0);
    assert_eq!(
        sys.ethercat.sent,
        sys.ethercat.good + sys.ethercat.lost + sys.ethercat.fcs_errors + sys.ethercat.wkc_errors
    );
    for (t, log) in r.trials.iter().zip(&logs) {
        // A trigger only ever used values the FPGA computed from frames that arrived, from
        // verified records, fresh, through frames that passed every check.
        check_trigger_evidence(log, 150).unwrap();
        assert_ne!(t.outcome, CatchOutcome::ClosedEarly, "trial {}", t.trial);
        // Retransmitted records cost link time: those inferences took longer, never wrong.
        for x in &log.results {
            assert!(x.cycles >= 273_188 || x.positive.is_none());
        }
    }
    // Handover and pencil under the same faults.
    let s = Setup {
        faults: s.faults,
        ..setup("drill")
    };
    let (h, hl) = run_trials(&HandoverConfig::default(), &s, 1, 3, &|| ()).unwrap();
    check_trigger_evidence(&hl[0], 150).unwrap();
    assert!(h.trials[0].outcome != handover::HandoverOutcome::ClosedOnAir);
    let s = Setup {
        faults: s.faults,
        ..setup("pencil")
    };
    let (_, pl) = run_trials(&PencilConfig::default(), &s, 1, 3, &|| ()).unwrap();
    check_trigger_evidence(&pl[0], 150).unwrap();
}

#[test]
fn an_unknown_object_is_refused_and_never_acted_on() {
    let s = setup("ruler");
    assert!(matches!(
        Setup::new(s.flash.clone(), "cup"),
        Err(ScenarioError::UnknownObject { .. })
    ));
    // The PC asks for class 7, which the flash does not have: the hand reports the error,
    // runs no inference with unverified weights, and the controller never triggers.
    let mut bad = s.clone();
    bad.class = 7;
    let config = CatchConfig::default();
    let mut rng = inhand_rng::Rng::new(1);
    let mut world = catch::CatchWorld::new(config.geometry, &mut rng, None, 0.0);
    let log = bad
        .run(&mut world, config.trigger(), 1, 20_000.0, 300_000.0)
        .unwrap();
    assert!(log.trigger.is_none());
    assert!(log.results.iter().all(|r| r.positive.is_none()));
    assert!(log.control.hand_errors > 0);
    assert_eq!(log.loader.refused_selects, 1);
}
