//! The OpenAPI 3.1 document of every route (`GET /v1/openapi.json`) and the
//! request's JSON Schema (`GET /v1/schema/request.json`).
//!
//! The request schema and the error body are generated from the types the
//! parser and the error mapping use ([`crate::scene::request_schema`],
//! `error::Body`); this module only says which route answers what. A copy of
//! the default configuration's document is committed as `docs/openapi.json`
//! and a test holds the two equal, so a diff shows every contract change.

use serde_json::{json, Map, Value};

use super::error::Body;
use crate::scene::{compare_schema, request_schema, sheet_schema, Limits};

/// Where the OpenAPI document keeps its schemas.
const COMPONENTS: &str = "/components/schemas/";

/// The request's JSON Schema (2020-12), standalone, for a server with `limits`.
pub fn request_json_schema(limits: &Limits) -> Value {
    let (mut schema, _) = request_schema(limits, None);
    schema["$id"] = json!("/v1/schema/request.json");
    schema
}

fn error_schema() -> Value {
    let generator = schemars::generate::SchemaSettings::draft2020_12()
        .for_serialize()
        .into_generator();
    let mut schema = generator.into_root_schema_for::<Body<'static>>().to_value();
    if let Value::Object(map) = &mut schema {
        map.remove("$schema");
        map.remove("title");
    }
    schema
}

fn reference(name: &str) -> Value {
    json!({ "$ref": format!("#{COMPONENTS}{name}") })
}

/// An error answer: the status's meaning and the error body.
fn error(description: &str) -> Value {
    json!({
        "description": description,
        "content": { "application/json": { "schema": reference("Error") } }
    })
}

/// The answers of a render, POST or GET.
fn render_responses(get: bool) -> Value {
    let image = |media: &str| json!({ "schema": { "type": "string", "contentMediaType": media } });
    let header =
        |description: &str| json!({ "description": description, "schema": { "type": "string" } });
    let mut ok_headers = json!({
        "ETag": header("a strong validator: the same canonical request always renders to the same bytes"),
        "Server-Timing": header("render;dur=..., encode;dur=... (milliseconds)"),
        "x-request-id": header("the request's id: the client's, or made by the service"),
    });
    if get {
        ok_headers["Cache-Control"] = header("public, max-age=86400");
        ok_headers["Vary"] = header("accept");
    }
    let mut responses = json!({
        "200": {
            "description": "the rendered image",
            "headers": ok_headers,
            "content": { "image/png": image("image/png"), "image/x-exr": image("image/x-exr") }
        },
        "304": { "description": "If-None-Match names this request's ETag", "headers": { "ETag": header("the request's ETag") } },
        "400": error(if get {
            "the scene parameter is missing, repeated, or not JSON"
        } else {
            "the body is not JSON (the message gives line and column)"
        }),
        "406": error("Accept allows no format this request can have"),
        "413": error("over a budget: the pixel budget (width x height x samples), the memory budget, or the body size"),
        "422": error("JSON that does not fit the request schema or its rules; path names the field"),
        "503": {
            "description": "the render queue is full, or the request passed its time limit",
            "headers": { "Retry-After": { "description": "seconds", "schema": { "type": "integer" } } },
            "content": { "application/json": { "schema": reference("Error") } }
        }
    });
    refusals(&mut responses, get);
    if get {
        // No content: past 64 KiB the HTTP layer (hyper, whose URIs end at
        // u16::MAX bytes) answers 414 itself, with an empty body, before any
        // route runs; the service's own 414 (16 to 64 KiB) has a JSON body.
        responses["414"] = json!({
            "description": "the URL is longer than 16 KiB: POST the request instead (a JSON error body up to 64 KiB; past that the HTTP layer answers with no body)"
        });
    } else {
        responses["408"] = error("the body did not arrive within the request's time limit");
        responses["415"] = error("the Content-Type is not application/json");
    }
    responses
}

/// The answers of a contact sheet, POST or GET: a render's, with the
/// `Sheet-Layout` header.
fn sheet_responses(get: bool) -> Value {
    let mut responses = render_responses(get);
    responses["200"]["description"] =
        json!("the sheet: every cell's image, gap pixels of background between them");
    responses["200"]["headers"]["Sheet-Layout"] = json!({
        "description": "columns=C; rows=R; cell=WxH; gap=G",
        "schema": { "type": "string", "pattern": "^columns=[0-9]+; rows=[0-9]+; cell=[0-9]+x[0-9]+; gap=[0-9]+$" }
    });
    responses["422"] = error("JSON that does not fit the sheet schema, or a cell that is not a valid render request (path: cells[i].<field>, sweep.values[i], or base.<field>)");
    responses["413"] = error("over a budget: the sheet's size (each side within the dimension limit), the rays of every cell together, the memory budget, or the body size");
    responses
}

