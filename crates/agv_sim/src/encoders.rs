//! Optical shaft encoders on the drive wheels (thesis §3.2, §3.4.2, §4.4.1).
//!
//! One hundred pulses per wheel revolution, direction-aware (two channels
//! in quadrature, §3.4.2), counted by a hardware counter `counter_bits`
//! wide that wraps. The count is the floor of the accumulated wheel
//! rotation × counts per revolution, so the quantisation error is in
//! `[0, 1)` count (§4.4.1 item 4) and never accumulates.
//!
//! Invariants: without a dropout, `counter = (initial + ⌊rev·cpr⌋) mod
//! 2^bits`; during a dropout the counter is frozen and the pulses of that
//! time are lost for good (the counter resumes from its frozen value).

use serde::{Deserialize, Serialize};

/// Which drive wheel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Wheel {
    Left,
    Right,
}

/// One wheel's encoder and counter.
#[derive(Debug, Clone, PartialEq)]
pub struct Encoder {
    counts_per_rev: f64,
    modulus: u64,
    /// Counter value (unwrapped, may be negative when driving backwards).
    counter: i64,
    /// ⌊rev·cpr⌋ at the previous latch.
    last_true_counts: i64,
}

impl Encoder {
    /// `counter_bits` is clamped to 1..=32; `initial_counter` is the
    /// counter value at power-up (tests use values near the wrap).
    pub fn new(counts_per_rev: u32, counter_bits: u32, initial_counter: u32) -> Self {
        let bits = counter_bits.clamp(1, 32);
        Self {
            counts_per_rev: f64::from(counts_per_rev),
            modulus: 1u64 << bits,
            counter: i64::from(initial_counter),
            last_true_counts: 0,
        }
    }

    /// Latch the counter given the wheel's cumulative signed rotation.
    /// `frozen`: a dropout covers the time since the previous latch, so the
    /// pulses of that time are not counted.
    pub fn latch(&mut self, wheel_revolutions: f64, frozen: bool) -> u32 {
        let counts = wheel_revolutions * self.counts_per_rev;
        // Saturating float→int cast; rotations of 2^63 counts do not occur.
        let true_counts =
            if counts.is_finite() { counts.floor() as i64 } else { self.last_true_counts };
        if !frozen {
            self.counter =
                self.counter.wrapping_add(true_counts.wrapping_sub(self.last_true_counts));
        }
        self.last_true_counts = true_counts;
        self.value()
    }

    /// The current counter value, wrapped to the counter width.
    pub fn value(&self) -> u32 {
        // rem_euclid of a positive modulus ≤ 2^32 fits in u32.
        u32::try_from(self.counter.rem_euclid(self.modulus as i64)).unwrap_or(0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantises_by_floor_in_both_directions() {
        let mut e = Encoder::new(100, 16, 1000);
        assert_eq!(e.latch(0.0149, false), 1001);
        assert_eq!(e.latch(0.0199, false), 1001);
        assert_eq!(e.latch(0.02, false), 1002);
        // Backwards past zero: ⌊−0.5⌋ = −1.
        assert_eq!(e.latch(-0.005, false), 999);
        assert_eq!(e.latch(-1.0, false), 900);
    }

    #[test]
    fn wraps_at_counter_width() {
        let mut e = Encoder::new(100, 16, 65_530);
        assert_eq!(e.latch(0.10, false), 4); // 65 530 + 10 − 65 536
        assert_eq!(e.latch(-0.10, false), 65_520);
        let mut e = Encoder::new(100, 8, 250);
        assert_eq!(e.latch(0.10, false), 4);
        let mut e = Encoder::new(100, 32, u32::MAX);
        assert_eq!(e.latch(0.01, false), 0);
    }

    #[test]
    fn dropout_freezes_and_loses_counts() {
        let mut e = Encoder::new(100, 16, 0);
        assert_eq!(e.latch(1.0, false), 100);
        assert_eq!(e.latch(2.0, true), 100);
        assert_eq!(e.latch(2.5, false), 150);
    }

    #[test]
    fn non_finite_rotation_keeps_the_counter() {
        let mut e = Encoder::new(100, 16, 7);
        assert_eq!(e.latch(f64::NAN, false), 7);
        assert_eq!(e.latch(0.05, false), 12);
    }
}
