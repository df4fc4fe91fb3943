//! Fixed-radius neighbour search on a uniform cell grid (dimension-generic, `D` = 1, 2, 3).
//!
//! The relation is symmetric: `j` is a neighbour of `i` iff `j != i` and
//! `|separation(x_i, x_j)| < max(radius_i, radius_j)`, with the minimum image on periodic axes
//! (only the nearest image of a particle is ever considered).
//!
//! [`build_lists`] bins the particles into a [`CellGrid`] whose cell edge is at least the largest
//! radius, so every neighbour lies in the 3^D block of cells around a particle's own cell. Lists
//! are gathered independently per particle (in parallel over fixed chunks of particles, each chunk
//! writing into its own reusable buffer), then concatenated in particle order, so the result does
//! not depend on the number of threads. No heap allocation happens per particle; in the steady
//! state (same particle count, step after step) the grid and the output reuse their buffers.
//!
//! The lists equal [`brute_force`] exactly (same floating-point arithmetic per pair) for any
//! input. For them to mean what SPH needs, the caller ensures (this module does not check):
//! - radii are non-negative (a negative or NaN radius acts as 0);
//! - on periodic axes, radii do not exceed [`Domain::max_periodic_radius`] (only the nearest
//!   image of a particle is ever counted; with fewer than 3 cells on an axis every cell along it
//!   is visited once);
//! - on periodic axes, positions lie in `[lo, hi)` as kept by [`Domain::wrap`] (positions
//!   outside still work, but disable the fast per-cell image shifts for that call).
//!
//! Floating-point margins (relative 1e-6 of a cell edge) assume coordinates are not more than
//! ~1e6 cell edges away from the grid origin.

use crate::domain::{Domain, Vector};
use rayon::prelude::*;

/// Particles per parallel work unit in [`build_lists`]. Fixed, so the work split (and the result)
/// never depends on the thread count.
const CHUNK: usize = 256;
/// Hard cap on the number of cells, whatever the particle count.
const MAX_CELLS: usize = 10_000_000;
/// Cells per particle allowed before the cell edge is enlarged.
const CELLS_PER_PARTICLE: usize = 4;
/// The cell edge is at least `max_radius * (1 + EDGE_SAFETY)`: the margin absorbs rounding in the
/// binning, so a pair closer than the radius is never binned two cells apart.
const EDGE_SAFETY: f64 = 1e-6;
/// Margin (in cell units) on the distance to a stencil cell before the cell is skipped.
const GAP_SAFETY: f64 = 1e-6;

/// CSR neighbour lists: neighbours of i are `indices[offsets[i]..offsets[i+1]]`, ascending index
/// order, never i itself.
#[derive(Clone, Debug, Default)]
pub struct NeighbourList {
    pub offsets: Vec<usize>,
    pub indices: Vec<u32>,
}

impl NeighbourList {
    /// Neighbours of particle `i`, ascending.
    #[inline]
    pub fn of(&self, i: usize) -> &[u32] {
        &self.indices[self.offsets[i]..self.offsets[i + 1]]
    }

    /// Number of particles.
    #[inline]
    pub fn len(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }

    /// True when there are no particles.
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Total number of list entries (each unordered pair appears twice, once in each list).
    #[inline]
    pub fn pairs(&self) -> usize {
        self.indices.len()
    }
}

/// Uniform cell grid, reused across steps (keeps its buffers).
///
/// Cell ids are `sum_k c_k * stride_k` with axis 0 fastest. Particles are counting-sorted by cell
/// id, ascending particle index within a cell.
#[derive(Clone, Debug)]
pub struct CellGrid<const D: usize> {
    /// Lower corner of the grid: domain `lo` on periodic axes, particle minimum on open axes.
    origin: [f64; D],
    /// Cells per axis over one cell edge's length (`dims / extent`, 0 on a degenerate axis).
    inv_edge: [f64; D],
    /// Cell edge per axis (informational).
    edge: [f64; D],
    dims: [usize; D],
    strides: [usize; D],
    periodic: [bool; D],
    /// Period per axis (0 on open axes).
    period: [f64; D],
    /// Domain `hi` on periodic axes (unused on open axes).
    upper: [f64; D],
    /// Whether per-cell image shifts give the minimum image exactly (see [`CellGrid::build`]);
    /// otherwise the minimum image is evaluated per pair.
    exact_images: bool,
    /// `cell_start[c]..cell_start[c+1]` is cell c's range in `order`; length `cells + 1`.
    cell_start: Vec<u32>,
    /// Counting-sort cursors (scratch).
    cursor: Vec<u32>,
    /// Cell-sorted particle indices (a permutation of `0..n`).
    order: Vec<u32>,
    /// Cell id of each particle, in particle order.
    cell_of: Vec<u32>,
    /// Positions in cell order (`pos[s] == x[order[s]]`), for contiguous scans.
    pos: Vec<[f64; D]>,
    /// Squared radii (negative radii count as 0) in cell order (filled by [`build_lists`]).
    rad2: Vec<f64>,
    /// One output buffer per chunk of particles (reused across calls).
    chunks: Vec<Slab>,
}

