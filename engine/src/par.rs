//! The engine's parallel helpers: two halves of a loop side by side on threads that wait
//! for each other without sleeping ([`join_awake`]), the per-particle loops split where
//! the pair table's ranges meet ([`halves`], [`RANGES`]). Below physics and simulation
//! alike: it knows threads and slices, nothing of particles' physics.

use std::sync::atomic::{AtomicBool, Ordering};

/// The fewest particles a thread takes of a per-particle loop (integration, equation of
/// state, packing, the checks): a loop in [`halves`] over at most this many, or one with
/// `with_min_len` of it over fewer than twice this, runs on one thread; a larger one is
/// split over the threads (results are the same either way: each particle's update is
/// its own, and the reductions are maxima). At 8,192 the default dam break
/// (5,000 particles) ran every such loop on one thread while the other waited: two
/// threads, eight interleaved rounds, sph median 1.06 s at 8,192, 1.07 at 2,048, 1.02 at
/// 1,024; one thread and 200,000 particles unchanged within the noise (42.4 against
/// 43.1 ms per step, three rounds).
pub const PARTICLES_PER_TASK: usize = 1024;

/// Particle ranges of a fused pass, each summed by one task into its own array and the
/// arrays added in order, so the result does not depend on the number of threads. Two:
/// the machines this is built for have 2 cores, and more ranges cost more in zeroing
/// and adding the arrays than they gain (measured, sph dam break to 0.5 s: 4 ranges
/// 7.1–7.5 s in the sweep, 2 ranges 5.8–6.6 s, the gathering pass 7.7 s).
pub const RANGES: usize = 2;

/// The particles of each of the [`RANGES`] ranges over `n` particles (the last may be
/// shorter): the pair table's and the fused passes' ranges, and where
/// [`halves`] splits the step's per-particle loops, so that each
/// thread updates the particles whose pairs it sums.
pub fn range_len(n: usize) -> usize {
    n.div_ceil(RANGES).max(1)
}

/// Take the pool's work as it appears until `done`, never sleeping (see `crate::simulation`'s helpers, which spin here too),
/// offering the core to the system every 64 polls that found nothing.
pub(crate) fn spin_until(done: &AtomicBool) {
    let mut idle = 0u32;
    while !done.load(Ordering::Acquire) {
        if let Some(rayon::Yield::Executed) = rayon::yield_now() {
            idle = 0;
        } else {
            idle = idle.wrapping_add(1);
            if idle.is_multiple_of(64) {
                std::thread::yield_now();
            } else {
                std::hint::spin_loop();
            }
        }
    }
}

/// `rayon::join(a, b)` whose caller waits for `b` without sleeping: `a` on this thread,
/// `b` offered to the pool (this thread runs it itself if no other thread has taken it
/// when `a` ends), and the wait for a `b` that another thread took spent taking work as
/// the step's helpers (`crate::simulation`) do. For the step's long two-range passes: a rayon thread that waits
/// in a join goes to sleep after some thirty polls, and being woken when the other half
/// ends cost it 32–38 µs (median; 86–92 µs one time in ten) on the 2-core VMs here,
/// against under a microsecond when it is still awake (measured on the pair table's
/// build, sph dam break to t = 1 s on two threads, 4,000 builds). On one thread `a`
/// then `b`. A panic in either is passed on once both have ended.
pub fn join_awake<RA: Send, RB: Send>(
    a: impl FnOnce() -> RA + Send,
    b: impl FnOnce() -> RB + Send,
) -> (RA, RB) {
    if rayon::current_num_threads() == 1 {
        return (a(), b());
    }
    let done = AtomicBool::new(false);
    let mut rb = None;
    let ra = rayon::scope(|s| {
        let (done, rb) = (&done, &mut rb);
        s.spawn(move |_| {
            // set however `b` ends (a panic too: the wait below must end for the scope
            // to pass the panic on)
            let _ended = Ended(done);
            *rb = Some(b());
        });
        let ra = a();
        spin_until(done);
        ra
    });
    (ra, rb.expect("the scope ran b"))
}

/// The arrays of a per-particle loop, which [`halves`] splits at a particle: slices,
/// shared or not, index ranges, optional arrays, and tuples of them.
pub trait Split: Sized + Send {
    /// The first `at` particles and the rest.
    fn split_at(self, at: usize) -> (Self, Self);
}

impl<T: Sync> Split for &[T] {
    fn split_at(self, at: usize) -> (Self, Self) {
        <[T]>::split_at(self, at)
    }
}

impl<T: Send> Split for &mut [T] {
    fn split_at(self, at: usize) -> (Self, Self) {
        <[T]>::split_at_mut(self, at)
    }
}

