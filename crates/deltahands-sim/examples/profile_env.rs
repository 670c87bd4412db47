use deltahands_core::preset_hand;
use deltahands_sim::batch::BatchEnv;
use deltahands_sim::tasks::cube::CubeConfig;
use rand::{Rng, SeedableRng};
fn main() {
    let hold = std::env::args().nth(1).as_deref() == Some("hold");
    let mut b = BatchEnv::new(CubeConfig::new(preset_hand("paper-9").unwrap()), 64, 1).unwrap();
    let obs = b.reset(Some(0));
    let m = 9;
    let d = b.obs_dim();
    let mut rng = rand_pcg::Pcg64::seed_from_u64(0);
    let hold_a: Vec<f32> = (0..64)
        .flat_map(|i| {
            obs[i * d..i * d + m]
                .iter()
                .map(|a| (a / 0.02 * 2.0 - 1.0) as f32)
                .collect::<Vec<_>>()
        })
        .collect();
    let t = std::time::Instant::now();
    let mut resets = 0;
    for _ in 0..300 {
        let a: Vec<f32> = if hold {
            hold_a.clone()
        } else {
            (0..64 * m).map(|_| rng.random_range(-1.0..1.0)).collect()
        };
        let s = b.step(&a);
        resets += s
            .terminated
            .iter()
            .zip(&s.truncated)
            .filter(|(a, b)| **a || **b)
            .count();
    }
    let el = t.elapsed().as_secs_f64();
    println!("{} steps/s on 1 thread, resets {resets}", 300.0 * 64.0 / el);
}