impl<const D: usize> Default for CellGrid<D> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const D: usize> CellGrid<D> {
    pub fn new() -> Self {
        Self {
            origin: [0.0; D],
            inv_edge: [0.0; D],
            edge: [0.0; D],
            dims: [1; D],
            strides: [1; D],
            periodic: [false; D],
            period: [0.0; D],
            upper: [0.0; D],
            exact_images: false,
            cell_start: Vec::new(),
            cursor: Vec::new(),
            order: Vec::new(),
            cell_of: Vec::new(),
            pos: Vec::new(),
            rad2: Vec::new(),
            chunks: Vec::new(),
        }
    }

    /// Cells per axis of the last build.
    pub fn dims(&self) -> [usize; D] {
        self.dims
    }

    /// Cell edge per axis of the last build (each `>= max_radius` unless the axis has one cell).
    pub fn cell_edge(&self) -> [f64; D] {
        self.edge
    }

    /// Total number of cells of the last build.
    pub fn num_cells(&self) -> usize {
        self.dims.iter().product()
    }

    /// Bin particles: cell edge >= `max_radius`. Counting sort into cells (cell-sorted index array
    /// + cell start offsets).
    ///
    /// Bounds of the grid: the domain box on periodic axes, the particles' bounding box on open
    /// axes. The number of cells is kept at most `max(4 n, 64)` and at most 1e7 by enlarging the
    /// cell edge.
    pub fn build(&mut self, x: &[Vector<D>], max_radius: f64, domain: &Domain<D>) {
        let n = x.len();
        assert!(
            n < u32::MAX as usize,
            "CellGrid: too many particles for u32 indices"
        );

        // Extent of the grid per axis.
        let mut origin = [0.0; D];
        let mut extent = [0.0; D];
        for k in 0..D {
            if domain.periodic[k] {
                origin[k] = domain.lo[k];
                extent[k] = domain.hi[k] - domain.lo[k];
            } else if n > 0 {
                let (mut mn, mut mx) = (f64::INFINITY, f64::NEG_INFINITY);
                for p in x {
                    mn = mn.min(p[k]);
                    mx = mx.max(p[k]);
                }
                origin[k] = mn;
                extent[k] = mx - mn;
            }
        }

        let cap = (CELLS_PER_PARTICLE * n).clamp(64, MAX_CELLS) as f64;
        let dims_for = |h: f64| -> [usize; D] {
            let mut dims = [1usize; D];
            for k in 0..D {
                if h.is_finite() && extent[k] > 0.0 && extent[k].is_finite() {
                    let m = (extent[k] / h).floor().min(cap);
                    if m >= 1.0 {
                        dims[k] = m as usize;
                    }
                }
            }
            dims
        };

        let mut h = max_radius * (1.0 + EDGE_SAFETY);
        if h.is_nan() || h <= 0.0 {
            // Zero (or NaN) radius: no neighbours are possible, any grid within the cap will do.
            h = f64::MIN_POSITIVE;
        }
        let mut dims = dims_for(h);
        loop {
            let total: f64 = dims.iter().map(|&m| m as f64).product();
            if total <= cap {
                break;
            }
            // Volume estimate of the edge that meets the cap, and at least a 25% increase so the
            // loop always terminates (a handful of iterations at most in practice).
            let (mut vol, mut deff) = (1.0f64, 0i32);
            for k in 0..D {
                if dims[k] > 1 {
                    vol *= extent[k];
                    deff += 1;
                }
            }
            let h_vol = (vol / cap).powf(1.0 / f64::from(deff.max(1)));
            h = h_vol.max(h * 1.25);
            dims = dims_for(h);
        }

        let mut strides = [1usize; D];
        for k in 1..D {
            strides[k] = strides[k - 1] * dims[k - 1];
        }
        let ncells = strides[D - 1] * dims[D - 1];
        let mut inv_edge = [0.0; D];
        let mut edge = [0.0; D];
        for k in 0..D {
            if extent[k] > 0.0 && extent[k].is_finite() {
                inv_edge[k] = dims[k] as f64 / extent[k];
                edge[k] = extent[k] / dims[k] as f64;
            } else {
                edge[k] = h;
            }
        }
        self.origin = origin;
        self.inv_edge = inv_edge;
        self.edge = edge;
        self.dims = dims;
        self.strides = strides;
        self.periodic = domain.periodic;
        self.upper = domain.hi.into();
        self.period = std::array::from_fn(|k| {
            if domain.periodic[k] {
                domain.hi[k] - domain.lo[k]
            } else {
                0.0
            }
        });

        // Cell id per particle.
        self.cell_of.resize(n, 0);
        {
            let mut cell_of = std::mem::take(&mut self.cell_of);
            let this = &*self;
            let wrapped = cell_of
                .par_chunks_mut(4096)
                .zip(x.par_chunks(4096))
                .map(|(c, p)| {
                    let mut wrapped = false;
                    for (c, p) in c.iter_mut().zip(p) {
                        let (id, w) = this.cell_id_wrapped(p);
                        *c = id as u32;
                        wrapped |= w;
                    }
                    wrapped
                })
                .reduce(|| false, |a, b| a | b);
            self.cell_of = cell_of;
            // Image shifts per stencil cell reproduce the minimum image exactly when every
            // particle already lies in its cell's span and periodic axes have >= 5 cells (then a
            // pair in cells c, c+-1 is < 2 edges <= 0.4 L apart unless the step wraps, in which
            // case it is > L - 2 edges >= 0.6 L apart: the minimum image shifts by exactly one L).
            self.exact_images = !wrapped && (0..D).all(|k| !self.periodic[k] || self.dims[k] >= 5);
        }

        // Counting sort.
        self.cell_start.clear();
        self.cell_start.resize(ncells + 1, 0);
        for &c in &self.cell_of {
            self.cell_start[c as usize + 1] += 1;
        }
        for c in 0..ncells {
            self.cell_start[c + 1] += self.cell_start[c];
        }
        self.cursor.clear();
        self.cursor.extend_from_slice(&self.cell_start[..ncells]);
        self.order.resize(n, 0);
        for (i, &c) in self.cell_of.iter().enumerate() {
            let slot = &mut self.cursor[c as usize];
            self.order[*slot as usize] = i as u32;
            *slot += 1;
        }
        self.pos.clear();
        self.pos
            .extend(self.order.iter().map(|&i| to_array(&x[i as usize])));
    }

