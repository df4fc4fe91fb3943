//! The hot loops of the mesh over one row of cells, on a structure-of-arrays layout, `L`
//! cells (or faces) at a time.
//!
//! Each kernel is the arithmetic of [`crate::hllc`] and [`crate::state`] operation for
//! operation, lane by lane, so results are bitwise those of the per-cell functions. Branches
//! become selects: both sides of a choice are computed (the unused one may be inf or NaN,
//! which is harmless) and one is kept, so that the compiler emits vector instructions.
//!
//! Layout: per row of `n` cells, `D + 2` contiguous blocks of `n` values: `rho`, the `D`
//! components of `v` (or of `m`), then `p` (or `E`). Fluxes use the conserved layout.

// loops over components index several arrays at once
#![allow(clippy::needless_range_loop)]

use std::ops::{Add, AddAssign, BitAnd, BitOr, Div, Mul, Neg, Not, Sub};

use crate::hllc::Gas;

/// Lanes per group.
pub(crate) const L: usize = 4;

/// `L` values, one per cell or face.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct V(pub [f64; L]);

/// `L` booleans, as all-ones or all-zero bit masks (what vector comparisons give).
#[derive(Clone, Copy, Debug)]
pub(crate) struct M(pub [u64; L]);

/// `[f(0), .., f(N - 1)]` by a plain loop (`std::array::from_fn` is not reliably inlined
/// into the AVX2 copies of the loops).
#[inline(always)]
fn each<T: Copy + Default, const N: usize>(mut f: impl FnMut(usize) -> T) -> [T; N] {
    let mut r = [T::default(); N];
    for (k, x) in r.iter_mut().enumerate() {
        *x = f(k);
    }
    r
}

macro_rules! lanewise {
    ($tr:ident, $f:ident, $op:tt) => {
        impl $tr for V {
            type Output = V;
            #[inline(always)]
            fn $f(self, o: V) -> V {
                V(each(|k| self.0[k] $op o.0[k]))
            }
        }
    };
}
lanewise!(Add, add, +);
lanewise!(Sub, sub, -);
lanewise!(Mul, mul, *);
lanewise!(Div, div, /);

impl Neg for V {
    type Output = V;
    #[inline(always)]
    fn neg(self) -> V {
        V(each(|k| -self.0[k]))
    }
}

impl AddAssign for V {
    #[inline(always)]
    fn add_assign(&mut self, o: V) {
        *self = *self + o;
    }
}

impl Mul<V> for f64 {
    type Output = V;
    #[inline(always)]
    fn mul(self, o: V) -> V {
        V::splat(self) * o
    }
}

impl BitAnd for M {
    type Output = M;
    #[inline(always)]
    fn bitand(self, o: M) -> M {
        M(each(|k| self.0[k] & o.0[k]))
    }
}

impl BitOr for M {
    type Output = M;
    #[inline(always)]
    fn bitor(self, o: M) -> M {
        M(each(|k| self.0[k] | o.0[k]))
    }
}

impl Not for M {
    type Output = M;
    #[inline(always)]
    fn not(self) -> M {
        M(each(|k| !self.0[k]))
    }
}

impl M {
    #[inline(always)]
    fn any(self) -> bool {
        self.0.iter().fold(0, |a, b| a | b) != 0
    }

    #[inline(always)]
    fn eq(self, o: M) -> M {
        M(each(|k| !(self.0[k] ^ o.0[k])))
    }

    /// Lanes that are set, among the first `n`.
    #[inline(always)]
    pub fn count(self, n: usize) -> u64 {
        (0..L.min(n)).map(|k| self.0[k] & 1).sum()
    }
}

macro_rules! compare {
    ($f:ident, $op:tt) => {
        #[inline(always)]
        pub fn $f(self, o: V) -> M {
            M(each(|k| if self.0[k] $op o.0[k] { !0 } else { 0 }))
        }
    };
}

