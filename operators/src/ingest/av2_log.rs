//! Argoverse 2 sensor logs as scenes, from either of two sources that give the same tracks:
//!
//! * the original LZ4-compressed Arrow IPC ("feather") files: `annotations*.feather` with one
//!   cuboid per object and lidar sweep in the **ego frame**, and `city_SE3_egovehicle.feather`
//!   with the ego pose in the city frame; every cuboid is composed with the ego pose of the same
//!   timestamp;
//! * the derived `tracks_city_10hz.csv`, already in the city frame.
//!
//! The ego is the `EGO_VEHICLE` track, renamed `ego`. Logs whose annotations carry no ego rows get
//! one from the pose file, with the box the other logs annotate (4.877 × 2.0 × 1.473 m), exactly as
//! the CSV was derived. AV2 gives no velocities: they are finite differences over the real
//! timestamps (see [`TrackSet::into_tracks`]).

use std::collections::{BTreeSet, HashMap};
use std::io::Cursor;

use arrow::array::{Array, Float64Array, Int64Array, RecordBatch, StringArray};
use arrow::ipc::reader::FileReader;
use schemas::{ErrorRow, SceneRow};

use super::object_types::{EGO, from_av2_category};
use super::tracks::{Observation, TrackSet};
use super::{Problems, valid_coordinate};

/// Box size of the AV2 ego vehicle as the logs with ego annotations give it.
pub const EGO_SIZE: (f64, f64, f64) = (4.877, 2.0, 1.473);
pub const EGO_TRACK_ID: &str = "ego";

/// A rigid transform from a quaternion (w, x, y, z) and a translation.
#[derive(Debug, Clone, Copy)]
pub struct Se3 {
    pub q: [f64; 4],
    pub t: [f64; 3],
}

impl Se3 {
    fn rotation(&self) -> [[f64; 3]; 3] {
        let [w, x, y, z] = self.q;
        let n = (w * w + x * x + y * y + z * z).sqrt();
        let (w, x, y, z) = (w / n, x / n, y / n, z / n);
        [
            [1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y)],
            [2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x)],
            [2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)],
        ]
    }

    /// `self ∘ other`: maps points of `other`'s frame into `self`'s parent frame.
    pub fn compose(&self, other: &Se3) -> Se3 {
        let r = self.rotation();
        let t = std::array::from_fn(|i| (0..3).map(|j| r[i][j] * other.t[j]).sum::<f64>() + self.t[i]);
        let [w1, x1, y1, z1] = self.q;
        let [w2, x2, y2, z2] = other.q;
        let q = [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ];
        Se3 { q, t }
    }

    /// Heading of the rotation about the z axis.
    pub fn yaw(&self) -> f64 {
        let [w, x, y, z] = self.q;
        (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z))
    }
}

/// One cuboid in the city frame at a timestamp.
struct CityBox<'a> {
    timestamp_ns: i64,
    track_id: &'a str,
    category: &'a str,
    x: f64,
    y: f64,
    yaw: f64,
    size: (f64, f64, f64),
}

fn build_scene(
    boxes: Vec<CityBox<'_>>,
    scene_id: String,
    map_id: &str,
    source: &str,
    source_file: &str,
    problems: &mut Problems,
) -> Result<SceneRow, String> {
    let timestamps: Vec<i64> = boxes.iter().map(|b| b.timestamp_ns).collect::<BTreeSet<_>>().into_iter().collect();
    if timestamps.len() < 2 {
        return Err("fewer than two timestamps with valid boxes: not a usable log".into());
    }
    let step_of: HashMap<i64, usize> = timestamps.iter().enumerate().map(|(i, t)| (*t, i)).collect();
    let t0 = timestamps[0];
    let step_time_s: Vec<f64> = timestamps.iter().map(|t| (t - t0) as f64 * 1e-9).collect();
    let mut set = TrackSet::default();
    let mut seen: HashMap<(&str, usize), ()> = HashMap::new();
    for b in &boxes {
        let step = step_of[&b.timestamp_ns];
        if seen.insert((b.track_id, step), ()).is_some() {
            problems.report(
                format!("track {} at {}", b.track_id, b.timestamp_ns),
                "duplicate box for the same track and timestamp; later one dropped",
            );
            continue;
        }
        let object_type = from_av2_category(b.category);
        let id = if object_type == EGO { EGO_TRACK_ID } else { b.track_id };
        set.observe(
            id,
            object_type,
            b.category,
            b.size,
            Observation { step, x: b.x, y: b.y, heading: b.yaw, velocity: None },
        );
    }
    let tracks = set.into_tracks(&step_time_s);
    let ego_index = tracks.iter().position(|t| t.track_id == EGO_TRACK_ID).ok_or("the log has no ego track")? as i32;
    let mut diffs: Vec<f64> = step_time_s.windows(2).map(|w| w[1] - w[0]).collect();
    diffs.sort_by(f64::total_cmp);
    let dt_s = (diffs[diffs.len() / 2] * 1000.0).round() / 1000.0;
    Ok(SceneRow {
        scene_id,
        map_id: map_id.to_string(),
        source: source.to_string(),
        source_file: source_file.to_string(),
        dt_s,
        num_steps: timestamps.len() as u32,
        start_time_s: t0 as f64 * 1e-9,
        step_time_s,
        ego_index,
        tracks,
    })
}

