//! The spatial decomposition of a run over ranks: recursive coordinate bisection of the
//! domain's box, each cut where it splits the particles in the ratio of the ranks on its two
//! sides (the count taken over every rank: a collective), at a multiple of a grain from the
//! box's lower corner — the gas cell size with a gas, so that each rank's particles and gas
//! cells lie in the same box. Each rank owns the particles whose centres lie in its box;
//! a particle within `reach` of another rank's box (2 r_max + skin: any pair its owner's
//! Verlet list can hold) is a ghost there, with its periodic image shift across the split
//! periodic axes. The owner and the ghost targets of a particle depend on its position and the
//! tree only, never on which rank asks: every rank agrees.
//!
//! References: Berger & Bokhari, IEEE Trans. Comput. C-36 (1987) 570 (recursive bisection);
//! Plimpton, J. Comput. Phys. 117 (1995) 1 (spatial decomposition with ghost atoms).

use super::comm::{all_max_f64, all_sum_u64, Communicator};

/// An axis-aligned box \[lower, upper) \[m\].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Region {
    /// Lower corner \[m\].
    pub lower: [f64; 3],
    /// Upper corner \[m\].
    pub upper: [f64; 3],
}

impl Region {
    /// Whether `x` lies in \[lower, upper).
    pub fn contains(&self, x: [f64; 3]) -> bool {
        (0..3).all(|a| x[a] >= self.lower[a] && x[a] < self.upper[a])
    }

    /// The squared distance from `x` to the box (0 inside) \[m²\].
    pub fn distance_squared(&self, x: [f64; 3]) -> f64 {
        (0..3)
            .map(|a| {
                let d = (self.lower[a] - x[a]).max(x[a] - self.upper[a]).max(0.0);
                d * d
            })
            .sum()
    }

    fn extent(&self, axis: usize) -> f64 {
        self.upper[axis] - self.lower[axis]
    }
}

/// A node of the bisection tree: a leaf is a rank; an inner node sends a point below its cut
/// along its axis to `below`, the others to `above`.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Node {
    Rank(usize),
    Cut {
        axis: usize,
        at: f64,
        below: usize,
        above: usize,
    },
}

/// The ranks' boxes and the tree that finds a point's owner.
#[derive(Debug, Clone, PartialEq)]
pub struct Decomposition {
    bounds: Region,
    periodic: [bool; 3],
    nodes: Vec<Node>,
    regions: Vec<Region>,
}

/// What the bisection asks of the run's particles — every rank's, so each answer is a
/// collective over the ranks: the box their centres span inside a region, and how many lie
/// below given cuts.
pub trait ParticleCounts {
    /// The box spanned by the centres inside `region`, None when it holds none.
    fn extent(&mut self, region: &Region) -> Option<Region>;
    /// The number of centres inside `region` below each of the ascending `cuts` along `axis`,
    /// then the number inside `region`.
    fn below(&mut self, region: &Region, axis: usize, cuts: &[f64]) -> Vec<u64>;
}

/// How a split picks its axis: the longest of the particles' box that can take a cut (a new
/// tree), or the axis the same cut of an existing tree has (a rebalance).
enum Axes<'a> {
    Longest,
    Kept { axes: &'a [usize], next: usize },
}

/// Each rank's own particle centres, summed over the ranks of a communicator.
pub struct RankParticles<'a> {
    comm: &'a dyn Communicator,
    positions: &'a [[f64; 3]],
}

impl<'a> RankParticles<'a> {
    /// This rank's `positions` \[m\], counted with every other rank's over `comm`.
    pub fn new(comm: &'a dyn Communicator, positions: &'a [[f64; 3]]) -> Self {
        RankParticles { comm, positions }
    }
}

impl ParticleCounts for RankParticles<'_> {
    fn extent(&mut self, region: &Region) -> Option<Region> {
        // The upper corner and the negated lower one, in one all-gather.
        let mut far = [f64::NEG_INFINITY; 6];
        for x in self.positions.iter().filter(|x| region.contains(**x)) {
            for a in 0..3 {
                far[a] = far[a].max(-x[a]);
                far[3 + a] = far[3 + a].max(x[a]);
            }
        }
        let far = all_max_f64(self.comm, &far);
        (far[3] >= -far[0]).then(|| Region {
            lower: [-far[0], -far[1], -far[2]],
            upper: [far[3], far[4], far[5]],
        })
    }

    fn below(&mut self, region: &Region, axis: usize, cuts: &[f64]) -> Vec<u64> {
        let mut counts = vec![0u64; cuts.len() + 1];
        for x in self.positions.iter().filter(|x| region.contains(**x)) {
            // The particle is below every cut from the first above it on.
            counts[cuts.partition_point(|&c| c <= x[axis])] += 1;
        }
        // counts[k]: the particles between cuts k − 1 and k; running sums make "below cut k".
        let mut below = 0;
        for c in counts.iter_mut().take(cuts.len()) {
            below += *c;
            *c = below;
        }
        counts[cuts.len()] += below;
        all_sum_u64(self.comm, &counts)
    }
}

