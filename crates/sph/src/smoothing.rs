//! Smoothing length from a constant neighbour number, summation density and the grad-h factor.

use crate::domain::{Domain, Vector};
use crate::kernel::{Kernel, ball_factor};
use crate::neighbours::{CellGrid, NeighbourList, build_mapped};
use hydro::math;
use rayon::prelude::*;

/// Floor of the grad-h Omega = 1/f (see [`Density::gradh`]).
pub const OMEGA_MIN: f64 = 0.2;

/// Outcome of one particle's h iteration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum HStatus {
    Converged,
    /// The root lies beyond the search radius; retry with at least this radius.
    NeedsRadius(f64),
    /// Newton with bisection did not meet the tolerance.
    NoConvergence,
}

/// Per-particle result of the density pass.
#[derive(Clone, Copy, Debug)]
pub struct Density {
    pub h: f64,
    /// Weighted density sum_j w_j W_ij(h_i): mass density for w = m.
    pub rho: f64,
    /// d rho / d h at fixed positions.
    pub drho_dh: f64,
    pub iterations: u32,
    pub status: HStatus,
}

impl Density {
    /// Grad-h factor f = [1 + h/(d rho) d rho/dh]^-1 (Springel & Hernquist 2002, with 3 -> d).
    ///
    /// When the support is nearly empty (the last neighbour sits at q ~ 1, where the kernel's
    /// slope vanishes) rho h^d is flat in h and f diverges; Omega = 1/f is then floored at
    /// [`OMEGA_MIN`]. On lattices and across 4:1 density steps Omega stays within [0.8, 1.1].
    pub fn gradh<const D: usize>(&self) -> f64 {
        1.0 / (1.0 + self.h / (D as f64 * self.rho) * self.drho_dh).max(OMEGA_MIN)
    }
}

/// One neighbour seen from particle i: distance and index. The separation r_i - r_j is not
/// kept: it is recomputed from the positions where needed ([`Geometry::dx`]), bit for bit as
/// `r` was taken: keeping it made the list 2.5 times larger (40 bytes an entry in 3D, not 16),
/// and the list is a 3D run's largest buffer. Packed to 12 bytes, not padded to 16: fields are
/// read by value only.
#[derive(Clone, Copy, Debug)]
#[repr(C, packed(4))]
pub struct Near {
    pub r: f64,
    pub j: u32,
}

/// Positions and the box a [`PairList`] was filled from.
#[derive(Clone, Copy, Debug)]
pub struct Geometry<'a, const D: usize> {
    pub x: &'a [Vector<D>],
    pub domain: &'a Domain<D>,
    /// Half the period of each periodic axis, infinite on open axes.
    half: [f64; D],
}

impl<'a, const D: usize> Geometry<'a, D> {
    pub fn new(x: &'a [Vector<D>], domain: &'a Domain<D>) -> Self {
        let half = std::array::from_fn(|k| match domain.periodic[k] {
            true => 0.5 * (domain.hi[k] - domain.lo[k]),
            false => f64::INFINITY,
        });
        Self { x, domain, half }
    }

    /// Separation r_i - r_j under the minimum image, bit for bit [`Domain::separation`].
    #[inline(always)]
    pub fn dx(&self, i: usize, j: usize) -> Vector<D> {
        self.dx_from(&self.x[i], j)
    }

    /// Separation xi - r_j as [`Geometry::dx`], for a caller that holds r_i. `separation`
    /// wraps an axis only where |d| exceeds half its period, which no pair of a list away
    /// from the box faces does, so one predictable test replaces the per-axis ones.
    #[inline(always)]
    pub fn dx_from(&self, xi: &Vector<D>, j: usize) -> Vector<D> {
        let xj = &self.x[j];
        let d = xi - xj;
        let mut inside = true;
        for k in 0..D {
            inside &= d[k].abs() <= self.half[k];
        }
        if inside {
            d
        } else {
            self.domain.separation(xi, xj)
        }
    }
}

/// Per-particle neighbour geometry of one evaluation in one flat buffer laid out like a
/// [`NeighbourList`]: particle i owns the slots of its list and uses the first `len[i]`, in list
/// order. Filled by the search itself ([`PairList::search`]), once per evaluation, so that no
/// index list is kept beside it and later passes need not recompute distances.
#[derive(Clone, Debug, Default)]
pub struct PairList {
    offsets: Vec<usize>,
    len: Vec<u32>,
    near: Vec<Near>,
    /// First pair number of each particle's entries with j > i (n + 1 values).
    upper_start: Vec<usize>,
    /// Running count of the entries with j < i before each particle (n + 1 values): where
    /// its twins' numbers start in [`PairIds`].
    lower_start: Vec<usize>,
}

