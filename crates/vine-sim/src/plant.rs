//! The physical robot, simulated: what the firmware's motors, encoders,
//! pressure regulators and sensors are connected to.
//!
//! The model, per docs/MODEL.md (sections 3, 4 and 6):
//!
//! - **Reels** (tendons, the main body, locking bodies): DC motors with
//!   first-order dynamics, `dv/dt = (u v_max - v) / tau` for a duty `u` in
//!   [-1, 1] (a motor wired backwards, [`Reel::reversed`], turns the other
//!   way). An encoder counts `counts_per_m` per metre of reel displacement
//!   (tendon shortening is negative) or payout.
//! - **Unpowered reels**: a reel whose driver is disabled coasts, and its
//!   load back-drives it at `backdrive_m_s_per_n` per newton: the main
//!   body's pressure pulls the main reel out with P A / 2 (A the body's
//!   cross-section), a locking body's its reel with the locking pressure on
//!   its own, a bent tendon is pulled out (toward 0) by the wrinkle tension
//!   T_w = pi r^2 P / 2 - K (docs/MODEL.md section 5). A braked reel (the
//!   driver enabled at duty 0) holds up to `brake_hold_n`; a load beyond it
//!   back-drives it with the excess.
//! - **Ends**: the main and the locking reels cannot wind in past their
//!   zero (the body fully retracted: a hard stop a seek stalls against); a
//!   tendon reel's home switch closes at its zero (the tendon slack).
//! - **Pressures**: each channel follows its regulator's set point with a
//!   first-order lag `tau_pressure`; venting sets it to zero. A regulator
//!   may leak ([`Plant::regulators`]: the fraction of its set point it
//!   reaches) or stick ([`Pressure::stuck_at`]: it holds that pressure
//!   whatever it is told, vent included).
//! - **Growth**: the main body everts only while its pressure is above the
//!   growth threshold P_g, at `G (P - P_g)`, and never beyond half the main
//!   reel's payout (the reel pays out twice the everted length); winding the
//!   reel in retracts it.
//! - **Locking**: a locking body's tip advances half its reel's payout; the
//!   body is locked up to the shorter of the two, from the base. The part
//!   that becomes locked keeps the curvature the free segment had (its share
//!   of the free segment's tendon displacements is frozen); one lock event,
//!   the bodies advancing without a pause of [`LOCK_SETTLE_S`], makes one
//!   locked segment.
//! - **Tendons**: a tendon reel's displacement is the sum over all segments;
//!   the locked segments keep theirs, so a reel moves only the free
//!   segment's. A tendon cannot shorten its side past the fabric's limit
//!   (side arc >= rho L): the free segment's displacement is clamped there.
//! - **Slip**: once the locking bodies have stopped advancing for
//!   [`LOCK_SETTLE_S`] (a lock in progress is still held by the tendons),
//!   while the hold check (docs/MODEL.md
//!   section 5) at the current pressures has a negative margin, every
//!   locked segment relaxes toward straight with time constant `tau_slip`.
//!
//! SI inside; `f64`.

use vine_model::statics::hold_check;

/// A lock carries its load once its locking bodies have not advanced for
/// this long (s).
pub const LOCK_SETTLE_S: f64 = 0.2;
use vine_model::{Arc, RobotParams, RobotState, Segment, TendonDisplacement};

/// Which reel: the plant's reels are tendons first, then the main reel,
/// then the locking reels.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ReelKind {
    /// A tendon reel (displacement, m, <= 0 shortens).
    Tendon,
    /// The main body's reel (payout, m).
    Main,
    /// A locking body's reel (payout, m).
    Locking,
}

