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
//! The nodes are filled on demand, TILE nodes at a time; a tile's nodes
//! start from one direct sin/cos per component at its first node, then
//! rotate by (cos k h, sin k h) from node to node (a few flops per component
//! and node, rounding ≤ TILE·eps of the amplitude). A tile keeps, for each of
//! its TILE intervals, the coefficients of the interval's quintic (and the
//! products of coefficients its derivatives use), computed once when it is
//! filled: an evaluation is then three Horner sums per band. A node's value
//! is a function of its index only, so the profile stays a pure function of
//! time: a rollback, a state restored or a clone (which shares the reader's
//! tiles) sees the same signal. Far outside the tiles' index range
//! (|s/h| > 2⁵²) or for a non-finite s, the direct sum is evaluated instead.
//!
//! The fill's inner loop (`lanes`) keeps each term's (cos, sin) in one SSE2
//! register (x86-64's baseline: no target-cpu needed), subtracts
//! (Bk², Bk)·(cos, sin) from (f'', f') at once and rotates both lanes with
//! the same products and sums as one term at a time: the nodes are the same
//! bit for bit as the scalar loop's (and, lane by lane, on aarch64). About
//! 13 instructions per term and node, against 18 for the scalar loop. Adding
//! each node's terms two lanes at a time would take fewer, but it changes the
//! order of the sums, and so the last bits of every iso8608 and band_random
//! output; kept as it is.
//!
//! Tiles are shared. A [`SineTable`] built with the terms of one already
//! alive in the process (the same profile, parameters and seed: two wheels
//! on one track) uses its store of tiles, so the tiles one reader filled
//! serve the other: full_vehicle_stack's rear wheels read, 2.8 m behind the
//! front ones, the tiles the front filled. "In the process" is in one loaded
//! library: a host that loads an FMU's library once for all its instances
//! (the harness, fmpy) shares; a host that loads a copy per instance does
//! not, and each copy fills its own, as before. Two levels: each reader
//! keeps SLOTS tiles per band of its own (round robin: the current one, its
//! neighbours, one more for a rollback), where an evaluation looks first,
//! under its own lock; on a miss it takes the tile from the store (under the
//! store's lock; copying the tile's coefficients), which fills it if no
//! reader has. The store is direct-mapped (tile i in slot i mod n), n per
//! band a power of two sized by [`SineTable::reach`] from the spread of the
//! readers' declared offsets (the road declares its `delay`): enough that the
//! front's tiles are still there when the rear comes by (128 slots in the
//! finest band for 2.8 m). Readers that declared nothing, or further apart
//! than MAX_SLOTS tiles, still read the same values: their own tiles spare
//! them from refilling at each evaluation, and they fill at most what lone
//! readers would. Memory is allocated when the profile is built and by
//! `reach`, at initialization; nothing after.

use std::sync::{Arc, Mutex, Weak};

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
/// Pairs of terms a fill rotates together.
const GROUP: usize = 2;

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

/// Two terms side by side, for the fill's two-lane arithmetic: the term
/// 2i in lane 0, 2i + 1 in lane 1.
#[derive(Clone, Debug, PartialEq)]
struct Pair {
    b: [f64; 2],
    bk: [f64; 2],
    bk2: [f64; 2],
    cos_kh: [f64; 2],
    sin_kh: [f64; 2],
}

/// The terms of one band and its node spacing.
#[derive(Clone, Debug, PartialEq)]
struct Band {
    terms: Vec<Term>,
    /// The terms two by two (the last one left out of an odd count).
    pairs: Vec<Pair>,
    h: f64,
    /// h².
    hh: f64,
}

impl Band {
    fn new(terms: Vec<Term>, h: f64) -> Band {
        let pairs = terms
            .chunks_exact(2)
            .map(|t| Pair {
                b: [t[0].b, t[1].b],
                bk: [t[0].bk, t[1].bk],
                bk2: [t[0].bk2, t[1].bk2],
                cos_kh: [t[0].cos_kh, t[1].cos_kh],
                sin_kh: [t[0].sin_kh, t[1].sin_kh],
            })
            .collect();
        Band { terms, pairs, h, hh: h * h }
    }
}

