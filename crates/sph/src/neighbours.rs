//! Variable-radius neighbour search on a uniform cell grid (dimension-generic, `D` = 1, 2, 3).
//!
//! The relation is symmetric: `j` is a neighbour of `i` iff `j != i` and
//! `|separation(x_i, x_j)| < max(radius_i, radius_j)`, with the minimum image on periodic axes
//! (only the nearest image of a particle is ever considered).
//!
//! [`build_lists`] bins the particles into a [`CellGrid`] whose cell edge is a fraction of a
//! low quantile of the radii (of the radii given to the last [`CellGrid::build_for`], if any),
//! and each particle visits only the cells within its own radius,
//! keeping `j` if `d < r_i`. The pairs with `r_i <= d < r_j` that `j` finds but `i` does not
//! ("one-way" pairs) are collected on the side, transposed with a counting sort in source order,
//! and merged into the lists of their targets. Both sides evaluate the same bits for `d` (the
//! minimum image is symmetric), so the two parts of a list are disjoint and their union is the
//! relation exactly. Callers that keep particles in the order of [`CellGrid::build_for`] for the
//! same radii get lists that come out of the cells already ascending.
//!
//! Per-particle gathers run in parallel over fixed chunks of particles, each chunk writing into
//! its own reusable buffer; the sequential steps (prefix sums, transpose) run in particle order,
//! so the result does not depend on the number of threads. No heap allocation happens per
//! particle; in the steady state (same particle count, step after step) the grid and the output
//! reuse their buffers.
//!
//! The lists equal [`brute_force`] exactly (same floating-point arithmetic per pair) for any
//! input. For them to mean what SPH needs, the caller ensures (this module does not check):
//! - radii are non-negative (a negative or NaN radius acts as 0);
//! - on periodic axes, radii do not exceed [`Domain::max_periodic_radius`] (only the nearest
//!   image of a particle is ever counted; when a search reach covers a whole periodic axis
//!   every cell along it is visited once);
//! - on periodic axes, positions lie in `[lo, hi)` as kept by [`Domain::wrap`] (positions
//!   outside still work, but disable the fast per-cell image shifts for that call).
//!
//! Floating-point margins (relative 1e-6 of a cell edge) assume coordinates are not more than
//! ~1e6 cell edges away from the grid origin.

use crate::domain::{Domain, Vector};
use hydro::math;
use rayon::prelude::*;

