//! Conversions of the particle solver's reports into the solver-neutral ones of `hydro`, so that
//! one interface can drive the particle and the mesh solver alike.

use hydro::failure::Element;

use crate::integrate::{Failure, FailureReason, Status};

impl From<FailureReason> for hydro::FailureReason {
    fn from(r: FailureReason) -> Self {
        use hydro::FailureReason as H;
        match r {
            FailureReason::NonFinite { field, particle } => H::NonFinite {
                field,
                at: Element::Particle(particle),
            },
            FailureReason::NonPositiveDensity { particle, value } => H::NonPositiveDensity {
                at: Element::Particle(particle),
                value,
            },
            FailureReason::NonPositiveEnergy { particle, value } => H::NonPositiveEnergy {
                at: Element::Particle(particle),
                value,
            },
            FailureReason::TimestepCollapse { dt } => H::TimestepCollapse { dt },
            FailureReason::SmoothingLength { particle, detail } => {
                H::SmoothingLength { particle, detail }
            }
        }
    }
}

impl From<Failure> for hydro::Failure {
    fn from(f: Failure) -> Self {
        Self {
            t: f.t,
            step: f.step,
            reason: f.reason.into(),
        }
    }
}

impl From<Status> for hydro::Status {
    fn from(s: Status) -> Self {
        Self {
            t: s.t,
            step: s.step,
            dt: s.dt,
            target: s.target,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn converted_reasons_print_and_classify_alike() {
        let all = [
            FailureReason::NonFinite {
                field: "position",
                particle: 3,
            },
            FailureReason::NonPositiveDensity {
                particle: 4,
                value: -1.5,
            },
            FailureReason::NonPositiveEnergy {
                particle: 5,
                value: -0.0,
            },
            FailureReason::TimestepCollapse { dt: 1e-20 },
            FailureReason::SmoothingLength {
                particle: 6,
                detail: "no root".into(),
            },
        ];
        for r in all {
            let f = Failure {
                t: 0.25,
                step: 7,
                reason: r.clone(),
            };
            let h: hydro::Failure = f.clone().into();
            assert_eq!(h.to_string(), f.to_string());
            assert_eq!(h.reason.class(), r.class());
            assert_eq!((h.t, h.step), (f.t, f.step));
        }
    }
}
