//! The printed set P as a fixed-size bitset (909 elements = 15 words).

use serde::{Deserialize, Serialize};

/// A set of element indices, all below a fixed capacity.
#[derive(Clone, PartialEq, Eq, Debug, Serialize, Deserialize)]
pub struct PrintedSet {
    words: Vec<u64>,
    len: u32,
    capacity: u32,
}

/// Hashes one word-wise fold of the set instead of feeding every word to
/// the map's hasher: on the 6427-bar bridge a set is 101 words, and the
/// search's maps (memo, visited states, STIFF verdicts) hash sets many
/// times per outcome. Equal sets have equal words, so equal folds.
impl std::hash::Hash for PrintedSet {
    fn hash<H: std::hash::Hasher>(&self, state: &mut H) {
        let mut h: u64 = 0x9e37_79b9_7f4a_7c15;
        for &w in &self.words {
            h = (h ^ w).wrapping_mul(0xff51_afd7_ed55_8ccd).rotate_left(29);
        }
        state.write_u64(h);
        state.write_u32(self.len);
        state.write_u32(self.capacity);
    }
}

impl PrintedSet {
    /// The empty set for `capacity` elements.
    pub fn empty(capacity: usize) -> Self {
        PrintedSet {
            words: vec![0; capacity.div_ceil(64)],
            len: 0,
            capacity: capacity as u32,
        }
    }

    /// For tests: each element of `0..capacity` but `except`, with
    /// probability `share`, drawn in element order.
    #[cfg(test)]
    pub(crate) fn random_except(
        capacity: usize,
        except: usize,
        share: f64,
        rng: &mut impl rand::Rng,
    ) -> Self {
        let mut s = Self::empty(capacity);
        for x in (0..capacity).filter(|&x| x != except) {
            if rng.random_bool(share) {
                s.insert(x);
            }
        }
        s
    }

    /// All of `0..capacity`.
    pub fn full(capacity: usize) -> Self {
        let mut s = Self::empty(capacity);
        for e in 0..capacity {
            s.insert(e);
        }
        s
    }

    pub fn contains(&self, e: usize) -> bool {
        self.words[e / 64] >> (e % 64) & 1 == 1
    }

    /// Inserts `e`; returns whether it was absent.
    pub fn insert(&mut self, e: usize) -> bool {
        let (w, b) = (e / 64, 1u64 << (e % 64));
        let absent = self.words[w] & b == 0;
        self.words[w] |= b;
        self.len += absent as u32;
        absent
    }

    /// Removes `e`; returns whether it was present.
    pub fn remove(&mut self, e: usize) -> bool {
        let (w, b) = (e / 64, 1u64 << (e % 64));
        let present = self.words[w] & b != 0;
        self.words[w] &= !b;
        self.len -= present as u32;
        present
    }

    pub fn with(&self, e: usize) -> Self {
        let mut s = self.clone();
        s.insert(e);
        s
    }

    pub fn without(&self, e: usize) -> Self {
        let mut s = self.clone();
        s.remove(e);
        s
    }

    pub fn len(&self) -> usize {
        self.len as usize
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The number of elements in the structure (members are below it).
    pub fn capacity(&self) -> usize {
        self.capacity as usize
    }

    /// The raw words (for hashing and the wire).
    pub fn words(&self) -> &[u64] {
        &self.words
    }

    /// Members in increasing order.
    pub fn iter(&self) -> impl Iterator<Item = usize> + '_ {
        self.words.iter().enumerate().flat_map(|(w, &word)| {
            let mut bits = word;
            std::iter::from_fn(move || {
                if bits == 0 {
                    return None;
                }
                let t = bits.trailing_zeros() as usize;
                bits &= bits - 1;
                Some(w * 64 + t)
            })
        })
    }

    /// Members collected into `out` (cleared first).
    pub fn collect_into(&self, out: &mut Vec<usize>) {
        out.clear();
        out.extend(self.iter());
    }

    /// Whether a decoded set is internally consistent for a structure of
    /// `capacity` elements: word count, no bits beyond it, and a true count.
    /// Sets from another process are checked before use.
    pub fn is_well_formed(&self, capacity: usize) -> bool {
        if self.capacity as usize != capacity || self.words.len() != capacity.div_ceil(64) {
            return false;
        }
        let tail = capacity % 64;
        if tail != 0 && self.words.last().is_some_and(|w| w >> tail != 0) {
            return false;
        }
        self.words.iter().map(|w| w.count_ones()).sum::<u32>() == self.len
    }

    /// A 64-bit digest, stable across runs and platforms (FNV-1a over the words).
    pub fn digest(&self) -> u64 {
        let mut h: u64 = 0xcbf29ce484222325;
        for w in &self.words {
            for byte in w.to_le_bytes() {
                h ^= byte as u64;
                h = h.wrapping_mul(0x100000001b3);
            }
        }
        h
    }
}