/// Particles per parallel work unit in [`build_lists`]. Fixed, so the work split (and the result)
/// never depends on the thread count.
const CHUNK: usize = 256;
/// Hard cap on the number of cells, whatever the particle count.
const MAX_CELLS: usize = 10_000_000;
/// Cells per particle allowed before the cell edge is enlarged.
const CELLS_PER_PARTICLE: usize = 4;
/// Margin (in cell units) on the distance to a stencil cell before the cell is skipped.
const GAP_SAFETY: f64 = 1e-6;
/// Relative margin on a search reach (covers the rounding of `d^2` and of the square root that
/// trims the axis-0 extent of a row of cells).
const REACH_SAFETY: f64 = 1e-6;
/// Quantile of the positive radii that sets the cell edge ...
const EDGE_QUANTILE: f64 = 0.1;
/// ... times this factor. Small cells trim each particle's scan close to its sphere (cells of
/// the largest radius scanned 27 such volumes in 3D); the cost per visited cell caps the gain.
/// Measured (user time, median of 3, one thread, particles reordered by these cells) against
/// the former choice (cells of the largest radius for nearly uniform radii, else 1.25 / 1.0 /
/// 0.5 times the quantile in 3D / 2D / 1D): Sedov 20^3 SSPH 15.9 s -> 9.9 s at 0.5 (0.35:
/// 10.2 s, 0.7: 12.8 s), KH 64^2 SSPH 18.6 s -> 16.6 s (0.35 alike), Sod 3200 unchanged (3.7 s).
const EDGE_FACTOR: f64 = 0.5;
/// Up to this many cells per axis in reach, the cells are tabulated once per particle (else
/// rows along axis 0 are trimmed to the reach one by one).
const STENCIL: usize = 5;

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
    /// Whether per-cell image shifts give the minimum image exactly (see [`CellGrid::bin`]);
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
    /// Scratch for the radius quantile.
    select: Vec<f64>,
    /// The plan of the last [`CellGrid::build_for`], kept by later builds: particles stay in
    /// the order of those cells (up to drift) only while the cells stay the same.
    pinned: Option<Plan>,
    /// Transpose of the one-way pairs: sources giving particle j are
    /// `one_way[one_way_start[j]..one_way_start[j + 1]]`, ascending.
    one_way_start: Vec<usize>,
    /// Counting-sort cursors of the transpose (scratch).
    one_way_cursor: Vec<usize>,
    one_way: Vec<u32>,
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
            select: Vec::new(),
            pinned: None,
            one_way_start: Vec::new(),
            one_way_cursor: Vec::new(),
            one_way: Vec::new(),
        }
    }

    /// Cells per axis of the last build.
    pub fn dims(&self) -> [usize; D] {
        self.dims
    }

    /// Cell edge per axis of the last binning.
    pub fn cell_edge(&self) -> [f64; D] {
        self.edge
    }

    /// Total number of cells of the last build.
    pub fn num_cells(&self) -> usize {
        self.dims.iter().product()
    }

    /// The cell of each particle in the last binning, in particle order.
    pub(crate) fn cells_of(&self) -> &[u32] {
        &self.cell_of
    }

    /// Per cell of the last binning, the centre of its particles' bounding box and how far
    /// from it they reach: the box's largest half-width plus the largest of their radii (from
    /// the squared radii of the last search); a negative reach for an empty cell. Any point
    /// within a particle's radius of it lies within that reach of the centre on every axis.
    pub(crate) fn cell_reach(&self, out: &mut Vec<(Vector<D>, f64)>) {
        (0..self.num_cells())
            .into_par_iter()
            .with_min_len(256)
            .map(|c| {
                let slots = self.cell_start[c] as usize..self.cell_start[c + 1] as usize;
                if slots.is_empty() {
                    return (Vector::<D>::zeros(), -1.0);
                }
                let (mut lo, mut hi, mut r2) = ([f64::INFINITY; D], [f64::NEG_INFINITY; D], 0.0f64);
                for (p, &q2) in self.pos[slots.clone()].iter().zip(&self.rad2[slots]) {
                    for k in 0..D {
                        lo[k] = lo[k].min(p[k]);
                        hi[k] = hi[k].max(p[k]);
                    }
                    r2 = r2.max(q2);
                }
                let centre = Vector::<D>::from_fn(|k, _| 0.5 * (lo[k] + hi[k]));
                let half = (0..D).fold(0.0f64, |a, k| a.max(0.5 * (hi[k] - lo[k])));
                (centre, half + r2.sqrt())
            })
            .collect_into_vec(out);
    }

    /// Bin particles into the cells [`build_lists`] would use for these radii (to reorder
    /// particle arrays by [`CellGrid::cell_order`], so that the next lists need no sorting),
    /// and keep these cells for the following builds until the next call. Which cells a build
    /// uses changes only its speed, never its lists.
    pub fn build_for(&mut self, x: &[Vector<D>], radius: &[f64], domain: &Domain<D>) {
        let rmax = radius.iter().fold(0.0f64, |a, &r| a.max(r));
        let plan = Plan::choose(radius, rmax, &mut self.select);
        self.pinned = Some(plan);
        self.bin(x, plan.edge, domain);
    }

    /// Bin particles into cells of edge at least `h`: counting sort into cells (cell-sorted
    /// index array + cell start offsets).
    ///
    /// Bounds of the grid: the domain box on periodic axes, the particles' bounding box on open
    /// axes. The number of cells is kept at most `max(4 n, 64)` and at most 1e7 by enlarging the
    /// cell edge.
    fn bin(&mut self, x: &[Vector<D>], h: f64, domain: &Domain<D>) {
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

        let mut h = h;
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
            let h_vol = math::powf(vol / cap, 1.0 / f64::from(deff.max(1)));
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
            // particle already lies in its cell's span and a particle's cells reach at most R
            // cells either way on a periodic axis with m >= 2 R + 3 cells: a pair in cells c,
            // c+-r (r <= R) is < (R + 1) edges < L / 2 apart unless the step wraps, in which case
            // it is > L - (R + 1) edges > L / 2 apart, so the minimum image shifts by exactly one
            // L. The search checks R per particle on top of this flag.
            self.exact_images = !wrapped && (0..D).all(|k| !self.periodic[k] || self.dims[k] >= 5);
        }

        counting_sort(
            &self.cell_of,
            ncells,
            (&mut self.cell_start, &mut self.cursor),
            &mut self.order,
        );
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

    /// Cells along axis `k` that overlap `[t - w, t + w]` (`t`, `w` in cell units, `t` in the
    /// frame of the binning, `(x - origin) * inv_edge`): each real cell at most once, ascending.
    /// Also returns the first and last cell of the interval in the frame of `t` (unwrapped).
    #[inline(always)]
    fn axis_cells(&self, k: usize, t: f64, w: f64) -> (AxisCells, i64, i64) {
        let m = self.dims[k] as i64;
        // Clamped so that an infinite reach stays finite (NaN maps to `-bound`).
        let bound = 2.0 * self.dims[k] as f64 + 2.0;
        let lo = floor_clamped(t - w, -bound, 2.0 * bound);
        let hi = floor_clamped(t + w, -bound, 2.0 * bound);
        let mut ax = AxisCells::default();
        if !self.periodic[k] {
            let (a, b) = (lo.max(0), hi.min(m - 1));
            if a <= b {
                ax.runs[0] = (a as usize, b as usize, 0);
                ax.nruns = 1;
            }
        } else if hi - lo + 1 >= m {
            ax.runs[0] = (0, m as usize - 1, 0);
            ax.nruns = 1;
            ax.full = true;
        } else {
            // Real cell `c` is cell `c + unwrap` of the frame; `a <= b < a + m`.
            let a = if (0..m).contains(&lo) {
                lo
            } else if (-m..0).contains(&lo) {
                lo + m
            } else {
                lo.rem_euclid(m)
            };
            let unwrap = lo - a;
            let b = hi - unwrap;
            if b < m {
                ax.runs[0] = (a as usize, b as usize, unwrap);
                ax.nruns = 1;
            } else {
                ax.runs = [
                    (0, (b - m) as usize, unwrap + m),
                    (a as usize, m as usize - 1, unwrap),
                ];
                ax.nruns = 2;
            }
        }
        (ax, lo, hi)
    }

    /// Squared distance from coordinate `t` to the span of cell `u` (both in the frame of `t`,
    /// cell units) along axis `k`, less the rounding margin, in length units squared.
    #[inline(always)]
    fn gap2(&self, k: usize, t: f64, u: i64) -> f64 {
        let u = u as f64;
        let g = ((u - t).max(t - (u + 1.0)) - GAP_SAFETY).max(0.0) * self.edge[k];
        g * g
    }

    /// Image shift along axis `k` of a cell `unwrap` cells from its real index (0 or +-m cells
    /// whenever the shifts are used).
    #[inline(always)]
    fn shift(&self, k: usize, unwrap: i64) -> f64 {
        match unwrap.signum() {
            0 => 0.0,
            -1 => -self.period[k],
            _ => self.period[k],
        }
    }

    /// The search: append to `slab` the particles `j != i` with `d^2 < ri2` (`ri >= 0` the
    /// radius of particle `i` at `xi`, `ri2 = ri * ri`), in the order the cells are visited
    /// (ascending cell id; ascending index within a cell). With `ONE_WAY`, each of them with
    /// `d^2 >= rj2` (which will not find `i` itself) is also appended to the slab's one-way
    /// entries.
    ///
    /// Visits the cells within `ri` (any cell edge), each real cell once: tabulated per axis
    /// when few ([`CellGrid::stencil`]), else row by row with each row trimmed to the reach
    /// ([`CellGrid::rows`]); consecutive cells along axis 0 are scanned as one run of slots.
    /// The minimum image is a fixed shift per cell when that is exact (see
    /// [`CellGrid::bin`]), else it is evaluated per pair by `metric`.
    #[inline]
    fn gather_directed<const ONE_WAY: bool>(
        &self,
        me: u32,
        xi: &[f64; D],
        ri: f64,
        ri2: f64,
        metric: &Metric<D>,
        slab: &mut Slab,
    ) {
        if !(ri2 > 0.0) {
            return; // `d^2 < 0` never holds
        }
        let mut t = [0.0; D];
        let mut axes = [AxisCells::default(); D];
        let mut images = self.exact_images;
        for k in 0..D {
            t[k] = (xi[k] - self.origin[k]) * self.inv_edge[k];
            if self.periodic[k] && !self.in_box(k, xi[k]) {
                // Outside the box (no image shifts then): any frame shifted by whole periods
                // will do, as long as the coordinate lands near the grid.
                t[k] = reduce_periodic(t[k], self.dims[k] as f64);
            }
            let w = ri * (1.0 + REACH_SAFETY) * self.inv_edge[k] + GAP_SAFETY;
            let (ax, lo, hi) = self.axis_cells(k, t[k], w);
            if ax.nruns == 0 {
                return;
            }
            if self.periodic[k] {
                // The particle's cell lies in `lo..=hi` (`exact_images` implies no wrapping),
                // so it is at most `R = hi - lo` cells from any visited cell.
                images &= !ax.full && 2 * (hi - lo) + 3 <= self.dims[k] as i64;
            }
            axes[k] = ax;
        }
        let q = Query {
            me,
            xi,
            t: &t,
            ri,
            ri2,
        };
        // In 1D the single row needs no table.
        let small = D > 1 && axes.iter().all(|ax| ax.len() <= STENCIL);
        match (small, images) {
            (true, true) => self.stencil::<true, ONE_WAY>(&q, &axes, metric, slab),
            (true, false) => self.stencil::<false, ONE_WAY>(&q, &axes, metric, slab),
            (false, true) => self.rows::<true, ONE_WAY>(&q, &axes, metric, slab),
            (false, false) => self.rows::<false, ONE_WAY>(&q, &axes, metric, slab),
        }
    }

    /// The cells of [`CellGrid::gather_directed`] when at most [`STENCIL`] cells per axis are in
    /// reach: per-axis tables of cells, gaps and image shifts, then an odometer over axes
    /// `1..D` (axis 1 fastest, so cell ids ascend); along axis 0 the cells within reach are
    /// merged into runs of consecutive cells.
    #[inline(always)]
    fn stencil<const IMAGES: bool, const ONE_WAY: bool>(
        &self,
        q: &Query<'_, D>,
        axes: &[AxisCells; D],
        metric: &Metric<D>,
        slab: &mut Slab,
    ) {
        let mut cell = [[0usize; STENCIL]; D];
        let mut gap2 = [[0.0f64; STENCIL]; D];
        let mut shift = [[0.0f64; STENCIL]; D];
        let mut len = [0usize; D];
        for k in 0..D {
            let ax = &axes[k];
            let mut n = 0;
            for &(a, b, unwrap) in &ax.runs[..ax.nruns] {
                for c in a..=b {
                    cell[k][n] = c;
                    if !ax.full {
                        gap2[k][n] = self.gap2(k, q.t[k], c as i64 + unwrap);
                    }
                    if IMAGES {
                        shift[k][n] = self.shift(k, unwrap);
                    }
                    n += 1;
                }
            }
            len[k] = n;
        }

        let mut idx = [0usize; D];
        let mut sh = [0.0f64; D];
        loop {
            let mut base = 0;
            let mut outer2 = 0.0;
            for k in 1..D {
                base += cell[k][idx[k]] * self.strides[k];
                outer2 += gap2[k][idx[k]];
                sh[k] = shift[k][idx[k]];
            }
            if outer2 < q.ri2 {
                let mut runs = [(0usize, 0usize, 0.0f64); STENCIL];
                let n0 = len[0];
                let nruns = axis0_runs(
                    &cell[0][..n0],
                    &gap2[0][..n0],
                    &shift[0][..n0],
                    outer2,
                    q.ri2,
                    &mut runs,
                );
                for &(a, b, sh0) in &runs[..nruns] {
                    sh[0] = sh0;
                    self.scan_cells::<IMAGES, ONE_WAY>(
                        q,
                        &sh,
                        base + a..base + b + 1,
                        metric,
                        slab,
                    );
                }
            }
            if !next_cell(&mut idx, &len) {
                return;
            }
        }
    }

    /// The rows of [`CellGrid::gather_directed`]: odometer over the cells of axes `1..D` (axis 1
    /// fastest, so cell ids ascend), skipping rows beyond the reach.
    #[inline(always)]
    fn rows<const IMAGES: bool, const ONE_WAY: bool>(
        &self,
        q: &Query<'_, D>,
        axes: &[AxisCells; D],
        metric: &Metric<D>,
        slab: &mut Slab,
    ) {
        let mut idx = [0usize; D];
        let mut len = [0usize; D];
        for k in 1..D {
            len[k] = axes[k].len();
        }
        let mut sh = [0.0f64; D];
        loop {
            let mut base = 0;
            let mut outer2 = 0.0;
            for k in 1..D {
                let (c, u) = axes[k].cell(idx[k]);
                base += c * self.strides[k];
                if !axes[k].full {
                    outer2 += self.gap2(k, q.t[k], u);
                }
                if IMAGES {
                    sh[k] = self.shift(k, u - c as i64);
                }
            }
            if outer2 < q.ri2 {
                let row = if D == 1 {
                    axes[0]
                } else {
                    let w0 = ((q.ri2 - outer2).sqrt() + REACH_SAFETY * q.ri) * self.inv_edge[0]
                        + GAP_SAFETY;
                    self.axis_cells(0, q.t[0], w0).0
                };
                for &(a, b, unwrap) in &row.runs[..row.nruns] {
                    if IMAGES {
                        sh[0] = self.shift(0, unwrap);
                    }
                    self.scan_cells::<IMAGES, ONE_WAY>(
                        q,
                        &sh,
                        base + a..base + b + 1,
                        metric,
                        slab,
                    );
                }
            }
            if !next_cell(&mut idx, &len) {
                return;
            }
        }
    }

    /// [`CellGrid::scan`] the slots of the consecutive cells `cells` of one row, if any.
    #[inline(always)]
    fn scan_cells<const IMAGES: bool, const ONE_WAY: bool>(
        &self,
        q: &Query<'_, D>,
        sh: &[f64; D],
        cells: std::ops::Range<usize>,
        metric: &Metric<D>,
        slab: &mut Slab,
    ) {
        let s0 = self.cell_start[cells.start] as usize;
        let s1 = self.cell_start[cells.end] as usize;
        if s0 < s1 {
            self.scan::<IMAGES, ONE_WAY>(q, sh, s0..s1, metric, slab);
        }
    }

    /// Test the particles in slots `slots` (consecutive cells of one row) against the query.
    #[inline(always)]
    fn scan<const IMAGES: bool, const ONE_WAY: bool>(
        &self,
        q: &Query<'_, D>,
        sh: &[f64; D],
        slots: std::ops::Range<usize>,
        metric: &Metric<D>,
        slab: &mut Slab,
    ) {
        let js = &self.order[slots.clone()];
        let ps = &self.pos[slots.clone()];
        let rs = &self.rad2[slots.clone()];
        let (dst, one) = slab.reserve(slots.len(), ONE_WAY);
        let (mut w, mut e) = (0usize, 0usize);
        let (me, xi, ri2) = (q.me, q.xi, q.ri2);
        // Branch-free filter: write every candidate, advance only on a hit.
        for ((&j, p), &rj2) in js.iter().zip(ps).zip(rs) {
            let d2 = if IMAGES {
                shifted_dist2(xi, p, sh)
            } else {
                metric.dist2(xi, p)
            };
            let hit = (d2 < ri2) & (j != me);
            dst[w] = j;
            w += usize::from(hit);
            if ONE_WAY {
                one[e] = j;
                e += usize::from(hit & !(d2 < rj2));
            }
        }
        slab.used += w;
        slab.one_used += e;
    }
}

