//! How a run of either solver reports progress and stops: [`Status`] after every step,
//! [`Failure`] `{ t, step, reason }` when the state turns unphysical.
//!
//! Both solvers produce these directly; the reason names the element (particle or cell) in
//! the order of the solver's snapshot.

use std::fmt;

/// Progress report after each step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Status {
    /// Time reached.
    pub t: f64,
    /// Steps completed.
    pub step: u64,
    /// The step just taken.
    pub dt: f64,
    /// The time being advanced to.
    pub target: f64,
}

/// The resolution element a failure was found at, in the solver's snapshot order.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Element {
    Particle(usize),
    Cell(usize),
}

impl Element {
    pub fn index(self) -> usize {
        match self {
            Self::Particle(i) | Self::Cell(i) => i,
        }
    }
}

impl fmt::Display for Element {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Particle(i) => write!(f, "particle {i}"),
            Self::Cell(i) => write!(f, "cell {i}"),
        }
    }
}

/// Why a run stopped early.
#[derive(Clone, Debug, PartialEq)]
pub enum FailureReason {
    NonFinite {
        field: &'static str,
        at: Element,
    },
    NonPositiveDensity {
        at: Element,
        value: f64,
    },
    /// Specific internal energy (particles).
    NonPositiveEnergy {
        at: Element,
        value: f64,
    },
    /// Pressure (mesh cells; with a positive density the same as a non-positive energy).
    NonPositivePressure {
        at: Element,
        value: f64,
    },
    TimestepCollapse {
        dt: f64,
    },
    /// SPH: the smoothing-length solve failed.
    SmoothingLength {
        particle: usize,
        detail: String,
    },
}

impl fmt::Display for FailureReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NonFinite { field, at } => write!(f, "non-finite {field} at {at}"),
            Self::NonPositiveDensity { at, value } => {
                write!(f, "non-positive density {value:e} at {at}")
            }
            Self::NonPositiveEnergy { at, value } => {
                write!(f, "non-positive internal energy {value:e} at {at}")
            }
            Self::NonPositivePressure { at, value } => {
                write!(f, "non-positive pressure {value:e} at {at}")
            }
            Self::TimestepCollapse { dt } => write!(f, "timestep collapsed to {dt:e}"),
            Self::SmoothingLength { particle, detail } => {
                write!(f, "smoothing length of particle {particle}: {detail}")
            }
        }
    }
}

impl FailureReason {
    /// Short machine-readable class for tables.
    pub fn class(&self) -> &'static str {
        match self {
            Self::NonFinite { .. } => "nan",
            Self::NonPositiveDensity { .. } => "negative-density",
            Self::NonPositiveEnergy { .. } => "negative-energy",
            Self::NonPositivePressure { .. } => "negative-pressure",
            Self::TimestepCollapse { .. } => "dt-collapse",
            Self::SmoothingLength { .. } => "h-solve",
        }
    }
}

/// A run that stopped: time reached before the failing step, that step's number, and why.
#[derive(Clone, Debug, PartialEq)]
pub struct Failure {
    pub t: f64,
    pub step: u64,
    pub reason: FailureReason,
}

impl fmt::Display for Failure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "step {} at t = {}: {}", self.step, self.t, self.reason)
    }
}

impl std::error::Error for Failure {}
