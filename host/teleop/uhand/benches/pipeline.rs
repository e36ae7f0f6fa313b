//! Per-frame compute of the PC side, landmarks to serial bytes (`docs/teleop/uhand.md`
//! section 8): hand selection, features, mapping, six filters, the command stage, the pulse map
//! and the SET_PULSES encoder, on the frames of a synthetic operator with the standard noise.
//! Criterion reports the typical time; the p99 over single frames is printed beside it.

use std::hint::black_box;
use std::time::Instant;

use criterion::{Criterion, criterion_group, criterion_main};
use inhand_teleop::filter::FilterKind;
use inhand_teleop::landmarks::{NoiseConfig, SyntheticSource};
use inhand_teleop::operator::{Operator, Profile, Script};
use inhand_teleop_uhand::pipeline::HostChain;
use inhand_teleop_uhand::setup::{calibrate, handedness, host_config};

fn frames_and_chain(filter: FilterKind) -> (Vec<inhand_teleop::landmarks::Frame>, HostChain) {
    let profile = Profile::load("adult_m").expect("built-in profile");
    let noise = NoiseConfig::standard().validate().expect("standard noise");
    let calib = calibrate(
        &profile,
        &Script::load("calibration").expect("calibration script"),
        noise,
        1,
    )
    .expect("calibration");
    let op = Operator::new(
        profile.clone(),
        &Script::default_script().expect("default script"),
        1,
    );
    let mut src = SyntheticSource::new(op, noise, 2, None);
    let mut frames = Vec::new();
    while let Some(f) = src.next_frame() {
        frames.push(f.frame);
    }
    let chain = HostChain::new(&host_config(calib, filter, handedness(&profile))).expect("chain");
    (frames, chain)
}

fn per_frame(c: &mut Criterion) {
    for filter in [FilterKind::Kalman, FilterKind::None] {
        let (frames, chain) = frames_and_chain(filter);
        // p99 over single frames, replaying the script from a fresh chain each pass.
        let mut times = Vec::with_capacity(frames.len() * 20);
        for _ in 0..20 {
            let mut ch = chain.clone();
            for f in &frames {
                let t = Instant::now();
                black_box(ch.process(black_box(f)));
                times.push(t.elapsed().as_secs_f64() * 1e6);
            }
        }
        times.sort_by(f64::total_cmp);
        let q = |p: f64| times[((times.len() - 1) as f64 * p).round() as usize];
        eprintln!(
            "per-frame compute ({}): median {:.2} us, p99 {:.2} us, max {:.2} us over {} frames",
            filter.name(),
            q(0.5),
            q(0.99),
            q(1.0),
            times.len()
        );
        c.bench_function(&format!("landmarks_to_bytes/{}", filter.name()), |b| {
            let mut ch = chain.clone();
            let mut i = 0;
            b.iter(|| {
                // The script replays; each replay restarts the chain so time never goes back.
                if i == frames.len() {
                    i = 0;
                    ch = chain.clone();
                }
                let out = ch.process(black_box(&frames[i]));
                i += 1;
                black_box(out)
            });
        });
    }
}

criterion_group!(benches, per_frame);
criterion_main!(benches);
