//! The task-config parser (`TaskEntry::resolve`, what `task_config=` reaches) never panics:
//! any value at any path of any task's config, known or not, is accepted or refused with a
//! `Config` error that names the field it was put at.

use deltahands_core::{preset_hand, Error};
use deltahands_sim::tasks::registry::TASKS;
use proptest::prelude::*;
use serde_json::{json, Map, Value};

fn value() -> impl Strategy<Value = Value> {
    let leaf = prop_oneof![
        Just(Value::Null),
        any::<bool>().prop_map(Value::from),
        any::<i64>().prop_map(Value::from),
        prop_oneof![
            Just(0.0),
            Just(-1.0),
            Just(1e300),
            Just(-1e-300),
            Just(0.5),
            Just(3.0)
        ]
        .prop_map(|f: f64| json!(f)),
        "[a-z_:]{0,10}".prop_map(Value::from),
    ];
    leaf.prop_recursive(2, 8, 4, |inner| {
        prop_oneof![
            prop::collection::vec(inner.clone(), 0..4).prop_map(Value::Array),
            prop::collection::vec(("[a-z_]{1,8}", inner), 0..3)
                .prop_map(|kv| Value::Object(kv.into_iter().collect::<Map<_, _>>())),
        ]
    })
}

/// The dotted path `picks` walks into `config` (each pick chooses a key of the object it is
/// at; an out-of-range pick invents an unknown key and stops).
fn path(config: &Value, picks: &[usize]) -> Vec<String> {
    let mut at = config;
    let mut out = Vec::new();
    for &p in picks {
        let Some(m) = at.as_object() else { break };
        if p >= 1000 {
            out.push(format!("unknown_{p}"));
            break;
        }
        let (k, v) = m.iter().nth(p % m.len()).expect("a key");
        out.push(k.clone());
        at = v;
    }
    out
}

fn nest(path: &[String], leaf: Value) -> Value {
    path.iter()
        .rev()
        .fold(leaf, |v, k| json!({ k.as_str(): v }))
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 1000, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn any_override_is_accepted_or_names_its_field(t in 0..TASKS.len(), picks in prop::collection::vec(prop_oneof![4 => 0usize..64, 1 => 1000usize..1010], 1..4), v in value()) {
        let task = &TASKS[t];
        let p = path(&(task.default_config)(), &picks);
        let hand = preset_hand(task.default_hand).unwrap();
        let cfg = nest(&p, v.clone());
        match (task.resolve)(hand, &json!(null), &cfg) {
            Ok(resolved) => prop_assert!(resolved.is_object()),
            Err(Error::Config(problems)) => {
                prop_assert!(!problems.is_empty());
                // A problem at the path, or inside the value put there (an object's own
                // unknown key): its field starts with the path's first key.
                let top = p[0].as_str();
                prop_assert!(
                    problems.iter().any(|q| q.field.starts_with(top)),
                    "{}: {cfg} gave {problems:?}", task.name
                );
            }
            Err(other) => prop_assert!(false, "{}: {cfg} gave a non-config error {other:?}", task.name),
        }
    }
}
