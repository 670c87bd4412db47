//! The extreme values of the hostile-input issue: every one is refused with a config
//! error naming its field before anything is allocated, built or stepped.

use std::time::Instant;

use deltahands_core::{preset, preset_hand, Error, Hand};
use deltahands_sim::tasks::registry::find;
use serde_json::{json, Value};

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
