//! Bad input, silent nonsense and smaller defects at the command line: over-long vectors,
//! errors that must name their key, values that must not be silently accepted, early ends,
//! the Lyapunov column, `gains --scenario`, `reproduce` shortening, `--set` and labels.

use crate::common::{
    CASE1, CASE2, EXE, case2, col, csv_numbers, edit, json, quadctl, run_text, show, stderr, temp,
};
use std::path::Path;
use std::process::Command;

/// Exit 2, stderr contains every one of `says`, nothing written.
fn expect_refused(tag: &str, text: &str, says: &[&str]) {
    let dir = temp(tag);
    let (o, out) = run_text(&dir, text, &[]);
    assert_eq!(o.status.code(), Some(2), "{tag}: {}", show(&o));
    let err = stderr(&o);
    for s in says {
        assert!(err.contains(s), "{tag}: stderr does not say {s:?}:\n{err}");
    }
    assert!(!out.exists(), "{tag}: written on exit 2");
    let _ = std::fs::remove_dir_all(&dir);
}

const C1_X: &str =
    "[reference.x]\ninitial = 0.0\nsteps = [[20.0, 30.0], [110.0, 0.0]]\nswitch = \"at\"\n";
const C1_Y: &str =
    "[reference.y]\ninitial = 0.0\nsteps = [[70.0, 30.0], [180.0, 0.0]]\nswitch = \"at\"\n";
const C1_Z: &str = "[reference.z]\ninitial = 20.0\nsteps = [[70.0, 40.0], [110.0, 30.0], [180.0, 0.0]]\nswitch = \"after\"\n";

/// Case 1 with its schedules replaced by a `[reference]` table holding `waypoints`.
fn with_waypoints(waypoints: &str) -> String {
    let s = edit(CASE1, C1_X, "");
    let s = edit(&s, C1_Y, "");
    edit(&s, C1_Z, &format!("[reference]\nwaypoints = {waypoints}\n"))
}

const GUST: &str = "[wind]\nkind = \"gust\"\nonset = 100.0\nrise_time = 10.0\nhold_time = 40.0\nfall_time = 10.0\npeak = 4.5\ndirection = [0.0, 1.0, 0.0]\n";

// ---------------------------------------------------------------- 11. too-long vectors

#[test]
fn too_long_vectors_are_refused_naming_the_key() {
    expect_refused(
        "pos4",
        &edit(
            CASE1,
            "position = [0.0, 0.0, 0.0]",
            "position = [1, 2, 3, 99]",
        ),
        &["initial.position"],
    );
    expect_refused(
        "vel5",
        &edit(
            CASE1,
            "velocity = [0.0, 0.0, 0.0]",
            "velocity = [0.0, 0.0, 0.0, 0.0, 0.0]",
        ),
        &["initial.velocity"],
    );
    expect_refused(
        "steps3",
        &edit(
            CASE1,
            "steps = [[20.0, 30.0], [110.0, 0.0]]",
            "steps = [[20.0, 30.0, 5.0]]",
        ),
        &["reference.x", "steps"],
    );
    expect_refused(
        "wp6",
        &with_waypoints("[[0.0, 0.0, 0.0, 20.0, 0.0, 7.0]]"),
        &["reference", "waypoints"],
    );
}

#[test]
fn a_four_entry_gust_direction_names_wind_direction() {
    expect_refused(
        "dir4",
        &edit(
            CASE2,
            "direction = [0.0, 1.0, 0.0]",
            "direction = [0.0, 1.0, 0.0, 0.0]",
        ),
        &["wind.direction"],
    );
}

// ---------------------------------------------------------------- 12. errors with a place

#[test]
fn design_and_range_errors_name_their_key() {
    let zeros = "q_diag = [5.0, 5.0, 250.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]";
    let q = "q_diag = [5.0, 5.0, 250.0, 5.0, 50.0, 50.0, 5.0, 5.0, 5.0, 5.0, 5.0, 5.0]";
    expect_refused(
        "q0",
        &edit(CASE1, q, zeros),
        &["weights.q_diag", "detectable"],
    );
    expect_refused(
        "r1e-300",
        &edit(
            CASE1,
            "r_diag = [10000.0, 20000.0, 40000.0, 20000.0]",
            "r_diag = [1e-300, 1e-300, 1e-300, 1e-300]",
        ),
        &["weights.r_diag"],
    );
    for m in ["1e-300", "1e308"] {
        expect_refused(
            &format!("mass{m}"),
            &edit(CASE1, "mass = 1.0", &format!("mass = {m}")),
            &["vehicle.mass"],
        );
    }
    expect_refused(
        "pole1e308",
        &edit(CASE1, "z = [-1.0, -2.0]", "z = [-1e308, -2.0]"),
        &["controllers[1].poles.z"],
    );
}

