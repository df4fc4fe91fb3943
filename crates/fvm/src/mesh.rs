//! The mesh and its driver: a fixed Cartesian grid, unsplit MUSCL-HLLC fluxes, Shu-Osher TVD
//! RK2, CFL time step, health checks. `docs/fvm.md`.
//!
//! Layout: cells in one flat array, axis 0 fastest (`c = i_0 + n_0 (i_1 + n_1 i_2)`), which is
//! also the snapshot order. Each stage runs one flux pass per axis, writing the flux through
//! the lower face of every cell into that axis's own array (each face computed once), then one
//! gather per cell that differences the fluxes, advances the conserved variables, recomputes the
//! primitives and checks them. Both passes run in parallel over fixed chunks of cells, each
//! writing only its own slots; the only reductions are an integer count, a max and a first-index
//! search, none of which depends on the order, so results are identical for any thread count.

use std::sync::Arc;

use rayon::prelude::*;

use hydro::{Domain, Element, FailureReason, Snapshot, Stepper, Totals, Vector};

use crate::hllc::{Gas, face_flux_sloped, half_slope, hllc};
use crate::state::{Cons, Prim};

/// Mesh solver settings.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Config {
    /// Courant number of the unsplit time step `dt = cfl / max_cells sum_d (|v_d| + c) / dx_d`.
    pub cfl: f64,
    /// Worker threads; 0 runs in the caller's rayon pool (the global one unless the caller is
    /// inside `ThreadPool::install`).
    pub threads: usize,
    /// Sub-samples per axis of the initial state in each cell: 1 samples the cell centre;
    /// k > 1 averages the conserved variables over k^D points at the centres of a k^D
    /// sub-grid. The tag is always the centre's.
    pub subsamples: usize,
    /// A step shorter than `dt_floor * |target|` is a failure (timestep collapse).
    pub dt_floor: f64,
}

impl Default for Config {
    fn default() -> Self {
        Self {
            cfl: 0.4,
            threads: 0,
            subsamples: 1,
            dt_floor: 1e-12,
        }
    }
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ConfigError {
    #[error("{name} = {value} is invalid: need {need}")]
    Invalid {
        name: &'static str,
        value: f64,
        need: String,
    },
    #[error("mesh: {0}")]
    Mesh(String),
    #[error("initial state: {0}")]
    State(String),
    #[error("thread pool: {0}")]
    Threads(String),
}

/// Work counters of a run.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Counters {
    /// Cells advanced by a full RK2 step, summed over steps (cells x steps).
    pub cell_updates: u64,
    /// Face fluxes computed (two stages per step, one face per cell and axis).
    pub faces: u64,
    /// Faces whose MUSCL state had a non-positive density or pressure and that were done first
    /// order instead.
    pub fallback_faces: u64,
}

/// Everything that evolves in a run: with the inputs of [`Mesh::new`] it determines the rest of
/// the run bit for bit ([`Mesh::state`], [`Mesh::restore`]).
#[derive(Clone, Debug, PartialEq)]
pub struct MeshState<const D: usize> {
    pub t: f64,
    pub step: u64,
    /// The step the state allows next ([`Mesh::next_dt`]).
    pub dt_next: f64,
    pub counters: Counters,
    /// Conserved variables of every cell (snapshot order).
    pub u: Vec<Cons<D>>,
    pub tag: Vec<u32>,
}

/// Cells within one chunk of the 1D mesh (in 2D and 3D a chunk is one row along axis 0).
const CHUNK_1D: usize = 1024;

/// Index arithmetic of the grid.
#[derive(Clone, Copy, Debug)]
struct Grid<const D: usize> {
    n: [usize; D],
    stride: [usize; D],
    periodic: [bool; D],
    len: usize,
    /// Cells per parallel chunk; every chunk lies within one row along axis 0.
    chunk: usize,
}

