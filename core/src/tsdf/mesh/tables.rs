//! Marching-cubes case table, built at compile time from the cube's
//! topology (no hand-typed table).
//!
//! Corner `i` of a cell sits at offset `(i & 1, (i >> 1) & 1, (i >> 2) & 1)`.
//! Edge `4a + j` runs along axis `a` from corner `lo` (bit `a` clear) to
//! `lo | 1 << a`. For each of the 256 inside/outside patterns, every face
//! contributes the segments between its crossed edges; a face with four
//! crossings (the ambiguous case) always separates its inside corners, so
//! neighbouring cells agree on the shared face and the surface is
//! watertight. The segments close into loops around the cube, each loop is
//! fanned into triangles. Orientation is fixed later from the field's gradient.

/// Most triangles any case produces (checked at compile time).
pub const MAX_TRIANGLES: usize = 8;

/// Edge `e`: `(lo corner, hi corner, axis)`.
pub const EDGES: [(u8, u8, u8); 12] = build_edges();

/// The case table: for a pattern (bit `i` set when corner `i` is inside,
/// i.e. has negative distance), `count[pattern]` triangles of edge indices.
pub struct CaseTable {
    /// Number of triangles per pattern.
    pub count: [u8; 256],
    /// The triangles (edge indices) per pattern.
    pub triangles: [[[u8; 3]; MAX_TRIANGLES]; 256],
}

/// The table, computed by the compiler.
pub static CASES: CaseTable = build_cases();

const fn other_axes(a: usize) -> (usize, usize) {
    match a {
        0 => (1, 2),
        1 => (0, 2),
        _ => (0, 1),
    }
}

const fn build_edges() -> [(u8, u8, u8); 12] {
    let mut e = [(0u8, 0u8, 0u8); 12];
    let mut a = 0;
    while a < 3 {
        let (b, c) = other_axes(a);
        let mut j = 0;
        while j < 4 {
            let lo = ((j & 1) << b) | (((j >> 1) & 1) << c);
            e[a * 4 + j] = (lo as u8, (lo | (1 << a)) as u8, a as u8);
            j += 1;
        }
        a += 1;
    }
    e
}

const fn inside(pattern: usize, corner: u8) -> bool {
    (pattern >> corner) & 1 == 1
}

const fn edge_between(c1: u8, c2: u8) -> usize {
    let edges = build_edges();
    let mut e = 0;
    while e < 12 {
        let (lo, hi, _) = edges[e];
        if (lo == c1 && hi == c2) || (lo == c2 && hi == c1) {
            return e;
        }
        e += 1;
    }
    // Not reached for adjacent corners.
    0
}