fn size_ok(size: (f64, f64, f64)) -> bool {
    [size.0, size.1, size.2].iter().all(|v| v.is_finite() && *v > 0.0 && *v < 100.0)
}

/// Parses `tracks_city_10hz.csv`.
pub fn parse_csv(
    bytes: &[u8],
    source_file: &str,
    scene_id: &str,
    map_id: &str,
) -> Result<(SceneRow, Vec<ErrorRow>), ErrorRow> {
    let file_error = |m: String| Problems::file_error(source_file, m);
    let mut reader = csv::ReaderBuilder::new().flexible(true).from_reader(bytes);
    let headers = reader.headers().map_err(|e| file_error(format!("cannot read the CSV header: {e}")))?.clone();
    const COLUMNS: [&str; 9] =
        ["timestamp_ns", "track_id", "category", "x_m", "y_m", "yaw_rad", "length_m", "width_m", "height_m"];
    let mut index = [0usize; 9];
    for (slot, name) in index.iter_mut().zip(COLUMNS) {
        *slot = headers
            .iter()
            .position(|h| h.trim() == name)
            .ok_or_else(|| file_error(format!("missing column `{name}`; expected columns {}", COLUMNS.join(","))))?;
    }
    let mut problems = Problems::new(source_file);
    let mut records = Vec::new();
    for (line, record) in reader.records().enumerate() {
        let key = format!("line {}", line + 2);
        let record = match record {
            Ok(r) => r,
            Err(e) => {
                problems.report(key, format!("unreadable record: {e}"));
                continue;
            }
        };
        let field = |i: usize| record.get(index[i]).map(str::trim).unwrap_or("");
        let number =
            |i: usize| field(i).parse::<f64>().map_err(|_| format!("`{}` is not a number: `{}`", COLUMNS[i], field(i)));
        let parsed = (|| {
            let timestamp_ns =
                field(0).parse::<i64>().map_err(|_| format!("`timestamp_ns` is not an integer: `{}`", field(0)))?;
            let (x, y, yaw) = (number(3)?, number(4)?, number(5)?);
            if !valid_coordinate(x) || !valid_coordinate(y) || !yaw.is_finite() {
                return Err("non-finite or out-of-range pose".to_string());
            }
            let size = (number(6)?, number(7)?, number(8)?);
            if !size_ok(size) {
                return Err("box size must be positive and finite".to_string());
            }
            if field(1).is_empty() {
                return Err("empty `track_id`".to_string());
            }
            Ok((timestamp_ns, field(1).to_string(), field(2).to_string(), x, y, yaw, size))
        })();
        match parsed {
            Ok(r) => records.push(r),
            Err(message) => problems.report(key, message),
        }
    }
    let boxes = records
        .iter()
        .map(|(t, id, cat, x, y, yaw, size)| CityBox {
            timestamp_ns: *t,
            track_id: id,
            category: cat,
            x: *x,
            y: *y,
            yaw: *yaw,
            size: *size,
        })
        .collect();
    let scene = build_scene(boxes, scene_id.to_string(), map_id, "av2_sensor_csv", source_file, &mut problems)
        .map_err(file_error)?;
    Ok((scene, problems.errors))
}

/// Compressed buffers larger than this many times the file (plus 1 MiB) are refused before
/// decoding: LZ4 and zstd rarely exceed 10× on these logs, and the length comes from the file.
const MAX_EXPANSION: u64 = 256;

