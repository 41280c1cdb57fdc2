//! A contact sheet's wire form (contract 7.3) and its lowering into a
//! [`Sheet`]: every cell is `base` with a JSON merge patch (RFC 7396, the
//! `json-patch` crate) applied, or with one field set by `sweep`, and is then
//! parsed as the render request it is, by the same parser, so a cell renders
//! exactly as that request would on its own.

use schemars::JsonSchema;
use serde::Deserialize;
use serde_json::{json, Map, Value};

use super::checks::thousands;
use super::paths::{field_path, set, sets, Step};
use super::{parse_with_limits, Limits, WireBackground, WireRequest, WireWhole};
use crate::scene::{Error, ErrorKind, Scene, Sheet};

/// Most cells a sheet holds.
pub const MAX_CELLS: usize = 256;
/// Most columns a sheet has.
pub const MAX_COLUMNS: u32 = 64;
/// Widest gap between cells, pixels.
pub const MAX_GAP: u32 = 256;
/// The gap between cells when `gap` is absent, pixels.
const DEFAULT_GAP: u32 = 8;

#[derive(Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(title = "SheetRequest")]
struct WireSheet {
    /// The render request every cell starts from (absent: `{}`).
    #[schemars(with = "Option<WireRequest>")]
    base: Option<Value>,
    /// One JSON merge patch of `base` per cell, 1 to 256; or give `sweep`.
    #[schemars(with = "Option<Vec<Value>>", length(min = 1, max = 256))]
    cells: Option<Vec<Value>>,
    /// One cell per value of one field.
    sweep: Option<WireSweep>,
    /// Cells per row; absent: ceil(sqrt(cells)).
    #[schemars(with = "Option<u32>", range(min = 1, max = 64))]
    columns: Option<WireWhole>,
    /// Pixels between cells (and no border around them).
    #[schemars(with = "Option<u32>", range(min = 0, max = 256))]
    gap: Option<WireWhole>,
    /// The gaps' colour, linear RGBA with straight alpha (absent: transparent).
    background: Option<WireBackground>,
}

#[derive(Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(rename = "Sweep")]
struct WireSweep {
    /// The field, named as in error paths (`material.ns`, `lights[0].intensity`);
    /// not `width`, `height` or `output`.
    #[schemars(regex(pattern = r"^[A-Za-z_]+(\[[0-9]+\])*(\.[A-Za-z_]+(\[[0-9]+\])*)*$"))]
    field: String,
    /// One cell per value, 1 to 256, in order.
    #[schemars(length(min = 1, max = 256))]
    values: Vec<Value>,
}

/// The JSON Schema of a sheet request, its render requests by `$ref` to
/// `request_ref` (the OpenAPI document's `RenderRequest`).
pub fn sheet_schema(request_ref: &str) -> Value {
    let settings = schemars::generate::SchemaSettings::draft2020_12();
    let mut generator = settings.into_generator();
    let mut root = generator.root_schema_for::<WireSheet>().to_value();
    let sweep = root
        .get_mut("$defs")
        .and_then(|d| d.get_mut("Sweep"))
        .map(Value::take);
    if let Value::Object(map) = &mut root {
        map.remove("$defs");
        map.remove("$schema");
        if let Some(properties) = map.get_mut("properties").and_then(Value::as_object_mut) {
            let described = |schema: Value, description: &str| json!({ "anyOf": [schema, { "type": "null" }], "description": description });
            properties.insert(
                "base".into(),
                described(
                    json!({ "$ref": request_ref }),
                    "The render request every cell starts from (absent: {}).",
                ),
            );
            if let Some(cells) = properties.get_mut("cells") {
                cells["items"] = json!({ "$ref": request_ref });
            }
            if let Some(sweep) = sweep {
                properties.insert(
                    "sweep".into(),
                    described(sweep, "One cell per value of one field of base."),
                );
            }
            properties.insert(
                "background".into(),
                json!({
                    "type": ["array", "null"], "minItems": 3, "maxItems": 4,
                    "items": { "type": "number", "minimum": 0, "maximum": f64::from(f32::MAX) },
                    "description": "The gaps' colour: linear [r, g, b, a] (straight alpha, a in [0, 1]) or [r, g, b] (opaque); absent: transparent."
                }),
            );
        }
        // Exactly one of cells and sweep.
        map.insert(
            "oneOf".into(),
            json!([
                { "required": ["cells"], "properties": { "cells": { "type": "array" } },
                  "not": { "required": ["sweep"], "properties": { "sweep": { "type": "object" } } } },
                { "required": ["sweep"], "properties": { "sweep": { "type": "object" } },
                  "not": { "required": ["cells"], "properties": { "cells": { "type": "array" } } } }
            ]),
        );
        let rules = SHEET_RULES
            .iter()
            .map(|r| format!("- {r}"))
            .collect::<Vec<_>>()
            .join("\n");
        let description = format!(
            "A contact sheet (contract 7.3): one image of many cells, each base with a JSON merge patch (RFC 7396) applied (a patch has a render request's fields; null removes one), or one per value of sweep. Null means absent; unknown fields are refused. Rules JSON Schema cannot express (422 with the path, 413 for a budget):\n{rules}"
        );
        map.insert("description".into(), Value::String(description));
    }
    root
}

