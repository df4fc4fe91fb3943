//! A run interrupted by `state` and continued by `restore` into a fresh mesh is the
//! uninterrupted run, bit for bit.

use crate::common;

use std::ops::ControlFlow;

use common::{advance, mesh_of};
use fvm::{ConfigError, Mesh, MeshState, Stepper};
use problems::kelvin_helmholtz::KelvinHelmholtz;

/// Every conserved value's bits, in cell order.
fn bits<const D: usize>(m: &Mesh<D>) -> Vec<u64> {
    m.conserved()
        .iter()
        .flat_map(|u| {
            std::iter::once(u.rho)
                .chain(u.m.iter().copied())
                .chain([u.e])
        })
        .map(f64::to_bits)
        .collect()
}

#[test]
fn restored_run_continues_bit_for_bit() {
    let kh = KelvinHelmholtz::default();
    let t2 = 0.12;
    let mut whole = mesh_of(&kh, 48);
    advance(&mut whole, t2);

    // interrupted after a whole step (as a checkpoint is taken), so the steps are the same
    let mut first = mesh_of(&kh, 48);
    let done = first
        .advance_until(t2, &mut |s| {
            if s.step == 20 {
                ControlFlow::Break(())
            } else {
                ControlFlow::Continue(())
            }
        })
        .unwrap();
    assert!(!done);
    let s = first.state();
    assert!(s.step == 20 && s.t > 0.0 && s.t < t2);
    drop(first);
    let mut second = mesh_of(&kh, 48);
    second.restore(s.clone()).unwrap();
    assert_eq!((second.time(), second.steps()), (s.t, 20));
    advance(&mut second, t2);

    assert_eq!(second.time(), whole.time());
    assert_eq!(second.steps(), whole.steps());
    assert_eq!(second.counters(), whole.counters());
    assert_eq!(second.next_dt().to_bits(), whole.next_dt().to_bits());
    assert_eq!(bits(&second), bits(&whole));
    assert_eq!(second.snapshot().tag, whole.snapshot().tag);
    // the primitives are recomputed as a step does
    assert_eq!(second.primitives(), whole.primitives());
}

#[test]
fn restore_rejects_a_wrong_state_and_leaves_the_mesh_alone() {
    let kh = KelvinHelmholtz::default();
    let mut m = mesh_of(&kh, 16);
    let before = m.state();
    let short = MeshState {
        u: before.u[1..].to_vec(),
        ..before.clone()
    };
    assert!(matches!(m.restore(short), Err(ConfigError::State(_))));
    let mut bad = before.clone();
    bad.u[3].rho = -1.0;
    assert!(matches!(m.restore(bad), Err(ConfigError::State(_))));
    assert_eq!(m.state(), before);
}