struct Tile {
    /// Index of the tile (its first node is index·TILE), i64::MIN when empty.
    index: i64,
    /// The quintic of each of its TILE intervals ([`quintic`]).
    quintics: Vec<Quintic>,
}

fn empty_tiles(n: usize) -> Vec<Tile> {
    (0..n).map(|_| Tile { index: i64::MIN, quintics: vec![[0.0; 11]; TILE] }).collect()
}

/// One band's shared tiles, direct-mapped: tile `index` is kept in slot
/// index mod slots.len(), a power of two (at least SLOTS).
struct Tiles {
    slots: Vec<Tile>,
}

/// One reader's tiles of a band: SLOTS of them (the current one, its
/// neighbours, one more for a rollback), refilled round robin.
struct Own {
    slots: Vec<Tile>,
    /// The slot the next miss overwrites.
    next: usize,
}

/// The tiles of every band, and the offsets its readers declared.
struct Cache {
    tiles: Vec<Tiles>,
    /// f, f', f'' at the TILE + 1 nodes of the tile being filled.
    nodes: Vec<[f64; 3]>,
    /// The least and the greatest offset declared by [`SineTable::reach`].
    offsets: Option<(f64, f64)>,
    /// Tiles filled (the tests count them).
    #[cfg(test)]
    fills: u64,
}

/// The terms by band and their tiles: one per distinct table in the
/// process (see [`SineTable::new`]).
struct Store {
    /// The terms by band, the highest wavenumbers first (at least one band).
    bands: Vec<Band>,
    cache: Mutex<Cache>,
}

impl Store {
    fn new(bands: Vec<Band>) -> Store {
        let tiles = bands.iter().map(|_| Tiles { slots: empty_tiles(SLOTS) }).collect();
        #[cfg(test)]
        let cache = Cache { tiles, nodes: vec![[0.0; 3]; TILE + 1], offsets: None, fills: 0 };
        #[cfg(not(test))]
        let cache = Cache { tiles, nodes: vec![[0.0; 3]; TILE + 1], offsets: None };
        Store { bands, cache: Mutex::new(cache) }
    }

    /// The quintics of tile `index` of band `j` into `out`: from the shared
    /// slot if a reader filled it, else filled there.
    fn fetch(&self, j: usize, index: i64, out: &mut [Quintic]) {
        let mut cache = self.cache.lock().unwrap_or_else(|e| e.into_inner());
        let cache = &mut *cache;
        let slots = &mut cache.tiles[j].slots;
        let k = (index as usize) & (slots.len() - 1);
        let tile = &mut slots[k];
        if tile.index != index {
            tile.index = i64::MIN;
            let band = &self.bands[j];
            SineTable::fill(band, index, &mut cache.nodes);
            for (q, n) in tile.quintics.iter_mut().zip(cache.nodes.windows(2)) {
                *q = quintic(n[0], n[1], band.h);
            }
            tile.index = index;
            #[cfg(test)]
            {
                cache.fills += 1;
            }
        }
        out.copy_from_slice(&tile.quintics);
    }
}

/// The stores of the tables alive in this process (this library: a host
/// that loads the FMU's binary once for several instances shares them).
static STORES: Mutex<Vec<Weak<Store>>> = Mutex::new(Vec::new());

/// Most slots a band is given for its readers' offsets (3.2 MB of nodes):
/// readers further apart still read the same values, refilling their tiles.
const MAX_SLOTS: usize = 4096;

/// f(s) = Σ B_i·cos(k_i s + ψ_i) and its first two derivatives, tabulated.
#[derive(Clone)]
pub struct SineTable {
    store: Arc<Store>,
    /// This reader's tiles, in the order of the bands (a clone shares them).
    own: Arc<Mutex<Vec<Own>>>,
}