impl Split for std::ops::Range<usize> {
    /// The first `at` indices and the rest.
    fn split_at(self, at: usize) -> (Self, Self) {
        let mid = self.start + at;
        assert!(mid <= self.end, "split at {at} of {self:?}");
        (self.start..mid, mid..self.end)
    }
}

impl<T: Split> Split for Option<T> {
    /// An array a loop writes only when its term is on: absent in both parts if absent.
    fn split_at(self, at: usize) -> (Self, Self) {
        match self {
            Some(a) => {
                let (a, b) = a.split_at(at);
                (Some(a), Some(b))
            }
            None => (None, None),
        }
    }
}

macro_rules! split_tuple {
    ($($t:ident $v:ident),+) => {
        impl<$($t: Split),+> Split for ($($t,)+) {
            fn split_at(self, at: usize) -> (Self, Self) {
                let ($($v,)+) = self;
                $(let $v = $v.split_at(at);)+
                (($($v.0,)+), ($($v.1,)+))
            }
        }
    };
}
split_tuple!(A a, B b);
split_tuple!(A a, B b, C c);
split_tuple!(A a, B b, C c, D d);
split_tuple!(A a, B b, C c, D d, E e);
split_tuple!(A a, B b, C c, D d, E e, F g);

/// `f(first, part)` for the two halves of a per-particle loop over `n` particles (every
/// array in `arrays` holding them), side by side on [`join_awake`]; in one piece on one
/// thread or at most [`PARTICLES_PER_TASK`] particles. The halves meet where the pair
/// table's two ranges do, and the first half runs on the thread that starts the loop,
/// as the first range does: each thread updates the particles whose pairs it sums.
pub fn halves<A: Split>(n: usize, arrays: A, f: impl Fn(usize, A) + Sync) {
    halves_reduce(n, arrays, f, |(), ()| ());
}

/// [`halves`] for a loop that gives a result per half: the first half's and the
/// second's combined by `combine` (in that order), or the one piece's.
pub fn halves_reduce<A: Split, R: Send>(
    n: usize,
    arrays: A,
    f: impl Fn(usize, A) -> R + Sync,
    combine: impl FnOnce(R, R) -> R,
) -> R {
    if n <= PARTICLES_PER_TASK || rayon::current_num_threads() == 1 {
        return f(0, arrays);
    }
    let mid = range_len(n);
    let (a, b) = arrays.split_at(mid);
    let f = &f;
    let (ra, rb) = join_awake(|| f(0, a), || f(mid, b));
    combine(ra, rb)
}

/// Sets its flag when dropped.
struct Ended<'a>(&'a AtomicBool);

impl Drop for Ended<'_> {
    fn drop(&mut self) {
        self.0.store(true, Ordering::Release);
    }
}

/// The pool tests' helpers (here and in `crate::simulation`).
#[cfg(test)]
pub(crate) mod test_pool {
    pub(crate) fn pool(threads: usize) -> rayon::ThreadPool {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
    }

    /// `f`'s result, or a failure if it has not returned within a minute (what these
    /// tests guard against is a hang; the scenarios take milliseconds).
    pub(crate) fn without_hanging<T: Send + 'static>(f: impl FnOnce() -> T + Send + 'static) -> T {
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || tx.send(f()));
        rx.recv_timeout(std::time::Duration::from_secs(60))
            .expect("hung: the helpers did not stop")
    }
}

#[cfg(test)]
mod pool_tests {
    use super::test_pool::{pool, without_hanging};
    use super::*;
    use rayon::prelude::*;

    #[test]
    fn reduced_halves_combine_in_order() {
        for threads in [1, 2, 3] {
            for n in [0, 1, PARTICLES_PER_TASK, PARTICLES_PER_TASK + 1, 5001] {
                let ok = without_hanging(move || {
                    pool(threads).install(|| {
                        let x: Vec<usize> = (0..n).map(|i| 7 * i).collect();
                        // each half gives the slots it visited, with what it read there
                        let visited = halves_reduce(
                            n,
                            (0..n, &x[..]),
                            |_, (slots, x)| slots.zip(x).map(|(i, &x)| (i, x)).collect::<Vec<_>>(),
                            |mut a, b| {
                                a.extend(b);
                                a
                            },
                        );
                        visited.len() == n
                            && visited
                                .iter()
                                .enumerate()
                                .all(|(k, &(i, x))| i == k && x == 7 * k)
                    })
                });
                assert!(ok, "{threads} threads, {n} particles");
            }
        }
    }

