//! Hex colour decoding: `#rrggbb` / `#rgb`, sRGB-encoded, to linear Rec.709.

use crate::colour::srgb_decode;

/// Decodes `#rrggbb` or `#rgb` (case-insensitive) into linear RGB, or says why not.
pub(crate) fn decode_hex(text: &str) -> Result<[f64; 3], String> {
    let digits = text
        .strip_prefix('#')
        .ok_or_else(|| format!("a hex colour starts with '#', got {text:?}"))?;
    let nibble = |c: u8| -> Result<u8, String> {
        (c as char).to_digit(16).map(|d| d as u8).ok_or_else(|| {
            format!(
                "{text:?} is not a hex colour: {:?} is not a hex digit",
                c as char
            )
        })
    };
    let bytes = digits.as_bytes();
    let codes: [u8; 3] = match bytes.len() {
        // "#fda" means "#ffddaa": each digit is repeated, i.e. multiplied by 17.
        3 => [
            nibble(bytes[0])? * 17,
            nibble(bytes[1])? * 17,
            nibble(bytes[2])? * 17,
        ],
        6 => {
            let byte = |i: usize| -> Result<u8, String> {
                Ok(nibble(bytes[i])? * 16 + nibble(bytes[i + 1])?)
            };
            [byte(0)?, byte(2)?, byte(4)?]
        }
        _ => {
            return Err(format!(
                "a hex colour is \"#rrggbb\" or \"#rgb\", got {text:?}"
            ))
        }
    };
    Ok(codes.map(|c| srgb_decode(f64::from(c) / 255.0)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn short_hex_repeats_each_digit() {
        assert_eq!(decode_hex("#fda"), decode_hex("#ffddaa"));
        assert_eq!(decode_hex("#FDA"), decode_hex("#ffddaa"));
    }

    #[test]
    fn hex_black_and_white_are_exact() {
        assert_eq!(decode_hex("#000000"), Ok([0.0; 3]));
        assert_eq!(decode_hex("#fff"), Ok([1.0; 3]));
    }

    #[test]
    fn malformed_hex_is_rejected() {
        for bad in [
            "fff", "#ff", "#ffff", "#gggggg", "#ff00zz", "#", "#ffffff0", "#ﬀ",
        ] {
            assert!(decode_hex(bad).is_err(), "{bad} must be rejected");
        }
    }
}
