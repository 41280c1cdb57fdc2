//! Named lighting rigs (contract 7.2): `"lights": "studio"` instead of a list.
//!
//! Each rig is written here in the request's own wire form and read by the
//! same deserialiser and lowering as a request's list, so a rig and its lights
//! written out are one scene: the same cache key, ETag and bytes, and the
//! listing `GET /v1/rigs` serves is exactly what the parser expands.

use super::WireLight;

/// The rigs of contract 7.2, by name: each one's lights as request JSON
/// (every field not written is the light kind's default).
pub(super) const RIGS: &[(&str, &str)] = &[
    (
        "default",
        r#"[{"kind": "point", "position": [3, 3, 4], "intensity": 1},
            {"kind": "directional", "direction": [1, -0.5, -1], "intensity": 0.2}]"#,
    ),
    (
        "studio",
        r#"[{"kind": "point", "position": [3, 3, 4], "intensity": 0.9},
            {"kind": "point", "position": [-4, 1.5, 3], "intensity": 0.3},
            {"kind": "directional", "direction": [0, -0.5, 1], "intensity": 0.5}]"#,
    ),
    (
        "product",
        r#"[{"kind": "point", "position": [2.5, 4, 3], "intensity": 0.6},
            {"kind": "point", "position": [-2.5, 4, 3], "intensity": 0.6},
            {"kind": "directional", "direction": [0, -1, 0], "intensity": 0.3}]"#,
    ),
    (
        "rim",
        r#"[{"kind": "directional", "direction": [0, -0.3, 1], "intensity": 1.2},
            {"kind": "point", "position": [2, 1, 4], "intensity": 0.15}]"#,
    ),
    (
        "kelvin-studio",
        r#"[{"kind": "point", "position": [3, 3, 4], "intensity": {"kelvin": 3200, "scale": 0.9}},
            {"kind": "point", "position": [-4, 1.5, 3], "intensity": {"kelvin": 5600, "scale": 0.3}},
            {"kind": "directional", "direction": [0, -0.5, 1], "intensity": {"kelvin": 6500, "scale": 0.5}}]"#,
    ),
];

/// The names of [`RIGS`], in the table's order.
pub fn rig_names() -> impl Iterator<Item = &'static str> {
    RIGS.iter().map(|(name, _)| *name)
}

/// A rig's lights in wire form, if `name` is one.
pub(super) fn rig_lights(name: &str) -> Option<Vec<WireLight>> {
    let (_, json) = RIGS.iter().find(|(rig, _)| *rig == name)?;
    // The table is this file's constant; its test parses every entry.
    serde_json::from_str(json).ok()
}

/// `GET /v1/rigs`: `{ "rigs": [{ "name", "lights" }] }`, the lights as JSON.
pub fn rigs_json() -> serde_json::Value {
    let rigs: Vec<serde_json::Value> = RIGS
        .iter()
        .map(|(name, json)| {
            let lights: serde_json::Value = serde_json::from_str(json).unwrap_or_default();
            serde_json::json!({ "name": name, "lights": lights })
        })
        .collect();
    serde_json::json!({ "rigs": rigs })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_rig_is_valid_request_json() {
        for (name, json) in RIGS {
            assert!(rig_lights(name).is_some(), "{name}");
            let body = format!(r#"{{"lights": {json}}}"#);
            let scene = crate::scene::parse(body.as_bytes()).expect("a valid list");
            assert!(!scene.lights.is_empty(), "{name}");
        }
        assert_eq!(
            rigs_json()["rigs"].as_array().map(Vec::len),
            Some(RIGS.len())
        );
    }

    #[test]
    fn the_default_rig_is_the_default_pair() {
        let (_, json) = RIGS[0];
        let written = format!(r#"{{"lights": {json}}}"#);
        let written = crate::scene::parse(written.as_bytes()).expect("valid");
        let absent = crate::scene::parse(b"{}").expect("valid");
        assert_eq!(written.lights, absent.lights);
    }
}
