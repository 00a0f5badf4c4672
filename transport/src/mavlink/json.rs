//! mavlink-server's JSON form of a MAVLink message (BlueOS's Zenoh topics, `crate::blueos`), both
//! ways: `{"header": {"system_id",
//! "component_id", "sequence", "message_id"?}, "message": {"type": "HEARTBEAT", ...}}` — the
//! mavlink crate's serde form of `ardupilotmega::MavMessage` (enums `{"type": "MAV_..."}`,
//! bitmasks `"A | B"`, `char[N]` as strings, a MAVLink field named `type` as `mavtype`), wrapped
//! by mavlink-server (`../shared/mavlink-server/README.md`, "The shape", observed on its
//! topics). A message that does not read is a typed [`JsonFault`] naming the message type and
//! the field, never a panic.

use std::fmt;

use mavlink::dialects::ardupilotmega::MavMessage;
use mavlink::{MavHeader, Message as _};
use serde_json::{Map, Value};

/// Why a JSON message could not be read, by kind (counted per kind).
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum JsonFault {
    /// Not JSON (or not UTF-8).
    NotJson,
    /// JSON, but not an object with a `header` object and a `message` object.
    NoEnvelope,
    /// The header lacks `field` or has it of the wrong type.
    BadHeader {
        /// The header field.
        field: &'static str,
    },
    /// The message has no string `type`.
    NoType,
    /// A message type the ardupilotmega dialect does not have.
    UnknownType {
        /// The `type` given.
        message: String,
    },
    /// A known message without one of its (non-extension) fields.
    MissingField {
        /// The message type.
        message: String,
        /// The field.
        field: String,
    },
    /// `null` where a number belongs: how serde_json (and so mavlink-server) writes a NaN.
    NullNumber {
        /// The message type.
        message: String,
        /// The field.
        field: String,
    },
    /// A field whose value has the wrong type or is out of its range (an unknown enum entry).
    BadField {
        /// The message type.
        message: String,
        /// The field.
        field: String,
    },
    /// A known message that does not read for more than one field at once.
    Unreadable {
        /// The message type.
        message: String,
    },
}

impl fmt::Display for JsonFault {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            JsonFault::NotJson => f.write_str("not JSON"),
            JsonFault::NoEnvelope => {
                f.write_str("JSON without a {\"header\": {..}, \"message\": {..}} envelope")
            }
            JsonFault::BadHeader { field } => write!(f, "a header without a valid `{field}`"),
            JsonFault::NoType => f.write_str("a message without a string `type`"),
            JsonFault::UnknownType { message } => {
                write!(
                    f,
                    "{message}: a message type ArduSub's dialect does not have"
                )
            }
            JsonFault::MissingField { message, field } => {
                write!(f, "{message} without its field `{field}`")
            }
            JsonFault::NullNumber { message, field } => write!(
                f,
                "{message}.{field} is null (a NaN as mavlink-server writes it; the message is dropped)"
            ),
            JsonFault::BadField { message, field } => {
                write!(
                    f,
                    "{message}.{field} has a value of the wrong type or range"
                )
            }
            JsonFault::Unreadable { message } => {
                write!(f, "{message} with several unreadable fields")
            }
        }
    }
}

#[derive(serde::Deserialize)]
struct Incoming {
    header: MavHeader,
    message: MavMessage,
}

#[derive(serde::Serialize)]
struct Outgoing<'a> {
    header: MavHeader,
    message: &'a MavMessage,
}

/// `msg` from `header` as mavlink-server takes it on `mavlink/in`.
pub(crate) fn encode(header: MavHeader, msg: &MavMessage) -> Vec<u8> {
    // Serialising the dialect's own types into a Vec cannot fail (no maps with non-string
    // keys, no I/O); an empty payload would be dropped by the server, never misread.
    serde_json::to_vec(&Outgoing {
        header,
        message: msg,
    })
    .unwrap_or_default()
}

