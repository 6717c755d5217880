//! The gas over ranks (docs/parallel.md §4): how a gas step shares its work and its sums out
//! over the processes of a run. Every rank holds the whole grid and ends each stage with the
//! same bits of it: the particle side (void fraction, drag spread, forces) runs on each rank's
//! own particles, their shares of the cell fields summed over the ranks in rank order; the
//! predictor and the immersed boundary's sampling run on each rank's share of the slabs of
//! planes or rows of cells, dealt out in turn (their cost varies in space: a die's cells are
//! mostly inside its walls, a punch's face cuts one plane), the parts gathered into place; the
//! pressure solve's fine level is shared by contiguous planes with halo exchanges, its sums
//! gathered plane by plane, its coarse levels whole on every rank
//! ([`crate::gas::poisson::Multigrid::solve_over`]).
//!
//! One process ([`OneProcess`]) has nothing to share: every call is the identity, and the gas
//! step is the one-process step bit for bit.

use std::ops::Range;

/// How a gas step's work and sums are shared out over the ranks of a run.
pub trait GasOverRanks {
    /// Whether this process holds the whole run (every sum is then the value itself, and its
    /// share of any work is all of it).
    fn is_one_process(&self) -> bool;

    /// Replaces `values`, this rank's shares — nonzero only within the index range `window` —
    /// by their sum over the ranks, added in rank order: the same bits on every rank.
    fn sum_over_ranks(&self, values: &mut [f64], window: Range<usize>);

    /// Puts every rank's part of each of `fields` in place: this rank's index ranges
    /// `parts[f]` of `fields[f]` are sent, the other ranks' parts are written over this rank's
    /// values.
    fn gather_parts(&self, fields: &mut [&mut [f64]], parts: &[Vec<Range<usize>>]);

    /// This process's rank and the number of ranks.
    fn rank_and_size(&self) -> (usize, usize);

    /// Sends each `(rank, numbers)` of `sends` to its rank and returns what each rank of
    /// `from` sent to this one, in `from` order (point to point: only those ranks take part).
    fn exchange(&self, sends: &[(usize, Vec<f64>)], from: &[usize]) -> Vec<Vec<f64>>;

    /// The halo of a field of planes along z (`plane` numbers each) whose planes are shared
    /// out as `shares` (one contiguous range per rank, in rank order; `periodic`: the last
    /// plane is next to the first): the planes next to this rank's are written with their
    /// owners' values, and this rank's first and last planes are sent to the ranks that hold
    /// them as their halo.
    fn exchange_planes(&self, field: &mut [f64], plane: usize, shares: &[Range<usize>], periodic: bool) {
        let (rank, _) = self.rank_and_size();
        let own = &shares[rank];
        if own.is_empty() {
            return;
        }
        let planes = field.len() / plane;
        let owner = |k: usize| shares.iter().position(|s| s.contains(&k));
        let below = if own.start > 0 {
            Some(own.start - 1)
        } else {
            periodic.then(|| planes - 1)
        };
        let above = if own.end < planes {
            Some(own.end)
        } else {
            periodic.then_some(0)
        };
        // Per neighbour (ascending), the planes of this rank it holds as halo.
        let mut sends: Vec<(usize, Vec<usize>)> = Vec::new();
        for (halo, mine) in [(below, own.start), (above, own.end - 1)] {
            let Some(r) = halo.and_then(owner).filter(|&r| r != rank) else {
                continue;
            };
            match sends.iter_mut().find(|(n, _)| *n == r) {
                Some((_, list)) if !list.contains(&mine) => list.push(mine),
                Some(_) => {}
                None => sends.push((r, vec![mine])),
            }
        }
        sends.sort_by_key(|(r, _)| *r);
        let messages: Vec<(usize, Vec<f64>)> = sends
            .iter()
            .map(|(r, list)| {
                let mut m = Vec::with_capacity(list.len() * (plane + 1));
                for &k in list {
                    m.push(k as f64);
                    m.extend_from_slice(&field[k * plane..(k + 1) * plane]);
                }
                (*r, m)
            })
            .collect();
        let from: Vec<usize> = sends.iter().map(|(r, _)| *r).collect();
        for message in self.exchange(&messages, &from) {
            for part in message.chunks_exact(plane + 1) {
                let k = part[0] as usize;
                field[k * plane..(k + 1) * plane].copy_from_slice(&part[1..]);
            }
        }
    }

    /// Whether item `item` of a shared stage is this rank's: the items are dealt out in turn,
    /// item i to rank i mod R.
    fn owns(&self, item: usize) -> bool {
        let (rank, size) = self.rank_and_size();
        item % size == rank
    }

    /// Whether `yes` holds on any rank.
    fn on_any_rank(&self, yes: bool) -> bool {
        if self.is_one_process() {
            return yes;
        }
        let mut flag = [if yes { 1.0 } else { 0.0 }];
        self.sum_over_ranks(&mut flag, 0..1);
        flag[0] > 0.0
    }
}

/// One process: the whole run is here, nothing to share.
#[derive(Debug, Clone, Copy, Default)]
pub struct OneProcess;

impl GasOverRanks for OneProcess {
    fn is_one_process(&self) -> bool {
        true
    }

    fn sum_over_ranks(&self, _values: &mut [f64], _window: Range<usize>) {}

    fn gather_parts(&self, _fields: &mut [&mut [f64]], _parts: &[Vec<Range<usize>>]) {}

    fn rank_and_size(&self) -> (usize, usize) {
        (0, 1)
    }

    fn exchange(&self, _sends: &[(usize, Vec<f64>)], from: &[usize]) -> Vec<Vec<f64>> {
        vec![Vec::new(); from.len()]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Of(usize, usize);

    impl GasOverRanks for Of {
        fn is_one_process(&self) -> bool {
            self.1 == 1
        }
        fn sum_over_ranks(&self, _: &mut [f64], _: Range<usize>) {}
        fn gather_parts(&self, _: &mut [&mut [f64]], _: &[Vec<Range<usize>>]) {}
        fn rank_and_size(&self) -> (usize, usize) {
            (self.0, self.1)
        }
        fn exchange(&self, _: &[(usize, Vec<f64>)], from: &[usize]) -> Vec<Vec<f64>> {
            vec![Vec::new(); from.len()]
        }
    }

    #[test]
    fn every_item_is_one_rank_s_dealt_in_turn() {
        for size in 1..5 {
            for item in 0..11 {
                let owners: Vec<usize> = (0..size).filter(|&r| Of(r, size).owns(item)).collect();
                assert_eq!(owners, vec![item % size]);
            }
        }
        assert!((0..7).all(|i| OneProcess.owns(i)));
    }
}
