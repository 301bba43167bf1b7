//! k-means clustering (k-means++ seeding, Lloyd iterations), shared by the RBF method's
//! centres and the pose groups of a plan or of synthetic data.

use crate::rng::Rng;

fn dist2(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum()
}

/// Index of the centre nearest to `p`.
pub fn nearest(p: &[f64], centres: &[Vec<f64>]) -> usize {
    centres
        .iter()
        .enumerate()
        .map(|(i, c)| (i, dist2(p, c)))
        .fold((0, f64::MAX), |a, b| if b.1 < a.1 { b } else { a })
        .0
}

/// Up to `k` centres of `points` (fewer when the points have fewer distinct values):
/// k-means++ seeding with `seed`, then ten Lloyd iterations. Deterministic for a seed.
pub fn kmeans(points: &[Vec<f64>], k: usize, seed: u64) -> Vec<Vec<f64>> {
    if points.is_empty() || k == 0 {
        return Vec::new();
    }
    let mut rng = Rng::new(seed);
    let mut centres = vec![points[rng.below(points.len())].clone()];
    while centres.len() < k {
        let d: Vec<f64> = points
            .iter()
            .map(|p| centres.iter().map(|c| dist2(p, c)).fold(f64::MAX, f64::min))
            .collect();
        let total: f64 = d.iter().sum();
        if total <= 0.0 {
            break;
        }
        let mut pick = rng.uniform() * total;
        let mut chosen = points.len() - 1;
        for (i, di) in d.iter().enumerate() {
            pick -= di;
            if pick <= 0.0 {
                chosen = i;
                break;
            }
        }
        centres.push(points[chosen].clone());
    }
    for _ in 0..10 {
        let mut sums = vec![vec![0.0; points[0].len()]; centres.len()];
        let mut counts = vec![0usize; centres.len()];
        for p in points {
            let best = nearest(p, &centres);
            counts[best] += 1;
            sums[best].iter_mut().zip(p).for_each(|(s, v)| *s += v);
        }
        for ((c, s), &n) in centres.iter_mut().zip(&sums).zip(&counts) {
            if n > 0 {
                *c = s.iter().map(|v| v / n as f64).collect();
            }
        }
    }
    centres
}

/// How many pose groups a plan of `n` poses is divided into: about √n, at least 2 and at
/// most 20, so that leaving one group out holds out a real region of wrist orientations
/// while each fold still trains on most of the data.
pub fn group_count(n: usize) -> usize {
    ((n as f64).sqrt().round() as usize)
        .clamp(2, 20)
        .min(n.max(1))
}

/// Pose groups: clusters of nearby wrist orientations. `poses` are joint vectors (any
/// unit), `spans` each joint's range in the same unit; the last three joints, scaled by
/// their spans, are clustered into `group_count(poses.len())` groups. Returns a dense
/// group index per pose, numbered in order of first appearance.
pub fn wrist_groups(poses: &[Vec<f64>], spans: &[f64], seed: u64) -> Vec<usize> {
    let wrist0 = spans.len().saturating_sub(3);
    let scaled: Vec<Vec<f64>> = poses
        .iter()
        .map(|q| {
            q[wrist0..]
                .iter()
                .zip(&spans[wrist0..])
                .map(|(v, s)| v / s.max(1e-12))
                .collect()
        })
        .collect();
    let centres = kmeans(&scaled, group_count(poses.len()), seed);
    let mut order: Vec<usize> = Vec::new();
    scaled
        .iter()
        .map(|p| {
            let c = nearest(p, &centres);
            match order.iter().position(|&o| o == c) {
                Some(i) => i,
                None => {
                    order.push(c);
                    order.len() - 1
                }
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn groups_never_mix_separated_wrist_blobs() {
        let mut poses = Vec::new();
        for i in 0..30 {
            let w = if i % 2 == 0 { 10.0 } else { -10.0 };
            let e = 0.01 * i as f64;
            poses.push(vec![e, -e, 0.0, w + e, w, w - e]);
        }
        let spans = vec![1.0; 6];
        let g = wrist_groups(&poses, &spans, 3);
        assert_eq!(g, wrist_groups(&poses, &spans, 3));
        assert_eq!(g.iter().max(), Some(&(group_count(30) - 1)));
        // No group mixes the two blobs.
        for (i, &gi) in g.iter().enumerate() {
            for (k, &gk) in g.iter().enumerate() {
                if gi == gk {
                    assert_eq!(i % 2, k % 2, "poses {i} and {k}");
                }
            }
        }
        assert_eq!(group_count(4), 2);
        assert_eq!(group_count(120), 11);
        assert_eq!(group_count(2000), 20);
    }
}
