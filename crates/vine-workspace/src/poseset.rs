//! The set of reached (cell, heading bin) pairs, as a bitset over a bounded
//! window of cells, and the metrics docs/MODEL.md section 7 defines over it.

use serde::Serialize;

/// A window of cells [ix0, ix0 + nx) x [iy0, iy0 + ny).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct CellWindow {
    /// First column index.
    pub ix0: i64,
    /// First row index.
    pub iy0: i64,
    /// Columns.
    pub nx: usize,
    /// Rows.
    pub ny: usize,
}

/// Sets of at least this many bytes are backed by huge pages.
const HUGE_FROM: usize = 4 << 20;

/// Sets of at least this many words (1 MiB) are counted by every thread
/// when a run is parallel; below it the count takes less than a few hundred
/// microseconds, and waking the threads would eat much of the gain.
const PARALLEL_FROM_WORDS: usize = 1 << 17;

/// Words per task of a parallel count (256 KiB).
const CHUNK_WORDS: usize = 1 << 15;

/// Reached (cell, heading bin) pairs: one bit each.
#[derive(Clone, Debug, PartialEq)]
pub struct PoseSet {
    /// The cells covered.
    pub window: CellWindow,
    /// Heading bins per cell.
    pub nb: usize,
    words: Vec<u64>,
}

impl PoseSet {
    /// An empty set over `window` with `nb` bins per cell.
    pub fn new(window: CellWindow, nb: usize) -> Self {
        let bits = window.nx * window.ny * nb;
        // One spare word past the last bit: the "trash" bit `len_bits()`
        // takes writes of samples that fall outside, so the hot loop needs no
        // branch; `trash_hits` reports them.
        let words = vec![0; bits / 64 + 2];
        // A set of several MiB (cells under 2 mm) is written at random:
        // huge pages keep its TLB misses down.
        if words.len() * 8 >= HUGE_FROM {
            crate::pages::huge(&words);
        }
        PoseSet { window, nb, words }
    }

    /// Bytes held.
    pub fn bytes(&self) -> usize {
        self.words.len() * 8
    }

    /// The flat bit index of (ix, iy, bin), or `None` outside the window.
    #[inline(always)]
    pub fn index(&self, ix: i64, iy: i64, bin: i64) -> Option<usize> {
        let cx = ix.wrapping_sub(self.window.ix0) as u64;
        let cy = iy.wrapping_sub(self.window.iy0) as u64;
        if cx >= self.window.nx as u64 || cy >= self.window.ny as u64 {
            return None;
        }
        Some(self.slot(cx as usize, cy as usize) * self.nb + bin as usize)
    }

    /// The storage slot of window cell (cx, cy): column-major. (Tiled and
    /// bin-major layouts were measured; neither had fewer cache misses.)
    #[inline(always)]
    pub fn slot(&self, cx: usize, cy: usize) -> usize {
        cx * self.window.ny + cy
    }

    /// The window cell (cx, cy) of a storage slot.
    #[inline]
    pub fn unslot(&self, slot: usize) -> (usize, usize) {
        (slot / self.window.ny, slot % self.window.ny)
    }

    /// Set one bit by flat index.
    #[inline(always)]
    pub fn set(&mut self, bit: usize) {
        self.words[bit >> 6] |= 1u64 << (bit & 63);
    }

    /// Number of bits (cells x bins).
    #[inline(always)]
    pub fn len_bits(&self) -> usize {
        self.window.nx * self.window.ny * self.nb
    }

    /// Whether any write went to the trash bit (a sample outside the window).
    pub fn trash_hits(&self) -> bool {
        let t = self.len_bits();
        self.words[t >> 6] >> (t & 63) & 1 == 1
    }

    /// Set one bit by flat index without a bounds check.
    ///
    /// # Safety
    /// `bit <= self.len_bits()` (the last is the trash bit).
    #[inline(always)]
    pub unsafe fn set_unchecked(&mut self, bit: usize) {
        // SAFETY: the caller guarantees bit < len_bits <= 64 * words.len().
        unsafe { *self.words.get_unchecked_mut(bit >> 6) |= 1u64 << (bit & 63) };
    }

    /// Insert (ix, iy, bin); false when outside the window.
    #[inline(always)]
    pub fn insert(&mut self, ix: i64, iy: i64, bin: i64) -> bool {
        match self.index(ix, iy, bin) {
            Some(b) => {
                self.set(b);
                true
            }
            None => false,
        }
    }