impl PairList {
    /// Particle i's entries.
    #[inline(always)]
    pub fn of(&self, i: usize) -> &[Near] {
        let s = self.offsets[i];
        &self.near[s..s + self.len[i] as usize]
    }

    /// Index of i's first entry in the flat buffer.
    #[inline(always)]
    pub fn start(&self, i: usize) -> usize {
        self.offsets[i]
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        self.len.len()
    }

    pub fn is_empty(&self) -> bool {
        self.len.is_empty()
    }

    /// Slots in the flat buffer (the list's entry count).
    pub fn slots(&self) -> usize {
        self.near.len()
    }

    /// Search the candidates within `radius` ([`build_mapped`]) into the buffer, with their
    /// distances: every particle's length is then its candidate count.
    pub fn search<const D: usize>(
        &mut self,
        grid: &mut CellGrid<D>,
        geo: &Geometry<'_, D>,
        radius: &[f64],
    ) {
        let fill = Near { r: 0.0, j: 0 };
        let sink = (&mut self.offsets, &mut self.near, fill);
        let near = |i: usize, j: u32| Near {
            r: geo.dx_from(&geo.x[i], j as usize).norm(),
            j,
        };
        build_mapped(grid, geo.x, radius, geo.domain, sink, &near);
        let n = geo.x.len();
        self.len.clear();
        self.len
            .extend((0..n).map(|i| (self.offsets[i + 1] - self.offsets[i]) as u32));
    }

    /// The entries' buffer, emptied, to be filled and handed back to [`Self::set_rows`]: its
    /// room is kept across searches (a new buffer per block substep cost page faults).
    pub fn take_entries(&mut self) -> Vec<Near> {
        let mut near = std::mem::take(&mut self.near);
        near.clear();
        near
    }

    /// Rows for `members` (ascending) with `count[k]` entries each, laid out in `near` in
    /// member order; every other particle of the `n` gets an empty row.
    pub fn set_rows(&mut self, n: usize, members: &[u32], count: &[usize], near: Vec<Near>) {
        self.offsets.clear();
        self.offsets.reserve(n + 1);
        self.len.clear();
        self.len.resize(n, 0);
        let mut total = 0;
        let mut next = members.iter().zip(count).peekable();
        for i in 0..n {
            self.offsets.push(total);
            if let Some(&(&m, &c)) = next.peek()
                && m as usize == i
            {
                self.len[i] = c as u32;
                total += c;
                next.next();
            }
        }
        self.offsets.push(total);
        debug_assert_eq!(total, near.len());
        self.near = near;
    }

    /// Keep, in order, i's entries with `keep(i, entry)` (in parallel over particles, on the
    /// current rayon pool), and count the unordered pairs: i's kept entries with j > i (the
    /// tail of its ascending list) will get the consecutive numbers from `upper_start[i]`
    /// (see [`PairIds`]). The count is taken in the same pass, while i's entries are in cache:
    /// a later sequential search of every list took 3 % of the CPU samples of a two-thread
    /// Sedov 32^3 run, on the main thread while the workers waited.
    pub fn retain(&mut self, keep: impl Fn(usize, &Near) -> bool + Sync) {
        let n = self.len();
        let mut upper = std::mem::take(&mut self.upper_start);
        upper.resize(n + 1, 0);
        upper[n] = 0;
        let parts = self.parts();
        parts
            .into_par_iter()
            .zip(&mut upper[..n])
            .with_min_len(128)
            .enumerate()
            .for_each(|(i, ((slots, len), up))| {
                let (mut k, mut lower) = (0, 0);
                // unconditional copy and counted keep: no branch on the (random) test
                for e in 0..*len as usize {
                    let n = slots[e];
                    slots[k] = n;
                    let kept = keep(i, &n) as usize;
                    k += kept;
                    lower += kept & ((n.j as usize) < i) as usize;
                }
                *len = k as u32;
                *up = k - lower;
            });
        // exclusive prefix sums of the counts, in particle order (the last values are totals)
        let mut lower = std::mem::take(&mut self.lower_start);
        lower.resize(n + 1, 0);
        let (mut total, mut total_lower) = (0, 0);
        for i in 0..n {
            lower[i] = total_lower;
            total_lower += self.len[i] as usize - upper[i];
            (upper[i], total) = (total, total + upper[i]);
        }
        (upper[n], lower[n]) = (total, total_lower);
        assert!(total <= u32::MAX as usize, "too many pairs");
        self.upper_start = upper;
        self.lower_start = lower;
    }