impl<const D: usize> Grid<D> {
    /// Coordinate `i + off` along axis `d`: wrapped on a periodic axis, clamped on an open one
    /// (zero-gradient ghost cells: outflow).
    #[inline(always)]
    fn shift(&self, d: usize, i: usize, off: isize) -> usize {
        let n = self.n[d] as isize;
        let j = i as isize + off;
        if (0..n).contains(&j) {
            j as usize
        } else if self.periodic[d] {
            j.rem_euclid(n) as usize
        } else {
            j.clamp(0, n - 1) as usize
        }
    }

    #[inline(always)]
    fn coord(&self, c: usize, d: usize) -> usize {
        (c / self.stride[d]) % self.n[d]
    }

    /// Flat index of cell `c` moved by `off` along axis `d`.
    #[inline(always)]
    fn moved(&self, c: usize, d: usize, off: isize) -> usize {
        let i = self.coord(c, d);
        c - i * self.stride[d] + self.shift(d, i, off) * self.stride[d]
    }

    /// Whether cell `c` is the last along an open axis `d` (its upper face is a boundary).
    #[inline(always)]
    fn at_open_top(&self, c: usize, d: usize) -> bool {
        !self.periodic[d] && self.coord(c, d) + 1 == self.n[d]
    }
}

/// Finite-volume solver on a fixed Cartesian mesh in `D` dimensions.
pub struct Mesh<const D: usize> {
    cfg: Config,
    gamma: f64,
    domain: Domain<D>,
    pool: Option<Arc<rayon::ThreadPool>>,
    grid: Grid<D>,
    dx: Vector<D>,
    inv_dx: [f64; D],
    /// Conserved variables at the start of the step, and the stage state.
    u0: Vec<Cons<D>>,
    u1: Vec<Cons<D>>,
    /// Primitives of `u0` and of the stage state.
    w0: Vec<Prim<D>>,
    w1: Vec<Prim<D>>,
    /// Flux through the lower face of each cell, one array per axis.
    flux: [Vec<Cons<D>>; D],
    /// Half slopes along one axis (scratch of the flux passes beyond axis 0).
    slope: Vec<Prim<D>>,
    tag: Vec<u32>,
    t: f64,
    step: u64,
    dt_next: f64,
    counters: Counters,
}

