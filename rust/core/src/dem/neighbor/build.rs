//! The build of the lists: each particle's row of pairs and of wall entries, made in
//! parallel over fixed chunks with the histories of the old lists carried over, then joined
//! in chunk order.

use super::*;
use std::collections::HashMap;

/// The old slot of a particle new to this rank's lists (a ghost or a migrated particle that
/// was not here at the last build).
pub const NO_OLD_SLOT: u32 = u32::MAX;

/// Contact histories carried by the stable ids of the particles (docs/parallel.md §3): those
/// of the pairs and wall entries of particles that migrated here, for the lists to take where
/// this rank's old lists did not hold the pair.
#[derive(Debug, Default, Clone)]
pub struct CarriedHistories {
    /// (id of one particle, id of the other) → the pair's history from the first one's side.
    pub pairs: HashMap<(u32, u32), Vec3>,
    /// (id, wall, face) → the entry's history.
    pub walls: HashMap<(u32, u16, u16), Vec3>,
}

/// What a list build reads besides the particles and the walls.
#[derive(Debug, Clone, Copy)]
pub struct BuildSources<'a> {
    /// The old slot of each new slot, [`NO_OLD_SLOT`] for a particle new here: the old lists'
    /// histories carry over through it.
    pub old_slot: &'a [u32],
    /// Per slot, whether it is a ghost (a copy of another rank's particle; empty: none). A
    /// ghost has no wall entries and no pair with another ghost.
    pub ghost: &'a [bool],
    /// Histories by stable ids, for the pairs and entries the old lists did not hold.
    pub carried: Option<&'a CarriedHistories>,
}

/// Lists of one chunk of particles, built in parallel and then concatenated in order:
/// (pair counts, partners, pair histories, wall counts, (wall, face) of each wall entry,
/// wall histories).
#[derive(Default)]
struct ChunkLists {
    /// Pairs of each particle of the chunk.
    counts: Vec<u32>,
    /// Partner, image code (periodic domains only) and history of each pair.
    partners: Vec<u32>,
    images: Vec<u8>,
    histories: Vec<Vec3>,
    /// Wall entries of each particle.
    wall_counts: Vec<u32>,
    /// (wall, face) and history of each wall entry.
    wall_ids: Vec<(u16, u16)>,
    wall_histories: Vec<Vec3>,
}

impl ChunkLists {
    /// Sorts the pairs of the row that begins at `before` by partner (the memory order of
    /// the gathers), carrying their histories and image codes.
    fn sort_row(&mut self, before: usize) {
        let row = before..self.partners.len();
        if !self.partners[row.clone()].windows(2).any(|w| w[0] > w[1]) {
            return;
        }
        let mut row_pairs: Vec<(u32, Vec3, u8)> = (row.clone())
            .map(|q| {
                (
                    self.partners[q],
                    self.histories[q],
                    self.images.get(q).copied().unwrap_or(NO_IMAGE),
                )
            })
            .collect();
        row_pairs.sort_by_key(|p| p.0);
        let periodic = !self.images.is_empty();
        for (k, (p, h, code)) in row_pairs.into_iter().enumerate() {
            self.partners[before + k] = p;
            self.histories[before + k] = h;
            if periodic {
                self.images[before + k] = code;
            }
        }
    }
}

/// What a list build reads to make the rows of its particles: the particles in their new
/// order, the walls and their faces' reach, the old lists (whose histories carry over).
struct RowBuilder<'a> {
    particles: &'a Particles,
    walls: &'a [PlacedWall<'a>],
    /// Per wall and face: the bounds of its surface and whether its exterior is solid.
    wall_reach: &'a [Vec<(Aabb, bool)>],
    /// The old slot of each new slot, the ghost flags and the histories carried by ids.
    sources: BuildSources<'a>,
    old: &'a NeighborList,
    old_has_lists: bool,
    /// The shift of each image code \[m\].
    shifts: [Vec3; 27],
}

