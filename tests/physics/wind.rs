//! Wind configuration, the gust and Dryden turbulence (`docs/model.md` §7).

use nalgebra::Vector3;
use quadctl::math::Libm;
use quadctl::wind::{
    Aero, Dryden, DrydenParams, DrydenSpec, Gust, MAX_DRYDEN_SAMPLES, Wind, WindConfig, WindField,
    unit_direction,
};
use std::f64::consts::PI;

fn table<T: serde::de::DeserializeOwned>(text: &str) -> Result<T, String> {
    toml::from_str::<T>(text).map_err(|e| e.to_string())
}

/// A table of a scenario file; an absent table is `kind = "none"` (its default).
fn scenario_table(path: &str, key: &str) -> toml::Value {
    let text = std::fs::read_to_string(path).unwrap();
    let v: toml::Table = toml::from_str(&text).unwrap();
    v.get(key)
        .cloned()
        .unwrap_or_else(|| toml::from_str::<toml::Value>("kind = \"none\"").unwrap())
}

#[test]
fn shipped_scenarios_parse_unchanged() {
    let mut n = 0;
    for entry in std::fs::read_dir("scenarios").unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            let p = path.to_str().unwrap();
            let w: WindConfig = scenario_table(p, "wind").try_into().unwrap();
            let a: Aero = scenario_table(p, "aero").try_into().unwrap();
            w.validate(200.0, 0.01).unwrap();
            a.validate().unwrap();
            n += 1;
        }
    }
    assert!(n >= 2);
    let a: Aero = scenario_table("scenarios/paper-case2-wind-gust.toml", "aero")
        .try_into()
        .unwrap();
    assert_eq!(
        a,
        Aero::Quadratic {
            rho: 1.225,
            cd_a: 0.2
        }
    );
}

/// The paper's gust: direction `d / |d|`, speed by the 1-cosine formula, written out
/// independently here (with the `libm` crate's cosine, `quadctl::math`).
fn old_gust_velocity(d: [f64; 3], t: f64) -> Vector3<f64> {
    let d = Vector3::from(d);
    let dir = d / d.norm();
    let (onset, rise, hold, fall, peak) = (100.0, 10.0, 40.0, 10.0, 4.5);
    let s = if t <= onset || t >= onset + rise + hold + fall {
        0.0
    } else if t < onset + rise {
        0.5 * peak * (1.0 - (PI * (t - onset) / rise).libm_cos())
    } else if t <= onset + rise + hold {
        peak
    } else {
        0.5 * peak * (1.0 + (PI * (t - (onset + rise + hold)) / fall).libm_cos())
    };
    dir * s
}

/// The gust of the paper's case 2 is the 1-cosine formula to the last bits: the flights take
/// the cosine from `lanes::poly_sin_cos_f64` (within 1 ulp of `libm`'s), so a speed
/// may differ by one rounding of `½ peak cos`, never more.
#[test]
fn paper_case2_gust_is_the_formula() {
    let w: WindConfig = scenario_table("scenarios/paper-case2-wind-gust.toml", "wind")
        .try_into()
        .unwrap();
    let wind = w.build(200.0, 0.01, 1).unwrap();
    let Wind::Gust(g) = &wind else {
        panic!("not a gust: {wind:?}")
    };
    assert_eq!(*g, Gust::paper());
    let d = Vector3::new(0.0, 1.0, 0.0);
    assert_eq!(g.direction, d / d.norm());
    let mut checked = 0;
    for k in 0..=20_000 {
        // Every dt = 0.01 step and the RK4 half steps.
        for t in [k as f64 * 0.01, k as f64 * 0.01 + 0.005] {
            let v = wind.velocity(t);
            let old = old_gust_velocity([0.0, 1.0, 0.0], t);
            assert!(
                (v - old).amax() <= 4.5 * f64::EPSILON,
                "t {t}: {v} against {old}"
            );
            assert_eq!(v[0], 0.0);
            assert_eq!(v[2], 0.0);
            checked += usize::from(v[1] != 0.0);
        }
    }
    assert!(checked > 10_000);
    assert_eq!(w.gust_window(), Some((100.0, 160.0)));
}

