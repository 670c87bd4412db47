//! DeltaHands grasp evaluation, the paper's Table I: force closure and `Q_LRW` of random
//! grasps of YCB-like objects by hands with different actuator couplings.

pub mod metric;
pub mod objects;
pub mod sampling;

pub use metric::{Contact, MetricParams, Quality};
pub use objects::{ycb, GraspObject, OBJECTS};
pub use sampling::{evaluate, palm_poses, GraspHand, PalmPose, Sample, SamplingParams};
