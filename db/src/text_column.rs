//! TEXT columns for the crate's enums and ids: what `#[derive(sqlx::Type)]` would write, by
//! hand, because that derive lives in sqlx's proc-macro crate (see `migrations.rs` for what
//! that crate costs a build). Written for sqlx's `Any` driver, so for both engines.

use sqlx::any::{Any, AnyTypeInfo, AnyValueRef};
use sqlx::encode::IsNull;
use sqlx::error::BoxDynError;
use sqlx::{Decode, Encode, Type};

/// `impl Type, Encode, Decode` on an enum stored as one text per variant, and `as_str`
/// giving that text (the same snake_case as its JSON).
macro_rules! text_enum {
    ($ty:ident { $($variant:ident => $text:literal),+ $(,)? }) => {
        impl $ty {
            /// The stored text, the same as the JSON.
            pub fn as_str(&self) -> &'static str {
                match self {
                    $($ty::$variant => $text,)+
                }
            }
        }

        impl sqlx::Type<sqlx::any::Any> for $ty {
            fn type_info() -> sqlx::any::AnyTypeInfo {
                $crate::text_column::text_type_info()
            }
            fn compatible(ty: &sqlx::any::AnyTypeInfo) -> bool {
                $crate::text_column::text_compatible(ty)
            }
        }

        impl<'q> sqlx::Encode<'q, sqlx::any::Any> for $ty {
            fn encode_by_ref(
                &self,
                buf: &mut <sqlx::any::Any as sqlx::Database>::ArgumentBuffer,
            ) -> Result<sqlx::encode::IsNull, sqlx::error::BoxDynError> {
                $crate::text_column::encode_text(self.as_str(), buf)
            }
        }

        impl<'r> sqlx::Decode<'r, sqlx::any::Any> for $ty {
            fn decode(
                value: sqlx::any::AnyValueRef<'r>,
            ) -> Result<Self, sqlx::error::BoxDynError> {
                match $crate::text_column::decode_text(value)? {
                    $($text => Ok($ty::$variant),)+
                    other => Err(format!("{other:?} is not a stored {}", stringify!($ty)).into()),
                }
            }
        }
    };
}
pub(crate) use text_enum;

pub(crate) fn text_type_info() -> AnyTypeInfo {
    <str as Type<Any>>::type_info()
}

pub(crate) fn text_compatible(ty: &AnyTypeInfo) -> bool {
    <str as Type<Any>>::compatible(ty)
}

/// The text as an owned value: `Any`'s argument buffer outlives the borrow of `self`.
pub(crate) fn encode_text(
    text: &str,
    buf: &mut <Any as sqlx::Database>::ArgumentBuffer,
) -> Result<IsNull, BoxDynError> {
    <String as Encode<'_, Any>>::encode(text.to_owned(), buf)
}

pub(crate) fn decode_text(value: AnyValueRef<'_>) -> Result<&str, BoxDynError> {
    <&str as Decode<'_, Any>>::decode(value)
}
