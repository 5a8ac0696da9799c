//! Pictures of the tables: regions, scenes, and (through [`Overlay`]) any trajectory on top.

use schemas::{CrosswalkRow, DrivableAreaRow, LaneRow, Point2, RegionRow, SceneRow, TrackRow};

use super::animation::Animation;
use super::{Item, Picture, Rgba, View};
use crate::geom::{Pose2, box_corners};
use crate::ingest::object_types;

pub const EGO_RED: Rgba = Rgba::rgb(214, 39, 40);
pub const AGENT_BLUE: Rgba = Rgba::rgb(31, 119, 180);
pub const STATIC_GREY: Rgba = Rgba::rgb(110, 110, 110);
const ROAD_GREY: Rgba = Rgba::rgb(222, 222, 222);
const LANE_LINE: Rgba = Rgba::rgb(150, 150, 150);
const CROSSWALK: Rgba = Rgba::rgb(245, 245, 200);
const INTERSECTION_LINE: Rgba = Rgba::rgb(230, 150, 60);
const TEXT: Rgba = Rgba::rgb(30, 30, 30);

/// The layers of one map a picture may draw.
#[derive(Debug, Clone, Copy, Default)]
pub struct MapLayers<'a> {
    pub lanes: &'a [LaneRow],
    pub drivable_areas: &'a [DrivableAreaRow],
    pub crosswalks: &'a [CrosswalkRow],
}

/// Size and framing of a picture.
#[derive(Debug, Clone, Copy)]
pub struct Frame {
    pub size_px: u32,
    /// Half of the visible square, metres.
    pub half_extent_m: f64,
}

impl Default for Frame {
    fn default() -> Self {
        Self { size_px: 800, half_extent_m: 50.0 }
    }
}

/// A trajectory to draw on top of a picture (e.g. a planner's plan), in the picture's world
/// frame.
#[derive(Debug, Clone)]
pub struct Overlay {
    pub points: Vec<Point2>,
    pub color: Rgba,
    pub label: Option<String>,
}

fn view_around(center: Point2, frame: Frame) -> View {
    View {
        center,
        pixels_per_metre: frame.size_px as f64 / (2.0 * frame.half_extent_m),
        width: frame.size_px,
        height: frame.size_px,
    }
}

fn visible(view: &View, points: &[Point2]) -> bool {
    let margin = 20.0;
    let (w, h) = (view.width as f32, view.height as f32);
    let mut min = (f32::MAX, f32::MAX);
    let mut max = (f32::MIN, f32::MIN);
    for p in points {
        let (x, y) = view.to_pixel(*p);
        min = (min.0.min(x), min.1.min(y));
        max = (max.0.max(x), max.1.max(y));
    }
    max.0 >= -margin && max.1 >= -margin && min.0 <= w + margin && min.1 <= h + margin
}

fn add_map(picture: &mut Picture, layers: &MapLayers, to_frame: &dyn Fn(Point2) -> Point2, lanes_as_arrows: bool) {
    let transform = |pts: &[Point2]| pts.iter().map(|p| to_frame(*p)).collect::<Vec<_>>();
    for area in layers.drivable_areas {
        let points = transform(&area.polygon);
        if visible(&picture.view, &points) {
            picture.push(Item::Polygon { points, fill: Some(ROAD_GREY), stroke: None });
        }
    }
    for crosswalk in layers.crosswalks {
        let points = transform(&crosswalk.polygon);
        if visible(&picture.view, &points) {
            picture.push(Item::Polygon { points, fill: Some(CROSSWALK), stroke: Some((LANE_LINE, 1.0)) });
        }
    }
    if lanes_as_arrows {
        for lane in layers.lanes.iter().filter(|l| l.lane_type != "PEDESTRIAN") {
            let points = transform(&lane.centerline);
            if visible(&picture.view, &points) {
                add_arrowed_line(
                    picture,
                    &points,
                    if lane.is_intersection { INTERSECTION_LINE } else { LANE_LINE },
                    1.2,
                );
            }
        }
    }
}