impl std::fmt::Debug for SineTable {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let bands = &self.store.bands;
        let terms: usize = bands.iter().map(|b| b.terms.len()).sum();
        write!(f, "SineTable({terms} terms in {} bands, h = {})", bands.len(), self.spacing())
    }
}

impl PartialEq for SineTable {
    fn eq(&self, other: &Self) -> bool {
        self.store.bands == other.store.bands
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
                Band::new(m.into_iter().map(|(b, k, psi)| term(b, k, psi, h)).collect(), h)
            })
            .collect();
        let mut stores = STORES.lock().unwrap_or_else(|e| e.into_inner());
        stores.retain(|w| w.strong_count() > 0);
        let store = match stores.iter().filter_map(Weak::upgrade).find(|st| st.bands == bands) {
            Some(store) => store,
            None => {
                let store = Arc::new(Store::new(bands));
                stores.push(Arc::downgrade(&store));
                store
            }
        };
        SineTable::reader(store)
    }

    /// A reader of `store` with tiles of its own.
    fn reader(store: Arc<Store>) -> SineTable {
        let own = store.bands.iter().map(|_| Own { slots: empty_tiles(SLOTS), next: 0 }).collect();
        SineTable { store, own: Arc::new(Mutex::new(own)) }
    }

    /// The same table with tiles of its own, shared with no other (tests:
    /// what a lone instance computes).
    #[cfg(test)]
    pub(super) fn lone(&self) -> SineTable {
        SineTable::reader(Arc::new(Store::new(self.store.bands.clone())))
    }

    /// Whether the two share their tiles.
    #[cfg(test)]
    pub(super) fn shares_with(&self, other: &SineTable) -> bool {
        Arc::ptr_eq(&self.store, &other.store)
    }

    /// Tiles filled so far by every table that shares these tiles.
    #[cfg(test)]
    pub(super) fn fills(&self) -> u64 {
        self.store.cache.lock().unwrap_or_else(|e| e.into_inner()).fills
    }

    /// Declares a reader that evaluates s − `offset` where another declared
    /// reader evaluates s (a rear wheel: offset = wheelbase, or the delay in
    /// time): each band keeps enough slots that the tiles the readers ahead
    /// filled are still there when the last one comes by (up to MAX_SLOTS;
    /// further apart, the tiles are filled again). Allocates; call it when
    /// the profile is set up, not while stepping. Values never depend on it.
    pub fn reach(&self, offset: f64) {
        if !offset.is_finite() {
            return;
        }
        let mut cache = self.store.cache.lock().unwrap_or_else(|e| e.into_inner());
        let (lo, hi) = match cache.offsets {
            Some((lo, hi)) => (lo.min(offset), hi.max(offset)),
            None => (offset, offset),
        };
        cache.offsets = Some((lo, hi));
        for (band, tiles) in self.store.bands.iter().zip(cache.tiles.iter_mut()) {
            let apart = ((hi - lo) / (TILE as f64 * band.h)).ceil();
            let n = if apart < MAX_SLOTS as f64 { (apart as usize + SLOTS).next_power_of_two() } else { MAX_SLOTS };
            if n > tiles.slots.len() {
                tiles.slots = empty_tiles(n);
            }
        }
    }

    /// Node spacing of the band of the highest wavenumbers (the finest).
    pub fn spacing(&self) -> f64 {
        self.store.bands[0].h
    }

    /// f, f', f'' by the direct sum (one sin/cos pair per term, band by band):
    /// where the tiles' index range ends.
    pub fn direct(&self, s: f64) -> [f64; 3] {
        let (mut f, mut d1, mut d2) = (0.0, 0.0, 0.0);
        for t in self.store.bands.iter().flat_map(|b| &b.terms) {
            let (sn, co) = (t.k * s + t.psi).sin_cos();
            f += t.b * co;
            d1 -= t.bk * sn;
            d2 -= t.bk2 * co;
        }
        [f, d1, d2]
    }

    /// The nodes of tile `index` of `band`.
    fn fill(band: &Band, index: i64, nodes: &mut [[f64; 3]]) {
        Self::fill_by(band, index, nodes, lanes::accumulate::<GROUP>, lanes::accumulate::<1>);
    }

    /// `fill` with the inner loop for GROUP pairs and for one pair given.
    fn fill_by(
        band: &Band,
        index: i64,
        nodes: &mut [[f64; 3]],
        groups_of: impl Fn(&[Pair; GROUP], [lanes::Start; GROUP], &mut [[f64; 3]]),
        pair: impl Fn(&[Pair; 1], [lanes::Start; 1], &mut [[f64; 3]]),
    ) {
        nodes.iter_mut().for_each(|n| *n = [0.0; 3]);
        let s0 = (index as f64 * TILE as f64) * band.h;
        let start = |t: &Term| {
            let (sn, co) = (t.k * s0 + t.psi).sin_cos();
            (co, sn)
        };
        // GROUP pairs of terms per pass: their rotations in flight together,
        // two terms to a register; each node still summed in the order of
        // the terms, so that a node is the same whatever the grouping.
        let (groups, single) = band.pairs.as_chunks::<GROUP>();
        let (members, rest) = band.terms.as_chunks::<{ 2 * GROUP }>();
        for (g, ts) in groups.iter().zip(members) {
            let cs: [lanes::Start; GROUP] = std::array::from_fn(|j| {
                let ((c0, s0), (c1, s1)) = (start(&ts[2 * j]), start(&ts[2 * j + 1]));
                ([c0, c1], [s0, s1])
            });
            groups_of(g, cs, nodes);
        }
        for (p, ts) in single.iter().zip(rest.as_chunks::<2>().0) {
            let ((c0, s0), (c1, s1)) = (start(&ts[0]), start(&ts[1]));
            pair(std::array::from_ref(p), [([c0, c1], [s0, s1])], nodes);
        }
        if rest.len() % 2 == 1 {
            let t = &rest[rest.len() - 1];
            let (mut co, mut sn) = start(t);
            for n in nodes.iter_mut() {
                n[0] += t.b * co;
                n[1] -= t.bk * sn;
                n[2] -= t.bk2 * co;
                (co, sn) = (co * t.cos_kh - sn * t.sin_kh, sn * t.cos_kh + co * t.sin_kh);
            }
        }
    }

    /// The nodes of tile `index` of `band` as the fill before the two-lane
    /// arithmetic computed them, one term at a time: what `fill` must equal
    /// bit for bit (tests).
    #[cfg(test)]
    fn fill_scalar(band: &Band, index: i64, nodes: &mut [[f64; 3]]) {
        nodes.iter_mut().for_each(|n| *n = [0.0; 3]);
        let s0 = (index as f64 * TILE as f64) * band.h;
        for t in &band.terms {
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
        let store = &*self.store;
        let mut own = self.own.lock().unwrap_or_else(|e| e.into_inner());
        let mut sum = [0.0; 3];
        for (j, (band, mine)) in store.bands.iter().zip(own.iter_mut()).enumerate() {
            let pos = s / band.h;
            if !(pos.abs() < 4.5e15) {
                return self.direct(s);
            }
            // floor(pos), exactly (|pos| < 2⁵³), without a call to libm's floor.
            let mut node = pos as i64;
            if node as f64 > pos {
                node -= 1;
            }
            let u = pos - node as f64;
            let (index, m) = (node.div_euclid(TILE as i64), node.rem_euclid(TILE as i64) as usize);
            let slot = match mine.slots.iter().position(|t| t.index == index) {
                Some(k) => k,
                None => {
                    let k = mine.next;
                    mine.next = (k + 1) % SLOTS;
                    let tile = &mut mine.slots[k];
                    tile.index = i64::MIN;
                    store.fetch(j, index, &mut tile.quintics);
                    tile.index = index;
                    k
                }
            };
            let v = hermite5(&mine.slots[slot].quintics[m], u, band.h, band.hh);
            for (a, b) in sum.iter_mut().zip(v) {
                *a += b;
            }
        }
        sum
    }
}

