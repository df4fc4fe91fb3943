//! Where [`pairwise_forces`](super::pairwise_forces) keeps its pair records: particles are cut
//! into blocks (in index order, which the cell sort makes spatial), block b's records are
//! taken in stage b and its gathers run in stage b + 1, beside block b + 1's records. A record
//! is read by its two particles' gathers; the lower one's comes one stage after it was taken,
//! the upper one's as many stages later as the blocks lie apart. So the records need only be
//! kept for a window of blocks, in a ring; a gather whose twin record has left the ring (a pair
//! far apart in the cell order, e.g. across its periodic wrap) recomputes it, bit for bit.

use crate::smoothing::PairList;
use rayon::prelude::*;

/// Share of the gathers' lower entries allowed beyond the window (their records are
/// recomputed).
const FAR_SHARE: f64 = 0.04;

/// The window depth is chosen on every this many particles' entries.
const SAMPLE_EVERY: usize = 8;

/// Smallest block, in particles (log2): every block's records and gathers are one parallel
/// pass, so blocks must hold enough work for every thread.
const MIN_BLOCK_LOG2: u32 = 10;

/// Most blocks an evaluation is cut into (log2): more cost more stage barriers.
const MAX_BLOCKS_LOG2: u32 = 6;

/// The block size of `n` particles (log2).
pub(crate) fn block_log2(n: usize) -> u32 {
    let log2 = usize::BITS - n.saturating_sub(1).leading_zeros();
    log2.saturating_sub(MAX_BLOCKS_LOG2).max(MIN_BLOCK_LOG2)
}

/// The ring of one evaluation: block b's records occupy `off[b]..off[b] + len` (len = its pair
/// count), and a gather in block b finds pair k of a lower particle i >= `valid_from[b]` at
/// slot `k + off[blk(i)] - first[blk(i)]`.
#[derive(Clone, Debug, Default)]
pub(crate) struct Window {
    shift: u32,
    /// First particle of each block (blocks + 1 values).
    start: Vec<usize>,
    /// First pair number of each block (blocks + 1 values).
    first: Vec<usize>,
    /// Ring offset of each block's records.
    off: Vec<usize>,
    /// Per block: its ring offset minus its first pair number (wrapping).
    delta: Vec<usize>,
    /// Per block: the lowest particle whose records its gathers find in the ring.
    valid_from: Vec<usize>,
    /// Ring length.
    cap: usize,
}

impl Window {
    /// Plan the ring for `pairs` (after [`PairList::retain`]) in blocks of 2^`shift`.
    pub(crate) fn plan(pairs: &PairList, shift: u32) -> Self {
        let n = pairs.len();
        let blocks = n.div_ceil(1 << shift);
        let start: Vec<usize> = (0..=blocks).map(|b| (b << shift).min(n)).collect();
        let first: Vec<usize> = start.iter().map(|&i| pairs.first_pair(i)).collect();
        let len = |b: usize| first[b + 1] - first[b];
        let total = first[blocks];
        // Window depth: how many blocks back all but FAR_SHARE of the lower entries reach, on
        // a sample of the particles
        // (a parallel pass on the caller's pool: integer counts, the same in any order)
        let count = |mut hist: Vec<usize>, j: usize| {
            let all = pairs.of(j);
            let lower = &all[..all.len() - pairs.upper_of(j).0.len()];
            for e in lower {
                hist[(j >> shift) - (e.j as usize >> shift)] += 1;
            }
            hist
        };
        let add = |mut a: Vec<usize>, b: Vec<usize>| {
            a.iter_mut().zip(b).for_each(|(a, b)| *a += b);
            a
        };
        let empty = || vec![0usize; blocks.max(1)];
        let hist = (0..n.div_ceil(SAMPLE_EVERY))
            .into_par_iter()
            .with_min_len(256)
            .map(|k| k * SAMPLE_EVERY)
            .fold(empty, count)
            .reduce(empty, add);
        let sampled: usize = hist.iter().sum();
        let allowed = (FAR_SHARE * sampled as f64) as usize;
        let (mut depth, mut beyond) = (blocks.max(1) - 1, 0);
        while depth > 0 && beyond + hist[depth] <= allowed {
            beyond += hist[depth];
            depth -= 1;
        }
        // blocks b - depth ..= b + 1 are live while block b gathers and block b + 1 records;
        // one block more covers the gap left where a block does not fit before the ring's end
        let max_len = (0..blocks).map(len).max().unwrap_or(0);
        let live = (0..blocks)
            .map(|b| first[(b + 2).min(blocks)] - first[b.saturating_sub(depth)])
            .max()
            .unwrap_or(0);
        let cap = live + max_len;
        if cap >= total {
            return Self {
                shift,
                off: first[..blocks].to_vec(),
                delta: vec![0; blocks],
                valid_from: vec![0; blocks],
                start,
                first,
                cap: total,
            };
        }
        let mut off = vec![0usize; blocks];
        for b in 1..blocks {
            off[b] = off[b - 1] + len(b - 1);
            if off[b] + len(b) > cap {
                off[b] = 0;
            }
        }
        let overlaps = |t: usize, u: usize| off[t] < off[u] + len(u) && off[u] < off[t] + len(t);
        let valid_from = (0..blocks)
            .map(|b| {
                let newest = (b + 1).min(blocks - 1);
                let mut t = b;
                debug_assert!(newest == b || !overlaps(b, newest));
                while t > 0 && (t..=newest).all(|u| !overlaps(t - 1, u)) {
                    t -= 1;
                }
                start[t]
            })
            .collect();
        let delta = (0..blocks).map(|b| off[b].wrapping_sub(first[b])).collect();
        Self {
            shift,
            start,
            first,
            off,
            delta,
            valid_from,
            cap,
        }
    }

    pub(crate) fn blocks(&self) -> usize {
        self.off.len()
    }

    /// Ring length.
    pub(crate) fn cap(&self) -> usize {
        self.cap
    }

    /// Block b's particles.
    pub(crate) fn particles(&self, b: usize) -> std::ops::Range<usize> {
        self.start[b]..self.start[b + 1]
    }

    /// Block b's ring slots.
    pub(crate) fn slots(&self, b: usize) -> std::ops::Range<usize> {
        self.off[b]..self.off[b] + self.first[b + 1] - self.first[b]
    }

    /// Whether block b's gathers find the records of lower particle i in the ring.
    #[inline(always)]
    pub(crate) fn holds(&self, b: usize, i: usize) -> bool {
        i >= self.valid_from[b]
    }

    /// Ring slot of pair k, taken by particle i.
    #[inline(always)]
    pub(crate) fn slot(&self, i: usize, k: usize) -> usize {
        k.wrapping_add(self.delta[i >> self.shift])
    }
}