/// The answers of a comparison, POST or GET: a render's, with the summary
/// (JSON) or the heat map (PNG, with the `Delta-E` header) for 200.
fn compare_responses(get: bool) -> Value {
    let mut responses = render_responses(get);
    let ok = &mut responses["200"];
    ok["description"] = json!("the summary (application/json, the default), or the heat map (image/png: an opaque 8-bit sRGB image of the bands) when Accept prefers it");
    ok["content"] = json!({
        "application/json": { "schema": reference("CompareSummary") },
        "image/png": { "schema": { "type": "string", "contentMediaType": "image/png" } }
    });
    ok["headers"]["Delta-E"] = json!({
        "description": "with the heat map: metric=ciede2000|itp; mean=...; p95=...; max=...; over=...; pass=true|false",
        "schema": { "type": "string" }
    });
    responses["406"] = error("Accept allows neither application/json nor image/png");
    responses["413"] = error(
        "over a budget: the rays of both renders together, the memory budget, or the body size",
    );
    responses["422"] = error("JSON that does not fit the compare schema, or a side that is not a valid render request or not comparable (path: a.<field>, b.<field>, threshold, allow)");
    responses
}

/// The summary of a comparison (contract 8.1).
fn compare_summary_schema() -> Value {
    let number =
        |description: &str| json!({ "type": "number", "minimum": 0, "description": description });
    let count =
        |description: &str| json!({ "type": "integer", "minimum": 0, "description": description });
    let properties = json!({
        "metric": { "enum": ["ciede2000", "itp"], "description": "CIEDE2000 (SDR) or Delta E ITP (HDR)" },
        "width": count("pixels per row"),
        "height": count("rows"),
        "pixels": count("width x height"),
        "mean": number("mean Delta E"),
        "p50": number("the Delta E at rank ceil(50 pixels / 100) of the ascending list (1-based)"),
        "p95": number("likewise at rank ceil(95 pixels / 100)"),
        "p99": number("likewise at rank ceil(99 pixels / 100)"),
        "max": number("the largest Delta E"),
        "max_at": { "type": "array", "items": { "type": "integer", "minimum": 0 }, "minItems": 2, "maxItems": 2,
                    "description": "[x, y] of the first pixel (row-major, top-left origin) with max" },
        "threshold": { "type": "number", "exclusiveMinimum": 0, "description": "the request's threshold" },
        "allow": { "type": "number", "minimum": 0, "maximum": 1, "description": "the request's allow" },
        "over": count("pixels with Delta E > threshold"),
        "pass": { "type": "boolean", "description": "over <= floor(allow x pixels)" },
        "alpha_mismatch": count("pixels whose alphas differ by more than 1/255")
    });
    let required: Vec<&String> = properties
        .as_object()
        .map(|m| m.keys().collect())
        .unwrap_or_default();
    json!({ "type": "object", "title": "CompareSummary", "properties": properties, "required": required, "additionalProperties": false })
}

/// The answers of `GET /v1/presets/{name}`: a render's, and 404.
fn preset_responses() -> Value {
    let mut responses = render_responses(true);
    if let Value::Object(map) = &mut responses {
        map.remove("414");
        map.remove("400");
    }
    responses["200"]["headers"]["Cache-Control"] = json!({ "description": "public, max-age=31536000, immutable", "schema": { "type": "string" } });
    responses["404"] = error("no preset of that name");
    responses
}

fn preset_list_responses() -> Value {
    let mut responses = json!({ "200": json_body("every preset: its name, URL and request", json!({
        "type": "object",
        "properties": {
            "presets": { "type": "array", "items": {
                "type": "object",
                "properties": {
                    "name": { "type": "string" },
                    "url": { "type": "string" },
                    "request": reference("RenderRequest")
                },
                "required": ["name", "url", "request"]
            } }
        },
        "required": ["presets"]
    })) });
    refusals(&mut responses, true);
    responses
}

