//! The step loop both solvers share: advance to a target time in steps the solver proposes,
//! landing on the target exactly, reporting after every step and stopping on a failure or when
//! the caller asks.

use std::ops::ControlFlow;

use crate::{Failure, FailureReason, Status};

/// A time-explicit solver as the driver sees it: a clock, the step its state allows next, and
/// one step.
pub trait Stepper {
    /// Time reached.
    fn time(&self) -> f64;
    /// Steps completed.
    fn steps(&self) -> u64;
    /// The step the current state allows (CFL and any other limits).
    fn next_dt(&self) -> f64;
    /// A step shorter than `dt_floor() * |target|` is a timestep collapse.
    fn dt_floor(&self) -> f64;
    /// Advance the state by `dt`; the clock is the driver's to set ([`Stepper::set_clock`]).
    /// On failure the state need not be usable.
    fn step(&mut self, dt: f64) -> Result<(), FailureReason>;
    fn set_clock(&mut self, t: f64, steps: u64);
    /// The time the current advance must land on, told before every step: a solver that plans
    /// several steps ahead (block time steps) plans none past it. A failure to plan is the
    /// next step's failure.
    fn set_horizon(&mut self, _target: f64) -> Result<(), FailureReason> {
        Ok(())
    }

    /// Advance to `target`, calling `progress` after every step. Returns `Ok(true)` on reaching
    /// `target`, `Ok(false)` if `progress` asked to stop first (the state is then that after
    /// a whole step, and the run can continue). A failed step is reported with the time and
    /// step number at which it started.
    fn advance_until(
        &mut self,
        target: f64,
        progress: &mut dyn FnMut(&Status) -> ControlFlow<()>,
    ) -> Result<bool, Failure> {
        let floor = self.dt_floor() * target.abs().max(f64::MIN_POSITIVE);
        while self.time() < target {
            let (t0, step0) = (self.time(), self.steps() + 1);
            let fail = |reason| Failure {
                t: t0,
                step: step0,
                reason,
            };
            self.set_horizon(target).map_err(fail)?;
            let mut dt = self.next_dt();
            if !(dt >= floor) {
                return Err(fail(FailureReason::TimestepCollapse { dt }));
            }
            // land on the target without leaving a sliver step
            let remaining = target - t0;
            if dt >= remaining || remaining - dt < 1e-3 * dt {
                dt = remaining;
            }
            self.step(dt).map_err(fail)?;
            let t = if dt == remaining || target - (t0 + dt) <= 1e-14 * target.abs() {
                target
            } else {
                t0 + dt
            };
            self.set_clock(t, step0);
            let flow = progress(&Status {
                t,
                step: step0,
                dt,
                target,
            });
            if flow.is_break() && t < target {
                return Ok(false);
            }
        }
        Ok(true)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Decays `y' = -y` with forward Euler; fails once `y` would fall below `fail_below`.
    struct Decay {
        t: f64,
        steps: u64,
        y: f64,
        dt: f64,
        fail_below: f64,
    }

    impl Stepper for Decay {
        fn time(&self) -> f64 {
            self.t
        }
        fn steps(&self) -> u64 {
            self.steps
        }
        fn next_dt(&self) -> f64 {
            self.dt
        }
        fn dt_floor(&self) -> f64 {
            1e-12
        }
        fn step(&mut self, dt: f64) -> Result<(), FailureReason> {
            self.y -= dt * self.y;
            if self.y < self.fail_below {
                return Err(FailureReason::TimestepCollapse { dt: 0.0 });
            }
            Ok(())
        }
        fn set_clock(&mut self, t: f64, steps: u64) {
            self.t = t;
            self.steps = steps;
        }
    }

    fn decay(dt: f64) -> Decay {
        Decay {
            t: 0.0,
            steps: 0,
            y: 1.0,
            dt,
            fail_below: 0.0,
        }
    }

    #[test]
    fn lands_on_the_target_without_a_sliver() {
        // 0.3 / 0.1 is not an integer in floating point: the last step must still land exactly
        let mut s = decay(0.1);
        let mut seen = Vec::new();
        let done = s
            .advance_until(0.3, &mut |st| {
                seen.push((st.step, st.dt));
                ControlFlow::Continue(())
            })
            .unwrap();
        assert!(done);
        assert_eq!(s.time(), 0.3);
        assert_eq!(s.steps(), 3);
        assert_eq!(seen.len(), 3);
        // a step within 1e-3 of the remaining time is stretched to it, not followed by a sliver
        let mut s = decay(0.1);
        s.advance_until(0.10005, &mut |_| ControlFlow::Continue(()))
            .unwrap();
        assert_eq!((s.time(), s.steps()), (0.10005, 1));
    }

    #[test]
    fn stops_when_asked_and_continues() {
        let mut s = decay(0.1);
        let done = s
            .advance_until(1.0, &mut |st| {
                if st.step == 4 {
                    ControlFlow::Break(())
                } else {
                    ControlFlow::Continue(())
                }
            })
            .unwrap();
        assert!(!done);
        assert_eq!(s.steps(), 4);
        let done = s
            .advance_until(1.0, &mut |_| ControlFlow::Continue(()))
            .unwrap();
        assert!(done);
        assert_eq!(s.time(), 1.0);
        assert_eq!(s.steps(), 10);
    }

    #[test]
    fn failures_carry_the_start_of_the_failed_step() {
        let mut s = Decay {
            fail_below: 0.5,
            ..decay(0.1)
        };
        let f = s
            .advance_until(1.0, &mut |_| ControlFlow::Continue(()))
            .unwrap_err();
        // 0.9^7 = 0.478 < 0.5: the 7th step fails, having started after six
        assert_eq!(f.step, 7);
        assert!((f.t - 0.6).abs() < 1e-15);
        let mut s = decay(1e-14);
        let f = s
            .advance_until(1.0, &mut |_| ControlFlow::Continue(()))
            .unwrap_err();
        assert_eq!((f.step, f.t), (1, 0.0));
        assert!(matches!(f.reason, FailureReason::TimestepCollapse { dt } if dt == 1e-14));
    }
}