/// Checks the uncompressed length that prefixes every compressed body buffer of an IPC file
/// against the file's size. arrow-ipc allocates that length before decompressing, so a corrupt
/// prefix (fuzzing found one claiming a petabyte) would abort the process, which no
/// `catch_unwind` can stop. Anything this walk cannot follow is left to arrow-ipc's own errors.
fn check_compressed_lengths(bytes: &[u8]) -> Result<(), String> {
    use arrow::ipc::{root_as_footer, root_as_message};
    let len = bytes.len();
    let limit = (len as u64).saturating_mul(MAX_EXPANSION).saturating_add(1 << 20);
    let read_i32 = |at: usize| bytes.get(at..at + 4).map(|b| i32::from_le_bytes(b.try_into().expect("4 bytes")));
    let read_i64 = |at: usize| bytes.get(at..at + 8).map(|b| i64::from_le_bytes(b.try_into().expect("8 bytes")));
    let Some(footer_len) = len.checked_sub(10).and_then(read_i32).filter(|n| *n > 0) else { return Ok(()) };
    let Some(footer) = (len - 10).checked_sub(footer_len as usize).and_then(|start| bytes.get(start..len - 10)) else {
        return Ok(());
    };
    let Ok(footer) = root_as_footer(footer) else { return Ok(()) };
    for block in footer.recordBatches().iter().flatten() {
        let (Ok(offset), Ok(meta_len)) = (usize::try_from(block.offset()), usize::try_from(block.metaDataLength()))
        else {
            continue;
        };
        // The metadata is a flatbuffer after a length (after a 0xFFFFFFFF continuation marker
        // in the current format).
        let skip = if read_i32(offset) == Some(-1) { 8 } else { 4 };
        let Some(meta) = bytes.get(offset + skip..offset + meta_len) else { continue };
        let Ok(message) = root_as_message(meta) else { continue };
        let Some(batch) = message.header_as_record_batch() else { continue };
        if batch.compression().is_none() {
            continue;
        }
        let body = offset + meta_len;
        for buffer in batch.buffers().iter().flatten() {
            let (Ok(at), true) = (usize::try_from(buffer.offset()), buffer.length() >= 8) else { continue };
            if let Some(claimed) = body.checked_add(at).and_then(read_i64)
                && claimed > 0
                && claimed as u64 > limit
            {
                return Err(format!(
                    "corrupt Arrow IPC file: a compressed buffer claims {claimed} bytes uncompressed, more than \
                     {MAX_EXPANSION}× the file's {len} bytes"
                ));
            }
        }
    }
    Ok(())
}

fn read_ipc(bytes: &[u8], source_file: &str) -> Result<Vec<RecordBatch>, ErrorRow> {
    check_compressed_lengths(bytes).map_err(|message| Problems::file_error(source_file, message))?;
    // arrow-ipc 60 can panic on corrupt files instead of returning an error (fuzzing found an
    // out-of-bounds slice in its reader); a corrupt file must become an `errors` row, so the
    // decoder runs behind `catch_unwind`.
    let decoded = std::panic::catch_unwind(|| {
        let reader = FileReader::try_new(Cursor::new(bytes.to_vec()), None)
            .map_err(|e| format!("not an Arrow IPC (feather v2) file: {e}"))?;
        reader.collect::<Result<Vec<_>, _>>().map_err(|e| format!("cannot decode a record batch: {e}"))
    });
    match decoded {
        Ok(Ok(batches)) => Ok(batches),
        Ok(Err(message)) => Err(Problems::file_error(source_file, message)),
        Err(_) => Err(Problems::file_error(source_file, "corrupt Arrow IPC file: the decoder failed on its structure")),
    }
}

