//! The operator's 3D scene (`/scene`, `foxglove.SceneUpdate`) from the [`FleetView`] (pure).
//!
//! Entities, all in frame `enu`, each replaced whole by the next with its id:
//! - `vehicle/{id}`: an arrow at the vehicle's pose and a label with its mission state;
//! - `circle/{id}`: its R_des circle about the target it tracks (the nearest one when the view
//!   does not know which: shore side, from reports alone);
//! - `trail/{id}`: its last positions;
//! - `targets`: the target points (with the tracker on: the points it draws from its cloud);
//! - `particles/{id}`: the vehicle's tracker's particle cloud, thinned;
//! - `region`: the operating region's polygon.
//!
//! The targets and the region are big and change seldom, so they go only in a full update (on a
//! change, when a client subscribes, and on the caller's timer for viewers that missed one). The
//! clouds are as big and change each time the tracker logs one: they go when one came, and in a
//! full update ([`Parts`]).

use std::collections::BTreeMap;

use telemetry::live::{
    line_type, ArrowPrimitive, Color, LinePrimitive, Point3, SceneEntity, SceneUpdate,
    SpherePrimitive, TextPrimitive,
};
use telemetry::{Pose3, Quaternion, Vector3};

use crate::view::{state_word, FleetView, PlanarPose, VehicleView};

/// The frame every entity is drawn in (the mission's local ENU).
pub const FRAME: &str = "enu";
/// Points of a drawn circle.
pub const CIRCLE_POINTS: usize = 72;
/// Most target points drawn: a particle cloud of thousands is thinned evenly to this many (the
/// link ashore is thin, and the cloud's shape shows as well).
pub const MAX_DRAWN_TARGETS: usize = 500;
/// Most particles drawn over the whole fleet, shared evenly by the clouds (each at least one
/// point): about 62 kB of JSON in a scene that carries them (about 205 bytes a sphere).
pub const MAX_DRAWN_PARTICLES: usize = 300;

/// What a scene update carries besides the vehicles' arrows, circles and trails.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Parts {
    /// The targets and the region.
    pub full: bool,
    /// The particle clouds.
    pub particles: bool,
}

impl Parts {
    /// The vehicles only.
    pub const VEHICLES: Parts = Parts {
        full: false,
        particles: false,
    };
    /// Everything.
    pub const ALL: Parts = Parts {
        full: true,
        particles: true,
    };
}

/// What the scene needs beyond the fleet view: the mission's geometry.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SceneConfig {
    /// R_des, m.
    pub radius: f64,
    /// Vehicles with their own radius.
    pub radii: BTreeMap<u32, f64>,
    /// The operating region's polygon in ENU (empty: none).
    pub region: Vec<[f64; 2]>,
}

/// One colour per vehicle id, cycling.
pub fn vehicle_color(id: u32) -> Color {
    const PALETTE: [Color; 6] = [
        Color::rgba(0.12, 0.47, 0.71, 1.0),
        Color::rgba(1.0, 0.5, 0.05, 1.0),
        Color::rgba(0.17, 0.63, 0.17, 1.0),
        Color::rgba(0.84, 0.15, 0.16, 1.0),
        Color::rgba(0.58, 0.4, 0.74, 1.0),
        Color::rgba(0.55, 0.34, 0.29, 1.0),
    ];
    PALETTE[id as usize % PALETTE.len()]
}

const TARGET_COLOR: Color = Color::rgba(0.9, 0.1, 0.5, 0.8);
const REGION_COLOR: Color = Color::rgba(0.9, 0.8, 0.1, 1.0);

fn pose_at(x: f64, y: f64, z: f64, yaw: f64) -> Pose3 {
    Pose3 {
        position: Vector3 { x, y, z },
        orientation: Quaternion::from_yaw(yaw),
    }
}

fn identity() -> Pose3 {
    pose_at(0.0, 0.0, 0.0, 0.0)
}

fn line(kind: u8, points: Vec<Point3>, thickness: f64, color: Color) -> LinePrimitive {
    LinePrimitive {
        kind,
        pose: identity(),
        thickness,
        scale_invariant: false,
        points,
        color,
        colors: Vec::new(),
        indices: Vec::new(),
    }
}

/// The ENU points of a circle of `radius` about `center`, closed by the LINE_LOOP.
pub fn circle_points(center: [f64; 2], radius: f64) -> Vec<Point3> {
    (0..CIRCLE_POINTS)
        .map(|i| {
            let a = std::f64::consts::TAU * i as f64 / CIRCLE_POINTS as f64;
            Point3 {
                x: center[0] + radius * a.cos(),
                y: center[1] + radius * a.sin(),
                z: 0.0,
            }
        })
        .collect()
}

