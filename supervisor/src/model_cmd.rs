//! `avatar model`: the robot model's algorithms on one configuration, as JSON.

use std::path::PathBuf;

use avatar_core::cli::finite;
use robot_model::{Data, Model, PackagePaths, coriolis, crba, fk, gravity, jacobian};
use serde_json::json;

/// `avatar model`: pose, Jacobian, mass matrix, gravity and Coriolis torques of a frame, as one
/// JSON object.
#[derive(Debug, clap::Args)]
pub struct ModelArgs {
    /// The robot's URDF.
    #[arg(long, value_name = "PATH")]
    urdf: PathBuf,
    /// Where `package://NAME/...` mesh paths resolve (repeatable).
    #[arg(long, value_name = "DIR")]
    package_path: Vec<PathBuf>,
    /// The frame (a link of the URDF).
    #[arg(long, value_name = "NAME")]
    frame: String,
    /// Joint positions, rad.
    #[arg(long, value_name = "q1,..,qn", required = true, value_delimiter = ',', value_parser = finite, allow_hyphen_values = true)]
    q: Vec<f64>,
    /// Joint velocities, rad/s (for the Coriolis torques; default zero).
    #[arg(long, value_name = "dq1,..,dqn", value_delimiter = ',', value_parser = finite, allow_hyphen_values = true)]
    dq: Option<Vec<f64>>,
}

pub fn run(a: ModelArgs) -> Result<(), String> {
    let ModelArgs { urdf, package_path, frame, q, dq } = a;
    let packages = PackagePaths(package_path);

    let model = Model::from_urdf(&urdf).map_err(|e| e.to_string())?;
    // Resolve the collision meshes too, so that a user pointing at franka_description learns about
    // a missing --package-path here rather than in the planner. Kinematics and dynamics do not need
    // them, so this is a warning.
    if let Err(e) = model.collision_geometry(&urdf, &packages) {
        eprintln!("avatar model: warning: collision geometry: {e}");
    }
    let id = model.frame_id(&frame).ok_or_else(|| {
        format!(
            "frame '{frame}' is not a link of {}; links: {}",
            urdf.display(),
            model.frame_names().collect::<Vec<_>>().join(", ")
        )
    })?;
    let n = model.nv;
    let joints = || model.joint_names().collect::<Vec<_>>().join(", ");
    if q.len() != n {
        return Err(format!("--q has {} values; the model has {n} joints ({})", q.len(), joints()));
    }
    let dq = dq.unwrap_or_else(|| vec![0.0; n]);
    if dq.len() != n {
        return Err(format!("--dq has {} values; the model has {n} joints ({})", dq.len(), joints()));
    }
    let mut data = Data::new(&model);
    fk(&model, &mut data, &q);
    let pose = data.o_m_i[id].to_homogeneous();
    let pose: Vec<Vec<f64>> = (0..4).map(|r| (0..4).map(|c| pose[(r, c)]).collect()).collect();
    let j = jacobian(&model, &mut data, &q, id);
    let jac: Vec<Vec<f64>> = (0..6).map(|r| (0..n).map(|c| j[(r, c)]).collect()).collect();
    let m = crba(&model, &mut data, &q);
    let mass: Vec<Vec<f64>> = (0..n).map(|r| (0..n).map(|c| m[(r, c)]).collect()).collect();
    let g = gravity(&model, &mut data, &q).as_slice().to_vec();
    let c = coriolis(&model, &mut data, &q, &dq).as_slice().to_vec();
    let out = json!({
        "urdf": urdf.display().to_string(),
        "frame": frame,
        "joints": model.joint_names().collect::<Vec<_>>(),
        "q": q,
        "dq": dq,
        "pose": pose,
        "jacobian": jac,
        "mass_matrix": mass,
        "gravity": g,
        "coriolis": c,
    });
    println!("{}", serde_json::to_string(&out).map_err(|e| e.to_string())?);
    Ok(())
}
