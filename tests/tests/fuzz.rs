//! Every reader of outside input, fed mutated real files (`vantage_tests::fuzz`): no panic, no
//! hang, no allocation out of proportion to the input, and every error names the file and a
//! line or a field. About a thousand cases per reader; `VANTAGE_FUZZ_CASES=N` runs more (see
//! the README's testing section for the long run).
#![allow(clippy::unwrap_used)]

use std::io::Write;
use std::path::{Path, PathBuf};

use vantage_tests::fuzz::{CountingAllocator, Fuzz, Rejection, Seed, contains_word, file_and_line_or_field};

#[global_allocator]
static ALLOC: CountingAllocator = CountingAllocator;

fn repository() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap().to_path_buf()
}

/// The seeds of this folder's `fuzz-seeds` (files without a real counterpart elsewhere).
fn own_seed(name: &str) -> Seed {
    Seed::file(&Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz-seeds").join(name))
}

fn environment_seeds() -> Vec<Seed> {
    let mut seeds: Vec<Seed> = vantage_world::Environment::builtin_names()
        .iter()
        .map(|name| {
            let (file, src) = vantage_world::Environment::builtin_source(name).unwrap();
            Seed::new(file, src)
        })
        .collect();
    seeds.push(Seed::file(&repository().join("tests/envs/two_rooms.toml")));
    seeds
}

/// The built-in launch files, and one that configures every process.
fn launch_seeds() -> Vec<Seed> {
    let dir = repository().join("launch");
    let mut seeds: Vec<Seed> = vantage_launch::launchfile::LaunchFile::builtin_names()
        .iter()
        .map(|name| Seed::file(&dir.join(format!("{name}.toml"))))
        .collect();
    seeds.push(own_seed("configured.toml"));
    seeds
}

/// Reads an environment and rasterises it as the launcher does right after (its evaluator's
/// ground truth at 5 cm), so that what the file's numbers size is measured too.
fn load_and_rasterise(path: &Path) -> Result<(), vantage_world::EnvError> {
    let env = vantage_world::Environment::load(path)?;
    let truth = vantage_world::GroundTruthGrid::rasterize(&env, 0.05, 0.3);
    assert!(truth.n_cells() > 0);
    Ok(())
}

#[test]
fn environment_files() {
    // The raster is sized by the file's extent, which is bounded by a documented limit rather
    // than by the file's size: two bytes a cell, at most MAX_EXTENT_M / 5 cm cells a side.
    let raster_bytes = 2 * ((vantage_world::MAX_EXTENT_M / 0.05) as usize).pow(2);
    Fuzz::new("environment file").seeds(environment_seeds()).extra_allowance(raster_bytes).run(|input| {
        let text = input.text();
        let from_text = input.judge("env.toml", vantage_world::Environment::from_toml_str(&text, "env.toml"));
        let path = input.write_file("env.toml");
        let from_file = input.judge(path.display().to_string(), load_and_rasterise(&path));
        from_text.and(from_file)
    });
}

#[test]
fn launch_files() {
    let seeds = launch_seeds();
    // An error about a configuration names its key; the validations of some processes name it
    // within their own words (`viewpoints configuration: cluster_distance_m must be ...`).
    let keys: Vec<String> = seeds.iter().flat_map(|s| toml_keys(&String::from_utf8_lossy(&s.bytes))).collect();
    Fuzz::new("launch file")
        .seeds(seeds)
        .cases(2000)
        .fields(["process", "[[process]]", "[robot]"])
        .fields(keys)
        .locator(launch_error_located)
        .run(|input| {
            let text = input.text();
            let result =
                vantage_launch::launchfile::LaunchFile::parse(&text, "pipeline.toml").and_then(|f| f.check_configs());
            input.judge("pipeline.toml", result)
        });
}

/// A launch file's error names the file and a line, or a field: one of `fields` (the tables and
/// the keys of the seeds), or it starts with the key it is about, with its table
/// (`slam.resolution_m: ...`, `robot.camera.width = 0: ...`, `lrf: unknown field ...`).
fn launch_error_located(r: &Rejection, fields: &[String]) -> Result<(), String> {
    file_and_line_or_field(r, fields).or_else(|e| {
        let body = r.message.strip_prefix(&r.origin).and_then(|b| b.strip_prefix(": ")).unwrap_or_default();
        if starts_with_key(body) { Ok(()) } else { Err(e) }
    })
}

/// Whether `text` starts with a key, dotted or not, maybe indexed (`driver.route[0][1]`),
/// followed by `: ` or ` = `.
fn starts_with_key(text: &str) -> bool {
    let key: String =
        text.chars().take_while(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '.' | '-' | '[' | ']')).collect();
    let rest = &text[key.len()..];
    !key.is_empty()
        && !key.starts_with('.')
        && !key.ends_with('.')
        && (rest.starts_with(": ") || rest.starts_with(" = "))
}

