//! Building the face model: node layers, prism elements, springs, muscle zones, masses.
//!
//! Nodes are stored layer by layer: for a skin surface of `V` vertices, node `l * V + v` is
//! vertex `v` on surface `l`, with `l` = 0 epidermis (the skin), 1 the dermis/fat boundary,
//! 2 fascia, 3 bone (skull or mandible). Bone nodes are kinematic: they do not integrate, they
//! are placed by the jaw. Each skin triangle gives three stacked prisms: dermis, fat, muscle.

use std::collections::HashMap;

use glam::Vec3;

use crate::canonical::{CANONICAL_VERTICES, CanonicalMesh};
use crate::error::{Result, TissueError};
use crate::jaw::{JawGeometry, JawPose, RigidMotion, blend, blend_normal};
use crate::layout::{
    ElementRef, MuscleRecord, MuscleRef, NO_SKULL, NodeRecord, Prism, SpringRecord,
};
use crate::muscles::{self, Anchor, Bone, Half, MUSCLE_COUNT, MUSCLES, MuscleShape};
use crate::params::TissueParams;
use crate::placement::{LandmarkPlacement, SkinPoint};
use crate::surface::{Surface, vertex_normals};
use crate::{depth, landmarks, rigid};

/// Row sum of the shape term's stiffness, in units of k2: `k2 (I - 11^T / 6)` has 5/6 on the
/// diagonal and five off-diagonal entries of 1/6.
pub const SHAPE_ROW_SUM: f32 = 5.0 / 3.0;

/// Bound on the row sum of the volume's second derivative, in units of the longest edge: each
/// node is in three tetrahedra with three other corners, each entry at most an edge over six,
/// times two for safety.
pub const VOLUME_CURVATURE_ROW_SUM: f32 = 3.0;

/// Number of node surfaces.
pub const LAYERS: usize = 4;
/// Layer of the skin surface.
pub const EPIDERMIS: usize = 0;
/// Layer of the dermis/fat boundary.
pub const DERMIS: usize = 1;
/// Layer of the fascia (where muscles act).
pub const FASCIA: usize = 2;
/// Layer of the bone surface.
pub const BONE: usize = 3;

/// A muscle's attachment geometry at rest, resolved to points.
#[derive(Clone, Copy, Debug)]
pub struct MuscleGeometry {
    /// Which bone it moves with.
    pub bone: Bone,
    /// 0 linear, 1 sphincter.
    pub kind: u32,
    /// Origin or centre, mm.
    pub point: Vec3,
    /// Major axis (sphincter) or origin-to-insertion direction (linear).
    pub axis_major: Vec3,
    /// Minor axis (sphincter).
    pub axis_minor: Vec3,
    /// Outward normal (sphincter).
    pub normal: Vec3,
    /// Semi-axes (sphincter), mm.
    pub radii: [f32; 2],
    /// Pull along the major axis, and inward.
    pub pulls: [f32; 2],
    /// Maximum force, N.
    pub max_force: f32,
}

/// The complete face model at rest.
#[derive(Clone, Debug)]
pub struct FaceModel {
    /// Parameters it was built with.
    pub params: TissueParams,
    /// The skin surface at rest (vertex `i < 468` is the canonical mesh's vertex `i`).
    pub surface: Surface,
    /// The 468 landmarks as points carried by the skin, where MediaPipe's landmark network reads them
    /// ([`crate::placement`]); vertex `i` itself for landmark `i` when
    /// [`TissueParams::detector_landmarks`] is false.
    pub landmarks: Vec<SkinPoint>,
    /// Rest positions of all nodes, mm.
    pub rest: Vec<[f32; 3]>,
    /// Per node records (one extra closing record).
    pub nodes: Vec<NodeRecord>,
    /// Springs, grouped by node (each spring appears once for each of its two nodes).
    pub springs: Vec<SpringRecord>,
    /// Number of distinct springs.
    pub unique_springs: usize,
    /// Prism elements.
    pub prisms: Vec<Prism>,
    /// Element memberships, grouped by node.
    pub element_refs: Vec<ElementRef>,
    /// Muscle memberships, grouped by node.
    pub muscle_refs: Vec<MuscleRef>,
    /// The 52 muscles at rest.
    pub muscles: Vec<MuscleGeometry>,
    /// Per vertex column: how much it moves with the mandible.
    pub mandible_weight: Vec<f32>,
    /// Jaw hinge and range.
    pub jaw: JawGeometry,
    /// Per vertex: its mirror image vertex.
    pub mirror: Vec<u32>,
    /// Soft-tissue depth per vertex, mm.
    pub depth: Vec<f32>,
    /// Node masses after mass scaling, g.
    pub mass: Vec<f32>,
    /// Width of the face (x extent of the skin), mm.
    pub face_width: f32,
    /// Rigid parts: head shell, neck, eyes, teeth, mouth cavity.
    pub rigid: rigid::RigidParts,
    /// Unit normals of the bone surface at rest, per vertex (posed by [`FaceModel::pose`]).
    pub bone_normals: Vec<[f32; 3]>,
}