/// The fill's inner loop over the nodes for G pairs of terms: add each
/// term's B·cos, −Bk·sin, −Bk²·cos to the nodes in the order of the terms,
/// and rotate its (cos, sin) by (cos kh, sin kh) from node to node. On
/// x86-64 two terms to an SSE2 register (the baseline target: no
/// target-cpu needed); elsewhere lane by lane. The same IEEE operations on
/// the same operands in the same order either way: the nodes are the same
/// bit for bit as one term at a time (`fill_scalar`).
mod lanes {
    use super::Pair;

    /// (cos, sin) of each pair's two terms at the first node.
    pub(super) type Start = ([f64; 2], [f64; 2]);

    pub(super) fn accumulate<const G: usize>(pairs: &[Pair; G], cs: [Start; G], nodes: &mut [[f64; 3]]) {
        // SAFETY: SSE2 is part of the x86-64 baseline: every x86-64 CPU has it.
        #[cfg(target_arch = "x86_64")]
        unsafe {
            accumulate_sse2(pairs, cs, nodes)
        }
        #[cfg(not(target_arch = "x86_64"))]
        accumulate_portable(pairs, cs, nodes)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "sse2")]
    fn accumulate_sse2<const G: usize>(pairs: &[Pair; G], cs: [Start; G], nodes: &mut [[f64; 3]]) {
        use std::arch::x86_64::*;
        // One register per term: (cos, sin). (Bk², Bk)·(cos, sin) is
        // subtracted from (f'', f') at once; the rotation is
        // (cos, sin)·cos kh + (−sin, cos)·sin kh, the same products and sums
        // as cos·C − sin·S and sin·C + cos·S (x + (−y) is x − y exactly).
        const T: usize = 2;
        let z = _mm_setzero_pd();
        let mut w = [[z; T]; G];
        let mut d = [[z; T]; G];
        let mut ckh = [[z; T]; G];
        let mut skh = [[z; T]; G];
        let mut b = [[0.0; T]; G];
        for j in 0..G {
            let p = &pairs[j];
            for l in 0..T {
                w[j][l] = _mm_set_pd(cs[j].1[l], cs[j].0[l]);
                d[j][l] = _mm_set_pd(p.bk[l], p.bk2[l]);
                ckh[j][l] = _mm_set1_pd(p.cos_kh[l]);
                skh[j][l] = _mm_set_pd(p.sin_kh[l], -p.sin_kh[l]);
                b[j][l] = p.b[l];
            }
        }
        for n in nodes.iter_mut() {
            let mut f = n[0];
            let mut dd = _mm_set_pd(n[1], n[2]);
            for j in 0..G {
                for l in 0..T {
                    let x = w[j][l];
                    f += b[j][l] * _mm_cvtsd_f64(x);
                    dd = _mm_sub_pd(dd, _mm_mul_pd(d[j][l], x));
                    let swapped = _mm_shuffle_pd::<1>(x, x);
                    w[j][l] = _mm_add_pd(_mm_mul_pd(x, ckh[j][l]), _mm_mul_pd(swapped, skh[j][l]));
                }
            }
            n[0] = f;
            n[2] = _mm_cvtsd_f64(dd);
            n[1] = _mm_cvtsd_f64(_mm_unpackhi_pd(dd, dd));
        }
    }

    /// The same, lane by lane (where there is no SSE2; on x86-64 the tests
    /// hold the two against each other).
    #[cfg(any(test, not(target_arch = "x86_64")))]
    pub(super) fn accumulate_portable<const G: usize>(pairs: &[Pair; G], cs: [Start; G], nodes: &mut [[f64; 3]]) {
        let mut cs = cs;
        for n in nodes.iter_mut() {
            for (p, (co, sn)) in pairs.iter().zip(cs.iter_mut()) {
                for l in 0..2 {
                    n[0] += p.b[l] * co[l];
                    n[1] -= p.bk[l] * sn[l];
                    n[2] -= p.bk2[l] * co[l];
                    (co[l], sn[l]) =
                        (co[l] * p.cos_kh[l] - sn[l] * p.sin_kh[l], sn[l] * p.cos_kh[l] + co[l] * p.sin_kh[l]);
                }
            }
        }
    }
}