/// The plant's physical constants.
#[derive(Clone, Debug, PartialEq)]
pub struct PlantConfig {
    /// The robot.
    pub params: RobotParams,
    /// Fastest tendon reel (m/s) at full duty.
    pub tendon_speed: f64,
    /// Fastest main reel (m/s) at full duty.
    pub main_speed: f64,
    /// Fastest locking reel (m/s) at full duty.
    pub locking_speed: f64,
    /// Motor time constant (s).
    pub tau_motor: f64,
    /// Pressure time constant (s).
    pub tau_pressure: f64,
    /// Time constant of a slipping lock relaxing toward straight (s).
    pub tau_slip: f64,
    /// Encoder counts per metre of reel.
    pub counts_per_m: f64,
    /// How fast a coasting reel's load back-drives it (m/s per N).
    pub backdrive_m_s_per_n: f64,
    /// The largest load a braked reel holds (N).
    pub brake_hold_n: f64,
}

impl PlantConfig {
    /// The plant of a robot: reel speeds twice the robot's planning speeds
    /// (so the firmware's rate limits, not the motors, set the pace), 20 ms
    /// motors, 100 ms pressures, 0.5 s slip, 100 000 counts per metre (10 um
    /// per count); a coasting reel back-driven at 0.5 mm/s per newton of
    /// load (the main reel at about 3 mm/s at 28 kPa), a brake that holds
    /// 50 N (ASSUMPTIONS: a geared DC reel motor's).
    pub fn of(params: &RobotParams) -> Self {
        PlantConfig {
            params: params.clone(),
            tendon_speed: 2.0 * params.tendon_speed,
            main_speed: 4.0 * params.growth_rate * (params.grow_pressure - params.growth_threshold).max(1.0),
            locking_speed: 4.0 * params.locking_speed,
            tau_motor: 0.020,
            tau_pressure: 0.100,
            tau_slip: 0.5,
            counts_per_m: 100_000.0,
            backdrive_m_s_per_n: 0.5e-3,
            brake_hold_n: 50.0,
        }
    }
}

/// One reel's motor and encoder.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reel {
    /// What it drives.
    pub kind: ReelKind,
    /// Position (m).
    pub position: f64,
    /// Velocity (m/s).
    pub velocity: f64,
    /// Commanded duty in [-1, 1].
    pub duty: f64,
    /// Motor driver enabled (at duty 0: braked).
    pub enabled: bool,
    /// Speed at full duty (m/s).
    pub speed: f64,
    /// The motor is wired backwards: a positive duty turns it toward lower
    /// positions.
    pub reversed: bool,
}

/// One pressure channel.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Pressure {
    /// Measured (Pa).
    pub value: f64,
    /// Regulator set point (Pa).
    pub set_point: f64,
    /// A stuck regulator: the pressure is this whatever it is told.
    pub stuck_at: Option<f64>,
}

/// The simulated robot.
#[derive(Clone, Debug)]
pub struct Plant {
    config: PlantConfig,
    reels: Vec<Reel>,
    tendons: usize,
    /// Main-body and locking pressure.
    pub main: Pressure,
    /// Locking pressure.
    pub locking: Pressure,
    /// The fraction of its set point each regulator reaches (main,
    /// locking): 1 for a sound one, less for a leak.
    pub regulators: (f64, f64),
    everted: f64,
    locked: Vec<Segment>,
    time: f64,
    slipping: bool,
    since_lock_growth: f64,
}

impl Plant {
    /// A robot at rest: nothing everted, nothing locked, pressures zero; two
    /// tendons and two locking bodies.
    pub fn new(config: PlantConfig) -> Self {
        let mut reels = Vec::new();
        let reel = |kind, speed| Reel {
            kind,
            position: 0.0,
            velocity: 0.0,
            duty: 0.0,
            enabled: false,
            speed,
            reversed: false,
        };
        reels.push(reel(ReelKind::Tendon, config.tendon_speed));
        reels.push(reel(ReelKind::Tendon, config.tendon_speed));
        reels.push(reel(ReelKind::Main, config.main_speed));
        reels.push(reel(ReelKind::Locking, config.locking_speed));
        reels.push(reel(ReelKind::Locking, config.locking_speed));
        Plant {
            config,
            reels,
            tendons: 2,
            main: Pressure::default(),
            locking: Pressure::default(),
            regulators: (1.0, 1.0),
            everted: 0.0,
            locked: Vec::new(),
            time: 0.0,
            slipping: false,
            since_lock_growth: f64::INFINITY,
        }
    }

