//! Load a URDF, compute forward kinematics, the Jacobian, the mass matrix and gravity, then solve
//! the analytical IK for the flange pose and check it. `cargo run -p robot-model --example dynamics_and_ik`

use robot_model::ik::PandaIk;
use robot_model::{Data, Model, crba, fk, gravity, jacobian};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let model = Model::panda()?;
    let mut data = Data::new(&model);
    let flange = model.frame_id("panda_link8").ok_or("no flange frame")?;
    // The reference pose of REFERENCE.md section 1 (flange at about (0.307, 0, 0.590) m).
    let q = robot_model::ik::PANDA_Q_READY;

    fk(&model, &mut data, &q);
    let t_base_flange = data.o_m_i[flange].to_isometry();
    println!("flange at {:.4} m", t_base_flange.translation.vector.transpose());
    println!("jacobian (base frame, at the flange):{:.3}", jacobian(&model, &mut data, &q, flange));
    println!("mass matrix diagonal: {:.4}", crba(&model, &mut data, &q).diagonal().transpose());
    println!("gravity torques: {:.3}", gravity(&model, &mut data, &q).transpose());

    // Closed-form IK with q7 as the redundancy parameter, in the case of the current configuration.
    let ik = PandaIk::default();
    let q_ik = ik.solve_case_consistent(&t_base_flange, q[6], &q)?;
    println!("ik: {q_ik:.6?}");
    let all = ik.solve_all(&t_base_flange, q[6])?;
    println!("solutions within the joint limits for this pose and q7: {}", all.len());
    Ok(())
}
