"""Forward kinematics of a URDF by an independent reader (yourdfpy, PyPI).

Usage: urdf_check.py ROBOT.urdf JOINTS.json [FRAME,FRAME,...]
JOINTS.json holds a list of joint vectors (radians, joint_1..joint_N). Prints one JSON
object: for every vector, the positions (metres, base_link frame) of the frames
`flange`, `tool0` and `cable_point` (or those given), and of `cable_anchor` when the URDF
has it; the robot's
name, its links, the links that carry a visual, and every actuated joint's limits.
"""

import json
import sys

import yourdfpy


def main() -> None:
    robot = yourdfpy.URDF.load(sys.argv[1], load_meshes=False, build_scene_graph=True)
    with open(sys.argv[2], encoding="utf-8") as f:
        vectors = json.load(f)
    names = robot.actuated_joint_names
    frames = sys.argv[3].split(",") if len(sys.argv) > 3 else ["flange", "tool0", "cable_point"]
    if "cable_anchor" in robot.link_map:
        frames.append("cable_anchor")
    out = []
    for q in vectors:
        robot.update_cfg(dict(zip(names, (float(v) for v in q))))
        out.append({f: robot.get_transform(f, "base_link")[:3, 3].tolist() for f in frames})
    limits = {
        j.name: [j.limit.lower, j.limit.upper, j.limit.effort, j.limit.velocity]
        for j in robot.robot.joints
        if j.type == "revolute"
    }
    print(
        json.dumps(
            {
                "name": robot.robot.name,
                "joints": names,
                "positions": out,
                "links": sorted(robot.link_map),
                "visual_links": sorted(l.name for l in robot.robot.links if l.visuals),
                "limits": limits,
            }
        )
    )


if __name__ == "__main__":
    main()
