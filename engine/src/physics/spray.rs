//! Spray: fluid particles in small clusters cut off from the rest of the fluid and from
//! the walls, which fly ballistically.
//!
//! A cluster is a connected set of fluid particles, two particles being connected when
//! they lie within each other's kernel support. A cluster of at most
//! [`max_cluster`] particles (half the number a full support holds on the lattice) that
//! no wall particle reaches is a drop smaller than the resolution: its continuity
//! density and its pressure mean nothing (no particle around it resists a tension),
//! and left to SPH such a cluster holds whatever tension it flew off with — measured
//! on the fpm dam break at Δx = 0.015 m: three particles above the surge, density
//! 668 → 267 kg/m³, pressure −280 kPa (the Tait equation's floor), orbiting each other
//! until one reached the sound speed at t = 1.692 s. The engine therefore lets spray
//! fly: only the body force acts on its particles, their density is held at ρ0
//! (pressure 0, a drop at the ambient pressure), their momentum changes by gravity
//! alone — the forces inside a cluster are internal and cannot move its centre of mass
//! anyway — and the cluster moves as one body, every member at its centre-of-mass
//! velocity ([`Clusters::move_together`]). Without that last rule the members, free of
//! each other, can fly through one another, and the cluster rejoins the flow with two
//! particles almost on top of each other (measured: the kgf dam break at Δx = 0.01 m
//! stopped at t = 1.050 s, a released cluster's density falling to 700 kg/m³ within
//! 2 ms). No particle outside a cluster is within the support of one inside it, so
//! dropping the cluster's internal forces changes no other particle's rates.
//!
//! **When**: clusters are found at each neighbour search ([`Clusters::find`], from the
//! counts the search makes in its own distance tests, so it costs no pass over the
//! lists), and every step in between a cluster that has come within the support of
//! other fluid, another cluster or a wall is part of the flow again at once
//! ([`Clusters::release_touched`], a pass over the spray alone). A cluster that breaks
//! off between two searches flies from the next search on (a few steps later: the
//! lists last while the particles move less than the skin, 0.45h).

use crate::neighbours::Neighbours;
use crate::space::Space;
use nalgebra::Vector2;

/// The largest spray cluster for a support radius `support` and spacing `dx`: half the
/// lattice count of a full support, π support²/Δx² / 2 (10 for the cubic spline at
/// h = 1.3Δx, 56 for the quintic at h = 2Δx), at least 1.
pub fn max_cluster(support: f64, dx: f64) -> usize {
    ((0.5 * std::f64::consts::PI * support * support / (dx * dx)) as usize).max(1)
}

/// No cluster.
const NONE: u32 = u32::MAX;

/// The spray clusters of the fluid particles (slots `0..n_fluid`).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Clusters {
    /// Per fluid slot: the particle's cluster, or [`NONE`].
    cluster: Vec<u32>,
    /// The slots of the spray particles.
    members: Vec<usize>,
}

impl Clusters {
    /// No spray among `n_fluid` particles.
    pub fn none(n_fluid: usize) -> Self {
        Clusters {
            cluster: vec![NONE; n_fluid],
            members: Vec::new(),
        }
    }

    /// Is fluid slot `i` spray?
    #[inline]
    pub fn is_spray(&self, i: usize) -> bool {
        self.cluster[i] != NONE
    }

    /// The slots of the spray particles.
    pub fn members(&self) -> &[usize] {
        &self.members
    }

    /// The clusters, each as the slots of its members.
    pub fn groups(&self) -> impl Iterator<Item = &[usize]> {
        self.members
            .chunk_by(|&a, &b| self.cluster[a] == self.cluster[b])
    }

    /// Move each cluster as one body: every member takes the cluster's centre-of-mass
    /// velocity (momentum is conserved; the relative motion, which nothing inside a
    /// cluster resists, is given up).
    pub fn move_together(&self, mass: &[f64], v: &mut [Vector2<f64>]) {
        for g in self.groups() {
            let m: f64 = g.iter().map(|&i| mass[i]).sum();
            let p: Vector2<f64> = g.iter().map(|&i| v[i] * mass[i]).sum();
            let u = p / m;
            for &i in g {
                v[i] = u;
            }
        }
    }