    /// Number of unordered pairs (after [`PairList::retain`]).
    pub fn pair_count(&self) -> usize {
        self.upper_start.last().copied().unwrap_or(0)
    }

    /// Number of the first pair of particle i's entries with j > i (i <= n; at n the pair
    /// count).
    #[inline(always)]
    pub fn first_pair(&self, i: usize) -> usize {
        self.upper_start[i]
    }

    /// i's entries with j > i and their pair numbers' start.
    #[inline(always)]
    pub fn upper_of(&self, i: usize) -> (&[Near], usize) {
        let of = self.of(i);
        let k = of.len() - (self.upper_start[i + 1] - self.upper_start[i]);
        (&of[k..], self.upper_start[i])
    }

    /// Every particle's slots and length, as laid out.
    pub fn parts(&mut self) -> Vec<(&mut [Near], &mut u32)> {
        let mut out = Vec::with_capacity(self.len.len());
        let mut rest = &mut self.near[..];
        for (i, len) in self.len.iter_mut().enumerate() {
            let (head, tail) = rest.split_at_mut(self.offsets[i + 1] - self.offsets[i]);
            out.push((head, len));
            rest = tail;
        }
        out
    }
}

/// Per kept entry of a [`PairList`] with j < i (in particle, then list order), the number of
/// its unordered pair, i.e. of its twin in j's list. Entries with j > i need none: they are
/// numbered consecutively from `upper_start[i]` ([`PairList::upper_of`]).
#[derive(Clone, Debug, Default)]
pub struct PairIds {
    id: Vec<u32>,
    cursor: Vec<usize>,
}

impl PairIds {
    /// Number the pairs of `pairs` (after [`PairList::retain`]). One pass in i order over the
    /// entries with j > i only: each is the twin of an entry with i < j of j's list, whose
    /// entries with index below j lead its ascending list and are met here in list order, so
    /// a cursor per particle finds each twin without a search.
    pub fn number(&mut self, pairs: &PairList) {
        self.prepare(pairs);
        let (_, mut rest) = self.split_at(pairs, 0);
        rest.number(pairs, 0..pairs.len());
    }

    /// Size the numbers for `pairs` and reset the cursors; then [`PairIds::split_at`] and
    /// [`IdsTail::number`] fill them in particle blocks, in order.
    pub fn prepare(&mut self, pairs: &PairList) {
        let n = pairs.len();
        self.id.resize(pairs.lower_start[n], 0);
        self.cursor.clear();
        self.cursor.extend_from_slice(&pairs.lower_start[..n]);
    }

    /// The numbers of particles below `first` (complete once the blocks before `first` are
    /// numbered) and the rest, where numbering the particles from `first` on writes: the
    /// twins of i's entries with j > i belong to particles j > i.
    pub fn split_at<'a>(
        &'a mut self,
        pairs: &PairList,
        first: usize,
    ) -> (IdsHead<'a>, IdsTail<'a>) {
        let base = pairs.lower_start[first];
        let (head, tail) = self.id.split_at_mut(base);
        (
            IdsHead { id: head },
            IdsTail {
                id: tail,
                base,
                cursor: &mut self.cursor,
            },
        )
    }
}

/// The pair numbers of the particles below a split ([`PairIds::split_at`]).
#[derive(Clone, Copy, Debug)]
pub struct IdsHead<'a> {
    id: &'a [u32],
}

impl IdsHead<'_> {
    /// Pair numbers of i's entries with j < i (i below the split), aligned with the head of
    /// [`PairList::of`].
    #[inline(always)]
    pub fn lower_of(&self, pairs: &PairList, i: usize) -> &[u32] {
        &self.id[pairs.lower_start[i]..pairs.lower_start[i + 1]]
    }
}

