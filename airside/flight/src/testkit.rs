//! Test support: a small deterministic generator, so the flight crate's tests need no `rand`
//! (the crate itself draws nothing; the simulator owns the randomness).

/// SplitMix64: a 64-bit state, a full-period sequence, good enough for test noise.
pub struct TestRng(u64);

impl TestRng {
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }

    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `[0, 1)`.
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Normal with mean 0 and standard deviation `sigma` (Box-Muller).
    pub fn normal(&mut self, sigma: f64) -> f64 {
        let u1 = 1.0 - self.uniform();
        let u2 = self.uniform();
        sigma * (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

/// A table of the defaults (`assets/airside.toml`), deserialised alone: what the airside loader
/// gives the flight stack when no file overlays it.
pub fn default_section<T: serde::de::DeserializeOwned>(name: &str) -> T {
    let all: toml::Table =
        toml::from_str(include_str!("../../../assets/airside.toml")).expect("the defaults parse");
    all.get(name)
        .unwrap_or_else(|| panic!("no [{name}] in the defaults"))
        .clone()
        .try_into()
        .unwrap_or_else(|e| panic!("[{name}]: {e}"))
}
