//! Foxglove messages: contact-pressure surfaces and sensor maps as JSON
//! messages that the Foxglove app shows in its 3D panel.
//!
//! Two well-known Foxglove schemas are used, JSON-encoded on MCAP channels
//! with `jsonschema` schemas named as Foxglove names them (the app picks its
//! renderer by schema name):
//! - `foxglove.SceneUpdate` on [`SCENE_TOPIC`]: one entity per surface, a
//!   `TriangleListPrimitive` with a colour per vertex from the same colour
//!   map as the PNG figures ([`crate::report::figures::pressure_color`]);
//! - `foxglove.Grid` on [`GRID_TOPIC`]: a sensor map, one `float32` field
//!   named `pressure` per cell, base64 in `data`.
//!
//! The channel schemas are Foxglove's published JSON schemas themselves
//! (`assets/foxglove/SceneUpdate.json`, `Grid.json`, MIT, embedded in the
//! binary). Times are zero and lengths are whatever the caller passes
//! (Foxglove expects metres).

use crate::report::figures::{Rgb, pressure_color};
use serde_json::{Value, json};
use std::collections::BTreeMap;
use std::io::{Seek, Write};

/// Channel for pressure-coloured surfaces (`foxglove.SceneUpdate`).
pub const SCENE_TOPIC: &str = "/pressure/scene";
/// Channel for sensor pressure maps (`foxglove.Grid`).
pub const GRID_TOPIC: &str = "/sensor/grid";
/// Schema name Foxglove recognises for scene updates.
pub const SCENE_UPDATE_NAME: &str = "foxglove.SceneUpdate";
/// Schema name Foxglove recognises for grids.
pub const GRID_NAME: &str = "foxglove.Grid";
/// `foxglove.NumericType` FLOAT32, the type of the grid's pressure field.
pub const FLOAT32: u8 = 7;

/// JSON schema of `foxglove.SceneUpdate`: Foxglove's published schema
/// (`assets/foxglove/`, MIT).
pub const SCENE_UPDATE_SCHEMA: &str = include_str!("../../assets/foxglove/SceneUpdate.json");

/// JSON schema of `foxglove.Grid`: Foxglove's published schema
/// (`assets/foxglove/`, MIT).
pub const GRID_SCHEMA: &str = include_str!("../../assets/foxglove/Grid.json");

