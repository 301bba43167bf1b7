//! Workspace regions: the poses of a recording divided into K compact parts of the
//! workspace, so that a fold which holds one part out asks the fit to extrapolate to a
//! region it never saw, as a calibration is used later. Random-pose recordings have no
//! pose groups of their own (one pose a group), and a split of whole groups of one pose
//! each is a random split: it measures interpolation only.
//!
//! A pose is described by where its flange is and by its joint configuration, weighed
//! equally: the flange position divided by the positions' RMS radius about their centroid,
//! and every joint that moves divided by its own spread and by the square root of the
//! number of moving joints (so each half has a total variance of one). The units (whole
//! pose groups, or single poses) are clustered by seeded k-means++ with Lloyd iterations.

use cablecal_model::kinematics::{Link, flange_pose};
use cablecal_model::point::Point;
use cablecal_model::rng::Rng;

/// The features of every point (see the module doc), in the points' order.
pub fn pose_features(links: &[Link], points: &[Point]) -> Vec<Vec<f64>> {
    let positions: Vec<[f64; 3]> = points
        .iter()
        .map(|p| {
            let o = flange_pose(links, &p.q).origin;
            [o.x, o.y, o.z]
        })
        .collect();
    let joints = points.first().map_or(0, |p| p.q.len());
    let columns: Vec<Vec<f64>> = (0..joints)
        .map(|j| points.iter().map(|p| p.q[j]).collect())
        .collect();
    let centre = mean_rows(positions.iter().map(|p| p.as_slice()), 3);
    let radius = rms(positions
        .iter()
        .map(|p| (0..3).map(|k| (p[k] - centre[k]).powi(2)).sum::<f64>()));
    let spreads: Vec<(f64, f64)> = columns.iter().map(|c| mean_and_sd(c)).collect();
    let moving = spreads.iter().filter(|s| s.1 > 0.0).count().max(1) as f64;
    points
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let mut f: Vec<f64> = (0..3)
                .map(|k| scaled(positions[i][k] - centre[k], radius))
                .collect();
            for (j, &(mean, sd)) in spreads.iter().enumerate() {
                if sd > 0.0 {
                    f.push((p.q[j] - mean) / (sd * moving.sqrt()));
                }
            }
            f
        })
        .collect()
}

/// `v / scale`, or 0 where the scale is 0 (every pose at one place).
fn scaled(v: f64, scale: f64) -> f64 {
    if scale > 0.0 { v / scale } else { 0.0 }
}

fn rms(squares: impl Iterator<Item = f64>) -> f64 {
    let (sum, n) = squares.fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
    (sum / n.max(1) as f64).sqrt()
}

fn mean_and_sd(values: &[f64]) -> (f64, f64) {
    let n = values.len().max(1) as f64;
    let mean = values.iter().sum::<f64>() / n;
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
    (mean, var.sqrt())
}

/// The mean of `rows` (each of length `dim`).
fn mean_rows<'a>(rows: impl Iterator<Item = &'a [f64]>, dim: usize) -> Vec<f64> {
    let mut sum = vec![0.0; dim];
    let mut n = 0usize;
    for r in rows {
        for (s, v) in sum.iter_mut().zip(r) {
            *s += v;
        }
        n += 1;
    }
    sum.iter().map(|s| s / n.max(1) as f64).collect()
}

fn distance2(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum()
}

/// The region of every unit in `units` (feature rows): `k` clusters (at most one per
/// unit) by k-means++ seeded with `seed`, numbered by their first unit, so the same input
/// gives the same regions.
pub fn cluster(units: &[Vec<f64>], k: usize, seed: u64) -> Vec<usize> {
    let k = k.min(units.len()).max(1);
    if units.is_empty() {
        return Vec::new();
    }
    let mut centres = seed_centres(units, k, seed);
    let mut label = vec![0usize; units.len()];
    for _ in 0..100 {
        let changed = assign(units, &centres, &mut label);
        update_centres(units, &label, &mut centres);
        if !changed {
            break;
        }
    }
    renumber(&label)
}

/// k-means++ starting centres.
fn seed_centres(units: &[Vec<f64>], k: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut rng = Rng::new(seed);
    let mut centres = vec![units[rng.below(units.len())].clone()];
    let mut nearest: Vec<f64> = units.iter().map(|u| distance2(u, &centres[0])).collect();
    while centres.len() < k {
        let total: f64 = nearest.iter().sum();
        let next = if total > 0.0 {
            let mut pick = rng.uniform() * total;
            let mut chosen = units.len() - 1;
            for (i, d) in nearest.iter().enumerate() {
                if pick < *d {
                    chosen = i;
                    break;
                }
                pick -= d;
            }
            chosen
        } else {
            centres.len()
        };
        centres.push(units[next].clone());
        for (d, u) in nearest.iter_mut().zip(units) {
            *d = d.min(distance2(u, &centres[centres.len() - 1]));
        }
    }
    centres
}

