//! serde's messages for a value of the wrong type or range, said for people: "must be a
//! whole number of 0 or more, got -5", not "invalid value: integer `-5`, expected usize".
//! Messages of other shapes pass through unchanged.

/// What a Rust type named in serde's "expected ..." means to a person typing a value.
fn expected_for_people(expected: &str) -> Option<&'static str> {
    Some(match expected {
        "usize" | "u64" | "u32" | "u16" | "u8" => "a whole number of 0 or more",
        "isize" | "i64" | "i32" | "i16" | "i8" => "a whole number",
        "f32" | "f64" => "a number",
        "a boolean" => "true or false",
        "a string" => "text",
        "a sequence" => "a list",
        _ => return None,
    })
}

/// A JSON value as serde describes it ("integer `-5`", "string \"x\"", "floating point
/// `1.5`"), as it was typed.
fn got_for_people(got: &str) -> String {
    for prefix in ["integer ", "floating point ", "string "] {
        if let Some(v) = got.strip_prefix(prefix) {
            return v.trim_matches('`').to_string();
        }
    }
    got.to_string() // "null", "map", "sequence", "boolean `true`"
}

pub fn for_people(message: &str) -> String {
    let kind = ["invalid value: ", "invalid type: "].iter().find_map(|p| message.strip_prefix(p));
    if let Some(rest) = kind {
        if let Some((got, expected)) = rest.split_once(", expected ") {
            if let Some(want) = expected_for_people(expected) {
                return format!("must be {want}, got {}", got_for_people(got));
            }
        }
    }
    if let Some(rest) = message.strip_prefix("unknown variant ") {
        if let Some((got, expected)) = rest.split_once(", expected ") {
            let choices = expected.trim_start_matches("one of ").replace('`', "");
            return format!("must be one of {choices}; got {}", got.trim_matches('`'));
        }
    }
    if let Some(rest) = message.strip_prefix("unknown field ") {
        let name = rest.split(',').next().unwrap_or(rest).trim_matches('`');
        return format!("{name} is not a setting here");
    }
    message.to_string()
}

#[cfg(test)]
mod tests {
    use super::for_people;

    #[test]
    fn serde_wording_becomes_plain() {
        let cases = [
            (
                "invalid value: integer `-5`, expected usize",
                "must be a whole number of 0 or more, got -5",
            ),
            (
                "invalid type: floating point `1.5`, expected u64",
                "must be a whole number of 0 or more, got 1.5",
            ),
            ("invalid type: string \"high\", expected f32", "must be a number, got \"high\""),
            ("invalid type: null, expected a boolean", "must be true or false, got null"),
            (
                "unknown variant `ppo`, expected one of `td3`, `lcs`",
                "must be one of td3, lcs; got ppo",
            ),
            ("unknown field `gama`, expected one of `gamma`, `tau`", "gama is not a setting here"),
            ("must be within [1, 1000000], got 0", "must be within [1, 1000000], got 0"),
        ];
        for (serde, plain) in cases {
            assert_eq!(for_people(serde), plain, "{serde}");
        }
    }
}
