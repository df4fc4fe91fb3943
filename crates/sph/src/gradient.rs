//! The operator that stands in for the kernel gradient inside pair terms.

use crate::domain::Vector;
use crate::kernel::Kernel;
use crate::smoothing::{Geometry, Near};

/// Replacements for the two kernel gradients of a pair, both taken with respect to r_i:
/// `(∇_i W_ij(h_i), ∇_i W_ij(h_j))`. `dx = r_i - r_j` (minimum image), `r = |dx|`.
///
/// Pair terms built from these are antisymmetric as long as `pair(j, i)` returns the negated,
/// swapped result of `pair(i, j)`, which every implementation must guarantee. The smoothing
/// lengths come from the implementation's per-particle [`KernelScale`].
pub trait PairGradient<const D: usize>: Sync {
    fn pair(&self, i: usize, j: usize, dx: &Vector<D>, r: f64) -> (Vector<D>, Vector<D>);
}

/// The analytic kernel gradient, dW/dr e_ij, with each particle's [`KernelScale`] computed once
/// per evaluation so that pair loops divide by r only.
#[derive(Clone, Copy)]
pub struct KernelGradient<'a, K> {
    pub kernel: K,
    pub scale: &'a [KernelScale],
}

/// `s = [1/h, sigma h^-(d+1), sigma h^-d]` of one particle's h, so that pair loops take
/// W = s[2] w(r s[0]) and dW/dr = s[1] w'(r s[0]) without dividing by h.
pub type KernelScale = [f64; 3];

/// [`KernelScale`] at h.
#[inline]
pub fn kernel_scale<K: Kernel, const D: usize>(kernel: &K, h: f64) -> KernelScale {
    let norm = kernel.norm::<D>(h);
    [1.0 / h, norm / h, norm]
}

impl<K: Kernel, const D: usize> PairGradient<D> for KernelGradient<'_, K> {
    #[inline(always)]
    fn pair(&self, i: usize, j: usize, dx: &Vector<D>, r: f64) -> (Vector<D>, Vector<D>) {
        if r == 0.0 {
            return (Vector::<D>::zeros(), Vector::<D>::zeros());
        }
        let inv_r = 1.0 / r;
        let (si, sj) = (self.scale[i], self.scale[j]);
        let gi = si[1] * self.kernel.shape::<D>(r * si[0]).1 * inv_r;
        let gj = sj[1] * self.kernel.shape::<D>(r * sj[0]).1 * inv_r;
        (dx * gi, dx * gj)
    }
}

/// Integral-approach replacement A_ij = tau_i^-1 (r_j - r_i) W_ij(h_i) and its h_j twin
/// (Garcia-Senz et al. 2012). j-IA and i-IA differ only in how tau was assembled (see
/// [`moments`]). A particle whose tau was ill-conditioned (`ok[i] == false`) falls back to the
/// kernel gradient for its own terms, in every equation alike, so conservation survives.
#[derive(Clone, Copy)]
pub struct IaGradient<'a, K, const D: usize> {
    pub kernel: K,
    pub moments: &'a [Moments<D>],
    pub scale: &'a [KernelScale],
}

impl<K: Kernel, const D: usize> PairGradient<D> for IaGradient<'_, K, D> {
    #[inline(always)]
    fn pair(&self, i: usize, j: usize, dx: &Vector<D>, r: f64) -> (Vector<D>, Vector<D>) {
        let side = |k: usize| {
            let (m, s) = (&self.moments[k], &self.scale[k]);
            let (w, dw) = self.kernel.shape::<D>(r * s[0]);
            if m.ok {
                // r_j - r_i = -dx
                -(m.tau_inv * dx) * (s[2] * w)
            } else if r > 0.0 {
                dx * (s[1] * dw / r)
            } else {
                Vector::<D>::zeros()
            }
        };
        (side(i), side(j))
    }
}

pub type Matrix<const D: usize> = nalgebra::SMatrix<f64, D, D>;

/// Which volume weights tau uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TauWeights {
    /// Kernel gradient, no tau.
    Kernel,
    /// V_j = m_j / rho_j (j-IA).
    Neighbour,
    /// V = m_j / rho_i, the covariance form (i-IA); for unequal masses this is the
    /// energy-consistent (1/rho_i) sum_j m_j dr dr W, not sum dr dr W / sum W.
    Own,
}

/// Per-particle gradient data: the inverse IA matrix (if used), and the gradients of rho, P
/// and v (row a = grad v_a) with the chosen operator, in difference form.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Moments<const D: usize> {
    pub tau_inv: Matrix<D>,
    /// tau was usable (well conditioned); false also for the kernel operator.
    pub ok: bool,
    pub kappa: f64,
    pub grad_rho: Vector<D>,
    pub grad_p: Vector<D>,
    pub grad_v: Matrix<D>,
}

/// Condition number max(1, |tau|_F |tau^-1|_F / d) (as GIZMO) and the inverse, of tau scaled
/// by 1/h^2 so that neither over- nor underflows.
pub fn invert_tau<const D: usize>(tau: &Matrix<D>, h: f64) -> Option<(Matrix<D>, f64)> {
    let s = 1.0 / (h * h);
    let t = tau * s;
    let inv = t.try_inverse()?;
    let kappa = (t.norm() * inv.norm() / D as f64).max(1.0);
    kappa.is_finite().then(|| (inv * s, kappa))
}

