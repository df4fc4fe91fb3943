//! Block (hierarchical) time steps: the bookkeeping of which particle steps when.
//!
//! Time runs in cycles. A cycle starts where every particle is synchronised (t = 0, an output or
//! series time, or the end of the last cycle) and spans `span`, divided into 2^[`DEPTH`] ticks.
//! A particle in bin b takes steps of 2^(DEPTH - b) ticks, span / 2^b; its steps start and end
//! on multiples of their length, so the bins nest and the cycle ends with every particle
//! synchronised again. Integer ticks make "which particles end now" exact.
//!
//! Rules (docs/methods.md, "Block time steps"):
//! - a particle's bin is the coarsest whose step does not exceed its own criterion
//!   `cfl h_i / v_sig,i`;
//! - it may move to a finer bin at the end of any of its steps, to a coarser one only by one
//!   bin and only where the current tick is a multiple of the coarser step;
//! - neighbour limiter (Saitoh & Makino 2009): no particle is more than [`MAX_GAP`] bins
//!   coarser than any neighbour; a particle that an active neighbour's new bin puts out of
//!   reach is woken: its step is cut to end at the next tick its new bin allows (Durier &
//!   Dalla Vecchia 2012), and the kick it took for the longer step is corrected.

/// log2 of the ticks per cycle: the deepest bin. Ticks and tick differences stay below 2^53,
/// so they convert to f64 exactly.
pub const DEPTH: u32 = 50;

/// Most bins a particle may lie above (coarser than) any neighbour: a factor 4 in step, as
/// SWIFT's default `time_bin_neighbour_max_delta_bin = 2`.
pub const MAX_GAP: u8 = 2;

/// Ticks per cycle.
pub const CYCLE: u64 = 1 << DEPTH;

/// Step length in ticks of bin b.
#[inline]
pub fn len(b: u8) -> u64 {
    1u64 << (DEPTH - u32::from(b))
}

/// The bin hierarchy of a run: the current cycle and each particle's bin and step.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Blocks {
    /// Start time and length of the current cycle.
    pub t0: f64,
    pub span: f64,
    /// Ticks reached in the cycle.
    pub tick: u64,
    /// Whether a cycle is under way (false at a synchronisation point: the next needs a plan).
    pub planned: bool,
    pub bin: Vec<u8>,
    /// Tick of the start and end of each particle's current step.
    pub start: Vec<u64>,
    pub end: Vec<u64>,
    /// Substeps in which each bin had particles active (index = bin).
    pub bin_steps: Vec<u64>,
}

/// The bin whose step, span / 2^b, is the longest not above `dt` (`None`: deeper than
/// [`DEPTH`], or `dt` not positive).
pub fn bin_for(span: f64, dt: f64) -> Option<u8> {
    if !(dt > 0.0) {
        return None;
    }
    let mut b = 0u32;
    let mut step = span;
    while step > dt {
        b += 1;
        if b > DEPTH {
            return None;
        }
        step *= 0.5;
    }
    Some(b as u8)
}

/// The span of a cycle starting at `t` with the particles' longest allowed step `longest`,
/// ending on `target` when the target is within one (or, split evenly, two) such steps: so a
/// cycle never passes an output, and no sliver of a cycle is left before it.
pub fn cycle_span(t: f64, target: f64, longest: f64) -> f64 {
    let rem = target - t;
    if rem <= longest * (1.0 + 1e-3) {
        rem
    } else if rem <= 2.0 * longest {
        0.5 * rem
    } else {
        longest
    }
}

impl Blocks {
    pub fn new(n: usize) -> Self {
        Self {
            t0: 0.0,
            span: 0.0,
            tick: 0,
            planned: false,
            bin: vec![0; n],
            start: vec![0; n],
            end: vec![0; n],
            bin_steps: Vec::new(),
        }
    }

    /// Seconds per tick.
    #[inline]
    pub fn unit(&self) -> f64 {
        self.span / CYCLE as f64
    }

    /// Time of tick `k` of the cycle.
    pub fn time_of(&self, k: u64) -> f64 {
        self.t0 + k as f64 * self.unit()
    }

    /// The next tick at which some particle's step ends.
    pub fn next_end(&self) -> u64 {
        self.end.iter().copied().min().unwrap_or(CYCLE)
    }

