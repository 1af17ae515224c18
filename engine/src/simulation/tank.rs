//! The open tank: a scene's `[walls]` are a box open at the top, so spray may fly over a
//! side wall and land outside. [`Tank`] tells such spray from a leak through a wall, and
//! takes out of the flow what fell beyond the walls' reach.

use crate::scene::Scene;
use nalgebra::Vector2;

/// What [`Tank::change`] finds for a particle: (its id, over the top of a side wall,
/// leaves the flow now).
pub(crate) type Change = (usize, bool, bool);

/// The tank's inner box and, per particle id, who flew over its walls.
#[derive(Clone, Debug)]
pub(crate) struct Tank {
    /// Lower-left inner corner, m.
    lo: Vector2<f64>,
    /// Upper-right inner corner, m.
    hi: Vector2<f64>,
    /// The walls' thickness, m (layers × Δx, as laid out).
    thickness: f64,
    /// How many wall layers were laid out.
    pub layers: usize,
    /// Per particle id: left the tank over the top of a side wall (outside the side
    /// walls while above their top), cleared when back inside the tank.
    over_top: Vec<bool>,
    /// Per particle id: flew over a side wall and fell beyond the reach of the walls:
    /// out of the flow for good, frozen where it left.
    left: Vec<bool>,
    /// How many particles have left.
    n_left: usize,
}

impl Tank {
    /// The scene's tank (None without walls) for `n_fluid` particles, with the walls laid
    /// out at spacing `dx` in `layers` layers.
    pub fn of(scene: &Scene, n_fluid: usize, dx: f64, layers: usize) -> Option<Tank> {
        let w = scene.file.walls.as_ref()?;
        Some(Tank {
            lo: Vector2::from(w.min),
            hi: Vector2::from(w.max),
            thickness: layers as f64 * dx,
            layers,
            over_top: vec![false; n_fluid],
            left: vec![false; n_fluid],
            n_left: 0,
        })
    }

    /// Update the record (every step: a particle needs several steps to cross the walls'
    /// thickness, so none passes over a wall unseen) and take out of the flow the
    /// particles that flew over a side wall and then fell beyond the reach of every wall
    /// particle (the walls' thickness plus the neighbour lists' radius, `support` +
    /// `skin`, outside the tank): the tank is open, so such spray never comes back, and left to itself a
    /// cluster of two or three particles holds a tension nothing resists (measured:
    /// −234 kPa, density −23%, orbiting at 10–20 m/s until one reached the sound speed and
    /// stopped the sph dam break at t = 1.686 s). Returns whether a particle left now.
    pub fn track(&mut self, x: &[Vector2<f64>], id: &[u32], support: f64, skin: f64) -> bool {
        let reach = self.reach(support, skin);
        let me = &*self;
        // each half read on the thread that updates it (see `halves`); what changes (a
        // few particles beside the walls, most steps none) is applied after, in slot
        // order: each id appears once, so the order changes nothing
        let changes = crate::par::halves_reduce(
            x.len(),
            (x, id),
            |_, (x, id)| {
                let mut changes = Vec::new();
                for (x, &id) in x.iter().zip(id) {
                    me.change(*x, id, reach, &mut changes);
                }
                changes
            },
            |mut a, b| {
                a.extend(b);
                a
            },
        );
        self.apply(changes)
    }

    /// How far outside the tank a particle that went over a side wall leaves the flow:
    /// the walls' thickness plus `support` + `skin`.
    pub fn reach(&self, support: f64, skin: f64) -> f64 {
        self.thickness + support + skin
    }

    /// [`Tank::track`]'s test of one particle (id `id` at `x`; `reach` from
    /// [`Tank::reach`]): what changes for it, if anything, pushed on `changes` as (id,
    /// over the top, leaves now).
    #[inline(always)]
    pub fn change(&self, x: Vector2<f64>, id: u32, reach: f64, changes: &mut Vec<Change>) {
        let (lo, hi) = (self.lo, self.hi);
        let beside = x.x < lo.x || x.x > hi.x;
        let k = id as usize;
        if !beside && x.y >= lo.y {
            // inside the tank (nearly every particle): back from over the top if it
            // was, and nobody leaves from here
            if self.over_top[k] {
                changes.push((k, false, false));
            }
            return;
        }
        let over = (beside && x.y > hi.y) || self.over_top[k];
        let away = x.x < lo.x - reach || x.x > hi.x + reach || x.y < lo.y - reach;
        let leaves = over && away && !self.left[k];
        if over != self.over_top[k] || leaves {
            changes.push((k, over, leaves));
        }
    }

    /// Apply [`Tank::change`]'s changes (each id at most once); returns whether a
    /// particle left now.
    pub fn apply(&mut self, changes: Vec<Change>) -> bool {
        let mut newly = false;
        for (k, over, leaves) in changes {
            self.over_top[k] = over;
            if leaves {
                self.left[k] = true;
                self.n_left += 1;
                newly = true;
            }
        }
        newly
    }

    /// Has particle `id` left the flow?
    #[inline]
    pub fn has_left(&self, id: u32) -> bool {
        self.left[id as usize]
    }

    /// How many particles have left the flow.
    pub fn left(&self) -> usize {
        self.n_left
    }

    /// Particles outside the tank (by more than `tol`): (escaped through a wall, over the
    /// top of a side wall).
    pub fn outside(&self, x: &[Vector2<f64>], id: &[u32], tol: f64) -> (usize, usize) {
        let (mut escaped, mut overtopped) = (0, 0);
        for (p, &id) in x.iter().zip(id) {
            if p.x < self.lo.x - tol || p.x > self.hi.x + tol || p.y < self.lo.y - tol {
                if self.over_top[id as usize] {
                    overtopped += 1;
                } else {
                    escaped += 1;
                }
            }
        }
        (escaped, overtopped)
    }
}
