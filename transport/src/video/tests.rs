use super::*;

#[test]
fn sources_and_sinks_parse_and_bad_ones_are_named() {
    assert_eq!(
        "udp:5600".parse::<VideoSource>().unwrap(),
        VideoSource::Udp("0.0.0.0:5600".parse().unwrap())
    );
    assert_eq!(
        "udp:127.0.0.1:5601".parse::<VideoSource>().unwrap(),
        VideoSource::Udp("127.0.0.1:5601".parse().unwrap())
    );
    assert_eq!(
        "udp:[::1]:5602".parse::<VideoSource>().unwrap(),
        VideoSource::Udp("[::1]:5602".parse().unwrap())
    );
    let z: VideoSource = "zenoh:video/camera0/stream".parse().unwrap();
    assert_eq!(z.camera_name(), "camera0");
    assert_eq!(
        "udp:5600".parse::<VideoSource>().unwrap().camera_name(),
        "udp5600"
    );
    assert!(matches!(
        "udp:0".parse::<VideoSource>(),
        Err(VideoSpecError::Address { .. })
    ));
    assert!(matches!(
        "udp:70000".parse::<VideoSource>(),
        Err(VideoSpecError::Address { .. })
    ));
    assert!(matches!(
        "zenoh:/a".parse::<VideoSource>(),
        Err(VideoSpecError::Key { .. })
    ));
    assert!(matches!(
        "zenoh:a b".parse::<VideoSource>(),
        Err(VideoSpecError::Key { .. })
    ));
    assert!(matches!(
        "http://x".parse::<VideoSource>(),
        Err(VideoSpecError::Form(_))
    ));
    let e = "udp:5600".parse::<VideoSinkSpec>().unwrap_err().to_string();
    assert!(e.contains("HOST:PORT"), "{e}");
    assert_eq!(
        "udp:127.0.0.1:5600"
            .parse::<VideoSinkSpec>()
            .unwrap()
            .to_string(),
        "udp:127.0.0.1:5600"
    );
}

#[test]
fn a_reader_that_falls_behind_loses_the_oldest_samples_counted() {
    let (tx, rx) = crossbeam_channel::bounded(4);
    let counters = Arc::new(Counters::default());
    let outbox = Outbox {
        tx,
        oldest: rx.clone(),
        counters: counters.clone(),
    };
    for k in 0..10u8 {
        outbox.put(VideoSample {
            codec: Codec::H264,
            data: vec![k],
            keyframe: false,
            arrival: Instant::now(),
            sender_time_s: f64::from(k),
        });
    }
    let kept: Vec<u8> = rx.try_iter().map(|s| s.data[0]).collect();
    assert_eq!(kept, vec![6, 7, 8, 9]);
    let c = counters.snapshot();
    assert_eq!((c.frames, c.queue_dropped, c.bytes), (10, 6, 10));
}

#[test]
fn rtp_over_loopback_arrives_as_the_pictures_sent() {
    let frames = {
        let mut e =
            tether_video::encoder::H264Encoder::new(tether_video::encoder::EncoderSettings {
                width: 160,
                height: 96,
                fps: 30.0,
                bitrate_bps: 500_000,
                keyframe_every: 10,
            })
            .unwrap();
        (0..15u32)
            .map(|i| {
                e.encode_rgb(&vec![(i * 9 % 256) as u8; 160 * 96 * 3])
                    .unwrap()
            })
            .collect::<Vec<_>>()
    };
    let probe = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let addr = probe.local_addr().unwrap();
    drop(probe);
    let input = VideoInput::open(&VideoSource::Udp(addr), &crate::ZenohOptions::default()).unwrap();
    let mut sink = RtpSink::connect(addr).unwrap();
    for (i, f) in frames.iter().enumerate() {
        sink.send(&f.data, f.keyframe, i as f64 / 30.0).unwrap();
    }
    let mut got = Vec::new();
    let deadline = Instant::now() + std::time::Duration::from_secs(5);
    while got.len() < 15 && Instant::now() < deadline {
        if let Ok(s) = input
            .samples()
            .recv_timeout(std::time::Duration::from_millis(100))
        {
            got.push(s);
        }
    }
    let counts = input.shutdown();
    // The last picture is complete at its marker: all 15 arrive.
    assert_eq!(got.len(), 15, "{counts:?}");
    assert!(got[0].keyframe && got[10].keyframe && !got[1].keyframe);
    let dt: Vec<f64> = got
        .windows(2)
        .map(|w| w[1].sender_time_s - w[0].sender_time_s)
        .collect();
    assert!(dt.iter().all(|d| (d - 1.0 / 30.0).abs() < 1e-4), "{dt:?}");
    assert_eq!(
        tether_video::annexb::h264_dimensions(&got[0].data),
        Some((160, 96))
    );
    assert_eq!(counts.lost_packets, 0);
}
