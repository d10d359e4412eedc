//! Scoring a run against ground truth: the evaluator's side of the launcher.

use crate::observable::Reach;
use crate::recorder::{GridSnapshot, TrajectoryRow};
use serde::Serialize;
use vantage_grid::occupancy::{CellState, classify};
use vantage_msg::{ObjectFlags, PoseSource, UnknownCode};
use vantage_robot::Occupancy;
use vantage_world::GroundTruthGrid;

/// The `slam` section of `report.json`.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct SlamSection {
    /// "slam", "ground_truth" or "odometry": where the pose estimates came from.
    pub pose_source: String,
    pub n_estimates: usize,
    /// Root mean square of the position error of the estimate against ground truth, over the
    /// ticks with an estimate. Both live in the map frame, which is the odometry frame at the
    /// start, so no alignment is applied.
    pub ate_rmse_m: Option<f64>,
    /// The same for raw odometry over the same ticks.
    pub odometry_ate_rmse_m: Option<f64>,
    pub final_error_m: Option<f64>,
    pub odometry_final_error_m: Option<f64>,
    /// Free-space intersection over union against the ground-truth raster, over the cells the
    /// map knows (free or occupied).
    pub free_iou: Option<f64>,
    pub explored_area_m2: Option<f64>,
    /// See [`explored_share`].
    pub explored_share: Option<f64>,
    /// The floor the robot can reach with its planning clearance, m² (see `observable::Reach`).
    pub reachable_floor_m2: f64,
    /// The share of that floor the map holds as free: see [`explored_share_reachable`].
    pub explored_share_reachable: Option<f64>,
}

fn rmse(errors: &[f64]) -> Option<f64> {
    (!errors.is_empty()).then(|| (errors.iter().map(|e| e * e).sum::<f64>() / errors.len() as f64).sqrt())
}

/// Free-space IoU of a map against the ground truth, over the map's known cells (read with the
/// robot description's thresholds).
pub fn free_iou(grid: &GridSnapshot, truth: &GroundTruthGrid, occupancy: &Occupancy) -> Option<f64> {
    let (inter, union) = free_overlap(grid, truth, occupancy);
    (union > 0).then(|| inter as f64 / union as f64)
}

/// The share of the building's reachable free area that the map holds as free: below 1 when
/// exploration stopped early (the IoU, over known cells only, does not show that).
pub fn explored_share(grid: &GridSnapshot, truth: &GroundTruthGrid, occupancy: &Occupancy) -> Option<f64> {
    let (inter, _) = free_overlap(grid, truth, occupancy);
    let truth_m2 = truth.free_area_m2();
    (truth_m2 > 0.0).then(|| inter as f64 * grid.resolution_m * grid.resolution_m / truth_m2)
}

/// The share of the floor the robot can reach (its clearance, from its start) that the map holds
/// as free: closets behind doors it does not fit through do not count against it.
pub fn explored_share_reachable(grid: &GridSnapshot, reach: &Reach, occupancy: &Occupancy) -> Option<f64> {
    let (inter, _) = map_free_overlap(grid, occupancy, |p| reach.is_floor_at(p));
    let floor_m2 = reach.floor_m2();
    (floor_m2 > 0.0).then(|| inter as f64 * grid.resolution_m * grid.resolution_m / floor_m2)
}

/// Known cells free in both the map and the ground truth, and free in either.
fn free_overlap(grid: &GridSnapshot, truth: &GroundTruthGrid, occupancy: &Occupancy) -> (usize, usize) {
    map_free_overlap(grid, occupancy, |p| truth.is_reachable_at(p))
}

/// Known cells free in both the map and `true_free`, and free in either.
fn map_free_overlap(
    grid: &GridSnapshot,
    occupancy: &Occupancy,
    true_free: impl Fn([f64; 2]) -> bool,
) -> (usize, usize) {
    let (mut inter, mut union) = (0usize, 0usize);
    for row in 0..grid.height {
        for col in 0..grid.width {
            let state = classify(grid.cells[row * grid.width + col], occupancy.free_at, occupancy.occupied_at);
            if state == CellState::Unknown {
                continue;
            }
            let p = [
                grid.origin[0] + (col as f64 + 0.5) * grid.resolution_m,
                grid.origin[1] + (row as f64 + 0.5) * grid.resolution_m,
            ];
            let map_free = state == CellState::Free;
            let true_free = true_free(p);
            inter += usize::from(map_free && true_free);
            union += usize::from(map_free || true_free);
        }
    }
    (inter, union)
}

