//! An env's saved state continues bit for bit, whatever the task, and a state of another
//! env is refused with the difference named.

use deltahands_core::preset_hand;
use deltahands_sim::tasks::registry::TASKS;
use rand::{Rng, SeedableRng};
use serde_json::json;

fn bits(v: &[f32]) -> Vec<u32> {
    v.iter().map(|x| x.to_bits()).collect()
}

#[test]
fn a_restored_state_continues_identically_for_every_task() {
    for t in TASKS {
        for hand in ["paper-12", "paper-9", "paper-5"] {
            let h = preset_hand(hand).unwrap();
            let mut a = (t.build)(h.clone(), 2, 1, &json!(null), &json!(null)).unwrap();
            let mut b = (t.build)(h, 1, 1, &json!(null), &json!(null)).unwrap();
            a.reset(Some(11));
            b.reset(Some(99));
            let mut rng = rand_pcg::Pcg64::seed_from_u64(5);
            let dim = a.act_dim();
            let mut act = |n: usize| -> Vec<f32> {
                (0..n * dim).map(|_| rng.random_range(-1.0..1.0)).collect()
            };
            for _ in 0..7 {
                a.step(&act(2));
            }
            let state = a.get_state(1);
            let obs = b.set_state(0, &state).unwrap();
            assert_eq!(b.elapsed_steps(0), a.elapsed_steps(1), "{}", t.name);
            let d = a.obs_dim();
            // Run past the time limit of short episodes too: autoresets draw from the
            // restored generator.
            b.set_time_limit(9);
            a.set_time_limit(9);
            let mut last = obs;
            for k in 0..25 {
                let x = act(2);
                let sa = a.step(&x);
                let sb = b.step(&x[dim..]);
                assert_eq!(
                    bits(&sa.obs[d..]),
                    bits(&sb.obs),
                    "{} {hand} step {k}",
                    t.name
                );
                assert_eq!(bits(&sa.reward[1..]), bits(&sb.reward), "{} {hand}", t.name);
                assert_eq!(sa.truncated[1], sb.truncated[0]);
                assert_eq!(
                    sa.values.iter().map(|c| c[1].to_bits()).collect::<Vec<_>>(),
                    sb.values.iter().map(|c| c[0].to_bits()).collect::<Vec<_>>()
                );
                last = sb.obs;
            }
            assert!(last.iter().all(|v| v.is_finite()));
        }
    }
}

#[test]
fn a_state_of_another_env_is_refused_naming_the_difference() {
    let cube = &TASKS[0];
    let cap = &TASKS[1];
    let h = preset_hand("paper-9").unwrap();
    let a = (cube.build)(h.clone(), 1, 1, &json!(null), &json!(null)).unwrap();
    let s = a.get_state(0);
    let mut other = (cap.build)(h.clone(), 1, 1, &json!(null), &json!(null)).unwrap();
    let e = other.set_state(0, &s).unwrap_err().to_string();
    assert!(
        e.contains("state") && e.contains("cube") && e.contains("cap"),
        "{e}"
    );
    let mut b = (cube.build)(
        preset_hand("paper-12").unwrap(),
        1,
        1,
        &json!(null),
        &json!(null),
    )
    .unwrap();
    let e = b.set_state(0, &s).unwrap_err().to_string();
    assert!(e.contains("paper-9") && e.contains("paper-12"), "{e}");
    let mut c = (cube.build)(
        h.clone(),
        1,
        1,
        &json!(null),
        &json!({"reward": {"drop": 1.0}}),
    )
    .unwrap();
    let e = c.set_state(0, &s).unwrap_err().to_string();
    assert!(e.contains("reward.drop"), "{e}");
    let mut bad = s.clone();
    bad[4] ^= 0x7f;
    let e = b.set_state(0, &bad).unwrap_err().to_string();
    assert!(e.contains("state"), "{e}");
    assert!(b
        .set_state(0, b"nope")
        .unwrap_err()
        .to_string()
        .contains("not a DeltaHands env state"));
    // A different time limit is not a different env.
    let mut d = (cube.build)(h, 1, 1, &json!({"max_episode_steps": 7}), &json!(null)).unwrap();
    d.set_state(0, &s).unwrap();
}
