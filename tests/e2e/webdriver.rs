//! A small W3C WebDriver client over reqwest, driving headless Chromium through
//! Debian's `chromedriver` (no extra crate: the protocol is JSON over HTTP).
//!
//! [`Browser::start`] returns `None` (the caller skips, saying why) when no
//! chromium or chromedriver binary is found and `CI` is unset; under CI a
//! missing browser is a failure.

use serde_json::{json, Value};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

const ELEMENT: &str = "element-6066-11e4-a52e-4f735466cecf";

/// A binary on `PATH` (or an absolute path).
fn which(names: &[&str]) -> Option<PathBuf> {
    for name in names {
        let p = Path::new(name);
        if p.is_absolute() && p.exists() {
            return Some(p.to_path_buf());
        }
        if let Some(paths) = std::env::var_os("PATH") {
            for dir in std::env::split_paths(&paths) {
                let c = dir.join(name);
                if c.is_file() {
                    return Some(c);
                }
            }
        }
    }
    None
}

fn in_ci() -> bool {
    std::env::var("CI").is_ok_and(|v| !v.is_empty() && v != "0" && v != "false")
}

/// The Chromium binary: `$CHROMIUM`, else Debian's `chromium`.
fn chromium_binary() -> Option<PathBuf> {
    if let Ok(p) = std::env::var("CHROMIUM") {
        return which(&[p.as_str()]);
    }
    // Debian's /usr/bin/chromium is a shell wrapper; chromedriver wants the real binary.
    let real = Path::new("/usr/lib/chromium/chromium");
    if real.is_file() {
        return Some(real.to_path_buf());
    }
    which(&["chromium", "chromium-browser", "google-chrome"])
}

/// A headless Chromium session behind its own chromedriver.
pub struct Browser {
    http: reqwest::Client,
    base: String,
    session: String,
    driver: Child,
    profile: PathBuf,
    /// Whether the processes were already ended (never signal a reaped group id).
    ended: bool,
}

impl Browser {
    /// Starts chromedriver on a free loopback port and a headless session with a
    /// fresh profile; `None` when there is no browser outside CI.
    pub async fn start() -> Option<Browser> {
        Browser::launch(true).await
    }

    /// Like [`Browser::start`], with JavaScript turned off in the pages
    /// (WebDriver's own element commands still work).
    pub async fn start_without_js() -> Option<Browser> {
        Browser::launch(false).await
    }

