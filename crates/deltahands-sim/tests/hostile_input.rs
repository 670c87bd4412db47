//! Hostile input, in one test binary (so that CI builds one more, not two).
//!
//! The extreme values of the hostile-input issue: every one is refused with a config
//! error naming its field before anything is allocated, built or stepped.
//!
//! A fixed-seed fuzzer of the state decoder: valid states of every task, mutated (bytes
//! flipped, bad numbers spliced in, cut, junk appended, chunks repeated), half of them
//! resealed with a fresh checksum so that they reach the validation behind it. Every
//! mutated state must be refused with an error on `state` (and leave the env as it was)
//! or be restored and step with finite observations and rewards: no panic, no crash.
//!
//! `DH_FUZZ_STATES` sets the cases per task (CI: 2,000; the long mode of
//! docs/reliability.md: 100,000); `DH_FUZZ_SEED` the seed; `DH_FUZZ_RESEAL` the share of
//! mutated states resealed (0.5).

use std::time::Instant;

use deltahands_core::{preset, preset_hand, Error, Hand};
use deltahands_sim::tasks::registry::find;
use deltahands_sim::tasks::registry::TASKS;
use deltahands_sim::tasks::state::reseal;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use serde_json::{json, Value};

const BAD_F32: [f32; 7] = [
    f32::NAN,
    f32::INFINITY,
    f32::NEG_INFINITY,
    1e30,
    -1e30,
    3.4e38,
    1e-45,
];
const BAD_F64: [f64; 6] = [
    f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
    1e300,
    -1e300,
    1e9,
];

fn mutate(rng: &mut Pcg64, s: &[u8], reseal_p: f64) -> Vec<u8> {
    let mut b = s.to_vec();
    for _ in 0..rng.random_range(1..=3) {
        if b.is_empty() {
            break;
        }
        let at = rng.random_range(0..b.len());
        match rng.random_range(0..8) {
            0 => b[at] ^= 1 << rng.random_range(0..8),
            1 => b[at] = rng.random(),
            2 => {
                let v = BAD_F32[rng.random_range(0..BAD_F32.len())].to_le_bytes();
                let end = (at + 4).min(b.len());
                b[at..end].copy_from_slice(&v[..end - at]);
            }
            3 => {
                let v = BAD_F64[rng.random_range(0..BAD_F64.len())].to_le_bytes();
                let end = (at + 8).min(b.len());
                b[at..end].copy_from_slice(&v[..end - at]);
            }
            4 => b.truncate(at),
            5 => b.extend((0..rng.random_range(1..64)).map(|_| rng.random::<u8>())),
            6 => {
                // A varint of the largest length: a huge allocation if trusted.
                let end = (at + 5).min(b.len());
                for x in &mut b[at..end] {
                    *x = 0xff;
                }
            }
            _ => {
                let len = rng.random_range(1..64).min(b.len() - at);
                let chunk = b[at..at + len].to_vec();
                let to = rng.random_range(0..b.len());
                b.splice(to..to, chunk);
            }
        }
    }
    if rng.random_bool(reseal_p) {
        reseal(&mut b);
    }
    b
}

#[derive(Default, Debug)]
struct Tally {
    cases: usize,
    refused: usize,
    restored: usize,
    panics: usize,
    non_finite: usize,
    physics_errors: usize,
}

