//! The hot loop: tips of one fraction's arcs from one start pose, binned to
//! flat (cell, heading bin) bit indices.
//!
//! Indices are computed with floating-point operations only (floors of
//! values below 2^53 are exact, so cell and bin arithmetic in f64 is exact);
//! the loop has no branches and the compiler vectorises it. The operations
//! are the same, in the same order, as `Pose::transform_point_sc`,
//! `Pose::compose` and [`crate::grid::Binner`] (only the heading bin's final
//! wrap by nb is a floor and a multiply-add where `Binner` compares, on
//! integers exactly), so the counts are identical to the reference loop's
//! (the tests check, and one checks the bins against `Binner` at every bin
//! edge). On x86-64 the loop is compiled three times (AVX-512, AVX2,
//! baseline) and the widest the CPU supports is chosen at run time; IEEE
//! arithmetic gives the same bits at every width (each fused multiply-add
//! formed has an exact product, so it rounds as the separate operations).

use vine_model::math::{BIN_EPSILON, Pose};

use crate::poseset::{CellWindow, PoseSet};

/// Rows of the arc tables are padded to a multiple of this (with finite
/// values), so the vector loop never runs a scalar tail: computing a few
/// unused lanes is cheaper.
pub const LANES: usize = 8;

/// `n` rounded up to a whole number of vector lanes.
#[inline(always)]
pub fn padded(n: usize) -> usize {
    n.div_ceil(LANES) * LANES
}

/// The binning constants a kernel needs, as f64, for one window of cells.
///
/// Built only by [`KernelBins::new`], which checks that every index the
/// kernel can produce is an integer below 2^52 (so f64 arithmetic on it is
/// exact and adding 2^52 leaves the integer as the mantissa bits). With that, the
/// kernel's own range test (column, row and heading bin all inside) makes
/// every index it returns either a bit of the window or the trash bit
/// [`KernelBins::trash`]: the invariant behind every unchecked bit write.
#[derive(Clone, Copy, Debug)]
pub struct KernelBins {
    inv_h: f64,
    inv_delta: f64,
    nb: f64,
    /// 1 / (nb - 1/2), the bins' wrap (see `index_of`).
    inv_wrap: f64,
    half: f64,
    ix0: f64,
    iy0: f64,
    nx: f64,
    ny: f64,
    trash: f64,
}

/// Largest window (bits) a kernel indexes: f64 integers are exact below 2^53.
pub const MAX_KERNEL_BITS: u64 = 1 << 52;

impl KernelBins {
    /// The constants for cell size `h` (m, finite, > 0), heading bins of
    /// `delta_deg` (deg, dividing 360 into `nb` bins) and `window`; `None`
    /// when the window's bits or its corner indices reach 2^52.
    pub fn new(h: f64, delta_deg: f64, nb: usize, window: CellWindow) -> Option<Self> {
        let bits = (window.nx as u128) * (window.ny as u128) * (nb as u128);
        let corner_ok = |i: i64| i.unsigned_abs() < MAX_KERNEL_BITS;
        if !(h.is_finite() && h > 0.0 && delta_deg.is_finite() && delta_deg > 0.0 && nb > 0)
            || bits >= MAX_KERNEL_BITS as u128
            || !corner_ok(window.ix0)
            || !corner_ok(window.iy0)
        {
            return None;
        }
        Some(KernelBins {
            inv_h: 1.0 / h,
            inv_delta: 1.0 / delta_deg,
            nb: nb as f64,
            // (One bin: every bin is 0, fb - floor(fb) for fb in {-1, 0, 1}.)
            inv_wrap: if nb == 1 { 1.0 } else { 1.0 / (nb as f64 - 0.5) },
            half: (nb / 2) as f64,
            ix0: window.ix0 as f64,
            iy0: window.iy0 as f64,
            nx: window.nx as f64,
            ny: window.ny as f64,
            trash: bits as f64,
        })
    }

    /// The trash index: the number of bits of the window. Tips outside the
    /// window (or the region box) get it.
    #[inline(always)]
    pub fn trash(&self) -> usize {
        self.trash as usize
    }

