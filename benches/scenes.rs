//! Scenes shared by the engine benches: flat skins pressed by spheres, built in Rust so that
//! the engine is measured alone (the USD versions of the same scenes are in `tradeoff.py`).

#![allow(dead_code)]

use _engine::math::{Affine, Point, Real};
use _engine::ContactMode;
use _engine::Topology;
use _engine::{Collider, ColliderShape};
use _engine::{ElasticMesh, ElasticParams, Scene, SolverSettings};

/// A 1 m x 1 m skin of `(cells + 1)^2` points in z = 0, normal +z.
pub fn plate(cells: usize) -> (Topology, Vec<Point>) {
    let n = cells + 1;
    let points: Vec<Point> = (0..n * n)
        .map(|k| {
            let (i, j) = (k % n, k / n);
            Point::new(i as Real / cells as Real - 0.5, j as Real / cells as Real - 0.5, 0.0)
        })
        .collect();
    let mut triangles = Vec::with_capacity(2 * cells * cells);
    for j in 0..cells {
        for i in 0..cells {
            let a = (j * n + i) as u32;
            let (b, c, d) = (a + 1, a + n as u32 + 1, a + n as u32);
            triangles.push([a, b, c]);
            triangles.push([a, c, d]);
        }
    }
    (Topology::from_triangles(points.len(), triangles), points)
}

/// A sphere's keyframed path: (frame, centre), linear between keys, held outside.
pub struct Ball {
    pub radius: Real,
    pub keys: Vec<(f64, [f64; 3])>,
}

impl Ball {
    pub fn at(&self, frame: f64) -> Affine {
        let keys = &self.keys;
        let centre = if frame <= keys[0].0 {
            keys[0].1
        } else if frame >= keys[keys.len() - 1].0 {
            keys[keys.len() - 1].1
        } else {
            let k = keys.windows(2).find(|w| frame <= w[1].0).expect("inside the keys");
            let a = (frame - k[0].0) / (k[1].0 - k[0].0);
            [0, 1, 2].map(|i| k[0].1[i] + (k[1].1[i] - k[0].1[i]) * a)
        };
        Affine::new_translation(&nalgebra::Vector3::new(centre[0], centre[1], centre[2]))
    }
}

/// Two balls pressing 8 mm and one sliding 5 cm a frame (as `tradeoff.py`'s 100k scene).
pub fn three_balls(end: f64) -> Vec<Ball> {
    let (r, depth) = (0.03, 0.008);
    let down = (r - depth) as f64;
    let r64 = r as f64;
    vec![
        Ball {
            radius: r,
            keys: vec![(1.0, [-0.25, 0.0, r64 + 0.02]), (4.0, [-0.25, 0.0, down]), (end, [-0.25, 0.0, down])],
        },
        Ball {
            radius: r,
            keys: vec![(1.0, [0.25, 0.1, r64 + 0.02]), (4.0, [0.25, 0.1, down]), (end, [0.25, 0.1, down])],
        },
        Ball { radius: r, keys: vec![(1.0, [0.0, -0.3, down]), (end, [0.0, 0.3, down])] },
    ]
}

/// A ball crossing the plate several region radii a frame.
pub fn fast_ball(end: f64) -> Vec<Ball> {
    let r = 0.03;
    vec![Ball {
        radius: r,
        keys: vec![(1.0, [-0.45, 0.0, (r - 0.01) as f64]), (end, [0.45, 0.0, (r - 0.01) as f64])],
    }]
}

/// A quality preset by name (`draft`, `balanced`, `reference`).
pub fn preset(name: &str) -> SolverSettings {
    SolverSettings::preset(name).expect("a preset name")
}

/// A scene of one skin and `balls`, ready to step.
pub fn scene(topology: Topology, balls: &[Ball], settings: SolverSettings) -> Scene {
    let n = topology.num_points;
    let params = ElasticParams {
        region_radius_world: 0.05,
        recovery_time_seconds: 0.5,
        contact_mode: ContactMode::Push,
        intersection_scale: 1.0,
    };
    let mut scene = Scene::new(settings).expect("settings");
    let mut mesh = ElasticMesh::new("/Skin", topology, vec![1.0; n], vec![0; n], params).expect("mesh");
    // As `simulate` does for a mesh that authors no normals.
    mesh.set_output_normals(false);
    scene.add_mesh(mesh);
    for (k, ball) in balls.iter().enumerate() {
        let shape = ColliderShape::Sphere { radius_local: ball.radius };
        scene.add_collider(Collider::new(&format!("/Ball{k}"), shape).expect("ball"));
    }
    scene
}

/// Step `scene` over frames `1..=end` at 24 fps.
pub fn run(scene: &mut Scene, points: &[Point], balls: &[Ball], end: u32) -> usize {
    let none: Vec<Option<Vec<Point>>> = vec![None; balls.len()];
    let mut moved = 0;
    for frame in 1..=end {
        let poses: Vec<Affine> = balls.iter().map(|b| b.at(frame as f64)).collect();
        let steps = scene.step(1.0 / 24.0, std::slice::from_ref(&points), &poses, &none).expect("step");
        moved += steps[0].displaced_vertices.len();
    }
    moved
}
