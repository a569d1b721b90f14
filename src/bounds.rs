//! Bounds on everything a request can name, in one place: the service refuses what
//! passes one with the bound named (HTTP 422 / gRPC INVALID_ARGUMENT, or 413 and
//! OUT_OF_RANGE for a body), so that no single request can exhaust the stack, the
//! memory or the time of the server. The bounds on what one job writes are
//! `spec::MAX_*`.

/// A request body (HTTP) or message (gRPC), bytes.
pub const MAX_REQUEST_BYTES: usize = 1 << 20;

/// A page of a listing over gRPC, bytes (a page ends early rather than pass it).
pub const MAX_PAGE_BYTES: usize = 3 << 20;

/// The points of one sweep.
pub const MAX_POINTS: usize = 2000;

/// The errors a refused sweep lists (the rest are counted in one more).
pub const MAX_ERRORS: usize = 50;

/// The axes of one sweep.
pub const MAX_AXES: usize = 16;

/// The dot-separated segments of a field path (a sweep's axis, a table's column):
/// the deepest field of a spec or a summary is 4 deep. A path is walked and built
/// as nested objects; 8000 segments overflowed the stack.
pub const MAX_PATH_SEGMENTS: usize = 8;

/// The bytes of a field path.
pub const MAX_PATH_BYTES: usize = 128;

/// The summary fields one sweep table may ask for: 10,000 columns of a 2000-point
/// table made a body of 100 MB.
pub const MAX_COLUMNS: usize = 64;

/// A gRPC status message, bytes: it travels in a header, percent-encoded (up to 3
/// bytes each), and h2 clients take 16 KiB of headers; 50 refused points of a sweep
/// made a message that broke the stream. Longer lists end with how many are left.
pub const MAX_STATUS_MESSAGE: usize = 4096;

/// Checks a dotted field path against the bounds: the reason it is refused, if it is.
pub fn path_error(path: &str) -> Option<String> {
    if path.len() > MAX_PATH_BYTES {
        return Some(format!("a field path of at most {MAX_PATH_BYTES} bytes (this one has {})", path.len()));
    }
    let segments = path.split('.').count();
    if segments > MAX_PATH_SEGMENTS {
        return Some(format!("a field path of at most {MAX_PATH_SEGMENTS} segments (this one has {segments})"));
    }
    if path.is_empty() || path.split('.').any(str::is_empty) {
        return Some("a field by its dotted path, e.g. material.friction".into());
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Paths at the bounds pass; one byte or one segment more, an empty segment or
    /// 8000 segments are refused, each with its reason.
    #[test]
    fn paths_are_bounded() {
        assert_eq!(path_error("material.restitution.e0"), None);
        assert_eq!(path_error(&["a"; MAX_PATH_SEGMENTS].join(".")), None);
        assert!(path_error(&["a"; MAX_PATH_SEGMENTS + 1].join(".")).unwrap().contains("9"));
        assert_eq!(path_error(&"x".repeat(MAX_PATH_BYTES)), None);
        assert!(path_error(&"x".repeat(MAX_PATH_BYTES + 1)).unwrap().contains("129"));
        assert!(path_error(&["a"; 8000].join(".")).is_some());
        assert!(path_error("a..b").is_some() && path_error("").is_some());
    }
}
