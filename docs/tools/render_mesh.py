#!/usr/bin/env python3
"""Renders a PLY mesh written by arsim-server to a PNG, offscreen (OpenGL through EGL: Mesa's llvmpipe on a
machine without a GPU). For the pictures in the README; needs `pip install moderngl numpy pillow`.

  docs/tools/render_mesh.py model.ply out.png [--eye X,Y,Z] [--target X,Y,Z] [--up X,Y,Z] [--size W,H] [--fov DEG]

Meshes from arsim-server are in the first camera's frame (x right, y down, z forward), so the defaults look from
above and behind the first camera towards the middle of the mesh.
"""
import argparse
import struct
import sys

import moderngl
import numpy as np
from PIL import Image


def read_ply(path):
    with open(path, "rb") as f:
        if f.readline().strip() != b"ply":
            sys.exit(f"{path}: not a PLY file")
        props, nv, nf, element = [], 0, 0, None
        while True:
            line = f.readline().decode().split()
            if not line:
                continue
            if line[0] == "format" and line[1] != "binary_little_endian":
                sys.exit(f"{path}: only binary_little_endian PLY is supported")
            if line[0] == "element":
                element = line[1]
                if element == "vertex":
                    nv = int(line[2])
                elif element == "face":
                    nf = int(line[2])
            if line[0] == "property" and element == "vertex":
                props.append((line[1], line[2]))
            if line[0] == "end_header":
                break
        dtype = np.dtype([(name, "<f4" if t == "float" else "u1") for t, name in props])
        v = np.frombuffer(f.read(nv * dtype.itemsize), dtype=dtype, count=nv)
        faces = np.frombuffer(f.read(nf * 13), dtype=np.dtype([("n", "u1"), ("i", "<i4", 3)]), count=nf)
    pos = np.stack([v["x"], v["y"], v["z"]], 1)
    nrm = np.stack([v["nx"], v["ny"], v["nz"]], 1) if "nx" in v.dtype.names else np.zeros_like(pos)
    col = np.stack([v["red"], v["green"], v["blue"]], 1) / 255.0 if "red" in v.dtype.names else np.full_like(pos, 0.7)
    return pos, nrm, col, faces["i"].astype(np.uint32)


def look_at(eye, target, up):
    f = target - eye
    f /= np.linalg.norm(f)
    s = np.cross(f, up)
    s /= np.linalg.norm(s)
    u = np.cross(s, f)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = s, u, -f
    m[:3, 3] = -m[:3, :3] @ eye
    return m


def perspective(fov_deg, aspect, near, far):
    t = 1.0 / np.tan(np.radians(fov_deg) / 2)
    return np.array([[t / aspect, 0, 0, 0], [0, t, 0, 0],
                     [0, 0, (far + near) / (near - far), 2 * far * near / (near - far)], [0, 0, -1, 0]])


def vec(s):
    return np.array([float(x) for x in s.split(",")])


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("mesh")
    ap.add_argument("png")
    ap.add_argument("--eye", type=vec)
    ap.add_argument("--target", type=vec)
    ap.add_argument("--up", type=vec, default=np.array([0.0, -1.0, 0.0]))
    ap.add_argument("--size", default="960,720")
    ap.add_argument("--fov", type=float, default=50.0)
    a = ap.parse_args()
    pos, nrm, col, idx = read_ply(a.mesh)
    target = a.target if a.target is not None else np.median(pos, 0)
    eye = a.eye if a.eye is not None else target + np.array([0.0, -1.2, -1.6]) * np.ptp(pos, 0).max() * 0.45
    w, h = (int(x) for x in a.size.split(","))
    ctx = moderngl.create_standalone_context(backend="egl")
    prog = ctx.program(
        vertex_shader="""#version 330
        uniform mat4 mvp; in vec3 in_pos; in vec3 in_nrm; in vec3 in_col; out vec3 col; out vec3 nrm;
        void main() { gl_Position = mvp * vec4(in_pos, 1.0); col = in_col; nrm = in_nrm; }""",
        fragment_shader="""#version 330
        uniform vec3 light; in vec3 col; in vec3 nrm; out vec4 frag;
        void main() { float d = abs(dot(normalize(nrm), light)); frag = vec4(col * (0.45 + 0.55 * d), 1.0); }""")
    mvp = perspective(a.fov, w / h, 0.05, 50.0) @ look_at(eye, target, a.up)
    prog["mvp"].write(mvp.T.astype("f4").tobytes())
    light = target - eye
    prog["light"].value = tuple(light / np.linalg.norm(light))
    data = np.hstack([pos, nrm, col]).astype("f4")
    vao = ctx.vertex_array(prog, [(ctx.buffer(data.tobytes()), "3f 3f 3f", "in_pos", "in_nrm", "in_col")],
                           index_buffer=ctx.buffer(idx.tobytes()), index_element_size=4)
    fbo = ctx.simple_framebuffer((w, h), components=3)
    fbo.use()
    ctx.enable(moderngl.DEPTH_TEST)
    ctx.clear(1.0, 1.0, 1.0)
    vao.render()
    img = Image.frombytes("RGB", (w, h), fbo.read(components=3)).transpose(Image.FLIP_TOP_BOTTOM)
    img.save(a.png)
    print(f"{a.png}: {len(pos)} vertices, {idx.size // 3} triangles, eye {eye.round(2)}, target {target.round(2)}")


if __name__ == "__main__":
    main()