    /// Plan a cycle from `t` over `span` with each particle's allowed step `dt`: bins, then the
    /// neighbour limiter over `neighbours(i)` (every particle's neighbours). Fails with the
    /// first particle whose step is not positive or is deeper than the hierarchy.
    pub fn plan<F, I>(&mut self, t: f64, span: f64, dt: &[f64], neighbours: F) -> Result<(), usize>
    where
        F: Fn(usize) -> I + Sync,
        I: Iterator<Item = usize>,
    {
        self.t0 = t;
        self.span = span;
        self.tick = 0;
        self.planned = true;
        for (i, &d) in dt.iter().enumerate() {
            self.bin[i] = bin_for(span, d).ok_or(i)?;
        }
        let all: Vec<usize> = (0..dt.len()).collect();
        limit(&mut self.bin, &all, &neighbours);
        for i in 0..dt.len() {
            self.start[i] = 0;
            self.end[i] = len(self.bin[i]);
        }
        Ok(())
    }

    /// New bins for the particles `active`, whose steps ended at the current tick, from their
    /// allowed steps `dt`, within the coarsening rule and the neighbour limiter; then wake the
    /// inactive neighbours the limiter puts out of reach. Returns each woken particle with the
    /// ticks by which its step was cut (for the kick correction). Fails as [`Blocks::plan`].
    pub fn rebin<F, I>(
        &mut self,
        active: &[u32],
        dt: &[f64],
        neighbours: F,
    ) -> Result<Vec<(usize, u64)>, usize>
    where
        F: Fn(usize) -> I + Sync,
        I: Iterator<Item = usize>,
    {
        let tick = self.tick;
        let act: Vec<usize> = active.iter().map(|&i| i as usize).collect();
        for &i in &act {
            let old = self.bin[i];
            let want = bin_for(self.span, dt[i]).ok_or(i)?;
            // coarser by one bin at most, and only on that bin's grid of ticks
            let mut b = want.max(old.saturating_sub(1));
            if b < old && !tick.is_multiple_of(len(b)) {
                b = old;
            }
            self.bin[i] = b;
        }
        limit(&mut self.bin, &act, &neighbours);
        for &i in &act {
            self.start[i] = tick;
            self.end[i] = tick + len(self.bin[i]);
        }
        // wake-up: the finest bin any active neighbour allows, gathered as a max (order-free)
        let mut need: Vec<(usize, u8)> = Vec::new();
        for &i in &act {
            let floor = self.bin[i].saturating_sub(MAX_GAP);
            for j in neighbours(i) {
                // inactive: its step did not start now
                if self.start[j] != tick && self.bin[j] < floor {
                    need.push((j, floor));
                }
            }
        }
        need.sort_unstable();
        let mut woken = Vec::new();
        let mut k = 0;
        while k < need.len() {
            let j = need[k].0;
            let mut b = need[k].1;
            while k < need.len() && need[k].0 == j {
                b = b.max(need[k].1);
                k += 1;
            }
            let l = len(b);
            let end = (tick / l + 1) * l;
            if end < self.end[j] {
                woken.push((j, self.end[j] - end));
                self.end[j] = end;
            }
            self.bin[j] = b;
        }
        Ok(woken)
    }

    /// Count a substep whose active particles are `active` into [`Blocks::bin_steps`].
    pub fn count_step(&mut self, active: &[u32]) {
        let mut seen = [false; DEPTH as usize + 1];
        for &i in active {
            seen[self.bin[i as usize] as usize] = true;
        }
        for (b, &s) in seen.iter().enumerate() {
            if s {
                if self.bin_steps.len() <= b {
                    self.bin_steps.resize(b + 1, 0);
                }
                self.bin_steps[b] += 1;
            }
        }
    }

    /// Permute the per-particle arrays (`order[s]` is the particle moved to slot s).
    pub fn permute(&mut self, order: &[usize]) {
        self.bin = order.iter().map(|&i| self.bin[i]).collect();
        self.start = order.iter().map(|&i| self.start[i]).collect();
        self.end = order.iter().map(|&i| self.end[i]).collect();
    }
}

