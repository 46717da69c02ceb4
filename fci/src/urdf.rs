//! Makes a project URDF acceptable to libfranka 0.21.2 (spec §3.8): every arm joint needs a
//! `<position_based_velocity_limits>` child, and Pinocchio must find a link named `link8`.
//! Plain string editing; the input is expected to be a well-formed URDF.

/// `(velocity_offset rad/s, deceleration_limit rad/s²)` for joints 1..7.
///
/// Where they come from: libfranka 0.21.2's `test/joint_velocity_limits_tests.cpp` uses FR3v2
/// figures — joint 1: offset 0.652, deceleration 6.0; joint 2: 0.2500, 2.585; a wrist joint
/// (limit 5.26 rad/s): 0.459, 17.0. We take the conservative combination per group (largest
/// offset, smallest deceleration, which gives the lowest position-based velocity limit): joints
/// 1–4 use (0.652, 2.585) and joints 5–7 (0.459, 6.0). libfranka only applies these limits when
/// `limit_rate` is on (off by default in libfranka and franky), so they are a safety margin, not
/// a model of the Panda.
pub const VELOCITY_LIMIT_CONSTANTS: [(f64, f64); 7] =
    [(0.652, 2.585), (0.652, 2.585), (0.652, 2.585), (0.652, 2.585), (0.459, 6.0), (0.459, 6.0), (0.459, 6.0)];

/// Returns `urdf` with `<position_based_velocity_limits>` added to each revolute joint whose
/// name contains `joint1` … `joint7` (when it has none), and, if no link is named exactly
/// `link8`, a massless `link8` attached by a fixed joint to the link whose name ends in `link8`.
pub fn libfranka_urdf(urdf: &str) -> String {
    let mut out = String::with_capacity(urdf.len() + 1024);
    let mut rest = urdf;
    while let Some(start) = rest.find("<joint") {
        let Some(end) = rest[start..].find("</joint>").map(|e| start + e + "</joint>".len()) else { break };
        out.push_str(&rest[..start]);
        out.push_str(&patch_joint(&rest[start..end]));
        rest = &rest[end..];
    }
    out.push_str(rest);
    if !has_link(&out, "link8") {
        let parent = link_names(&out).find(|n| n.ends_with("link8")).map(str::to_owned);
        if let Some(parent) = parent {
            let extra = format!(
                "  <link name=\"link8\"/>\n  <joint name=\"{parent}_to_link8\" type=\"fixed\">\n    \
                 <parent link=\"{parent}\"/>\n    <child link=\"link8\"/>\n    \
                 <origin xyz=\"0 0 0\" rpy=\"0 0 0\"/>\n  </joint>\n"
            );
            if let Some(pos) = out.rfind("</robot>") {
                out.insert_str(pos, &extra);
            }
        }
    }
    out
}

/// Value of attribute `name` in the first tag of `xml`.
fn attr<'a>(xml: &'a str, name: &str) -> Option<&'a str> {
    let tag = &xml[..xml.find('>')?];
    let pat = format!(" {name}=\"");
    let start = tag.find(&pat)? + pat.len();
    Some(&tag[start..start + tag[start..].find('"')?])
}

fn link_names(xml: &str) -> impl Iterator<Item = &str> {
    xml.match_indices("<link").filter_map(|(i, _)| attr(&xml[i..], "name"))
}

fn has_link(xml: &str, name: &str) -> bool {
    link_names(xml).any(|n| n == name)
}

fn patch_joint(joint: &str) -> String {
    let name = attr(joint, "name").unwrap_or("");
    let index = (1..=7).find(|k| name.contains(&format!("joint{k}")));
    let revolute = attr(joint, "type") == Some("revolute");
    match index {
        Some(k) if revolute && !joint.contains("<position_based_velocity_limits") => {
            let (offset, decel) = VELOCITY_LIMIT_CONSTANTS[k - 1];
            let close = joint.len() - "</joint>".len();
            format!(
                "{}  <position_based_velocity_limits velocity_offset=\"{offset}\" deceleration_limit=\"{decel}\"/>\n  {}",
                joint[..close].trim_end_matches([' ']),
                &joint[close..]
            )
        }
        _ => joint.to_owned(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn adds_limits_and_link8() {
        let urdf = "<robot name=\"r\">\n  <link name=\"a_link8\"/>\n  <joint name=\"a_joint3\" type=\"revolute\">\n    \
                    <limit lower=\"-1\" upper=\"1\" velocity=\"2\"/>\n  </joint>\n</robot>\n";
        let out = libfranka_urdf(urdf);
        assert!(
            out.contains("<position_based_velocity_limits velocity_offset=\"0.652\" deceleration_limit=\"2.585\"/>")
        );
        assert!(has_link(&out, "link8"));
        assert!(out.contains("<parent link=\"a_link8\"/>"));
        assert_eq!(libfranka_urdf(&out), out, "idempotent");
    }
}