#[test]
fn encoding_errors_say_where_and_what() {
    let dir = temp("enc");
    // A Latin-1 byte after two-byte characters on the description line: FILE:LINE:COL counts
    // lines from 1 and the characters (not bytes) before it on its line.
    let text = CASE1.replacen("description = \"", "description = \"Ångström é ", 1);
    let line_start = text.find("description").unwrap();
    let at = line_start + "description = \"Ångström é ".len();
    let line = text[..at].matches('\n').count() + 1;
    let column = "description = \"Ångström é ".chars().count() + 1;
    assert!(line > 1 && column < at - line_start + 1);
    let mut bytes = text.into_bytes();
    bytes.insert(at, 0xFF);
    let file = dir.join("latin.toml");
    std::fs::write(&file, &bytes).unwrap();
    let o = quadctl()
        .arg("run")
        .arg(&file)
        .arg("--out")
        .arg(dir.join("o"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", show(&o));
    let where_ = format!("{}:{line}:{column}: ", file.display());
    assert!(stderr(&o).contains(&where_), "want {where_}\n{}", show(&o));
    assert!(stderr(&o).contains("0xFF"), "{}", show(&o));
    assert!(
        stderr(&o).contains(&format!("byte offset {at}")),
        "{}",
        show(&o)
    );
    // UTF-16 LE with a byte-order mark.
    let mut utf16 = vec![0xFF, 0xFE];
    for u in CASE1.encode_utf16() {
        utf16.extend_from_slice(&u.to_le_bytes());
    }
    let file = dir.join("utf16.toml");
    std::fs::write(&file, &utf16).unwrap();
    let o = quadctl()
        .arg("run")
        .arg(&file)
        .arg("--out")
        .arg(dir.join("o"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", show(&o));
    assert!(stderr(&o).contains("UTF-16"), "{}", show(&o));
    let where_ = format!("{}:1:1: ", file.display());
    assert!(stderr(&o).contains(&where_), "{}", show(&o));
    assert!(!dir.join("o").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

// ---------------------------------------------------------------- 13. silent nonsense

/// Flies case 2's energy controller to 120 s (the gust's peak is held from 110 s) with the
/// gust direction `dir`, and returns the maxima of |wind_x|, |wind_y|, |wind_z|.
fn gust_maxima(tag: &str, dir: &str) -> [f64; 3] {
    let d = temp(tag);
    let text = edit(
        &case2("120.0"),
        "direction = [0.0, 1.0, 0.0]",
        &format!("direction = {dir}"),
    );
    let (o, out) = run_text(&d, &text, &["--controller", "energy"]);
    assert_eq!(o.status.code(), Some(0), "{tag}: {}", show(&o));
    let (h, rows) = csv_numbers(&out.join("energy/trajectory.csv"));
    assert_eq!(rows.len(), 12_001);
    let m = ["wind_x", "wind_y", "wind_z"].map(|c| {
        let i = col(&h, c);
        rows.iter().map(|r| r[i].abs()).fold(0.0, f64::max)
    });
    let _ = std::fs::remove_dir_all(&d);
    m
}

#[test]
fn extreme_gust_directions_are_normalized_without_overflow() {
    let [x, y, z] = gust_maxima("dir-big", "[0.0, 1e200, 0.0]");
    assert!(
        (y - 4.5).abs() < 1e-9 && x == 0.0 && z == 0.0,
        "{x} {y} {z}"
    );
    let [x, y, z] = gust_maxima("dir-tiny", "[1e-200, 0.0, 0.0]");
    assert!(
        (x - 4.5).abs() < 1e-9 && y == 0.0 && z == 0.0,
        "{x} {y} {z}"
    );
    let [x, y, z] = gust_maxima("dir-diag", "[1e200, 1e200, 0.0]");
    let e = 4.5 / 2f64.sqrt();
    assert!(
        (x - e).abs() < 1e-9 && (y - e).abs() < 1e-9 && z == 0.0,
        "{x} {y} {z}"
    );
}

#[test]
fn durations_not_a_multiple_of_dt_are_refused() {
    expect_refused(
        "dur5000",
        &edit(CASE1, "duration = 250.0", "duration = 5000.004"),
        &["simulation.duration", "multiple"],
    );
    // Long enough that memory is not the reason (logged every 1000th step).
    let long = edit(CASE1, "duration = 250.0", "duration = 1000000.005");
    expect_refused(
        "dur1e6",
        &edit(&long, "log_stride = 1", "log_stride = 1000"),
        &["simulation.duration", "multiple"],
    );
}

/// docs/scenarios.md describes Dryden `mean` as the 3-vector the parser requires: the vector
/// flies as the steady wind (with zero sigma the wind is exactly the mean), a scalar is refused
/// naming the key.
#[test]
fn dryden_mean_is_a_vector_as_the_docs_say() {
    let docs = include_str!("../../docs/scenarios.md");
    let row = docs
        .lines()
        .find(|l| l.starts_with("| `\"dryden\"`"))
        .expect("the Dryden row of docs/scenarios.md");
    assert!(row.contains("`mean` (m/s `[x, y, z]`"), "{row}");
    let dryden = |mean: &str| {
        edit(
            &case2("2.0"),
            GUST,
            &format!(
                "[wind]\nkind = \"dryden\"\nmean = {mean}\nsigma = [0.0, 0.0, 0.0]\nlength_scale = [200.0, 200.0, 50.0]\nairspeed = 10.0\n"
            ),
        )
    };
    let dir = temp("dryden-mean");
    let (o, out) = run_text(&dir, &dryden("[2.0, -1.0, 0.5]"), &["--controller", "lqr"]);
    assert_eq!(o.status.code(), Some(0), "{}", show(&o));
    let (h, rows) = csv_numbers(&out.join("lqr/trajectory.csv"));
    for (c, m) in [("wind_x", 2.0), ("wind_y", -1.0), ("wind_z", 0.5)] {
        let i = col(&h, c);
        assert!(rows.iter().all(|r| r[i] == m), "{c} is not the mean {m}");
    }
    let _ = std::fs::remove_dir_all(&dir);
    expect_refused("dryden-mean-scalar", &dryden("2.0"), &["wind.mean"]);
}

/// Docs and figures say what they mean: no placeholder sentence in docs/model.md, and the
/// Lyapunov function (cost units, not an energy) is never labelled in joules.
#[test]
fn no_placeholder_in_the_model_docs_and_no_joules_for_v() {
    let model = include_str!("../../docs/model.md");
    for placeholder in ["will describe", "TODO", "TBD"] {
        assert!(
            !model.contains(placeholder),
            "docs/model.md: {placeholder:?}"
        );
    }
    for (file, text) in [
        (
            "src/reproduce/mod.rs",
            include_str!("../../src/reproduce/mod.rs"),
        ),
        (
            "src/report/figures.rs",
            include_str!("../../src/report/figures.rs"),
        ),
        ("src/report/mod.rs", include_str!("../../src/report/mod.rs")),
    ] {
        assert!(!text.contains("V (J)"), "{file} labels V in joules");
    }
}

#[test]
fn dryden_sampled_far_slower_than_its_time_scale_flies_with_finite_wind() {
    let dir = temp("dryden-slow");
    // L/V = 0.01 s; sampled every 10 s: the stationary discretization gives independent
    // samples of variance sigma^2, never a blow-up of e^{A h}.
    let text = edit(
        &case2("40.0"),
        GUST,
        "[wind]\nkind = \"dryden\"\nsigma = [1.0, 2.0, 0.5]\nlength_scale = [1.0, 1.0, 1.0]\nairspeed = 100.0\nsample_time = 10.0\n",
    );
    let (o, out) = run_text(&dir, &text, &["--controller", "lqr"]);
    assert_eq!(o.status.code(), Some(0), "{}", show(&o));
    let (h, rows) = csv_numbers(&out.join("lqr/trajectory.csv"));
    assert_eq!(rows.len(), 4001);
    for (c, sigma) in [("wind_x", 1.0), ("wind_y", 2.0), ("wind_z", 0.5)] {
        let i = col(&h, c);
        let max = rows.iter().map(|r| r[i].abs()).fold(0.0, f64::max);
        assert!(max.is_finite() && max > 0.0, "{c}: {max}");
        // Gaussian samples: 8 sigma is never reached in a handful of samples.
        assert!(max < 8.0 * sigma, "{c}: {max} for sigma {sigma}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_controller_failing_at_t0_has_null_metrics_and_its_status() {
    let dir = temp("fail0");
    // The energy term squares the speed: 1e200 m/s overflows at the first sample.
    let text = edit(
        &case2("1.0"),
        "velocity = [0.0, 0.0, 0.0]",
        "velocity = [1e200, 0.0, 0.0]",
    );
    let (o, out) = run_text(&dir, &text, &["--controller", "energy"]);
    assert_eq!(o.status.code(), Some(3), "{}", show(&o));
    let s = json(&out.join("energy/summary.json"));
    assert_eq!(s["status"]["kind"], "law-failed", "{s}");
    assert_eq!(s["status"]["t"], 0.0);
    assert!(
        s["metrics"].is_null(),
        "metrics of a run that never flew: {}",
        s["metrics"]
    );
    let _ = std::fs::remove_dir_all(&dir);
}

// ---------------------------------------------------------------- 14. reproduce exit 3

#[test]
fn reproduce_exits_3_when_a_sweep_point_ends_early() {
    let dir = temp("repro3");
    let out = dir.join("r");
    let o = quadctl()
        .args(["reproduce", "--sweep", "0,1e9", "--duration", "20", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(3), "{}", show(&o));
    let m = json(&out.join("metrics.json"));
    let cases = m["cases"].as_array().unwrap();
    assert_eq!(cases.len(), 2);
    for c in cases {
        let sweep = c["k_e_sweep"].as_array().unwrap();
        assert_eq!(sweep.len(), 2);
        assert_eq!(sweep[0]["k_e"], 0.0);
        assert_eq!(sweep[0]["ended_early"], false, "{c}");
        assert_eq!(sweep[1]["k_e"], 1e9);
        assert_eq!(sweep[1]["ended_early"], true, "{c}");
        assert_ne!(sweep[1]["status"], "ok");
    }
    // And with a sweep that stays stable, 0.
    let o = quadctl()
        .args(["reproduce", "--sweep", "0,3", "--duration", "20", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", show(&o));
    let _ = std::fs::remove_dir_all(&dir);
}

// ---------------------------------------------------------------- 15. stdout into head -8

#[test]
fn piping_into_head_never_panics() {
    let dir = temp("head8");
    let file = dir.join("s.toml");
    // A warning on stderr (energy damping) and a table of 20 controllers on stdout: far
    // more than 8 lines, so head closes the pipe while quadctl still prints.
    let base = case2("0.5");
    let at = base.find("[[controllers]]").unwrap();
    let mut text = base[..at].to_string();
    for i in 0..20 {
        text.push_str(&format!(
            "[[controllers]]\nkind = \"energy\"\nlabel = \"e{i}\"\nk_e = {}.0\n\n",
            i + 1
        ));
    }
    std::fs::write(&file, text).unwrap();
    for i in 0..40 {
        let out = dir.join(format!("o{i}"));
        let o = Command::new("bash")
            .arg("-c")
            .arg("\"$0\" run \"$1\" --out \"$2\" 2>&1 | head -8 > /dev/null; echo \"${PIPESTATUS[0]}\"")
            .arg(EXE)
            .arg(&file)
            .arg(&out)
            .output()
            .unwrap();
        let code = String::from_utf8_lossy(&o.stdout).trim().to_string();
        assert!(code == "0", "iteration {i}: exit {code}; {}", show(&o));
        assert!(!out.join("INCOMPLETE").exists());
        assert!(
            out.join("e19/summary.json").is_file(),
            "iteration {i}: folder incomplete"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

// ---------------------------------------------------------------- 16. early ends log up to the stop

fn assert_logged_to_the_stop(tag: &str, text: &str, controller: &str, kind: &str) {
    let dir = temp(tag);
    let (o, out) = run_text(&dir, text, &["--controller", controller]);
    assert_eq!(o.status.code(), Some(3), "{tag}: {}", show(&o));
    let s = json(&out.join(controller).join("summary.json"));
    assert_eq!(s["status"]["kind"], kind, "{tag}: {s}");
    let end = s["end_time"].as_f64().unwrap();
    assert!(end > 0.0, "{tag}: stopped at t = 0");
    let (_, rows) = csv_numbers(&out.join(controller).join("trajectory.csv"));
    assert!(rows.len() > 1, "{tag}: only the t = 0 row logged");
    let last = rows.last().unwrap();
    assert_eq!(
        last[0], end,
        "{tag}: last row at {} but end_time {end}",
        last[0]
    );
    assert!(
        last.iter().take(13).all(|v| v.is_finite()),
        "{tag}: {last:?}"
    );
    assert_eq!(s["status"]["t"].as_f64(), Some(end), "{tag}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn runs_stopped_at_the_guard_log_up_to_the_last_state() {
    let unstable = edit(
        &edit(
            CASE1,
            "x = [-0.8, -1.0, -1.2, -1.4]",
            "x = [1.0, -1.0, -1.2, -1.4]",
        ),
        "kind = \"pole-placement\"",
        "kind = \"pole-placement\"\nallow_unstable = true",
    );
    for stride in ["1", "100", "7"] {
        let text = edit(
            &unstable,
            "log_stride = 1",
            &format!("log_stride = {stride}"),
        );
        assert_logged_to_the_stop(
            &format!("pp-plus1-{stride}"),
            &text,
            "pole-placement",
            "singularity",
        );
    }
    let spin = edit(
        &case2("10.0"),
        "euler_rates = [0.0, 0.0, 0.0]",
        "euler_rates = [0.0, 40.0, 0.0]",
    );
    for stride in ["1", "100"] {
        let text = edit(&spin, "log_stride = 1", &format!("log_stride = {stride}"));
        assert_logged_to_the_stop(&format!("spin-{stride}"), &text, "lqr", "singularity");
    }
}

// ---------------------------------------------------------------- 17. the lyapunov column

/// `gains --scenario FILE --format json` parsed.
fn gains_json(file: &Path) -> serde_json::Value {
    let o = quadctl()
        .arg("gains")
        .arg("--scenario")
        .arg(file)
        .args(["--format", "json"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", show(&o));
    serde_json::from_slice(&o.stdout).unwrap()
}

#[test]
fn the_lyapunov_column_is_xbar_p_xbar_for_lqr_and_nan_for_pole_placement() {
    let dir = temp("lyap");
    let mut text = case2("20.0");
    text.push_str("\n[[controllers]]\nkind = \"pole-placement\"\n");
    let (o, out) = run_text(&dir, &text, &[]);
    assert_eq!(o.status.code(), Some(0), "{}", show(&o));
    let g = gains_json(&dir.join("scenario.toml"));
    let p: Vec<Vec<f64>> = g["P"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| {
            r.as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap())
                .collect()
        })
        .collect();
    assert_eq!(p.len(), 12);
    for c in ["energy", "lqr", "pole-placement"] {
        let (h, rows) = csv_numbers(&out.join(c).join("trajectory.csv")); // every field a float
        assert_eq!(rows.len(), 2001, "{c}");
        let l = col(&h, "lyapunov");
        match c {
            "pole-placement" => assert!(rows.iter().all(|r| r[l].is_nan()), "{c}"),
            "energy" => assert!(rows.iter().all(|r| r[l].is_finite()), "{c}"),
            _ => {
                let names = [
                    "x", "y", "z", "psi", "theta", "phi", "xd", "yd", "zd", "psid", "thetad",
                    "phid",
                ];
                let refs = names.map(|n| col(&h, &format!("{n}_ref")));
                let xs = names.map(|n| col(&h, n));
                for r in &rows {
                    let e: Vec<f64> = (0..12).map(|i| r[xs[i]] - r[refs[i]]).collect();
                    let v: f64 = (0..12)
                        .flat_map(|i| (0..12).map(move |j| (i, j)))
                        .map(|(i, j)| e[i] * p[i][j] * e[j])
                        .sum();
                    let tol = 1e-9 * v.abs().max(1e-6);
                    assert!(
                        (r[l] - v).abs() <= tol,
                        "t = {}: {} vs x̄ᵀPx̄ = {v}",
                        r[0],
                        r[l]
                    );
                }
                // Off the set-point (at (0,0,0), set-point (20,20,20)) it is positive.
                assert!(rows[0][l] > 0.0);
            }
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

// ---------------------------------------------------------------- 18. gains --scenario

/// The rows of the block after the line starting with `title`, as label -> numbers.
fn block(text: &str, title: &str) -> Vec<(String, Vec<String>)> {
    let mut lines = text.lines().skip_while(|l| !l.starts_with(title));
    assert!(lines.next().is_some(), "no {title:?} block in:\n{text}");
    lines
        .take_while(|l| !l.trim().is_empty())
        .map(|l| {
            let mut it = l.split_whitespace().map(str::to_string);
            let label = it.next().unwrap();
            (label, it.collect())
        })
        .collect()
}

fn gains_text(file: &Path) -> String {
    let o = quadctl()
        .arg("gains")
        .arg("--scenario")
        .arg(file)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", show(&o));
    String::from_utf8(o.stdout).unwrap()
}

fn num(s: &str) -> f64 {
    s.parse()
        .unwrap_or_else(|_| panic!("{s:?} is not a number"))
}

/// Closed forms of docs/model.md §4.3 for the hover chains: z̈ = u/m, ψ̈ = τψ/Izz,
/// x⁽⁴⁾ = ∓g τθ/Iyy. For poles p: the polynomial coefficients of ∏(s − p).
fn poly(poles: &[f64]) -> Vec<f64> {
    // Coefficients of s^0 .. s^(n-1) (monic).
    let mut c = vec![1.0];
    for &p in poles {
        let mut n = vec![0.0; c.len() + 1];
        for (i, &a) in c.iter().enumerate() {
            n[i + 1] += a;
            n[i] -= p * a;
        }
        c = n;
    }
    c.pop();
    c
}

#[test]
fn gains_scenario_uses_the_scenarios_poles_and_prints_small_gains() {
    let dir = temp("gains");
    let (m, ixx, iyy, izz) = (0.03, 1.4e-5, 1.4e-5, 2.2e-5);
    let cf = edit(
        &edit(
            &edit(
                &edit(CASE1, "mass = 1.0", "mass = 0.03"),
                "ixx = 1.0",
                "ixx = 1.4e-5",
            ),
            "iyy = 1.0",
            "iyy = 1.4e-5",
        ),
        "izz = 1.0",
        "izz = 2.2e-5",
    );
    let mut seen = Vec::new();
    for (tag, z, x) in [
        ("a", [-1.0, -2.0], [-0.8, -1.0, -1.2, -1.4]),
        ("b", [-2.0, -3.0], [-1.0, -1.5, -2.0, -2.5]),
    ] {
        let text = edit(
            &edit(&cf, "z = [-1.0, -2.0]", &format!("z = {z:?}")),
            "x = [-0.8, -1.0, -1.2, -1.4]",
            &format!("x = {x:?}"),
        );
        let file = dir.join(format!("{tag}.toml"));
        std::fs::write(&file, &text).unwrap();
        let out = gains_text(&file);
        assert!(
            !out.contains("disagrees"),
            "{tag}: compared to the paper:\n{out}"
        );
        let tables = &out[out.find("P12").unwrap()..];
        assert!(
            !tables.contains("0.0000"),
            "{tag}: a gain printed as 0.0000:\n{out}"
        );
        let k = block(&out, "pole-placement gain K");
        assert_eq!(k.len(), 4, "{out}");
        let row = |name: &str| k.iter().find(|(l, _)| l == name).unwrap().1.clone();
        // Columns x y z psi theta phi xd yd zd psid thetad phid.
        let (u, tpsi, tth) = (row("u"), row("tau_psi"), row("tau_theta"));
        let cz = poly(&z);
        let rel = |a: f64, b: f64| (a - b).abs() <= 2e-3 * b.abs();
        assert!(
            rel(num(&u[2]), m * cz[0]) && rel(num(&u[8]), m * cz[1]),
            "{tag} z: {u:?}"
        );
        let cpsi = poly(&[-1.0, -2.0]);
        assert!(
            rel(num(&tpsi[3]), izz * cpsi[0]) && rel(num(&tpsi[9]), izz * cpsi[1]),
            "{tag} psi: {tpsi:?}"
        );
        let cx = poly(&x);
        let g = 9.81;
        assert!(rel(num(&tth[0]).abs(), iyy * cx[0] / g), "{tag} x: {tth:?}");
        assert!(
            rel(num(&tth[6]).abs(), iyy * cx[1] / g),
            "{tag} xd: {tth:?}"
        );
        assert!(rel(num(&tth[4]).abs(), iyy * cx[2]), "{tag} theta: {tth:?}");
        assert!(
            rel(num(&tth[10]).abs(), iyy * cx[3]),
            "{tag} thetad: {tth:?}"
        );
        let _ = ixx;
        // Every printed zero is a structural zero: x gains only in tau_theta, etc.
        for (label, vals) in &k {
            assert_eq!(vals.len(), 12, "{label}");
            for v in vals {
                let f = num(v);
                assert!(f == 0.0 || f.abs() > 1e-9, "{label}: {v}");
            }
        }
        seen.push(num(&u[2]));
    }
    assert_ne!(seen[0], seen[1], "the pole sets gave the same K");
    let _ = std::fs::remove_dir_all(&dir);
}

// ---------------------------------------------------------------- 19. reproduce shortening

#[test]
fn reproduce_says_shortened_only_when_it_shortens() {
    let dir = temp("short");
    for (dur, says) in [("1000", false), ("30", true)] {
        let out = dir.join(format!("r{dur}"));
        let o = quadctl()
            .args(["reproduce", "--sweep", "3", "--duration", dur, "--out"])
            .arg(&out)
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(0), "{}", show(&o));
        let html = std::fs::read_to_string(out.join("report.html")).unwrap();
        assert_eq!(html.contains("Shortened run"), says, "--duration {dur}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

// ---------------------------------------------------------------- 20. default folder name

#[test]
fn run_without_out_writes_results_name_utc_stamp() {
    let dir = temp("stamp");
    let file = dir.join("s.toml");
    std::fs::write(&file, case2("0.1")).unwrap();
    let before = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_secs();
    let o = quadctl()
        .current_dir(&dir)
        .arg("run")
        .arg(&file)
        .output()
        .unwrap();
    let after = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_secs();
    assert_eq!(o.status.code(), Some(0), "{}", show(&o));
    let names: Vec<String> = std::fs::read_dir(dir.join("results"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names.len(), 1, "{names:?}");
    let expected: Vec<String> = (before..=after)
        .map(|t| {
            format!(
                "paper-case2-wind-gust-{}",
                quadctl::output::folder::utc_stamp(t)
            )
        })
        .collect();
    assert!(
        expected.contains(&names[0]),
        "{} not in {expected:?}",
        names[0]
    );
    // utc_stamp itself against a known date (2026-12-13 13:45:01 UTC).
    assert_eq!(
        quadctl::output::folder::utc_stamp(1_797_169_501),
        "20261213T134501Z"
    );
    assert!(String::from_utf8_lossy(&o.stdout).contains(&names[0]));
    let _ = std::fs::remove_dir_all(&dir);
}

// ---------------------------------------------------------------- 21. one message per error

#[test]
fn a_design_error_is_printed_once() {
    let q = "q_diag = [5.0, 5.0, 250.0, 5.0, 50.0, 50.0, 5.0, 5.0, 5.0, 5.0, 5.0, 5.0]";
    let zeros = "q_diag = [5.0, 5.0, 250.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]";
    let dir = temp("once");
    let (o, _) = run_text(&dir, &edit(CASE1, q, zeros), &[]);
    assert_eq!(o.status.code(), Some(2));
    let err = stderr(&o);
    assert_eq!(err.matches("not detectable").count(), 1, "{err}");
    let o = quadctl()
        .arg("gains")
        .arg("--scenario")
        .arg(dir.join("scenario.toml"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", show(&o));
    assert_eq!(
        stderr(&o).matches("not detectable").count(),
        1,
        "{}",
        show(&o)
    );
    let _ = std::fs::remove_dir_all(&dir);
}

// ---------------------------------------------------------------- 22. --set and labels

#[test]
fn set_overrides_are_written_flown_and_refused_by_name() {
    let dir = temp("set");
    let file = dir.join("case2.toml");
    std::fs::write(&file, case2("2.0")).unwrap();
    let run = |args: &[&str], out: &Path| {
        quadctl()
            .arg("run")
            .arg(&file)
            .args(args)
            .arg("--out")
            .arg(out)
            .output()
            .unwrap()
    };
    // k_e = 30 lands in scenario.toml and changes the flight.
    let d = dir.join("D");
    let o = run(&["--set", "controllers[0].k_e=30"], &d);
    assert_eq!(o.status.code(), Some(0), "{}", show(&o));
    let resolved: toml::Table =
        toml::from_str(&std::fs::read_to_string(d.join("scenario.toml")).unwrap()).unwrap();
    let k_e = &resolved["controllers"].as_array().unwrap()[0]["k_e"];
    assert_eq!(
        k_e.as_float().or(k_e.as_integer().map(|i| i as f64)),
        Some(30.0)
    );
    let d3 = dir.join("D3");
    assert_eq!(run(&[], &d3).status.code(), Some(0));
    assert_ne!(
        std::fs::read(d.join("energy/trajectory.csv")).unwrap(),
        std::fs::read(d3.join("energy/trajectory.csv")).unwrap(),
        "k_e = 30 flew like k_e = 3"
    );
    // A negative k_e: exit 2, the message starts with the --set, nothing written.
    let bad = dir.join("bad");
    let o = run(&["--set", "controllers[0].k_e=-1"], &bad);
    assert_eq!(o.status.code(), Some(2), "{}", show(&o));
    assert!(
        stderr(&o).starts_with("error: --set controllers[0].k_e=-1"),
        "{}",
        show(&o)
    );
    assert!(!bad.exists());
    // An unknown key under wind.
    let o = run(&["--set", "wind.nonsense=1"], &bad);
    assert_eq!(o.status.code(), Some(2), "{}", show(&o));
    assert!(
        stderr(&o).contains("wind.nonsense") && stderr(&o).contains("nonsense`"),
        "{}",
        show(&o)
    );
    assert!(!bad.exists());
    // A table the file does not have.
    let dpsi = dir.join("psi");
    let o = run(&["--set", "reference.psi.initial=1.5"], &dpsi);
    assert_eq!(o.status.code(), Some(0), "{}", show(&o));
    let (h, rows) = csv_numbers(&dpsi.join("energy/trajectory.csv"));
    let i = col(&h, "psi_ref");
    assert!(!rows.is_empty() && rows.iter().all(|r| r[i] == 1.5));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn labelled_entries_of_one_kind_each_get_a_folder_and_select_by_label() {
    let dir = temp("labels");
    let base = case2("1.0");
    let at = base.find("[[controllers]]").unwrap();
    let text = format!(
        "{}[[controllers]]\nkind = \"energy\"\nlabel = \"soft\"\nk_e = 1.0\n\n[[controllers]]\nkind = \"energy\"\nlabel = \"mid\"\nk_e = 3.0\n\n[[controllers]]\nkind = \"energy\"\nlabel = \"hard\"\nk_e = 10.0\n",
        &base[..at]
    );
    let (o, out) = run_text(&dir, &text, &[]);
    assert_eq!(o.status.code(), Some(0), "{}", show(&o));
    let mut names: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap())
        .filter(|e| e.path().is_dir())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names, ["hard", "mid", "soft"]);
    let csvs: Vec<Vec<u8>> = names
        .iter()
        .map(|n| std::fs::read(out.join(n).join("trajectory.csv")).unwrap())
        .collect();
    assert!(
        csvs[0] != csvs[1] && csvs[1] != csvs[2],
        "different k_e flew alike"
    );
    // --controller LABEL.
    let out2 = dir.join("mid");
    let o = quadctl()
        .arg("run")
        .arg(dir.join("scenario.toml"))
        .args(["--controller", "mid", "--out"])
        .arg(&out2)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", show(&o));
    let sub: Vec<String> = std::fs::read_dir(&out2)
        .unwrap()
        .map(|e| e.unwrap())
        .filter(|e| e.path().is_dir())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(sub, ["mid"]);
    assert_eq!(
        std::fs::read(out2.join("mid/trajectory.csv")).unwrap(),
        csvs[1]
    );
    let resolved = std::fs::read_to_string(out2.join("scenario.toml")).unwrap();
    assert!(resolved.contains("mid") && !resolved.contains("soft") && !resolved.contains("hard"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn every_set_error_starts_with_the_set_and_says_what_is_wrong() {
    let dir = temp("set-errors");
    let file = dir.join("case2.toml");
    std::fs::write(&file, case2("1.0")).unwrap();
    for (set, says) in [
        ("controllers[5].k_e=1", "no index 5"),
        ("vehicle.mass.x=1", "not a table"),
        ("controllers=1", "invalid type"),
        ("a..b=1", "empty key"),
        ("vehicle.mass=[1,2", "not a TOML value"),
        // Case 2 has no reference.x.steps: not "is a table".
        ("reference.x.steps[0][0]=5", "is not set"),
    ] {
        let out = dir.join("o");
        let o = quadctl()
            .arg("run")
            .arg(&file)
            .args(["--set", set, "--out"])
            .arg(&out)
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(2), "{set}: {}", show(&o));
        let err = stderr(&o);
        assert!(
            err.starts_with(&format!("error: --set {set}")),
            "{set}: {err}"
        );
        assert!(err.contains(says), "{set}: does not say {says:?}: {err}");
        assert!(!out.exists(), "{set}: written on exit 2");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
