//! Measures ray-casting throughput on the built-in environments: LRF-like scans (720 horizontal
//! beams at 0.3 m) and depth-camera-like frames (160 x 120 rays, 58 x 45 degrees, 1.2 m high,
//! tilted 20 degrees down), from poses along each environment's route, on one thread.
//!
//! Run with `cargo run --release -p vantage-world --example ray_throughput`.

use std::time::Instant;

use vantage_world::{Environment, World};

fn main() {
    for name in Environment::builtin_names() {
        let Some(env) = Environment::builtin(name) else {
            eprintln!("built-in environment {name} does not parse");
            std::process::exit(1);
        };
        let world = World::build(&env);
        let poses: Vec<[f64; 3]> = env
            .route
            .windows(2)
            .flat_map(|w| {
                let yaw = (w[1][1] - w[0][1]).atan2(w[1][0] - w[0][0]);
                (0..4).map(move |k| {
                    let t = f64::from(k) / 4.0;
                    [w[0][0] + t * (w[1][0] - w[0][0]), w[0][1] + t * (w[1][1] - w[0][1]), yaw]
                })
            })
            .collect();

        let mut hits = 0usize;
        let mut rays = 0usize;
        let start = Instant::now();
        for _ in 0..10 {
            for p in &poses {
                for beam in 0..720 {
                    let a = p[2] + f64::from(beam) * std::f64::consts::TAU / 720.0;
                    hits += usize::from(world.cast_ray_2d([p[0], p[1]], 0.3, a, 20.0).is_some());
                    rays += 1;
                }
            }
        }
        let lrf_rate = rays as f64 / start.elapsed().as_secs_f64();

        let (w, h) = (160usize, 120usize);
        let (fx, fy) = (58f64.to_radians() / 2.0, 45f64.to_radians() / 2.0);
        let tilt = 20f64.to_radians();
        let mut depth_rays = 0usize;
        let start = Instant::now();
        for p in &poses {
            let (sy, cy) = p[2].sin_cos();
            let (st, ct) = tilt.sin_cos();
            for v in 0..h {
                for u in 0..w {
                    // Pinhole direction in the camera frame (x forward, y left, z up).
                    let du = -((u as f64 + 0.5) / w as f64 * 2.0 - 1.0) * fx.tan();
                    let dv = -((v as f64 + 0.5) / h as f64 * 2.0 - 1.0) * fy.tan();
                    let n = (1.0 + du * du + dv * dv).sqrt();
                    let (x, y, z) = (1.0 / n, du / n, dv / n);
                    // Pitch down by `tilt`, then yaw.
                    let (x, z) = (ct * x + st * z, -st * x + ct * z);
                    let d = [cy * x - sy * y, sy * x + cy * y, z];
                    hits += usize::from(world.cast_ray([p[0], p[1], 1.2], d, 4.5).is_some());
                    depth_rays += 1;
                }
            }
        }
        let depth_rate = depth_rays as f64 / start.elapsed().as_secs_f64();
        println!(
            "{name}: {} solids; LRF rays {:.2} M/s, depth rays {:.2} M/s ({} rays, {} hits)",
            world.solids().len(),
            lrf_rate / 1e6,
            depth_rate / 1e6,
            rays + depth_rays,
            hits
        );
    }
}
