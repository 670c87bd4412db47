use deltahands_core::preset_hand;
use deltahands_sim::batch::BatchEnv;
use deltahands_sim::tasks::cube::{CubeConfig, CubeEnv, CubeTask};
use rand::{Rng, SeedableRng};
use std::sync::Arc;

fn rollout(threads: usize, seed: u64) -> Vec<u32> {
    let cfg = CubeConfig::new(preset_hand("paper-9").unwrap());
    let mut b = BatchEnv::<CubeTask>::new(cfg, 4, threads).unwrap();
    let mut trace: Vec<u32> = b.reset(Some(seed)).iter().map(|v| v.to_bits()).collect();
    let mut rng = rand_pcg::Pcg64::seed_from_u64(1);
    for _ in 0..150 {
        let act: Vec<f32> = (0..4 * b.act_dim())
            .map(|_| rng.random_range(-1.0..1.0))
            .collect();
        let s = b.step(&act);
        trace.extend(
            s.obs
                .iter()
                .chain(&s.reward)
                .chain(&s.final_obs)
                .map(|v| v.to_bits()),
        );
        trace.extend(s.terminated.iter().map(|&t| t as u32));
    }
    trace
}

#[test]
fn same_seed_same_rollout_for_any_thread_count() {
    let a = rollout(1, 3);
    assert_eq!(a, rollout(2, 3));
    assert_eq!(a, rollout(1, 3));
    assert_ne!(a, rollout(1, 4));
}

#[test]
fn holding_still_keeps_the_cube_and_does_not_succeed() {
    let cfg = Arc::new(CubeConfig::new(preset_hand("paper-9").unwrap()));
    let mut e = CubeEnv::new(cfg).unwrap();
    let mut obs = vec![0.0; e.obs_dim()];
    let mut successes = 0;
    let mut drops = 0;
    for ep in 0..20 {
        e.seed(ep);
        e.reset(&mut obs);
        let m = e.config().hand.num_actuators();
        // The action that keeps the actuators where the reset grasp put them.
        let hold: Vec<f32> = obs[..m]
            .iter()
            .zip(e.config().hand.actuator_stroke())
            .map(|(a, s)| (2.0 * *a as f64 / s - 1.0) as f32)
            .collect();
        for _ in 0..100 {
            let out = e.step(&hold, &mut obs);
            assert!(!out.physics_error);
            if out.terminated || out.truncated {
                successes += out.is_success as usize;
                drops += out.info.dropped as usize;
                break;
            }
        }
    }
    assert_eq!(drops, 0, "holding still dropped the cube");
    assert!(
        successes <= 1,
        "{successes} of 20 do-nothing episodes succeeded"
    );
}
