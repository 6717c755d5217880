//! The build of the lists: each particle's row of pairs and of wall entries, made in
//! parallel over fixed chunks with the histories of the old lists carried over, then joined
//! in chunk order.

use super::*;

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
    /// The old slot of each new slot.
    order: &'a [u32],
    old: &'a NeighborList,
    old_has_lists: bool,
    /// The shift of each image code \[m\].
    shifts: [Vec3; 27],
}

impl RowBuilder<'_> {
    /// The pairs (a, b > a) of particle `a` closer than r_a + r_b + skin, partners ascending,
    /// with their histories from the old lists.
    fn pair_row(&self, a: usize, lists: &mut ChunkLists) {
        let (particles, old) = (self.particles, self.old);
        let grid = &old.grid;
        let periodic_axes = old.periodicity.axes;
        let periodic_any = old.periodicity.any();
        let xa = particles.position[a];
        let ra = particles.radius[a];
        let c = grid.coords(&xa);
        let before = lists.partners.len();
        let oa = self.order[a] as usize;
        let mut visit = |cell: usize, code: u8| {
            let xa_image = if periodic_any {
                xa - self.shifts[code as usize]
            } else {
                xa
            };
            let (s, e) = (grid.cell_start[cell] as usize, grid.cell_start[cell + 1] as usize);
            for b in s.max(a + 1)..e {
                let reach = ra + particles.radius[b] + old.skin;
                if (xa_image - particles.position[b]).norm_squared() < reach * reach {
                    lists.partners.push(b as u32);
                    if periodic_any {
                        lists.images.push(code);
                    }
                    let h = if self.old_has_lists {
                        old.old_pair_history(oa, self.order[b] as usize)
                    } else {
                        Vec3::zeros()
                    };
                    lists.histories.push(h);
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
    /// from the old lists.
    fn wall_row(&self, a: usize, lists: &mut ChunkLists) {
        let xa = self.particles.position[a];
        let reach = self.particles.radius[a] + self.old.skin;
        let oa = self.order[a] as usize;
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
                    lists.wall_histories.push(if self.old_has_lists {
                        self.old.old_wall_history(oa, w as u16, f as u16)
                    } else {
                        Vec3::zeros()
                    });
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
            order,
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