impl FaceModel {
    /// Builds the model from the canonical mesh.
    pub fn build(mesh: &CanonicalMesh, params: &TissueParams) -> Result<Self> {
        params.validate()?;
        let mut surface = Surface::from_canonical(mesh);
        for _ in 0..params.subdivision {
            surface = surface.subdivide();
        }
        let v_count = surface.vertex_count();
        let n = v_count * LAYERS;
        let mirror_opt = landmarks::mirror_map(&surface.positions, 0.05);
        let mirror: Vec<u32> = mirror_opt
            .iter()
            .enumerate()
            .map(|(i, m)| {
                m.ok_or_else(|| {
                    TissueError::MeshMalformed(format!("vertex {i} has no mirror image"))
                })
            })
            .collect::<Result<_>>()?;
        let normals = smoothed_normals(&surface, 6 << params.subdivision);
        let mut depth = depth::depth_at_vertices(&surface.positions, &mirror_opt);
        limit_depth_by_curvature(&surface, &normals, &mut depth);
        let areas = surface.vertex_areas();

        // Node surfaces: offsets inward along the smoothed normal. Where an offset would still
        // invert a prism, the depth of that triangle's corners is reduced by a fifth and the
        // surfaces are made again.
        let mut rest = vec![[0.0f32; 3]; n];
        let mut thickness = vec![[0.0f32; 3]; v_count];
        for round in 0.. {
            for v in 0..v_count {
                let d = depth[v];
                let dermis = (params.dermis_fraction * d).min(params.dermis_max_mm);
                // At most 0.6 of the depth, which leaves a fifth for the fat.
                let muscle = (params.muscle_fraction * d).max(params.muscle_min_mm.min(0.6 * d));
                let fat = d - dermis - muscle;
                thickness[v] = [dermis, fat, muscle];
                let p = Vec3::from(surface.positions[v]);
                let nrm = Vec3::from(normals[v]);
                let offsets = [0.0, dermis, dermis + fat, d];
                for l in 0..LAYERS {
                    rest[l * v_count + v] = (p - nrm * offsets[l]).to_array();
                }
            }
            let mut bad = Vec::new();
            for t in &surface.triangles {
                for layer in 0..3 {
                    let p: [Vec3; 6] = std::array::from_fn(|k| {
                        Vec3::from(rest[(layer + k / 3) * v_count + t[k % 3] as usize])
                    });
                    // Every tetrahedron keeps at least a hundredth of its share of the prism.
                    let tets = tet_volumes(&p);
                    let share = tets.iter().sum::<f32>() / 6.0;
                    if share <= 0.0 || tets.iter().any(|&v| v <= 0.01 * share) {
                        bad.push(*t);
                        break;
                    }
                }
            }
            if bad.is_empty() {
                break;
            }
            if round == 40 {
                return Err(TissueError::MeshMalformed(format!(
                    "{} prisms stay inverted after reducing the soft-tissue depth 40 times",
                    bad.len()
                )));
            }
            for t in bad {
                for v in t {
                    depth[v as usize] *= 0.8;
                }
            }
        }
        let node = |l: usize, v: u32| (l * v_count) as u32 + v;
        let moduli = [
            params.dermis_modulus,
            params.fat_modulus,
            params.muscle_modulus,
        ];
        let is_bone = |i: u32| i as usize >= BONE * v_count;
        // Soft tissue is nearly incompressible whatever its shear stiffness: every layer resists
        // volume change as the stiffest one does (the sliding muscle layer included).
        let bulk_modulus = moduli.iter().copied().fold(0.0f32, f32::max);

        // Prisms, masses and springs.
        let mut prisms = Vec::with_capacity(surface.triangles.len() * 3);
        let mut phys_mass = vec![0.0f32; n];
        let mut spring_k: HashMap<(u32, u32), f32> = HashMap::new();
        let mut add_spring = |a: u32, b: u32, k: f32| {
            if is_bone(a) && is_bone(b) {
                return;
            }
            *spring_k.entry((a.min(b), a.max(b))).or_default() += k;
        };
        for (t_index, t) in surface.triangles.iter().enumerate() {
            let t = &mirror_invariant_start(*t, &surface.positions);
            for layer in 0..3 {
                let e = moduli[layer];
                let ids: [u32; 6] = [
                    node(layer, t[0]),
                    node(layer, t[1]),
                    node(layer, t[2]),
                    node(layer + 1, t[0]),
                    node(layer + 1, t[1]),
                    node(layer + 1, t[2]),
                ];
                let p: [Vec3; 6] = ids.map(|i| Vec3::from(rest[i as usize]));
                let vol = prism_volume(&p);
                if vol.is_nan() || vol <= 0.0 {
                    return Err(TissueError::MeshMalformed(format!(
                        "triangle {t_index} gives a prism of volume {vol} mm^3 in layer {layer}; \
                         the soft-tissue depth is too large for the surface's curvature there"
                    )));
                }
                let t_mean = (thickness[t[0] as usize][layer]
                    + thickness[t[1] as usize][layer]
                    + thickness[t[2] as usize][layer])
                    / 3.0;
                let edge_mean =
                    ((p[1] - p[0]).length() + (p[2] - p[1]).length() + (p[0] - p[2]).length())
                        / 3.0;
                let gradient_sum = (0..6).map(|c| prism_volume_gradient(&p, c).length()).sum();
                prisms.push(Prism {
                    nodes: ids,
                    rest_volume: vol,
                    k1: params.volume_stiffness * bulk_modulus,
                    k2: params.shape_stiffness * e * edge_mean,
                    gradient_sum,
                    longest_edge: (0..6)
                        .flat_map(|a| (0..6).map(move |b| (a, b)))
                        .map(|(a, b)| (p[a] - p[b]).length())
                        .fold(0.0, f32::max),
                    pad: 0,
                });
                for &i in &ids {
                    phys_mass[i as usize] += params.density * vol / 6.0;
                }
                // In-plane edges on both faces, and the two diagonals of each side quad.
                for k in 0..3 {
                    let (a, b) = (k, (k + 1) % 3);
                    add_spring(ids[a], ids[b], 0.25 * e * t_mean);
                    add_spring(ids[a + 3], ids[b + 3], 0.25 * e * t_mean);
                    add_spring(ids[a], ids[b + 3], 0.125 * e * t_mean);
                    add_spring(ids[b], ids[a + 3], 0.125 * e * t_mean);
                }
            }
        }
        // In the order of the nodes that read them (by layer, then by the lowest node), so that
        // a step's node pass finds the terms of neighbouring nodes close together in memory.
        prisms.sort_by_key(|p| p.nodes[..3].iter().copied().min());
        // Columns: one spring per vertex and layer, stiffness E A / t.
        for v in 0..v_count as u32 {
            for layer in 0..3 {
                let t = thickness[v as usize][layer].max(0.05);
                add_spring(
                    node(layer, v),
                    node(layer + 1, v),
                    moduli[layer] * areas[v as usize] / t,
                );
            }
        }
        let unique_springs = spring_k.len();
        let mut adjacency: Vec<Vec<SpringRecord>> = vec![Vec::new(); n];
        let mut keys: Vec<_> = spring_k.into_iter().collect();
        keys.sort_unstable_by_key(|(k, _)| *k);
        for ((a, b), k) in keys {
            let rest_len = (Vec3::from(rest[a as usize]) - Vec3::from(rest[b as usize])).length();
            let rec = |other| SpringRecord {
                other,
                rest: rest_len,
                alpha: k,
                beta: k * params.stiffening_ratio,
            };
            adjacency[a as usize].push(rec(b));
            adjacency[b as usize].push(rec(a));
        }
        let mut element_lists: Vec<Vec<ElementRef>> = vec![Vec::new(); n];
        for (e, prism) in prisms.iter().enumerate() {
            for (corner, &i) in prism.nodes.iter().enumerate() {
                element_lists[i as usize].push(ElementRef {
                    element: e as u32,
                    corner: corner as u32,
                });
            }
        }

        // Jaw.
        let corner = surface.positions[landmarks::INNER_LIP_UPPER[10] as usize];
        let jaw = JawGeometry::for_canonical(corner);
        let mandible_weight = smooth_on_surface(
            &surface,
            (0..v_count)
                .map(|v| jaw.mandible_weight(rest[node(BONE, v as u32) as usize]))
                .collect(),
            MANDIBLE_SMOOTHING << (2 * params.subdivision),
        );

        // Muscles and their zones (fascia nodes).
        let mut muscle_geo = Vec::with_capacity(MUSCLE_COUNT);
        let mut muscle_lists: Vec<Vec<MuscleRef>> = vec![Vec::new(); n];
        for (pair, spec) in MUSCLES.iter().enumerate() {
            for side in [1.0f32, -1.0] {
                let m = pair * 2 + usize::from(side < 0.0);
                let fascia = &rest[FASCIA * v_count..BONE * v_count];
                let on_skin = |a: &Anchor| anchor_point(a, side, &surface.positions, &mirror);
                let on_fascia = |a: &Anchor| anchor_point(a, side, fascia, &mirror);
                let (geo, weights) = muscle_zone(spec, side, on_skin, on_fascia, fascia);
                let total: f32 = weights.iter().map(|(_, w)| w).sum();
                if total.is_nan() || total <= 0.0 {
                    return Err(TissueError::MeshMalformed(format!(
                        "muscle {} has no fascia node in its zone of influence",
                        muscles::activation_name(m).unwrap_or_default()
                    )));
                }
                for (v, w) in weights {
                    muscle_lists[node(FASCIA, v) as usize].push(MuscleRef {
                        muscle: m as u32,
                        weight: w / total,
                    });
                }
                muscle_geo.push(geo);
            }
        }

        // Node records and mass scaling for the time step.
        let mut nodes = Vec::with_capacity(n + 1);
        let mut springs = Vec::new();
        let mut element_refs = Vec::new();
        let mut muscle_refs = Vec::new();
        let mut mass = vec![0.0f32; n];
        let dt = params.time_step_ms;
        let mut elem_diag = vec![0.0f32; n];
        for prism in &prisms {
            let p: [Vec3; 6] = prism.nodes.map(|i| Vec3::from(rest[i as usize]));
            for (c, &i) in prism.nodes.iter().enumerate() {
                let g = prism_volume_gradient(&p, c);
                elem_diag[i as usize] += prism.k1 * g.length() * prism.gradient_sum
                    / prism.rest_volume
                    + SHAPE_ROW_SUM * prism.k2;
            }
        }
        for i in 0..n {
            let v = i % v_count;
            let layer = i / v_count;
            let kinematic = layer == BONE;
            let restore_k = if kinematic {
                0.0
            } else {
                params.restore_stiffness * areas[v]
            };
            let diag: f32 =
                adjacency[i].iter().map(|s| s.beta).sum::<f32>() + elem_diag[i] + restore_k;
            // Stable when dt <= 2 sqrt(m / diag) (Gershgorin bound on the stiffness).
            let needed = diag * (dt / (2.0 * params.stability_margin)).powi(2);
            mass[i] = phys_mass[i].max(needed);
            nodes.push(NodeRecord {
                spring_start: springs.len() as u32,
                element_start: element_refs.len() as u32,
                muscle_start: muscle_refs.len() as u32,
                skull: if layer == FASCIA {
                    node(BONE, v as u32)
                } else {
                    NO_SKULL
                },
                inv_mass: if kinematic { 0.0 } else { 1.0 / mass[i] },
                restore_k,
                pad0: 0.0,
                pad1: 0.0,
            });
            springs.extend_from_slice(&adjacency[i]);
            element_refs.extend_from_slice(&element_lists[i]);
            muscle_refs.extend_from_slice(&muscle_lists[i]);
        }
        nodes.push(NodeRecord {
            spring_start: springs.len() as u32,
            element_start: element_refs.len() as u32,
            muscle_start: muscle_refs.len() as u32,
            skull: NO_SKULL,
            ..Default::default()
        });

        let xs = surface.positions.iter().map(|p| p[0]);
        let face_width = xs.clone().fold(f32::MIN, f32::max) - xs.fold(f32::MAX, f32::min);
        let rigid = rigid::RigidParts::build(&surface, &mandible_weight);
        let landmarks = if params.detector_landmarks {
            LandmarkPlacement::detector()?.embed(&surface, &mesh.positions)
        } else {
            (0..CANONICAL_VERTICES as u32)
                .map(SkinPoint::vertex)
                .collect()
        };
        let bone_normals = vertex_normals(&rest[BONE * v_count..], &surface.triangles);
        Ok(Self {
            params: params.clone(),
            landmarks,
            surface,
            rest,
            nodes,
            springs,
            unique_springs,
            prisms,
            element_refs,
            muscle_refs,
            muscles: muscle_geo,
            mandible_weight,
            jaw,
            mirror,
            depth,
            mass,
            face_width,
            rigid,
            bone_normals,
        })
    }