/// A polyline with an arrow head at its end, showing the direction of travel.
fn add_arrowed_line(picture: &mut Picture, points: &[Point2], color: Rgba, width: f32) {
    if points.len() < 2 {
        return;
    }
    picture.push(Item::Polyline { points: points.to_vec(), color, width });
    let (a, b) = (points[points.len() - 2], points[points.len() - 1]);
    let heading = (b[1] - a[1]).atan2(b[0] - a[0]);
    let head = (1.2f64).min(((b[0] - a[0]).hypot(b[1] - a[1])) * 0.6);
    let wing = |side: f64| {
        let angle = heading + std::f64::consts::PI - side * 0.45;
        [b[0] + head * angle.cos(), b[1] + head * angle.sin()]
    };
    picture.push(Item::Polyline { points: vec![wing(1.0), b, wing(-1.0)], color, width });
}

/// Colour of the intended striker of a generated scenario.
pub const STRIKER_ORANGE: Rgba = Rgba::rgb(255, 127, 14);

fn track_color(track: &TrackRow, is_ego: bool) -> Rgba {
    if is_ego {
        EGO_RED
    } else if track.track_id == "striker" {
        STRIKER_ORANGE
    } else if object_types::is_agent(&track.object_type) {
        AGENT_BLUE
    } else {
        STATIC_GREY
    }
}

/// Draws a track's boxes from `step - history` to `step`, older ones fainter.
fn add_track(picture: &mut Picture, track: &TrackRow, color: Rgba, step: usize, history: usize, every: usize) {
    let first = step.saturating_sub(history);
    let mut steps: Vec<usize> = (first..step).filter(|k| (step - k).is_multiple_of(every.max(1))).collect();
    steps.push(step);
    for &k in &steps {
        if k >= track.valid.len() || !track.valid[k] {
            continue;
        }
        let age = (step - k) as f64 / (history.max(1)) as f64;
        let alpha = if k == step { 230 } else { (40.0 + 110.0 * (1.0 - age)) as u8 };
        let centre = [track.x[k], track.y[k]];
        let corners = box_corners(centre[0], centre[1], track.heading[k], track.length_m, track.width_m);
        let points = corners.to_vec();
        if !visible(&picture.view, &points) {
            continue;
        }
        let stroke = (k == step).then_some((color, 1.5));
        picture.push(Item::Polygon { points: points.clone(), fill: Some(color.with_alpha(alpha)), stroke });
        if k == step {
            // A line from the centre to the front marks the heading.
            let front = [(corners[0][0] + corners[3][0]) / 2.0, (corners[0][1] + corners[3][1]) / 2.0];
            picture.push(Item::Polyline { points: vec![centre, front], color: Rgba::rgb(255, 255, 255), width: 1.5 });
        }
    }
}

/// A 10 m (or 20 m, 50 m) bar in the lower-left corner, sized to about a fifth of the picture.
fn add_scale_bar(picture: &mut Picture) {
    let view = picture.view;
    let visible_m = view.width as f64 / view.pixels_per_metre;
    let length_m = [5.0, 10.0, 20.0, 50.0, 100.0, 200.0].into_iter().find(|l| *l >= visible_m / 6.0).unwrap_or(500.0);
    let px = (length_m * view.pixels_per_metre) as f32;
    let (x0, y0) = (20.0f32, view.height as f32 - 20.0);
    let to_world = |x: f32, y: f32| {
        [
            (x as f64 - view.width as f64 / 2.0) / view.pixels_per_metre + view.center[0],
            (view.height as f64 / 2.0 - y as f64) / view.pixels_per_metre + view.center[1],
        ]
    };
    let bar = vec![to_world(x0, y0 - 6.0), to_world(x0, y0), to_world(x0 + px, y0), to_world(x0 + px, y0 - 6.0)];
    picture.push(Item::Polyline { points: bar, color: TEXT, width: 2.0 });
    picture.push(Item::Text { x: x0, y: y0 - 10.0, text: format!("{length_m:.0} m"), size: 14.0, color: TEXT });
}