impl<const D: usize> Mesh<D> {
    /// A mesh of `round(n L_d)` cells along each axis of the domain (at least one), cells of
    /// size `L_d / round(n L_d)`, filled from `initial(x) = (rho, v, p, tag)` at the cell
    /// centres (or averaged over sub-samples, see [`Config::subsamples`]).
    pub fn new(
        domain: Domain<D>,
        gamma: f64,
        n: usize,
        cfg: &Config,
        initial: impl Fn(&Vector<D>) -> (f64, Vector<D>, f64, u32) + Sync,
    ) -> Result<Self, ConfigError> {
        let bad = |name, value: f64, need: &str| ConfigError::Invalid {
            name,
            value,
            need: need.into(),
        };
        if !(gamma.is_finite() && gamma > 1.0) {
            return Err(bad("gamma", gamma, "gamma > 1"));
        }
        if !(cfg.cfl > 0.0 && cfg.cfl <= 1.0) {
            return Err(bad("cfl", cfg.cfl, "0 < cfl <= 1"));
        }
        if cfg.subsamples == 0 {
            return Err(bad("subsamples", 0.0, "at least 1"));
        }
        if !(cfg.dt_floor > 0.0 && cfg.dt_floor < 1.0) {
            return Err(bad("dt_floor", cfg.dt_floor, "0 < dt_floor < 1"));
        }
        if n == 0 {
            return Err(bad("n", 0.0, "at least one cell per unit length"));
        }
        let size = domain.size();
        let mut cells = [0usize; D];
        let mut stride = [0usize; D];
        let mut len = 1usize;
        for d in 0..D {
            if !(size[d].is_finite() && size[d] > 0.0) {
                return Err(ConfigError::Mesh(format!(
                    "domain edge {d} has length {}",
                    size[d]
                )));
            }
            cells[d] = ((size[d] * n as f64).round() as usize).max(1);
            stride[d] = len;
            len = len
                .checked_mul(cells[d])
                .filter(|&l| l <= u32::MAX as usize)
                .ok_or_else(|| ConfigError::Mesh("too many cells".into()))?;
        }
        let dx = Vector::<D>::from_fn(|d, _| size[d] / cells[d] as f64);
        let pool = match cfg.threads {
            0 => None,
            k => Some(Arc::new(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(k)
                    .build()
                    .map_err(|e| ConfigError::Threads(e.to_string()))?,
            )),
        };
        let grid = Grid {
            n: cells,
            stride,
            periodic: domain.periodic,
            len,
            chunk: if D == 1 { CHUNK_1D.min(len) } else { cells[0] },
        };
        let mut mesh = Self {
            cfg: cfg.clone(),
            gamma,
            domain,
            pool,
            grid,
            dx,
            inv_dx: std::array::from_fn(|d| 1.0 / dx[d]),
            u0: Vec::new(),
            u1: vec![Cons::zero(); len],
            w0: Vec::new(),
            w1: vec![Prim::new(0.0, Vector::<D>::zeros(), 0.0); len],
            flux: std::array::from_fn(|_| vec![Cons::zero(); len]),
            slope: vec![Prim::new(0.0, Vector::<D>::zeros(), 0.0); if D > 1 { len } else { 0 }],
            tag: Vec::new(),
            t: 0.0,
            step: 0,
            dt_next: 0.0,
            counters: Counters::default(),
        };
        let k = cfg.subsamples;
        let sub = k.pow(D as u32);
        let centres: Vec<Vector<D>> = (0..len).map(|c| mesh.centre(c)).collect();
        let sampled: Vec<(Cons<D>, u32)> = mesh.run(|| {
            centres
                .par_iter()
                .with_min_len(256)
                .map(|x| {
                    let (rho, v, p, tag) = initial(x);
                    let centre = Prim::new(rho, v, p).cons(gamma);
                    if k == 1 {
                        return (centre, tag);
                    }
                    let mut acc = Cons::zero();
                    for s in 0..sub {
                        let mut q = s;
                        let y = Vector::<D>::from_fn(|d, _| {
                            let j = q % k;
                            q /= k;
                            x[d] + ((j as f64 + 0.5) / k as f64 - 0.5) * dx[d]
                        });
                        let (rho, v, p, _) = initial(&y);
                        acc = acc.add_scaled(1.0, &Prim::new(rho, v, p).cons(gamma));
                    }
                    let w = 1.0 / sub as f64;
                    (
                        Cons {
                            rho: acc.rho * w,
                            m: acc.m * w,
                            e: acc.e * w,
                        },
                        tag,
                    )
                })
                .collect()
        });
        mesh.u0 = sampled.iter().map(|s| s.0).collect();
        mesh.tag = sampled.iter().map(|s| s.1).collect();
        mesh.w0 = mesh.u0.iter().map(|u| u.prim(gamma)).collect();
        let mut signal = 0.0f64;
        for (c, w) in mesh.w0.iter().enumerate() {
            if let Err(r) = check(c, &mesh.u0[c], w) {
                return Err(ConfigError::State(r.to_string()));
            }
            signal = signal.max(signal_speed(w, &mesh.inv_dx, gamma));
        }
        mesh.dt_next = cfg.cfl / signal;
        Ok(mesh)
    }

    fn run<R: Send>(&self, f: impl FnOnce() -> R + Send) -> R {
        match &self.pool {
            Some(p) => p.install(f),
            None => f(),
        }
    }

    /// Centre of cell `c`.
    pub fn centre(&self, c: usize) -> Vector<D> {
        Vector::<D>::from_fn(|d, _| {
            self.domain.lo[d] + (self.grid.coord(c, d) as f64 + 0.5) * self.dx[d]
        })
    }

    pub fn time(&self) -> f64 {
        self.t
    }