    /// The fraction of its set point a regulator reaches.
    pub fn regulator_gain(&self, channel: vine_firmware::Channel) -> f64 {
        match channel {
            vine_firmware::Channel::Main => self.regulators.0,
            vine_firmware::Channel::Locking => self.regulators.1,
        }
    }

    /// Whether reel `i`'s home switch is closed: a tendon's at its zero
    /// and beyond (slack); the others have none (`None`: they home against
    /// their hard stop).
    pub fn home_switch(&self, i: usize) -> Option<bool> {
        let r = self.reels.get(i)?;
        (r.kind == ReelKind::Tendon).then_some(r.position >= 0.0)
    }

    /// The constants.
    pub fn config(&self) -> &PlantConfig {
        &self.config
    }

    /// The reels: tendons, main, locking.
    pub fn reels(&self) -> &[Reel] {
        &self.reels
    }

    /// Reel `i`, mutable (duty and enable are the motor driver's inputs).
    pub fn reel_mut(&mut self, i: usize) -> Option<&mut Reel> {
        self.reels.get_mut(i)
    }

    /// Encoder counts of reel `i` (0 for a reel that does not exist).
    pub fn encoder(&self, i: usize) -> i32 {
        self.reels.get(i).map_or(0, |r| {
            let c = libm_round(r.position * self.config.counts_per_m);
            c.clamp(i32::MIN as f64, i32::MAX as f64) as i32
        })
    }

    /// Simulated time (s).
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Everted length (m).
    pub fn everted(&self) -> f64 {
        self.everted
    }

    /// Locked length (m).
    pub fn locked_length(&self) -> f64 {
        self.locked.iter().map(|s| s.length).sum()
    }

    /// Whether a lock slipped during the last step.
    pub fn slipping(&self) -> bool {
        self.slipping
    }

    /// The body now, base first: the locked segments, then the free one.
    pub fn segments(&self) -> Vec<Segment> {
        let mut out = self.locked.clone();
        out.push(self.free());
        out
    }

    /// The body's arcs (tendon offset of the robot).
    pub fn arcs(&self) -> Vec<Arc> {
        let r = self.config.params.tendon_offset;
        self.segments().iter().map(|s| s.arc(r)).collect()
    }

    /// The free segment: what is everted past the locks, with what the
    /// tendon reels hold beyond the locked segments' share, each side
    /// clamped at the fabric's limit.
    pub fn free(&self) -> Segment {
        let length = (self.everted - self.locked_length()).max(0.0);
        let (la, lb) = self.locked.iter().fold((0.0, 0.0), |(a, b), s| (a + s.tendons.a, b + s.tendons.b));
        let limit = -(1.0 - self.config.params.min_side_arc_ratio) * length;
        let side = |reel: f64, locked: f64| (reel - locked).clamp(limit, 0.0);
        let (ra, rb) = (self.reels[0].position, self.reels[1].position);
        Segment::new(length, TendonDisplacement { a: side(ra, la), b: side(rb, lb) })
    }

    /// The load on reel `i` toward higher positions (N): the main body's
    /// and a locking body's pressure pay their reels out, a bent tendon's
    /// wrinkle tension pulls it toward 0.
    pub fn load(&self, i: usize) -> f64 {
        let p = &self.config.params;
        let area = |d: f64| core::f64::consts::PI * d * d / 4.0;
        match self.reels.get(i).map(|r| r.kind) {
            Some(ReelKind::Main) => self.main.value.max(0.0) * area(p.body_diameter) / 2.0,
            Some(ReelKind::Locking) => self.locking.value.max(0.0) * area(p.locking_body_diameter) / 2.0,
            Some(ReelKind::Tendon) if self.reels[i].position < 0.0 => {
                vine_model::statics::wrinkle_tension(p.tendon_offset, self.main.value, p.wrinkle_offset).max(0.0)
            }
            _ => 0.0,
        }
    }

