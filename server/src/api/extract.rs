//! Extractors whose rejections are JSON `ApiError`s, with the failing field's
//! path for bodies (via serde_path_to_error).

use axum::body::Bytes;
use axum::extract::{FromRequest, FromRequestParts, Request};
use axum::http::request::Parts;
use axum::http::{header, HeaderMap, StatusCode};
use serde::de::DeserializeOwned;

use super::error::{invalid, ApiError};

/// Whether `Content-Type` is `application/json` (any case, parameters such as
/// `charset=utf-8` allowed): the media type exactly, so `application/jsonx` is not.
pub fn is_json_content_type(headers: &HeaderMap) -> bool {
    headers
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.split(';').next())
        .is_some_and(|essence| essence.trim().eq_ignore_ascii_case("application/json"))
}

/// The rejection of a request whose `Content-Type` is not JSON.
pub fn not_json() -> ApiError {
    ApiError::UnsupportedMediaType("expected Content-Type: application/json".into())
}

/// A JSON body; a bad field is a 422 naming it, bad JSON a 400, a body over the
/// limit a 413, another content type a 415.
pub struct ApiJson<T>(pub T);

impl<T: DeserializeOwned, S: Send + Sync> FromRequest<S> for ApiJson<T> {
    type Rejection = ApiError;

    async fn from_request(req: Request, state: &S) -> Result<Self, ApiError> {
        if !is_json_content_type(req.headers()) {
            return Err(not_json());
        }
        let bytes = Bytes::from_request(req, state).await.map_err(|e| {
            if e.status() == StatusCode::PAYLOAD_TOO_LARGE {
                ApiError::PayloadTooLarge { limit_bytes: crate::app::MAX_BODY_BYTES }
            } else {
                ApiError::BadRequest(format!("cannot read the body: {e}"))
            }
        })?;
        let mut de = serde_json::Deserializer::from_slice(&bytes);
        match serde_path_to_error::deserialize::<_, T>(&mut de) {
            Ok(v) => {
                de.end().map_err(|e| ApiError::BadRequest(format!("invalid JSON: {e}")))?;
                if let Some(path) = nul_in_json(&bytes) {
                    return Err(invalid(path, NUL_MESSAGE));
                }
                Ok(ApiJson(v))
            }
            Err(e) => {
                let path = e.path().to_string();
                let inner = e.into_inner();
                if inner.is_syntax() || inner.is_eof() {
                    Err(ApiError::BadRequest(format!("invalid JSON: {inner}")))
                } else {
                    Err(invalid(
                        if path == "." { "body".to_string() } else { path },
                        crate::serde_message::for_people(&inner.to_string()),
                    ))
                }
            }
        }
    }
}

/// Text with a NUL character is refused wherever a client sends it: PostgreSQL's text
/// cannot hold one, and both engines must take the same requests.
const NUL_MESSAGE: &str = "must not contain a NUL character (U+0000)";

/// The path (`tags[1]`, `spec.name`, `body`) of the first string or key holding a NUL
/// character in a JSON text that has been parsed once already. JSON writes NUL only as an
/// escape, so a text without `\u0000` outside an escaped backslash has none, and only
/// one with it is parsed again, to name the field.
fn nul_in_json(bytes: &[u8]) -> Option<String> {
    let mut i = 0;
    let mut found = false;
    while i < bytes.len() {
        if bytes[i] == b'\\' {
            if bytes.get(i + 1) == Some(&b'u') && bytes.get(i + 2..i + 6) == Some(b"0000") {
                found = true;
                break;
            }
            i += 2; // the escaped character, a backslash included
        } else {
            i += 1;
        }
    }
    if !found {
        return None;
    }
    fn walk(v: &serde_json::Value, path: &mut String) -> bool {
        let len = path.len();
        let hit = match v {
            serde_json::Value::String(s) => s.contains('\0'),
            serde_json::Value::Array(items) => items.iter().enumerate().any(|(k, item)| {
                path.truncate(len);
                path.push_str(&format!("[{k}]"));
                walk(item, path)
            }),
            serde_json::Value::Object(fields) => fields.iter().any(|(key, item)| {
                path.truncate(len);
                if !path.is_empty() {
                    path.push('.');
                }
                path.push_str(key);
                key.contains('\0') || walk(item, path)
            }),
            _ => false,
        };
        if !hit {
            path.truncate(len);
        }
        hit
    }
    let value: serde_json::Value = serde_json::from_slice(bytes).ok()?;
    let mut path = String::new();
    walk(&value, &mut path).then(|| {
        if path.is_empty() {
            "body".to_string()
        } else {
            path.replace('\0', "")
        }
    })
}

/// Query parameters; a bad one is a 400 with serde's message, or naming the parameter
/// that holds a NUL character.
pub struct ApiQuery<T>(pub T);

impl<T: DeserializeOwned, S: Send + Sync> FromRequestParts<S> for ApiQuery<T> {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, state: &S) -> Result<Self, ApiError> {
        let query = parts.uri.query().unwrap_or("");
        if query.contains("%00") {
            let nul = form_urlencoded::parse(query.as_bytes())
                .find(|(key, value)| key.contains('\0') || value.contains('\0'));
            if let Some((key, _)) = nul {
                let name: String = key.chars().filter(|&c| c != '\0').collect();
                return Err(ApiError::BadRequest(format!("query: {name} {NUL_MESSAGE}")));
            }
        }
        axum::extract::Query::<T>::from_request_parts(parts, state)
            .await
            .map(|q| ApiQuery(q.0))
            .map_err(|e| ApiError::BadRequest(format!("query: {}", e.body_text())))
    }
}

/// A numeric id in the path.
pub struct ApiPath<T>(pub T);

impl<T: DeserializeOwned + Send, S: Send + Sync> FromRequestParts<S> for ApiPath<T> {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, state: &S) -> Result<Self, ApiError> {
        axum::extract::Path::<T>::from_request_parts(parts, state)
            .await
            .map(|p| ApiPath(p.0))
            .map_err(|e| ApiError::BadRequest(format!("path: {}", e.body_text())))
    }
}
