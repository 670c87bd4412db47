//! Cost of the pinched-cube scene (4 soft fingers holding a 30 mm cube above the table,
//! sleeping off) at the default schedule: one world on one thread, and 64 worlds stepped
//! with rayon on all cores, several physics steps per rayon task.

use criterion::{criterion_group, criterion_main, Criterion};
use deltahands_core::preset_hand;
use deltahands_sim::scenes::{cube_world, pinch_and_lift, CubeSpec};
use deltahands_sim::{PhysicsParams, Schedule, World};
use rayon::prelude::*;
use std::hint::black_box;

fn pinched() -> World {
    let mut w = cube_world(
        preset_hand("paper-9").unwrap(),
        CubeSpec::default(),
        PhysicsParams::default(),
    )
    .unwrap();
    pinch_and_lift(&mut w, CubeSpec::default(), 0.01);
    assert!(w.physics_error().is_none());
    w
}

fn cube(c: &mut Criterion) {
    let s = Schedule::DEFAULT;
    let steps_per_second = (1.0 / s.dt).round() as usize;
    println!(
        "schedule: dt = {} ms, {} solver iterations, length_unit = {} m, contact frequency = {} Hz; \
         {} physics steps per simulated second",
        s.dt * 1e3,
        s.solver_iterations,
        s.length_unit,
        s.contact_frequency,
        steps_per_second
    );
    let mut g = c.benchmark_group("pinched_cube");
    g.sample_size(20);
    let base = pinched();
    let snap = base.snapshot();
    let mut w = pinched();
    g.bench_function("one_world_one_simulated_second", |b| {
        b.iter(|| {
            w.restore(&snap);
            w.steps(steps_per_second);
            black_box(w.object_pose(0));
        })
    });
    let mut worlds: Vec<World> = (0..64).map(|_| pinched()).collect();
    g.bench_function("64_worlds_rayon_one_simulated_second", |b| {
        b.iter(|| {
            worlds.par_iter_mut().for_each(|w| {
                w.restore(&snap);
                // Each rayon task runs one control step (5 physics steps) at a time, as
                // the batched env does.
                for _ in 0..steps_per_second / 5 {
                    w.steps(5);
                }
            });
            black_box(worlds[0].object_pose(0));
        })
    });
    g.bench_function("snapshot_restore", |b| {
        b.iter(|| {
            w.restore(black_box(&snap));
        })
    });
    g.finish();
}

criterion_group!(benches, cube);
criterion_main!(benches);