/// What a sheet's JSON Schema cannot say.
pub const SHEET_RULES: &[&str] = &[
    "base, and every cell (base with its patch), is a valid render request with every rule of RenderRequest; errors name cells[i].<field>, sweep.values[i] or base.<field>",
    "every cell has base's width, height and output (a patch or sweep.field that changes one is 422); base has no output.frames",
    "sweep.field names a field as error paths do (material.ns, lights[0].intensity); a list element must exist in base",
    "the sheet, columns x width + (columns - 1) x gap by rows x height + (rows - 1) x gap, is within the dimension limit on each side (413)",
    "the rays of every cell together (width x height x samples each) are within the ray budget (413)",
];

/// Parses and validates a sheet request against `limits`: each cell as a
/// render request, and the whole sheet's size and rays.
pub fn parse_sheet(body: &[u8], limits: &Limits) -> Result<Sheet, Error> {
    super::read::<WireSheet>(body)?.lower(limits)
}

impl WireSheet {
    fn lower(self, limits: &Limits) -> Result<Sheet, Error> {
        // Each cell is a render request with the server's limits, but for
        // the ray budget: the cells' rays add up to the sheet's, which
        // `within_limits` holds to it (and names the sheet's rule).
        let cell_limits = &Limits {
            max_rays: u64::MAX,
            ..*limits
        };
        let base = match self.base {
            None | Some(Value::Null) => Value::Object(Map::new()),
            Some(base @ Value::Object(_)) => base,
            Some(_) => {
                return Err(Error::invalid(
                    "base",
                    "must be a render request (an object)",
                ))
            }
        };
        let first = parse_cell(&base, cell_limits).map_err(|e| {
            let side = matches!(e.path.as_deref(), Some("width" | "height"));
            let mut e = prefixed(e, "base", "");
            if side && e.kind == ErrorKind::Invalid {
                e.message.push_str(
                    ": the server's dimension limit bounds each cell, and the whole sheet \
                     (columns x cell + gaps, rows likewise) must fit in it too",
                );
            }
            e
        })?;
        if first.turntable.is_some() {
            return Err(Error::invalid(
                "base.output.frames",
                "a sheet is one still image: it has no frames",
            ));
        }
        let cells = match (self.cells, self.sweep) {
            (Some(_), Some(_)) => {
                return Err(Error::invalid("sweep", "give cells or sweep, not both"))
            }
            (None, None) => {
                return Err(Error::invalid(
                    "cells",
                    "a sheet needs cells (merge patches of base) or a sweep",
                ))
            }
            (Some(cells), None) => patched_cells(&base, &first, cells, cell_limits)?,
            (None, Some(sweep)) => swept_cells(&base, &first, sweep, cell_limits)?,
        };
        let (columns, gap) = layout(self.columns, self.gap, cells.len())?;
        let background = match self.background {
            None => [0.0; 4],
            Some(WireBackground(v)) => super::lower::background_rgba("background", v)?,
        };
        let sheet = Sheet {
            cells,
            columns,
            gap,
            background,
        };
        within_limits(&sheet, limits)?;
        Ok(sheet)
    }
}

