//! The road's share of full_vehicle_stack and road_30kmh outside the harness:
//! full_vehicle_stack's four roads (5 m/s, seeds 1 and 2, the rear ones
//! 0.5628 s late) sampled once per 2.5e-4 s step for 1 s, or road_30kmh's
//! road once per 1e-4 s step for 1 s. For instruction counts
//! (docs/performance.md, "Speed, round 4"):
//!
//! ```text
//! cargo build --release -p road --example fill_cost
//! valgrind --tool=callgrind --toggle-collect='*run_roads*' target/release/examples/fill_cost stack
//! ```
//!
//! `stack` or `r30`; a second argument `noreach` leaves the delays
//! undeclared (`Profile::reach`).
use road::profile::{Profile, ProfileKind, RoadParams};

#[inline(never)]
fn run_roads(profiles: &[(Profile, f64)], dt: f64, steps: usize) -> f64 {
    let mut acc = 0.0;
    for i in 0..steps {
        let t = i as f64 * dt;
        for (p, delay) in profiles {
            let s = if *delay > 0.0 && t < *delay { p.sample(0.0) } else { p.sample(t - delay) };
            acc += s.y + s.y_dot;
        }
    }
    acc
}

fn main() {
    let which = std::env::args().nth(1).unwrap_or_else(|| "stack".into());
    let iso = |speed: f64, seed: i32, patch: f64| {
        Profile::new(&RoadParams {
            kind: ProfileKind::Iso8608,
            iso_class: 3,
            speed,
            seed,
            contact_length: patch,
            ..RoadParams::default()
        })
        .unwrap()
    };
    let (profiles, dt, steps) = if which == "stack" {
        (
            vec![
                (iso(5.0, 1, 0.0), 0.0),
                (iso(5.0, 2, 0.0), 0.0),
                (iso(5.0, 1, 0.0), 0.5628),
                (iso(5.0, 2, 0.0), 0.5628),
            ],
            2.5e-4,
            4000,
        )
    } else {
        (vec![(iso(8.3333333333, 1, 0.2), 0.0)], 1e-4, 10000)
    };
    if std::env::args().nth(2).as_deref() != Some("noreach") {
        for (p, delay) in &profiles {
            p.reach(*delay);
        }
    }
    println!("{}", run_roads(&profiles, dt, steps));
}
