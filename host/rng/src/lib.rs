//! Seeded random streams: PCG-64 (MCG variant, `rand_pcg`) behind a few helpers, shared by
//! the dataset renderer (`inhand-render`: scenes, noise) and the in-hand system's fault
//! injection (`inhand-system`: dropped and torn camera images, corrupted link records, lost
//! EtherCAT frames) and the teleoperation's synthetic operator and landmark noise
//! (`inhand-teleop`), so that none depends on another. Depends on nothing of the project.
//!
//! Only integer PRNG output and plain arithmetic are used to turn it into numbers (no
//! distribution code of another crate whose algorithm could change), so a seed always gives
//! the same scenes. Normal deviates use the Irwin-Hall sum of four uniforms: portable and
//! close enough to a Gaussian for sensor noise and jitter.

use rand_core::{Rng as _, SeedableRng};
use rand_pcg::Pcg64Mcg;

/// A seeded random stream.
#[derive(Clone, Debug)]
pub struct Rng(Pcg64Mcg);

/// SplitMix64 finaliser: decorrelates nearby seeds (image `i` of dataset seed `s`).
pub fn mix(a: u64, b: u64) -> u64 {
    let mut z = a ^ b
        .wrapping_mul(0x9E37_79B9_7F4A_7C15)
        .wrapping_add(0x6A09_E667_F3BC_C909);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

impl Rng {
    pub fn new(seed: u64) -> Self {
        Self(Pcg64Mcg::seed_from_u64(seed))
    }

    pub fn u64(&mut self) -> u64 {
        self.0.next_u64()
    }

    /// Uniform in [0, 1) with 24 bits of resolution.
    pub fn f32(&mut self) -> f32 {
        (self.u64() >> 40) as f32 / (1u64 << 24) as f32
    }

    /// Uniform in [0, 1) with 53 bits of resolution.
    pub fn f64(&mut self) -> f64 {
        (self.u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in [lo, hi) in double precision.
    pub fn range_f64(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.f64()
    }

    /// True with probability `p`, in double precision (for per-frame rates of 0.1 % and less).
    pub fn chance_f64(&mut self, p: f64) -> bool {
        self.f64() < p
    }

    /// Approximately standard normal in double precision (Irwin-Hall, 4 terms; range +-3.46).
    pub fn normal_f64(&mut self) -> f64 {
        let s: f64 = (0..4).map(|_| self.f64()).sum();
        (s - 2.0) * 3.0f64.sqrt()
    }

    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * self.f32()
    }

    /// Uniform in [lo, hi) as a `[lo, hi]` pair.
    pub fn span(&mut self, r: [f32; 2]) -> f32 {
        self.range(r[0], r[1])
    }

    /// True with probability `p`.
    pub fn chance(&mut self, p: f32) -> bool {
        self.f32() < p
    }

    /// Uniform integer in `0..n` (`n > 0`).
    pub fn below(&mut self, n: usize) -> usize {
        (((self.u64() >> 32) * n as u64) >> 32) as usize
    }

    /// Uniform integer in `lo..=hi`.
    pub fn int(&mut self, lo: i32, hi: i32) -> i32 {
        lo + self.below((hi - lo + 1) as usize) as i32
    }

    /// One element of a non-empty slice.
    pub fn pick<T: Copy>(&mut self, items: &[T]) -> T {
        items[self.below(items.len())]
    }

    /// A jittered copy ([`Rng::tint`]) of one colour of a palette.
    pub fn pick_tint(&mut self, palette: &[[f32; 3]], amount: f32) -> [f32; 3] {
        let c = self.pick(palette);
        self.tint(c, amount)
    }

    /// Approximately standard normal (Irwin-Hall, 4 terms; range +-3.46).
    pub fn normal(&mut self) -> f32 {
        let s: f32 = (0..4).map(|_| self.f32()).sum();
        (s - 2.0) * 3.0f32.sqrt()
    }

    /// A colour jittered around `c` by `amount` per channel (multiplicative).
    pub fn tint(&mut self, c: [f32; 3], amount: f32) -> [f32; 3] {
        let k = 1.0 + amount * self.normal() * 0.5;
        c.map(|v| (v * k * (1.0 + amount * 0.3 * self.normal())).max(0.0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_seed_same_stream_and_ranges_hold() {
        let mut a = Rng::new(7);
        let mut b = Rng::new(7);
        for _ in 0..1000 {
            let x = a.range(-2.0, 3.0);
            assert_eq!(x, b.range(-2.0, 3.0));
            assert!((-2.0..3.0).contains(&x));
            let i = a.int(-3, 4);
            assert_eq!(i, b.int(-3, 4));
            assert!((-3..=4).contains(&i));
        }
        let (mut sum, mut sq) = (0.0, 0.0);
        for _ in 0..20_000 {
            let u = a.range_f64(-1.0, 2.0);
            assert!((-1.0..2.0).contains(&u));
            let n = a.normal_f64();
            assert!(n.abs() <= 3.47);
            sum += n;
            sq += n * n;
        }
        // Irwin-Hall with 4 terms is scaled to unit variance.
        assert!((sum / 20_000.0).abs() < 0.03 && (sq / 20_000.0 - 1.0).abs() < 0.05);
        assert_ne!(Rng::new(1).u64(), Rng::new(2).u64());
        assert_ne!(mix(5, 0), mix(5, 1));
    }
}
