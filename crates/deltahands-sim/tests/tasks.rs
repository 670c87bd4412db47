//! What a new task costs: a toy task defined here, outside the crate, runs through the
//! generic batch; and every registered task's layout, config and defaults are checked
//! against their writers and parsers.

use std::sync::Arc;

use deltahands_core::{preset_hand, Hand, Problem, Result};
use deltahands_sim::batch::BatchEnv;
use deltahands_sim::grasp::palm_down_at;
use deltahands_sim::scene::{SceneSpec, TableSpec};
use deltahands_sim::tasks::registry::{find, TASKS};
use deltahands_sim::tasks::{
    Common, Cx, Drawable, ObsWriter, Part, Score, Task, TaskConfig, TaskEnv, TaskInfo, Term, Value,
    Wrist,
};
use deltahands_sim::World;
use nalgebra::{Isometry3, Vector3};
use rand::Rng;
use rand_pcg::Pcg64;
use serde::{Deserialize, Serialize};
use serde_json::json;

/// Reach: put fingertip 0 on a target point drawn per episode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ReachParams {
    /// Half-range of the target around the tip's start, m.
    spread: f64,
    /// Success distance, m.
    tolerance: f64,
}

impl Default for ReachParams {
    fn default() -> Self {
        Self {
            spread: 0.005,
            tolerance: 0.002,
        }
    }
}

#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct ReachInfo {
    distance: f64,
}

impl TaskInfo for ReachInfo {
    const FLAGS: &'static [&'static str] = &[];
    const VALUES: &'static [&'static str] = &["distance"];
    fn flag(&self, _k: usize) -> bool {
        unreachable!()
    }
    fn value(&self, _k: usize) -> f64 {
        self.distance
    }
}

struct Reach {
    target: Vector3<f64>,
    home: Isometry3<f64>,
}

fn table_world(
    hand: &Hand,
    cfg: Option<&TaskConfig<ReachParams>>,
) -> Result<(World, Isometry3<f64>)> {
    let scene = SceneSpec {
        table: Some(TableSpec::default()),
        objects: Vec::new(),
        thread: None,
    };
    let physics = cfg.map(|c| c.common.physics).unwrap_or_default();
    let mut w = World::new(hand.clone(), &scene, physics)?;
    let home = palm_down_at(hand, [0.0, 0.0], 0.03);
    w.place_palm(home);
    Ok((w, home))
}

impl Task for Reach {
    type Params = ReachParams;
    type Info = ReachInfo;
    const NAME: &'static str = "reach";
    const ID: &'static str = "DeltaHands/Reach-v0";

    fn check(cfg: &TaskConfig<ReachParams>, p: &mut Vec<Problem>) {
        if cfg.task.tolerance.is_nan() || cfg.task.tolerance <= 0.0 {
            p.push(Problem::new("tolerance", "must be > 0"));
        }
    }
    fn wrist(_cfg: &TaskConfig<ReachParams>) -> Wrist {
        Wrist::Off
    }
    fn default_time_limit(_cfg: &TaskConfig<ReachParams>) -> usize {
        20
    }
    fn terms(_cfg: &TaskConfig<ReachParams>) -> Vec<Term> {
        vec![Term::public("target", 3), Term::privileged("error", 3)]
    }
    fn build(cfg: &TaskConfig<ReachParams>) -> Result<(World, Reach)> {
        let (w, home) = table_world(&cfg.hand, Some(cfg))?;
        Ok((
            w,
            Reach {
                target: Vector3::zeros(),
                home,
            },
        ))
    }
    fn reset(&mut self, cx: &mut Cx<ReachParams>, rng: &mut Pcg64) {
        cx.driver.place_palm(&mut cx.world, self.home);
        cx.world.steps(2);
        let s = cx.cfg.task.spread;
        self.target = cx.world.tip_position(0)
            + Vector3::new(rng.random_range(-s..=s), rng.random_range(-s..=s), 0.0);
    }
    fn score(&mut self, cx: &Cx<ReachParams>) -> Score<ReachInfo> {
        let d = (cx.world.tip_position(0) - self.target).norm();
        let success = d < cx.cfg.task.tolerance;
        Score {
            reward: -d,
            success,
            terminated: success,
            info: ReachInfo { distance: d },
        }
    }
    fn observe(&self, cx: &Cx<ReachParams>, part: Part, w: &mut ObsWriter) {
        match part {
            Part::Public => {
                w.term("target");
                w.put_all(self.target.iter().copied());
            }
            Part::Privileged => {
                w.term("error");
                w.put_all((self.target - cx.world.tip_position(0)).iter().copied());
            }
        }
    }
    fn state(&self, _cx: &Cx<ReachParams>) -> Vec<(&'static str, Value)> {
        vec![("target", Value::Floats(self.target.as_slice().to_vec()))]
    }
    fn draw(&self, _cx: &Cx<ReachParams>) -> Vec<Drawable> {
        Vec::new()
    }
    fn ceiling_world(hand: &Hand) -> Result<World> {
        Ok(table_world(hand, None)?.0)
    }
}