#[test]
fn gust_direction_is_normalized_robustly() {
    assert_eq!(unit_direction(&[0.0, 1e200, 0.0]), Some(Vector3::y()));
    assert_eq!(unit_direction(&[1e-200, 0.0, 0.0]), Some(Vector3::x()));
    assert_eq!(unit_direction(&[0.0, 0.0, -1e-310]), Some(-Vector3::z()));
    let d = unit_direction(&[1e300, 1e300, 0.0]).unwrap();
    assert!((d - Vector3::new(1.0, 1.0, 0.0) / 2f64.sqrt()).norm() < 1e-15);
    let d = unit_direction(&[3.0, -4.0, 0.0]).unwrap();
    assert!((d - Vector3::new(0.6, -0.8, 0.0)).norm() < 1e-15);
    assert_eq!(unit_direction(&[0.0, -0.0, 0.0]), None);
    assert_eq!(unit_direction(&[f64::NAN, 1.0, 0.0]), None);
    assert_eq!(unit_direction(&[f64::INFINITY, 1.0, 0.0]), None);

    let gust = |dir: &str| {
        table::<WindConfig>(&format!(
            "kind = 'gust'\nonset = 1.0\nrise_time = 1.0\nhold_time = 0.0\nfall_time = 1.0\n\
             peak = 2.0\ndirection = {dir}"
        ))
        .unwrap()
    };
    let Wind::Gust(g) = gust("[0.0, 1e200, 0.0]").build(5.0, 0.01, 0).unwrap() else {
        panic!()
    };
    assert_eq!(g.direction, Vector3::y());
    let Wind::Gust(g) = gust("[1e-200, 0.0, 0.0]").build(5.0, 0.01, 0).unwrap() else {
        panic!()
    };
    assert_eq!(g.direction, Vector3::x());
    let e = gust("[0.0, 0.0, 0.0]").validate(5.0, 0.01).unwrap_err();
    assert_eq!(e.key, "direction");
    assert_eq!(e.within("wind").key, "wind.direction");
    assert!(gust("[0.0, 0.0, 0.0]").build(5.0, 0.01, 0).is_err());
}

#[test]
fn serde_rejects_wrong_shapes_and_unknown_keys() {
    let ok = "kind = 'dryden'\nsigma = [1.0, 1.0, 1.0]\nlength_scale = [1.0, 1.0, 1.0]\n\
              airspeed = 20.0";
    let w: WindConfig = table(ok).unwrap();
    let WindConfig::Dryden {
        mean,
        sample_time,
        spec,
        ..
    } = w
    else {
        panic!()
    };
    assert_eq!(mean, [0.0; 3]);
    assert_eq!(sample_time, None);
    assert_eq!(spec, DrydenSpec::MilF8785c);
    let w: WindConfig = table(&format!("{ok}\nspec = 'mil-hdbk-1797'")).unwrap();
    assert!(matches!(
        w,
        WindConfig::Dryden {
            spec: DrydenSpec::MilHdbk1797,
            ..
        }
    ));
    for bad in [
        format!("{ok}\nspec = 'mil-f8785c'"),
        format!("{ok}\nsample = 1.0"),
        ok.replace("sigma = [1.0, 1.0, 1.0]", "sigma = [1.0, 1.0]"),
        ok.replace("sigma = [1.0, 1.0, 1.0]", "sigma = [1.0, 1.0, 1.0, 1.0]"),
        "kind = 'constant'\nvelocity = [1.0, 2.0]".into(),
        "kind = 'constant'\nvelocity = [1.0, 2.0, 3.0, 4.0]".into(),
        "kind = 'gust'\nonset = 1.0\nrise_time = 1.0\nhold_time = 0.0\nfall_time = 1.0\n\
         peak = 2.0\ndirection = [0.0, 1.0]"
            .into(),
        "kind = 'breeze'".into(),
        // (`kind = 'none'` with extra keys is accepted: serde does not apply
        // deny_unknown_fields to unit variants of internally tagged enums, serde-rs/serde#2123.)
    ] {
        assert!(table::<WindConfig>(&bad).is_err(), "accepted {bad}");
    }
    assert_eq!(
        table::<WindConfig>("kind = 'none'").unwrap(),
        WindConfig::None
    );
    assert_eq!(WindConfig::default(), WindConfig::None);
    let a: Aero = table("kind = 'quadratic'").unwrap();
    assert_eq!(
        a,
        Aero::Quadratic {
            rho: 1.225,
            cd_a: 0.2
        }
    );
    assert!(table::<Aero>("kind = 'quadratic'\ncd = 1.0").is_err());
    assert!(table::<Aero>("kind = 'linear'").is_err());
    let e = Aero::Linear {
        coefficient: f64::NAN,
    }
    .validate()
    .unwrap_err();
    assert_eq!(e.key, "coefficient");
    // Round trip through TOML.
    let w: WindConfig = table(&format!("{ok}\nsample_time = 0.5\nmean = [1.0, 2.0, 0.0]")).unwrap();
    let text = toml::to_string(&w).unwrap();
    assert_eq!(table::<WindConfig>(&text).unwrap(), w);
}

