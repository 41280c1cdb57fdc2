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
use crate::scene::{request_schema, Limits};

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
    if get {
        responses["414"] = error("the URL is longer than 16 KiB: POST the request instead");
    } else {
        responses["408"] = error("the body did not arrive within the request's time limit");
        responses["415"] = error("the Content-Type is not application/json");
    }
    responses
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
        "components": { "schemas": schemas }
    })
}

/// A JSON answer's response object.
fn json_body(description: &str, schema: Value) -> Value {
    json!({ "description": description, "content": { "application/json": { "schema": schema } } })
}

/// The rendering routes: POST and GET `/v1/render`, and the shapes they name.
fn render_paths() -> Map<String, Value> {
    let if_none_match = json!({
        "name": "If-None-Match", "in": "header", "required": false,
        "description": "an ETag of an earlier answer: 304 if it is this request's",
        "schema": { "type": "string" }
    });
    let paths = json!({
        "/v1/render": {
            "post": {
                "operationId": "render",
                "summary": "Render a scene",
                "description": "The answer's format is output.format, else the Accept header's choice between the 200 response's media types (image/png, image/x-exr), else PNG; an Accept that excludes both is 406.",
                "parameters": [if_none_match],
                "requestBody": {
                    "required": true,
                    "content": { "application/json": { "schema": reference("RenderRequest") } }
                },
                "responses": render_responses(false)
            },
            "get": {
                "operationId": "renderByUrl",
                "summary": "Render the scene in the URL (cacheable)",
                "description": "The POST of the scene parameter: the same validation, bytes, ETag and Accept handling.",
                "parameters": [
                    {
                        "name": "scene", "in": "query", "required": true,
                        "description": "the request JSON, URL-encoded",
                        "content": { "application/json": { "schema": reference("RenderRequest") } }
                    },
                    if_none_match
                ],
                "responses": render_responses(true)
            }
        },
        "/v1/geometry": {
            "get": {
                "operationId": "geometry",
                "summary": "The preview shapes",
                "responses": { "200": json_body("the presets and their floor heights", json!({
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
                })) }
            }
        }
    });
    match paths {
        Value::Object(map) => map,
        _ => Map::new(),
    }
}

/// The service's own routes: the playground, health, metrics, the documents.
fn service_paths() -> Map<String, Value> {
    let paths = json!({
        "/": {
            "get": {
                "operationId": "playground",
                "summary": "The playground: a page to try materials in a browser",
                "responses": { "200": {
                    "description": "the page",
                    "content": { "text/html": { "schema": { "type": "string" } } }
                } }
            }
        },
        "/healthz": {
            "get": {
                "operationId": "healthz",
                "summary": "Liveness and readiness",
                "responses": { "200": json_body("serving", json!({
                    "type": "object",
                    "properties": { "status": { "const": "ok" } },
                    "required": ["status"]
                })) }
            }
        },
        "/metrics": {
            "get": {
                "operationId": "metrics",
                "summary": "Prometheus / OpenMetrics text",
                "responses": { "200": {
                    "description": "every series",
                    "content": { "application/openmetrics-text": { "schema": { "type": "string" } } }
                } }
            }
        },
        "/v1/openapi.json": {
            "get": {
                "operationId": "openapi",
                "summary": "This document",
                "responses": { "200": json_body("OpenAPI 3.1", json!({ "type": "object" })) }
            }
        },
        "/v1/schema/request.json": {
            "get": {
                "operationId": "requestSchema",
                "summary": "The request's JSON Schema (2020-12)",
                "responses": { "200": {
                    "description": "JSON Schema",
                    "content": { "application/schema+json": { "schema": { "type": "object" } } }
                } }
            }
        }
    });
    match paths {
        Value::Object(map) => map,
        _ => Map::new(),
    }
}