/// Valid `--set` arguments, from the README and the launcher's tests.
const SET_SEEDS: &[&str] = &[
    "viewpoints.free_area_growth_m2=50.0",
    "planner.strategy=seq",
    "navigator.unknown_is_passable = true",
    "planner.paths.snap_radius_m=0.4",
    "robot.camera.range_max_m=6",
    "robot.lrf.n_beams=360",
    "robot.camera.width=320",
    "robot.body.clearance_margin_m=0.1",
    "slam.resolution_m=0.05",
    "slam.matcher.n_levels=2",
    "rgbd.render_threads=2",
    "sim.tick_hz=20",
    "detector.th_o=0.6",
    "recorder.queue_capacity=64",
    "planner.time_limit_s=600",
];

#[test]
fn set_values() {
    let mission = vantage_launch::launchfile::LaunchFile::load("mission").unwrap();
    Fuzz::new("--set value")
        .cases(2000)
        .seeds(SET_SEEDS.iter().map(|s| Seed::new(format!("--set {s}"), *s)))
        .locator(set_error_located)
        .run(move |input| {
            let arg = input.text().into_owned();
            let mut file = mission.clone();
            let result = file.set_from_arg(&arg).and_then(|()| file.check_configs());
            input.judge(arg, result)
        });
}

/// A `--set` error names the argument, or its key (`PROCESS.KEY`) as given, or the process and
/// a part of the key within it (`viewpoints configuration: free_area_growth_m2 must be ...`,
/// `planner: unknown field \`pathz\``).
fn set_error_located(r: &Rejection, _: &[String]) -> Result<(), String> {
    let arg = r.origin.as_str();
    let key = arg.split_once('=').map_or(arg, |(k, _)| k).trim();
    let mut parts = key.split('.');
    let process = parts.next().unwrap_or_default();
    let named = |w: &str| !w.is_empty() && contains_word(&r.message, w);
    let quoted = format!("{arg:?}");
    if r.message.contains(arg)
        || r.message.contains(&quoted)
        || (!key.is_empty() && r.message.contains(key))
        || (named(process) && parts.any(named))
    {
        Ok(())
    } else {
        Err(format!("the error names neither the argument {arg:?} nor its key {key:?}"))
    }
}

/// The configuration files the launcher writes for each process of the launch seeds
/// (`OUT/config/NAME.toml`), and the robot description's.
fn config_seeds() -> Vec<Seed> {
    let mut seeds = Vec::new();
    for seed in launch_seeds() {
        let file =
            vantage_launch::launchfile::LaunchFile::parse(&String::from_utf8(seed.bytes).unwrap(), &seed.name).unwrap();
        for p in &file.processes {
            if !p.config.is_empty() {
                seeds.push(Seed::new(format!("{}:{}.toml", seed.name, p.name), toml::to_string(&p.config).unwrap()));
            }
        }
        let robot = file.robot().unwrap();
        seeds.push(Seed::new(format!("{}:robot.toml", seed.name), toml::to_string(&robot).unwrap()));
    }
    seeds
}

