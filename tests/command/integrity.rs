//! Data integrity and bounded resources at the command line: closed pipes, a full disk,
//! concurrent writers, leftovers of killed runs, files quadctl did not write, scenario names
//! that look like paths, memory and input-size bounds.

use crate::common::{CASE1, CASE2, EXE, case2, quadctl, run_out, show, temp};
use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

fn write_scenario(dir: &Path, name: &str, text: &str) -> PathBuf {
    let f = dir.join(name);
    std::fs::write(&f, text).unwrap();
    f
}

fn run(args: &[&std::ffi::OsStr]) -> Output {
    quadctl().args(args).output().unwrap()
}

/// Waits for a child at most `limit` (a hang guard, not a speed test): kills it and panics past it.
fn wait_bounded(mut child: Child, limit: Duration, what: &str) -> Output {
    let start = Instant::now();
    loop {
        if child.try_wait().unwrap().is_some() {
            return child.wait_with_output().unwrap();
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            panic!("{what}: still running after {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// Every file below `dir` (recursively), as paths relative to it.
fn files_below(dir: &Path) -> Vec<PathBuf> {
    let mut all = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let e = e.unwrap();
            let ft = e.file_type().unwrap();
            if ft.is_dir() {
                stack.push(e.path());
            } else {
                all.push(e.path().strip_prefix(dir).unwrap().to_path_buf());
            }
        }
    }
    all
}

fn temporaries(dir: &Path) -> Vec<PathBuf> {
    files_below(dir)
        .into_iter()
        .filter(|p| {
            let n = p.file_name().unwrap().to_string_lossy();
            n.starts_with('.') && n.contains(".tmp-")
        })
        .collect()
}

/// A complete result: no INCOMPLETE, scenario.toml, and every listed controller folder with
/// its three files (the CSV ending with its final row).
fn assert_complete(out: &Path, controllers: &[&str], final_t: f64) {
    assert!(
        !out.join("INCOMPLETE").exists(),
        "{}: INCOMPLETE left",
        out.display()
    );
    assert!(out.join("scenario.toml").is_file(), "no scenario.toml");
    assert!(!controllers.is_empty());
    for c in controllers {
        for f in ["trajectory.csv", "summary.json", "timing.json"] {
            assert!(out.join(c).join(f).is_file(), "{c}/{f} missing");
        }
        let last = last_line(&out.join(c).join("trajectory.csv"));
        let t: f64 = last.split(',').next().unwrap().parse().unwrap();
        assert_eq!(t, final_t, "{c}: CSV does not end at the final time");
    }
    assert!(temporaries(out).is_empty(), "temporaries left");
}

fn last_line(p: &Path) -> String {
    let f = BufReader::new(std::fs::File::open(p).unwrap());
    f.lines().map(Result::unwrap).last().unwrap_or_default()
}

fn line_count(p: &Path) -> usize {
    let mut f = BufReader::with_capacity(1 << 20, std::fs::File::open(p).unwrap());
    let mut buf = vec![0u8; 1 << 20];
    let mut n = 0;
    loop {
        let k = f.read(&mut buf).unwrap();
        if k == 0 {
            return n;
        }
        n += buf[..k].iter().filter(|&&b| b == b'\n').count();
    }
}

/// Case 1 shortened to `duration` seconds (its reference steps past the end dropped).
fn case1_short(duration: &str) -> String {
    CASE1
        .replace("duration = 250.0", &format!("duration = {duration}"))
        .replace("steps = [[20.0, 30.0], [110.0, 0.0]]", "steps = []")
        .replace("steps = [[70.0, 30.0], [180.0, 0.0]]", "steps = []")
        .replace(
            "steps = [[70.0, 40.0], [110.0, 30.0], [180.0, 0.0]]",
            "steps = []",
        )
}

/// Case 2 with only the energy controller and `duration` seconds.
fn case2_energy(duration: &str) -> String {
    CASE2
        .replace("duration = 250.0", &format!("duration = {duration}"))
        .replace("[[controllers]]\nkind = \"lqr\"\n", "")
}

// ---------------------------------------------------------------- 1. closed and full stdout

#[test]
fn stdout_closed_after_the_first_line_still_completes_the_folder() {
    let dir = temp("head");
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/paper-case1-inspection.toml");
    let out = dir.join("d");
    let mut child = quadctl()
        .arg("run")
        .arg(&file)
        .arg("--out")
        .arg(&out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    {
        let mut r = BufReader::new(child.stdout.take().unwrap());
        let mut first = String::new();
        r.read_line(&mut first).unwrap();
        assert!(first.starts_with("scenario"), "{first}");
        // The read end is closed here.
    }
    let o = wait_bounded(child, Duration::from_secs(300), "run | head -1");
    assert_eq!(o.status.code(), Some(0), "{}", show(&o));
    assert_complete(&out, &["energy", "pole-placement"], 250.0);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn stdout_to_dev_full_or_closed_with_stderr_closed_exits_with_a_documented_code() {
    let dir = temp("full");
    let file = write_scenario(&dir, "s.toml", &case1_short("5.0"));
    // stdout to /dev/full.
    let out = dir.join("a");
    let o = quadctl()
        .arg("run")
        .arg(&file)
        .arg("--out")
        .arg(&out)
        .stdout(std::fs::File::create("/dev/full").unwrap())
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", show(&o));
    assert_complete(&out, &["energy", "pole-placement"], 5.0);
    // stdout and stderr closed (not /dev/null: no descriptor at all), successful run.
    let out = dir.join("b");
    let status = Command::new("sh")
        .arg("-c")
        .arg(format!(
            "exec '{EXE}' run '{}' --out '{}' >&- 2>&-",
            file.display(),
            out.display()
        ))
        .status()
        .unwrap();
    assert_eq!(status.code(), Some(0));
    assert_complete(&out, &["energy", "pole-placement"], 5.0);
    // Both closed and a failing (bad-input) run: the error cannot be printed, the code is 2.
    let bad = write_scenario(
        &dir,
        "bad.toml",
        &case1_short("5.0").replace("mass = 1.0", "mass = -1.0"),
    );
    for redirect in [">&- 2>&-", ">/dev/full 2>/dev/full"] {
        let status = Command::new("sh")
            .arg("-c")
            .arg(format!(
                "exec '{EXE}' run '{}' --out '{}' {redirect}",
                bad.display(),
                dir.join("c").display()
            ))
            .status()
            .unwrap();
        assert_eq!(status.code(), Some(2), "{redirect}");
        assert!(!dir.join("c").exists());
        // And the help text, which clap prints itself.
        let status = Command::new("sh")
            .arg("-c")
            .arg(format!("exec '{EXE}' run --help {redirect}"))
            .status()
            .unwrap();
        assert_ne!(status.code(), Some(101), "--help {redirect} panicked");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// Mounts a tmpfs of `size` at `at`; `None` (with the reason printed) where that is not allowed.
fn tmpfs(at: &Path, size: &str) -> Option<()> {
    std::fs::create_dir_all(at).unwrap();
    match Command::new("mount")
        .args(["-t", "tmpfs", "-o", &format!("size={size}"), "tmpfs"])
        .arg(at)
        .output()
    {
        Ok(o) if o.status.success() => Some(()),
        Ok(o) => {
            println!(
                "SKIPPED (counted): cannot mount a tmpfs: {}",
                String::from_utf8_lossy(&o.stderr)
            );
            None
        }
        Err(e) => {
            println!("SKIPPED (counted): cannot run mount: {e}");
            None
        }
    }
}

fn umount(at: &Path) {
    let _ = Command::new("umount").arg(at).status();
}

#[test]
fn a_disk_filling_while_the_scenario_is_written_exits_1_and_leaves_incomplete() {
    let dir = temp("enospc1");
    let mnt = dir.join("mnt");
    if tmpfs(&mnt, "2m").is_none() {
        return;
    }
    // A short run whose resolved scenario.toml (80,000 waypoints) is larger than the disk;
    // the space estimate counts trajectories only, so this fills the disk mid-write.
    let mut wp = String::from("waypoints = [");
    for i in 0..80_000u32 {
        wp.push_str(&format!("[{:?}, 0.0, 0.0, 20.0, 0.0], ", i as f64 * 1e-5));
    }
    wp.push_str("]\n");
    let text = case1_short("1.0")
        .replace(
            "[reference.x]\ninitial = 0.0\nsteps = []\nswitch = \"at\"\n",
            "",
        )
        .replace(
            "[reference.y]\ninitial = 0.0\nsteps = []\nswitch = \"at\"\n",
            "",
        )
        .replace(
            "[reference.z]\ninitial = 20.0\nsteps = []\nswitch = \"after\"\n",
            &format!("[reference]\n{wp}"),
        );
    assert!(text.contains("waypoints"), "scenario edit failed");
    let file = write_scenario(&dir, "s.toml", &text);
    let out = mnt.join("d");
    let o = run_out(&file, &out, &[]);
    umount_after(&mnt, || {
        assert_eq!(o.status.code(), Some(1), "{}", show(&o));
        assert!(
            out.join("INCOMPLETE").exists(),
            "no INCOMPLETE after a full disk"
        );
        assert!(
            !out.join("scenario.toml").exists(),
            "a partial scenario.toml under its name"
        );
    });
    let _ = std::fs::remove_dir_all(&dir);
}

fn umount_after(mnt: &Path, f: impl FnOnce()) {
    let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(f));
    umount(mnt);
    if let Err(e) = r {
        std::panic::resume_unwind(e);
    }
}

#[test]
fn a_disk_filling_while_the_trajectory_is_written_exits_1_and_leaves_incomplete() {
    let dir = temp("enospc2");
    let mnt = dir.join("mnt");
    if tmpfs(&mnt, "24m").is_none() {
        return;
    }
    // 2e5 steps logged every 10th: about 17 MB estimated, fits; we fill the disk while the
    // CSV is being written.
    let file = write_scenario(
        &dir,
        "s.toml",
        &case2_energy("2000.0").replace("log_stride = 1", "log_stride = 10"),
    );
    let out = mnt.join("d");
    let child = quadctl()
        .arg("run")
        .arg(&file)
        .arg("--out")
        .arg(&out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    let mut filled = false;
    while start.elapsed() < Duration::from_secs(60) {
        if out.join("energy").exists() && !temporaries(&out.join("energy")).is_empty() {
            // Fill what is left.
            let mut f = std::fs::File::create(mnt.join("filler")).unwrap();
            let block = vec![0u8; 1 << 16];
            while std::io::Write::write_all(&mut f, &block).is_ok() {}
            filled = true;
            break;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    let o = wait_bounded(child, Duration::from_secs(300), "run on a full disk");
    umount_after(&mnt, || {
        if !filled || o.status.code() == Some(0) {
            println!("SKIPPED (counted): the run finished before the disk could be filled");
            return;
        }
        assert_eq!(o.status.code(), Some(1), "{}", show(&o));
        assert!(
            out.join("INCOMPLETE").exists(),
            "no INCOMPLETE after a full disk"
        );
        assert!(
            !out.join("energy/trajectory.csv").exists(),
            "a partial trajectory.csv under its final name"
        );
    });
    let _ = std::fs::remove_dir_all(&dir);
}

// ---------------------------------------------------------------- 2. concurrent runs

#[test]
fn a_second_run_into_a_folder_being_written_is_refused_with_the_holders_pid() {
    let dir = temp("lock");
    let file = write_scenario(&dir, "s.toml", &case2_energy("5000.0"));
    let out = dir.join("d");
    let first = quadctl()
        .arg("run")
        .arg(&file)
        .arg("--out")
        .arg(&out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let pid = first.id();
    let start = Instant::now();
    while !out.join("INCOMPLETE").exists() && start.elapsed() < Duration::from_secs(60) {
        std::thread::sleep(Duration::from_millis(5));
    }
    assert!(
        out.join("INCOMPLETE").exists(),
        "the first run never started writing"
    );
    let second = run_out(&file, &out, &[]);
    let first_done = wait_bounded(first, Duration::from_secs(600), "first run");
    assert!(
        !out.join("INCOMPLETE").exists() || first_done.status.code() != Some(0),
        "first run finished but left INCOMPLETE"
    );
    let err = String::from_utf8_lossy(&second.stderr);
    assert_eq!(second.status.code(), Some(2), "{}", show(&second));
    assert!(
        err.contains(&pid.to_string()),
        "holder PID {pid} not named: {err}"
    );
    assert_eq!(first_done.status.code(), Some(0), "{}", show(&first_done));
    assert_complete(&out, &["energy"], 5000.0);
    assert_eq!(line_count(&out.join("energy/trajectory.csv")), 500_002);
    let _ = std::fs::remove_dir_all(&dir);
}

fn stamped_folders(results: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(results)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// `<name>-YYYYMMDDTHHMMSSZ` followed by nothing or `-N`.
fn is_stamped(folder: &str, name: &str) -> bool {
    let Some(rest) = folder.strip_prefix(&format!("{name}-")) else {
        return false;
    };
    let b = rest.as_bytes();
    if b.len() < 16 {
        return false;
    }
    let stamp_ok = b[..8].iter().all(u8::is_ascii_digit)
        && b[8] == b'T'
        && b[9..15].iter().all(u8::is_ascii_digit)
        && b[15] == b'Z';
    let tail = &rest[16..];
    stamp_ok
        && (tail.is_empty()
            || tail
                .strip_prefix('-')
                .is_some_and(|n| !n.is_empty() && n.bytes().all(|c| c.is_ascii_digit())))
}

#[test]
fn runs_without_out_within_a_second_get_different_stamped_folders() {
    let dir = temp("noout");
    let file = write_scenario(&dir, "s.toml", &case1_short("0.05"));
    let mut outputs = Vec::new();
    for _ in 0..3 {
        let o = quadctl()
            .current_dir(&dir)
            .arg("run")
            .arg(&file)
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(0), "{}", show(&o));
        outputs.push(o);
    }
    let folders = stamped_folders(&dir.join("results"));
    assert_eq!(folders.len(), 3, "{folders:?}");
    for f in &folders {
        assert!(is_stamped(f, "paper-case1-inspection"), "{f}");
        assert_complete(
            &dir.join("results").join(f),
            &["energy", "pole-placement"],
            0.05,
        );
    }
    // Stamps are UTC: the stamp of the first is within a minute of now.
    let now = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_secs();
    let stamp = quadctl::output::folder::utc_stamp(now);
    let first = &folders[0]["paper-case1-inspection-".len()..][..16];
    assert_eq!(
        &first[..11],
        &stamp[..11],
        "not a UTC stamp of now: {first} vs {stamp}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

// ---------------------------------------------------------------- 3. leftovers

#[test]
fn a_sigkilled_run_leaves_no_temporaries_after_a_rerun() {
    let dir = temp("sigkill");
    let long = write_scenario(
        &dir,
        "long.toml",
        &case2("200000.0").replace("log_stride = 1", "log_stride = 10"),
    );
    let out = dir.join("d");
    let mut child = quadctl()
        .arg("run")
        .arg(&long)
        .arg("--out")
        .arg(&out)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let start = Instant::now();
    while start.elapsed() < Duration::from_secs(60)
        && (!out.join("energy").exists() || temporaries(&out).is_empty())
    {
        std::thread::sleep(Duration::from_millis(5));
    }
    std::thread::sleep(Duration::from_millis(200));
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    assert!(out.join("INCOMPLETE").exists(), "killed run: no INCOMPLETE");
    assert!(
        !temporaries(&out).is_empty(),
        "precondition: the killed run left a temporary"
    );
    let short = write_scenario(&dir, "short.toml", &case2_energy("1.0"));
    let o = run_out(&short, &out, &[]);
    assert_eq!(o.status.code(), Some(0), "{}", show(&o));
    assert_eq!(temporaries(&out), Vec::<PathBuf>::new());
    assert_complete(&out, &["energy"], 1.0);
    // The killed run's lqr files (listed as quadctl's) are gone; so is the folder.
    let lqr = out.join("lqr");
    assert!(!lqr.exists(), "the killed run left {}", lqr.display());
    // A second re-run replaces the first without --force.
    let o = run_out(&short, &out, &[]);
    assert_eq!(o.status.code(), Some(0), "{}", show(&o));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_users_own_incomplete_file_is_never_touched() {
    let dir = temp("userinc");
    let file = write_scenario(&dir, "s.toml", &case1_short("0.1"));
    let out = dir.join("d");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("INCOMPLETE"), b"my own notes\n").unwrap();
    std::fs::write(out.join("notes.txt"), b"other\n").unwrap();
    let o = run_out(&file, &out, &["--force"]);
    assert_eq!(o.status.code(), Some(2), "{}", show(&o));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("INCOMPLETE"),
        "{}",
        show(&o)
    );
    assert!(
        !out.join("scenario.toml").exists(),
        "wrote beside the user's files"
    );
    assert_eq!(
        std::fs::read(out.join("INCOMPLETE")).unwrap(),
        b"my own notes\n"
    );
    assert_eq!(std::fs::read(out.join("notes.txt")).unwrap(), b"other\n");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_symlinked_subfolder_is_refused_and_its_target_untouched() {
    let dir = temp("symlink");
    let file = write_scenario(&dir, "s.toml", &case1_short("0.1"));
    let out = dir.join("d");
    let o = run_out(&file, &out, &[]);
    assert_eq!(o.status.code(), Some(0), "{}", show(&o));
    let elsewhere = dir.join("elsewhere");
    std::fs::create_dir_all(&elsewhere).unwrap();
    std::fs::write(elsewhere.join("trajectory.csv"), b"precious\n").unwrap();
    std::fs::write(elsewhere.join("summary.json"), b"{}\n").unwrap();
    let before = std::fs::read(out.join("pole-placement/trajectory.csv")).unwrap();
    let toml_before = std::fs::read(out.join("scenario.toml")).unwrap();
    std::fs::remove_dir_all(out.join("energy")).unwrap();
    std::os::unix::fs::symlink(&elsewhere, out.join("energy")).unwrap();
    for force in [false, true] {
        let extra: &[&str] = if force { &["--force"] } else { &[] };
        let o = run_out(&file, &out, extra);
        assert_eq!(o.status.code(), Some(2), "force {force}: {}", show(&o));
        let mut names: Vec<_> = std::fs::read_dir(&elsewhere)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        assert_eq!(
            names,
            ["summary.json", "trajectory.csv"],
            "files appeared in the target"
        );
        assert_eq!(
            std::fs::read(elsewhere.join("trajectory.csv")).unwrap(),
            b"precious\n"
        );
        assert_eq!(
            std::fs::read(elsewhere.join("summary.json")).unwrap(),
            b"{}\n"
        );
        // Exit 2 wrote nothing: the earlier result is as it was, not marked INCOMPLETE.
        assert!(
            !out.join("INCOMPLETE").exists(),
            "force {force}: INCOMPLETE on exit 2"
        );
        assert_eq!(
            std::fs::read(out.join("pole-placement/trajectory.csv")).unwrap(),
            before
        );
        assert_eq!(
            std::fs::read(out.join("scenario.toml")).unwrap(),
            toml_before
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_planted_file_in_a_forced_folder_is_never_overwritten() {
    let dir = temp("planted");
    let file = write_scenario(&dir, "s.toml", &case1_short("0.1"));
    let out = dir.join("d");
    std::fs::create_dir_all(out.join("energy")).unwrap();
    std::fs::write(out.join("energy/trajectory.csv"), b"mine\n").unwrap();
    let o = run_out(&file, &out, &["--force"]);
    assert_eq!(o.status.code(), Some(2), "{}", show(&o));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("trajectory.csv"),
        "{}",
        show(&o)
    );
    // Exit 2 wrote nothing beside the planted file (the lock file aside).
    let mut left: Vec<_> = files_below(&out)
        .into_iter()
        .filter(|p| p != Path::new(".quadctl-lock"))
        .collect();
    left.sort();
    assert_eq!(
        left,
        [PathBuf::from("energy/trajectory.csv")],
        "written on exit 2"
    );
    assert_eq!(
        std::fs::read(out.join("energy/trajectory.csv")).unwrap(),
        b"mine\n"
    );
    // A second attempt is refused too.
    let o = run_out(&file, &out, &["--force"]);
    assert_eq!(o.status.code(), Some(2), "{}", show(&o));
    assert_eq!(
        std::fs::read(out.join("energy/trajectory.csv")).unwrap(),
        b"mine\n"
    );
    let o = run_out(&file, &out, &[]);
    assert_ne!(o.status.code(), Some(0), "{}", show(&o));
    assert_eq!(
        std::fs::read(out.join("energy/trajectory.csv")).unwrap(),
        b"mine\n"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

// ---------------------------------------------------------------- 4. names as paths

#[test]
fn scenario_names_that_look_like_paths_stay_under_results() {
    for (tag, name) in [("rel", "../../x"), ("abs", "/abs/x"), ("dots", "..")] {
        let base = temp(&format!("name-{tag}"));
        let cwd = base.join("a/b");
        std::fs::create_dir_all(&cwd).unwrap();
        let text = case1_short("0.05").replace(
            "name = \"paper-case1-inspection\"",
            &format!("name = {name:?}"),
        );
        let file = write_scenario(&base, "s.toml", &text);
        let o = quadctl()
            .current_dir(&cwd)
            .arg("run")
            .arg(&file)
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(0), "{name}: {}", show(&o));
        // Nothing outside results/: base holds a/b and s.toml only, cwd holds results only.
        let mut top: Vec<_> = files_below(&base)
            .into_iter()
            .filter(|p| !p.starts_with("a/b/results"))
            .collect();
        top.sort();
        assert_eq!(
            top,
            [PathBuf::from("s.toml")],
            "{name}: wrote outside results/"
        );
        assert!(!Path::new("/abs/x").exists(), "{name}: wrote /abs/x");
        let folders = stamped_folders(&cwd.join("results"));
        assert_eq!(folders.len(), 1, "{name}: {folders:?}");
        let f = &folders[0];
        assert!(!f.contains('/') && !f.starts_with('.'), "{name}: {f}");
        assert_complete(
            &cwd.join("results").join(f),
            &["energy", "pole-placement"],
            0.05,
        );
        let _ = std::fs::remove_dir_all(&base);
    }
}

// ---------------------------------------------------------------- 5.-9. bounded resources

#[test]
fn two_million_steps_fit_in_300_mb_of_address_space() {
    let dir = temp("mem");
    let file = write_scenario(
        &dir,
        "s.toml",
        &case2_energy("20000.0"), // dt = 0.01, log_stride = 1: 2,000,001 rows
    );
    let out = dir.join("d");
    let prlimit = Command::new("prlimit").arg("--version").output().is_ok();
    let mut cmd = if prlimit {
        let mut c = Command::new("prlimit");
        c.arg("--as=314572800").arg("--").arg(EXE);
        c
    } else {
        let mut c = Command::new("sh");
        c.arg("-c")
            .arg("ulimit -v 307200; exec \"$0\" \"$@\"")
            .arg(EXE);
        c
    };
    let o = cmd
        .env("RAYON_NUM_THREADS", "1")
        .arg("run")
        .arg(&file)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", show(&o));
    assert_eq!(line_count(&out.join("energy/trajectory.csv")), 2_000_002);
    assert_complete(&out, &["energy"], 20000.0);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn dryden_with_a_tiny_sample_time_is_refused_without_allocating() {
    let dir = temp("dryden-tiny");
    let text = case2_energy("2.0").replace(
        "[wind]\nkind = \"gust\"\nonset = 100.0\nrise_time = 10.0\nhold_time = 40.0\nfall_time = 10.0\npeak = 4.5\ndirection = [0.0, 1.0, 0.0]\n",
        "[wind]\nkind = \"dryden\"\nsigma = [1.0, 1.0, 1.0]\nlength_scale = [200.0, 200.0, 50.0]\nairspeed = 10.0\nsample_time = 1.0000001e-8\n",
    );
    assert!(text.contains("dryden"));
    let file = write_scenario(&dir, "s.toml", &text);
    let out = dir.join("d");
    // A 1 GB address-space limit: 2e8 samples of three components would not fit.
    let o = Command::new("sh")
        .arg("-c")
        .arg("ulimit -v 1048576; exec \"$0\" \"$@\"")
        .arg(EXE)
        .env("RAYON_NUM_THREADS", "1")
        .arg("run")
        .arg(&file)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", show(&o));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("wind.sample_time"),
        "{}",
        show(&o)
    );
    assert!(!out.exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn device_files_are_refused_quickly() {
    for (dev, says) in [("/dev/zero", "larger than"), ("/dev/urandom", "")] {
        let child = quadctl()
            .args(["run", dev, "--out"])
            .arg(temp("dev").join("d"))
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let o = wait_bounded(child, Duration::from_secs(60), dev);
        assert_eq!(o.status.code(), Some(2), "{dev}: {}", show(&o));
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            err.contains(says) && (err.contains("larger than") || err.contains("UTF-8")),
            "{dev}: {err}"
        );
    }
}

#[test]
fn a_sweep_of_ten_thousand_values_is_refused_or_bounded() {
    let dir = temp("sweep");
    let values: Vec<String> = (0..10_000)
        .map(|i| format!("{}", i as f64 * 1e-3))
        .collect();
    // --duration 1 keeps an uncapped sweep quick; the cap must not depend on it.
    let child = quadctl()
        .arg("reproduce")
        .arg("--out")
        .arg(dir.join("d"))
        .arg("--duration")
        .arg("1")
        .arg("--sweep")
        .arg(values.join(","))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let o = wait_bounded(child, Duration::from_secs(300), "reproduce --sweep x10000");
    assert_ne!(o.status.code(), Some(101), "{}", show(&o));
    if o.status.code() == Some(2) {
        assert!(
            String::from_utf8_lossy(&o.stderr).contains("sweep"),
            "{}",
            show(&o)
        );
        assert!(!dir.join("d").exists(), "refused but wrote");
    } else {
        // Bounded: fewer sweep points flown than asked for.
        let m: serde_json::Value =
            serde_json::from_slice(&std::fs::read(dir.join("d/metrics.json")).unwrap()).unwrap();
        let cases = m["cases"].as_array().unwrap();
        assert!(!cases.is_empty());
        for c in cases {
            let n = c["k_e_sweep"].as_array().unwrap().len();
            assert!(n < 10_000, "all {n} sweep points flown");
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_million_waypoints_validate_and_fly() {
    // The file would be ~19 MB, above the 16 MiB scenario-file cap: through the library.
    let mut wp = String::with_capacity(40 << 20);
    wp.push_str("waypoints = [\n");
    for i in 0..1_000_000u32 {
        let t = i as f64 * 1e-5; // 10 s
        let x = (i % 7) as f64;
        wp.push_str(&format!("[{t:?}, {x:?}, 0.0, 20.0, 0.0],\n"));
    }
    wp.push_str("]\n");
    let text = case1_short("10.0")
        .replace(
            "[reference.x]\ninitial = 0.0\nsteps = []\nswitch = \"at\"\n",
            "",
        )
        .replace(
            "[reference.y]\ninitial = 0.0\nsteps = []\nswitch = \"at\"\n",
            "",
        )
        .replace(
            "[reference.z]\ninitial = 20.0\nsteps = []\nswitch = \"after\"\n",
            &format!("[reference]\n{wp}"),
        );
    let s = quadctl::scenario::Scenario::from_toml(&text).unwrap();
    let designs = s.designs();
    assert!(!designs.is_empty());
    let f = quadctl::runner::fly(&s, &designs[0]);
    assert!(f.outcome.status.is_ok(), "{:?}", f.outcome.status);
    assert_eq!(f.outcome.rows, 1001);
    // The reference at the last sample: the waypoint at or before 10 s (i = 999,999: x = 1).
    let last = f.samples.last().unwrap();
    assert_eq!(last.x_ref[0], (999_999 % 7) as f64);
    assert_eq!(last.x_ref[2], 20.0);
}

#[test]
fn the_largest_waypoint_file_under_the_size_cap_flies_through_the_cli() {
    // 750,000 waypoints in ~15 MB (a million do not fit under the 16 MiB file cap in any
    // TOML spelling; the library test above takes those).
    let dir = temp("bigwp");
    let n = 750_000u32;
    let mut wp = String::with_capacity(16 << 20);
    wp.push_str("waypoints = [\n");
    for i in 0..n {
        // i / 1e5 is the double nearest to the decimal: printed in at most 7 digits.
        wp.push_str(&format!("[{:?},{},0,20,0],\n", i as f64 / 1e5, i % 5));
    }
    wp.push_str("]\n");
    let text = case1_short("7.5")
        .replace(
            "[reference.x]\ninitial = 0.0\nsteps = []\nswitch = \"at\"\n",
            "",
        )
        .replace(
            "[reference.y]\ninitial = 0.0\nsteps = []\nswitch = \"at\"\n",
            "",
        )
        .replace(
            "[reference.z]\ninitial = 20.0\nsteps = []\nswitch = \"after\"\n",
            &format!("[reference]\n{wp}"),
        );
    assert!(text.len() < 16 << 20, "{} bytes", text.len());
    let file = write_scenario(&dir, "s.toml", &text);
    let out = dir.join("d");
    let o = run_out(&file, &out, &["--controller", "energy"]);
    assert_eq!(o.status.code(), Some(0), "{}", show(&o));
    assert_complete(&out, &["energy"], 7.5);
    // The last row's x reference: the waypoint at or before 7.5 s (i = 749,999).
    let last = last_line(&out.join("energy/trajectory.csv"));
    let x_ref: f64 = last.split(',').nth(17).unwrap().parse().unwrap();
    assert_eq!(x_ref, ((n - 1) % 5) as f64);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_range_error_at_a_far_column_renders() {
    let dir = temp("farcol");
    let mut wp = String::from("waypoints = [");
    for i in 0..3000u32 {
        wp.push_str(&format!("[{:?}, 0.0, 0.0, 20.0, 0.0], ", i as f64 * 0.001));
    }
    wp.push_str("[9999.0, 0.0, 0.0, 20.0, 0.0]]\n"); // past the end of the run
    assert!(wp.len() > 65_535);
    let text = case1_short("5.0")
        .replace(
            "[reference.x]\ninitial = 0.0\nsteps = []\nswitch = \"at\"\n",
            "",
        )
        .replace(
            "[reference.y]\ninitial = 0.0\nsteps = []\nswitch = \"at\"\n",
            "",
        )
        .replace(
            "[reference.z]\ninitial = 20.0\nsteps = []\nswitch = \"after\"\n",
            &format!("[reference]\n{wp}"),
        );
    let file = write_scenario(&dir, "s.toml", &text);
    let out = dir.join("d");
    let o = run_out(&file, &out, &[]);
    assert_eq!(o.status.code(), Some(2), "{}", show(&o));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("reference.waypoints"), "{err}");
    // The place: FILE:LINE:COL with the column of the offending row, past 65,535.
    let place = err.split("s.toml:").nth(1).expect("no FILE:LINE:COL");
    let mut it = place.split(':');
    let line: usize = it.next().unwrap().parse().unwrap();
    let column: usize = it.next().unwrap().parse().unwrap();
    assert_eq!(
        line,
        text.lines()
            .position(|l| l.starts_with("waypoints"))
            .unwrap()
            + 1
    );
    assert!(column > 65_535, "column {column}");
    // The excerpt is a window, not the whole 90 kB line.
    assert!(err.len() < 10_000, "{} bytes of diagnostics", err.len());
    assert!(!out.exists());
    let o = run(&["gains".as_ref(), "--scenario".as_ref(), file.as_os_str()]);
    assert_eq!(o.status.code(), Some(2), "{}", show(&o));
    assert!(String::from_utf8_lossy(&o.stderr).contains("reference.waypoints"));
    let _ = std::fs::remove_dir_all(&dir);
}

// ------------------------------------------- folders reused by another command, read as input

/// A study file of two short case-2 flights (energy and LQR, one grid value each).
fn tiny_study(dir: &Path) -> PathBuf {
    let scen = write_scenario(dir, "case2.toml", &case2("2.0"));
    let f = dir.join("tiny.toml");
    std::fs::write(
        &f,
        format!(
            "scenario = {:?}\n[[grid]]\nkey = \"wind.peak\"\nvalues = [1.0, 2.0]\n",
            scen.display().to_string()
        ),
    )
    .unwrap();
    f
}

fn sweep(study: &Path, out: &Path, extra: &[&str]) -> Output {
    quadctl()
        .arg("sweep")
        .arg(study)
        .arg("--out")
        .arg(out)
        .args(extra)
        .output()
        .unwrap()
}

fn marker_lines(out: &Path) -> Vec<String> {
    std::fs::read_to_string(out.join(".quadctl-output"))
        .unwrap()
        .lines()
        .skip(1)
        .map(str::to_string)
        .collect()
}

/// Every file below `dir` with its bytes (timing.json, whose wall time varies, left out).
fn snapshot(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut v: Vec<_> = files_below(dir)
        .into_iter()
        .filter(|p| !p.ends_with("timing.json"))
        .map(|p| {
            let b = std::fs::read(dir.join(&p)).unwrap();
            (p, b)
        })
        .collect();
    v.sort();
    v
}

#[test]
fn a_folder_written_by_another_command_is_refused_unless_forced_and_then_replaced_whole() {
    let d = temp("reuse");
    let scen = write_scenario(&d, "s.toml", &case1_short("2.0"));
    let study = tiny_study(&d);
    let out = d.join("out");
    let o = run_out(&scen, &out, &[]);
    assert_eq!(o.status.code(), Some(0), "{}", show(&o));
    let run_files = snapshot(&out);
    // A sweep into the run's folder: refused, naming what it holds and who wrote it.
    let o = sweep(&study, &out, &[]);
    assert_eq!(o.status.code(), Some(2), "{}", show(&o));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("`quadctl run`") && err.contains("scenario.toml") && err.contains("--force"),
        "{err}"
    );
    assert_eq!(snapshot(&out), run_files, "a refused sweep changed the run");
    // Forced, the study replaces the run whole, its journal and tables listed in the marker.
    let o = sweep(&study, &out, &["--force"]);
    assert_eq!(o.status.code(), Some(0), "{}", show(&o));
    assert!(!out.join("scenario.toml").exists() && !out.join("energy").exists());
    let listed = marker_lines(&out);
    for f in [
        ".runs.journal",
        "runs.csv",
        "runs.parquet",
        "study.json",
        "report.html",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
        assert!(listed.iter().any(|l| l == f), "{f} not in {listed:?}");
    }
    // The reverse: a run into the study's folder is refused, then with --force removes every
    // file of the study (journal and tables included).
    let study_files = snapshot(&out);
    let o = run_out(&scen, &out, &[]);
    assert_eq!(o.status.code(), Some(2), "{}", show(&o));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("`quadctl sweep`"),
        "{}",
        show(&o)
    );
    assert_eq!(snapshot(&out), study_files);
    let o = run_out(&scen, &out, &["--force"]);
    assert_eq!(o.status.code(), Some(0), "{}", show(&o));
    let mut left: Vec<String> = files_below(&out)
        .iter()
        .map(|p| p.display().to_string())
        .collect();
    left.sort();
    assert_eq!(
        left,
        [
            ".quadctl-output",
            "energy/summary.json",
            "energy/timing.json",
            "energy/trajectory.csv",
            "pole-placement/summary.json",
            "pole-placement/timing.json",
            "pole-placement/trajectory.csv",
            "scenario.toml"
        ],
        "the study's files must all be gone"
    );
}

#[test]
fn report_never_writes_into_a_folder_it_reads() {
    let d = temp("report-self");
    let scen = write_scenario(&d, "s.toml", &case1_short("2.0"));
    let out = d.join("run");
    let o = run_out(&scen, &out, &[]);
    assert_eq!(o.status.code(), Some(0), "{}", show(&o));
    let before = snapshot(&out);
    for extra in [&[][..], &["--force"][..]] {
        let o = quadctl()
            .arg("report")
            .arg(&out)
            .arg("--out")
            .arg(&out)
            .args(extra)
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(2), "{}", show(&o));
        assert!(
            String::from_utf8_lossy(&o.stderr).contains("also an input"),
            "{}",
            show(&o)
        );
        assert_eq!(snapshot(&out), before, "report {extra:?} changed its input");
    }
    // The same folder spelled another way (a trailing `/.`) is the same folder.
    let o = quadctl()
        .arg("report")
        .arg(&out)
        .arg("--out")
        .arg(out.join("."))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", show(&o));
    assert_eq!(snapshot(&out), before);
}

#[test]
fn a_users_own_runs_csv_is_never_replaced_by_a_sweep() {
    let d = temp("user-runs");
    let study = tiny_study(&d);
    let out = d.join("out");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("runs.csv"), "my,own\n1,2\n").unwrap();
    let o = sweep(&study, &out, &[]);
    assert_eq!(o.status.code(), Some(2), "{}", show(&o));
    let o = sweep(&study, &out, &["--force"]);
    assert_eq!(o.status.code(), Some(2), "{}", show(&o));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("runs.csv") && err.contains("did not write"),
        "{err}"
    );
    assert_eq!(
        std::fs::read_to_string(out.join("runs.csv")).unwrap(),
        "my,own\n1,2\n"
    );
    assert!(!out.join(".runs.journal").exists() && !out.join("INCOMPLETE").exists());
}

#[test]
fn no_lock_file_is_left_and_identical_runs_leave_identical_folders() {
    let d = temp("lockfile");
    let scen = write_scenario(&d, "s.toml", &case1_short("1.0"));
    let (a, b) = (d.join("a"), d.join("b"));
    for out in [&a, &b] {
        let o = run_out(&scen, out, &[]);
        assert_eq!(o.status.code(), Some(0), "{}", show(&o));
        assert!(!out.join(".quadctl-lock").exists(), "lock left in {out:?}");
    }
    assert_eq!(snapshot(&a), snapshot(&b));
    // A refused run (a file in the way) leaves no lock either.
    std::fs::remove_file(a.join("scenario.toml")).unwrap();
    std::fs::write(a.join("scenario.toml"), "mine").unwrap();
    let marker = std::fs::read_to_string(a.join(".quadctl-output")).unwrap();
    std::fs::write(
        a.join(".quadctl-output"),
        marker.replace("scenario.toml\n", ""),
    )
    .unwrap();
    let o = run_out(&scen, &a, &[]);
    assert_eq!(o.status.code(), Some(2), "{}", show(&o));
    assert!(
        !a.join(".quadctl-lock").exists(),
        "a refused run left its lock"
    );
    // A sweep and a refused sweep neither.
    let study = tiny_study(&d);
    let o = sweep(&study, &d.join("s"), &[]);
    assert_eq!(o.status.code(), Some(0), "{}", show(&o));
    assert!(!d.join("s").join(".quadctl-lock").exists());
}

#[test]
fn report_refuses_an_interrupted_run() {
    let d = temp("report-incomplete");
    let scen = write_scenario(&d, "s.toml", &case1_short("2.0"));
    let out = d.join("run");
    let o = run_out(&scen, &out, &[]);
    assert_eq!(o.status.code(), Some(0), "{}", show(&o));
    std::fs::write(out.join("INCOMPLETE"), "interrupted\n").unwrap();
    let o = quadctl()
        .arg("report")
        .arg(&out)
        .arg("--out")
        .arg(d.join("rep"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", show(&o));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("INCOMPLETE"),
        "{}",
        show(&o)
    );
    assert!(!d.join("rep").join("report.html").exists());
}

#[test]
fn report_reads_are_capped() {
    let d = temp("report-caps");
    let scen = write_scenario(&d, "s.toml", &case1_short("1.0"));
    for (file, what) in [
        ("scenario.toml", "scenario"),
        ("energy/summary.json", "summary"),
        ("energy/trajectory.csv", "trajectory"),
    ] {
        let out = d.join(format!("run-{what}"));
        let o = run_out(&scen, &out, &[]);
        assert_eq!(o.status.code(), Some(0), "{}", show(&o));
        std::fs::remove_file(out.join(file)).unwrap();
        std::os::unix::fs::symlink("/dev/zero", out.join(file)).unwrap();
        let child = quadctl()
            .arg("report")
            .arg(&out)
            .arg("--out")
            .arg(d.join(format!("rep-{what}")))
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let o = wait_bounded(child, Duration::from_secs(60), what);
        assert_eq!(o.status.code(), Some(2), "{what}: {}", show(&o));
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(file.rsplit('/').next().unwrap()), "{err}");
    }
}

/// Traces are in the protocol as one pattern: listed, replaced on a re-run, removed when a
/// later result does not write them; a user's file that the pattern matches is never replaced.
#[test]
fn study_traces_are_listed_as_a_pattern_and_removed_with_the_study() {
    let d = temp("traces");
    let study = tiny_study(&d);
    let out = d.join("out");
    let o = sweep(&study, &out, &["--traces"]);
    assert_eq!(o.status.code(), Some(0), "{}", show(&o));
    assert!(
        marker_lines(&out)
            .iter()
            .any(|l| l == "traces/run-*.parquet")
    );
    assert!(out.join("traces/run-0.parquet").is_file());
    // Re-run (a finished study): the same traces stay.
    let o = sweep(&study, &out, &["--traces"]);
    assert_eq!(o.status.code(), Some(0), "{}", show(&o));
    assert!(out.join("traces/run-3.parquet").is_file());
    // A run forced into the folder removes the study with its traces.
    let scen = write_scenario(&d, "s.toml", &case1_short("1.0"));
    let o = run_out(&scen, &out, &["--force"]);
    assert_eq!(o.status.code(), Some(0), "{}", show(&o));
    assert!(!out.join("traces").exists(), "{:?}", files_below(&out));
    // A user's file under a trace's name is not replaced.
    let mine = d.join("mine");
    std::fs::create_dir_all(mine.join("traces")).unwrap();
    std::fs::write(mine.join("traces/run-0.parquet"), "mine").unwrap();
    let o = sweep(&study, &mine, &["--traces", "--force"]);
    assert_ne!(o.status.code(), Some(0), "{}", show(&o));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("run-0.parquet"),
        "{}",
        show(&o)
    );
    assert_eq!(
        std::fs::read_to_string(mine.join("traces/run-0.parquet")).unwrap(),
        "mine"
    );
}
