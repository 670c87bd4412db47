//! DeltaHands core: rigid-link kinematics of soft linear Delta fingers, the hand
//! design space (layouts, actuator topologies, couplings), software synergies and
//! workspaces. Pure Rust, f64, SI units; no physics.

pub mod delta;
pub mod error;
pub mod export;
pub mod hand;
pub mod presets;
pub mod synergy;
pub mod workspace;

pub use delta::{DeltaGeometry, IkSolution};
pub use error::{Error, Problem, Result};
pub use export::{Base, UrdfModel, FORMATS};
pub use hand::{FingerSpec, Hand, HandIk, HandSpec, LayoutSpec, MountSpec, TipSpec};
pub use presets::{preset, PRESETS};
pub use synergy::{LatentDim, Synergy, SynergyKind, SYNERGIES};
pub use workspace::{Extents, Workspace};

/// A validated preset hand.
pub fn preset_hand(name: &str) -> Result<Hand> {
    Hand::new(preset(name)?)
}
