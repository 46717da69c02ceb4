//! The camera's video in every run (issue 10): one H.264 access unit per camera frame in the
//! run's log as `foxglove.CompressedVideo`, constrained baseline, an IDR with SPS and PPS at least
//! every 2 s, and the same bytes on two lockstep runs.

use std::process::Command;
use std::time::Duration;

use avatar_core::summary::{CameraSummary, Summary};
use camera::video::nal_types;
use foxglove::Decode;
use foxglove::messages::CompressedVideo;
use tests::{bin, config, scratch};

/// Draws `line` with the stationary camera; the run folder.
fn draw(tag: &str) -> std::path::PathBuf {
    let dir = scratch(tag);
    let cfg = config(&dir, &[]);
    let out = dir.join("run");
    let o = Command::new(bin("avatar"))
        .args(["draw", "line", "--camera", "st", "--config", cfg.to_str().unwrap(), "--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}\n{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    out
}

/// Every `/camera/video` message: (log time ns, the message).
fn video(out: &std::path::Path) -> Vec<(u64, CompressedVideo)> {
    let bytes = std::fs::read(out.join("log.mcap")).unwrap();
    let mut v = Vec::new();
    for msg in mcap::MessageStream::new(&bytes).unwrap() {
        let msg = msg.unwrap();
        if msg.channel.topic == "/camera/video" {
            assert_eq!(msg.channel.schema.as_ref().unwrap().name, "foxglove.CompressedVideo");
            v.push((msg.log_time, CompressedVideo::decode(&msg.data[..]).unwrap()));
        }
    }
    v
}

#[test]
fn every_camera_frame_is_one_h264_frame_in_the_log_and_two_runs_give_the_same_video() {
    let (a, b) = (draw("video-a"), draw("video-b"));
    let (va, vb) = (video(&a), video(&b));
    let cam = CameraSummary::read(&a).unwrap();
    eprintln!("camera: {cam:?}");
    assert_eq!(va.len() as u64, cam.frames, "one message per frame rendered");
    assert_eq!(cam.video_missing_frames, 0);
    assert_eq!(cam.cycle_allocations, 0, "the camera's cycle allocated: {cam:?}");
    // One frame per camera frame: ticks 0, 33, 66, ... (log time = tick x 1 ms).
    for (i, (ns, m)) in va.iter().enumerate() {
        assert_eq!(*ns, i as u64 * 33_000_000, "frame {i}");
        assert_eq!(m.format, "h264");
        assert_eq!(m.frame_id, "camera/camera");
    }
    // Annex B; an IDR with SPS and PPS in front at least every 2 s (60 frames), the rest P.
    let mut since_idr = 0;
    for (i, (_, m)) in va.iter().enumerate() {
        let types = nal_types(&m.data);
        if types.contains(&5) {
            assert_eq!(&types[..3], &[7, 8, 5], "frame {i}: SPS, PPS, IDR: {types:?}");
            // SPS: profile_idc 66 (baseline) with constraint_set1 (constrained baseline).
            let sps = m.data.windows(4).position(|w| w == [0, 0, 1, 0x67]).unwrap() + 4;
            assert_eq!(m.data[sps], 66, "baseline profile");
            assert_ne!(m.data[sps + 1] & 0x40, 0, "constraint_set1: constrained baseline");
            since_idr = 0;
        } else {
            assert!(types.iter().all(|t| *t == 1), "frame {i}: {types:?}");
            since_idr += 1;
        }
        assert!(since_idr < 60, "frame {i}: {since_idr} frames since the last IDR");
    }
    assert!(va[0].1.data.starts_with(&[0, 0, 0, 1]) || va[0].1.data.starts_with(&[0, 0, 1]));
    // Lockstep: the same video, byte for byte, up to where the shorter run stopped (the runs end
    // a few ticks apart on the wall clock).
    let n = va.len().min(vb.len());
    assert!(n > 100, "{n} frames");
    for i in 0..n {
        assert!(va[i].1.data == vb[i].1.data, "frame {i} differs between two lockstep runs");
    }
    let m: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(a.join("metrics.json")).unwrap()).unwrap();
    let (mean, min) =
        (m["visible_ink_fraction_mean"].as_f64().unwrap(), m["visible_ink_fraction_min"].as_f64().unwrap());
    assert!((0.0..=1.0).contains(&min) && min <= mean && mean <= 1.0, "{m}");
    assert_eq!(m["video_frames"].as_u64(), Some(cam.frames));
    the_exported_mp4_holds_every_frame_and_decodes(&a, &va);
}

/// `avatar export video` writes an MP4 with one sample per logged frame (the first an IDR, each
/// IDR a sync sample), of the frame's size, whose samples decode (openh264's decoder, from the
/// track's SPS and PPS).
fn the_exported_mp4_holds_every_frame_and_decodes(run: &std::path::Path, logged: &[(u64, CompressedVideo)]) {
    let mp4_path = run.join("exported.mp4");
    let o = Command::new(bin("avatar"))
        .args(["export", "video", run.to_str().unwrap(), "--out", mp4_path.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let file = std::fs::File::open(&mp4_path).unwrap();
    let size = file.metadata().unwrap().len();
    let mut mp4 = mp4::Mp4Reader::read_header(std::io::BufReader::new(file), size).unwrap();
    assert_eq!(mp4.tracks().len(), 1);
    let (&id, track) = mp4.tracks().iter().next().unwrap();
    assert_eq!(track.media_type().unwrap(), mp4::MediaType::H264);
    assert_eq!((track.width(), track.height()), (320, 180), "the test config's resolution");
    let (sps, pps) =
        (track.sequence_parameter_set().unwrap().to_vec(), track.picture_parameter_set().unwrap().to_vec());
    let n = mp4.sample_count(id).unwrap();
    assert_eq!(n as usize, logged.len(), "one sample per logged frame (the log starts with an IDR)");
    let mut decoder = openh264::decoder::Decoder::new().unwrap();
    let mut decoded = 0;
    for k in 1..=n {
        let s = mp4.read_sample(id, k).unwrap().unwrap();
        let mut annex_b = Vec::new();
        if s.is_sync {
            for ps in [&sps, &pps] {
                annex_b.extend_from_slice(&[0, 0, 0, 1]);
                annex_b.extend_from_slice(ps);
            }
        }
        let mut rest = &s.bytes[..];
        while rest.len() >= 4 {
            let len = u32::from_be_bytes(rest[..4].try_into().unwrap()) as usize;
            annex_b.extend_from_slice(&[0, 0, 0, 1]);
            annex_b.extend_from_slice(&rest[4..4 + len]);
            rest = &rest[4 + len..];
        }
        assert!(k > 1 || s.is_sync, "the first sample is an IDR");
        if let Some(yuv) = decoder.decode(&annex_b).unwrap() {
            use openh264::formats::YUVSource;
            assert_eq!(yuv.dimensions(), (320, 180));
            decoded += 1;
        }
    }
    assert!(decoded + 2 >= n, "{decoded} of {n} samples decoded to a picture");
}

/// The camera process killed mid-drawing: the drawing goes on, the supervisor starts it again,
/// and the new camera starts from the simulator's canvas, so its view has every inked pixel.
#[test]
fn a_killed_camera_is_started_again_and_shows_everything_drawn() {
    let dir = scratch("kill-camera");
    let cfg = config(&dir, &[]);
    let out = dir.join("run");
    let (cfg_s, out_s) = (cfg.to_str().unwrap(), out.to_str().unwrap());
    let draw = tests::Draw::start(&["circle", "--camera", "st", "--config", cfg_s, "--out", out_s], &dir);
    // Well into the drawing (some ink down), the camera dies.
    draw.wait_for("phase teleoperation");
    std::thread::sleep(Duration::from_millis(1500));
    let pid = tests::child_pid(draw.child.id(), "camera").expect("a camera child");
    unsafe { libc::kill(pid, libc::SIGKILL) };
    let (status, stdout, err) = draw.finish(Duration::from_secs(120));
    assert!(status.success(), "{stdout}\n{err}");
    assert!(stdout.contains("camera was killed by signal 9") && stdout.contains("camera running again"), "{stdout}");
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    assert_eq!(m["camera_restarts"], 1, "{m}");
    assert_eq!(m["lost_commands"], 0, "{m}");
    assert_eq!(m["arms_stopped"], serde_json::json!([]), "{m}");
    // The new camera's copy of the ink is the simulator's, whole.
    let cam = CameraSummary::read(&out).unwrap();
    let sim: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("sim_summary.json")).unwrap()).unwrap();
    assert!(cam.ink_snapshots >= 1, "{cam:?}");
    assert_eq!(cam.ink_pixels_missed, 0, "{cam:?}");
    assert_eq!(Some(cam.ink_pixels), sim["inked_pixels"].as_u64(), "{cam:?}\n{sim}");
    assert!(err.contains("the canvas taken over from the simulator's snapshot"), "{err}");
}
