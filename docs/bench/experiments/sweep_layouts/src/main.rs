//! A/B/C of the Jacobi sweep's move layouts, interleaved in one process, on a Z-ordered dense
//! random packing (radii 0.4–0.6, fraction 0.9, as `colony bench`'s scaling part but its own
//! randomness). Variants: `pair32` (each pair's separation and both shares, written every sweep:
//! the kernel before session 36), `pair16` (separations per pair, shares per pair set once: its
//! commit `c7e5f9d`), `entry16` (separations per pair, signed shares per incidence entry set once,
//! so the gather has no branch: the kernel since). Base commit `c7e5f9d`.
use std::time::Instant;

use colony_kernel::geometry::{
    ContactList, Incidence, Pair, grid_pairs, normal_and_distance, spatial_order,
};
use colony_kernel::relaxation::shares;
use glam::DVec2;
use rayon::prelude::*;

const MIN: usize = 4096;

#[derive(Clone, Copy)]
struct Pm {
    sep: DVec2,
    si: f64,
    sj: f64,
}

fn worst(a: (f64, usize), b: (f64, usize)) -> (f64, usize) {
    if b.0 > a.0 || (b.0 == a.0 && b.1 < a.1) {
        b
    } else {
        a
    }
}

fn sweep_pair32(
    mv: &mut Vec<Pm>,
    x: &mut [DVec2],
    r: &[f64],
    m: &[f64],
    pairs: &[Pair],
    inc: &Incidence,
) -> f64 {
    mv.resize(
        pairs.len(),
        Pm {
            sep: DVec2::ZERO,
            si: 0.0,
            sj: 0.0,
        },
    );
    let w = mv
        .par_iter_mut()
        .zip(pairs.par_iter())
        .enumerate()
        .with_min_len(MIN)
        .map(|(p, (mv, &[i, j]))| {
            let (i, j) = (i as usize, j as usize);
            let (n, d) = normal_and_distance(x[i], x[j]);
            let xi = (r[i] + r[j] - d).max(0.0);
            let (si, sj) = shares(m[i], m[j]);
            *mv = Pm {
                sep: n * (0.5 * xi),
                si,
                sj,
            };
            (xi, p)
        })
        .reduce(|| (0.0, usize::MAX), worst);
    let mv = &*mv;
    x.par_iter_mut()
        .enumerate()
        .with_min_len(MIN)
        .for_each(|(k, x)| {
            let mut dx = DVec2::ZERO;
            for (p, first) in inc.of(k) {
                let v = mv[p as usize];
                if first {
                    dx += v.sep * v.si
                } else {
                    dx -= v.sep * v.sj
                }
            }
            *x += dx;
        });
    w.0
}

/// The first pass of `pair16` and `entry16`: each pair's separation `α ξ n`, a slot per pair;
/// returns the largest overlap.
fn separations(sep: &mut Vec<DVec2>, x: &[DVec2], r: &[f64], pairs: &[Pair]) -> f64 {
    sep.resize(pairs.len(), DVec2::ZERO);
    sep.par_iter_mut()
        .zip(pairs.par_iter())
        .enumerate()
        .with_min_len(MIN)
        .map(|(p, (s, &[i, j]))| {
            let (i, j) = (i as usize, j as usize);
            let (n, d) = normal_and_distance(x[i], x[j]);
            let xi = (r[i] + r[j] - d).max(0.0);
            *s = n * (0.5 * xi);
            (xi, p)
        })
        .reduce(|| (0.0, usize::MAX), worst)
        .0
}

fn sweep_pair16(
    sep: &mut Vec<DVec2>,
    sh: &[(f64, f64)],
    x: &mut [DVec2],
    r: &[f64],
    pairs: &[Pair],
    inc: &Incidence,
) -> f64 {
    let w = separations(sep, x, r, pairs);
    let sep = &*sep;
    x.par_iter_mut()
        .enumerate()
        .with_min_len(MIN)
        .for_each(|(k, x)| {
            let mut dx = DVec2::ZERO;
            for (p, first) in inc.of(k) {
                let (s, (si, sj)) = (sep[p as usize], sh[p as usize]);
                if first { dx += s * si } else { dx -= s * sj }
            }
            *x += dx;
        });
    w
}

