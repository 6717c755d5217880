//! How the ranks of a run talk: the [`Communicator`] the decomposed run is written against,
//! one process ([`SingleProcess`]), and ranks as threads of one process ([`LocalRanks`]), so
//! that `cargo test` runs the exchanges of several ranks without an MPI launcher. The MPI
//! implementation (the `mpi` feature, Open MPI or MPICH through the rsmpi crate) is the third.
//!
//! Messages are bytes ([`Message`] writes and reads the f64, u64 and i8 arrays of an exchange);
//! every collective returns every rank's part in rank order, so that a reduction the caller
//! takes over them runs in one fixed order on every rank: the same bits on every rank and in
//! every run, whatever the transport delivers first.

use std::collections::HashMap;
use std::sync::{Arc, Condvar, Mutex};

/// The transport between the ranks of one run.
pub trait Communicator {
    /// This rank, 0 ≤ rank < size.
    fn rank(&self) -> usize;
    /// The number of ranks.
    fn size(&self) -> usize;
    /// Every rank's `local`, in rank order (a collective: every rank calls it, in the same
    /// sequence of collectives).
    fn all_gather(&self, local: &[u8]) -> Vec<Vec<u8>>;
    /// Sends each `(rank, bytes)` of `sends` and receives one message from each rank of `from`,
    /// returned in the order of `from`. A rank that sends to another must be in its `from`, and
    /// the other way round (both sides know their neighbours); a message to oneself is
    /// returned as sent.
    fn exchange(&self, sends: &[(usize, Vec<u8>)], from: &[usize]) -> Vec<Vec<u8>>;
}

/// Sums of `u64` counts over the ranks (exact).
pub fn all_sum_u64(comm: &dyn Communicator, local: &[u64]) -> Vec<u64> {
    let mut total = vec![0u64; local.len()];
    for part in comm.all_gather(&Message::from_u64(local).bytes) {
        for (t, v) in total.iter_mut().zip(Message::new(part).u64s(local.len())) {
            *t += v;
        }
    }
    total
}

/// Sums of `f64` values over the ranks, taken in rank order (the same bits on every rank).
pub fn all_sum_f64(comm: &dyn Communicator, local: &[f64]) -> Vec<f64> {
    let mut total = vec![0.0; local.len()];
    for part in comm.all_gather(&Message::from_f64(local).bytes) {
        for (t, v) in total.iter_mut().zip(Message::new(part).f64s(local.len())) {
            *t += v;
        }
    }
    total
}

/// The largest of each `f64` over the ranks.
pub fn all_max_f64(comm: &dyn Communicator, local: &[f64]) -> Vec<f64> {
    let mut most = vec![f64::NEG_INFINITY; local.len()];
    for part in comm.all_gather(&Message::from_f64(local).bytes) {
        for (m, v) in most.iter_mut().zip(Message::new(part).f64s(local.len())) {
            *m = m.max(v);
        }
    }
    most
}

/// A message of little-endian numbers, written and read in one order.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Message {
    /// The bytes.
    pub bytes: Vec<u8>,
    read: usize,
}

impl Message {
    /// A message to read.
    pub fn new(bytes: Vec<u8>) -> Self {
        Message { bytes, read: 0 }
    }

    /// A message of these f64.
    pub fn from_f64(values: &[f64]) -> Self {
        let mut m = Message::default();
        m.put_f64(values);
        m
    }

    /// A message of these u64.
    pub fn from_u64(values: &[u64]) -> Self {
        let mut m = Message::default();
        m.put_u64(values);
        m
    }

    /// Appends f64 values.
    pub fn put_f64(&mut self, values: &[f64]) {
        self.bytes.reserve(8 * values.len());
        for v in values {
            self.bytes.extend_from_slice(&v.to_le_bytes());
        }
    }

    /// Appends u64 values.
    pub fn put_u64(&mut self, values: &[u64]) {
        self.bytes.reserve(8 * values.len());
        for v in values {
            self.bytes.extend_from_slice(&v.to_le_bytes());
        }
    }

    /// Appends i8 values.
    pub fn put_i8(&mut self, values: &[i8]) {
        self.bytes.extend(values.iter().map(|&v| v as u8));
    }

