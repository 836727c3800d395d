//! A mutation harness for the reader (issue 13, "robustness of the
//! reader"): seeded damage to a good log — truncation, byte flips,
//! inserted and deleted spans, forged record lengths — and the outcome of
//! reading it. The reader decodes untrusted bytes; every case must end in
//! a log read (with its issues) or a typed refusal, never a panic (which
//! [`LogReader::read_bytes`] would contain as [`ReadError::Panic`]: a bug)
//! and never an abort. Run at scale by `agvtool bench mutate`, at about
//! 10⁴ cases by the crate's tests.
//!
//! Invariant (tested): a case is a pure function of the good log and its
//! seed (xorshift64*, no other randomness), so a failing seed replays.

use serde::Serialize;

use crate::reader::{LogReader, ReadMode, ReadOptions};
use crate::report::ReadError;

/// The kinds of damage.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum MutationKind {
    Truncate,
    FlipBits,
    InsertSpan,
    DeleteSpan,
    /// A little-endian u64 or u32 at a random place overwritten with a
    /// huge, zero or off-by-some value: a forged length or offset.
    ForgeLength,
}

impl MutationKind {
    pub const ALL: [MutationKind; 5] = [
        MutationKind::Truncate,
        MutationKind::FlipBits,
        MutationKind::InsertSpan,
        MutationKind::DeleteSpan,
        MutationKind::ForgeLength,
    ];

    pub fn name(self) -> &'static str {
        match self {
            MutationKind::Truncate => "truncate",
            MutationKind::FlipBits => "flip_bits",
            MutationKind::InsertSpan => "insert_span",
            MutationKind::DeleteSpan => "delete_span",
            MutationKind::ForgeLength => "forge_length",
        }
    }
}

/// How reading a damaged log ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// Read, with no issue reported (the damage hit nothing decoded, e.g.
    /// padding or a summary copy that the indexed path did not need).
    Clean,
    /// Read, with the damage reported as issues.
    Recovered,
    /// Refused with a typed error naming the file (not a panic).
    Refused,
    /// The reader panicked (contained): a bug.
    Panicked,
}

/// Deterministic generator (xorshift64*).
#[derive(Debug, Clone)]
struct Rng(u64);

impl Rng {
    fn new(seed: u64) -> Self {
        Self(seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) | 1)
    }

    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }

    fn below(&mut self, n: usize) -> usize {
        if n == 0 { 0 } else { (self.next() % n as u64) as usize }
    }
}

/// Damage `good` by the case `seed`: which kind, and the damaged bytes.
pub fn mutate(good: &[u8], seed: u64) -> (MutationKind, Vec<u8>) {
    let mut rng = Rng::new(seed);
    let kind = MutationKind::ALL[rng.below(MutationKind::ALL.len())];
    let mut b = good.to_vec();
    let n = b.len();
    match kind {
        MutationKind::Truncate => b.truncate(rng.below(n)),
        MutationKind::FlipBits => {
            for _ in 0..1 + rng.below(8) {
                let at = rng.below(n);
                if let Some(x) = b.get_mut(at) {
                    *x ^= 1 << rng.below(8);
                }
            }
        }
        MutationKind::InsertSpan => {
            let at = rng.below(n + 1);
            let len = 1 + rng.below(64);
            let span: Vec<u8> = (0..len).map(|_| rng.next() as u8).collect();
            b.splice(at..at, span);
        }
        MutationKind::DeleteSpan => {
            let at = rng.below(n);
            let len = (1 + rng.below(64)).min(n - at);
            b.drain(at..at + len);
        }
        MutationKind::ForgeLength => {
            let value: u64 = match rng.below(4) {
                0 => u64::MAX - rng.below(16) as u64,
                1 => 0,
                2 => (n as u64).wrapping_add(rng.below(1 << 20) as u64),
                _ => rng.next() >> rng.below(64),
            };
            let width = if rng.below(2) == 0 { 8 } else { 4 };
            let at = rng.below(n.saturating_sub(width) + 1);
            let bytes = value.to_le_bytes();
            for (k, x) in b.iter_mut().skip(at).take(width).enumerate() {
                *x = bytes[k];
            }
        }
    }
    (kind, b)
}

/// Read `bytes` (named `name`) in `mode` and classify the ending.
pub fn outcome(name: &str, bytes: &[u8], mode: ReadMode) -> Outcome {
    match LogReader::new(ReadOptions { mode, ..ReadOptions::default() }).read_bytes(name, bytes) {
        Ok(c) if c.report.is_clean() => Outcome::Clean,
        Ok(_) => Outcome::Recovered,
        Err(ReadError::Panic { .. }) => Outcome::Panicked,
        Err(_) => Outcome::Refused,
    }
}

/// Counts of a harness run, by outcome and kind.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct Tally {
    pub cases: u64,
    pub clean: u64,
    pub recovered: u64,
    pub refused: u64,
    pub panicked: u64,
    /// Seeds of the first panicking cases (to replay them).
    pub panicking_seeds: Vec<u64>,
}

impl Tally {
    pub fn add(&mut self, seed: u64, o: Outcome) {
        self.cases += 1;
        match o {
            Outcome::Clean => self.clean += 1,
            Outcome::Recovered => self.recovered += 1,
            Outcome::Refused => self.refused += 1,
            Outcome::Panicked => {
                self.panicked += 1;
                if self.panicking_seeds.len() < 10 {
                    self.panicking_seeds.push(seed);
                }
            }
        }
    }
}

/// Run cases `seeds` over `good` in both read modes (the indexed path with
/// its linear fallback, and the linear scan alone).
pub fn run(name: &str, good: &[u8], seeds: std::ops::Range<u64>) -> Tally {
    let mut tally = Tally::default();
    for seed in seeds {
        let (_, damaged) = mutate(good, seed);
        for mode in [ReadMode::Auto, ReadMode::LinearOnly] {
            tally.add(seed, outcome(name, &damaged, mode));
        }
    }
    tally
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_case_is_a_function_of_its_seed_and_every_kind_occurs() {
        let good: Vec<u8> = (0..1000u32).map(|i| (i * 7) as u8).collect();
        assert_eq!(mutate(&good, 42), mutate(&good, 42));
        assert_ne!(mutate(&good, 42).1, mutate(&good, 43).1);
        let kinds: std::collections::BTreeSet<&str> =
            (0..200).map(|s| mutate(&good, s).0.name()).collect();
        assert_eq!(kinds.len(), MutationKind::ALL.len());
    }
}
