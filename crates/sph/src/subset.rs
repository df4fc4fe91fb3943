//! Neighbour rows of a subset of the particles: the active particles of a block step.
//!
//! The relation is that of [`crate::neighbours`]: j is a neighbour of i iff j != i and
//! `d_ij^2 < max(radius_i, radius_j)^2`. Only the rows of the subset ("members") are wanted,
//! but a row needs the particles j whose own radius reaches i, however large. So a row is
//! found in two parts:
//! - the member gathers every particle within its own radius, on the full search's grid and
//!   cells ([`crate::neighbours::gather_own`]);
//! - the one-way pairs, within j's radius but not within i's. A member j has them in its own
//!   gather (d_ij is the same bits from either side). Any other particle j asks a grid of the
//!   members, of cells of their median radius, unless a summed-area table of that grid says
//!   no member lies within its reach (asked first once for j's whole cell of the full
//!   search's grid), and skips the cells whose members all reach as far as it does.
//!
//! A step whose subset is 1 % of the particles then costs about 1 % of a full search plus a
//! binning of every particle and a sweep of table lookups. Both parts run in parallel over
//! fixed chunks and are merged in j order, so the rows are ascending and do not depend on the
//! thread count.

use rayon::prelude::*;

use crate::domain::Vector;
use crate::neighbours::{self, CellGrid};
use crate::smoothing::{Geometry, Near, PairList};

/// Particles per parallel work unit (fixed: the split never depends on the thread count).
const CHUNK: usize = 256;
/// Most cells per binned particle.
const CELLS_PER_PARTICLE: usize = 4;

/// Reusable buffers of the subset search.
#[derive(Clone, Debug, Default)]
pub struct SubsetSearch {
    members: Binned,
    /// Per chunk of members: their own gathers (slot-major, each sorted by j), with counts.
    own: Vec<(Vec<Near>, Vec<u32>)>,
    /// Per chunk of queries: the one-way (slot, near) entries found, in j order.
    one_way: Vec<Vec<(u32, Near)>>,
    /// Members per cell of the members' grid, summed over boxes.
    member_sums: BoxSums,
    /// Each particle's slot among the members (`NONE` for the others).
    slot: Vec<u32>,
    /// Per cell of the members' grid, its members' least radius.
    cell_reach: Vec<f64>,
    /// Per cell of the full search's grid, whether any member lies within its particles' reach.
    full_near: Vec<bool>,
    scratch: Vec<f64>,
}

/// The slot of a particle that is not a member.
const NONE: u32 = u32::MAX;

/// Particles counting-sorted into cells: `order[start[c]..start[c + 1]]` are cell c's (indices
/// into the binned set, ascending within a cell).
#[derive(Clone, Debug, Default)]
struct Binned {
    order: Vec<u32>,
    start: Vec<u32>,
    cell: Vec<u32>,
    cursor: Vec<u32>,
}

/// A uniform grid over the periodic box, and over the binned points' bounding box on open axes.
#[derive(Clone, Copy, Debug)]
struct Cells<const D: usize> {
    origin: [f64; D],
    inv_edge: [f64; D],
    dims: [usize; D],
    strides: [usize; D],
    periodic: [bool; D],
}

impl<const D: usize> Cells<D> {
    /// Cells of edge at least `edge` (enlarged to keep at most [`CELLS_PER_PARTICLE`] per point
    /// of `pts`).
    fn new(geo: &Geometry<'_, D>, pts: impl Iterator<Item = usize> + Clone, edge: f64) -> Self {
        let domain = geo.domain;
        let (mut origin, mut extent) = ([0.0; D], [0.0; D]);
        let count = pts.clone().count();
        for k in 0..D {
            if domain.periodic[k] {
                origin[k] = domain.lo[k];
                extent[k] = domain.hi[k] - domain.lo[k];
            } else {
                let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
                for i in pts.clone() {
                    lo = lo.min(geo.x[i][k]);
                    hi = hi.max(geo.x[i][k]);
                }
                (origin[k], extent[k]) = if lo <= hi { (lo, hi - lo) } else { (0.0, 0.0) };
            }
        }
        let cap = (CELLS_PER_PARTICLE * count).max(64) as f64;
        let mut edge = if edge > 0.0 && edge.is_finite() {
            edge
        } else {
            f64::INFINITY
        };
        let dims_for = |e: f64| -> [usize; D] {
            std::array::from_fn(|k| {
                let m = (extent[k] / e).floor();
                if m >= 1.0 { m.min(cap) as usize } else { 1 }
            })
        };
        let mut dims = dims_for(edge);
        while dims.iter().map(|&m| m as f64).product::<f64>() > cap {
            edge *= 1.25;
            dims = dims_for(edge);
        }
        let mut strides = [1usize; D];
        for k in 1..D {
            strides[k] = strides[k - 1] * dims[k - 1];
        }
        let inv_edge = std::array::from_fn(|k| match extent[k] > 0.0 {
            true => dims[k] as f64 / extent[k],
            false => 0.0,
        });
        Self {
            origin,
            inv_edge,
            dims,
            strides,
            periodic: domain.periodic,
        }
    }