    /// Number of skin vertices.
    pub fn vertex_count(&self) -> usize {
        self.surface.vertex_count()
    }

    /// Number of nodes (all layers).
    pub fn node_count(&self) -> usize {
        self.rest.len()
    }

    /// Node id of vertex `v` on layer `layer`.
    pub fn node(&self, layer: usize, v: usize) -> usize {
        layer * self.vertex_count() + v
    }

    /// The posed rest positions and bone normals for a jaw pose: `(rest, normals)`, one entry per
    /// node (normals are zero except on bone nodes).
    pub fn pose(&self, jaw: JawPose) -> (Vec<[f32; 4]>, Vec<[f32; 4]>) {
        let motion = self.jaw.motion(jaw);
        let vc = self.vertex_count();
        let mut normals = vec![[0.0f32; 4]; self.node_count()];
        for v in 0..vc {
            let w = self.mandible_weight[v];
            let n = blend_normal(Vec3::from(self.bone_normals[v]), w, &motion);
            normals[BONE * vc + v] = [n.x, n.y, n.z, 0.0];
        }
        (self.posed_positions(&motion), normals)
    }

    /// Rest positions of all nodes moved by the mandible's motion, each by its column's weight.
    fn posed_positions(&self, motion: &RigidMotion) -> Vec<[f32; 4]> {
        let vc = self.vertex_count();
        self.rest
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let q = blend(Vec3::from(*p), self.mandible_weight[i % vc], motion);
                [q.x, q.y, q.z, 0.0]
            })
            .collect()
    }

    /// How far each node's posed rest position moves when the jaw goes from `from` to `to`: the
    /// solver's warm start carries the tissue along with the mandible.
    pub fn jaw_shift(&self, from: JawPose, to: JawPose) -> Vec<[f32; 4]> {
        let a = self.posed_positions(&self.jaw.motion(from));
        let b = self.posed_positions(&self.jaw.motion(to));
        a.iter()
            .zip(&b)
            .map(|(p, q)| [q[0] - p[0], q[1] - p[1], q[2] - p[2], 0.0])
            .collect()
    }

    /// The 52 muscle records for an activation vector (posed by its jaw values).
    pub fn muscle_records(&self, activations: &muscles::Activations) -> Vec<MuscleRecord> {
        let motion = self.jaw.motion(activations.jaw());
        self.muscles
            .iter()
            .enumerate()
            .map(|(m, g)| {
                muscle_record(
                    g,
                    &motion,
                    activations.get(m) * self.params.muscle_force_scale,
                )
            })
            .collect()
    }

    /// The rest state: positions (with `w` = 0) then zero velocities, `2 * node_count` entries.
    pub fn rest_state(&self) -> Vec<[f32; 4]> {
        let mut state: Vec<[f32; 4]> = self.rest.iter().map(|p| [p[0], p[1], p[2], 0.0]).collect();
        state.extend(std::iter::repeat_n([0.0; 4], self.node_count()));
        state
    }

    /// The 468 landmarks' positions in a state (skin positions first, as
    /// [`FaceModel::rest_state`] lays them out), mm.
    ///
    /// # Panics
    ///
    /// If `state` holds fewer entries than the model has skin vertices.
    pub fn landmark_positions(&self, state: &[[f32; 4]]) -> Vec<[f32; 3]> {
        assert!(
            state.len() >= self.vertex_count(),
            "a state of {} entries has fewer than the model's {} skin vertices",
            state.len(),
            self.vertex_count()
        );
        self.landmarks.iter().map(|l| l.at(state)).collect()
    }

    /// Signed volumes of all prisms for a state.
    ///
    /// # Panics
    ///
    /// If `state` holds fewer entries than the model has nodes.
    pub fn prism_volumes(&self, state: &[[f32; 4]]) -> Vec<f32> {
        assert!(
            state.len() >= self.node_count(),
            "a state of {} entries has fewer than the model's {} nodes",
            state.len(),
            self.node_count()
        );
        self.prisms
            .iter()
            .map(|pr| {
                let p = pr.nodes.map(|i| Vec3::from_slice(&state[i as usize][..3]));
                prism_volume(&p)
            })
            .collect()
    }
}