impl V {
    #[inline(always)]
    pub fn splat(x: f64) -> V {
        V([x; L])
    }
    #[inline(always)]
    fn map(self, f: impl Fn(f64) -> f64) -> V {
        V(each(|k| (f)(self.0[k])))
    }
    #[inline(always)]
    fn sqrt(self) -> V {
        self.map(f64::sqrt)
    }
    #[inline(always)]
    fn abs(self) -> V {
        self.map(f64::abs)
    }
    /// `f64::min` for operands that are not NaN (one instruction, not four).
    #[inline(always)]
    fn min(self, o: V) -> V {
        V(each(|k| {
            let (a, b) = (self.0[k], o.0[k]);
            if a < b { a } else { b }
        }))
    }
    /// `f64::max` likewise.
    #[inline(always)]
    fn max(self, o: V) -> V {
        V(each(|k| {
            let (a, b) = (self.0[k], o.0[k]);
            if a > b { a } else { b }
        }))
    }
    #[inline(always)]
    fn copysign(self, s: V) -> V {
        V(each(|k| self.0[k].copysign(s.0[k])))
    }
    #[inline(always)]
    fn finite(self) -> M {
        M(each(|k| if self.0[k].is_finite() { !0 } else { 0 }))
    }
    compare!(gt, >);
    compare!(ge, >=);
    compare!(le, <=);
}

#[inline(always)]
fn sel(c: M, a: V, b: V) -> V {
    V(each(|k| {
        f64::from_bits((a.0[k].to_bits() & c.0[k]) | (b.0[k].to_bits() & !c.0[k]))
    }))
}

/// Primitive variables of `L` cells.
#[derive(Clone, Copy)]
pub(crate) struct W<const D: usize> {
    pub rho: V,
    pub v: [V; D],
    pub p: V,
}

/// Conserved variables of `L` cells, or fluxes of them.
#[derive(Clone, Copy)]
pub(crate) struct U<const D: usize> {
    pub rho: V,
    pub m: [V; D],
    pub e: V,
}

impl<const D: usize> W<D> {
    /// One cell in every lane.
    #[inline(always)]
    pub fn splat(rho: f64, v: [f64; D], p: f64) -> Self {
        W {
            rho: V::splat(rho),
            v: v.map(V::splat),
            p: V::splat(p),
        }
    }
}

impl<const D: usize> W<D> {
    /// Lane `k` as (rho, v, p).
    #[inline(always)]
    pub fn lane(&self, k: usize) -> (f64, [f64; D], f64) {
        (self.rho.0[k], self.v.map(|v| v.0[k]), self.p.0[k])
    }
}

impl<const D: usize> U<D> {
    #[inline(always)]
    pub fn splat(rho: f64, m: [f64; D], e: f64) -> Self {
        U {
            rho: V::splat(rho),
            m: m.map(V::splat),
            e: V::splat(e),
        }
    }

    /// Lane `k` as (rho, m, e).
    #[inline(always)]
    pub fn lane(&self, k: usize) -> (f64, [f64; D], f64) {
        (self.rho.0[k], self.m.map(|m| m.0[k]), self.e.0[k])
    }
}

/// `L` values of `s` from `i`; in the last group of a row (`TAIL`) the last value is
/// repeated past the end.
#[inline(always)]
fn load<const TAIL: bool>(s: &[f64], i: usize) -> V {
    if TAIL {
        let n = s.len();
        V(each(|k| s[(i + k).min(n - 1)]))
    } else {
        let mut r = [0.0; L];
        r.copy_from_slice(&s[i..i + L]);
        V(r)
    }
}

/// The lanes of `v` that fall inside `s` from `i` on.
#[inline(always)]
fn store<const TAIL: bool>(s: &mut [f64], i: usize, v: V) {
    if TAIL {
        let n = s.len() - i;
        s[i..].copy_from_slice(&v.0[..n]);
    } else {
        s[i..i + L].copy_from_slice(&v.0);
    }
}

