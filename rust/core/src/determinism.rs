//! The rules that make a run the same bits for any thread count: work is split into fixed
//! pieces whose size depends on the problem only (never on the thread pool), and every sum
//! over pieces is taken in piece order. Every parallel stage uses these.

/// Particles per parallel work item. Fixed, so that results never depend on the thread count.
pub const CHUNK: usize = 1024;

/// Slots per block of the pair stage for `n` particles: a whole number of [`CHUNK`]s, a
/// sixteenth of the particles up to two chunks (2,048 slots) and two chunks beyond, so that
/// the block count grows with N — N/2048 blocks, 245 at the paper's 500,000, work for 64
/// threads at four blocks each — while a block stays big enough that few of its pairs reach
/// past it (those are gathered afterwards; finer blocks move work from the pair stage to the
/// gather, benchmarks/RESULTS.md "The pair stage's blocks"). Depends on `n` only, never on
/// the thread pool: the bits are those of one thread on any number. Up to 32,768 particles
/// the blocks are those of the rule before (a sixteenth of N), bit for bit.
pub fn block_size(n: usize) -> usize {
    n.div_ceil(CHUNK).div_ceil(16).clamp(1, MAX_BLOCK_CHUNKS) * CHUNK
}

/// The largest pair-stage block, in chunks ([`block_size`]).
pub const MAX_BLOCK_CHUNKS: usize = 2;

/// Near-wall particles per parallel work item of the wall stage (fixed, so that wall loads
/// never depend on the thread count).
pub const WALL_CHUNK: usize = 256;

/// Splits `data` into consecutive mutable pieces at the offsets `bounds` (first 0, last len).
pub fn split_at_bounds<'a, T>(mut data: &'a mut [T], bounds: &[usize]) -> Vec<&'a mut [T]> {
    let mut pieces = Vec::with_capacity(bounds.len().saturating_sub(1));
    for w in bounds.windows(2) {
        let (head, tail) = data.split_at_mut(w[1] - w[0]);
        pieces.push(head);
        data = tail;
    }
    pieces
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blocks_are_the_old_sixteenths_up_to_32768_particles_then_two_chunks() {
        let sixteenth = |n: usize| n.div_ceil(CHUNK).div_ceil(16).max(1) * CHUNK;
        for n in [1, 100, 1024, 4000, 16_384, 16_385, 20_000, 32_768] {
            assert_eq!(block_size(n), sixteenth(n), "{n}");
        }
        for n in [32_769, 100_000, 500_000, 2_000_000, 100_000_000] {
            assert_eq!(block_size(n), 2 * CHUNK, "{n}");
        }
        // The parallelism the pair stage offers: N/2048 blocks.
        assert_eq!(500_000_usize.div_ceil(block_size(500_000)), 245);
        assert_eq!(100_000_000_usize.div_ceil(block_size(100_000_000)), 48_829);
    }
}