    /// Advance by `dt` seconds (the caller steps at 1 kHz or finer).
    pub fn step(&mut self, dt: f64) {
        let k = (dt / self.config.tau_motor).min(1.0);
        let loads: Vec<f64> = (0..self.reels.len()).map(|i| self.load(i)).collect();
        let c = &self.config;
        for (r, load) in self.reels.iter_mut().zip(loads) {
            let sign = if r.reversed { -1.0 } else { 1.0 };
            let braked = r.enabled && r.duty == 0.0;
            // What the load does to a reel the motor does not drive: all of
            // it when coasting, what exceeds the brake when braked.
            let free = if !r.enabled {
                load
            } else if braked {
                (load - c.brake_hold_n).max(0.0)
            } else {
                0.0
            };
            let mut back = free * c.backdrive_m_s_per_n;
            if r.kind == ReelKind::Tendon {
                // A tendon is pulled out only as far as straight.
                back = back.min(-r.position / dt).max(0.0);
            }
            let goal = if r.enabled { sign * r.duty.clamp(-1.0, 1.0) * r.speed } else { 0.0 };
            r.velocity += (goal - r.velocity) * k;
            r.position += (r.velocity + back) * dt;
            if r.kind != ReelKind::Tendon && r.position < 0.0 {
                // The hard stop: fully wound in.
                (r.position, r.velocity) = (0.0, r.velocity.max(0.0));
            }
        }
        let kp = (dt / c.tau_pressure).min(1.0);
        for p in [&mut self.main, &mut self.locking] {
            match p.stuck_at {
                Some(v) => p.value = v,
                None => p.value += (p.set_point.max(0.0) - p.value) * kp,
            }
        }
        // Growth and retraction of the main body.
        let p = &c.params;
        let payout_limit = (self.reels[self.tendons].position / 2.0).max(0.0);
        if self.main.value > p.growth_threshold {
            self.everted += p.growth_rate * (self.main.value - p.growth_threshold) * dt;
        }
        self.everted = self.everted.min(payout_limit).min(p.max_length).max(self.locked_length());
        // Locking bodies: locked up to the shorter one, never past the tip.
        let lock_reach = self.reels[self.tendons + 1..]
            .iter()
            .map(|r| (r.position / 2.0).max(0.0))
            .fold(f64::INFINITY, f64::min)
            .min(self.everted);
        let locked = self.locked_length();
        self.since_lock_growth += dt;
        if lock_reach > locked + 1e-9 {
            // One lock event (the bodies advancing without a pause of
            // LOCK_SETTLE_S) makes one locked segment.
            let same_event = self.since_lock_growth < LOCK_SETTLE_S && !self.locked.is_empty();
            self.since_lock_growth = 0.0;
            let free = self.free();
            let part = lock_reach - locked;
            let share = if free.length > 0.0 { part / free.length } else { 0.0 };
            let piece = Segment::new(part, TendonDisplacement { a: free.tendons.a * share, b: free.tendons.b * share });
            match self.locked.last_mut() {
                Some(last) if same_event => {
                    last.length += piece.length;
                    last.tendons.a += piece.tendons.a;
                    last.tendons.b += piece.tendons.b;
                }
                _ => self.locked.push(piece),
            }
        }
        // Slip: a negative hold margin relaxes the locked shape.
        self.slipping = false;
        if !self.locked.is_empty() && self.since_lock_growth >= LOCK_SETTLE_S {
            let state = RobotState::from_segments(self.locked.clone(), Segment::default(), p);
            let margin = state.ok().and_then(|s| hold_check(p, &s, self.main.value, self.locking.value).min_margin());
            if margin.is_some_and(|m| m < 0.0) {
                self.slipping = true;
                let decay = (-dt / c.tau_slip).exp();
                for s in &mut self.locked {
                    s.tendons.a *= decay;
                    s.tendons.b *= decay;
                }
            }
        }
        self.time += dt;
    }
}