fn dryden_table(sigma: [f64; 3], l: [f64; 3], v: f64, h: Option<f64>, spec: &str) -> WindConfig {
    WindConfig::Dryden {
        mean: [0.0; 3],
        sigma,
        length_scale: l,
        airspeed: v,
        sample_time: h,
        spec: table::<toml::Table>(&format!("s = '{spec}'")).unwrap()["s"]
            .clone()
            .try_into()
            .unwrap(),
    }
}

#[test]
fn validate_names_keys_and_refuses_huge_tables() {
    let e = dryden_table([1.0, -1.0, 1.0], [1.0; 3], 20.0, None, "mil-f-8785c")
        .validate(10.0, 0.01)
        .unwrap_err();
    assert_eq!(e.key, "sigma[1]");
    assert_eq!(e.within("wind").key, "wind.sigma[1]");
    let e = dryden_table([1.0; 3], [1.0, 1.0, f64::NAN], 20.0, None, "mil-f-8785c")
        .validate(10.0, 0.01)
        .unwrap_err();
    assert_eq!(e.key, "length_scale[2]");
    let e = dryden_table([1.0; 3], [1.0; 3], 0.0, None, "mil-f-8785c")
        .validate(10.0, 0.01)
        .unwrap_err();
    assert_eq!(e.key, "airspeed");
    // The case that used to allocate gigabytes per controller: 2e8 samples.
    let w = dryden_table([1.0; 3], [1.0; 3], 20.0, Some(1.0000001e-8), "mil-f-8785c");
    let e = w.validate(2.0, 0.01).unwrap_err();
    assert_eq!(e.key, "sample_time");
    assert!(e.allowed.contains("2.0000e8 samples"), "{}", e.allowed);
    assert!(e.allowed.contains(&MAX_DRYDEN_SAMPLES.to_string()));
    assert!(w.build(2.0, 0.01, 1).is_err());
    // The default sample time is dt.
    let w = dryden_table([1.0; 3], [1.0; 3], 20.0, None, "mil-f-8785c");
    assert!(w.validate(2.0, 1e-8).is_err());
    let Wind::Dryden(d) = w.build(2.0, 0.001, 1).unwrap() else {
        panic!()
    };
    assert_eq!(d.sample_time(), 0.001);
    assert_eq!(d.samples().len(), 2002);
    let gust = "kind = 'gust'\nonset = 1.0\nrise_time = 1.0\nhold_time = 0.0\nfall_time = 1.0\n\
                direction = [0.0, 1.0, 0.0]\npeak = ";
    let e = table::<WindConfig>(&format!("{gust}nan"))
        .unwrap()
        .validate(5.0, 0.01)
        .unwrap_err();
    assert_eq!(e.key, "peak");
}

fn dryden(spec: DrydenSpec, sigma: [f64; 3], l: [f64; 3], v: f64, h: f64, n: usize) -> Dryden {
    let p = DrydenParams {
        mean: Vector3::zeros(),
        sigma: Vector3::from(sigma),
        length_scale: Vector3::from(l),
        airspeed: v,
        sample_time: h,
        seed: 42,
    };
    Dryden::generate(&p, spec, (n - 2) as f64 * h).unwrap()
}

