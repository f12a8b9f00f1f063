//! Tests of the live protocol's decoding (`protocol.rs`): setpoints and hello, old clients, bad frames.

use super::*;

#[test]
fn setpoints_decode() {
    let m = decode(
        r#"{"v":1,"type":"setpoints","seq":3,"swing":0.5,"boom":-1,"stick":0,"bucket":0.25}"#,
    );
    assert!(matches!(m, Ok(ClientMsg::Setpoints { seq: 3, .. })));
}

#[test]
fn setpoints_carry_the_engine_dial_and_old_clients_still_decode() {
    let with = decode(
        r#"{"v":1,"type":"setpoints","seq":4,"swing":0,"boom":0,"stick":0,"bucket":0,"engine_speed":1356}"#,
    );
    assert!(matches!(
        with,
        Ok(ClientMsg::Setpoints { engine_speed: Some(s), .. }) if s == 1356.0
    ));
    let without =
        decode(r#"{"v":1,"type":"setpoints","seq":5,"swing":0,"boom":0,"stick":0,"bucket":0}"#);
    assert!(matches!(
        without,
        Ok(ClientMsg::Setpoints {
            engine_speed: None,
            ..
        })
    ));
    for bad in ["-5", "1e9"] {
        let m = decode(&format!(
            r#"{{"v":1,"type":"setpoints","seq":6,"swing":0,"boom":0,"stick":0,"bucket":0,"engine_speed":{bad}}}"#
        ));
        assert_eq!(m.map_err(|e| e.code()), Err(ErrorCode::Invalid), "{bad}");
    }
}

#[test]
fn hello_may_name_a_pilot_and_old_clients_still_decode() {
    let hello = |extra: &str| {
        decode(&format!(
            r#"{{"v":1,"type":"hello","trainee_id":"t","name":"T","exercise":"arc_swipe"{extra}}}"#
        ))
        .map(|m| match m {
            ClientMsg::Hello { pilot, .. } => pilot,
            _ => None,
        })
        .map_err(|e| e.code())
    };
    assert_eq!(hello(r#","pilot":"reach-1""#), Ok(Some("reach-1".into())));
    assert_eq!(hello(""), Ok(None));
    assert_eq!(hello(r#","pilot":"../x y""#), Err(ErrorCode::Invalid));
}

#[test]
fn bad_frames_are_typed_errors() {
    assert_eq!(decode("{").map_err(|e| e.code()), Err(ErrorCode::Malformed));
    assert_eq!(
        decode(r#"{"v":1,"type":"setpoint","seq":1}"#).map_err(|e| e.code()),
        Err(ErrorCode::Malformed)
    );
    assert_eq!(
        decode(r#"{"v":1,"type":"pause","x":1}"#).map_err(|e| e.code()),
        Err(ErrorCode::Malformed)
    );
    assert_eq!(
        decode(r#"{"v":1,"type":"setpoints","seq":"a","swing":0,"boom":0,"stick":0,"bucket":0}"#)
            .map_err(|e| e.code()),
        Err(ErrorCode::Malformed)
    );
    assert_eq!(
        decode(r#"{"v":2,"type":"pause"}"#).map_err(|e| e.code()),
        Err(ErrorCode::Version)
    );
    assert_eq!(
        decode(r#"{"v":1,"type":"hello","trainee_id":"a b","name":"x","exercise":"arc_swipe"}"#)
            .map_err(|e| e.code()),
        Err(ErrorCode::Invalid)
    );
    // The serialised codes are the names `as_str` gives.
    for code in [
        ErrorCode::TooLarge,
        ErrorCode::ExpectedHello,
        ErrorCode::Capacity,
    ] {
        let json = serde_json::to_string(&code).expect("json");
        assert_eq!(json, format!("\"{code}\""));
    }
    let big = format!(r#"{{"v":1,"type":"pause","pad":"{}"}}"#, "x".repeat(70_000));
    assert_eq!(decode(&big).map_err(|e| e.code()), Err(ErrorCode::TooLarge));
    // JSON has no NaN; a bare NaN token is malformed.
    assert_eq!(
        decode(r#"{"v":1,"type":"setpoints","seq":1,"swing":NaN,"boom":0,"stick":0,"bucket":0}"#)
            .map_err(|e| e.code()),
        Err(ErrorCode::Malformed)
    );
}
