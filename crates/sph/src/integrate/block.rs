//! Block time steps on the simulation (the bookkeeping is [`crate::block`]).
//!
//! Each particle runs its own kick-drift-kick leap-frog over its step: a half kick with the
//! force of its last evaluation when its step starts, and, at the step's end, a half kick with
//! the new force. Between, every particle is drifted at each substep (a position update, cheap)
//! and its velocity and energy predicted to the substep's time for the neighbours that read
//! them. Only the particles whose step ends are evaluated; the others keep the density,
//! gradients and grad-h factors of their last evaluation, their pressure and sound speed
//! following their predicted energy.
//!
//! What this costs in conservation: an active particle feels an inactive neighbour's force but
//! the neighbour takes the reaction only at its own next kick, with its own force of then; the
//! pairwise sums no longer cancel within a step, so momentum and energy are conserved to the
//! truncation error of the steps, not to round-off. The neighbour limiter and the wake-up keep
//! that error of the order of the global step's.

use rayon::prelude::*;

use hydro::FailureReason;

use super::Simulation;
use crate::block::{CYCLE, cycle_span};
use crate::kernel::with_kernel;

impl<const D: usize> Simulation<D> {
    /// Plan the next cycle at a synchronisation point, up to the horizon, and give every
    /// particle the opening half kick of its first step.
    pub(super) fn plan_cycle(&mut self) -> Result<(), FailureReason> {
        self.enter(super::Phase::Timestep);
        if !self.rows_valid {
            // the limiter needs every particle's neighbours at the current h
            let geo = crate::smoothing::Geometry::new(&self.x, &self.domain);
            let all: Vec<u32> = (0..self.x.len() as u32).collect();
            let (sub, h, pairs, grid) =
                (&mut self.subset, &self.h, &mut self.pairs, &mut self.grid);
            self.pool.install(|| sub.rows(grid, &geo, h, &all, pairs));
            self.rows_valid = true;
        }
        // the top bin a power-of-two multiple of the shortest step, so that the finest bin
        // takes the global step's step at the cycle's start
        let (lo, hi) = self
            .dt_want
            .iter()
            .fold((f64::INFINITY, 0.0f64), |(a, b), &d| (a.min(d), b.max(d)));
        let mut top = lo;
        for _ in 0..crate::block::DEPTH {
            if !(top > 0.0 && top * 2.0 <= hi) {
                break;
            }
            top *= 2.0;
        }
        let span = cycle_span(self.t, self.horizon, top);
        let blocks = self.blocks.as_mut().expect("block steps");
        let pairs = &self.pairs;
        let neighbours = |i: usize| pairs.of(i).iter().map(|e| e.j as usize);
        let planned = self
            .pool
            .install(|| blocks.plan(self.t, span, &self.dt_want, neighbours));
        if let Err(i) = planned {
            return Err(FailureReason::TimestepCollapse {
                dt: self.dt_want.get(i).copied().unwrap_or(0.0),
            });
        }
        let all: Vec<u32> = (0..self.x.len() as u32).collect();
        self.enter(super::Phase::Integrate);
        self.open(&all);
        Ok(())
    }

    /// The opening half kicks of the steps of `who`, which start now.
    fn open(&mut self, who: &[u32]) {
        let b = self.blocks.as_ref().expect("block steps");
        let half = 0.5 * b.unit();
        for &i in who {
            let i = i as usize;
            let dt = (b.end[i] - b.start[i]) as f64 * half;
            self.v[i] += self.force[i].a * dt;
            self.u[i] += self.force[i].dudt * dt;
        }
    }

