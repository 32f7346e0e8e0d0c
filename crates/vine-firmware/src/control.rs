//! Reel control: rate-limited set-point trajectories that keep the safety
//! rules while moving, and the PI loop from set point to duty.
//!
//! Each control step moves every set point toward its target by at most
//! its rate limit times the step, then bounds it:
//!
//! - the main reel never pays in below what the tendons' set points (and
//!   measured positions) need for their side arcs, nor below any locking
//!   reel (a lock never passes the tip): it waits for them;
//! - a tendon never shortens past the side-arc limit of the *current*
//!   everted length, half the smaller of the main set point and the
//!   measured main reel: while the body grows it follows the length
//!   (docs/MODEL.md section 4, growing at constant curvature);
//! - a locking reel never pays out past the smaller of the main set point
//!   and the measured main reel.
//!
//! A bound only ever holds a set point or pushes it in the safe direction
//! at its rate limit, so the set points always move within their rates and
//! stay within their travels, the tendon minimum and the side-arc limit of
//! the main set point.
//!
//! A reel without a position reference (unhomed) has no travel to keep and
//! takes part in no rule between reels: its set point moves toward its
//! target at its rate limit, unbounded (the firmware bounds its jogs).

use crate::config::ReelConfig;
use crate::safety::{main_floor, tendon_floor};
use vine_protocol::{Limits, MAX_REELS};

/// One step from `from` toward `to` of at most `step` (>= 0).
pub fn toward(from: f32, to: f32, step: f32) -> f32 {
    if to > from { (from + step).min(to) } else { (from - step).max(to) }
}

/// What the trajectories see of the reels.
#[derive(Clone, Copy, Debug)]
pub struct ReelView<'a> {
    /// Set points now (m), flat reel index.
    pub setpoints: &'a [f32; MAX_REELS],
    /// Targets (m).
    pub targets: &'a [f32; MAX_REELS],
    /// Measured positions (m); only those with `valid` are used.
    pub measured: &'a [f32; MAX_REELS],
    /// Whether the measured position is a good reading.
    pub valid: &'a [bool; MAX_REELS],
    /// Bit i: reel i has a position reference.
    pub homed: u16,
}

/// The next set points after `dt` seconds under the limits `l` (see the
/// module docs). Entries past the robot's reels are 0.
// Several arrays share one flat reel index here.
#[allow(clippy::needless_range_loop)]
pub fn next_setpoints(v: ReelView<'_>, l: &Limits, dt: f32) -> [f32; MAX_REELS] {
    let (nt, nl) = (l.tendons as usize, l.locking_bodies as usize);
    let mut out = [0.0; MAX_REELS];
    let measured = |i: usize, fallback: f32| if v.valid[i] { v.measured[i] } else { fallback };
    let homed = |i: usize| v.homed & (1 << i) != 0;

    // Main reel: toward its target, never paying in below what the
    // tendons and locking reels need (the bound only holds it).
    let m = nt;
    let step = l.main_rate_max_m_s * dt;
    let old = v.setpoints[m];
    let main = if homed(m) {
        let mut need = 0.0f32;
        for i in (0..nt).filter(|&i| homed(i)) {
            let d = v.setpoints[i].min(measured(i, v.setpoints[i]));
            need = need.max(main_floor(l, d));
        }
        for i in (nt + 1..nt + 1 + nl).filter(|&i| homed(i)) {
            need = need.max(v.setpoints[i].max(measured(i, v.setpoints[i])));
        }
        let mut main = toward(old, v.targets[m].clamp(0.0, l.main_reel_max_m), step);
        main = main.max(need.min(old));
        main.clamp(0.0, l.main_reel_max_m)
    } else {
        toward(old, v.targets[m], step)
    };
    out[m] = main;
    let main_now = main.min(measured(m, main));

    // Tendons: toward the target, never below the floor of the current
    // length; if the floor has risen above the set point, release at the
    // rate limit.
    let floor = if homed(m) { tendon_floor(l, main_now) } else { l.tendon_min_m };
    let step = l.tendon_rate_max_m_s * dt;
    for i in 0..nt {
        let old = v.setpoints[i];
        if !homed(i) {
            out[i] = toward(old, v.targets[i], step);
            continue;
        }
        let mut d = toward(old, v.targets[i].clamp(l.tendon_min_m, 0.0), step);
        if d < floor {
            d = floor.min(old + step);
        }
        out[i] = d.min(0.0);
    }

    // Locking reels: toward the target, never past the current tip; pay in
    // at the rate limit if the tip is behind.
    let ceiling = if homed(m) { l.locking_reel_max_m.min(main_now) } else { l.locking_reel_max_m };
    let step = l.locking_rate_max_m_s * dt;
    for i in nt + 1..nt + 1 + nl {
        let old = v.setpoints[i];
        if !homed(i) {
            out[i] = toward(old, v.targets[i], step);
            continue;
        }
        let mut p = toward(old, v.targets[i].clamp(0.0, l.locking_reel_max_m), step);
        if p > ceiling {
            p = ceiling.max(old - step);
        }
        out[i] = p.max(0.0);
    }
    out
}

/// Whether a reel holds its `target`: its set point and the reel itself
/// each within `tol` of the target. (Not the reel within `tol` of a set
/// point that is itself `tol` short: the two would stack, and a lagging
/// reel would be taken as held up to twice the tolerance short.)
///
/// ```
/// use vine_firmware::control::held;
/// assert!(held(0.005, 0.0049, 0.0045, 1e-3));
/// assert!(!held(0.005, 0.0041, 0.0036, 1e-3)); // 1.4 mm short
/// ```
pub fn held(target: f32, setpoint: f32, measured: f32, tol: f32) -> bool {
    libm::fabsf(target - setpoint) <= tol && libm::fabsf(measured - target) <= tol
}

/// A reel's position loop (PI with rate feed-forward and anti-windup).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PositionLoop {
    integral: f32,
}

impl PositionLoop {
    /// Forget the integral (motor off).
    pub fn reset(&mut self) {
        self.integral = 0.0;
    }

    /// The duty in [-max_duty, max_duty] for set point `sp`, measured
    /// position `x`, set-point rate `v` (m/s), after `dt` s, before the
    /// motor's sign. Never NaN: a non-finite result is 0.
    pub fn duty(&mut self, cfg: &ReelConfig, sp: f32, x: f32, v: f32, dt: f32) -> f32 {
        let g = &cfg.gains;
        let e = sp - x;
        if g.ki > 0.0 {
            let lim = g.integral_limit / g.ki;
            self.integral = (self.integral + e * dt).clamp(-lim, lim);
            if !self.integral.is_finite() {
                self.integral = 0.0;
            }
        } else {
            self.integral = 0.0;
        }
        let u = g.kp * e + g.ki * self.integral + g.kff * v;
        if u.is_finite() { u.clamp(-g.max_duty, g.max_duty) } else { 0.0 }
    }
}