/// Standard base64 (RFC 4648, with `=` padding), as Foxglove's JSON
/// encoding expects for byte fields.
pub fn base64_encode(bytes: &[u8]) -> String {
    const ABC: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = [
            chunk[0],
            chunk.get(1).copied().unwrap_or(0),
            chunk.get(2).copied().unwrap_or(0),
        ];
        let n = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
        for k in 0..4 {
            if k <= chunk.len() {
                out.push(ABC[(n >> (18 - 6 * k)) as usize & 63] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

fn zero_time() -> Value {
    json!({"sec": 0, "nsec": 0})
}

fn identity_pose(position: [f64; 3]) -> Value {
    json!({
        "position": {"x": position[0], "y": position[1], "z": position[2]},
        "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}
    })
}

/// A Foxglove colour (components 0..1, rounded to 4 decimals) from sRGB.
fn color(c: Rgb) -> Value {
    let f = |k: u8| (f64::from(k) / 255.0 * 1e4).round() / 1e4;
    json!({"r": f(c[0]), "g": f(c[1]), "b": f(c[2]), "a": 1.0})
}

/// One `foxglove.SceneEntity`: a surface as a triangle list, each vertex
/// coloured by its pressure on a 0..`vmax` scale (grey where no contact).
///
/// `values` holds one value per vertex (missing ones count as no contact);
/// triangles with an index outside `vertices` are left out. The vertex
/// coordinates go out as given (Foxglove expects metres).
pub fn scene_entity(
    entity_id: &str,
    frame_id: &str,
    vertices: &[[f64; 3]],
    triangles: &[[usize; 3]],
    values: &[f64],
    vmax: f64,
) -> Value {
    let points: Vec<Value> = vertices
        .iter()
        .map(|p| json!({"x": p[0], "y": p[1], "z": p[2]}))
        .collect();
    let colors: Vec<Value> = (0..vertices.len())
        .map(|i| {
            color(pressure_color(
                values.get(i).copied().unwrap_or(f64::NAN),
                vmax,
            ))
        })
        .collect();
    let indices: Vec<usize> = triangles
        .iter()
        .filter(|t| t.iter().all(|&i| i < vertices.len()))
        .flatten()
        .copied()
        .collect();
    let peak = values
        .iter()
        .copied()
        .filter(|v| v.is_finite())
        .fold(f64::NEG_INFINITY, f64::max);
    let mut metadata = vec![json!({"key": "vmax", "value": vmax.to_string()})];
    if peak.is_finite() {
        metadata.push(json!({"key": "peak", "value": peak.to_string()}));
    }
    json!({
        "timestamp": zero_time(),
        "frame_id": frame_id,
        "id": entity_id,
        "lifetime": zero_time(),
        "frame_locked": false,
        "metadata": metadata,
        "arrows": [], "cubes": [], "spheres": [], "cylinders": [], "lines": [],
        "triangles": [{
            "pose": identity_pose([0.0; 3]),
            "points": points,
            "color": color(crate::report::figures::NO_CONTACT),
            "colors": colors,
            "indices": indices,
        }],
        "texts": [], "models": []
    })
}

/// A `foxglove.SceneUpdate` holding the given entities (from
/// [`scene_entity`]), one per surface, and no deletions.
pub fn scene_update_of(entities: Vec<Value>) -> Value {
    json!({"deletions": [], "entities": entities})
}

/// A `foxglove.SceneUpdate` with one pressure-coloured surface (see
/// [`scene_entity`] for the arguments).
pub fn scene_update(
    entity_id: &str,
    frame_id: &str,
    vertices: &[[f64; 3]],
    triangles: &[[usize; 3]],
    values: &[f64],
    vmax: f64,
) -> Value {
    scene_update_of(vec![scene_entity(
        entity_id, frame_id, vertices, triangles, values, vmax,
    )])
}

/// A `foxglove.Grid` for a sensor map: `rows × cols` square cells of side
/// `pitch_m`, corner at `origin`, one little-endian `float32` "pressure"
/// field per cell. `values` is row-major with row 0 at `origin` and rows
/// along +y (as in [`crate::report::figures::grid_panel`]); missing values
/// are NaN, extra ones are ignored.
pub fn grid(
    frame_id: &str,
    rows: usize,
    cols: usize,
    pitch_m: f64,
    origin: [f64; 3],
    values: &[f64],
) -> Value {
    grid_rotated(frame_id, rows, cols, pitch_m, origin, 0.0, values)
}

/// [`grid`] turned by `yaw` (rad) about the frame's +z axis at `origin`:
/// the grid's columns run along `(cos yaw, sin yaw, 0)`, its rows along
/// `(−sin yaw, cos yaw, 0)` (the pose's orientation is that rotation).
pub fn grid_rotated(
    frame_id: &str,
    rows: usize,
    cols: usize,
    pitch_m: f64,
    origin: [f64; 3],
    yaw: f64,
    values: &[f64],
) -> Value {
    let n = rows.saturating_mul(cols);
    let mut data = Vec::with_capacity(n * 4);
    for i in 0..n {
        let v = values.get(i).copied().unwrap_or(f64::NAN) as f32;
        data.extend_from_slice(&v.to_le_bytes());
    }
    json!({
        "timestamp": zero_time(),
        "frame_id": frame_id,
        "pose": {
            "position": {"x": origin[0], "y": origin[1], "z": origin[2]},
            "orientation": {"x": 0.0, "y": 0.0, "z": (0.5 * yaw).sin(), "w": (0.5 * yaw).cos()}
        },
        "column_count": cols,
        "cell_size": {"x": pitch_m, "y": pitch_m},
        "row_stride": cols * 4,
        "cell_stride": 4,
        "fields": [{"name": "pressure", "offset": 0, "type": FLOAT32}],
        "data": base64_encode(&data),
    })
}

/// A `foxglove.Grid` of a knee's simulated pressure film (`map`, SI): cells
/// of the sensel pitch, values in Pa (below-threshold sensels are 0), the
/// grid's corner and rotation in the plateau plane `z = 0` of `frame_id`
/// (the tibia frame, metres). Row 0 is the map's row 0, as in the sensor
/// model ([`crate::measure::sensor::SensorSpec`]).
pub fn sensor_grid(frame_id: &str, map: &crate::measure::sensor::SensorMap) -> Value {
    grid_rotated(
        frame_id,
        map.rows,
        map.cols,
        map.pitch,
        [map.origin[0], map.origin[1], 0.0],
        map.rotation,
        &map.values,
    )
}

/// Channel ids of the two Foxglove channels in one MCAP writer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FoxgloveChannels {
    /// [`SCENE_TOPIC`], schema `foxglove.SceneUpdate`.
    pub scene: u16,
    /// [`GRID_TOPIC`], schema `foxglove.Grid`.
    pub grid: u16,
}

/// Register the two schemas (`jsonschema` encoding) and their JSON channels
/// on an MCAP writer, as [`super::write_mcap`] does for its own topics, and
/// return the channel ids to write messages to.
pub fn register_channels<W: Write + Seek>(
    w: &mut mcap::Writer<W>,
) -> Result<FoxgloveChannels, mcap::McapError> {
    let scene_schema = w.add_schema(
        SCENE_UPDATE_NAME,
        "jsonschema",
        SCENE_UPDATE_SCHEMA.as_bytes(),
    )?;
    let scene = w.add_channel(scene_schema, SCENE_TOPIC, "json", &BTreeMap::new())?;
    let grid_schema = w.add_schema(GRID_NAME, "jsonschema", GRID_SCHEMA.as_bytes())?;
    let grid = w.add_channel(grid_schema, GRID_TOPIC, "json", &BTreeMap::new())?;
    Ok(FoxgloveChannels { scene, grid })
}

/// The schema for a Foxglove topic, parsed, for [`super::write_mcap`]'s
/// per-topic registration; `None` for other topics.
pub(crate) fn schema_for_topic(topic: &str) -> Option<Value> {
    let text = match topic {
        SCENE_TOPIC => SCENE_UPDATE_SCHEMA,
        GRID_TOPIC => GRID_SCHEMA,
        _ => return None,
    };
    serde_json::from_str(text).ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A small structural JSON-schema check: `type`, `properties`,
    /// `required`, `items`, `oneOf` of `const`s, `minimum`/`maximum`.
    fn validate(schema: &Value, v: &Value, at: &str) -> Result<(), String> {
        if let Some(t) = schema.get("type").and_then(Value::as_str) {
            let ok = match t {
                "object" => v.is_object(),
                "array" => v.is_array(),
                "string" => v.is_string(),
                "boolean" => v.is_boolean(),
                "integer" => v.is_u64() || v.is_i64(),
                "number" => v.is_number(),
                _ => true,
            };
            if !ok {
                return Err(format!("{at}: expected {t}, got {v}"));
            }
        }
        if let Some(min) = schema.get("minimum").and_then(Value::as_f64)
            && v.as_f64().is_some_and(|x| x < min)
        {
            return Err(format!("{at}: below minimum"));
        }
        if let Some(max) = schema.get("maximum").and_then(Value::as_f64)
            && v.as_f64().is_some_and(|x| x > max)
        {
            return Err(format!("{at}: above maximum"));
        }
        if let Some(alts) = schema.get("oneOf").and_then(Value::as_array)
            && !alts.iter().any(|a| a.get("const") == Some(v))
        {
            return Err(format!("{at}: {v} is none of oneOf"));
        }
        for r in schema
            .get("required")
            .and_then(Value::as_array)
            .into_iter()
            .flatten()
        {
            let key = r.as_str().unwrap();
            if v.get(key).is_none() {
                return Err(format!("{at}: missing required {key}"));
            }
        }
        if let Some(props) = schema.get("properties").and_then(Value::as_object) {
            for (k, s) in props {
                if let Some(x) = v.get(k) {
                    validate(s, x, &format!("{at}.{k}"))?;
                }
            }
        }
        if let (Some(items), Some(arr)) = (schema.get("items"), v.as_array()) {
            for (i, x) in arr.iter().enumerate() {
                validate(items, x, &format!("{at}[{i}]"))?;
            }
        }
        Ok(())
    }

    fn tetra() -> (Vec<[f64; 3]>, Vec<[usize; 3]>) {
        (
            vec![
                [0.0, 0.0, 0.0],
                [0.01, 0.0, 0.0],
                [0.0, 0.01, 0.0],
                [0.0, 0.0, 0.01],
            ],
            vec![[0, 1, 2], [0, 1, 3], [0, 2, 3], [1, 2, 3], [0, 1, 9]],
        )
    }

    #[test]
    fn base64_vectors() {
        assert_eq!(base64_encode(b""), "");
        assert_eq!(base64_encode(b"f"), "Zg==");
        assert_eq!(base64_encode(b"fo"), "Zm8=");
        assert_eq!(base64_encode(b"foo"), "Zm9v");
        assert_eq!(base64_encode(b"foobar"), "Zm9vYmFy");
        assert_eq!(base64_encode(&[0xff, 0xfe, 0x00]), "//4A");
    }

    #[test]
    fn schemas_parse_with_foxglove_titles() {
        let s: Value = serde_json::from_str(SCENE_UPDATE_SCHEMA).unwrap();
        assert_eq!(s["title"], SCENE_UPDATE_NAME);
        let tri = &s["properties"]["entities"]["items"]["properties"]["triangles"]["items"];
        assert_eq!(tri["title"], "foxglove.TriangleListPrimitive");
        let g: Value = serde_json::from_str(GRID_SCHEMA).unwrap();
        assert_eq!(g["title"], GRID_NAME);
        assert_eq!(g["properties"]["data"]["contentEncoding"], "base64");
        assert_eq!(g["required"].as_array().unwrap().len(), 9);
    }

    #[test]
    fn scene_update_validates() {
        let (v, t) = tetra();
        let msg = scene_update("cup", "pelvis", &v, &t, &[0.0, 2e6, 4e6], 4e6);
        let schema: Value = serde_json::from_str(SCENE_UPDATE_SCHEMA).unwrap();
        validate(&schema, &msg, "$").unwrap();
        let e = &msg["entities"][0];
        assert_eq!(e["id"], "cup");
        assert_eq!(e["frame_id"], "pelvis");
        let tri = &e["triangles"][0];
        let idx = tri["indices"].as_array().unwrap();
        assert_eq!(idx.len() % 3, 0);
        assert_eq!(idx.len(), 12, "the triangle with index 9 is dropped");
        assert!(idx.iter().all(|i| i.as_u64().unwrap() < 4));
        assert_eq!(tri["points"].as_array().unwrap().len(), 4);
        assert_eq!(tri["colors"].as_array().unwrap().len(), 4);
        // Vertex 0 (zero) and 3 (missing) are grey; vertex 2 is the top colour.
        assert_eq!(tri["colors"][0], tri["color"]);
        assert_eq!(tri["colors"][3], tri["color"]);
        assert_eq!(
            tri["colors"][2],
            color(crate::report::figures::viridis(1.0))
        );
        // Empty surface still validates.
        let empty = scene_update("e", "f", &[], &[], &[], 1.0);
        validate(&schema, &empty, "$").unwrap();
    }

    #[test]
    fn grid_validates_and_packs_f32() {
        let vals = [0.0, 1.5, 2.5, -1.0, 1e6, 3.25];
        let msg = grid("tibia", 2, 3, 0.0013, [0.1, 0.2, 0.0], &vals);
        let schema: Value = serde_json::from_str(GRID_SCHEMA).unwrap();
        validate(&schema, &msg, "$").unwrap();
        assert_eq!(msg["column_count"], 3);
        assert_eq!(msg["row_stride"], 12);
        assert_eq!(msg["cell_stride"], 4);
        assert_eq!(msg["fields"][0]["type"], 7);
        let data = msg["data"].as_str().unwrap();
        assert_eq!(data.len(), (2 * 3 * 4usize).div_ceil(3) * 4);
        let mut bytes = Vec::new();
        for v in vals {
            bytes.extend_from_slice(&(v as f32).to_le_bytes());
        }
        assert_eq!(data, base64_encode(&bytes));
        assert_eq!(bytes.len(), 2 * 3 * 4);
        // Short input is padded with NaN to rows × cols cells.
        let short = grid("t", 2, 2, 0.001, [0.0; 3], &[1.0]);
        assert_eq!(
            short["data"].as_str().unwrap().len(),
            16usize.div_ceil(3) * 4
        );
    }

    #[test]
    fn sensor_grid_of_a_knee_map_validates_and_is_posed() {
        use crate::measure::sensor::{PressureField, SensorSpec, sense};
        let field = PressureField::from_quads(
            vec![[-0.01, -0.01], [0.01, -0.01], [0.01, 0.01], [-0.01, 0.01]],
            vec![2e6, 1e6, 2e6, 0.0],
            &[[0, 1, 2, 3]],
        )
        .unwrap();
        let mut spec = SensorSpec::centred(8, 12, 1.27e-3, [0.0, 0.0], 0.3);
        spec.threshold = 0.1e6;
        let map = sense(&spec, &field).unwrap();
        let msg = sensor_grid("tibia", &map);
        let schema: Value = serde_json::from_str(GRID_SCHEMA).unwrap();
        validate(&schema, &msg, "$").unwrap();
        assert_eq!(msg["frame_id"], "tibia");
        assert_eq!(msg["column_count"], 12);
        assert_eq!(msg["row_stride"], 48);
        assert_eq!(msg["cell_size"]["x"], 1.27e-3);
        assert_eq!(msg["pose"]["position"]["x"], map.origin[0]);
        assert_eq!(msg["pose"]["position"]["y"], map.origin[1]);
        assert_eq!(msg["pose"]["position"]["z"], 0.0);
        // a yaw of 0.3 rad about +z, unit quaternion
        let q = &msg["pose"]["orientation"];
        let (z, w) = (q["z"].as_f64().unwrap(), q["w"].as_f64().unwrap());
        assert!((2.0 * z.atan2(w) - 0.3).abs() < 1e-12);
        assert_eq!((q["x"].as_f64(), q["y"].as_f64()), (Some(0.0), Some(0.0)));
        // the data are the map's values in Pa, as f32, row-major
        let mut bytes = Vec::new();
        for v in &map.values {
            bytes.extend_from_slice(&(*v as f32).to_le_bytes());
        }
        assert_eq!(msg["data"].as_str().unwrap(), base64_encode(&bytes));
        assert!(map.values.iter().any(|&v| v > 1e6));
        // an unrotated map keeps the identity orientation of `grid`
        let flat = grid("tibia", 1, 1, 1e-3, [0.0; 3], &[1.0]);
        assert_eq!(flat["pose"]["orientation"]["w"], 1.0);
        assert_eq!(flat["pose"]["orientation"]["z"], 0.0);
    }

    #[test]
    fn channels_register_and_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("fox.mcap");
        let (v, t) = tetra();
        {
            let file = std::fs::File::create(&path).unwrap();
            let mut w = mcap::Writer::new(std::io::BufWriter::new(file)).unwrap();
            let ch = register_channels(&mut w).unwrap();
            assert_ne!(ch.scene, ch.grid);
            for (id, body) in [
                (
                    ch.scene,
                    scene_update("cup", "pelvis", &v, &t, &[1.0; 4], 2.0),
                ),
                (ch.grid, grid("tibia", 1, 2, 0.001, [0.0; 3], &[1.0, 2.0])),
            ] {
                let data = serde_json::to_vec(&body).unwrap();
                w.write_to_known_channel(
                    &mcap::records::MessageHeader {
                        channel_id: id,
                        sequence: 0,
                        log_time: 0,
                        publish_time: 0,
                    },
                    &data,
                )
                .unwrap();
            }
            w.finish().unwrap();
        }
        let bytes = std::fs::read(&path).unwrap();
        let mut seen = Vec::new();
        for m in mcap::MessageStream::new(&bytes).unwrap() {
            let m = m.unwrap();
            let schema = m.channel.schema.as_ref().unwrap();
            assert_eq!(schema.encoding, "jsonschema");
            assert_eq!(m.channel.message_encoding, "json");
            seen.push((m.channel.topic.clone(), schema.name.clone()));
        }
        assert_eq!(
            seen,
            vec![
                (SCENE_TOPIC.to_string(), SCENE_UPDATE_NAME.to_string()),
                (GRID_TOPIC.to_string(), GRID_NAME.to_string()),
            ]
        );
    }

    #[test]
    fn write_mcap_names_foxglove_schemas() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("r.mcap");
        let msgs = vec![
            (
                GRID_TOPIC.to_string(),
                grid("t", 1, 1, 0.001, [0.0; 3], &[1.0]),
            ),
            ("/metrics".to_string(), json!({"case": "a", "metrics": {}})),
        ];
        super::super::write_mcap(&path, &msgs).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let names: Vec<String> = mcap::MessageStream::new(&bytes)
            .unwrap()
            .map(|m| m.unwrap().channel.schema.as_ref().unwrap().name.clone())
            .collect();
        assert_eq!(
            names,
            vec![GRID_NAME.to_string(), "arthro.Metrics".to_string()]
        );
    }
}