/// The kernel operator's terms over the candidates within h: `(j, m_j w'(r_j s[0]) dx_j / r_j)`,
/// whose sum times `s[1]` ([`KernelScale`]) is `sum_j m_j grad_i W_ij`. Shared by
/// [`kernel_grad_v`] and [`moments`], so that both form grad v bit for bit alike.
#[inline(always)]
fn kernel_terms<K: Kernel, const D: usize>(
    kernel: &K,
    geo: Geometry<'_, D>,
    i: usize,
    near: &[Near],
    inv_h: f64,
    m: &[f64],
    mut f: impl FnMut(usize, Vector<D>),
) {
    let xi = geo.x[i];
    for n in near {
        let q = n.r * inv_h;
        if n.r > 0.0 && q < 1.0 {
            let j = n.j as usize;
            f(
                j,
                geo.dx_from(&xi, j) * (m[j] * kernel.shape::<D>(q).1 / n.r),
            );
        }
    }
}

/// grad v of particle i with the kernel operator, exactly as [`moments`] forms it; `near` may
/// hold candidates beyond h (they are skipped).
#[allow(clippy::too_many_arguments)]
pub fn kernel_grad_v<K: Kernel, const D: usize>(
    kernel: &K,
    geo: Geometry<'_, D>,
    i: usize,
    near: &[Near],
    h: f64,
    rho_i: f64,
    m: &[f64],
    v: &[Vector<D>],
) -> Matrix<D> {
    let [inv_h, nh, _] = kernel_scale::<K, D>(kernel, h);
    let v_i = v[i];
    let mut gv = Matrix::<D>::zeros();
    kernel_terms(kernel, geo, i, near, inv_h, m, |j, g| {
        gv += (v[j] - v_i) * g.transpose();
    });
    gv * (nh / rho_i)
}

/// Gradient data of particle i. `near` lists (r, j) for candidates, their separations taken
/// from `geo`; only r < h_i contributes. The gradients are of the fields rho, p and v.
#[allow(clippy::too_many_arguments)]
pub fn moments<K: Kernel, const D: usize>(
    kernel: &K,
    weights: TauWeights,
    kappa_max: f64,
    geo: Geometry<'_, D>,
    i: usize,
    near: &[Near],
    h: f64,
    m: &[f64],
    rho: &[f64],
    p: &[f64],
    v: &[Vector<D>],
) -> Moments<D> {
    let mut out = Moments {
        tau_inv: Matrix::<D>::zeros(),
        ok: false,
        kappa: 1.0,
        grad_rho: Vector::<D>::zeros(),
        grad_p: Vector::<D>::zeros(),
        grad_v: Matrix::<D>::zeros(),
    };
    let (rho_i, p_i, v_i) = (rho[i], p[i], v[i]);
    if weights != TauWeights::Kernel {
        let mut tau = Matrix::<D>::zeros();
        let (mut gr, mut gp, mut gv) = (
            Vector::<D>::zeros(),
            Vector::<D>::zeros(),
            Matrix::<D>::zeros(),
        );
        // Every sum is linear in the weights: their common factor sigma h^-d (and 1/rho_i
        // for i-IA) is applied once at the end rather than per pair.
        let [inv_h, _, norm] = kernel_scale::<K, D>(kernel, h);
        for n in near.iter().filter(|n| n.r < h) {
            let j = n.j as usize;
            let vol = match weights {
                TauWeights::Neighbour => m[j] / rho[j],
                _ => m[j],
            };
            let dr = -geo.dx(i, j);
            let wdr = dr * (vol * kernel.shape::<D>(n.r * inv_h).0);
            tau += wdr * dr.transpose();
            gr += wdr * (rho[j] - rho_i);
            gp += wdr * (p[j] - p_i);
            gv += (v[j] - v_i) * wdr.transpose();
        }
        let c = match weights {
            TauWeights::Neighbour => norm,
            _ => norm / rho_i,
        };
        let (tau, gr, gp, gv) = (tau * c, gr * c, gp * c, gv * c);
        if let Some((inv, kappa)) = invert_tau(&tau, h) {
            out.kappa = kappa;
            if kappa <= kappa_max {
                out.tau_inv = inv;
                out.ok = true;
                out.grad_rho = inv * gr;
                out.grad_p = inv * gp;
                out.grad_v = gv * inv;
                return out;
            }
        } else {
            out.kappa = f64::INFINITY;
        }
    }
    // kernel operator (docs/methods.md, MUSCL gradients): grad v in difference form (as in
    // `kernel_grad_v`, bit for bit); grad rho = sum_j m_j grad_i W_ij, the derivative of the
    // summation density; grad P = (gamma - 1)(u grad rho + rho grad u)
    //   = (P_i / rho_i) grad rho + sum_j m_j (P_j / rho_j - P_i / rho_i) grad_i W_ij.
    // The difference form for rho and P weights neighbour j by rho_j / rho_i and overestimates
    // the slopes where the density falls steeply (the 123 problem's centre): the limited states
    // of a separating pair then cross and its Riemann problem turns compressive.
    // The common factor sigma h^-(d+1) (and 1/rho_i for grad v) is applied once at the end.
    let [inv_h, nh, _] = kernel_scale::<K, D>(kernel, h);
    let pr_i = p_i / rho_i;
    let (mut grad_rho, mut grad_pr, mut grad_v) = (
        Vector::<D>::zeros(),
        Vector::<D>::zeros(),
        Matrix::<D>::zeros(),
    );
    kernel_terms(kernel, geo, i, near, inv_h, m, |j, gm| {
        grad_rho += gm;
        grad_pr += gm * (p[j] / rho[j] - pr_i);
        grad_v += (v[j] - v_i) * gm.transpose();
    });
    out.grad_rho = grad_rho * nh;
    out.grad_p = out.grad_rho * pr_i + grad_pr * nh;
    out.grad_v = grad_v * (nh / rho_i);
    out
}