/// The pair numbers from a split on, with the numbering's cursors.
#[derive(Debug)]
pub struct IdsTail<'a> {
    id: &'a mut [u32],
    /// Entry index of `id[0]`.
    base: usize,
    cursor: &'a mut [usize],
}

impl IdsTail<'_> {
    /// Number the pairs of particles `range` (at or beyond the split, and after every
    /// particle before it).
    pub fn number(&mut self, pairs: &PairList, range: std::ops::Range<usize>) {
        let (id, cursor, base) = (&mut *self.id, &mut *self.cursor, self.base);
        for i in range {
            let (upper, start) = pairs.upper_of(i);
            for (k, e) in upper.iter().enumerate() {
                let j = e.j as usize;
                id[cursor[j] - base] = (start + k) as u32;
                cursor[j] += 1;
            }
        }
    }
}

/// Write i's candidate neighbours (the list, in its fixed order) into `dst`; returns their count.
#[inline]
pub fn gather_into<const D: usize>(
    i: usize,
    geo: &Geometry<'_, D>,
    list: &NeighbourList,
    dst: &mut [Near],
) -> usize {
    let xi = geo.x[i];
    let js = list.of(i);
    for (d, &j) in dst.iter_mut().zip(js) {
        *d = Near {
            r: geo.dx_from(&xi, j as usize).norm(),
            j,
        };
    }
    js.len()
}

/// Fill `buf` with i's candidate neighbours (the list, in its fixed order).
pub fn gather<const D: usize>(
    i: usize,
    geo: &Geometry<'_, D>,
    list: &NeighbourList,
    buf: &mut Vec<Near>,
) {
    buf.resize(list.of(i).len(), Near { r: 0.0, j: 0 });
    gather_into(i, geo, list, buf);
}

