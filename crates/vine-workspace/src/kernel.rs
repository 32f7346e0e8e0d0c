//! The hot loop: tips of one fraction's arcs from one start pose, binned to
//! flat (cell, heading bin) bit indices.
//!
//! Indices are computed with floating-point operations only (floors of
//! values below 2^53 are exact, so cell and bin arithmetic in f64 is exact);
//! the loop has no branches and the compiler vectorises it. The operations
//! are the same, in the same order, as `Pose::transform_point_sc`,
//! `Pose::compose` and [`crate::grid::Binner`], so the counts are identical
//! to the reference loop's (the tests check). On x86-64 the loop is compiled
//! three times (AVX-512, AVX2, baseline) and the widest the CPU supports is
//! chosen at run time; IEEE arithmetic gives the same bits at every width
//! (no fused multiply-add is formed).

use vine_model::math::{BIN_EPSILON, Pose};

use crate::poseset::PoseSet;

/// Samples per chunk of the free-space path.
const CHUNK: usize = 256;

/// Rows of the arc tables are padded to a multiple of this (with finite
/// values), so the vector loop never runs a scalar tail: computing a few
/// unused lanes is cheaper.
pub const LANES: usize = 8;

/// `n` rounded up to a whole number of vector lanes.
#[inline(always)]
pub fn padded(n: usize) -> usize {
    n.div_ceil(LANES) * LANES
}

/// The binning constants a kernel needs, as f64.
#[derive(Clone, Copy, Debug)]
pub struct KernelBins {
    /// 1 / h.
    pub inv_h: f64,
    /// 1 / delta (per degree).
    pub inv_delta: f64,
    /// Bins per turn.
    pub nb: f64,
    /// nb / 2.
    pub half: f64,
    /// First column of the window.
    pub ix0: f64,
    /// First row of the window.
    pub iy0: f64,
    /// Columns.
    pub nx: f64,
    /// Rows.
    pub ny: f64,
    /// The trash bit index (window bits), given to samples outside.
    pub trash: f64,
}

/// Where samples go: the start pose (robot frame), its heading's sin and
/// cos, the base pose (world) with its sin and cos, and an optional region
/// box (x_min, x_max, y_min, y_max), tested strictly, outside which a tip
/// gets no index.
#[derive(Clone, Copy, Debug)]
pub struct KernelPose {
    /// Start of the arcs (robot frame).
    pub start: Pose,
    /// sin(start.phi).
    pub s: f64,
    /// cos(start.phi).
    pub c: f64,
    /// Base pose in the world; `None` when it is the identity.
    pub base: Option<(Pose, f64, f64)>,
    /// Region box; `None` for no region test.
    pub region: Option<[f64; 4]>,
}

/// The flat bit index of sample `i`, or `k.trash` outside the window or
/// region.
#[inline(always)]
fn index_of<const BASE: bool, const REGION: bool>(k: &KernelBins, at: &KernelPose, px: f64, py: f64, th: f64) -> i64 {
    const RAD2DEG: f64 = 180.0 / core::f64::consts::PI;
    let (s, c) = (at.s, at.c);
    // Pose::transform_point_sc: position + rotate_cw(s, c, local).
    let mut x = at.start.x + (c * px + s * py);
    let mut y = at.start.y + (c * py - s * px);
    let mut phi = at.start.phi + th;
    if BASE {
        let (b, bs, bc) = at.base.unwrap_or((Pose::BASE, 0.0, 1.0));
        let (lx, ly) = (x, y);
        x = b.x + (bc * lx + bs * ly);
        y = b.y + (bc * ly - bs * lx);
        // Pose::compose adds b.phi + phi; addition commutes exactly.
        phi += b.phi;
    }
    let fx = (x * k.inv_h + BIN_EPSILON).floor() - k.ix0;
    let fy = (y * k.inv_h + BIN_EPSILON).floor() - k.iy0;
    let deg = phi * RAD2DEG;
    let wrapped = deg - 360.0 * ((deg + 180.0) * (1.0 / 360.0)).floor();
    let mut fb = (wrapped * k.inv_delta + BIN_EPSILON).floor() + k.half;
    fb = if fb >= k.nb { fb - k.nb } else { fb };
    fb = if fb < 0.0 { fb + k.nb } else { fb };
    let mut ok = fx >= 0.0 && fx < k.nx && fy >= 0.0 && fy < k.ny;
    if REGION {
        let [x0, x1, y0, y1] =
            at.region.unwrap_or([f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY]);
        ok &= x > x0 && x < x1 && y > y0 && y < y1;
    }
    // PoseSet::index: column-major cells, bins within a cell.
    let bit = (fx * k.ny + fy) * k.nb + fb;
    let v = if ok { bit } else { k.trash };
    // SAFETY: v is a bit index of the window or the trash bit, an integer below 2^34
    // (`Problem::new` bounds the window); never NaN or out of range. The
    // unchecked conversion is what vectorises.
    unsafe { v.to_int_unchecked::<i64>() }
}