/// The quintic of one interval as `hermite5` reads it: its coefficients
/// a0..a5 in u (u = 0 at one node, 1 at the next) and the products
/// 2a2, 3a3, 4a4, 6a3, 12a4 of its derivatives, computed once per tile.
type Quintic = [f64; 11];

/// The quintic through (f, f', f'') at u = 0 (p) and u = 1 (q), nodes h
/// apart (its coefficients in u).
fn quintic(p: [f64; 3], q: [f64; 3], h: f64) -> Quintic {
    let (a0, a1, a2) = (p[0], p[1] * h, 0.5 * p[2] * h * h);
    let r0 = q[0] - (a0 + a1 + a2);
    let r1 = q[1] * h - (a1 + 2.0 * a2);
    let r2 = q[2] * h * h - 2.0 * a2;
    let a3 = 10.0 * r0 - 4.0 * r1 + 0.5 * r2;
    let a4 = -15.0 * r0 + 7.0 * r1 - r2;
    let a5 = 6.0 * r0 - 3.0 * r1 + 0.5 * r2;
    [a0, a1, a2, a3, a4, a5, 2.0 * a2, 3.0 * a3, 4.0 * a4, 6.0 * a3, 12.0 * a4]
}

/// f, f', f'' at u ∈ [0, 1) of the quintic `c` (nodes h apart, hh = h²).
/// The same operations as when the coefficients were computed here (each
/// product of coefficients is the same number, computed once).
fn hermite5(c: &Quintic, u: f64, h: f64, hh: f64) -> [f64; 3] {
    let [a0, a1, a2, a3, a4, a5, a2x2, a3x3, a4x4, a3x6, a4x12] = *c;
    let f = a0 + u * (a1 + u * (a2 + u * (a3 + u * (a4 + u * a5))));
    let d1 = a1 + u * (a2x2 + u * (a3x3 + u * (a4x4 + u * 5.0 * a5)));
    let d2 = a2x2 + u * (a3x6 + u * (a4x12 + u * 20.0 * a5));
    [f, d1 / h, d2 / hh]
}

