//! The gas's work and sums over the ranks of a communicator: the [`GasOverRanks`] a gas step
//! over ranks is given (docs/parallel.md §4).

use crate::gas::GasOverRanks;
use crate::parallel::comm::{Communicator, Message};
use std::ops::Range;

/// The gas's work and sums over the ranks ([`GasOverRanks`]): for a sum each rank sends the window
/// of cells its particles touch, and every rank adds the windows in rank order — the same bits
/// everywhere, and those of a sum over whole arrays; for a shared stage each rank sends its
/// part and writes the others'. Counts the bytes it sends.
pub struct GasRanks<'a> {
    comm: &'a dyn Communicator,
    /// Bytes this rank has sent through it.
    pub bytes_sent: std::cell::Cell<u64>,
}

impl<'a> GasRanks<'a> {
    /// The gas's share over the ranks of `comm`.
    pub fn new(comm: &'a dyn Communicator) -> Self {
        GasRanks {
            comm,
            bytes_sent: std::cell::Cell::new(0),
        }
    }
}

impl GasOverRanks for GasRanks<'_> {
    fn sum_over_ranks(&self, values: &mut [f64], window: std::ops::Range<usize>) {
        let mut m = Message::from_u64(&[window.start as u64, window.end as u64]);
        m.put_f64(&values[window]);
        let sent = m.bytes.len() as u64 * (self.comm.size() as u64 - 1);
        self.bytes_sent.set(self.bytes_sent.get() + sent);
        let parts = self.comm.all_gather(&m.bytes);
        values.fill(0.0);
        for part in parts {
            let mut part = Message::new(part);
            let range = part.u64s(2);
            let (start, end) = (range[0] as usize, range[1] as usize);
            for (t, v) in values[start..end].iter_mut().zip(part.f64s(end - start)) {
                *t += v;
            }
        }
    }

    fn gather_parts(&self, fields: &mut [&mut [f64]], parts: &[Vec<Range<usize>>]) {
        let mut m = Message::default();
        for (field, ranges) in fields.iter().zip(parts) {
            m.put_u64(&[ranges.len() as u64]);
            for range in ranges {
                m.put_u64(&[range.start as u64, range.end as u64]);
                m.put_f64(&field[range.clone()]);
            }
        }
        let sent = m.bytes.len() as u64 * (self.comm.size() as u64 - 1);
        self.bytes_sent.set(self.bytes_sent.get() + sent);
        for part in self.comm.all_gather(&m.bytes) {
            let mut part = Message::new(part);
            for field in fields.iter_mut() {
                let count = part.u64s(1)[0] as usize;
                for _ in 0..count {
                    let range = part.u64s(2);
                    let (start, end) = (range[0] as usize, range[1] as usize);
                    field[start..end].copy_from_slice(&part.f64s(end - start));
                }
            }
        }
    }

    fn exchange(&self, sends: &[(usize, Vec<f64>)], from: &[usize]) -> Vec<Vec<f64>> {
        let bytes: Vec<(usize, Vec<u8>)> = sends.iter().map(|(r, v)| (*r, Message::from_f64(v).bytes)).collect();
        let sent: usize = bytes.iter().map(|(_, b)| b.len()).sum();
        self.bytes_sent.set(self.bytes_sent.get() + sent as u64);
        (self.comm.exchange(&bytes, from).into_iter())
            .map(|b| {
                let n = b.len() / 8;
                Message::new(b).f64s(n)
            })
            .collect()
    }

    fn rank_and_size(&self) -> (usize, usize) {
        (self.comm.rank(), self.comm.size())
    }

    fn is_one_process(&self) -> bool {
        self.comm.size() == 1
    }
}