    fn count(&self) -> usize {
        self.dims.iter().product()
    }

    #[inline]
    fn axis(&self, k: usize, x: f64) -> i64 {
        ((x - self.origin[k]) * self.inv_edge[k]).floor() as i64
    }

    fn cell_of(&self, x: &Vector<D>) -> usize {
        (0..D)
            .map(|k| {
                let m = self.dims[k] as i64;
                let c = self.axis(k, x[k]);
                let c = match self.periodic[k] {
                    true => c.rem_euclid(m),
                    false => c.clamp(0, m - 1),
                };
                c as usize * self.strides[k]
            })
            .sum()
    }

    /// Per axis the first and last cell within `reach` of `x`, in the frame of x (a periodic
    /// range may run past the grid's ends: it wraps); `None` if no cell is within reach.
    #[inline]
    fn span(&self, x: &Vector<D>, reach: f64) -> Option<([i64; D], [i64; D])> {
        let (mut lo, mut hi) = ([0i64; D], [0i64; D]);
        // a relative and an absolute margin against rounding at the cell faces
        let w = reach * (1.0 + 1e-9) + 1e-12;
        for k in 0..D {
            let m = self.dims[k] as i64;
            let (a, b) = (self.axis(k, x[k] - w), self.axis(k, x[k] + w));
            (lo[k], hi[k]) = match self.periodic[k] {
                true if b - a + 1 >= m => (0, m - 1),
                true => (a, b),
                false => (a.max(0), b.min(m - 1)),
            };
            if lo[k] > hi[k] {
                return None;
            }
        }
        Some((lo, hi))
    }

    /// Visit each cell within `reach` of `x` once.
    #[inline]
    fn visit(&self, x: &Vector<D>, reach: f64, mut f: impl FnMut(usize)) {
        let Some((lo, hi)) = self.span(x, reach) else {
            return;
        };
        let mut c = lo;
        loop {
            let id: usize = (0..D)
                .map(|k| c[k].rem_euclid(self.dims[k] as i64) as usize * self.strides[k])
                .sum();
            f(id);
            let mut k = 0;
            loop {
                c[k] += 1;
                if c[k] <= hi[k] {
                    break;
                }
                c[k] = lo[k];
                k += 1;
                if k == D {
                    return;
                }
            }
        }
    }
}

/// Point counts of a grid summed over boxes of cells in O(2^D) (a summed-area table): whether
/// any member lies within a particle's reach, before its query walks the cells.
#[derive(Clone, Debug, Default)]
struct BoxSums {
    /// `sum[c]` over the grid padded by one cell below on every axis: the points in the cells
    /// with every coordinate below c's.
    sum: Vec<u32>,
    /// Strides of the padded grid.
    strides: Vec<usize>,
}

impl BoxSums {
    fn build<const D: usize>(&mut self, cells: &Cells<D>, binned: &Binned) {
        let dims: [usize; D] = std::array::from_fn(|k| cells.dims[k] + 1);
        let mut strides = [1usize; D];
        for k in 1..D {
            strides[k] = strides[k - 1] * dims[k - 1];
        }
        self.sum.clear();
        self.sum.resize(dims.iter().product(), 0);
        let mut c = [0usize; D];
        for cell in 0..cells.count() {
            let at: usize = (0..D).map(|k| (c[k] + 1) * strides[k]).sum();
            self.sum[at] = binned.start[cell + 1] - binned.start[cell];
            for (ck, &m) in c.iter_mut().zip(&cells.dims) {
                *ck += 1;
                if *ck < m {
                    break;
                }
                *ck = 0;
            }
        }
        self.strides.clear();
        self.strides.extend_from_slice(&strides);
        // prefix sums along each axis in turn (the padded first row stays zero)
        for k in 0..D {
            for at in 0..self.sum.len() {
                if (at / strides[k]) % dims[k] > 0 {
                    self.sum[at] += self.sum[at - strides[k]];
                }
            }
        }
    }