/// The triangle rotated (keeping its winding) to start at the corner farthest from the midline
/// (then highest, then most forward): a choice that a mirror image triangle makes at the
/// mirror image corner, so that both split into tetrahedra alike.
fn mirror_invariant_start(t: [u32; 3], positions: &[[f32; 3]]) -> [u32; 3] {
    let key = |v: u32| {
        let p = positions[v as usize];
        (p[0].abs(), p[1], p[2])
    };
    let first = (0..3)
        .max_by(|&a, &b| {
            key(t[a])
                .partial_cmp(&key(t[b]))
                .unwrap_or(std::cmp::Ordering::Equal)
        })
        .unwrap_or(0);
    [t[first], t[(first + 1) % 3], t[(first + 2) % 3]]
}

/// Smoothing passes of the mandible weights at level 0 (four times as many per level).
const MANDIBLE_SMOOTHING: u32 = 3;

/// Averages a per-vertex field with its neighbours over the surface's edges, `iterations`
/// times. Over the mesh, not through space: the mouth opening has no edges across it, so the
/// upper lip stays on the skull and the lower lip on the mandible while the transition spreads
/// around the mouth corners and over the cheeks.
fn smooth_on_surface(surface: &Surface, mut field: Vec<f32>, iterations: u32) -> Vec<f32> {
    let neighbours = surface.neighbours();
    for _ in 0..iterations {
        field = (0..field.len())
            .map(|v| {
                let s: f32 = neighbours[v].iter().map(|&w| field[w as usize]).sum();
                (field[v] + s) / (1 + neighbours[v].len()) as f32
            })
            .collect();
    }
    field
}