fn axis(d: &Dryden, i: usize) -> Vec<f64> {
    d.samples().iter().map(|w| w[i]).collect()
}

fn rms(x: &[f64]) -> f64 {
    (x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64).sqrt()
}

/// Sample autocorrelation about the known zero mean, normalized by the known variance.
fn autocorrelation(x: &[f64], lag: usize, var: f64) -> f64 {
    let n = x.len() - lag;
    (0..n).map(|i| x[i] * x[i + lag]).sum::<f64>() / n as f64 / var
}

/// The analytic normalized autocorrelation of each published form, at lag `tau` (s), written
/// out from the spectra (the transform of each PSD), independently of the library.
fn analytic_rho(spec: DrydenSpec, axis: usize, tau: f64, l: f64, v: f64) -> f64 {
    let xi = tau * v; // spatial lag (m)
    match (spec, axis) {
        (_, 0) => (-xi / l).exp(),
        (DrydenSpec::MilF8785c, _) => (1.0 - xi / (2.0 * l)) * (-xi / l).exp(),
        (DrydenSpec::MilHdbk1797, _) => (1.0 - xi / (4.0 * l)) * (-xi / (2.0 * l)).exp(),
    }
}

const FORMS: [DrydenSpec; 2] = [DrydenSpec::MilF8785c, DrydenSpec::MilHdbk1797];

#[test]
fn dryden_rms_is_sigma_for_every_sample_time() {
    let sigma = [1.5, 1.0, 0.5];
    let mut cases = 0;
    for spec in FORMS {
        for (l, v) in [([1.0; 3], 20.0), ([200.0, 100.0, 30.0], 5.0)] {
            // Sample time over L/V from 0.01 to 1000, and the L = 1 m, V = 20 m/s, 40 s case.
            let mut hs: Vec<f64> = [0.01, 0.1, 1.0, 10.0, 1000.0]
                .iter()
                .map(|r| r * l[2] / v)
                .collect();
            if l[0] == 1.0 {
                hs.push(40.0);
            }
            for h in hs {
                let shortest = l.iter().fold(f64::INFINITY, |a, b| a.min(*b)) / v;
                let r = h / (2.0 * l.iter().fold(0.0f64, |a, b| a.max(*b)) / v);
                let n = ((40_000.0 / r) as usize).clamp(40_000, 2_000_000);
                let d = dryden(spec, sigma, l, v, h, n);
                for (i, s) in sigma.iter().enumerate() {
                    let got = rms(&axis(&d, i));
                    assert!(
                        (got / s - 1.0).abs() < 0.05,
                        "{spec:?} L {l:?} V {v} h {h} (h V/L_min {}) axis {i}: rms {got}",
                        h / shortest
                    );
                }
                cases += 1;
            }
        }
    }
    assert_eq!(cases, 2 * 11);
}

#[test]
fn dryden_autocorrelation_matches_the_named_form() {
    let (l, v) = (1.0, 20.0);
    for spec in FORMS {
        for h in [0.05 * l / v, 0.5 * l / v] {
            let d = dryden(spec, [1.0; 3], [l; 3], v, h, 1_000_000);
            let mut lags = 0;
            for i in 0..3 {
                let x = axis(&d, i);
                for tau_v_over_l in [0.5, 1.0, 2.0, 3.0] {
                    let lag = (tau_v_over_l * l / v / h).round() as usize;
                    let tau = lag as f64 * h;
                    let got = autocorrelation(&x, lag, 1.0);
                    let want = analytic_rho(spec, i, tau, l, v);
                    assert!(
                        (got - want).abs() < 0.02,
                        "{spec:?} h {h} axis {i} τV/L {tau_v_over_l}: {got} vs {want}"
                    );
                    lags += 1;
                }
            }
            assert_eq!(lags, 12);
        }
    }
    // The forms are distinguishable at the tolerance used: ρ_v(L/V) is 0.18 vs 0.45.
    let a = analytic_rho(DrydenSpec::MilF8785c, 1, l / v, l, v);
    let b = analytic_rho(DrydenSpec::MilHdbk1797, 1, l / v, l, v);
    assert!((a - b).abs() > 0.2);
}