/// The neighbour limiter on the particles `who`: raise each one's bin to at least its
/// neighbours' minus [`MAX_GAP`], repeated until nothing moves (bins only rise, so this ends).
/// Each sweep reads the bins of the sweep before, so the result does not depend on the order.
fn limit<F, I>(bin: &mut [u8], who: &[usize], neighbours: &F)
where
    F: Fn(usize) -> I + Sync,
    I: Iterator<Item = usize>,
{
    use rayon::prelude::*;
    // nothing can rise while every bin lies within MAX_GAP of the lowest of `who` (a uniform
    // flow, all in one bin): one pass over the bins instead of a sweep over the pairs
    let lowest = who.iter().map(|&i| bin[i]).min().unwrap_or(u8::MAX);
    if bin
        .iter()
        .max()
        .is_none_or(|&b| b <= lowest.saturating_add(MAX_GAP))
    {
        return;
    }
    loop {
        let seen = &*bin;
        let raised: Vec<(usize, u8)> = who
            .par_iter()
            .with_min_len(1024)
            .filter_map(|&i| {
                let floor = neighbours(i)
                    .map(|j| seen[j].saturating_sub(MAX_GAP))
                    .max()
                    .unwrap_or(0);
                (floor > seen[i]).then_some((i, floor))
            })
            .collect();
        if raised.is_empty() {
            return;
        }
        for (i, b) in raised {
            bin[i] = b;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A chain 0 - 1 - 2 - ... - (n-1).
    fn chain(n: usize) -> impl Fn(usize) -> std::vec::IntoIter<usize> {
        move |i| {
            let mut v = Vec::new();
            if i > 0 {
                v.push(i - 1);
            }
            if i + 1 < n {
                v.push(i + 1);
            }
            v.into_iter()
        }
    }

    #[test]
    fn bins_take_the_longest_step_within_the_criterion() {
        assert_eq!(bin_for(1.0, 1.0), Some(0));
        assert_eq!(bin_for(1.0, 0.5), Some(1));
        assert_eq!(bin_for(1.0, 0.49), Some(2));
        assert_eq!(bin_for(1.0, 0.0), None);
        assert_eq!(bin_for(1.0, 1e-300), None);
    }

    #[test]
    fn the_limiter_keeps_neighbours_within_two_bins() {
        let mut b = Blocks::new(6);
        // particle 0 needs bin 8, the others bin 0
        let dt = [1.0 / 256.0, 1.0, 1.0, 1.0, 1.0, 1.0];
        b.plan(0.0, 1.0, &dt, chain(6)).unwrap();
        assert_eq!(b.bin, vec![8, 6, 4, 2, 0, 0]);
        for i in 0..6 {
            assert_eq!(b.end[i], len(b.bin[i]));
        }
    }

    #[test]
    fn a_particle_that_drops_wakes_its_neighbour() {
        let mut b = Blocks::new(3);
        b.plan(0.0, 1.0, &[1.0, 1.0, 1.0], chain(3)).unwrap();
        // particle 0 alone ends early: give it a bin-4 step at tick 0 by hand, then end it
        b.bin[0] = 2;
        b.end[0] = len(2);
        b.tick = len(2);
        let woken = b.rebin(&[0], &[1.0 / 64.0, 1.0, 1.0], chain(3)).unwrap();
        assert_eq!(b.bin[0], 6);
        // neighbour 1 is cut to bin 4 and ends at the next multiple of its step after now
        assert_eq!(b.bin[1], 4);
        assert_eq!(b.end[1], len(2) + len(4));
        assert_eq!(woken, vec![(1, CYCLE - len(2) - len(4))]);
        // particle 2 is not 0's neighbour: untouched until 1 is active
        assert_eq!((b.bin[2], b.end[2]), (0, CYCLE));
    }

    #[test]
    fn coarsening_is_one_bin_and_on_its_grid() {
        let mut b = Blocks::new(1);
        b.plan(0.0, 1.0, &[1.0 / 16.0], chain(1)).unwrap();
        assert_eq!(b.bin[0], 4);
        // at the end of its first step (tick len(4)) it may not go to bin 3: not on its grid
        b.tick = len(4);
        b.rebin(&[0], &[1.0], chain(1)).unwrap();
        assert_eq!(b.bin[0], 4);
        // at tick 2 len(4) = len(3) it may, by one bin only
        b.tick = len(3);
        b.rebin(&[0], &[1.0], chain(1)).unwrap();
        assert_eq!(b.bin[0], 3);
        assert_eq!(b.end[0], 2 * len(3));
    }

    #[test]
    fn spans_end_on_the_target() {
        assert_eq!(cycle_span(0.0, 1.0, 2.0), 1.0);
        assert_eq!(cycle_span(0.0, 1.0, 0.6), 0.5);
        assert_eq!(cycle_span(0.0, 1.0, 0.1), 0.1);
        assert_eq!(cycle_span(0.0, 1.0, 0.9995), 1.0);
    }
}
