#version 330 core
// The nearest fluid surface: each sprite is a sphere; its front point's
// distance along the view axis goes out (linear, metres), and the depth
// test keeps the nearest. Behind the scene (the real world or an object):
// hidden.
flat in vec3 eye_center;
uniform mat4 projection;
uniform float radius;
uniform sampler2D scene_depth;
out float eye_depth;
void main() {
  vec2 d = gl_PointCoord * 2.0 - 1.0;
  float r2 = dot(d, d);
  if (r2 > 1.0) discard;
  vec3 p = eye_center + radius * vec3(d.x, -d.y, sqrt(1.0 - r2));
  vec4 clip = projection * vec4(p, 1.0);
  float z = 0.5 * clip.z / clip.w + 0.5;
  if (z >= texelFetch(scene_depth, ivec2(gl_FragCoord.xy), 0).r) discard;
  gl_FragDepth = z;
  eye_depth = -p.z;
}