    /// A permutation of 0..n that orders particles by cell (for reordering particle arrays to
    /// improve memory locality): `cell_order()[s]` is the particle stored at slot `s`.
    pub fn cell_order(&self) -> &[u32] {
        &self.order
    }

    /// Cell id of a position under the current grid.
    #[cfg(test)]
    fn cell_id(&self, p: &Vector<D>) -> usize {
        self.cell_id_wrapped(p).0
    }

    /// Cell id of a position, and whether a periodic axis had to wrap it into the grid.
    #[inline]
    fn cell_id_wrapped(&self, p: &Vector<D>) -> (usize, bool) {
        let mut id = 0usize;
        let mut wrapped = false;
        for k in 0..D {
            let t = (p[k] - self.origin[k]) * self.inv_edge[k];
            let m = self.dims[k] as i64;
            let c = floor_i64(t);
            // Inside the box (open axes: the particles' bounding box) the cell is clamped, so
            // rounding never moves a particle across the periodic seam; outside, it wraps.
            let c = if self.periodic[k] && !self.in_box(k, p[k]) {
                wrapped = true;
                c.rem_euclid(m)
            } else {
                c.clamp(0, m - 1)
            };
            id += c as usize * self.strides[k];
        }
        (id, wrapped)
    }

    /// Whether coordinate `xk` lies in `[lo, hi)` of periodic axis `k`.
    #[inline]
    fn in_box(&self, k: usize, xk: f64) -> bool {
        xk >= self.origin[k] && xk < self.upper[k]
    }

    /// Cells to visit along axis `k` around coordinate `c`: ascending, no duplicates.
    #[inline]
    fn axis_stencil(&self, k: usize, c: usize) -> ([usize; 3], usize) {
        let m = self.dims[k];
        if self.periodic[k] {
            match m {
                1 => ([0, 0, 0], 1),
                2 => ([0, 1, 0], 2),
                _ if c == 0 => ([0, 1, m - 1], 3),
                _ if c == m - 1 => ([0, m - 2, m - 1], 3),
                _ => ([c - 1, c, c + 1], 3),
            }
        } else {
            let lo = c.saturating_sub(1);
            let hi = (c + 1).min(m - 1);
            ([lo, lo + 1, lo + 2], hi - lo + 1)
        }
    }

