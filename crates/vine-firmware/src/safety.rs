//! The safety rules as pure functions: which limits make sense, how the
//! host's limits are tightened by the hard ones, and which targets are
//! safe. The run-time half (set-point trajectories that keep the rules
//! while moving) is in [`crate::control`].

use vine_protocol::{Limits, MAX_LOCKING, MAX_REELS, MAX_TENDONS, NackReason, Targets};

/// Rounding allowance of the side-arc check (m): a target this close past
/// the limit is taken as on it (a host's `f64` plan converted to `f32`
/// lands within a few ulps of its limit). The set points themselves never
/// pass the limit (see [`crate::control`]).
pub const SIDE_ARC_SLACK_M: f32 = 1e-6;

fn finite(l: &Limits) -> bool {
    [
        l.min_side_ratio,
        l.tendon_min_m,
        l.main_reel_max_m,
        l.locking_reel_max_m,
        l.tendon_rate_max_m_s,
        l.main_rate_max_m_s,
        l.locking_rate_max_m_s,
        l.main_pressure_max_pa,
        l.locking_pressure_max_pa,
        l.growth_threshold_pa,
    ]
    .iter()
    .all(|x| x.is_finite())
}

/// Limits that make sense: every value finite, 0 < rho < 1, the tendon
/// minimum <= 0, travels and caps >= 0, rates and the growth threshold > 0,
/// counts within the protocol's. Otherwise `Malformed`.
pub fn check_limits(l: &Limits) -> Result<(), NackReason> {
    let ok = finite(l)
        && l.tendons as usize <= MAX_TENDONS
        && l.locking_bodies as usize <= MAX_LOCKING
        && l.min_side_ratio > 0.0
        && l.min_side_ratio < 1.0
        && l.tendon_min_m <= 0.0
        && l.main_reel_max_m >= 0.0
        && l.locking_reel_max_m >= 0.0
        && l.tendon_rate_max_m_s > 0.0
        && l.main_rate_max_m_s > 0.0
        && l.locking_rate_max_m_s > 0.0
        && l.main_pressure_max_pa >= 0.0
        && l.locking_pressure_max_pa >= 0.0
        && l.growth_threshold_pa > 0.0;
    if ok { Ok(()) } else { Err(NackReason::Malformed) }
}

/// For each limit the tighter of `host` and `hard`: the larger rho and
/// tendon minimum (less shortening), the smaller travel, rate, cap and
/// growth threshold (a lower threshold keeps the main pressure lower
/// outside growth). The counts must equal the hard limits' (`BadActuator`),
/// and the host's limits must make sense ([`check_limits`]).
pub fn tighten(hard: &Limits, host: &Limits) -> Result<Limits, NackReason> {
    check_limits(host)?;
    if host.tendons != hard.tendons || host.locking_bodies != hard.locking_bodies {
        return Err(NackReason::BadActuator);
    }
    Ok(Limits {
        tendons: hard.tendons,
        locking_bodies: hard.locking_bodies,
        min_side_ratio: host.min_side_ratio.max(hard.min_side_ratio),
        tendon_min_m: host.tendon_min_m.max(hard.tendon_min_m),
        main_reel_max_m: host.main_reel_max_m.min(hard.main_reel_max_m),
        locking_reel_max_m: host.locking_reel_max_m.min(hard.locking_reel_max_m),
        tendon_rate_max_m_s: host.tendon_rate_max_m_s.min(hard.tendon_rate_max_m_s),
        main_rate_max_m_s: host.main_rate_max_m_s.min(hard.main_rate_max_m_s),
        locking_rate_max_m_s: host.locking_rate_max_m_s.min(hard.locking_rate_max_m_s),
        main_pressure_max_pa: host.main_pressure_max_pa.min(hard.main_pressure_max_pa),
        locking_pressure_max_pa: host.locking_pressure_max_pa.min(hard.locking_pressure_max_pa),
        growth_threshold_pa: host.growth_threshold_pa.min(hard.growth_threshold_pa),
    })
}

/// Every actuator's target inside the core: reels by flat index (tendons,
/// main, locking bodies; entries past the board's reels are 0), SI.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Goal {
    /// Reel targets (m).
    pub reels: [f32; MAX_REELS],
    /// Main pressure (Pa).
    pub main_pa: f32,
    /// Locking pressure (Pa).
    pub locking_pa: f32,
    /// A grow step: only then may the main pressure exceed the threshold.
    pub grow: bool,
}

impl Goal {
    /// Everything at 0, no growth.
    pub const ZERO: Goal = Goal { reels: [0.0; MAX_REELS], main_pa: 0.0, locking_pa: 0.0, grow: false };

