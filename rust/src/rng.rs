//! A small, seedable, portable random source for the plants' noise.
//!
//! xoshiro256++ (Blackman & Vigna, 2019) seeded through splitmix64, with
//! standard normals by Marsaglia's polar method. It is written out here, rather
//! than taken from a crate, so that a seed gives the same noise sequence on every
//! platform and every version of this package's dependencies: Monte Carlo results
//! are reproducible from `(seed, N)` alone. The logarithm of the polar method is the
//! pure-Rust `libm::log`, not the platform's: glibc picks an FMA or a non-FMA `log` by
//! CPU at load time, and the two differ in the last bit for some arguments.

/// The warm-up probing input of a controller started with seed `s` comes from
/// `Rng::new(s ^ PROBE_SEED_XOR)`, a stream apart from the plant noise of the same seed
/// (the controller of every `p`, and the Monte Carlo lanes).
pub(crate) const PROBE_SEED_XOR: u64 = 0x05EE_D0F9_B0BE;

/// xoshiro256++ generator with a cached second normal deviate.
#[derive(Clone, Debug)]
#[derive(serde::Serialize, serde::Deserialize)]
pub struct Rng {
    s: [u64; 4],
    #[serde(with = "crate::state::opt_f64")]
    spare: Option<f64>,
}

fn splitmix64(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

impl Rng {
    /// A generator whose whole stream is fixed by `seed`.
    pub fn new(seed: u64) -> Self {
        let mut sm = seed;
        let s = [
            splitmix64(&mut sm),
            splitmix64(&mut sm),
            splitmix64(&mut sm),
            splitmix64(&mut sm),
        ];
        Rng { s, spare: None }
    }

    /// `NonFinite` / `InvalidValue` unless this is a state a seeded generator can be in:
    /// the cached deviate finite, the words not all zero (a fixed point of xoshiro).
    pub(crate) fn check_state(&self) -> crate::Result<()> {
        if self.s == [0; 4] {
            return Err(crate::Error::InvalidValue("the probing generator's state is all zero".into()));
        }
        crate::state::check_finite("probing generator", self.spare.as_slice())
    }

    /// Next 64 random bits.
    #[inline]
    pub fn next_u64(&mut self) -> u64 {
        let s = &mut self.s;
        let result = (s[0].wrapping_add(s[3])).rotate_left(23).wrapping_add(s[0]);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        result
    }

    /// Uniform on [0, 1) with 53 random bits.
    #[inline]
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// A standard normal deviate (Marsaglia's polar method; pairs are cached).
    #[inline]
    pub fn normal(&mut self) -> f64 {
        if let Some(z) = self.spare.take() {
            return z;
        }
        loop {
            let u = 2.0 * self.uniform() - 1.0;
            let v = 2.0 * self.uniform() - 1.0;
            let s = u * u + v * v;
            if s > 0.0 && s < 1.0 {
                let f = (-2.0 * libm::log(s) / s).sqrt();
                self.spare = Some(v * f);
                return u * f;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_seed_same_stream_other_seed_other_stream() {
        let mut a = Rng::new(7);
        let mut b = Rng::new(7);
        let mut c = Rng::new(8);
        let xa: Vec<f64> = (0..100).map(|_| a.normal()).collect();
        let xb: Vec<f64> = (0..100).map(|_| b.normal()).collect();
        let xc: Vec<f64> = (0..100).map(|_| c.normal()).collect();
        assert_eq!(xa, xb);
        assert_ne!(xa, xc);
    }

    #[test]
    fn normal_moments() {
        let mut r = Rng::new(1);
        let n = 400_000;
        let (mut s1, mut s2, mut s4) = (0.0, 0.0, 0.0);
        for _ in 0..n {
            let z = r.normal();
            s1 += z;
            s2 += z * z;
            s4 += z * z * z * z;
        }
        let nf = n as f64;
        let (m, v, k) = (s1 / nf, s2 / nf, s4 / nf);
        // standard errors: mean 1/sqrt(n) = 0.0016, var sqrt(2/n) = 0.0022, 4th moment sqrt(96/n) = 0.015
        assert!(m.abs() < 0.01, "mean {m}");
        assert!((v - 1.0).abs() < 0.015, "variance {v}");
        assert!((k - 3.0).abs() < 0.1, "fourth moment {k}");
    }

    #[test]
    fn uniform_in_unit_interval() {
        let mut r = Rng::new(3);
        for _ in 0..100_000 {
            let u = r.uniform();
            assert!((0.0..1.0).contains(&u));
        }
    }
}
