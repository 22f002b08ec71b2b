//! The API's one error type: validation problems become 4xx with a message the
//! user can act on; unexpected failures become 500 with the details logged,
//! never sent.

use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde::Serialize;

#[derive(Debug, thiserror::Error)]
pub enum ApiError {
    #[error("{0}")]
    BadRequest(String),
    #[error("{field}: {message}")]
    Invalid { field: String, message: String },
    #[error("{0} not found")]
    NotFound(String),
    #[error("{0}")]
    Conflict(String),
    #[error("this endpoint needs the server's token: send `Authorization: Bearer <token>`")]
    Unauthorized,
    /// A request from another site, or a page that does not come from this server.
    #[error("{0}")]
    Forbidden(String),
    /// A `Host` that is not this server's (DNS rebinding).
    #[error("{0}")]
    MisdirectedRequest(String),
    #[error("the request body is larger than {limit_bytes} bytes")]
    PayloadTooLarge { limit_bytes: usize },
    #[error("{0}")]
    UnsupportedMediaType(String),
    #[error("the request path is longer than {limit_bytes} bytes")]
    UriTooLong { limit_bytes: usize },
    /// The database cannot be written now (disk full, I/O error); reads may still work.
    #[error("the server cannot store anything now (its disk is full or failing); try again later")]
    StorageUnavailable(#[source] landing_db::DbError),
    #[error("internal error")]
    Internal(#[from] anyhow::Error),
}

impl From<landing_db::DbError> for ApiError {
    fn from(e: landing_db::DbError) -> Self {
        if e.is_storage_fault() {
            ApiError::StorageUnavailable(e)
        } else {
            ApiError::Internal(e.into())
        }
    }
}

/// The JSON body of every error response.
#[derive(Serialize, utoipa::ToSchema)]
pub struct ErrorBody {
    pub error: String,
    /// The offending field, for validation errors.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub field: Option<String>,
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        let (status, field) = match &self {
            ApiError::BadRequest(_) => (StatusCode::BAD_REQUEST, None),
            ApiError::Invalid { field, .. } => {
                (StatusCode::UNPROCESSABLE_ENTITY, Some(field.clone()))
            }
            ApiError::NotFound(_) => (StatusCode::NOT_FOUND, None),
            ApiError::Conflict(_) => (StatusCode::CONFLICT, None),
            ApiError::Unauthorized => (StatusCode::UNAUTHORIZED, None),
            ApiError::Forbidden(_) => (StatusCode::FORBIDDEN, None),
            ApiError::MisdirectedRequest(_) => (StatusCode::MISDIRECTED_REQUEST, None),
            ApiError::PayloadTooLarge { .. } => (StatusCode::PAYLOAD_TOO_LARGE, None),
            ApiError::UnsupportedMediaType(_) => {
                (StatusCode::UNSUPPORTED_MEDIA_TYPE, Some("content-type".to_string()))
            }
            ApiError::UriTooLong { .. } => (StatusCode::URI_TOO_LONG, None),
            ApiError::StorageUnavailable(e) => {
                tracing::error!("storage fault: {e}");
                (StatusCode::SERVICE_UNAVAILABLE, None)
            }
            ApiError::Internal(e) => {
                tracing::error!("internal error: {e:#}");
                (StatusCode::INTERNAL_SERVER_ERROR, None)
            }
        };
        (status, Json(ErrorBody { error: self.to_string(), field })).into_response()
    }
}

pub type ApiResult<T> = Result<T, ApiError>;

/// A field-level validation error.
pub fn invalid(field: impl Into<String>, message: impl Into<String>) -> ApiError {
    ApiError::Invalid { field: field.into(), message: message.into() }
}
