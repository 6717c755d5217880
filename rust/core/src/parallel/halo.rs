//! What particles carry between ranks (docs/parallel.md §3): which of a rank's particles are
//! ghosts on which neighbour (with their periodic image shifts), which have left its box for
//! another's, and the messages that carry particles' whole state, shifted by their image.
//! A rank talks to the ranks whose boxes lie within reach of its own ([`neighbours`]): the
//! ghosts' sources and, since nothing moves farther than half the skin between two list
//! builds, the only ranks a particle can migrate to.

use super::comm::{Communicator, Message};
use super::decomposition::{Decomposition, Region};
use crate::dem::particles::Particles;
use crate::lanes::Vec3;

/// A particle's slot and the image shift, in periods per axis, it is sent with.
pub type ImageSlot = (u32, [i8; 3]);

/// What one rank sends: for each neighbour rank, the particles that go to it.
pub type Sends = Vec<(usize, Vec<ImageSlot>)>;

/// The ranks (ascending) whose boxes lie within `reach` \[m\] of `rank`'s — through the split
/// periodic faces too; `rank` itself when one of its images does.
pub fn neighbours(d: &Decomposition, rank: usize, reach: f64) -> Vec<usize> {
    let mine = d.regions()[rank];
    let period = d.period();
    let shifts = |a: usize| -> &'static [i8] {
        if d.is_periodic(a) && d.splits(a) {
            &[-1, 0, 1]
        } else {
            &[0]
        }
    };
    let gap = |a: &Region, b: &Region, axis: usize, s: i8| -> f64 {
        let offset = s as f64 * period[axis];
        (b.lower[axis] + offset - a.upper[axis])
            .max(a.lower[axis] - (b.upper[axis] + offset))
            .max(0.0)
    };
    let mut out = Vec::new();
    for (q, other) in d.regions().iter().enumerate() {
        let near = shifts(0).iter().any(|&sx| {
            shifts(1).iter().any(|&sy| {
                shifts(2).iter().any(|&sz| {
                    if q == rank && [sx, sy, sz] == [0, 0, 0] {
                        return false;
                    }
                    let g = [
                        gap(&mine, other, 0, sx),
                        gap(&mine, other, 1, sy),
                        gap(&mine, other, 2, sz),
                    ];
                    g.iter().map(|v| v * v).sum::<f64>() < reach * reach
                })
            })
        });
        if near {
            out.push(q);
        }
    }
    out
}

/// For each of `rank`'s neighbours (ascending), the slots of its particles (ascending, those
/// `owned` says are its own) that are ghosts there, each with its image shift in periods.
pub fn ghost_sends(
    d: &Decomposition,
    rank: usize,
    positions: &[Vec3],
    owned: impl Fn(usize) -> bool,
    reach: f64,
) -> Sends {
    let mut out: Sends = neighbours(d, rank, reach)
        .into_iter()
        .map(|q| (q, Vec::new()))
        .collect();
    let mut targets = Vec::new();
    for (slot, x) in positions.iter().enumerate().filter(|(s, _)| owned(*s)) {
        targets.clear();
        d.ghost_targets([x[0], x[1], x[2]], rank, reach, &mut targets);
        for &(q, shift) in &targets {
            let k = out
                .iter()
                .position(|(n, _)| *n == q)
                .expect("a ghost's rank is a neighbour");
            out[k].1.push((slot as u32, shift));
        }
    }
    out
}

/// For each rank other than `rank` (ascending) that now owns some of `rank`'s particles (those
/// `owned` says are its own), their slots, ascending.
pub fn leaving(
    d: &Decomposition,
    rank: usize,
    positions: &[Vec3],
    owned: impl Fn(usize) -> bool,
) -> Vec<(usize, Vec<u32>)> {
    let mut out: Vec<(usize, Vec<u32>)> = Vec::new();
    for (slot, x) in positions.iter().enumerate().filter(|(s, _)| owned(*s)) {
        let q = d.owner([x[0], x[1], x[2]]);
        if q == rank {
            continue;
        }
        match out.binary_search_by_key(&q, |(r, _)| *r) {
            Ok(k) => out[k].1.push(slot as u32),
            Err(k) => out.insert(k, (q, vec![slot as u32])),
        }
    }
    out
}