    /// One substep: to the next tick at which some particle's step ends.
    pub(super) fn block_step(&mut self) -> Result<(), FailureReason> {
        let b = self.blocks.as_ref().expect("block steps");
        if !b.planned {
            // a caller that steps without the driver's horizon: plan to the next step only
            self.plan_cycle()?;
        }
        self.enter(super::Phase::Integrate);
        let b = self.blocks.as_ref().expect("block steps");
        let next = b.next_end();
        let unit = b.unit();
        let drift = (next - b.tick) as f64 * unit;
        let n = self.x.len();
        self.active.clear();
        self.active
            .extend((0..n as u32).filter(|&i| b.end[i as usize] == next));
        // drift everyone; predict v and u to the substep's time (an active particle's to the
        // end of its step, as the global step's predictor). The MUSCL shift of a pair takes
        // the step its flux is applied over, the shorter of its particles' (see `solve_pair`):
        // an inactive particle's counts as unbounded (its own flux comes at its own
        // evaluation), so a pair with one takes the active particle's step on both sides.
        let domain = self.domain;
        let (start, end) = (&b.start, &b.end);
        let (x, v, u, vp, up, force, step_len) = (
            &mut self.x,
            &self.v,
            &self.u,
            &mut self.vp,
            &mut self.up,
            &self.force,
            &mut self.step_len,
        );
        self.pool.install(|| {
            x.par_iter_mut()
                .zip(vp.par_iter_mut())
                .zip(up.par_iter_mut())
                .zip(step_len.par_iter_mut())
                .with_min_len(1024)
                .enumerate()
                .for_each(|(i, (((x, vp), up), len))| {
                    let f = &force[i];
                    *x += v[i] * drift;
                    domain.wrap(x);
                    let lag = (2 * next as i64 - start[i] as i64 - end[i] as i64) as f64 * 0.5;
                    *vp = v[i] + f.a * (lag * unit);
                    *up = u[i] + f.dudt * (lag * unit);
                    *len = match end[i] == next {
                        true => (end[i] - start[i]) as f64 * unit,
                        false => f64::INFINITY,
                    };
                })
        });
        self.blocks.as_mut().expect("block steps").tick = next;
        self.check_state("position", true)?;
        let active = std::mem::take(&mut self.active);
        let evaluated = self.evaluate_some(&active);
        self.active = active;
        evaluated?;
        self.enter(super::Phase::Integrate);
        // closing half kicks of the steps that ended
        let b = self.blocks.as_ref().expect("block steps");
        let half = 0.5 * unit;
        for &i in &self.active {
            let i = i as usize;
            let dt = (b.end[i] - b.start[i]) as f64 * half;
            self.v[i] += self.force[i].a * dt;
            self.u[i] += self.force[i].dudt * dt;
        }
        let t = b.time_of(next);
        self.active_series
            .push((t, self.active.len() as f64 / n as f64));
        let active = std::mem::take(&mut self.active);
        let b = self.blocks.as_mut().expect("block steps");
        b.count_step(&active);
        if next == CYCLE {
            b.planned = false;
            self.active = active;
            return self.check_state("velocity", false);
        }
        self.timing.enter(super::Phase::Timestep, &self.pool);
        let pairs = &self.pairs;
        let neighbours = |i: usize| pairs.of(i).iter().map(|e| e.j as usize);
        let dt_want = &self.dt_want;
        let woken = self
            .pool
            .install(|| b.rebin(&active, dt_want, neighbours))
            .map_err(|i| FailureReason::TimestepCollapse {
                dt: self.dt_want.get(i).copied().unwrap_or(0.0),
            })?;
        self.enter(super::Phase::Integrate);
        self.open(&active);
        // a woken particle's opening kick was for its longer step: take back the difference
        for (j, cut) in woken {
            let dt = cut as f64 * half;
            self.v[j] -= self.force[j].a * dt;
            self.u[j] -= self.force[j].dudt * dt;
        }
        self.active = active;
        self.check_state("velocity", false)
    }

    /// Evaluate the particles `active` (ascending): all of them through [`Self::evaluate`],
    /// else their rows, densities, gradients and forces only.
    fn evaluate_some(&mut self, active: &[u32]) -> Result<(), FailureReason> {
        let n = self.x.len();
        if active.len() == n {
            return self.evaluate();
        }
        self.density_of(Some(active))?;
        with_kernel!(self.cfg.kernel, |kernel| {
            self.gradients_with(kernel, Some(active));
            self.forces_with(kernel, Some(active));
        });
        self.counters.evaluations += 1;
        self.counters.updates += active.len() as u64;
        self.rows_valid = false;
        self.enter(super::Phase::Timestep);
        for &i in active {
            let i = i as usize;
            let f = self.force[i];
            if !(f.a.iter().all(|c| c.is_finite()) && f.dudt.is_finite()) {
                return Err(FailureReason::NonFinite {
                    field: "force",
                    at: hydro::Element::Particle(i),
                });
            }
            self.dt_want[i] = self.cfg.cfl * (self.h[i] / f.vsig);
        }
        Ok(())
    }
}