    /// Per fluid slot: spray or not.
    pub fn flags(&self) -> Vec<bool> {
        self.cluster.iter().map(|&c| c != NONE).collect()
    }

    /// The clusters of at most `max` fluid particles (`0..n_fluid` of `x`; walls after
    /// them), connected within `support`, with no wall particle within `support` of any
    /// member. `nb` must hold every pair within `support` (lists may be longer);
    /// `counts[i]` is i's number of neighbours, fluid or wall, within `support`
    /// ([`Neighbours::search_counting`] with `inner = support`). Particles with
    /// `out[i]` (taken out of the flow; an empty `out` for none) belong to no cluster,
    /// and neither does any particle connected to one. Separations in `space`.
    #[allow(clippy::too_many_arguments)]
    pub fn find(
        x: &[Vector2<f64>],
        nb: &Neighbours,
        n_fluid: usize,
        support: f64,
        max: usize,
        counts: &[u32],
        out: &[bool],
        space: Space,
    ) -> Self {
        let r2 = support * support;
        let within = |i: usize, j: usize| space.separation_of(x[j], x[i]).norm_squared() < r2;
        // a particle with `max` neighbours either touches a wall or is in a cluster of
        // more than `max`; below that the list tells (walls are `n_fluid..`)
        let open: Vec<bool> = (0..n_fluid)
            .map(|i| {
                !out.get(i).copied().unwrap_or(false)
                    && (counts[i] as usize) < max
                    && !nb
                        .of(i)
                        .iter()
                        .any(|&j| j as usize >= n_fluid && within(i, j as usize))
            })
            .collect();
        let mut found = Clusters::none(n_fluid);
        // 0: not visited, 1: visited, in the walk under way or a spray cluster, 2:
        // visited, in a cluster that is not spray
        let mut state = vec![0u8; n_fluid];
        let mut walk = Vec::new();
        let mut stack = Vec::new();
        let mut next_id = 0u32;
        for start in 0..n_fluid {
            if !open[start] || state[start] != 0 {
                continue;
            }
            walk.clear();
            stack.clear();
            stack.push(start);
            state[start] = 1;
            let mut ok = true;
            'walk: while let Some(i) = stack.pop() {
                walk.push(i);
                for &j in nb.of(i) {
                    let j = j as usize;
                    if j == i || j >= n_fluid || !within(i, j) {
                        continue;
                    }
                    match state[j] {
                        1 => continue,
                        2 => {
                            ok = false;
                            break 'walk;
                        }
                        _ => {}
                    }
                    if !open[j] || walk.len() + stack.len() >= max {
                        ok = false;
                        break 'walk;
                    }
                    state[j] = 1;
                    stack.push(j);
                }
            }
            if ok {
                for &i in &walk {
                    found.cluster[i] = next_id;
                    found.members.push(i);
                }
                next_id += 1;
            } else {
                // everything reached so far is in a cluster that is not spray
                for &i in walk.iter().chain(&stack) {
                    state[i] = 2;
                }
            }
        }
        found
    }

    /// Return to the flow every cluster that has come within `support` of a fluid
    /// particle outside it (another cluster included) or of a wall particle (`nb` as
    /// for [`Clusters::find`]). Returns how many particles were released.
    pub fn release_touched(
        &mut self,
        x: &[Vector2<f64>],
        nb: &Neighbours,
        n_fluid: usize,
        support: f64,
        space: Space,
    ) -> usize {
        let r2 = support * support;
        let mut touched: Vec<u32> = Vec::new();
        for &i in &self.members {
            let c = self.cluster[i];
            let foreign = nb.of(i).iter().any(|&j| {
                let j = j as usize;
                j != i
                    && (j >= n_fluid || self.cluster[j] != c)
                    && space.separation_of(x[j], x[i]).norm_squared() < r2
            });
            // (two clusters that meet both see a foreign particle: the lists are
            // symmetric, every particle searching the same radius)
            if foreign {
                touched.push(c);
            }
        }
        if touched.is_empty() {
            return 0;
        }
        touched.sort_unstable();
        touched.dedup();
        let before = self.members.len();
        let cluster = &mut self.cluster;
        self.members.retain(|&i| {
            let keep = touched.binary_search(&cluster[i]).is_err();
            if !keep {
                cluster[i] = NONE;
            }
            keep
        });
        before - self.members.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn find(
        x: &[Vector2<f64>],
        n_fluid: usize,
        support: f64,
        max: usize,
    ) -> (Neighbours, Clusters) {
        // lists longer than the support, as the engine's are (Verlet skin)
        let radius = vec![1.4 * support; x.len()];
        let (nb, counts) = Neighbours::search_counting(x, &radius, n_fluid, support);
        let c = Clusters::find(x, &nb, n_fluid, support, max, &counts, &[], Space::OPEN);
        // the members list and the flags agree
        let flagged: Vec<usize> = (0..n_fluid).filter(|&i| c.is_spray(i)).collect();
        let mut members = c.members().to_vec();
        members.sort_unstable();
        assert_eq!(members, flagged);
        (nb, c)
    }

    #[test]
    fn small_free_clusters_are_spray_and_nothing_else_is() {
        let dx = 0.01;
        let support = 2.6 * dx;
        let max = max_cluster(support, dx);
        assert_eq!(max, 10);
        let mut x = Vec::new();
        // a 10 × 10 block (the bulk)
        for i in 0..10 {
            for j in 0..10 {
                x.push(Vector2::new(i as f64 * dx, j as f64 * dx));
            }
        }
        // a pair far from everything: spray
        x.push(Vector2::new(0.5, 0.5));
        x.push(Vector2::new(0.5 + 1.5 * dx, 0.5));
        // a single particle just beyond the block's support: spray
        x.push(Vector2::new(9.0 * dx + 1.01 * support, 5.0 * dx));
        // a single particle just within the block's support: part of the block
        x.push(Vector2::new(5.0 * dx, 9.0 * dx + 0.99 * support));
        // a chain of `max` particles: spray; one of `max + 1`: not
        for k in 0..max {
            x.push(Vector2::new(1.0 + k as f64 * 2.0 * dx, 0.0));
        }
        for k in 0..=max {
            x.push(Vector2::new(1.0 + k as f64 * 2.0 * dx, 0.3));
        }
        // a pair near a wall particle: held by the wall
        x.push(Vector2::new(0.5, 0.9));
        x.push(Vector2::new(0.5 + dx, 0.9));
        let n_fluid = x.len();
        x.push(Vector2::new(0.5 + dx + 0.9 * support, 0.9));
        let s = find(&x, n_fluid, support, max).1.flags();
        assert!(s[..100].iter().all(|&b| !b), "the block is not spray");
        assert!(s[100] && s[101], "the far pair is spray");
        assert!(s[102], "the particle beyond the support is spray");
        assert!(
            !s[103],
            "the particle within the support belongs to the block"
        );
        let chain = 104;
        assert!(s[chain..chain + max].iter().all(|&b| b), "a chain of max");
        let long = chain + max;
        assert!(
            s[long..=long + max].iter().all(|&b| !b),
            "a chain of max + 1 is not spray"
        );
        assert!(
            !s[n_fluid - 2] && !s[n_fluid - 1],
            "the wall holds the pair"
        );
        // a particle out of the flow is in no cluster, nor is one connected to it
        let radius = vec![1.4 * support; x.len()];
        let (nb, counts) = Neighbours::search_counting(&x, &radius, n_fluid, support);
        let mut out = vec![false; n_fluid];
        out[100] = true;
        let c = Clusters::find(&x, &nb, n_fluid, support, max, &counts, &out, Space::OPEN);
        assert!(!c.is_spray(100) && !c.is_spray(101) && c.is_spray(102));
    }

    #[test]
    fn the_clusters_do_not_depend_on_the_walk_order() {
        // a chain of max + 1 walked from either end, or from the middle, is never
        // spray; the same chain cut in two (a gap wider than the support) is two sprays
        let dx = 0.01;
        let support = 2.6 * dx;
        let max = 4;
        let chain: Vec<Vector2<f64>> = (0..=max)
            .map(|k| Vector2::new(k as f64 * 2.0 * dx, 0.0))
            .collect();
        for rot in 0..chain.len() {
            let mut x = chain.clone();
            x.rotate_left(rot);
            assert!(find(&x, x.len(), support, max).1.members().is_empty());
        }
        let mut cut = chain.clone();
        for p in &mut cut[2..] {
            p.x += support;
        }
        let (_, c) = find(&cut, cut.len(), support, max);
        assert_eq!(c.members().len(), cut.len());
        assert_ne!(c.cluster[0], c.cluster[4], "two clusters");
        let groups: Vec<Vec<usize>> = c.groups().map(|g| g.to_vec()).collect();
        assert_eq!(groups.len(), 2);
        // moving together: each cluster at its centre-of-mass velocity
        let mass: Vec<f64> = (0..cut.len()).map(|k| 1.0 + k as f64).collect();
        let mut v: Vec<Vector2<f64>> = (0..cut.len())
            .map(|k| Vector2::new(k as f64, -(k as f64) * 0.5))
            .collect();
        let momentum = |v: &[Vector2<f64>], g: &[usize]| -> Vector2<f64> {
            g.iter().map(|&i| v[i] * mass[i]).sum()
        };
        let before: Vec<Vector2<f64>> = groups.iter().map(|g| momentum(&v, g)).collect();
        c.move_together(&mass, &mut v);
        for (g, p) in groups.iter().zip(&before) {
            assert!((momentum(&v, g) - p).norm() < 1e-12, "momentum kept");
            assert!(g.iter().all(|&i| v[i] == v[g[0]]), "one velocity");
        }
        assert_ne!(v[groups[0][0]], v[groups[1][0]]);
    }

    #[test]
    fn a_cluster_that_touches_fluid_or_a_wall_is_released_with_what_it_touched() {
        let dx = 0.01;
        let support = 2.6 * dx;
        let max = 10;
        // a 6 × 6 block, three pairs far apart, one wall particle far away
        let mut x: Vec<Vector2<f64>> = (0..36)
            .map(|k| Vector2::new((k % 6) as f64 * dx, (k / 6) as f64 * dx))
            .collect();
        for y in [0.3, 0.6, 0.9] {
            x.push(Vector2::new(0.5, y));
            x.push(Vector2::new(0.5 + dx, y));
        }
        let n_fluid = x.len();
        x.push(Vector2::new(2.0, 2.0));
        let (_, mut c) = find(&x, n_fluid, support, max);
        assert_eq!(c.members().len(), 6);
        let radius = vec![1.4 * support; x.len()];
        let release = |x: &[Vector2<f64>], c: &mut Clusters| {
            let nb = Neighbours::search_with_sources(x, &radius, n_fluid);
            c.release_touched(x, &nb, n_fluid, support, Space::OPEN)
        };
        // nothing touched: nothing released
        assert_eq!(release(&x, &mut c), 0);
        // the first pair falls within the block's support: released, the others fly on
        x[36] = Vector2::new(5.0 * dx + 0.9 * support, 0.0);
        x[37] = x[36] + Vector2::new(dx, 0.0);
        assert_eq!(release(&x, &mut c), 2);
        assert!(!c.is_spray(36) && !c.is_spray(37) && c.is_spray(38) && c.is_spray(41));
        // the second pair meets the third: both released
        x[38] = Vector2::new(0.5, 0.9 - 0.9 * support);
        x[39] = x[38] + Vector2::new(dx, 0.0);
        assert_eq!(release(&x, &mut c), 4);
        assert!(c.members().is_empty());
        // a wall releases a cluster too
        let (_, mut c) = find(&x, n_fluid, support, max);
        assert!(c.is_spray(40));
        x[40] = Vector2::new(2.0 - 0.9 * support, 2.0);
        x[41] = x[40] - Vector2::new(dx, 0.0);
        assert!(release(&x, &mut c) >= 2 && !c.is_spray(40) && !c.is_spray(41));
    }
}