fn column<'a, T: 'static>(batch: &'a RecordBatch, name: &str, source_file: &str) -> Result<&'a T, ErrorRow> {
    batch
        .column_by_name(name)
        .and_then(|c| c.as_any().downcast_ref::<T>())
        .ok_or_else(|| Problems::file_error(source_file, format!("missing column `{name}` or it has the wrong type")))
}

/// Reads the ego poses of `city_SE3_egovehicle.feather`, keyed by timestamp.
pub fn parse_ego_poses(bytes: &[u8], source_file: &str) -> Result<HashMap<i64, Se3>, ErrorRow> {
    let mut poses = HashMap::new();
    for batch in read_ipc(bytes, source_file)? {
        let ts = column::<Int64Array>(&batch, "timestamp_ns", source_file)?;
        let f = |n| column::<Float64Array>(&batch, n, source_file);
        let (qw, qx, qy, qz) = (f("qw")?, f("qx")?, f("qy")?, f("qz")?);
        let (tx, ty, tz) = (f("tx_m")?, f("ty_m")?, f("tz_m")?);
        for i in 0..batch.num_rows() {
            let pose = Se3 {
                q: [qw.value(i), qx.value(i), qy.value(i), qz.value(i)],
                t: [tx.value(i), ty.value(i), tz.value(i)],
            };
            if pose.q.iter().chain(&pose.t).all(|v| v.is_finite())
                && valid_coordinate(pose.t[0])
                && valid_coordinate(pose.t[1])
            {
                poses.insert(ts.value(i), pose);
            }
        }
    }
    Ok(poses)
}

/// Parses `annotations*.feather` against the log's ego poses.
pub fn parse_feather(
    annotations: &[u8],
    annotations_file: &str,
    ego_poses: &HashMap<i64, Se3>,
    scene_id: &str,
    map_id: &str,
) -> Result<(SceneRow, Vec<ErrorRow>), ErrorRow> {
    let batches = read_ipc(annotations, annotations_file)?;
    let mut problems = Problems::new(annotations_file);
    struct Raw {
        timestamp_ns: i64,
        track: String,
        category: String,
        pose: Se3,
        size: (f64, f64, f64),
    }
    let mut raw = Vec::new();
    for batch in &batches {
        let ts = column::<Int64Array>(batch, "timestamp_ns", annotations_file)?;
        let uuid = column::<StringArray>(batch, "track_uuid", annotations_file)?;
        let category = column::<StringArray>(batch, "category", annotations_file)?;
        let f = |n| column::<Float64Array>(batch, n, annotations_file);
        let (l, w, h) = (f("length_m")?, f("width_m")?, f("height_m")?);
        let (qw, qx, qy, qz) = (f("qw")?, f("qx")?, f("qy")?, f("qz")?);
        let (tx, ty, tz) = (f("tx_m")?, f("ty_m")?, f("tz_m")?);
        for i in 0..batch.num_rows() {
            if [ts.is_null(i), uuid.is_null(i), category.is_null(i)].iter().any(|n| *n) {
                problems.report(format!("row {i}"), "null timestamp, track or category");
                continue;
            }
            let pose = Se3 {
                q: [qw.value(i), qx.value(i), qy.value(i), qz.value(i)],
                t: [tx.value(i), ty.value(i), tz.value(i)],
            };
            let size = (l.value(i), w.value(i), h.value(i));
            if !pose.q.iter().chain(&pose.t).all(|v| v.is_finite()) || !size_ok(size) {
                problems.report(
                    format!("track {} at {}", uuid.value(i), ts.value(i)),
                    "non-finite pose or invalid box size",
                );
                continue;
            }
            raw.push(Raw {
                timestamp_ns: ts.value(i),
                track: uuid.value(i).to_string(),
                category: category.value(i).to_string(),
                pose,
                size,
            });
        }
    }
    let has_ego = raw.iter().any(|r| r.category == "EGO_VEHICLE");
    let timestamps: BTreeSet<i64> = raw.iter().map(|r| r.timestamp_ns).collect();
    let ego_rows: Vec<Raw> = if has_ego {
        Vec::new()
    } else {
        let identity = Se3 { q: [1.0, 0.0, 0.0, 0.0], t: [0.0; 3] };
        timestamps
            .iter()
            .map(|&t| Raw {
                timestamp_ns: t,
                track: EGO_TRACK_ID.into(),
                category: "EGO_VEHICLE".into(),
                pose: identity,
                size: EGO_SIZE,
            })
            .collect()
    };
    let mut boxes = Vec::with_capacity(raw.len() + ego_rows.len());
    for r in raw.iter().chain(&ego_rows) {
        let Some(ego) = ego_poses.get(&r.timestamp_ns) else {
            problems.report(
                format!("track {} at {}", r.track, r.timestamp_ns),
                "no ego pose at this timestamp in city_SE3_egovehicle.feather",
            );
            continue;
        };
        let city = ego.compose(&r.pose);
        if !valid_coordinate(city.t[0]) || !valid_coordinate(city.t[1]) {
            problems.report(
                format!("track {} at {}", r.track, r.timestamp_ns),
                "pose out of range after the ego transform",
            );
            continue;
        }
        boxes.push(CityBox {
            timestamp_ns: r.timestamp_ns,
            track_id: &r.track,
            category: &r.category,
            x: city.t[0],
            y: city.t[1],
            yaw: city.yaw(),
            size: r.size,
        });
    }
    let scene = build_scene(boxes, scene_id.to_string(), map_id, "av2_sensor_feather", annotations_file, &mut problems)
        .map_err(|m| Problems::file_error(annotations_file, m))?;
    Ok((scene, problems.errors))
}
