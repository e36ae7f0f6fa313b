//! The LWR handover end to end on the shipped drill weights (`docs/teleop/trigger.md` section
//! 5): short, with the event-level accelerator except where the cycle engine is the point.

use inhand_scenario::Setup;
use inhand_system::fpga::EngineKind;
use inhand_system::mcu::FlashImage;
use inhand_system::mcu::flash::{FlashObject, STM32H753_FLASH_BYTES};
use inhand_teleop::operator::Profile;
use inhand_teleop_lwr::pipeline::{MarkerSource, PipelineConfig};
use inhand_teleop_lwr::scene::{Scenario, SceneConfig};
use inhand_teleop_trigger::arbiter::Reason;
use inhand_teleop_trigger::lwr::{HandoverRun, default_run};

fn run(engine: EngineKind) -> HandoverRun {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../..");
    let package = quant::package::Package::load(&root.join("weights/drill/drill.inhand")).unwrap();
    let flash = FlashImage::build(
        vec![FlashObject::from_package(&package)],
        STM32H753_FLASH_BYTES,
    )
    .unwrap();
    let mut setup = Setup::new(flash, "drill").unwrap();
    setup.accelerator = engine;
    let mut pipeline = PipelineConfig::new(SceneConfig {
        scenario: Scenario::Power,
        clutter: 0,
        seed: 1,
        profile: Profile::builtin("adult_m").unwrap(),
    });
    pipeline.markers = MarkerSource::TrueCode;
    pipeline.frames = Some(510);
    default_run(pipeline, setup)
}

/// The cycle-accurate engine end to end (the one test that runs it in the combined loop).
#[test]
fn the_trigger_closes_on_the_drill_before_the_operator() {
    let r = run(EngineKind::Cycle);
    let t = r.trial(1, 0).unwrap();
    eprintln!("{:?} {:?}", t.times, t.arbiter);
    assert!(t.times.grasped, "{:?}", t.times);
    assert!(t.by_trigger);
    let fired = t
        .decisions
        .iter()
        .find(|d| d.reason == Reason::TriggerFired)
        .unwrap();
    assert!(fired.age_ms.unwrap() <= 150.0);
    assert!(t.times.trigger_ms.unwrap() + 200.0 < t.times.operator_ms.unwrap());
}

/// The fault injectors of both halves at once: camera drops and tears, MCU-link errors, EtherCAT
/// loss and corruption, T2CMD loss, duplication, reordering and delay, and the operator's hand
/// out of view during the reach. The arbiter never closes on bad data or while not armed, and
/// the operator's release always goes out.
#[test]
fn faults_of_both_halves_never_grasp_on_bad_data_nor_block_the_release() {
    let mut r = run(EngineKind::Estimate);
    r.setup.faults = inhand_scenario::Faults {
        link_errors: 0.01,
        frame_drops: 0.15,
        torn_frames: 0.05,
        ethercat_loss: 0.1,
        ethercat_corrupt: 0.05,
    };
    r.pipeline.faults.t2 = inhand_teleop::transport::fault::FaultSpec {
        seed: 3,
        loss: 0.2,
        duplicate: 0.1,
        reorder: 0.1,
        reorder_hold_max_us: 50_000,
        delay: 0.1,
        delay_max_us: 30_000,
        corrupt: 0.0,
    };
    // The hand out of view during the reach: frames 330-340, a third of a second, under the
    // command logic's 0.5 s hand-lost time.
    r.pipeline.faults.out_of_view = Some((330, 340));
    // Through the release (20-20.6 s).
    r.pipeline.frames = Some(660);
    r.keep_steps = true;
    for i in 0..2 {
        let t = r.trial(7, i).unwrap();
        let log = &t.inhand;
        assert!(
            log.camera.dropped > 0 && log.master.lost > 0,
            "{:?}",
            log.camera
        );
        // The in-hand trigger used only values the FPGA computed from images that arrived.
        if let Some(trig) = &log.trigger {
            for e in &trig.trigger.evidence {
                assert!(e.age_ms <= 150);
                let r = log
                    .results
                    .iter()
                    .find(|r| r.finger == e.finger && r.seq as u16 == e.seq)
                    .expect("an FPGA result behind every value");
                assert_eq!(r.positive, Some(e.positive as u32));
                assert!(!log.drops.contains(&(e.finger, e.seq as u32)));
            }
        }
        let phase_at = |t_us: f64| {
            t.ticks
                .iter()
                .find(|k| (k.robot.t_s * 1e6 - t_us).abs() < 1.0)
                .and_then(|k| k.robot.phase)
        };
        for d in &t.decisions {
            if d.reason == Reason::TriggerFired {
                assert_eq!(
                    phase_at(d.t_us),
                    Some(inhand_teleop_lwr::code::Phase::Reach)
                );
                assert!(d.age_ms.unwrap() <= 150.0);
            }
        }
        // The release went out in the first step the robot PC was in RELEASE.
        let release = t
            .ticks
            .iter()
            .find(|k| k.robot.phase == Some(inhand_teleop_lwr::code::Phase::Release))
            .expect("the operator released");
        let d = t
            .decisions
            .iter()
            .find(|d| d.reason == Reason::OperatorRelease)
            .expect("a logged release");
        assert!((d.t_us - release.robot.t_s * 1e6).abs() < 1.0);
        assert_eq!(
            d.command,
            Some(inhand_teleop_trigger::arbiter::HandCommand::Open)
        );
        assert!(
            t.decisions
                .iter()
                .all(|x| x.t_us < d.t_us || x.reason != Reason::TriggerFired)
        );
    }
}