fn fuzz_task(k: usize, cases: usize, seed: u64, reseal_p: f64) -> Tally {
    let t = &TASKS[k];
    let h = preset_hand("paper-9").unwrap();
    let mut env = (t.build)(h.clone(), 1, 1, &json!(null), &json!(null)).unwrap();
    env.reset(Some(3));
    let dim = env.act_dim();
    let mut rng = Pcg64::seed_from_u64(seed ^ (k as u64).wrapping_mul(0x9e37_79b9));
    // Valid states at a few points of an episode.
    let mut valid = vec![env.get_state(0)];
    for i in 0..12 {
        let a: Vec<f32> = (0..dim).map(|_| rng.random_range(-1.0..1.0)).collect();
        env.step(&a);
        if i % 4 == 3 {
            valid.push(env.get_state(0));
        }
    }
    let mut tally = Tally::default();
    for _ in 0..cases {
        tally.cases += 1;
        let base = &valid[rng.random_range(0..valid.len())];
        let bytes = mutate(&mut rng, base, reseal_p);
        let before = env.get_state(0);
        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| env.set_state(0, &bytes)));
        match r {
            Err(_) => {
                tally.panics += 1;
                env = (t.build)(h.clone(), 1, 1, &json!(null), &json!(null)).unwrap();
                env.reset(Some(3));
            }
            Ok(Err(e)) => {
                tally.refused += 1;
                let m = e.to_string();
                assert!(m.contains("state"), "{}: {m}", t.name);
                assert!(
                    env.get_state(0) == before,
                    "{}: a refused state changed the env ({m})",
                    t.name
                );
            }
            Ok(Ok(obs)) => {
                tally.restored += 1;
                if !obs.iter().all(|v| v.is_finite()) {
                    tally.non_finite += 1;
                }
                for _ in 0..3 {
                    let a: Vec<f32> = (0..dim).map(|_| rng.random_range(-1.0..1.0)).collect();
                    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| env.step(&a))) {
                        Err(_) => {
                            tally.panics += 1;
                            env = (t.build)(h.clone(), 1, 1, &json!(null), &json!(null)).unwrap();
                            env.reset(Some(3));
                            break;
                        }
                        Ok(s) => {
                            if !(s.obs.iter().all(|v| v.is_finite())
                                && s.reward.iter().all(|v| v.is_finite()))
                            {
                                tally.non_finite += 1;
                            }
                            if s.flags[1][0] {
                                tally.physics_errors += 1;
                            }
                        }
                    }
                }
                // Back to a valid state for the next case.
                env.set_state(0, base).unwrap();
            }
        }
    }
    tally
}

