//! Physics lands with the physics issue.