    /// Whether any point lies in the cells `lo..=hi` (in the grid, per axis).
    fn any_in<const D: usize>(&self, lo: [usize; D], hi: [usize; D]) -> bool {
        let strides = &self.strides;
        let mut total = 0i64;
        for corner in 0..1usize << D {
            let (mut at, mut sign) = (0, 1i64);
            for k in 0..D {
                if corner >> k & 1 == 1 {
                    at += (hi[k] + 1) * strides[k];
                } else {
                    at += lo[k] * strides[k];
                    sign = -sign;
                }
            }
            total += sign * i64::from(self.sum[at]);
        }
        total > 0
    }

    /// Whether any point lies in the cells within `reach` of `x` (ranges that wrap split in
    /// two).
    fn any_near<const D: usize>(&self, cells: &Cells<D>, x: &Vector<D>, reach: f64) -> bool {
        let Some((lo, hi)) = cells.span(x, reach) else {
            return false;
        };
        // per axis up to two ranges in the grid
        let mut parts = [[(0usize, 0usize); 2]; D];
        let mut count = [1usize; D];
        for k in 0..D {
            let m = cells.dims[k] as i64;
            let (a, b) = (lo[k].rem_euclid(m), hi[k].rem_euclid(m));
            if hi[k] - lo[k] + 1 >= m {
                parts[k][0] = (0, m as usize - 1);
            } else if a <= b {
                parts[k][0] = (a as usize, b as usize);
            } else {
                parts[k] = [(a as usize, m as usize - 1), (0, b as usize)];
                count[k] = 2;
            }
        }
        let boxes: usize = count.iter().product();
        (0..boxes).any(|mut b| {
            let (mut l, mut h) = ([0usize; D], [0usize; D]);
            for k in 0..D {
                (l[k], h[k]) = parts[k][b % count[k]];
                b /= count[k];
            }
            self.any_in(l, h)
        })
    }
}

impl Binned {
    /// Counting-sort the points `pts` (in order) into `cells`.
    fn bin<const D: usize>(
        &mut self,
        cells: &Cells<D>,
        x: &[Vector<D>],
        pts: impl Iterator<Item = usize>,
    ) {
        self.cell.clear();
        self.cell.extend(pts.map(|i| cells.cell_of(&x[i]) as u32));
        let cursor = &mut self.cursor;
        neighbours::counting_sort(
            &self.cell,
            cells.count(),
            (&mut self.start, cursor),
            &mut self.order,
        );
    }

    #[inline]
    fn of(&self, cell: usize) -> &[u32] {
        &self.order[self.start[cell] as usize..self.start[cell + 1] as usize]
    }
}

