//! granflow: event-driven hard-sphere simulation of dense sheared granular flow.
//!
//! Data flow: `spec` → `scene` → `engine` (driven by `physics`) → `observe` → results;
//! `study` runs many jobs and reports them as one.

pub mod engine;
pub mod job;
pub mod observe;
pub mod physics;
pub mod scene;
pub mod service;
pub mod spec;
pub mod store;
pub mod study;