/// Calls `f::<false>(i)` for the whole groups of `n` items and `f::<true>` for the last,
/// partial one.
macro_rules! groups {
    ($n:expr, |$i:ident, $tail:ident| $body:expr) => {{
        let n = $n;
        let whole = n / L * L;
        let mut $i = 0;
        while $i < whole {
            const $tail: bool = false;
            $body;
            $i += L;
        }
        if whole < n {
            const $tail: bool = true;
            $body;
        }
    }};
}

/// The component slices of a row (primitive or conserved).
#[derive(Clone, Copy)]
pub(crate) struct Row<'a, const D: usize> {
    pub a: &'a [f64],
    pub v: [&'a [f64]; D],
    pub b: &'a [f64],
}

pub(crate) struct RowMut<'a, const D: usize> {
    pub a: &'a mut [f64],
    pub v: [&'a mut [f64]; D],
    pub b: &'a mut [f64],
}

impl<'a, const D: usize> Row<'a, D> {
    /// The row stored in `block` (`(D + 2) n` values).
    #[inline(always)]
    pub fn of(block: &'a [f64], n: usize) -> Self {
        Self {
            a: &block[..n],
            v: each(|k| &block[(k + 1) * n..(k + 2) * n]),
            b: &block[(D + 1) * n..(D + 2) * n],
        }
    }

    /// Cells `start..start + n` of the row.
    #[inline(always)]
    pub fn sub(&self, start: usize, n: usize) -> Self {
        Self {
            a: &self.a[start..start + n],
            v: each(|k| &self.v[k][start..start + n]),
            b: &self.b[start..start + n],
        }
    }

    /// Cells `i..i + L` as primitives.
    #[inline(always)]
    pub fn w<const T: bool>(&self, i: usize) -> W<D> {
        W {
            rho: load::<T>(self.a, i),
            v: each(|k| load::<T>(self.v[k], i)),
            p: load::<T>(self.b, i),
        }
    }

    /// Component `k` (`rho`, the `D` of `v` or `m`, then `p` or `E`).
    #[inline(always)]
    pub fn comp(&self, k: usize) -> &'a [f64] {
        if k == 0 {
            self.a
        } else if k <= D {
            self.v[k - 1]
        } else {
            self.b
        }
    }

    /// Cell `i` in every lane.
    #[inline(always)]
    pub fn w1(&self, i: usize) -> W<D> {
        W::splat(self.a[i], each(|k| self.v[k][i]), self.b[i])
    }
}

impl<'a, const D: usize> RowMut<'a, D> {
    #[inline(always)]
    pub fn of(block: &'a mut [f64], n: usize) -> Self {
        let mut it = block.chunks_exact_mut(n);
        let a = it.next().expect("row block");
        let v = std::array::from_fn(|_| it.next().expect("row block"));
        let b = it.next().expect("row block");
        Self { a, v, b }
    }

