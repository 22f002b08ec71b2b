//! Prints the golden episode hash for a seed: `cargo run -p landing-sim --example golden -- 7`.
fn main() {
    let seed = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(7);
    println!("{}", landing_sim::golden::golden_episode_hash(seed));
}