impl Decomposition {
    /// One rank owning everything.
    pub fn single(bounds: Region, periodic: [bool; 3]) -> Self {
        let mut d = Decomposition {
            bounds,
            periodic,
            nodes: vec![Node::Rank(0)],
            regions: vec![bounds],
        };
        d.open_outer_faces();
        d
    }

    /// Bisects `bounds` over `ranks` ranks. At each split the ranks go half and half (the
    /// lower half below), along the longest axis of the box the particles span in the region
    /// (of the region itself when it holds none) that can take a cut leaving both sides at
    /// least `min_width` wide, at the multiple of `grain` (from `bounds.lower`) that comes
    /// closest to splitting the particles in the ratio of the ranks (ties to the lower cut).
    /// Refused (None) when some split has no room for such a cut: too many ranks for the box.
    pub fn bisect(
        bounds: Region,
        periodic: [bool; 3],
        ranks: usize,
        grain: f64,
        min_width: f64,
        particles: &mut dyn ParticleCounts,
    ) -> Option<Self> {
        assert!(ranks >= 1 && grain > 0.0);
        let mut d = Decomposition {
            bounds,
            periodic,
            nodes: Vec::new(),
            regions: vec![bounds; ranks],
        };
        d.split(bounds, 0, ranks, grain, min_width, particles, &mut Axes::Longest)?;
        d.open_outer_faces();
        Some(d)
    }

    /// The cuts of this decomposition placed anew for `particles` as [`Self::bisect`] places
    /// them, each along the axis it has now: the rebalance of a run whose particles have
    /// moved. The tree keeps its shape and axes, so the axes a cut crosses (and with them each
    /// rank's own periodicity) stay as they were. None when some cut has no room.
    pub fn rebalanced(&self, grain: f64, min_width: f64, particles: &mut dyn ParticleCounts) -> Option<Self> {
        // The cuts in the order `split` makes them (the tree's pre-order).
        let axes: Vec<usize> = (self.nodes.iter())
            .filter_map(|n| match n {
                Node::Cut { axis, .. } => Some(*axis),
                Node::Rank(_) => None,
            })
            .collect();
        let mut d = Decomposition {
            bounds: self.bounds,
            periodic: self.periodic,
            nodes: Vec::new(),
            regions: vec![self.bounds; self.regions.len()],
        };
        let mut keep = Axes::Kept { axes: &axes, next: 0 };
        d.split(
            self.bounds,
            0,
            self.regions.len(),
            grain,
            min_width,
            particles,
            &mut keep,
        )?;
        d.open_outer_faces();
        Some(d)
    }

    /// The cuts as numbers, (axis, position \[m\]) in the tree's pre-order: with the domain,
    /// its periodic axes and the rank count, all that makes this decomposition (a checkpoint
    /// keeps them, see [`Self::with_cuts`]).
    pub fn cuts(&self) -> Vec<f64> {
        (self.nodes.iter())
            .filter_map(|n| match n {
                Node::Cut { axis, at, .. } => Some([*axis as f64, *at]),
                Node::Rank(_) => None,
            })
            .flatten()
            .collect()
    }

    /// This decomposition's tree of ranks with the cuts `cuts` of [`Self::cuts`] (of a
    /// decomposition of the same domain and ranks); None unless they fit: one (axis, position)
    /// per inner node, each inside its region.
    pub fn with_cuts(&self, cuts: &[f64]) -> Option<Self> {
        let inner = self.nodes.iter().filter(|n| matches!(n, Node::Cut { .. })).count();
        if cuts.len() != 2 * inner {
            return None;
        }
        let mut d = Decomposition {
            bounds: self.bounds,
            periodic: self.periodic,
            nodes: Vec::new(),
            regions: vec![self.bounds; self.regions.len()],
        };
        let mut next = 0;
        d.place(self.bounds, 0, self.regions.len(), cuts, &mut next)?;
        d.open_outer_faces();
        Some(d)
    }

