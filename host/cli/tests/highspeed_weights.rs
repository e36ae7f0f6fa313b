//! The shipped fingertip CNN of the high-speed pipeline (`weights/highspeed_cnn.safetensors`,
//! made by `inhand teleop highspeed train`; `docs/teleop/highspeed.md` section 3.2): it loads
//! from the default path, its report agrees with it, and on a freshly rendered set (a dataset
//! seed the training never saw) its MAE in 400x300 pixels stays near the reported one and below
//! the best constant guess, which random or constant weights cannot reach.

mod common;

use common::{ok, root};
use inhand_teleop_highspeed::cnn::{CANVAS, Cnn, OUTPUTS, Scratch, shipped_path};
use inhand_teleop_highspeed::cnn_dataset::{Dataset, DatasetConfig};
use serde_json::Value;

/// How much worse than its reported by-source MAE the shipped network may be on a fresh set
/// of 36 images (a small set: sampling spread).
const FRESH_MAE_SLACK: f64 = 1.5;

fn report() -> Value {
    let path = root().join("weights/highspeed_cnn.json");
    serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap()
}

fn mae_px(net: &Cnn, data: &Dataset) -> f64 {
    let mut scratch = Scratch::default();
    let mut sum = 0.0;
    for i in 0..data.len() {
        let out = net.forward(&data.input(i), &mut scratch).unwrap();
        let label = data.label(i);
        for k in 0..OUTPUTS {
            sum += f64::from((out[k] - label[k]).abs() * CANVAS);
        }
    }
    sum / (data.len() * OUTPUTS) as f64
}

/// MAE of the best constant guess (every label's mean), the floor any useless network is at.
fn mean_guess_mae_px(data: &Dataset) -> f64 {
    let n = data.len();
    let mean: Vec<f32> = (0..OUTPUTS)
        .map(|k| (0..n).map(|i| data.label(i)[k]).sum::<f32>() / n as f32)
        .collect();
    let mut sum = 0.0;
    for i in 0..n {
        let label = data.label(i);
        for k in 0..OUTPUTS {
            sum += f64::from((mean[k] - label[k]).abs() * CANVAS);
        }
    }
    sum / (n * OUTPUTS) as f64
}

#[test]
fn the_shipped_cnn_is_accurate_on_fresh_images() {
    assert_eq!(
        shipped_path().canonicalize().unwrap(),
        root()
            .join("weights/highspeed_cnn.safetensors")
            .canonicalize()
            .unwrap()
    );
    let net = Cnn::shipped().unwrap();
    assert_eq!(net.parameters(), 48_108);
    let data = Dataset::generate(&DatasetConfig {
        sources: 12,
        copies: 3,
        seed: 90_210,
        ..DatasetConfig::default()
    })
    .unwrap();
    let mae = mae_px(&net, &data);
    let floor = mean_guess_mae_px(&data);
    let reported = report()["final_mae_source_px"].as_f64().unwrap();
    assert!(
        mae < FRESH_MAE_SLACK * reported,
        "fresh MAE {mae:.2} px, reported {reported:.2} px"
    );
    // Better than the best constant guess: random or constant weights cannot pass.
    assert!(
        mae < floor,
        "fresh MAE {mae:.2} px, mean guess {floor:.2} px"
    );
}

#[test]
fn the_report_describes_the_shipped_weights() {
    let r = report();
    assert_eq!(r["parameters"], 48_108);
    assert_eq!(r["dataset_images"], 9000);
    let epochs = r["epochs"].as_array().unwrap();
    assert_eq!(epochs.len() as u64, r["config"]["epochs"].as_u64().unwrap());
    // The final MAEs (plain-Rust forward on the exported weights) are the last epoch's (burn).
    let last = epochs.last().unwrap();
    for (key, epoch_key) in [
        ("final_mae_paper_px", "val_mae_paper_px"),
        ("final_mae_source_px", "val_mae_source_px"),
    ] {
        let (v, e) = (r[key].as_f64().unwrap(), last[epoch_key].as_f64().unwrap());
        assert!((v - e).abs() < 0.05, "{key} = {v}, last epoch {e}");
    }
    assert!(r["seconds"].as_f64().unwrap() < 3600.0);
    assert!(r["command"].as_str().unwrap().contains("highspeed train"));
    let svg = std::fs::read_to_string(root().join("weights/highspeed_cnn.svg")).unwrap();
    assert!(svg.contains("<svg"));
    // The weights file is the network (f32) and a small header, nothing else.
    let size = std::fs::metadata(root().join("weights/highspeed_cnn.safetensors"))
        .unwrap()
        .len();
    assert!(
        (48_108 * 4..48_108 * 4 + 4096).contains(&size),
        "{size} bytes"
    );
}

#[test]
fn track_runs_on_the_shipped_cnn_by_default() {
    let v: Value = serde_json::from_str(&ok(&["teleop", "highspeed", "track", "--json"])).unwrap();
    assert_eq!(v["cnn"], "trained");
    assert_eq!(v["table2"]["outputs"], 1000);
}
