//! The mesh and its driver: a fixed Cartesian grid, unsplit MUSCL-HLLC fluxes, Shu-Osher TVD
//! RK2, CFL time step, health checks. `docs/fvm.md`.
//!
//! Cells are numbered axis 0 fastest (`c = i_0 + n_0 (i_1 + n_1 i_2)`, the snapshot order) and
//! stored by rows along axis 0 as structures of arrays ([`crate::kernel`]). Each stage is one
//! parallel pass over blocks of rows ([`Plan`]) that, row by row, computes the half slopes and
//! face fluxes along axes 1 and 2 just before they are needed (kept in small ring buffers of
//! rows, so they never go to memory), the row's faces along axis 0, differences the fluxes,
//! advances the conserved variables, recomputes the primitives and checks them. A task writes
//! only its own rows; faces on the border of two tasks or blocks are computed by both (a face
//! is a pure function of its cells, so both get the same bits) and counted by the task owning
//! the cell above. The only reductions are an integer count, a max and a first-index search,
//! none of which depends on the order, so results are identical for any thread count and any
//! split into tasks.

use hydro::math;
use std::sync::Arc;

use rayon::prelude::*;

use hydro::{Domain, Element, FailureReason, Snapshot, Stepper, Totals, Vector};

use crate::hllc::Gas;
use crate::kernel::{self, Row, RowMut, U};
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

/// Index arithmetic of the grid.
#[derive(Clone, Copy, Debug)]
struct Grid<const D: usize> {
    n: [usize; D],
    stride: [usize; D],
    periodic: [bool; D],
    len: usize,
}

/// Rows per parallel task at least (a few thousand cells).
fn min_rows(nx: usize) -> usize {
    (4096 / nx).max(1)
}

impl<const D: usize> Grid<D> {
    /// Values in the storage of one row (`D + 2` components of `n[0]` cells).
    fn block(&self) -> usize {
        (D + 2) * self.n[0]
    }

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

    fn coord(&self, c: usize, d: usize) -> usize {
        (c / self.stride[d]) % self.n[d]
    }

    /// Row `r` moved by `off` along axis `d >= 1`.
    fn row_moved(&self, r: usize, d: usize, off: isize) -> usize {
        let rs = self.stride[d] / self.n[0];
        let i = (r / rs) % self.n[d];
        r - i * rs + self.shift(d, i, off) * rs
    }
}

/// Cell `c` of a row-blocked structure of arrays.
fn get<const D: usize>(data: &[f64], nx: usize, c: usize) -> (f64, Vector<D>, f64) {
    let base = (c / nx) * (D + 2) * nx + c % nx;
    (
        data[base],
        Vector::<D>::from_fn(|k, _| data[base + (k + 1) * nx]),
        data[base + (D + 1) * nx],
    )
}

fn set<const D: usize>(data: &mut [f64], nx: usize, c: usize, a: f64, v: &Vector<D>, b: f64) {
    let base = (c / nx) * (D + 2) * nx + c % nx;
    data[base] = a;
    for k in 0..D {
        data[base + (k + 1) * nx] = v[k];
    }
    data[base + (D + 1) * nx] = b;
}

