//! The one table of request errors: each code with its HTTP status and gRPC code.
//! Both doors answer a `ServiceError` through it (`ServiceError::code`), and the
//! table of docs/service.md is checked against it.

/// One row per code: `Variant => "code", HTTP status, gRPC code;`.
macro_rules! error_codes {
    ($($variant:ident => $code:literal, $http:ident, $grpc:ident;)*) => {
        /// What a refused or failed request says it was.
        #[derive(Clone, Copy, Debug, PartialEq, Eq)]
        pub enum ErrorCode {
            $($variant),*
        }

        impl ErrorCode {
            pub const ALL: &'static [ErrorCode] = &[$(ErrorCode::$variant),*];

            /// The `error` field of an HTTP error body.
            pub fn as_str(self) -> &'static str {
                match self {
                    $(ErrorCode::$variant => $code),*
                }
            }

            pub fn http_status(self) -> axum::http::StatusCode {
                match self {
                    $(ErrorCode::$variant => axum::http::StatusCode::$http),*
                }
            }

            pub fn grpc_code(self) -> tonic::Code {
                match self {
                    $(ErrorCode::$variant => tonic::Code::$grpc),*
                }
            }
        }
    };
}

error_codes! {
    Malformed => "malformed", BAD_REQUEST, InvalidArgument;
    Invalid => "invalid", UNPROCESSABLE_ENTITY, InvalidArgument;
    Unauthorized => "unauthorized", UNAUTHORIZED, Unauthenticated;
    Forbidden => "forbidden", FORBIDDEN, PermissionDenied;
    TooLarge => "too_large", PAYLOAD_TOO_LARGE, OutOfRange;
    NotFound => "not_found", NOT_FOUND, NotFound;
    QueueFull => "queue_full", TOO_MANY_REQUESTS, ResourceExhausted;
    Conflict => "conflict", CONFLICT, FailedPrecondition;
    Store => "store", INTERNAL_SERVER_ERROR, Internal;
    Internal => "internal", INTERNAL_SERVER_ERROR, Internal;
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The table of docs/service.md lists every code with its HTTP status and gRPC code.
    #[test]
    fn the_readme_table_matches_the_codes() {
        let readme = include_str!("../../docs/service.md");
        for code in ErrorCode::ALL {
            let grpc = format!("{:?}", code.grpc_code());
            let row = format!("| `{}` | {} | {grpc} |", code.as_str(), code.http_status().as_u16());
            assert!(readme.contains(&row), "docs/service.md has no row {row}");
        }
    }
}
