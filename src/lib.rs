//! granflow: event-driven hard-sphere simulation of dense sheared granular flow.
//!
//! Data flow: `spec` → `scene` → `engine` (driven by `physics`) → `observe` → results.

pub mod engine;
pub mod job;
pub mod observe;
pub mod physics;
pub mod scene;
pub mod service;
pub mod spec;
pub mod store;