    /// Cells `start..start + n`.
    #[inline(always)]
    pub fn sub(&mut self, start: usize, n: usize) -> RowMut<'_, D> {
        RowMut {
            a: &mut self.a[start..start + n],
            v: self.v.each_mut().map(|s| &mut s[start..start + n]),
            b: &mut self.b[start..start + n],
        }
    }

    #[inline(always)]
    pub fn len(&self) -> usize {
        self.a.len()
    }

    /// Component `k`, as [`Row::comp`].
    #[inline(always)]
    pub fn comp(&mut self, k: usize) -> &mut [f64] {
        if k == 0 {
            self.a
        } else if k <= D {
            self.v[k - 1]
        } else {
            self.b
        }
    }

    #[inline(always)]
    pub fn u<const T: bool>(&self, i: usize) -> U<D> {
        U {
            rho: load::<T>(self.a, i),
            m: each(|k| load::<T>(self.v[k], i)),
            e: load::<T>(self.b, i),
        }
    }

    #[inline(always)]
    pub fn set_u<const T: bool>(&mut self, i: usize, u: &U<D>) {
        store::<T>(self.a, i, u.rho);
        for k in 0..D {
            store::<T>(self.v[k], i, u.m[k]);
        }
        store::<T>(self.b, i, u.e);
    }

    #[inline(always)]
    pub fn set_w<const T: bool>(&mut self, i: usize, w: &W<D>) {
        store::<T>(self.a, i, w.rho);
        for k in 0..D {
            store::<T>(self.v[k], i, w.v[k]);
        }
        store::<T>(self.b, i, w.p);
    }

    pub fn as_row(&self) -> Row<'_, D> {
        Row {
            a: self.a,
            v: each(|k| &*self.v[k]),
            b: self.b,
        }
    }

    /// Lane 0 of `w` into cell `i`.
    #[inline(always)]
    pub fn set_w1(&mut self, i: usize, w: &W<D>) {
        let (rho, v, p) = w.lane(0);
        self.a[i] = rho;
        for k in 0..D {
            self.v[k][i] = v[k];
        }
        self.b[i] = p;
    }

    /// Cell `i` into cell `j`.
    #[inline(always)]
    pub fn copy(&mut self, i: usize, j: usize) {
        self.a[j] = self.a[i];
        for k in 0..D {
            self.v[k][j] = self.v[k][i];
        }
        self.b[j] = self.b[i];
    }

    /// Lane 0 of `u` into cell `i`.
    #[inline(always)]
    pub fn set_u1(&mut self, i: usize, u: &U<D>) {
        let (rho, m, e) = u.lane(0);
        self.a[i] = rho;
        for k in 0..D {
            self.v[k][i] = m[k];
        }
        self.b[i] = e;
    }
}

#[inline(always)]
fn sel_w<const D: usize>(c: M, a: &W<D>, b: &W<D>) -> W<D> {
    W {
        rho: sel(c, a.rho, b.rho),
        v: each(|k| sel(c, a.v[k], b.v[k])),
        p: sel(c, a.p, b.p),
    }
}

/// [`crate::hllc::minmod`].
#[inline(always)]
fn minmod(a: V, b: V) -> V {
    let z = V::splat(0.0);
    let m = a.abs().min(b.abs()).copysign(a);
    sel(a.gt(z).eq(b.gt(z)), m, z)
}

/// [`crate::hllc::half_slope`].
#[inline(always)]
pub(crate) fn half_slope<const D: usize>(m: &W<D>, c: &W<D>, p: &W<D>) -> W<D> {
    W {
        rho: 0.5 * minmod(c.rho - m.rho, p.rho - c.rho),
        v: each(|k| 0.5 * minmod(c.v[k] - m.v[k], p.v[k] - c.v[k])),
        p: 0.5 * minmod(c.p - m.p, p.p - c.p),
    }
}

/// `|v|^2` summed as nalgebra's `norm_squared` does (in axis order).
#[inline(always)]
fn norm2<const D: usize>(v: &[V; D]) -> V {
    let mut s = v[0] * v[0];
    for x in &v[1..] {
        s += *x * *x;
    }
    s
}