/// One message as mavlink-server publishes it on `mavlink/out`.
pub(crate) fn decode(bytes: &[u8]) -> Result<(MavHeader, MavMessage), JsonFault> {
    let m = serde_json::from_slice::<Incoming>(bytes).map_err(|_| diagnose(bytes))?;
    // What reads must be a message tether could have been sent: a number beyond f32's range
    // reads as ±∞ (serde_json narrows f64 to f32) and writes back as `null`; a string cut at
    // its char[N] in the middle of a UTF-8 character does not write back at all. Both are out
    // of range, like an enum value the dialect lacks.
    let bad = |field: String| JsonFault::BadField {
        message: m.message.message_name().to_owned(),
        field,
    };
    match serde_json::to_value(&m.message) {
        Ok(Value::Object(fields)) => {
            if let Some((field, _)) = fields.iter().find(|(_, v)| v.is_null()) {
                return Err(bad(field.clone()));
            }
        }
        Ok(_) => {}
        Err(_) => return Err(bad(cut_string(bytes).unwrap_or_default())),
    }
    Ok((m.header, m.message))
}

/// The string field of `bytes`' message whose value cannot be written back once read (cut in
/// a UTF-8 character): the one that, emptied, makes the message write.
fn cut_string(bytes: &[u8]) -> Option<String> {
    let v: Value = serde_json::from_slice(bytes).ok()?;
    let message = v.get("message")?.as_object()?;
    message
        .iter()
        .filter(|(k, v)| v.is_string() && *k != "type")
        .find(|(k, _)| {
            let mut fixed = message.clone();
            fixed.insert((*k).clone(), Value::String(String::new()));
            serde_json::from_value::<MavMessage>(Value::Object(fixed))
                .is_ok_and(|m| serde_json::to_value(&m).is_ok())
        })
        .map(|(k, _)| k.clone())
}