fn sweep_entry16(
    sep: &mut Vec<DVec2>,
    sh: &[f64],
    x: &mut [DVec2],
    r: &[f64],
    pairs: &[Pair],
    inc: &Incidence,
) -> f64 {
    let w = separations(sep, x, r, pairs);
    let sep = &*sep;
    x.par_iter_mut()
        .enumerate()
        .with_min_len(MIN)
        .for_each(|(k, x)| {
            let e = inc.offsets[k] as usize..inc.offsets[k + 1] as usize;
            let mut dx = DVec2::ZERO;
            for (&en, &s) in inc.entries[e.clone()].iter().zip(&sh[e]) {
                dx += sep[(en >> 1) as usize] * s;
            }
            *x += dx;
        });
    w
}

fn main() {
    let n: usize = std::env::args()
        .nth(1)
        .map_or(1_000_000, |s| s.parse().unwrap());
    let reps: usize = std::env::args().nth(2).map_or(15, |s| s.parse().unwrap());
    let sweeps = 5;
    // Dense random packing as the bench's (radii 0.4-0.6, fraction 0.9), splitmix randomness.
    let mut st = 0x9E3779B97F4A7C15u64;
    let mut u = || {
        st = st.wrapping_add(0x9E3779B97F4A7C15);
        let mut z = st;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    };
    let r0: Vec<f64> = (0..n).map(|_| 0.5 * (0.8 + 0.4 * u())).collect();
    let area: f64 = r0.iter().map(|r| std::f64::consts::PI * r * r).sum();
    let side = (area / 0.9).sqrt();
    let x0: Vec<DVec2> = (0..n).map(|_| DVec2::new(side * u(), side * u())).collect();
    let order = spatial_order(&x0, 1.2);
    let x: Vec<DVec2> = order.iter().map(|&k| x0[k as usize]).collect();
    let r: Vec<f64> = order.iter().map(|&k| r0[k as usize]).collect();
    let m: Vec<f64> = r.iter().map(|r| std::f64::consts::PI * r * r).collect();
    let contacts = ContactList::new(n, grid_pairs(&x, &r, 0.0));
    let pairs = &contacts.pairs[..];
    let inc = contacts.incidence();
    let sh16: Vec<(f64, f64)> = pairs
        .iter()
        .map(|&[i, j]| shares(m[i as usize], m[j as usize]))
        .collect();
    let she: Vec<f64> = inc
        .entries
        .iter()
        .map(|&e| {
            let [i, j] = pairs[(e >> 1) as usize];
            let (a, b) = shares(m[i as usize], m[j as usize]);
            if e & 1 == 1 { a } else { -b }
        })
        .collect();
    println!("n {n} pairs {} reps {reps} sweeps {sweeps}", pairs.len());
    for threads in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut t = vec![Vec::new(); 3];
            let mut finals: Vec<Vec<DVec2>> = vec![Vec::new(); 3];
            let (mut a, mut b, mut c) = (Vec::new(), Vec::new(), Vec::new());
            for rep in 0..reps + 1 {
                for v in 0..3 {
                    let mut y = x.clone();
                    let s = Instant::now();
                    for _ in 0..sweeps {
                        match v {
                            0 => { sweep_pair32(&mut a, &mut y, &r, &m, pairs, inc); }
                            1 => { sweep_pair16(&mut b, &sh16, &mut y, &r, pairs, inc); }
                            _ => { sweep_entry16(&mut c, &she, &mut y, &r, pairs, inc); }
                        }
                    }
                    let e = s.elapsed().as_secs_f64() / sweeps as f64;
                    if rep > 0 { t[v].push(e); }
                    finals[v] = y;
                }
            }
            assert!(finals[0] == finals[1] && finals[1] == finals[2], "variants differ");
            let med = |v: &Vec<f64>| { let mut s = v.clone(); s.sort_by(f64::total_cmp); (s[0], s[s.len() / 2]) };
            let r: Vec<String> = t.iter().map(|v| { let (mn, md) = med(v); format!("min {:.3e} med {:.3e}", mn, md) }).collect();
            // Repeat by repeat, pair32's time over the variant's: median [least..most].
            let paired = |v: usize| {
                let mut q: Vec<f64> = (0..reps).map(|k| t[0][k] / t[v][k]).collect();
                q.sort_by(f64::total_cmp);
                format!("median {:.3} [{:.3}..{:.3}]", q[reps / 2], q[0], q[reps - 1])
            };
            println!("threads {threads}: pair32 {} | pair16 {} | entry16 {} | paired pair32/pair16 {} pair32/entry16 {}", r[0], r[1], r[2], paired(1), paired(2));
        });
    }
}
