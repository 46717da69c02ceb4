//! One camera frame rendered and encoded (`cargo bench -p camera --bench render`): the drawing
//! scene of `camera::fixture` (the pen moving on a circle on the sheet, a drawn circle) seen from
//! the camera arm's start pose, at 1280 x 720 and 1920 x 1080. Every frame timed on its own,
//! pinned to core 1; prints the median and the 99th percentile, and the video's bit rate.
//! Targets (720p): render median <= 6 ms, p99 <= 10 ms; encode median <= 8 ms.

use std::time::Instant;

use avatar_core::bench::{machine, pin};
use avatar_core::config::Config;
use camera::fixture::DrawingScene;
use camera::video::{Video, VideoConfig};
use camera::{Image, Intrinsics, Scene};

fn percentiles(ms: Vec<f64>) -> (f64, f64, f64) {
    let pct = |p: f64| avatar_core::quantile::quantile(&ms, p);
    (pct(0.5), pct(0.99), pct(1.0))
}

fn main() {
    println!("camera benchmark on {}", machine());
    pin(1);
    let cfg = Config::load(&Config::default_path()).unwrap();
    let fixture = DrawingScene::new(&cfg, 120).unwrap();
    for (w, h) in [(1280usize, 720usize), (1920, 1080)] {
        let k = Intrinsics::from_fov(w, h, cfg.scene.camera.fov_deg);
        let mut scene = Scene::new(&cfg, k, fixture.t_w_paper, fixture.canvas_size).unwrap();
        let t_w_cam = scene.camera_pose(&cfg.scene.camera_arm.q_start);
        let mut img = Image::new(w, h);
        let fps = 1000.0 / cfg.planner.frame_ticks as f64;
        let mut video = Video::new(VideoConfig {
            width: w,
            height: h,
            fps,
            bitrate_bps: cfg.camera.video_bitrate_kbps * 1000,
            idr_every: (cfg.camera.idr_interval_s * fps) as u32,
        })
        .unwrap();
        let (mut render, mut encode, mut bytes) = (Vec::new(), Vec::new(), 0usize);
        let frames = 630;
        for i in 0..frames {
            let t = Instant::now();
            scene.render(&mut img, &fixture.poses[i % fixture.poses.len()], &t_w_cam, &fixture.canvas);
            let t1 = Instant::now();
            let au = video.encode(&img.rgb, i as u64 * cfg.planner.frame_ticks).unwrap();
            let t2 = Instant::now();
            if i >= 30 {
                bytes += au.annex_b.len();
                render.push((t1 - t).as_secs_f64() * 1e3);
                encode.push((t2 - t1).as_secs_f64() * 1e3);
            }
        }
        let n = render.len();
        let (r50, r99, rmax) = percentiles(render);
        let (e50, e99, emax) = percentiles(encode);
        println!(
            "{w} x {h}, {n} frames: render median {r50:.2} ms, p99 {r99:.2} ms, max {rmax:.2} ms ({} triangles); \
             encode median {e50:.2} ms, p99 {e99:.2} ms, max {emax:.2} ms; video {:.0} kbit/s",
            scene.triangles_drawn,
            bytes as f64 * 8.0 / (n as f64 / fps) / 1000.0
        );
    }
}