/// Appends the whole state of `particles` at `slots` to `m`, each position shifted by its image
/// (in periods of `period` \[m\]): the count, the ids and image shifts, then every field of
/// [`Particles`] in order.
pub fn pack_particles(particles: &Particles, slots: &[ImageSlot], period: [f64; 3], m: &mut Message) {
    m.put_u64(&[slots.len() as u64]);
    let ids: Vec<u64> = slots.iter().map(|&(s, _)| particles.id[s as usize] as u64).collect();
    m.put_u64(&ids);
    let shifts: Vec<i8> = slots.iter().flat_map(|&(_, shift)| shift).collect();
    m.put_i8(&shifts);
    let vectors = |m: &mut Message, field: &[Vec3], shifted: bool| {
        let mut flat = Vec::with_capacity(3 * slots.len());
        for &(s, shift) in slots {
            let v = field[s as usize];
            for a in 0..3 {
                let offset = if shifted { shift[a] as f64 * period[a] } else { 0.0 };
                flat.push(v[a] + offset);
            }
        }
        m.put_f64(&flat);
    };
    vectors(m, &particles.position, true);
    vectors(m, &particles.velocity, false);
    vectors(m, &particles.angular_velocity, false);
    vectors(m, &particles.force, false);
    vectors(m, &particles.torque, false);
    for field in [
        &particles.radius,
        &particles.mass,
        &particles.inverse_mass,
        &particles.inverse_inertia,
    ] {
        let values: Vec<f64> = slots.iter().map(|&(s, _)| field[s as usize]).collect();
        m.put_f64(&values);
    }
    let materials: Vec<u64> = slots
        .iter()
        .map(|&(s, _)| particles.material[s as usize] as u64)
        .collect();
    m.put_u64(&materials);
}

/// The particles of the next [`pack_particles`] block of `m`, and the image shift each was
/// sent with (one particle may come as several images).
pub fn unpack_particles(m: &mut Message) -> (Particles, Vec<[i8; 3]>) {
    let n = m.u64s(1)[0] as usize;
    let id = m.u64s(n).into_iter().map(|v| v as u32).collect();
    let shifts = m.i8s(3 * n).chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
    let mut vectors = || -> Vec<Vec3> {
        m.f64s(3 * n)
            .chunks_exact(3)
            .map(|c| Vec3::new(c[0], c[1], c[2]))
            .collect()
    };
    let position = vectors();
    let velocity = vectors();
    let angular_velocity = vectors();
    let force = vectors();
    let torque = vectors();
    let radius = m.f64s(n);
    let mass = m.f64s(n);
    let inverse_mass = m.f64s(n);
    let inverse_inertia = m.f64s(n);
    let material = m.u64s(n).into_iter().map(|v| v as u16).collect();
    let particles = Particles {
        id,
        position,
        velocity,
        angular_velocity,
        force,
        torque,
        radius,
        mass,
        inverse_mass,
        inverse_inertia,
        material,
    };
    (particles, shifts)
}