fn hand() -> Hand {
    preset_hand("paper-9").unwrap()
}

#[test]
fn a_toy_task_runs_through_the_generic_batch() {
    let cfg = TaskConfig::<ReachParams>::new(hand());
    let mut b = BatchEnv::<Reach>::new(cfg, 3, 2).unwrap();
    let obs = b.reset(Some(7));
    let m = hand().num_actuators();
    // Hand terms, the public target, the fingertips' and the task's privileged terms.
    assert_eq!(b.obs_dim(), 2 * m + 3 + 2 * 3 * 4 + 3);
    assert_eq!(obs.len(), 3 * b.obs_dim());
    let mut ended = 0;
    for _ in 0..25 {
        let s = b.step(&vec![0.0; 3 * b.act_dim()]);
        for i in 0..3 {
            if s.truncated[i] {
                ended += 1;
                assert!(s.final_info[i].info.distance.is_finite());
            }
        }
        assert!(s.reward.iter().all(|r| r.is_finite()));
    }
    // The default time limit (20) truncates every episode once in 25 steps.
    assert_eq!(ended, 3);
    let mut e = TaskEnv::<Reach>::new(Arc::new(TaskConfig::new(hand()))).unwrap();
    let mut o = vec![0.0; e.obs_dim()];
    e.reset(&mut o);
    let out = e.step(&vec![0.0; e.action_dim()], &mut o);
    assert!(out.reward <= 0.0 && !out.physics_error);
}

#[test]
fn a_toy_task_config_takes_overrides_and_refuses_unknown_fields() {
    let over = json!({"tolerance": 0.004, "physics": {"tip_mass": 0.005}});
    let cfg = TaskConfig::<ReachParams>::with_overrides(hand(), &json!(null), &over).unwrap();
    assert_eq!(cfg.task.tolerance, 0.004);
    assert_eq!(cfg.common.physics.tip_mass, 0.005);
    assert_eq!(cfg.task.spread, ReachParams::default().spread);
    let err =
        TaskConfig::<ReachParams>::with_overrides(hand(), &json!(null), &json!({"tolerence": 1}))
            .unwrap_err()
            .to_string();
    assert!(
        err.contains("tolerence") && err.contains("tolerance"),
        "{err}"
    );
}

#[test]
fn every_task_layout_matches_its_writer() {
    for t in TASKS {
        for privileged in [true, false] {
            let args = json!({ "privileged": privileged });
            let b = (t.build)(hand(), 1, 1, &args, &json!(null)).unwrap();
            let obs = b.marker_observation();
            let mut i = 0;
            for (k, term) in b.layout().iter().enumerate() {
                let slice = &obs[i..i + term.size];
                assert!(
                    slice.iter().all(|&v| v == (k + 1) as f32),
                    "{}: term {} (position {k}) reads {slice:?}",
                    t.name,
                    term.name
                );
                i += term.size;
            }
            assert_eq!(i, b.obs_dim(), "{}", t.name);
        }
    }
}

#[test]
fn every_default_config_round_trips_and_names_bad_fields() {
    for t in TASKS {
        let d = (t.default_config)();
        let m = d.as_object().unwrap();
        for f in Common::FIELDS {
            assert!(m.contains_key(*f), "{}: {f}", t.name);
        }
        // The flat view has no clash between common and task fields: its size is the sum.
        let common = serde_json::to_value(Common::default()).unwrap();
        assert_eq!(common.as_object().unwrap().len(), Common::FIELDS.len());
        let back = (t.resolve)(hand(), &json!(null), &d).unwrap();
        assert_eq!(back, d, "{}", t.name);
        for (bad, field) in [
            (json!({"rewards": {}}), "rewards"),
            (json!({"reward": {"nope": 1.0}}), "reward.nope"),
            (json!({"control_dt": "fast"}), "control_dt"),
            (json!({"physics": {"tip_mass": -1.0}}), "physics.tip_mass"),
            (json!({"action_penalty": -1.0}), "action_penalty"),
        ] {
            let err = (t.resolve)(hand(), &json!(null), &bad)
                .unwrap_err()
                .to_string();
            assert!(err.contains(field), "{}: {bad} gave {err}", t.name);
        }
    }
    assert!(find("DeltaHands/ClothFold-v0").is_ok());
    assert!(find("fold").err().unwrap().to_string().contains("cube"));
}
