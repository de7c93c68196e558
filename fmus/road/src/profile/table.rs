//! The sums of sinusoids (iso8608, band_random) tabulated in tiles: O(1) per
//! evaluation instead of one sin/cos pair per component.
//!
//! f(s) = Σ_i B_i·cos(k_i·s + ψ_i) with f' and f'' is split into bands of
//! wavenumber, each a factor BAND_RATIO = 4 wide (band j holds the terms with
//! k in (k_max/4^(j+1), k_max/4^j]). Each band's sum is tabulated on its own
//! nodes s_m = m·h_j, h_j = 1/(40·k_j/2π) with k_j the band's highest
//! wavenumber, and interpolated between two nodes by the quintic
//! Hermite polynomial that matches f, f', f'' at both; f is the sum of the
//! bands' interpolants. Each is C² (y, y_dot, y_ddot continuous), and its
//! first and second derivatives are the exact derivatives of the interpolated
//! f.
//!
//! Error of a quintic Hermite interpolant of cos(ks): ≤ (kh)⁶/46 080 of the
//! amplitude for f (the remainder f⁽⁶⁾·(u(1−u))³h⁶/6!), and O((kh)⁴) for f''.
//! Every term has at least 40 nodes per period in a banded table (kh ≤ 2π/40
//! = 0.157), 32 in a table of one band (see below). The tests
//! measure the error of y, y_dot, y_ddot against the direct sum below 1e-9,
//! 1e-7, 1e-5 of each signal's RMS (`tiled_sum_matches_the_direct_sum` in
//! `tests.rs`; measured 2.2e-10, 8.7e-9, 6.2e-7 for iso8608 with a point
//! contact).
//!
//! Why bands: the previous design, one table at the finest spacing (32 nodes
//! per shortest period), filled every term on every node. The
//! long waves, which carry most of the amplitude, do not need that. For
//! iso8608 (64 lines per octave over 10.7 octaves) the bands cost about 214
//! term-updates per finest-spacing node instead of 684. On road_30kmh the
//! road's sample drops from 7,900 to 3,600 instructions per macro step
//! (callgrind). With 32 nodes per period in each band the y error would
//! break the 1e-9 stated (1.3e-9 of its RMS for band_random, 8.2e-10 for
//! iso8608), because each band's long waves, which dominate y, now sit at
//! their band's coarse spacing; 40 nodes bring it to 3.3e-10 and 2.2e-10.
//! Against the single table at 32 nodes, y's error is larger (3.8e-11 then),
//! and y_dot's and y_ddot's are smaller (2.8e-8 and 1.6e-6 then). Ratios of 2
//! and 8 between the bands cost 9 % more.
//!
//! The bands are used only where they fill less than one table at 32 nodes
//! per period would (terms × nodes per unit length, summed over the bands):
//! iso8608's log-spaced lines, where a quarter of the cost remains. For
//! band_random's evenly spaced lines most terms are in the top band, and the
//! banded table at 40 nodes cost 15 % more in seat_regenerative's road than
//! the single one, which it keeps (32 nodes, the errors as before the bands).
//!
//! The nodes are filled on demand, TILE nodes at a time, into SLOTS tiles per
//! band allocated when the profile is built (nothing is allocated afterwards); a
//! tile's nodes start from one direct sin/cos per component at its first node,
//! then rotate by (cos k h, sin k h) from node to node (a few flops per
//! component and node, rounding ≤ TILE·eps of the amplitude). A node's value is
//! a function of its index only, so the profile stays a pure function of time:
//! a rollback, a state restored or a clone (which shares the tiles) sees the
//! same signal. Far outside the tiles' index range (|s/h| > 2⁵²) or for a
//! non-finite s, the direct sum is evaluated instead.

use std::sync::{Arc, Mutex};

/// Nodes per period of the highest component of each band, when the terms
/// are split into bands.
const NODES_PER_PERIOD_BANDED: f64 = 40.0;
/// Nodes per period of the highest component with one band.
const NODES_PER_PERIOD_ONE_BAND: f64 = 32.0;
/// Ratio of the highest to the lowest wavenumber of a band.
const BAND_RATIO: f64 = 4.0;
/// Intervals per tile.
const TILE: usize = 32;
/// Tiles kept per band: the current one, its neighbours, one more for a rollback.
const SLOTS: usize = 4;

/// One term B·cos(k s + ψ), with the rotation over one node spacing of its band.
#[derive(Clone, Debug, PartialEq)]
struct Term {
    b: f64,
    bk: f64,
    bk2: f64,
    k: f64,
    psi: f64,
    cos_kh: f64,
    sin_kh: f64,
}

