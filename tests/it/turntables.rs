//! Turntables (contract 7.4): an APNG whose frame k is `swatch render` of
//! the request with `camera.position` at the frame's rotation (printed here
//! with 17 significant digits, so the request reads back the same f64s),
//! frame 0 the still; the rotation itself checked against a rotation matrix
//! written out here, and the file's frame count, delays and loop read back.

use std::path::{Path, PathBuf};
use std::process::Command;

use glam::DVec3;
use serde_json::{json, Value};

fn dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("swatch-turntable-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

/// `swatch render request -o out` (exit status 0 asserted).
fn render(request: &str, out: &Path) -> Vec<u8> {
    let file = out.with_extension("json");
    std::fs::write(&file, request).expect("write");
    let status = Command::new(env!("CARGO_BIN_EXE_swatch"))
        .arg("render")
        .arg(&file)
        .arg("-o")
        .arg(out)
        .status()
        .expect("run swatch");
    assert!(status.success(), "{request}");
    std::fs::read(out).expect("written")
}

/// The position the renderer gives frame `k` of `request`, as a JSON array
/// of numbers with 17 significant digits (enough to read back every f64).
fn frame_position(request: &Value, k: u32) -> String {
    let scene = swatch::scene::parse(request.to_string().as_bytes()).expect("valid");
    let turntable = scene.turntable.expect("a turntable");
    let p = turntable.position(scene.camera.position, k);
    format!("[{:.16e}, {:.16e}, {:.16e}]", p.x, p.y, p.z)
}

/// `request` as a still at `position` (the JSON text of the array).
fn still_at(request: &Value, position: &str) -> String {
    let mut still = request.clone();
    still["output"]
        .as_object_mut()
        .expect("output")
        .retain(|k, _| k != "frames" && k != "fps");
    still["camera"]["position"] = json!("POSITION");
    still.to_string().replace("\"POSITION\"", position)
}

/// Every frame of an APNG as RGBA8, with its delay in ms as a fraction.
fn frames(bytes: &[u8]) -> Vec<(image::RgbaImage, (u32, u32))> {
    use image::AnimationDecoder;
    let decoder = image::codecs::png::PngDecoder::new(std::io::Cursor::new(bytes)).expect("png");
    assert!(decoder.is_apng().expect("readable"), "not an APNG");
    decoder
        .apng()
        .expect("apng")
        .into_frames()
        .map(|f| {
            let f = f.expect("a frame");
            let delay = f.delay().numer_denom_ms();
            (f.into_buffer(), delay)
        })
        .collect()
}

fn turntable(frames: u32, fps: u32) -> Value {
    json!({
        "geometry": "cube", "width": 40, "height": 30, "floor": true, "shadows": true,
        "samples": 2, "lights": "studio",
        "camera": { "position": [1.0, 2.0, 4.0], "target": [0.2, 0.0, 0.1], "up": [0.1, 1.0, 0.0] },
        "output": { "frames": frames, "fps": fps }
    })
}

#[test]
fn frame_k_is_the_render_at_the_rotated_camera() {
    let out = dir("frames");
    for (n, fps) in [(2, 1), (7, 12), (36, 24)] {
        let request = turntable(n, fps);
        let apng = render(&request.to_string(), &out.join(format!("t{n}.png")));
        let decoded = frames(&apng);
        assert_eq!(decoded.len(), n as usize);
        for (k, (frame, delay)) in decoded.iter().enumerate() {
            // 1/fps s: the decoder gives milliseconds as a fraction.
            assert_eq!(
                delay.0 * fps,
                1000 * delay.1,
                "frame {k} of {n}: delay {delay:?}"
            );
            let position = frame_position(&request, k as u32);
            let still = render(
                &still_at(&request, &position),
                &out.join(format!("t{n}-{k}.png")),
            );
            let still = image::load_from_memory(&still).expect("png").into_rgba8();
            assert!(
                *frame == still,
                "frame {k} of {n} is not the render at camera.position {position}"
            );
        }
        // Frame 0 is the still of the request without frames.
        let plain = render(
            &still_at(&request, "[1.0, 2.0, 4.0]"),
            &out.join(format!("t{n}-still.png")),
        );
        assert!(decoded[0].0 == image::load_from_memory(&plain).expect("png").into_rgba8());
        // And the frames differ: the camera turned.
        assert!(
            decoded[0].0 != decoded[1].0,
            "{n} frames: the camera did not move"
        );
    }
    let _ = std::fs::remove_dir_all(&out);
}

/// Rotation by `degrees` about the unit `axis` as a matrix (the axis-angle
/// matrix: cos I + sin [axis]x + (1 - cos) axis axis^T), applied to `v`.
fn rotate(v: DVec3, axis: DVec3, degrees: f64) -> DVec3 {
    let (s, c) = degrees.to_radians().sin_cos();
    let (x, y, z) = (axis.x, axis.y, axis.z);
    let t = 1.0 - c;
    let rows = [
        DVec3::new(c + x * x * t, x * y * t - z * s, x * z * t + y * s),
        DVec3::new(y * x * t + z * s, c + y * y * t, y * z * t - x * s),
        DVec3::new(z * x * t - y * s, z * y * t + x * s, c + z * z * t),
    ];
    DVec3::new(rows[0].dot(v), rows[1].dot(v), rows[2].dot(v))
}

#[test]
fn the_orbit_turns_counter_clockwise_seen_from_up_about_the_target() {
    // Seen from above (+y), counter-clockwise takes +z to +x: a quarter turn
    // of (0, 0, 4) about y through the origin is (4, 0, 0), exactly.
    let request = json!({ "output": { "frames": 4 } });
    let scene = swatch::scene::parse(request.to_string().as_bytes()).expect("valid");
    let t = scene.turntable.expect("turntable");
    assert_eq!(
        t.position(scene.camera.position, 0),
        DVec3::new(0.0, 0.0, 4.0)
    );
    assert_eq!(
        t.position(scene.camera.position, 1),
        DVec3::new(4.0, 0.0, 0.0)
    );
    assert_eq!(
        t.position(scene.camera.position, 2),
        DVec3::new(0.0, 0.0, -4.0)
    );
    assert_eq!(
        t.position(scene.camera.position, 3),
        DVec3::new(-4.0, 0.0, 0.0)
    );
    // A tilted axis and an offset target, every frame of 36: the matrix's
    // rotation to 1e-14 of the radius; the distance to the target and the
    // height along the axis are kept.
    let request = turntable(36, 24);
    let scene = swatch::scene::parse(request.to_string().as_bytes()).expect("valid");
    let t = scene.turntable.expect("turntable");
    let target = DVec3::new(0.2, 0.0, 0.1);
    let axis = DVec3::new(0.1, 1.0, 0.0).normalize();
    let v = DVec3::new(1.0, 2.0, 4.0) - target;
    let mut worst = 0.0f64;
    for k in 0..36 {
        let got = t.position(scene.camera.position, k);
        let expected = target + rotate(v, axis, f64::from(k) * 10.0);
        worst = worst.max((got - expected).length() / v.length());
        assert!(((got - target).length() - v.length()).abs() < 1e-13 * v.length());
        assert!(((got - target).dot(axis) - v.dot(axis)).abs() < 1e-13 * v.length());
    }
    println!("36 frames about a tilted axis: worst |rodrigues - matrix| / radius = {worst:.2e}");
    assert!(worst < 1e-14, "{worst}");
}

#[test]
fn frames_are_png_only_in_range_and_count_against_the_ray_budget() {
    use swatch::scene::ErrorKind;
    let error =
        |body: Value| swatch::scene::parse(body.to_string().as_bytes()).expect_err("refused");
    for (output, path) in [
        (json!({ "frames": 1 }), "output.frames"),
        (json!({ "frames": 361 }), "output.frames"),
        (json!({ "frames": 2.5 }), "output.frames"),
        (json!({ "frames": 4, "fps": 0 }), "output.fps"),
        (json!({ "frames": 4, "fps": 61 }), "output.fps"),
        (json!({ "frames": 4, "format": "exr" }), "output.frames"),
        (json!({ "frames": 4, "space": "acescg" }), "output.frames"),
    ] {
        let e = error(json!({ "output": output }));
        assert_eq!(e.kind, ErrorKind::Invalid, "{output}: {e}");
        assert_eq!(e.path.as_deref(), Some(path), "{output}: {e}");
    }
    // 512² x 1 ray x 360 frames = 94,371,840 rays: within the CLI's 2^28;
    // at 4 rays a pixel it is over.
    assert!(swatch::scene::parse(br#"{"output":{"frames":360}}"#).is_ok());
    let e = error(json!({ "samples": 4, "output": { "frames": 360 } }));
    assert_eq!(e.kind, ErrorKind::OverLimit, "{e}");
    assert_eq!(
        e.message,
        "the turntable would take 377,487,360 rays (360 frames of width x height x samples = 1,048,576), \
         over the budget of 268,435,456: at most 256 output.frames at this size and sampling"
    );
    // A negotiated EXR answer is refused where the answer is resolved.
    let scene = swatch::scene::parse(br#"{"output":{"frames":3}}"#).expect("valid");
    let no = scene
        .output
        .encoding(swatch::encode::Format::Exr)
        .expect_err("no EXR turntable");
    assert_eq!(no, swatch::scene::NoAnswer::Animated);
    assert_eq!(no.error().path.as_deref(), Some("output.frames"));
    assert!(scene.output.encoding(swatch::encode::Format::Png).is_ok());
    // fps alone is accepted (it has no effect on a still) but still checked.
    assert!(swatch::scene::parse(br#"{"output":{"fps":30}}"#).is_ok());
    let e = error(json!({ "output": { "fps": 0 } }));
    assert_eq!(e.path.as_deref(), Some("output.fps"));
}

#[test]
fn the_apng_loops_forever_with_its_frame_count_and_delays() {
    let out = dir("chunks");
    let apng = render(&turntable(7, 12).to_string(), &out.join("t.png"));
    let mut decoder = png::Decoder::new(std::io::Cursor::new(&apng[..]));
    decoder.set_transformations(png::Transformations::IDENTITY);
    let mut reader = decoder.read_info().expect("readable");
    let control = reader.info().animation_control.expect("an acTL chunk");
    assert_eq!((control.num_frames, control.num_plays), (7, 0));
    assert!(reader.info().srgb.is_some(), "the still's sRGB chunk");
    let mut buffer = vec![0; reader.output_buffer_size().expect("size")];
    for k in 0..7 {
        reader.next_frame(&mut buffer).expect("a frame");
        let frame = reader.info().frame_control.expect("an fcTL chunk");
        assert_eq!((frame.delay_num, frame.delay_den), (1, 12), "frame {k}");
        assert_eq!((frame.width, frame.height), (40, 30));
    }
    let _ = std::fs::remove_dir_all(&out);
}