/// The sheet's `columns` (default: the square root of the `n` cells,
/// rounded up) and `gap` (default 8), each within its range.
fn layout(
    columns: Option<WireWhole>,
    gap: Option<WireWhole>,
    n: usize,
) -> Result<(u32, u32), Error> {
    let columns = match columns {
        None => (n as f64).sqrt().ceil() as u32,
        Some(WireWhole(c)) => match u32::try_from(c) {
            Ok(c) if (1..=MAX_COLUMNS).contains(&c) => c,
            _ => {
                return Err(Error::invalid(
                    "columns",
                    format!("must be in [1, {MAX_COLUMNS}], got {c}"),
                ))
            }
        },
    };
    let gap = match gap {
        None => DEFAULT_GAP,
        Some(WireWhole(g)) => match u32::try_from(g) {
            Ok(g) if g <= MAX_GAP => g,
            _ => {
                return Err(Error::invalid(
                    "gap",
                    format!("must be in [0, {MAX_GAP}] pixels, got {g}"),
                ))
            }
        },
    };
    Ok((columns, gap))
}

/// The cells of `cells`: each a merge patch of `base`.
fn patched_cells(
    base: &Value,
    first: &Scene,
    cells: Vec<Value>,
    limits: &Limits,
) -> Result<Vec<Scene>, Error> {
    check_count("cells", cells.len())?;
    cells
        .iter()
        .enumerate()
        .map(|(i, patch)| {
            let at = format!("cells[{i}]");
            if !patch.is_object() {
                return Err(Error::invalid(
                    at,
                    "must be an object: a JSON merge patch of base",
                ));
            }
            // A patch has a render request's fields: an unknown one is
            // refused even as null (RFC 7396 would drop it silently, and a
            // misspelt field would then do nothing).
            if let Err(e) = serde_path_to_error::deserialize::<_, WireRequest>(patch) {
                let path = e.path().to_string();
                let path = if path == "." { String::new() } else { path };
                return Err(prefixed(
                    Error::invalid(path, e.into_inner().to_string()),
                    &at,
                    "",
                ));
            }
            let mut request = base.clone();
            json_patch::merge(&mut request, patch);
            let scene = parse_cell(&request, limits).map_err(|e| {
                if e.path.as_deref().is_some_and(|p| sets(patch, p)) {
                    prefixed(e, &at, "")
                } else {
                    prefixed(e, "base", &format!("in {at}: "))
                }
            })?;
            shares_the_image(&scene, first).map_err(|field| {
                let path = match patch.get(field) {
                    Some(Value::Object(inner)) if field == "output" => inner
                        .keys()
                        .next()
                        .map_or(format!("{at}.output"), |k| format!("{at}.output.{k}")),
                    _ => format!("{at}.{field}"),
                };
                Error::invalid(
                    path,
                    format!("every cell has base's {field}: a patch may not change it"),
                )
            })?;
            Ok(scene)
        })
        .collect()
}

/// The cells of a sweep: `base` with `field` set to each value.
fn swept_cells(
    base: &Value,
    first: &Scene,
    sweep: WireSweep,
    limits: &Limits,
) -> Result<Vec<Scene>, Error> {
    check_count("sweep.values", sweep.values.len())?;
    let path = field_path(&sweep.field).ok_or_else(|| {
        Error::invalid(
            "sweep.field",
            format!(
                "{:?} is not a field path such as material.ns or lights[0].intensity",
                sweep.field
            ),
        )
    })?;
    if let Some(Step::Key(k)) = path.first() {
        if ["width", "height", "output"].contains(&k.as_str()) {
            return Err(Error::invalid(
                "sweep.field",
                format!("every cell has base's {k}: a sweep may not change it"),
            ));
        }
    }
    sweep
        .values
        .into_iter()
        .enumerate()
        .map(|(i, value)| {
            let mut request = base.clone();
            set(&mut request, &path, value)
                .map_err(|message| Error::invalid("sweep.field", message))?;
            let at = format!("sweep.values[{i}]");
            let scene = parse_cell(&request, limits).map_err(|e| {
                let own = e.path.as_deref().is_some_and(|p| {
                    p == sweep.field
                        || p.strip_prefix(sweep.field.as_str())
                            .is_some_and(|rest| rest.starts_with(['.', '[']))
                });
                if own {
                    Error {
                        path: Some(at.clone()),
                        message: format!("as {}: {}", e.path.as_deref().unwrap_or(""), e.message),
                        ..e
                    }
                } else {
                    prefixed(e, "base", &format!("in {at}: "))
                }
            })?;
            shares_the_image(&scene, first)
                .map_err(|field| Error::invalid("sweep.field", format!("changes {field}")))?;
            Ok(scene)
        })
        .collect()
}