/// One particle's search in [`CellGrid::gather_directed`].
struct Query<'a, const D: usize> {
    me: u32,
    xi: &'a [f64; D],
    /// Position in cell units per axis (frame of the cells visited).
    t: &'a [f64; D],
    /// Radius and squared radius.
    ri: f64,
    ri2: f64,
}

/// Cells of one axis to visit, each real cell once, ascending: up to two runs `(first, last,
/// unwrap)` of consecutive cells `first..=last`; real cell `c` is cell `c + unwrap` in the frame
/// of the query coordinate (`unwrap` is a multiple of the axis's cell count).
#[derive(Clone, Copy, Debug, Default)]
struct AxisCells {
    runs: [(usize, usize, i64); 2],
    nruns: usize,
    /// The reach covers the whole periodic axis: several images may be in range, so no cell is
    /// pruned by distance and the minimum image is evaluated per pair.
    full: bool,
}

impl AxisCells {
    #[inline(always)]
    fn len(&self) -> usize {
        self.runs[..self.nruns]
            .iter()
            .map(|&(a, b, _)| b + 1 - a)
            .sum()
    }

    /// Real cell and frame index of the `q`-th cell.
    #[inline(always)]
    fn cell(&self, q: usize) -> (usize, i64) {
        let (a, b, unwrap) = self.runs[0];
        let (c, unwrap) = if q <= b - a {
            (a + q, unwrap)
        } else {
            let (a1, _, unwrap1) = self.runs[1];
            (a1 + q - (b + 1 - a), unwrap1)
        };
        (c, c as i64 + unwrap)
    }
}

/// Odometer over axes `1..D` (axis 1 fastest, so cell ids ascend): step `idx` to the next
/// combination below `len`; false once every combination has been visited.
#[inline(always)]
fn next_cell<const D: usize>(idx: &mut [usize; D], len: &[usize; D]) -> bool {
    for k in 1..D {
        idx[k] += 1;
        if idx[k] < len[k] {
            return true;
        }
        idx[k] = 0;
    }
    false
}

