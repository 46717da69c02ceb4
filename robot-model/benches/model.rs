//! Per-call cost of the model's algorithms on the project's Panda (`cargo bench -p robot-model`).
//! Targets from the issue: RNEA <= 1.5 us and CRBA <= 0.8 us (1.5x Pinocchio's figures in
//! REFERENCE.md section 11), FK + Jacobian < 1 us, IK < 2 us. Inputs cycle through 256 fixed-seed
//! random configurations so branch prediction cannot learn one.

use avatar_core::bench::{machine, measure, pin, report};
use avatar_core::rng::SplitMix64;
use robot_model::ik::PandaIk;
use robot_model::{Data, Model, crba, fk, forward_dynamics, gravity, jacobian, rnea};

fn main() {
    println!("robot-model benchmarks on {}", machine());
    pin(1);
    let model = Model::panda().unwrap();
    let mut data = Data::new(&model);
    let flange = model.frame_id("panda_link8").unwrap();
    let lim: Vec<_> = model.joint_limits().copied().collect();
    let mut rng = SplitMix64(42);
    let inputs: Vec<([f64; 7], [f64; 7], [f64; 7])> = (0..256)
        .map(|_| {
            let q = std::array::from_fn(|i| lim[i].lower + (lim[i].upper - lim[i].lower) * rng.unit());
            let v = std::array::from_fn(|_| 4.0 * rng.unit() - 2.0);
            let a = std::array::from_fn(|_| 10.0 * rng.unit() - 5.0);
            (q, v, a)
        })
        .collect();
    let (batches, ms) = (31, 20.0);
    let mut next = cycle(&inputs);
    report(
        "rnea (q, v, a)",
        &measure(batches, ms, || {
            let (q, v, a) = next();
            rnea(&model, &mut data, &q, &v, &a)[0]
        }),
        Some(1500.0),
    );
    let mut next = cycle(&inputs);
    report(
        "crba (mass matrix)",
        &measure(batches, ms, || {
            let (q, _, _) = next();
            crba(&model, &mut data, &q)[(0, 0)]
        }),
        Some(800.0),
    );
    let mut next = cycle(&inputs);
    report(
        "gravity (rnea, v = a = 0)",
        &measure(batches, ms, || {
            let (q, _, _) = next();
            gravity(&model, &mut data, &q)[1]
        }),
        None,
    );
    let mut next = cycle(&inputs);
    report(
        "fk (all frames)",
        &measure(batches, ms, || {
            let (q, _, _) = next();
            fk(&model, &mut data, &q);
            data.o_m_i[flange].translation.x
        }),
        None,
    );
    let mut next = cycle(&inputs);
    report(
        "fk + jacobian (flange)",
        &measure(batches, ms, || {
            let (q, _, _) = next();
            jacobian(&model, &mut data, &q, flange)[(0, 0)]
        }),
        Some(1000.0),
    );
    let mut next = cycle(&inputs);
    report(
        "forward dynamics (crba + rnea + cholesky)",
        &measure(batches, ms, || {
            let (q, v, a) = next();
            forward_dynamics(&model, &mut data, &q, &v, &a, true).map(|x| x[0]).unwrap_or(0.0)
        }),
        None,
    );
    let ik = PandaIk::default();
    let poses: Vec<_> = inputs.iter().map(|(q, _, _)| (ik.fk_flange(q), q[6], *q)).collect();
    let mut j = 0usize;
    report(
        "ik case-consistent (flange)",
        &measure(batches, ms, || {
            j = (j + 1) & 255;
            let (t, q7, q) = &poses[j];
            ik.solve_case_consistent(t, *q7, q).map(|s| s[0]).unwrap_or(0.0)
        }),
        Some(2000.0),
    );
    let mut j = 0usize;
    report(
        "ik all solutions (flange)",
        &measure(batches, ms, || {
            j = (j + 1) & 255;
            let (t, q7, _) = &poses[j];
            ik.solve_all(t, *q7).map(|s| s.len()).unwrap_or(0)
        }),
        None,
    );
}

/// Hands out the inputs in turn.
fn cycle<T: Copy>(v: &[T]) -> impl FnMut() -> T + '_ {
    let mut i = 0usize;
    move || {
        i = (i + 1) % v.len();
        v[i]
    }
}
