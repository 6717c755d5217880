//! Tests of [`super`].

use super::*;
use crate::dem::material::Material;
use crate::dem::particles::ParticleInput;

fn cloud(n: usize, seed: u64) -> Particles {
    // A deterministic pseudo-random cloud (xorshift), radii 0.8..1.2 mm.
    let mut s = seed;
    let mut next = || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut input = ParticleInput::default();
    for _ in 0..n {
        input.positions.push([next() * 0.03, next() * 0.02, next() * 0.01]);
        input.radii.push(0.8e-3 + 0.4e-3 * next());
    }
    Particles::from_input(&input, &[Material::seed()]).unwrap()
}

/// The cell-list build finds exactly the pairs a brute-force O(N²) search finds.
#[test]
fn cell_list_matches_brute_force() {
    let mut p = cloud(3000, 7);
    let mut list = NeighborList::new(0.2e-3);
    let order = list.spatial_order(&p.position, p.max_radius());
    p.permute(&order);
    list.build(&p, &[], &order);
    let mut found: Vec<(u32, u32)> = Vec::new();
    for i in 0..p.len() {
        for k in list.pair_start[i]..list.pair_start[i + 1] {
            let j = list.pair_partner[k as usize];
            assert!(j as usize > i);
            found.push((p.id[i].min(p.id[j as usize]), p.id[i].max(p.id[j as usize])));
        }
    }
    found.sort();
    let mut brute = Vec::new();
    for i in 0..p.len() {
        for j in 0..p.len() {
            let reach = p.radius[i] + p.radius[j] + 0.2e-3;
            if p.id[i] < p.id[j] && (p.position[i] - p.position[j]).norm_squared() < reach * reach {
                brute.push((p.id[i], p.id[j]));
            }
        }
    }
    brute.sort();
    assert_eq!(found, brute);
    assert!(!found.is_empty());
    // The transpose lists every cross-block pair once, under its partner.
    let block = block_size(p.len());
    let cross = (0..p.len())
        .flat_map(|i| (list.pair_start[i]..list.pair_start[i + 1]).map(move |q| (i, q as usize)))
        .filter(|&(i, q)| list.pair_partner[q] as usize / block != i / block)
        .count();
    let total: usize = (0..p.len())
        .map(|j| (list.cross_start[j + 1] - list.cross_start[j]) as usize)
        .sum();
    assert_eq!(total, cross);
    assert!(
        cross > 0 && cross < list.pair_count(),
        "{cross} of {}",
        list.pair_count()
    );
}

/// Periodic along x and y: the list holds exactly the pairs a brute-force minimum-image
/// search finds, each once, with the image code of the nearest image; the codes derived
/// from the positions (as at a restore) are the same.
#[test]
fn periodic_cell_list_matches_brute_force_minimum_image() {
    let mut p = cloud(3000, 5);
    let periodicity = Periodicity {
        axes: [true, true, false],
        lower: Vec3::zeros(),
        length: Vec3::new(0.03, 0.02, 0.0),
    };
    let mut list = NeighborList::new(0.2e-3);
    list.set_periodicity(periodicity);
    let order = list.spatial_order(&p.position, p.max_radius());
    p.permute(&order);
    list.build(&p, &[], &order);
    let mut found = Vec::new();
    for i in 0..p.len() {
        for q in list.pair_start[i] as usize..list.pair_start[i + 1] as usize {
            let j = list.pair_partner[q] as usize;
            assert!(j > i);
            let (a, b, code) = (p.id[i], p.id[j], list.pair_image[q]);
            found.push((a.min(b), a.max(b), if a < b { code } else { 26 - code }));
        }
    }
    found.sort();
    let mut brute = Vec::new();
    for i in 0..p.len() {
        for j in 0..p.len() {
            if p.id[i] >= p.id[j] {
                continue;
            }
            let code = periodicity.nearest_image(&p.position[i], &p.position[j]);
            let d = p.position[i] - p.position[j] - periodicity.shift(code);
            let reach = p.radius[i] + p.radius[j] + 0.2e-3;
            if d.norm_squared() < reach * reach {
                brute.push((p.id[i], p.id[j], code));
            }
        }
    }
    brute.sort();
    assert_eq!(found, brute);
    let across = found.iter().filter(|f| f.2 != NO_IMAGE).count();
    assert!(across > 50, "{across} pairs across the faces");
    let codes = list.pair_image.clone();
    let mut state = State::default();
    list.save(&mut state);
    let saved = NeighborList::read_state(&state, p.len(), &[]).unwrap();
    list.restore(saved);
    assert_eq!(list.pair_image, codes);
}

/// Histories survive a rebuild with a re-sort that changes every slot (and flips pair
/// orientation where the slot order of the two particles is reversed).
#[test]
fn histories_survive_resort() {
    let mut p = cloud(2000, 11);
    let mut list = NeighborList::new(0.2e-3);
    let order = list.spatial_order(&p.position, p.max_radius());
    p.permute(&order);
    list.build(&p, &[], &order);
    // Tag each pair's history with a value derived from the ordered ids.
    let tag = |a: u32, b: u32| Vec3::new(a as f64, b as f64, 1.0) * if a < b { 1.0 } else { -1.0 };
    for i in 0..p.len() {
        for k in list.pair_start[i] as usize..list.pair_start[i + 1] as usize {
            let j = list.pair_partner[k] as usize;
            let (a, b) = (p.id[i], p.id[j]);
            list.pair_history[k] = tag(a.min(b), a.max(b)) * if a < b { 1.0 } else { -1.0 };
        }
    }
    // Scramble the slots (reverse them), then rebuild.
    let reverse: Vec<u32> = (0..p.len() as u32).rev().collect();
    p.permute(&reverse);
    let order2 = list.spatial_order(&p.position, p.max_radius());
    // Compose: new slot k <- reversed slot order2[k] <- original slot reverse[order2[k]].
    let composed: Vec<u32> = order2.iter().map(|&o| reverse[o as usize]).collect();
    p.permute(&order2);
    list.build(&p, &[], &composed);
    let mut checked = 0;
    for i in 0..p.len() {
        for k in list.pair_start[i] as usize..list.pair_start[i + 1] as usize {
            let j = list.pair_partner[k] as usize;
            let (a, b) = (p.id[i], p.id[j]);
            let expected = tag(a.min(b), a.max(b)) * if a < b { 1.0 } else { -1.0 };
            assert_eq!(list.pair_history[k], expected);
            checked += 1;
        }
    }
    assert!(checked > 100);
}
