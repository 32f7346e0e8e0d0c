//! Colours: the paper's two mode colours, the figure palette and a small
//! viridis-like colour map.

use plotters::style::RGBColor;

/// Non-locking mode (the paper's blue).
pub(crate) const NOLOCK: RGBColor = RGBColor(31, 119, 180);
/// Locking mode (the paper's orange).
pub(crate) const LOCK: RGBColor = RGBColor(255, 127, 14);

/// Locking-mode cells in the scene figure (light orange).
pub(crate) const LOCK_CELL: RGBColor = RGBColor(253, 204, 150);
/// Non-locking cells in the scene figure (a lighter blue, opaque, so the
/// bodies drawn over it stay visible).
pub(crate) const NOLOCK_CELL: RGBColor = RGBColor(120, 170, 220);
/// Filled obstacles.
pub(crate) const OBSTACLE: RGBColor = RGBColor(90, 90, 90);
/// Background grid lines.
pub(crate) const GRID_LINE: RGBColor = RGBColor(225, 225, 225);

/// A title's second line.
pub(crate) const NOTE: RGBColor = RGBColor(80, 80, 80);

/// The locked segments of a planned body (dark orange).
pub(crate) const PLAN_LOCKED: RGBColor = RGBColor(214, 84, 0);
/// The free segment of a planned body (blue).
pub(crate) const PLAN_FREE: RGBColor = RGBColor(31, 100, 190);
/// The intermediate shapes of a plan (light grey).
pub(crate) const PLAN_STEP: RGBColor = RGBColor(185, 185, 185);
/// The target pose of a plan (dark green).
pub(crate) const PLAN_TARGET: RGBColor = RGBColor(0, 128, 64);

/// Body polylines: the first two match the modes (dark enough to show on the
/// cells), then more distinct colours.
pub(crate) const BODY: [RGBColor; 6] = [
    RGBColor(8, 48, 140),
    RGBColor(214, 84, 0),
    RGBColor(0, 128, 64),
    RGBColor(128, 0, 128),
    RGBColor(180, 0, 40),
    RGBColor(0, 0, 0),
];

/// Anchors of the colour map (viridis, sampled every 1/8).
const VIRIDIS: [(u8, u8, u8); 9] = [
    (68, 1, 84),
    (71, 44, 122),
    (59, 81, 139),
    (44, 113, 142),
    (33, 144, 141),
    (39, 173, 129),
    (92, 200, 99),
    (170, 220, 50),
    (253, 231, 37),
];

/// The colour map at `t` in [0, 1] (clamped; NaN gives the low end), by
/// linear interpolation between the anchors.
pub(crate) fn viridis(t: f64) -> RGBColor {
    let t = if t.is_nan() { 0.0 } else { t.clamp(0.0, 1.0) };
    let s = t * (VIRIDIS.len() - 1) as f64;
    let i = (s.floor() as usize).min(VIRIDIS.len() - 2);
    let f = s - i as f64;
    let (a, b) = (VIRIDIS[i], VIRIDIS[i + 1]);
    let mix = |p: u8, q: u8| (p as f64 + (q as f64 - p as f64) * f).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// Number of colour levels of the heat map (few enough that neighbouring
/// cells of similar value merge into one rectangle).
pub(crate) const LEVELS: u16 = 64;

/// The level (0 ..= LEVELS - 1) of `value` on the scale `[0, max]`.
pub(crate) fn level(value: f64, max: f64) -> u16 {
    let t = if value.is_nan() { 0.0 } else { (value / max).clamp(0.0, 1.0) };
    (t * (LEVELS - 1) as f64).round() as u16
}

/// The colour of a level.
pub(crate) fn level_colour(level: u16) -> RGBColor {
    viridis(level as f64 / (LEVELS - 1) as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn viridis_endpoints_and_clamping() {
        assert_eq!(viridis(0.0), RGBColor(68, 1, 84));
        assert_eq!(viridis(1.0), RGBColor(253, 231, 37));
        assert_eq!(viridis(0.5), RGBColor(33, 144, 141));
        assert_eq!(viridis(-3.0), viridis(0.0));
        assert_eq!(viridis(7.0), viridis(1.0));
        assert_eq!(viridis(f64::NAN), viridis(0.0));
        // Halfway between the first two anchors.
        assert_eq!(viridis(1.0 / 16.0), RGBColor(70, 23, 103));
    }

    #[test]
    fn levels_cover_the_scale() {
        assert_eq!(level(0.0, 360.0), 0);
        assert_eq!(level(360.0, 360.0), LEVELS - 1);
        assert_eq!(level(1000.0, 360.0), LEVELS - 1);
        assert_eq!(level(-5.0, 360.0), 0);
        assert_eq!(level_colour(0), viridis(0.0));
        assert_eq!(level_colour(LEVELS - 1), viridis(1.0));
    }
}