    async fn launch(javascript: bool) -> Option<Browser> {
        let chromium = chromium_binary();
        let driver = which(&["chromedriver"]);
        let (Some(chromium), Some(driver)) = (chromium, driver) else {
            assert!(
                !in_ci(),
                "CI is set but no chromium/chromedriver binary was found: .ci/run installs Debian's chromium and chromium-driver"
            );
            eprintln!(
                "SKIPPED: browser test: no chromium or chromedriver binary found \
                 (apt-get install chromium chromium-driver); under CI=true this fails"
            );
            return None;
        };
        let port = {
            let l = std::net::TcpListener::bind("127.0.0.1:0").expect("free port");
            l.local_addr().unwrap().port()
        };
        // Its own process group: the browser and its helpers are ended with it.
        let child = Command::new(&driver)
            .arg(format!("--port={port}"))
            .arg("--allowed-ips=127.0.0.1")
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .process_group(0)
            .spawn()
            .expect("chromedriver starts");
        let http = reqwest::Client::builder()
            .no_proxy()
            .timeout(Duration::from_secs(60))
            .build()
            .unwrap();
        let base = format!("http://127.0.0.1:{port}");
        let mut ready = false;
        for _ in 0..200 {
            if let Ok(r) = http.get(format!("{base}/status")).send().await {
                if let Ok(v) = r.json::<Value>().await {
                    if v["value"]["ready"] == true {
                        ready = true;
                        break;
                    }
                }
            }
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
        assert!(ready, "chromedriver did not become ready within 10 s");
        let n = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .unwrap()
            .as_nanos();
        let profile =
            std::env::temp_dir().join(format!("mdle-chromium-{}-{n}", std::process::id()));
        let mut args = vec![
            "--headless".to_string(),
            "--no-sandbox".into(),
            "--disable-gpu".into(),
            "--no-first-run".into(),
            "--disable-background-networking".into(),
            "--disable-component-update".into(),
            "--disable-sync".into(),
            "--disable-dev-shm-usage".into(),
            "--hide-scrollbars".into(),
            format!("--user-data-dir={}", profile.display()),
            "--window-size=1280,900".into(),
        ];
        if !javascript {
            args.push("--blink-settings=scriptEnabled=false".into());
        }
        let caps = json!({"capabilities": {"alwaysMatch": {
            "browserName": "chrome",
            "goog:chromeOptions": {
                "binary": chromium.display().to_string(),
                "args": args,
            }
        }}});
        let mut browser = Browser {
            http,
            base,
            session: String::new(),
            driver: child,
            profile,
            ended: false,
        };
        let v = browser.call("POST", "/session", caps).await;
        browser.session = v["sessionId"]
            .as_str()
            .unwrap_or_else(|| panic!("no session: {v}"))
            .to_string();
        Some(browser)
    }

    async fn call(&self, method: &str, path: &str, body: Value) -> Value {
        let url = format!("{}{}", self.base, path);
        let req = match method {
            "GET" => self.http.get(url),
            "DELETE" => self.http.delete(url),
            _ => self.http.post(url).json(&body),
        };
        let r = req.send().await.expect("webdriver request");
        let v: Value = r.json().await.expect("webdriver JSON");
        if v["value"].get("error").is_some() {
            panic!("webdriver {method} {path}: {}", v["value"]);
        }
        if path == "/session" {
            return v["value"].clone();
        }
        v["value"].clone()
    }

    fn s(&self, rest: &str) -> String {
        format!("/session/{}{rest}", self.session)
    }

    /// Loads `url` (waits for the load event).
    pub async fn goto(&self, url: &str) {
        self.call("POST", &self.s("/url"), json!({ "url": url }))
            .await;
    }

    /// The current URL.
    pub async fn url(&self) -> String {
        self.call("GET", &self.s("/url"), Value::Null)
            .await
            .as_str()
            .unwrap_or_default()
            .to_string()
    }

    /// Runs `script` (a function body; `arguments` holds `args`) and returns its value.
    pub async fn js(&self, script: &str, args: Value) -> Value {
        self.call(
            "POST",
            &self.s("/execute/sync"),
            json!({ "script": script, "args": args }),
        )
        .await
    }

    /// The first element matching `css`.
    pub async fn find(&self, css: &str) -> String {
        let v = self
            .call(
                "POST",
                &self.s("/element"),
                json!({ "using": "css selector", "value": css }),
            )
            .await;
        v[ELEMENT]
            .as_str()
            .unwrap_or_else(|| panic!("no element {css}: {v}"))
            .to_string()
    }

    /// Clicks the first element matching `css`.
    pub async fn click(&self, css: &str) {
        let e = self.find(css).await;
        self.call("POST", &self.s(&format!("/element/{e}/click")), json!({}))
            .await;
    }

    /// Clicks `css` (a link or a submit button) and waits for the next page to load.
    pub async fn click_and_load(&self, css: &str) {
        self.js("window.__mdleOldPage = true;", json!([])).await;
        self.click(css).await;
        self.wait_until(
            "return window.__mdleOldPage === undefined && document.readyState === 'complete';",
            Duration::from_secs(30),
            &format!("the page after clicking {css}"),
        )
        .await;
    }

    /// Types into the first element matching `css` (after clearing it).
    pub async fn type_into(&self, css: &str, text: &str) {
        let e = self.find(css).await;
        self.call("POST", &self.s(&format!("/element/{e}/clear")), json!({}))
            .await;
        self.call(
            "POST",
            &self.s(&format!("/element/{e}/value")),
            json!({ "text": text }),
        )
        .await;
    }

    /// The rendered text of the first element matching `css` (WebDriver's
    /// own command: works with JavaScript off).
    pub async fn element_text(&self, css: &str) -> String {
        let e = self.find(css).await;
        self.call("GET", &self.s(&format!("/element/{e}/text")), Value::Null)
            .await
            .as_str()
            .unwrap_or_default()
            .to_string()
    }

    /// An attribute of the first element matching `css` (WebDriver's own command).
    pub async fn attribute(&self, css: &str, name: &str) -> Value {
        let e = self.find(css).await;
        self.call(
            "GET",
            &self.s(&format!("/element/{e}/attribute/{name}")),
            Value::Null,
        )
        .await
    }

    /// Like [`Browser::element_text`], empty when there is no such element
    /// (e.g. while the page reloads).
    pub async fn element_text_or_empty(&self, css: &str) -> String {
        let url = format!("{}{}", self.base, self.s("/element"));
        let v: Value = match self
            .http
            .post(url)
            .json(&json!({ "using": "css selector", "value": css }))
            .send()
            .await
        {
            Ok(r) => r.json().await.unwrap_or(Value::Null),
            Err(_) => return String::new(),
        };
        let Some(e) = v["value"][ELEMENT].as_str() else {
            return String::new();
        };
        let url = format!("{}{}", self.base, self.s(&format!("/element/{e}/text")));
        match self.http.get(url).send().await {
            Ok(r) => r.json::<Value>().await.unwrap_or(Value::Null)["value"]
                .as_str()
                .unwrap_or_default()
                .to_string(),
            Err(_) => String::new(),
        }
    }

    /// Polls the URL every 50 ms until `pred` holds; panics after `within`.
    pub async fn wait_for_url(&self, pred: impl Fn(&str) -> bool, within: Duration, what: &str) {
        let until = tokio::time::Instant::now() + within;
        loop {
            let url = self.url().await;
            if pred(&url) {
                return;
            }
            assert!(
                tokio::time::Instant::now() < until,
                "waited {within:?} for {what}, at {url}"
            );
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    }

    /// The text of the first element matching `css` (empty when there is none).
    pub async fn text(&self, css: &str) -> String {
        self.js(
            "const e = document.querySelector(arguments[0]); return e ? e.textContent : '';",
            json!([css]),
        )
        .await
        .as_str()
        .unwrap_or_default()
        .to_string()
    }

    /// Polls `script` (returning a boolean) every 50 ms until it is true;
    /// panics with `what` after `within`.
    pub async fn wait_until(&self, script: &str, within: Duration, what: &str) {
        let until = tokio::time::Instant::now() + within;
        loop {
            if self.js(script, json!([])).await == Value::Bool(true) {
                return;
            }
            assert!(
                tokio::time::Instant::now() < until,
                "waited {within:?} for {what} at {}",
                self.url().await
            );
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    }

    /// Sets the window's width (900 px high).
    pub async fn call_window(&self, width: u32) {
        self.call(
            "POST",
            &self.s("/window/rect"),
            json!({ "width": width, "height": 900 }),
        )
        .await;
        // The page is laid out again at the new width before anything is measured.
        self.wait_until(
            &format!("return window.innerWidth === {width};"),
            Duration::from_secs(10),
            &format!("a window {width} px wide"),
        )
        .await;
    }

    /// Saves a PNG of the whole page at `width` CSS pixels to `target/web-screenshots/{name}-{width}.png`.
    pub async fn screenshot(&self, name: &str, width: u32) -> PathBuf {
        self.call_window(width).await;
        let h = self
            .js(
                "return Math.max(document.documentElement.scrollHeight, document.body.scrollHeight);",
                json!([]),
            )
            .await
            .as_u64()
            .unwrap_or(900)
            .clamp(300, 6000);
        self.call(
            "POST",
            &self.s("/window/rect"),
            json!({ "width": width, "height": h + 100 }),
        )
        .await;
        // Lazy images below the first screen load once the window is tall enough.
        self.wait_until(
            "return Array.from(document.images).every(i => i.complete);",
            Duration::from_secs(10),
            "the page's images",
        )
        .await;
        let b64 = self.call("GET", &self.s("/screenshot"), Value::Null).await;
        let png = base64_decode(b64.as_str().expect("screenshot"));
        let dir = artifacts_dir();
        std::fs::create_dir_all(&dir).expect("screenshot folder");
        let path = dir.join(format!("{name}-{width}.png"));
        std::fs::write(&path, png).expect("write screenshot");
        self.call_window(1280).await;
        path
    }

    /// Ends the session and chromedriver.
    pub async fn close(mut self) {
        let _ = self
            .http
            .delete(format!("{}/session/{}", self.base, self.session))
            .send()
            .await;
        self.end_processes();
        let _ = std::fs::remove_dir_all(&self.profile);
    }

    /// Ends chromedriver's process group (chromedriver, the browser, its helpers:
    /// some outlive the session otherwise), then reaps chromedriver.
    fn end_processes(&mut self) {
        if std::mem::replace(&mut self.ended, true) {
            return;
        }
        let group = format!("-{}", self.driver.id());
        let _ = Command::new("kill")
            .args(["-KILL", "--", &group])
            .stderr(Stdio::null())
            .status();
        let _ = self.driver.kill();
        let _ = self.driver.wait();
    }
}

impl Drop for Browser {
    fn drop(&mut self) {
        // Also after a failed test.
        self.end_processes();
    }
}

/// Where the screenshots go: `$CARGO_TARGET_DIR` or `target/`, under `web-screenshots/`.
pub fn artifacts_dir() -> PathBuf {
    let target = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("target"));
    target.join("web-screenshots")
}

/// Standard base64 (the screenshot), padding allowed.
fn base64_decode(s: &str) -> Vec<u8> {
    let val = |c: u8| -> Option<u32> {
        Some(match c {
            b'A'..=b'Z' => c - b'A',
            b'a'..=b'z' => c - b'a' + 26,
            b'0'..=b'9' => c - b'0' + 52,
            b'+' => 62,
            b'/' => 63,
            _ => return None,
        } as u32)
    };
    let mut out = Vec::with_capacity(s.len() * 3 / 4);
    let (mut acc, mut bits) = (0u32, 0u32);
    for c in s.bytes().filter_map(val) {
        acc = (acc << 6) | c;
        bits += 6;
        if bits >= 8 {
            bits -= 8;
            out.push((acc >> bits) as u8);
            acc &= (1 << bits) - 1;
        }
    }
    out
}

#[test]
fn base64_decodes() {
    assert_eq!(base64_decode("aGVsbG8="), b"hello");
    assert_eq!(base64_decode("aGk="), b"hi");
}
