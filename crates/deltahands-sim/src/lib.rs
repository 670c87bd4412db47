//! DeltaHands physics: rapier3d worlds with soft Delta fingertips, objects, and the
//! paper's characterisation experiments.

pub mod actuator;
pub mod batch;

pub mod cable;
pub mod cloth;
pub mod compliance;
pub mod control;
mod convert;
mod denormals;
pub mod experiments;
pub mod grasp;
pub mod scene;
pub mod scenes;
pub mod schedule;
pub mod tasks;
pub mod thread;
pub mod world;
pub mod xpbd;

pub use actuator::{Actuator, ActuatorParams};
pub use compliance::{ComplianceParams, FingerCompliance};
pub use scene::{ObjectSpec, SceneSpec, Shape, TableSpec};
pub use schedule::Schedule;
pub use world::{PhysicsParams, Snapshot, World};
