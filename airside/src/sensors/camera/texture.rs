//! The ground's procedural texture: generated once per renderer from its seed, tiled and fixed
//! to the world, looked up by world x/y; with the float rounding trick that the texel lookup
//! and the final quantisation share (it needs no conversion instruction and vectorises).
//!
//! Frames: world x/y (ENU, metres) on the ground; texels of `TEX_TEXEL_M` on a side.

use rand::Rng;

pub(super) const TEX_SIZE: usize = 512;
const TEX_TEXEL_M: f64 = 0.02;

/// Adding this to an f32 of magnitude below 2^22 leaves its value rounded to the nearest integer
/// in the low mantissa bits (offset by 2^22): a float-to-integer rounding that needs no
/// conversion instruction, no libm call and no saturation checks, and that vectorises.
const ROUND_MAGIC: f32 = 12_582_912.0;

/// `x` rounded to the nearest integer (ties to even), modulo 2^22, for |x| < 2^22; something in
/// 0..2^23 otherwise.
#[inline]
pub(super) fn round_bits(x: f32) -> u32 {
    (x + ROUND_MAGIC).to_bits() & 0x7f_ffff
}

#[inline]
pub(super) fn texture_at(tex: &[u8], x: f32, y: f32) -> f32 {
    f32::from(tex[texel_index(x, y) as usize])
}

/// The index into the tiled texture of the texel under world x/y (the texel size divides 2^22,
/// so the rounding's offset does not move the tiling).
#[inline]
pub(super) fn texel_index(x: f32, y: f32) -> u32 {
    const MASK: u32 = TEX_SIZE as u32 - 1;
    let k = 1.0 / TEX_TEXEL_M as f32;
    let i = round_bits(x * k - 0.5) & MASK;
    let j = round_bits(y * k - 0.5) & MASK;
    j * TEX_SIZE as u32 + i
}

/// A tileable ground texture: value noise over several octaves plus grain, mean about 120.
pub(super) fn ground_texture(seed: u64) -> Vec<u8> {
    let mut rng = crate::rng::stream(seed, "ground-texture");
    let mut acc = vec![0f32; TEX_SIZE * TEX_SIZE];
    for (period, amp) in [
        (256usize, 26.0f32),
        (128, 22.0),
        (64, 18.0),
        (32, 14.0),
        (16, 10.0),
        (8, 8.0),
        (4, 6.0),
        (2, 4.0),
    ] {
        let n = TEX_SIZE / period;
        let lattice: Vec<f32> = (0..n * n).map(|_| rng.random::<f32>() * 2.0 - 1.0).collect();
        // The smoothstep weight of each position within a lattice cell. Positions and periods
        // are integers and powers of two, so integer division and remainder give exactly the
        // cell and fraction that `floor` and `fract` would (without their libm calls).
        let smooth: Vec<f32> = (0..period)
            .map(|k| {
                let t = k as f32 / period as f32;
                t * t * (3.0 - 2.0 * t)
            })
            .collect();
        for (y, row) in acc.chunks_exact_mut(TEX_SIZE).enumerate() {
            let (y0, sy) = (y / period, smooth[y % period]);
            // n is a power of two: the lattice wraps with a mask.
            let r0 = &lattice[(y0 & (n - 1)) * n..][..n];
            let r1 = &lattice[((y0 + 1) & (n - 1)) * n..][..n];
            // Cell by cell along the row (a cell is `period` texels: x / period and x % period
            // are the cell and the position in it), its lattice values read once.
            for (x0, cell) in row.chunks_exact_mut(period).enumerate() {
                let x1 = (x0 + 1) & (n - 1);
                let (a0, a1, b0, b1) = (r0[x0], r0[x1], r1[x0], r1[x1]);
                for (out, &sx) in cell.iter_mut().zip(&smooth) {
                    let a = a0 + (a1 - a0) * sx;
                    let b = b0 + (b1 - b0) * sx;
                    *out += amp * (a + (b - a) * sy);
                }
            }
        }
    }
    acc.iter()
        .map(|v| (120.0 + v + 8.0 * (rng.random::<f32>() - 0.5)).round().clamp(0.0, 255.0) as u8)
        .collect()
}