    /// Append the neighbours of particle `i` (at `xi`, squared radius `ri2`) to `slab`, in the
    /// order the cells are visited (ascending cell id; ascending index within a cell).
    ///
    /// `rmax2` is the largest squared radius of all particles: a stencil cell whose box is at
    /// least that far from `xi` cannot hold a neighbour and is skipped (with a rounding margin).
    /// With `IMAGES` the minimum image is a fixed shift per stencil cell (valid when
    /// `self.exact_images`); without it, it is evaluated per pair by `metric`.
    #[inline]
    fn gather<const IMAGES: bool>(
        &self,
        i: usize,
        xi: &[f64; D],
        ri2: f64,
        rmax2: f64,
        metric: &Metric<D>,
        slab: &mut Slab,
    ) {
        let cell = self.cell_of[i] as usize;
        let mut cand = [[0usize; 3]; D];
        let mut ncand = [0usize; D];
        // Squared distance from xi to the slab of each candidate cell, and the image shift that
        // the minimum image applies to `xi - xj` for xj in that slab, per axis.
        let mut gap2 = [[0.0f64; 3]; D];
        let mut shift = [[0.0f64; 3]; D];
        for k in 0..D {
            let m = self.dims[k];
            let c = (cell / self.strides[k]) % m;
            (cand[k], ncand[k]) = self.axis_stencil(k, c);
            // Position of xi inside its cell, in cell units (same arithmetic as the binning).
            let t = (xi[k] - self.origin[k]) * self.inv_edge[k];
            let frac = if self.periodic[k] && !self.in_box(k, xi[k]) {
                t - floor_i64(t) as f64
            } else {
                t - c as f64
            };
            let below = if self.periodic[k] {
                (c + m - 1) % m
            } else {
                c.wrapping_sub(1)
            };
            for q in 0..ncand[k] {
                let cc = cand[k][q];
                let gap = if cc == c {
                    0.0
                } else if self.periodic[k] && m == 2 {
                    frac.min(1.0 - frac)
                } else if cc == below {
                    frac
                } else {
                    1.0 - frac
                };
                let g = (gap - GAP_SAFETY).max(0.0) * self.edge[k];
                gap2[k][q] = g * g;
                if IMAGES && self.periodic[k] {
                    if c == 0 && cc == m - 1 {
                        shift[k][q] = -self.period[k];
                    } else if c == m - 1 && cc == 0 {
                        shift[k][q] = self.period[k];
                    }
                }
            }
        }

        let me = i as u32;
        let mut idx = [0usize; D];
        loop {
            let mut base = 0;
            let mut outer2 = 0.0;
            let mut sh = [0.0f64; D];
            for k in 1..D {
                base += cand[k][idx[k]] * self.strides[k];
                outer2 += gap2[k][idx[k]];
                sh[k] = shift[k][idx[k]];
            }
            if outer2 < rmax2 {
                // Axis 0 has stride 1: consecutive cells form one contiguous range of slots.
                // With IMAGES (>= 5 cells on periodic axes) a wrapped cell is never adjacent in
                // index to the others, so each run has a single image shift.
                let mut runs = [(0usize, 0usize, 0.0f64); 3];
                let mut nruns = 0;
                for q in 0..ncand[0] {
                    let c = cand[0][q];
                    if outer2 + gap2[0][q] >= rmax2 {
                        continue;
                    }
                    if nruns > 0 && runs[nruns - 1].1 + 1 == c {
                        runs[nruns - 1].1 = c;
                    } else {
                        runs[nruns] = (c, c, shift[0][q]);
                        nruns += 1;
                    }
                }
                for &(a, b, sh0) in &runs[..nruns] {
                    let s0 = self.cell_start[base + a] as usize;
                    let s1 = self.cell_start[base + b + 1] as usize;
                    let js = &self.order[s0..s1];
                    let ps = &self.pos[s0..s1];
                    let rs = &self.rad2[s0..s1];
                    sh[0] = sh0;
                    // Branch-free filter: write every candidate, advance only on a hit.
                    let dst = slab.reserve(s1 - s0);
                    let mut w = 0usize;
                    for ((&j, p), &rj2) in js.iter().zip(ps).zip(rs) {
                        let r2 = if rj2 > ri2 { rj2 } else { ri2 };
                        let d2 = if IMAGES {
                            shifted_dist2(xi, p, &sh)
                        } else {
                            metric.dist2(xi, p)
                        };
                        let hit = (d2 < r2) & (j != me);
                        dst[w] = j;
                        w += usize::from(hit);
                    }
                    slab.used += w;
                }
            }
            // Odometer over axes 1..D, axis 1 fastest: ascending cell ids.
            let mut k = 1;
            loop {
                if k >= D {
                    return;
                }
                idx[k] += 1;
                if idx[k] < ncand[k] {
                    break;
                }
                idx[k] = 0;
                k += 1;
            }
        }
    }
}

/// `|(a - b) - shift|^2` as a sum of squares in axis order. With `shift` the image shift the
/// minimum image applies (0 or +-L), this equals `domain.separation(a, b).norm_squared()`
/// bit for bit (`d - 0.0 == d`, `d - (-L) == d + L`).
#[inline(always)]
fn shifted_dist2<const D: usize>(a: &[f64; D], b: &[f64; D], shift: &[f64; D]) -> f64 {
    let mut s = 0.0;
    for k in 0..D {
        let d = (a[k] - b[k]) - shift[k];
        s += d * d;
    }
    s
}

/// Output buffer of one chunk of particles: `data[..used]` holds the chunk's lists; `data` only
/// grows, so steady-state calls do not allocate.
#[derive(Clone, Debug, Default)]
struct Slab {
    data: Vec<u32>,
    used: usize,
}

impl Slab {
    /// Room for `extra` more entries after `used`.
    #[inline]
    fn reserve(&mut self, extra: usize) -> &mut [u32] {
        let need = self.used + extra;
        if self.data.len() < need {
            let len = need.max(2 * self.data.len()).max(1024);
            self.data.resize(len, 0);
        }
        &mut self.data[self.used..need]
    }
}

/// `|separation(a, b)|^2` with the same floating-point operations as
/// `domain.separation(a, b).norm_squared()`, written branch-free.
#[derive(Clone, Copy, Debug)]
struct Metric<const D: usize> {
    /// Period on periodic axes, 0 on open ones.
    len: [f64; D],
    /// Half period on periodic axes, infinity on open ones.
    half: [f64; D],
}

impl<const D: usize> Metric<D> {
    fn new(domain: &Domain<D>) -> Self {
        let mut len = [0.0; D];
        let mut half = [f64::INFINITY; D];
        for k in 0..D {
            if domain.periodic[k] {
                len[k] = domain.hi[k] - domain.lo[k];
                half[k] = 0.5 * len[k];
            }
        }
        Self { len, half }
    }