/// `document` as a server with these presets serves it: the preset route's
/// `name` is one of them (so a client, or a fuzzer, knows the names).
pub(super) fn name_presets<'a>(document: &mut Value, names: impl Iterator<Item = &'a String>) {
    let names: Vec<&String> = names.collect();
    if names.is_empty() {
        return;
    }
    let name = &mut document["paths"]["/v1/presets/{name}"]["get"]["parameters"][0];
    name["schema"]["enum"] = json!(names);
}

/// The OpenAPI 3.1 document for a server with `limits`.
pub fn document(limits: &Limits) -> Value {
    let (request, definitions) = request_schema(limits, Some(COMPONENTS));
    let mut schemas = Map::new();
    schemas.extend(definitions);
    let mut request = request;
    if let Value::Object(map) = &mut request {
        map.remove("$schema");
    }
    schemas.insert("RenderRequest".into(), request);
    schemas.insert(
        "SheetRequest".into(),
        sheet_schema(&format!("#{COMPONENTS}RenderRequest")),
    );
    schemas.insert(
        "CompareRequest".into(),
        compare_schema(&format!("#{COMPONENTS}RenderRequest")),
    );
    schemas.insert("CompareSummary".into(), compare_summary_schema());
    schemas.insert("Error".into(), error_schema());
    let mut paths = render_paths();
    paths.extend(service_paths());
    json!({
        "openapi": "3.1.0",
        "jsonSchemaDialect": "https://json-schema.org/draft/2020-12/schema",
        "info": {
            "title": "swatch",
            "version": env!("CARGO_PKG_VERSION"),
            "description": "Colour-accurate HDR material previews: a small JSON scene in, a PNG or OpenEXR image out (shared/spec/render-api.md)."
        },
        "paths": paths,
        "components": { "schemas": schemas, "securitySchemes": security_schemes() }
    })
}

/// Who may call an operation (`x-swatch-access`), for readers and for the
/// tests that hold every route of this document to its rule:
/// `public`; `keys` (with keys set: a bearer key, or a signed URL for a GET);
/// `presets` (as `keys` with `--presets-private`, else public); `admin`
/// (public, on `--admin-addr` alone when that is set).
const ACCESS: &str = "x-swatch-access";

fn security_schemes() -> Value {
    json!({
        "bearerKey": {
            "type": "http", "scheme": "bearer",
            "description": "an API key of the service (--api-key, SWATCH_API_KEYS, --api-keys-file); needed only when the operator set keys"
        },
        "signedUrl": {
            "type": "apiKey", "in": "query", "name": "sig",
            "description": "the query ends in &sig=<base64url, no padding, of HMAC-SHA256(signing key, the query before &sig=)>; an exp=<unix seconds> in it must not be past (contract 7.5)"
        }
    })
}

/// The security of a keyed operation: open by default (`{}`), a bearer key,
/// or for a GET a signature.
fn keyed_security(get: bool) -> Value {
    if get {
        json!([{}, { "bearerKey": [] }, { "signedUrl": [] }])
    } else {
        json!([{}, { "bearerKey": [] }])
    }
}

/// The 401 and 403 answers of a keyed operation.
fn refusals(responses: &mut Value, get: bool) {
    responses["401"] = json!({
        "description": "keys are set and no valid bearer key was sent",
        "headers": { "WWW-Authenticate": { "description": "Bearer realm=\"swatch\"", "schema": { "type": "string" } } },
        "content": { "application/json": { "schema": reference("Error") } }
    });
    if get {
        responses["403"] =
            error("signing keys are set and the URL's signature is missing, wrong or expired");
    }
}

/// A JSON answer's response object.
fn json_body(description: &str, schema: Value) -> Value {
    json!({ "description": description, "content": { "application/json": { "schema": schema } } })
}

/// The `If-None-Match` parameter of every rendering operation.
fn if_none_match() -> Value {
    json!({
        "name": "If-None-Match", "in": "header", "required": false,
        "description": "an ETag of an earlier answer: 304 if it is this request's",
        "schema": { "type": "string" }
    })
}

/// What a rendering route's POST and GET pair says of itself.
struct JobPair {
    /// The POST's operation id; the GET's is it with `ByUrl`.
    id: &'static str,
    summary: &'static str,
    get_summary: &'static str,
    description: &'static str,
    /// The request body's schema, in `components`.
    schema: &'static str,
    /// The GET's query parameter, and what it carries.
    parameter: &'static str,
    carries: &'static str,
    /// The route's responses, for the GET (`true`) or the POST.
    responses: fn(bool) -> Value,
}

