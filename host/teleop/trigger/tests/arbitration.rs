//! The arbitration's safety rules over random operator scripts and injected faults
//! (`docs/teleop/trigger.md` section 3): the arbiter never commands close on data older than
//! the bound, on flagged data, while the pipeline is not armed or while the operator commands
//! open, and the operator's release is never blocked.

use inhand_system::ethercat::pdo::FINGERS;
use inhand_teleop_trigger::arbiter::{
    Arbiter, Config, HandCommand, InHandTrigger, Inputs, Operator, Reason,
};
use proptest::prelude::*;

const BOUND_MS: f64 = 150.0;
const STEP_US: f64 = 5_000.0;

/// One scripted tick: the operator's interval state and what the in-hand side delivers.
#[derive(Clone, Copy, Debug)]
enum Fault {
    None,
    /// Evidence older than the bound at decode.
    Stale,
    Flagged,
    /// EtherCAT cycles lost: the trigger's frame decoded long before this tick.
    Lost(u32),
}

fn script() -> impl Strategy<Value = Vec<(bool, Operator<u8>, Option<(u8, Fault)>)>> {
    let interval = (
        any::<bool>(),
        prop_oneof![
            3 => Just(Operator::None),
            1 => (0u8..3).prop_map(Operator::Grasp),
            1 => Just(Operator::Release),
        ],
        1usize..20,
    );
    let fault = prop_oneof![
        3 => Just(Fault::None),
        1 => Just(Fault::Stale),
        1 => Just(Fault::Flagged),
        1 => (1u32..60).prop_map(Fault::Lost),
    ];
    (
        proptest::collection::vec(interval, 1..12),
        proptest::collection::vec(proptest::option::weighted(0.3, (0u8..=150, fault)), 240),
    )
        .prop_map(|(intervals, triggers)| {
            intervals
                .into_iter()
                .flat_map(|(armed, op, n)| std::iter::repeat_n((armed, op), n))
                .zip(triggers)
                .map(|((armed, op), t)| (armed, op, t))
                .collect()
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn never_closes_on_bad_data_or_against_the_operator(script in script()) {
        let mut a = Arbiter::new(
            Config { grasp: 9u8, max_age_ms: BOUND_MS, fingers: [true; FINGERS] }
                .validate(150)
                .unwrap(),
        );
        let mut previous = None;
        for (k, (armed, operator, trigger)) in script.into_iter().enumerate() {
            let now = k as f64 * STEP_US;
            let trigger = trigger.map(|(age, fault)| {
                let (age, decoded, flagged) = match fault {
                    Fault::None => (age, now, false),
                    Fault::Stale => (age.saturating_add(151), now, false),
                    Fault::Flagged => (age, now, true),
                    Fault::Lost(n) => (age, now - n as f64 * 1_000.0, false),
                };
                InHandTrigger { decoded_us: decoded, evidence_age_ms: age, flagged }
            });
            let out = a.tick(Inputs { now_us: now, armed, operator, trigger });
            let true_age = trigger.map(|t| t.evidence_age_ms as f64 + (now - t.decoded_us) / 1e3);
            for d in &out.decisions {
                prop_assert_eq!(d.t_us, now);
                if d.reason == Reason::TriggerFired {
                    let t = trigger.unwrap();
                    prop_assert!(armed, "fired while not armed");
                    prop_assert!(!t.flagged, "fired on flagged data");
                    prop_assert!(true_age.unwrap() <= BOUND_MS, "fired on {true_age:?} ms old data");
                    prop_assert!(operator != Operator::Release, "fired against the release");
                    prop_assert_eq!(d.command, Some(HandCommand::Close(9)));
                }
            }
            if operator == Operator::Release {
                // Release always wins, and a changed release goes out in this very tick.
                prop_assert!(!matches!(out.command, Some(HandCommand::Close(_))));
                if previous != Some(Operator::Release) {
                    prop_assert_eq!(out.command, Some(HandCommand::Open));
                    prop_assert_eq!(out.decisions[0].reason, Reason::OperatorRelease);
                }
                prop_assert_eq!(a.state().commanded, Some(HandCommand::Open));
            }
            // A trigger this tick is always logged with a reason.
            prop_assert_eq!(
                out.decisions.iter().filter(|d| d.age_ms.is_some()).count(),
                trigger.is_some() as usize
            );
            previous = Some(operator);
        }
    }
}