/// The axis-0 candidate cells `cell` (ascending), less those with
/// `outer2 + gap2 >= reach2`, merged into runs `(first, last, image shift)` of consecutive cells:
/// consecutive cells are consecutive slots. A wrapped cell (the only kind with a nonzero shift,
/// when shifts are used) is never adjacent in index to the others, so each run has one shift.
#[inline(always)]
fn axis0_runs(
    cell: &[usize],
    gap2: &[f64],
    shift: &[f64],
    outer2: f64,
    reach2: f64,
    runs: &mut [(usize, usize, f64)],
) -> usize {
    let mut nruns = 0;
    for ((&c, &g), &s) in cell.iter().zip(gap2).zip(shift) {
        if outer2 + g >= reach2 {
            continue;
        }
        if nruns > 0 && runs[nruns - 1].1 + 1 == c {
            runs[nruns - 1].1 = c;
        } else {
            runs[nruns] = (c, c, s);
            nruns += 1;
        }
    }
    nruns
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

/// Output buffer of one chunk of particles: `data[..used]` holds the chunk's (directed or
/// symmetric) lists, `one_way[..one_used]` the targets of its one-way pairs, `one_counts` their
/// number per particle of the chunk. The buffers only grow, so steady-state calls do not
/// allocate.
#[derive(Clone, Debug, Default)]
struct Slab {
    data: Vec<u32>,
    used: usize,
    one_way: Vec<u32>,
    one_used: usize,
    one_counts: Vec<u32>,
}

impl Slab {
    /// Room for `extra` more entries after `used` (and after `one_used` if `one_way`, else the
    /// second slice is empty).
    #[inline]
    fn reserve(&mut self, extra: usize, one_way: bool) -> (&mut [u32], &mut [u32]) {
        #[inline(always)]
        fn grow(v: &mut Vec<u32>, need: usize) {
            #[cold]
            #[inline(never)]
            fn resize(v: &mut Vec<u32>, need: usize) {
                // every slot up to the new length is written (resident): a slack of 1/8, not
                // of 1 (with which the slabs of Sedov 32^3 took 1.75 times their use)
                let len = need.max(v.len() + v.len() / 8).max(1024);
                v.resize(len, 0);
            }
            if v.len() < need {
                resize(v, need);
            }
        }
        grow(&mut self.data, self.used + extra);
        let one: &mut [u32] = if one_way {
            grow(&mut self.one_way, self.one_used + extra);
            &mut self.one_way[self.one_used..self.one_used + extra]
        } else {
            &mut []
        };
        (&mut self.data[self.used..self.used + extra], one)
    }
}

/// How [`build_lists`] bins.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Plan {
    /// Smallest cell edge for the binning (the cell cap may enlarge it).
    edge: f64,
}

impl Plan {
    /// Cells of [`EDGE_FACTOR`] times a low quantile of the positive finite radii (of the
    /// largest radius `rmax` if there are none).
    fn choose(radius: &[f64], rmax: f64, select: &mut Vec<f64>) -> Self {
        // All radii, not a sample: the quantile (so the cells) must not depend on the
        // particles' order, or reordering by these cells would not reproduce them.
        select.clear();
        select.extend(radius.iter().copied().filter(|r| *r > 0.0 && r.is_finite()));
        if select.is_empty() {
            return Self { edge: rmax };
        }
        let k = ((select.len() - 1) as f64 * EDGE_QUANTILE) as usize;
        let (_, &mut q, _) = select.select_nth_unstable_by(k, f64::total_cmp);
        Self {
            edge: q * EDGE_FACTOR,
        }
    }
}

/// Counting sort of points by cell: given each point's cell `cell[s]` (`< ncells`), fill
/// `start` (length `ncells + 1`) and `order` so that `order[start[c]..start[c + 1]]` are cell
/// c's points, ascending (`cursor` is scratch).
pub(crate) fn counting_sort(
    cell: &[u32],
    ncells: usize,
    (start, cursor): (&mut Vec<u32>, &mut Vec<u32>),
    order: &mut Vec<u32>,
) {
    start.clear();
    start.resize(ncells + 1, 0);
    for &c in cell {
        start[c as usize + 1] += 1;
    }
    for c in 0..ncells {
        start[c + 1] += start[c];
    }
    cursor.clear();
    cursor.extend_from_slice(&start[..ncells]);
    order.resize(cell.len(), 0);
    for (s, &c) in cell.iter().enumerate() {
        let slot = &mut cursor[c as usize];
        order[*slot as usize] = s as u32;
        *slot += 1;
    }
}