/// The target a vehicle circles: the one it reports, else the nearest to it.
pub fn tracked_target(view: &FleetView, v: &VehicleView) -> Option<[f64; 2]> {
    let reported = v
        .control
        .as_ref()
        .and_then(|c| c.target_index)
        .and_then(|i| view.targets.get(i as usize).copied());
    reported.or_else(|| {
        let p = v.pose?;
        view.targets.iter().copied().min_by(|a, b| {
            let d = |q: &[f64; 2]| (q[0] - p.x).hypot(q[1] - p.y);
            d(a).total_cmp(&d(b))
        })
    })
}

/// The scene at the view's latest time: every vehicle's arrow, circle and trail, and the
/// [`Parts`] asked for.
pub fn build_scene(view: &FleetView, config: &SceneConfig, parts: Parts) -> SceneUpdate {
    let t = if view.latest_t.is_finite() {
        view.latest_t
    } else {
        0.0
    };
    let mut entities = Vec::new();
    for (&id, v) in &view.vehicles {
        let Some(pose) = v.pose else {
            continue;
        };
        entities.push(vehicle_entity(t, id, v, pose));
        if let Some(circle) = circle_entity(view, config, t, id, v) {
            entities.push(circle);
        }
        entities.push(trail_entity(t, id, v, pose));
    }
    if parts.particles {
        entities.extend(particle_entities(view, t));
    }
    if parts.full {
        let mut targets = SceneEntity::new(t, FRAME, "targets");
        targets.spheres = thinned_spheres(&view.targets, MAX_DRAWN_TARGETS, 0.3, TARGET_COLOR);
        entities.push(targets);
        if !config.region.is_empty() {
            entities.push(region_entity(config, t));
        }
    }
    SceneUpdate {
        deletions: Vec::new(),
        entities,
    }
}

/// `vehicle/{id}`: an arrow at `pose` and a label with the vehicle's mission state.
fn vehicle_entity(t: f64, id: u32, v: &VehicleView, pose: PlanarPose) -> SceneEntity {
    let color = vehicle_color(id);
    let mut vehicle = SceneEntity::new(t, FRAME, format!("vehicle/{id}"));
    // Centred on the pose: an Iver2 is about 2 m long.
    let (s, c) = pose.yaw.sin_cos();
    vehicle.arrows.push(ArrowPrimitive {
        pose: pose_at(pose.x - 1.0 * c, pose.y - 1.0 * s, 0.0, pose.yaw),
        shaft_length: 1.4,
        shaft_diameter: 0.3,
        head_length: 0.6,
        head_diameter: 0.6,
        color,
    });
    let state = v
        .control
        .as_ref()
        .map(|c| c.state)
        .or(v.reported_state)
        .map_or("", state_word);
    vehicle.texts.push(TextPrimitive {
        pose: pose_at(pose.x, pose.y, 1.5, 0.0),
        billboard: true,
        font_size: 14.0,
        scale_invariant: true,
        color,
        text: format!("auv{id} {state}").trim_end().to_string(),
    });
    vehicle
}

/// `circle/{id}`: the vehicle's R_des circle about the target it tracks (none: no target).
fn circle_entity(
    view: &FleetView,
    config: &SceneConfig,
    t: f64,
    id: u32,
    v: &VehicleView,
) -> Option<SceneEntity> {
    let center = tracked_target(view, v)?;
    let color = vehicle_color(id);
    let radius = config.radii.get(&id).copied().unwrap_or(config.radius);
    let mut circle = SceneEntity::new(t, FRAME, format!("circle/{id}"));
    let faded = Color { a: 0.6, ..color };
    circle.lines.push(line(
        line_type::LINE_LOOP,
        circle_points(center, radius),
        0.1,
        faded,
    ));
    Some(circle)
}

/// `trail/{id}`: the vehicle's last positions, up to `pose`.
fn trail_entity(t: f64, id: u32, v: &VehicleView, pose: PlanarPose) -> SceneEntity {
    let color = vehicle_color(id);
    let mut trail = SceneEntity::new(t, FRAME, format!("trail/{id}"));
    let mut points: Vec<Point3> = v
        .trail
        .iter()
        .map(|p| Point3 {
            x: p[0],
            y: p[1],
            z: 0.0,
        })
        .collect();
    points.push(Point3 {
        x: pose.x,
        y: pose.y,
        z: 0.0,
    });
    let faded = Color { a: 0.5, ..color };
    trail
        .lines
        .push(line(line_type::LINE_STRIP, points, 0.08, faded));
    trail
}

