//! Hand-written JSON Schemas (draft 2020-12) of every channel, stored in
//! the MCAP Schema records (`encoding = "jsonschema"`) so that a peer tool
//! can decode and validate messages without agvtool.
//!
//! Invariant (checked by the tests below): every key serde writes for a
//! record appears in its schema with a matching JSON type.

use serde_json::{Value, json};

use crate::records::Topic;

fn num() -> Value {
    json!({"type": "number"})
}
fn uint() -> Value {
    json!({"type": "integer", "minimum": 0})
}
fn boolean() -> Value {
    json!({"type": "boolean"})
}
fn string() -> Value {
    json!({"type": "string"})
}
fn enum_of(values: &[&str]) -> Value {
    json!({"type": "string", "enum": values})
}

/// An object whose listed properties are all required.
fn obj(props: &[(&str, Value)]) -> Value {
    let required: Vec<&str> = props.iter().map(|(k, _)| *k).collect();
    let properties: serde_json::Map<String, Value> =
        props.iter().map(|(k, v)| ((*k).to_string(), v.clone())).collect();
    json!({"type": "object", "properties": properties, "required": required})
}

/// One variant of an internally tagged enum (`tag` holds `name`).
fn variant(tag: &str, name: &str, props: &[(&str, Value)]) -> Value {
    let mut all = vec![(tag, json!({"const": name}))];
    all.extend(props.iter().cloned());
    obj(&all)
}

fn pose() -> Value {
    obj(&[("x_m", num()), ("y_m", num()), ("heading_rad", num())])
}

fn wheels() -> Value {
    obj(&[("left_steps_per_s", num()), ("right_steps_per_s", num())])
}

fn direction() -> Value {
    enum_of(&["forward", "reverse"])
}

fn command() -> Value {
    json!({"oneOf": [
        variant("kind", "wall_follow", &[("direction", direction()), ("side", enum_of(&["left", "right"])),
            ("speed_m_s", num()), ("end_x_m", num()), ("end_y_m", num()), ("y_lw_m", num())]),
        variant("kind", "line_follow", &[("direction", direction()), ("speed_m_s", num()),
            ("heading_rad", num()), ("end_x_m", num()), ("end_y_m", num())]),
        variant("kind", "curve_follow", &[("direction", direction()), ("speed_m_s", num()),
            ("radius_m", num()), ("angle_rad", num()), ("end_x_m", num()), ("end_y_m", num())]),
        variant("kind", "stop", &[("wait_s", num())]),
    ]})
}

fn vehicle_config() -> Value {
    let geometry = obj(&[
        ("counts_per_rev", uint()),
        ("metres_per_count", num()),
        ("wheelbase_m", num()),
        ("rear_sensor_offset_m", num()),
        ("front_sensor_offset_m", num()),
        ("width_m", num()),
        ("counter_bits", uint()),
    ]);
    let drive = obj(&[
        ("steps_per_rev", uint()),
        ("gear_motor_teeth", uint()),
        ("gear_wheel_teeth", uint()),
        ("step_clock_hz", num()),
        ("max_divisor", uint()),
        ("max_speed_m_s", num()),
    ]);
    let timing = obj(&[
        ("control_interval_s", num()),
        ("sonar_interval_s", num()),
        ("sonar_timer_hz", num()),
    ]);
    let bands = obj(&[
        ("alpha", num()),
        ("beta", num()),
        ("rule", enum_of(&["thesis", "sound"])),
        ("lost_half_width_m", num()),
    ]);
    let gains = json!({"oneOf": [
        variant("mode", "fixed", &[("k_p", num()), ("k_pd", num())]),
        variant("mode", "velocity_dependent", &[("k_p_times_speed", num()), ("k_pd_ratio", num()),
            ("min_speed_m_s", num())]),
    ]});
    let limiter = json!({"oneOf": [
        variant("mode", "none", &[]),
        variant("mode", "max_delta_wheel_speed", &[("max_delta_steps_per_s", num())]),
        variant("mode", "max_delta_curvature", &[("max_delta_per_m", num())]),
        variant("mode", "linear", &[("k_l", num())]),
    ]});
    let control = obj(&[
        ("gains", gains),
        ("limiter", limiter),
        ("use_segment_curvature", boolean()),
        ("abort_y_m", num()),
        ("abort_heading_rad", num()),
    ]);
    let speed = obj(&[
        ("ramp_m_s2", num()),
        ("min_decel_m_s2", num()),
        ("max_decel_m_s2", num()),
        ("obstacle_stop_m", num()),
    ]);
    let sonar = obj(&[
        ("temperature_c", num()),
        ("filter_alpha", num()),
        ("spike_threshold_m", num()),
        ("min_range_m", num()),
        ("max_residual_m", num()),
    ]);
    let correction = obj(&[
        ("enabled", boolean()),
        ("max_offset_iterations", uint()),
        ("offset_convergence_rad", num()),
        ("max_correction_m", num()),
    ]);
    obj(&[
        ("geometry", geometry),
        ("drive", drive),
        ("timing", timing),
        ("bands", bands),
        ("control", control),
        ("speed", speed),
        ("sonar", sonar),
        ("correction", correction),
    ])
}

