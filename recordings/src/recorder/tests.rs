//! Tests of `recorder`.

use super::*;

#[test]
fn rerun_arg_parses() {
    assert_eq!(parse_rerun_arg("spawn"), Ok(SinkSpec::Spawn));
    assert_eq!(
        parse_rerun_arg("connect"),
        Ok(SinkSpec::Connect(DEFAULT_VIEWER_URL.into()))
    );
    assert_eq!(
        parse_rerun_arg("connect=rerun+http://127.0.0.1:9000/proxy"),
        Ok(SinkSpec::Connect(
            "rerun+http://127.0.0.1:9000/proxy".into()
        ))
    );
    assert!(parse_rerun_arg("viewer").is_err());
    assert!(parse_url("not a url").is_err());
    assert!(parse_url(DEFAULT_VIEWER_URL).is_ok());
}