impl SubsetSearch {
    /// Fill `out` with the rows of `members` (ascending particle indices) under `radius`, and
    /// empty rows for every other particle. `grid` is the full search's (see
    /// [`neighbours::gather_own`]).
    pub fn rows<const D: usize>(
        &mut self,
        grid: &mut CellGrid<D>,
        geo: &Geometry<'_, D>,
        radius: &[f64],
        members: &[u32],
        out: &mut PairList,
    ) {
        let n = geo.x.len();
        // the members' grid: cells of their median radius
        self.scratch.clear();
        self.scratch
            .extend(members.iter().map(|&i| radius[i as usize].max(0.0)));
        let edge = match self.scratch.len() {
            0 => 0.0,
            len => {
                *self
                    .scratch
                    .select_nth_unstable_by(len / 2, f64::total_cmp)
                    .1
            }
        };
        let x = geo.x;
        let member_cells = Cells::new(geo, members.iter().map(|&i| i as usize), edge);
        self.members
            .bin(&member_cells, x, members.iter().map(|&i| i as usize));
        let mem = &self.members;
        // each member's own gather (d^2 < r_i^2), ascending in j
        self.own
            .resize_with(members.len().div_ceil(CHUNK), Default::default);
        self.own
            .iter_mut()
            .for_each(|(near, counts)| (near.clear(), counts.clear()).1);
        neighbours::gather_own(
            grid,
            x,
            radius,
            geo.domain,
            (members, CHUNK),
            &mut self.own,
            |(near, counts), i, row| {
                near.extend(row.iter().map(|&j| Near {
                    r: geo.dx_from(&x[i], j as usize).norm(),
                    j,
                }));
                counts.push(row.len() as u32);
            },
        );
        // the one-way pairs: j's radius reaches member i, i's does not reach j. A member j
        // has found them in its own gather (r_ij is symmetric bit for bit); another particle
        // asks the members' grid, unless no member lies within its reach.
        self.member_sums.build(&member_cells, &self.members);
        // Most particles are far from every member: one query per cell of the full search's
        // grid (about 30 particles in 3D) rules out its particles at once.
        let mut reach = Vec::new();
        grid.cell_reach(&mut reach);
        let sums = &self.member_sums;
        reach
            .par_iter()
            .with_min_len(256)
            .map(|(centre, r)| *r >= 0.0 && sums.any_near(&member_cells, centre, *r))
            .collect_into_vec(&mut self.full_near);
        let (full_near, cell_of) = (&self.full_near, grid.cells_of());
        // a cell whose members all reach as far as j cannot hold a one-way pair of j's
        self.cell_reach.clear();
        self.cell_reach.extend((0..member_cells.count()).map(|c| {
            self.members
                .of(c)
                .iter()
                .map(|&s| radius[members[s as usize] as usize])
                .fold(f64::INFINITY, f64::min)
        }));
        self.slot.clear();
        self.slot.resize(n, NONE);
        for (s, &i) in members.iter().enumerate() {
            self.slot[i as usize] = s as u32;
        }
        // where each member's own gather starts in its chunk
        let own_at: Vec<Vec<u32>> = self
            .own
            .iter()
            .map(|(_, counts)| {
                let mut at = 0;
                counts
                    .iter()
                    .map(|&c| {
                        at += c;
                        at - c
                    })
                    .collect()
            })
            .collect();
        let (own, slot, sums) = (&self.own, &self.slot, &self.member_sums);
        let cell_reach = &self.cell_reach;
        self.one_way.resize_with(n.div_ceil(CHUNK), Vec::new);
        self.one_way
            .par_iter_mut()
            .enumerate()
            .for_each(|(c, found)| {
                found.clear();
                for j in c * CHUNK..((c + 1) * CHUNK).min(n) {
                    let rj = radius[j];
                    let sj = slot[j];
                    if sj != NONE {
                        let (chunk, k) = (sj as usize / CHUNK, sj as usize % CHUNK);
                        let at = own_at[chunk][k] as usize;
                        let row = &own[chunk].0[at..at + own[chunk].1[k] as usize];
                        for e in row {
                            let (i, si) = (e.j as usize, slot[e.j as usize]);
                            // i's own gather took j iff d^2 < r_i^2: r well inside r_i
                            // decides without d^2
                            let ri = radius[i];
                            if si == NONE || e.r < ri * (1.0 - 1e-12) {
                                continue;
                            }
                            if !(geo.dx_from(&x[i], j).norm_squared() < ri * ri) {
                                found.push((
                                    si,
                                    Near {
                                        r: e.r,
                                        j: j as u32,
                                    },
                                ));
                            }
                        }
                        continue;
                    }
                    if !full_near[cell_of[j] as usize] || !sums.any_near(&member_cells, &x[j], rj) {
                        continue;
                    }
                    let rj2 = rj * rj;
                    member_cells.visit(&x[j], rj, |cell| {
                        if !(cell_reach[cell] < rj) {
                            return;
                        }
                        for &s in mem.of(cell) {
                            let i = members[s as usize] as usize;
                            let d2 = geo.dx_from(&x[i], j).norm_squared();
                            let ri = radius[i];
                            if d2 < rj2 && !(d2 < ri * ri) {
                                found.push((
                                    s,
                                    Near {
                                        r: d2.sqrt(),
                                        j: j as u32,
                                    },
                                ));
                            }
                        }
                    });
                }
            });
        // merge per member: its own gather and its one-way pairs, both ascending in j
        let mut extra = vec![0usize; members.len()];
        for f in &self.one_way {
            for &(s, _) in f {
                extra[s as usize] += 1;
            }
        }
        let mut one_start = Vec::with_capacity(members.len() + 1);
        let mut total = 0;
        for &e in &extra {
            one_start.push(total);
            total += e;
        }
        let mut one = vec![Near { r: 0.0, j: 0 }; total];
        let mut at = one_start.clone();
        for f in &self.one_way {
            for &(s, e) in f {
                one[at[s as usize]] = e;
                at[s as usize] += 1;
            }
        }
        let own_total: usize = self.own.iter().map(|(v, _)| v.len()).sum();
        let mut near = out.take_entries();
        near.reserve(own_total + total);
        let mut count = Vec::with_capacity(members.len());
        let mut s = 0;
        for (own, counts) in &self.own {
            let mut read = 0;
            for &c in counts {
                let a = &own[read..read + c as usize];
                let b = &one[one_start[s]..one_start[s] + extra[s]];
                if b.is_empty() {
                    // the common case: the member's own gather is its whole row
                    near.extend_from_slice(a);
                } else {
                    let (mut p, mut q) = (0, 0);
                    while p < a.len() || q < b.len() {
                        let take_a = q == b.len() || (p < a.len() && a[p].j < b[q].j);
                        if take_a {
                            near.push(a[p]);
                            p += 1;
                        } else {
                            near.push(b[q]);
                            q += 1;
                        }
                    }
                }
                count.push(a.len() + b.len());
                read += c as usize;
                s += 1;
            }
        }
        out.set_rows(n, members, &count, near);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::domain::Domain;
    use crate::neighbours::{CellGrid, NeighbourList, build_lists};

    fn lcg(seed: &mut u64) -> f64 {
        *seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (*seed >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Rows of a random subset, of a cluster and of all particles equal the full search's
    /// rows of those particles, with radii spread over a factor 8 and periodic and open axes.
    fn matches_full<const D: usize>(domain: Domain<D>) {
        let mut seed = 7;
        let n = 600;
        let x: Vec<Vector<D>> = (0..n)
            .map(|_| Vector::<D>::from_fn(|_, _| lcg(&mut seed)))
            .collect();
        let radius: Vec<f64> = (0..n)
            .map(|_| 0.04 + 0.28 * lcg(&mut seed).powi(4))
            .collect();
        let some: Vec<u32> = (0..n as u32).filter(|_| lcg(&mut seed) < 0.1).collect();
        // a cluster at the low end of the first axis: most other particles reach no member
        // (their queries are skipped), and on a periodic axis some reach one across the wrap
        let corner: Vec<u32> = (0..n as u32).filter(|&i| x[i as usize][0] < 0.15).collect();
        let geo = Geometry::new(&x, &domain);
        let mut full = NeighbourList::default();
        build_lists(&mut CellGrid::new(), &x, &radius, &domain, &mut full);
        let mut search = SubsetSearch::default();
        // cells chosen from the radii, and cells pinned by an earlier build for other radii
        let mut pinned = CellGrid::new();
        let wider: Vec<f64> = radius.iter().map(|r| 1.7 * r).collect();
        pinned.build_for(&x, &wider, &domain);
        let cases = [some, corner, (0..n as u32).collect()];
        for (members, grid) in cases
            .iter()
            .flat_map(|m| [(m, CellGrid::new()), (m, pinned.clone())])
        {
            let mut grid = grid;
            let mut rows = PairList::default();
            search.rows(&mut grid, &geo, &radius, members, &mut rows);
            assert_eq!(rows.len(), n);
            for (i, xi) in x.iter().enumerate() {
                let got: Vec<u32> = rows.of(i).iter().map(|e| e.j).collect();
                if members.binary_search(&(i as u32)).is_ok() {
                    assert_eq!(got, full.of(i), "row of {i}");
                    for e in rows.of(i) {
                        let (r, j) = (e.r, e.j);
                        assert_eq!(r, geo.dx_from(xi, j as usize).norm());
                    }
                } else {
                    assert!(got.is_empty());
                }
            }
        }
    }

    #[test]
    fn subset_rows_equal_the_full_search() {
        matches_full(Domain::periodic(
            Vector::<2>::zeros(),
            Vector::<2>::repeat(1.0),
        ));
        matches_full(Domain::new(
            Vector::<3>::zeros(),
            Vector::<3>::repeat(1.0),
            [true, false, true],
        ));
        matches_full(Domain::new(
            Vector::<1>::zeros(),
            Vector::<1>::repeat(1.0),
            [false],
        ));
    }
}
