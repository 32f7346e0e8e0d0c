//! Renders every figure from a small synthetic workspace (a robot of one free
//! arc, and one of a locked arc plus a free arc) to SVG and PNG.
//!
//! ```sh
//! cargo run --release -p vine-plot --example samples [OUT_DIR]
//! ```
//!
//! OUT_DIR defaults to `vine-plot-samples` in the system temporary directory.
//! The shapes are sampled on a coarse grid for illustration only; the real
//! workspace computation lives elsewhere.

use std::path::PathBuf;

use vine_model::math::{Point2, Pose, to_deg, wrap_degrees};
use vine_model::{Obstacle, Scene};
use vine_plot::{Body, CellGrid, HeadingPoint};

const H: f64 = 0.005;
const L_MAX: f64 = 0.6;
const K_MAX: f64 = 1.0 / 0.1;
const HALF_WIDTH: f64 = 0.0225;
const SPACING: f64 = 0.01;

/// The end pose of an arc of curvature `k` and length `s` from `start`.
fn arc_end(start: Pose, k: f64, s: f64) -> Pose {
    let local = if k.abs() < 1e-12 {
        Pose::new(0.0, s, 0.0)
    } else {
        Pose::new((1.0 - (k * s).cos()) / k, (k * s).sin() / k, k * s)
    };
    start.compose(local)
}

/// Points every `SPACING` along the arc (end included).
fn arc_points(start: Pose, k: f64, s: f64) -> impl Iterator<Item = Point2> {
    let n = (s / SPACING).ceil().max(1.0) as usize;
    (0..=n).map(move |i| arc_end(start, k, s * i as f64 / n as f64).position())
}

fn lin(lo: f64, hi: f64, n: usize) -> impl Iterator<Item = f64> + Clone {
    (0..n).map(move |i| lo + (hi - lo) * i as f64 / (n - 1) as f64)
}

struct Workspace {
    cells: CellGrid,
    span: CellGrid,
    lo: Vec<f32>,
    headings: Vec<HeadingPoint>,
    best: Option<(f64, Vec<Point2>)>,
}

impl Workspace {
    fn new() -> Self {
        let cells = CellGrid::new(H, -130, -70, 260, 200);
        let span = cells.clone();
        let lo = vec![f32::NAN; cells.values.len()];
        Workspace { cells, span, lo, headings: Vec::new(), best: None }
    }

    fn add(&mut self, scene: &Scene, tip: Pose, body: impl FnOnce() -> Vec<Point2>) {
        let p = tip.position();
        if !scene.region.contains(p) {
            return;
        }
        let (ix, iy) = ((p.x / H).floor() as i64, (p.y / H).floor() as i64);
        let Some(v) = self.cells.get(ix, iy) else { return };
        let phi = wrap_degrees(to_deg(tip.phi));
        let i = ((ix - self.cells.ix0) as usize) * self.cells.ny + (iy - self.cells.iy0) as usize;
        if v == 0.0 {
            self.lo[i] = phi as f32;
            self.span.values[i] = f32::MIN_POSITIVE;
        }
        let lo = self.lo[i].min(phi as f32);
        let hi = (self.lo[i] + self.span.values[i]).max(phi as f32);
        self.lo[i] = lo;
        self.span.values[i] = (hi - lo).max(f32::MIN_POSITIVE);
        self.cells.values[i] = 1.0;
        self.headings.push(HeadingPoint { x: p.x, y: p.y, phi_deg: phi });
        let depth = scene.region.depth(p).min(1.0);
        if self.best.as_ref().is_none_or(|(d, _)| depth > *d) {
            self.best = Some((depth, body()));
        }
    }
}

fn clear(scene: &Scene, mut points: impl Iterator<Item = Point2>) -> bool {
    points.all(|p| scene.point_clear(p, HALF_WIDTH))
}

