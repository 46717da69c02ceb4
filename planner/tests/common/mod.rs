//! Shared fixtures: the scene from the project config, the drawing arm's occluder, a PRNG.
#![allow(dead_code, non_snake_case)]

use avatar_core::config::Config;
use nalgebra::{Isometry3, Point3, Vector3};
use planner::ArmOcclusion;
use robot_model::{Data, Model, PackagePaths};

/// The fixed-seed generator of the tests.
#[allow(unused_imports)] // not every test binary draws random numbers
pub use avatar_core::rng::SplitMix64 as SplitMix;

pub struct Scene {
    pub config: Config,
    pub model: Model,
    pub data: Data,
    pub occlusion: ArmOcclusion,
    pub t_w_bR: Isometry3<f64>,
    pub flange: usize,
}

pub fn scene() -> Scene {
    let config = Config::load(&Config::default_path()).expect("config");
    let urdf = robot_model::panda_urdf_path();
    let model = Model::from_urdf(&urdf).expect("urdf");
    let geometry = model.collision_geometry(&urdf, &PackagePaths::default()).expect("collision geometry");
    let t_w_bR = config.scene.drawing_arm.base.to_isometry();
    let occlusion = ArmOcclusion::new(&model, &geometry, t_w_bR).expect("occlusion");
    let data = Data::new(&model);
    let flange = model.frame_id("panda_link8").unwrap();
    Scene { config, model, data, occlusion, t_w_bR, flange }
}

impl Scene {
    /// Poses the drawing arm and returns the pen tip in the world.
    pub fn pose_drawing_arm(&mut self, q: &[f64; 7]) -> Vector3<f64> {
        self.occlusion.update(&self.model, &mut self.data, q);
        let t_w_flange = self.t_w_bR * self.data.o_m_i[self.flange].to_isometry();
        (t_w_flange * Point3::new(0.0, 0.0, self.config.scene.pen.length_m)).coords
    }
}
