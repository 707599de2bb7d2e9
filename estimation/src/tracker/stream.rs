//! The filter's random stream: four xoshiro256++ generators (Blackman and Vigna's, as
//! `rand_xoshiro` has it) taken word by word in turn. One generator is one chain of dependent
//! steps; four independent ones step together in SIMD lanes (AVX2), a quarter of the steps for
//! the ~6000 words an update of 2000 particles draws. The stream is one
//! fixed sequence (lane 0's first word, lane 1's, ..., lane 3's, lane 0's second, ...), whether
//! it is taken a word at a time or in bulk, so a seed gives the same cloud.

use rand::{RngCore, SeedableRng};
use rand_xoshiro::SplitMix64;

use super::fast;

/// Generators stepped together.
const LANES: usize = 4;

/// The four generators and the words of their last step not taken yet.
#[derive(Debug, Clone)]
pub(crate) struct TrackerRng {
    /// `s[i][lane]`: word i of each lane's xoshiro256++ state.
    s: [[u64; LANES]; 4],
    /// The last step's words; `group[taken..]` are still to be taken.
    group: [u64; LANES],
    taken: usize,
}

impl TrackerRng {
    /// Each lane's state is 256 bits of SplitMix64 seeded with `seed`, one lane after another
    /// (the seeding xoshiro's authors advise; lane 0 is `Xoshiro256PlusPlus::seed_from_u64`'s).
    /// SplitMix64's output is a bijection of its counter, so no lane starts all zero.
    pub fn seed_from_u64(seed: u64) -> TrackerRng {
        let mut seeder = SplitMix64::seed_from_u64(seed);
        let lanes: [[u64; 4]; LANES] = std::array::from_fn(|_| {
            let mut bytes = [0u8; 32];
            seeder.fill_bytes(&mut bytes);
            std::array::from_fn(|i| {
                u64::from_le_bytes(bytes[8 * i..8 * i + 8].try_into().expect("8 bytes"))
            })
        });
        let s = std::array::from_fn(|i| std::array::from_fn(|lane| lanes[lane][i]));
        TrackerRng {
            s,
            group: [0; LANES],
            taken: LANES,
        }
    }

    /// Fills `out` with the stream's next words, in order: the same words as as many
    /// [`RngCore::next_u64`] calls.
    pub fn fill(&mut self, out: &mut [u64]) {
        let left = (LANES - self.taken).min(out.len());
        out[..left].copy_from_slice(&self.group[self.taken..self.taken + left]);
        self.taken += left;
        let out = &mut out[left..];
        let whole = out.len() / LANES * LANES;
        let (groups, tail) = out.split_at_mut(whole);
        steps(&mut self.s, groups);
        if !tail.is_empty() {
            self.group = step(&mut self.s);
            tail.copy_from_slice(&self.group[..tail.len()]);
            self.taken = tail.len();
        }
    }

    #[cfg(test)]
    pub(crate) fn lane_state(&self, lane: usize) -> [u64; 4] {
        [
            self.s[0][lane],
            self.s[1][lane],
            self.s[2][lane],
            self.s[3][lane],
        ]
    }
}

impl RngCore for TrackerRng {
    fn next_u32(&mut self) -> u32 {
        // the high bits: xoshiro's low bits are the weaker
        (self.next_u64() >> 32) as u32
    }

    #[inline]
    fn next_u64(&mut self) -> u64 {
        if self.taken == LANES {
            self.group = step(&mut self.s);
            self.taken = 0;
        }
        self.taken += 1;
        self.group[self.taken - 1]
    }

    fn fill_bytes(&mut self, dest: &mut [u8]) {
        rand::rand_core::impls::fill_bytes_via_next(self, dest)
    }
}

/// One xoshiro256++ step of every lane: each lane's output word.
#[inline(always)]
fn step(s: &mut [[u64; LANES]; 4]) -> [u64; LANES] {
    let mut out = [0; LANES];
    for l in 0..LANES {
        out[l] = s[0][l]
            .wrapping_add(s[3][l])
            .rotate_left(23)
            .wrapping_add(s[0][l]);
        let t = s[1][l] << 17;
        s[2][l] ^= s[0][l];
        s[3][l] ^= s[1][l];
        s[1][l] ^= s[2][l];
        s[0][l] ^= s[3][l];
        s[2][l] ^= t;
        s[3][l] = s[3][l].rotate_left(45);
    }
    out
}

/// `out.len() / LANES` steps into `out` (a whole number of groups).
fn steps(s: &mut [[u64; LANES]; 4], out: &mut [u64]) {
    #[cfg(target_arch = "x86_64")]
    if fast::has_avx2() {
        // SAFETY: the processor has AVX2 (checked just above).
        return unsafe { steps_avx2(s, out) };
    }
    steps_baseline(s, out)
}