    /// Whether (ix, iy, bin) is in the set.
    pub fn contains(&self, ix: i64, iy: i64, bin: i64) -> bool {
        self.index(ix, iy, bin).is_some_and(|b| self.words[b >> 6] >> (b & 63) & 1 == 1)
    }

    /// Add every element of `other` (same window and bins). (Split between
    /// threads, the merge of two 1 mm sets was measured no faster: 1-3 ms
    /// either way, bound by memory.)
    pub fn union_with(&mut self, other: &PoseSet) {
        assert!(other.window == self.window && other.nb == self.nb, "sets over different windows");
        for (a, b) in self.words.iter_mut().zip(&other.words) {
            *a |= *b;
        }
    }

    /// Number of bins set in cell (ix, iy).
    pub fn bins_in_cell(&self, ix: i64, iy: i64) -> u32 {
        let Some(start) = self.index(ix, iy, 0) else { return 0 };
        count_bits(&self.words, start, self.nb)
    }

    /// Bins set per cell, column-major over the window
    /// (`[(ix - ix0) * ny + (iy - iy0)]`).
    pub fn bins_per_cell(&self) -> Vec<u32> {
        let (nx, ny) = (self.window.nx, self.window.ny);
        let mut out = vec![0; nx * ny];
        for cx in 0..nx {
            for cy in 0..ny {
                out[cx * ny + cy] = count_bits(&self.words, self.slot(cx, cy) * self.nb, self.nb);
            }
        }
        out
    }

    /// Every (ix, iy, bin) in the set.
    pub fn iter(&self) -> impl Iterator<Item = (i64, i64, i64)> + '_ {
        let w = self.window;
        let nb = self.nb;
        let len = self.len_bits();
        self.words.iter().enumerate().flat_map(move |(wi, &word)| {
            let mut bits = word;
            std::iter::from_fn(move || {
                if bits == 0 {
                    return None;
                }
                let t = bits.trailing_zeros() as usize;
                bits &= bits - 1;
                let b = wi * 64 + t;
                if b >= len {
                    return None;
                }
                let (cx, cy) = self.unslot(b / nb);
                Some((w.ix0 + cx as i64, w.iy0 + cy as i64, (b % nb) as i64))
            })
        })
    }

    /// (cells, pose_bins, dexterous_cells) with `dexterous_bins` bins
    /// making a cell dexterous.
    ///
    /// Cells are consecutive runs of `nb` bits, so 64 of them fill exactly
    /// `nb` words: per block of 64 cells the running popcounts of its words
    /// are taken once, and a cell's bins are the set bits before its end
    /// less those before its start, each a running count plus one masked
    /// word. No branch depends on the bits (at 1 mm cells the branches of a
    /// loop per cell mispredicted most of the time).
    pub fn counts(&self, dexterous_bins: u32) -> (u64, u64, u64) {
        self.counts_blocks(0..self.blocks(), dexterous_bins)
    }

    /// [`PoseSet::counts`], the blocks of 64 cells split between rayon's
    /// threads when `parallel` and the set is large (the count of a 1 mm
    /// set took 5.2 ms on one thread of a 2-core Zen 2, 2.7 ms on two).
    pub fn counts_on(&self, dexterous_bins: u32, parallel: bool) -> (u64, u64, u64) {
        use rayon::prelude::*;
        if !parallel || self.words.len() < PARALLEL_FROM_WORDS {
            return self.counts(dexterous_bins);
        }
        let blocks = self.blocks();
        // A block of 64 cells is nb words: tasks of about CHUNK_WORDS.
        let per = (CHUNK_WORDS / self.nb).max(1);
        (0..blocks.div_ceil(per))
            .into_par_iter()
            .map(|t| self.counts_blocks(t * per..((t + 1) * per).min(blocks), dexterous_bins))
            .reduce(|| (0, 0, 0), |a, b| (a.0 + b.0, a.1 + b.1, a.2 + b.2))
    }

    /// Blocks of 64 cells (the last one possibly partial).
    fn blocks(&self) -> usize {
        (self.window.nx * self.window.ny).div_ceil(64)
    }

    /// The counts of the cells of blocks `blocks`.
    fn counts_blocks(&self, blocks: core::ops::Range<usize>, dexterous_bins: u32) -> (u64, u64, u64) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("popcnt") {
            // SAFETY: this CPU has the instruction `counts_popcnt` is
            // compiled for.
            return unsafe { self.counts_popcnt(blocks, dexterous_bins) };
        }
        self.counts_with(blocks, dexterous_bins)
    }

    /// [`PoseSet::counts_blocks`] with the popcount instruction (the
    /// portable build computes `count_ones` by shifts and masks: a 1 mm
    /// set's counts took 13 ms that way, 9 ms with the instruction).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "popcnt")]
    fn counts_popcnt(&self, blocks: core::ops::Range<usize>, dexterous_bins: u32) -> (u64, u64, u64) {
        self.counts_with(blocks, dexterous_bins)
    }

    #[inline(always)]
    fn counts_with(&self, blocks: core::ops::Range<usize>, dexterous_bins: u32) -> (u64, u64, u64) {
        let (nb, dex) = (self.nb, u64::from(dexterous_bins));
        let slots = self.window.nx * self.window.ny;
        let (mut cells, mut bins, mut dexterous) = (0u64, 0u64, 0u64);
        // cum[i]: set bits in the block's words before its word i.
        let mut cum = vec![0u64; nb + 1];
        for block in blocks.map(|b| b * 64) {
            let here = (slots - block).min(64);
            // block * nb is a multiple of 64.
            let (w0, words) = (block * nb / 64, (here * nb).div_ceil(64));
            for i in 0..words {
                cum[i + 1] = cum[i] + u64::from(self.words[w0 + i].count_ones());
            }
            // Set bits of the block before bit x <= here * nb: the word at
            // x / 64 exists (the set holds len_bits / 64 + 2 words), and at
            // most its bits below x count (never the trash bit at len_bits).
            let upto =
                |x: usize| cum[x >> 6] + u64::from((self.words[w0 + (x >> 6)] & ((1u64 << (x & 63)) - 1)).count_ones());
            let mut before = 0;
            for c in 1..=here {
                let end = upto(c * nb);
                let n = end - before;
                before = end;
                bins += n;
                cells += u64::from(n > 0);
                dexterous += u64::from((n > 0) & (n >= dex));
            }
        }
        (cells, bins, dexterous)
    }
}

