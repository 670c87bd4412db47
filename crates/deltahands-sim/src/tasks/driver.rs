//! The hand side of every task: turning a normalised action into actuator targets and
//! palm motion, stepping the physics, and writing the hand's observation terms. Tasks
//! differ only in their scene, reward and object observations.

use deltahands_core::{Hand, Result};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use crate::control::{ActionMap, ActionMode, Control, DELTA_SCALE, WRIST_SPEED, WRIST_YAW_RATE};
use crate::World;

/// How far the wrist may carry the palm from its home pose, m per axis.
pub const WRIST_RANGE: f64 = 0.05;

#[derive(Debug, Clone)]
pub struct Driver {
    pub map: ActionMap,
    mode: ActionMode,
    wrist: bool,
    /// Offsets of the wrist from home it may reach, m per axis: low (<= 0) and high (>= 0).
    wrist_low: [f64; 3],
    wrist_high: [f64; 3],
    target: Vec<f64>,
    act_buf: Vec<f64>,
    prev_act: Vec<f64>,
    palm_home: Isometry3<f64>,
    wrist_pose: Isometry3<f64>,
    fault_next_step: bool,
}

pub fn yaw_of(q: &UnitQuaternion<f64>) -> f64 {
    let x = q * Vector3::x();
    x.y.atan2(x.x)
}

impl Driver {
    pub fn new(hand: &Hand, control: Control, mode: ActionMode, wrist: bool) -> Result<Driver> {
        let map = ActionMap::new(hand, control, mode, wrist)?;
        let m = hand.num_actuators();
        Ok(Driver {
            map,
            mode,
            wrist,
            wrist_low: [-WRIST_RANGE; 3],
            wrist_high: [WRIST_RANGE; 3],
            target: Vec::new(),
            act_buf: vec![0.0; m],
            prev_act: vec![0.0; m],
            palm_home: Isometry3::identity(),
            wrist_pose: Isometry3::identity(),
            fault_next_step: false,
        })
    }

    /// Per-axis range of the wrist about home, m (default 5 cm each way).
    pub fn set_wrist_range(&mut self, range: [f64; 3]) {
        self.wrist_low = range.map(|r| -r);
        self.wrist_high = range;
    }

    /// Per-axis offsets from home the wrist may reach, m: `low` up to `high`.
    pub fn set_wrist_limits(&mut self, low: [f64; 3], high: [f64; 3]) {
        self.wrist_low = low;
        self.wrist_high = high;
    }

    /// Drop the wrist's yaw from the action (x, y, z only).
    pub fn without_wrist_yaw(mut self) -> Driver {
        self.map.wrist_yaw = false;
        self
    }

    pub fn dim(&self) -> usize {
        self.map.dim()
    }

    pub fn palm_home(&self) -> Isometry3<f64> {
        self.palm_home
    }

    /// Put the palm at `home` (a reset; the wrist starts there).
    pub fn place_palm(&mut self, world: &mut World, home: Isometry3<f64>) {
        self.palm_home = home;
        self.wrist_pose = home;
        world.place_palm(home);
    }

    /// After a reset's placement: the targets that hold the actuators where they are.
    pub fn start(&mut self, world: &World) {
        let a = world.actuator_positions();
        self.target = self.map.target_from_actuators(world.hand(), &a);
        self.prev_act.copy_from_slice(&a);
    }

    pub fn inject_fault(&mut self) {
        self.fault_next_step = true;
    }

    /// Apply `action` and step the physics `steps` times over `control_dt` s. Returns
    /// whether the world stopped on a physics error.
    pub fn step(
        &mut self,
        world: &mut World,
        action: &[f32],
        control_dt: f64,
        steps: usize,
    ) -> bool {
        let hand = world.hand().clone();
        let hd = self.map.hand_dim();
        for (i, t) in self.target.iter_mut().enumerate() {
            let a = action[i] as f64;
            *t = match self.mode {
                ActionMode::Absolute => a,
                ActionMode::Delta => (*t + DELTA_SCALE * a).clamp(-1.0, 1.0),
            };
        }
        self.prev_act.copy_from_slice(&world.actuator_positions());
        self.map.actuators(&hand, &self.target, &mut self.act_buf);
        world.set_actuator_targets(&self.act_buf);
        if self.wrist {
            let v = Vector3::new(
                action[hd] as f64,
                action[hd + 1] as f64,
                action[hd + 2] as f64,
            ) * WRIST_SPEED
                * control_dt;
            let yaw = if self.map.wrist_yaw {
                action[hd + 3] as f64 * WRIST_YAW_RATE * control_dt
            } else {
                0.0
            };
            let p = self.wrist_pose;
            // Keep the wrist near home so the hand cannot wander off the table.
            let mut t = p.translation.vector + v;
            let home = self.palm_home.translation.vector;
            for i in 0..3 {
                t[i] = t[i].clamp(home[i] + self.wrist_low[i], home[i] + self.wrist_high[i]);
            }
            let rot = UnitQuaternion::from_euler_angles(0.0, 0.0, yaw) * p.rotation;
            self.wrist_pose = Isometry3::from_parts(Translation3::from(t), rot);
            world.set_palm_target(self.wrist_pose);
        }
        if self.fault_next_step {
            self.fault_next_step = false;
            world.inject_fault();
        }
        world.steps(steps);
        world.physics_error().is_some()
    }

    /// Actuator travel of the last step, summed over actuators as fractions of each
    /// stroke (the energy term of the rewards).
    pub fn travel(&self, world: &World) -> f64 {
        let stroke = world.hand().actuator_stroke();
        world
            .actuator_positions()
            .iter()
            .zip(&self.prev_act)
            .zip(stroke)
            .map(|((a, b), s)| (a - b).abs() / s)
            .sum()
    }

    /// The hand's observation terms: actuator positions and targets, then the palm pose
    /// (position, cos and sin of yaw) when the wrist moves.
    pub fn write_hand(&self, world: &World, put: &mut impl FnMut(f64)) {
        for a in world.actuator_positions() {
            put(a);
        }
        for a in world.actuator_targets() {
            put(a);
        }
        if self.wrist {
            let p = world.palm_pose();
            for v in p.translation.vector.iter() {
                put(*v);
            }
            let y = yaw_of(&p.rotation);
            put(y.cos());
            put(y.sin());
        }
    }

    /// Privileged fingertip terms: positions (3 per finger, m) then contact forces (N).
    pub fn write_tips(world: &World, put: &mut impl FnMut(f64)) {
        let n = world.hand().num_fingers();
        for k in 0..n {
            for v in world.tip_position(k).iter() {
                put(*v);
            }
        }
        for k in 0..n {
            for v in world.tip_force(k).iter() {
                put(*v);
            }
        }
    }

    /// The hand's layout terms, in the order [`Driver::write_hand`] writes them.
    pub fn hand_layout(hand: &Hand, wrist: bool) -> Vec<(&'static str, usize, bool)> {
        let m = hand.num_actuators();
        let mut v = vec![
            ("actuator_positions", m, false),
            ("actuator_targets", m, false),
        ];
        if wrist {
            v.push(("palm_pose", 5, false));
        }
        v
    }

    pub fn tips_layout(hand: &Hand) -> [(&'static str, usize, bool); 2] {
        let n = hand.num_fingers();
        [
            ("fingertip_positions", 3 * n, true),
            ("fingertip_forces", 3 * n, true),
        ]
    }
}

/// Zero the non-finite entries of a final observation after a physics error.
pub fn scrub(obs: &mut [f32]) {
    for v in obs.iter_mut() {
        if !v.is_finite() {
            *v = 0.0;
        }
    }
}
