//! Gymnasium's seed derivation, in Rust: the core RNG seed that `TruckTrailerEnv().reset(seed=s)`
//! gives its episode is `gymnasium.utils.seeding.np_random(s)[0].integers(0, 2**63)`, i.e.
//! numpy's `SeedSequence(s)` feeding a `PCG64`, whose first draw bounded to `[0, 2^63)`.
//!
//! Vector resets and fused evaluations derive one such seed per sub-env or case; through numpy
//! that costs about 20 us each (100k-case evaluations spent seconds there). [`core_seed`]
//! reproduces it bit for bit for every seed in `0..2^64`:
//!
//! - `SeedSequence` (numpy's `bit_generator.pyx`): the seed's 32-bit little-endian words are
//!   hash-mixed into a pool of four words, and `generate_state(4, uint64)` hashes the pool
//!   into eight words, read as four little-endian `u64`s.
//! - `PCG64` is `rand_pcg::Lcg128Xsl64` (the same XSL-RR 128/64 generator, seeded the same way
//!   from `state = s[0] << 64 | s[1]`, `stream = s[2] << 64 | s[3]`).
//! - `integers(0, 2**63)` is Lemire's bounded draw with the range `2^63`, which never rejects
//!   and is the draw shifted right by one.

use rand_core::Rng;
use rand_pcg::Lcg128Xsl64;

const INIT_A: u32 = 0x43b0_d7e5;
const MULT_A: u32 = 0x931e_8875;
const INIT_B: u32 = 0x8b51_f9dd;
const MULT_B: u32 = 0x58f3_8ded;
const MIX_MULT_L: u32 = 0xca01_f9dd;
const MIX_MULT_R: u32 = 0x4973_f715;
const XSHIFT: u32 = 16;
const POOL: usize = 4;

fn hashmix(value: u32, hash_const: &mut u32) -> u32 {
    let mut v = value ^ *hash_const;
    *hash_const = hash_const.wrapping_mul(MULT_A);
    v = v.wrapping_mul(*hash_const);
    v ^ (v >> XSHIFT)
}

fn mix(x: u32, y: u32) -> u32 {
    let r = MIX_MULT_L
        .wrapping_mul(x)
        .wrapping_sub(MIX_MULT_R.wrapping_mul(y));
    r ^ (r >> XSHIFT)
}

/// numpy's `SeedSequence(seed).generate_state(4, np.uint64)`.
pub fn seed_sequence_state(seed: u64) -> [u64; 4] {
    // `_coerce_to_uint32_array`: 0 is [0]; otherwise the little-endian 32-bit words, no
    // leading zero word.
    let (entropy, len) = if seed >> 32 == 0 {
        ([seed as u32, 0], 1)
    } else {
        ([seed as u32, (seed >> 32) as u32], 2)
    };
    let mut hash_const = INIT_A;
    let mut pool = [0u32; POOL];
    for (i, p) in pool.iter_mut().enumerate() {
        let v = if i < len { entropy[i] } else { 0 };
        *p = hashmix(v, &mut hash_const);
    }
    for src in 0..POOL {
        for dst in 0..POOL {
            if src != dst {
                let h = hashmix(pool[src], &mut hash_const);
                pool[dst] = mix(pool[dst], h);
            }
        }
    }
    // Entropy longer than the pool is mixed in afterwards; two words never are.
    let mut hash_const = INIT_B;
    let mut words = [0u32; 2 * POOL];
    for (i, w) in words.iter_mut().enumerate() {
        let mut v = pool[i % POOL] ^ hash_const;
        hash_const = hash_const.wrapping_mul(MULT_B);
        v = v.wrapping_mul(hash_const);
        *w = v ^ (v >> XSHIFT);
    }
    std::array::from_fn(|i| u64::from(words[2 * i]) | (u64::from(words[2 * i + 1]) << 32))
}

/// `gymnasium.utils.seeding.np_random(seed)[0].integers(0, 2**63)`, bit for bit.
pub fn core_seed(seed: u64) -> u64 {
    let s = seed_sequence_state(seed);
    let state = (u128::from(s[0]) << 64) | u128::from(s[1]);
    let stream = (u128::from(s[2]) << 64) | u128::from(s[3]);
    let mut pcg = Lcg128Xsl64::new(state, stream);
    pcg.next_u64() >> 1
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Known answers from numpy 1.26 / gymnasium 1.x (`np_random(s)[0].integers(0, 2**63)`);
    /// the Python suite checks the same against the installed numpy on many more seeds.
    #[test]
    fn matches_numpy() {
        let known: [(u64, u64); 10] = [
            (0, 5874934615388537135),
            (1, 4720721261117928063),
            (2, 2412946043537042528),
            (42, 7138484576005690180),
            (12345, 2096804712593481934),
            (4294967295, 2323769260371640015),
            (4294967296, 8206391887579712274),
            (8589934597, 2192588895881500263),
            (9223372036854775808, 7483331053097795198),
            (18446744073709551615, 6272139055050500935),
        ];
        for (seed, want) in known {
            assert_eq!(core_seed(seed), want, "seed {seed}");
        }
    }

    #[test]
    fn seed_sequence_matches_numpy() {
        assert_eq!(
            seed_sequence_state(0),
            [
                15793235383387715774,
                12390638538380655177,
                2361836109651742017,
                3188717715514472916
            ]
        );
    }
}
