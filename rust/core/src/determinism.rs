//! The rules that make a run the same bits for any thread count: work is split into fixed
//! pieces whose size depends on the problem only (never on the thread pool), and every sum
//! over pieces is taken in piece order. Every parallel stage uses these.

/// Particles per parallel work item. Fixed, so that results never depend on the thread count.
pub const CHUNK: usize = 1024;

/// Slots per block of the pair stage for `n` particles: a whole number of [`CHUNK`]s, about a
/// sixteenth of the particles (work for any thread count; a block's pairs whose partner lies
/// beyond it — about one cell layer's worth — are gathered afterwards). Depends on `n` only.
pub fn block_size(n: usize) -> usize {
    n.div_ceil(CHUNK).div_ceil(16).max(1) * CHUNK
}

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