fn check_count(path: &str, n: usize) -> Result<(), Error> {
    if (1..=MAX_CELLS).contains(&n) {
        Ok(())
    } else {
        Err(Error::invalid(
            path,
            format!("a sheet has 1 to {MAX_CELLS} cells, got {n}"),
        ))
    }
}

/// A cell's request, parsed as its own JSON text would be.
pub(super) fn parse_cell(request: &Value, limits: &Limits) -> Result<Scene, Error> {
    let body = serde_json::to_vec(request).map_err(|e| Error::invalid("", e.to_string()))?;
    parse_with_limits(&body, limits)
}

/// `error` with its path under `prefix` (`cells[3].material.ns`) and
/// `note` before its message; an error of no field is the prefix's.
pub(super) fn prefixed(error: Error, prefix: &str, note: &str) -> Error {
    Error {
        path: Some(match error.path {
            Some(p) if p.starts_with('[') => format!("{prefix}{p}"),
            Some(p) => format!("{prefix}.{p}"),
            None => prefix.to_owned(),
        }),
        message: format!("{note}{}", error.message),
        ..error
    }
}

/// The field a cell may not change, if it changed one: width, height and
/// output are the sheet's.
fn shares_the_image(cell: &Scene, first: &Scene) -> Result<(), &'static str> {
    if cell.width != first.width {
        Err("width")
    } else if cell.height != first.height {
        Err("height")
    } else if cell.output != first.output || cell.turntable.is_some() {
        Err("output")
    } else {
        Ok(())
    }
}

