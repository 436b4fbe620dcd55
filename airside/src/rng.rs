//! The simulation's randomness. One seed makes a run: every component draws from a stream
//! forked deterministically from the master generator, so the same seed gives the same run bit
//! for bit, and adding draws in one component does not shift another's.

use rand::SeedableRng;
use rand_pcg::Pcg64Mcg;

/// The generator every simulated component draws from.
pub type SimRng = Pcg64Mcg;

/// The master generator of a run.
pub fn from_seed(seed: u64) -> SimRng {
    // Spread small seeds over the state space so seeds 1 and 2 are unrelated runs.
    SimRng::seed_from_u64(seed ^ 0x9E37_79B9_7F4A_7C15)
}

/// A component's own stream, derived from the run seed and the component's name.
pub fn stream(seed: u64, name: &str) -> SimRng {
    // FNV-1a of the name: stable across platforms and Rust versions, unlike `DefaultHasher`.
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in name.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    from_seed(seed.wrapping_mul(0x2545_F491_4F6C_DD1D) ^ h)
}