/// Where the title lines go, pixels: left edge, first baseline, line spacing, text size.
const TITLE_LEFT: f32 = 12.0;
const TITLE_TOP: f32 = 24.0;
const TITLE_LINE: f32 = 20.0;
const TITLE_SIZE: f32 = 14.0;

fn add_title(picture: &mut Picture, lines: &[String]) {
    for (i, line) in lines.iter().enumerate() {
        let y = TITLE_TOP + TITLE_LINE * i as f32;
        picture.push(Item::Text { x: TITLE_LEFT, y, text: line.clone(), size: TITLE_SIZE, color: TEXT });
    }
}

/// A region in its own frame: the map around it, its lane vectors with arrows, the centre pose as
/// a red ego box (x forward to the right).
pub fn draw_region(region: &RegionRow, layers: &MapLayers, frame: Frame) -> Picture {
    let pose = Pose2::new(region.center_x, region.center_y, region.center_heading);
    let mut picture = Picture::new(view_around([0.0, 0.0], frame));
    let to_frame = |p: Point2| pose.to_local(p);
    add_map(&mut picture, layers, &to_frame, false);
    let half = region.half_size_m;
    picture.push(Item::Polygon {
        points: vec![[-half, -half], [half, -half], [half, half], [-half, half]],
        fill: None,
        stroke: Some((LANE_LINE, 1.0)),
    });
    for (v, in_intersection) in region.lane_vectors.iter().zip(&region.lane_vector_in_intersection) {
        let color = if *in_intersection { INTERSECTION_LINE } else { Rgba::rgb(90, 90, 90) };
        add_arrowed_line(&mut picture, &[[v[0], v[1]], [v[2], v[3]]], color, 1.4);
    }
    let ego = box_corners(0.0, 0.0, 0.0, 4.9, 2.0);
    picture.push(Item::Polygon { points: ego.to_vec(), fill: Some(EGO_RED), stroke: None });
    add_scale_bar(&mut picture);
    add_title(
        &mut picture,
        &[
            format!("region {} on {}", region.region_id, region.map_id),
            format!(
                "{} lane vectors, {}",
                region.lane_vectors.len(),
                if region.has_intersection { "intersection" } else { "open road" }
            ),
        ],
    );
    picture
}

