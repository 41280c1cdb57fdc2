//! `GET /v1/render?scene=` (contract 6.5): the POST of the same body, by URL.

use crate::helpers::{config, render, send, spawn_app, valid_fixtures, HEAVY};

/// The request JSON as a query, percent-encoded the strict way (every byte
/// that is not unreserved), as `encodeURIComponent` writes it.
fn query(body: &[u8]) -> String {
    let mut out = String::from("/v1/render?scene=");
    for &b in body {
        match b {
            b'A'..=b'Z' | b'a'..=b'z' | b'0'..=b'9' | b'-' | b'_' | b'.' | b'~' => {
                out.push(b as char)
            }
            _ => out.push_str(&format!("%{b:02X}")),
        }
    }
    out
}

#[tokio::test]
async fn every_fixture_by_get_has_the_bytes_and_etag_of_its_post() {
    let _serial = HEAVY.lock().await;
    let app = spawn_app(config()).await;
    let mut checked = 0;
    for (name, body) in valid_fixtures() {
        let post = render(app.addr, body.clone(), &[]).await;
        let get = send(app.addr, "GET", &query(&body), &[], Vec::new()).await;
        assert_eq!(post.status, 200, "{name}");
        assert_eq!(get.status, 200, "{name}: {:?}", get.body);
        assert!(get.body == post.body, "{name}: GET and POST bytes differ");
        assert_eq!(get.header("etag"), post.header("etag"), "{name}");
        assert_eq!(
            get.header("content-type"),
            post.header("content-type"),
            "{name}"
        );
        assert_eq!(
            get.header("cache-control"),
            Some("public, max-age=86400"),
            "{name}"
        );
        assert_eq!(get.header("vary"), Some("accept"), "{name}");
        checked += 1;
    }
    println!("{checked} fixtures: GET = POST, bytes and ETag");
    assert!(checked >= 30, "only {checked} fixtures");
}

#[tokio::test]
async fn get_negotiates_caches_and_refuses_as_the_post_does() {
    let app = spawn_app(config()).await;
    let body = br#"{"width":32,"height":24}"#;
    // Accept picks the format, and a `+`-for-space query decodes too.
    let exr = send(
        app.addr,
        "GET",
        &query(body),
        &[("accept", "image/x-exr")],
        Vec::new(),
    )
    .await;
    assert_eq!(exr.status, 200);
    assert_eq!(exr.header("content-type"), Some("image/x-exr"));
    let spaced = send(
        app.addr,
        "GET",
        "/v1/render?v=2&scene=%7B%22width%22:+32,+%22height%22:+24%7D",
        &[],
        Vec::new(),
    )
    .await;
    let plain = send(app.addr, "GET", &query(body), &[], Vec::new()).await;
    assert_eq!(spaced.status, 200);
    assert!(spaced.body == plain.body);
    // 304 with the validator, still cacheable.
    let tag = plain.header("etag").expect("etag").to_owned();
    let again = send(
        app.addr,
        "GET",
        &query(body),
        &[("if-none-match", &tag)],
        Vec::new(),
    )
    .await;
    assert_eq!(again.status, 304);
    assert!(again.body.is_empty());
    assert_eq!(again.header("cache-control"), Some("public, max-age=86400"));
    // HEAD: the headers of the GET, no body.
    let head = send(app.addr, "HEAD", &query(body), &[], Vec::new()).await;
    assert_eq!(head.status, 200);
    assert!(head.body.is_empty());
    assert_eq!(head.header("etag"), Some(tag.as_str()));

    // Errors: JSON with the path, and never cacheable.
    for (path, status, field) in [
        (query(br#"{"width":0}"#), 422, Some("width")),
        (
            query(br#"{"lights":[{"cutoff_deg":91,"kind":"spot"}]}"#),
            422,
            Some("lights[0].cutoff_deg"),
        ),
        (query(br#"{"width":"#), 400, None),
        ("/v1/render?scene=not%20json".to_owned(), 400, None),
        ("/v1/render".to_owned(), 400, None),
        ("/v1/render?other=1".to_owned(), 400, None),
        (format!("{}&scene=%7B%7D", query(b"{}")), 400, None),
        (
            query(br#"{"width":4096,"height":4096,"samples":1024}"#),
            413,
            None,
        ),
    ] {
        let reply = send(app.addr, "GET", &path, &[], Vec::new()).await;
        assert_eq!(reply.status, status, "{path}: {:?}", reply.body);
        assert_eq!(
            reply.header("content-type"),
            Some("application/json"),
            "{path}"
        );
        assert_eq!(reply.json()["path"].as_str(), field, "{path}");
        assert!(reply.json()["error"]
            .as_str()
            .is_some_and(|e| !e.is_empty()));
        assert_eq!(reply.header("cache-control"), None, "{path}");
    }
    let not_acceptable = send(
        app.addr,
        "GET",
        &query(body),
        &[("accept", "text/html")],
        Vec::new(),
    )
    .await;
    assert_eq!(not_acceptable.status, 406);

    // A URL past 16 KiB: 414, told to POST instead.
    let padding = " ".repeat(17 * 1024);
    let long = query(format!("{{\"width\":8{padding}}}").as_bytes());
    let reply = send(app.addr, "GET", &long, &[], Vec::new()).await;
    assert_eq!(reply.status, 414);
    assert!(reply.json()["error"]
        .as_str()
        .is_some_and(|e| e.contains("POST")));
    // Past 64 KiB the HTTP layer refuses the URI itself (hyper's limit):
    // still 414, with no body (as the OpenAPI document says).
    // (Over a plain socket: the test's HTTP client cannot build such a URI.)
    let huge = query(format!("{{\"width\":8{}}}", " ".repeat(70 * 1024)).as_bytes());
    let raw = {
        use tokio::io::{AsyncReadExt, AsyncWriteExt};
        let mut stream = tokio::net::TcpStream::connect(app.addr)
            .await
            .expect("connect");
        let head = format!("GET {huge} HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n");
        stream.write_all(head.as_bytes()).await.expect("write");
        let mut answer = Vec::new();
        stream.read_to_end(&mut answer).await.expect("read");
        String::from_utf8_lossy(&answer).into_owned()
    };
    assert!(raw.starts_with("HTTP/1.1 414"), "{raw}");
    assert!(raw.ends_with("\r\n\r\n"), "a body after the headers: {raw}");
    // The sheet's GET: the same rule.
    let sheet = format!(
        "/v1/sheet?sheet={}",
        form_urlencoded::byte_serialize(format!("{{\"cells\":[{{}}]{padding}}}").as_bytes())
            .collect::<String>()
    );
    let reply = send(app.addr, "GET", &sheet, &[], Vec::new()).await;
    assert_eq!(reply.status, 414);
    assert!(reply.json()["error"]
        .as_str()
        .is_some_and(|e| e.contains("POST")));
    // Just under it: served.
    let fits = query(format!("{{\"width\":8,\"height\":8{}}}", " ".repeat(5000)).as_bytes());
    assert!(fits.len() < 16 * 1024);
    assert_eq!(
        send(app.addr, "GET", &fits, &[], Vec::new()).await.status,
        200
    );
}
