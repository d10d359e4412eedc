//! The exact Euclidean distance transform (Felzenszwalb and Huttenlocher's lower envelope of
//! parabolas, one pass per axis) and obstacle inflation.

use crate::GridGeometry;

/// The 1D squared-distance transform of `f` over the candidate positions `sites` (ascending;
/// the positions where `f` is finite): `out[q] = min over p in sites of (q - p)^2 + f[p]`.
/// `v` and `z` are scratch space of at least `sites.len()` and `sites.len() + 1` entries.
///
/// Everything is an integer and the intersections of the parabolas are kept as fractions
/// `(numerator, denominator)` with a positive denominator, compared by cross-multiplying: the
/// same envelope as floating-point division gives (distinct fractions with denominators up to
/// twice the row length lie far further apart than the rounding), without a division's latency
/// in the loop.
pub(crate) fn edt_1d(f: &[i64], sites: &[usize], out: &mut [i64], v: &mut [usize], z: &mut [(i64, i64)]) {
    let Some(&first) = sites.first() else {
        out.fill(i64::MAX);
        return;
    };
    // Where the parabolas of `q` and `p < q` intersect, as a fraction.
    let intersect = |q: usize, p: usize| {
        let (qi, pi) = (q as i64, p as i64);
        ((f[q] + qi * qi) - (f[p] + pi * pi), 2 * (qi - pi))
    };
    // Fractions with positive denominators: a / b <= c / d.
    let le = |(a, b): (i64, i64), (c, d): (i64, i64)| a * d <= c * b;
    // An intersection beyond every position, the upper end of the last parabola's interval.
    const END: (i64, i64) = (i64::MAX, 1);
    let mut k = 0usize;
    v[0] = first;
    z[1] = END;
    for &q in &sites[1..] {
        let mut s = intersect(q, v[k]);
        // The first parabola's interval starts at minus infinity: the loop stops at k = 0.
        while k > 0 && le(s, z[k]) {
            k -= 1;
            s = intersect(q, v[k]);
        }
        k += 1;
        v[k] = q;
        z[k] = s;
        z[k + 1] = END;
    }
    k = 0;
    for (q, o) in out.iter_mut().enumerate() {
        let qi = q as i64;
        // z[k + 1] < q; the end sentinel never is (its denominator is 1).
        while z[k + 1] != END && z[k + 1].0 < qi * z[k + 1].1 {
            k += 1;
        }
        let p = v[k];
        let d = qi - p as i64;
        *o = d * d + f[p];
    }
}

/// The distance in metres from each cell centre to the nearest cell where `is_site` is true
/// (0 on sites; `f32::INFINITY` everywhere when there is no site).
///
/// The first pass (along columns) is a distance to the nearest site in the same column, two
/// sweeps over the rows; the second (along rows) the lower envelope of the parabolas of the
/// cells that have a site in their column.
pub fn distance_transform(geometry: &GridGeometry, is_site: &[bool]) -> Vec<f32> {
    let (w, h) = (geometry.width, geometry.height);
    let mut result = vec![f32::INFINITY; w * h];
    if w == 0 || h == 0 {
        return result;
    }
    // Rows to the nearest site in the column: below (the forward sweep), then above.
    const NONE: u32 = u32::MAX;
    let mut gap = vec![NONE; w * h];
    let mut last = vec![NONE; w];
    for r in 0..h {
        let row = &is_site[r * w..(r + 1) * w];
        let out = &mut gap[r * w..(r + 1) * w];
        for c in 0..w {
            if row[c] {
                last[c] = r as u32;
            }
            if last[c] != NONE {
                out[c] = r as u32 - last[c];
            }
        }
    }
    last.fill(NONE);
    for r in (0..h).rev() {
        let row = &is_site[r * w..(r + 1) * w];
        let out = &mut gap[r * w..(r + 1) * w];
        for c in 0..w {
            if row[c] {
                last[c] = r as u32;
            }
            if last[c] != NONE {
                out[c] = out[c].min(last[c] - r as u32);
            }
        }
    }
    // Along each row.
    let (mut f, mut out, mut sites) = (vec![0i64; w], vec![0i64; w], Vec::with_capacity(w));
    let (mut v, mut z) = (vec![0usize; w], vec![(0i64, 1i64); w + 1]);
    for r in 0..h {
        sites.clear();
        for (c, &d) in gap[r * w..(r + 1) * w].iter().enumerate() {
            if d != NONE {
                f[c] = i64::from(d) * i64::from(d);
                sites.push(c);
            }
        }
        if sites.is_empty() {
            continue;
        }
        edt_1d(&f, &sites, &mut out, &mut v, &mut z);
        for (dst, d2) in result[r * w..(r + 1) * w].iter_mut().zip(&out) {
            *dst = ((*d2 as f64).sqrt() * geometry.resolution_m) as f32;
        }
    }
    result
}