/// [`crate::hllc::hllc`] of `l` and `r` across a face normal to `DIR`.
#[inline(always)]
pub(crate) fn hllc<const D: usize, const DIR: usize>(l: &W<D>, r: &W<D>, gas: &Gas) -> U<D> {
    let (zero, one, half) = (V::splat(0.0), V::splat(1.0), V::splat(0.5));
    let gamma = V::splat(gas.gamma);
    let c_l = (gamma * l.p / l.rho).sqrt();
    let c_r = (gamma * r.p / r.rho).sqrt();
    let (ul, ur) = (l.v[DIR], r.v[DIR]);
    // wave speeds (hllc::wave_speeds)
    let rho_bar = half * (l.rho + r.rho);
    let c_bar = half * (c_l + c_r);
    let p_star = (half * (l.p + r.p) - half * (ur - ul) * rho_bar * c_bar).max(zero);
    let k = V::splat(gas.shock);
    let q_l = sel(p_star.le(l.p), one, (one + k * (p_star / l.p - one)).sqrt());
    let q_r = sel(p_star.le(r.p), one, (one + k * (p_star / r.p - one)).sqrt());
    let (s_l, s_r) = (ul - c_l * q_l, ur + c_r * q_r);
    let (a_l, a_r) = (s_l - ul, s_r - ur);
    let s_star = (r.p - l.p + l.rho * ul * a_l - r.rho * ur * a_r) / (l.rho * a_l - r.rho * a_r);
    // the side whose physical flux is the answer, or is corrected by its star state
    let (all_l, all_r) = (s_l.ge(zero), s_r.le(zero));
    let left = all_l | (!all_r & s_star.ge(zero));
    let star = !all_l & !all_r;
    let w = sel_w(left, l, r);
    let s_k = sel(left, s_l, s_r);
    let a_k = sel(left, a_l, a_r);
    let e = w.p * V::splat(gas.inv_g1) + half * w.rho * norm2(&w.v);
    // F_K (Prim::flux)
    let un = w.v[DIR];
    let mut fm: [V; D] = each(|j| w.v[j] * (w.rho * un));
    fm[DIR] += w.p;
    // F*_K = F_K + S_K (U*_K - U_K) (hllc::star_flux)
    let g = a_k / (s_k - s_star);
    let rho_s = w.rho * g;
    let e_s = g * (e + (s_star - un) * (w.rho * s_star + w.p / a_k));
    let f_rho = w.rho * un;
    let f_e = un * (e + w.p);
    U {
        rho: sel(star, f_rho + s_k * (rho_s - w.rho), f_rho),
        m: each(|j| {
            let m_s = if j == DIR {
                rho_s * s_star
            } else {
                w.v[j] * rho_s
            };
            sel(star, fm[j] + (m_s - w.v[j] * w.rho) * s_k, fm[j])
        }),
        e: sel(star, f_e + s_k * (e_s - e), f_e),
    }
}

/// [`crate::hllc::face_flux_sloped`]: the flux between cells `l` and `r` with half slopes
/// `dl`, `dr`; also which lanes fell back to first order.
#[inline(always)]
pub(crate) fn face<const D: usize, const DIR: usize>(
    l: &W<D>,
    dl: &W<D>,
    r: &W<D>,
    dr: &W<D>,
    gas: &Gas,
) -> (U<D>, M) {
    let ql = W {
        rho: l.rho + dl.rho,
        v: each(|k| l.v[k] + dl.v[k]),
        p: l.p + dl.p,
    };
    let qr = W {
        rho: r.rho - dr.rho,
        v: each(|k| r.v[k] - dr.v[k]),
        p: r.p - dr.p,
    };
    let z = V::splat(0.0);
    let bad = !(ql.rho.gt(z) & ql.p.gt(z) & qr.rho.gt(z) & qr.p.gt(z));
    // the fallback is rare: select only when some lane needs it
    let f = if bad.any() {
        hllc::<D, DIR>(&sel_w(bad, l, &ql), &sel_w(bad, r, &qr), gas)
    } else {
        hllc::<D, DIR>(&ql, &qr, gas)
    };
    (f, bad)
}

/// [`crate::hllc::half_slope`] of every cell of `c` from `m` (below) and `p` (above), one
/// component at a time (the components' slopes are independent; few live pointers).
#[inline(always)]
fn slopes_impl<const D: usize>(m: &Row<D>, c: &Row<D>, p: &Row<D>, out: &mut RowMut<D>) {
    let n = out.len();
    for k in 0..D + 2 {
        let (m, c, p) = (&m.comp(k)[..n], &c.comp(k)[..n], &p.comp(k)[..n]);
        let o = &mut out.comp(k)[..n];
        groups!(n, |i, T| {
            let (m, c, p) = (load::<T>(m, i), load::<T>(c, i), load::<T>(p, i));
            store::<T>(o, i, 0.5 * minmod(c - m, p - c));
        });
    }
}

