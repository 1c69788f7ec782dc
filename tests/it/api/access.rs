//! Optional bearer-token authentication on /v1/* and CORS for browser dashboards.

use reqwest::StatusCode;
use serde_json::Value;

use super::TestServer;

/// Auth configured but yielding no token refuses the start: it never leaves /v1 open.
#[tokio::test]
async fn auth_that_yields_no_token_refuses_to_start() {
    let folder = super::folder("auth-empty");
    let cases: [(&str, Option<&str>, &str); 4] = [
        ("", None, "holds no token"),
        ("\n  \n\t\n", None, "holds no token"),
        ("# only a comment\n", None, "holds no token"),
        ("a-token\n", Some(" , ,"), "--auth-tokens: holds no token"),
    ];
    for (file_text, list, reason) in cases {
        let file = folder.join("tokens");
        std::fs::write(&file, file_text).unwrap();
        let mut settings = super::config(&folder);
        settings.auth_tokens_file = Some(file);
        settings.auth_tokens = list.map(str::to_owned);
        let error = rotordiag::api::start(settings).await.err();
        let error = error.unwrap_or_else(|| panic!("{file_text:?} / {list:?} started"));
        assert!(error.contains(reason), "{error}");
    }
    std::fs::remove_dir_all(folder).ok();
}

#[tokio::test]
async fn with_tokens_v1_needs_one_and_the_health_routes_stay_open() {
    let folder = super::folder("auth");
    let file = folder.join("tokens");
    std::fs::write(&file, "# a comment, not a token\nfrom-the-file\n\n").unwrap();
    let mut settings = super::config(&folder);
    settings.auth_tokens = Some("alpha, beta".into());
    settings.auth_tokens_file = Some(file);
    let mut server = TestServer::on(folder, settings).await;

    let bare = server
        .client
        .get(server.url("/v1/presets"))
        .send()
        .await
        .unwrap();
    assert_eq!(bare.status(), StatusCode::UNAUTHORIZED);
    assert_eq!(bare.headers()["www-authenticate"], "Bearer");
    assert_eq!(bare.headers()["content-type"], "application/problem+json");
    let problem: Value = bare.json().await.unwrap();
    assert_eq!(problem["status"], 401);
    assert_eq!(problem["code"], "unauthorized");

    for (token, status) in [
        ("wrong", 401),
        ("alph", 401),
        ("alpha", 200),
        ("beta", 200),
        ("from-the-file", 200),
    ] {
        let response = server
            .client
            .get(server.url("/v1/presets"))
            .bearer_auth(token)
            .send()
            .await
            .unwrap();
        assert_eq!(response.status().as_u16(), status, "token {token}");
    }
    let post = server
        .client
        .post(server.url("/v1/simulations"))
        .json(&super::simulation(1.5))
        .send()
        .await
        .unwrap();
    assert_eq!(post.status(), StatusCode::UNAUTHORIZED);
    for open in ["/healthz", "/readyz", "/openapi.json", "/docs/"] {
        let response = server.client.get(server.url(open)).send().await.unwrap();
        assert_eq!(response.status(), StatusCode::OK, "{open}");
    }
    server.stop().await;
}

/// With API tokens, `/metrics` (machine and sensor names, rub probabilities) needs one of them,
/// or the metrics token, which opens nothing under `/v1`.
#[tokio::test]
async fn with_tokens_metrics_needs_an_api_or_the_metrics_token() {
    let mut server = TestServer::start("auth-metrics", |settings| {
        settings.auth_tokens = Some("alpha".into());
        settings.metrics_token = Some("scraper".into());
    })
    .await;
    for (path, token, status) in [
        ("/metrics", None, 401),
        ("/metrics", Some("wrong"), 401),
        ("/metrics", Some("alpha"), 200),
        ("/metrics", Some("scraper"), 200),
        ("/v1/presets", Some("scraper"), 401),
        ("/v1/presets", Some("alpha"), 200),
    ] {
        let mut request = server.client.get(server.url(path));
        if let Some(token) = token {
            request = request.bearer_auth(token);
        }
        let response = request.send().await.unwrap();
        assert_eq!(response.status().as_u16(), status, "{path} {token:?}");
    }
    server.stop().await;
}