/// The one-sided PSD `|H(jω)|²` of each form has integral `σ²` (trapezoid rule on a
/// substitution ω = tan θ / T that maps [0, ∞) to [0, π/2)).
#[test]
fn each_form_has_variance_sigma_squared() {
    let (sigma, l, v) = (1.7, 3.0, 12.0);
    let psd = |spec: DrydenSpec, axis: usize, w: f64| -> f64 {
        let t = l / v;
        match (spec, axis) {
            (_, 0) => sigma * sigma * 2.0 * l / (PI * v) / (1.0 + (t * w).powi(2)),
            (DrydenSpec::MilF8785c, _) => {
                sigma * sigma * l / (PI * v) * (1.0 + 3.0 * (t * w).powi(2))
                    / (1.0 + (t * w).powi(2)).powi(2)
            }
            (DrydenSpec::MilHdbk1797, _) => {
                sigma * sigma * 2.0 * l / (PI * v) * (1.0 + 12.0 * (t * w).powi(2))
                    / (1.0 + 4.0 * (t * w).powi(2)).powi(2)
            }
        }
    };
    let t = l / v;
    for spec in FORMS {
        for axis in 0..3 {
            let n = 200_000;
            let mut sum = 0.0;
            for k in 0..n {
                let th = (k as f64 + 0.5) / n as f64 * (PI / 2.0);
                let w = th.tan() / t;
                let dw = (PI / 2.0) / n as f64 / (t * th.cos().powi(2));
                sum += psd(spec, axis, w) * dw;
            }
            assert!(
                (sum / (sigma * sigma) - 1.0).abs() < 1e-6,
                "{spec:?} axis {axis}: {sum}"
            );
        }
    }
}

#[test]
fn longitudinal_axis_follows_the_mean_wind() {
    let p = DrydenParams {
        mean: Vector3::new(3.0, 4.0, 0.5),
        sigma: Vector3::new(2.0, 0.5, 1.0),
        length_scale: Vector3::new(2.0, 2.0, 2.0),
        airspeed: 10.0,
        sample_time: 0.05,
        seed: 3,
    };
    let d = Dryden::generate(&p, DrydenSpec::MilF8785c, 20_000.0).unwrap();
    let e_u = Vector3::new(0.6, 0.8, 0.0);
    let e_v = Vector3::new(-0.8, 0.6, 0.0);
    let proj = |e: Vector3<f64>| -> Vec<f64> { d.samples().iter().map(|w| w.dot(&e)).collect() };
    assert!((rms(&proj(e_u)) / 2.0 - 1.0).abs() < 0.05);
    assert!((rms(&proj(e_v)) / 0.5 - 1.0).abs() < 0.05);
    assert!((rms(&proj(Vector3::z())) / 1.0 - 1.0).abs() < 0.05);
    // Inertial x mixes both: σ_x² = 0.36·4 + 0.64·0.25.
    assert!((rms(&proj(Vector3::x())) / 1.6f64.sqrt() - 1.0).abs() < 0.05);
    // The longitudinal component has the first-order correlation, the lateral the second.
    let lag = (0.2 / 0.05) as usize; // τ = L/V
    let ru = autocorrelation(&proj(e_u), lag, 4.0);
    let rv = autocorrelation(&proj(e_v), lag, 0.25);
    assert!((ru - (-1f64).exp()).abs() < 0.03, "{ru}");
    assert!((rv - 0.5 * (-1f64).exp()).abs() < 0.03, "{rv}");
    // With no horizontal mean, u is along x.
    let q = DrydenParams {
        mean: Vector3::new(0.0, 0.0, 2.0),
        sigma: Vector3::new(1.0, 0.0, 0.0),
        ..p
    };
    let d = Dryden::generate(&q, DrydenSpec::MilF8785c, 100.0).unwrap();
    assert!(d.samples().iter().all(|w| w[1] == 0.0 && w[2] == 0.0));
    assert!(d.samples().iter().any(|w| w[0] != 0.0));
    assert_eq!(d.velocity(0.0) - d.samples()[0], q.mean);
}