/// A scene at `step`, centred on the ego, with `history` steps of fading boxes behind every
/// track, and overlays (in the map frame) on top.
pub fn draw_scene(
    scene: &SceneRow,
    layers: &MapLayers,
    step: usize,
    history: usize,
    frame: Frame,
    overlays: &[Overlay],
) -> Picture {
    let ego = &scene.tracks[scene.ego_index.max(0) as usize];
    let step = step.min(scene.num_steps.saturating_sub(1) as usize);
    let centre = (0..scene.num_steps as usize)
        .map(|d| if d % 2 == 0 { step + d / 2 } else { step.saturating_sub(d / 2 + 1) })
        .find(|k| *k < ego.valid.len() && ego.valid[*k])
        .map(|k| [ego.x[k], ego.y[k]])
        .unwrap_or([0.0, 0.0]);
    let mut picture = Picture::new(view_around(centre, frame));
    let identity = |p: Point2| p;
    add_map(&mut picture, layers, &identity, true);
    let every = (0.5 / scene.dt_s.max(1e-3)).round().max(1.0) as usize;
    for (i, track) in scene.tracks.iter().enumerate() {
        let is_ego = i == scene.ego_index as usize;
        if !is_ego {
            add_track(&mut picture, track, track_color(track, false), step, history, every);
        }
    }
    add_track(&mut picture, ego, EGO_RED, step, history, every);
    for overlay in overlays {
        picture.push(Item::Polyline { points: overlay.points.clone(), color: overlay.color, width: 2.5 });
    }
    add_scale_bar(&mut picture);
    let t = scene.step_time_s.get(step).copied().unwrap_or(0.0);
    let mut title =
        vec![format!("{} on {}", scene.scene_id, scene.map_id), format!("t = {t:.1} s, {} tracks", scene.tracks.len())];
    for overlay in overlays {
        if let Some(label) = &overlay.label {
            title.push(label.clone());
            // The overlay's colour as a short line just after its title line, where the eye
            // reading the label looks for it.
            let y = TITLE_TOP + TITLE_LINE * (title.len() - 1) as f32 - 5.0;
            let x = TITLE_LEFT + super::font::text_width(label, TITLE_SIZE) + 8.0;
            let v = picture.view;
            let to_map = |x: f32, y: f32| {
                [
                    (x as f64 - v.width as f64 / 2.0) / v.pixels_per_metre + v.center[0],
                    (v.height as f64 / 2.0 - y as f64) / v.pixels_per_metre + v.center[1],
                ]
            };
            picture.push(Item::Polyline {
                points: vec![to_map(x, y), to_map(x + 32.0, y)],
                color: overlay.color,
                width: 3.0,
            });
        }
    }
    add_title(&mut picture, &title);
    picture
}

/// The first contact of a collision: its step, the point in the map frame, and what to call it.
#[derive(Debug, Clone)]
pub struct Impact {
    pub step: usize,
    pub point: Point2,
    pub label: String,
}

impl Impact {
    /// The contact at `step` whose point step 1 measured in the ego's frame at that step
    /// (`step1_measures.contact_x_m / contact_y_m`); `None` when the ego has no state there.
    pub fn in_ego_frame(ego: &TrackRow, step: usize, local: Point2, label: String) -> Option<Impact> {
        let (x, y, heading) = (*ego.x.get(step)?, *ego.y.get(step)?, *ego.heading.get(step)?);
        Some(Impact { step, point: Pose2::new(x, y, heading).to_global(local), label })
    }
}

/// The cross that marks a contact point.
fn add_contact_mark(picture: &mut Picture, p: Point2) {
    let arm = 1.2;
    for (dx, dy) in [(arm, arm), (arm, -arm)] {
        picture.push(Item::Polyline {
            points: vec![[p[0] - dx, p[1] - dy], [p[0] + dx, p[1] + dy]],
            color: Rgba::rgb(0, 0, 0),
            width: 3.0,
        });
    }
}

/// A collision scenario's first frame (with the overlays) beside the frame of its first contact,
/// the contact point marked with a cross, so that a reader sees the crash happen.
pub fn draw_collision(
    scene: &SceneRow,
    layers: &MapLayers,
    frame: Frame,
    impact: Option<&Impact>,
    overlays: &[Overlay],
) -> Picture {
    // Wide enough that the first frame shows every agent (an oncoming striker starts far ahead).
    let ego = &scene.tracks[scene.ego_index.max(0) as usize];
    let farthest = scene
        .tracks
        .iter()
        .filter(|t| t.valid.first().copied().unwrap_or(false))
        .map(|t| (t.x[0] - ego.x[0]).hypot(t.y[0] - ego.y[0]) + 6.0)
        .fold(frame.half_extent_m, f64::max);
    let frame = Frame { half_extent_m: farthest, ..frame };
    let first = draw_scene(scene, layers, 0, 0, frame, overlays);
    let Some(impact) = impact else { return first };
    let history = (1.0 / scene.dt_s.max(1e-3)).round() as usize;
    let mut at_impact = draw_scene(scene, layers, impact.step, history, frame, &[]);
    add_contact_mark(&mut at_impact, impact.point);
    // Below the two title lines of the scene picture.
    at_impact.push(Item::Text { x: 12.0, y: 64.0, text: impact.label.clone(), size: 14.0, color: TEXT });
    first.beside(at_impact)
}