    pub fn steps(&self) -> u64 {
        self.step
    }

    /// Number of cells.
    pub fn len(&self) -> usize {
        self.grid.len
    }

    pub fn is_empty(&self) -> bool {
        self.grid.len == 0
    }

    /// Cells along each axis.
    pub fn cells(&self) -> [usize; D] {
        self.grid.n
    }

    /// Cell edge along each axis.
    pub fn cell_size(&self) -> Vector<D> {
        self.dx
    }

    pub fn domain(&self) -> &Domain<D> {
        &self.domain
    }

    pub fn gamma(&self) -> f64 {
        self.gamma
    }

    pub fn config(&self) -> &Config {
        &self.cfg
    }

    /// Threads the passes run on.
    pub fn threads(&self) -> usize {
        self.run(rayon::current_num_threads)
    }

    pub fn counters(&self) -> Counters {
        self.counters
    }

    /// Timestep the next step would take (before clipping to a target time).
    pub fn next_dt(&self) -> f64 {
        self.dt_next
    }

    /// Conserved variables per unit volume of every cell (snapshot order).
    pub fn conserved(&self) -> &[Cons<D>] {
        &self.u0
    }

    /// Primitive variables of every cell (snapshot order).
    pub fn primitives(&self) -> &[Prim<D>] {
        &self.w0
    }

    /// One Shu-Osher TVD RK2 step: `U1 = U0 + dt L(U0)`, `U = (U0 + U1 + dt L(U1)) / 2`.
    fn rk2(&mut self, dt: f64) -> Result<(), FailureReason> {
        let pool = self.pool.clone();
        let mut body = || -> Result<f64, FailureReason> {
            let (g, gamma, inv_dx) = (self.grid, Gas::new(self.gamma), self.inv_dx);
            let mut fallback = flux_passes(&g, &self.w0, &mut self.flux, &mut self.slope, &gamma);
            gather(
                &g,
                &self.flux,
                inv_dx,
                dt,
                &gamma,
                &self.u0,
                &mut self.u1,
                Some(&self.w0),
                &mut self.w1,
                false,
            )?;
            fallback += flux_passes(&g, &self.w1, &mut self.flux, &mut self.slope, &gamma);
            let signal = gather(
                &g,
                &self.flux,
                inv_dx,
                dt,
                &gamma,
                &self.u0,
                &mut self.u1,
                None,
                &mut self.w1,
                true,
            )?;
            self.counters.fallback_faces += fallback;
            Ok(signal)
        };
        let signal = match &pool {
            Some(p) => p.install(body),
            None => body(),
        }?;
        std::mem::swap(&mut self.u0, &mut self.u1);
        std::mem::swap(&mut self.w0, &mut self.w1);
        let n = self.grid.len as u64;
        self.counters.cell_updates += n;
        self.counters.faces += 2 * D as u64 * n;
        self.dt_next = self.cfg.cfl / signal;
        Ok(())
    }

    /// The evolving state, for a checkpoint.
    pub fn state(&self) -> MeshState<D> {
        MeshState {
            t: self.t,
            step: self.step,
            dt_next: self.dt_next,
            counters: self.counters,
            u: self.u0.clone(),
            tag: self.tag.clone(),
        }
    }

    /// Continue from `s`, taken from a mesh built with the same inputs: the run then goes on bit
    /// for bit as the one `s` came from. The primitives are recomputed from the conserved
    /// variables as a step does. On error (wrong lengths, bad clock or cells) the mesh is
    /// unchanged.
    pub fn restore(&mut self, s: MeshState<D>) -> Result<(), ConfigError> {
        let n = self.grid.len;
        if s.u.len() != n || s.tag.len() != n {
            return Err(ConfigError::State(format!(
                "{} cells and {} tags restored into a mesh of {n} cells",
                s.u.len(),
                s.tag.len()
            )));
        }
        if !(s.t.is_finite() && s.dt_next > 0.0 && s.dt_next.is_finite()) {
            return Err(ConfigError::State(format!(
                "restored clock t = {}, dt_next = {}",
                s.t, s.dt_next
            )));
        }
        let w: Vec<Prim<D>> = s.u.iter().map(|u| u.prim(self.gamma)).collect();
        for (c, (u, w)) in s.u.iter().zip(&w).enumerate() {
            check(c, u, w).map_err(|r| ConfigError::State(r.to_string()))?;
        }
        self.t = s.t;
        self.step = s.step;
        self.dt_next = s.dt_next;
        self.counters = s.counters;
        self.u0 = s.u;
        self.w0 = w;
        self.tag = s.tag;
        Ok(())
    }

