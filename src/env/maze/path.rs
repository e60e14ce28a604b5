//! Any-angle shortest path for the player's centre (a 32x32 box) from a point to the goal's
//! pickup square, on the radius-inflated grid: the centre may be in "fat cell" (c, r) when the
//! 3x3 cells around it are floor, so the free space is a union of 16-unit squares and its
//! shortest paths bend only at the convex corners of the blocked squares. Dijkstra over the
//! visibility graph of those corners (exact segment-versus-open-square tests in f64).

use super::map::{MazeMap, PICKUP};

/// Length in map units of the shortest path for the player's centre from world point
/// (`x`, `y`) (map units) to any point at Chebyshev distance <= 36 from the goal, or `None`
/// when there is none. Also returns the waypoints (world units), start first.
pub fn shortest_path_to_goal(map: &MazeMap, x: f64, y: f64) -> Option<(f64, Vec<(f64, f64)>)> {
    let (cols, rows) = (map.cols as i32, map.rows as i32);
    // Local units: x right from column 0, y down from row 0.
    let ox = map.origin_x as f64;
    let oy = map.origin_y as f64;
    let to_local = |x: f64, y: f64| (x - ox, oy - y);
    let to_world = |p: (f64, f64)| (p.0 + ox, oy - p.1);
    let blocked = |c: i32, r: i32| -> bool {
        c < 0 || r < 0 || c >= cols || r >= rows || !map.fat_free(c, r)
    };
    // Blocked fat cells next to a free one: the only ones a segment between free points can
    // enter.
    let mut walls: Vec<(f64, f64)> = Vec::new();
    for r in -1..=rows {
        for c in -1..=cols {
            if blocked(c, r) && (-1..=1).any(|dr| (-1..=1).any(|dc| !blocked(c + dc, r + dr))) {
                walls.push((c as f64 * 16.0, r as f64 * 16.0));
            }
        }
    }
    // A segment on a grid line between two blocked rows/columns touches no open square but
    // runs through the blocked region: check the cells on both sides of such segments.
    let along_blocked_line = |fixed: f64, lo: f64, hi: f64, vertical: bool| -> bool {
        if fixed % 16.0 != 0.0 || hi <= lo {
            return false;
        }
        let k = (fixed / 16.0) as i32;
        let (a, b) = ((lo / 16.0).floor() as i32, (hi / 16.0).ceil() as i32);
        (a..b).any(|j| {
            let (s0, s1) = (j as f64 * 16.0, j as f64 * 16.0 + 16.0);
            if s1.min(hi) - s0.max(lo) <= 0.0 {
                return false;
            }
            if vertical {
                blocked(k - 1, j) && blocked(k, j)
            } else {
                blocked(j, k - 1) && blocked(j, k)
            }
        })
    };
    let visible = |p: (f64, f64), q: (f64, f64)| -> bool {
        let (minx, maxx) = (p.0.min(q.0), p.0.max(q.0));
        let (miny, maxy) = (p.1.min(q.1), p.1.max(q.1));
        if (p.0 == q.0 && along_blocked_line(p.0, miny, maxy, true))
            || (p.1 == q.1 && along_blocked_line(p.1, minx, maxx, false))
        {
            return false;
        }
        walls.iter().all(|&(wx, wy)| {
            // Open square versus the segment's closed bounding box.
            if wx >= maxx || wx + 16.0 <= minx || wy >= maxy || wy + 16.0 <= miny {
                return true;
            }
            !segment_hits_open_square(p, q, wx, wy, 16.0)
        })
    };
    // Nodes: the start, then convex corners of the blocked region (grid vertices with exactly
    // one blocked fat cell among the four around them, or two diagonal ones).
    let start = to_local(x, y);
    let mut nodes = vec![start];
    for j in 0..=rows {
        for i in 0..=cols {
            let q = [
                blocked(i - 1, j - 1),
                blocked(i, j - 1),
                blocked(i - 1, j),
                blocked(i, j),
            ];
            let n = q.iter().filter(|b| **b).count();
            if n == 1 || (n == 2 && q[0] == q[3]) {
                nodes.push((i as f64 * 16.0, j as f64 * 16.0));
            }
        }
    }
    let (glx, gly) = to_local(
        super::map::from_fixed(map.goal.0),
        super::map::from_fixed(map.goal.1),
    );
    let h = PICKUP as f64;
    let nearest_goal = |p: (f64, f64)| (p.0.clamp(glx - h, glx + h), p.1.clamp(gly - h, gly + h));
    let n = nodes.len();
    let mut dist = vec![f64::INFINITY; n];
    let mut prev = vec![usize::MAX; n];
    let mut done = vec![false; n];
    dist[0] = 0.0;
    let mut best: Option<(f64, usize, (f64, f64))> = None;
    loop {
        let mut u = usize::MAX;
        for k in 0..n {
            if !done[k] && dist[k].is_finite() && (u == usize::MAX || dist[k] < dist[u]) {
                u = k;
            }
        }
        if u == usize::MAX {
            break;
        }
        if let Some((b, _, _)) = best
            && dist[u] >= b
        {
            break;
        }
        done[u] = true;
        let g = nearest_goal(nodes[u]);
        if visible(nodes[u], g) {
            let total = dist[u] + ((g.0 - nodes[u].0).powi(2) + (g.1 - nodes[u].1).powi(2)).sqrt();
            if best.is_none_or(|(b, _, _)| total < b) {
                best = Some((total, u, g));
            }
        }
        for v in 0..n {
            if done[v] {
                continue;
            }
            let d = ((nodes[v].0 - nodes[u].0).powi(2) + (nodes[v].1 - nodes[u].1).powi(2)).sqrt();
            if dist[u] + d < dist[v] && visible(nodes[u], nodes[v]) {
                dist[v] = dist[u] + d;
                prev[v] = u;
            }
        }
    }
    let (total, last, g) = best?;
    let mut way = vec![to_world(g)];
    let mut k = last;
    while k != usize::MAX {
        way.push(to_world(nodes[k]));
        k = prev[k];
    }
    way.reverse();
    Some((total, way))
}

/// Whether segment p→q passes through the open square (x0, x0+s) × (y0, y0+s) along a
/// stretch of positive length (touching an edge or a corner does not count).
fn segment_hits_open_square(p: (f64, f64), q: (f64, f64), x0: f64, y0: f64, s: f64) -> bool {
    let mut t0: f64 = 0.0;
    let mut t1: f64 = 1.0;
    for (a, b, lo) in [(p.0, q.0, x0), (p.1, q.1, y0)] {
        let d = b - a;
        let hi = lo + s;
        if d == 0.0 {
            if a <= lo || a >= hi {
                return false;
            }
        } else {
            let (ta, tb) = ((lo - a) / d, (hi - a) / d);
            let (ta, tb) = if ta < tb { (ta, tb) } else { (tb, ta) };
            t0 = t0.max(ta);
            t1 = t1.min(tb);
        }
    }
    t1 - t0 > 1e-9
}
