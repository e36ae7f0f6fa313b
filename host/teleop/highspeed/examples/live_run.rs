//! The live 1 kHz run of `docs/teleop/highspeed.md` section 9 from the library, with the
//! settings of `inhand teleop highspeed run --live` (low-latency mode, debounce 10, the paper's
//! network path, the CNN in its own thread with the paper's delays): prints the `LiveReport` as
//! JSON (frames processed, skipped and late, render and compute times, exposure end to
//! datagram). Arguments: sequence (power, precision, open-close), CNN (oracle or trained),
//! seconds, seed.
//!
//! `cargo run --release -p inhand-teleop-highspeed --example live_run -- power oracle 10 1`

use inhand_teleop_highspeed::cnn::{Cnn, CnnEngine, shipped_path};
use inhand_teleop_highspeed::oracle::{CnnOracle, OracleConfig};
use inhand_teleop_highspeed::pipeline::{Pipeline, PipelineConfig};
use inhand_teleop_highspeed::sequence::Sequence;
use inhand_teleop_highspeed::track::Mode;
use inhand_teleop_highspeed::tree::Cart;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let arg = |i: usize, default: &str| args.get(i).cloned().unwrap_or_else(|| default.into());
    let sequence = Sequence::ALL
        .into_iter()
        .find(|s| s.name() == arg(0, "power"))
        .expect("a sequence: power, precision or open-close");
    let seconds: f64 = arg(2, "10").parse().expect("seconds");
    let seed: u64 = arg(3, "1").parse().expect("a seed");
    let engine = match arg(1, "oracle").as_str() {
        "oracle" => CnnEngine::Oracle(CnnOracle::new(OracleConfig::default(), seed)),
        "trained" => CnnEngine::trained(Cnn::load(&shipped_path()).expect("the shipped CNN")),
        other => panic!("CNN {other:?}: oracle or trained"),
    };
    let config = PipelineConfig {
        mode: Mode::LowLatency,
        ..PipelineConfig::paper(sequence, seed)
    };
    let tree = Cart::from_json(include_str!("../../../../weights/highspeed_tree.json"))
        .expect("the shipped tree");
    let report = Pipeline::run_live(config, tree, engine, seconds).expect("the live run");
    println!(
        "{}",
        serde_json::to_string_pretty(&report).expect("a JSON report")
    );
}
