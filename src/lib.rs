//! granflow: event-driven hard-sphere simulation of dense sheared granular flow.
//!
//! Data flow: `spec` → `scene` → `engine` (driven by `physics`) → `observe` → results.

pub mod physics;
