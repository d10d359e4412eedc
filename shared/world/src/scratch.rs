#![allow(clippy::unwrap_used)]
use crate::footprint::point_segment_distance;
use crate::*;

fn render(env: &Environment, path: &str) {
    let res = 0.025;
    let n = (20.0 / res) as usize;
    let mut img = vec![[255u8, 255, 255]; n * n];
    let paint = |f: &Footprint, c: [u8; 3], img: &mut Vec<[u8; 3]>| {
        for iy in 0..n {
            for ix in 0..n {
                let p = [(ix as f64 + 0.5) * res, (iy as f64 + 0.5) * res];
                if f.contains(p) {
                    img[(n - 1 - iy) * n + ix] = c;
                }
            }
        }
    };
    // grid lines each metre
    for iy in 0..n {
        for ix in 0..n {
            if ix % 40 == 0 || iy % 40 == 0 {
                img[(n - 1 - iy) * n + ix] = [225, 225, 225];
            }
        }
    }
    for w in &env.walls {
        for f in w.segment_footprints() {
            paint(&f, [0, 0, 0], &mut img);
        }
    }
    for f in &env.furniture {
        let c = match f.kind {
            FurnitureKind::Shelf => [150, 90, 40],
            FurnitureKind::Sofa => [200, 120, 160],
            FurnitureKind::Cabinet => [120, 120, 60],
            _ => [200, 160, 90],
        };
        paint(&f.footprint(), c, &mut img);
    }
    for o in &env.objects {
        let c = if o.on.is_some() {
            [30, 60, 230]
        } else {
            [30, 170, 40]
        };
        paint(&o.footprint(), c, &mut img);
    }
    // route
    let fps = env.footprints();
    for w in env.route.windows(2) {
        let (a, b) = (w[0], w[1]);
        let len = (b[0] - a[0]).hypot(b[1] - a[1]);
        let k = (len / 0.01) as usize + 1;
        for i in 0..=k {
            let t = i as f64 / k as f64;
            let p = [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])];
            let cl = fps
                .iter()
                .map(|f| f.distance_to_point(p))
                .fold(f64::INFINITY, f64::min);
            let c = if cl < 0.45 {
                [255, 0, 255]
            } else {
                [230, 0, 0]
            };
            let ix = (p[0] / res) as usize;
            let iy = (p[1] / res) as usize;
            for dx in 0..2 {
                for dy in 0..2 {
                    let (x, y) = (ix + dx, iy + dy);
                    if x < n && y < n {
                        img[(n - 1 - y) * n + x] = c;
                    }
                }
            }
        }
    }
    for (k, p) in env.route.iter().enumerate() {
        let ix = (p[0] / res) as i64;
        let iy = (p[1] / res) as i64;
        for dx in -3..=3 {
            for dy in -3..=3 {
                let (x, y) = (ix + dx, iy + dy);
                if x >= 0 && y >= 0 && (x as usize) < n && (y as usize) < n {
                    img[(n - 1 - y as usize) * n + x as usize] =
                        if k == 0 { [0, 200, 200] } else { [120, 0, 0] };
                }
            }
        }
    }
    let s = env.robot_start;
    let ix = (s.x / res) as i64;
    let iy = (s.y / res) as i64;
    for dx in -6..=6i64 {
        for dy in -6..=6i64 {
            if dx * dx + dy * dy <= 36 {
                let (x, y) = (ix + dx, iy + dy);
                img[(n - 1 - y as usize) * n + x as usize] = [255, 140, 0];
            }
        }
    }
    let mut out = format!("P6\n{n} {n}\n255\n").into_bytes();
    for p in img {
        out.extend_from_slice(&p);
    }
    std::fs::write(path, out).unwrap();
}

#[test]
fn scratch_report() {
    for name in ["A", "B", "C", "D"] {
        let (file, src) = Environment::builtin_source(name).unwrap();
        let env = match Environment::from_toml_str(src, file) {
            Ok(e) => e,
            Err(e) => {
                println!("{name}: ERROR {e}");
                continue;
            }
        };
        render(&env, &format!("/tmp/env_{}.ppm", name.to_lowercase()));
        let fps = env.footprints();
        let grid = GroundTruthGrid::rasterize(&env, 0.05, 0.3);
        let classes: std::collections::BTreeSet<_> =
            env.objects.iter().map(|o| o.class_id).collect();
        println!(
            "{name}: {} objects, {} classes, route {:.1} m ({:.0} s), free {:.1} m2, start clearance {:.2}",
            env.objects.len(),
            classes.len(),
            env.route_length_m(),
            env.route_length_m() / 0.4,
            grid.free_area_m2(),
            env.clearance([env.robot_start.x, env.robot_start.y])
        );
        for (i, w) in env.route.windows(2).enumerate() {
            let cl = fps
                .iter()
                .map(|f| f.distance_to_segment(w[0], w[1]))
                .fold(f64::INFINITY, f64::min);
            if cl < 0.45 {
                println!(
                    "  leg {}->{} {:?}->{:?} clearance {:.3}",
                    i + 1,
                    i + 2,
                    w[0],
                    w[1],
                    cl
                );
            }
        }
        for (i, o) in env.objects.iter().enumerate() {
            let d = env
                .route
                .windows(2)
                .map(|w| point_segment_distance(o.center, w[0], w[1]))
                .fold(f64::INFINITY, f64::min);
            if d > 2.5 {
                println!(
                    "  object {} {} at {:?} is {:.2} m from route",
                    i + 1,
                    o.class_name().unwrap(),
                    o.center,
                    d
                );
            }
        }
        // far reachable cells
        let mut worst = 0.0f64;
        let mut wp = [0.0, 0.0];
        for iy in 0..grid.height {
            for ix in 0..grid.width {
                if grid.reachable[grid.cell_index(ix, iy)] {
                    let p = grid.cell_center(ix, iy);
                    let d = env
                        .route
                        .windows(2)
                        .map(|w| point_segment_distance(p, w[0], w[1]))
                        .fold(f64::INFINITY, f64::min);
                    if d > worst {
                        worst = d;
                        wp = p;
                    }
                }
            }
        }
        println!(
            "  farthest reachable cell from route: {:.2} m at {:?}",
            worst, wp
        );
    }
}