/// The SLAM section, when the run had pose estimates or a grid.
pub fn slam_section(
    rows: &[TrajectoryRow],
    grid: Option<&GridSnapshot>,
    truth: &GroundTruthGrid,
    reach: &Reach,
    occupancy: &Occupancy,
    source: Option<Result<PoseSource, UnknownCode>>,
) -> Option<SlamSection> {
    let with_estimate: Vec<&TrajectoryRow> = rows.iter().filter(|r| r.estimate.is_some()).collect();
    if with_estimate.is_empty() && grid.is_none() {
        return None;
    }
    let err = |r: &TrajectoryRow, p: Option<vantage_msg::Pose2Msg>| {
        p.map(|p| (p.x_m - r.ground_truth.x_m).hypot(p.y_m - r.ground_truth.y_m))
    };
    let est: Vec<f64> = with_estimate.iter().filter_map(|r| err(r, r.estimate)).collect();
    let odo: Vec<f64> = with_estimate.iter().filter_map(|r| err(r, r.odometry)).collect();
    Some(SlamSection {
        pose_source: match source {
            Some(Ok(source)) => source.name().to_string(),
            Some(Err(e)) => format!("unknown ({})", e.code),
            None => "none".to_string(),
        },
        n_estimates: est.len(),
        ate_rmse_m: rmse(&est),
        odometry_ate_rmse_m: rmse(&odo),
        final_error_m: est.last().copied(),
        odometry_final_error_m: odo.last().copied(),
        free_iou: grid.and_then(|g| free_iou(g, truth, occupancy)),
        explored_area_m2: grid.map(|g| g.free_area_m2),
        explored_share: grid.and_then(|g| explored_share(g, truth, occupancy)),
        reachable_floor_m2: reach.floor_m2(),
        explored_share_reachable: grid.and_then(|g| explored_share_reachable(g, reach, occupancy)),
    })
}

/// The fused objects of an `ObjectMap` message as the detector library's objects, for scoring
/// and for `semantic_map.json` (the message carries only confirmed objects).
pub fn semantic_objects(objects: &[vantage_msg::MapObject]) -> Vec<vantage_detector::SemanticObject> {
    objects
        .iter()
        .map(|o| {
            let flags = ObjectFlags::from_bits_truncate(o.flags);
            let verified = flags.contains(ObjectFlags::VERIFIED);
            vantage_detector::SemanticObject {
                id: o.id,
                class_id: o.class_id,
                position_m: o.position_m,
                n_observations: o.n_observations,
                best_confidence: o.best_confidence,
                first_confidence: o.first_confidence,
                low_confidence: flags.contains(ObjectFlags::LOW_CONFIDENCE),
                verified,
                first_seen_ns: o.first_seen_ns,
                verified_ns: verified.then_some(o.verified_ns),
                status: vantage_detector::ObjectStatus::Confirmed,
                // The message carries only the bearing; scoring does not need the place.
                seen_from_m: [o.position_m[0], o.position_m[1]],
            }
        })
        .collect()
}

/// The `objects` section: the map scored against the environment's objects, over all of them,
/// over those the camera saw, and over those some reachable pose could see (`observable`).
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct ObjectsSection {
    #[serde(flatten)]
    pub scores: vantage_detector::ObjectsReport,
    /// Objects some reachable pose of the camera sees (see `observable::Oracle`).
    pub observable_count: usize,
    pub recall_observable: Option<f64>,
    pub verified_recall_observable: Option<f64>,
}

