#!/usr/bin/env python3
"""Writes the hand-made seed corpus of every fuzz target into
tests/fuzz/corpus/<target>/seed_*: small valid inputs and edge cases. Run once
to (re)create the seeds; regression inputs (crash_*) are added by hand.
worker_step seeds are encoded with protoc from text format."""
import os
import struct
import subprocess
import sys

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
CORPUS = os.path.join(ROOT, "tests", "fuzz", "corpus")


def put(target, name, data):
    d = os.path.join(CORPUS, target)
    os.makedirs(d, exist_ok=True)
    if isinstance(data, str):
        data = data.encode()
    with open(os.path.join(d, "seed_" + name), "wb") as f:
        f.write(data)


# --- obj_reader -------------------------------------------------------------
put("obj_reader", "triangle.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
put("obj_reader", "quad_groups.obj",
    "# two groups\nmtllib a.mtl\no Cube\ng Cube_mat\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n"
    "vt 0 0\nvt 1 0\nvn 0 0 1\nusemtl m\ns off\nf 1/1/1 2/2/1 3/1/1 4/2/1\n"
    "o second\nv 0 0 1\nf -1 -2 -3\n")
put("obj_reader", "colors_crlf.obj",
    "v 0 0 0 1 0 0\r\nv 1 0 0 0 1 0\r\nv 0 1 0 0 0 1\r\nf 1//1 2//1 3//1\r\nvn 0 0 1\r\n")
put("obj_reader", "continuation.obj", "v 0 0 0\nv 1 \\\n 0 0\nv 0 1 0 1\nf 1 \\\n2 3\n")
put("obj_reader", "degenerate.obj", "v 0 0 0\nv 1 0 0\nv 2 0 0\nv 0 1 0\nf 1 2 3\nf 1 2 4\nf 1 1 2\n")
put("obj_reader", "points_only.obj", "v 0 0 0\nv 1 0 0\np 1\nl 1 2\n")
put("obj_reader", "bad_index.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 0\nf 1 2 99\n")
put("obj_reader", "huge_numbers.obj", "v 1e308 0 0\nv 0 1e308 0\nv 0 0 -1e308\nf 1 2 3\nv nan 0 0\n")
put("obj_reader", "empty.obj", "")

# --- ply_reader -------------------------------------------------------------
hdr = ("ply\nformat {fmt} 1.0\ncomment e2eaff\nelement vertex {n}\nproperty float x\nproperty float y\n"
       "property float z\n{extra}end_header\n")
put("ply_reader", "ascii.ply", hdr.format(fmt="ascii", n=2, extra="") + "0 0 0\n1 2 3\n")
put("ply_reader", "ascii_rgb_props.ply",
    hdr.format(fmt="ascii", n=2, extra="property uchar red\nproperty uchar green\nproperty uchar blue\n"
               "property float score\nproperty uchar label\n") + "0 0 0 255 0 0 0.5 1\n1 1 1 0 255 0 1e-3 0\n")
body = b"".join(struct.pack("<fffBBBd", i, i * 2.0, -i, 10, 20, 30, i / 3.0) for i in range(3))
put("ply_reader", "binary.ply",
    hdr.format(fmt="binary_little_endian", n=3,
               extra="property uchar red\nproperty uchar green\nproperty uchar blue\nproperty double d\n").encode()
    + body)
put("ply_reader", "binary_faces.ply",
    hdr.format(fmt="binary_little_endian", n=1, extra="property int i\nelement face 1\n"
               "property list uchar int vertex_indices\n").encode()
    + struct.pack("<fffi", 1, 2, 3, -7) + b"\x03\x00\x00\x00\x00")
put("ply_reader", "truncated_binary.ply",
    hdr.format(fmt="binary_little_endian", n=1000, extra="").encode() + b"\x00" * 20)
put("ply_reader", "float_colors.ply",
    hdr.format(fmt="ascii", n=1, extra="property float red\nproperty float green\nproperty float blue\n")
    + "0 0 0 0.5 0.25 1\n")
put("ply_reader", "short_types.ply",
    hdr.format(fmt="ascii", n=1, extra="property char c\nproperty short s\nproperty ushort us\n"
               "property uint u\nproperty int8 i8\n") + "1 2 3 -128 -32768 65535 4294967295 0\n")
put("ply_reader", "no_end_header.ply", "ply\nformat ascii 1.0\nelement vertex 1\n")

# --- partnet_urdf -----------------------------------------------------------
urdf = """<?xml version="1.0"?>
<robot name="fuzz_object">
  <link name="base"/>
  <link name="link_0">
    <visual name="door"><origin xyz="0 0 0"/><geometry><mesh filename="textured_objs/door.obj"/></geometry></visual>
    <visual name="handle"><origin xyz="0 0 0"/><geometry><mesh filename="textured_objs/handle.obj"/></geometry></visual>
    <collision><origin xyz="0 0 0"/><geometry><mesh filename="textured_objs/door.obj"/></geometry></collision>
  </link>
  <link name="link_1">
    <visual name="drawer"><origin xyz="0 0 0"/><geometry><mesh filename="textured_objs/drawer.obj"/></geometry></visual>
    <collision><origin xyz="0 0 0"/><geometry><box size="0.6 0.1 0.02"/></geometry></collision>
  </link>
  <link name="link_2">
    <visual name="frame"><origin xyz="0 0 0"/><geometry><mesh filename="textured_objs/body.obj"/></geometry></visual>
  </link>
  <joint name="joint_0" type="revolute">
    <origin xyz="0.45 0 -0.01"/>
    <axis xyz="0 1 0"/>
    <child link="link_0"/>
    <parent link="link_2"/>
    <limit lower="-1.57" upper="0"/>
  </joint>
  <joint name="joint_1" type="prismatic">
    <origin xyz="0 0 0"/>
    <axis xyz="0 0 -1"/>
    <child link="link_1"/>
    <parent link="link_2"/>
    <limit lower="0" upper="0.4"/>
  </joint>
  <joint name="joint_2" type="fixed">
    <origin rpy="1.570796326794897 0 -1.570796326794897" xyz="0 0 0"/>
    <child link="link_2"/>
    <parent link="base"/>
  </joint>
</robot>
"""
put("partnet_urdf", "door_and_drawer.urdf", urdf)
put("partnet_urdf", "semantics_and_json.urdf",
    urdf + "\n%%semantics\nlink_0 hinge rotation_door\nlink_2 static frame\n"
    "%%object_json\n{\"scale\": 1.0, \"subcategory\": \"one_door_left\"}\n")
put("partnet_urdf", "bad_joints.urdf",
    urdf.replace('type="revolute"', 'type="continuous"').replace('upper="0.4"', 'upper="-0.4"'))
put("partnet_urdf", "escaping_mesh.urdf", urdf.replace("textured_objs/door.obj", "../../etc/passwd"))
put("partnet_urdf", "zero_axis.urdf", urdf.replace('xyz="0 1 0"', 'xyz="0 0 0"'))
put("partnet_urdf", "truncated.urdf", urdf[: len(urdf) // 2])
put("partnet_urdf", "not_xml.urdf", "robot")

# --- run_config -------------------------------------------------------------
put("run_config", "empty_object.json", "{}")
put("run_config", "full.json", """{
  "task": "open_door", "tasks": ["open_door", "pull_drawer"], "description": "fuzz seed",
  "seed": 7, "replicas": 4,
  "catalogue": {"dir": "runs/catalogue", "seed": 1, "split": "train+test", "max_objects": 3, "select": "stratified"},
  "server": {"listen": "127.0.0.1:0", "max_batch_delay_ms": 5, "worker_timeout_s": 30.5, "envs_per_worker": 8,
             "worker_threads": 2, "min_workers_to_start": 1, "start_grace_s": 0, "checkpoint_every": 2,
             "keep_checkpoints": 1, "max_iterations": 10, "time_budget_s": 60, "learner_threads": 2,
             "schedule": "sync", "max_query_points": 4096,
             "query": {"batching": false, "max_batch_requests": 8, "max_batch_points": 1024,
                       "max_delay_ms": 1.5, "max_queue": 16, "default_deadline_ms": 1000}},
  "sim": {"any": 1}, "learner": {}, "clouds": {}
}""")
put("run_config", "tasks_all.json", '{"tasks": "all"}')
put("run_config", "overrides.json",
    "set server.checkpoint_every=5\nset catalogue.split=test\nset server.query={\"max_queue\": 3}\n"
    '{"task": "push_drawer"}')
put("run_config", "wrong_types.json",
    '{"replicas": "8", "seed": -1, "server": {"worker_timeout_s": 1e400, "max_query_points": 1.5}}')
put("run_config", "unknown_key.json", '{"catalogue": {"colour": 1}}')
put("run_config", "not_object.json", "[1, 2, 3]")

# --- worker_step ------------------------------------------------------------
pose = "{ px: 0.1 py: 0.2 pz: 0.3 qw: 1 }"
obs = ("{ " + " ".join(["state: 0.5"] * 43) + f" object_pose: {pose} part_pose: {pose} hand_pose: {pose} "
       f"finger1_pose: {pose} finger2_pose: {pose} root_x: 0.1 hand_tip_z: 0.9 joint_q: 0.2 }}")
steps = {
    "first_report": f"envs {{ slot_id: 0 episode_step: 0 obs: {obs} }}",
    "outcome": (f"assignment_version: 3 policy_version: 2 physics_seconds: 0.01 envs {{ slot_id: 1 episode_step: 5 "
                f"obs: {obs} has_outcome: true reward: 0.5 contacts_in_part {{ shape: 2 shape: 3 values: 0 values: 0 "
                f"values: 0 values: 0.1 values: 0.1 values: 0.1 }} near_handle: true }}"),
    "done_timeout": (f"envs {{ slot_id: 2 episode_step: 200 obs: {obs} has_outcome: true reward: -1 done: true "
                     f"timeout: true success: true terminal: {obs} }}"),
    "bad_values": (f"envs {{ slot_id: -1 obs: {obs} }} envs {{ slot_id: 3 episode_step: 1 obs: {obs} has_outcome: true "
                   f"reward: inf contacts_in_part {{ shape: 70 shape: 3 }} }} envs {{ slot_id: 4 }}"),
}
def encode(message, proto_file, text):
    """Binary protobuf of a text-format message, by protoc."""
    return subprocess.run(["protoc", "--encode=e2eaff.v1." + message, "-I", os.path.join(ROOT, "proto"),
                           "e2eaff/v1/" + proto_file], input=text.encode(), check=True,
                          capture_output=True, cwd=ROOT).stdout


for name, text in steps.items():
    put("worker_step", name + ".pb", encode("WorkerStep", "learner.proto", text))
put("worker_step", "garbage.pb", b"\xff\xff\xff\x0f\x1a\x05")

# --- pcd_reader --------------------------------------------------------------
pcd_head = ("# .PCD v0.7\nVERSION 0.7\nFIELDS {f}\nSIZE {s}\nTYPE {t}\nCOUNT {c}\nWIDTH {w}\nHEIGHT {h}\n"
            "VIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA {d}\n")
put("pcd_reader", "ascii.pcd", pcd_head.format(f="x y z", s="4 4 4", t="F F F", c="1 1 1", w=3, h=1, n=3, d="ascii")
    + "0 0 0\n1 2 3\nnan nan nan\n")
put("pcd_reader", "ascii_rgb_normal.pcd",
    pcd_head.format(f="x y z rgb normal_x", s="4 4 4 4 4", t="F F F U F", c="1 1 1 1 3", w=2, h=1, n=2, d="ascii")
    + "0.1 0.2 0.3 4278190080 0 0 1\n-1 0.25 3 7 1 0 0\n")
put("pcd_reader", "binary_organised.pcd",
    pcd_head.format(f="x y z intensity", s="4 4 4 2", t="F F F U", c="1 1 1 1", w=2, h=2, n=4, d="binary").encode()
    + b"".join(struct.pack("<fffH", i, -i, 2.0 * i, i) for i in range(3)) + struct.pack("<fffH", float("nan"), 0, 0, 0))
put("pcd_reader", "binary_double.pcd",
    pcd_head.format(f="x y z", s="8 8 8", t="F F F", c="1 1 1", w=1, h=1, n=1, d="binary").encode()
    + struct.pack("<ddd", 1.25, 2.5, -3.75))
put("pcd_reader", "compressed.pcd", pcd_head.format(f="x y z", s="4 4 4", t="F F F", c="1 1 1", w=1, h=1, n=1,
                                                    d="binary_compressed"))
put("pcd_reader", "short_binary.pcd",
    pcd_head.format(f="x y z", s="4 4 4", t="F F F", c="1 1 1", w=5, h=1, n=5, d="binary").encode() + b"\0" * 20)

# --- query_request -----------------------------------------------------------
def cloud(n, v="0.1"):
    """A text-format FloatArray of n points, every coordinate v."""
    return "points { shape: %d shape: 3 %s }" % (n, " ".join(["values: " + v] * (3 * n)))
queries = {
    "sixteen_points": "task: TASK_PUSH_DRAWER " + cloud(16),
    "with_mask": cloud(16) + " " + " ".join(["target_mask: 1"] + ["target_mask: 0"] * 15) + " model_version: 3",
    "other_task": "task: TASK_OPEN_DOOR " + cloud(16),
    "unknown_task": "task: 99 " + cloud(16),
    "too_few": cloud(4),
    "nan_coordinate": cloud(16, "nan"),
    "out_of_range": cloud(16, "1e6"),
    "bad_mask": cloud(16) + " " + " ".join(["target_mask: 0.5"] * 16),
    "shape_mismatch": "points { shape: 16 shape: 3 values: 1 }",
}
for name, text in queries.items():
    put("query_request", name + ".pb", encode("QueryRequest", "affordance.proto", text))
put("query_request", "garbage.pb", b"\x12\xff\xff\xff\x0f")

# --- query_handler (the same format; shapes that reach the CP) -------------
def spread(pts):
    """A text-format FloatArray of the given (x, y, z) points."""
    vals = " ".join("values: %r" % float(c) for p in pts for c in p)
    return "points { shape: %d shape: 3 %s }" % (len(pts), vals)
box = [((i % 7) * 0.05, ((i // 7) % 5) * 0.06, (i // 35) * 0.04) for i in range(200)]
handler_queries = dict(queries)
handler_queries["with_mask"] = cloud(16) + " " + " ".join(["target_mask: 1"] + ["target_mask: 0"] * 15)
handler_queries.update({
    "box_200": "task: TASK_PUSH_DRAWER " + spread(box),
    "box_200_mask": spread(box) + " " + " ".join("target_mask: %d" % (i % 2) for i in range(len(box))),
    "line_40": spread([(0.01 * i, 0.0, 0.0) for i in range(40)]),
    "far_cluster": spread([(1e4, 1e4, -1e4)] + [(0.001 * i, 0.0, 0.002 * i) for i in range(20)]),
    "many_600": spread([((i * 37) % 101 * 0.01, (i * 11) % 23 * 0.02, (i % 9) * 0.03) for i in range(600)]),
    "stale_version": spread(box[:16]) + " model_version: 7",
})
for name, text in handler_queries.items():
    put("query_handler", name + ".pb", encode("QueryRequest", "affordance.proto", text))
print("seed corpus written under", CORPUS)