/// `region`: the operating region's polygon.
fn region_entity(config: &SceneConfig, t: f64) -> SceneEntity {
    let mut region = SceneEntity::new(t, FRAME, "region");
    let points = config
        .region
        .iter()
        .map(|p| Point3 {
            x: p[0],
            y: p[1],
            z: 0.0,
        })
        .collect();
    region
        .lines
        .push(line(line_type::LINE_LOOP, points, 0.2, REGION_COLOR));
    region
}

/// Spheres of `size` m at `points`, every k-th so that at most about `max` are drawn.
fn thinned_spheres(
    points: &[[f64; 2]],
    max: usize,
    size: f64,
    color: Color,
) -> Vec<SpherePrimitive> {
    let stride = points.len().div_ceil(max.max(1)).max(1);
    points
        .iter()
        .step_by(stride)
        .map(|p| SpherePrimitive {
            pose: pose_at(p[0], p[1], 0.0, 0.0),
            size: Vector3 {
                x: size,
                y: size,
                z: size,
            },
            color,
        })
        .collect()
}

/// One `particles/{id}` entity per vehicle with a cloud, each thinned evenly to its share of
/// [`MAX_DRAWN_PARTICLES`].
fn particle_entities(view: &FleetView, t: f64) -> Vec<SceneEntity> {
    let clouds = view
        .vehicles
        .values()
        .filter(|v| !v.particles.is_empty())
        .count();
    let share = (MAX_DRAWN_PARTICLES / clouds.max(1)).max(1);
    let mut out = Vec::new();
    for (&id, v) in view
        .vehicles
        .iter()
        .filter(|(_, v)| !v.particles.is_empty())
    {
        let color = Color {
            a: 0.35,
            ..vehicle_color(id)
        };
        let mut cloud = SceneEntity::new(t, FRAME, format!("particles/{id}"));
        cloud.spheres = thinned_spheres(&v.particles, share, 0.2, color);
        out.push(cloud);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use telemetry::{ControlState, MissionState, PoseInFrame, TargetPoint, TargetSet, Telemetry};

    fn control(t: f64, state: MissionState, target_index: Option<u32>) -> Telemetry {
        Telemetry::ControlState(ControlState {
            t,
            state,
            target_index,
            rho: Some(0.5),
            beta: Some(0.1),
            gamma: None,
            e: Some(-0.2),
            e_next: None,
            cluster: Some(0),
            guard: None,
            v: 0.5,
            omega: 0.0,
            order_index: Some(0),
            compute_us: 10.0,
        })
    }

    fn targets(points: &[[f64; 2]]) -> Telemetry {
        Telemetry::TargetSet(TargetSet::new(
            0.0,
            telemetry::TargetOrigin::Config,
            points.iter().map(|p| TargetPoint {
                x: p[0],
                y: p[1],
                theta: 0.0,
                v: 0.0,
                omega: 0.0,
            }),
        ))
    }

    fn view_of_two() -> FleetView {
        let mut view = FleetView::new(5, 1.0);
        view.ingest(1, 0.0, &targets(&[[0.0, 0.0], [40.0, 0.0]]));
        view.ingest(
            1,
            1.0,
            &Telemetry::PoseInFrame(PoseInFrame::enu(1.0, 8.0, 0.0, 1.5)),
        );
        view.ingest(1, 1.0, &control(1.0, MissionState::Circumnavigate, Some(0)));
        view.ingest(
            2,
            1.0,
            &Telemetry::PoseInFrame(PoseInFrame::enu(1.0, 35.0, 1.0, 0.0)),
        );
        view
    }

    fn entity<'a>(scene: &'a SceneUpdate, id: &str) -> &'a SceneEntity {
        scene
            .entities
            .iter()
            .find(|e| e.id == id)
            .unwrap_or_else(|| panic!("no entity {id}"))
    }

    #[test]
    fn each_vehicle_is_an_arrow_along_its_heading_centred_on_its_pose() {
        let scene = build_scene(&view_of_two(), &SceneConfig::default(), Parts::VEHICLES);
        let v1 = entity(&scene, "vehicle/1");
        assert_eq!(v1.frame_id, FRAME);
        let arrow = &v1.arrows[0];
        assert!((arrow.pose.orientation.yaw() - 1.5).abs() < 1e-12);
        let length = arrow.shaft_length + arrow.head_length;
        let tip_x = arrow.pose.position.x + length * 1.5f64.cos();
        let tip_y = arrow.pose.position.y + length * 1.5f64.sin();
        // Tail and tip straddle the pose.
        let mid = [
            (arrow.pose.position.x + tip_x) / 2.0,
            (arrow.pose.position.y + tip_y) / 2.0,
        ];
        assert!(
            (mid[0] - 8.0).abs() < 1e-9 && mid[1].abs() < 1e-9,
            "{mid:?}"
        );
        assert_eq!(v1.texts[0].text, "auv1 circumnavigate");
        assert_eq!(entity(&scene, "vehicle/2").texts[0].text, "auv2");
    }

    #[test]
    fn the_circle_is_r_des_about_the_tracked_target_or_else_the_nearest() {
        let config = SceneConfig {
            radius: 8.0,
            radii: BTreeMap::from([(2, 5.0)]),
            region: Vec::new(),
        };
        let scene = build_scene(&view_of_two(), &config, Parts::VEHICLES);
        let c1 = &entity(&scene, "circle/1").lines[0];
        assert_eq!(c1.kind, line_type::LINE_LOOP);
        assert_eq!(c1.points.len(), CIRCLE_POINTS);
        assert!(c1
            .points
            .iter()
            .all(|p| (p.x.hypot(p.y) - 8.0).abs() < 1e-9));
        // Vehicle 2 reports no target: the nearest, at (40, 0), with its own radius.
        let c2 = &entity(&scene, "circle/2").lines[0];
        assert!(c2
            .points
            .iter()
            .all(|p| ((p.x - 40.0).hypot(p.y) - 5.0).abs() < 1e-9));
    }

    #[test]
    fn targets_and_region_only_in_a_full_update() {
        let config = SceneConfig {
            radius: 8.0,
            radii: BTreeMap::new(),
            region: vec![[-50.0, -50.0], [50.0, -50.0], [50.0, 50.0], [-50.0, 50.0]],
        };
        let view = view_of_two();
        let light = build_scene(&view, &config, Parts::VEHICLES);
        assert!(light
            .entities
            .iter()
            .all(|e| e.id != "targets" && e.id != "region"));
        let full = build_scene(&view, &config, Parts::ALL);
        assert_eq!(entity(&full, "targets").spheres.len(), 2);
        let region = &entity(&full, "region").lines[0];
        assert_eq!(region.kind, line_type::LINE_LOOP);
        assert_eq!(region.points.len(), 4);
    }

    #[test]
    fn the_trail_is_short_spaced_and_ends_at_the_vehicle() {
        let mut view = FleetView::new(5, 1.0);
        for i in 0..40 {
            let t = f64::from(i) * 0.5;
            view.ingest(
                1,
                t,
                &Telemetry::PoseInFrame(PoseInFrame::enu(t, t, 0.0, 0.0)),
            );
        }
        let scene = build_scene(&view, &SceneConfig::default(), Parts::VEHICLES);
        let trail = &entity(&scene, "trail/1").lines[0];
        assert_eq!(trail.kind, line_type::LINE_STRIP);
        // Five kept points, one a second, then the present pose.
        let xs: Vec<f64> = trail.points.iter().map(|p| p.x).collect();
        assert_eq!(xs, vec![15.0, 16.0, 17.0, 18.0, 19.0, 19.5]);
    }

    #[test]
    fn an_older_peer_report_does_not_move_a_vehicle_back() {
        let mut view = FleetView::new(5, 1.0);
        view.ingest(
            1,
            5.0,
            &Telemetry::PoseInFrame(PoseInFrame::enu(5.0, 10.0, 0.0, 0.0)),
        );
        let report = telemetry::PeerReport {
            direction: telemetry::Direction::Rx,
            id: 1,
            t: 4.0,
            x: 0.0,
            y: 0.0,
            yaw: 0.0,
            v: 0.5,
            omega: 0.0,
            order_index: None,
            cluster: None,
            state: MissionState::Transit,
            simulated: false,
        };
        view.ingest(2, 5.1, &Telemetry::PeerReport(report));
        assert_eq!(view.vehicles[&1].pose.unwrap().x, 10.0);
        assert_eq!(view.vehicles[&2].last_peer_t, Some(5.1));
    }

    #[test]
    fn a_big_particle_cloud_is_thinned_evenly() {
        let mut view = FleetView::new(5, 1.0);
        let cloud: Vec<[f64; 2]> = (0..2000).map(|i| [f64::from(i), 0.0]).collect();
        view.ingest(1, 0.0, &targets(&cloud));
        let scene = build_scene(&view, &SceneConfig::default(), Parts::ALL);
        let spheres = &entity(&scene, "targets").spheres;
        assert_eq!(spheres.len(), 500);
        assert_eq!(spheres[1].pose.position.x, 4.0);
    }

    fn cloud(t: f64, points: impl IntoIterator<Item = [f64; 2]>) -> Telemetry {
        Telemetry::PointCloud(telemetry::PointCloud::from_xy(t, "enu", points))
    }

    #[test]
    fn a_tracker_cloud_is_drawn_as_points_when_it_came_and_in_a_full_update() {
        let mut view = view_of_two();
        let points = [[1.0, 2.0], [-3.5, 4.25], [10.0, -1.0]];
        view.ingest(1, 2.0, &cloud(2.0, points));
        assert!(view.take_particles_changed());
        assert!(!view.take_particles_changed(), "once");
        let light = build_scene(&view, &SceneConfig::default(), Parts::VEHICLES);
        assert!(light.entities.iter().all(|e| e.id != "particles/1"));
        let with = Parts {
            full: false,
            particles: true,
        };
        let scene = build_scene(&view, &SceneConfig::default(), with);
        let drawn: Vec<[f64; 2]> = entity(&scene, "particles/1")
            .spheres
            .iter()
            .map(|s| [s.pose.position.x, s.pose.position.y])
            .collect();
        assert_eq!(drawn, points.to_vec());
        // Only the vehicle whose tracker logged one; the targets still only in a full update.
        assert!(scene.entities.iter().all(|e| e.id != "particles/2"));
        assert!(scene.entities.iter().all(|e| e.id != "targets"));
        assert!(build_scene(&view, &SceneConfig::default(), Parts::ALL)
            .entities
            .iter()
            .any(|e| e.id == "particles/1"));
    }

    #[test]
    fn the_cloud_s_pose_is_applied_and_the_newest_cloud_kept() {
        let mut view = FleetView::new(5, 1.0);
        view.ingest(1, 1.0, &cloud(1.0, [[0.0, 0.0]]));
        let Telemetry::PointCloud(mut moved) = cloud(2.0, [[1.0, 0.0]]) else {
            unreachable!()
        };
        moved.pose = pose_at(10.0, 5.0, 0.0, std::f64::consts::FRAC_PI_2);
        view.ingest(1, 2.0, &Telemetry::PointCloud(moved));
        let p = view.vehicles[&1].particles.clone();
        assert_eq!(p.len(), 1);
        assert!(
            (p[0][0] - 10.0).abs() < 1e-9 && (p[0][1] - 6.0).abs() < 1e-9,
            "{p:?}"
        );
        // Not base64 of FLOAT32 triples: ignored, the last cloud kept.
        let Telemetry::PointCloud(mut broken) = cloud(3.0, [[7.0, 7.0]]) else {
            unreachable!()
        };
        broken.data = "not base64!".into();
        view.ingest(1, 3.0, &Telemetry::PointCloud(broken));
        assert_eq!(view.vehicles[&1].particles, p);
    }

    #[test]
    fn the_fleet_s_clouds_are_thinned_to_a_bounded_count_shared_evenly() {
        let mut view = FleetView::new(5, 1.0);
        for id in 0..3 {
            // Coordinates as a real cloud's: through FLOAT32, 17 digits in JSON.
            let points = (0..2000).map(|i| [f64::from(i) + 0.123, -101.7 + f64::from(id)]);
            view.ingest(id, 1.0, &cloud(1.0, points));
        }
        let scene = build_scene(&view, &SceneConfig::default(), Parts::ALL);
        let counts: Vec<usize> = (0..3)
            .map(|id| entity(&scene, &format!("particles/{id}")).spheres.len())
            .collect();
        // 2000 points in a share of 100: every 20th.
        assert_eq!(counts, vec![100, 100, 100]);
        assert!(counts.iter().sum::<usize>() <= MAX_DRAWN_PARTICLES);
        let spheres = &entity(&scene, "particles/1").spheres;
        assert!((spheres[1].pose.position.x - 20.123).abs() < 1e-4);
        // The clouds' share of the scene's JSON, as the doc of MAX_DRAWN_PARTICLES says.
        let clouds: Vec<&SceneEntity> = scene
            .entities
            .iter()
            .filter(|e| e.id.starts_with("particles/"))
            .collect();
        let bytes = serde_json::to_vec(&clouds).unwrap().len();
        // 61 525 bytes here (deterministic): about 205 a sphere.
        assert!(bytes < 65_000, "{bytes} bytes of particles");
    }

    #[test]
    fn a_vehicle_without_a_pose_is_not_drawn() {
        let mut view = FleetView::new(5, 1.0);
        view.ingest(3, 1.0, &control(1.0, MissionState::Transit, None));
        let scene = build_scene(&view, &SceneConfig::default(), Parts::ALL);
        assert!(scene.entities.iter().all(|e| !e.id.ends_with("/3")));
    }
}
