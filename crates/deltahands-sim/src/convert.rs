//! The seam between nalgebra (f64, our maths) and rapier's glam types (f32).

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};
use rapier3d::glamx::Quat;
use rapier3d::math::{Pose, Vector};

#[inline]
pub fn vec(v: &Vector3<f64>) -> Vector {
    Vector::new(v.x as f32, v.y as f32, v.z as f32)
}

#[inline]
pub fn na(v: Vector) -> Vector3<f64> {
    Vector3::new(v.x as f64, v.y as f64, v.z as f64)
}

pub fn quat(q: &UnitQuaternion<f64>) -> Quat {
    Quat::from_xyzw(q.i as f32, q.j as f32, q.k as f32, q.w as f32)
}

pub fn na_quat(q: Quat) -> UnitQuaternion<f64> {
    UnitQuaternion::from_quaternion(Quaternion::new(
        q.w as f64, q.x as f64, q.y as f64, q.z as f64,
    ))
}

pub fn pose(iso: &Isometry3<f64>) -> Pose {
    Pose::from_parts(vec(&iso.translation.vector), quat(&iso.rotation))
}

pub fn na_pose(p: &Pose) -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::from(na(p.translation)), na_quat(p.rotation))
}
