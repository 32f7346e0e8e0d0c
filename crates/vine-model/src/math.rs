//! Planar math types and the few numeric primitives every layer shares.
//!
//! vine defines its own 2D types instead of borrowing a general linear-algebra
//! crate because the robot's heading convention is unusual (measured from +y,
//! positive toward +x, i.e. clockwise), and because every engine that must
//! reproduce a count exactly (the fast workspace engine, the slow reference
//! loop, the planner) has to perform *the same floating-point operations in the
//! same order*. Keeping those operations here, in one place, is what makes the
//! engines agree bit for bit.
//!
//! All trigonometry goes through [`libm`], so results are identical on the
//! host, in the browser (wasm) and on the microcontroller.

/// A point (or vector) in the plane, metres.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Point2 {
    /// x, metres (to the right of the base).
    pub x: f64,
    /// y, metres (the initial growth direction).
    pub y: f64,
}

impl Point2 {
    /// The origin.
    pub const ORIGIN: Point2 = Point2 { x: 0.0, y: 0.0 };

    /// A point from its coordinates.
    #[inline]
    pub const fn new(x: f64, y: f64) -> Self {
        Point2 { x, y }
    }

    /// Euclidean distance to `other`.
    #[inline]
    pub fn distance(self, other: Point2) -> f64 {
        libm::hypot(self.x - other.x, self.y - other.y)
    }

    /// Squared Euclidean distance to `other`.
    #[inline]
    pub fn distance_squared(self, other: Point2) -> f64 {
        let dx = self.x - other.x;
        let dy = self.y - other.y;
        dx * dx + dy * dy
    }
}

/// A planar pose: a position and a heading `phi`.
///
/// `phi` is the angle of the local +y axis (the direction of growth) from the
/// parent frame's +y axis, positive toward +x (docs/MODEL.md section 1). In the base
/// frame it is the robot's approach angle.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Pose {
    /// x, metres.
    pub x: f64,
    /// y, metres.
    pub y: f64,
    /// Heading, radians from +y toward +x (not wrapped).
    pub phi: f64,
}

impl Pose {
    /// The base pose: origin, heading along +y.
    pub const BASE: Pose = Pose { x: 0.0, y: 0.0, phi: 0.0 };

    /// A pose from position (m) and heading (rad).
    #[inline]
    pub const fn new(x: f64, y: f64, phi: f64) -> Self {
        Pose { x, y, phi }
    }

    /// The position part.
    #[inline]
    pub const fn position(&self) -> Point2 {
        Point2 { x: self.x, y: self.y }
    }

    /// The point `local`, given in this pose's frame, in the parent frame:
    /// `position + Rcw(phi) * local`.
    ///
    /// ```
    /// use vine_model::math::{Point2, Pose};
    /// let p = Pose::new(1.0, 0.0, core::f64::consts::FRAC_PI_2)
    ///     .transform_point(Point2::new(0.0, 2.0));
    /// assert!((p.x - 3.0).abs() < 1e-12 && p.y.abs() < 1e-12);
    /// ```
    #[inline]
    pub fn transform_point(&self, local: Point2) -> Point2 {
        let (s, c) = sin_cos(self.phi);
        self.transform_point_sc(s, c, local)
    }

    /// [`transform_point`](Self::transform_point) with `sin(phi)`, `cos(phi)`
    /// already computed. Hot loops tabulate the trig once and call this; the
    /// result is bit-identical to `transform_point`.
    #[inline(always)]
    pub fn transform_point_sc(&self, s: f64, c: f64, local: Point2) -> Point2 {
        let r = rotate_cw(s, c, local);
        Point2 { x: self.x + r.x, y: self.y + r.y }
    }

    /// The pose `local` (given in this pose's frame) in the parent frame.
    #[inline]
    pub fn compose(&self, local: Pose) -> Pose {
        let p = self.transform_point(local.position());
        Pose { x: p.x, y: p.y, phi: self.phi + local.phi }
    }

    /// The inverse transform: a parent-frame point in this pose's frame.
    #[inline]
    pub fn inverse_transform_point(&self, world: Point2) -> Point2 {
        let (s, c) = sin_cos(self.phi);
        let dx = world.x - self.x;
        let dy = world.y - self.y;
        // Rcw(phi)^T = Rcw(-phi).
        Point2 { x: c * dx - s * dy, y: s * dx + c * dy }
    }
}

/// Clockwise rotation `Rcw(a) v = [[cos a, sin a], [-sin a, cos a]] v` with
/// `s = sin a`, `c = cos a` (docs/MODEL.md section 3).
#[inline(always)]
pub fn rotate_cw(s: f64, c: f64, v: Point2) -> Point2 {
    Point2 { x: c * v.x + s * v.y, y: c * v.y - s * v.x }
}