impl RowBuilder<'_> {
    fn is_ghost(&self, slot: usize) -> bool {
        self.sources.ghost.get(slot).copied().unwrap_or(false)
    }

    /// The history of the new pair (a, b) from a's side: the old lists' (through the old
    /// slots), else the one carried by ids, else none.
    fn pair_history(&self, a: usize, b: usize) -> Vec3 {
        let (oa, ob) = (self.sources.old_slot[a], self.sources.old_slot[b]);
        if self.old_has_lists && oa != NO_OLD_SLOT && ob != NO_OLD_SLOT {
            if let Some(h) = self.old.old_pair_history(oa as usize, ob as usize) {
                return h;
            }
        }
        if let Some(carried) = self.sources.carried {
            let (ia, ib) = (self.particles.id[a], self.particles.id[b]);
            if let Some(h) = carried.pairs.get(&(ia, ib)) {
                return *h;
            }
            if let Some(h) = carried.pairs.get(&(ib, ia)) {
                return -*h;
            }
        }
        Vec3::zeros()
    }

    /// The history of new slot `a`'s entry of wall `w`, face `f`, as [`Self::pair_history`].
    fn wall_history(&self, a: usize, w: u16, f: u16) -> Vec3 {
        let oa = self.sources.old_slot[a];
        if self.old_has_lists && oa != NO_OLD_SLOT {
            if let Some(h) = self.old.old_wall_history(oa as usize, w, f) {
                return h;
            }
        }
        self.sources
            .carried
            .and_then(|c| c.walls.get(&(self.particles.id[a], w, f)).copied())
            .unwrap_or_else(Vec3::zeros)
    }

    /// The pairs (a, b > a) of particle `a` closer than r_a + r_b + skin, partners ascending,
    /// with their histories from the old lists; none between two ghosts.
    fn pair_row(&self, a: usize, lists: &mut ChunkLists) {
        let (particles, old) = (self.particles, self.old);
        let grid = &old.grid;
        let periodic_axes = old.periodicity.axes;
        let periodic_any = old.periodicity.any();
        let xa = particles.position[a];
        let ra = particles.radius[a];
        let c = grid.coords(&xa);
        let before = lists.partners.len();
        let ghost_a = self.is_ghost(a);
        let mut visit = |cell: usize, code: u8| {
            let xa_image = if periodic_any {
                xa - self.shifts[code as usize]
            } else {
                xa
            };
            let (s, e) = (grid.cell_start[cell] as usize, grid.cell_start[cell + 1] as usize);
            for b in s.max(a + 1)..e {
                if ghost_a && self.is_ghost(b) {
                    continue;
                }
                let reach = ra + particles.radius[b] + old.skin;
                if (xa_image - particles.position[b]).norm_squared() < reach * reach {
                    lists.partners.push(b as u32);
                    if periodic_any {
                        lists.images.push(code);
                    }
                    lists.histories.push(self.pair_history(a, b));
                }
            }
        };
        let on_periodic_face = (0..3).any(|k| periodic_axes[grid.axes[k]] && (c[k] == 0 || c[k] + 1 == grid.dims[k]));
        if on_periodic_face {
            grid.wrapped_forward_cells(c, periodic_axes, &mut visit);
        } else {
            grid.forward_cells(c, &mut visit);
        }
        lists.sort_row(before);
        lists.counts.push((lists.partners.len() - before) as u32);
    }

    /// The wall faces within reach of particle `a`, φ(x) + r + skin > 0, with their histories
    /// from the old lists (none for a ghost: its owner takes its wall contacts).
    fn wall_row(&self, a: usize, lists: &mut ChunkLists) {
        if self.is_ghost(a) {
            lists.wall_counts.push(0);
            return;
        }
        let xa = self.particles.position[a];
        let reach = self.particles.radius[a] + self.old.skin;
        let wall_before = lists.wall_ids.len();
        for (w, (wall, faces)) in self.walls.iter().zip(self.wall_reach).enumerate() {
            // A wall of several faces is first tested whole: its solid is the union of theirs
            // and, in the space around it, φ = max over the faces of theirs (the faces are its
            // CSG tree distributed), so a particle more than 2 reach from it by the tree is
            // beyond reach of every face (one tree test instead of one per face; the lists do
            // not change).
            if faces.len() > 1 && !wall.exceeds(None, &xa, -2.0 * reach) {
                continue;
            }
            for (f, (bounds, exterior_solid)) in faces.iter().enumerate() {
                let near = if bounds.distance_squared(&xa) >= reach * reach {
                    *exterior_solid
                } else {
                    // φ + reach > 0, as φ > −reach (exact: Sterbenz).
                    wall.exceeds(Some(f as u16), &xa, -reach)
                };
                if near {
                    lists.wall_ids.push((w as u16, f as u16));
                    lists.wall_histories.push(self.wall_history(a, w as u16, f as u16));
                }
            }
        }
        lists.wall_counts.push((lists.wall_ids.len() - wall_before) as u32);
    }
}

