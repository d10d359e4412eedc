//! The importers on files: the reference data's real plans (`../shared/data`; skipped without
//! it, failing under CI), the committed named environments, and malformed inputs.
#![allow(clippy::unwrap_used)]

use std::path::PathBuf;

use vantage_robot::RobotDescription;
use vantage_world::import::{BENCHMARKS, FurnishConfig, ImportConfig, import_houseexpo_file, import_rosmap_file};
use vantage_world::{Environment, GroundTruthGrid};

fn furnished(name: &str, seed: u64, scale: f64) -> ImportConfig {
    ImportConfig {
        name: name.into(),
        scale,
        furnish: Some(FurnishConfig { seed, ..FurnishConfig::default() }),
        ..ImportConfig::default()
    }
}

/// A fresh folder for one test's files.
fn scratch(test: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("vantage-import-{}-{test}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn kth_floors_become_a_few_hundred_rectangles_and_pass_the_check() {
    let Some(dir) = vantage_tests::reference_data("rosmaps") else { return };
    for id in ["50052752", "50052753"] {
        let mut cfg = furnished(id, 1, 1.0);
        cfg.furnish = Some(FurnishConfig { furniture_per_m2: 0.15, objects_per_m2: 0.2, ..FurnishConfig::default() });
        let imported = import_rosmap_file(&dir.join(format!("kth-{id}.yaml")), &cfg).unwrap();
        // What `vantage check-env` does: the text parses and validates.
        let env = Environment::from_toml_str(&imported.text, "kth.toml").unwrap_or_else(|e| panic!("{e}"));
        assert_eq!((env.width_m, env.height_m), (39.3, 12.8), "{id}");
        // 786 x 256 pixels, about 28 000 of them blocked, in few rectangles.
        assert!((100..500).contains(&env.walls.len()), "{id}: {} rectangles", env.walls.len());
        assert!(imported.text.contains("\nrect = [["), "{id}");
        let s = &imported.stats;
        assert!(s.n_furniture >= 4 && s.n_objects >= 8, "{id}: {s:?}");
        assert!(s.n_objects_on_tall_furniture >= 1 && s.n_objects > s.n_objects_on_furniture, "{id}: {s:?}");
        // The office floor is about 400 m²; at true size its 0.70-0.75 m doors pass the
        // clearance, so the start's region holds most of it.
        assert!((350.0..450.0).contains(&s.floor_m2), "{id}: {s:?}");
        assert!(s.reachable_m2 > 0.5 * s.floor_m2, "{id}: {s:?}");
    }
}

#[test]
fn the_houseexpo_flat_keeps_its_floor_area() {
    let Some(file) = vantage_tests::reference_data("houseexpo/house_expo_room_0000.json") else { return };
    let imported = import_houseexpo_file(&file, &furnished("flat", 1, 1.0)).unwrap();
    let env = &imported.env;
    // The data's README: free area about 57.3 m². Flood-filled from the start without any
    // clearance, the rasterised flat without its furniture should hold about that.
    let mut bare = env.clone();
    bare.furniture.clear();
    bare.objects.clear();
    let free = GroundTruthGrid::rasterize(&bare, 0.05, 0.01).free_area_m2();
    assert!((free - 57.3).abs() < 0.03 * 57.3, "{free} m²");
    assert!(env.walls.iter().all(|w| w.points.len() == 2), "one wall per edge");
    assert!(!env.objects.is_empty(), "{:?}", imported.stats);
}

#[test]
fn the_same_input_and_seed_give_the_same_bytes() {
    let Some(dir) = vantage_tests::reference_data("") else { return };
    let rosmap = dir.join("rosmaps/kth-50052753.yaml");
    let house = dir.join("houseexpo/house_expo_room_0000.json");
    let a = import_rosmap_file(&rosmap, &furnished("k", 5, 1.2)).unwrap().text;
    assert_eq!(a, import_rosmap_file(&rosmap, &furnished("k", 5, 1.2)).unwrap().text);
    assert_ne!(a, import_rosmap_file(&rosmap, &furnished("k", 6, 1.2)).unwrap().text);
    let b = import_houseexpo_file(&house, &furnished("h", 5, 1.2)).unwrap().text;
    assert_eq!(b, import_houseexpo_file(&house, &furnished("h", 5, 1.2)).unwrap().text);
}

/// At true size the doors (0.70-0.75 m) pass the robot's clearance; shrunk to 0.8 (0.56-0.60 m)
/// they do not, and the start's region is one room.
#[test]
fn a_smaller_scale_closes_the_doors() {
    let Some(file) = vantage_tests::reference_data("rosmaps/kth-50052753.yaml") else { return };
    let share = |scale: f64| {
        let s = import_rosmap_file(&file, &furnished("k", 1, scale)).unwrap().stats;
        s.reachable_m2 / s.floor_m2
    };
    let (true_size, smaller) = (share(1.0), share(0.8));
    assert!(true_size > 0.7 && smaller < 0.3, "reachable share {true_size:.2} at scale 1, {smaller:.2} at 0.8");
}

/// The named environments are what the importer makes of the reference data today: after a
/// change to the importer or to the robot's clearance this fails until they are imported again.
#[test]
fn the_named_environments_are_imported_from_the_reference_data() {
    let Some(dir) = vantage_tests::reference_data("") else { return };
    for b in &BENCHMARKS {
        let imported = b.import(&dir, RobotDescription::DEFAULT).unwrap();
        let (_, committed) = Environment::builtin_source(b.name).unwrap();
        assert!(
            imported.text == committed,
            "shared/world/envs/{}.toml is not what `vantage import` makes of {} today; run \
             `vantage import benchmarks` (from the repository, with ../shared/data beside it) and commit the files",
            b.name,
            b.input
        );
        assert_eq!(Environment::builtin(&b.name.to_uppercase()).unwrap(), imported.env);
    }
}

#[test]
fn malformed_inputs_name_the_file_and_the_field() {
    let dir = scratch("malformed");
    let json = dir.join("plan.json");
    std::fs::write(&json, "{\"verts\": [[0, 0], [4, 0],\n  [4, 3], [0, 3]]\n").unwrap();
    let e = import_houseexpo_file(&json, &ImportConfig::default()).unwrap_err().to_string();
    assert!(e.starts_with("plan.json:3:"), "{e}");
    std::fs::write(&json, "{\"verts\": [[0, 0], [4, 0], [4, \"3\"], [0, 3]]}").unwrap();
    let e = import_houseexpo_file(&json, &ImportConfig::default()).unwrap_err().to_string();
    assert!(e.starts_with("plan.json:1:") && e.contains("invalid type"), "{e}");

    let yaml = dir.join("map.yaml");
    std::fs::write(&yaml, "image: missing.pgm\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n").unwrap();
    let e = import_rosmap_file(&yaml, &ImportConfig::default()).unwrap_err().to_string();
    assert!(
        e.starts_with(&format!("{}: field `image`: cannot read", yaml.display())) && e.contains("missing.pgm"),
        "{e}"
    );
    std::fs::write(&yaml, "image: m.pgm\nresolution: fine\n").unwrap();
    let e = import_rosmap_file(&yaml, &ImportConfig::default()).unwrap_err().to_string();
    assert!(e.starts_with(&format!("{}:2: resolution", yaml.display())), "{e}");
    let e = import_rosmap_file(&dir.join("nothing.yaml"), &ImportConfig::default()).unwrap_err().to_string();
    assert!(e.contains("nothing.yaml"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}
