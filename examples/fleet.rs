//! Times the paper's case-2 flight for a fleet of vehicles in the scalar engine and in SIMD
//! lanes: `cargo run --release --example fleet -- [vehicles] [threads] [scalar|lanes|lanes1|all] [duration s]`.
fn main() {
    use quadctl::bench::{Engine, time_fleet};
    let mut args = std::env::args().skip(1);
    let vehicles: usize = args.next().and_then(|a| a.parse().ok()).unwrap_or(32);
    let threads: usize = args.next().and_then(|a| a.parse().ok()).unwrap_or(1);
    let engines = match args.next().as_deref() {
        Some("scalar") => vec![Engine::Scalar],
        Some("lanes") => vec![Engine::Lanes4],
        Some("lanes1") => vec![Engine::Lanes1],
        _ => vec![Engine::Scalar, Engine::Lanes1, Engine::Lanes4],
    };
    let duration: f64 = args.next().and_then(|a| a.parse().ok()).unwrap_or(250.0);
    use quadctl::sim::batch::{Lane4, Member};
    println!(
        "bytes: a vehicle {} (its accumulator {}), a 4-lane law {}, a 4-lane state {}",
        std::mem::size_of::<Member<'_>>(),
        std::mem::size_of::<quadctl::metrics::Accumulator>(),
        std::mem::size_of::<quadctl::control::BuiltinLaw<Lane4>>(),
        std::mem::size_of::<quadctl::sim::batch::StateL<Lane4>>(),
    );
    for label in ["energy", "lqr"] {
        for &engine in &engines {
            let sps = time_fleet(label, vehicles, duration, threads, engine);
            println!("{label:>8} {engine:?}: {:.2} M vehicle-steps/s", sps / 1e6);
        }
    }
}