#[test]
fn dryden_is_reproducible_shared_and_deterministic_in_time() {
    let w = dryden_table([1.0, 2.0, 3.0], [5.0; 3], 10.0, Some(0.1), "mil-hdbk-1797");
    let a = w.build(100.0, 0.01, 9).unwrap();
    let b = w.build(100.0, 0.01, 9).unwrap();
    let c = w.build(100.0, 0.01, 10).unwrap();
    let (Wind::Dryden(da), Wind::Dryden(db), Wind::Dryden(dc)) = (&a, &b, &c) else {
        panic!()
    };
    assert_eq!(da.samples(), db.samples());
    assert_ne!(da.samples(), dc.samples());
    // Cloning shares the table.
    let a2 = a.clone();
    let Wind::Dryden(da2) = &a2 else { panic!() };
    assert!(std::ptr::eq(da.samples().as_ptr(), da2.samples().as_ptr()));
    // Any order of evaluation gives the same value; linear between samples.
    let ts = [37.25, 0.0, 99.99, 3.05, 37.25, 50.0, 3.05];
    let first: Vec<_> = ts.iter().map(|t| a.velocity(*t)).collect();
    let again: Vec<_> = ts.iter().rev().map(|t| a2.velocity(*t)).collect();
    for (x, y) in first.iter().zip(again.iter().rev()) {
        assert_eq!(x, y);
    }
    let s = da.samples();
    assert!((a.velocity(3.05) - (s[30] + s[31]) * 0.5).norm() < 1e-12);
    assert!(a.velocity(1e9).iter().all(|v| v.is_finite()));
    assert_eq!(a.velocity(-1.0), a.velocity(0.0));
}

#[test]
fn extreme_sample_times_never_give_zeros() {
    for h in [1e-9, 40.0, 1e6] {
        let w = dryden_table([1.0; 3], [1.0; 3], 20.0, Some(h), "mil-f-8785c");
        let Wind::Dryden(d) = w.build(h * 1000.0, 0.01, 5).unwrap() else {
            panic!()
        };
        for i in 0..3 {
            let x = axis(&d, i);
            assert!(x.iter().all(|v| v.is_finite()));
            assert!(x.iter().any(|v| *v != 0.0), "h {h} axis {i}");
        }
    }
    // The legacy constructor gives NaN, not zeros, on bad parameters.
    let p = DrydenParams {
        mean: Vector3::zeros(),
        sigma: Vector3::new(1.0, -1.0, 1.0),
        length_scale: Vector3::repeat(1.0),
        airspeed: 20.0,
        sample_time: 0.01,
        seed: 1,
    };
    assert!(
        Dryden::new(&p, 1.0)
            .velocity(0.5)
            .iter()
            .all(|v| v.is_nan())
    );
    assert!(Dryden::generate(&p, DrydenSpec::MilF8785c, 1.0).is_err());
}

#[test]
fn low_altitude_scale_lengths() {
    use quadctl::wind::low_altitude_scale_lengths_ft;
    // At 1000 ft the 8785C horizontal scale is 1000 ft (0.177 + 0.823 = 1).
    let l = low_altitude_scale_lengths_ft(1000.0, DrydenSpec::MilF8785c);
    assert!((l[0] - 1000.0).abs() < 1e-9 && (l[1] - 1000.0).abs() < 1e-9);
    assert_eq!(l[2], 1000.0);
    // At 100 ft: 100 / 0.2593^1.2 = 100 / e^{1.2 ln 0.2593} = 505.17 ft.
    let l = low_altitude_scale_lengths_ft(100.0, DrydenSpec::MilF8785c);
    assert!((l[0] - 505.17).abs() < 0.01, "{l:?}");
    // The handbook quotes 2L_v = L_u, 2L_w = h; its filter's 2L gives the 8785C time constants.
    let h = low_altitude_scale_lengths_ft(100.0, DrydenSpec::MilHdbk1797);
    assert_eq!(h, [l[0], 0.5 * l[1], 50.0]);
    for axis in 0..3 {
        let a = DrydenSpec::MilF8785c.time_constant(axis, l[axis], 20.0);
        let b = DrydenSpec::MilHdbk1797.time_constant(axis, h[axis], 20.0);
        assert!((a - b).abs() < 1e-12 * a);
    }
}