#[cfg(test)]
impl SineTable {
    /// Tile `index` of band `band` filled two lanes at a time (`fill`) and
    /// one term at a time (`fill_scalar`).
    pub(super) fn fill_both(&self, band: usize, index: i64) -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
        let b = &self.store.bands[band];
        let (mut lanes, mut scalar) = (vec![[0.0; 3]; TILE + 1], vec![[0.0; 3]; TILE + 1]);
        Self::fill(b, index, &mut lanes);
        Self::fill_scalar(b, index, &mut scalar);
        (lanes, scalar)
    }

    /// Tile `index` of band `band` by the lane-by-lane arithmetic of the
    /// targets without SSE2, two pairs of terms at a time as `fill` groups
    /// them, then one pair, then the odd term one at a time.
    pub(super) fn fill_portable(&self, band: usize, index: i64) -> Vec<[f64; 3]> {
        let mut nodes = vec![[0.0; 3]; TILE + 1];
        Self::fill_by(
            &self.store.bands[band],
            index,
            &mut nodes,
            lanes::accumulate_portable::<GROUP>,
            lanes::accumulate_portable::<1>,
        );
        nodes
    }

    /// The number of bands.
    pub(super) fn n_bands(&self) -> usize {
        self.store.bands.len()
    }

    /// The number of terms of band `band`.
    pub(super) fn band_terms(&self, band: usize) -> usize {
        self.store.bands[band].terms.len()
    }
}