/// Puts every unit in its nearest centre's cluster; whether any label changed.
fn assign(units: &[Vec<f64>], centres: &[Vec<f64>], label: &mut [usize]) -> bool {
    let mut changed = false;
    for (u, l) in units.iter().zip(label.iter_mut()) {
        let best = (0..centres.len())
            .min_by(|&a, &b| distance2(u, &centres[a]).total_cmp(&distance2(u, &centres[b])))
            .unwrap_or(0);
        changed |= best != *l;
        *l = best;
    }
    changed
}

/// Every centre to the mean of its units; an empty cluster takes the unit farthest from
/// its own centre.
fn update_centres(units: &[Vec<f64>], label: &[usize], centres: &mut [Vec<f64>]) {
    let dim = units[0].len();
    for (c, centre) in centres.iter_mut().enumerate() {
        let members = units
            .iter()
            .zip(label)
            .filter(|(_, l)| **l == c)
            .map(|(u, _)| u.as_slice());
        let mean = mean_rows(members, dim);
        if label.contains(&c) {
            *centre = mean;
        }
    }
    for c in 0..centres.len() {
        if !label.contains(&c) {
            let far = (0..units.len())
                .max_by(|&a, &b| {
                    distance2(&units[a], &centres[label[a]])
                        .total_cmp(&distance2(&units[b], &centres[label[b]]))
                })
                .unwrap_or(0);
            centres[c] = units[far].clone();
        }
    }
}

/// Labels renumbered by first appearance (0, 1, ...), so absent ones leave no gap.
pub fn renumber(label: &[usize]) -> Vec<usize> {
    let mut map: Vec<Option<usize>> = vec![None; label.iter().max().map_or(0, |m| m + 1)];
    let mut next = 0;
    label
        .iter()
        .map(|&l| {
            *map[l].get_or_insert_with(|| {
                next += 1;
                next - 1
            })
        })
        .collect()
}

/// The region of every point: `k` regions of whole units, where `unit[i]` is point i's
/// unit (its pose group, or the point itself), each unit described by the mean of its
/// points' features.
pub fn regions_of_units(features: &[Vec<f64>], unit: &[usize], k: usize, seed: u64) -> Vec<usize> {
    let units = unit.iter().max().map_or(0, |m| m + 1);
    let dim = features.first().map_or(0, Vec::len);
    let mut sums = vec![(vec![0.0; dim], 0usize); units];
    for (f, &u) in features.iter().zip(unit) {
        for (s, v) in sums[u].0.iter_mut().zip(f) {
            *s += v;
        }
        sums[u].1 += 1;
    }
    let present: Vec<usize> = (0..units).filter(|&u| sums[u].1 > 0).collect();
    let rows: Vec<Vec<f64>> = present
        .iter()
        .map(|&u| sums[u].0.iter().map(|s| s / sums[u].1 as f64).collect())
        .collect();
    let labels = cluster(&rows, k, seed);
    let mut region_of_unit = vec![0; units];
    for (&u, &l) in present.iter().zip(&labels) {
        region_of_unit[u] = l;
    }
    unit.iter().map(|&u| region_of_unit[u]).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn separated_blobs_become_one_region_each() {
        let mut units = Vec::new();
        for (cx, cy) in [(0.0, 0.0), (10.0, 0.0), (0.0, 10.0)] {
            for i in 0..20 {
                let t = i as f64 * 0.3;
                units.push(vec![cx + t.sin(), cy + t.cos()]);
            }
        }
        let labels = cluster(&units, 3, 7);
        for b in 0..3 {
            let first = labels[b * 20];
            assert!(labels[b * 20..b * 20 + 20].iter().all(|&l| l == first));
        }
        let mut distinct = labels.clone();
        distinct.sort_unstable();
        distinct.dedup();
        assert_eq!(distinct, vec![0, 1, 2]);
        assert_eq!(labels[0], 0, "numbered by first appearance");
        assert_eq!(cluster(&units, 3, 7), labels, "seeded");
    }

    #[test]
    fn never_more_regions_than_units_and_units_stay_whole() {
        assert_eq!(cluster(&[vec![1.0], vec![2.0]], 5, 0).len(), 2);
        let features: Vec<Vec<f64>> = (0..12).map(|i| vec![(i / 3) as f64 * 5.0]).collect();
        let unit: Vec<usize> = (0..12).map(|i| i / 3).collect();
        let r = regions_of_units(&features, &unit, 2, 1);
        for u in 0..4 {
            assert!(r[u * 3..u * 3 + 3].iter().all(|&x| x == r[u * 3]));
        }
        assert!(r.contains(&0) && r.contains(&1));
    }
}