fn libm_round(v: f64) -> f64 {
    if v.is_finite() { v.round() } else { 0.0 }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A plant whose reels are all braked (held by their drivers at duty
    /// 0), as the firmware leaves them at rest.
    fn plant() -> Plant {
        let mut p = Plant::new(PlantConfig::of(&RobotParams::ucsb2021()));
        for i in 0..5 {
            p.reel_mut(i).unwrap().enabled = true;
        }
        p
    }

    fn run(p: &mut Plant, seconds: f64) {
        for _ in 0..(seconds * 1000.0).round() as usize {
            p.step(1e-3);
        }
    }

    #[test]
    fn a_motor_is_a_first_order_lag() {
        let mut p = plant();
        let speed = p.reels()[0].speed;
        let r = p.reel_mut(0).unwrap();
        (r.duty, r.enabled) = (0.5, true);
        let tau = p.config().tau_motor;
        run(&mut p, tau);
        // One time constant: 1 - 1/e of the final speed (Euler at 1 ms).
        let v = p.reels()[0].velocity / (0.5 * speed);
        assert!((v - (1.0 - (-1.0f64).exp())).abs() < 0.01, "{v}");
        run(&mut p, 10.0 * tau);
        assert!((p.reels()[0].velocity - 0.5 * speed).abs() < 1e-4 * speed);
        // Disabled, it coasts to a stop.
        p.reel_mut(0).unwrap().enabled = false;
        run(&mut p, 20.0 * tau);
        assert!(p.reels()[0].velocity.abs() < 1e-6);
    }

    #[test]
    fn the_body_grows_only_above_the_threshold_at_the_growth_law() {
        let mut p = plant();
        let params = p.config().params.clone();
        p.reel_mut(2).unwrap().position = 1.0; // payout for 0.5 m
        p.main.value = params.growth_threshold - 1000.0;
        p.main.set_point = p.main.value;
        run(&mut p, 1.0);
        assert!(p.everted() == 0.0, "below P_g nothing grows");
        // 7 kPa above the threshold, held there: G (P - P_g) = 14 mm/s.
        let over = params.growth_threshold + 7000.0;
        (p.main.value, p.main.set_point) = (over, over);
        run(&mut p, 2.0);
        let expected = params.growth_rate * 7000.0 * 2.0;
        assert!((p.everted() - expected).abs() < 1e-9, "{} against {expected}", p.everted());
        // Never past half the payout.
        p.reel_mut(2).unwrap().position = 2.0 * 0.01;
        run(&mut p, 0.01);
        assert!((p.everted() - 0.01).abs() < 1e-12);
    }

    #[test]
    fn a_lock_freezes_the_curvature_of_what_it_covers() {
        let mut p = plant();
        let params = p.config().params.clone();
        p.everted = 0.2;
        p.reel_mut(2).unwrap().position = 0.4;
        p.reel_mut(0).unwrap().position = -0.02; // tendon A shortened 20 mm over 200 mm
        let before = p.free();
        // Lock the first 100 mm: both locking reels pay out 200 mm.
        for i in [3, 4] {
            p.reel_mut(i).unwrap().position = 0.2;
        }
        (p.locking.value, p.main.value) = (params.max_locking_pressure, params.hold_pressure);
        (p.locking.set_point, p.main.set_point) = (p.locking.value, p.main.value);
        p.step(1e-3);
        assert_eq!(p.locked.len(), 1);
        let l = p.locked[0];
        assert!((l.length - 0.1).abs() < 1e-12);
        let r = params.tendon_offset;
        assert!((l.curvature(r) - before.curvature(r)).abs() < 1e-9);
        // Releasing the tendon straightens only the free part.
        p.reel_mut(0).unwrap().position = -0.01;
        p.step(1e-3);
        assert!(p.free().tendons.a.abs() < 1e-12, "{:?}", p.free());
        assert!((p.locked[0].curvature(r) - before.curvature(r)).abs() < 1e-9);
    }

    #[test]
    fn a_lock_without_pressure_slips_toward_straight() {
        let mut p = plant();
        let params = p.config().params.clone();
        p.everted = 0.2;
        p.reel_mut(2).unwrap().position = 0.4;
        p.reel_mut(0).unwrap().position = -0.04;
        // A short lock (20 mm) has little contact area.
        for i in [3, 4] {
            p.reel_mut(i).unwrap().position = 0.04;
        }
        // Growing pressure, no locking pressure: the lock cannot hold.
        (p.main.value, p.main.set_point) = (params.grow_pressure, params.grow_pressure);
        p.step(1e-3);
        let r = params.tendon_offset;
        let bend = p.locked[0].bend(r).abs();
        assert!(bend > 0.1, "{bend}");
        // It holds while the lock settles, then relaxes with tau_slip.
        run(&mut p, LOCK_SETTLE_S + 1.0);
        assert!(p.slipping());
        assert!(p.locked[0].bend(r).abs() < bend * 0.2, "{} from {bend}", p.locked[0].bend(r));
        // With the locking pressure up it holds.
        let mut q = plant();
        q.everted = 0.2;
        q.reel_mut(2).unwrap().position = 0.4;
        q.reel_mut(0).unwrap().position = -0.04;
        for i in [3, 4] {
            q.reel_mut(i).unwrap().position = 0.04;
        }
        (q.locking.value, q.locking.set_point) = (params.max_locking_pressure, params.max_locking_pressure);
        (q.main.value, q.main.set_point) = (params.hold_pressure, params.hold_pressure);
        q.step(1e-3);
        let held = q.locked[0].bend(r);
        // 4 mm over 20 mm locked: 0.004 / (2 r) rad.
        assert!((held.abs() - 0.004 / (2.0 * r)).abs() < 1e-12, "{held}");
        run(&mut q, 1.0);
        assert!(!q.slipping(), "{:?}", q.locked);
        assert_eq!(q.locked[0].bend(r), held);
    }

    #[test]
    fn an_unpowered_reel_is_back_driven_and_a_braked_one_holds() {
        let mut p = plant();
        let params = p.config().params.clone();
        (p.main.value, p.main.set_point) = (params.hold_pressure, params.hold_pressure);
        p.reel_mut(2).unwrap().position = 0.2;
        p.reel_mut(0).unwrap().position = -0.01;
        for i in 0..5 {
            p.reel_mut(i).unwrap().enabled = false;
        }
        let load = p.load(2);
        let area = core::f64::consts::PI * params.body_diameter.powi(2) / 4.0;
        assert!((load - params.hold_pressure * area / 2.0).abs() < 1e-9, "{load}");
        // Coasting: the main reel pays out at the back-drive rate, the
        // tendon is pulled toward straight and stops there.
        run(&mut p, 1.0);
        let rate = load * p.config().backdrive_m_s_per_n;
        assert!((p.reels()[2].position - (0.2 + rate)).abs() < 1e-6, "{}", p.reels()[2].position);
        run(&mut p, 100.0);
        assert!(p.reels()[0].position.abs() < 1e-12 && p.reels()[0].position <= 0.0, "{}", p.reels()[0].position);
        // Braked (driver on at duty 0) under the brake's hold: still.
        let mut q = plant();
        (q.main.value, q.main.set_point) = (params.hold_pressure, params.hold_pressure);
        q.reel_mut(2).unwrap().position = 0.2;
        let r = q.reel_mut(2).unwrap();
        (r.enabled, r.duty) = (true, 0.0);
        run(&mut q, 1.0);
        assert_eq!(q.reels()[2].position, 0.2);
    }

    #[test]
    fn a_reversed_motor_turns_the_other_way_and_a_stuck_regulator_holds() {
        let mut p = plant();
        let r = p.reel_mut(0).unwrap();
        (r.duty, r.enabled, r.reversed) = (0.5, true, true);
        run(&mut p, 1.0);
        assert!(p.reels()[0].position < 0.0);
        p.main.stuck_at = Some(45_000.0);
        p.main.set_point = 0.0;
        run(&mut p, 1.0);
        assert_eq!(p.main.value, 45_000.0);
    }

    #[test]
    fn a_tendon_cannot_shorten_its_side_past_the_fabric_limit() {
        let mut p = plant();
        p.everted = 0.1;
        p.reel_mut(2).unwrap().position = 0.2;
        p.reel_mut(1).unwrap().position = -1.0;
        let rho = p.config().params.min_side_arc_ratio;
        assert!((p.free().tendons.b + (1.0 - rho) * 0.1).abs() < 1e-12);
    }
}