fn step_state() -> Value {
    let status = json!({"oneOf": [
        variant("kind", "running", &[]),
        variant("kind", "stopped", &[]),
        variant("kind", "finished", &[]),
        variant("kind", "aborted", &[("reason", string())]),
        variant("kind", "lost", &[("reason", string())]),
    ]});
    let bands = obj(&[
        ("x_lo_m", num()),
        ("x_hi_m", num()),
        ("y_lo_m", num()),
        ("y_hi_m", num()),
        ("heading_lo_rad", num()),
        ("heading_hi_rad", num()),
    ]);
    let curvature = obj(&[
        ("segment_per_m", num()),
        ("local_position_per_m", num()),
        ("demand_per_m", num()),
        ("applied_per_m", num()),
    ]);
    obj(&[
        ("stamp_ns", uint()),
        ("frame", uint()),
        ("status", status),
        ("command_index", uint()),
        ("pose", pose()),
        ("bands", bands),
        ("local", pose()),
        ("remaining_m", num()),
        ("demand_speed_m_s", num()),
        ("base_speed_m_s", num()),
        ("k_p", num()),
        ("k_pd", num()),
        ("curvature", curvature),
        ("wheels", wheels()),
        ("obstacle", boolean()),
    ])
}

/// The schema of a channel as a JSON value.
pub(crate) fn schema_value(topic: Topic) -> Value {
    let body = match topic {
        Topic::Vehicle => obj(&[("format_version", uint()), ("config", vehicle_config())]),
        Topic::Commands => obj(&[
            ("lines", json!({"type": "array", "items": string()})),
            ("commands", json!({"type": "array", "items": command()})),
        ]),
        Topic::Boards => {
            let board = obj(&[
                ("name", string()),
                ("start_x_m", num()),
                ("start_y_m", num()),
                ("heading_rad", num()),
                ("length_m", num()),
                ("notch_centres_m", json!({"type": "array", "items": num()})),
                ("notch_length_m", num()),
                ("notch_depth_m", num()),
            ]);
            obj(&[("boards", json!({"type": "array", "items": board}))])
        }
        Topic::Encoders => {
            obj(&[("stamp_ns", uint()), ("left_counter", uint()), ("right_counter", uint())])
        }
        Topic::Sonar => obj(&[
            ("stamp_ns", uint()),
            (
                "sensor",
                enum_of(&["rear_left", "front_left", "rear_right", "front_right", "obstacle"]),
            ),
            ("tof_ticks", json!({"type": ["integer", "null"], "minimum": 0})),
        ]),
        Topic::Wheels => obj(&[("stamp_ns", uint()), ("wheels", wheels())]),
        Topic::State => step_state(),
        Topic::Truth => {
            let mut v = obj(&[("stamp_ns", uint()), ("pose", pose())]);
            if let Some(props) = v.get_mut("properties").and_then(Value::as_object_mut) {
                props.insert("left_wheel_distance_m".into(), num());
                props.insert("right_wheel_distance_m".into(), num());
            }
            v
        }
    };
    let mut schema = json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": topic.schema_name(),
    });
    if let (Some(s), Value::Object(b)) = (schema.as_object_mut(), body) {
        s.extend(b);
    }
    schema
}