/// Reads a process's configuration file as its node does and validates it.
fn load_and_validate(process: &str, path: &Path) -> anyhow::Result<()> {
    use vantage_runtime::load_config;
    let robot = vantage_robot::RobotDescription::default();
    match process {
        "sim" => {
            let mut c: vantage_sim::SimConfig = load_config(path)?;
            c.apply_robot(&robot);
            c.validate()?;
        }
        "slam" => load_config::<vantage_slam::SlamConfig>(path)?.validate()?,
        "detector" => load_config::<vantage_detector::DetectorConfig>(path)?.validate()?,
        "viewpoints" => {
            let mut c: vantage_viewpoints::ViewpointConfig = load_config(path)?;
            c.apply_robot(&robot);
            c.validate()?;
        }
        "planner" => {
            let mut c: vantage_planner::PlannerConfig = load_config(path)?;
            c.apply_robot(&robot);
            c.validate()?;
        }
        "navigator" => {
            let mut c: vantage_navigator::NavigatorConfig = load_config(path)?;
            c.apply_robot(&robot);
            c.validate()?;
        }
        "driver" => load_config::<vantage_driver::DriverConfig>(path)?.validate()?,
        "recorder" => load_config::<vantage_recorder::RecorderConfig>(path)?.validate()?,
        "lrf" => {
            let mut c: vantage_lrf::LrfConfig = load_config(path)?;
            c.apply_robot(&robot);
            c.validate()?;
        }
        "rgbd" => {
            let mut c: vantage_rgbd::RgbdConfig = load_config(path)?;
            c.apply_robot(&robot);
            c.validate()?;
        }
        "robot" => load_config::<vantage_robot::RobotDescription>(path)?.validate()?,
        other => panic!("no configuration type for {other}"),
    }
    Ok(())
}

/// The keys of TOML text: the words before ` = ` and the names of tables.
fn toml_keys(text: &str) -> Vec<String> {
    let mut keys = Vec::new();
    for line in text.lines().map(str::trim) {
        if let Some((key, _)) = line.split_once('=') {
            keys.extend(key.split('.').map(|k| k.trim().to_string()));
        } else if let Some(table) = line.strip_prefix('[') {
            keys.extend(table.trim_matches(|c| c == '[' || c == ']').split('.').map(|k| k.trim().to_string()));
        }
    }
    keys.retain(|k| !k.is_empty());
    keys
}

#[test]
fn configuration_files() {
    let seeds = config_seeds();
    // A validation error knows no file: it must name a key (of any configuration seed).
    let keys: Vec<String> = seeds.iter().flat_map(|s| toml_keys(&String::from_utf8_lossy(&s.bytes))).collect();
    Fuzz::new("configuration file").cases(2000).seeds(seeds).fields(keys).locator(config_error_located).run(|input| {
        let process = input.seed().rsplit(':').next().unwrap().trim_end_matches(".toml").to_string();
        let path = input.write_file(&format!("{process}.toml"));
        input.judge(path.display().to_string(), load_and_validate(&process, &path))
    });
}

/// A configuration file's error names the file and a line; the validation's, which knows no
/// file, starts with the key as the file writes it, with its table (`robot.camera.width = 0:
/// ...`, `slam.resolution_m: ...`), or names a key of the configurations (`fields`).
fn config_error_located(r: &Rejection, fields: &[String]) -> Result<(), String> {
    file_and_line_or_field(r, fields).or_else(|e| {
        if r.message.starts_with(&r.origin) {
            Err(e)
        } else if starts_with_key(&r.message) || fields.iter().any(|f| contains_word(&r.message, f)) {
            Ok(())
        } else {
            Err(format!("the validation's error names no key of the configuration: {e}"))
        }
    })
}

/// The first lines of the Intel log: comments, parameters, odometry and the first scans.
fn carmen_slice(n_lines: usize) -> Option<Seed> {
    let path = vantage_tests::reference_data("carmen/intel-corrected.log.gz")?;
    let mut text = String::new();
    std::io::Read::read_to_string(&mut flate2::read::GzDecoder::new(std::fs::File::open(&path).unwrap()), &mut text)
        .unwrap();
    let slice: String = text.split_inclusive('\n').take(n_lines).collect();
    Some(Seed::new(format!("intel-corrected.log (first {n_lines} lines)"), slice))
}

fn gzip(bytes: &[u8]) -> Vec<u8> {
    let mut enc = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
    enc.write_all(bytes).unwrap();
    enc.finish().unwrap()
}

#[test]
fn carmen_logs() {
    let Some(seed) = carmen_slice(240) else { return };
    Fuzz::new("CARMEN log").seed(seed).run(|input| {
        let plain = input.judge("intel.log", vantage_slam::carmen::parse_carmen(input.bytes(), "intel.log"));
        let path = input.write_file_with("intel.log.gz", &gzip(input.bytes()));
        let gz = input.judge(path.display().to_string(), vantage_slam::carmen::read_carmen_file(&path));
        plain.and(gz)
    });
}