    /// The host's targets as a goal: the lists must have exactly the
    /// configured counts (`Malformed`). Not yet checked for safety.
    pub fn from_targets(t: &Targets, l: &Limits) -> Result<Goal, NackReason> {
        let (nt, nl) = (l.tendons as usize, l.locking_bodies as usize);
        if t.tendons_m.len() != nt || t.locking_reels_m.len() != nl {
            return Err(NackReason::Malformed);
        }
        let mut g = Goal { main_pa: t.main_pressure_pa, locking_pa: t.locking_pressure_pa, grow: t.grow, ..Goal::ZERO };
        g.reels[..nt].copy_from_slice(&t.tendons_m);
        g.reels[nt] = t.main_reel_m;
        g.reels[nt + 1..nt + 1 + nl].copy_from_slice(&t.locking_reels_m);
        Ok(g)
    }
}

/// The lowest tendon displacement allowed at main reel payout `main_m`:
/// the tendon minimum, and the side-arc limit -(1 - rho) L with the
/// everted length L = payout / 2 (docs/MODEL.md sections 3 and 6).
pub fn tendon_floor(l: &Limits, main_m: f32) -> f32 {
    let length = main_m.max(0.0) * 0.5;
    l.tendon_min_m.max(-(1.0 - l.min_side_ratio) * length)
}

/// The least main reel payout that a tendon displacement `d` (<= 0)
/// allows: the inverse of the side-arc limit, 2 |d| / (1 - rho).
pub fn main_floor(l: &Limits, d: f32) -> f32 {
    2.0 * (-d).max(0.0) / (1.0 - l.min_side_ratio)
}

/// Which safety rule a goal breaks ([`goal_breach`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Rule {
    /// A value is NaN or infinite (`Malformed`).
    NotFinite,
    /// A reel past the board's fitted ones is not 0 (`Malformed`).
    Unfitted,
    /// A reel outside its travel: a tendon outside [tendon minimum, 0],
    /// the main or a locking reel outside [0, its travel].
    Travel,
    /// A locking reel past the main reel (a lock never passes the tip).
    PastTip,
    /// A tendon shorter than the side-arc limit -(1 - rho) L of the goal's
    /// everted length L.
    SideArc,
    /// A pressure outside [0, its cap].
    PressureCap,
    /// The main pressure over the growth threshold without `grow`.
    GrowthThreshold,
}

impl Rule {
    /// The refusal the device answers for this rule.
    pub fn nack(self) -> NackReason {
        match self {
            Rule::NotFinite | Rule::Unfitted => NackReason::Malformed,
            _ => NackReason::Unsafe,
        }
    }
}

/// Where a goal breaks a rule, so a host can name it before it sends
/// anything: the rule, the value and the allowed range `[min, max]` (SI).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Breach {
    /// The rule.
    pub rule: Rule,
    /// What breaks it.
    pub at: GoalItem,
    /// Its value (m or Pa).
    pub value: f32,
    /// The least allowed.
    pub min: f32,
    /// The most allowed.
    pub max: f32,
}

/// One value of a [`Goal`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GoalItem {
    /// A reel by flat index (tendons, main, locking reels).
    Reel(usize),
    /// The main pressure.
    MainPressure,
    /// The locking pressure.
    LockingPressure,
}

/// Every reel homed (a bit per reel).
pub const ALL_HOMED: u16 = u16::MAX;

/// The first rule `g` breaks under `l`, in the order of [`check_goal`]'s
/// list, or `None` when the goal is safe. Every reel is taken as homed.
pub fn goal_breach(g: &Goal, l: &Limits) -> Option<Breach> {
    goal_breach_homed(g, l, ALL_HOMED)
}