    fn take(&mut self, n: usize) -> &[u8] {
        assert!(
            self.read + n <= self.bytes.len(),
            "message read past its end ({} + {n} of {} bytes): the sender wrote another layout",
            self.read,
            self.bytes.len()
        );
        let s = &self.bytes[self.read..self.read + n];
        self.read += n;
        s
    }

    /// Reads the next `n` f64.
    pub fn f64s(&mut self, n: usize) -> Vec<f64> {
        self.take(8 * n)
            .chunks_exact(8)
            .map(|b| f64::from_le_bytes(b.try_into().expect("8 bytes")))
            .collect()
    }

    /// Reads the next `n` u64.
    pub fn u64s(&mut self, n: usize) -> Vec<u64> {
        self.take(8 * n)
            .chunks_exact(8)
            .map(|b| u64::from_le_bytes(b.try_into().expect("8 bytes")))
            .collect()
    }

    /// Reads the next `n` i8.
    pub fn i8s(&mut self, n: usize) -> Vec<i8> {
        self.take(n).iter().map(|&b| b as i8).collect()
    }

    /// Bytes not read yet.
    pub fn remaining(&self) -> usize {
        self.bytes.len() - self.read
    }
}

/// One process: rank 0 of 1.
#[derive(Debug, Clone, Copy, Default)]
pub struct SingleProcess;

impl Communicator for SingleProcess {
    fn rank(&self) -> usize {
        0
    }
    fn size(&self) -> usize {
        1
    }
    fn all_gather(&self, local: &[u8]) -> Vec<Vec<u8>> {
        vec![local.to_vec()]
    }
    fn exchange(&self, sends: &[(usize, Vec<u8>)], from: &[usize]) -> Vec<Vec<u8>> {
        from.iter()
            .map(|&f| {
                assert_eq!(f, 0, "one process has no rank {f}");
                let mut own = sends.iter().filter(|(to, _)| *to == 0).map(|(_, b)| b.clone());
                own.next().unwrap_or_default()
            })
            .collect()
    }
}

/// Ranks as threads of one process, for tests of the decomposed run without an MPI launcher:
/// [`LocalRanks::run`] calls a function on `size` threads, each with its own rank (a clone is
/// the same rank's handle).
#[derive(Debug, Clone)]
pub struct LocalRanks {
    rank: usize,
    shared: Arc<Shared>,
}

#[derive(Debug)]
struct Shared {
    size: usize,
    state: Mutex<Mailboxes>,
    changed: Condvar,
}

#[derive(Debug, Default)]
struct Mailboxes {
    /// Point-to-point messages by (from, to), in the order sent.
    letters: HashMap<(usize, usize), std::collections::VecDeque<Vec<u8>>>,
    /// The all-gather under way: its generation and the parts given so far.
    gather_generation: u64,
    gather_parts: Vec<Option<Vec<u8>>>,
    /// The last finished all-gather's parts, and how many ranks have still to read them.
    gathered: Vec<Vec<u8>>,
    unread: usize,
}

impl LocalRanks {
    /// Runs `f` on `size` ranks (threads) and returns their results in rank order.
    pub fn run<T: Send>(size: usize, f: impl Fn(&LocalRanks) -> T + Sync) -> Vec<T> {
        assert!(size >= 1, "at least one rank");
        let shared = Arc::new(Shared {
            size,
            state: Mutex::new(Mailboxes {
                gather_parts: vec![None; size],
                ..Mailboxes::default()
            }),
            changed: Condvar::new(),
        });
        std::thread::scope(|scope| {
            let handles: Vec<_> = (0..size)
                .map(|rank| {
                    let comm = LocalRanks {
                        rank,
                        shared: shared.clone(),
                    };
                    let f = &f;
                    scope.spawn(move || f(&comm))
                })
                .collect();
            handles
                .into_iter()
                .map(|h| h.join().expect("a rank panicked"))
                .collect()
        })
    }
}