/// Without API tokens `/metrics` stays open, unless a metrics token is given; a blank one
/// refuses the start.
#[tokio::test]
async fn the_metrics_token_alone_guards_metrics_and_a_blank_one_refuses_the_start() {
    let mut open = TestServer::start("metrics-open", |_| {}).await;
    let response = open.client.get(open.url("/metrics")).send().await.unwrap();
    assert_eq!(response.status(), StatusCode::OK);
    open.stop().await;

    let mut guarded = TestServer::start("metrics-token-only", |settings| {
        settings.metrics_token = Some("scraper".into());
    })
    .await;
    let bare = guarded.client.get(guarded.url("/metrics")).send().await;
    assert_eq!(bare.unwrap().status(), StatusCode::UNAUTHORIZED);
    let scraper = guarded
        .client
        .get(guarded.url("/metrics"))
        .bearer_auth("scraper");
    assert_eq!(scraper.send().await.unwrap().status(), StatusCode::OK);
    let v1 = guarded.client.get(guarded.url("/v1/presets")).send().await;
    assert_eq!(v1.unwrap().status(), StatusCode::OK);
    guarded.stop().await;

    let folder = super::folder("metrics-token-blank");
    let mut settings = super::config(&folder);
    settings.metrics_token = Some("  ".into());
    let error = rotordiag::api::start(settings).await.err();
    assert!(
        error
            .expect("a blank metrics token started")
            .contains("--metrics-token")
    );
    std::fs::remove_dir_all(folder).ok();
}

/// The scheme's name is matched without regard to case (RFC 7235); the token is not.
#[tokio::test]
async fn the_bearer_scheme_is_matched_without_regard_to_case() {
    let mut server = TestServer::start("auth-scheme-case", |settings| {
        settings.auth_tokens = Some("alpha".into());
    })
    .await;
    for (value, status) in [
        ("Bearer alpha", 200),
        ("bearer alpha", 200),
        ("BEARER alpha", 200),
        ("bEaReR alpha", 200),
        ("bearer ALPHA", 401),
        ("Basic alpha", 401),
        ("bearer", 401),
    ] {
        let response = server
            .client
            .get(server.url("/v1/presets"))
            .header("authorization", value)
            .send()
            .await
            .unwrap();
        assert_eq!(response.status().as_u16(), status, "{value:?}");
    }
    server.stop().await;
}

#[tokio::test]
async fn cors_is_off_by_default_and_follows_the_configured_origins() {
    let mut closed = TestServer::start("cors-off", |_| {}).await;
    let response = closed
        .client
        .get(closed.url("/v1/presets"))
        .header("origin", "http://dash.example")
        .send()
        .await
        .unwrap();
    assert!(
        !response
            .headers()
            .contains_key("access-control-allow-origin")
    );
    closed.stop().await;

    let mut open = TestServer::start("cors-on", |c| {
        c.cors_origins = Some("http://dash.example".into())
    })
    .await;
    let response = open
        .client
        .get(open.url("/v1/presets"))
        .header("origin", "http://dash.example")
        .send()
        .await
        .unwrap();
    assert_eq!(
        response.headers()["access-control-allow-origin"],
        "http://dash.example"
    );
    let preflight = open
        .client
        .request(reqwest::Method::OPTIONS, open.url("/v1/simulations"))
        .header("origin", "http://dash.example")
        .header("access-control-request-method", "POST")
        .header("access-control-request-headers", "content-type")
        .send()
        .await
        .unwrap();
    assert!(preflight.status().is_success(), "{}", preflight.status());
    assert_eq!(
        preflight.headers()["access-control-allow-origin"],
        "http://dash.example"
    );
    // A dashboard may change a machine only as it read it: PATCH with If-Match, ETag read.
    let preflight = open
        .client
        .request(reqwest::Method::OPTIONS, open.url("/v1/machines/any"))
        .header("origin", "http://dash.example")
        .header("access-control-request-method", "PATCH")
        .header("access-control-request-headers", "content-type, if-match")
        .send()
        .await
        .unwrap();
    assert!(preflight.status().is_success(), "{}", preflight.status());
    let allowed = |name: &str| {
        preflight.headers()[name]
            .to_str()
            .unwrap()
            .to_ascii_lowercase()
    };
    assert!(allowed("access-control-allow-methods").contains("patch"));
    assert!(allowed("access-control-allow-headers").contains("if-match"));
    let response = open
        .client
        .get(open.url("/v1/presets"))
        .header("origin", "http://dash.example")
        .send()
        .await
        .unwrap();
    let exposed = response.headers()["access-control-expose-headers"]
        .to_str()
        .unwrap()
        .to_ascii_lowercase();
    assert!(exposed.contains("etag"), "{exposed}");
    let other = open
        .client
        .get(open.url("/v1/presets"))
        .header("origin", "http://elsewhere.example")
        .send()
        .await
        .unwrap();
    assert!(!other.headers().contains_key("access-control-allow-origin"));
    open.stop().await;
}