/// [`goal_breach`] for reels of which only those with their bit set in
/// `homed` have a position reference: a reel without one has no travel to
/// keep (its position counts from wherever it was at power-up), and the
/// rules between two reels (the side-arc limit, a locking reel at most the
/// main reel) apply only when both have one. Finiteness and the pressures'
/// rules always apply.
pub fn goal_breach_homed(g: &Goal, l: &Limits, homed: u16) -> Option<Breach> {
    let is_homed = |i: usize| homed & (1 << i) != 0;
    let (nt, nl) = (l.tendons as usize, l.locking_bodies as usize);
    let n = nt + 1 + nl;
    let breach = |rule, at, value, min, max| Some(Breach { rule, at, value, min, max });
    for (i, &x) in g.reels.iter().enumerate() {
        if !x.is_finite() {
            return breach(Rule::NotFinite, GoalItem::Reel(i), x, f32::MIN, f32::MAX);
        }
    }
    for (at, x) in [(GoalItem::MainPressure, g.main_pa), (GoalItem::LockingPressure, g.locking_pa)] {
        if !x.is_finite() {
            return breach(Rule::NotFinite, at, x, f32::MIN, f32::MAX);
        }
    }
    if let Some(i) = (n..MAX_REELS).find(|&i| g.reels[i] != 0.0) {
        return breach(Rule::Unfitted, GoalItem::Reel(i), g.reels[i], 0.0, 0.0);
    }
    let main = g.reels[nt];
    let main_homed = is_homed(nt);
    if main_homed && !(0.0..=l.main_reel_max_m).contains(&main) {
        return breach(Rule::Travel, GoalItem::Reel(nt), main, 0.0, l.main_reel_max_m);
    }
    for i in nt + 1..n {
        let p = g.reels[i];
        if is_homed(i) && !(p >= 0.0 && p <= l.locking_reel_max_m) {
            return breach(Rule::Travel, GoalItem::Reel(i), p, 0.0, l.locking_reel_max_m);
        }
        if is_homed(i) && main_homed && p > main {
            return breach(Rule::PastTip, GoalItem::Reel(i), p, 0.0, main);
        }
    }
    let floor = tendon_floor(l, main);
    for i in 0..nt {
        let d = g.reels[i];
        if is_homed(i) && !(d <= 0.0 && d >= l.tendon_min_m) {
            return breach(Rule::Travel, GoalItem::Reel(i), d, l.tendon_min_m, 0.0);
        }
        if is_homed(i) && main_homed && d < floor - SIDE_ARC_SLACK_M {
            return breach(Rule::SideArc, GoalItem::Reel(i), d, floor, 0.0);
        }
    }
    if !(g.main_pa >= 0.0 && g.main_pa <= l.main_pressure_max_pa) {
        return breach(Rule::PressureCap, GoalItem::MainPressure, g.main_pa, 0.0, l.main_pressure_max_pa);
    }
    if !(g.locking_pa >= 0.0 && g.locking_pa <= l.locking_pressure_max_pa) {
        return breach(Rule::PressureCap, GoalItem::LockingPressure, g.locking_pa, 0.0, l.locking_pressure_max_pa);
    }
    if !g.grow && g.main_pa > l.growth_threshold_pa {
        return breach(Rule::GrowthThreshold, GoalItem::MainPressure, g.main_pa, 0.0, l.growth_threshold_pa);
    }
    None
}

/// Whether a goal is safe under `l`, as a whole:
///
/// - every value finite, and every reel past the board's 0, else
///   `Malformed`;
/// - main reel in [0, main travel]; each locking reel in [0, locking
///   travel] and at most the main reel (a locking body never passes the
///   tip: both advance half their payout);
/// - each tendon in [tendon minimum, 0] and at least the side-arc limit
///   for the goal's everted length (within [`SIDE_ARC_SLACK_M`]); the set
///   points wait for the length while it grows (see [`crate::control`]);
/// - both pressures in [0, cap]; the main pressure at most the growth
///   threshold unless `grow`;
///
/// else `Unsafe`. [`goal_breach`] says which rule and value.
pub fn check_goal(g: &Goal, l: &Limits) -> Result<(), NackReason> {
    check_goal_homed(g, l, ALL_HOMED)
}

/// [`check_goal`] with only the reels in `homed` referenced
/// ([`goal_breach_homed`]).
pub fn check_goal_homed(g: &Goal, l: &Limits, homed: u16) -> Result<(), NackReason> {
    match goal_breach_homed(g, l, homed) {
        None => Ok(()),
        Some(b) => Err(b.rule.nack()),
    }
}

/// A checked goal with each tendon target raised onto its floor where it was
/// within [`SIDE_ARC_SLACK_M`] below it, so the set points can reach it.
/// Only the tendons that, like the main reel, are homed in `homed` (the
/// floor means nothing otherwise).
pub fn settle(mut g: Goal, l: &Limits, homed: u16) -> Goal {
    let nt = l.tendons as usize;
    if homed & (1 << nt) == 0 {
        return g;
    }
    let floor = tendon_floor(l, g.reels[nt]);
    for (i, d) in g.reels[..nt].iter_mut().enumerate() {
        if homed & (1 << i) != 0 {
            *d = d.max(floor);
        }
    }
    g
}

/// Whether reel set points satisfy the run-time invariants under `l`: each
/// within its travel, each tendon at or above its floor for the main set
/// point, each locking reel at most the main reel (used to refuse a
/// `Configure` that the present motion would break).
pub fn setpoints_ok(sp: &[f32; MAX_REELS], l: &Limits) -> bool {
    let (nt, nl) = (l.tendons as usize, l.locking_bodies as usize);
    let main = sp[nt];
    let floor = tendon_floor(l, main);
    (0.0..=l.main_reel_max_m).contains(&main)
        && sp[..nt].iter().all(|&d| d <= 0.0 && d >= floor - SIDE_ARC_SLACK_M)
        && sp[nt + 1..nt + 1 + nl].iter().all(|&p| p >= 0.0 && p <= l.locking_reel_max_m && p <= main)
}