impl Communicator for LocalRanks {
    fn rank(&self) -> usize {
        self.rank
    }
    fn size(&self) -> usize {
        self.shared.size
    }
    fn all_gather(&self, local: &[u8]) -> Vec<Vec<u8>> {
        let s = &self.shared;
        let mut m = s.state.lock().expect("mailboxes");
        // Wait until the previous gather has been read by every rank.
        while m.unread > 0 {
            m = s.changed.wait(m).expect("mailboxes");
        }
        let generation = m.gather_generation;
        m.gather_parts[self.rank] = Some(local.to_vec());
        if m.gather_parts.iter().all(Option::is_some) {
            m.gathered = m.gather_parts.iter_mut().map(|p| p.take().expect("part")).collect();
            m.unread = s.size;
            m.gather_generation += 1;
            s.changed.notify_all();
        }
        while m.gather_generation == generation {
            m = s.changed.wait(m).expect("mailboxes");
        }
        let out = m.gathered.clone();
        m.unread -= 1;
        if m.unread == 0 {
            s.changed.notify_all();
        }
        out
    }
    fn exchange(&self, sends: &[(usize, Vec<u8>)], from: &[usize]) -> Vec<Vec<u8>> {
        let s = &self.shared;
        let mut m = s.state.lock().expect("mailboxes");
        for (to, bytes) in sends {
            assert!(*to < s.size, "no rank {to} of {}", s.size);
            m.letters.entry((self.rank, *to)).or_default().push_back(bytes.clone());
        }
        s.changed.notify_all();
        let mut out = Vec::with_capacity(from.len());
        for &f in from {
            loop {
                if let Some(letter) = m.letters.get_mut(&(f, self.rank)).and_then(|q| q.pop_front()) {
                    out.push(letter);
                    break;
                }
                m = s.changed.wait(m).expect("mailboxes");
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_read_back_what_was_written() {
        let mut m = Message::from_f64(&[1.5, -0.0, f64::MAX]);
        m.put_u64(&[7, u64::MAX]);
        m.put_i8(&[-1, 0, 1]);
        let mut r = Message::new(m.bytes.clone());
        assert_eq!(r.f64s(3)[2], f64::MAX);
        assert_eq!(r.u64s(2), vec![7, u64::MAX]);
        assert_eq!(r.i8s(3), vec![-1, 0, 1]);
        assert_eq!(r.remaining(), 0);
    }

    #[test]
    fn local_ranks_gather_in_rank_order_and_exchange_with_neighbours() {
        for size in [1, 2, 3, 5] {
            let results = LocalRanks::run(size, |comm| {
                let r = comm.rank();
                // Several collectives in a row, each seeing every rank's part in rank order.
                let mut sums = Vec::new();
                for k in 0..20u64 {
                    sums.push(all_sum_u64(comm, &[r as u64 + k])[0]);
                }
                // A ring: send to the next, receive from the previous (and oneself at size 1).
                let next = (r + 1) % size;
                let prev = (r + size - 1) % size;
                let got = comm.exchange(&[(next, vec![r as u8; r + 1])], &[prev]);
                let order = all_sum_f64(comm, &[0.1 * r as f64]);
                let most = all_max_f64(comm, &[r as f64]);
                (sums, got, order, most)
            });
            let n = size as u64;
            for (r, (sums, got, order, most)) in results.iter().enumerate() {
                for (k, s) in sums.iter().enumerate() {
                    assert_eq!(*s, n * (n - 1) / 2 + n * k as u64);
                }
                let prev = (r + size - 1) % size;
                assert_eq!(got, &vec![vec![prev as u8; prev + 1]]);
                // The sum in rank order, the same bits on every rank.
                let mut expected = 0.0;
                for q in 0..size {
                    expected += 0.1 * q as f64;
                }
                assert_eq!(order[0].to_bits(), expected.to_bits());
                assert_eq!(most[0], (size - 1) as f64);
            }
        }
    }

    #[test]
    fn one_process_exchanges_with_itself() {
        let got = SingleProcess.exchange(&[(0, vec![1, 2, 3])], &[0]);
        assert_eq!(got, vec![vec![1, 2, 3]]);
        assert_eq!(all_sum_f64(&SingleProcess, &[0.5, 1.0]), vec![0.5, 1.0]);
    }
}
