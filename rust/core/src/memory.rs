//! What a scene needs in memory, checked against what the machine has before anything large
//! is allocated, so a scene too big for the machine is refused with the figures instead of
//! aborting the process when an allocation fails.
//!
//! The per-item figures are lower bounds measured on this engine (peak resident memory less
//! that before the build, over a few steps, one thread; 2026-12-20): a DEM particle 636–691
//! bytes (27,000 and 216,000 particles in a lattice on a floor, with its contact list, Verlet
//! list, cell grid and history), a gas cell 345–410 bytes (27,000 to 10⁶ cells: fields,
//! staggered faces, the pressure solver's multigrid). The check uses 90 % of the smallest, so it
//! refuses only scenes that cannot fit.

use crate::error::{DemError, Result};

/// Engine memory per particle, at least \[bytes\].
pub const BYTES_PER_PARTICLE: u64 = 570;
/// Engine memory per gas cell, at least \[bytes\].
pub const BYTES_PER_CELL: u64 = 310;

/// The least memory the engine needs for `particles` particles and `gas_cells` cells \[bytes\]
/// (saturating: a size beyond u64 is reported as u64::MAX).
pub fn estimate_bytes(particles: usize, gas_cells: usize) -> u64 {
    (particles as u64)
        .saturating_mul(BYTES_PER_PARTICLE)
        .saturating_add((gas_cells as u64).saturating_mul(BYTES_PER_CELL))
}

/// Memory this process can still take \[bytes\]: the least of the system's available memory
/// (`MemAvailable`), the cgroup's limit less its use (v2 `memory.max`, v1
/// `memory.limit_in_bytes`) and the address-space limit (`ulimit -v`) less the process's
/// size. None where none of them can be read (not Linux).
pub fn available_bytes() -> Option<u64> {
    let read = |p: &str| std::fs::read_to_string(p).ok();
    let number = |s: Option<String>| s.and_then(|s| s.trim().parse::<u64>().ok());
    let kb_field = |text: &Option<String>, key: &str| -> Option<u64> {
        let line = text.as_ref()?.lines().find(|l| l.starts_with(key))?;
        let kb: u64 = line[key.len()..].split_whitespace().next()?.parse().ok()?;
        Some(kb.saturating_mul(1024))
    };
    let mut limits = Vec::new();
    limits.extend(kb_field(&read("/proc/meminfo"), "MemAvailable:"));
    if let Some(max) = number(read("/sys/fs/cgroup/memory.max")) {
        let used = number(read("/sys/fs/cgroup/memory.current")).unwrap_or(0);
        limits.push(max.saturating_sub(used));
    }
    if let Some(max) = number(read("/sys/fs/cgroup/memory/memory.limit_in_bytes")) {
        let used = number(read("/sys/fs/cgroup/memory/memory.usage_in_bytes")).unwrap_or(0);
        limits.push(max.saturating_sub(used));
    }
    if let Some(text) = read("/proc/self/limits") {
        let soft = text
            .lines()
            .find(|l| l.starts_with("Max address space"))
            .and_then(|l| l.split_whitespace().nth(3))
            .and_then(|v| v.parse::<u64>().ok());
        if let Some(soft) = soft {
            let size = kb_field(&read("/proc/self/status"), "VmSize:").unwrap_or(0);
            limits.push(soft.saturating_sub(size));
        }
    }
    limits.into_iter().min()
}

/// Refuses a scene whose [`estimate_bytes`] exceeds [`available_bytes`], naming both; and one
/// whose estimate the allocator will not reserve (a fallible reservation of that many bytes,
/// released at once: pages are not touched), where the limits above could not be read or
/// did not tell.
pub fn require_fits(particles: usize, gas_cells: usize) -> Result<()> {
    let need = estimate_bytes(particles, gas_cells);
    let refused = |detail: String| {
        Err(DemError::invalid(
            "scene size",
            format!(
                "{particles} particles and {gas_cells} gas cells need at least {:.3} GB \
                 ({BYTES_PER_PARTICLE} bytes per particle, {BYTES_PER_CELL} per cell) {detail}",
                need as f64 / 1e9
            ),
            "a scene that fits in the memory this process can take",
        ))
    };
    if let Some(have) = available_bytes().filter(|&have| need > have) {
        return refused(format!("but {:.3} GB are available", have as f64 / 1e9));
    }
    let reservable = usize::try_from(need).is_ok_and(|bytes| Vec::<u8>::new().try_reserve_exact(bytes).is_ok());
    if !reservable {
        return refused("but the allocator will not reserve them".into());
    }
    Ok(())
}

/// The most worker threads a simulation may ask for: 4 per core the system reports, at least
/// 64 (more threads than that only oversubscribe the cores, and creating 10⁶ threads would
/// hang).
pub fn max_threads() -> usize {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    (4 * cores).max(64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_scene_beyond_the_machine_is_refused_and_a_small_one_fits() {
        assert!(available_bytes().is_some_and(|b| b > 0));
        assert!(require_fits(1000, 1000).is_ok());
        let err = require_fits(usize::MAX / 2, 0).unwrap_err().to_string();
        assert!(err.contains("scene size") && err.contains("GB are available"), "{err}");
        assert_eq!(estimate_bytes(usize::MAX, usize::MAX), u64::MAX);
        assert!(max_threads() >= 64);
    }
}