/// Vertex normals averaged with their neighbours' `iterations` times: the directions in which the
/// inner surfaces are offset. Smoothing keeps tight creases (the mouth corners, the alar
/// grooves) from folding the inner surfaces over themselves.
fn smoothed_normals(surface: &Surface, iterations: u32) -> Vec<[f32; 3]> {
    let mut normals: Vec<Vec3> = surface
        .vertex_normals()
        .into_iter()
        .map(Vec3::from)
        .collect();
    let neighbours = surface.neighbours();
    for _ in 0..iterations {
        normals = (0..normals.len())
            .map(|v| {
                let s: Vec3 = neighbours[v].iter().map(|&w| normals[w as usize]).sum();
                (normals[v] + s).normalize_or(normals[v])
            })
            .collect();
    }
    normals.into_iter().map(|n| n.to_array()).collect()
}

/// Where the skin curves more tightly than the tissue is deep (the nose), offsetting inward by
/// the full depth would fold the inner surfaces. Each vertex's depth is limited to half the
/// offset at which any of its edges would collapse: with edge `e = p_w - p_v` and normals
/// `n_v`, `n_w`, the offset edge `e - d (n_w - n_v)` vanishes along `e` at
/// `d = |e|^2 / ((n_w - n_v) . e)`.
fn limit_depth_by_curvature(surface: &Surface, normals: &[[f32; 3]], depth: &mut [f32]) {
    for t in &surface.triangles {
        for k in 0..3 {
            let (a, b) = (t[k] as usize, t[(k + 1) % 3] as usize);
            let e = Vec3::from(surface.positions[b]) - Vec3::from(surface.positions[a]);
            let dn = Vec3::from(normals[b]) - Vec3::from(normals[a]);
            let c = dn.dot(e);
            if c > 0.0 {
                let safe = 0.5 * e.length_squared() / c;
                depth[a] = depth[a].min(safe);
                depth[b] = depth[b].min(safe);
            }
        }
    }
}

