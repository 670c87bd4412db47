//! The hand side of every task: turning a normalised action into actuator targets and
//! palm motion, stepping the physics, and writing the hand's observation terms. Tasks
//! differ only in their scene, reward and object observations.

use deltahands_core::{Hand, Result};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use super::{ObsWriter, Term, Wrist};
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

/// What of a driver changes as it steps (part of an env's saved state).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DriverState {
    target: Vec<f64>,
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
    pub fn new(hand: &Hand, control: Control, mode: ActionMode, wrist: Wrist) -> Result<Driver> {
        let on = wrist != Wrist::Off;
        let mut map = ActionMap::new(hand, control, mode, on)?;
        let (low, high) = match wrist {
            Wrist::Off => ([-WRIST_RANGE; 3], [WRIST_RANGE; 3]),
            Wrist::On { yaw, low, high } => {
                map.wrist_yaw = yaw;
                (low, high)
            }
        };
        let m = hand.num_actuators();
        Ok(Driver {
            map,
            mode,
            wrist: on,
            wrist_low: low,
            wrist_high: high,
            target: Vec::new(),
            act_buf: vec![0.0; m],
            prev_act: vec![0.0; m],
            palm_home: Isometry3::identity(),
            wrist_pose: Isometry3::identity(),
            fault_next_step: false,
        })
    }

    pub fn state(&self) -> DriverState {
        DriverState {
            target: self.target.clone(),
            prev_act: self.prev_act.clone(),
            palm_home: self.palm_home,
            wrist_pose: self.wrist_pose,
            fault_next_step: self.fault_next_step,
        }
    }

    /// Whether `s` (decoded from bytes) fits this driver: as many targets and previous
    /// actions, each finite within 1 m (actions within [-1, 1]), the palm's poses finite
    /// within 10 m.
    pub fn check_state(&self, s: &DriverState) -> std::result::Result<(), String> {
        let pose_ok = |p: &Isometry3<f64>| {
            p.translation.vector.iter().all(|x| x.is_finite())
                && p.translation.vector.norm() <= 10.0
                && p.rotation.coords.iter().all(|x| x.is_finite())
                && (p.rotation.coords.norm() - 1.0).abs() <= 1e-3
        };
        if s.target.len() != self.target.len()
            || s.prev_act.len() != self.prev_act.len()
            || !s.target.iter().all(|x| x.is_finite() && x.abs() <= 1.0)
            || !s.prev_act.iter().all(|x| x.is_finite() && x.abs() <= 1.0)
            || !pose_ok(&s.palm_home)
            || !pose_ok(&s.wrist_pose)
        {
            return Err("its controller targets are not this env's or not finite in bounds".into());
        }
        Ok(())
    }

    /// Restore a state taken from a driver of the same config.
    pub fn set_state(&mut self, s: DriverState) {
        self.target = s.target;
        self.prev_act = s.prev_act;
        self.palm_home = s.palm_home;
        self.wrist_pose = s.wrist_pose;
        self.fault_next_step = s.fault_next_step;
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
        let hd = self.map.hand_dim();
        for (i, t) in self.target.iter_mut().enumerate() {
            let a = action[i] as f64;
            *t = match self.mode {
                ActionMode::Absolute => a,
                ActionMode::Delta => (*t + DELTA_SCALE * a).clamp(-1.0, 1.0),
            };
        }
        self.prev_act.copy_from_slice(&world.actuator_array());
        self.map
            .actuators(world.hand(), &self.target, &mut self.act_buf);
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
            .actuator_array()
            .iter()
            .zip(&self.prev_act)
            .zip(stroke)
            .map(|((a, b), s)| (a - b).abs() / s)
            .sum()
    }

    /// The hand's observation terms: actuator positions and targets, then the palm pose
    /// (position, cos and sin of yaw) when the wrist moves.
    pub fn write_hand(&self, world: &World, w: &mut ObsWriter) {
        w.term("actuator_positions");
        w.put_all(world.actuator_states().map(|(p, _)| p));
        w.term("actuator_targets");
        w.put_all(world.actuator_states().map(|(_, t)| t));
        if self.wrist {
            w.term("palm_pose");
            let p = world.palm_pose();
            w.put_all(p.translation.vector.iter().copied());
            let y = yaw_of(&p.rotation);
            w.put(y.cos());
            w.put(y.sin());
        }
    }

    /// Privileged fingertip terms: positions (3 per finger, m) then contact forces (N).
    pub fn write_tips(world: &World, w: &mut ObsWriter) {
        let n = world.hand().num_fingers();
        w.term("fingertip_positions");
        for k in 0..n {
            w.put_all(world.tip_position(k).iter().copied());
        }
        w.term("fingertip_forces");
        for k in 0..n {
            w.put_all(world.tip_force(k).iter().copied());
        }
    }

    /// The hand's layout terms, in the order [`Driver::write_hand`] writes them.
    pub fn hand_layout(hand: &Hand, wrist: Wrist) -> Vec<Term> {
        let m = hand.num_actuators();
        let mut v = vec![
            Term::public("actuator_positions", m),
            Term::public("actuator_targets", m),
        ];
        if wrist != Wrist::Off {
            v.push(Term::public("palm_pose", 5));
        }
        v
    }

    /// The fingertips' privileged terms, in the order [`Driver::write_tips`] writes them.
    pub fn tips_layout(hand: &Hand) -> [Term; 2] {
        let n = hand.num_fingers();
        [
            Term::privileged("fingertip_positions", 3 * n),
            Term::privileged("fingertip_forces", 3 * n),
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
