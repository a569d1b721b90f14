//! granflow: event-driven hard-sphere simulation of dense sheared granular flow.
//!
//! Data flow: `spec` → `scene` → `engine` (driven by `physics`) → `observe` → results;
//! `study` runs many jobs and reports them as one; `sweep` expands one spec over axes of
//! values into many.

pub mod bounds;
pub mod engine;
pub mod job;
pub mod observe;
pub mod physics;
pub mod results;
pub mod scene;
pub mod service;
pub mod spec;
pub mod store;
pub mod study;
pub mod sweep;