    /// Current fields in cell order: centres, velocities, cell mass, rho, p, specific internal
    /// energy, cell size (the geometric mean of the edges) and the initial tag of the cell
    /// (the mesh does not advect tags).
    pub fn snapshot(&self) -> Snapshot<D> {
        let vol: f64 = self.dx.iter().product();
        let h = vol.powf(1.0 / D as f64);
        let g1 = self.gamma - 1.0;
        let n = self.grid.len;
        Snapshot {
            t: self.t,
            x: (0..n).map(|c| self.centre(c)).collect(),
            v: self.w0.iter().map(|w| w.v).collect(),
            m: self.u0.iter().map(|u| u.rho * vol).collect(),
            rho: self.w0.iter().map(|w| w.rho).collect(),
            p: self.w0.iter().map(|w| w.p).collect(),
            u: self.w0.iter().map(|w| w.p / (g1 * w.rho)).collect(),
            h: vec![h; n],
            tag: self.tag.clone(),
        }
    }

    /// Conserved totals, summed sequentially in cell order from the conserved variables
    /// (`energy` is the sum of the cells' total energies; `kinetic + internal` equals it to
    /// round-off). Angular momentum is about the origin, with the cell centres.
    pub fn totals(&self) -> Totals {
        let vol: f64 = self.dx.iter().product();
        let mut t = Totals::default();
        for (c, u) in self.u0.iter().enumerate() {
            t.mass += u.rho * vol;
            for (k, mk) in u.m.iter().enumerate() {
                t.momentum[k] += mk * vol;
            }
            let l = hydro::diagnostics::cross3(&self.centre(c), &u.m) * vol;
            for k in 0..3 {
                t.angular_momentum[k] += l[k];
            }
            let kin = 0.5 * u.m.norm_squared() / u.rho * vol;
            t.kinetic += kin;
            t.internal += u.e * vol - kin;
            t.energy += u.e * vol;
        }
        t
    }
}

/// The shared step loop ([`hydro::Stepper::advance_until`]) drives the mesh: `step` is one RK2
/// step, which leaves the mesh at its start on failure.
impl<const D: usize> Stepper for Mesh<D> {
    fn time(&self) -> f64 {
        self.t
    }
    fn steps(&self) -> u64 {
        self.step
    }
    fn next_dt(&self) -> f64 {
        self.dt_next
    }
    fn dt_floor(&self) -> f64 {
        self.cfg.dt_floor
    }
    fn step(&mut self, dt: f64) -> Result<(), FailureReason> {
        self.rk2(dt)
    }
    fn set_clock(&mut self, t: f64, steps: u64) {
        self.t = t;
        self.step = steps;
    }
}

/// `sum_d (|v_d| + c) / dx_d`: the CFL signal of a cell.
#[inline(always)]
fn signal_speed<const D: usize>(w: &Prim<D>, inv_dx: &[f64; D], gamma: f64) -> f64 {
    let c = w.sound_speed(gamma);
    (0..D).map(|d| (w.v[d].abs() + c) * inv_dx[d]).sum()
}

