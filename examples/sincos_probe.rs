use nalgebra::{SimdComplexField, SimdValue};
use std::hint::black_box;
fn main() {
    type L = simba::simd::WideF64x4;
    let n = 10_000_000;
    let t = std::time::Instant::now();
    let mut acc = L::splat(0.0);
    let mut x = L::splat(0.1);
    for _ in 0..n {
        let (s, c) = black_box(x).simd_sin_cos();
        acc = acc + s + c;
        x = x + L::splat(1e-7);
    }
    black_box(acc);
    println!(
        "lane4 sincos: {:.2} ns per call (4 lanes)",
        t.elapsed().as_secs_f64() / n as f64 * 1e9
    );
    let t = std::time::Instant::now();
    let mut acc = 0.0;
    let mut x = 0.1f64;
    for _ in 0..n {
        let (s, c) = black_box(x).sin_cos();
        acc += s + c;
        x += 1e-7;
    }
    black_box(acc);
    println!(
        "f64 sincos: {:.2} ns per call",
        t.elapsed().as_secs_f64() / n as f64 * 1e9
    );
}
