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
    assert_eq!(
        parse_rerun_arg("web:9300"),
        Ok(SinkSpec::Web(WebSpec {
            port: 9300,
            ..WebSpec::default()
        }))
    );
    assert_eq!(
        parse_rerun_arg("web"),
        Ok(SinkSpec::Web(WebSpec::default()))
    );
    let e = parse_rerun_arg("viewer").unwrap_err().to_string();
    assert!(e.contains("web[:PORT]") && e.contains("\"viewer\""), "{e}");
    assert!(parse_url("not a url").is_err());
    assert!(parse_url(DEFAULT_VIEWER_URL).is_ok());
}