/// The terms of one band and its node spacing.
#[derive(Clone, Debug, PartialEq)]
struct Band {
    terms: Vec<Term>,
    h: f64,
}

struct Tile {
    /// Index of the tile (its first node is index·TILE), i64::MIN when empty.
    index: i64,
    /// f, f', f'' at the TILE + 1 nodes.
    nodes: Vec<[f64; 3]>,
}

/// One band's tiles.
struct Tiles {
    slots: Vec<Tile>,
    /// The slot the next fill overwrites (round robin).
    next: usize,
}

/// f(s) = Σ B_i·cos(k_i s + ψ_i) and its first two derivatives, tabulated.
#[derive(Clone)]
pub struct SineTable {
    /// The terms by band, the highest wavenumbers first (at least one band).
    bands: Vec<Band>,
    /// The tiles of each band, in the order of `bands`.
    tiles: Arc<Mutex<Vec<Tiles>>>,
}

impl std::fmt::Debug for SineTable {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let terms: usize = self.bands.iter().map(|b| b.terms.len()).sum();
        write!(f, "SineTable({terms} terms in {} bands, h = {})", self.bands.len(), self.spacing())
    }
}

impl PartialEq for SineTable {
    fn eq(&self, other: &Self) -> bool {
        self.bands == other.bands
    }
}

fn term(b: f64, k: f64, psi: f64, h: f64) -> Term {
    let (sin_kh, cos_kh) = (k * h).sin_cos();
    Term { b, bk: b * k, bk2: b * k * k, k, psi, cos_kh, sin_kh }
}

/// Node spacing for a band whose highest wavenumber is `k_max`, at `nodes`
/// nodes per its period.
fn spacing_for(k_max: f64, nodes: f64) -> f64 {
    if k_max > 0.0 {
        std::f64::consts::TAU / (nodes * k_max)
    } else {
        1.0
    }
}

impl SineTable {
    /// From (B, k, ψ) per term; k > 0.
    pub fn new(terms: impl IntoIterator<Item = (f64, f64, f64)>) -> SineTable {
        let raw: Vec<(f64, f64, f64)> = terms.into_iter().collect();
        let k_max = raw.iter().map(|t| t.1.abs()).fold(0.0, f64::max);
        let band_of = |k: f64| -> usize {
            if k_max > 0.0 && k.abs() > 0.0 {
                ((k_max / k.abs()).ln() / BAND_RATIO.ln()).floor().clamp(0.0, 64.0) as usize
            } else {
                0
            }
        };
        let n_bands = raw.iter().map(|t| band_of(t.1) + 1).max().unwrap_or(1);
        let mut members: Vec<Vec<(f64, f64, f64)>> = vec![Vec::new(); n_bands];
        for &t in &raw {
            members[band_of(t.1)].push(t);
        }
        members.retain(|m| !m.is_empty());
        // Bands pay when the long waves hold many of the terms (iso8608's
        // log-spaced lines); for lines spaced evenly (band_random) most terms
        // sit in the top band and the finer nodes of the banded table would
        // cost more than they save. Filling cost per unit length: terms x
        // nodes per unit length, summed over the bands.
        let band_max = |m: &[(f64, f64, f64)]| m.iter().map(|t| t.1.abs()).fold(0.0, f64::max);
        let banded_cost: f64 = members.iter().map(|m| m.len() as f64 * NODES_PER_PERIOD_BANDED * band_max(m)).sum();
        let one_band_cost = raw.len() as f64 * NODES_PER_PERIOD_ONE_BAND * k_max;
        if banded_cost >= one_band_cost {
            members = vec![raw];
        }
        let nodes = if members.len() > 1 { NODES_PER_PERIOD_BANDED } else { NODES_PER_PERIOD_ONE_BAND };
        let bands: Vec<Band> = members
            .into_iter()
            .map(|m| {
                let h = spacing_for(band_max(&m), nodes);
                Band { terms: m.into_iter().map(|(b, k, psi)| term(b, k, psi, h)).collect(), h }
            })
            .collect();
        let tiles = (0..bands.len())
            .map(|_| Tiles {
                slots: (0..SLOTS).map(|_| Tile { index: i64::MIN, nodes: vec![[0.0; 3]; TILE + 1] }).collect(),
                next: 0,
            })
            .collect();
        SineTable { bands, tiles: Arc::new(Mutex::new(tiles)) }
    }

    /// Node spacing of the band of the highest wavenumbers (the finest).
    pub fn spacing(&self) -> f64 {
        self.bands[0].h
    }