/// Health of a cell: finite conserved variables, positive density and pressure.
fn check<const D: usize>(c: usize, u: &Cons<D>, w: &Prim<D>) -> Result<(), FailureReason> {
    let at = Element::Cell(c);
    if !u.rho.is_finite() {
        return Err(FailureReason::NonFinite {
            field: "density",
            at,
        });
    }
    if !u.m.iter().all(|m| m.is_finite()) {
        return Err(FailureReason::NonFinite {
            field: "momentum",
            at,
        });
    }
    if !u.e.is_finite() {
        return Err(FailureReason::NonFinite {
            field: "energy",
            at,
        });
    }
    if !(u.rho > 0.0) {
        return Err(FailureReason::NonPositiveDensity { at, value: u.rho });
    }
    if !(w.p > 0.0) {
        // finite conserved variables with a positive density give a finite pressure
        return Err(FailureReason::NonPositivePressure { at, value: w.p });
    }
    Ok(())
}

/// All axes' flux passes; returns the number of first-order fallback faces.
fn flux_passes<const D: usize>(
    g: &Grid<D>,
    w: &[Prim<D>],
    flux: &mut [Vec<Cons<D>>; D],
    slope: &mut [Prim<D>],
    gamma: &Gas,
) -> u64 {
    let mut fallback = 0;
    for (d, f) in flux.iter_mut().enumerate() {
        fallback += match d {
            0 => flux_pass::<D, 0>(g, w, f, slope, gamma),
            1 => flux_pass::<D, 1>(g, w, f, slope, gamma),
            2 => flux_pass::<D, 2>(g, w, f, slope, gamma),
            _ => unreachable!("at most three dimensions"),
        };
    }
    fallback
}

/// Flux through the lower face of every cell along axis `DIR`; `slope` is scratch space.
fn flux_pass<const D: usize, const DIR: usize>(
    g: &Grid<D>,
    w: &[Prim<D>],
    out: &mut [Cons<D>],
    slope: &mut [Prim<D>],
    gamma: &Gas,
) -> u64 {
    let chunk = g.chunk;
    if DIR > 0 {
        slope
            .par_chunks_mut(chunk)
            .with_min_len((4096 / chunk).max(1))
            .enumerate()
            .for_each(|(k, out)| {
                let c0 = k * chunk;
                let len = out.len();
                let (m1, p1) = (g.moved(c0, DIR, -1), g.moved(c0, DIR, 1));
                let (wm1, w0, wp1) = (&w[m1..m1 + len], &w[c0..c0 + len], &w[p1..p1 + len]);
                for (j, o) in out.iter_mut().enumerate() {
                    *o = half_slope(&wm1[j], &w0[j], &wp1[j]);
                }
            });
    }
    let slope = &*slope;
    out.par_chunks_mut(chunk)
        .with_min_len((4096 / chunk).max(1))
        .enumerate()
        .map(|(k, out)| {
            let c0 = k * chunk;
            let len = out.len();
            let mut fallback = 0u64;
            if DIR == 0 {
                // along the row: each cell's slope is computed once and serves both its faces
                let nx = g.n[0];
                let i0 = c0 % nx;
                let row = &w[c0 - i0..c0 - i0 + nx];
                let at = |i: usize, off: isize| &row[g.shift(0, i, off)];
                let (mut wl, mut dl) = {
                    let l = at(i0, -1);
                    (*l, half_slope(at(i0, -2), l, &row[i0]))
                };
                for (j, o) in out.iter_mut().enumerate() {
                    let i = i0 + j;
                    let wr = &row[i];
                    let up = if i + 1 < nx { &row[i + 1] } else { at(i, 1) };
                    let dr = half_slope(&wl, wr, up);
                    let (f, fell) = face_flux_sloped(&wl, &dl, wr, &dr, 0, gamma);
                    *o = f;
                    fallback += fell as u64;
                    (wl, dl) = (*wr, dr);
                }
            } else {
                // the whole chunk shares its coordinates along DIR; the half slopes of this
                // axis were computed once per cell into `slope`
                let m1 = g.moved(c0, DIR, -1);
                let (wm1, sm1) = (&w[m1..m1 + len], &slope[m1..m1 + len]);
                let (w0, s0) = (&w[c0..c0 + len], &slope[c0..c0 + len]);
                for (j, o) in out.iter_mut().enumerate() {
                    let (f, fell) = face_flux_sloped(&wm1[j], &sm1[j], &w0[j], &s0[j], DIR, gamma);
                    *o = f;
                    fallback += fell as u64;
                }
            }
            fallback
        })
        .sum()
}