/// The animation of `steps` steps of a scene from `start` (the scene's ego track is red).
pub fn animate_scene(
    scene: &SceneRow,
    layers: &MapLayers,
    start: usize,
    steps: usize,
    frame: Frame,
    overlays: &[Overlay],
    impact: Option<&Impact>,
) -> Animation {
    let last = (start + steps).min(scene.num_steps as usize).max(start + 1);
    // The view holds every valid box of the animated steps, with a margin.
    let (mut min, mut max) = ([f64::MAX; 2], [f64::MIN; 2]);
    for track in &scene.tracks {
        for k in start..last.min(track.valid.len()) {
            if track.valid[k] {
                min = [min[0].min(track.x[k]), min[1].min(track.y[k])];
                max = [max[0].max(track.x[k]), max[1].max(track.y[k])];
            }
        }
    }
    let centre = if min[0] <= max[0] { [(min[0] + max[0]) / 2.0, (min[1] + max[1]) / 2.0] } else { [0.0, 0.0] };
    let half = ((max[0] - min[0]).max(max[1] - min[1]) / 2.0 + 8.0).max(frame.half_extent_m * 0.5);
    let view = view_around(centre, Frame { half_extent_m: half, ..frame });
    let mut background = Picture::new(view);
    let identity = |p: Point2| p;
    add_map(&mut background, layers, &identity, true);
    for overlay in overlays {
        background.push(Item::Polyline { points: overlay.points.clone(), color: overlay.color, width: 2.5 });
    }
    add_scale_bar(&mut background);
    let every = (0.1 / scene.dt_s.max(1e-3)).round().max(1.0) as usize;
    let history = (0.5 / scene.dt_s.max(1e-3)).round() as usize;
    let ego_index = scene.ego_index.max(0) as usize;
    let frames = (start..last)
        .map(|step| {
            let mut picture = Picture::new(view);
            picture.background = Rgba(255, 255, 255, 0);
            for (_, track) in scene.tracks.iter().enumerate().filter(|(i, _)| *i != ego_index) {
                add_track(&mut picture, track, track_color(track, false), step, history, every);
            }
            if let Some(ego) = scene.tracks.get(ego_index) {
                add_track(&mut picture, ego, EGO_RED, step, history, every);
            }
            let t = (step - start) as f64 * scene.dt_s;
            let mut title = vec![format!("t = {t:.1} s")];
            if let Some(impact) = impact.filter(|i| step >= i.step) {
                add_contact_mark(&mut picture, impact.point);
                title.push(impact.label.clone());
            }
            add_title(&mut picture, &title);
            picture
        })
        .collect();
    let impact_frame = impact.and_then(|i| i.step.checked_sub(start)).filter(|i| *i < last - start);
    Animation { background, frames, impact_frame, dt_s: scene.dt_s }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn region_picture_has_png_and_svg() {
        let region = RegionRow {
            region_id: "00".into(),
            map_id: "m".into(),
            center_x: 0.0,
            center_y: 0.0,
            center_heading: 0.0,
            center_lane_id: 1,
            half_size_m: 50.0,
            vector_length_m: 5.0,
            has_intersection: false,
            lane_vectors: vec![[-5.0, 0.0, 0.0, 0.0], [0.0, 0.0, 5.0, 0.0]],
            lane_vector_lane_ids: vec![1, 1],
            lane_vector_in_intersection: vec![false, false],
        };
        let picture = draw_region(&region, &MapLayers::default(), Frame { size_px: 200, half_extent_m: 50.0 });
        let png = picture.to_png().unwrap();
        assert_eq!(&png[1..4], b"PNG");
        let svg = picture.to_svg();
        assert!(svg.starts_with("<svg") && svg.contains("polyline") && svg.contains("20 m"));
    }
}