#[test]
fn carmen_logs_gzip_bytes() {
    let Some(seed) = carmen_slice(240) else { return };
    let seed = Seed::new(format!("{}.gz", seed.name), gzip(&seed.bytes));
    Fuzz::new("CARMEN log, gzip bytes").seed(seed).run(|input| {
        let path = input.write_file("intel.log.gz");
        let outcome = input.judge(path.display().to_string(), vantage_slam::carmen::read_carmen_file(&path));
        // The lines are those of the text inside, as far as it decompresses.
        let mut text = Vec::new();
        let _ = std::io::Read::read_to_end(&mut flate2::read::MultiGzDecoder::new(input.bytes()), &mut text);
        outcome.with_lines(text.iter().filter(|b| **b == b'\n').count() + 1)
    });
}

const MAP_FIELDS: &[&str] = &["image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh", "mode"];
const PGM_FIELDS: &[&str] = &["magic", "width", "height", "maxval", "pixels", "header"];

fn rosmap_dir() -> Option<PathBuf> {
    vantage_tests::reference_data("rosmaps")
}

#[test]
fn map_yaml_files() {
    let Some(dir) = rosmap_dir() else { return };
    let pgm = std::fs::read(dir.join("kth-50052752.pgm")).unwrap();
    Fuzz::new("map YAML").seeds(Seed::files_in(&dir, ".yaml")).fields(MAP_FIELDS).run(move |input| {
        // The YAML names its image: both KTH maps' names lead to the same real image, written
        // once (the reader only reads).
        for name in ["kth-50052752.pgm", "kth-50052753.pgm"] {
            if !input.scratch_dir().join(name).exists() {
                input.write_file_with(name, &pgm);
            }
        }
        let path = input.write_file("map.yaml");
        input.judge(path.display().to_string(), vantage_slam::read_map_yaml(&path))
    });
}

/// The KTH images, and a crop of one as plain (`P2`) text.
fn pgm_seeds(dir: &Path) -> Vec<Seed> {
    let mut seeds = Seed::files_in(dir, ".pgm");
    let grid = vantage_slam::read_map_yaml(&dir.join("kth-50052752.yaml")).unwrap();
    let (w, h) = (48, 32);
    let mut text = format!("P2\n# a crop of kth-50052752\n{w} {h}\n255\n");
    for row in (0..h).rev() {
        let values: Vec<String> = (0..w)
            .map(|col| match grid.cells[grid.geometry.index(300 + col, 100 + row)] {
                v if v < 0 => "205".to_string(),
                0 => "254".to_string(),
                _ => "0".to_string(),
            })
            .collect();
        text.push_str(&values.join(" "));
        text.push('\n');
    }
    seeds.push(Seed::new("kth-50052752 crop.pgm (P2)", text));
    seeds
}

#[test]
fn map_pgm_images() {
    let Some(dir) = rosmap_dir() else { return };
    let yaml = "image: map.pgm\nresolution: 0.05\norigin: [0.0, 0.0, 0.0]\nnegate: 0\noccupied_thresh: 0.65\n\
                free_thresh: 0.196\nmode: trinary\n";
    Fuzz::new("map PGM").seeds(pgm_seeds(&dir)).fields(PGM_FIELDS).run(move |input| {
        let image = input.write_file("map.pgm");
        let path = input.write_file_with("map.yaml", yaml.as_bytes());
        input.judge(image.display().to_string(), vantage_slam::read_map_yaml(&path))
    });
}

const TSPLIB_FIELDS: &[&str] = &["DIMENSION", "EDGE_WEIGHT_TYPE", "NODE_COORD_SECTION", "TOUR_SECTION", "EOF"];

#[test]
fn tsplib_instances() {
    let Some(dir) = vantage_tests::reference_data("tsplib") else { return };
    Fuzz::new("TSPLIB instance").cases(2000).seeds(Seed::files_in(&dir, ".tsp")).fields(TSPLIB_FIELDS).run(|input| {
        let path = Path::new("instance.tsp");
        input.judge("instance.tsp", vantage_planner::tsplib::parse_instance(path, &input.text()))
    });
}

#[test]
fn tsplib_tours() {
    let Some(dir) = vantage_tests::reference_data("tsplib") else { return };
    let seeds = Seed::files_in(&dir, ".opt.tour");
    let sizes: Vec<(String, usize)> = seeds
        .iter()
        .map(|s| {
            let stem = s.name.trim_end_matches(".opt.tour");
            let instance = vantage_planner::tsplib::read_instance(&dir.join(format!("{stem}.tsp"))).unwrap();
            (s.name.clone(), instance.coords.len())
        })
        .collect();
    Fuzz::new("TSPLIB tour").cases(2000).seeds(seeds).fields(TSPLIB_FIELDS).run(move |input| {
        let n = sizes.iter().find(|(name, _)| name == input.seed()).unwrap().1;
        let path = Path::new("opt.tour");
        input.judge("opt.tour", vantage_planner::tsplib::parse_tour(path, &input.text(), n))
    });
}