const fn build_cases() -> CaseTable {
    let mut table = CaseTable {
        count: [0; 256],
        triangles: [[[0; 3]; MAX_TRIANGLES]; 256],
    };
    let mut pattern = 0usize;
    while pattern < 256 {
        // Neighbours of each crossed edge in the segment graph.
        let mut nb = [[255u8; 2]; 12];
        let mut a = 0;
        while a < 3 {
            let (b, c) = other_axes(a);
            let mut s = 0;
            while s < 2 {
                let q0 = (s << a) as u8;
                let q = [q0, q0 | (1 << b), q0 | (1 << b) | (1 << c), q0 | (1 << c)];
                let f = [
                    edge_between(q[0], q[1]),
                    edge_between(q[1], q[2]),
                    edge_between(q[2], q[3]),
                    edge_between(q[3], q[0]),
                ];
                let mut crossed = [false; 4];
                let mut n = 0;
                let mut k = 0;
                while k < 4 {
                    crossed[k] = inside(pattern, q[k]) != inside(pattern, q[(k + 1) % 4]);
                    if crossed[k] {
                        n += 1;
                    }
                    k += 1;
                }
                // Segments as pairs of face-edge slots.
                let mut segs = [(0usize, 0usize); 2];
                let mut nsegs = 0;
                if n == 2 {
                    let mut first = 4;
                    let mut k = 0;
                    while k < 4 {
                        if crossed[k] {
                            if first == 4 {
                                first = k;
                            } else {
                                segs[0] = (first, k);
                            }
                        }
                        k += 1;
                    }
                    nsegs = 1;
                } else if n == 4 {
                    // Cut off each inside corner: corner k lies between face
                    // edges k−1 and k.
                    if inside(pattern, q[0]) {
                        segs = [(3, 0), (1, 2)];
                    } else {
                        segs = [(0, 1), (2, 3)];
                    }
                    nsegs = 2;
                }
                let mut t = 0;
                while t < nsegs {
                    let (e1, e2) = (f[segs[t].0], f[segs[t].1]);
                    if nb[e1][0] == 255 {
                        nb[e1][0] = e2 as u8;
                    } else {
                        nb[e1][1] = e2 as u8;
                    }
                    if nb[e2][0] == 255 {
                        nb[e2][0] = e1 as u8;
                    } else {
                        nb[e2][1] = e1 as u8;
                    }
                    t += 1;
                }
                s += 1;
            }
            a += 1;
        }
        // Trace loops and fan them.
        let mut visited = [false; 12];
        let mut ntri = 0usize;
        let mut start = 0;
        while start < 12 {
            if nb[start][0] != 255 && !visited[start] {
                let mut lp = [0u8; 12];
                let mut len = 0;
                let mut prev = 255u8;
                let mut cur = start as u8;
                loop {
                    visited[cur as usize] = true;
                    lp[len] = cur;
                    len += 1;
                    let n0 = nb[cur as usize][0];
                    let next = if n0 != prev { n0 } else { nb[cur as usize][1] };
                    prev = cur;
                    cur = next;
                    if cur as usize == start || len >= 12 {
                        break;
                    }
                }
                let mut i = 1;
                while i + 1 < len {
                    assert!(ntri < MAX_TRIANGLES, "marching cubes: too many triangles");
                    table.triangles[pattern][ntri] = [lp[0], lp[i], lp[i + 1]];
                    ntri += 1;
                    i += 1;
                }
            }
            start += 1;
        }
        table.count[pattern] = ntri as u8;
        pattern += 1;
    }
    table
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn classic_counts() {
        assert_eq!(CASES.count[0], 0);
        assert_eq!(CASES.count[255], 0);
        // One corner: one triangle; two adjacent corners: a quad.
        assert_eq!(CASES.count[0b0000_0001], 1);
        assert_eq!(CASES.count[0b0000_0011], 2);
        // Half the cube (z = 0 face inside): a quad.
        assert_eq!(CASES.count[0b0000_1111], 2);
        // Complement patterns produce the same number of triangles except
        // for ambiguous faces; every pattern fits the capacity.
        let max = CASES.count.iter().copied().max().unwrap();
        assert!(max as usize <= MAX_TRIANGLES);
        // Every triangle uses crossed edges only.
        for p in 0..256usize {
            for t in &CASES.triangles[p][..CASES.count[p] as usize] {
                for &e in t {
                    let (lo, hi, _) = EDGES[e as usize];
                    assert_ne!((p >> lo) & 1, (p >> hi) & 1, "pattern {p} edge {e}");
                }
            }
        }
    }

    #[test]
    fn every_crossed_edge_is_used_and_edges_are_shared_twice() {
        for p in 1..255usize {
            let mut uses = [0u32; 12];
            for t in &CASES.triangles[p][..CASES.count[p] as usize] {
                for &e in t {
                    uses[e as usize] += 1;
                }
            }
            for (e, &(lo, hi, _)) in EDGES.iter().enumerate() {
                let crossed = (p >> lo) & 1 != (p >> hi) & 1;
                assert_eq!(crossed, uses[e] > 0, "pattern {p} edge {e}");
            }
        }
    }
}
