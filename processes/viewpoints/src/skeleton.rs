//! The skeleton of the free space and its junctions (the coverage candidates of paper 4.2).
//!
//! Thinning is Zhang and Suen's two-subiteration algorithm (CACM 1984), run over a list of
//! border cells rather than the whole image, so its cost follows the area removed rather than
//! area times iterations. Zhang-Suen leaves 4-connected staircases (two cells thick in the
//! 8-connected sense); a final sequential pass deletes simple points (Yokoi connectivity
//! number 1) that are not end points, which leaves a skeleton one cell thick with the same
//! topology. A junction is a skeleton cell whose ring of 8 neighbours has three or more
//! separate runs of skeleton cells (the crossing number); adjacent junction cells are merged.

use vantage_grid::GridGeometry;

/// The ring of 8 neighbours of a cell as a bit mask, counter-clockwise from east: bit 0 east,
/// 1 north-east, 2 north, 3 north-west, 4 west, 5 south-west, 6 south, 7 south-east (north is
/// row + 1). Cells outside the grid are unset.
fn ring(g: &GridGeometry, img: &[bool], i: usize) -> u8 {
    const OFFSETS: [(i64, i64); 8] = [(1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1)];
    let (c, r) = g.cell(i);
    let mut bits = 0u8;
    for (k, (dc, dr)) in OFFSETS.iter().enumerate() {
        let (nc, nr) = (c as i64 + dc, r as i64 + dr);
        if g.contains(nc, nr) && img[g.index(nc as usize, nr as usize)] {
            bits |= 1 << k;
        }
    }
    bits
}

fn bit(b: u8, k: usize) -> bool {
    b & (1 << (k % 8)) != 0
}

/// The number of 0 -> 1 transitions around the ring (the crossing number).
fn crossing_number(b: u8) -> u32 {
    (0..8).filter(|&k| !bit(b, k) && bit(b, k + 1)).count() as u32
}

/// Yokoi's connectivity number for 8-connectivity: 1 for a simple point.
fn yokoi8(b: u8) -> i32 {
    let x = |k: usize| i32::from(!bit(b, k));
    [0usize, 2, 4, 6].iter().map(|&k| x(k) - x(k) * x(k + 1) * x(k + 2)).sum()
}

/// Zhang-Suen's deletion test for one subiteration (0 or 1).
fn zhang_suen_deletable(b: u8, sub: u8) -> bool {
    let n_set = b.count_ones();
    if !(2..=6).contains(&n_set) || crossing_number(b) != 1 {
        return false;
    }
    let (e, n, w, s) = (bit(b, 0), bit(b, 2), bit(b, 4), bit(b, 6));
    // P2 P4 P6 = 0 and P4 P6 P8 = 0, or P2 P4 P8 = 0 and P2 P6 P8 = 0 (P2 north, P4 east, ...).
    if sub == 0 { !(e && s && (n || w)) } else { !(n && w && (e || s)) }
}

/// The skeleton of `mask`: a subset of its cells one cell thick, with the same connected
/// components and holes (8-connected foreground).
pub fn skeleton(g: &GridGeometry, mask: &[bool]) -> Vec<bool> {
    let n = g.n_cells();
    let mut img = mask.to_vec();
    img.resize(n, false);
    // Candidates carry how many subiterations in a row they have failed without a neighbour
    // changing: after failing both, a cell cannot be deleted until a neighbour goes.
    let mut cand: Vec<(usize, u8)> = (0..n).filter(|&i| img[i] && ring(g, &img, i) != 0xff).map(|i| (i, 0)).collect();
    let mut stamp = vec![0u32; n];
    let mut generation = 0u32;
    let mut sub = 0u8;
    let mut idle = 0;
    let mut deleted = Vec::new();
    let mut kept = Vec::new();
    while !cand.is_empty() && idle < 2 {
        deleted.clear();
        kept.clear();
        for &(i, fails) in &cand {
            if !img[i] {
                continue;
            }
            if zhang_suen_deletable(ring(g, &img, i), sub) {
                deleted.push(i);
            } else if fails == 0 {
                kept.push(i);
            }
        }
        idle = if deleted.is_empty() { idle + 1 } else { 0 };
        for &i in &deleted {
            img[i] = false;
        }
        generation += 1;
        cand.clear();
        for &i in &deleted {
            for (j, _) in g.neighbours8(i) {
                if img[j] && stamp[j] != generation {
                    stamp[j] = generation;
                    cand.push((j, 0));
                }
            }
        }
        for &i in &kept {
            if stamp[i] != generation {
                stamp[i] = generation;
                cand.push((i, 1));
            }
        }
        sub ^= 1;
    }
    // Sequential 8-thinning: delete simple points that are not end points.
    let mut changed = true;
    let mut passes = 0;
    while changed && passes < 8 {
        changed = false;
        passes += 1;
        for i in 0..n {
            if !img[i] {
                continue;
            }
            let b = ring(g, &img, i);
            if b.count_ones() >= 2 && yokoi8(b) == 1 {
                img[i] = false;
                changed = true;
            }
        }
    }
    img
}

/// The end points of a skeleton: cells with exactly one skeleton neighbour.
pub fn end_points(g: &GridGeometry, skel: &[bool]) -> Vec<usize> {
    (0..g.n_cells()).filter(|&i| skel[i] && ring(g, skel, i).count_ones() == 1).collect()
}