/// The built-in environments' routes as route files.
fn route_seeds() -> Vec<Seed> {
    vantage_world::Environment::builtin_names()
        .iter()
        .map(|name| {
            let env = vantage_world::Environment::builtin(name).unwrap();
            let mut text = format!("# the route of environment {name}: x,y in metres\n");
            for [x, y] in &env.route {
                text.push_str(&format!("{x},{y}\n"));
            }
            Seed::new(format!("route {name}.csv"), text)
        })
        .collect()
}

#[test]
fn route_files() {
    Fuzz::new("route file")
        .cases(2000)
        .seeds(route_seeds())
        .fields(["waypoints"])
        .run(|input| input.judge("route.csv", vantage_driver::parse_route_csv(&input.text(), "route.csv")));
}

const STREAM_FIELDS: &[&str] = &["header", "record", "end marker", "stream", "format version"];

/// The first records of the recorded planner stream, written again as a stream of their own,
/// uncompressed (the test compresses each mutated case, so that mutations reach the records).
fn stream_seed() -> Seed {
    use vantage_planner::{Recorded, STREAM, STREAM_VERSION};
    let path = vantage_tests::recorded_stream("two_rooms_int_s6.planner.stream");
    let records: Vec<Recorded> = vantage_record::read_stream(&path, STREAM, STREAM_VERSION).unwrap();
    let dir = std::env::temp_dir().join(format!("vantage-fuzz-seed-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let short = dir.join("planner.stream");
    let mut w = vantage_record::StreamWriter::create(&short, STREAM, STREAM_VERSION).unwrap();
    for r in records.iter().take(6) {
        w.write(r).unwrap();
    }
    w.finish().unwrap();
    let mut raw = Vec::new();
    std::io::Read::read_to_end(&mut flate2::read::GzDecoder::new(std::fs::File::open(&short).unwrap()), &mut raw)
        .unwrap();
    std::fs::remove_dir_all(&dir).unwrap();
    Seed::new("two_rooms_int_s6.planner.stream (first 6 records, inflated)", raw)
}

#[test]
fn recorded_streams() {
    use vantage_planner::{Recorded, STREAM, STREAM_VERSION};
    Fuzz::new("recorded stream")
        .seed(stream_seed())
        .fields(STREAM_FIELDS)
        .extra_allowance(vantage_record::MAX_RECORD_BYTES)
        .run(|input| {
            let path = input.write_file_with("planner.stream", &gzip(input.bytes()));
            let result = vantage_record::read_stream::<Recorded>(&path, STREAM, STREAM_VERSION);
            input.judge(path.display().to_string(), result)
        });
}

/// A point cloud as `VoxelMap::write_ply` writes it, binary and as text.
fn ply_seeds() -> Vec<Seed> {
    let points: Vec<[f32; 3]> = (0..40).map(|i| [0.05 * i as f32, 1.0 - 0.025 * i as f32, 0.3]).collect();
    let header = |format: &str| {
        format!(
            "ply\nformat {format} 1.0\ncomment vantage 3D map: voxel centres, voxel size 0.05 m\nelement vertex {}\n\
             property float x\nproperty float y\nproperty float z\nend_header\n",
            points.len()
        )
    };
    let mut binary = header("binary_little_endian").into_bytes();
    for p in &points {
        for v in p {
            binary.extend_from_slice(&v.to_le_bytes());
        }
    }
    let mut text = header("ascii");
    for [x, y, z] in &points {
        text.push_str(&format!("{x} {y} {z}\n"));
    }
    vec![Seed::new("cloud.ply (binary)", binary), Seed::new("cloud.ply (ascii)", text)]
}

#[test]
fn point_cloud_files() {
    Fuzz::new("point cloud PLY")
        .seeds(ply_seeds())
        .fields(["end_header", "header", "vertex", "properties", "format"])
        .run(|input| {
            let path = input.write_file("cloud.ply");
            input.judge(path.display().to_string(), vantage_slam::voxels::read_ply_xyz(&path))
        });
}