/// Merge two ascending lists with no common element into `dst` (of their total length), each
/// entry j written as `map(j)`.
#[inline(always)]
fn merge_disjoint<T>(a: &[u32], b: &[u32], dst: &mut [T], map: impl Fn(u32) -> T) {
    debug_assert_eq!(a.len() + b.len(), dst.len());
    if b.is_empty() {
        for (d, &j) in dst.iter_mut().zip(a) {
            *d = map(j);
        }
        return;
    }
    // Branch-free: an exhausted side reads as `u32::MAX`, above every index.
    let (mut p, mut q) = (0, 0);
    for slot in dst.iter_mut() {
        let x = a.get(p).copied().unwrap_or(u32::MAX);
        let y = b.get(q).copied().unwrap_or(u32::MAX);
        let take_a = x < y;
        *slot = map(if take_a { x } else { y });
        p += usize::from(take_a);
        q += usize::from(!take_a);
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

/// `t` shifted by a whole number of periods `m` into about `[0, m)` (out of line: rare).
#[cold]
#[inline(never)]
fn reduce_periodic(t: f64, m: f64) -> f64 {
    t - m * floor_i64(t / m) as f64
}

/// `floor(t)` of `t` clamped to `[lo, hi]` (NaN gives `lo`), for `-2^51 < lo <= hi < 2^51`:
/// cheaper than [`floor_i64`] (no saturation or NaN fix-ups in the conversion).
#[inline(always)]
fn floor_clamped(t: f64, lo: f64, hi: f64) -> i64 {
    // 1.5 * 2^52: adding it rounds to an integer, held in the low bits of the mantissa.
    const MAGIC: f64 = 6_755_399_441_055_744.0;
    let t = if t > lo { t } else { lo };
    let t = if t < hi { t } else { hi };
    let big = t + MAGIC;
    let nearest = (big.to_bits() as i64).wrapping_sub(MAGIC.to_bits() as i64);
    nearest - i64::from(big - MAGIC > t)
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
/// of i, per-i results concatenated in i order; one-way pairs transposed sequentially in i
/// order), so the result is identical for any thread count. Lists sorted
/// ascending by j. See the module docs for the search and the preconditions.
pub fn build_lists<const D: usize>(
    grid: &mut CellGrid<D>,
    x: &[Vector<D>],
    radius: &[f64],
    domain: &Domain<D>,
    out: &mut NeighbourList,
) {
    let NeighbourList { offsets, indices } = out;
    build_mapped(grid, x, radius, domain, (offsets, indices, 0), &|_, j| j);
}

/// The lists of [`build_lists`] written entry by entry as `map(i, j)` for entry j of i's list:
/// i's entries are `out[offsets[i]..offsets[i + 1]]`. A caller that needs something of every
/// pair (its distance) takes it here, and no index list is kept beside its own.
pub fn build_mapped<T: Copy + Send + Sync, const D: usize>(
    grid: &mut CellGrid<D>,
    x: &[Vector<D>],
    radius: &[f64],
    domain: &Domain<D>,
    (offsets, out, fill): (&mut Vec<usize>, &mut Vec<T>, T),
    map: &(impl Fn(usize, u32) -> T + Sync),
) {
    build_lists_with(grid, x, radius, domain, (offsets, out, fill), map, None);
}

/// [`build_mapped`] with the search plan forced (`None`: chosen from the radii).
fn build_lists_with<T: Copy + Send + Sync, const D: usize>(
    grid: &mut CellGrid<D>,
    x: &[Vector<D>],
    radius: &[f64],
    domain: &Domain<D>,
    (offsets, out, fill): (&mut Vec<usize>, &mut Vec<T>, T),
    map: &(impl Fn(usize, u32) -> T + Sync),
    plan: Option<Plan>,
) {
    assert_eq!(
        x.len(),
        radius.len(),
        "build_lists: x and radius lengths differ"
    );
    let n = x.len();
    // max(r_i, r_j)^2 == max(r_i^2, r_j^2) for r >= 0 (rounding is monotone); clamping negative
    // (or NaN) radii to 0 keeps the contract's `max` exact for them too.
    let sq = |r: f64| {
        let r = r.max(0.0);
        r * r
    };
    let (mut rmin, mut rmax) = (f64::INFINITY, 0.0f64);
    for &r in radius {
        let r = r.max(0.0);
        rmin = rmin.min(r);
        rmax = rmax.max(r);
    }
    let plan = plan
        .or(grid.pinned)
        .unwrap_or_else(|| Plan::choose(radius, rmax, &mut grid.select));
    grid.bin(x, plan.edge, domain);
    grid.rad2.clear();
    grid.rad2
        .extend(grid.order.iter().map(|&i| sq(radius[i as usize])));
    let metric = Metric::new(domain);
    // With equal radii `d < r_i` iff `d < r_j`: no one-way pairs.
    let one_way = rmin < rmax;

    offsets.resize(n + 1, 0);
    offsets[0] = 0;
    let mut chunks = std::mem::take(&mut grid.chunks);
    chunks.resize_with(n.div_ceil(CHUNK), Slab::default);
    {
        let grid = &*grid;
        chunks
            .par_iter_mut()
            .zip(offsets[1..].par_chunks_mut(CHUNK))
            .enumerate()
            .for_each(|(c, (slab, counts))| {
                slab.used = 0;
                slab.one_used = 0;
                slab.one_counts.clear();
                let first = c * CHUNK;
                // One loop per kind of search, so each stays as tight as on its own.
                match one_way {
                    false => fill_chunk(first, counts, slab, |i, slab| {
                        let ri = radius[i].max(0.0);
                        grid.gather_directed::<false>(
                            i as u32,
                            &to_array(&x[i]),
                            ri,
                            ri * ri,
                            &metric,
                            slab,
                        )
                    }),
                    true => fill_chunk(first, counts, slab, |i, slab| {
                        let ri = radius[i].max(0.0);
                        let one_before = slab.one_used;
                        grid.gather_directed::<true>(
                            i as u32,
                            &to_array(&x[i]),
                            ri,
                            ri * ri,
                            &metric,
                            slab,
                        );
                        slab.one_counts.push((slab.one_used - one_before) as u32);
                    }),
                }
            });
    }
    grid.chunks = chunks;
    grid.assemble(offsets, out, fill, map);
}

/// The own part of the rows of `members` (ascending) alone: each member i's particles
/// `j != i` with `d^2 < r_i^2`, ascending, handed to `take(out[c], i, row)` for the members of
/// chunk c (`chunk` members each, in order). The grid is rebinned for the current positions on
/// the cells of the last [`CellGrid::build_for`], so rows of particles kept in that order come
/// out of the cells nearly ascending. The other part of the relation, the pairs only j's
/// radius reaches, is the caller's ([`crate::subset`]).
pub(crate) fn gather_own<T: Send, const D: usize>(
    grid: &mut CellGrid<D>,
    x: &[Vector<D>],
    radius: &[f64],
    domain: &Domain<D>,
    (members, chunk): (&[u32], usize),
    out: &mut [T],
    take: impl Fn(&mut T, usize, &[u32]) + Sync,
) {
    assert_eq!(out.len(), members.len().div_ceil(chunk));
    let plan = match grid.pinned {
        Some(plan) => plan,
        None => {
            let rmax = radius.iter().fold(0.0f64, |a, &r| a.max(r));
            Plan::choose(radius, rmax, &mut grid.select)
        }
    };
    grid.bin(x, plan.edge, domain);
    // the scan reads the squared radii beside the positions, if only for one-way pairs
    grid.rad2.clear();
    grid.rad2.extend(grid.order.iter().map(|&i| {
        let r = radius[i as usize].max(0.0);
        r * r
    }));
    let metric = Metric::new(domain);
    let mut slabs = std::mem::take(&mut grid.chunks);
    slabs.resize_with(out.len(), Slab::default);
    {
        let grid = &*grid;
        slabs
            .par_iter_mut()
            .zip(out.par_iter_mut())
            .zip(members.par_chunks(chunk))
            .for_each(|((slab, t), ms)| {
                for &i in ms {
                    let i = i as usize;
                    slab.used = 0;
                    let ri = radius[i].max(0.0);
                    let xi = to_array(&x[i]);
                    grid.gather_directed::<false>(i as u32, &xi, ri, ri * ri, &metric, slab);
                    sort_small(&mut slab.data[..slab.used]);
                    take(t, i, &slab.data[..slab.used]);
                }
            });
    }
    grid.chunks = slabs;
}

/// Gather the lists of particles `first..first + counts.len()` into `slab` with `gather(i,
/// slab)`, sort each, and store their lengths in `counts`.
#[inline(always)]
fn fill_chunk(
    first: usize,
    counts: &mut [usize],
    slab: &mut Slab,
    mut gather: impl FnMut(usize, &mut Slab),
) {
    for (k, count) in counts.iter_mut().enumerate() {
        let before = slab.used;
        gather(first + k, slab);
        sort_small(&mut slab.data[before..slab.used]);
        *count = slab.used - before;
    }
}

impl<const D: usize> CellGrid<D> {
    /// Concatenate the chunks' lists into `out` as `map(i, j)` (`offsets[1..]` holds the
    /// per-particle counts of the gather, and then the list ends), merging in the transposed
    /// one-way pairs if there are any.
    fn assemble<T: Copy + Send + Sync>(
        &mut self,
        offsets: &mut [usize],
        out: &mut Vec<T>,
        fill: T,
        map: &(impl Fn(usize, u32) -> T + Sync),
    ) {
        let n = offsets.len() - 1;
        let chunks = &self.chunks;
        let total_one: usize = chunks.iter().map(|s| s.one_used).sum();
        if total_one == 0 {
            for i in 0..n {
                offsets[i + 1] += offsets[i];
            }
            out.resize(offsets[n], fill);
            let dst = split_lens(out, chunks.iter().map(|s| s.used));
            let offsets = &*offsets;
            dst.into_par_iter()
                .zip(chunks.par_iter())
                .enumerate()
                .for_each(|(c, (d, s))| {
                    let first = c * CHUNK;
                    let base = offsets[first];
                    for i in first..(first + CHUNK).min(n) {
                        let (lo, hi) = (offsets[i] - base, offsets[i + 1] - base);
                        for (d, &j) in d[lo..hi].iter_mut().zip(&s.data[lo..hi]) {
                            *d = map(i, j);
                        }
                    }
                });
            return;
        }

        // Transpose of the one-way pairs: counting sort by target, filled in source order, so
        // each target's sources are ascending.
        let start = &mut self.one_way_start;
        start.clear();
        start.resize(n + 1, 0);
        for s in chunks {
            for &j in &s.one_way[..s.one_used] {
                start[j as usize + 1] += 1;
            }
        }
        for j in 0..n {
            start[j + 1] += start[j];
        }
        let cursor = &mut self.one_way_cursor;
        cursor.clear();
        cursor.extend_from_slice(&start[..n]);
        let sources = &mut self.one_way;
        sources.resize(total_one, 0);
        for (c, s) in chunks.iter().enumerate() {
            let mut e = 0;
            for (k, &cnt) in s.one_counts.iter().enumerate() {
                let src = (c * CHUNK + k) as u32;
                let cnt = cnt as usize;
                for &j in &s.one_way[e..e + cnt] {
                    let slot = &mut cursor[j as usize];
                    sources[*slot] = src;
                    *slot += 1;
                }
                e += cnt;
            }
        }

        for i in 0..n {
            offsets[i + 1] += offsets[i] + (start[i + 1] - start[i]);
        }
        out.resize(offsets[n], fill);
        let offsets = &*offsets;
        let dst = split_lens(
            out,
            (0..chunks.len()).map(|c| offsets[((c + 1) * CHUNK).min(n)] - offsets[c * CHUNK]),
        );
        let (start, sources) = (&*start, &*sources);
        dst.into_par_iter()
            .zip(chunks.par_iter())
            .enumerate()
            .for_each(|(c, (d, s))| {
                let first = c * CHUNK;
                let base = offsets[first];
                let mut read = 0;
                for i in first..(first + CHUNK).min(n) {
                    let (e0, e1) = (start[i], start[i + 1]);
                    let (lo, hi) = (offsets[i] - base, offsets[i + 1] - base);
                    let own = hi - lo - (e1 - e0);
                    let dst = &mut d[lo..hi];
                    merge_disjoint(&s.data[read..read + own], &sources[e0..e1], dst, |j| {
                        map(i, j)
                    });
                    read += own;
                }
            });
    }
}

/// Split `v` into consecutive parts of lengths `lens` (one per chunk).
fn split_lens<T>(v: &mut [T], lens: impl ExactSizeIterator<Item = usize>) -> Vec<&mut [T]> {
    let mut dst = Vec::with_capacity(lens.len());
    let mut rest = v;
    for len in lens {
        let (head, tail) = rest.split_at_mut(len);
        dst.push(head);
        rest = tail;
    }
    dst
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

    /// The search with cells of the largest radius, whatever the radii (the fewest cells).
    fn check_coarse<const D: usize>(
        x: &[Vector<D>],
        radius: &[f64],
        domain: &Domain<D>,
    ) -> (CellGrid<D>, NeighbourList) {
        let rmax = radius.iter().fold(0.0f64, |a, &r| a.max(r));
        // (the cell counts asserted below assume an edge of at least rmax)
        check_plan(x, radius, domain, directed(rmax * (1.0 + 1e-6)))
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
                let (grid, _) = check_coarse(&x, &r, &d);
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
                let (grid, _) = check_coarse(&x, &r, &d1);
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
                let (grid, _) = check_coarse(&x, &r, &d2);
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
            let (lo, hi) = (-1e9, 1e9);
            let clamped = if t.is_nan() { lo } else { t.clamp(lo, hi) };
            assert_eq!(floor_clamped(t, lo, hi), clamped.floor() as i64, "{t}");
        }
        for k in -3000..3000 {
            let t = k as f64 * 0.37;
            for t in [t, t.next_up(), t.next_down()] {
                assert_eq!(floor_clamped(t, -2e3, 2e3), t.floor() as i64, "{t}");
            }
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

    // ---- Strongly varying radii, forced cell edges ----

    /// [`check`] with the search plan forced.
    fn check_plan<const D: usize>(
        x: &[Vector<D>],
        radius: &[f64],
        domain: &Domain<D>,
        plan: Plan,
    ) -> (CellGrid<D>, NeighbourList) {
        let mut grid = CellGrid::new();
        let mut nl = NeighbourList::default();
        let NeighbourList { offsets, indices } = &mut nl;
        let sink = (offsets, indices, 0);
        build_lists_with(&mut grid, x, radius, domain, sink, &|_, j| j, Some(plan));
        assert_same(&nl, &brute_force(x, radius, domain));
        for i in 0..nl.len() {
            assert!(nl.of(i).windows(2).all(|w| w[0] < w[1]), "list {i} order");
        }
        (grid, nl)
    }

    fn directed(edge: f64) -> Plan {
        Plan { edge }
    }

    /// Radii spread log-uniformly over `[r0, ratio * r0)`, with a few at exactly `r0` and at
    /// the largest value, so that the radius ratio is (nearly) `ratio`.
    fn spread(n: usize, r0: f64, ratio: f64, seed: u64) -> Vec<f64> {
        let mut g = Lcg(seed);
        (0..n)
            .map(|i| match i % 97 {
                3 => r0,
                4 => r0 * ratio.next_down(),
                _ => r0 * math::powf(ratio, g.next()),
            })
            .collect()
    }

    /// Random clouds with radius ratio ~`ratio` against the oracle for each periodicity, with
    /// upper-face particles at `hi` and just below it; the automatic plan must be directed.
    fn directed_matches<const D: usize>(
        cases: &[[bool; D]],
        n: usize,
        r0: f64,
        ratio: f64,
        seed: u64,
    ) {
        for periodic in cases {
            for at_hi in [true, false] {
                let d = unit_box::<D>(*periodic);
                let (x, _) = cloud(n, &d, r0, seed, at_hi);
                let r = spread(n, r0, ratio, seed + 100);
                let mut select = Vec::new();
                let plan = Plan::choose(&r, r0 * ratio, &mut select);
                assert!(plan.edge < 2.0 * r0, "{plan:?}");
                let (grid, nl) = check(&x, &r, &d);
                assert!(nl.pairs() > 2 * n, "too few pairs to be a test");
                let edge = grid.cell_edge();
                assert!(edge.iter().any(|&e| e < 0.5 * r0 * ratio), "{edge:?}");
            }
        }
    }

    #[test]
    fn directed_matches_brute_force_1d() {
        directed_matches::<1>(&[[true], [false]], 700, 0.002, 20.0, 40);
    }

    #[test]
    fn directed_matches_brute_force_2d() {
        let cases = [[true, true], [false, false], [true, false], [false, true]];
        directed_matches::<2>(&cases, 900, 0.02, 12.0, 41);
    }

    #[test]
    fn directed_matches_brute_force_3d() {
        let cases = [
            [true, true, true],
            [false, false, false],
            [true, false, true],
            [false, true, false],
        ];
        directed_matches::<3>(&cases, 1500, 0.05, 8.0, 42);
    }

    /// The search with forced cell edges from far below the smallest radius (reaches of many
    /// cells: trimmed rows) to above the largest (tabulated stencils), on the clouds of
    /// `matches_brute_force` (radius ratio up to 3, many one-way pairs) and with equal radii.
    #[test]
    fn directed_any_cell_edge_matches_brute_force() {
        fn run<const D: usize>(cases: &[[bool; D]], n: usize, r0: f64, seed: u64) {
            for periodic in cases {
                for at_hi in [true, false] {
                    let d = unit_box::<D>(*periodic);
                    let (x, r) = cloud(n, &d, r0, seed, at_hi);
                    // Equal radii too (no one-way pairs possible).
                    let u = vec![2.0 * r0; n];
                    for f in [0.15, 0.6, 1.0, 2.0, 3.5] {
                        let (grid, _) = check_plan(&x, &r, &d, directed(f * r0));
                        let any_periodic = periodic.iter().any(|&p| p);
                        assert_eq!(grid.exact_images, !(at_hi && any_periodic));
                        check_plan(&x, &u, &d, directed(f * r0));
                    }
                }
            }
        }
        run::<1>(&[[true], [false]], 500, 0.004, 50);
        run::<2>(&[[true, true], [true, false], [false, true]], 600, 0.03, 51);
        run::<3>(&[[true, true, true], [false, true, false]], 700, 0.08, 52);
    }

    /// The search on periodic axes with one to a few cells: reaches that cover a whole
    /// axis (every cell once, minimum image per pair) and cells near the seam.
    #[test]
    fn directed_periodic_axes_with_few_cells() {
        let d = Domain::<3>::new(
            Vector::<3>::new(0.0, 0.0, 0.0),
            Vector::<3>::new(1.0, 2.0, 4.0),
            [true, true, true],
        );
        let mut seen = std::collections::BTreeSet::new();
        for (rmax, seed) in [(0.5, 60), (0.3, 61), (0.24, 62)] {
            for at_hi in [true, false] {
                let (x, _) = cloud(500, &d, rmax / 3.0, seed, at_hi);
                let mut r = spread(500, rmax / 10.0, 10.0, seed);
                r[17] = rmax;
                for edge in [1.0, 0.5, 1.0 / 3.0, 0.25, 0.2, 0.07] {
                    let (grid, _) = check_plan(&x, &r, &d, directed(edge));
                    seen.insert(grid.dims()[0]);
                }
            }
        }
        assert!((1..=5).all(|m| seen.contains(&m)), "{seen:?}");

        let d1 = Domain::<1>::periodic(Vector::<1>::new(-1.0), Vector::<1>::new(1.0));
        for at_hi in [true, false] {
            let (x, _) = cloud(300, &d1, 0.1, 63, at_hi);
            let mut r = spread(300, 0.01, 30.0, 64);
            r[5] = 1.0;
            for edge in [2.0, 1.0, 0.6, 0.4, 0.05, 0.003] {
                check_plan(&x, &r, &d1, directed(edge));
            }
        }
        let d2 = Domain::<2>::new(
            Vector::<2>::new(0.0, 0.0),
            Vector::<2>::new(1.0, 1.0),
            [true, false],
        );
        for at_hi in [true, false] {
            let (x, _) = cloud(400, &d2, 0.1, 65, at_hi);
            let mut r = spread(400, 0.02, 20.0, 66);
            r[9] = 0.5;
            for edge in [1.0, 0.4, 0.3, 0.01] {
                check_plan(&x, &r, &d2, directed(edge));
            }
        }
    }

    /// Positions far outside the box on periodic axes (several periods away) still give the
    /// oracle's lists.
    #[test]
    fn directed_positions_outside_the_box() {
        let d = unit_box::<2>([true, false]);
        let (mut x, _) = cloud(600, &d, 0.03, 67, false);
        let r = spread(600, 0.01, 15.0, 68);
        let l = d.hi[0] - d.lo[0];
        for (i, p) in x.iter_mut().enumerate() {
            p[0] += l * ((i % 7) as f64 - 3.0);
        }
        let (grid, _) = check(&x, &r, &d);
        assert!(!grid.exact_images);
        check_plan(&x, &r, &d, directed(0.004));
    }

    /// Exact dyadic lattice with two radii (ratio 10/3): distances exactly at a radius are out,
    /// one-way pairs (inside the large radius only) appear in both lists, also through the
    /// periodic seam.
    #[test]
    fn directed_exact_lattice_boundary_distances() {
        let d = Domain::<2>::new(
            Vector::<2>::new(-1.0, 0.0),
            Vector::<2>::new(1.0, 2.0),
            [true, false],
        );
        let s = 0.0625;
        let x: Vec<Vector<2>> = (0..32 * 32)
            .map(|i| Vector::<2>::new(-1.0 + s * (i % 32) as f64, s * (i / 32) as f64))
            .collect();
        let big = 10 * 32 + 1; // x = lo + s: its disc wraps through the seam
        let mut r = vec![1.5 * s; x.len()];
        r[big] = 5.0 * s;
        let (grid, nl) = check(&x, &r, &d);
        assert!(grid.cell_edge()[0] < 2.0 * s, "directed plan expected");
        // Lattice points with a^2 + b^2 < 25 (strict), less itself.
        assert_eq!(nl.of(big).len(), 68);
        // A small particle 4 spacings away across the seam (one-way: it only lies inside the
        // large radius) lists the large one; one exactly 5 spacings away does not.
        let across = 10 * 32 + 29; // x = lo + 29 s = hi - 3 s: 4 s from `big` through the seam
        assert!(nl.of(across).contains(&(big as u32)));
        assert!(nl.of(big).contains(&(across as u32)));
        let at_radius = 15 * 32 + 1; // 5 s straight up
        assert!(!nl.of(at_radius).contains(&(big as u32)));
        // Interior small particle: 4 axis neighbours and 4 diagonals.
        assert_eq!(nl.of(20 * 32 + 16).len(), 8);
        // Just above the radius, the 12 lattice points at exactly 5 spacings are in.
        r[big] = (5.0 * s).next_up();
        let (_, nl) = check(&x, &r, &d);
        assert_eq!(nl.of(big).len(), 80);
        assert!(nl.of(at_radius).contains(&(big as u32)));
    }

    /// Zero, NaN, one negative and infinite radii among positive ones (the oracle and the
    /// search agree on these as long as no two non-positive radii meet).
    #[test]
    fn directed_degenerate_radii() {
        for periodic in [[false, false], [true, true]] {
            let d = unit_box::<2>(periodic);
            let (x, _) = cloud(500, &d, 0.03, 70, false);
            let mut r = spread(500, 0.01, 8.0, 71);
            for i in (0..500).step_by(13) {
                r[i] = 0.0;
            }
            r[1] = f64::NAN;
            r[2] = f64::NAN;
            r[100] = f64::INFINITY;
            check(&x, &r, &d);
            check_plan(&x, &r, &d, directed(0.01));
            // A negative radius acts as 0 (the oracle agrees while it meets no NaN).
            r[1] = 0.01;
            r[2] = 0.01;
            r[7] = -1.0;
            check(&x, &r, &d);
        }
        // Only one particle with a radius: it and everybody within reach, nothing else.
        let d = unit_box::<3>([true, false, true]);
        let (x, _) = cloud(300, &d, 0.1, 72, true);
        let mut r = vec![0.0; 300];
        r[150] = 0.3;
        let (_, nl) = check(&x, &r, &d);
        for i in 0..300 {
            if i != 150 {
                assert!(nl.of(i).is_empty() || nl.of(i) == [150]);
            }
        }
        assert!(!nl.of(150).is_empty());
    }

    #[test]
    fn directed_identical_for_any_thread_count() {
        fn run<const D: usize>(d: &Domain<D>, n: usize, r0: f64, ratio: f64) {
            let (x, _) = cloud(n, d, r0, 73, false);
            let r = spread(n, r0, ratio, 74);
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
        run(&unit_box::<1>([true]), 5000, 0.0005, 12.0);
        run(&unit_box::<2>([true, false]), 5000, 0.006, 10.0);
        run(&unit_box::<3>([true, true, true]), 5000, 0.03, 8.0);
    }

    /// The benchmark's Sod-like tube: dense and sparse halves with radius ratio 8.
    #[test]
    fn sod_like_tube() {
        let mut x = Vec::new();
        let mut r = Vec::new();
        for (n, lo) in [(800usize, -0.5), (100, 0.5)] {
            let dx = 1.0 / n as f64;
            for i in 0..n {
                x.push(Vector::<1>::new(lo + (i as f64 + 0.5) * dx));
                r.push(1.2 * 3.5 * dx);
            }
        }
        let d = Domain::<1>::periodic(Vector::<1>::new(-0.5), Vector::<1>::new(1.5));
        let (grid, nl) = check(&x, &r, &d);
        assert!(grid.cell_edge()[0] < 1.2 * 3.5 / 800.0);
        // Dense particles see +-4 neighbours, sparse ones +-4 sparse neighbours; at the
        // contacts the sparse radii reach ~30 dense particles (one-way pairs).
        assert_eq!(nl.of(400).len(), 8);
        assert_eq!(nl.of(850).len(), 8);
        assert_eq!(nl.of(799), &[795, 796, 797, 798, 800, 801, 802, 803]);
        assert_eq!(nl.of(0), &[1, 2, 3, 4, 896, 897, 898, 899]);
        assert_eq!(nl.of(800).len(), 34);
    }

    /// Alternating plans, particle counts and domains on one grid and output.
    #[test]
    fn reuse_across_calls_with_varying_radii() {
        let mut grid = CellGrid::<2>::new();
        let mut nl = NeighbourList::default();
        for (step, &(n, periodic, ratio)) in [
            (800, [true, true], 10.0),
            (100, [false, true], 1.0),
            (1300, [true, false], 20.0),
            (0, [true, true], 10.0),
            (1, [false, false], 10.0),
            (700, [true, true], 2.0),
            (257, [true, true], 6.0),
        ]
        .iter()
        .enumerate()
        {
            let d = unit_box::<2>(periodic);
            let (x, _) = cloud(n, &d, 0.03, 80 + step as u64, true);
            let r = spread(n, 0.01, ratio, 90 + step as u64);
            build_lists(&mut grid, &x, &r, &d, &mut nl);
            assert_same(&nl, &brute_force(&x, &r, &d));
        }
    }

    /// After a directed build the cell order is still a permutation sorted by cell.
    #[test]
    fn directed_cell_order_is_sorted_by_cell() {
        let d = unit_box::<3>([true, false, true]);
        let (x, _) = cloud(2000, &d, 0.04, 81, true);
        let r = spread(2000, 0.01, 10.0, 82);
        let (grid, _) = check(&x, &r, &d);
        let order = grid.cell_order();
        let mut seen = vec![false; x.len()];
        for &i in order {
            assert!(!seen[i as usize]);
            seen[i as usize] = true;
        }
        let cells: Vec<u32> = order.iter().map(|&i| grid.cell_of[i as usize]).collect();
        assert!(cells.windows(2).all(|w| w[0] <= w[1]));
        // `build_for` bins into the same cells, so particles reordered by it come out of the
        // cells in ascending order.
        let mut again = CellGrid::new();
        again.build_for(&x, &r, &d);
        assert_eq!(again.dims(), grid.dims());
        assert_eq!(again.cell_order(), order);
        // After the reorder the search bins into the same cells and finds every cell's
        // particles stored in order, so lists come out ascending.
        let xs: Vec<_> = order.iter().map(|&i| x[i as usize]).collect();
        let rs: Vec<_> = order.iter().map(|&i| r[i as usize]).collect();
        let (after, _) = check(&xs, &rs, &d);
        assert_eq!(after.dims(), grid.dims());
        assert!(
            after
                .cell_order()
                .iter()
                .enumerate()
                .all(|(s, &i)| s == i as usize)
        );
    }

    #[test]
    fn build_for_pins_the_cells_of_later_builds() {
        let d = unit_box::<3>([true, false, true]);
        let (x, _) = cloud(2000, &d, 0.04, 83, true);
        let r = spread(2000, 0.2, 2.0, 84);
        let mut grid = CellGrid::new();
        grid.build_for(&x, &r, &d);
        let dims = grid.dims();
        // radii grown by half would choose coarser cells on their own
        let large: Vec<f64> = r.iter().map(|&v| v * 1.5).collect();
        let (fresh, _) = check(&x, &large, &d);
        assert_ne!(fresh.dims(), dims);
        // after build_for the cells stay, and the lists are still the exact relation
        let mut nl = NeighbourList::default();
        build_lists(&mut grid, &x, &large, &d, &mut nl);
        assert_eq!(grid.dims(), dims);
        assert_same(&nl, &brute_force(&x, &large, &d));
    }

    #[test]
    fn plan_choice() {
        let mut select = Vec::new();
        let choose = |r: &[f64], select: &mut Vec<f64>| {
            let hi = r.iter().fold(0.0f64, |a, &b| a.max(b));
            Plan::choose(r, hi, select)
        };
        // Cells from a low quantile of the radii, uniform or not.
        assert_eq!(choose(&[0.1; 10], &mut select).edge, 0.1 * EDGE_FACTOR);
        let r: Vec<f64> = (0..1000).map(|i| 0.01 * (1.0 + (i % 10) as f64)).collect();
        assert_eq!(choose(&r, &mut select).edge, 0.01 * EDGE_FACTOR);
        // A few large radii among uniform ones (a blast's hot bubble) do not enlarge them.
        let mut r = vec![0.1; 1000];
        r[500] = 0.29;
        assert_eq!(choose(&r, &mut select).edge, 0.1 * EDGE_FACTOR);
        // The quantile ignores zero, NaN and infinite radii.
        let p = choose(&[0.0, f64::NAN, 0.5, 0.5, f64::INFINITY], &mut select);
        assert_eq!(p.edge, 0.5 * EDGE_FACTOR);
        // Nothing positive and finite to size cells by: the largest radius.
        assert_eq!(choose(&[0.0, 0.0], &mut select).edge, 0.0);
        assert_eq!(choose(&[], &mut select).edge, 0.0);
    }

    #[test]
    fn sort_and_merge_helpers() {
        let mut g = Lcg(83);
        for len in [0usize, 1, 2, 5, 17, 40, 130] {
            let base: Vec<u32> = (0..len as u32).map(|k| 3 * k + 1).collect();
            // Shuffled, nearly sorted (one swap) and sorted.
            let mut shuffled = base.clone();
            for k in (1..len).rev() {
                shuffled.swap(k, (g.next() * (k + 1) as f64) as usize);
            }
            let mut nearly = base.clone();
            if len > 3 {
                nearly.swap(1, len - 2);
            }
            for mut v in [shuffled, nearly, base.clone()] {
                sort_small(&mut v);
                assert_eq!(v, base);
            }
            // Split into two disjoint ascending lists and merge back.
            let (a, b): (Vec<u32>, Vec<u32>) = base.iter().partition(|_| g.next() < 0.3);
            let mut out = vec![0; len];
            merge_disjoint(&a, &b, &mut out, |j| j);
            assert_eq!(out, base);
            merge_disjoint(&b, &a, &mut out, |j| j);
            assert_eq!(out, base);
        }
    }
}
