use super::*;
use vantage_world::{DEFAULT_WALL_HEIGHT_M, Environment, Object, Wall};

/// A wall along x = `x` (0.2 m thick, near face at `x - 0.1`, from y = -50 to 50), and objects.
fn world_with(wall_x: f64, objects: Vec<Object>) -> World {
    World::build(&Environment {
        name: "test".into(),
        width_m: 100.0,
        height_m: 100.0,
        robot_start: Pose2::IDENTITY,
        walls: vec![Wall {
            points: vec![[wall_x, -50.0], [wall_x, 50.0]],
            thickness_m: 0.2,
            height_m: DEFAULT_WALL_HEIGHT_M,
        }],
        furniture: vec![],
        objects,
        route: vec![],
    })
}

fn level_noiseless() -> RgbdConfig {
    RgbdConfig { tilt_down_rad: 0.0, noise: DepthNoise::NONE, ..RgbdConfig::default() }
}

/// A 0.4 m cube on the floor centred at (2, 0): its front face is the plane x = 1.8.
fn cube() -> Object {
    Object { class_id: 63, center: [2.0, 0.0], size: [0.4, 0.4, 0.4], yaw_rad: 0.0, on: None, base_z_m: 0.0 }
}

fn std_dev(xs: &[f64]) -> f64 {
    let n = xs.len() as f64;
    let mean = xs.iter().sum::<f64>() / n;
    (xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
}

#[test]
fn intrinsics_match_the_fields_of_view() {
    let c = RgbdConfig::default();
    let (fx, fy, cx, cy) = c.intrinsics();
    assert!(((80.0 / fx).atan() * 2.0 - c.hfov_rad).abs() < 1e-12);
    assert!(((60.0 / fy).atan() * 2.0 - c.vfov_rad).abs() < 1e-12);
    assert_eq!((cx, cy), (79.5, 59.5));
}

#[test]
fn a_fronto_parallel_wall_has_the_same_depth_at_the_centre_and_the_corners() {
    let world = world_with(2.1, vec![]);
    let mut cam = Rgbd::new(&level_noiseless());
    let frame = cam.render(&world, &Pose2::IDENTITY);
    assert_eq!((frame.width, frame.height, frame.depth_m.len(), frame.instance.len()), (160, 120, 19200, 19200));
    for (u, v) in [(79, 59), (80, 60), (0, 0), (159, 0), (0, 119), (159, 119)] {
        let d = frame.depth_at(u, v);
        assert!((f64::from(d) - 2.0).abs() < 1e-4, "({u}, {v}): {d}");
        assert_eq!(frame.instance_at(u, v), 0);
    }
    // Every pixel sees the wall (nothing reaches the floor within 2 m at this height).
    assert!(frame.depth_m.iter().all(|d| (f64::from(*d) - 2.0).abs() < 1e-4));
}

#[test]
fn the_camera_frame_convention_puts_left_on_the_left_and_up_at_the_top() {
    let frame = Rgbd::new(&level_noiseless()).render(&world_with(2.1, vec![]), &Pose2::IDENTITY);
    let left = frame.pixel_ray_map(0.0, 59.5);
    let top = frame.pixel_ray_map(79.5, 0.0);
    let centre = frame.pixel_ray_map(79.5, 59.5);
    assert!(left[1] > 0.4 && top[2] > 0.3, "{left:?} {top:?}");
    assert!((centre[0] - 1.0).abs() < 1e-12, "{centre:?}");
    assert_eq!(optical_to_mount(mount_to_optical([1.0, 2.0, 3.0])), [1.0, 2.0, 3.0]);
}

#[test]
fn a_box_appears_with_its_instance_id_at_the_expected_pixel_and_depth() {
    let config = RgbdConfig { noise: DepthNoise::NONE, ..RgbdConfig::default() };
    let world = world_with(4.1, vec![cube()]);
    let frame = Rgbd::new(&config).render(&world, &Pose2::IDENTITY);

    // By hand: the camera at (0, 0, 1.2) looks along f = (cos t, 0, -sin t); the centre of the
    // cube's front face, P = (1.8, 0, 0.2), has z-depth d.f and lies below the axis by
    // d.(sin t, 0, cos t) with d = P - camera.
    let t = config.tilt_down_rad;
    let d = [1.8, 0.0, 0.2 - 1.2];
    let z = d[0] * t.cos() - d[2] * t.sin();
    let down = -(d[0] * t.sin() + d[2] * t.cos());
    let (fx, fy, cx, cy) = config.intrinsics();
    let (u, v) = (cx, cy + fy * down / z);
    assert!(fx > 0.0);
    let projected = frame.project_point([1.8, 0.0, 0.2]).expect("in front of the camera");
    assert!((projected[0] - u).abs() < 1e-9 && (projected[1] - v).abs() < 1e-9 && (projected[2] - z).abs() < 1e-9);

    let (pu, pv) = (u.round() as usize, v.round() as usize);
    assert_eq!(frame.instance_at(pu, pv), 1, "({pu}, {pv})");
    // The exact depth at that pixel: its ray meets the plane x = 1.8.
    let ray = frame.pixel_ray_map(pu as f64, pv as f64);
    let len = 1.8 / ray[0];
    let axis = frame.camera_pose.rotate_vector([1.0, 0.0, 0.0]);
    let expected = len * (ray[0] * axis[0] + ray[1] * axis[1] + ray[2] * axis[2]);
    assert!((expected - z).abs() < 0.05);
    assert!((f64::from(frame.depth_at(pu, pv)) - expected).abs() < 1e-4, "{} vs {expected}", frame.depth_at(pu, pv));

    // The box is bounded in the image: a ray passing over it sees the wall (structure) at 4 m.
    let above = frame.project_point([1.8, 0.0, 0.7]).expect("in view");
    let (au, av) = (above[0].round() as usize, above[1].round() as usize);
    assert_eq!(frame.instance_at(au, av), 0);
    assert!(frame.depth_at(au, av) > 3.0);
    let n_box = frame.instance.iter().filter(|i| **i == 1).count();
    assert!(n_box > 100, "{n_box}");
}

#[test]
fn default_view_sees_table_tops_from_one_to_three_metres() {
    let frame = Rgbd::new(&RgbdConfig::default()).render(&world_with(10.0, vec![]), &Pose2::IDENTITY);
    for p in [[1.0, 0.0, 0.75], [3.0, 0.0, 0.75], [1.0, 0.0, 1.0], [3.0, 0.0, 1.0], [3.0, 1.0, 0.75]] {
        let [u, v, _] = frame.project_point(p).expect("in front");
        assert!((0.0..=159.0).contains(&u) && (0.0..=119.0).contains(&v), "{p:?} -> ({u}, {v})");
    }
}

#[test]
fn surfaces_out_of_range_give_no_depth() {
    let config = level_noiseless();
    // Rays at or above the horizon never reach the floor.
    let upper_half = |frame: &Frame| -> Vec<(f32, u16)> {
        (0..60)
            .flat_map(|v| (0..160).map(move |u| (v, u)))
            .map(|(v, u)| (frame.depth_at(u, v), frame.instance_at(u, v)))
            .collect()
    };
    let far = Rgbd::new(&config).render(&world_with(6.1, vec![]), &Pose2::IDENTITY);
    assert!(upper_half(&far).iter().all(|&(d, i)| d == NO_DEPTH && i == 0));
    let near = Rgbd::new(&config).render(&world_with(0.4, vec![]), &Pose2::IDENTITY);
    assert!(near.depth_m.iter().all(|d| *d == NO_DEPTH));
    // The floor in the lower half is in range from 2.9 m on.
    assert!(far.depth_at(80, 119) > 2.8 && far.depth_at(80, 119) < 3.0, "{}", far.depth_at(80, 119));
    assert_eq!(far.point_at(80, 10), None);
}

#[test]
fn depth_noise_grows_with_range() {
    let config = RgbdConfig { tilt_down_rad: 0.0, seed: 3, ..RgbdConfig::default() };
    let errors_at = |distance: f64| -> Vec<f64> {
        let mut cam = Rgbd::new(&config);
        let world = world_with(distance + 0.1, vec![]);
        let mut out = Vec::new();
        for _ in 0..3 {
            let frame = cam.render(&world, &Pose2::IDENTITY);
            // Rows 35 to 59 see the wall and only the wall, at 1 m and at 4 m (above them the
            // view clears the 2.5 m wall at 4 m, below it reaches the floor).
            out.extend(frame.depth_m[35 * 160..60 * 160].iter().map(|d| f64::from(*d) - distance));
        }
        out
    };
    let std_1 = std_dev(&errors_at(1.0));
    let std_4 = std_dev(&errors_at(4.0));
    let model = DepthNoise::KINECT;
    assert!(std_4 > 5.0 * std_1, "{std_1} {std_4}");
    assert!((std_1 / model.sigma_m(1.0) - 1.0).abs() < 0.1, "{std_1}");
    // At 4 m the clamp at 4.5 m barely matters (sigma 2.6 cm).
    assert!((std_4 / model.sigma_m(4.0) - 1.0).abs() < 0.1, "{std_4}");
}

#[test]
fn back_projected_points_round_trip_with_the_ray_cast() {
    let config = RgbdConfig { noise: DepthNoise::NONE, ..RgbdConfig::default() };
    let world = world_with(3.1, vec![cube()]);
    let robot = Pose2::new(0.3, -0.2, 0.1);
    let frame = Rgbd::new(&config).render(&world, &robot);
    let origin = frame.camera_pose.translation;
    let mut n_checked = 0;
    for v in (0..120).step_by(7) {
        for u in (0..160).step_by(9) {
            let Some(p) = frame.point_at(u, v) else { continue };
            let dir = frame.pixel_ray_map(u as f64, v as f64);
            let hit = world.cast_ray(origin, dir, 10.0).expect("a pixel with depth hit something");
            for k in 0..3 {
                assert!((p[k] - (origin[k] + hit.distance_m * dir[k])).abs() < 1e-3, "({u}, {v})");
            }
            let [pu, pv, _] = frame.project_point(p).expect("in front");
            assert!((pu - u as f64).abs() < 1e-6 && (pv - v as f64).abs() < 1e-6);
            n_checked += 1;
        }
    }
    assert!(n_checked > 200, "{n_checked}");
    // The bulk iterator agrees with the per-pixel one.
    let mut n_bulk = 0;
    frame.for_each_point(|u, v, p, id| {
        let q = frame.point_at(u, v).expect("valid");
        assert!((0..3).all(|k| (p[k] - q[k]).abs() < 1e-9));
        assert_eq!(id, frame.instance_at(u, v));
        n_bulk += 1;
    });
    assert_eq!(n_bulk, frame.depth_m.iter().filter(|d| **d > 0.0).count());
}

#[test]
fn frames_are_reproducible_per_seed() {
    let world = world_with(2.1, vec![cube()]);
    let config = RgbdConfig { seed: 4, ..RgbdConfig::default() };
    let a = Rgbd::new(&config).render(&world, &Pose2::IDENTITY);
    let b = Rgbd::new(&config).render(&world, &Pose2::IDENTITY);
    let c = Rgbd::new(&RgbdConfig { seed: 5, ..config }).render(&world, &Pose2::IDENTITY);
    assert_eq!(a, b);
    assert_ne!(a.depth_m, c.depth_m);
    assert_eq!(a.instance, c.instance);
}

#[test]
fn frames_do_not_depend_on_the_number_of_render_threads() {
    let world = world_with(2.5, vec![cube()]);
    let pose = Pose2::new(0.1, -0.2, 0.15);
    let render = |threads: usize| {
        let mut cam = Rgbd::new(&RgbdConfig { render_threads: threads, seed: 9, ..RgbdConfig::default() });
        // Two frames, so that the noise stream carries over between frames too.
        let _ = cam.render(&world, &pose);
        cam.render(&world, &pose)
    };
    let one = render(1);
    assert!(one.depth_m.iter().any(|d| d.is_finite() && *d > 0.0));
    for threads in [2, 3, 7] {
        let other = render(threads);
        assert_eq!(
            one.depth_m.iter().map(|d| d.to_bits()).collect::<Vec<_>>(),
            other.depth_m.iter().map(|d| d.to_bits()).collect::<Vec<_>>()
        );
        assert_eq!(one.instance, other.instance);
    }
}

#[test]
fn bad_camera_values_are_rejected_by_key() {
    type Spoil = fn(&mut RgbdConfig);
    let cases: &[(&str, Spoil)] = &[
        ("render_threads = 0", |c| c.render_threads = 0),
        ("width = 0", |c| c.width = 0),
        ("height = 0", |c| c.height = 0),
        ("hfov_rad = -1", |c| c.hfov_rad = -1.0),
        ("vfov_rad = 4", |c| c.vfov_rad = 4.0),
        ("range_min_m = -1", |c| c.range_min_m = -1.0),
        ("range_max_m = 0.2", |c| c.range_max_m = 0.2),
        ("height_m = -1", |c| c.height_m = -1.0),
        ("tilt_down_rad = 2", |c| c.tilt_down_rad = 2.0),
        ("rate_hz = 0", |c| c.rate_hz = 0.0),
        ("noise.base_m = -1", |c| c.noise.base_m = -1.0),
    ];
    RgbdConfig::default().validate().expect("the defaults are valid");
    for (expected, spoil) in cases {
        let mut c = RgbdConfig::default();
        spoil(&mut c);
        let e = c.validate().expect_err(expected).to_string();
        assert!(e.starts_with(expected), "{e} (expected {expected})");
    }
}

#[test]
fn the_camera_comes_from_the_robot_description_and_only_render_threads_is_a_key() {
    let c: RgbdConfig = toml::from_str("render_threads = 3").expect("valid");
    assert_eq!(c.render_threads, 3);
    for moved in ["width = 80", "range_max_m = 6.0", "hfov_rad = 1.0", "rate_hz = 2.0"] {
        assert!(toml::from_str::<RgbdConfig>(moved).is_err(), "{moved}");
    }
    let mut robot = vantage_robot::RobotDescription::default();
    robot.camera.range_max_m = 6.0;
    robot.camera.hfov_deg = 60.0;
    let mut c = RgbdConfig::default();
    c.apply_robot(&robot);
    assert_eq!((c.range_max_m, c.hfov_rad), (6.0, 60f64.to_radians()));
    assert_eq!(RgbdConfig::default().hfov_rad, 58f64.to_radians());
}

/// Poses across the whole of `env`, seeded: on its route, and anywhere in its bounds with any
/// heading (against and inside walls, furniture and objects too).
fn poses_across(env: &Environment, n_random: usize, seed: u64) -> Vec<Pose2> {
    use rand::{RngExt, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut poses: Vec<Pose2> = env
        .route
        .windows(2)
        .map(|w| Pose2::new(w[0][0], w[0][1], (w[1][1] - w[0][1]).atan2(w[1][0] - w[0][0])))
        .collect();
    poses.push(env.robot_start);
    for _ in 0..n_random {
        let x = rng.random_range(0.0..env.width_m);
        let y = rng.random_range(0.0..env.height_m);
        poses.push(Pose2::new(x, y, rng.random_range(-std::f64::consts::PI..std::f64::consts::PI)));
    }
    // Close up to every object and piece of furniture, facing it from 0.3 m and 1 m.
    let targets = env.objects.iter().map(|o| o.center).chain(env.furniture.iter().map(|f| f.center));
    for (k, c) in targets.enumerate() {
        let a = k as f64 * 2.4;
        for r in [0.3, 1.0] {
            poses.push(Pose2::new(c[0] - r * a.cos(), c[1] - r * a.sin(), a));
        }
    }
    poses
}

#[test]
fn binned_frames_are_bit_identical_to_per_ray_frames_in_the_built_in_environments() {
    for (name, seed) in [("A", 1u64), ("B", 2), ("C", 3), ("D", 4)] {
        let env = Environment::builtin(name).unwrap();
        let world = World::build(&env);
        // Two threads once: the split is checked by its own test.
        for render_threads in if name == "A" { 1..=2 } else { 1..=1 } {
            let config = RgbdConfig { seed, render_threads, ..RgbdConfig::default() };
            let (mut binned, mut per_ray) = (Rgbd::new(&config), Rgbd::new(&config));
            let (mut a, mut b) = (binned.render(&world, &env.robot_start), per_ray.render(&world, &env.robot_start));
            let mut n_depth = 0;
            for (i, pose) in poses_across(&env, 40, seed).iter().enumerate() {
                binned.render_with(&world, pose, &mut a, CastPath::Binned);
                per_ray.render_with(&world, pose, &mut b, CastPath::PerRay);
                let bits = |f: &Frame| f.depth_m.iter().map(|d| d.to_bits()).collect::<Vec<_>>();
                assert!(bits(&a) == bits(&b), "{name}, frame {i} at {pose:?}: the depths differ");
                assert!(a.instance == b.instance, "{name}, frame {i} at {pose:?}: the instance ids differ");
                assert_eq!(a, b);
                n_depth += a.depth_m.iter().filter(|d| **d != NO_DEPTH).count();
            }
            assert!(n_depth > 0, "{name}: no frame saw anything");
        }
    }
}

/// An object in the footprint of a table, as wide and deep and taller: rays entering both
/// through a side tie, and the tie goes the way the per-ray path resolves it.
#[test]
fn a_tie_between_an_object_and_furniture_goes_as_in_the_per_ray_path() {
    let mut env = Environment::builtin("A").unwrap();
    let t = &env.furniture[0];
    let (c, yaw, size, top) = (t.center, t.yaw_rad, t.size, t.height_m);
    env.objects.push(Object {
        class_id: 41,
        center: c,
        size: [size[0], size[1], top + 0.2],
        yaw_rad: yaw,
        on: None,
        base_z_m: 0.0,
    });
    let world = World::build(&env);
    let config = RgbdConfig { seed: 5, render_threads: 1, ..RgbdConfig::default() };
    let (mut binned, mut per_ray) = (Rgbd::new(&config), Rgbd::new(&config));
    let (mut a, mut b) = (binned.render(&world, &env.robot_start), per_ray.render(&world, &env.robot_start));
    for k in 0..8 {
        let heading = f64::from(k) * std::f64::consts::FRAC_PI_4;
        let pose = Pose2::new(c[0] - 1.5 * heading.cos(), c[1] - 1.5 * heading.sin(), heading);
        binned.render_with(&world, &pose, &mut a, CastPath::Binned);
        per_ray.render_with(&world, &pose, &mut b, CastPath::PerRay);
        assert_eq!(a, b, "at {pose:?}");
    }
}