fn nolock(scene: &Scene) -> Workspace {
    let mut ws = Workspace::new();
    for k in lin(-K_MAX, K_MAX, 601) {
        for s in lin(0.02, L_MAX, 481) {
            if clear(scene, arc_points(scene.base, k, s)) {
                ws.add(scene, arc_end(scene.base, k, s), || arc_points(scene.base, k, s).collect());
            }
        }
    }
    ws
}

fn lock(scene: &Scene) -> Workspace {
    let mut ws = Workspace::new();
    for k1 in lin(-K_MAX, K_MAX, 31) {
        for s1 in lin(0.02, L_MAX - 0.02, 25) {
            if !clear(scene, arc_points(scene.base, k1, s1)) {
                continue;
            }
            let mid = arc_end(scene.base, k1, s1);
            for k2 in lin(-K_MAX, K_MAX, 61) {
                for s2 in lin(0.0, L_MAX - s1, 41) {
                    if clear(scene, arc_points(mid, k2, s2)) {
                        let body = || arc_points(scene.base, k1, s1).chain(arc_points(mid, k2, s2)).collect();
                        ws.add(scene, arc_end(mid, k2, s2), body);
                    }
                }
            }
        }
    }
    ws
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = std::env::args_os().nth(1).map_or_else(|| std::env::temp_dir().join("vine-plot-samples"), PathBuf::from);
    let mut written = Vec::new();
    let mut each = |name: &str, f: &dyn Fn(&std::path::Path) -> Result<(), vine_plot::PlotError>| {
        for ext in ["svg", "png"] {
            let path = dir.join(format!("{name}.{ext}"));
            f(&path)?;
            written.push(path);
        }
        Ok::<(), vine_plot::PlotError>(())
    };

    let free = Scene::built_in("free").ok_or("no free scene")?;
    let (n, l) = (nolock(&free), lock(&free));
    each("fig5a_positions", &|p| vine_plot::positions(p, "Fig. 5(a): reached positions, non-locking", &n.cells))?;
    each("fig5b_heading_span", &|p| vine_plot::heading_span(p, "Fig. 5(b): heading span, locking", &l.span))?;
    each("fig5c_headings", &|p| {
        vine_plot::headings(p, "Fig. 5(c): reached headings", &n.headings, &l.headings, 20_000)
    })?;

    let mut boxed = Scene::built_in("overhead").ok_or("no overhead scene")?;
    boxed.name = "boxes".into();
    boxed.obstacles.push(Obstacle::Rectangle { min: Point2::new(0.2, 0.1), max: Point2::new(0.3, 0.2) });
    boxed.obstacles.push(Obstacle::Polygon {
        vertices: vec![Point2::new(-0.35, 0.05), Point2::new(-0.25, 0.1), Point2::new(-0.3, 0.2)],
    });
    for (name, fig) in [("wall_gap", "fig6"), ("overhead", "fig7")] {
        let scene = Scene::built_in(name).ok_or("no scene")?;
        let (n, l) = (nolock(&scene), lock(&scene));
        let mut bodies = Vec::new();
        if let Some((_, pts)) = n.best {
            bodies.push(Body { label: "non-locking body".into(), points: pts, ..Default::default() });
        }
        if let Some((_, pts)) = l.best {
            bodies.push(Body {
                label: "locking body".into(),
                points: pts,
                locking: true,
                half_width: 0.0225,
                ..Default::default()
            });
        }
        let title = format!("{}: scene {name}", if fig == "fig6" { "Fig. 6" } else { "Fig. 7" });
        each(&format!("{fig}_{name}"), &|p| {
            vine_plot::scene_workspace(p, &title, &scene, &n.cells, &l.cells, &bodies)
        })?;
    }
    let (n, l) = (nolock(&boxed), lock(&boxed));
    each("scene_boxes", &|p| vine_plot::scene_workspace(p, "Scene with boxes", &boxed, &n.cells, &l.cells, &[]))?;

    for path in written {
        println!("{:>10} bytes  {}", std::fs::metadata(&path)?.len(), path.display());
    }
    Ok(())
}
