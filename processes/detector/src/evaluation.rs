//! Scoring a semantic map against ground truth: the `objects` section of `report.json`.
//!
//! The caller (the launcher, which may read ground truth) supplies the ground-truth objects and
//! which of them the camera saw; this module never reads an environment itself.
//!
//! Matching is one-to-one: every (map object, ground-truth object) pair of the same class whose
//! centres lie within [`MATCH_DISTANCE_M`] (3D) is a candidate, and candidates are taken greedily
//! nearest first. Objects of one class stand metres apart in the built-in environments, so the
//! greedy matching equals the optimal (Hungarian) one there, and it is simple to reason about.
//! Only objects in the map (confirmed) count; tentative and rejected ones are only counted.
//! Precision and recall are computed twice: over all objects of the map as it stands, and over
//! its verified objects only (the map once every low-confidence candidate has been checked).

use crate::fusion::{ObjectStatus, SemanticObject};

/// A map object matches a ground-truth object of the same class within this distance.
pub const MATCH_DISTANCE_M: f64 = 0.5;

/// The `objects` section of `report.json`. Ratios are `None` when their denominator is 0.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ObjectsReport {
    pub ground_truth_count: usize,
    /// Ground-truth objects that came within 4 m in the camera's view (as the caller decided).
    pub seen_count: usize,
    /// Objects in the map (confirmed).
    pub detected: usize,
    /// Of those, the ones first seen below `th_o`.
    pub low_confidence: usize,
    /// Of those, the ones that reached `th_o`.
    pub verified: usize,
    /// Candidates seen too rarely to enter the map (mostly false positives).
    pub tentative: usize,
    /// Objects rejected after close looks that did not find them.
    pub rejected: usize,
    /// Map objects matched to a ground-truth object.
    pub true_positives: usize,
    /// `true_positives / detected`.
    pub precision: Option<f64>,
    /// Matched ground-truth objects over all of them.
    pub recall: Option<f64>,
    /// Matched seen ground-truth objects over the seen ones.
    pub recall_seen: Option<f64>,
    /// Verified objects matched to a ground-truth object (a matching of its own).
    pub verified_true_positives: usize,
    pub verified_precision: Option<f64>,
    pub verified_recall: Option<f64>,
    pub verified_recall_seen: Option<f64>,
    /// Over the matched map objects: the 3D distance to their ground-truth object.
    pub mean_localisation_error_m: Option<f64>,
    pub max_localisation_error_m: Option<f64>,
}

/// Scores `objects` against `ground_truth` (`(class id, centre)` pairs). `seen[i]` tells
/// whether ground-truth object `i` came within 4 m in the camera's view; missing entries count
/// as not seen.
pub fn evaluate(objects: &[SemanticObject], ground_truth: &[(u16, [f64; 3])], seen: &[bool]) -> ObjectsReport {
    let is_seen = |i: usize| seen.get(i).copied().unwrap_or(false);
    let live: Vec<&SemanticObject> = objects.iter().filter(|o| o.in_map()).collect();
    let count = |status: ObjectStatus| objects.iter().filter(|o| o.status == status).count();
    let verified: Vec<&SemanticObject> = live.iter().copied().filter(|o| o.verified).collect();
    let seen_count = (0..ground_truth.len()).filter(|&i| is_seen(i)).count();

    let all = match_greedy(&live, ground_truth);
    let ver = match_greedy(&verified, ground_truth);
    let ratio = |num: usize, den: usize| (den > 0).then(|| num as f64 / den as f64);
    let seen_matched = |m: &[(usize, usize, f64)]| m.iter().filter(|(_, g, _)| is_seen(*g)).count();
    let errors: Vec<f64> = all.iter().map(|(_, _, e)| *e).collect();

    ObjectsReport {
        ground_truth_count: ground_truth.len(),
        seen_count,
        detected: live.len(),
        low_confidence: live.iter().filter(|o| o.low_confidence).count(),
        verified: verified.len(),
        tentative: count(ObjectStatus::Tentative),
        rejected: count(ObjectStatus::Rejected),
        true_positives: all.len(),
        precision: ratio(all.len(), live.len()),
        recall: ratio(all.len(), ground_truth.len()),
        recall_seen: ratio(seen_matched(&all), seen_count),
        verified_true_positives: ver.len(),
        verified_precision: ratio(ver.len(), verified.len()),
        verified_recall: ratio(ver.len(), ground_truth.len()),
        verified_recall_seen: ratio(seen_matched(&ver), seen_count),
        mean_localisation_error_m: (!errors.is_empty()).then(|| errors.iter().sum::<f64>() / errors.len() as f64),
        max_localisation_error_m: errors.iter().copied().reduce(f64::max),
    }
}