/// A rendering route's POST and its GET twin (the body in the URL).
fn job_pair(pair: &JobPair) -> Value {
    let body = json!({ "application/json": { "schema": reference(pair.schema) } });
    json!({
        "post": {
            "operationId": pair.id,
            "summary": pair.summary,
            "description": pair.description,
            "parameters": [if_none_match()],
            "security": keyed_security(false),
            ACCESS: "keys",
            "requestBody": { "required": true, "content": body },
            "responses": (pair.responses)(false)
        },
        "get": {
            "operationId": format!("{}ByUrl", pair.id),
            "summary": pair.get_summary,
            "description": format!("The POST of the {} parameter: the same validation, bytes, ETag and Accept handling.", pair.parameter),
            "security": keyed_security(true),
            ACCESS: "keys",
            "parameters": [
                {
                    "name": pair.parameter, "in": "query", "required": true,
                    "description": pair.carries,
                    "content": body
                },
                if_none_match()
            ],
            "responses": (pair.responses)(true)
        }
    })
}

/// The rendering routes: `/v1/render`, `/v1/sheet` and `/v1/compare` (POST
/// and GET), the presets, and the shapes and rigs they name.
fn render_paths() -> Map<String, Value> {
    let render = JobPair {
        id: "render",
        summary: "Render a scene",
        get_summary: "Render the scene in the URL (cacheable)",
        description: "The answer's format is output.format, else the Accept header's choice between the 200 response's media types (image/png, image/x-exr), else PNG; an Accept that excludes both is 406.",
        schema: "RenderRequest",
        parameter: "scene",
        carries: "the request JSON, URL-encoded",
        responses: render_responses,
    };
    let sheet = JobPair {
        id: "sheet",
        summary: "Render a contact sheet: many cells in one image",
        get_summary: "Render the contact sheet in the URL (cacheable)",
        description: "Each cell is base with a JSON merge patch (RFC 7396) applied, or one per value of sweep; every cell renders exactly as its own request would. The format is negotiated as for a render, from base's output.",
        schema: "SheetRequest",
        parameter: "sheet",
        carries: "the sheet request JSON, URL-encoded",
        responses: sheet_responses,
    };
    let compare = JobPair {
        id: "compare",
        summary: "Compare two previews in Delta E",
        get_summary: "Compare the two previews in the URL (cacheable)",
        description: "a and b are rendered exactly as POST /v1/render answers them with a PNG and compared pixel by pixel from their codes (decoded, display-linear, over black): CIEDE2000 for SDR, Delta E ITP for HDR (contract 8.1). Both renders count against the ray budget.",
        schema: "CompareRequest",
        parameter: "compare",
        carries: "the compare request JSON, URL-encoded",
        responses: compare_responses,
    };
    let mut paths = Map::new();
    paths.insert("/v1/render".into(), job_pair(&render));
    paths.insert("/v1/sheet".into(), job_pair(&sheet));
    paths.insert("/v1/compare".into(), job_pair(&compare));
    paths.insert(
        "/v1/presets".into(),
        json!({ "get": {
        "operationId": "presets",
        "summary": "The named presets (--presets DIR)",
        "security": keyed_security(true),
        ACCESS: "presets",
        "responses": preset_list_responses()
    } }),
    );
    paths.insert(
        "/v1/presets/{name}".into(),
        json!({ "get": {
        "operationId": "preset",
        "summary": "Render a named preset (cacheable for a year)",
        "description": "The POST of the preset's file: the same bytes, ETag and Accept handling.",
        "parameters": [
            { "name": "name", "in": "path", "required": true, "schema": { "type": "string" } },
            if_none_match()
        ],
        "security": keyed_security(true),
        ACCESS: "presets",
        "responses": preset_responses()
    } }),
    );
    paths.insert("/v1/rigs".into(), rigs_path());
    paths.insert("/v1/geometry".into(), geometry_path());
    paths
}

/// `GET /v1/rigs`.
fn rigs_path() -> Value {
    let rigs = json!({
        "type": "object",
        "properties": {
            "rigs": { "type": "array", "items": {
                "type": "object",
                "properties": {
                    "name": { "enum": crate::scene::rig_names().collect::<Vec<_>>() },
                    "lights": { "type": "array", "items": reference("Light") }
                },
                "required": ["name", "lights"]
            } }
        },
        "required": ["rigs"]
    });
    json!({ "get": {
        "operationId": "rigs",
        ACCESS: "public",
        "summary": "The lighting rigs a request may name as its lights",
        "responses": { "200": json_body("each rig's name and lights, as a request writes them", rigs) }
    } })
}

