//! Batched env throughput of every task: 64 envs of the paper-9 hand at 20 Hz (5 physics
//! steps of 10 ms per env step), random actions (episodes end and reset as in early
//! training), on 1 thread and on all cores. Criterion's throughput is env steps per second.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use deltahands_core::preset_hand;
use deltahands_sim::batch::BatchEnv;
use deltahands_sim::tasks::cap::{CapConfig, CapTask};
use deltahands_sim::tasks::cube::{CubeConfig, CubeTask};
use deltahands_sim::tasks::{Task, TaskConfig};
use rand::{Rng, SeedableRng};

fn bench_task<T: Task>(c: &mut Criterion, name: &str, cfg: impl Fn() -> TaskConfig<T::Params>) {
    let cores = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    let mut g = c.benchmark_group(name);
    g.sample_size(20);
    for &(n, threads) in &[(1usize, 1usize), (64, 1), (64, cores)] {
        let mut b = BatchEnv::<T>::new(cfg(), n, threads).unwrap();
        b.reset(Some(0));
        let mut rng = rand_pcg::Pcg64::seed_from_u64(0);
        let actions: Vec<Vec<f32>> = (0..64)
            .map(|_| {
                (0..n * b.act_dim())
                    .map(|_| rng.random_range(-1.0..1.0))
                    .collect()
            })
            .collect();
        let mut k = 0;
        g.throughput(Throughput::Elements(n as u64));
        g.bench_function(format!("{n}_envs_{threads}_threads"), |bench| {
            bench.iter(|| {
                k = (k + 1) % actions.len();
                std::hint::black_box(b.step(&actions[k]));
            })
        });
    }
    g.finish();
}

fn env(c: &mut Criterion) {
    bench_task::<CubeTask>(c, "cube_env", || {
        CubeConfig::new(preset_hand("paper-9").unwrap())
    });
    bench_task::<CapTask>(c, "cap_env", || {
        CapConfig::new(preset_hand("paper-9").unwrap())
    });
}

criterion_group!(benches, env);
criterion_main!(benches);
