//! The replay page in a real browser: `swarmtrack view` writes
//! `replay.html` for a gossip run; headless Chromium (Debian's `chromium`,
//! driven through `chromedriver` over the W3C WebDriver protocol on
//! 127.0.0.1) opens it, the test moves the step slider with the keyboard,
//! and reads back from the DOM where the agents are drawn; they must be
//! where the trace says they were at that step. The browser's own network
//! log must show no request but the page itself.
//!
//! `make test` installs `chromium` and `chromium-driver` first; without
//! them this test fails and says what to install.

use serde_json::{Value, json};
use std::io::{Read, Write};
use std::net::{TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const CHROMIUM: &str = "/usr/bin/chromium";
const ELEMENT: &str = "element-6066-11e4-a52e-4f735466cecf";
const ARROW_RIGHT: char = '\u{E014}';
const END: char = '\u{E010}';

/// A scratch directory for one test, removed when dropped (pass or fail).
fn tmp(name: &str) -> tempfile::TempDir {
    tempfile::Builder::new().prefix(&format!("swarmtrack-replay-{name}-")).tempdir().expect("scratch directory")
}

/// A chromedriver process, killed when dropped.
struct Driver {
    child: Child,
    port: u16,
}

impl Drop for Driver {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn find_chromedriver() -> Option<PathBuf> {
    ["/usr/bin/chromedriver", "/usr/lib/chromium/chromedriver"].iter().map(PathBuf::from).find(|p| p.is_file())
}

impl Driver {
    fn start() -> Driver {
        let exe = find_chromedriver().unwrap_or_else(|| {
            panic!("chromedriver not found: install Debian's `chromium chromium-driver` (make test does)")
        });
        assert!(Path::new(CHROMIUM).is_file(), "{CHROMIUM} not found: install Debian's `chromium` (make test does)");
        let port = TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
        let child = Command::new(exe)
            .arg(format!("--port={port}"))
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("start chromedriver");
        let driver = Driver { child, port };
        let deadline = Instant::now() + Duration::from_secs(30);
        loop {
            if let Ok(status) = driver.call("GET", "/status", None)
                && status["value"]["ready"] == json!(true)
            {
                return driver;
            }
            assert!(Instant::now() < deadline, "chromedriver did not become ready on port {port}");
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    /// One WebDriver call; the decoded JSON body.
    fn call(&self, method: &str, path: &str, body: Option<&Value>) -> Result<Value, String> {
        let mut s = TcpStream::connect(("127.0.0.1", self.port)).map_err(|e| e.to_string())?;
        s.set_read_timeout(Some(Duration::from_secs(120))).map_err(|e| e.to_string())?;
        let body = body.map(Value::to_string).unwrap_or_default();
        write!(
            s,
            "{method} {path} HTTP/1.1\r\nHost: 127.0.0.1:{}\r\nContent-Type: application/json; charset=utf-8\r\n\
             Content-Length: {}\r\nConnection: close\r\n\r\n{body}",
            self.port,
            body.len()
        )
        .map_err(|e| e.to_string())?;
        // chromedriver keeps the connection open: read the header, then
        // exactly Content-Length bytes (or chunks up to the last one)
        let mut raw = Vec::new();
        let mut buf = [0u8; 65536];
        let header_end = loop {
            if let Some(i) = raw.windows(4).position(|w| w == b"\r\n\r\n") {
                break i + 4;
            }
            let n = s.read(&mut buf).map_err(|e| e.to_string())?;
            if n == 0 {
                return Err("connection closed before the header ended".into());
            }
            raw.extend_from_slice(&buf[..n]);
        };
        let head = String::from_utf8_lossy(&raw[..header_end]).to_ascii_lowercase();
        let length = head
            .lines()
            .find_map(|l| l.strip_prefix("content-length:").map(|v| v.trim().parse::<usize>().unwrap_or(0)));
        let chunked = head.contains("transfer-encoding: chunked") || head.contains("transfer-encoding:chunked");
        loop {
            let body = &raw[header_end..];
            let complete = match length {
                Some(n) => body.len() >= n,
                None if chunked => body.windows(5).any(|w| w == b"0\r\n\r\n"),
                None => false,
            };
            if complete {
                break;
            }
            let n = s.read(&mut buf).map_err(|e| e.to_string())?;
            if n == 0 {
                break;
            }
            raw.extend_from_slice(&buf[..n]);
        }
        let rest = String::from_utf8_lossy(&raw[header_end..]).into_owned();
        let payload = if chunked { dechunk(&rest) } else { rest };
        serde_json::from_str(&payload).map_err(|e| format!("{e}: {payload}"))
    }

    fn session_call(&self, session: &str, method: &str, path: &str, body: Value) -> Value {
        let v = self.call(method, &format!("/session/{session}{path}"), Some(&body)).unwrap();
        assert!(v["value"].get("error").is_none(), "{method} {path}: {v}");
        v["value"].clone()
    }
}

fn dechunk(mut rest: &str) -> String {
    let mut out = String::new();
    while let Some((size, tail)) = rest.split_once("\r\n") {
        let n = usize::from_str_radix(size.trim(), 16).unwrap_or(0);
        if n == 0 || tail.len() < n {
            break;
        }
        out.push_str(&tail[..n]);
        rest = tail[n..].trim_start_matches("\r\n");
    }
    out
}

/// What the page shows: the slider's value, the step label and the drawn
/// agents' ground positions (`cx`, `-cy` in world coordinates).
fn drawn(driver: &Driver, session: &str) -> (usize, String, Vec<[f64; 2]>, u64) {
    let v = driver.session_call(
        session,
        "POST",
        "/execute/sync",
        json!({
            "script": "return { index: Number(document.getElementById('step').value), \
                        label: document.getElementById('label').textContent, \
                        agents: Array.from(document.querySelectorAll('#agents circle.agent')).map(\
                          c => [Number(c.getAttribute('cx')), -Number(c.getAttribute('cy'))]), \
                        resources: performance.getEntriesByType('resource').length };",
            "args": []
        }),
    );
    let agents =
        v["agents"].as_array().unwrap().iter().map(|p| [p[0].as_f64().unwrap(), p[1].as_f64().unwrap()]).collect();
    (
        v["index"].as_u64().unwrap() as usize,
        v["label"].as_str().unwrap().to_string(),
        agents,
        v["resources"].as_u64().unwrap(),
    )
}

fn trace_agents(trace: &[Value], index: usize) -> (u64, Vec<[f64; 2]>) {
    let r = &trace[index];
    let agents =
        r["agents"].as_array().unwrap().iter().map(|a| [a[0].as_f64().unwrap(), a[1].as_f64().unwrap()]).collect();
    (r["k"].as_u64().unwrap(), agents)
}

fn assert_matches(drawn: &[[f64; 2]], truth: &[[f64; 2]], what: &str) {
    assert_eq!(drawn.len(), truth.len(), "{what}: number of agents drawn");
    for (i, (d, t)) in drawn.iter().zip(truth).enumerate() {
        assert!(
            (d[0] - t[0]).abs() <= 1e-9 && (d[1] - t[1]).abs() <= 1e-9,
            "{what}: agent {i} drawn at {d:?}, trace {t:?}"
        );
    }
}

#[test]
fn replay_page_follows_the_slider_and_fetches_nothing() {
    let scratch = tmp("gossip");
    let dir = scratch.path();
    let run = dir.join("run");
    let out = Command::new(env!("CARGO_BIN_EXE_swarmtrack"))
        .args(["run", "scenarios/table-9-1-slow-quadrotor-gossip.toml", "--steps", "12", "--out"])
        .arg(&run)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let out = Command::new(env!("CARGO_BIN_EXE_swarmtrack")).arg("view").arg(&run).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let page = run.join("replay.html");
    assert!(page.is_file());
    let trace: Vec<Value> = std::fs::read_to_string(run.join("trace.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(trace.len(), 12);

    let driver = Driver::start();
    let profile = dir.join("profile");
    let caps = json!({ "capabilities": { "alwaysMatch": {
        "browserName": "chrome",
        "goog:chromeOptions": {
            "binary": CHROMIUM,
            "args": ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                     "--disable-component-update", "--disable-sync", "--disable-quic", "--no-first-run",
                     format!("--user-data-dir={}", profile.display())]
        },
        "goog:loggingPrefs": { "performance": "ALL" }
    }}});
    let created = driver.call("POST", "/session", Some(&caps)).unwrap();
    let session = created["value"]["sessionId"].as_str().unwrap_or_else(|| panic!("no session: {created}")).to_string();
    let url = format!("file://{}", page.canonicalize().unwrap().display());
    driver.session_call(&session, "POST", "/url", json!({ "url": url }));

    // the first frame
    let (index, label, agents, _) = drawn(&driver, &session);
    let (k0, truth) = trace_agents(&trace, 0);
    assert_eq!((index, label), (0, format!("k = {k0}")));
    assert_matches(&agents, &truth, "step 0");

    // three steps to the right with the keyboard
    let slider =
        driver.session_call(&session, "POST", "/element", json!({ "using": "css selector", "value": "#step" }));
    let slider = slider[ELEMENT].as_str().unwrap_or_else(|| panic!("no element: {slider}")).to_string();
    let keys: String = std::iter::repeat_n(ARROW_RIGHT, 3).collect();
    driver.session_call(&session, "POST", &format!("/element/{slider}/value"), json!({ "text": keys }));
    let (index, label, agents, _) = drawn(&driver, &session);
    let (k3, truth) = trace_agents(&trace, 3);
    assert_eq!((index, label), (3, format!("k = {k3}")));
    assert_matches(&agents, &truth, "step 3");
    let (_, first) = trace_agents(&trace, 0);
    assert!(first != truth, "the agents moved between step 0 and 3, so the check can tell frames apart");

    // to the last step
    driver.session_call(&session, "POST", &format!("/element/{slider}/value"), json!({ "text": END.to_string() }));
    let (index, label, agents, resources) = drawn(&driver, &session);
    let (k_last, truth) = trace_agents(&trace, trace.len() - 1);
    assert_eq!((index, label), (trace.len() - 1, format!("k = {k_last}")));
    assert_matches(&agents, &truth, "last step");
    assert_eq!(resources, 0, "the page loaded resources");

    // the browser's network log: every request made for the page's
    // document is the page itself, and nothing went to the network at all
    // (the log also holds the browser's own start page, chrome:// URLs)
    let log = driver.session_call(&session, "POST", "/se/log", json!({ "type": "performance" }));
    let (mut for_page, mut external) = (Vec::new(), Vec::new());
    for entry in log.as_array().unwrap() {
        let message: Value = serde_json::from_str(entry["message"].as_str().unwrap()).unwrap();
        if message["message"]["method"] != json!("Network.requestWillBeSent") {
            continue;
        }
        let params = &message["message"]["params"];
        let request = params["request"]["url"].as_str().unwrap_or_default().to_string();
        if params["documentURL"].as_str() == Some(url.as_str()) {
            for_page.push(request.clone());
        }
        if request.starts_with("http:") || request.starts_with("https:") || request.starts_with("ws") {
            external.push(request);
        }
    }
    assert!(!for_page.is_empty(), "the network log should at least show the page's own load");
    assert!(for_page.iter().all(|u| *u == url), "the page requested more than itself: {for_page:?}");
    assert!(external.is_empty(), "network requests: {external:?}");
    let _ = driver.call("DELETE", &format!("/session/{session}"), None);
    let _ = std::fs::remove_dir_all(dir);
}
