//! The sensor noise's fixed table and generators: a shuffled table of standard normal draws
//! (the same for every renderer) that each image row reads a slice of at an offset drawn from
//! the frame's seed, the fast generator of those offsets, and the frame's brightness draw.
//!
//! Frames: none (grey levels and draws only).

use crate::rng::SimRng;

const NOISE_BITS: u32 = 12;
pub(super) const NOISE_LEN: usize = 1 << 16;

/// A fast generator for the per-row noise offsets, seeded per frame from the simulation's
/// stream.
pub(super) struct Wy(pub(super) u64);

impl Wy {
    #[inline]
    pub(super) fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0xa076_1d64_78bd_642f);
        let t = u128::from(self.0) * u128::from(self.0 ^ 0xe703_7ed1_a0b4_28db);
        ((t >> 64) as u64) ^ (t as u64)
    }
}

/// The standard normal CDF (Abramowitz and Stegun 7.1.26, error below 1.5e-7).
fn normal_cdf(x: f64) -> f64 {
    let z = x.abs() / std::f64::consts::SQRT_2;
    let t = 1.0 / (1.0 + 0.327_591_1 * z);
    let poly = t
        * (0.254_829_592
            + t * (-0.284_496_736
                + t * (1.421_413_741 + t * (-1.453_152_027 + t * 1.061_405_429))));
    let erf = 1.0 - poly * (-z * z).exp();
    if x >= 0.0 { 0.5 * (1.0 + erf) } else { 0.5 * (1.0 - erf) }
}

fn normal_quantiles(n: usize) -> Vec<f32> {
    (0..n)
        .map(|i| {
            let p = (i as f64 + 0.5) / n as f64;
            let (mut lo, mut hi) = (-8.0, 8.0);
            for _ in 0..60 {
                let mid = 0.5 * (lo + hi);
                if normal_cdf(mid) < p {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            (0.5 * (lo + hi)) as f32
        })
        .collect()
}

/// `NOISE_LEN` standard normal draws (quantiles picked by a fixed generator, so every renderer
/// has the same table) followed by the first `pad` of them again, so that any offset below
/// `NOISE_LEN` can be read for `pad` values without wrapping.
pub(super) fn noise_table(pad: usize) -> Vec<f32> {
    let quantiles = normal_quantiles(1 << NOISE_BITS);
    let mask = (1u64 << NOISE_BITS) - 1;
    let mut g = Wy(0x6e6f_6973_6574_6162);
    let mut t: Vec<f32> =
        (0..NOISE_LEN).map(|_| quantiles[((g.next() >> 20) & mask) as usize]).collect();
    let head: Vec<f32> = t.iter().copied().cycle().take(pad).collect();
    t.extend(head);
    t
}

pub(super) fn gauss64(rng: &mut SimRng) -> f64 {
    rand_distr::Distribution::<f64>::sample(&rand_distr::StandardNormal, rng)
}
