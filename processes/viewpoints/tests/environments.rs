//! The bars on the built-in environments A-D with everything known (the ground-truth raster:
//! reachable cells free, everything else occupied): V_c covers every coverable target under
//! the visibility rules, the uncoverable share is reported, greedy is within 10% of the exact
//! optimum where the exact solver finishes, and every object gets a verification viewpoint or
//! is reported unverifiable.
//!
//! Heavy: ignored in debug builds (`#[ignore]`, so cargo lists them); CI runs `cargo test --release`.

use vantage_grid::GridGeometry;
use vantage_viewpoints::*;
use vantage_world::{Environment, GroundTruthGrid, coco};

struct Known {
    env: Environment,
    view: MapView,
    field: DistanceField,
    grid: vantage_grid::Grid<i8>,
}

fn known(name: &str, cfg: &ViewpointConfig) -> Known {
    let env = Environment::builtin(name).expect("built in");
    let gt = GroundTruthGrid::rasterize(&env, 0.05, 0.3);
    let geometry = GridGeometry::new(gt.resolution_m, gt.origin, gt.width, gt.height);
    let grid = occupancy_from_reachable(geometry, &gt.reachable);
    let view = MapView::new(&grid, cfg).expect("view");
    let field = view.distance_field([env.robot_start.x, env.robot_start.y]);
    Known { env, view, field, grid }
}

#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn everything_known_means_no_frontier_and_exploration_complete() {
    let cfg = ViewpointConfig::default();
    for name in ["A", "B", "C", "D"] {
        let k = known(name, &cfg);
        assert!(frontier_cells(&k.grid, &cfg).is_empty(), "{name}");
        let result = exploration_viewpoint(&k.view, &k.field, &frontiers(&k.grid, &cfg), &cfg).expect("same grid");
        assert!(result.complete && result.ve.is_none(), "{name}");
    }
}

#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn coverage_viewpoints_cover_every_coverable_target_in_a_to_d() {
    let cfg = ViewpointConfig::default();
    for name in ["A", "B", "C", "D"] {
        let k = known(name, &cfg);
        let targets = CoverageTargets::extract(&k.view);
        let state = CoverageState::new(k.view.geometry);
        let result = coverage_viewpoints(&k.view, &k.field, &targets, &state, &cfg).expect("same grid");
        assert_eq!(result.n_targets, targets.len());
        assert_eq!(result.n_covered + result.n_coverable + result.n_uncoverable, result.n_targets);
        let uncoverable: std::collections::HashSet<u32> = result.uncoverable.iter().copied().collect();
        // Independently: every coverable target is visible from a chosen viewpoint, and every
        // uncoverable one from no candidate at all.
        for (i, t) in targets.targets.iter().enumerate() {
            let by_chosen = result.viewpoints.iter().any(|v| target_visible(&k.view, v.cell, t, &cfg));
            if uncoverable.contains(&(i as u32)) {
                assert!(
                    !result.candidates.iter().any(|c| target_visible(&k.view, c.cell, t, &cfg)),
                    "{name}: target {i} reported uncoverable is visible"
                );
            } else {
                assert!(by_chosen, "{name}: coverable target {i} at {:?} not covered", t.pos);
            }
        }
        for v in &result.viewpoints {
            assert!(k.view.placeable[v.cell] && k.field.is_reachable(v.cell), "{name}");
            assert!(!v.headings_rad.is_empty() && v.headings_rad.len() <= MAX_HEADINGS);
        }
        let kinds = |kind| result.candidates.iter().filter(|c| c.kind == kind).count();
        eprintln!(
            "{name}: targets {} coverable {} uncoverable {} ({:.2}%), candidates {} (junctions {}, skeleton {}, band {}, targeted {}), V_c {} (plain greedy {}, greedy {}, exact {:?})",
            result.n_targets,
            result.n_coverable,
            result.n_uncoverable,
            100.0 * result.n_uncoverable as f64 / result.n_targets as f64,
            result.candidates.len(),
            kinds(CandidateKind::Junction),
            kinds(CandidateKind::Skeleton),
            kinds(CandidateKind::Band),
            kinds(CandidateKind::Targeted),
            result.viewpoints.len(),
            result.plain_greedy_count,
            result.greedy_count,
            result.exact_count,
        );
    }
}