/// [`steps_baseline`] in AVX2 registers: the four lanes' state words four to a register (the
/// compiler keeps the scalar loop's sixteen words in general registers and spills them).
///
/// # Safety
/// The processor must have AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn steps_avx2(s: &mut [[u64; LANES]; 4], out: &mut [u64]) {
    use std::arch::x86_64::{
        __m256i, _mm256_add_epi64, _mm256_loadu_si256, _mm256_or_si256, _mm256_slli_epi64,
        _mm256_srli_epi64, _mm256_storeu_si256, _mm256_xor_si256,
    };
    // SAFETY (loads and stores): each pointer is to 4 u64 of a live array or slice chunk.
    let load = |w: &[u64; LANES]| unsafe { _mm256_loadu_si256(w.as_ptr().cast::<__m256i>()) };
    let (mut s0, mut s1, mut s2, mut s3) = (load(&s[0]), load(&s[1]), load(&s[2]), load(&s[3]));
    for group in out.chunks_exact_mut(LANES) {
        // rotl(s0 + s3, 23) + s0
        let sum = _mm256_add_epi64(s0, s3);
        let rotated = _mm256_or_si256(_mm256_slli_epi64::<23>(sum), _mm256_srli_epi64::<41>(sum));
        let word = _mm256_add_epi64(rotated, s0);
        unsafe { _mm256_storeu_si256(group.as_mut_ptr().cast::<__m256i>(), word) };
        let t = _mm256_slli_epi64::<17>(s1);
        s2 = _mm256_xor_si256(s2, s0);
        s3 = _mm256_xor_si256(s3, s1);
        s1 = _mm256_xor_si256(s1, s2);
        s0 = _mm256_xor_si256(s0, s3);
        s2 = _mm256_xor_si256(s2, t);
        // rotl(s3, 45)
        s3 = _mm256_or_si256(_mm256_slli_epi64::<45>(s3), _mm256_srli_epi64::<19>(s3));
    }
    for (w, v) in s.iter_mut().zip([s0, s1, s2, s3]) {
        unsafe { _mm256_storeu_si256(w.as_mut_ptr().cast::<__m256i>(), v) };
    }
}

#[inline(always)]
fn steps_baseline(s: &mut [[u64; LANES]; 4], out: &mut [u64]) {
    // the state in locals, so it stays in registers across the loop
    let mut state = *s;
    for group in out.chunks_exact_mut(LANES) {
        group.copy_from_slice(&step(&mut state));
    }
    *s = state;
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand_xoshiro::Xoshiro256PlusPlus;

    /// Lane `lane` as the crate's generator.
    fn lane(rng: &TrackerRng, lane: usize) -> Xoshiro256PlusPlus {
        let mut bytes = [0u8; 32];
        for (i, w) in rng.lane_state(lane).iter().enumerate() {
            bytes[8 * i..8 * i + 8].copy_from_slice(&w.to_le_bytes());
        }
        Xoshiro256PlusPlus::from_seed(bytes)
    }

    #[test]
    fn each_lane_is_rand_xoshiro_and_lane_0_is_its_seed_from_u64() {
        for seed in [0, 13, u64::MAX] {
            let mut rng = TrackerRng::seed_from_u64(seed);
            let mut lanes: Vec<Xoshiro256PlusPlus> = (0..LANES).map(|l| lane(&rng, l)).collect();
            let mut first = Xoshiro256PlusPlus::seed_from_u64(seed);
            let mut bulk = vec![0; 4001];
            rng.fill(&mut bulk);
            for (k, &w) in bulk.iter().enumerate() {
                assert_eq!(w, lanes[k % LANES].next_u64(), "seed {seed}, word {k}");
                if k % LANES == 0 {
                    assert_eq!(w, first.next_u64(), "seed {seed}, word {k}");
                }
            }
        }
    }

    #[test]
    fn the_dispatched_steps_give_the_baseline_words() {
        let rng = TrackerRng::seed_from_u64(21);
        let (mut a, mut b) = (rng.s, rng.s);
        let (mut wa, mut wb) = (vec![0; 404], vec![0; 404]);
        steps(&mut a, &mut wa);
        steps_baseline(&mut b, &mut wb);
        assert_eq!((a, wa), (b, wb));
    }

    #[test]
    fn bulk_and_single_draws_give_the_same_stream() {
        let mut one = TrackerRng::seed_from_u64(7);
        let mut mixed = one.clone();
        let expected: Vec<u64> = (0..200).map(|_| one.next_u64()).collect();
        let mut got = Vec::new();
        // runs of every length, across group boundaries
        for len in [1, 3, 0, 4, 5, 2, 9, 1, 1, 1, 16, 7, 50, 11] {
            let mut run = vec![0; len];
            mixed.fill(&mut run);
            got.extend(run);
            got.push(mixed.next_u64());
        }
        assert_eq!(got, expected[..got.len()]);
    }
}
