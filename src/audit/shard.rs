//! `--shard K/N`: a deterministic 1/N of the inputs, chosen by a stable hash of each input's id,
//! so every process (a Slurm array task, a Kubernetes Indexed Job pod, a GNU parallel job) picks
//! its part without a coordinator, and `merge` can check that every row sits in the right shard.

use crate::analysis::scan::splitmix64;
use crate::input::InputError;

/// One shard of an audit: the inputs whose id hashes to `index` (1-based) out of `count`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// K, 1 ≤ K ≤ N.
    pub index: u32,
    /// N ≥ 1.
    pub count: u32,
}

impl Shard {
    /// The whole audit (shard 1/1).
    pub const ALL: Shard = Shard { index: 1, count: 1 };

    /// Parses `K/N` with 1 ≤ K ≤ N (`what` names the option or field in errors).
    pub fn parse(what: &str, s: &str) -> Result<Self, InputError> {
        let bad = || {
            InputError::new(
                what,
                None,
                format!("expected K/N with whole numbers 1 ≤ K ≤ N (e.g. 2/8: the second of eight shards), got {s:?}"),
            )
        };
        let (k, n) = s.split_once('/').ok_or_else(bad)?;
        let k: u32 = k.trim().parse().map_err(|_| bad())?;
        let n: u32 = n.trim().parse().map_err(|_| bad())?;
        if n == 0 || k == 0 || k > n {
            return Err(bad());
        }
        Ok(Self { index: k, count: n })
    }

    /// Whether this is the whole audit (N = 1).
    pub fn is_all(&self) -> bool {
        self.count == 1
    }

    /// Whether the input with this id belongs to the shard.
    pub fn contains(&self, id: &str) -> bool {
        shard_of(id, self.count) == self.index
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// Stable 64-bit hash of an id: FNV-1a over the UTF-8 bytes, finished with SplitMix64 so that
/// ids differing in one character spread over all shards. Fixed forever (it decides which
/// shard a row belongs to); not `std`'s hasher, whose output may change between releases.
pub fn id_hash(id: &str) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in id.as_bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    splitmix64(h)
}

/// The shard (1-based) of an id among `count` shards.
pub fn shard_of(id: &str, count: u32) -> u32 {
    // Multiply-shift instead of modulo: uniform for any count, and cheap.
    (((id_hash(id) as u128 * u128::from(count.max(1))) >> 64) as u32) + 1
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn parses_and_rejects() {
        assert_eq!(Shard::parse("--shard", "2/8").unwrap(), Shard { index: 2, count: 8 });
        for bad in ["0/3", "4/3", "1/0", "3", "a/b", "-1/3", "1/3/4", ""] {
            let e = Shard::parse("--shard", bad).unwrap_err();
            assert!(e.message.contains("1 ≤ K ≤ N"), "{bad}: {e}");
        }
    }

    #[test]
    fn fnv_matches_the_reference_vector() {
        // FNV-1a 64 of "a" is 0xaf63dc4c8601ec8c (Fowler/Noll/Vo test vectors); our hash is
        // SplitMix64 of it.
        assert_eq!(id_hash("a"), splitmix64(0xaf63_dc4c_8601_ec8c));
    }

    #[test]
    fn shards_are_balanced() {
        // 30 000 ids over 3 shards: each count is binomial(30000, 1/3), σ ≈ 82; allow 5σ.
        let mut c = [0usize; 3];
        for i in 0..30_000 {
            c[shard_of(&format!("gen-{i:06}"), 3) as usize - 1] += 1;
        }
        for x in c {
            assert!((x as f64 - 10_000.0).abs() < 410.0, "{c:?}");
        }
    }

    proptest! {
        #[test]
        fn every_id_is_in_exactly_one_shard(id in ".{0,40}", n in 1u32..50) {
            let owners = (1..=n).filter(|&k| Shard { index: k, count: n }.contains(&id)).count();
            prop_assert_eq!(owners, 1);
        }
    }
}
