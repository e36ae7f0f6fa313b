//! The deterministic inputs shared by the `cycles` bench and the `profile_one` harness, so both
//! measure the same inference.

use quant::Shape;
use quant::network::{IMAGE_CHANNELS, IMAGE_HEIGHT, IMAGE_WIDTH, Network, TAPS};
use quant::record::{RecordStream, WeightRecord};
use quant::tensor::Tensor3;

/// A deterministic stream and image (xorshift); the inference the bench and the
/// profiling harness both run.
pub fn inputs() -> (RecordStream, Tensor3<u8>) {
    let mut s = 0x9e37_79b9_7f4a_7c15u64;
    let mut next = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        s
    };
    let mut records = Vec::new();
    for conv in Network::inhand().convs() {
        for _ in 0..conv.cout {
            let mut r = WeightRecord::default();
            for c in 0..conv.cin {
                for t in 0..TAPS {
                    r.weights[c * TAPS + t] = (next() % 61) as i8 - 30;
                }
            }
            r.bias = (next() % 2001) as i16 - 1000;
            r.bias_shift = 2;
            r.out_shift = 9;
            records.push(r);
        }
    }
    let shape = Shape::new(IMAGE_CHANNELS, IMAGE_HEIGHT, IMAGE_WIDTH);
    let image = Tensor3::from_vec(shape, (0..shape.len()).map(|_| next() as u8).collect()).unwrap();
    (RecordStream::new(records).expect("valid records"), image)
}
