//! Envelope encode and decode (CRC-32 included) for a small command payload (17 bytes, a
//! six-servo pulse frame) and a landmark-sized one (1200 bytes, one MediaPipe hand as JSON),
//! and the newest-wins sequence check. Throughput is in payload bytes.

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use inhand_teleop::clock::Time;
use inhand_teleop::transport::envelope::{self, SeqFilter};

fn envelope(c: &mut Criterion) {
    let mut g = c.benchmark_group("envelope");
    for len in [17usize, 1200] {
        let payload: Vec<u8> = (0..len).map(|i| (i * 31 % 251) as u8).collect();
        let mut out = Vec::with_capacity(len + envelope::OVERHEAD);
        g.throughput(Throughput::Bytes(len as u64));
        g.bench_function(format!("encode_{len}"), |b| {
            b.iter(|| {
                out.clear();
                envelope::encode_into(
                    black_box(7),
                    Time::from_nanos(9),
                    black_box(&payload),
                    65_507,
                    &mut out,
                )
                .expect("fits");
                out.len()
            })
        });
        let bytes = envelope::encode(7, Time::from_nanos(9), &payload, 65_507).expect("fits");
        g.bench_function(format!("decode_{len}"), |b| {
            b.iter(|| {
                envelope::decode(black_box(&bytes), 65_507)
                    .expect("valid")
                    .seq
            })
        });
    }
    g.throughput(Throughput::Elements(1));
    let mut f = SeqFilter::new();
    let mut seq = 0u64;
    g.bench_function("seq_check", |b| {
        b.iter(|| {
            seq += 1;
            f.check(black_box(seq))
        })
    });
    g.finish();
}

criterion_group!(benches, envelope);
criterion_main!(benches);
