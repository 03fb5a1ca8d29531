//! Writes the Riccati benchmark problems with quadctl's solutions and timings to a JSON file,
//! for `scripts/bench_scipy.py` to time `scipy.linalg.solve_continuous_are` on the same
//! matrices and compare residuals:
//!
//! ```text
//! cargo run --release --example care_problems -- care_problems.json
//! ```
//!
//! The problems: `quadctl::bench::care_problem(n, CARE_SEED)` for every n of `CARE_SIZES`,
//! the paper's 12×4 hover problem, and the CAREX examples of `tests/physics/riccati.rs`.

use nalgebra::{DMatrix, DVector};
use quadctl::bench::{CARE_SEED, CARE_SIZES, care_problem, hover_problem, time_care};
use quadctl::linalg::riccati::care;
use serde_json::{Value, json};

fn rows(m: &DMatrix<f64>) -> Value {
    json!(
        (0..m.nrows())
            .map(|i| (0..m.ncols()).map(|j| m[(i, j)]).collect::<Vec<f64>>())
            .collect::<Vec<_>>()
    )
}

fn dm(r: usize, c: usize, v: &[f64]) -> DMatrix<f64> {
    DMatrix::from_row_slice(r, c, v)
}

type Problem = (
    String,
    DMatrix<f64>,
    DMatrix<f64>,
    DMatrix<f64>,
    DMatrix<f64>,
);

fn carex() -> Vec<Problem> {
    let mut v: Vec<Problem> = Vec::new();
    let one = dm(1, 1, &[1.0]);
    v.push((
        "CAREX 1".into(),
        dm(2, 2, &[0.0, 1.0, 0.0, 0.0]),
        dm(2, 1, &[0.0, 1.0]),
        dm(2, 2, &[1.0, 0.0, 0.0, 2.0]),
        one.clone(),
    ));
    v.push((
        "CAREX 2".into(),
        dm(2, 2, &[4.0, 3.0, -4.5, -3.5]),
        dm(2, 1, &[1.0, -1.0]),
        dm(2, 2, &[9.0, 6.0, 6.0, 4.0]),
        one.clone(),
    ));
    for d in [1e-2, 1e-4] {
        v.push((
            format!("CAREX 7, d = {d:e}"),
            dm(2, 2, &[1.0, 0.0, 0.0, -2.0]),
            dm(2, 1, &[d, 0.0]),
            dm(2, 2, &[1.0, 1.0, 1.0, 1.0]),
            one.clone(),
        ));
    }
    for d in [1e2, 1e4] {
        v.push((
            format!("CAREX 9, d = {d:e}"),
            dm(2, 2, &[0.0, d, 0.0, 0.0]),
            dm(2, 1, &[0.0, 1.0]),
            DMatrix::identity(2, 2),
            one.clone(),
        ));
    }
    for d in [1e-2, 1e-4] {
        v.push((
            format!("CAREX 10, d = {d:e}"),
            dm(2, 2, &[d + 1.0, 1.0, 1.0, d + 1.0]),
            DMatrix::identity(2, 2),
            DMatrix::identity(2, 2) * (d * d),
            DMatrix::identity(2, 2),
        ));
    }
    for d in [10.0, 100.0] {
        let c = DMatrix::identity(3, 3) - DMatrix::from_element(3, 3, 2.0 / 3.0);
        let a = &c * DMatrix::from_diagonal(&DVector::from_row_slice(&[1.0, 2.0, 3.0])) * &c * d;
        let q = &c * DMatrix::from_diagonal(&DVector::from_row_slice(&[1.0 / d, 1.0, d])) * &c;
        let q = (&q + q.transpose()) * 0.5;
        v.push((
            format!("CAREX 12, d = {d:e}"),
            a,
            DMatrix::identity(3, 3),
            q,
            DMatrix::identity(3, 3) * d,
        ));
    }
    let n = 12;
    let mut a = DMatrix::zeros(n, n);
    for i in 0..n {
        a[(i, i)] = -2.0;
        a[(i, (i + 1) % n)] = 1.0;
        a[((i + 1) % n, i)] = 1.0;
    }
    v.push((
        "CAREX 16, n = 12".into(),
        a,
        DMatrix::identity(n, n),
        DMatrix::identity(n, n),
        DMatrix::identity(n, n),
    ));
    v
}

fn entry(
    name: &str,
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Value {
    let x = care(a, b, q, r).map(|x| rows(&x)).unwrap_or(Value::Null);
    let us = time_care(a, b, q, r, 0.3);
    json!({
        "name": name, "n": a.nrows(), "m": b.ncols(),
        "a": rows(a), "b": rows(b), "q": rows(q), "r": rows(r),
        "x": x, "quadctl_us": us,
    })
}

fn main() {
    let Some(path) = std::env::args().nth(1) else {
        eprintln!("usage: care_problems OUT.json");
        std::process::exit(2);
    };
    let mut random = Vec::new();
    for &n in &CARE_SIZES {
        let (a, b, q, r) = care_problem(n, CARE_SEED);
        random.push(entry(&format!("random n = {n}"), &a, &b, &q, &r));
    }
    let (a, b, q, r) = hover_problem();
    let hover = entry("hover 12x4 (case 1)", &a, &b, &q, &r);
    let carex: Vec<Value> = carex()
        .iter()
        .map(|(name, a, b, q, r)| entry(name, a, b, q, r))
        .collect();
    let doc = json!({ "random": random, "hover": hover, "carex": carex });
    if let Err(e) = std::fs::write(&path, doc.to_string()) {
        eprintln!("cannot write {path}: {e}");
        std::process::exit(1);
    }
}