/// The sheet's pixels and rays within the server's limits: 413, as every
/// budget, with a message that names the sheet's rule (its cells are
/// lowered without the per-request bounds on size and rays, so a cell that
/// is too big for the sheet is reported as the sheet's size, not as a field
/// bound the contract does not give a sheet's cells).
fn within_limits(sheet: &Sheet, limits: &Limits) -> Result<(), Error> {
    let over = |message: String| Error {
        kind: ErrorKind::OverLimit,
        path: None,
        message,
    };
    let max = u64::from(limits.max_dimension);
    let sides = [
        (
            sheet.width(),
            "wide",
            sheet.columns,
            "columns",
            sheet.first().width,
        ),
        (
            sheet.height(),
            "tall",
            sheet.rows(),
            "rows",
            sheet.first().height,
        ),
    ];
    for (size, word, count, counted, cell) in sides {
        if size <= max {
            continue;
        }
        let gaps = u64::from(count - 1) * u64::from(sheet.gap);
        let fits = max.saturating_sub(gaps) / u64::from(count);
        let advice = if fits == 0 {
            format!("with {count} {counted} and gap {} no cell fits", sheet.gap)
        } else {
            format!(
                "with {count} {counted} and gap {} a cell may be at most {} px {word} (these are {cell})",
                sheet.gap,
                thousands(fits)
            )
        };
        return Err(over(format!(
            "the sheet would be {} px {word} (over {}): {advice}",
            thousands(size),
            thousands(max)
        )));
    }
    let per_cell: Vec<u64> = sheet
        .cells
        .iter()
        .map(|c| u64::from(c.width) * u64::from(c.height) * u64::from(c.samples.max_per_pixel()))
        .collect();
    let rays: u64 = per_cell.iter().sum();
    if rays > limits.max_rays {
        let n = per_cell.len() as u64;
        return Err(over(format!(
            "the sheet's {n} cells would take {} rays (width x height x samples each, {} the largest), over the budget of {}: at most {} rays a cell on average",
            thousands(rays),
            thousands(per_cell.iter().copied().max().unwrap_or(0)),
            thousands(limits.max_rays),
            thousands(limits.max_rays / n.max(1))
        )));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn error(body: &str) -> Error {
        match parse_sheet(body.as_bytes(), &Limits::default()) {
            Ok(_) => panic!("{body} must be refused"),
            Err(e) => e,
        }
    }

    #[test]
    fn cells_are_base_with_their_patch() {
        let sheet = parse_sheet(
            br#"{"base":{"width":32,"height":16,"material":{"ns":4,"kd":[0.2,0.3,0.4]}},
                 "cells":[{"material":{"ns":8}},{"material":{"kd":null}},{"geometry":"cube"}]}"#,
            &Limits::default(),
        )
        .expect("valid");
        let alone = |body: &str| crate::scene::parse(body.as_bytes()).expect("valid");
        assert_eq!(
            sheet.cells[0],
            alone(r#"{"width":32,"height":16,"material":{"ns":8,"kd":[0.2,0.3,0.4]}}"#)
        );
        // null removes the field (RFC 7396): the default kd.
        assert_eq!(
            sheet.cells[1],
            alone(r#"{"width":32,"height":16,"material":{"ns":4}}"#)
        );
        assert_eq!(
            sheet.cells[2],
            alone(
                r#"{"width":32,"height":16,"geometry":"cube","material":{"ns":4,"kd":[0.2,0.3,0.4]}}"#
            )
        );
        // Three cells: two columns, two rows; 2 * 32 + 8 by 2 * 16 + 8.
        assert_eq!((sheet.columns, sheet.rows()), (2, 2));
        assert_eq!((sheet.width(), sheet.height()), (72, 40));
        assert_eq!(sheet.layout(), "columns=2; rows=2; cell=32x16; gap=8");
    }

    #[test]
    fn a_sweep_sets_one_field_per_cell() {
        let sheet = parse_sheet(
            br##"{"base":{"width":8,"height":8,"lights":[{"intensity":2},{"kind":"directional"}]},
                 "sweep":{"field":"lights[1].intensity","values":[0.5,[1,0,0],"#00ff00"]},"gap":0}"##,
            &Limits::default(),
        )
        .expect("valid");
        let expected = crate::scene::parse(
            br#"{"width":8,"height":8,"lights":[{"intensity":2},{"kind":"directional","intensity":[1,0,0]}]}"#,
        )
        .expect("valid");
        assert_eq!(sheet.cells.len(), 3);
        assert_eq!(sheet.cells[1], expected);
        let ns = parse_sheet(
            br#"{"sweep":{"field":"material.ns","values":[1,8]}}"#,
            &Limits::default(),
        )
        .expect("valid");
        assert_eq!(ns.cells[1].material.ns, 8.0);
    }

    #[test]
    fn errors_name_the_cell_or_base() {
        let cases = [
            (
                r#"{"cells":[{},{},{},{"material":{"ns":-1}}]}"#,
                "cells[3].material.ns",
            ),
            (
                r#"{"base":{"material":{"ns":-1}},"cells":[{}]}"#,
                "base.material.ns",
            ),
            (
                r#"{"cells":[{"lights":[{},{"kind":"spot","cutoff_deg":120}]}]}"#,
                "cells[0].lights[1].cutoff_deg",
            ),
            (
                r#"{"base":{"width":10},"cells":[{"width":11}]}"#,
                "cells[0].width",
            ),
            (
                r#"{"cells":[{"output":{"bits":16}}]}"#,
                "cells[0].output.bits",
            ),
            (r#"{"cells":[5]}"#, "cells[0]"),
            (r#"{"cells":[]}"#, "cells"),
            (r#"{}"#, "cells"),
            (
                r#"{"cells":[{}],"sweep":{"field":"material.ns","values":[1]}}"#,
                "sweep",
            ),
            (
                r#"{"sweep":{"field":"material.ns","values":[1,-2]}}"#,
                "sweep.values[1]",
            ),
            (r#"{"sweep":{"field":"width","values":[1]}}"#, "sweep.field"),
            (
                r#"{"sweep":{"field":"lights[0].intensity","values":[1]}}"#,
                "sweep.field",
            ),
            (
                r#"{"sweep":{"field":"material..ns","values":[1]}}"#,
                "sweep.field",
            ),
            (r#"{"cells":[{}],"columns":0}"#, "columns"),
            (r#"{"cells":[{}],"columns":65}"#, "columns"),
            (r#"{"cells":[{}],"gap":257}"#, "gap"),
            (r#"{"cells":[{}],"background":[0,0,0,2]}"#, "background[3]"),
            (
                r#"{"cells":[{}],"base":{"output":{"frames":4}}}"#,
                "base.output.frames",
            ),
            (r#"{"cells":[{}],"rows":2}"#, "rows"),
            // An unknown field, even as null (which RFC 7396 would drop).
            (r#"{"cells":[{},{"materal":null}]}"#, "cells[1].materal"),
            (r#"{"cells":[{"output":{"8":null}}]}"#, "cells[0].output.8"),
        ];
        for (body, path) in cases {
            let e = error(body);
            assert_eq!(e.kind, ErrorKind::Invalid, "{body}: {e}");
            assert_eq!(e.path.as_deref(), Some(path), "{body}: {e}");
        }
        assert_eq!(error("{\"cells\":").kind, ErrorKind::Syntax);
    }

    #[test]
    fn the_sheet_is_held_to_the_limits() {
        let limits = Limits {
            max_dimension: 100,
            max_rays: 1000,
            ..Limits::default()
        };
        // Two 50-wide cells and a gap of 8: 108 wide.
        let wide = parse_sheet(
            br#"{"base":{"width":50,"height":2},"cells":[{},{}],"columns":2}"#,
            &limits,
        );
        assert_eq!(wide.map(|_| ()).unwrap_err().kind, ErrorKind::OverLimit);
        // Each cell's 600 rays fit; both do not.
        let rays = parse_sheet(
            br#"{"base":{"width":30,"height":20},"cells":[{},{}],"gap":0}"#,
            &limits,
        );
        assert_eq!(rays.map(|_| ()).unwrap_err().kind, ErrorKind::OverLimit);
        assert!(parse_sheet(
            br#"{"base":{"width":30,"height":20},"cells":[{}]}"#,
            &limits
        )
        .is_ok());
    }

    #[test]
    fn a_sheet_over_a_limit_says_which_rule_and_what_would_fit() {
        let limits = Limits {
            max_dimension: 4096,
            max_rays: 1 << 20,
            ..Limits::default()
        };
        let over = |body: &str| {
            let e = parse_sheet(body.as_bytes(), &limits)
                .map(|_| ())
                .unwrap_err();
            assert_eq!(e.kind, ErrorKind::OverLimit, "{body}: {e}");
            e.message
        };
        // 40 columns of 512 and 39 gaps of 8: 20,792 px; (4096 - 312) / 40 = 94.
        let wide = over(
            r#"{"base":{"width":512,"height":8,"samples":1},"sweep":{"field":"material.ns","values":[1,2,3,4,5,6,7,8,9,10,11,12,13,14,15,16,17,18,19,20,21,22,23,24,25,26,27,28,29,30,31,32,33,34,35,36,37,38,39,40]},"columns":40}"#,
        );
        assert_eq!(
            wide,
            "the sheet would be 20,792 px wide (over 4,096): with 40 columns and gap 8 a cell may be at most 94 px wide (these are 512)"
        );
        let tall = over(r#"{"base":{"width":8,"height":3000},"cells":[{},{}],"columns":1}"#);
        assert!(
            tall.starts_with("the sheet would be 6,008 px tall (over 4,096): with 2 rows"),
            "{tall}"
        );
        // Two cells of 600,000 rays: each fits the budget, both do not.
        let rays = over(r#"{"base":{"width":1000,"height":600},"cells":[{},{}],"gap":0}"#);
        assert_eq!(
            rays,
            "the sheet's 2 cells would take 1,200,000 rays (width x height x samples each, 600,000 the largest), over the budget of 1,048,576: at most 524,288 rays a cell on average"
        );
        // A cell over the dimension limit alone is its field's 422, which
        // says the sheet is held to the limit too.
        let e = parse_sheet(br#"{"base":{"width":5000},"cells":[{}]}"#, &limits)
            .map(|_| ())
            .unwrap_err();
        assert_eq!(
            (e.kind, e.path.as_deref()),
            (ErrorKind::Invalid, Some("base.width"))
        );
        assert!(e.message.contains("the whole sheet"), "{}", e.message);
        assert_eq!(thousands(0), "0");
        assert_eq!(thousands(999), "999");
        assert_eq!(thousands(1000), "1,000");
        assert_eq!(thousands(20_808), "20,808");
    }
}