/// `(sin a, cos a)` through libm, identical on every target.
#[inline]
pub fn sin_cos(a: f64) -> (f64, f64) {
    libm::sincos(a)
}

/// Uniform numbers in [0, 1) from a xorshift generator started at `seed`
/// (not 0): the same sequence on every machine, for seeded scenes and
/// tests.
pub fn xorshift_unit(mut seed: u64) -> impl FnMut() -> f64 {
    move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// `floor(v)` as an integer, exact for |v| < 2^62, without a libm call.
///
/// Baseline x86-64 has no rounding instruction, so `f64::floor` there is a
/// function call; truncation plus a correction is two instructions and gives
/// exactly the same integer. NaN maps to 0 and out-of-range values saturate;
/// callers bound their inputs.
#[inline(always)]
pub fn floor_to_i64(v: f64) -> i64 {
    let t = v as i64;
    t - ((v < t as f64) as i64)
}

/// `ceil(v)` as an integer, exact for |v| < 2^62, without a libm call
/// (as [`floor_to_i64`]: NaN maps to 0, out-of-range values saturate).
#[inline(always)]
pub fn ceil_to_i64(v: f64) -> i64 {
    let t = v as i64;
    t + ((v > t as f64) as i64)
}

/// The docs/MODEL.md section 7 binning rule: `floor(v + 1e-10)`, so that a value
/// lying on a bin edge in exact arithmetic lands where exact arithmetic puts
/// it despite rounding.
#[inline(always)]
pub fn bin_floor(v: f64) -> i64 {
    floor_to_i64(v + BIN_EPSILON)
}

/// The tolerance of [`bin_floor`].
pub const BIN_EPSILON: f64 = 1e-10;

/// Wrap an angle in degrees into `[-180, 180)`.
///
/// ```
/// assert_eq!(vine_model::math::wrap_degrees(190.0), -170.0);
/// assert_eq!(vine_model::math::wrap_degrees(-180.0), -180.0);
/// ```
#[inline(always)]
pub fn wrap_degrees(deg: f64) -> f64 {
    deg - 360.0 * floor_to_i64((deg + 180.0) * (1.0 / 360.0)) as f64
}

/// Wrap an angle in radians into `[-pi, pi)`.
#[inline]
pub fn wrap_radians(rad: f64) -> f64 {
    use core::f64::consts::PI;
    rad - 2.0 * PI * libm::floor((rad + PI) / (2.0 * PI))
}

/// Degrees to radians.
#[inline(always)]
pub fn deg(v: f64) -> f64 {
    v * (core::f64::consts::PI / 180.0)
}

/// Radians to degrees.
#[inline(always)]
pub fn to_deg(rad: f64) -> f64 {
    rad * (180.0 / core::f64::consts::PI)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn floor_and_ceil_match_libm() {
        let mut rnd = xorshift_unit(0x1234_5678);
        let random = (0..10_000).map(|i| (rnd() - 0.5) * [1.0, 10.0, 1e6, 1e15][i % 4]);
        let edges = [-2.5, -2.0, -1e-300, -0.0, 0.0, 1e-300, 0.3, 1.0, 7.999999, 8.0, 1e12, -1e12, 4.5e15, -4.5e15];
        for v in edges.into_iter().chain(random) {
            assert_eq!(floor_to_i64(v), libm::floor(v) as i64, "{v}");
            assert_eq!(ceil_to_i64(v), libm::ceil(v) as i64, "{v}");
        }
    }

    #[test]
    fn compose_then_inverse_round_trips() {
        let pose = Pose::new(0.3, -0.2, 1.1);
        let p = Point2::new(0.05, 0.4);
        let back = pose.inverse_transform_point(pose.transform_point(p));
        assert!(back.distance(p) < 1e-15);
    }

    #[test]
    fn sine_is_exactly_odd_and_cosine_exactly_even() {
        // The workspace engine's mirror path relies on it (mirror images
        // get bit-identical distances).
        let mut rnd = xorshift_unit(0x2545_f491_4f6c_dd1d);
        for i in 0..200_000 {
            let u = rnd();
            let a = if i % 2 == 0 { 8.0 * (u - 0.5) } else { 1e-6 * u };
            let (s, c) = sin_cos(a);
            let (sn, cn) = sin_cos(-a);
            assert_eq!((sn.to_bits(), cn.to_bits()), ((-s).to_bits(), c.to_bits()), "{a}");
        }
    }

    #[test]
    fn wrap_is_half_open() {
        assert_eq!(wrap_degrees(180.0), -180.0);
        assert_eq!(wrap_degrees(540.0), -180.0);
        assert!((wrap_degrees(-190.0) - 170.0).abs() < 1e-12);
        assert!((wrap_radians(3.5) - (3.5 - 2.0 * core::f64::consts::PI)).abs() < 1e-15);
    }
}