#[inline(always)]
fn fill<const BASE: bool, const REGION: bool>(
    k: &KernelBins,
    at: &KernelPose,
    px: &[f64],
    py: &[f64],
    th: &[f64],
    out: &mut [i64],
) {
    let n = out.len().min(px.len()).min(py.len()).min(th.len());
    for i in 0..n {
        out[i] = index_of::<BASE, REGION>(k, at, px[i], py[i], th[i]);
    }
}

#[inline(always)]
fn fill_any(k: &KernelBins, at: &KernelPose, px: &[f64], py: &[f64], th: &[f64], out: &mut [i64]) {
    match (at.base.is_some(), at.region.is_some()) {
        (false, false) => fill::<false, false>(k, at, px, py, th, out),
        (false, true) => fill::<false, true>(k, at, px, py, th, out),
        (true, false) => fill::<true, false>(k, at, px, py, th, out),
        (true, true) => fill::<true, true>(k, at, px, py, th, out),
    }
}

#[inline(always)]
fn into_set(set: &mut PoseSet, k: &KernelBins, at: &KernelPose, px: &[f64], py: &[f64], th: &[f64], n: usize) {
    let mut idx = [0i64; CHUNK];
    let mut from = 0;
    while from < n {
        let len = (n - from).min(CHUNK);
        let wide = padded(len).min(px.len() - from);
        let r = from..from + wide;
        fill_any(k, at, &px[r.clone()], &py[r.clone()], &th[r], &mut idx[..wide]);
        for &bit in &idx[..len] {
            // SAFETY: `index_of` gives a bit of the window or the trash bit,
            // so bit <= set.len_bits().
            unsafe { set.set_unchecked(bit as usize) };
        }
        from += len;
    }
}

macro_rules! variants {
    ($feat:literal, $fill:ident, $into:ident) => {
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = $feat)]
        fn $fill(k: &KernelBins, at: &KernelPose, px: &[f64], py: &[f64], th: &[f64], out: &mut [i64]) {
            fill_any(k, at, px, py, th, out)
        }
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = $feat)]
        fn $into(set: &mut PoseSet, k: &KernelBins, at: &KernelPose, px: &[f64], py: &[f64], th: &[f64], n: usize) {
            into_set(set, k, at, px, py, th, n)
        }
    };
}

variants!("avx512f,avx512dq,avx512vl,avx2,bmi2", fill_avx512, into_avx512);
variants!("avx2,bmi2", fill_avx2, into_avx2);

/// The widest instruction set this CPU offers.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Isa {
    /// AVX-512 (F, DQ, VL).
    Avx512,
    /// AVX2.
    Avx2,
    /// Baseline.
    Baseline,
}

impl Isa {
    /// Detect (cached by the standard library).
    pub fn detect() -> Isa {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f")
                && std::arch::is_x86_feature_detected!("avx512dq")
                && std::arch::is_x86_feature_detected!("avx512vl")
            {
                return Isa::Avx512;
            }
            if std::arch::is_x86_feature_detected!("avx2") {
                return Isa::Avx2;
            }
        }
        Isa::Baseline
    }
}

/// Set the bits of the first `n` tips of arcs with local end points
/// (px, py) and bends th grown from `at` (which must have no region box); a
/// tip outside the window sets the trash bit (see
/// [`PoseSet::trash_hits`]). The slices may be longer than `n` (padded
/// rows): up to [`padded`]`(n)` entries are computed, `n` are used.
#[inline]
#[allow(clippy::too_many_arguments)]
pub fn tips_into_set(
    isa: Isa,
    set: &mut PoseSet,
    k: &KernelBins,
    at: &KernelPose,
    px: &[f64],
    py: &[f64],
    th: &[f64],
    n: usize,
) {
    match isa {
        // SAFETY: `Isa::Avx512` comes only from `detect` on a CPU with these
        // features.
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512 => unsafe { into_avx512(set, k, at, px, py, th, n) },
        // SAFETY: as above, for AVX2.
        #[cfg(target_arch = "x86_64")]
        Isa::Avx2 => unsafe { into_avx2(set, k, at, px, py, th, n) },
        _ => into_set(set, k, at, px, py, th, n),
    }
}

/// Write the bit index of each tip (or the trash bit, outside the window or
/// region box) to `out` (as many as the shortest slice holds).
#[inline]
pub fn tip_indices(isa: Isa, k: &KernelBins, at: &KernelPose, px: &[f64], py: &[f64], th: &[f64], out: &mut [i64]) {
    match isa {
        // SAFETY: see `tips_into_set`.
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512 => unsafe { fill_avx512(k, at, px, py, th, out) },
        // SAFETY: see `tips_into_set`.
        #[cfg(target_arch = "x86_64")]
        Isa::Avx2 => unsafe { fill_avx2(k, at, px, py, th, out) },
        _ => fill_any(k, at, px, py, th, out),
    }
}