/// Sends each neighbour the particles of `sends` (as [`ghost_sends`] or [`leaving`] list them,
/// one message to every neighbour, empty or not) and returns what each neighbour sent, with
/// their image shifts, in the order of `neighbours`.
pub fn exchange_particles(
    comm: &dyn Communicator,
    particles: &Particles,
    neighbours: &[usize],
    sends: &[(usize, Vec<ImageSlot>)],
    period: [f64; 3],
) -> Vec<(Particles, Vec<[i8; 3]>)> {
    let messages: Vec<(usize, Vec<u8>)> = neighbours
        .iter()
        .map(|&q| {
            let slots = sends.iter().find(|(r, _)| *r == q).map_or(&[][..], |(_, s)| &s[..]);
            let mut m = Message::default();
            pack_particles(particles, slots, period, &mut m);
            (q, m.bytes)
        })
        .collect();
    comm.exchange(&messages, neighbours)
        .into_iter()
        .map(|bytes| unpack_particles(&mut Message::new(bytes)))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::super::comm::{LocalRanks, SingleProcess};
    use super::super::decomposition::RankParticles;
    use super::*;

    fn cloud(n: usize, seed: u64) -> Vec<[f64; 3]> {
        let mut s = seed;
        let mut next = move || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        (0..n).map(|_| [2.0 * next(), next(), 0.8 * next()]).collect()
    }

    const BOUNDS: Region = Region {
        lower: [0.0; 3],
        upper: [2.0, 1.0, 0.8],
    };

    /// The bisection of `points` over `ranks` (each rank computes the same from all of them).
    fn tree(points: &[[f64; 3]], periodic: [bool; 3], ranks: usize, reach: f64) -> Decomposition {
        let mut all = RankParticles::new(&SingleProcess, points);
        Decomposition::bisect(BOUNDS, periodic, ranks, 0.01, reach, &mut all).unwrap()
    }

    /// The whole cloud as `Particles` (id = index), the slots of those `rank` owns.
    fn particles_of(points: &[[f64; 3]], keep: impl Fn(usize) -> bool) -> Particles {
        let slots: Vec<usize> = (0..points.len()).filter(|&i| keep(i)).collect();
        let v = |i: usize, k: f64| Vec3::new(k * i as f64, -k, 2.0 * k);
        Particles {
            id: slots.iter().map(|&i| i as u32).collect(),
            position: slots.iter().map(|&i| Vec3::from(points[i])).collect(),
            velocity: slots.iter().map(|&i| v(i, 1.0)).collect(),
            angular_velocity: slots.iter().map(|&i| v(i, 2.0)).collect(),
            force: slots.iter().map(|&i| v(i, 3.0)).collect(),
            torque: slots.iter().map(|&i| v(i, 4.0)).collect(),
            radius: slots.iter().map(|&i| 0.01 + 1e-6 * i as f64).collect(),
            mass: slots.iter().map(|&i| 1.0 + i as f64).collect(),
            inverse_mass: slots.iter().map(|&i| 1.0 / (1.0 + i as f64)).collect(),
            inverse_inertia: slots.iter().map(|&i| 7.0 + i as f64).collect(),
            material: slots.iter().map(|&i| (i % 3) as u16).collect(),
        }
    }

    #[test]
    fn each_rank_receives_exactly_the_particles_within_reach_of_its_box_with_their_state() {
        let points = cloud(3000, 0x9E3779B97F4A7C15);
        let reach = 0.07;
        for periodic in [[false; 3], [true, true, false]] {
            for ranks in [2, 3, 5] {
                let received = LocalRanks::run(ranks, |comm| {
                    let d = tree(&points, periodic, ranks, reach);
                    let rank = comm.rank();
                    let mine = particles_of(&points, |i| d.owner(points[i]) == rank);
                    let near = neighbours(&d, rank, reach);
                    let sends = ghost_sends(&d, rank, &mine.position, |_| true, reach);
                    let got = exchange_particles(comm, &mine, &near, &sends, d.period());
                    (d, got)
                });
                for (rank, (d, got)) in received.iter().enumerate() {
                    let region = d.regions()[rank];
                    // What should arrive: every image (across split periodic axes) of every
                    // particle owned elsewhere — or here, through a periodic face — within
                    // reach of this box.
                    let mut expected = Vec::new();
                    for (i, &x) in points.iter().enumerate() {
                        let o = d.owner(x);
                        let mut t = Vec::new();
                        d.ghost_targets(x, o, reach, &mut t);
                        for (q, shift) in t.into_iter().filter(|(q, _)| *q == rank) {
                            let image: [f64; 3] = std::array::from_fn(|a| x[a] + shift[a] as f64 * d.period()[a]);
                            assert!(region.distance_squared(image) < reach * reach);
                            expected.push((i as u32, image, q));
                        }
                    }
                    let mut arrived: Vec<(u32, [f64; 3])> = Vec::new();
                    for (p, shifts) in got {
                        assert_eq!(shifts.len(), p.id.len());
                        for k in 0..p.id.len() {
                            let i = p.id[k] as usize;
                            // The whole state came with it (velocity etc. unshifted).
                            assert_eq!(p.velocity[k], Vec3::new(i as f64, -1.0, 2.0));
                            assert_eq!(p.inverse_inertia[k], 7.0 + i as f64);
                            assert_eq!(p.material[k], (i % 3) as u16);
                            arrived.push((p.id[k], [p.position[k][0], p.position[k][1], p.position[k][2]]));
                        }
                    }
                    let mut want: Vec<(u32, [f64; 3])> = expected.iter().map(|&(i, x, _)| (i, x)).collect();
                    let key = |e: &(u32, [f64; 3])| (e.0, e.1.map(f64::to_bits));
                    want.sort_by_key(key);
                    arrived.sort_by_key(key);
                    assert!(!want.is_empty());
                    assert_eq!(arrived, want, "{periodic:?}, {ranks} ranks, rank {rank}");
                }
            }
        }
    }

    #[test]
    fn particles_that_left_a_box_migrate_to_their_new_owner_and_none_is_lost() {
        let points = cloud(2000, 0xD1B54A32D192ED03);
        let reach = 0.07;
        for ranks in [2, 3, 4] {
            let results = LocalRanks::run(ranks, |comm| {
                let d = tree(&points, [true, false, false], ranks, reach);
                let rank = comm.rank();
                let mut mine = particles_of(&points, |i| d.owner(points[i]) == rank);
                // Everyone moves by up to half the reach (more than a skin's half between
                // two builds), wrapping across the periodic x faces.
                for (k, x) in mine.position.iter_mut().enumerate() {
                    let i = mine.id[k] as f64;
                    x[0] = (x[0] + 0.035 * (i * 0.37).sin() + 2.0) % 2.0;
                    x[2] += 0.03 * (i * 0.11).cos();
                }
                let near = neighbours(&d, rank, reach);
                let gone = leaving(&d, rank, &mine.position, |_| true);
                let sends: Sends = gone
                    .iter()
                    .map(|(q, s)| (*q, s.iter().map(|&s| (s, [0; 3])).collect()))
                    .collect();
                let arrived = exchange_particles(comm, &mine, &near, &sends, d.period());
                let leaving_slots: std::collections::BTreeSet<u32> =
                    gone.iter().flat_map(|(_, s)| s.iter().copied()).collect();
                let mut ids: Vec<u32> = (0..mine.id.len() as u32)
                    .filter(|s| !leaving_slots.contains(s))
                    .map(|s| mine.id[s as usize])
                    .collect();
                let mut positions: Vec<[f64; 3]> = Vec::new();
                for (p, _) in &arrived {
                    ids.extend(&p.id);
                    positions.extend(p.position.iter().map(|x| [x[0], x[1], x[2]]));
                }
                let moved = gone.iter().map(|(_, s)| s.len()).sum::<usize>();
                (d, ids, positions, moved)
            });
            let mut all: Vec<u32> = results.iter().flat_map(|r| r.1.iter().copied()).collect();
            all.sort_unstable();
            assert_eq!(
                all,
                (0..points.len() as u32).collect::<Vec<_>>(),
                "{ranks} ranks: every particle once"
            );
            assert!(
                results.iter().map(|r| r.3).sum::<usize>() > 20,
                "some particles migrated"
            );
            for (rank, (d, _, positions, _)) in results.iter().enumerate() {
                for x in positions {
                    assert_eq!(d.owner(*x), rank);
                }
            }
        }
    }
}
