//! A small seeded random number generator (SplitMix64), so every stochastic part of the world
//! is reproducible from one seed without pulling in a dependency.

/// SplitMix64's step between two states (the golden ratio's 64-bit fraction).
pub(crate) const GAMMA: u64 = 0x9E37_79B9_7F4A_7C15;

/// SplitMix64: fast, statistically decent, fully determined by its seed.
#[derive(Debug, Clone)]
pub struct SimRng {
    state: u64,
}

impl SimRng {
    /// A generator whose whole output is fixed by `seed`.
    pub fn new(seed: u64) -> Self {
        Self {
            state: seed ^ 0x5DEE_CE66_D1CE_4E5B,
        }
    }

    /// The next 64 random bits.
    #[inline]
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(GAMMA);
        mix(self.state)
    }

    /// Moves past the next `draws` draws without making them and returns the state before
    /// them: the `k`-th skipped draw (from 1) would have been `mix(state + k·GAMMA)`.
    pub(crate) fn skip(&mut self, draws: u64) -> u64 {
        let before = self.state;
        self.state = before.wrapping_add(draws.wrapping_mul(GAMMA));
        before
    }

    /// Uniform in [0, 1).
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in [lo, hi).
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }

    /// Standard normal (Box–Muller).
    pub fn normal(&mut self) -> f64 {
        let u1 = self.unit().max(f64::MIN_POSITIVE);
        let u2 = self.unit();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    /// A new generator for a sub-stream, so that adding draws in one place does not shift
    /// another place's numbers.
    pub fn fork(&mut self) -> SimRng {
        SimRng::new(self.next_u64())
    }
}

/// SplitMix64's output for a state: the bits [`SimRng::next_u64`] returns on reaching it.
#[inline(always)]
pub(crate) fn mix(state: u64) -> u64 {
    let mut z = state;
    z = (z ^ (z >> 30)).wrapping_mul(MIX_1);
    z = (z ^ (z >> 27)).wrapping_mul(MIX_2);
    z ^ (z >> 31)
}

/// The first multiplier of [`mix`].
const MIX_1: u64 = 0xBF58_476D_1CE4_E5B9;
/// The second multiplier of [`mix`].
const MIX_2: u64 = 0x94D0_49BB_1331_11EB;

/// [`mix`] of the four 64-bit lanes of `states` on AVX2, which has no 64-bit multiply: each
/// product is put together from three 32-bit ones (the high half of `high · high` falls
/// outside 64 bits). For CPUs with AVX2 (elsewhere a call needs `unsafe` and a check).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
pub(crate) fn mix_avx2(states: std::arch::x86_64::__m256i) -> std::arch::x86_64::__m256i {
    use std::arch::x86_64::{
        __m256i, _mm256_add_epi64, _mm256_mul_epu32, _mm256_set1_epi64x, _mm256_slli_epi64,
        _mm256_srli_epi64, _mm256_xor_si256,
    };
    let times = |z: __m256i, c: u64| {
        let (c_low, c_high) = (
            _mm256_set1_epi64x((c & 0xFFFF_FFFF) as i64),
            _mm256_set1_epi64x((c >> 32) as i64),
        );
        let low = _mm256_mul_epu32(z, c_low);
        let cross = _mm256_add_epi64(
            _mm256_mul_epu32(_mm256_srli_epi64::<32>(z), c_low),
            _mm256_mul_epu32(z, c_high),
        );
        _mm256_add_epi64(low, _mm256_slli_epi64::<32>(cross))
    };
    let z = times(
        _mm256_xor_si256(states, _mm256_srli_epi64::<30>(states)),
        MIX_1,
    );
    let z = times(_mm256_xor_si256(z, _mm256_srli_epi64::<27>(z)), MIX_2);
    _mm256_xor_si256(z, _mm256_srli_epi64::<31>(z))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_seed_same_stream() {
        let mut a = SimRng::new(7);
        let mut b = SimRng::new(7);
        for _ in 0..100 {
            assert_eq!(a.next_u64(), b.next_u64());
        }
        assert_ne!(SimRng::new(7).next_u64(), SimRng::new(8).next_u64());
    }

    #[test]
    fn skipping_lands_where_drawing_does() {
        let (mut drawn, mut skipped) = (SimRng::new(3), SimRng::new(3));
        let before = skipped.skip(5);
        for k in 1..=5u64 {
            assert_eq!(
                drawn.next_u64(),
                mix(before.wrapping_add(k.wrapping_mul(GAMMA)))
            );
        }
        assert_eq!(drawn.next_u64(), skipped.next_u64());
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn the_avx2_mix_matches_the_scalar_one() {
        use std::arch::x86_64::{__m256i, _mm256_loadu_si256, _mm256_storeu_si256};
        if !std::arch::is_x86_feature_detected!("avx2") {
            return;
        }
        let mut rng = SimRng::new(11);
        for _ in 0..64 {
            let states = [rng.next_u64(), rng.next_u64(), u64::MAX, 0];
            let mut lanes = [0u64; 4];
            // SAFETY: the CPU has AVX2 (checked above); the load and store are of 4 u64s.
            unsafe {
                let mixed = mix_avx2(_mm256_loadu_si256(states.as_ptr().cast::<__m256i>()));
                _mm256_storeu_si256(lanes.as_mut_ptr().cast::<__m256i>(), mixed);
            }
            assert_eq!(lanes, states.map(mix));
        }
    }

    #[test]
    fn unit_and_normal_have_the_right_moments() {
        let mut r = SimRng::new(1);
        let n = 20_000;
        let (mut su, mut sn, mut sn2) = (0.0, 0.0, 0.0);
        for _ in 0..n {
            let u = r.unit();
            assert!((0.0..1.0).contains(&u));
            su += u;
            let g = r.normal();
            sn += g;
            sn2 += g * g;
        }
        assert!((su / n as f64 - 0.5).abs() < 0.01);
        assert!((sn / n as f64).abs() < 0.03);
        assert!((sn2 / n as f64 - 1.0).abs() < 0.05);
    }
}