impl NeighborList {
    /// Builds the lists for `particles`, which must already be in the order returned by the
    /// last [`NeighborList::spatial_order`]; `order` maps each new slot to the old slot the
    /// particle had, so the histories of the previous lists carry over.
    ///
    /// A wall enters the list of a particle whose sphere grown by the skin reaches it,
    /// φ(x) + r + skin > 0. φ is evaluated only for particles within reach of the wall's surface
    /// bounding box; farther ones are inside the wall only if the wall's exterior is solid.
    pub fn build(&mut self, particles: &Particles, walls: &[PlacedWall<'_>], order: &[u32]) {
        self.build_from(
            particles,
            walls,
            BuildSources {
                old_slot: order,
                ghost: &[],
                carried: None,
            },
        );
    }

    /// [`Self::build`] with ghosts and histories carried by ids ([`BuildSources`]): the old slot
    /// of a particle new here is [`NO_OLD_SLOT`].
    pub fn build_from(&mut self, particles: &Particles, walls: &[PlacedWall<'_>], sources: BuildSources<'_>) {
        let n = particles.len();
        let wall_reach: Vec<Vec<(Aabb, bool)>> = walls
            .iter()
            .map(|w| {
                (0..w.wall.faces().len())
                    .map(|f| (w.face_surface_bounds(f as u16), w.wall.faces()[f].exterior_is_solid()))
                    .collect()
            })
            .collect();
        let build = RowBuilder {
            particles,
            walls,
            wall_reach: &wall_reach,
            sources,
            old: self,
            old_has_lists: self.builds > 0,
            shifts: std::array::from_fn(|c| self.periodicity.shift(c as u8)),
        };
        // Inverse of `order` is not needed: the old lists are indexed by old slots.
        let chunks: Vec<ChunkLists> = (0..n)
            .into_par_iter()
            .step_by(CHUNK)
            .map(|first| {
                let mut lists = ChunkLists::default();
                for a in first..(first + CHUNK).min(n) {
                    build.pair_row(a, &mut lists);
                    build.wall_row(a, &mut lists);
                }
                lists
            })
            .collect();
        self.join(chunks);
        self.position_at_build = particles.position.clone();
        self.derive();
        self.builds += 1;
    }

    /// The lists of the chunks, in chunk order, as the CSR arrays.
    fn join(&mut self, chunks: Vec<ChunkLists>) {
        let n: usize = chunks.iter().map(|c| c.counts.len()).sum();
        let periodic_any = self.periodicity.any();
        let mut pair_start = Vec::with_capacity(n + 1);
        let mut wall_start = Vec::with_capacity(n + 1);
        pair_start.push(0u32);
        wall_start.push(0u32);
        let total_pairs: usize = chunks.iter().map(|c| c.partners.len()).sum();
        let total_walls: usize = chunks.iter().map(|c| c.wall_ids.len()).sum();
        let mut pair_partner = Vec::with_capacity(total_pairs);
        let mut pair_image = Vec::with_capacity(if periodic_any { total_pairs } else { 0 });
        let mut pair_history = Vec::with_capacity(total_pairs);
        let mut wall_index = Vec::with_capacity(total_walls);
        let mut wall_face = Vec::with_capacity(total_walls);
        let mut wall_history = Vec::with_capacity(total_walls);
        for chunk in chunks {
            for c in chunk.counts {
                let last = *pair_start.last().unwrap();
                pair_start.push(last + c);
            }
            for c in chunk.wall_counts {
                let last = *wall_start.last().unwrap();
                wall_start.push(last + c);
            }
            pair_partner.extend_from_slice(&chunk.partners);
            pair_image.extend_from_slice(&chunk.images);
            pair_history.extend_from_slice(&chunk.histories);
            wall_index.extend(chunk.wall_ids.iter().map(|e| e.0));
            wall_face.extend(chunk.wall_ids.iter().map(|e| e.1));
            wall_history.extend_from_slice(&chunk.wall_histories);
        }
        self.pair_start = pair_start;
        self.pair_partner = pair_partner;
        self.pair_image = pair_image;
        self.pair_history = pair_history;
        self.wall_start = wall_start;
        self.wall_index = wall_index;
        self.wall_face = wall_face;
        self.wall_history = wall_history;
    }
}