/// Solve `sum_j w_j W(r_j, h) h^d = w_i N_ngb / A_d` for h (including the self term), by Newton
/// iteration inside a bracket [0, search radius], falling back to bisection.
///
/// `weight(j)` is m_j for a mass-density constraint or 1 for a number-density one.
#[allow(clippy::too_many_arguments)]
pub fn solve_h<K: Kernel, const D: usize>(
    kernel: &K,
    near: &[Near],
    weight: impl Fn(usize) -> f64,
    w_self: f64,
    h_guess: f64,
    search: f64,
    n_ngb: f64,
    tol: f64,
) -> Density {
    let sigma = kernel.norm::<D>(1.0);
    let target = w_self * n_ngb / ball_factor(D) / sigma;
    let w0 = kernel.shape::<D>(0.0).0;
    // With W = sigma h^-d w(q): g(h) = rho h^d / sigma - target = sum_j w_j w(r_j/h) - target,
    // increasing in h, with g(0+) < 0 because w(0) < N_ngb / (A_d sigma_d) (checked by
    // SolverConfig::validate).
    // Returns g, dg/dh and the two sums rho and drho/dh need.
    let eval = |h: f64| {
        let inv_h = 1.0 / h;
        let (mut sw, mut sqdw) = (w_self * w0, 0.0);
        for n in near {
            // no test on q < 1: shapes vanish beyond the support (w = w' = 0 adds nothing)
            let q = n.r * inv_h;
            let (w, dw) = kernel.shape::<D>(q);
            let wj = weight(n.j as usize);
            sw += wj * w;
            sqdw += wj * q * dw;
        }
        (sw - target, -sqdw * inv_h, sw, sqdw)
    };
    let finish = |h: f64, sw: f64, sqdw: f64| {
        let n = kernel.norm::<D>(h);
        (n * sw, -n / h * (D as f64 * sw + sqdw))
    };
    // The bracket's upper end is only evaluated if an iterate tries to leave [0, search):
    // a root found inside is the root, since g is monotone.
    let beyond = |g_hi: f64| {
        // rho h^d grows at most like h^d beyond the search radius: a safe first step out.
        let grow = (math::powf(
            target / (g_hi + target).max(1e-300 * target),
            1.0 / D as f64,
        ))
        .max(1.26);
        Density {
            h: search,
            rho: 0.0,
            drho_dh: 0.0,
            iterations: 0,
            status: HStatus::NeedsRadius(search * grow.min(4.0)),
        }
    };
    let mut hi_checked = false;
    let (mut lo, mut hi) = (0.0, search);
    let mut h = if h_guess > 0.0 && h_guess < search {
        h_guess
    } else {
        0.8 * search
    };
    for it in 1..=100 {
        let (g, dg, sw, sqdw) = eval(h);
        if g < 0.0 {
            lo = h;
        } else {
            hi = h;
            hi_checked = true;
        }
        let mut next = h - g / dg;
        if !hi_checked && !(next < hi) {
            let g_hi = eval(search).0;
            if g_hi < 0.0 {
                return beyond(g_hi);
            }
            hi_checked = true;
        }
        if !(next > lo && next < hi && next.is_finite()) {
            next = 0.5 * (lo + hi);
        }
        if (next - h).abs() <= tol * h || g == 0.0 {
            // Newton's last correction is below tol: report the state at `h` consistently.
            let (rho, drho) = finish(h, sw, sqdw);
            return Density {
                h,
                rho,
                drho_dh: drho,
                iterations: it,
                status: HStatus::Converged,
            };
        }
        h = next;
    }
    Density {
        h,
        rho: 0.0,
        drho_dh: 0.0,
        iterations: 100,
        status: HStatus::NoConvergence,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::KernelKind;
    use crate::kernel::with_kernel;
    use crate::neighbours::{CellGrid, build_lists};

    fn lattice_2d(n: usize) -> (Vec<Vector<2>>, Domain<2>) {
        let dx = 1.0 / n as f64;
        let mut x = Vec::new();
        for a in 0..n {
            for b in 0..n {
                x.push(Vector::<2>::new(
                    (a as f64 + 0.5) * dx,
                    (b as f64 + 0.5) * dx,
                ));
            }
        }
        (
            x,
            Domain::periodic(Vector::<2>::zeros(), Vector::<2>::repeat(1.0)),
        )
    }

    /// h solve on a 24^2 lattice with 32 neighbours, for `k`.
    fn lattice_check<K: Kernel>(k: &K, name: &str) {
        let n = 24;
        let (x, domain) = lattice_2d(n);
        let dx = 1.0 / n as f64;
        let m = dx * dx; // rho = 1
        let search = vec![4.0 * dx; x.len()];
        let mut grid = CellGrid::new();
        let mut list = NeighbourList::default();
        build_lists(&mut grid, &x, &search, &domain, &mut list);
        let mut buf = Vec::new();
        for i in [0, 77, 300] {
            gather(i, &Geometry::new(&x, &domain), &list, &mut buf);
            // start 30% off
            let d = solve_h::<_, 2>(k, &buf, |_| m, m, 2.2 * dx, 4.0 * dx, 32.0, 1e-10);
            assert_eq!(d.status, HStatus::Converged, "{name}");
            // the continuum answer is h = sqrt(32/pi) dx = 3.192 dx; the lattice sum deviates slightly
            assert!(
                (d.h / dx - 3.192).abs() < 0.03,
                "{name}: h/dx = {}",
                d.h / dx
            );
            assert!((d.rho - 1.0).abs() < 0.01, "{name}: rho = {}", d.rho);
            assert!((d.rho * d.h * d.h - m * 32.0 / std::f64::consts::PI).abs() < 1e-9 * m);
            let f = d.gradh::<2>();
            assert!((f - 1.0).abs() < 0.02, "{name}: grad-h factor {f}");
            assert!(d.iterations < 20, "{name}: {} iterations", d.iterations);
        }
        // a too-small search radius is reported, not hidden
        gather(5, &Geometry::new(&x, &domain), &list, &mut buf);
        let d = solve_h::<_, 2>(k, &buf, |_| m, m, 2.0 * dx, 2.0 * dx, 32.0, 1e-10);
        assert!(
            matches!(d.status, HStatus::NeedsRadius(r) if r > 2.0 * dx),
            "{name}"
        );
    }

    #[test]
    fn lattice_h_matches_neighbour_number_and_gradh_near_one() {
        for &kind in KernelKind::ALL {
            with_kernel!(kind, |k| lattice_check(&k, kind.name()));
        }
    }

    /// The fast path of `Geometry::dx` returns `Domain::separation`'s bits, across the
    /// periodic faces, at exactly half a period and on open axes.
    #[test]
    fn geometry_separations_equal_the_domains_bit_for_bit() {
        let mut rng = crate::rng::Lcg(5);
        let domain = Domain::new(
            Vector::<3>::new(-0.5, 0.0, 0.0),
            Vector::<3>::new(0.5, 3.0, 0.7),
            [true, false, true],
        );
        let mut x: Vec<Vector<3>> = (0..400)
            .map(|_| {
                Vector::<3>::new(
                    rng.next_f64() - 0.5,
                    3.0 * rng.next_f64(),
                    0.7 * rng.next_f64(),
                )
            })
            .collect();
        // a pair exactly half a period apart on x and a pair far apart on the open axis
        x.extend([
            Vector::<3>::new(-0.25, 1.0, 0.1),
            Vector::<3>::new(0.25, 1.0, 0.1),
            Vector::<3>::new(0.0, -40.0, 0.35),
        ]);
        let geo = Geometry::new(&x, &domain);
        let mut wrapped = 0;
        for i in 0..x.len() {
            for j in 0..x.len() {
                let (a, b) = (geo.dx(i, j), domain.separation(&x[i], &x[j]));
                for k in 0..3 {
                    assert_eq!(a[k].to_bits(), b[k].to_bits(), "({i}, {j}) axis {k}");
                }
                wrapped += (a != x[i] - x[j]) as usize;
            }
        }
        assert!(
            wrapped > 10_000,
            "{wrapped} wrapped pairs: the slow path is untested"
        );
    }

    /// `retain` keeps the right entries in order and counts the pairs as a search of the
    /// lists would; every entry with j < i is numbered as its twin in j's list.
    #[test]
    fn retained_pairs_are_counted_and_twins_numbered() {
        let mut rng = crate::rng::Lcg(11);
        let n = 700;
        let x: Vec<Vector<2>> = (0..n)
            .map(|_| Vector::<2>::new(rng.next_f64(), rng.next_f64()))
            .collect();
        let search: Vec<f64> = (0..n).map(|_| 0.08 + 0.08 * rng.next_f64()).collect();
        let h: Vec<f64> = search
            .iter()
            .map(|s| s * (0.6 + 0.4 * rng.next_f64()))
            .collect();
        let domain = Domain::periodic(Vector::<2>::zeros(), Vector::<2>::repeat(1.0));
        let mut grid = CellGrid::new();
        let mut list = NeighbourList::default();
        build_lists(&mut grid, &x, &search, &domain, &mut list);
        let geo = Geometry::new(&x, &domain);
        let mut pairs = PairList::default();
        pairs.search(&mut CellGrid::new(), &geo, &search);
        let keep = |i: usize, e: &Near| e.r < h[i].max(h[e.j as usize]);
        let mut expect = Vec::new();
        let mut buf = Vec::new();
        for i in 0..n {
            gather(i, &geo, &list, &mut buf);
            // the search's entries are the list's with the gather's distances, bit for bit
            let bits = |v: &[Near]| v.iter().map(|e| (e.j, e.r.to_bits())).collect::<Vec<_>>();
            assert_eq!(bits(pairs.of(i)), bits(&buf), "particle {i}");
            expect.push(
                buf.iter()
                    .filter(|e| keep(i, e))
                    .map(|e| e.j)
                    .collect::<Vec<_>>(),
            );
        }
        pairs.retain(keep);
        let mut upper_total = 0;
        for (i, expect) in expect.iter().enumerate() {
            let kept: Vec<u32> = pairs.of(i).iter().map(|e| e.j).collect();
            assert_eq!(&kept, expect, "particle {i}");
            let (upper, start) = pairs.upper_of(i);
            assert_eq!(start, upper_total);
            assert!(upper.iter().all(|e| e.j as usize > i));
            upper_total += upper.len();
        }
        assert_eq!(pairs.pair_count(), upper_total);
        assert!(upper_total > 5 * n, "{upper_total} pairs: too few to test");
        let mut ids = PairIds::default();
        ids.number(&pairs);
        let (ids, _) = ids.split_at(&pairs, n);
        let mut lower_total = 0;
        for i in 0..n {
            let lower = ids.lower_of(&pairs, i);
            lower_total += lower.len();
            for (e, &id) in pairs.of(i).iter().zip(lower) {
                let j = e.j as usize;
                assert!(j < i);
                let (upper, start) = pairs.upper_of(j);
                assert_eq!(upper[id as usize - start].j as usize, i, "pair ({j}, {i})");
            }
        }
        assert_eq!(lower_total, upper_total);
        // one number per twin, not one per candidate slot
        assert_eq!(ids.id.len(), upper_total);
        assert!(pairs.slots() > 2 * upper_total);
    }
}