fn muscle_record(g: &MuscleGeometry, motion: &RigidMotion, activation: f32) -> MuscleRecord {
    let moved = g.bone == Bone::Mandible;
    let pt = if moved {
        motion.point(g.point)
    } else {
        g.point
    };
    let rot = |v: Vec3| if moved { motion.rotation * v } else { v };
    let (u, v, nn) = (rot(g.axis_major), rot(g.axis_minor), rot(g.normal));
    MuscleRecord {
        point: [pt.x, pt.y, pt.z, g.kind as f32],
        axis_major: [u.x, u.y, u.z, g.radii[0]],
        axis_minor: [v.x, v.y, v.z, g.radii[1]],
        normal: [nn.x, nn.y, nn.z, g.pulls[1]],
        force: [activation * g.max_force, g.pulls[0], 0.0, 0.0],
    }
}

/// The point of an anchor for the left (`side` = 1) or right (`side` = -1) muscle.
fn anchor_point(a: &Anchor, side: f32, positions: &[[f32; 3]], mirror: &[u32]) -> Vec3 {
    let mut c = Vec3::ZERO;
    for &l in a.landmarks {
        let id = if side > 0.0 { l } else { mirror[l as usize] };
        c += Vec3::from(positions[id as usize]);
    }
    c /= a.landmarks.len() as f32;
    c + Vec3::new(a.offset[0] * side, a.offset[1], a.offset[2])
}