    /// Minimum image per axis as in [`Domain::separation`]: `d - L` if `d > L/2`, else `d + L`
    /// if `d < -L/2` (after `d - L` the second test cannot fire, so the two selects agree with
    /// the `if`/`else if`); then the sum of squares in axis order, as nalgebra's `norm_squared`.
    #[inline(always)]
    fn dist2(&self, a: &[f64; D], b: &[f64; D]) -> f64 {
        let mut s = 0.0;
        for k in 0..D {
            let mut d = a[k] - b[k];
            d -= if d > self.half[k] { self.len[k] } else { 0.0 };
            d += if d < -self.half[k] { self.len[k] } else { 0.0 };
            s += d * d;
        }
        s
    }
}

/// `t.floor() as i64` without a libm call (the baseline x86-64 target has no `roundsd`).
/// Saturates like `as` (NaN -> 0).
#[inline(always)]
fn floor_i64(t: f64) -> i64 {
    let c = t as i64;
    c.saturating_sub(i64::from(c as f64 > t))
}

#[inline(always)]
fn to_array<const D: usize>(v: &Vector<D>) -> [f64; D] {
    std::array::from_fn(|k| v[k])
}

/// Sort a short list that is usually sorted or nearly so (particles kept in cell order):
/// insertion sort while the number of moves stays small, else the library sort.
#[inline]
fn sort_small(v: &mut [u32]) {
    if v.is_sorted() {
        return;
    }
    let mut budget = v.len() + 8;
    for a in 1..v.len() {
        let x = v[a];
        let mut b = a;
        while b > 0 && v[b - 1] > x {
            v[b] = v[b - 1];
            b -= 1;
        }
        v[b] = x;
        let moved = a - b;
        if moved > budget {
            v.sort_unstable();
            return;
        }
        budget -= moved;
    }
}

/// Build the neighbour lists of all particles (rebuilding `grid` for the current positions).
///
/// j is a neighbour of i iff j != i and |separation(x_i, x_j)| < max(radius_i, radius_j) (a
/// symmetric relation). Gather form: each i computed independently (in parallel over fixed chunks
/// of i, per-i results concatenated in i order), so the result is identical for any thread count.
/// Lists sorted ascending by j. See the module docs for the preconditions.
pub fn build_lists<const D: usize>(
    grid: &mut CellGrid<D>,
    x: &[Vector<D>],
    radius: &[f64],
    domain: &Domain<D>,
    out: &mut NeighbourList,
) {
    assert_eq!(
        x.len(),
        radius.len(),
        "build_lists: x and radius lengths differ"
    );
    let n = x.len();
    let max_radius = radius.iter().copied().fold(0.0, f64::max);
    grid.build(x, max_radius, domain);
    // max(r_i, r_j)^2 == max(r_i^2, r_j^2) for r >= 0 (rounding is monotone); clamping negative
    // (or NaN) radii to 0 keeps the contract's `max` exact for them too.
    let sq = |r: f64| {
        let r = r.max(0.0);
        r * r
    };
    grid.rad2.clear();
    grid.rad2
        .extend(grid.order.iter().map(|&i| sq(radius[i as usize])));
    let metric = Metric::new(domain);

    out.offsets.resize(n + 1, 0);
    out.offsets[0] = 0;
    let rmax2 = sq(max_radius);
    let mut chunks = std::mem::take(&mut grid.chunks);
    chunks.resize_with(n.div_ceil(CHUNK), Slab::default);
    {
        let grid = &*grid;
        chunks
            .par_iter_mut()
            .zip(out.offsets[1..].par_chunks_mut(CHUNK))
            .enumerate()
            .for_each(|(c, (slab, counts))| {
                slab.used = 0;
                let first = c * CHUNK;
                for (k, count) in counts.iter_mut().enumerate() {
                    let i = first + k;
                    let before = slab.used;
                    let (xi, ri2) = (to_array(&x[i]), sq(radius[i]));
                    if grid.exact_images {
                        grid.gather::<true>(i, &xi, ri2, rmax2, &metric, slab);
                    } else {
                        grid.gather::<false>(i, &xi, ri2, rmax2, &metric, slab);
                    }
                    sort_small(&mut slab.data[before..slab.used]);
                    *count = slab.used - before;
                }
            });
    }
    for i in 0..n {
        out.offsets[i + 1] += out.offsets[i];
    }
    out.indices.resize(out.offsets[n], 0);
    let mut dst: Vec<&mut [u32]> = Vec::with_capacity(chunks.len());
    let mut rest = &mut out.indices[..];
    for slab in &chunks {
        let (head, tail) = rest.split_at_mut(slab.used);
        dst.push(head);
        rest = tail;
    }
    dst.into_par_iter()
        .zip(chunks.par_iter())
        .for_each(|(d, s)| d.copy_from_slice(&s.data[..s.used]));
    grid.chunks = chunks;
}