#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn greedy_is_within_ten_percent_of_the_exact_optimum_in_a_to_d() {
    let budget = ExactBudget { max_rows: 100_000, max_sets: 10_000, max_nodes: 20_000_000 };
    let default = ViewpointConfig::default();
    // Denser candidates make larger reduced instances, where the branch and bound has work.
    let dense = ViewpointConfig { n_auxiliary: 800, candidate_spacing_m: 0.2, ..ViewpointConfig::default() };
    let mut gaps = Vec::new();
    for (label, cfg) in [("default", &default), ("dense", &dense)] {
        for name in ["A", "B", "C", "D"] {
            let k = known(name, cfg);
            let targets = CoverageTargets::extract(&k.view);
            let state = CoverageState::new(k.view.geometry);
            let result = coverage_viewpoints(&k.view, &k.field, &targets, &state, cfg).expect("same grid");
            // The instance the generator solved: its candidates' visibility sets over the
            // coverable targets.
            let cells: Vec<usize> = result.candidates.iter().map(|c| c.cell).collect();
            let sets = visibility(&k.view, &targets, &cells, None, cfg);
            let mut universe = vec![true; targets.len()];
            for &u in &result.uncoverable {
                universe[u as usize] = false;
            }
            let greedy = greedy_set_cover(&sets, &universe);
            assert_eq!(greedy.len(), result.greedy_count, "{name}: the same instance");
            let plain = plain_greedy_set_cover(&sets, &universe);
            let (exact, stats) = exact_set_cover_stats(&sets, &universe, &budget);
            eprintln!(
                "{name} {label}: {} sets, {} distinct rows -> {} after reduction ({} forced, {} components, largest {} sets), {} nodes; plain greedy {}, greedy {}, exact {:?}",
                sets.len(),
                stats.rows_initial,
                stats.rows_reduced,
                stats.forced,
                stats.components,
                stats.largest_component_sets,
                stats.nodes,
                plain.len(),
                greedy.len(),
                exact.as_ref().map(Vec::len)
            );
            let exact = exact.expect("the exact solver finishes on the reduced instance");
            assert!(exact.len() <= greedy.len());
            gaps.push((name, label, greedy.len(), exact.len()));
        }
    }
    for (name, label, greedy, exact) in gaps {
        assert!(greedy as f64 <= 1.10 * exact as f64, "{name} {label}: greedy {greedy} vs exact {exact}");
    }
}

#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn frames_taken_on_the_way_cover_targets_and_shrink_v_c() {
    let cfg = ViewpointConfig::default();
    let k = known("A", &cfg);
    let targets = CoverageTargets::extract(&k.view);
    let mut state = CoverageState::new(k.view.geometry);
    let before = coverage_viewpoints(&k.view, &k.field, &targets, &state, &cfg).expect("same grid");
    // Drive the driver's route, a frame every 0.25 m, looking ahead.
    let route = &k.env.route;
    let mut n_frames = 0;
    for w in route.windows(2) {
        let (a, b) = (w[0], w[1]);
        let len = (b[0] - a[0]).hypot(b[1] - a[1]);
        let yaw = (b[1] - a[1]).atan2(b[0] - a[0]);
        for s in 0..(len / 0.25).ceil() as usize {
            let t = (s as f64 * 0.25 / len).min(1.0);
            let camera = CameraView {
                position: [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])],
                yaw_rad: yaw,
                hfov_rad: cfg.camera_hfov_deg.to_radians(),
                range_min_m: cfg.camera_range_min_m,
                range_max_m: cfg.camera_range_max_m,
                vertical: None,
            };
            state.observe(&k.view, &targets, &camera, &cfg);
            n_frames += 1;
        }
    }
    let after = coverage_viewpoints(&k.view, &k.field, &targets, &state, &cfg).expect("same grid");
    eprintln!(
        "A: {n_frames} frames along the route covered {} of {} targets; V_c {} -> {}",
        after.n_covered,
        after.n_targets,
        before.viewpoints.len(),
        after.viewpoints.len()
    );
    assert_eq!(before.n_covered, 0);
    assert!(after.n_covered * 4 > after.n_targets, "a quarter covered on the way");
    assert!(after.viewpoints.len() < before.viewpoints.len());
    assert_eq!(after.n_covered + after.n_coverable + after.n_uncoverable, after.n_targets);
    // Covered targets are out of the universe: no chosen viewpoint is responsible for one.
    let covered = state.covered(&targets);
    assert!(after.viewpoints.iter().all(|v| v.targets.iter().all(|&t| !covered[t as usize])));
}

fn verify_distance(class_id: u16) -> f64 {
    match coco::class_name(class_id) {
        Some("laptop" | "chair" | "potted plant") => 4.0,
        Some("vase") => 3.0,
        _ => 3.0,
    }
}

#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn every_object_gets_a_verification_viewpoint_or_is_reported_in_a_to_d() {
    let cfg = ViewpointConfig::default();
    for name in ["A", "B", "C", "D"] {
        let k = known(name, &cfg);
        let objects: Vec<LowConfidenceObject> = k
            .env
            .objects
            .iter()
            .enumerate()
            .map(|(i, o)| LowConfidenceObject {
                id: i as u32,
                position: o.center,
                height_m: o.base_z_m + 0.5 * o.size[2],
                verify_distance_m: verify_distance(o.class_id),
                seen_from_rad: None,
                avoid: None,
            })
            .collect();
        let result = verification_viewpoints(&k.view, &k.field, &objects, &cfg).expect("same grid");
        let mut ids: Vec<u32> = result.viewpoints.iter().flat_map(|v| v.object_ids.clone()).collect();
        ids.extend(&result.unverifiable);
        ids.sort_unstable();
        assert_eq!(ids, (0..objects.len() as u32).collect::<Vec<_>>(), "{name}: each object exactly once");
        for v in &result.viewpoints {
            assert!(k.view.placeable[v.cell] && k.field.is_reachable(v.cell));
            for id in &v.object_ids {
                let o = &objects[*id as usize];
                let d = (v.pos[0] - o.position[0]).hypot(v.pos[1] - o.position[1]);
                assert!(d <= o.verify_distance_m + 1e-9, "{name}: object {id} at {d} m");
            }
        }
        eprintln!(
            "{name}: {} objects, {} verification viewpoints, unverifiable {:?}",
            objects.len(),
            result.viewpoints.len(),
            result.unverifiable
        );
    }
}
