//! The gas step allocates nothing after its first: every buffer its stages hand on, the
//! immersed boundary's update buffers, the pressure solver's hierarchy and its vectors are
//! sized once and reused. Counted with a counting global allocator over whole gas steps of a
//! scene with every part switched on (particles in a packing, a die and a descending punch as
//! immersed walls, a pressure outlet, the multigrid solver), run as a simulation runs its gas:
//! on a worker of its thread pool (a call from outside a pool makes rayon allocate to inject
//! the jobs). One test in this binary, so that nothing else allocates beside it.

use demcfd_core::gas::{Boundary, GasConfig, GasSolver, Grid, ParticleView};
use demcfd_core::{Motion, Shape, Vec3, Wall};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);
static BYTES: AtomicUsize = AtomicUsize::new(0);

// SAFETY: every call is passed on to the system allocator unchanged; the counters only count.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        BYTES.fetch_add(layout.size(), Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        BYTES.fetch_add(layout.size(), Ordering::Relaxed);
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        BYTES.fetch_add(new_size, Ordering::Relaxed);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static COUNTING: Counting = Counting;

const THREADS: usize = 2;
const STEPS: usize = 6;

#[test]
fn a_gas_step_after_the_first_allocates_nothing() {
    let h = 0.5e-3;
    let mut b = [Boundary::wall(); 6];
    b[5] = Boundary::PressureOutlet { pressure: 0.0 };
    let grid = Grid::new([16, 16, 24], h, [0.0; 3], b).unwrap();
    let mut gas = GasSolver::new(GasConfig::air(grid)).unwrap();
    // A 4 mm die through a 4 mm plate, centred; its punch descends from the mouth.
    let c = Vec3::new(4e-3, 4e-3, 4e-3);
    let hole = Shape::Box {
        half_extents: Vec3::new(2e-3, 2e-3, 8e-3),
    }
    .transformed(Default::default(), c);
    let plate = Shape::Box {
        half_extents: Vec3::new(1.0, 1.0, 2e-3),
    }
    .transformed(Default::default(), Vec3::new(0.0, 0.0, 2e-3));
    let punch = Wall::new(
        Shape::Box {
            half_extents: Vec3::new(2e-3, 2e-3, 2e-3),
        }
        .transformed(Default::default(), Vec3::new(4e-3, 4e-3, 2e-3)),
        0,
    )
    .moving(Motion::Linear {
        velocity: Vec3::new(0.0, 0.0, -0.1),
        start: 0.0,
        stop: f64::INFINITY,
    });
    gas.set_walls(vec![Wall::new(plate.difference(hole), 0), punch]);
    // A lattice plug of seed particles on the plate, all in a packing (six contacts each).
    let r = 125e-6;
    let mut x = Vec::new();
    for k in 0..12 {
        for j in 0..24 {
            for i in 0..24 {
                x.push(Vec3::new(
                    (2 * i + 5) as f64 * r,
                    (2 * j + 5) as f64 * r,
                    4e-3 + (2 * k + 1) as f64 * r,
                ));
            }
        }
    }
    let v = vec![Vec3::new(0.0, 0.0, -0.01); x.len()];
    let radii = vec![r; x.len()];
    let contacts = vec![6u32; x.len()];
    let view = ParticleView {
        positions: &x,
        velocities: &v,
        radii: &radii,
        contacts: &contacts,
        material: &[],
        coarse_grain: &[],
    };
    let mut forces = vec![Vec3::zeros(); x.len()];
    // As a simulation steps its gas: on a worker of its own thread pool.
    let pool = rayon::ThreadPoolBuilder::new().num_threads(THREADS).build().unwrap();
    pool.install(|| {
        gas.start(&view);
        let dt = 1e-4;
        gas.step(&view, dt, &mut forces).unwrap();
        for step in 2..=STEPS {
            let (count, bytes) = (ALLOCATIONS.load(Ordering::Relaxed), BYTES.load(Ordering::Relaxed));
            gas.step(&view, dt, &mut forces).unwrap();
            let count = ALLOCATIONS.load(Ordering::Relaxed) - count;
            let bytes = BYTES.load(Ordering::Relaxed) - bytes;
            println!("gas step {step}: {count} allocations ({bytes} bytes)");
            assert_eq!(count, 0, "gas step {step}: {count} allocations ({bytes} bytes)");
        }
    });
    assert!(gas.last_solve.iterations > 0 && forces.iter().any(|f| f.norm() > 0.0));
}
