//! The road's share of full_vehicle_stack and road_30kmh outside the harness:
//! the four roads sampled on the scenario's grid. For callgrind.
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