    /// Whether these constants index `set` (same window and bins), so that
    /// every kernel index is at most `set.len_bits()`.
    #[inline]
    pub fn indexes(&self, set: &PoseSet) -> bool {
        let w = set.window;
        self.trash() == set.len_bits()
            && self.nx == w.nx as f64
            && self.ny == w.ny as f64
            && self.ix0 == w.ix0 as f64
            && self.iy0 == w.iy0 as f64
            && self.nb == set.nb as f64
    }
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
fn index_of<const BASE: bool, const REGION: bool, const FMA: bool>(
    k: &KernelBins,
    at: &KernelPose,
    px: f64,
    py: f64,
    th: f64,
) -> i64 {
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
    let turns = ((deg + 180.0) * (1.0 / 360.0)).floor();
    // deg - 360 turns: 360 turns is exact, so a fused form rounds the same.
    let wrapped = if FMA { (-360.0f64).mul_add(turns, deg) } else { deg - 360.0 * turns };
    let fb = (wrapped * k.inv_delta + BIN_EPSILON).floor() + k.half;
    // The wrap leaves headings in [-180, 180] up to rounding, so the bin is
    // in [-1, nb] and one correction by nb puts it in range, as `Binner`
    // makes it. The correction's count floor(fb / (nb - 1/2)) is -1 from
    // -(nb - 1) to -1, 0 up to nb - 1 and 1 from nb to 2 nb - 2, each a
    // margin of 1 / (2 nb) from the next integer, far above the product's
    // rounding, and nb times it is exact: three operations, no compare. For
    // a heading so large that the wrap has no precision left (or NaN) the
    // bin may stay out of range, and the test below sends the tip to the
    // trash bit rather than into a neighbouring cell.
    let turns_b = (fb * k.inv_wrap).floor();
    let fb = if FMA { (-k.nb).mul_add(turns_b, fb) } else { fb - k.nb * turns_b };
    let mut ok = fx >= 0.0 && fx < k.nx && fy >= 0.0 && fy < k.ny && fb >= 0.0 && fb < k.nb;
    if REGION {
        let [x0, x1, y0, y1] =
            at.region.unwrap_or([f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY]);
        ok &= x > x0 && x < x1 && y > y0 && y < y1;
    }
    // PoseSet::index: column-major cells, bins within a cell; integer
    // arithmetic below 2^53, exact fused or not.
    let bit = if FMA { fx.mul_add(k.ny, fy).mul_add(k.nb, fb) } else { (fx * k.ny + fy) * k.nb + fb };
    let v = if ok { bit } else { k.trash };
    // When `ok`, fx, fy and fb are integers inside the window and its bins,
    // so `bit` is an integer below `trash`; otherwise v is `trash`, and
    // `KernelBins::new` checked trash < 2^52. An integer 0 <= v < 2^52 plus
    // 2^52 is exact and has v as its mantissa bits: the integer comes out
    // with an addition and a mask, which vectorise, where AVX2 has no
    // packed float-to-integer conversion (it took a scalar conversion and
    // two shuffles per lane, a third of the loop).
    const TWO_52: f64 = (1u64 << 52) as f64;
    ((v + TWO_52).to_bits() & ((1u64 << 52) - 1)) as i64
}

#[inline(always)]
fn fill<const BASE: bool, const REGION: bool, const FMA: bool>(
    k: &KernelBins,
    at: &KernelPose,
    px: &[f64],
    py: &[f64],
    th: &[f64],
    out: &mut [i64],
) {
    let n = out.len().min(px.len()).min(py.len()).min(th.len());
    for i in 0..n {
        out[i] = index_of::<BASE, REGION, FMA>(k, at, px[i], py[i], th[i]);
    }
}

#[inline(always)]
fn fill_any<const FMA: bool>(k: &KernelBins, at: &KernelPose, px: &[f64], py: &[f64], th: &[f64], out: &mut [i64]) {
    match (at.base.is_some(), at.region.is_some()) {
        (false, false) => fill::<false, false, FMA>(k, at, px, py, th, out),
        (false, true) => fill::<false, true, FMA>(k, at, px, py, th, out),
        (true, false) => fill::<true, false, FMA>(k, at, px, py, th, out),
        (true, true) => fill::<true, true, FMA>(k, at, px, py, th, out),
    }
}

#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn into_set<const FMA: bool>(
    set: &mut PoseSet,
    k: &KernelBins,
    at: &KernelPose,
    px: &[f64],
    py: &[f64],
    th: &[f64],
    n: usize,
    idx: &mut [i64],
) {
    let mut from = 0;
    while from < n {
        let len = (n - from).min(idx.len() - LANES + 1).max(1);
        let wide = padded(len).min(px.len() - from).min(idx.len());
        let r = from..from + wide;
        fill_any::<FMA>(k, at, &px[r.clone()], &py[r.clone()], &th[r], &mut idx[..wide]);
        for &bit in &idx[..len] {
            // SAFETY: `index_of` gives a bit of the window or the trash bit
            // (see `KernelBins`), and `tips_into_set` checked that `k`
            // indexes `set`, so bit <= set.len_bits().
            unsafe { set.set_unchecked(bit as usize) };
        }
        from += len;
    }
}

