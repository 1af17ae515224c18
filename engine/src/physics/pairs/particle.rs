//! What a pairwise term reads of a particle, packed into one cache line ([`Particle`]),
//! and the packing of a state's fields into it.

use crate::physics::eos::Tait;
use crate::physics::{Fields, Particles};
use nalgebra::Vector2;

/// What a pairwise term reads of one particle, packed into one 64-byte cache line so a
/// neighbour costs one memory access instead of one per field (the lists visit the
/// neighbours in no particular order).
#[derive(Clone, Copy, Debug, Default)]
#[repr(C, align(64))]
pub struct Particle {
    /// Position.
    pub x: Vector2<f64>,
    /// Velocity.
    pub v: Vector2<f64>,
    /// Density ρ.
    pub rho: f64,
    /// p/ρ².
    pub p_rho2: f64,
    /// Mass.
    pub mass: f64,
    /// Volume m/ρ.
    pub volume: f64,
}

impl Particle {
    /// A fluid particle's packed entry, with its volume m/ρ set on the way (as
    /// [`pack_fluid`] sets it, and the Verlet step's fused loops).
    #[inline(always)]
    pub(crate) fn fluid(
        x: Vector2<f64>,
        v: Vector2<f64>,
        rho: f64,
        p: f64,
        mass: f64,
        volume: &mut f64,
    ) -> Self {
        *volume = mass / rho;
        Particle::of(x, v, rho, p, mass, *volume)
    }

    /// The packed particle of these fields (p/ρ² from the pressure).
    #[inline(always)]
    pub(super) fn of(
        x: Vector2<f64>,
        v: Vector2<f64>,
        rho: f64,
        p: f64,
        mass: f64,
        volume: f64,
    ) -> Self {
        Particle {
            x,
            v,
            rho,
            p_rho2: p / (rho * rho),
            mass,
            volume,
        }
    }
}

/// Pack the particles of a state into `out` (resized to fit).
pub fn pack(f: &Fields<'_>, out: &mut Vec<Particle>) {
    out.resize(f.x.len(), Particle::default());
    pack_from(f, 0, out);
}

/// Pack particles `first..` of `f` into `out[first..]`, in parallel.
fn pack_from(f: &Fields<'_>, first: usize, out: &mut [Particle]) {
    let r = first..out.len();
    let fields = (
        &f.x[r.clone()],
        &f.v[r.clone()],
        &f.rho[r.clone()],
        &f.p[r.clone()],
        &f.mass[r.clone()],
        &f.volume[r.clone()],
    );
    crate::par::halves(
        r.len(),
        (&mut out[first..], fields),
        |_, (out, (x, v, rho, p, mass, volume))| {
            let fields = x.iter().zip(v).zip(rho);
            let more = p.iter().zip(mass).zip(volume);
            for (o, (((x, v), rho), ((p, mass), volume))) in out.iter_mut().zip(fields.zip(more)) {
                *o = Particle::of(*x, *v, *rho, *p, *mass, *volume);
            }
        },
    );
}

/// Pack the fluid particles of `d` into `out` (resized to fit every particle), setting
/// on the way what the pack reads of them: with `eos`, the pressures from the densities
/// first, then the volumes m/ρ. The same values as those loops followed by [`pack`], in
/// one pass over the particles and one parallel loop instead of two or three (the
/// engine's force evaluation and the Verlet continuity pass; measured, see
/// docs/speed.md). The wall entries are left as they were: [`pack_walls`] packs them.
pub(crate) fn pack_fluid(d: &mut Particles, eos: Option<Tait>, out: &mut Vec<Particle>) {
    let nf = d.n_fluid;
    out.resize(d.x.len(), Particle::default());
    let (x, v, rho, mass) = (&d.x[..nf], &d.v[..nf], &d.rho[..nf], &d.mass[..nf]);
    let (p, volume) = (&mut d.p[..nf], &mut d.volume[..nf]);
    let arrays = (&mut out[..nf], p, volume, (x, v, rho, mass));
    crate::par::halves(nf, arrays, |_, (out, p, volume, (x, v, rho, mass))| {
        let mine = out.iter_mut().zip(p).zip(volume);
        let fields = x.iter().zip(v).zip(rho.iter().zip(mass));
        for (((o, p), vol), ((x, v), (rho, mass))) in mine.zip(fields) {
            // loop-invariant: the compiler unswitches the loop on it
            if let Some(eos) = &eos {
                *p = eos.pressure(*rho);
            }
            *o = Particle::fluid(*x, *v, *rho, *p, *mass, vol);
        }
    });
}

/// Pack the wall particles of `f` (slots `n_fluid..`) into `out`, which holds every
/// particle's entry ([`pack_fluid`] sized it).
pub fn pack_walls(f: &Fields<'_>, out: &mut [Particle]) {
    pack_from(f, f.n_fluid, out);
}

/// The particles of a state, packed (see [`pack`]).
pub fn packed_of(f: &Fields<'_>) -> Vec<Particle> {
    let mut out = Vec::new();
    pack(f, &mut out);
    out
}
