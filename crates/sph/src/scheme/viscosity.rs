//! Signal-velocity artificial viscosity (Monaghan 1997 form with beta = 3, as in GADGET-2).

/// Viscosity parameters shared by every AV-based scheme.
#[derive(Clone, Copy, Debug)]
pub struct Viscosity {
    pub alpha: f64,
    pub beta: f64,
}

impl Viscosity {
    /// Pair signal velocity c_i + c_j - beta w_ij (w_ij = v_ij . e_ij).
    #[inline(always)]
    pub fn signal(&self, ci: f64, cj: f64, w: f64) -> f64 {
        ci + cj - self.beta * w
    }

    /// Pi_ij for an approaching pair (w < 0), else 0. `balsara` is the pair-averaged switch.
    #[inline(always)]
    pub fn pi(&self, ci: f64, cj: f64, w: f64, rho_i: f64, rho_j: f64, balsara: f64) -> f64 {
        // w clamped rather than branched on (the sign of w is random over a list); a receding
        // pair gives -0
        let w = w.min(0.0);
        -self.alpha * balsara * self.signal(ci, cj, w) * w / (rho_i + rho_j)
    }
}

/// Balsara (1995) switch |div v| / (|div v| + |curl v| + eps c/h).
#[inline]
pub fn balsara(div_v: f64, curl_v: f64, c: f64, h: f64) -> f64 {
    let d = div_v.abs();
    d / (d + curl_v.abs() + 1e-4 * c / h)
}
