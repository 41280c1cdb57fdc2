//! `docs/api.md`'s defaults table against the parser: for every row whose
//! default is a JSON value, a request that states the documented value must
//! validate to the same scene as one that leaves the field out. A default
//! changed in code but not in the docs (or the reverse) fails here.

use crate::support;

use serde_json::{json, Value};

/// `(field paths, default values)` of each row of the table under `## Defaults`.
fn table_rows() -> Vec<(Vec<String>, String)> {
    let text =
        String::from_utf8(support::read(&support::root().join("docs/api.md"))).expect("utf-8");
    let section = text
        .split("## Defaults")
        .nth(1)
        .expect("a Defaults section")
        .split("\n## ")
        .next()
        .unwrap_or("");
    section
        .lines()
        .filter(|l| l.starts_with("| `"))
        .filter_map(|l| {
            let cells: Vec<&str> = l.split('|').map(str::trim).collect();
            let fields: Vec<String> = cells[1]
                .split(", ")
                .map(|f| f.trim_matches('`').to_owned())
                .collect();
            Some((fields, cells.get(2)?.to_string()))
        })
        .collect()
}

/// A documented default as JSON: a backticked JSON value, or `a / b`.
fn value(text: &str) -> Option<Value> {
    let text = text.strip_prefix('`')?.strip_suffix('`')?;
    if let Ok(v) = serde_json::from_str::<Value>(text) {
        return Some(v);
    }
    let (a, b) = text.split_once(" / ")?;
    Some(json!(a.parse::<f64>().ok()? / b.parse::<f64>().ok()?))
}

/// The request that leaves `field` at its default, and the place to state it.
fn base_and_slot<'a>(field: &str, request: &'a mut Value) -> Option<&'a mut Value> {
    if let Some(light_field) = field.strip_prefix("lights[i].") {
        let kind = match light_field {
            "cutoff_deg" | "exponent" => "spot",
            _ => "point",
        };
        let light = if light_field == "kind" {
            json!({})
        } else {
            json!({ "kind": kind })
        };
        *request = json!({ "lights": [light] });
        return Some(&mut request["lights"][0][light_field]);
    }
    if field == "tolerance" {
        *request = json!({ "samples": "auto" });
    }
    let mut slot = request;
    for part in field.split('.') {
        if slot.is_null() {
            *slot = json!({});
        }
        if !slot.is_object() {
            return None;
        }
        slot = &mut slot[part];
    }
    Some(slot)
}

fn strip_nulls(v: &mut Value) {
    match v {
        Value::Object(map) => {
            map.retain(|_, x| !x.is_null());
            map.values_mut().for_each(strip_nulls);
        }
        Value::Array(items) => items.iter_mut().for_each(strip_nulls),
        _ => {}
    }
}

#[test]
fn every_documented_default_is_the_parsers() {
    let mut checked = Vec::new();
    for (fields, defaults) in table_rows() {
        // The backticked values of the cell, when it holds nothing else.
        let values: Vec<String> = defaults
            .split('`')
            .skip(1)
            .step_by(2)
            .map(|v| format!("`{v}`"))
            .collect();
        if values.len() != fields.len() || values.join(", ") != defaults {
            continue;
        }
        for (field, text) in fields.iter().zip(&values) {
            let Some(documented) = value(text) else {
                continue;
            };
            let mut base = json!({});
            if base_and_slot(field, &mut base).is_none() {
                continue;
            }
            // Indexing a JSON object inserts null for a missing key; null means
            // "the default" too, but leave the field truly absent in the base.
            strip_nulls(&mut base);
            let mut stated = json!({});
            *base_and_slot(field, &mut stated).expect("same slot") = documented.clone();
            let parse = |v: &Value| {
                swatch::scene::parse(v.to_string().as_bytes())
                    .unwrap_or_else(|e| panic!("{field} = {documented}: {e}"))
            };
            assert_eq!(
                parse(&base),
                parse(&stated),
                "docs/api.md says {field} defaults to {documented}, the parser disagrees"
            );
            checked.push(field.clone());
        }
    }
    eprintln!("checked {} documented defaults: {checked:?}", checked.len());
    assert!(
        checked.len() >= 24,
        "only {} defaults checked",
        checked.len()
    );
}