    /// f, f', f'' by the direct sum (one sin/cos pair per term, band by band):
    /// where the tiles' index range ends.
    pub fn direct(&self, s: f64) -> [f64; 3] {
        let (mut f, mut d1, mut d2) = (0.0, 0.0, 0.0);
        for t in self.bands.iter().flat_map(|b| &b.terms) {
            let (sn, co) = (t.k * s + t.psi).sin_cos();
            f += t.b * co;
            d1 -= t.bk * sn;
            d2 -= t.bk2 * co;
        }
        [f, d1, d2]
    }

    /// The nodes of tile `index` of `band`.
    fn fill(band: &Band, index: i64, nodes: &mut [[f64; 3]]) {
        nodes.iter_mut().for_each(|n| *n = [0.0; 3]);
        let s0 = (index as f64 * TILE as f64) * band.h;
        // Four terms per pass: four independent rotations in flight, each node
        // still summed in the order of the terms.
        let mut groups = band.terms.chunks_exact(4);
        for g in groups.by_ref() {
            let mut cs: [(f64, f64); 4] = std::array::from_fn(|j| {
                let (sn, co) = (g[j].k * s0 + g[j].psi).sin_cos();
                (co, sn)
            });
            for n in nodes.iter_mut() {
                for (t, (co, sn)) in g.iter().zip(cs.iter_mut()) {
                    n[0] += t.b * *co;
                    n[1] -= t.bk * *sn;
                    n[2] -= t.bk2 * *co;
                    (*co, *sn) = (*co * t.cos_kh - *sn * t.sin_kh, *sn * t.cos_kh + *co * t.sin_kh);
                }
            }
        }
        for t in groups.remainder() {
            let (mut sn, mut co) = (t.k * s0 + t.psi).sin_cos();
            for n in nodes.iter_mut() {
                n[0] += t.b * co;
                n[1] -= t.bk * sn;
                n[2] -= t.bk2 * co;
                (co, sn) = (co * t.cos_kh - sn * t.sin_kh, sn * t.cos_kh + co * t.sin_kh);
            }
        }
    }

    /// f, f', f'' at s: the sum over the bands of the quintic Hermite
    /// interpolant of each band's nodes.
    pub fn eval(&self, s: f64) -> [f64; 3] {
        let mut tiles = self.tiles.lock().unwrap_or_else(|e| e.into_inner());
        let mut sum = [0.0; 3];
        for (band, tiles) in self.bands.iter().zip(tiles.iter_mut()) {
            let pos = s / band.h;
            if !(pos.abs() < 4.5e15) {
                return self.direct(s);
            }
            let node = pos.floor();
            let u = pos - node;
            let node = node as i64;
            let (index, m) = (node.div_euclid(TILE as i64), node.rem_euclid(TILE as i64) as usize);
            let slot = match tiles.slots.iter().position(|t| t.index == index) {
                Some(k) => k,
                None => {
                    let k = tiles.next;
                    tiles.next = (k + 1) % SLOTS;
                    let tile = &mut tiles.slots[k];
                    tile.index = i64::MIN;
                    Self::fill(band, index, &mut tile.nodes);
                    tile.index = index;
                    k
                }
            };
            let nodes = &tiles.slots[slot].nodes;
            let v = hermite5(nodes[m], nodes[m + 1], band.h, u);
            for (a, b) in sum.iter_mut().zip(v) {
                *a += b;
            }
        }
        sum
    }
}

/// The quintic through (f, f', f'') at u = 0 (p) and u = 1 (q), nodes h apart:
/// f, f', f'' at u ∈ [0, 1).
fn hermite5(p: [f64; 3], q: [f64; 3], h: f64, u: f64) -> [f64; 3] {
    let (a0, a1, a2) = (p[0], p[1] * h, 0.5 * p[2] * h * h);
    let r0 = q[0] - (a0 + a1 + a2);
    let r1 = q[1] * h - (a1 + 2.0 * a2);
    let r2 = q[2] * h * h - 2.0 * a2;
    let a3 = 10.0 * r0 - 4.0 * r1 + 0.5 * r2;
    let a4 = -15.0 * r0 + 7.0 * r1 - r2;
    let a5 = 6.0 * r0 - 3.0 * r1 + 0.5 * r2;
    let f = a0 + u * (a1 + u * (a2 + u * (a3 + u * (a4 + u * a5))));
    let d1 = a1 + u * (2.0 * a2 + u * (3.0 * a3 + u * (4.0 * a4 + u * 5.0 * a5)));
    let d2 = 2.0 * a2 + u * (6.0 * a3 + u * (12.0 * a4 + u * 20.0 * a5));
    [f, d1 / h, d2 / (h * h)]
}