/// Why `bytes` did not read: the envelope, the header, the type, then the one field whose
/// replacement by the dialect's default makes the message read (slow, but only for a message
/// that failed).
fn diagnose(bytes: &[u8]) -> JsonFault {
    let Ok(v) = serde_json::from_slice::<Value>(bytes) else {
        return JsonFault::NotJson;
    };
    let (Some(header), Some(message)) = (
        v.get("header").and_then(Value::as_object),
        v.get("message").and_then(Value::as_object),
    ) else {
        return JsonFault::NoEnvelope;
    };
    for (field, max) in [
        ("system_id", u64::from(u32::MAX)),
        ("component_id", 255),
        ("sequence", 255),
    ] {
        if header
            .get(field)
            .and_then(Value::as_u64)
            .is_none_or(|n| n > max)
        {
            return JsonFault::BadHeader { field };
        }
    }
    let Some(name) = message.get("type").and_then(Value::as_str) else {
        return JsonFault::NoType;
    };
    let name = name.to_owned();
    let Some(defaults) = MavMessage::message_id_from_name(&name)
        .and_then(MavMessage::default_message_from_id)
        .and_then(|m| serde_json::to_value(m).ok())
        .and_then(|d| d.as_object().cloned())
    else {
        return JsonFault::UnknownType { message: name };
    };
    let reads = |m: &Map<String, Value>| {
        serde_json::from_value::<MavMessage>(Value::Object(m.clone())).is_ok()
    };
    for (field, value) in message {
        if field == "type" {
            continue;
        }
        let Some(default) = defaults.get(field) else {
            continue;
        };
        let mut fixed = message.clone();
        fixed.insert(field.clone(), default.clone());
        if reads(&fixed) {
            let field = field.clone();
            return if value.is_null() && default.is_number() {
                JsonFault::NullNumber {
                    message: name,
                    field,
                }
            } else {
                JsonFault::BadField {
                    message: name,
                    field,
                }
            };
        }
    }
    for (field, default) in &defaults {
        if message.contains_key(field) {
            continue;
        }
        let mut fixed = message.clone();
        fixed.insert(field.clone(), default.clone());
        if reads(&fixed) {
            return JsonFault::MissingField {
                message: name,
                field: field.clone(),
            };
        }
    }
    JsonFault::Unreadable { message: name }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::ardupilotmega as apm;

    // Verbatim from ../shared/mavlink-server/README.md: what mavlink-server published.
    pub(super) const HEARTBEAT: &str = r#"{"header":{"system_id":1,"component_id":1,"sequence":0,"message_id":0},"message":{"type":"HEARTBEAT","custom_mode":19,"mavtype":{"type":"MAV_TYPE_SUBMARINE"},"autopilot":{"type":"MAV_AUTOPILOT_ARDUPILOTMEGA"},"base_mode":"MAV_MODE_FLAG_SAFETY_ARMED | MAV_MODE_FLAG_CUSTOM_MODE_ENABLED","system_status":{"type":"MAV_STATE_ACTIVE"},"mavlink_version":3}}"#;
    pub(super) const COMMAND_ACK: &str = r#"{"header":{"system_id":1,"component_id":1,"sequence":53,"message_id":77},"message":{"type":"COMMAND_ACK","command":{"type":"MAV_CMD_COMPONENT_ARM_DISARM"},"result":{"type":"MAV_RESULT_ACCEPTED"},"progress":0,"result_param2":0,"target_system":255,"target_component":190}}"#;
    pub(super) const STATUSTEXT: &str = r#"{"header":{"system_id":1,"component_id":1,"sequence":56,"message_id":253},"message":{"type":"STATUSTEXT","severity":{"type":"MAV_SEVERITY_INFO"},"text":"Arming motors","id":0,"chunk_seq":0}}"#;
    pub(super) const ATTITUDE: &str = r#"{"header":{"system_id":1,"component_id":1,"sequence":102,"message_id":30},"message":{"type":"ATTITUDE","time_boot_ms":1801,"roll":-0.000028066039,"pitch":-0.00007939384,"yaw":0.00000095156014,"rollspeed":0.000025029156,"pitchspeed":0.000044178152,"yawspeed":0.00006253037}}"#;
    pub(super) const PARAM_VALUE: &str = r#"{"header":{"system_id":1,"component_id":1,"sequence":7,"message_id":22},"message":{"type":"PARAM_VALUE","param_value":0,"param_count":1358,"param_index":65535,"param_id":"CAM1_TYPE","param_type":{"type":"MAV_PARAM_TYPE_INT8"}}}"#;

    #[test]
    fn what_mavlink_server_published_reads_field_by_field() {
        let (h, m) = decode(HEARTBEAT.as_bytes()).unwrap();
        assert_eq!((h.system_id, h.component_id, h.sequence), (1, 1, 0));
        let MavMessage::HEARTBEAT(hb) = m else {
            panic!("{m:?}")
        };
        assert_eq!(hb.custom_mode, 19);
        assert_eq!(hb.mavtype, apm::MavType::MAV_TYPE_SUBMARINE);
        assert_eq!(
            hb.base_mode,
            apm::MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED
                | apm::MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        );
        let (h, m) = decode(COMMAND_ACK.as_bytes()).unwrap();
        assert_eq!(h.sequence, 53);
        let MavMessage::COMMAND_ACK(a) = m else {
            panic!("{m:?}")
        };
        assert_eq!(a.command, apm::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM);
        assert_eq!(a.result, apm::MavResult::MAV_RESULT_ACCEPTED);
        assert_eq!((a.target_system, a.target_component), (255, 190));
        let (_, m) = decode(STATUSTEXT.as_bytes()).unwrap();
        let MavMessage::STATUSTEXT(s) = m else {
            panic!("{m:?}")
        };
        assert_eq!(s.text.to_str().unwrap(), "Arming motors");
        let (_, m) = decode(ATTITUDE.as_bytes()).unwrap();
        let MavMessage::ATTITUDE(a) = m else {
            panic!("{m:?}")
        };
        assert_eq!(a.time_boot_ms, 1801);
        assert!((a.pitch - -0.000_079_393_84).abs() < 1e-12);
        let (_, m) = decode(PARAM_VALUE.as_bytes()).unwrap();
        let MavMessage::PARAM_VALUE(p) = m else {
            panic!("{m:?}")
        };
        assert_eq!(p.param_id.to_str().unwrap(), "CAM1_TYPE");
        assert_eq!((p.param_count, p.param_index), (1358, 65535));
    }

    #[test]
    fn what_tether_sends_has_the_shape_mavlink_server_takes() {
        // The README's accepted COMMAND_LONG: every base field, the enum as an object.
        let header = MavHeader {
            system_id: 255,
            component_id: 190,
            sequence: 7,
        };
        let msg = MavMessage::COMMAND_LONG(apm::COMMAND_LONG_DATA {
            param1: 1.0,
            param7: 3.5,
            command: apm::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            target_system: 1,
            target_component: 1,
            ..Default::default()
        });
        let v: Value = serde_json::from_slice(&encode(header, &msg)).unwrap();
        assert_eq!(
            v["header"],
            serde_json::json!({"system_id": 255, "component_id": 190, "sequence": 7})
        );
        let m = &v["message"];
        assert_eq!(m["type"], "COMMAND_LONG");
        assert_eq!(
            m["command"],
            serde_json::json!({"type": "MAV_CMD_COMPONENT_ARM_DISARM"})
        );
        for f in [
            "param1", "param2", "param3", "param4", "param5", "param6", "param7",
        ] {
            assert!(m[f].is_number(), "{f}: {m}");
        }
        assert_eq!(
            (m["param1"].as_f64(), m["param7"].as_f64()),
            (Some(1.0), Some(3.5))
        );
        assert_eq!(
            (m["target_system"].as_u64(), m["confirmation"].as_u64()),
            (Some(1), Some(0))
        );
        // A MANUAL_CONTROL's empty bitmask is "", its sticks plain numbers.
        let mc = MavMessage::MANUAL_CONTROL(apm::MANUAL_CONTROL_DATA {
            x: -1000,
            z: 500,
            target: 1,
            ..Default::default()
        });
        let v: Value = serde_json::from_slice(&encode(header, &mc)).unwrap();
        assert_eq!(
            (v["message"]["x"].as_i64(), v["message"]["z"].as_i64()),
            (Some(-1000), Some(500))
        );
        let hb = MavMessage::HEARTBEAT(apm::HEARTBEAT_DATA {
            base_mode: apm::MavModeFlag::empty(),
            ..Default::default()
        });
        let v: Value = serde_json::from_slice(&encode(header, &hb)).unwrap();
        assert_eq!(v["message"]["base_mode"], "");
        // And each reads back as it was.
        for m in [msg, mc, hb] {
            let (h, back) = decode(&encode(header, &m)).unwrap();
            assert_eq!((h, back), (header, m));
        }
    }

    #[test]
    fn unreadable_messages_name_their_kind_type_and_field() {
        let cases: [(&str, JsonFault); 10] = [
            ("{not json", JsonFault::NotJson),
            (
                r#"{"message": {"type": "HEARTBEAT"}}"#,
                JsonFault::NoEnvelope,
            ),
            (
                r#"{"header": {"system_id": 1, "component_id": 1}, "message": {"type": "HEARTBEAT"}}"#,
                JsonFault::BadHeader { field: "sequence" },
            ),
            (
                r#"{"header": {"system_id": 1, "component_id": 1, "sequence": 0}, "message": {"custom_mode": 3}}"#,
                JsonFault::NoType,
            ),
            (
                r#"{"header": {"system_id": 1, "component_id": 1, "sequence": 0}, "message": {"type": "WARP_DRIVE_STATUS"}}"#,
                JsonFault::UnknownType {
                    message: "WARP_DRIVE_STATUS".into(),
                },
            ),
            (
                &HEARTBEAT.replace(r#""custom_mode":19,"#, ""),
                JsonFault::MissingField {
                    message: "HEARTBEAT".into(),
                    field: "custom_mode".into(),
                },
            ),
            (
                &HEARTBEAT.replace(r#""custom_mode":19"#, r#""custom_mode":"nineteen""#),
                JsonFault::BadField {
                    message: "HEARTBEAT".into(),
                    field: "custom_mode".into(),
                },
            ),
            (
                &HEARTBEAT.replace("MAV_TYPE_SUBMARINE", "MAV_TYPE_TOASTER"),
                JsonFault::BadField {
                    message: "HEARTBEAT".into(),
                    field: "mavtype".into(),
                },
            ),
            (
                &ATTITUDE.replace(r#""yaw":0.00000095156014"#, r#""yaw":-1e40"#),
                JsonFault::BadField {
                    message: "ATTITUDE".into(),
                    field: "yaw".into(),
                },
            ),
            (
                &ATTITUDE.replace(r#""roll":-0.000028066039"#, r#""roll":null"#),
                JsonFault::NullNumber {
                    message: "ATTITUDE".into(),
                    field: "roll".into(),
                },
            ),
        ];
        for (text, fault) in cases {
            assert_eq!(decode(text.as_bytes()).unwrap_err(), fault, "{text}");
        }
        assert!(
            JsonFault::BadField {
                message: "HEARTBEAT".into(),
                field: "mavtype".into()
            }
            .to_string()
            .contains("HEARTBEAT.mavtype")
        );
    }
}

#[cfg(test)]
mod properties {
    use proptest::prelude::*;
    use serde_json::{Value, json};

    /// The README's published messages, as JSON values.
    fn published() -> Vec<Value> {
        [
            super::tests::HEARTBEAT,
            super::tests::COMMAND_ACK,
            super::tests::STATUSTEXT,
            super::tests::ATTITUDE,
            super::tests::PARAM_VALUE,
        ]
        .iter()
        .map(|s| serde_json::from_str(s).unwrap())
        .collect()
    }

    fn scalar() -> impl Strategy<Value = Value> {
        prop_oneof![
            Just(Value::Null),
            any::<bool>().prop_map(Value::Bool),
            any::<i64>().prop_map(|n| json!(n)),
            any::<u64>().prop_map(|n| json!(n)),
            (-1e40f64..1e40).prop_map(|x| json!(x)),
            ".{0,60}".prop_map(Value::String),
            ".{0,20}".prop_map(|t| json!({ "type": t })),
            Just(json!([1, 2, 3])),
        ]
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(2000))]

        #[test]
        fn any_bytes_are_read_or_refused_without_a_panic(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
            // Err is a counted fault; Ok has read back identically (checked inside).
            let _ = super::super::decode_json_for_fuzzing(&bytes);
        }

        #[test]
        fn a_field_of_any_value_is_read_or_named(which in 0usize..5, field in 0usize..12, value in scalar(), in_header in any::<bool>()) {
            let mut v = published().swap_remove(which);
            let part = if in_header { "header" } else { "message" };
            let obj = v[part].as_object_mut().unwrap();
            let keys: Vec<String> = obj.keys().cloned().collect();
            let key = keys[field % keys.len()].clone();
            obj.insert(key.clone(), value);
            let bytes = serde_json::to_vec(&v).unwrap();
            match super::super::decode_json_for_fuzzing(&bytes) {
                Ok(_) => {}
                Err(super::JsonFault::NotJson | super::JsonFault::NoEnvelope) => {
                    prop_assert!(false, "a valid envelope called unreadable: {v}");
                }
                Err(super::JsonFault::BadHeader { field }) => prop_assert_eq!(field, key.as_str()),
                Err(super::JsonFault::BadField { field, .. } | super::JsonFault::NullNumber { field, .. }) => {
                    prop_assert_eq!(field, key);
                }
                Err(super::JsonFault::NoType | super::JsonFault::UnknownType { .. }) => prop_assert_eq!(key.as_str(), "type"),
                Err(f) => prop_assert!(false, "{f:?} for {key} in {v}"),
            }
        }
    }
}
