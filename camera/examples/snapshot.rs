//! Renders one camera frame of the drawing scene (`camera::fixture`) to a PNG (`cargo run -p
//! camera --example snapshot -- OUT.png [WIDTH HEIGHT]`), from the camera arm's start pose.

use avatar_core::config::Config;
use camera::fixture::DrawingScene;
use camera::{Image, Intrinsics, Scene};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let out = args.first().map_or("snapshot.png", String::as_str);
    let w: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(1280);
    let h: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(720);
    let cfg = Config::load(&Config::default_path()).unwrap();
    let fixture = DrawingScene::new(&cfg, 8).unwrap();
    let k = Intrinsics::from_fov(w, h, cfg.scene.camera.fov_deg);
    let mut scene = Scene::new(&cfg, k, fixture.t_w_paper, fixture.canvas_size).unwrap();
    let t_w_cam = scene.camera_pose(&cfg.scene.camera_arm.q_start);
    let mut img = Image::new(w, h);
    scene.render(&mut img, &fixture.poses[0], &t_w_cam, &fixture.canvas);
    let file = std::io::BufWriter::new(std::fs::File::create(out).unwrap());
    let mut enc = png::Encoder::new(file, w as u32, h as u32);
    enc.set_color(png::ColorType::Rgb);
    enc.write_header().unwrap().write_image_data(&img.rgb).unwrap();
    println!("{out}: {w} x {h}, {} triangles drawn", scene.triangles_drawn);
}