fn count_bits(words: &[u64], start: usize, len: usize) -> u32 {
    let mut n = 0;
    let mut b = start;
    let end = start + len;
    while b < end {
        let w = words[b >> 6] >> (b & 63);
        let take = (64 - (b & 63)).min(end - b);
        let mask = if take == 64 { u64::MAX } else { (1u64 << take) - 1 };
        n += (w & mask).count_ones();
        b += take;
    }
    n
}

/// docs/MODEL.md section 7's metrics of one run.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Metrics {
    /// Samples enumerated (duplicates included).
    pub samples: u64,
    /// Samples whose body is clear and whose tip is in the region.
    pub kept: u64,
    /// Distinct cells.
    pub cells: u64,
    /// cells * h^2.
    pub area_m2: f64,
    /// Distinct (cell, heading bin) pairs.
    pub pose_bins: u64,
    /// delta * pose_bins / cells (degrees).
    pub mean_heading_span_deg: f64,
    /// Cells holding >= 90 deg of headings (18 bins of 5 deg).
    pub dexterous_cells: u64,
}

impl Metrics {
    /// The metrics of a pose set.
    pub fn of(set: &PoseSet, samples: u64, kept: u64, h: f64, bin_deg: f64) -> Metrics {
        Metrics::of_on(set, samples, kept, h, bin_deg, false)
    }

    /// [`Metrics::of`], counted by every thread when `parallel` and the
    /// set is large ([`PoseSet::counts_on`]).
    pub fn of_on(set: &PoseSet, samples: u64, kept: u64, h: f64, bin_deg: f64, parallel: bool) -> Metrics {
        let (cells, pose_bins, dexterous_cells) = set.counts_on(dexterous_bins(bin_deg), parallel);
        Metrics {
            samples,
            kept,
            cells,
            area_m2: cells as f64 * h * h,
            pose_bins,
            mean_heading_span_deg: if cells > 0 { bin_deg * pose_bins as f64 / cells as f64 } else { 0.0 },
            dexterous_cells,
        }
    }
}