/// `GET /v1/geometry`.
fn geometry_path() -> Value {
    let presets = json!({
        "type": "object",
        "properties": {
            "presets": { "type": "array", "items": {
                "type": "object",
                "properties": {
                    "name": { "type": "string" },
                    "definition": { "type": "string" },
                    "floor_y": { "type": "number" }
                },
                "required": ["name", "definition", "floor_y"]
            } },
            "units": { "type": "string" }
        },
        "required": ["presets", "units"]
    });
    json!({ "get": {
        "operationId": "geometry",
        ACCESS: "public",
        "summary": "The preview shapes",
        "responses": { "200": json_body("the presets and their floor heights", presets) }
    } })
}

/// A `GET` that answers 200 with a document of `media` type.
fn plain_get(
    id: &str,
    summary: &str,
    access: &str,
    description: &str,
    media: &str,
    schema: Value,
) -> Value {
    json!({ "get": {
        "operationId": id,
        "summary": summary,
        ACCESS: access,
        "responses": { "200": {
            "description": description,
            "content": { media: { "schema": schema } }
        } }
    } })
}

/// A JSON status object: `{"status": value}`.
fn status(value: &str) -> Value {
    json!({ "type": "object", "properties": { "status": { "const": value } }, "required": ["status"] })
}

/// The service's own routes: the playground, health, metrics, the documents.
fn service_paths() -> Map<String, Value> {
    let text = json!({ "type": "string" });
    let object = json!({ "type": "object" });
    let mut paths = admin_paths();
    let mut add = |path: &str, item: Value| {
        paths.insert(path.to_owned(), item);
    };
    add(
        "/",
        plain_get(
            "playground",
            "The playground: a page to try materials in a browser",
            "public",
            "the page",
            "text/html",
            text.clone(),
        ),
    );
    add(
        "/playground.js",
        plain_get(
            "playgroundScript",
            "The playground's script",
            "public",
            "JavaScript",
            "text/javascript",
            text.clone(),
        ),
    );
    add(
        "/playground.css",
        plain_get(
            "playgroundStyle",
            "The playground's style sheet",
            "public",
            "CSS",
            "text/css",
            text.clone(),
        ),
    );
    add(
        "/v1/openapi.json",
        json!({ "get": {
        "operationId": "openapi",
        "summary": "This document",
        ACCESS: "public",
        "responses": { "200": json_body("OpenAPI 3.1", object.clone()) }
    } }),
    );
    add(
        "/v1/schema/request.json",
        plain_get(
            "requestSchema",
            "The request's JSON Schema (2020-12)",
            "public",
            "JSON Schema",
            "application/schema+json",
            object,
        ),
    );
    paths
}

/// The admin routes (on `--admin-addr` when that is set): readiness,
/// liveness, metrics.
fn admin_paths() -> Map<String, Value> {
    const ADMIN: &str = "On --admin-addr when that is set (and then 404 on the public address).";
    let mut paths = Map::new();
    let mut add = |path: &str, item: Value| {
        paths.insert(path.to_owned(), item);
    };
    add(
        "/readyz",
        json!({ "get": {
        "operationId": "readyz",
        "summary": "Readiness: the render pool runs jobs and the queue has room",
        "description": ADMIN,
        ACCESS: "admin",
        "responses": {
            "200": json_body("ready", status("ready")),
            "503": json_body("not ready: the render pool did not run a job within 1 s, or the queue is full", status("not ready"))
        }
    } }),
    );
    add(
        "/healthz",
        json!({ "get": {
        "operationId": "healthz",
        "summary": "Liveness: the process serves",
        "description": ADMIN,
        ACCESS: "admin",
        "responses": { "200": json_body("serving", status("ok")) }
    } }),
    );
    let mut metrics = plain_get(
        "metrics",
        "Prometheus / OpenMetrics text",
        "admin",
        "every series",
        "application/openmetrics-text",
        json!({ "type": "string" }),
    );
    metrics["get"]["description"] = json!(ADMIN);
    add("/metrics", metrics);
    paths
}
