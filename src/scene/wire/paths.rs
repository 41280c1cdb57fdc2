//! Field paths as error paths name them (`material.kd[0]`): parsed into
//! steps, set in a request (a sweep's cells), and looked for in a merge
//! patch (whether a cell's patch wrote a field).

use serde_json::{Map, Value};

/// One step of a field path.
#[derive(Clone, Debug, PartialEq)]
pub(super) enum Step {
    Key(String),
    Index(usize),
}

/// `material.ns` or `lights[0].intensity[1]` as steps; `None` if malformed.
pub(super) fn field_path(field: &str) -> Option<Vec<Step>> {
    let mut steps = Vec::new();
    for part in field.split('.') {
        let (key, mut rest) = part.split_at(part.find('[').unwrap_or(part.len()));
        if key.is_empty() {
            return None;
        }
        steps.push(Step::Key(key.to_owned()));
        while !rest.is_empty() {
            let close = rest.find(']')?;
            let index = rest.get(1..close)?.parse().ok()?;
            steps.push(Step::Index(index));
            rest = rest.get(close + 1..)?;
            if !rest.is_empty() && !rest.starts_with('[') {
                return None;
            }
        }
    }
    (!steps.is_empty()).then_some(steps)
}

/// Sets `path` in `request` to `value`, making the objects on the way that
/// are absent; an index must name an element the request has.
pub(super) fn set(request: &mut Value, path: &[Step], value: Value) -> Result<(), String> {
    let mut node = request;
    for (i, step) in path.iter().enumerate() {
        let last = i + 1 == path.len();
        node = match step {
            Step::Key(key) => {
                if node.is_null() {
                    *node = Value::Object(Map::new());
                }
                let Value::Object(map) = node else {
                    return Err(format!("base has no object where {key:?} could be set"));
                };
                if last {
                    map.insert(key.clone(), value);
                    return Ok(());
                }
                map.entry(key.clone()).or_insert(Value::Null)
            }
            Step::Index(index) => {
                let Some(element) = node.as_array_mut().and_then(|a| a.get_mut(*index)) else {
                    return Err(format!(
                        "base has no element [{index}] there (a sweep sets an element of a list base writes out)"
                    ));
                };
                if last {
                    *element = value;
                    return Ok(());
                }
                element
            }
        };
    }
    Ok(())
}

/// Whether `patch` sets the field at error path `path`, or a value that
/// holds it (a patch's list replaces base's whole list, RFC 7396).
pub(super) fn sets(patch: &Value, path: &str) -> bool {
    let Some(steps) = field_path(path) else {
        return true;
    };
    let mut node = patch;
    for step in &steps {
        match (step, node) {
            (Step::Key(key), Value::Object(map)) => match map.get(key) {
                Some(inner) => node = inner,
                None => return false,
            },
            // Past an object: the patch wrote this value whole.
            _ => return true,
        }
    }
    true
}
