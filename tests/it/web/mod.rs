//! The page at `/` in a real headless Chromium (Debian's `chromium` and `chromium-driver`)
//! against a real server: a rig record diagnosed and its labels drawn, a malformed file's
//! error in words, a cascade watched to 100%, API strings shown as text. Skipped, saying so,
//! where no Chromium is installed. With `ROTORDIAG_SCREENSHOTS=DIR` the diagnosis is also
//! saved as `DIR/diagnose-1400.png` and `DIR/diagnose-390.png` (docs/guide.md, "The page").

mod driver;

use serde_json::{Value, json};

use crate::api::TestServer;
use driver::Browser;

fn example(name: &str) -> String {
    format!("{}/docs/examples/{name}", env!("CARGO_MANIFEST_DIR"))
}

/// Every `<text>` of the drawn spectrum, joined by `|`.
const SPECTRUM_TEXTS: &str = "return [...document.querySelectorAll('svg#spectrum-plot text')].map(t => t.textContent.trim()).join('|')";

async fn diagnose_the_rig_record(width: u32, height: u32) {
    let Some(browser) = Browser::start(width, height).await else {
        return;
    };
    let server = TestServer::start("web-diagnose", |_| {}).await;
    browser.goto(&server.url("/")).await;
    browser
        .type_into("#signal-file", &example("rig-node7y.csv"))
        .await;
    browser.click("#diagnose-form button[type=submit]").await;
    let reading = browser
        .wait_for("const v = document.getElementById('verdict-reading'); return v && v.textContent")
        .await;
    assert_eq!(reading, "Verdict: rub", "the paper's point with rub");
    // By default the page offers the preset and node 7: the model's verdict, not the index.
    let basis = browser
        .script("const dt = [...document.querySelectorAll('#verdict dt')].find(d => d.textContent === 'Basis'); return dt && dt.nextElementSibling.textContent")
        .await;
    assert_eq!(basis, "model", "the verdict's basis");
    let texts = browser.wait_for(SPECTRUM_TEXTS).await;
    let texts = texts.as_str().unwrap();
    for label in ["N2-N1", "2N1-N2"] {
        assert!(
            texts.split('|').any(|t| t == label),
            "{label} not drawn: {texts}"
        );
    }
    let evidence = browser
        .script("return document.querySelectorAll('#evidence li').length")
        .await;
    assert!(evidence.as_u64().unwrap() > 0);
    let rows = browser
        .script("return document.querySelectorAll('#peaks tbody tr').length")
        .await;
    assert!(rows.as_u64().unwrap() >= 5, "{rows}");
    // Sorted by amplitude, largest first, after two clicks.
    browser.click("#peaks button[data-sort=amplitude]").await;
    browser.click("#peaks button[data-sort=amplitude]").await;
    let sorted = browser
        .script("return [...document.querySelectorAll('#peaks tbody tr td:nth-child(4)')].map(td => Number(td.textContent))")
        .await;
    let amplitudes: Vec<f64> = serde_json::from_value(sorted).unwrap();
    assert!(
        amplitudes.windows(2).all(|w| w[0] >= w[1]),
        "{amplitudes:?}"
    );
    // Readable at this width: nothing wider than the window.
    let overflow = browser
        .script("return document.documentElement.scrollWidth - window.innerWidth")
        .await;
    assert!(
        overflow.as_i64().unwrap() <= 0,
        "{overflow} px wider than the window"
    );
    if let Ok(folder) = std::env::var("ROTORDIAG_SCREENSHOTS") {
        browser
            .script("document.querySelectorAll('.scroll').forEach(s => s.scrollLeft = 0); document.getElementById('diagnose-title').scrollIntoView(); return true")
            .await;
        let path = format!("{folder}/diagnose-{width}.png");
        std::fs::write(&path, browser.screenshot().await).unwrap();
        eprintln!("wrote {path}");
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_rig_record_is_diagnosed_and_its_labels_drawn_at_desk_width() {
    diagnose_the_rig_record(1400, 1600).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_rig_record_is_diagnosed_and_its_labels_drawn_on_a_phone() {
    diagnose_the_rig_record(390, 2400).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_malformed_file_is_answered_in_words_with_its_field() {
    let Some(browser) = Browser::start(1400, 1000).await else {
        return;
    };
    let server = TestServer::start("web-malformed", |_| {}).await;
    let file = server.folder.join("broken.csv");
    std::fs::write(&file, "time_s,node7_y_m\n0.0,1e-6\nzero,two\n").unwrap();
    browser.goto(&server.url("/")).await;
    browser
        .type_into("#signal-file", file.to_str().unwrap())
        .await;
    browser.click("#diagnose-form button[type=submit]").await;
    let shown = browser
        .wait_for("const e = document.getElementById('diagnose-error'); return !e.hidden && e.textContent")
        .await;
    let shown = shown.as_str().unwrap();
    assert!(shown.contains("Field:"), "{shown}");
    assert!(
        shown.contains("line 3") || shown.contains("not a number"),
        "{shown}"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_short_cascade_is_watched_to_the_end_and_drawn() {
    let Some(browser) = Browser::start(1400, 1200).await else {
        return;
    };
    let server = TestServer::start("web-cascade", |_| {}).await;
    browser.goto(&server.url("/")).await;
    browser.click("button[data-tab=simulate]").await;
    browser.click("input[name=mode][value=cascade]").await;
    browser
        .script("document.getElementById('lp-stop').value = '2200'; document.getElementById('steps').value = '4'; document.getElementById('record').value = '0.5'; return true")
        .await;
    browser.click("#simulate-form button[type=submit]").await;
    let status = browser
        .wait_for("const p = document.getElementById('job-progress'); const s = document.getElementById('job-status').textContent; return p.value === 1 && s.includes('succeeded') && s")
        .await;
    assert!(status.as_str().unwrap().contains("100.0%"), "{status}");
    let titles = browser
        .wait_for("const t = [...document.querySelectorAll('#job-plots svg text')].map(t => t.textContent).join('|'); return t.includes('Tracked lines') && t")
        .await;
    let titles = titles.as_str().unwrap();
    assert!(titles.contains("Spectrum cascade"), "{titles}");
    assert!(titles.contains("Tracked lines against speed"), "{titles}");
}

/// A run-up written by npTDMS is dropped on the page: its channels are offered by name with
/// their rates and units, the tach channels picked out, and the measured cascade and the
/// line tracks drawn.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_dropped_tdms_run_up_offers_its_channels_and_draws_the_measured_cascade() {
    let Some(file) = crate::diagnosis::runup::runup_tdms("web-runup") else {
        return;
    };
    let Some(browser) = Browser::start(1400, 1600).await else {
        return;
    };
    let server = TestServer::start("web-runup", |_| {}).await;
    browser.goto(&server.url("/")).await;
    // The file is chosen through the input, taken out of it, and dropped on the drop zone.
    browser
        .type_into("#signal-file", file.to_str().unwrap())
        .await;
    browser
        .script("const input = document.getElementById('signal-file'); const file = input.files[0]; input.value = ''; const transfer = new DataTransfer(); transfer.items.add(file); document.getElementById('drop').dispatchEvent(new DragEvent('drop', {dataTransfer: transfer, bubbles: true, cancelable: true})); return true")
        .await;
    let offered = browser
        .wait_for("const f = document.getElementById('runup-form'); return !f.hidden && [...document.querySelectorAll('#runup-channel option')].map(o => o.textContent).join('|')")
        .await;
    let offered = offered.as_str().unwrap();
    for channel in [
        "rig/vib_7y (5000 Hz, m)",
        "rig/tach_lp (5000 Hz, V)",
        "rig/tach_hp (5000 Hz, V)",
    ] {
        assert!(
            offered.split('|').any(|o| o == channel),
            "{channel} not offered: {offered}"
        );
    }
    let picked = browser
        .script("return ['runup-channel', 'tach-lp', 'tach-hp'].map(id => document.getElementById(id).value).join('|')")
        .await;
    assert_eq!(picked, "rig/vib_7y|rig/tach_lp|rig/tach_hp");
    browser
        .script("document.getElementById('tach-ppr').value = '2'; return true")
        .await;
    browser.click("#runup-form button[type=submit]").await;
    let titles = browser
        .wait_for("const t = [...document.querySelectorAll('#runup-plots svg text')].map(t => t.textContent.trim()).join('|'); return t.includes('Tracked lines') && t")
        .await;
    let titles = titles.as_str().unwrap();
    assert!(titles.contains("Spectrum cascade, node 7 y"), "{titles}");
    assert!(titles.split('|').any(|t| t == "N1"), "{titles}");
    let status = browser
        .script("return document.getElementById('runup-status').textContent")
        .await;
    let status = status.as_str().unwrap();
    assert!(status.starts_with("14 windows; rub read in"), "{status}");
    let error = browser
        .script("return document.getElementById('runup-error').hidden")
        .await;
    assert_eq!(error, true);
}

/// The API page at `/docs` has a policy of its own: Swagger UI's script from this origin only.
#[tokio::test]
async fn the_api_page_has_its_own_content_security_policy() {
    let server = TestServer::start("docs-security", |_| {}).await;
    for path in ["/docs/", "/docs/swagger-initializer.js"] {
        let page = server.client.get(server.url(path)).send().await.unwrap();
        assert_eq!(page.status().as_u16(), 200, "{path}");
        let headers = page.headers();
        let policy = headers["content-security-policy"].to_str().unwrap();
        assert!(policy.contains("script-src 'self';"), "{policy}");
        assert!(policy.contains("default-src 'none'"), "{policy}");
        assert!(policy.contains("frame-ancestors 'none'"), "{policy}");
        assert_eq!(headers["x-content-type-options"], "nosniff");
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_page_is_locked_down_and_shows_api_strings_as_text() {
    let server = TestServer::start("web-security", |_| {}).await;
    let page = server.client.get(server.url("/")).send().await.unwrap();
    let headers = page.headers();
    let policy = headers["content-security-policy"].to_str().unwrap();
    assert!(
        policy.contains("script-src 'self'") && !policy.contains("unsafe-inline"),
        "{policy}"
    );
    assert!(policy.contains("default-src 'none'"), "{policy}");
    assert_eq!(headers["x-content-type-options"], "nosniff");
    let html = page.text().await.unwrap();
    assert!(!html.contains("<script>"), "no inline script");
    let script = server
        .client
        .get(server.url("/assets/app.js"))
        .send()
        .await
        .unwrap();
    assert_eq!(script.headers()["x-content-type-options"], "nosniff");
    assert!(
        !script.text().await.unwrap().contains("innerHTML"),
        "no HTML from strings"
    );

    let Some(browser) = Browser::start(1400, 1000).await else {
        return;
    };
    let name = "<img src=x onerror=\"document.title='owned'\">";
    let created = server
        .post_json(
            "/v1/machines",
            &json!({"name": name, "preset": "dual-rotor-rig",
                    "sensors": [{"name": "<b>7y</b>", "node": 7, "direction": "y"}]}),
        )
        .await;
    assert_eq!(created.status(), 201);
    browser.goto(&server.url("/")).await;
    browser.click("button[data-tab=machines]").await;
    let shown: Value = browser
        .wait_for("const h = document.querySelector('#machine-list h3'); return h && [h.textContent, document.querySelectorAll('#machine-list img, #machine-list b').length, document.title]")
        .await;
    assert_eq!(
        shown,
        json!([name, 0, "rotordiag"]),
        "the name is text, not markup"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_file_named_like_markup_runs_nothing() {
    let Some(browser) = Browser::start(1400, 1000).await else {
        return;
    };
    // What the page shows of a file's name, not the verdict: a small population.
    let server = TestServer::start("web-file-name", |c| c.population_rigs = 16).await;
    let file = server.folder.join("<img src=x onerror=alert(1)>.csv");
    std::fs::copy(example("rig-node7y.csv"), &file).unwrap();
    browser.goto(&server.url("/")).await;
    // Any alert the page would raise is recorded instead of shown.
    browser
        .script(
            "window.raised = []; window.alert = (m) => window.raised.push(String(m)); return true",
        )
        .await;
    browser
        .type_into("#signal-file", file.to_str().unwrap())
        .await;
    browser.click("#diagnose-form button[type=submit]").await;
    browser
        .wait_for("const v = document.getElementById('verdict-reading'); return v && v.textContent")
        .await;
    let seen = browser
        .script("return [document.getElementById('file-name').textContent, document.querySelectorAll('main img').length, window.raised.length]")
        .await;
    assert_eq!(
        seen,
        json!(["<img src=x onerror=alert(1)>.csv", 0, 0]),
        "shown as text, nothing ran"
    );
}