/// The schema of a channel as the bytes stored in the MCAP Schema record.
pub(crate) fn schema_bytes(topic: Topic) -> Vec<u8> {
    serde_json::to_vec(&schema_value(topic)).unwrap_or_default()
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// Minimal structural check of `value` against the subset of JSON
    /// Schema used above (type, enum, const, properties, required, items,
    /// oneOf). Returns the first mismatch.
    pub(crate) fn check(schema: &Value, value: &Value, at: &str) -> Result<(), String> {
        if let Some(variants) = schema.get("oneOf").and_then(Value::as_array) {
            let matching = variants.iter().filter(|s| check(s, value, at).is_ok()).count();
            return if matching == 1 {
                Ok(())
            } else {
                Err(format!("{at}: {matching} oneOf branches match {value}"))
            };
        }
        if let Some(c) = schema.get("const")
            && c != value
        {
            return Err(format!("{at}: expected const {c}, got {value}"));
        }
        if let Some(allowed) = schema.get("enum").and_then(Value::as_array)
            && !allowed.contains(value)
        {
            return Err(format!("{at}: {value} not in enum"));
        }
        if let Some(ty) = schema.get("type") {
            let types: Vec<&str> = match ty {
                Value::String(s) => vec![s.as_str()],
                Value::Array(a) => a.iter().filter_map(Value::as_str).collect(),
                _ => vec![],
            };
            let ok = types.iter().any(|t| match *t {
                "number" => value.is_number(),
                "integer" => value.is_u64() || value.is_i64(),
                "boolean" => value.is_boolean(),
                "string" => value.is_string(),
                "null" => value.is_null(),
                "array" => value.is_array(),
                "object" => value.is_object(),
                _ => false,
            });
            if !ok {
                return Err(format!("{at}: {value} is not of type {ty}"));
            }
        }
        if let Some(obj) = value.as_object() {
            let props = schema.get("properties").and_then(Value::as_object);
            for (k, v) in obj {
                let Some(sub) = props.and_then(|p| p.get(k)) else {
                    return Err(format!("{at}: key {k} not in schema"));
                };
                check(sub, v, &format!("{at}.{k}"))?;
            }
            for r in schema.get("required").and_then(Value::as_array).into_iter().flatten() {
                if let Some(r) = r.as_str()
                    && !obj.contains_key(r)
                {
                    return Err(format!("{at}: required key {r} missing"));
                }
            }
        }
        if let (Some(items), Some(arr)) = (schema.get("items"), value.as_array()) {
            for (i, v) in arr.iter().enumerate() {
                check(items, v, &format!("{at}[{i}]"))?;
            }
        }
        Ok(())
    }

    #[test]
    fn schemas_are_valid_json_with_titles() {
        for t in Topic::ALL {
            let v: Value = serde_json::from_slice(&schema_bytes(t)).unwrap();
            assert_eq!(v["title"], t.schema_name());
            assert_eq!(v["type"], "object");
        }
    }

    #[test]
    fn checker_rejects_unknown_keys_and_wrong_types() {
        let s = schema_value(Topic::Encoders);
        let good = json!({"stamp_ns": 1, "left_counter": 2, "right_counter": 3});
        assert!(check(&s, &good, "$").is_ok());
        let extra = json!({"stamp_ns": 1, "left_counter": 2, "right_counter": 3, "x": 1});
        assert!(check(&s, &extra, "$").is_err());
        let wrong = json!({"stamp_ns": 1.5, "left_counter": 2, "right_counter": 3});
        assert!(check(&s, &wrong, "$").is_err());
        let missing = json!({"stamp_ns": 1, "left_counter": 2});
        assert!(check(&s, &missing, "$").is_err());
    }

    fn conforms(record: &crate::LogRecord) {
        let value: Value = serde_json::from_slice(&record.to_json().unwrap()).unwrap();
        let schema = schema_value(record.topic());
        if let Err(e) = check(&schema, &value, "$") {
            panic!("{}: {e}", record.topic().name());
        }
    }

    #[test]
    fn every_record_shape_conforms_to_its_schema() {
        use crate::{CommandQueue, LogRecord, StampedWheels, TruthSample};
        use agv_types::config::{CurvatureLimiter, GainSchedule};
        use agv_types::state::{Status, StepState};
        use agv_types::*;

        let mut config = VehicleConfig::default();
        conforms(&LogRecord::vehicle(config.clone()));
        for (gains, limiter) in [
            (GainSchedule::Fixed { k_p: 4.0, k_pd: 1.0 }, CurvatureLimiter::Linear { k_l: 0.2 }),
            (
                GainSchedule::Fixed { k_p: 4.0, k_pd: 1.0 },
                CurvatureLimiter::MaxDeltaWheelSpeed { max_delta_steps_per_s: 10.0 },
            ),
            (
                GainSchedule::Fixed { k_p: 4.0, k_pd: 1.0 },
                CurvatureLimiter::MaxDeltaCurvature { max_delta_per_m: 0.1 },
            ),
        ] {
            config.control.gains = gains;
            config.control.limiter = limiter;
            conforms(&LogRecord::vehicle(config.clone()));
        }
        let d = Direction::Reverse;
        conforms(&LogRecord::Commands(CommandQueue {
            lines: vec!["ST,0".into()],
            commands: vec![
                Command::WallFollow {
                    direction: d,
                    side: Side::Left,
                    speed_m_s: 0.2,
                    end_x_m: 2.0,
                    end_y_m: 0.0,
                    y_lw_m: 1.0,
                },
                Command::LineFollow {
                    direction: d,
                    speed_m_s: 0.2,
                    heading_rad: 1.0,
                    end_x_m: 3.0,
                    end_y_m: 3.0,
                    offset_m: None,
                },
                Command::CurveFollow {
                    direction: d,
                    speed_m_s: 0.1,
                    radius_m: -1.0,
                    angle_rad: 1.5,
                    end_xy_m: Some((3.0, 1.0)),
                },
                Command::Stop { wait_s: 2.0 },
            ],
        }));
        conforms(&LogRecord::Boards(BoardMap {
            boards: vec![Board {
                name: "b".into(),
                start_x_m: 0.0,
                start_y_m: 1.0,
                heading_rad: 0.0,
                length_m: 3.0,
                notch_centres_m: vec![1.0, 2.0],
                notch_length_m: 0.1,
                notch_depth_m: 0.04,
            }],
        }));
        conforms(&LogRecord::Encoders(EncoderSample {
            stamp_ns: 5,
            left_counter: 1,
            right_counter: 65535,
        }));
        for (sensor, tof_ticks) in [(SensorId::Obstacle, None), (SensorId::RearLeft, Some(1234))] {
            conforms(&LogRecord::Sonar(SonarEcho { stamp_ns: 9, sensor, tof_ticks }));
        }
        conforms(&LogRecord::Wheels(StampedWheels::default()));
        for status in [
            Status::Running,
            Status::Stopped,
            Status::Finished,
            Status::Aborted { reason: "y".into() },
            Status::Lost { reason: "x".into() },
        ] {
            conforms(&LogRecord::State(StepState { status, ..StepState::default() }));
        }
        conforms(&LogRecord::Truth(TruthSample::default()));
        conforms(&LogRecord::Truth(TruthSample {
            left_wheel_distance_m: Some(1.0),
            right_wheel_distance_m: Some(1.1),
            ..TruthSample::default()
        }));
    }
}