/// Difference the face fluxes of each cell, advance one RK2 stage, recompute and check the
/// primitives. Stage 1 (`second = false`): `U1 = U0 + dt L`, reading the stage input
/// primitives from `w_in`. Stage 2: `U1 = (U0 + U1 + dt L) / 2` in place, the input primitives
/// being `w_out` itself (`w_in = None`; only a cell's own are read). Returns the largest CFL
/// signal of the new state (after stage 2; 0 after stage 1), or the first failing cell's reason.
#[allow(clippy::too_many_arguments)]
fn gather<const D: usize>(
    g: &Grid<D>,
    flux: &[Vec<Cons<D>>; D],
    inv_dx: [f64; D],
    dt: f64,
    gas: &Gas,
    u0: &[Cons<D>],
    u1: &mut [Cons<D>],
    w_in: Option<&[Prim<D>]>,
    w_out: &mut [Prim<D>],
    second: bool,
) -> Result<f64, FailureReason> {
    let chunk = g.chunk;
    let (signal, failure) = u1
        .par_chunks_mut(chunk)
        .zip(w_out.par_chunks_mut(chunk))
        .with_min_len((4096 / chunk).max(1))
        .enumerate()
        .map(|(k, (u1, w_out))| {
            let c0 = k * chunk;
            let len = u1.len();
            // upper neighbours of the chunk's start along the axes beyond 0, and whether the
            // chunk's upper faces there are open boundaries
            let mut up = [0usize; D];
            let mut top = [false; D];
            for d in 1..D {
                up[d] = g.moved(c0, d, 1);
                top[d] = g.at_open_top(c0, d);
            }
            let nx = g.n[0];
            let i0 = c0 % nx;
            let mut signal = 0.0f64;
            for j in 0..len {
                let c = c0 + j;
                let win = match w_in {
                    Some(w) => w[c],
                    None => w_out[j],
                };
                let mut du = Cons::<D>::zero();
                for d in 0..D {
                    let lo = &flux[d][c];
                    let hi = if d == 0 {
                        let i = i0 + j;
                        if i + 1 < nx {
                            flux[0][c + 1]
                        } else if g.periodic[0] {
                            flux[0][c + 1 - nx]
                        } else {
                            hllc(&win, &win, 0, gas)
                        }
                    } else if top[d] {
                        hllc(&win, &win, d, gas)
                    } else {
                        flux[d][up[d] + j]
                    };
                    du = du.add_scaled(-inv_dx[d], &hi.sub(lo));
                }
                let u = if second {
                    let s = u1[j].add_scaled(dt, &du);
                    Cons {
                        rho: 0.5 * (u0[c].rho + s.rho),
                        m: (u0[c].m + s.m) * 0.5,
                        e: 0.5 * (u0[c].e + s.e),
                    }
                } else {
                    u0[c].add_scaled(dt, &du)
                };
                let w = u.prim(gas.gamma);
                if let Err(r) = check(c, &u, &w) {
                    return (signal, Some((c, r)));
                }
                u1[j] = u;
                w_out[j] = w;
                if second {
                    signal = signal.max(signal_speed(&w, &inv_dx, gas.gamma));
                }
            }
            (signal, None)
        })
        .reduce(
            || (0.0, None),
            |a, b| {
                let first = match (a.1, b.1) {
                    (Some(x), Some(y)) => Some(if x.0 <= y.0 { x } else { y }),
                    (x, y) => x.or(y),
                };
                (a.0.max(b.0), first)
            },
        );
    match failure {
        Some((_, r)) => Err(r),
        None => Ok(signal),
    }
}
