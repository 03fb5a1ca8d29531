//! Times the paper's case-2 flight for a fleet of vehicles in the scalar engine and in
//! SIMD lanes: `cargo run --release --example fleet -- [vehicles] [threads]`.
fn main() {
    let mut args = std::env::args().skip(1);
    let vehicles: usize = args.next().and_then(|a| a.parse().ok()).unwrap_or(32);
    let threads: usize = args.next().and_then(|a| a.parse().ok()).unwrap_or(1);
    use quadctl::bench::{Engine, time_fleet};
    for label in ["energy", "lqr"] {
        for engine in [Engine::Scalar, Engine::Lanes4] {
            let sps = time_fleet(label, vehicles, 250.0, threads, engine);
            println!("{label:>8} {engine:?}: {:.2} M vehicle-steps/s", sps / 1e6);
        }
    }
}