/// Cells within `radius_m` (centre to centre) of an obstacle cell.
pub fn inflate(geometry: &GridGeometry, is_obstacle: &[bool], radius_m: f64) -> Vec<bool> {
    // The tolerance absorbs the single-precision distances.
    distance_transform(geometry, is_obstacle).iter().map(|d| f64::from(*d) <= radius_m + 1e-6).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn brute(g: &GridGeometry, sites: &[bool]) -> Vec<f32> {
        (0..g.n_cells())
            .map(|i| {
                let (c, r) = g.cell(i);
                sites
                    .iter()
                    .enumerate()
                    .filter(|(_, s)| **s)
                    .map(|(j, _)| {
                        let (sc, sr) = g.cell(j);
                        ((c as f64 - sc as f64).hypot(r as f64 - sr as f64) * g.resolution_m) as f32
                    })
                    .fold(f32::INFINITY, f32::min)
            })
            .collect()
    }

    #[test]
    fn a_single_site_gives_euclidean_distances() {
        let g = GridGeometry::new(0.05, [0.0, 0.0], 9, 7);
        let mut sites = vec![false; g.n_cells()];
        sites[g.index(2, 3)] = true;
        let d = distance_transform(&g, &sites);
        assert_eq!(d[g.index(2, 3)], 0.0);
        assert!((d[g.index(5, 7 - 1)] - (3.0f32.hypot(3.0) * 0.05)).abs() < 1e-6);
        assert!(distance_transform(&g, &vec![false; g.n_cells()]).iter().all(|v| v.is_infinite()));
    }

    #[test]
    fn inflation_marks_cells_within_the_radius() {
        let g = GridGeometry::new(0.1, [0.0, 0.0], 11, 11);
        let mut sites = vec![false; g.n_cells()];
        sites[g.index(5, 5)] = true;
        let inflated = inflate(&g, &sites, 0.2);
        assert!(inflated[g.index(7, 5)] && !inflated[g.index(8, 5)] && !inflated[g.index(7, 7)]);
    }

    /// The lower envelope with floating-point intersections, as the transform computed it
    /// before the integer one: the reference that the integer envelope must match exactly.
    fn edt_1d_float(f: &[f64], sites: &[usize], out: &mut [f64], v: &mut [usize], z: &mut [f64]) {
        let Some(&first) = sites.first() else {
            out.fill(f64::INFINITY);
            return;
        };
        let intersect =
            |q: usize, p: usize| ((f[q] + (q * q) as f64) - (f[p] + (p * p) as f64)) / (2.0 * (q as f64 - p as f64));
        let mut k = 0usize;
        v[0] = first;
        z[0] = f64::NEG_INFINITY;
        z[1] = f64::INFINITY;
        for &q in &sites[1..] {
            let mut s = intersect(q, v[k]);
            // z[0] is minus infinity, so this stops at k = 0 at the latest.
            while s <= z[k] {
                k -= 1;
                s = intersect(q, v[k]);
            }
            k += 1;
            v[k] = q;
            z[k] = s;
            z[k + 1] = f64::INFINITY;
        }
        k = 0;
        for (q, o) in out.iter_mut().enumerate() {
            while z[k + 1] < q as f64 {
                k += 1;
            }
            let p = v[k];
            let d = q as f64 - p as f64;
            *o = d * d + f[p];
        }
    }

    proptest! {
        #[test]
        fn the_integer_envelope_matches_the_floating_point_one_exactly(
            f in proptest::collection::vec(proptest::option::of(0u32..400), 1..300)
        ) {
            let sites: Vec<usize> = (0..f.len()).filter(|c| f[*c].is_some()).collect();
            let fi: Vec<i64> = f.iter().map(|d| d.map_or(0, |d| i64::from(d) * i64::from(d))).collect();
            let ff: Vec<f64> = fi.iter().map(|d| *d as f64).collect();
            let n = f.len();
            let (mut out_i, mut v, mut z) = (vec![0i64; n], vec![0usize; n], vec![(0i64, 1i64); n + 1]);
            let (mut out_f, mut zf) = (vec![0f64; n], vec![0f64; n + 1]);
            edt_1d(&fi, &sites, &mut out_i, &mut v, &mut z);
            edt_1d_float(&ff, &sites, &mut out_f, &mut v, &mut zf);
            if !sites.is_empty() {
                for (a, b) in out_i.iter().zip(&out_f) {
                    prop_assert_eq!(*a as f64, *b);
                }
            }
        }
    }

    proptest! {
        #[test]
        fn distance_transform_matches_brute_force(w in 1usize..14, h in 1usize..14, seed in any::<u64>()) {
            let g = GridGeometry::new(0.05, [0.0, 0.0], w, h);
            let sites: Vec<bool> = (0..g.n_cells()).map(|i| (seed.wrapping_mul(6364136223846793005).wrapping_add((i as u64).wrapping_mul(1442695040888963407)) >> 59) == 0).collect();
            let fast = distance_transform(&g, &sites);
            let slow = brute(&g, &sites);
            for (a, b) in fast.iter().zip(&slow) {
                prop_assert!((a.is_infinite() && b.is_infinite()) || (a - b).abs() < 1e-5, "{} vs {}", a, b);
            }
        }
    }
}
