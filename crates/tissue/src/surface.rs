//! The skin surface: the canonical mesh with the mouth and eye openings cut, and Loop subdivision.

use std::collections::HashMap;

use glam::Vec3;

use crate::landmarks;

/// A triangle mesh with texture coordinates. Vertex `i < 468` is always landmark `i`.
#[derive(Clone, Debug)]
pub struct Surface {
    /// Positions, mm.
    pub positions: Vec<[f32; 3]>,
    /// Texture coordinates.
    pub uvs: Vec<[f32; 2]>,
    /// Counter-clockwise triangles.
    pub triangles: Vec<[u32; 3]>,
}

/// Edges of `triangles` used by exactly one of them, as (a, b) in the triangle's winding.
pub fn boundary_edges(triangles: &[[u32; 3]]) -> Vec<(u32, u32)> {
    let mut count: HashMap<(u32, u32), u32> = HashMap::new();
    for t in triangles {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            *count.entry((a.min(b), a.max(b))).or_default() += 1;
        }
    }
    let mut out = Vec::new();
    for t in triangles {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            if count[&(a.min(b), a.max(b))] == 1 {
                out.push((a, b));
            }
        }
    }
    out
}

impl Surface {
    /// The canonical mesh with the three openings cut: every triangle whose corners all lie on one
    /// opening's contour and that joins its upper and lower halves is removed.
    pub fn from_canonical(mesh: &crate::canonical::CanonicalMesh) -> Self {
        let mut triangles = mesh.triangles.clone();
        for (upper, lower) in landmarks::openings() {
            triangles.retain(|t| {
                let on = |v: u32| upper.contains(&v) || lower.contains(&v);
                let only_upper = |v: u32| upper.contains(&v) && !lower.contains(&v);
                let only_lower = |v: u32| lower.contains(&v) && !upper.contains(&v);
                let covers = t.iter().all(|&v| on(v))
                    && t.iter().any(|&v| only_upper(v))
                    && t.iter().any(|&v| only_lower(v));
                !covers
            });
        }
        Self {
            positions: mesh.positions.clone(),
            uvs: mesh.uvs.clone(),
            triangles,
        }
    }

    /// Number of vertices.
    pub fn vertex_count(&self) -> usize {
        self.positions.len()
    }

    /// Edges used by exactly one triangle, as (a, b) in the triangle's winding.
    pub fn boundary_edges(&self) -> Vec<(u32, u32)> {
        boundary_edges(&self.triangles)
    }

    /// Boundary loops, each in order.
    pub fn boundary_loops(&self) -> Vec<Vec<u32>> {
        let next: HashMap<u32, u32> = self.boundary_edges().into_iter().collect();
        let mut seen = std::collections::HashSet::new();
        let mut loops = Vec::new();
        let mut starts: Vec<u32> = next.keys().copied().collect();
        starts.sort_unstable();
        for s in starts {
            if seen.contains(&s) {
                continue;
            }
            let mut l = vec![s];
            seen.insert(s);
            let mut cur = s;
            while let Some(&n) = next.get(&cur) {
                if n == s || !seen.insert(n) {
                    break;
                }
                l.push(n);
                cur = n;
            }
            loops.push(l);
        }
        loops
    }