/// The faces of a row of faces normal to `DIR`: face `i` between cell `l[i]` (half slope
/// `dl[i]`) and cell `r[i]` (half slope `dr[i]`), into `out` (all rows of one length).
/// Returns the number of first-order fallbacks.
#[inline(always)]
fn faces_impl<const D: usize, const DIR: usize>(
    l: &Row<D>,
    dl: &Row<D>,
    r: &Row<D>,
    dr: &Row<D>,
    out: &mut RowMut<D>,
    gas: &Gas,
) -> u64 {
    let n = out.len();
    let (l, dl, r, dr) = (l.sub(0, n), dl.sub(0, n), r.sub(0, n), dr.sub(0, n));
    let mut fell = 0u64;
    groups!(n, |i, T| {
        let (f, bad) = face::<D, DIR>(
            &l.w::<T>(i),
            &dl.w::<T>(i),
            &r.w::<T>(i),
            &dr.w::<T>(i),
            gas,
        );
        out.set_u::<T>(i, &f);
        fell += bad.count(n - i);
    });
    fell
}

/// The boundary flux `hllc(w, w)` of each cell of `w`, normal to `DIR`.
#[inline(always)]
fn edge_faces_impl<const D: usize, const DIR: usize>(w: &Row<D>, out: &mut RowMut<D>, gas: &Gas) {
    let w = w.sub(0, out.len());
    groups!(out.len(), |i, T| {
        let c = w.w::<T>(i);
        out.set_u::<T>(i, &hllc::<D, DIR>(&c, &c, gas));
    });
}

/// [`crate::state::Cons::prim`].
#[inline(always)]
pub(crate) fn prim<const D: usize>(u: &U<D>, gamma: f64) -> W<D> {
    let v: [V; D] = each(|k| u.m[k] / u.rho);
    // m . v as nalgebra's dot sums it (in axis order)
    let mut mv = u.m[0] * v[0];
    for k in 1..D {
        mv += u.m[k] * v[k];
    }
    if D == 1 {
        // nalgebra's general path adds to a zero (which turns -0 into +0)
        mv += V::splat(0.0);
    }
    W {
        rho: u.rho,
        v,
        p: V::splat(gamma - 1.0) * (u.e - V::splat(0.5) * mv),
    }
}

/// The new state of a row of cells in one RK2 stage from the fluxes through their lower
/// (`lo[d]`) and upper (`hi[d]`) faces along each axis: stage 1 (`SECOND = false`)
/// `U1 = U0 + dt L`, stage 2 `U1 = (U0 + U1 + dt L) / 2` in place; the new primitives into
/// `w_out`. Returns the number of unhealthy cells (non-finite, non-positive density or
/// pressure) and, in stage 2, the largest CFL signal `sum_d (|v_d| + c) / dx_d`.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn update_impl<const D: usize, const SECOND: bool>(
    lo: &[Row<D>; D],
    hi: &[Row<D>; D],
    u0: &Row<D>,
    u1: &mut RowMut<D>,
    w_out: &mut RowMut<D>,
    inv_dx: &[f64; D],
    dt: f64,
    gamma: f64,
) -> (u64, f64) {
    let n = u1.len();
    let (zero, half, dt) = (V::splat(0.0), V::splat(0.5), V::splat(dt));
    // the new conserved variables, one component at a time (each depends only on its own
    // fluxes): du = -sum_d (F_hi - F_lo) / dx_d, summed from zero in axis order
    // (Cons::add_scaled), then the stage
    for k in 0..D + 2 {
        // momentum components multiply in the other order (as Cons::add_scaled does)
        let mom = k >= 1 && k <= D;
        let lo: [&[f64]; D] = each(|d| &lo[d].comp(k)[..n]);
        let hi: [&[f64]; D] = each(|d| &hi[d].comp(k)[..n]);
        let a = &u0.comp(k)[..n];
        let out = &mut u1.comp(k)[..n];
        groups!(n, |i, T| {
            let mut du = zero;
            for d in 0..D {
                let (h, l, s) = (
                    load::<T>(hi[d], i),
                    load::<T>(lo[d], i),
                    V::splat(-inv_dx[d]),
                );
                du += if mom { (h - l) * s } else { s * (h - l) };
            }
            let a = load::<T>(a, i);
            let u = if SECOND {
                let b = load::<T>(out, i);
                if mom {
                    (a + (b + du * dt)) * half
                } else {
                    half * (a + (b + dt * du))
                }
            } else if mom {
                a + du * dt
            } else {
                a + dt * du
            };
            store::<T>(out, i, u);
        });
    }
    // their primitives, health and CFL signal
    let (mut bad, mut signal) = (0u64, V::splat(0.0));
    groups!(n, |i, T| {
        let u = u1.u::<T>(i);
        let w = prim(&u, gamma);
        let mut ok = u.rho.finite() & u.e.finite() & u.rho.gt(zero) & w.p.gt(zero);
        for m in &u.m {
            ok = ok & m.finite();
        }
        bad += (!ok).count(n - i);
        if SECOND {
            // Prim::sound_speed and the mesh's signal_speed
            let c = (V::splat(gamma) * w.p / w.rho).sqrt();
            let mut s = (w.v[0].abs() + c) * V::splat(inv_dx[0]);
            for d in 1..D {
                s += (w.v[d].abs() + c) * V::splat(inv_dx[d]);
            }
            // lanes past the end repeat the last cell, so they do not change the max
            signal = signal.max(s);
        }
        w_out.set_w::<T>(i, &w);
    });
    (bad, signal.0.iter().fold(0.0, |a, &b| a.max(b)))
}