/// One-to-one greedy matching: `(object index, ground-truth index, distance)`.
fn match_greedy(objects: &[&SemanticObject], ground_truth: &[(u16, [f64; 3])]) -> Vec<(usize, usize, f64)> {
    let mut pairs = Vec::new();
    for (i, o) in objects.iter().enumerate() {
        for (j, (class_id, p)) in ground_truth.iter().enumerate() {
            if *class_id != o.class_id {
                continue;
            }
            let d = distance(o.position_m, *p);
            if d <= MATCH_DISTANCE_M {
                pairs.push((i, j, d));
            }
        }
    }
    pairs.sort_by(|a, b| a.2.total_cmp(&b.2).then(a.0.cmp(&b.0)).then(a.1.cmp(&b.1)));
    let mut object_used = vec![false; objects.len()];
    let mut truth_used = vec![false; ground_truth.len()];
    let mut matches = Vec::new();
    for (i, j, d) in pairs {
        if !object_used[i] && !truth_used[j] {
            object_used[i] = true;
            truth_used[j] = true;
            matches.push((i, j, d));
        }
    }
    matches
}

fn distance(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn object(id: u32, class_id: u16, p: [f64; 3], verified: bool) -> SemanticObject {
        SemanticObject {
            id,
            class_id,
            position_m: p,
            n_observations: 1,
            best_confidence: if verified { 0.8 } else { 0.3 },
            first_confidence: if verified { 0.8 } else { 0.3 },
            low_confidence: !verified,
            verified,
            first_seen_ns: 0,
            verified_ns: verified.then_some(0),
            status: ObjectStatus::Confirmed,
            seen_from_m: [0.0, 0.0],
        }
    }

    #[test]
    fn hand_made_map_gets_the_expected_precision_and_recall() {
        let truth = [(56, [1.0, 1.0, 0.45]), (56, [3.0, 1.0, 0.45]), (63, [5.0, 5.0, 0.9]), (75, [9.0, 9.0, 1.0])];
        let seen = [true, true, true, false];
        let mut rejected = object(5, 75, [9.0, 9.0, 1.0], false);
        rejected.status = ObjectStatus::Rejected;
        let mut tentative = object(6, 75, [9.0, 9.0, 1.0], false);
        tentative.status = ObjectStatus::Tentative;
        let objects = [
            object(0, 56, [1.1, 1.0, 0.45], true),  // chair 0: error 0.1
            object(1, 56, [1.2, 1.0, 0.45], true),  // a duplicate of chair 0: unmatched
            object(2, 56, [3.0, 1.3, 0.45], false), // chair 1: error 0.3, unverified
            object(3, 63, [5.0, 6.0, 0.9], true),   // laptop 1 m off: unmatched
            object(4, 0, [1.0, 1.0, 0.45], true),   // wrong class at chair 0: unmatched
            rejected,                               // left out although it would match
            tentative,                              // likewise
        ];
        let r = evaluate(&objects, &truth, &seen);
        assert_eq!((r.ground_truth_count, r.seen_count, r.detected, r.low_confidence, r.verified), (4, 3, 5, 1, 4));
        assert_eq!((r.tentative, r.rejected, r.true_positives, r.verified_true_positives), (1, 1, 2, 1));
        assert_eq!(r.precision, Some(0.4));
        assert_eq!(r.recall, Some(0.5));
        assert_eq!(r.recall_seen, Some(2.0 / 3.0));
        assert_eq!(r.verified_precision, Some(0.25));
        assert_eq!(r.verified_recall, Some(0.25));
        assert!((r.mean_localisation_error_m.unwrap() - 0.2).abs() < 1e-12);
        assert!((r.max_localisation_error_m.unwrap() - 0.3).abs() < 1e-12);
    }

    #[test]
    fn matching_is_one_to_one_and_nearest_first() {
        // Two objects near one ground-truth object and one farther: the nearest wins, the other
        // takes the second ground-truth object it can reach.
        let truth = [(56, [0.0, 0.0, 0.0]), (56, [0.6, 0.0, 0.0])];
        let objects = [object(0, 56, [0.35, 0.0, 0.0], true), object(1, 56, [0.05, 0.0, 0.0], true)];
        let r = evaluate(&objects, &truth, &[]);
        assert_eq!(r.true_positives, 2);
        assert!((r.mean_localisation_error_m.unwrap() - 0.15).abs() < 1e-12);
        assert_eq!((r.seen_count, r.recall_seen), (0, None));
    }

    #[test]
    fn an_empty_map_has_no_precision_and_zero_recall() {
        let r = evaluate(&[], &[(56, [0.0; 3])], &[true]);
        assert_eq!(
            (r.precision, r.recall, r.recall_seen, r.mean_localisation_error_m),
            (None, Some(0.0), Some(0.0), None)
        );
        let json = serde_json::to_value(&r).unwrap();
        assert!(json["precision"].is_null() && json["recall"] == 0.0);
    }
}