/// Bins that make 90 deg of headings: ceil(90 / delta).
pub fn dexterous_bins(bin_deg: f64) -> u32 {
    (90.0 / bin_deg - 1e-9).ceil() as u32
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bits_round_trip() {
        let w = CellWindow { ix0: -3, iy0: -2, nx: 16, ny: 8 };
        let mut s = PoseSet::new(w, 72);
        assert!(s.insert(-3, -2, 0));
        assert!(s.insert(12, 5, 71));
        assert!(s.insert(0, 0, 5));
        assert!(s.insert(0, 0, 6));
        assert!(!s.insert(13, 0, 0));
        assert!(!s.insert(0, -3, 0));
        assert_eq!(s.bins_in_cell(0, 0), 2);
        let mut all: Vec<_> = s.iter().collect();
        all.sort();
        assert_eq!(all, vec![(-3, -2, 0), (0, 0, 5), (0, 0, 6), (12, 5, 71)]);
        assert_eq!(s.counts(2), (3, 4, 1));
        let per = s.bins_per_cell();
        assert_eq!(per[3 * 8 + 2], 2);
        for cx in 0..16 {
            for cy in 0..8 {
                assert_eq!(s.unslot(s.slot(cx, cy)), (cx, cy));
            }
        }
        assert_eq!(dexterous_bins(5.0), 18);
    }

    #[test]
    fn counts_equal_a_count_per_cell() {
        let mut rnd = vine_model::math::xorshift_unit(0x5851_f42d_4c95_7f2d);
        for (nb, nx, ny) in [(72, 9, 7), (1, 5, 3), (36, 4, 11), (64, 6, 2), (128, 3, 3), (5, 1, 1), (72, 1, 1)] {
            let w = CellWindow { ix0: -4, iy0: 2, nx, ny };
            for density in [0.0, 0.02, 0.3, 1.0] {
                let mut s = PoseSet::new(w, nb);
                for b in 0..s.len_bits() {
                    if rnd() < density {
                        s.set(b);
                    }
                }
                // The trash bit is no cell's.
                s.set(s.len_bits());
                for dex in [1, 3, 18] {
                    let per: Vec<u32> = (0..nx * ny).map(|c| count_bits(&s.words, c * nb, nb)).collect();
                    let cells = per.iter().filter(|&&n| n > 0).count() as u64;
                    let bins = per.iter().map(|&n| u64::from(n)).sum();
                    let dexterous = per.iter().filter(|&&n| n > 0 && n >= dex).count() as u64;
                    assert_eq!(s.counts(dex), (cells, bins, dexterous), "nb {nb} {nx}x{ny} density {density}");
                    assert_eq!(s.counts_with(0..s.blocks(), dex), (cells, bins, dexterous), "portable, nb {nb}");
                }
            }
        }
    }

    /// A count split between threads equals the serial one and a count per
    /// cell, on a set large enough to be split (with a partial last block
    /// and a partial last task).
    #[test]
    fn parallel_counts_equal_serial() {
        let mut rnd = vine_model::math::xorshift_unit(0x2545_f491_4f6c_dd1d);
        let w = CellWindow { ix0: -200, iy0: -3, nx: 401, ny: 399 };
        let nb = 72;
        let mut set = PoseSet::new(w, nb);
        assert!(set.words.len() >= PARALLEL_FROM_WORDS, "the test set must be split");
        assert!(!(w.nx * w.ny).is_multiple_of(64) && !set.blocks().is_multiple_of(CHUNK_WORDS / nb));
        for b in 0..set.len_bits() {
            // Dense stretches and sparse ones: cells of many bins and of few.
            let dense = (b / 100_000) % 7 == 0;
            if rnd() < if dense { 0.3 } else { 0.002 } {
                set.set(b);
            }
        }
        // The trash bit is no cell's.
        let trash = set.len_bits();
        set.set(trash);
        for dex in [1, 18] {
            let per: Vec<u32> = (0..w.nx * w.ny).map(|c| count_bits(&set.words, c * nb, nb)).collect();
            let cells = per.iter().filter(|&&n| n > 0).count() as u64;
            let bins = per.iter().map(|&n| u64::from(n)).sum();
            let dexterous = per.iter().filter(|&&n| n > 0 && n >= dex).count() as u64;
            assert!(dexterous > 0 && (dex == 1 || dexterous < cells));
            assert_eq!(set.counts_on(dex, true), (cells, bins, dexterous), "dex {dex}");
            assert_eq!(set.counts_on(dex, false), (cells, bins, dexterous), "dex {dex}");
        }
    }
}