    /// The subtree of `ranks` ranks from `first` over `region` with the cuts of `cuts` from
    /// `*next` on, as [`Self::split`] lays it out; its node.
    fn place(&mut self, region: Region, first: usize, ranks: usize, cuts: &[f64], next: &mut usize) -> Option<usize> {
        let node = self.nodes.len();
        if ranks == 1 {
            self.nodes.push(Node::Rank(first));
            self.regions[first] = region;
            return Some(node);
        }
        self.nodes.push(Node::Rank(first));
        let (axis, at) = (cuts[2 * *next], cuts[2 * *next + 1]);
        *next += 1;
        let axis = [0.0, 1.0, 2.0].iter().position(|&a| a == axis)?;
        if !(at > region.lower[axis] && at < region.upper[axis]) {
            return None;
        }
        let lower_ranks = ranks / 2;
        let (mut below, mut above) = (region, region);
        below.upper[axis] = at;
        above.lower[axis] = at;
        let b = self.place(below, first, lower_ranks, cuts, next)?;
        let a = self.place(above, first + lower_ranks, ranks - lower_ranks, cuts, next)?;
        self.nodes[node] = Node::Cut {
            axis,
            at,
            below: b,
            above: a,
        };
        Some(node)
    }

    /// [`Self::bisect`] over the ranks of `comm` with every rank's `positions` (each rank
    /// passes its own particles): every rank gets the same decomposition, the one a single
    /// process holding all the particles would make.
    pub fn bisect_particles(
        comm: &dyn Communicator,
        bounds: Region,
        periodic: [bool; 3],
        grain: f64,
        min_width: f64,
        positions: &[[f64; 3]],
    ) -> Option<Self> {
        let mut particles = RankParticles::new(comm, positions);
        Self::bisect(bounds, periodic, comm.size(), grain, min_width, &mut particles)
    }

    #[allow(clippy::too_many_arguments)]
    fn split(
        &mut self,
        region: Region,
        first: usize,
        ranks: usize,
        grain: f64,
        min_width: f64,
        particles: &mut dyn ParticleCounts,
        choice: &mut Axes<'_>,
    ) -> Option<usize> {
        let node = self.nodes.len();
        if ranks == 1 {
            self.nodes.push(Node::Rank(first));
            self.regions[first] = region;
            return Some(node);
        }
        self.nodes.push(Node::Rank(first)); // placeholder, replaced below
        let lower_ranks = ranks / 2;
        let axes: Vec<usize> = match choice {
            Axes::Longest => {
                let spanned = particles.extent(&region).unwrap_or(region);
                let mut axes = vec![0, 1, 2];
                // Longest first; ties in axis order.
                axes.sort_by(|&a, &b| spanned.extent(b).total_cmp(&spanned.extent(a)).then(a.cmp(&b)));
                axes
            }
            Axes::Kept { axes, next } => {
                *next += 1;
                vec![*axes.get(*next - 1)?]
            }
        };
        let (axis, cuts) = axes.iter().find_map(|&axis| {
            let lo = region.lower[axis] + min_width;
            let hi = region.upper[axis] - min_width;
            let origin = self.bounds.lower[axis];
            let first_k = ((lo - origin) / grain - 1e-9).ceil() as i64;
            let last_k = ((hi - origin) / grain + 1e-9).floor() as i64;
            let cuts: Vec<f64> = (first_k..=last_k)
                .map(|k| origin + k as f64 * grain)
                .filter(|&c| c > region.lower[axis] && c < region.upper[axis])
                .collect();
            (!cuts.is_empty()).then_some((axis, cuts))
        })?;
        let counts = particles.below(&region, axis, &cuts);
        assert_eq!(counts.len(), cuts.len() + 1, "counts below each cut, then the total");
        let total = counts[cuts.len()] as f64;
        let target = total * lower_ranks as f64 / ranks as f64;
        let mut best = 0;
        for k in 1..cuts.len() {
            if (counts[k] as f64 - target).abs() < (counts[best] as f64 - target).abs() {
                best = k;
            }
        }
        let at = cuts[best];
        let (mut below, mut above) = (region, region);
        below.upper[axis] = at;
        above.lower[axis] = at;
        let b = self.split(below, first, lower_ranks, grain, min_width, particles, choice)?;
        let a = self.split(
            above,
            first + lower_ranks,
            ranks - lower_ranks,
            grain,
            min_width,
            particles,
            choice,
        )?;
        self.nodes[node] = Node::Cut {
            axis,
            at,
            below: b,
            above: a,
        };
        Some(node)
    }