/// The junctions of a skeleton: cells where three or more branches meet (crossing number of
/// at least 3), cells within two cells of each other merged into one (the cell nearest their
/// mean), ascending.
pub fn junctions(g: &GridGeometry, skel: &[bool]) -> Vec<usize> {
    let raw: Vec<usize> = (0..g.n_cells()).filter(|&i| skel[i] && crossing_number(ring(g, skel, i)) >= 3).collect();
    let clusters = crate::frontier::cluster_cells(g, &raw, 2.0 * std::f64::consts::SQRT_2 * g.resolution_m, 0);
    let mut out: Vec<usize> = clusters.iter().map(|c| c.candidate).collect();
    out.sort_unstable();
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A plus-shaped corridor: two 1.2 m wide corridors crossing at the centre of a 6 m square.
    fn plus(g: &GridGeometry) -> Vec<bool> {
        (0..g.n_cells())
            .map(|i| {
                let p = g.index_center(i);
                let (dx, dy) = ((p[0] - 3.0).abs(), (p[1] - 3.0).abs());
                (dx < 0.6 && p[1] > 0.2 && p[1] < 5.8) || (dy < 0.6 && p[0] > 0.2 && p[0] < 5.8)
            })
            .collect()
    }

    fn components(g: &GridGeometry, img: &[bool]) -> usize {
        let mut seen = vec![false; img.len()];
        let mut n = 0;
        for s in 0..img.len() {
            if !img[s] || seen[s] {
                continue;
            }
            n += 1;
            let mut stack = vec![s];
            seen[s] = true;
            while let Some(i) = stack.pop() {
                for (j, _) in g.neighbours8(i) {
                    if img[j] && !seen[j] {
                        seen[j] = true;
                        stack.push(j);
                    }
                }
            }
        }
        n
    }

    #[test]
    fn thinning_a_plus_shaped_corridor_gives_a_thin_connected_cross_with_one_junction() {
        let g = GridGeometry::new(0.05, [0.0, 0.0], 120, 120);
        let mask = plus(&g);
        let skel = skeleton(&g, &mask);
        assert!(skel.iter().zip(&mask).all(|(s, m)| !s || *m), "inside the mask");
        assert_eq!(components(&g, &skel), 1);
        // One cell thick: no 2 x 2 block of skeleton cells.
        for r in 0..g.height - 1 {
            for c in 0..g.width - 1 {
                let block = [g.index(c, r), g.index(c + 1, r), g.index(c, r + 1), g.index(c + 1, r + 1)];
                assert!(!block.iter().all(|&i| skel[i]), "2x2 block at {c},{r}");
            }
        }
        let js = junctions(&g, &skel);
        assert_eq!(js.len(), 1, "{:?}", js.iter().map(|&i| g.index_center(i)).collect::<Vec<_>>());
        let p = g.index_center(js[0]);
        assert!((p[0] - 3.0).hypot(p[1] - 3.0) < 0.15, "{p:?}");
        // Four branches end near the four ends of the corridors.
        let ends = end_points(&g, &skel);
        assert_eq!(ends.len(), 4, "{:?}", ends.iter().map(|&i| g.index_center(i)).collect::<Vec<_>>());
        for e in ends {
            let q = g.index_center(e);
            let d = (q[0] - 3.0).abs().max((q[1] - 3.0).abs());
            assert!(d > 2.0, "{q:?}");
        }
        // Along the axes, far from the crossing, the skeleton is the corridor's centre line.
        for x in [25usize, 95] {
            let rows: Vec<usize> = (0..g.height).filter(|&r| skel[g.index(x, r)]).collect();
            assert_eq!(rows.len(), 1, "column {x}: {rows:?}");
            assert!((g.cell_center(x, rows[0])[1] - 3.0).abs() <= 0.05);
        }
    }

    #[test]
    fn a_straight_corridor_has_no_junction_and_a_ring_keeps_its_hole() {
        let g = GridGeometry::new(0.05, [0.0, 0.0], 80, 40);
        let bar: Vec<bool> = (0..g.n_cells()).map(|i| (10..30).contains(&g.cell(i).1) && g.cell(i).0 > 3).collect();
        let skel = skeleton(&g, &bar);
        assert!(junctions(&g, &skel).is_empty());
        assert_eq!(end_points(&g, &skel).len(), 2);
        let ring_mask: Vec<bool> = (0..g.n_cells())
            .map(|i| {
                let (c, r) = g.cell(i);
                (5..35).contains(&r) && (5..75).contains(&c) && !((15..25).contains(&r) && (20..60).contains(&c))
            })
            .collect();
        let skel = skeleton(&g, &ring_mask);
        assert_eq!(components(&g, &skel), 1);
        assert!(end_points(&g, &skel).is_empty(), "a closed loop");
        // The hole is still enclosed: the skeleton crosses the column through the hole twice.
        let crossings = (0..g.height).filter(|&r| skel[g.index(40, r)]).count();
        assert_eq!(crossings, 2);
    }

    #[test]
    fn the_crossing_number_counts_branches() {
        // East and west set: a line, two branches.
        assert_eq!(crossing_number(0b0001_0001), 2);
        // North, east, south and west: four branches.
        assert_eq!(crossing_number(0b0101_0101), 4);
        assert_eq!(yokoi8(0b0101_0101), 0, "an interior point is not simple");
        assert_eq!(yokoi8(0b0001_0100), 1, "a staircase corner is simple");
        assert_eq!(yokoi8(0b0001_0001), 2, "a line cell is not simple");
    }
}
