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
    for open in ["/healthz", "/readyz", "/metrics", "/openapi.json"] {
        let response = server.client.get(server.url(open)).send().await.unwrap();
        assert_eq!(response.status(), StatusCode::OK, "{open}");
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