#[test]
fn mutated_states_are_refused_or_step_finitely_on_every_task() {
    let cases: usize = std::env::var("DH_FUZZ_STATES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(2000);
    let reseal_p: f64 = std::env::var("DH_FUZZ_RESEAL")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(0.5);
    let seed: u64 = std::env::var("DH_FUZZ_SEED")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(0);
    let mut failed = Vec::new();
    for (k, task) in TASKS.iter().enumerate() {
        let start = std::time::Instant::now();
        let t = fuzz_task(k, cases, seed, reseal_p);
        eprintln!(
            "state fuzz {}: {t:?} in {:.1} s",
            task.name,
            start.elapsed().as_secs_f64()
        );
        if t.panics > 0 || t.non_finite > 0 {
            failed.push(format!("{}: {t:?}", task.name));
        }
    }
    assert!(failed.is_empty(), "{failed:?}");
}

#[test]
fn a_state_with_trailing_bytes_or_a_changed_byte_is_refused() {
    for t in TASKS {
        let mut env = (t.build)(
            preset_hand("paper-9").unwrap(),
            1,
            1,
            &json!(null),
            &json!(null),
        )
        .unwrap();
        env.reset(Some(1));
        let s = env.get_state(0);
        let mut longer = s.clone();
        longer.push(0);
        let e = env.set_state(0, &longer).unwrap_err().to_string();
        assert!(e.contains("checksum"), "{e}");
        reseal(&mut longer);
        // Resealed, the junk byte sits before the checksum: refused as bytes after the end.
        let e = env.set_state(0, &longer).unwrap_err().to_string();
        assert!(e.contains("after its end"), "{e}");
        let mut changed = s.clone();
        let n = changed.len();
        changed[n / 2] ^= 0x10;
        let e = env.set_state(0, &changed).unwrap_err().to_string();
        assert!(e.contains("checksum"), "{e}");
        env.set_state(0, &s).unwrap();
    }
}

fn refused(task: &str, cfg: Value, field: &str) {
    let t = find(task).unwrap();
    let start = Instant::now();
    let r = (t.build)(preset_hand("paper-9").unwrap(), 1, 1, &json!(null), &cfg);
    let e = match r {
        Err(e) => e,
        Ok(_) => panic!("{task} {cfg}: accepted"),
    };
    let m = e.to_string();
    assert!(matches!(e, Error::Config(_)), "{task} {cfg}: {m}");
    assert!(m.contains(field), "{task} {cfg}: {m}");
    assert!(start.elapsed().as_secs_f64() < 5.0, "{task} {cfg}: slow");
}

#[test]
fn task_configs_that_hung_panicked_or_overflowed_are_refused() {
    for task in ["cube", "cap", "cloth", "cable"] {
        refused(task, json!({"control_dt": 1e9}), "control_dt");
        refused(
            task,
            json!({"physics": {"schedule": {"dt": 1e-7}}}),
            "physics.schedule.dt",
        );
        refused(
            task,
            json!({"control_dt": 1.0, "physics": {"schedule": {"dt": 1e-4}}}),
            "control_dt",
        );
        refused(task, json!({"action_penalty": 1e300}), "action_penalty");
    }
    refused("cloth", json!({"cloth": {"substep": 0.0}}), "cloth.substep");
    refused(
        "cloth",
        json!({"cloth": {"substep": 1e-9}}),
        "cloth.substep",
    );
    refused(
        "cloth",
        json!({"cloth": {"substep": 1e-5}}),
        "cloth.substep",
    );
    refused(
        "cloth",
        json!({"cloth": {"iterations": 1_000_000}}),
        "cloth.iterations",
    );
    refused(
        "cable",
        json!({"cable": {"substep": 1e-9}}),
        "cable.substep",
    );
    refused("cube", json!({"goal_yaw": -1.0}), "goal_yaw");
    refused("cube", json!({"goal_height": -1.0}), "goal_height");
    refused("cap", json!({"reward": {"clip": -1.0}}), "reward.clip");
    refused("cap", json!({"cap": {"radius": 1e300}}), "cap.radius");
    refused(
        "cap",
        json!({"cap": {"bottle_height": 1e300}}),
        "cap.bottle_height",
    );
    for (task, w) in [
        ("cube", "position"),
        ("cap", "rotation"),
        ("cloth", "fold"),
        ("cable", "progress"),
    ] {
        refused(task, json!({"reward": {w: 1e300}}), &format!("reward.{w}"));
    }
    refused("cable", json!({"cable": {"length": -1.0}}), "cable.length");
    refused("cable", json!({"cable": {"length": 0.0}}), "cable.length");
    refused(
        "cable",
        json!({"cable": {"tip_friction": [-1.0, -1.0]}}),
        "cable.tip_friction",
    );
    refused(
        "cable",
        json!({"cable": {"self_friction": [-1.0, 0.2]}}),
        "cable.self_friction",
    );
}

fn hand_error(text: &str) -> String {
    let start = Instant::now();
    let e = Hand::from_toml(text).expect_err("refused");
    assert!(start.elapsed().as_secs_f64() < 1.0, "slow");
    assert!(matches!(e, Error::Config(_) | Error::Toml(_)), "{e}");
    e.to_string()
}

#[test]
fn hand_tomls_that_aborted_hung_or_overflowed_are_refused() {
    let base = preset("paper-9").unwrap().to_toml();
    let m = hand_error(&base.replacen(
        "num_actuators = 9",
        "num_actuators = 9223372036854775807",
        1,
    ));
    assert!(m.contains("num_actuators"), "{m}");
    for (key, field) in [
        ("stroke = 0.02", "geometry.stroke"),
        ("link_length = 0.045", "geometry.link_length"),
        ("radius = 0.035", "layout.radius"),
    ] {
        assert!(base.contains(key), "{key}");
        let k = key.split(" =").next().unwrap();
        let m = hand_error(&base.replacen(key, &format!("{k} = 1e300"), 1));
        assert!(m.contains(field), "{m}");
    }
    let m = hand_error(&base.replacen("radius = 0.035", "radius = 1e6", 1));
    assert!(m.contains("layout.radius"), "{m}");
    let off = base.lines().find(|l| l.starts_with("offset")).unwrap();
    let m = hand_error(&base.replacen(off, "offset = [0.0, 0.0, 1e300]", 1));
    assert!(m.contains("tip.offset"), "{m}");
    let m = hand_error(&base.replacen(off, "offset = [0.0, 0.0, 0.01, 5.0]", 1));
    assert!(m.contains("tip.offset") && m.contains("exactly 3"), "{m}");
    // 3,000 and 5,000 overlapping fingers: refused by size or count, fast, a short message.
    for n in [7, 3000, 5000] {
        let mut t = base.clone();
        for _ in 0..n {
            t.push_str("\n[[fingers]]\nangle = 0.0\nactuators = [0, 1, 2]\n");
        }
        let m = hand_error(&t);
        assert!(m.len() < 300, "{n}: {} bytes of message", m.len());
        assert!(m.contains("fingers") || m.contains("bytes"), "{m}");
    }
    // An error never echoes the text: a file of another kind gives line and column only.
    let m = hand_error("root:x:0:0:root:/root:/bin/bash\n");
    assert!(!m.contains("root"), "{m}");
}