/// Geometry and (unnormalised) fascia weights of one muscle side.
fn muscle_zone(
    spec: &muscles::MuscleSpec,
    side: f32,
    resolve: impl Fn(&Anchor) -> Vec3,
    resolve_in_fascia: impl Fn(&Anchor) -> Vec3,
    fascia: &[[f32; 3]],
) -> (MuscleGeometry, Vec<(u32, f32)>) {
    use std::f32::consts::FRAC_PI_2;
    // Nodes on the muscle's own side; the midline is shared half and half.
    let side_ramp = |x: f32| (0.5 + side * x / 2.0).clamp(0.0, 1.0);
    let mut weights = Vec::new();
    let geo = match spec.shape {
        MuscleShape::Linear {
            origin,
            insertion,
            half_angle_deg,
            reach_mm,
        } => {
            let o = resolve(&origin);
            // Insertions are in the soft tissue: their landmarks are taken on the fascia.
            let ins = resolve_in_fascia(&insertion);
            let axis = ins - o;
            let len = axis.length();
            let dir = axis / len;
            let omega = half_angle_deg.to_radians();
            for (v, p) in fascia.iter().enumerate() {
                let p = Vec3::from(*p);
                let d = p - o;
                let dist = d.length();
                if dist < 1e-3 || dist > len + reach_mm {
                    continue;
                }
                let theta = (d.dot(dir) / dist).clamp(-1.0, 1.0).acos();
                if theta >= omega {
                    continue;
                }
                let angular = (theta / omega * FRAC_PI_2).cos();
                let radial = if dist <= len {
                    ((1.0 - dist / len) * FRAC_PI_2).cos()
                } else {
                    ((dist - len) / reach_mm * FRAC_PI_2).cos()
                };
                let w = angular * radial * side_ramp(p.x);
                if w > 1e-4 {
                    weights.push((v as u32, w));
                }
            }
            MuscleGeometry {
                bone: spec.bone,
                kind: 0,
                point: o,
                axis_major: dir,
                axis_minor: Vec3::ZERO,
                normal: Vec3::ZERO,
                radii: [0.0, 0.0],
                pulls: [0.0, 0.0],
                max_force: spec.max_force,
            }
        }
        MuscleShape::Sphincter {
            centre,
            major_axis_toward,
            radius_major,
            radius_minor,
            inner,
            outer,
            half,
            pull_major,
            pull_inward,
        } => {
            let c = resolve(&centre);
            let u = (resolve(&major_axis_toward) - c).normalize();
            let v = (Vec3::Y - u * u.dot(Vec3::Y)).normalize();
            let mut nrm = u.cross(v);
            if nrm.z < 0.0 {
                nrm = -nrm;
            }
            for (i, p) in fascia.iter().enumerate() {
                let p = Vec3::from(*p);
                let q = p - c;
                let (qu, qv, qn) = (q.dot(u), q.dot(v), q.dot(nrm));
                if qn.abs() > 15.0 {
                    continue;
                }
                let rho = ((qu / radius_major).powi(2) + (qv / radius_minor).powi(2)).sqrt();
                if rho >= outer {
                    continue;
                }
                let ring = if rho < inner {
                    0.0
                } else if rho <= 1.0 {
                    ((rho - inner) / 0.1).clamp(0.0, 1.0)
                } else {
                    ((rho - 1.0) / (outer - 1.0) * FRAC_PI_2).cos()
                };
                let half_w = match half {
                    Half::Both => 1.0,
                    Half::Above => (0.5 + qv).clamp(0.0, 1.0),
                    Half::Below => (0.5 - qv).clamp(0.0, 1.0),
                };
                let w = ring * half_w * side_ramp(p.x);
                if w > 1e-4 {
                    weights.push((i as u32, w));
                }
            }
            MuscleGeometry {
                bone: spec.bone,
                kind: 1,
                point: c,
                axis_major: u,
                axis_minor: v,
                normal: nrm,
                radii: [radius_major, radius_minor],
                pulls: [pull_major, pull_inward],
                max_force: spec.max_force,
            }
        }
    };
    (geo, weights)
}