    /// Regions touching an outer face of a non-periodic axis reach to infinity there, so that
    /// every position has an owner (a particle past the domain is removed by its owner).
    fn open_outer_faces(&mut self) {
        for r in &mut self.regions {
            for a in 0..3 {
                if self.periodic[a] {
                    continue;
                }
                if r.lower[a] <= self.bounds.lower[a] {
                    r.lower[a] = f64::NEG_INFINITY;
                }
                if r.upper[a] >= self.bounds.upper[a] {
                    r.upper[a] = f64::INFINITY;
                }
            }
        }
    }

    /// The period along each axis \[m\] (the domain's extent; meaningful on periodic axes).
    pub fn period(&self) -> [f64; 3] {
        std::array::from_fn(|a| self.bounds.extent(a))
    }

    /// Whether axis `axis` is periodic.
    pub fn is_periodic(&self, axis: usize) -> bool {
        self.periodic[axis]
    }

    /// The number of ranks.
    pub fn ranks(&self) -> usize {
        self.regions.len()
    }

    /// Each rank's box (outer faces of non-periodic axes at ±∞).
    pub fn regions(&self) -> &[Region] {
        &self.regions
    }

    /// The position `x` wrapped into the periodic axes' period.
    pub fn wrap(&self, mut x: [f64; 3]) -> [f64; 3] {
        for a in 0..3 {
            if self.periodic[a] {
                let (lo, length) = (self.bounds.lower[a], self.bounds.extent(a));
                x[a] = lo + (x[a] - lo).rem_euclid(length);
                if x[a] >= self.bounds.upper[a] {
                    x[a] = lo; // rem_euclid can round up to the period
                }
            }
        }
        x
    }

    /// The rank owning a particle at `x` (wrapped across periodic axes first).
    pub fn owner(&self, x: [f64; 3]) -> usize {
        let x = self.wrap(x);
        let mut node = 0;
        loop {
            match self.nodes[node] {
                Node::Rank(r) => return r,
                Node::Cut { axis, at, below, above } => node = if x[axis] < at { below } else { above },
            }
        }
    }

    /// Whether some cut lies across periodic axis `axis` (the ranks then pass the images across
    /// it as ghosts; an axis no cut crosses keeps its periodicity inside each rank).
    pub fn splits(&self, axis: usize) -> bool {
        self.nodes
            .iter()
            .any(|n| matches!(n, Node::Cut { axis: a, .. } if *a == axis))
    }

