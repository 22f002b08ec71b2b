//! SQLite TEXT columns for the crate's enums and ids: what `#[derive(sqlx::Type)]` would
//! write, by hand, because that derive lives in sqlx's proc-macro crate (see
//! `migrations.rs` for what that crate costs a build).

use sqlx::encode::IsNull;
use sqlx::error::BoxDynError;
use sqlx::sqlite::{Sqlite, SqliteTypeInfo, SqliteValueRef};
use sqlx::{Decode, Encode, Type};

/// `impl Type, Encode, Decode` for `Sqlite` on an enum stored as one text per variant,
/// and `as_str` giving that text (the same snake_case as its JSON).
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

        impl sqlx::Type<sqlx::Sqlite> for $ty {
            fn type_info() -> sqlx::sqlite::SqliteTypeInfo {
                $crate::text_column::text_type_info()
            }
            fn compatible(ty: &sqlx::sqlite::SqliteTypeInfo) -> bool {
                $crate::text_column::text_compatible(ty)
            }
        }

        impl<'q> sqlx::Encode<'q, sqlx::Sqlite> for $ty {
            fn encode_by_ref(
                &self,
                buf: &mut <sqlx::Sqlite as sqlx::Database>::ArgumentBuffer,
            ) -> Result<sqlx::encode::IsNull, sqlx::error::BoxDynError> {
                $crate::text_column::encode_text(self.as_str(), buf)
            }
        }

        impl<'r> sqlx::Decode<'r, sqlx::Sqlite> for $ty {
            fn decode(
                value: sqlx::sqlite::SqliteValueRef<'r>,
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

pub(crate) fn text_type_info() -> SqliteTypeInfo {
    <str as Type<Sqlite>>::type_info()
}

pub(crate) fn text_compatible(ty: &SqliteTypeInfo) -> bool {
    <str as Type<Sqlite>>::compatible(ty)
}

pub(crate) fn encode_text(
    text: &str,
    buf: &mut <Sqlite as sqlx::Database>::ArgumentBuffer,
) -> Result<IsNull, BoxDynError> {
    <&str as Encode<'_, Sqlite>>::encode_by_ref(&text, buf)
}

pub(crate) fn decode_text(value: SqliteValueRef<'_>) -> Result<&str, BoxDynError> {
    <&str as Decode<'_, Sqlite>>::decode(value)
}