/// The three tetrahedra of one split of a prism (corners 0-2 outer, 3-5 inner).
pub const PRISM_TETS: [[usize; 4]; 3] = [[0, 1, 2, 3], [1, 2, 3, 4], [2, 3, 4, 5]];
/// The corners in the order of the opposite-handed split: the same split of the prism read
/// with its triangle reversed. A prism's volume is the mean of the two splits, so that mirror
/// image prisms (whose triangles run the other way) get mirror image forces.
pub const PRISM_REVERSED: [usize; 6] = [0, 2, 1, 3, 5, 4];

/// Volumes of the six tetrahedra of the two splits of a prism, each positive when the prism
/// is not folded.
pub fn tet_volumes(p: &[Vec3; 6]) -> [f32; 6] {
    let r = PRISM_REVERSED.map(|k| p[k]);
    let a = PRISM_TETS.map(|t| -tet_det(p[t[0]], p[t[1]], p[t[2]], p[t[3]]));
    let b = PRISM_TETS.map(|t| tet_det(r[t[0]], r[t[1]], r[t[2]], r[t[3]]));
    [a[0], a[1], a[2], b[0], b[1], b[2]]
}

fn tet_det(a: Vec3, b: Vec3, c: Vec3, d: Vec3) -> f32 {
    (b - a).cross(c - a).dot(d - a) / 6.0
}

/// Volume of a prism, positive when its outer face is counter-clockwise seen from outside: the
/// mean of its two splits into tetrahedra.
pub fn prism_volume(p: &[Vec3; 6]) -> f32 {
    tet_volumes(p).iter().sum::<f32>() * 0.5
}

/// Gradient of [`prism_volume`] with respect to corner `c`.
pub fn prism_volume_gradient(p: &[Vec3; 6], c: usize) -> Vec3 {
    let mut g = Vec3::ZERO;
    let r = PRISM_REVERSED.map(|k| p[k]);
    for (q, sign, order) in [(p, -0.5f32, [0, 1, 2, 3, 4, 5]), (&r, 0.5, PRISM_REVERSED)] {
        for t in PRISM_TETS {
            let [a, b, cc, d] = t.map(|k| q[k]);
            let g1 = (cc - a).cross(d - a) / 6.0;
            let g2 = (d - a).cross(b - a) / 6.0;
            let g3 = (b - a).cross(cc - a) / 6.0;
            let gs = [-(g1 + g2 + g3), g1, g2, g3];
            for k in 0..4 {
                if order[t[k]] == c {
                    g += gs[k] * sign;
                }
            }
        }
    }
    g
}