    /// One step of Loop subdivision (Loop 1987, Warren's weights, boundary rules of Hoppe et al.
    /// 1994: boundary edges split at their midpoint, boundary vertices 3/4 self + 1/8 each
    /// neighbour along the boundary). Old vertices keep their indices; new ones are appended.
    pub fn subdivide(&self) -> Self {
        let n = self.positions.len();
        let p: Vec<Vec3> = self.positions.iter().map(|&v| Vec3::from(v)).collect();
        // Edge -> opposite vertices.
        let mut opposite: HashMap<(u32, u32), Vec<u32>> = HashMap::new();
        for t in &self.triangles {
            for k in 0..3 {
                let (a, b, c) = (t[k], t[(k + 1) % 3], t[(k + 2) % 3]);
                opposite.entry((a.min(b), a.max(b))).or_default().push(c);
            }
        }
        let mut edges: Vec<(u32, u32)> = opposite.keys().copied().collect();
        edges.sort_unstable();
        let mut neighbours: Vec<Vec<u32>> = vec![Vec::new(); n];
        let mut boundary_neighbours: Vec<Vec<u32>> = vec![Vec::new(); n];
        for &(a, b) in &edges {
            neighbours[a as usize].push(b);
            neighbours[b as usize].push(a);
            if opposite[&(a, b)].len() == 1 {
                boundary_neighbours[a as usize].push(b);
                boundary_neighbours[b as usize].push(a);
            }
        }
        let mut positions = Vec::with_capacity(n + edges.len());
        let mut uvs = Vec::with_capacity(n + edges.len());
        for i in 0..n {
            let bn = &boundary_neighbours[i];
            let (np, nuv) = if bn.len() >= 2 {
                let s: Vec3 = bn.iter().map(|&j| p[j as usize]).sum();
                (p[i] * 0.75 + s * (0.25 / bn.len() as f32), self.uvs[i])
            } else {
                let k = neighbours[i].len() as f32;
                let beta = if neighbours[i].len() == 3 {
                    3.0 / 16.0
                } else {
                    3.0 / (8.0 * k)
                };
                let s: Vec3 = neighbours[i].iter().map(|&j| p[j as usize]).sum();
                (p[i] * (1.0 - k * beta) + s * beta, self.uvs[i])
            };
            positions.push(np.to_array());
            uvs.push(nuv);
        }
        let mut edge_vertex: HashMap<(u32, u32), u32> = HashMap::new();
        for &(a, b) in &edges {
            let opp = &opposite[&(a, b)];
            let (pa, pb) = (p[a as usize], p[b as usize]);
            let np = if opp.len() == 2 {
                (pa + pb) * 0.375 + (p[opp[0] as usize] + p[opp[1] as usize]) * 0.125
            } else {
                (pa + pb) * 0.5
            };
            let (ua, ub) = (self.uvs[a as usize], self.uvs[b as usize]);
            edge_vertex.insert((a, b), positions.len() as u32);
            positions.push(np.to_array());
            uvs.push([(ua[0] + ub[0]) * 0.5, (ua[1] + ub[1]) * 0.5]);
        }
        let mid = |a: u32, b: u32| edge_vertex[&(a.min(b), a.max(b))];
        let mut triangles = Vec::with_capacity(self.triangles.len() * 4);
        for t in &self.triangles {
            let (a, b, c) = (t[0], t[1], t[2]);
            let (ab, bc, ca) = (mid(a, b), mid(b, c), mid(c, a));
            triangles.push([a, ab, ca]);
            triangles.push([ab, b, bc]);
            triangles.push([ca, bc, c]);
            triangles.push([ab, bc, ca]);
        }
        Self {
            positions,
            uvs,
            triangles,
        }
    }

    /// Each vertex's neighbours: the vertices it shares an edge with.
    pub fn neighbours(&self) -> Vec<Vec<u32>> {
        let mut neighbours: Vec<Vec<u32>> = vec![Vec::new(); self.vertex_count()];
        for t in &self.triangles {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                if !neighbours[a as usize].contains(&b) {
                    neighbours[a as usize].push(b);
                    neighbours[b as usize].push(a);
                }
            }
        }
        neighbours
    }

    /// Area-weighted vertex normals (unit, pointing out of the face).
    pub fn vertex_normals(&self) -> Vec<[f32; 3]> {
        vertex_normals(&self.positions, &self.triangles)
    }

    /// A third of the area of the triangles around each vertex, mm^2.
    pub fn vertex_areas(&self) -> Vec<f32> {
        let mut area = vec![0.0f32; self.positions.len()];
        for t in &self.triangles {
            let [a, b, c] = t.map(|i| Vec3::from(self.positions[i as usize]));
            let ar = (b - a).cross(c - a).length() * 0.5;
            for &i in t {
                area[i as usize] += ar / 3.0;
            }
        }
        area
    }
}

/// Area-weighted unit vertex normals of any triangle list.
pub fn vertex_normals(positions: &[[f32; 3]], triangles: &[[u32; 3]]) -> Vec<[f32; 3]> {
    let mut normals = vec![Vec3::ZERO; positions.len()];
    for t in triangles {
        let [a, b, c] = t.map(|i| Vec3::from(positions[i as usize]));
        let n = (b - a).cross(c - a);
        for &i in t {
            normals[i as usize] += n;
        }
    }
    normals
        .into_iter()
        .map(|n| n.normalize_or(Vec3::Z).to_array())
        .collect()
}
