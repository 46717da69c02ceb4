//! The model's algorithms against Pinocchio 4.1 on the project's Panda URDF. The reference values
//! come from `tools/gen_pinocchio_fixtures.py` (committed with its fixture); Python is not needed
//! to run this test.

mod common;

use common::close;
use robot_model::{Data, Model, coriolis, crba, fk, forward_dynamics, gravity, jacobian, rnea};
use serde_json::Value;

const TOL: f64 = 1e-9;

fn vec_of(v: &Value) -> Vec<f64> {
    v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect()
}

fn mat_of(v: &Value) -> Vec<Vec<f64>> {
    v.as_array().unwrap().iter().map(vec_of).collect()
}

fn check(what: &str, sample: &str, got: f64, want: f64, worst: &mut f64) {
    let err = (got - want).abs() / want.abs().max(1.0);
    *worst = worst.max(err);
    assert!(close(got, want, TOL), "{sample}: {what}: got {got:e}, Pinocchio {want:e}");
}

#[test]
fn matches_pinocchio_fixtures() {
    let text =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/pinocchio_panda.json")).unwrap();
    let fx: Value = serde_json::from_str(&text).unwrap();
    let model = Model::panda().unwrap();
    let mut data = Data::new(&model);
    let frames: Vec<String> =
        fx["frames"].as_array().unwrap().iter().map(|f| f.as_str().unwrap().to_string()).collect();
    let samples = fx["samples"].as_array().unwrap();
    assert!(samples.len() >= 21, "need 20 or more random samples");
    let mut worst = 0.0f64;
    for s in samples {
        let name = s["name"].as_str().unwrap();
        let (q, dq, ddq) = (vec_of(&s["q"]), vec_of(&s["dq"]), vec_of(&s["ddq"]));
        for f in &frames {
            let id = model.frame_id(f).unwrap();
            fk(&model, &mut data, &q);
            let pose = data.o_m_i[id].to_homogeneous();
            for (r, row) in mat_of(&s["frames"][f]["pose"]).iter().enumerate() {
                for (c, want) in row.iter().enumerate() {
                    check(&format!("{f} pose[{r}][{c}]"), name, pose[(r, c)], *want, &mut worst);
                }
            }
            let j = jacobian(&model, &mut data, &q, id).clone();
            for (r, row) in mat_of(&s["frames"][f]["jacobian"]).iter().enumerate() {
                for (c, want) in row.iter().enumerate() {
                    check(&format!("{f} jacobian[{r}][{c}]"), name, j[(r, c)], *want, &mut worst);
                }
            }
        }
        let m = crba(&model, &mut data, &q).clone();
        for (r, row) in mat_of(&s["mass_matrix"]).iter().enumerate() {
            for (c, want) in row.iter().enumerate() {
                check(&format!("M[{r}][{c}]"), name, m[(r, c)], *want, &mut worst);
            }
        }
        let checks = [
            ("gravity", gravity(&model, &mut data, &q).as_slice().to_vec()),
            ("coriolis", coriolis(&model, &mut data, &q, &dq).as_slice().to_vec()),
            ("rnea", rnea(&model, &mut data, &q, &dq, &ddq).as_slice().to_vec()),
        ];
        for (key, got) in &checks {
            for (k, want) in vec_of(&s[*key]).iter().enumerate() {
                check(&format!("{key}[{k}]"), name, got[k], *want, &mut worst);
            }
        }
        let tau = vec_of(&s["rnea"]);
        let a = forward_dynamics(&model, &mut data, &q, &dq, &tau, true).unwrap().clone();
        for (k, want) in vec_of(&s["aba"]).iter().enumerate() {
            // ABA reproduces ddq in [-5, 5] rad/s^2 through an ill-conditioned M: allow the
            // conditioning (smallest eigenvalue of M is ~4e-3) on top of the 1e-9 of the inputs.
            assert!((a[k] - want).abs() <= 1e-7 * want.abs().max(1.0), "{name}: aba[{k}] got {} want {want}", a[k]);
        }
    }
    eprintln!("worst relative deviation from Pinocchio: {worst:e}");
}

#[test]
fn flange_sanity_pose_from_reference() {
    let model = Model::panda().unwrap();
    let mut data = Data::new(&model);
    let pi = std::f64::consts::PI;
    fk(&model, &mut data, &[0.0, -pi / 4.0, 0.0, -3.0 * pi / 4.0, 0.0, pi / 2.0, pi / 4.0]);
    let p = data.o_m_i[model.frame_id("panda_link8").unwrap()].translation;
    assert!((p - nalgebra::Vector3::new(0.307, 0.0, 0.590)).norm() < 1.5e-3, "flange at {p}");
}
