//! Steps one task's batch for a fixed number of env steps, for a profiler to watch:
//! `cargo build --release --example profile_step` then
//! `perf record --call-graph dwarf target/release/examples/profile_step cube 64 1 300`
//! (task, envs, threads, env steps; random actions, as the bench's), docs/performance.md.

use deltahands_core::preset_hand;
use deltahands_sim::tasks::registry::find;
use rand::{Rng, SeedableRng};
use serde_json::json;

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let task = a.get(1).map(String::as_str).unwrap_or("cube");
    let n: usize = a.get(2).and_then(|s| s.parse().ok()).unwrap_or(64);
    let threads: usize = a.get(3).and_then(|s| s.parse().ok()).unwrap_or(1);
    let steps: usize = a.get(4).and_then(|s| s.parse().ok()).unwrap_or(300);
    let t = find(task).expect("a task name: cube, cap, cloth");
    let mut b = (t.build)(
        preset_hand(t.default_hand).unwrap(),
        n,
        threads,
        &json!(null),
        &json!(null),
    )
    .unwrap();
    b.reset(Some(0));
    let mut rng = rand_pcg::Pcg64::seed_from_u64(0);
    let d = b.act_dim();
    let start = std::time::Instant::now();
    for _ in 0..steps {
        let act: Vec<f32> = (0..n * d).map(|_| rng.random_range(-1.0..1.0)).collect();
        std::hint::black_box(b.step(&act));
    }
    let s = start.elapsed().as_secs_f64();
    eprintln!(
        "{task}: {} env steps in {s:.2} s, {:.0} env steps/s",
        n * steps,
        (n * steps) as f64 / s
    );
}