macro_rules! variants {
    ($feat:literal, $fma:literal, $fill:ident, $into:ident) => {
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = $feat)]
        fn $fill(k: &KernelBins, at: &KernelPose, px: &[f64], py: &[f64], th: &[f64], out: &mut [i64]) {
            fill_any::<$fma>(k, at, px, py, th, out)
        }
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = $feat)]
        #[allow(clippy::too_many_arguments)]
        fn $into(
            set: &mut PoseSet,
            k: &KernelBins,
            at: &KernelPose,
            px: &[f64],
            py: &[f64],
            th: &[f64],
            n: usize,
            idx: &mut [i64],
        ) {
            into_set::<$fma>(set, k, at, px, py, th, n, idx)
        }
    };
}

variants!("avx512f,avx512dq,avx512vl,avx2,fma,bmi2", true, fill_avx512, into_avx512);
variants!("avx2,fma,bmi2", true, fill_avx2, into_avx2);

/// The widest instruction set this CPU offers.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Isa {
    /// AVX-512 (F, DQ, VL) with FMA.
    Avx512,
    /// AVX2 with FMA.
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
                && std::arch::is_x86_feature_detected!("fma")
            {
                return Isa::Avx512;
            }
            if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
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
/// rows): up to [`padded`]`(n)` entries are computed, `n` are used. `idx`
/// is scratch of at least [`LANES`] entries (reused by the caller, so no
/// buffer is cleared per call).
///
/// # Panics
/// If `k` does not index `set` ([`KernelBins::indexes`]): the one check that
/// keeps the unchecked bit writes inside the set.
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
    idx: &mut [i64],
) {
    assert!(k.indexes(set), "kernel constants do not index this pose set");
    match isa {
        // SAFETY: `Isa::Avx512` comes only from `detect` on a CPU with these
        // features.
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512 => unsafe { into_avx512(set, k, at, px, py, th, n, idx) },
        // SAFETY: as above, for AVX2.
        #[cfg(target_arch = "x86_64")]
        Isa::Avx2 => unsafe { into_avx2(set, k, at, px, py, th, n, idx) },
        _ => into_set::<false>(set, k, at, px, py, th, n, idx),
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
        _ => fill_any::<false>(k, at, px, py, th, out),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The kernel's heading bin is `Binner::bin` for every heading a robot
    /// reaches, at every bin width, at and around the bins' edges and the
    /// wrap at 180 deg (one tip in a one-cell window: its index is its bin).
    #[test]
    fn heading_bins_equal_the_binner() {
        let mut rnd = vine_model::math::xorshift_unit(0x0b1e_55ed);
        for delta in [180.0, 120.0, 90.0, 60.0, 45.0, 10.0, 5.0, 2.0, 1.0, 0.5] {
            let binner = crate::grid::Binner::new(0.01, delta);
            let nb = binner.nb as usize;
            let k = KernelBins::new(0.01, delta, nb, CellWindow { ix0: 0, iy0: 0, nx: 1, ny: 1 }).unwrap();
            let mut headings = vec![];
            for e in -(2 * nb as i64)..=(2 * nb as i64) {
                let at = (e as f64 * delta).to_radians();
                headings.extend([at, at.next_up(), at.next_down(), at + 1e-12, at - 1e-12]);
            }
            headings.extend((0..4000).map(|i| (rnd() * 2.0 - 1.0) * if i % 2 == 0 { 20.0 } else { 1e6 }));
            let th: Vec<f64> = headings.iter().map(|&h| h - 0.25).collect();
            let n = padded(th.len());
            let (px, py) = (vec![0.0; n], vec![0.0; n]);
            let mut th = th;
            th.resize(n, 0.0);
            let at = KernelPose {
                start: Pose::new(0.005, 0.005, 0.25),
                s: 0.25f64.sin(),
                c: 0.25f64.cos(),
                base: None,
                region: None,
            };
            for isa in [Isa::detect(), Isa::Baseline] {
                let mut got = vec![0i64; n];
                tip_indices(isa, &k, &at, &px, &py, &th, &mut got);
                for (i, &h) in headings.iter().enumerate() {
                    let want = binner.bin(0.25 + th[i]);
                    assert_eq!(got[i], want, "{isa:?} delta {delta} heading {h}");
                }
            }
        }
    }

    /// Every instruction set this CPU has gives the same indices as the
    /// baseline, for random poses and arcs (including headings that wrap).
    #[test]
    fn instruction_sets_agree() {
        let k = KernelBins::new(0.005, 5.0, 72, CellWindow { ix0: -130, iy0: -130, nx: 264, ny: 264 }).unwrap();
        let mut rnd = vine_model::math::xorshift_unit(0x9e3779b97f4a7c15);
        let have = Isa::detect();
        let isas: Vec<Isa> = match have {
            Isa::Avx512 => vec![Isa::Avx512, Isa::Avx2, Isa::Baseline],
            Isa::Avx2 => vec![Isa::Avx2, Isa::Baseline],
            Isa::Baseline => vec![Isa::Baseline],
        };
        for round in 0..200 {
            let n = 1 + (rnd() * 130.0) as usize;
            let px: Vec<f64> = (0..n + LANES).map(|_| rnd() * 0.6 - 0.3).collect();
            let py: Vec<f64> = (0..n + LANES).map(|_| rnd() * 0.6 - 0.3).collect();
            // Headings up to 1e6 rad in some rounds (the most a plausible
            // robot reaches): the ISAs still agree there.
            let big = if round % 5 == 4 { 1e6 } else { 10.0 };
            let th: Vec<f64> = (0..n + LANES).map(|_| (rnd() * 2.0 - 1.0) * big).collect();
            let phi = rnd() * 20.0 - 10.0;
            let base = (round % 3 == 0).then_some((Pose::new(0.01, -0.02, 0.3), 0.3f64.sin(), 0.3f64.cos()));
            let region = (round % 2 == 0).then_some([-0.2, f64::INFINITY, f64::NEG_INFINITY, 0.25]);
            let at = KernelPose {
                start: Pose::new(rnd() * 0.2, rnd() * 0.2, phi),
                s: phi.sin(),
                c: phi.cos(),
                base,
                region,
            };
            let mut want = vec![0i64; padded(n)];
            tip_indices(Isa::Baseline, &k, &at, &px, &py, &th, &mut want);
            for &isa in &isas {
                let mut got = vec![0i64; padded(n)];
                tip_indices(isa, &k, &at, &px, &py, &th, &mut got);
                assert_eq!(&got[..n], &want[..n], "{isa:?} round {round}");
            }
            // Absurd headings (the wrap has no precision left), NaN and
            // infinities: every ISA still gives a bit of the window or the
            // trash bit, never an index past the set.
            let wild = [1e23, -1e23, 1e300, f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 3e15];
            let th: Vec<f64> = (0..n + LANES).map(|i| wild[i % wild.len()] * (1.0 + rnd())).collect();
            for &isa in &isas {
                let mut got = vec![0i64; padded(n)];
                tip_indices(isa, &k, &at, &px, &py, &th, &mut got);
                for &b in &got[..n] {
                    assert!(b >= 0 && b as usize <= k.trash(), "{isa:?}: index {b} outside 0..={}", k.trash());
                }
            }
        }
    }
}
