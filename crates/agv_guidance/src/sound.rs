//! Speed of sound and time-of-flight ranging (thesis eq. 4.4 in §4.6.2,
//! §4.5.1, §4.6.4, §3.4.1): the one implementation, used by the core's
//! ranging, the simulator's timer and calibration.
//!
//! * `V_s = 320.469 √(1.05569 + 0.00313 T_a)` (eq. 4.4), T_a in °C: 336.99
//!   m/s at 16 °C (the thesis' "337 m/s (16 °C)") and 338.89 m/s at the
//!   rig's default of 20 °C (§4.6.2).
//! * Range is half the round trip: `range = (ticks / f_timer) · V_s / 2`
//!   (§4.5.1 "the half-time of the round trip"; check: two 0.8 MHz ticks
//!   are 0.42 mm at 337 m/s, §4.6.2, and a 1 ms pulse is 16.85 cm, §4.6.4).
//!   The thesis applies no transmitter–receiver spacing or fixed pulse
//!   delay in the conversion: the detection delay within the echo
//!   envelope is a range- and angle-dependent offset removed later from
//!   the characterisation tables (§4.6.4, §8.8), so none is applied here.
//!
//! Invariant: the arithmetic order is fixed (ticks → seconds → range, and
//! `2·range / V_s` back), because the committed logs replay bit for bit
//! through it and the simulator's timer is seeded through it.

/// Why a range or speed could not be computed.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum SoundError {
    #[error("temperature {0} °C is not finite or below the formula's domain")]
    InvalidTemperature(f64),
    #[error("timer frequency or speed of sound is not finite and positive")]
    InvalidParameter,
}

/// Equation 4.4: speed of sound in air (m/s) at `temperature_c` (°C).
pub fn speed_of_sound_m_s(temperature_c: f64) -> Result<f64, SoundError> {
    let arg = 1.05569 + 0.00313 * temperature_c;
    if !temperature_c.is_finite() || arg <= 0.0 {
        return Err(SoundError::InvalidTemperature(temperature_c));
    }
    Ok(320.469 * arg.sqrt())
}

/// Range (m) of a round-trip time of flight of `tof_s` seconds: half the
/// path travelled at `speed_of_sound_m_s`. Unchecked (NaN or infinite in,
/// NaN or infinite out).
pub fn tof_s_to_range_m(tof_s: f64, speed_of_sound_m_s: f64) -> f64 {
    tof_s * speed_of_sound_m_s / 2.0
}

/// Inverse of [`tof_s_to_range_m`]: the round-trip time (s) of an echo
/// from `range_m` away. Unchecked.
pub fn range_m_to_tof_s(range_m: f64, speed_of_sound_m_s: f64) -> f64 {
    2.0 * range_m / speed_of_sound_m_s
}

/// Seconds of `tof_ticks` ticks of a `timer_hz` timer. Unchecked.
pub fn ticks_to_s(tof_ticks: u32, timer_hz: f64) -> f64 {
    f64::from(tof_ticks) / timer_hz
}

/// Range (m) of a round-trip time of flight of `tof_ticks` timer ticks at
/// `timer_hz` with speed of sound `speed_of_sound_m_s`.
pub fn tof_ticks_to_range_m(
    tof_ticks: u32,
    timer_hz: f64,
    speed_of_sound_m_s: f64,
) -> Result<f64, SoundError> {
    let valid = |v: f64| v.is_finite() && v > 0.0;
    if !valid(timer_hz) || !valid(speed_of_sound_m_s) {
        return Err(SoundError::InvalidParameter);
    }
    Ok(tof_s_to_range_m(ticks_to_s(tof_ticks, timer_hz), speed_of_sound_m_s))
}

/// Inverse of [`tof_ticks_to_range_m`], rounded to the nearest tick;
/// `None` if out of the `u32` range or invalid. (The simulator's timer
/// instead floors with a random clock phase, on [`range_m_to_tof_s`].)
pub fn range_m_to_tof_ticks(range_m: f64, timer_hz: f64, speed_of_sound_m_s: f64) -> Option<u32> {
    let ticks = (range_m_to_tof_s(range_m, speed_of_sound_m_s) * timer_hz).round();
    (ticks.is_finite() && ticks >= 0.0 && ticks <= f64::from(u32::MAX)).then_some(ticks as u32)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thesis_values() {
        let v16 = speed_of_sound_m_s(16.0).unwrap();
        assert!((v16 - 337.0).abs() < 0.05, "{v16}");
        let v20 = speed_of_sound_m_s(20.0).unwrap();
        assert!((v20 - 338.89).abs() < 0.01, "{v20}");
        assert!(v20 > v16);
        // §4.6.2 / §4.6.4: 337 m/s at 16 °C (the simulator's old check).
        assert!((v16 - 337.0).abs() < 0.1, "{v16}");
        // §4.6.2: two ticks of quantisation = 0.42 mm.
        let two = tof_ticks_to_range_m(2, 800_000.0, 337.0).unwrap();
        assert!((two - 0.000_421_25).abs() < 1e-9);
        // §4.6.4: a 1 ms pulse (800 ticks) = 16.85 cm.
        let pulse = tof_ticks_to_range_m(800, 800_000.0, 337.0).unwrap();
        assert!((pulse - 0.1685).abs() < 1e-12);
        // §6.2: a 10 ms transmit interval gives 1.685 m unambiguous range.
        let max = tof_ticks_to_range_m(8000, 800_000.0, 337.0).unwrap();
        assert!((max - 1.685).abs() < 1e-12);
    }

    #[test]
    fn invalid_inputs() {
        assert!(speed_of_sound_m_s(f64::NAN).is_err());
        assert!(speed_of_sound_m_s(-400.0).is_err());
        assert!(tof_ticks_to_range_m(10, 0.0, 337.0).is_err());
        assert!(tof_ticks_to_range_m(10, 8e5, f64::NAN).is_err());
        assert_eq!(tof_ticks_to_range_m(0, 8e5, 337.0).unwrap(), 0.0);
    }

    #[test]
    fn ticks_round_trip() {
        for ticks in [0u32, 1, 47, 800, 4748, 8000] {
            let r = tof_ticks_to_range_m(ticks, 8e5, 337.0).unwrap();
            assert_eq!(range_m_to_tof_ticks(r, 8e5, 337.0), Some(ticks));
        }
        assert_eq!(range_m_to_tof_ticks(-1.0, 8e5, 337.0), None);
        // The seconds form round-trips too, and is what the core ranges
        // with: bit for bit `ticks / f · V_s / 2`.
        for ticks in [1u32, 475, 4748, 8000] {
            let t = ticks_to_s(ticks, 8e5);
            let r = tof_s_to_range_m(t, 337.0);
            assert_eq!(r, f64::from(ticks) / 8e5 * 337.0 / 2.0);
            assert!((range_m_to_tof_s(r, 337.0) - t).abs() <= 1e-15);
        }
    }
}
