//! The job database: jobs, their event logs, sweeps and leases, in the embedded
//! SQLite store of one server or in PostgreSQL shared by many; a job's result
//! files are kept by `crate::results`.

pub mod events;
pub mod jobs;
mod lifecycle;
pub mod postgres;
pub mod sqlite;
pub mod status;

use std::path::Path;
use std::sync::Arc;

use jobs::{Store, StoreError};

/// Where a store lives: a data directory (SQLite) or a PostgreSQL DSN.
pub fn open(location: &str) -> Result<Arc<dyn Store>, StoreError> {
    if location.starts_with("postgres://") || location.starts_with("postgresql://") {
        Ok(Arc::new(postgres::PostgresStore::open(location)?))
    } else if location.contains("://") {
        Err(StoreError::Location(location.into()))
    } else {
        Ok(Arc::new(sqlite::SqliteStore::open(Path::new(location))?))
    }
}

/// A DSN without its password, for logs.
pub fn redacted(location: &str) -> String {
    match (location.find("://"), location.rfind('@')) {
        (Some(scheme), Some(at)) if at > scheme => {
            let credentials = &location[scheme + 3..at];
            let user = credentials.split(':').next().unwrap_or("");
            format!("{}{user}@{}", &location[..scheme + 3], &location[at + 1..])
        }
        _ => location.to_string(),
    }
}
