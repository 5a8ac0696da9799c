//! `collisiongen review` in a real headless Chromium: the gallery filters, a scenario plays, a
//! rejection typed on the keyboard is kept across a restart, and `rescore` drops the member
//! from `datasets` while every other member keeps its split. Also the server's refusals.

mod common;
mod webdriver;

use std::collections::BTreeMap;
use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};

use common::{ok, root, small_run, small_spec};
use serde_json::json;
use webdriver::Browser;

/// A running `collisiongen review` and the address it printed.
struct Server {
    child: Child,
    url: String,
}

impl Server {
    fn start(out: &std::path::Path) -> Server {
        let mut child = Command::new(env!("CARGO_BIN_EXE_collisiongen"))
            .current_dir(root())
            .args(["review", out.to_str().unwrap(), "--port", "0", "--reviewer", "tester"])
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("collisiongen runs");
        let mut line = String::new();
        BufReader::new(child.stdout.take().unwrap()).read_line(&mut line).unwrap();
        let url = line.split("at ").nth(1).and_then(|r| r.split_whitespace().next()).unwrap_or_default().to_string();
        assert!(url.starts_with("http://127.0.0.1:"), "the server says where it is: {line:?}");
        Server { child, url }
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn datasets(out: &std::path::Path) -> BTreeMap<String, String> {
    let output = schemas::Output::open_text(out.to_str().unwrap()).unwrap();
    output.read_table::<schemas::DatasetRow>().unwrap().into_iter().map(|d| (d.scenario_id, d.split)).collect()
}

fn dataset_size(out: &std::path::Path, dataset: &str) -> usize {
    let output = schemas::Output::open_text(out.to_str().unwrap()).unwrap();
    output.read_table::<schemas::DatasetRow>().unwrap().iter().filter(|d| d.dataset == dataset).count()
}

#[test]
fn a_reviewer_filters_plays_rejects_by_keyboard_and_rescore_drops_the_member() {
    let dir = tempfile::tempdir().unwrap();
    let spec = small_spec(dir.path());
    let out = dir.path().join("out");
    small_run(&spec, &out, "2", &[]);
    let members_before = datasets(&out);

    let server = Server::start(&out);
    let browser = Browser::start();
    browser.goto(&server.url);
    let all = browser.wait_for("return document.querySelectorAll('.card').length", "the gallery's cards");
    let matching = || {
        let counted = browser.script("return document.getElementById('count').textContent", json!([]));
        let counted = counted.as_str().unwrap().to_string();
        assert!(counted.ends_with("scenarios match"), "{counted}");
        counted.split(' ').next().unwrap().parse::<usize>().unwrap()
    };
    let in_dc = matching();
    assert_eq!(in_dc, dataset_size(&out, "collision"), "the gallery opens on D_C");
    let shots = std::env::var_os("COLLISIONGEN_SCREENSHOTS").map(std::path::PathBuf::from);
    let screenshot = |name: &str| {
        let png = browser.screenshot();
        assert_eq!(&png[1..4], b"PNG");
        if let Some(dir) = &shots {
            std::fs::create_dir_all(dir).unwrap();
            std::fs::write(dir.join(name), &png).unwrap();
        }
    };
    screenshot("review_gallery.png");

    // Filter by a prompt set: fewer cards, each of that set.
    let origin = browser.script("return document.querySelector('.card .what').textContent.split(' · ')[0]", json!([]));
    let origin = origin.as_str().unwrap().to_string();
    browser.click("#f-origin");
    browser.click(&format!("#f-origin option[value='{origin}']"));
    let filtered = browser.wait_for(
        &format!(
            "const cards = [...document.querySelectorAll('.card .what')];\
             return cards.length > 0 && cards.every(c => c.textContent.startsWith('{origin} ')) && cards.length"
        ),
        "the prompt-set filter",
    );
    assert!(filtered.as_u64().unwrap() <= all.as_u64().unwrap(), "{filtered} of {all}");
    assert!(matching() < in_dc, "one prompt set is a part of D_C");

    // Open the first card: the scenario plays.
    let id = browser.script("return document.querySelector('.card').dataset.id", json!([]));
    let id = id.as_str().unwrap().to_string();
    assert!(members_before.contains_key(&id), "the default gallery is D_C: {id}");
    browser.click(".card");
    browser.wait_for("return document.body.dataset.frame !== undefined", "the scenario page");
    let first = browser.script("return Number(document.body.dataset.frame)", json!([]));
    std::thread::sleep(std::time::Duration::from_millis(700));
    let later = browser.script("return Number(document.body.dataset.frame)", json!([]));
    assert_ne!(first, later, "the 5 s play");
    let frames = browser.script("return document.querySelectorAll('#frame polygon').length", json!([]));
    assert!(frames.as_u64().unwrap() >= 2, "a frame draws the boxes: {frames}");
    std::thread::sleep(std::time::Duration::from_millis(1500));
    screenshot("review_scenario.png");

    // Reject with the keyboard: r, a reason, Enter.
    browser.keys("r");
    browser.wait_for("return document.activeElement.id === 'reason'", "r to focus the reason");
    browser.keys("striker never reaches the ego\u{E007}");
    let state = browser.wait_for(
        "const s = document.getElementById('review-state').textContent; return s.startsWith('rejected') && s",
        "the rejection",
    );
    assert_eq!(state, json!("rejected by tester: striker never reaches the ego"));
    drop(server);

    // A restart keeps it: the page and the gallery's review filter show it.
    let server = Server::start(&out);
    browser.goto(&format!("{}s/{id}/", server.url));
    let state = browser.wait_for("return document.getElementById('review-state').textContent", "the page");
    assert_eq!(state, json!("rejected by tester: striker never reaches the ego"));
    browser.goto(&server.url);
    browser.click("#f-review");
    browser.click("#f-review option[value='reject']");
    let rejected =
        browser.wait_for("return [...document.querySelectorAll('.card')].map(c => c.dataset.id).join(',')", "cards");
    assert_eq!(rejected, json!(id));

    // The server refuses what it must.
    let http = reqwest::blocking::Client::new();
    let post = |headers: &[(&str, &str)], body: &str| {
        let mut request = http.post(format!("{}api/review", server.url)).body(body.to_string());
        for (k, v) in headers {
            request = request.header(*k, *v);
        }
        request.send().unwrap().status().as_u16()
    };
    let decision = format!(r#"{{"scenario_id":"{id}","decision":"accept","reviewer":"mallory"}}"#);
    assert_eq!(post(&[("content-type", "application/json")], &decision), 403, "no token");
    assert_eq!(post(&[("content-type", "application/json"), ("x-review-token", "guess")], &decision), 403);
    let get = |path: &str| http.get(format!("{}{path}", server.url)).send().unwrap().status().as_u16();
    assert_eq!(get("s/not-a-scenario/"), 404);
    assert_eq!(get("s/..%2F..%2Fmanifest.json/"), 404);
    assert_eq!(get("manifest.json"), 404);
    assert_eq!(get("../manifest.json"), 404);
    let foreign = http.get(&server.url).header("host", "evil.example:80").send().unwrap().status().as_u16();
    assert_eq!(foreign, 421, "a foreign Host (DNS rebinding) is refused");
    drop(server);

    // rescore honours the rejection; every other member keeps its split.
    let rescored = ok(&["rescore", out.to_str().unwrap()]);
    assert!(rescored.contains("reviews: 1 rejected member left out of datasets"), "{rescored}");
    let mut expected = members_before.clone();
    expected.remove(&id);
    assert_eq!(datasets(&out), expected);
    // Running the job again (a resume) cannot undo the review.
    small_run(&spec, &out, "2", &[]);
    assert_eq!(datasets(&out), expected, "a resumed run keeps the rejection out of datasets");

    // The static export: the gallery and the exported pages, read-only.
    let export = dir.path().join("gallery");
    ok(&["review", out.to_str().unwrap(), "--export", export.to_str().unwrap(), "--limit", "3"]);
    browser.goto(&format!("file://{}", export.join("index.html").display()));
    let cards = browser.wait_for("return document.querySelectorAll('.card').length", "the exported gallery");
    assert_eq!(cards, json!(3));
    browser.click(".card");
    browser.wait_for("return document.body.dataset.frame !== undefined", "an exported scenario page");
    let hidden = browser.script("return document.getElementById('review-controls').hidden", json!([]));
    assert_eq!(hidden, json!(true), "an export takes no decisions");
}
