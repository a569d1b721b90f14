//! On-disk results: the files of DESIGN.md section 8, each written whole to a
//! temporary name and renamed into place, so a reader never sees half a file.

pub mod events;
pub mod export;
pub mod figures;
pub mod jobs;
mod lifecycle;
pub mod postgres;
pub mod results;
pub mod sqlite;
