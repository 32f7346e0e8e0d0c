//! Growth and actuation (docs/MODEL.md section 6).
//!
//! - The main body grows only while its pressure is above the threshold:
//!   v = G (P - P_g) (Blumenschein et al., 2017).
//! - An everting body's tip advances half as far as its reel pays out, so a
//!   reel pays out twice the eversion (main body and locking bodies alike).
//! - Tendon reel angle times reel radius is the tendon displacement; a
//!   negative displacement (shortening) is a negative angle (winding in).

use crate::params::RobotParams;

/// The pressure-threshold growth law.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct GrowthLaw {
    /// Threshold pressure P_g (Pa).
    pub threshold: f64,
    /// Gain G (m/s per Pa).
    pub rate: f64,
}

impl GrowthLaw {
    /// The law of a robot.
    pub fn of(params: &RobotParams) -> Self {
        GrowthLaw { threshold: params.growth_threshold, rate: params.growth_rate }
    }

    /// Growth speed at main pressure `p` (m/s); zero at or below P_g.
    ///
    /// ```
    /// let law = vine_model::GrowthLaw { threshold: 34.5e3, rate: 2e-6 };
    /// assert_eq!(law.speed(30e3), 0.0);
    /// assert!((law.speed(41e3) - 0.013).abs() < 1e-12);
    /// ```
    #[inline]
    pub fn speed(&self, p: f64) -> f64 {
        if p > self.threshold { self.rate * (p - self.threshold) } else { 0.0 }
    }

    /// Time to evert `length` (m) at constant pressure `p` (s); `None` when
    /// the body does not grow at `p`.
    pub fn time_to_grow(&self, length: f64, p: f64) -> Option<f64> {
        let v = self.speed(p);
        if v > 0.0 { Some(length.abs() / v) } else { None }
    }
}

/// Reel payout to evert `eversion` (m) of a tip-everting body: twice it.
#[inline]
pub fn reel_payout(eversion: f64) -> f64 {
    2.0 * eversion
}

/// Eversion produced by a reel payout: half of it.
#[inline]
pub fn eversion_from_payout(payout: f64) -> f64 {
    payout / 2.0
}

/// Tendon reel angle (rad) for a tendon displacement (m).
#[inline]
pub fn tendon_reel_angle(displacement: f64, reel_radius: f64) -> f64 {
    displacement / reel_radius
}

/// Tendon displacement (m) for a reel angle (rad).
#[inline]
pub fn tendon_displacement(angle: f64, reel_radius: f64) -> f64 {
    angle * reel_radius
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn growth_needs_threshold() {
        let law = GrowthLaw::of(&RobotParams::ucsb2021());
        assert_eq!(law.speed(34.5e3), 0.0);
        assert_eq!(law.time_to_grow(0.1, 20e3), None);
        let t = law.time_to_grow(0.13, 41e3).unwrap();
        assert!((t - 10.0).abs() < 1e-9, "{t}");
    }

    #[test]
    fn reels_round_trip() {
        assert_eq!(reel_payout(0.1), 0.2);
        assert_eq!(eversion_from_payout(reel_payout(0.1)), 0.1);
        let a = tendon_reel_angle(-0.005, 0.01);
        assert_eq!(a, -0.5);
        assert_eq!(tendon_displacement(a, 0.01), -0.005);
    }
}