/// O(N^2) oracle with the same contract as [`build_lists`] (for tests).
pub fn brute_force<const D: usize>(
    x: &[Vector<D>],
    radius: &[f64],
    domain: &Domain<D>,
) -> NeighbourList {
    assert_eq!(
        x.len(),
        radius.len(),
        "brute_force: x and radius lengths differ"
    );
    let n = x.len();
    let mut out = NeighbourList {
        offsets: Vec::with_capacity(n + 1),
        indices: Vec::new(),
    };
    out.offsets.push(0);
    for i in 0..n {
        for j in 0..n {
            if j == i {
                continue;
            }
            let d2 = domain.separation(&x[i], &x[j]).norm_squared();
            let r = radius[i].max(radius[j]);
            if d2 < r * r {
                out.indices.push(j as u32);
            }
        }
        out.offsets.push(out.indices.len());
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Minimal deterministic generator (64-bit LCG, high bits).
    struct Lcg(u64);
    impl Lcg {
        fn next(&mut self) -> f64 {
            self.0 = self
                .0
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (self.0 >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    fn vector<const D: usize>(mut f: impl FnMut(usize) -> f64) -> Vector<D> {
        Vector::<D>::from_fn(|k, _| f(k))
    }

    /// `n` random points in the box, some exactly on its faces and some duplicates; radii in
    /// `[r0, 3 r0]`. The upper faces are at `hi` itself if `at_hi` (outside `[lo, hi)`: the grid
    /// must wrap them), else at the largest float below `hi`.
    fn cloud<const D: usize>(
        n: usize,
        domain: &Domain<D>,
        r0: f64,
        seed: u64,
        at_hi: bool,
    ) -> (Vec<Vector<D>>, Vec<f64>) {
        let top = |k: usize| {
            if at_hi {
                domain.hi[k]
            } else {
                domain.hi[k].next_down()
            }
        };
        let mut g = Lcg(seed);
        let mut x = Vec::with_capacity(n);
        for i in 0..n {
            let mut p = vector::<D>(|k| domain.lo[k] + g.next() * (domain.hi[k] - domain.lo[k]));
            match i % 11 {
                0 => p[i % D] = domain.lo[i % D],
                1 => p[i % D] = top(i % D),
                2 => {
                    p[0] = domain.lo[0];
                    p[D - 1] = top(D - 1);
                }
                _ => {}
            }
            if i % 37 == 5 {
                p = x[i - 1]; // exact duplicate
            }
            x.push(p);
        }
        let radius = (0..n).map(|_| r0 * (1.0 + 2.0 * g.next())).collect();
        (x, radius)
    }

    fn assert_same(a: &NeighbourList, b: &NeighbourList) {
        assert_eq!(a.len(), b.len());
        for i in 0..a.len() {
            assert_eq!(a.of(i), b.of(i), "lists of particle {i} differ");
        }
        assert_eq!(a.offsets, b.offsets);
        assert_eq!(a.indices, b.indices);
    }

    fn check<const D: usize>(
        x: &[Vector<D>],
        radius: &[f64],
        domain: &Domain<D>,
    ) -> (CellGrid<D>, NeighbourList) {
        let mut grid = CellGrid::new();
        let mut nl = NeighbourList::default();
        build_lists(&mut grid, x, radius, domain, &mut nl);
        let bf = brute_force(x, radius, domain);
        assert_same(&nl, &bf);
        for i in 0..nl.len() {
            let l = nl.of(i);
            assert!(
                l.windows(2).all(|w| w[0] < w[1]),
                "list {i} not strictly ascending"
            );
            assert!(!l.contains(&(i as u32)), "list {i} contains itself");
        }
        (grid, nl)
    }

    fn unit_box<const D: usize>(periodic: [bool; D]) -> Domain<D> {
        Domain::new(
            vector::<D>(|k| -0.5 + 0.1 * k as f64),
            vector::<D>(|k| 1.0 + 0.7 * k as f64),
            periodic,
        )
    }

    /// Random clouds against the oracle for each periodicity, with upper-face particles both
    /// at `hi` (per-pair minimum image) and just below it (per-cell image shifts).
    fn matches_brute_force<const D: usize>(cases: &[[bool; D]], n: usize, r0: f64, seed: u64) {
        for periodic in cases {
            for at_hi in [true, false] {
                let d = unit_box::<D>(*periodic);
                let (x, r) = cloud(n, &d, r0, seed, at_hi);
                let (grid, nl) = check(&x, &r, &d);
                assert!(nl.pairs() > 2 * n, "too few pairs to be a test");
                let dims = grid.dims();
                assert!(dims.iter().all(|&m| m >= 5), "{dims:?}");
                let any_periodic = periodic.iter().any(|&p| p);
                assert_eq!(grid.exact_images, !(at_hi && any_periodic));
            }
        }
    }

    #[test]
    fn matches_brute_force_1d() {
        matches_brute_force::<1>(&[[true], [false]], 700, 0.004, 1);
    }

    #[test]
    fn matches_brute_force_2d() {
        let cases = [[true, true], [false, false], [true, false], [false, true]];
        matches_brute_force::<2>(&cases, 900, 0.03, 2);
    }

    #[test]
    fn matches_brute_force_3d() {
        let cases = [
            [true, true, true],
            [false, false, false],
            [true, false, true],
            [false, true, false],
        ];
        matches_brute_force::<3>(&cases, 1500, 0.08, 3);
    }

    /// Periodic axes with only one to four cells (radius up to half the box), where a naive
    /// -1/0/+1 stencil would visit a cell twice and per-cell image shifts would be ambiguous.
    #[test]
    fn periodic_axes_with_few_cells() {
        let d = Domain::<3>::new(
            Vector::<3>::new(0.0, 0.0, 0.0),
            Vector::<3>::new(1.0, 2.0, 4.0),
            [true, true, true],
        );
        let mut seen = std::collections::BTreeSet::new();
        let cases = [
            (0.5, 4),
            (0.45, 5),
            (1.0 / 3.0, 6),
            (0.3, 7),
            (0.24, 8),
            (0.19, 9),
        ];
        for (rmax, seed) in cases {
            for at_hi in [true, false] {
                let (x, mut r) = cloud(600, &d, rmax / 3.0, seed, at_hi);
                r[17] = rmax; // make the largest radius exact
                for ri in &mut r {
                    *ri = ri.min(rmax);
                }
                let (grid, _) = check(&x, &r, &d);
                let m = grid.dims();
                assert!(m[0] <= 5 && m[1] <= 10, "{m:?}");
                assert_eq!(grid.exact_images, !at_hi && m.iter().all(|&m| m >= 5));
                seen.insert(m[0]);
            }
        }
        assert_eq!(seen.into_iter().collect::<Vec<_>>(), [1, 2, 3, 4, 5]);

        // 1D and 2D too.
        let d1 = Domain::<1>::periodic(Vector::<1>::new(-1.0), Vector::<1>::new(1.0));
        for rmax in [1.0, 0.9, 0.7, 0.6, 0.45] {
            for at_hi in [true, false] {
                let (x, r) = cloud(300, &d1, rmax / 3.0, 8, at_hi);
                let (grid, _) = check(&x, &r, &d1);
                assert!(grid.dims()[0] <= 4);
            }
        }
        let d2 = Domain::<2>::new(
            Vector::<2>::new(0.0, 0.0),
            Vector::<2>::new(1.0, 1.0),
            [true, false],
        );
        for rmax in [0.5, 0.4, 0.3] {
            for at_hi in [true, false] {
                let (x, r) = cloud(400, &d2, rmax / 3.0, 9, at_hi);
                let (grid, _) = check(&x, &r, &d2);
                assert!(grid.dims()[0] <= 3);
            }
        }
    }

    #[test]
    fn relation_is_symmetric() {
        let d = unit_box::<3>([true, false, true]);
        let (x, r) = cloud(1500, &d, 0.035, 10, true);
        let (_, nl) = check(&x, &r, &d);
        for i in 0..nl.len() {
            for &j in nl.of(i) {
                assert!(
                    nl.of(j as usize).binary_search(&(i as u32)).is_ok(),
                    "{i} -> {j}"
                );
            }
        }
        let d = unit_box::<2>([true, true]);
        let (x, r) = cloud(1500, &d, 0.02, 11, true);
        let (_, nl) = check(&x, &r, &d);
        for i in 0..nl.len() {
            for &j in nl.of(i) {
                assert!(
                    nl.of(j as usize).binary_search(&(i as u32)).is_ok(),
                    "{i} -> {j}"
                );
            }
        }
    }

    #[test]
    fn identical_for_any_thread_count() {
        fn run<const D: usize>(d: &Domain<D>, n: usize, r0: f64, at_hi: bool) {
            let (x, r) = cloud(n, d, r0, 12, at_hi);
            let lists: Vec<NeighbourList> = [1, 2, 3]
                .iter()
                .map(|&k| {
                    let pool = rayon::ThreadPoolBuilder::new()
                        .num_threads(k)
                        .build()
                        .unwrap();
                    pool.install(|| {
                        let mut grid = CellGrid::new();
                        let mut nl = NeighbourList::default();
                        build_lists(&mut grid, &x, &r, d, &mut nl);
                        nl
                    })
                })
                .collect();
            assert!(lists[0].pairs() > n);
            assert_same(&lists[0], &lists[1]);
            assert_same(&lists[0], &lists[2]);
            assert_same(&lists[0], &brute_force(&x, &r, d));
        }
        for at_hi in [true, false] {
            run(&unit_box::<1>([true]), 5000, 0.001, at_hi);
            run(&unit_box::<2>([true, false]), 5000, 0.01, at_hi);
            run(&unit_box::<3>([true, true, true]), 5000, 0.04, at_hi);
        }
    }

    /// Exact lattice (dyadic coordinates, so separations are exact): pairs at exactly the radius
    /// are excluded, pairs across the periodic seam are found.
    #[test]
    fn exact_lattice_boundary_distances() {
        let d = Domain::<2>::new(
            Vector::<2>::new(-1.0, 0.0),
            Vector::<2>::new(1.0, 2.0),
            [true, false],
        );
        let x: Vec<Vector<2>> = (0..32 * 32)
            .map(|i| Vector::<2>::new(-1.0 + 0.0625 * (i % 32) as f64, 0.0625 * (i / 32) as f64))
            .collect();
        let r = vec![0.125; x.len()];
        let (grid, nl) = check(&x, &r, &d);
        assert!(grid.exact_images);
        // Interior particle: 4 at distance 0.0625 and 4 diagonals at 0.088; the ones at exactly
        // 0.125 are out.
        let i = 5 * 32 + 7;
        assert_eq!(nl.of(i).len(), 8);
        // Particle 0 (x = lo) sees particle 31 (x = hi - 0.0625) through the seam.
        assert!(nl.of(0).contains(&31) && nl.of(31).contains(&0));
        let r = vec![0.125f64.next_up(); x.len()];
        let (_, nl) = check(&x, &r, &d);
        assert_eq!(nl.of(i).len(), 12);
    }

    #[test]
    fn cell_order_is_a_permutation_sorted_by_cell() {
        let d = unit_box::<3>([true, false, true]);
        let (x, r) = cloud(2000, &d, 0.04, 13, true);
        let (grid, _) = check(&x, &r, &d);
        let order = grid.cell_order();
        let mut seen = vec![false; x.len()];
        for &i in order {
            assert!(!seen[i as usize]);
            seen[i as usize] = true;
        }
        assert!(seen.iter().all(|&s| s));
        let cells: Vec<u32> = order.iter().map(|&i| grid.cell_of[i as usize]).collect();
        assert!(cells.windows(2).all(|w| w[0] <= w[1]));
        for (c, &id) in order.iter().zip(&cells) {
            assert_eq!(grid.cell_id(&x[*c as usize]), id as usize);
        }

        // Reordering the particles by cell gives the same relation, relabelled.
        let xs: Vec<_> = order.iter().map(|&i| x[i as usize]).collect();
        let rs: Vec<_> = order.iter().map(|&i| r[i as usize]).collect();
        let (_, nl_sorted) = check(&xs, &rs, &d);
        let (_, nl) = check(&x, &r, &d);
        for (s, &i) in order.iter().enumerate() {
            let mut mapped: Vec<u32> = nl_sorted.of(s).iter().map(|&t| order[t as usize]).collect();
            mapped.sort_unstable();
            assert_eq!(mapped, nl.of(i as usize));
        }
    }

    /// Reusing the grid and the output with growing and shrinking particle counts and changing
    /// domains.
    #[test]
    fn reuse_across_calls() {
        let mut grid = CellGrid::<2>::new();
        let mut nl = NeighbourList::default();
        for (step, &(n, periodic)) in [
            (800, [true, true]),
            (100, [false, true]),
            (1300, [true, false]),
            (0, [true, true]),
            (1, [false, false]),
            (257, [true, true]),
        ]
        .iter()
        .enumerate()
        {
            let d = unit_box::<2>(periodic);
            let (x, r) = cloud(n, &d, 0.03, 20 + step as u64, true);
            build_lists(&mut grid, &x, &r, &d, &mut nl);
            assert_same(&nl, &brute_force(&x, &r, &d));
        }
    }

    /// Sparse particles on open axes: the grid stays within the cell cap.
    #[test]
    fn sparse_open_axes_respect_cell_cap() {
        let d = Domain::<3>::new(Vector::<3>::zeros(), Vector::<3>::repeat(1.0), [false; 3]);
        let mut g = Lcg(30);
        let mut x: Vec<Vector<3>> = (0..300)
            .map(|_| Vector::<3>::new(g.next(), g.next(), g.next()) * 1e-2)
            .collect();
        x.push(Vector::<3>::new(1e4, -3e3, 7e3));
        x.push(Vector::<3>::new(1e4 + 5e-4, -3e3, 7e3));
        let r: Vec<f64> = (0..x.len())
            .map(|_| 1e-3 * (1.0 + 2.0 * g.next()))
            .collect();
        let (grid, nl) = check(&x, &r, &d);
        assert!(grid.num_cells() <= 4 * x.len().max(16));
        assert!(grid.cell_edge().iter().all(|&e| e >= 3e-3));
        assert_eq!(nl.of(300), &[301]);
    }

    #[test]
    fn fast_floor() {
        for t in [
            0.0,
            -0.0,
            0.5,
            -0.5,
            1.0,
            -1.0,
            2.999,
            -2.999,
            1e15 + 0.5,
            -1e15 - 0.5,
            1e300,
            -1e300,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ] {
            assert_eq!(floor_i64(t), t.floor() as i64, "{t}");
        }
    }

    #[test]
    fn degenerate_inputs() {
        let d = unit_box::<2>([true, false]);
        // No particles.
        let (_, nl) = check::<2>(&[], &[], &d);
        assert_eq!((nl.len(), nl.pairs(), nl.offsets.clone()), (0, 0, vec![0]));
        // Zero radius: nobody is a neighbour, even coincident particles.
        let x = vec![Vector::<2>::new(0.1, 0.2); 5];
        let (_, nl) = check(&x, &[0.0; 5], &d);
        assert_eq!(nl.pairs(), 0);
        // All particles on one point with a positive radius: everybody else.
        let (_, nl) = check(&x, &[0.1; 5], &d);
        assert_eq!(nl.of(2), &[0, 1, 3, 4]);
        // All particles on a line (zero extent on the open axis).
        let x: Vec<_> = (0..50)
            .map(|i| Vector::<2>::new(-0.5 + 0.03 * i as f64, 0.4))
            .collect();
        let (grid, nl) = check(&x, &[0.05; 50], &d);
        assert_eq!(grid.dims()[1], 1);
        assert_eq!(nl.of(10), &[9, 11]);
    }
}