    /// The ranks other than `owner` (or `owner` itself through a periodic image) for which a
    /// particle at `x` owned by `owner` is a ghost — those whose box lies within `reach` of it
    /// or of an image of it across a split periodic axis — with the image shift in periods
    /// (−1, 0, 1 per axis), in rank order then shift order, appended to `out`.
    pub fn ghost_targets(&self, x: [f64; 3], owner: usize, reach: f64, out: &mut Vec<(usize, [i8; 3])>) {
        let x = self.wrap(x);
        let reach2 = reach * reach;
        let shifts_of = |a: usize| -> &'static [i8] {
            if self.periodic[a] && self.splits(a) {
                &[-1, 0, 1]
            } else {
                &[0]
            }
        };
        for (rank, region) in self.regions.iter().enumerate() {
            for &sx in shifts_of(0) {
                for &sy in shifts_of(1) {
                    for &sz in shifts_of(2) {
                        let shift = [sx, sy, sz];
                        if rank == owner && shift == [0, 0, 0] {
                            continue;
                        }
                        let image: [f64; 3] = std::array::from_fn(|a| x[a] + shift[a] as f64 * self.bounds.extent(a));
                        if region.distance_squared(image) < reach2 {
                            out.push((rank, shift));
                        }
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::comm::SingleProcess;
    use super::*;

    /// A deterministic cloud of `n` points in the unit-ish box, denser at low z (a settled bed
    /// under air).
    fn cloud(n: usize) -> Vec<[f64; 3]> {
        let mut s = 0x2545F4914F6CDD1Du64;
        let mut next = move || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        (0..n)
            .map(|_| {
                let z = next();
                [2.0 * next(), next(), z * z * 0.8]
            })
            .collect()
    }

    fn counter(points: &[[f64; 3]]) -> RankParticles<'_> {
        RankParticles::new(&SingleProcess, points)
    }

    const BOUNDS: Region = Region {
        lower: [0.0, 0.0, 0.0],
        upper: [2.0, 1.0, 0.8],
    };

    /// The cuts' axes in the tree's pre-order.
    fn axes(d: &Decomposition) -> Vec<usize> {
        (d.nodes.iter())
            .filter_map(|n| match n {
                Node::Cut { axis, .. } => Some(*axis),
                Node::Rank(_) => None,
            })
            .collect()
    }

    #[test]
    fn a_rebalance_keeps_the_axes_and_splits_the_moved_particles_evenly() {
        let points = cloud(20_000);
        // The particles crowd towards x = 0 (squeezed into the lowest quarter of the box).
        let crowded: Vec<[f64; 3]> = points.iter().map(|p| [0.25 * p[0], p[1], p[2]]).collect();
        for ranks in [2, 3, 5, 8] {
            let d = Decomposition::bisect(BOUNDS, [false; 3], ranks, 0.01, 0.05, &mut counter(&points)).unwrap();
            let share = |d: &Decomposition| {
                let mut owned = vec![0usize; ranks];
                crowded.iter().for_each(|&x| owned[d.owner(x)] += 1);
                let mean = crowded.len() as f64 / ranks as f64;
                owned.iter().map(|&o| o as f64 / mean).fold(0.0, f64::max)
            };
            let r = d
                .rebalanced(0.01, 0.05, &mut counter(&crowded))
                .expect("room for the cuts");
            assert_eq!(axes(&r), axes(&d), "{ranks} ranks: the same tree");
            assert!(share(&d) > 1.5, "{ranks} ranks: the old cuts are out of balance");
            assert!(share(&r) < 1.1, "{ranks} ranks: {} after the rebalance", share(&r));
        }
    }

    #[test]
    fn the_cuts_make_the_same_decomposition_again_and_wrong_cuts_are_refused() {
        let points = cloud(20_000);
        for ranks in 1..=9 {
            let d =
                Decomposition::bisect(BOUNDS, [true, false, false], ranks, 0.01, 0.05, &mut counter(&points)).unwrap();
            let fresh = Decomposition::bisect(
                BOUNDS,
                [true, false, false],
                ranks,
                0.02,
                0.05,
                &mut counter(&points[..500]),
            )
            .unwrap();
            assert_eq!(fresh.with_cuts(&d.cuts()), Some(d.clone()), "{ranks} ranks");
            if ranks > 1 {
                let mut outside = d.cuts();
                outside[1] = 10.0;
                assert_eq!(fresh.with_cuts(&outside), None);
                assert_eq!(fresh.with_cuts(&d.cuts()[2..]), None);
            }
        }
    }

    #[test]
    fn bisection_balances_the_particles_and_its_regions_tile_the_box() {
        let points = cloud(20_000);
        for ranks in 1..=9 {
            let grain = 0.01;
            let d = Decomposition::bisect(BOUNDS, [false; 3], ranks, grain, 0.05, &mut counter(&points))
                .expect("room for the cuts");
            assert_eq!(d.ranks(), ranks);
            let mut owned = vec![0usize; ranks];
            for &x in &points {
                let r = d.owner(x);
                assert!(d.regions()[r].contains(x));
                assert_eq!(d.regions().iter().filter(|g| g.contains(x)).count(), 1);
                owned[r] += 1;
            }
            // Each rank within a few grains' worth of particles of its share (the densest
            // grain slab holds at most ~1/80 of a box's particles here), and every rank busy.
            let share = points.len() as f64 / ranks as f64;
            for &o in &owned {
                assert!((o as f64 / share - 1.0).abs() < 0.1, "{ranks} ranks: {owned:?}");
            }
            // Inside the box, the regions' volumes add up to the box's.
            let volume: f64 = d
                .regions()
                .iter()
                .map(|g| {
                    (0..3)
                        .map(|a| g.upper[a].min(BOUNDS.upper[a]) - g.lower[a].max(BOUNDS.lower[a]))
                        .product::<f64>()
                })
                .sum();
            assert!((volume - 1.6).abs() < 1e-12, "{volume}");
            // Every cut on the grain.
            for g in d.regions() {
                for a in 0..3 {
                    for c in [g.lower[a], g.upper[a]] {
                        if c.is_finite() {
                            let k = c / grain;
                            assert!((k - k.round()).abs() < 1e-9, "{c}");
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn ranks_holding_parts_of_the_particles_build_the_single_process_tree() {
        let points = cloud(5000);
        for ranks in [1, 2, 3, 6] {
            let whole =
                Decomposition::bisect(BOUNDS, [true, false, false], ranks, 0.01, 0.05, &mut counter(&points)).unwrap();
            let trees = super::super::comm::LocalRanks::run(ranks, |comm| {
                // Each rank holds an arbitrary share (every k-th point), as before a first balance.
                let mine: Vec<[f64; 3]> = points.iter().skip(comm.rank()).step_by(ranks).copied().collect();
                Decomposition::bisect_particles(comm, BOUNDS, [true, false, false], 0.01, 0.05, &mine).unwrap()
            });
            for tree in trees {
                assert_eq!(tree, whole);
            }
        }
    }

    #[test]
    fn outer_faces_reach_to_infinity_and_too_many_ranks_are_refused() {
        let points = cloud(1000);
        let d = Decomposition::bisect(BOUNDS, [false; 3], 4, 0.01, 0.05, &mut counter(&points)).unwrap();
        assert!(d.owner([-5.0, 0.5, 0.1]) < 4 && d.owner([5.0, 9.0, -3.0]) < 4);
        // Boxes of at least 0.3 m: no room for 64 ranks in 2 × 1 × 0.8 m.
        assert!(Decomposition::bisect(BOUNDS, [false; 3], 64, 0.01, 0.3, &mut counter(&points)).is_none());
    }

    /// Every pair within `reach` (through the periodic faces too) is seen by the owner of
    /// either particle: the other one is owned there, or a ghost there with the image that
    /// brings it within reach.
    #[test]
    fn every_pair_within_reach_has_the_partner_owned_or_ghosted_at_the_right_image() {
        let points = cloud(1500);
        let reach = 0.08;
        for periodic in [[false; 3], [true, true, false], [true, true, true]] {
            for ranks in [2, 3, 5, 8] {
                let d = Decomposition::bisect(BOUNDS, periodic, ranks, 0.01, reach, &mut counter(&points)).unwrap();
                let owners: Vec<usize> = points.iter().map(|&x| d.owner(x)).collect();
                let mut ghosts = Vec::new();
                let mut targets = vec![Vec::new(); points.len()];
                for (i, &x) in points.iter().enumerate() {
                    ghosts.clear();
                    d.ghost_targets(x, owners[i], reach, &mut ghosts);
                    targets[i] = ghosts.clone();
                    // No duplicates; no plain copy to the owner itself.
                    let mut sorted = ghosts.clone();
                    sorted.dedup();
                    assert_eq!(sorted.len(), ghosts.len());
                }
                let length = [2.0, 1.0, 0.8];
                let (mut across, mut through_faces) = (0, 0);
                for i in 0..points.len() {
                    for j in 0..points.len() {
                        if i == j {
                            continue;
                        }
                        // The nearest image of j seen from i, with its shift in periods.
                        let mut shift = [0i8; 3];
                        let mut d2 = 0.0;
                        for a in 0..3 {
                            let mut dx = points[j][a] - points[i][a];
                            if periodic[a] {
                                let s = -(dx / length[a]).round();
                                shift[a] = s as i8;
                                dx += s * length[a];
                            }
                            d2 += dx * dx;
                        }
                        if d2 >= reach * reach {
                            continue;
                        }
                        let p = owners[i];
                        if owners[j] == p {
                            // Same rank: the rank's own periodicity handles an unsplit axis; a
                            // split periodic axis with both on one rank needs the image.
                            let crosses_split = (0..3).any(|a| shift[a] != 0 && d.splits(a));
                            if !crosses_split {
                                continue;
                            }
                        }
                        let wanted: [i8; 3] = std::array::from_fn(|a| if d.splits(a) { shift[a] } else { 0 });
                        across += 1;
                        through_faces += usize::from(wanted != [0, 0, 0]);
                        assert!(
                            targets[j].contains(&(p, wanted)),
                            "pair {i}-{j} at {}: rank {p} lacks ghost {j} image {wanted:?} ({:?})",
                            d2.sqrt(),
                            targets[j]
                        );
                    }
                }
                // The check saw pairs across ranks, and through split periodic faces.
                assert!(across > 50, "{periodic:?}, {ranks} ranks: {across} pairs across ranks");
                if periodic[0] {
                    assert!(through_faces > 50, "{periodic:?}, {ranks} ranks: {through_faces}");
                }
            }
        }
    }
}
