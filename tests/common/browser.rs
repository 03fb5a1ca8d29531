//! Headless Chromium for the tests that render the HTML pages (tests/files/browser.rs and
//! tests/robustness/sampled.rs).

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// `chromium` on PATH, or `None` after failing (CI) or explaining the skip.
pub fn chromium() -> Option<PathBuf> {
    let found = std::env::var_os("PATH").and_then(|p| {
        std::env::split_paths(&p)
            .map(|d| d.join("chromium"))
            .find(|c| c.is_file())
    });
    if found.is_none() {
        let why = "chromium is not on PATH: the browser test needs it (Debian: \
                   `apt-get update && apt-get install -y chromium`, as .ci/run does)";
        assert!(std::env::var_os("CI").is_none(), "CI is set and {why}");
        eprintln!("skipping the browser test: {why}");
    }
    found
}

/// Runs headless Chromium on `page` with `extra` flags (a fresh profile in `work`, no network):
/// its stdout and stderr.
pub fn run_chromium(bin: &Path, page: &Path, work: &Path, extra: &[String]) -> (String, String) {
    std::fs::create_dir_all(work).unwrap();
    let mut args: Vec<String> = vec![
        "--headless".into(),
        "--no-sandbox".into(),
        "--disable-gpu".into(),
        "--no-first-run".into(),
        "--disable-background-networking".into(),
        "--disable-component-update".into(),
        "--disable-sync".into(),
        format!("--user-data-dir={}", work.join("profile").display()),
        "--host-resolver-rules=MAP * ~NOTFOUND".into(),
        "--enable-logging=stderr".into(),
        "--v=0".into(),
    ];
    args.extend_from_slice(extra);
    args.push(format!("file://{}", page.display()));
    let mut child = Command::new(bin)
        .args(&args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("chromium starts");
    // Read both pipes on threads so that a full pipe never blocks the browser.
    let mut out = child.stdout.take().unwrap();
    let mut err = child.stderr.take().unwrap();
    let t_out = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = std::io::Read::read_to_string(&mut out, &mut s);
        s
    });
    let t_err = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = std::io::Read::read_to_string(&mut err, &mut s);
        s
    });
    // A guard against a hung browser (not a speed check).
    let deadline = Instant::now() + Duration::from_secs(300);
    loop {
        if let Some(st) = child.try_wait().unwrap() {
            assert!(st.success(), "chromium exited with {st}");
            break;
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            panic!("chromium did not finish rendering {}", page.display());
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    (t_out.join().unwrap(), t_err.join().unwrap())
}
