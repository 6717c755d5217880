//! The lists in a checkpoint: what is saved (the lists with every contact history, the
//! positions at the last build, the build count), read back and checked, and restored.

use super::*;

/// The lists as a checkpoint holds them ([`NeighborList::read_state`]).
#[derive(Debug, Clone)]
pub struct SavedLists {
    skin: f64,
    builds: u64,
    pair_start: Vec<u32>,
    pair_partner: Vec<u32>,
    pair_history: Vec<Vec3>,
    wall_start: Vec<u32>,
    wall_index: Vec<u16>,
    wall_face: Vec<u16>,
    wall_history: Vec<Vec3>,
    position_at_build: Vec<Vec3>,
}

impl NeighborList {
    /// Writes the lists with every contact history, the positions at the last build and the
    /// build count into a checkpoint's state (what is derived from them is not saved).
    pub fn save(&self, s: &mut State) {
        s.put("neighbor_skin", vec![self.skin]);
        s.put_int("neighbor_builds", vec![self.builds]);
        s.put_int("pair_start", self.pair_start.iter().map(|&x| x as u64).collect());
        s.put_int("pair_partner", self.pair_partner.iter().map(|&x| x as u64).collect());
        s.put("pair_history", flat(&self.pair_history));
        s.put_int("wall_start", self.wall_start.iter().map(|&x| x as u64).collect());
        s.put_int("wall_index", self.wall_index.iter().map(|&x| x as u64).collect());
        s.put_int("wall_face", self.wall_face.iter().map(|&x| x as u64).collect());
        s.put("wall_history", flat(&self.wall_history));
        s.put("position_at_build", flat(&self.position_at_build));
    }

    /// The lists of a checkpoint's state for `n` particles and the scene's `walls`, checked
    /// (partners among the particles, each entry's wall and face among the scene's), to be
    /// put in place by [`Self::restore`].
    pub fn read_state(state: &State, n: usize, walls: &[Wall]) -> Result<SavedLists, crate::error::DemError> {
        let pair_start = state.small("pair_start", Some(n + 1), u32::MAX as u64)?;
        let pairs = *pair_start.last().expect("n + 1 entries") as usize;
        let pair_partner = state.small("pair_partner", Some(pairs), n as u64 - 1)?;
        let pair_history = state.vectors("pair_history", Some(pairs))?;
        let wall_start = state.small("wall_start", Some(n + 1), u32::MAX as u64)?;
        let entries = *wall_start.last().expect("n + 1 entries") as usize;
        let wall_index = state.small("wall_index", Some(entries), walls.len().saturating_sub(1) as u64)?;
        let wall_face = state.small(
            "wall_face",
            Some(entries),
            crate::walls::sdf::MAX_CONTACT_FACES as u64 - 1,
        )?;
        for (k, (&w, &f)) in wall_index.iter().zip(&wall_face).enumerate() {
            if f as usize >= walls[w as usize].faces().len() {
                return Err(damaged("wall_face", format!("entry {k}: face {f} of wall {w}")));
            }
        }
        Ok(SavedLists {
            skin: state.scalar("neighbor_skin")?,
            builds: state.count("neighbor_builds")?,
            pair_start,
            pair_partner,
            pair_history,
            wall_start,
            wall_index: wall_index.iter().map(|&w| w as u16).collect(),
            wall_face: wall_face.iter().map(|&f| f as u16).collect(),
            wall_history: state.vectors("wall_history", Some(entries))?,
            position_at_build: state.vectors("position_at_build", Some(n))?,
        })
    }

    /// Empty lists over particles at `positions` \[m\] with `builds` builds so far: the next
    /// build finds no old pair (a restart over ranks, whose histories come by ids).
    pub fn forget(&mut self, positions: &[Vec3], builds: u64) {
        let n = positions.len();
        self.restore(SavedLists {
            skin: self.skin,
            builds,
            pair_start: vec![0; n + 1],
            pair_partner: Vec::new(),
            pair_history: Vec::new(),
            wall_start: vec![0; n + 1],
            wall_index: Vec::new(),
            wall_face: Vec::new(),
            wall_history: Vec::new(),
            position_at_build: positions.to_vec(),
        });
    }

    /// Puts lists read back from a checkpoint ([`Self::read_state`]) in place; the
    /// transposed list and the chunk bounds are derived again (the same bits as at the build).
    pub fn restore(&mut self, saved: SavedLists) {
        let SavedLists {
            skin,
            builds,
            pair_start,
            pair_partner,
            pair_history,
            wall_start,
            wall_index,
            wall_face,
            wall_history,
            position_at_build,
        } = saved;
        self.skin = skin;
        self.pair_start = pair_start;
        self.pair_partner = pair_partner;
        self.pair_history = pair_history;
        self.wall_start = wall_start;
        self.wall_index = wall_index;
        self.wall_face = wall_face;
        self.wall_history = wall_history;
        self.position_at_build = position_at_build;
        self.builds = builds;
        // Within reach of a pair there is one image only (a periodic box is at least three
        // cells of 2 r_max + skin long), so the codes follow from the positions at the build.
        self.pair_image = if self.periodicity.any() {
            let x = &self.position_at_build;
            (0..x.len())
                .flat_map(|i| (self.pair_start[i]..self.pair_start[i + 1]).map(move |q| (i, q as usize)))
                .map(|(i, q)| self.periodicity.nearest_image(&x[i], &x[self.pair_partner[q] as usize]))
                .collect()
        } else {
            Vec::new()
        };
        self.derive();
    }
}