    #[test]
    fn joined_halves_give_their_results_on_any_pool() {
        for threads in [1, 2, 3] {
            let ok = without_hanging(move || {
                pool(threads).install(|| {
                    // many joins in a row, nested, with parallel loops inside, as a step's
                    // passes are; each sum exact in any order
                    (0..300u64).all(|k| {
                        let sum = |a: usize, b: usize| {
                            (a..b)
                                .into_par_iter()
                                .with_min_len(256)
                                .map(|i| i as u64)
                                .sum::<u64>()
                        };
                        let ((a, b), c) = join_awake(
                            || join_awake(|| sum(0, 1000) + k, || sum(1000, 3000)),
                            || sum(3000, 4096),
                        );
                        a - k + b + c == 4095 * 4096 / 2
                    })
                })
            });
            assert!(ok, "{threads} threads");
        }
    }

    #[test]
    fn a_panic_in_either_half_is_passed_on_after_both_end() {
        for threads in [1, 2] {
            for second in [false, true] {
                let (caught, other_ran) = without_hanging(move || {
                    let ran = AtomicBool::new(false);
                    let caught = pool(threads).install(|| {
                        std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                            let boom = |me: bool| {
                                if me {
                                    panic!("diverged");
                                }
                                std::thread::sleep(std::time::Duration::from_millis(20));
                                ran.store(true, Ordering::Release);
                            };
                            join_awake(|| boom(!second), || boom(second))
                        }))
                        .is_err()
                    });
                    (caught, ran.load(Ordering::Acquire))
                });
                assert!(caught, "{threads} threads, panic in b: {second}");
                // on one thread a panicking `a` ends the join before `b` (rayon::join
                // does the same); otherwise the other half has ended when the panic
                // arrives
                if threads > 1 || second {
                    assert!(other_ran, "{threads} threads, panic in b: {second}");
                }
            }
        }
    }

    #[test]
    fn halves_visit_every_particle_once_and_start_on_the_callers_thread() {
        for threads in [1, 2, 3] {
            for n in [0, 1, PARTICLES_PER_TASK, PARTICLES_PER_TASK + 1, 5000, 5001] {
                let ok = without_hanging(move || {
                    pool(threads).install(|| {
                        let input: Vec<u64> = (0..n as u64).map(|i| 3 * i).collect();
                        let (mut out, mut seen) = (vec![0u64; n], vec![0u32; n]);
                        let caller = rayon::current_thread_index();
                        let firsts = std::sync::Mutex::new(Vec::new());
                        halves(
                            n,
                            (&mut out[..], (&input[..], &mut seen[..])),
                            |first, (out, (input, seen))| {
                                firsts.lock().unwrap().push((
                                    first,
                                    out.len(),
                                    rayon::current_thread_index(),
                                ));
                                for (q, ((o, x), s)) in
                                    out.iter_mut().zip(input).zip(seen).enumerate()
                                {
                                    // the global index is first + q
                                    *o = x + (first + q) as u64;
                                    *s += 1;
                                }
                            },
                        );
                        let mut firsts = firsts.into_inner().unwrap();
                        firsts.sort();
                        let split = n > PARTICLES_PER_TASK && threads > 1;
                        let pieces: Vec<_> = firsts.iter().map(|&(f, l, _)| (f, l)).collect();
                        let want = if split {
                            vec![(0, n.div_ceil(2)), (n.div_ceil(2), n / 2)]
                        } else {
                            vec![(0, n)]
                        };
                        // the first half on the thread that started the loop, where the
                        // first range of a pass runs (join_awake's `a`)
                        pieces == want
                            && firsts[0].2 == caller
                            && out.iter().enumerate().all(|(i, &o)| o == 4 * i as u64)
                            && seen.iter().all(|&s| s == 1)
                    })
                });
                assert!(ok, "{threads} threads, {n} particles");
            }
        }
    }

    #[test]
    fn optional_arrays_split_with_the_others_or_stay_absent() {
        let n = 5001;
        let ok = without_hanging(move || {
            pool(2).install(|| {
                let (mut on, mut plain) = (vec![0usize; n], vec![0usize; n]);
                let absent: Option<&mut [usize]> = None;
                halves(
                    n,
                    (Some(&mut on[..]), absent, &mut plain[..]),
                    |first, (on, absent, plain)| {
                        let on = on.expect("present in both halves");
                        assert!(absent.is_none(), "absent in both halves");
                        assert_eq!(on.len(), plain.len());
                        for (q, (o, p)) in on.iter_mut().zip(plain).enumerate() {
                            *o = first + q;
                            *p += 1;
                        }
                    },
                );
                on.iter().enumerate().all(|(i, &o)| o == i) && plain.iter().all(|&p| p == 1)
            })
        });
        assert!(ok);
    }
}
