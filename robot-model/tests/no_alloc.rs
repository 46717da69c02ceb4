//! Proves that no algorithm allocates after `Data::new`, with a counting global allocator
//! (this file is its own test binary, so the counter sees only this test's thread).

use avatar_core::alloc_count::{CountingAllocator, count};
use robot_model::{Data, Model, coriolis, crba, fk, forward_dynamics, gravity, jacobian, nonlinear_effects, rnea};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

#[test]
fn algorithms_do_not_allocate() {
    let model = Model::panda().unwrap();
    let mut data = Data::new(&model);
    let ik = robot_model::ik::PandaIk::default();
    let flange = model.frame_id("panda_link8").unwrap();
    let mut q = [0.1, -0.5, 0.2, -2.0, 0.1, 1.6, 0.3];
    let v = [0.1; 7];
    let a = [0.2; 7];
    // The counter works: one allocation is seen as one.
    assert_eq!(count(|| Vec::<u8>::with_capacity(16)).1, 1);
    let mut sink = 0.0;
    let ((), allocations) = count(|| {
        for i in 0..5000 {
            q[0] = 0.1 + 1e-4 * i as f64;
            fk(&model, &mut data, &q);
            sink += jacobian(&model, &mut data, &q, flange)[(0, 0)];
            sink += rnea(&model, &mut data, &q, &v, &a)[0];
            sink += nonlinear_effects(&model, &mut data, &q, &v)[1];
            sink += gravity(&model, &mut data, &q)[2];
            sink += coriolis(&model, &mut data, &q, &v)[3];
            sink += crba(&model, &mut data, &q)[(1, 1)];
            sink += forward_dynamics(&model, &mut data, &q, &v, &a, true).unwrap()[4];
            let t = ik.fk_flange(&q);
            if let Ok(s) = ik.solve_case_consistent(&t, q[6], &q) {
                sink += s[0];
            }
        }
    });
    assert!(sink.is_finite());
    assert_eq!(allocations, 0, "{allocations} allocations in 5000 iterations");
}
