//! Pure functions of the collision model (DESIGN.md section 2): restitution laws,
//! impulses of pair and wall-sphere collisions, contact times, and the kinetic
//! theory that scales a scene.

pub mod collision;
pub mod contact;
pub mod kinetic;
pub mod restitution;

/// Three-vector of f64, the only vector type of the simulator.
pub type Vec3 = nalgebra::Vector3<f64>;

/// K = 4I/(mσ²) of a solid sphere (I = mσ²/10).
pub const K_SOLID_SPHERE: f64 = 0.4;