/// Whether the row loops may use AVX2 (4 lanes in one register, three-operand instructions).
/// The arithmetic is the same IEEE operations either way (Rust never fuses a multiply and an
/// add), so results do not depend on it.
#[inline(always)]
fn avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Defines `$name`, which runs `$imp` compiled for AVX2 when the CPU has it.
macro_rules! dispatch {
    ($(#[$doc:meta])* fn $name:ident<$(const $g:ident: $t:ty),*>($($a:ident: $at:ty),*) $(-> $r:ty)? = $imp:ident) => {
        $(#[$doc])*
        #[allow(clippy::too_many_arguments)]
        pub(crate) fn $name<$(const $g: $t),*>($($a: $at),*) $(-> $r)? {
            #[cfg(target_arch = "x86_64")]
            if avx2() {
                #[target_feature(enable = "avx2")]
                #[allow(clippy::too_many_arguments)]
                fn fast<$(const $g: $t),*>($($a: $at),*) $(-> $r)? {
                    $imp::<$($g),*>($($a),*)
                }
                // SAFETY: the CPU has AVX2 (checked just above)
                return unsafe { fast::<$($g),*>($($a),*) };
            }
            $imp::<$($g),*>($($a),*)
        }
    };
}

dispatch! {
    /// [`slopes_impl`].
    fn slopes<const D: usize>(m: &Row<D>, c: &Row<D>, p: &Row<D>, out: &mut RowMut<D>) = slopes_impl
}
dispatch! {
    /// [`faces_impl`].
    fn faces<const D: usize, const DIR: usize>(
        l: &Row<D>, dl: &Row<D>, r: &Row<D>, dr: &Row<D>, out: &mut RowMut<D>, gas: &Gas
    ) -> u64 = faces_impl
}
dispatch! {
    /// [`edge_faces_impl`].
    fn edge_faces<const D: usize, const DIR: usize>(w: &Row<D>, out: &mut RowMut<D>, gas: &Gas)
        = edge_faces_impl
}
dispatch! {
    /// [`update_impl`].
    fn update<const D: usize, const SECOND: bool>(
        lo: &[Row<D>; D], hi: &[Row<D>; D], u0: &Row<D>, u1: &mut RowMut<D>,
        w_out: &mut RowMut<D>, inv_dx: &[f64; D], dt: f64, gamma: f64
    ) -> (u64, f64) = update_impl
}