pub fn objects_section(
    objects: &[vantage_detector::SemanticObject],
    env: &vantage_world::Environment,
    seen: &[bool],
    observable: &[bool],
) -> ObjectsSection {
    let truth: Vec<(u16, [f64; 3])> = env.objects.iter().map(|o| (o.class_id, o.center_3d())).collect();
    let over_observable = vantage_detector::evaluate(objects, &truth, observable);
    ObjectsSection {
        scores: vantage_detector::evaluate(objects, &truth, seen),
        observable_count: over_observable.seen_count,
        recall_observable: over_observable.recall_seen,
        verified_recall_observable: over_observable.verified_recall_seen,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vantage_msg::Pose2Msg;

    fn row(tick: u64, gt: [f64; 2], est: Option<[f64; 2]>) -> TrajectoryRow {
        let p = |xy: [f64; 2]| Pose2Msg { x_m: xy[0], y_m: xy[1], yaw_rad: 0.0 };
        TrajectoryRow {
            tick,
            stamp_ns: tick,
            time_s: tick as f64,
            ground_truth: p(gt),
            odometry: Some(p([gt[0] + 1.0, gt[1]])),
            estimate: est.map(p),
        }
    }

    #[test]
    fn ate_is_the_rms_position_error_over_ticks_with_estimates() {
        let rows =
            [row(0, [0.0, 0.0], Some([0.3, 0.4])), row(1, [1.0, 0.0], None), row(2, [2.0, 0.0], Some([2.0, 0.0]))];
        let env = vantage_world::Environment::builtin("A").expect("A");
        let truth = GroundTruthGrid::rasterize(&env, 0.05, 0.3);
        let reach = Reach::new(&truth, &env, 0.37);
        let s = slam_section(&rows, None, &truth, &reach, &Occupancy::default(), Some(Ok(PoseSource::Slam)))
            .expect("section");
        assert_eq!(s.n_estimates, 2);
        assert!((s.ate_rmse_m.expect("ate") - (0.25f64 / 2.0).sqrt()).abs() < 1e-12);
        assert!((s.odometry_ate_rmse_m.expect("odo") - 1.0).abs() < 1e-12);
        assert_eq!(s.final_error_m, Some(0.0));
        assert_eq!(s.pose_source, "slam");
        assert!(slam_section(&rows[1..2], None, &truth, &reach, &Occupancy::default(), None).is_none());
    }

    #[test]
    fn a_perfect_map_has_free_iou_one_over_its_known_cells_and_the_explored_share_misses_the_rest() {
        let env = vantage_world::Environment::builtin("A").expect("A");
        let truth = GroundTruthGrid::rasterize(&env, 0.05, 0.3);
        let mut cells: Vec<i8> = truth.reachable.iter().map(|r| if *r { 0 } else { 100 }).collect();
        // Forget a block of the map: the score is over the known part only.
        cells.iter_mut().take(truth.width * 50).for_each(|c| *c = -1);
        let grid = GridSnapshot {
            resolution_m: truth.resolution_m,
            origin: truth.origin,
            width: truth.width,
            height: truth.height,
            cells,
            free_area_m2: 0.0,
            version: 1,
        };
        assert!((free_iou(&grid, &truth, &Occupancy::default()).expect("iou") - 1.0).abs() < 1e-12);
        // ...while the explored share misses the forgotten block.
        let forgotten = truth.reachable.iter().take(truth.width * 50).filter(|r| **r).count() as f64;
        let share = 1.0 - forgotten * truth.resolution_m * truth.resolution_m / truth.free_area_m2();
        assert!(share < 0.99, "{share}");
        assert!((explored_share(&grid, &truth, &Occupancy::default()).expect("share") - share).abs() < 1e-9);
        // Over the floor the robot reaches, the whole map scores 1 and the forgotten block less;
        // the reachable floor is smaller than the free floor (gaps under the clearance).
        let reach = Reach::new(&truth, &env, 0.37);
        assert!(reach.floor_m2() < truth.free_area_m2());
        let reachable = explored_share_reachable(&grid, &reach, &Occupancy::default()).expect("share");
        assert!(reachable < 0.99 && reachable > 0.5, "{reachable}");
        let whole =
            GridSnapshot { cells: truth.reachable.iter().map(|r| if *r { 0 } else { 100 }).collect(), ..grid.clone() };
        let all = explored_share_reachable(&whole, &reach, &Occupancy::default()).expect("share");
        assert!((all - 1.0).abs() < 1e-9, "{all}");
    }
}