/// Conserved variables (row-blocked, [`crate::kernel`]) from per-cell ones, with their
/// primitives computed as a step computes them.
fn to_fields<const D: usize>(u: &[Cons<D>], nx: usize, gamma: f64) -> (Vec<f64>, Vec<f64>) {
    let mut uf = vec![0.0; (D + 2) * u.len()];
    let mut wf = vec![0.0; (D + 2) * u.len()];
    for (c, u) in u.iter().enumerate() {
        set(&mut uf, nx, c, u.rho, &u.m, u.e);
        let w = kernel::prim(&U::splat(u.rho, u.m.into(), u.e), gamma);
        let (rho, v, p) = w.lane(0);
        set(&mut wf, nx, c, rho, &Vector::<D>::from(v), p);
    }
    (uf, wf)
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
    /// Conserved variables at the start of the step, and the stage state (row-blocked
    /// structures of arrays, [`crate::kernel`]).
    u0: Vec<f64>,
    u1: Vec<f64>,
    /// Primitives of `u0`, of the first stage and of the step's result.
    w0: Vec<f64>,
    w1: Vec<f64>,
    w2: Vec<f64>,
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
            // one thread asked for on the sole worker of the caller's pool: run in place, with
            // no hand-off per pass (as `sph::pool::Pool`)
            1 if rayon::current_thread_index().is_some() && rayon::current_num_threads() == 1 => {
                None
            }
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
            u1: vec![0.0; (D + 2) * len],
            w0: Vec::new(),
            w1: vec![0.0; (D + 2) * len],
            w2: vec![0.0; (D + 2) * len],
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
        let u: Vec<Cons<D>> = sampled.iter().map(|s| s.0).collect();
        mesh.tag = sampled.iter().map(|s| s.1).collect();
        (mesh.u0, mesh.w0) = to_fields(&u, cells[0], gamma);
        let mut signal = 0.0f64;
        for (c, u) in u.iter().enumerate() {
            let w = mesh.prim(c);
            if let Err(r) = check(c, u, &w) {
                return Err(ConfigError::State(r.to_string()));
            }
            signal = signal.max(signal_speed(&w, &mesh.inv_dx, gamma));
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

    /// Conserved variables per unit volume of cell `c` (snapshot order).
    pub fn cons(&self, c: usize) -> Cons<D> {
        let (rho, m, e) = get(&self.u0, self.grid.n[0], c);
        Cons { rho, m, e }
    }

    /// Primitive variables of cell `c`.
    pub fn prim(&self, c: usize) -> Prim<D> {
        let (rho, v, p) = get(&self.w0, self.grid.n[0], c);
        Prim { rho, v, p }
    }

    /// Conserved variables per unit volume of every cell (snapshot order).
    pub fn conserved(&self) -> Vec<Cons<D>> {
        (0..self.grid.len).map(|c| self.cons(c)).collect()
    }

    /// Primitive variables of every cell (snapshot order).
    pub fn primitives(&self) -> Vec<Prim<D>> {
        (0..self.grid.len).map(|c| self.prim(c)).collect()
    }

    /// One Shu-Osher TVD RK2 step: `U1 = U0 + dt L(U0)`, `U = (U0 + U1 + dt L(U1)) / 2`.
    fn rk2(&mut self, dt: f64) -> Result<(), FailureReason> {
        let pool = self.pool.clone();
        let mut body = || -> Result<f64, FailureReason> {
            let (g, gas, inv_dx) = (&self.grid, Gas::new(self.gamma), self.inv_dx);
            let (fell, _) = stage::<D, false>(
                g,
                inv_dx,
                dt,
                &gas,
                &self.u0,
                &mut self.u1,
                &self.w0,
                &mut self.w1,
            )?;
            let (fell2, signal) = stage::<D, true>(
                g,
                inv_dx,
                dt,
                &gas,
                &self.u0,
                &mut self.u1,
                &self.w1,
                &mut self.w2,
            )?;
            self.counters.fallback_faces += fell + fell2;
            Ok(signal)
        };
        let signal = match &pool {
            Some(p) => p.install(body),
            None => body(),
        }?;
        std::mem::swap(&mut self.u0, &mut self.u1);
        std::mem::swap(&mut self.w0, &mut self.w2);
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
            u: self.conserved(),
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
        let nx = self.grid.n[0];
        let (u, w) = to_fields(&s.u, nx, self.gamma);
        for (c, uc) in s.u.iter().enumerate() {
            let (rho, v, p) = get(&w, nx, c);
            check(c, uc, &Prim { rho, v, p }).map_err(|r| ConfigError::State(r.to_string()))?;
        }
        self.t = s.t;
        self.step = s.step;
        self.dt_next = s.dt_next;
        self.counters = s.counters;
        self.u0 = u;
        self.w0 = w;
        self.tag = s.tag;
        Ok(())
    }

    /// Current fields in cell order: centres, velocities, cell mass, rho, p, specific internal
    /// energy, cell size (the geometric mean of the edges) and the initial tag of the cell
    /// (the mesh does not advect tags).
    pub fn snapshot(&self) -> Snapshot<D> {
        let vol: f64 = self.dx.iter().product();
        let h = math::powf(vol, 1.0 / D as f64);
        let g1 = self.gamma - 1.0;
        let n = self.grid.len;
        let w = self.primitives();
        Snapshot {
            t: self.t,
            x: (0..n).map(|c| self.centre(c)).collect(),
            v: w.iter().map(|w| w.v).collect(),
            m: (0..n).map(|c| self.cons(c).rho * vol).collect(),
            rho: w.iter().map(|w| w.rho).collect(),
            p: w.iter().map(|w| w.p).collect(),
            u: w.iter().map(|w| w.p / (g1 * w.rho)).collect(),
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
        for (c, u) in self.conserved().iter().enumerate() {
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

/// The `n_0 + 1` faces of row `w` along axis 0 into `out`, with `s` as scratch for the half
/// slopes; returns the fallbacks among the lower faces of the cells (the last face is the
/// upper boundary: on a periodic axis the first face again, on an open one `hllc(w, w)` of
/// the last cell).
fn x_faces<const D: usize>(
    g: &Grid<D>,
    w: &Row<D>,
    s: &mut RowMut<D>,
    out: &mut RowMut<D>,
    gas: &Gas,
) -> u64 {
    let nx = g.n[0];
    let at = |i: usize, off: isize| w.w1(g.shift(0, i, off));
    // half slopes; the end cells' neighbours wrap or are clamped
    if nx >= 3 {
        let k = nx - 2;
        kernel::slopes(&w.sub(0, k), &w.sub(1, k), &w.sub(2, k), &mut s.sub(1, k));
    }
    for i in [0, nx - 1] {
        s.set_w1(i, &kernel::half_slope(&at(i, -1), &at(i, 0), &at(i, 1)));
    }
    let sr = s.as_row();
    let mut fell = 0;
    if nx >= 2 {
        let k = nx - 1;
        fell += kernel::faces::<D, 0>(
            &w.sub(0, k),
            &sr.sub(0, k),
            &w.sub(1, k),
            &sr.sub(1, k),
            &mut out.sub(1, k),
            gas,
        );
    }
    // face 0: the cell below is a ghost on an open axis, with a slope of its own
    let l = at(0, -1);
    let dl = kernel::half_slope(&at(0, -2), &l, &at(0, 0));
    let (f, bad) = kernel::face::<D, 0>(&l, &dl, &w.w1(0), &sr.w1(0), gas);
    out.set_u1(0, &f);
    fell += bad.count(1);
    if g.periodic[0] {
        out.copy(0, nx);
    } else {
        let c = w.w1(nx - 1);
        out.set_u1(nx, &kernel::hllc::<D, 0>(&c, &c, gas));
    }
    fell
}

/// How a stage is split into parallel tasks. A task owns consecutive rows: a run of rows along
/// axis 1 in 2D, a run of whole planes along axis 2 in 3D (the last run may be shorter). It
/// walks them in blocks of at most `block` rows along axis 1, each block sliding up axis 1 and,
/// in 3D, up axis 2 through the task's planes, so that the half slopes and face fluxes along
/// axes 1 and 2 are computed just before the rows that use them and stay in cache (ring buffers
/// of rows, [`Scratch`]). Results do not depend on the plan: every face is a pure function of
/// its cells, and faces between tasks or blocks are computed on both sides.
#[derive(Clone, Copy, Debug)]
struct Plan {
    /// Cells along axes 1 and 2 (1 for an axis the mesh does not have).
    n1: usize,
    n2: usize,
    /// Rows along axis 1 per task (1D, 2D) or planes along axis 2 per task (3D).
    per_task: usize,
    /// Rows along axis 1 per block.
    block: usize,
    /// Whether the tasks are runs of planes (3D).
    planes: bool,
}

impl Plan {
    fn new<const D: usize>(g: &Grid<D>) -> Self {
        let n1 = if D > 1 { g.n[1] } else { 1 };
        let n2 = if D > 2 { g.n[2] } else { 1 };
        let (nx, min) = (g.n[0], min_rows(g.n[0]));
        if D > 2 {
            // the rings along axis 2 hold about 2 x 80 kB (cache-sized), 16 planes per task
            // make the faces computed twice along axis 2 a sixteenth of them
            let block = (2048 / nx).max(4).min(n1);
            let per_task = 16.max(min.div_ceil(n1)).min(n2);
            Self {
                n1,
                n2,
                per_task,
                block,
                planes: true,
            }
        } else {
            let per_task = 64.max(min).min(n1);
            Self {
                n1,
                n2,
                per_task,
                block: per_task,
                planes: false,
            }
        }
    }

    /// Rows of storage per task.
    fn task_rows(&self) -> usize {
        if self.planes {
            self.per_task * self.n1
        } else {
            self.per_task
        }
    }
}

/// Scratch rows of a task (one set per thread, reused): the `n_0 + 1` faces of a row along
/// axis 0; two rows of half slopes and two of face fluxes along axis 1 (the current row's
/// and the next one's); along axis 2 a ring of `block + 1` rows each of half slopes and of
/// face fluxes (the block's rows in the current plane and those of the next plane already
/// done). Every value is written before it is read.
#[derive(Default)]
struct Scratch {
    fx: Vec<f64>,
    s1: Vec<f64>,
    f1: Vec<f64>,
    s2: Vec<f64>,
    f2: Vec<f64>,
}

thread_local! {
    static SCRATCH: std::cell::RefCell<Scratch> = std::cell::RefCell::default();
}

/// Row `k` of a scratch buffer.
#[inline(always)]
fn slot<const D: usize>(v: &[f64], k: usize, nx: usize) -> Row<'_, D> {
    let blk = (D + 2) * nx;
    Row::of(&v[k * blk..(k + 1) * blk], nx)
}

#[inline(always)]
fn slot_mut<const D: usize>(v: &mut [f64], k: usize, nx: usize) -> RowMut<'_, D> {
    let blk = (D + 2) * nx;
    RowMut::of(&mut v[k * blk..(k + 1) * blk], nx)
}

/// One RK2 stage over every cell: per row the faces along each axis, the difference of the
/// face fluxes of each cell, the new conserved variables, their primitives and their check.
/// Stage 1 (`SECOND = false`): `U1 = U0 + dt L`; stage 2: `U1 = (U0 + U1 + dt L) / 2` in place.
/// `w_in` are the primitives of the stage's input, `w_out` receives the new ones. Returns the
/// fallback faces (each face counted once: the lower faces of the cells, the open upper
/// boundaries have none) and the largest CFL signal of the new state (after stage 2; 0 after
/// stage 1), or the first failing cell's reason.
#[allow(clippy::too_many_arguments)]
fn stage<const D: usize, const SECOND: bool>(
    g: &Grid<D>,
    inv_dx: [f64; D],
    dt: f64,
    gas: &Gas,
    u0: &[f64],
    u1: &mut [f64],
    w_in: &[f64],
    w_out: &mut [f64],
) -> Result<(u64, f64), FailureReason> {
    let plan = Plan::new(g);
    let (nx, blk) = (g.n[0], g.block());
    let chunk = plan.task_rows() * blk;
    let (fell, signal, failure) = u1
        .par_chunks_mut(chunk)
        .zip(w_out.par_chunks_mut(chunk))
        .enumerate()
        .map(|(t, (u1, w_out))| {
            SCRATCH.with(|sc| {
                let mut sc = sc.borrow_mut();
                let sc = &mut *sc;
                sc.fx.resize((nx + 1) * (D + 2), 0.0);
                let (n1, n2) = if D > 1 { (2 * blk, 0) } else { (0, 0) };
                let n2 = if D > 2 { (plan.block + 1) * blk } else { n2 };
                for (v, n) in [
                    (&mut sc.s1, n1),
                    (&mut sc.f1, n1),
                    (&mut sc.s2, n2),
                    (&mut sc.f2, n2),
                ] {
                    v.resize(n, 0.0);
                }
                task::<D, SECOND>(g, &plan, t, sc, gas, inv_dx, dt, u0, u1, w_in, w_out)
            })
        })
        .reduce(
            || (0, 0.0, None),
            |a, b| {
                let first = match (a.2, b.2) {
                    (Some(x), Some(y)) => Some(if x.0 <= y.0 { x } else { y }),
                    (x, y) => x.or(y),
                };
                (a.0 + b.0, a.1.max(b.1), first)
            },
        );
    match failure {
        Some((_, r)) => Err(r),
        None => Ok((fell, signal)),
    }
}

/// Task `t` of [`stage`] ([`Plan`]): `u1` and `w_out` are its rows.
#[allow(clippy::too_many_arguments)]
fn task<const D: usize, const SECOND: bool>(
    g: &Grid<D>,
    plan: &Plan,
    t: usize,
    sc: &mut Scratch,
    gas: &Gas,
    inv_dx: [f64; D],
    dt: f64,
    u0: &[f64],
    u1: &mut [f64],
    w_in: &[f64],
    w_out: &mut [f64],
) -> (u64, f64, Option<(usize, FailureReason)>) {
    let (nx, blk) = (g.n[0], g.block());
    let Plan { n1, n2, block, .. } = *plan;
    // rows i1 in a..b of the planes i2 in c..e
    let (a, b, c, e) = if plan.planes {
        let c = t * plan.per_task;
        (0, n1, c, (c + plan.per_task).min(n2))
    } else {
        let a = t * plan.per_task;
        (a, (a + plan.per_task).min(n1), 0, 1)
    };
    let first = a + n1 * c;
    let row = |r: usize| Row::<D>::of(&w_in[r * blk..(r + 1) * blk], nx);
    // the half slopes along axis `d` of row `r` into `out`
    let slopes = |r: usize, d: usize, out: &mut RowMut<D>| {
        let (m1, p1) = (g.row_moved(r, d, -1), g.row_moved(r, d, 1));
        kernel::slopes(&row(m1), &row(r), &row(p1), out);
    };
    let Scratch { fx, s1, f1, s2, f2 } = sc;
    let (mut fell, mut signal) = (0u64, 0.0f64);
    let mut failure: Option<(usize, FailureReason)> = None;
    let mut a1 = a;
    while a1 < b {
        let b1 = (a1 + block).min(b);
        let m = b1 - a1;
        if D > 2 {
            // slopes and lower faces along axis 2 of the block's rows in plane c into slots
            // 0..m (slot m is free until the first upper faces); on an open axis the cell below
            // the bottom row is that row, with its own slope
            for i1 in a1..b1 {
                let (r, k) = (i1 + n1 * c, i1 - a1);
                let lo = g.row_moved(r, 2, -1);
                slopes(lo, 2, &mut slot_mut(s2, m, nx));
                slopes(r, 2, &mut slot_mut(s2, k, nx));
                fell += kernel::faces::<D, 2>(
                    &row(lo),
                    &slot(s2, m, nx),
                    &row(r),
                    &slot(s2, k, nx),
                    &mut slot_mut(f2, k, nx),
                    gas,
                );
            }
        }
        for i2 in c..e {
            if D > 1 {
                // likewise along axis 1 for the block's first row in this plane (slot 0)
                let r = a1 + n1 * i2;
                let lo = g.row_moved(r, 1, -1);
                slopes(lo, 1, &mut slot_mut(s1, 1, nx));
                slopes(r, 1, &mut slot_mut(s1, 0, nx));
                fell += kernel::faces::<D, 1>(
                    &row(lo),
                    &slot(s1, 1, nx),
                    &row(r),
                    &slot(s1, 0, nx),
                    &mut slot_mut(f1, 0, nx),
                    gas,
                );
            }
            for i1 in a1..b1 {
                let r = i1 + n1 * i2;
                // slots of the row's own (lower faces) and the next row's (upper faces): along
                // axis 1 alternating, along axis 2 the ring of m + 1 in the order rows are done
                let (k1, h1) = ((i1 - a1) % 2, (i1 - a1 + 1) % 2);
                let q = (i2 - c) * m + (i1 - a1);
                let (k2, h2) = (q % (m + 1), (q + m) % (m + 1));
                if D > 2 {
                    if !g.periodic[2] && i2 + 1 == n2 {
                        kernel::edge_faces::<D, 2>(&row(r), &mut slot_mut(f2, h2, nx), gas);
                    } else {
                        let up = g.row_moved(r, 2, 1);
                        slopes(up, 2, &mut slot_mut(s2, h2, nx));
                        let f = kernel::faces::<D, 2>(
                            &row(r),
                            &slot(s2, k2, nx),
                            &row(up),
                            &slot(s2, h2, nx),
                            &mut slot_mut(f2, h2, nx),
                            gas,
                        );
                        // the lower faces of the next row, if the task owns that row
                        if i2 + 1 < e {
                            fell += f;
                        }
                    }
                }
                if D > 1 {
                    if !g.periodic[1] && i1 + 1 == n1 {
                        kernel::edge_faces::<D, 1>(&row(r), &mut slot_mut(f1, h1, nx), gas);
                    } else {
                        let up = g.row_moved(r, 1, 1);
                        slopes(up, 1, &mut slot_mut(s1, h1, nx));
                        let f = kernel::faces::<D, 1>(
                            &row(r),
                            &slot(s1, k1, nx),
                            &row(up),
                            &slot(s1, h1, nx),
                            &mut slot_mut(f1, h1, nx),
                            gas,
                        );
                        if i1 + 1 < b1 {
                            fell += f;
                        }
                    }
                }
                let lr = r - first;
                let w = row(r);
                // w_out is the slopes' scratch until the update writes it
                let mut w_out = RowMut::<D>::of(&mut w_out[lr * blk..(lr + 1) * blk], nx);
                fell += x_faces(g, &w, &mut w_out, &mut RowMut::of(fx, nx + 1), gas);
                let fxr = Row::<D>::of(fx, nx + 1);
                // lower and upper faces of the row's cells along each axis
                let lo: [Row<D>; D] = std::array::from_fn(|d| match d {
                    0 => fxr.sub(0, nx),
                    1 => slot(f1, k1, nx),
                    _ => slot(f2, k2, nx),
                });
                let hi: [Row<D>; D] = std::array::from_fn(|d| match d {
                    0 => fxr.sub(1, nx),
                    1 => slot(f1, h1, nx),
                    _ => slot(f2, h2, nx),
                });
                let u0 = Row::<D>::of(&u0[r * blk..(r + 1) * blk], nx);
                let mut u1 = RowMut::<D>::of(&mut u1[lr * blk..(lr + 1) * blk], nx);
                let (bad, s) = kernel::update::<D, SECOND>(
                    &lo, &hi, &u0, &mut u1, &mut w_out, &inv_dx, dt, gas.gamma,
                );
                signal = signal.max(s);
                if bad == 0 {
                    continue;
                }
                // the first failing cell of the row, with its reason
                let found = (0..nx).find_map(|i| {
                    let c = r * nx + i;
                    let cons = Cons {
                        rho: u1.a[i],
                        m: Vector::<D>::from_fn(|k, _| u1.v[k][i]),
                        e: u1.b[i],
                    };
                    let w = Prim {
                        rho: w_out.a[i],
                        v: Vector::<D>::from_fn(|k, _| w_out.v[k][i]),
                        p: w_out.b[i],
                    };
                    check(c, &cons, &w).err().map(|e| (c, e))
                });
                failure = match (failure, found) {
                    (Some(x), Some(y)) => Some(if x.0 <= y.0 { x } else { y }),
                    (x, y) => x.or(y),
                };
            }
        }
        a1 = b1;
    }
    (fell, signal, failure)
}
